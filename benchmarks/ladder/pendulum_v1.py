"""The ladder's first rungs on Gymnasium's Pendulum-v1: what return can each cost reach when
the planner has the true physics?

Pendulum-v1 pays for the angle, the rate and the torque, ``−(θ² + 0.1 θ̇² + 0.001 u²)`` a
step; p2t steers toward a goal frame. Planned on the environment's own equations (the
cross-entropy method of ``ladder.py``, decisions of 4 steps held, ``--horizon`` of them ahead),
each cost is scored by Pendulum-v1's return over the peers' evaluation: 10 whole episodes from
``reset(seed=1000 + i)`` (``benchmarks/peers``). The costs:

- ``reward``: the environment's own, summed over a decision's steps (its torque term included);
- ``pixels``: the squared distance of the 40×40 gray frame to the goal frame (upright, no
  torque arrow), tabulated at every degree and scaled to a largest value of 4, plus p2t's
  0.01 u² (its λ);
- ``pixels+reward``: the two, the reward scaled so that its largest value a decision is 4 too.

So a learned model's return (p2t's −222 at 20 000 steps, docs/peers.md) can be set against
what its cost allows: the gap between ``pixels`` and ``reward`` is the cost's, the rest the
model's and the planner's.

    python benchmarks/ladder/pendulum_v1.py --horizon 8 reward pixels pixels+reward
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ladder import DEGREES, cost_at, cross_entropy, rank_correlation  # noqa: E402

ENV_ID = "Pendulum-v1"
SIDE = 40
"""The side of p2t's frames."""
SKIP = 4
"""Steps a decision is held (p2t's frame skip for Pendulum-v1: 0.2 s)."""
EPISODES = 10
"""Evaluation episodes, from ``reset(seed=1000 + i)``: the peers' evaluator."""
COSTS = ("reward", "pixels", "pixels+reward")
STEP_COST_MAX = np.pi**2 + 0.1 * 8.0**2 + 0.001 * 2.0**2
"""The largest cost of one step (θ = π, θ̇ at its limit of 8, full torque)."""


def steps(theta, omega, u, skip: int = SKIP):
    """``skip`` steps of Pendulum-v1's equations (gymnasium 1.x, θ = 0 upright) under torque
    ``u``: the state after them and the cost the environment charges over them."""
    u = np.clip(u, -2.0, 2.0)
    cost = 0.0
    for _ in range(skip):
        wrapped = (theta + np.pi) % (2 * np.pi) - np.pi
        cost = cost + wrapped**2 + 0.1 * omega**2 + 0.001 * u**2
        omega = np.clip(omega + (3 * 10.0 / 2 * np.sin(theta) + 3.0 * u) * 0.05, -8.0, 8.0)
        theta = theta + omega * 0.05
    return theta, omega, cost


def frame_cost_table(env) -> np.ndarray:
    """The goal-frame cost at every degree, scaled to a largest value of 4."""
    import p2t

    def frame(theta: float) -> np.ndarray:
        env.unwrapped.state = np.array([theta, 0.0])
        env.unwrapped.last_u = None
        return np.asarray(p2t.frame(env.render(), SIDE), dtype=np.float64)

    env.reset(seed=0)
    goal = frame(0.0)
    cost = np.array([((frame(t) - goal) ** 2).sum() for t in np.radians(DEGREES)])
    return 4.0 * cost / cost.max()


def decision_cost(spec: str, table: np.ndarray) -> Callable:
    """A decision's cost under ``spec``, from the state before it, its torque and the state
    and environment's cost over it."""
    pixels = lambda th_end, u: cost_at(table, th_end) + 0.01 * u**2
    reward = lambda charged: charged
    if spec == "reward":
        return lambda th_end, u, charged: reward(charged)
    if spec == "pixels":
        return lambda th_end, u, charged: pixels(th_end, u)
    if spec == "pixels+reward":
        scale = 4.0 / (SKIP * STEP_COST_MAX)
        return lambda th_end, u, charged: pixels(th_end, u) + scale * charged
    raise SystemExit(f"unknown cost {spec!r}: {', '.join(COSTS)}")


@dataclass(frozen=True)
class Search:
    """The cross-entropy method's effort: plans sampled a round, rounds, and the elite the
    next round's distribution is fitted to (the ladder's 128 × 5, 16 by default)."""

    samples: int = 128
    iterations: int = 5
    elite: int = 16


def plan(cost: Callable, theta: float, omega: float, mean: np.ndarray,
         rng: np.random.Generator, search: Search = Search()) -> np.ndarray:
    """The plan of held torques ``cost`` ranks best on Pendulum-v1's equations, by the
    ladder's cross-entropy method from ``mean`` (the previous plan, shifted)."""

    def total_cost(u: np.ndarray) -> np.ndarray:
        th, om, total = np.full(len(u), theta), np.full(len(u), omega), np.zeros(len(u))
        for k in range(u.shape[1]):
            th, om, charged = steps(th, om, u[:, k])
            total += cost(th, u[:, k], charged)
        return total

    return cross_entropy(total_cost, mean, rng, u_max=2.0, std=1.6, std_floor=0.1,
                         samples=search.samples, iterations=search.iterations,
                         elite=search.elite)


def evaluate(env, cost: Callable, horizon: int, search: Search = Search()) -> list[float]:
    """Pendulum-v1's return over each evaluation episode, planned on its own equations."""
    returns = []
    for i in range(EPISODES):
        env.reset(seed=1000 + i)
        rng = np.random.default_rng(i)
        mean, total, done = np.zeros(horizon), 0.0, False
        while not done:
            theta, omega = env.unwrapped.state
            mean = plan(cost, float(theta), float(omega), mean, rng, search)
            for _ in range(SKIP):
                _, r, terminated, truncated, _ = env.step(np.array([mean[0]], np.float32))
                total += float(r)
                done = terminated or truncated
                if done:
                    break
            mean = np.append(mean[1:], 0.0)
        returns.append(total)
    return returns


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("costs", nargs="*", default=list(COSTS), help=", ".join(COSTS))
    parser.add_argument("--horizon", type=int, default=8, metavar="K",
                        help="decisions the planner looks ahead (default 8, the general learner's)")
    parser.add_argument("--samples", type=int, default=128,
                        help="plans the cross-entropy method samples a round (default 128)")
    parser.add_argument("--iterations", type=int, default=5, help="its rounds (default 5)")
    parser.add_argument("--elite", type=int, default=16,
                        help="the best plans each round's distribution is fitted to (default 16)")
    args = parser.parse_args(argv)
    if args.horizon < 1:
        parser.error(f"--horizon must be at least 1, got {args.horizon}")
    if args.iterations < 1 or not 1 <= args.elite <= args.samples:
        parser.error(f"need --iterations >= 1 and 1 <= --elite <= --samples, got "
                     f"{args.iterations}, {args.elite}, {args.samples}")
    search = Search(args.samples, args.iterations, args.elite)
    import gymnasium as gym

    env = gym.make(ENV_ID, render_mode="rgb_array")
    table = frame_cost_table(env)
    for spec in args.costs:
        decision_cost(spec, table)
    print(f"goal-frame cost: ρ with abs(θ) {rank_correlation(table, np.abs(DEGREES)):+.2f}")
    print(f"| cost, K = {args.horizon}, {search.samples} plans × {search.iterations} rounds "
          f"(elite {search.elite}) | mean return | median | range |")
    print("|---|---|---|---|")
    for spec in args.costs:
        returns = evaluate(env, decision_cost(spec, table), args.horizon, search)
        print(f"| `{spec}` | {np.mean(returns):.0f} | {np.median(returns):.0f} | "
              f"{min(returns):.0f} … {max(returns):.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
