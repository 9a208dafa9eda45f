"""The ladder's parts: its model of the task against MuJoCo, its costs, its graph distances, and
the command on a learned run.

Run with the test suite's environment (``scripts/test`` does): ``python -m pytest -q
benchmarks/ladder``.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

# Looked up, not imported: dm_control picks its renderer when first imported, from MUJOCO_GL,
# which p2t.make sets (to EGL, headless) only when a task is made; imported here, at
# collection, it would pick another for every test of the session.
if importlib.util.find_spec("shimmy") is None:
    pytest.skip("the ladder needs the dmc extra", allow_module_level=True)
import ladder  # noqa: E402


@pytest.fixture(scope="module")
def task() -> ladder.Task:
    return ladder.Task()


def test_the_planners_model_follows_mujoco(task: ladder.Task):
    task.place(np.radians(100.0))
    theta, omega = np.radians(100.0), 0.0
    for _ in range(10):
        task.step(0.5)
        theta, omega = ladder.Pendulum().decide(theta, omega, 0.5)
    assert abs(ladder.wrapped_degrees(task.state[0] - theta)) < 5.0


def test_the_true_cost_orders_the_circle_and_raw_pixels_do_not(task: ladder.Task):
    true = ladder.cost_table(task, "true")
    pixels = ladder.cost_table(task, "pixels:0")
    angle = np.abs(ladder.DEGREES)
    assert ladder.rank_correlation(true, angle) == pytest.approx(1.0)
    # The thin pole: hanging is nearer the goal frame than 30° off it.
    assert ladder.rank_correlation(pixels, angle) < 0
    assert ladder.cost_at(pixels, np.pi) < ladder.cost_at(pixels, np.radians(30))
    assert true.max() == pytest.approx(4.0) and pixels.max() == pytest.approx(4.0)


def test_the_reward_as_a_cost_is_flat_but_within_8_degrees_and_adds_to_a_frame_cost(
        task: ladder.Task):
    reward = ladder.cost_table(task, "reward")
    assert ladder.cost_at(reward, np.radians(5)) == 0.0
    assert ladder.cost_at(reward, np.radians(20)) == ladder.cost_at(reward, np.pi) == 4.0
    both = ladder.cost_table(task, "true+reward")
    true = ladder.cost_table(task, "true")
    assert both.max() == pytest.approx(4.0)
    # Summed: the reward's step at 8° on top of the true cost's slope.
    assert np.allclose(both, 4.0 * (true + reward) / (true + reward).max())


def test_graph_distances_follow_a_ring():
    angles = np.radians(np.arange(0, 360, 10.0))
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    distances = ladder.geodesic_distances(ring, 2)
    # Along the ring, not across it: 180° away is π, not the chord 2.
    assert distances[18] == pytest.approx(np.pi, rel=0.02)
    assert np.all(np.diff(distances[:19]) > 0)


def test_an_unknown_cost_is_refused_with_the_ones_it_knows():
    done = subprocess.run([sys.executable, str(HERE / "ladder.py"), "--curves", "nothing:3"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode != 0
    assert "unknown cost 'nothing:3'" in done.stderr and "geodesic:K" in done.stderr
    half = subprocess.run([sys.executable, str(HERE / "ladder.py"), "--curves", "true+nothing"],
                          capture_output=True, text=True, timeout=300)
    assert half.returncode != 0 and "unknown cost 'true+nothing'" in half.stderr
