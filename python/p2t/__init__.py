"""p2t — pixels to torques: learn a feedback controller from camera images alone.

The method of Assael, Wahlström, Schön & Deisenroth (2015): PCA on small grayscale frames, a
deep dynamical model trained jointly (encoder, decoder, latent predictor), and nonlinear
model predictive control in its feature space, improved trial by trial. All of it runs in
Rust; this package gives it to Python:

- :func:`learn`: learn any Gymnasium environment from its rendered frames
  (``python -m p2t learn --env Pendulum-v1`` from the command line), and
  :func:`learn_seeds` several seeds of it, with a figure over them (``--seeds 1..5``);
- :func:`study`: a grid of settings × seeds, on this machine's cores or on a Ray cluster,
  as one table (``python -m p2t study STUDY.toml --out DIR [--ray ADDRESS]``);
- p2t's own systems as Gymnasium environments, ``gymnasium.make("p2t/Pendulum-v0")`` and
  ``"p2t/DoublePendulum-v0"``, ``"p2t/PendulumGravity-v0"``, ``"p2t/CartPoleSwingup-v0"``
  (see :mod:`p2t.envs`);
- :func:`make`: a well-known environment as p2t makes it (dm_control's tasks through
  Shimmy, ``pip install "./python[dmc]"``), and :func:`dm_control_pose`, any dm_control task's
  goal frame from a pose;
- the pieces for a loop of one's own: :class:`Model` (load a run's model, ``encode``,
  ``predict``, ``decode``), :class:`Controller` (``act(image) -> inputs``, frame by frame)
  and :func:`frame` (an image as the learner sees it).
"""

import os as _os

# Gymnasium's classic-control environments render through pygame, whose SDL looks for a
# display and, on a headless machine, prints "XDG_RUNTIME_DIR is invalid" once per process.
# Frames for rgb_array rendering are drawn off screen either way.
if not (_os.environ.get("DISPLAY") or _os.environ.get("WAYLAND_DISPLAY")):
    _os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
# SDL also takes SIGTERM (to queue a quit event nobody reads here), so `kill` would not stop a
# run; without its handlers the signal keeps its default action. Ctrl-C stays Python's.
_os.environ.setdefault("SDL_NO_SIGNAL_HANDLERS", "1")

from ._p2t import Controller, Model, System, frame  # noqa: E402
from .envs import register as _register  # noqa: E402
from .known import KNOWN, dm_control_pose, make, pendulum_upright  # noqa: E402
from .learning import Run, Seeds, learn, learn_seeds  # noqa: E402
from .studying import StudyResult, study  # noqa: E402

__all__ = [
    "KNOWN",
    "Controller",
    "Model",
    "Run",
    "Seeds",
    "StudyResult",
    "System",
    "dm_control_pose",
    "frame",
    "learn",
    "learn_seeds",
    "make",
    "pendulum_upright",
    "study",
]

_register()
