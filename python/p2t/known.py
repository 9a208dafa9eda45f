"""What p2t knows of well-known Gymnasium environments: how they are made, how long a decision
is held, what the goal looks like, and what return counts as success.

An environment not listed here is learned all the same; its caller passes ``frame_skip`` and
``target`` to :func:`p2t.learn` (and ``success_at`` if it has a success threshold). A
dm_control task (through Shimmy, ``pip install "./python[dmc]"``) gets its goal frame from
:func:`dm_control_pose`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Optional, Sequence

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


def dm_control_pose(qpos: Mapping[str, float]) -> "TargetFunction":
    """The goal of a dm_control task (made through Shimmy) as a pose: the named joints at the
    given positions (radians or metres), every joint at rest, the rest as a reset leaves it.

    ``p2t.learn(env, target=p2t.dm_control_pose({"hinge": 0.0}), frame_skip=10)`` learns the
    pendulum swing-up toward its pole upright; the joint names are those of the task's model
    (``env.unwrapped._env.physics.named.data.qpos``).
    """

    def target(env: gymnasium.Env) -> np.ndarray:
        env.reset(seed=0)
        try:
            physics = env.unwrapped._env.physics  # type: ignore[attr-defined]
        except AttributeError:
            raise ValueError(
                "dm_control_pose needs a dm_control task made through Shimmy "
                "(gymnasium.make('dm_control/…', render_mode='rgb_array'))"
            ) from None
        names = list(physics.named.data.qpos.axes.row.names)
        unknown = [name for name in qpos if name not in names]
        if unknown:
            raise ValueError(f"no joint {unknown[0]!r} in this task; its joints: {names}")
        with physics.reset_context():
            physics.data.qvel[:] = 0.0
            for name, value in qpos.items():
                physics.named.data.qpos[name] = value
        frame = env.render()
        if not isinstance(frame, np.ndarray):
            raise ValueError("the task must be made with render_mode='rgb_array'")
        return frame

    return target


@dataclass(frozen=True)
class Known:
    """What describes one environment id: how long a decision is held, its goal, what return
    counts as success. Every environment, listed or not, is learned with the same settings,
    the general learner's (``LearnConfig::for_system``)."""

    frame_skip: int
    """Environment steps per decision, so that a decision lasts about 0.2 s, the method's
    control period (the paper's pendulum)."""
    target: TargetFunction
    """The goal's frame."""
    success_at: Optional[float]
    """Mean evaluation return that counts as success, if any."""
    frame_blur: float = 0.0
    """Pixels (σ) by which this camera's frames are blurred before PCA (the system's
    ``frame_blur`` in a run's ``config.toml``),
    for a camera whose moving parts are 1–2 pixels wide: unblurred, frames of such parts at
    poses that do not overlap are all about equally far apart, and the learned cost does
    not lead to the goal. Not learned: the blur that dm_control's pole needs costs
    Pendulum-v1 its swing-up (docs/results.md, "The general learner")."""
    also_at: Sequence[float] = ()
    """Further returns drawn as dashed lines in the figure of several seeds
    (``returns.png``), beside the success line."""


DM_CONTROL_MAKE: Mapping[str, Any] = {
    "render_kwargs": {"width": 64, "height": 64, "camera_id": 0},
    "max_episode_steps": 1000,
}
"""How p2t makes every dm_control task: 64×64 frames from its first camera (MuJoCo's software
renderer takes about 30 ms a frame at that size), and its 1 000-step episodes as a time limit
Gymnasium knows, so that p2t's episodes are whole ones (Shimmy sets none; the task ends
itself)."""

KNOWN: dict[str, Known] = {
    # 0.05 s steps, so 4 per 0.2 s decision; 200 steps (50 decisions) per episode. It names no
    # reward_threshold of its own; p2t counts a mean return of -200 or more as success, and
    # draws -250, the looser bar, in the figure of several seeds.
    "Pendulum-v1": Known(
        frame_skip=4,
        target=pendulum_upright,
        success_at=-200.0,
        also_at=(-250.0,),
    ),
    # 0.02 s steps, so 10 per decision; 1 000 steps (100 decisions) per episode; a reward of 1
    # per step within 8° of upright. 700 is the bar p2t sets itself; MR.Q's median seed first
    # reaches it at 75 000 steps.
    "dm_control/pendulum-swingup-v0": Known(
        frame_skip=10,
        target=dm_control_pose({"hinge": 0.0}),
        success_at=700.0,
        frame_blur=16.0,
        also_at=(500.0,),
    ),
}


def known(env_id: Optional[str]) -> Optional[Known]:
    """p2t's defaults for ``env_id``, if it is a well-known environment."""
    return KNOWN.get(env_id) if env_id is not None else None


def make(env_id: str, **kwargs: Any) -> gymnasium.Env:
    """``gymnasium.make(env_id, render_mode="rgb_array")`` as p2t learns it; ``kwargs`` go to
    ``gymnasium.make`` too. A ``dm_control/…`` task is made through Shimmy, whose environments
    are registered first, with :data:`DM_CONTROL_MAKE` (``kwargs`` win) and MuJoCo rendering
    headless (``MUJOCO_GL=egl`` unless set)."""
    if env_id.startswith("dm_control/"):
        os.environ.setdefault("MUJOCO_GL", "egl")
        try:
            import shimmy
        except ImportError:
            raise ValueError(
                f"{env_id} needs dm_control through Shimmy: pip install \"./python[dmc]\" "
                "(from the repository's root)"
            ) from None
        gymnasium.register_envs(shimmy)
        kwargs = {**DM_CONTROL_MAKE, **kwargs}
    return gymnasium.make(env_id, render_mode="rgb_array", **kwargs)
