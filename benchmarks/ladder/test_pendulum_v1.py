"""The Pendulum-v1 rungs' parts: the planner's equations against Gymnasium's, the goal-frame
cost, and the costs the command knows.

Run with the test suite's environment (``scripts/test`` does).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import pendulum_v1  # noqa: E402


def test_the_planners_equations_are_pendulum_v1s_own():
    env = gym.make("Pendulum-v1")
    env.reset(seed=3)
    theta, omega = env.unwrapped.state
    for u in (0.7, -2.0, 3.0):
        charged = 0.0
        for _ in range(pendulum_v1.SKIP):
            charged -= env.step(np.array([u], np.float32))[1]
        theta, omega, cost = pendulum_v1.steps(theta, omega, u)
        assert np.allclose([theta, omega], env.unwrapped.state, atol=1e-5)
        assert cost == pytest.approx(charged, rel=1e-5)


def test_the_goal_frame_cost_grows_away_from_upright():
    table = pendulum_v1.frame_cost_table(gym.make("Pendulum-v1", render_mode="rgb_array"))
    assert table.max() == pytest.approx(4.0)
    assert pendulum_v1.cost_at(table, 0.0) == pytest.approx(0.0, abs=1e-9)
    assert pendulum_v1.rank_correlation(table, np.abs(pendulum_v1.DEGREES)) > 0.5


def test_an_unknown_cost_is_refused_with_the_ones_it_knows():
    done = subprocess.run([sys.executable, str(HERE / "pendulum_v1.py"), "nothing"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode != 0 and "unknown cost 'nothing'" in done.stderr
    assert "pixels+reward" in done.stderr


def test_a_search_of_no_elite_or_more_elite_than_samples_is_refused():
    for args in (["--elite", "0"], ["--samples", "8", "--elite", "16"], ["--iterations", "0"]):
        done = subprocess.run([sys.executable, str(HERE / "pendulum_v1.py"), "reward", *args],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 2 and "1 <= --elite <= --samples" in done.stderr, args


def test_the_cost_to_go_is_nothing_upright_at_rest_and_most_from_hanging():
    to_go = pendulum_v1.value_iteration(decisions=30)
    upright, level, hanging = (float(to_go(t, 0.0)) for t in (0.0, np.pi / 2, np.pi))
    assert upright == pytest.approx(0.0, abs=1e-9)
    assert 0.0 < level < hanging
    # The grid wraps: a turn further round is the same state.
    assert float(to_go(np.pi / 2 + 2 * np.pi, 0.0)) == pytest.approx(level)
    # A value that sees fewer decisions ahead charges less for the same start.
    assert float(pendulum_v1.value_iteration(decisions=5)(np.pi, 0.0)) < hanging


def test_keeping_the_cheapest_plan_is_not_the_elites_mean_of_two_ways():
    from ladder import cross_entropy

    def two_ways(u: np.ndarray) -> np.ndarray:
        """Cheapest at +1 and at −1 alike: a swing either way."""
        return np.minimum((u[:, 0] - 1.0) ** 2, (u[:, 0] + 1.0) ** 2)

    args = dict(u_max=2.0, std=1.6, std_floor=0.0, samples=64, iterations=1, elite=32)
    mean = cross_entropy(two_ways, np.zeros(1), np.random.default_rng(0), **args)
    best = cross_entropy(two_ways, np.zeros(1), np.random.default_rng(0), keep_best=True, **args)
    assert two_ways(best[None])[0] < 0.05
    assert two_ways(mean[None])[0] > two_ways(best[None])[0]


def test_a_value_of_some_decisions_needs_the_value():
    done = subprocess.run([sys.executable, str(HERE / "pendulum_v1.py"), "reward",
                           "--value-decisions", "4"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "--value-decisions takes N >= 1, with --value" in done.stderr
