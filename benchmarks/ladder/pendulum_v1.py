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

``--value`` adds what lies beyond the plan's horizon: the cost-to-go of the environment's own
cost, found by value iteration on its equations over a grid of (θ, θ̇) (decisions of 4 steps
held, the torques at every 0.2 N·m), charged at the plan's last state. With ``--horizon 1`` the
plan is the value's own greedy controller: what a 0.2-s decision can reach at best.
``--value-decisions N`` makes it a value that sees N decisions ahead only; ``--keep-best``
plans the cheapest plan sampled instead of the last elite's mean.

    python benchmarks/ladder/pendulum_v1.py --horizon 8 reward pixels pixels+reward
    python benchmarks/ladder/pendulum_v1.py reward --horizon 2 --value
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


@dataclass(frozen=True)
class CostToGo:
    """The cost-to-go of Pendulum-v1's own cost under decisions of ``SKIP`` steps held, on a
    grid of (θ, θ̇), read between its points bilinearly (θ wraps around)."""

    values: np.ndarray
    """``values[i, j]``: the cost-to-go from θ = ``thetas[i]``, θ̇ = ``omegas[j]``."""
    thetas: np.ndarray
    omegas: np.ndarray

    def __call__(self, theta, omega):
        """The cost-to-go at states between the grid's points."""
        span = 2 * np.pi
        ti = ((np.asarray(theta) + np.pi) % span) / span * len(self.thetas)
        oi = (np.clip(omega, -8.0, 8.0) + 8.0) / 16.0 * (len(self.omegas) - 1)
        t0 = np.floor(ti).astype(int) % len(self.thetas)
        t1 = (t0 + 1) % len(self.thetas)
        o0 = np.minimum(np.floor(oi).astype(int), len(self.omegas) - 2)
        ft, fo = ti - np.floor(ti), oi - o0
        v = self.values
        return ((1 - ft) * ((1 - fo) * v[t0, o0] + fo * v[t0, o0 + 1])
                + ft * ((1 - fo) * v[t1, o0] + fo * v[t1, o0 + 1]))


def value_iteration(discount: float = 0.99, tolerance: float = 1e-3, sweeps: int = 2000,
                    thetas: int = 180, omegas: int = 161, decisions: int | None = None) -> CostToGo:
    """Pendulum-v1's discounted cost-to-go under decisions of ``SKIP`` steps held, each torque
    one of −2, −1.8, …, 2: Bellman sweeps on the grid until a sweep changes no value by more
    than ``tolerance``. Discounted per decision, so that it is finite where the episode's own
    200 steps are not the horizon. With ``decisions``, exactly that many sweeps from zero: the
    cost of the best ``decisions`` decisions ahead, a value that sees only so far."""
    theta = -np.pi + 2 * np.pi * np.arange(thetas) / thetas
    omega = np.linspace(-8.0, 8.0, omegas)
    torques = np.linspace(-2.0, 2.0, 21)
    th, om, u = np.meshgrid(theta, omega, torques, indexing="ij")
    th_next, om_next, charged = steps(th, om, u)
    to_go = CostToGo(np.zeros((thetas, omegas)), theta, omega)
    for sweep in range(1, (decisions or sweeps) + 1):
        values = (charged + discount * to_go(th_next, om_next)).min(axis=2)
        change = np.abs(values - to_go.values).max()
        to_go = CostToGo(values, theta, omega)
        if sweep == decisions or (decisions is None and change < tolerance):
            return to_go
    raise SystemExit(f"value iteration did not settle in {sweeps} sweeps (last change {change:.3g})")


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
    keep_best: bool = False
    """Plan the cheapest sample, not the last elite's mean (``cross_entropy``)."""


def plan(cost: Callable, theta: float, omega: float, mean: np.ndarray,
         rng: np.random.Generator, search: Search = Search(),
         to_go: CostToGo | None = None) -> np.ndarray:
    """The plan of held torques ``cost`` ranks best on Pendulum-v1's equations, by the
    ladder's cross-entropy method from ``mean`` (the previous plan, shifted), with the
    cost-to-go ``to_go`` charged at its last state where one is given."""

    def total_cost(u: np.ndarray) -> np.ndarray:
        th, om, total = np.full(len(u), theta), np.full(len(u), omega), np.zeros(len(u))
        for k in range(u.shape[1]):
            th, om, charged = steps(th, om, u[:, k])
            total += cost(th, u[:, k], charged)
        if to_go is not None:
            total += to_go(th, om)
        return total

    return cross_entropy(total_cost, mean, rng, u_max=2.0, std=1.6, std_floor=0.1,
                         samples=search.samples, iterations=search.iterations,
                         elite=search.elite, keep_best=search.keep_best)


def evaluate(env, cost: Callable, horizon: int, search: Search = Search(),
             to_go: CostToGo | None = None) -> list[float]:
    """Pendulum-v1's return over each evaluation episode, planned on its own equations."""
    returns = []
    for i in range(EPISODES):
        env.reset(seed=1000 + i)
        rng = np.random.default_rng(i)
        mean, total, done = np.zeros(horizon), 0.0, False
        while not done:
            theta, omega = env.unwrapped.state
            mean = plan(cost, float(theta), float(omega), mean, rng, search, to_go)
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
    parser.add_argument("--value-decisions", type=int, metavar="N",
                        help="with --value: the cost-to-go of N decisions ahead only (N sweeps)")
    parser.add_argument("--keep-best", action="store_true",
                        help="plan the cheapest plan sampled, not the last elite's mean")
    parser.add_argument("--value", action="store_true",
                        help="charge the cost-to-go of value iteration on the equations at the "
                             "plan's last state")
    args = parser.parse_args(argv)
    if args.value_decisions is not None and (args.value_decisions < 1 or not args.value):
        parser.error("--value-decisions takes N >= 1, with --value")
    if args.horizon < 1:
        parser.error(f"--horizon must be at least 1, got {args.horizon}")
    if args.iterations < 1 or not 1 <= args.elite <= args.samples:
        parser.error(f"need --iterations >= 1 and 1 <= --elite <= --samples, got "
                     f"{args.iterations}, {args.elite}, {args.samples}")
    search = Search(args.samples, args.iterations, args.elite, args.keep_best)
    import gymnasium as gym

    env = gym.make(ENV_ID, render_mode="rgb_array")
    table = frame_cost_table(env)
    for spec in args.costs:
        decision_cost(spec, table)
    to_go = value_iteration(decisions=args.value_decisions) if args.value else None
    if to_go is not None:
        print(f"cost-to-go from hanging at rest: {float(to_go(np.pi, 0.0)):.0f}")
    print(f"goal-frame cost: ρ with abs(θ) {rank_correlation(table, np.abs(DEGREES)):+.2f}")
    seen = f" of {args.value_decisions} decisions" if args.value_decisions else ""
    beyond = f", and the cost-to-go{seen} after it" if to_go is not None else ""
    kept = ", the cheapest plan kept" if search.keep_best else ""
    print(f"| cost, K = {args.horizon}{beyond}, {search.samples} plans × {search.iterations} "
          f"rounds (elite {search.elite}){kept} | mean return | median | range |")
    print("|---|---|---|---|")
    for spec in args.costs:
        returns = evaluate(env, decision_cost(spec, table), args.horizon, search, to_go)
        print(f"| `{spec}` | {np.mean(returns):.0f} | {np.median(returns):.0f} | "
              f"{min(returns):.0f} … {max(returns):.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
