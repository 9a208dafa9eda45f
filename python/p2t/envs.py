"""p2t's own systems as Gymnasium environments, so that any agent can be compared on exactly
the tasks p2t learns: ``gymnasium.make("p2t/Pendulum-v0")``, ``"p2t/DoublePendulum-v0"``,
``"p2t/PendulumGravity-v0"`` and ``"p2t/CartPoleSwingup-v0"`` (registered when ``p2t`` is
imported).

Each is one of p2t's presets (design §2): uniform rods with joint friction, torques clamped
to ±6 N·m and held over each 0.2 s step, integrated with RK4; or the cart-pole as PILCO's
code runs it, a 0.5-m pole on a cart pushed by at most ±10 N held over each 0.1 s step, along a
rail of ±1 m between stops. An episode starts at rest, hanging down, and lasts 100 steps (20 s;
the cart-pole's 10 s), as p2t's own episodes.

- Observation: the camera frame, ``(side, side, 1)`` uint8 (40×40 for one link, 48×48 for
  two and for the cart-pole), the rods white on black, the cart grey; the true state is in
  ``info["state"]`` (angles from "down" and rates, then a cart's position and velocity) and
  ``info["link_angles"]`` (absolute angles), never in the observation.
- Action: the torques, ``Box(-6, 6, (links,), float32)``; the cart's force,
  ``Box(-10, 10, (1,), float32)``.
- Reward: for an arm minus the sum over links of the squared angle error to "up", in
  radians: 0 upright, −π² ≈ −9.87 per link hanging down. p2t itself scores the mean angle
  error over an episode's last 10 steps; success is below 10°. For the cart-pole minus the
  distance of the pole's tip to where it stands upright above the mark, in metres (−1.0
  hanging at rest); p2t scores its mean over the last 10 steps, success below 0.1 m.
- ``render_mode="rgb_array"``: the frame as ``(side, side, 3)`` uint8.
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium
import numpy as np
from gymnasium import spaces

from . import _p2t

EPISODE_STEPS = 100
"""Steps of an episode: p2t's own episode length (the paper's 100 time steps)."""

PRESETS: dict[str, str] = {
    "p2t/Pendulum-v0": "pendulum",
    "p2t/DoublePendulum-v0": "double-pendulum",
    "p2t/PendulumGravity-v0": "pendulum-gravity",
    "p2t/CartPoleSwingup-v0": "cartpole-swingup",
}
"""Gymnasium id → p2t preset."""


class PresetEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """A p2t preset as a Gymnasium environment (see the module's documentation)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, preset: str = "pendulum", render_mode: Optional[str] = None) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.system = _p2t.System(preset)
        self.render_mode = render_mode
        side = self.system.image_side
        u_max = np.asarray(self.system.u_max, dtype=np.float32)
        self.observation_space = spaces.Box(0, 255, (side, side, 1), dtype=np.uint8)
        self.action_space = spaces.Box(-u_max, u_max, dtype=np.float32)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.system.dt)}

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Back to rest, hanging down: p2t's tasks start there, so the seed changes nothing
        of the start (it seeds ``np_random``, as Gymnasium asks)."""
        super().reset(seed=seed)
        self.system.reset()
        return self._observation(), self._info()

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Holds ``action`` (clamped to the limits) for one period (0.2 s; the cart-pole's 0.1 s)."""
        torques = np.asarray(action, dtype=np.float64).reshape(-1)
        reward = self.system.step(torques.tolist())
        return self._observation(), float(reward), False, False, self._info()

    def render(self) -> Optional[np.ndarray]:
        """The camera frame in colour channels, for ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            return None
        frame = self.system.frame()
        return np.repeat(frame[:, :, None], 3, axis=2)

    def _observation(self) -> np.ndarray:
        return self.system.frame()[:, :, None]

    def _info(self) -> dict[str, Any]:
        return {"state": self.system.state(), "link_angles": self.system.link_angles()}


def register() -> None:
    """Registers p2t's environments with Gymnasium (done once, when ``p2t`` is imported)."""
    for env_id, preset in PRESETS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="p2t.envs:PresetEnv",
                kwargs={"preset": preset},
                max_episode_steps=EPISODE_STEPS,
            )
