"""What p2t knows of well-known Gymnasium environments: how long a decision is held, what the
goal looks like, and what return counts as success.

An environment not listed here is learned all the same; its caller passes ``frame_skip`` and
``target`` to :func:`p2t.learn` (and ``success_at`` if it has a success threshold).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import gymnasium
import numpy as np

TargetFunction = Callable[[gymnasium.Env], np.ndarray]
"""Puts an environment into its goal state and returns its frame, as ``env.render()`` does."""


def pendulum_upright(env: gymnasium.Env) -> np.ndarray:
    """The frame of Pendulum-v1 at its goal: upright (angle 0), at rest, no torque drawn.

    Pendulum-v1 measures its angle from "up", so the state ``[0, 0]`` is the goal; its frames
    draw the last torque as an arrow, which the goal has none of.
    """
    env.reset(seed=0)
    pendulum = env.unwrapped
    pendulum.state = np.array([0.0, 0.0])  # type: ignore[attr-defined]
    pendulum.last_u = None  # type: ignore[attr-defined]
    frame = env.render()
    if not isinstance(frame, np.ndarray):
        raise ValueError("Pendulum-v1 must be made with render_mode='rgb_array'")
    return frame


@dataclass(frozen=True)
class Known:
    """p2t's defaults for one environment id."""

    frame_skip: int
    """Environment steps per decision, so that a decision lasts about 0.2 s, the method's
    control period (the paper's pendulum)."""
    target: TargetFunction
    """The goal's frame."""
    success_at: Optional[float]
    """Mean evaluation return that counts as success, if any."""
    overrides: Sequence[str] = ()
    """Settings of the run's configuration (``"key=value"``, as ``--set``) that this
    environment is learned with; the caller's own overrides come after them, so win."""
    also_at: Sequence[float] = ()
    """Further returns drawn as dashed lines in the figure of several seeds
    (``returns.png``), beside the success line."""


PENDULUM_V1_OVERRIDES: tuple[str, ...] = (
    "explore_hold=5",
    "pca_include_target=true",
    "nmpc.horizon=6",
    "nmpc.multi_start=true",
    "train.lr=0.001",
    "train.max_steps=10000",
    "train.init_probe_steps=1000",
    "model_choice=better-episodes",
)
"""How p2t learns Pendulum-v1 (README, "Learn a Gymnasium environment from its pixels").

The learner of p2t's own under-actuated swing-up (``pendulum-swingup``: ±2 N·m against 4.9
N·m of peak gravity torque, as here ±2 against 5) — random torques held for 5 decisions, the
target frame in the PCA, the paper's step size for 10 000 steps after probes of 1 000 — with a
shorter plan still, 6 decisions (1.2 s) instead of 8, solved from three starts (the last plan
and both constant full torques). Measured over 10 trials, the score being the mean return of
10 evaluation episodes: the paper's learner (K = 15, 4 000 steps, no held torques) reached
-898 at best on seed 1, and the swing-up's (K = 8, one start) -236 once on seed 1 and -453 on
seed 2; that seed-1 run's last model, replayed on 10 other starts, scored -571 at K = 8 and
-205 at K = 6. With K = 6 and one start, seeds 1-5 came above -250 at 4 000-10 000 steps;
with three starts at 3 000-8 000, and nearer it afterwards (mean return of trials 3-10, seeds
1-5: -299, -317, -322, -283, -372 against -362, -513, -421, -492, -466). Each trial then
keeps the previous model where its data episodes ended nearer the goal's frame
(``model_choice=better-episodes``): every seed above -200 (at 3 000-8 000 steps, against four
seeds), trials 3-10 at -289, -253, -239, -248, -277 and finals -205, -193, -251, -146, -354
(against -571, -227, -261, -146, -513); ``better-prediction`` never kept the previous model
here (``studies/pendulum_v1_model_choice.toml``)."""

KNOWN: dict[str, Known] = {
    # 0.05 s steps, so 4 per 0.2 s decision; 200 steps (50 decisions) per episode. It names no
    # reward_threshold of its own; p2t counts a mean return of -200 or more as success, and
    # draws -250, the looser bar, in the figure of several seeds.
    "Pendulum-v1": Known(
        frame_skip=4,
        target=pendulum_upright,
        success_at=-200.0,
        overrides=PENDULUM_V1_OVERRIDES,
        also_at=(-250.0,),
    ),
}


def known(env_id: Optional[str]) -> Optional[Known]:
    """p2t's defaults for ``env_id``, if it is a well-known environment."""
    return KNOWN.get(env_id) if env_id is not None else None
