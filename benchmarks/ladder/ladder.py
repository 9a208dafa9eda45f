"""The diagnostic ladder on dm_control's pendulum swing-up: where does a failure lie?

Each rung swaps one part of p2t for the truth, so that a failure is placed before a fix is
built (docs/results.md, "dm_control's pendulum swing-up: the ladder"):

1. the task's physics as the planner's model, with the true cost (the squared distance of
   (cos θ, sin θ) to upright): does the planner swing up?
2. the task's physics with a cost computed from frames, ``c(θ)`` tabulated at every degree:
   the squared pixel distance to the goal frame (gray or colour, blurred or not), the squared
   shortest path to it over the graph of neighbouring frames (``geodesic``), or a learned
   model's squared feature distance to the goal's features (a run folder or checkpoint):
   does that cost lead to the goal? Or the task's own reward as a cost (``reward``: 1 for
   every step within 8° of upright, so the cost is flat everywhere else), or two costs summed
   (``pixels:16+reward``), each scaled to a largest value of 4 and the sum scaled again:
   what does the reward add to a frame cost, and what can it do alone?
3. p2t's own run (its learned model and cost), which ``p2t learn`` scores.

For every cost it prints how well it agrees with the angle (Spearman's ρ with |θ| over the
circle, and its value at 30°, 90°, 150° and 180°, scaled so that its largest value is 4, as
the true cost's), and, unless ``--curves``, the returns of 1 000-step episodes planned on the
true physics from four starts (hanging, 90°, −150°, 45°).

    python benchmarks/ladder/ladder.py true pixels:0 pixels:8 rgb:4 geodesic:4 runs/dmc-seed1
    python benchmarks/ladder/ladder.py --horizon 8 true reward pixels:16 pixels:16+reward

Needs p2t with its dm_control extra (``pip install "./python[dmc]"``); MuJoCo renders
headless (``MUJOCO_GL=egl``).
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

ENV_ID = "dm_control/pendulum-swingup-v0"
SIDE = 40
"""The side of p2t's frames."""
DEGREES = np.arange(-180.0, 180.0, 1.0)
STARTS_DEG = (180.0, 90.0, -150.0, 45.0)
HORIZON = 6
"""Decisions of 0.2 s the planner looks ahead by default (``--horizon``): p2t's horizon for
Pendulum-v1's settings of before; the general learner's is 8."""
UPRIGHT_DEG = 8.0
"""The task pays 1 a step within this many degrees of upright (dm_control's `pendulum`)."""


# ---------------------------------------------------------------------------------------
# The task's physics, as the planner's model


@dataclass(frozen=True)
class Pendulum:
    """dm_control's pendulum (suite/pendulum.xml): a 1 kg point mass at 0.5 m (a sphere of
    0.05 m radius), hinge damping 0.1, torque in [−1, 1], 0.02-s Euler steps; θ = 0 upright."""

    inertia: float = 0.25 + 0.4 * 0.05**2
    gravity_torque: float = 1.0 * 9.81 * 0.5
    damping: float = 0.1
    dt: float = 0.02
    steps_per_decision: int = 10

    def decide(self, theta, omega, u):
        """The state after one decision of torque ``u`` (arrays broadcast)."""
        for _ in range(self.steps_per_decision):
            accel = (self.gravity_torque * np.sin(theta) - self.damping * omega + u) / self.inertia
            omega = omega + self.dt * accel
            theta = theta + self.dt * omega
        return theta, omega


def wrapped_degrees(theta):
    return np.degrees((np.asarray(theta) + np.pi) % (2 * np.pi) - np.pi)


# ---------------------------------------------------------------------------------------
# The task through Shimmy, and frames at any angle


class Task:
    """The task as p2t makes it, put at any angle for its frame or stepped as the real thing."""

    def __init__(self):
        os.environ.setdefault("MUJOCO_GL", "egl")
        import p2t

        self.p2t = p2t
        self.env = p2t.make(ENV_ID)
        self.env.reset(seed=0)
        self.physics = self.env.unwrapped._env.physics

    def place(self, theta: float, omega: float = 0.0) -> None:
        with self.physics.reset_context():
            self.physics.data.qvel[:] = omega
            self.physics.named.data.qpos["hinge"] = theta

    def image_at(self, theta: float) -> np.ndarray:
        self.place(theta)
        return self.env.render()

    def step(self, u: float) -> float:
        """One decision on MuJoCo's physics; the task's reward summed over its steps."""
        self.physics.data.ctrl[:] = u
        reward = 0.0
        for _ in range(Pendulum.steps_per_decision):
            self.physics.step()
            reward += float(np.cos(self.physics.data.qpos[0]) >= np.cos(np.radians(8.0)))
        return reward

    @property
    def state(self) -> tuple[float, float]:
        return float(self.physics.data.qpos[0]), float(self.physics.data.qvel[0])


# ---------------------------------------------------------------------------------------
# Costs of the angle, from frames


def gaussian_blur(frame: np.ndarray, sigma: float) -> np.ndarray:
    """``frame`` convolved with a Gaussian of ``sigma`` pixels, zero beyond the border."""
    if sigma == 0:
        return frame
    radius = int(np.ceil(3 * sigma))
    kernel = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    kernel /= kernel.sum()
    rows = np.apply_along_axis(lambda v: np.convolve(v, kernel, mode="same"), 1, frame)
    return np.apply_along_axis(lambda v: np.convolve(v, kernel, mode="same"), 0, rows)


def pixel_frames(task: Task, images: list[np.ndarray], colour: bool, sigma: float) -> np.ndarray:
    """p2t's frames of ``images`` (gray, or each colour channel converted alike), blurred."""

    def one(image: np.ndarray) -> np.ndarray:
        channels = [image[:, :, c : c + 1] for c in range(3)] if colour else [image]
        return np.concatenate([
            gaussian_blur(np.asarray(task.p2t.frame(np.ascontiguousarray(ch), SIDE)), sigma).ravel()
            for ch in channels
        ])

    return np.array([one(image) for image in images])


def geodesic_distances(points: np.ndarray, k: int) -> np.ndarray:
    """Shortest paths from ``points[0]`` over the symmetric k-nearest-neighbour graph of the
    points, edges weighted by their Euclidean lengths (inf where unreachable)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    squared = (points**2).sum(1)
    dist = np.sqrt(np.maximum(squared[:, None] + squared[None] - 2 * points @ points.T, 0.0))
    nearest = np.argsort(dist, axis=1)[:, 1 : k + 1]
    rows = np.repeat(np.arange(len(points)), k)
    cols = nearest.ravel()
    graph = csr_matrix((dist[rows, cols] + 1e-12, (rows, cols)), shape=dist.shape)
    return dijkstra(graph, indices=0, directed=False)


def check_cost(spec: str) -> None:
    """Refuses a cost the ladder does not know, naming the ones it does."""
    for part in spec.split("+"):
        kind, _, arg = part.partition(":")
        try:
            known = part in ("true", "reward") or Path(part).exists() or (
                kind in ("pixels", "rgb") and float(arg or 0) >= 0
            ) or (kind == "geodesic" and int(arg or 4) >= 1)
        except ValueError:
            known = False
        if not known:
            raise SystemExit(f"unknown cost {spec!r}: true, reward, pixels:SIGMA, rgb:SIGMA, "
                             "geodesic:K, a run folder / checkpoint, or two of them as A+B")


def cost_table(task: Task, spec: str) -> np.ndarray:
    """``c(θ)`` at every degree of :data:`DEGREES`, scaled to a largest value of 4; a sum
    ``A+B`` of two costs so scaled, scaled again."""
    thetas = np.radians(DEGREES)
    if "+" in spec:
        total = sum(cost_table(task, part) for part in spec.split("+"))
        return 4.0 * total / total.max()
    if spec == "true":
        return (np.cos(thetas) - 1) ** 2 + np.sin(thetas) ** 2
    if spec == "reward":
        paid = np.cos(thetas) >= np.cos(np.radians(UPRIGHT_DEG))
        return 4.0 * (~paid).astype(np.float64)
    check_cost(spec)
    kind, _, arg = spec.partition(":")
    images = [task.image_at(t) for t in thetas]
    goal = task.image_at(0.0)
    if kind in ("pixels", "rgb"):
        frames = pixel_frames(task, [goal, *images], colour=kind == "rgb", sigma=float(arg or 0))
        cost = ((frames[1:] - frames[0]) ** 2).sum(1)
    elif kind == "geodesic":
        frames = pixel_frames(task, [goal, *images], colour=False, sigma=0.0)
        cost = geodesic_distances(frames, int(arg or 4))[1:] ** 2
        cost[~np.isfinite(cost)] = np.nanmax(cost[np.isfinite(cost)])
    else:
        model = task.p2t.Model.load(spec)
        z = np.asarray(model.encode_batch(images))
        cost = ((z - np.asarray(model.encode(goal))) ** 2).sum(1)
    return 4.0 * cost / cost.max()


def cost_at(table: np.ndarray, theta):
    return np.interp(wrapped_degrees(theta), DEGREES, table, period=360.0)


def rank_correlation(a: np.ndarray, b: np.ndarray) -> float:
    rank = lambda x: np.argsort(np.argsort(x, kind="stable"), kind="stable")
    return float(np.corrcoef(rank(a), rank(b))[0, 1])


# ---------------------------------------------------------------------------------------
# The planner: cross-entropy search over held torques on the true physics


def cross_entropy(total_cost: Callable, mean: np.ndarray, rng: np.random.Generator,
                  u_max: float, std: float, std_floor: float, samples: int = 128,
                  iterations: int = 5, elite: int = 16, keep_best: bool = False) -> np.ndarray:
    """The plan of ``len(mean)`` torques in ``[−u_max, u_max]`` that ``total_cost`` (a
    ``samples × len(mean)`` array of plans to one cost each) ranks best, by the cross-entropy
    method from ``mean`` (the previous plan, shifted, always among the samples): ``std`` is the
    first spread, ``std_floor`` what is added to the elite's spread each round. The plan is
    the last elite's mean, or with ``keep_best`` the cheapest plan any round sampled: where
    the elite holds plans that swing either way, their mean swings neither."""
    std = np.full(len(mean), std)
    cheapest, lowest = None, np.inf
    for _ in range(iterations):
        u = np.clip(mean + std * rng.standard_normal((samples, len(mean))), -u_max, u_max)
        u[0] = np.clip(mean, -u_max, u_max)
        costs = total_cost(u)
        order = np.argsort(costs)
        if costs[order[0]] < lowest:
            cheapest, lowest = u[order[0]].copy(), costs[order[0]]
        best = u[order[:elite]]
        mean, std = best.mean(0), best.std(0) + std_floor
    return cheapest if keep_best else mean


def plan(model: Pendulum, cost: Callable, theta: float, omega: float, mean: np.ndarray,
         rng: np.random.Generator):
    """The plan of ``len(mean)`` torques minimising Σ c(θ_k) + 0.01 u_k² on ``model``, by the
    cross-entropy method from ``mean`` (the previous plan, shifted)."""

    def total_cost(u: np.ndarray) -> np.ndarray:
        th, om, total = np.full(len(u), theta), np.full(len(u), omega), np.zeros(len(u))
        for k in range(u.shape[1]):
            th, om = model.decide(th, om, u[:, k])
            total += cost(th) + 0.01 * u[:, k] ** 2
        return total

    return cross_entropy(total_cost, mean, rng, u_max=1.0, std=0.8, std_floor=0.05)


def episode_return(task: Task, cost: Callable, start_deg: float, seed: int,
                   horizon: int = HORIZON) -> float:
    """The task's return over one 1 000-step episode from rest at ``start_deg``, planned
    ``horizon`` decisions ahead."""
    model, rng = Pendulum(), np.random.default_rng(seed)
    task.place(np.radians(start_deg))
    mean, total = np.zeros(horizon), 0.0
    for _ in range(100):
        mean = plan(model, cost, *task.state, mean, rng)
        total += task.step(float(mean[0]))
        mean = np.append(mean[1:], 0.0)
    return total


def coverage(task: Task, run: Path) -> str:
    """Where a run's frames lie on the circle: each frame's angle read off as that of the
    nearest frame rendered at every degree (a frame shows the angle alone)."""
    frames = np.load(run / "dataset" / "frames.npy").reshape(-1, SIDE * SIDE).astype(np.float64)
    rendered = pixel_frames(task, [task.image_at(t) for t in np.radians(DEGREES)], False, 0.0)
    squared = (frames**2).sum(1)[:, None] + (rendered**2).sum(1)[None] - 2 * frames @ rendered.T
    angles = np.abs(DEGREES[np.argmin(squared, axis=1)])
    shares = ", ".join(f"{np.mean(angles < a):.1%} within {a}°" for a in (10, 30, 60, 90))
    return f"{run}: {len(frames)} frames; {shares} of upright"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("costs", nargs="*", help="true, pixels:SIGMA, rgb:SIGMA, geodesic:K, "
                        "or a p2t run folder or checkpoint of this task")
    parser.add_argument("--coverage", type=Path, action="append", default=[], metavar="RUN",
                        help="also say where a run's frames lie on the circle (repeatable)")
    parser.add_argument("--curves", action="store_true",
                        help="only the costs' agreement with the angle, no episodes")
    parser.add_argument("--horizon", type=int, default=HORIZON, metavar="K",
                        help=f"decisions the planner looks ahead (default {HORIZON})")
    args = parser.parse_args(argv)
    if args.horizon < 1:
        parser.error(f"--horizon must be at least 1, got {args.horizon}")
    for spec in args.costs:
        check_cost(spec)
    task = Task()
    for run in args.coverage:
        print(coverage(task, run))
    print("| cost | ρ with abs(θ) | c(30°) | c(90°) | c(150°) | c(180°) | returns from "
          + ", ".join(f"{s:.0f}°" for s in STARTS_DEG) + " |")
    print("|---|---|---|---|---|---|---|")
    for spec in args.costs:
        table = cost_table(task, spec)
        cost = lambda th, table=table: cost_at(table, th)
        values = " | ".join(f"{cost(np.radians(a)):.2f}" for a in (30, 90, 150, 180))
        returns = "–" if args.curves else ", ".join(
            f"{episode_return(task, cost, s, i, args.horizon):.0f}"
            for i, s in enumerate(STARTS_DEG))
        rho = rank_correlation(table, np.abs(DEGREES))
        print(f"| `{spec}` | {rho:+.2f} | {values} | {returns} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
