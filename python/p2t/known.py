"""What p2t knows of well-known Gymnasium environments: how long a decision is held, what the
goal looks like, and what return counts as success.

An environment not listed here is learned all the same; its caller passes ``frame_skip`` and
``target`` to :func:`p2t.learn` (and ``success_at`` if it has a success threshold).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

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


KNOWN: dict[str, Known] = {
    # 0.05 s steps, so 4 per 0.2 s decision; 200 steps (50 decisions) per episode. It names no
    # reward_threshold of its own; p2t counts a mean return of -200 or more as success.
    "Pendulum-v1": Known(frame_skip=4, target=pendulum_upright, success_at=-200.0),
}


def known(env_id: Optional[str]) -> Optional[Known]:
    """p2t's defaults for ``env_id``, if it is a well-known environment."""
    return KNOWN.get(env_id) if env_id is not None else None
