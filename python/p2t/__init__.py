"""p2t — pixels to torques: learn a feedback controller from camera images alone.

The method of Assael, Wahlström, Schön & Deisenroth (2015): PCA on small grayscale frames, a
deep dynamical model trained jointly (encoder, decoder, latent predictor), and nonlinear
model predictive control in its feature space, improved trial by trial. All of it runs in
Rust; this package gives it to Python:

- :func:`learn`: learn any Gymnasium environment from its rendered frames
  (``python -m p2t learn --env Pendulum-v1`` from the command line), and
  :func:`learn_seeds` several seeds of it, with a figure over them (``--seeds 1..5``);
- p2t's own systems as Gymnasium environments, ``gymnasium.make("p2t/Pendulum-v0")`` and
  ``"p2t/DoublePendulum-v0"``, ``"p2t/PendulumGravity-v0"`` (see :mod:`p2t.envs`);
- the pieces for a loop of one's own: :class:`Model` (load a run's model, ``encode``,
  ``predict``, ``decode``), :class:`Controller` (``act(image) -> inputs``, frame by frame)
  and :func:`frame` (an image as the learner sees it).
"""

from ._p2t import Controller, Model, System, frame
from .envs import register as _register
from .known import KNOWN, pendulum_upright
from .learning import Run, Seeds, learn, learn_seeds

__all__ = [
    "KNOWN",
    "Controller",
    "Model",
    "Run",
    "Seeds",
    "System",
    "frame",
    "learn",
    "learn_seeds",
    "pendulum_upright",
]

_register()
