"""The comparison's environments and agents: what ``peers.py`` runs and ``report.py`` reports."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Optional

EVAL_EPISODES = 10
EVAL_SEED = 1000
"""Evaluation episode i starts from ``reset(seed=EVAL_SEED + i)``, for every agent and seed."""

AGENTS = ("p2t", "sac-state", "sac-pixels")
FRAME_STACK = 3
"""Frames the pixel agent sees at once, so that it can read motion from them."""


@dataclass(frozen=True)
class Bench:
    """One environment of the comparison: how it is made, decided on and scored."""

    env_id: str
    budget: int
    """Environment steps of experience per agent and seed."""
    eval_every: int
    """Environment steps between evaluations. p2t's newest model is evaluated at the first
    trial whose steps (counted whole) reach each multiple of it, at the steps it rests on."""
    threshold: float
    """Mean return that counts as solved, for "steps to threshold"."""
    also_at: tuple[float, ...] = ()
    """Looser bars the report counts the steps to as well."""
    side: int = 40
    """Side of the gray frames p2t and pixel SAC read (p2t's conversion)."""
    p2t_overrides: tuple[str, ...] = ()
    """Settings p2t is run with beyond its own for the environment."""
    sac: dict[str, Any] = field(default_factory=dict)
    """SAC's hyperparameters (the RL Zoo's where it has them)."""
    pixel_budget: Optional[int] = None
    """A smaller budget for pixel SAC, where its cost demands one."""
    eval_episodes: int = EVAL_EPISODES
    seeds: tuple[int, ...] = (1, 2, 3, 4, 5)
    """The seeds ``run`` runs unless ``--seeds`` says otherwise."""
    decision_steps: Optional[int] = None
    """Environment steps per decision for an environment ``p2t.KNOWN`` does not describe, as a
    new user passes ``frame_skip`` to ``p2t.learn``."""
    goal_pose: Optional[Mapping[str, float]] = None
    """The goal of a dm_control task ``p2t.KNOWN`` does not describe, as a new user poses it
    (``p2t.dm_control_pose``): joint positions, at rest."""

    @property
    def frame_skip(self) -> int:
        """Environment steps per decision of p2t and the pixel agent, 0.2-s decisions: p2t's
        own for the environment (``p2t.KNOWN``), else ``decision_steps``."""
        if self.decision_steps is not None:
            return self.decision_steps
        import p2t

        return p2t.KNOWN[self.env_id].frame_skip

    def budget_of(self, agent: str) -> int:
        if agent == "sac-pixels" and self.pixel_budget is not None:
            return self.pixel_budget
        return self.budget

    @property
    def slug(self) -> str:
        return self.env_id.replace("/", "-")


# p2t learns each with its general learner, as it learns any Gymnasium environment (p2t.KNOWN
# describes the first two: frame skip, goal, dm_control's blur; the cart-pole gets its goal pose
# and 0.2-s decisions, as a new user passes them, and nothing else). The zoo's SAC for
# Pendulum-v1: 20 000 steps, learning rate 1e-3; it has none for dm_control, where SAC keeps
# SB3's defaults. dm_control's budget is the published tables' 100 000 steps (100 episodes).
BENCHES = {
    "Pendulum-v1": Bench(
        env_id="Pendulum-v1",
        budget=20_000,
        eval_every=1_000,
        threshold=-200.0,
        also_at=(-250.0,),
        pixel_budget=10_000,
        sac={"learning_rate": 1e-3},
    ),
    "dm_control/pendulum-swingup-v0": Bench(
        env_id="dm_control/pendulum-swingup-v0",
        budget=100_000,
        eval_every=10_000,
        threshold=700.0,
        also_at=(500.0,),
        seeds=(1, 2, 3),
    ),
    # 0.01-s steps, so 20 per decision; the score is up to 1 a step for the pole up and the
    # cart centred, smoothly (dm_control's cart-pole pays within a band, not only at the top).
    "dm_control/cartpole-swingup-v0": Bench(
        env_id="dm_control/cartpole-swingup-v0",
        budget=100_000,
        eval_every=10_000,
        threshold=700.0,
        also_at=(500.0,),
        seeds=(1, 2, 3),
        decision_steps=20,
        goal_pose={"slider": 0.0, "hinge_1": 0.0},
    ),
}


def quick(bench: Bench) -> Bench:
    """A minutes-long version: two evaluations of two episodes, short training and small
    batches (a smoke test of the harness, not a measurement)."""
    return replace(
        bench,
        budget=2 * bench.eval_every,
        pixel_budget=None,
        eval_episodes=2,
        seeds=(1,),
        sac={**bench.sac, "batch_size": 32},
        p2t_overrides=(
            *bench.p2t_overrides,
            "train.max_steps=300",
            "train.init_probe_steps=50",
        ),
    )
