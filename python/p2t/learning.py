"""Learning a Gymnasium environment from its frames: :func:`learn`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional, Sequence, Union

import gymnasium
import numpy as np

from . import _p2t
from .known import known, make

Target = Union[np.ndarray, Callable[[gymnasium.Env], np.ndarray]]
"""The goal: an image as ``env.render()`` returns it, or a function that puts the environment
into its goal state and returns its frame."""


@dataclass(frozen=True)
class Run:
    """A finished (or continued) run: where it is and what it scored."""

    out: Path
    """The run folder: ``config.toml``, ``trials.csv``, ``summary.json``, figures,
    checkpoints."""
    summary: dict[str, Any]
    """``summary.json``: per trial its score (the mean evaluation return), frames and
    environment steps; the first success; wall time."""
    table: str
    """The table the command line prints: one line per trial."""

    def __str__(self) -> str:
        return self.table


def learn(
    env: Union[gymnasium.Env, str, None] = None,
    *,
    out: Union[str, Path, None] = None,
    seed: Optional[int] = None,
    trials: Optional[int] = None,
    frame_skip: Optional[int] = None,
    target: Optional[Target] = None,
    dt: Optional[float] = None,
    success_at: Optional[float] = None,
    frame_blur: Optional[float] = None,
    overrides: Sequence[str] = (),
    quiet: bool = False,
    label: Optional[str] = None,
    dry_run: bool = False,
) -> Union[Run, str]:
    """Learns a feedback controller for ``env`` from its rendered frames alone.

    The loop of p2t (design §7): a trial of random inputs, then ``trials`` controlled trials,
    each fitting PCA and the deep dynamical model to all frames so far, scoring the model's
    greedy NMPC by the environment's mean return over 10 evaluation episodes from the
    environment's own random starts, and adding ε-greedy episodes to the data. Episodes start
    with ``env.reset(seed=…)``, the seeds drawn from the run's ``seed``: the same call gives
    the same numbers. Everything lands in ``out``; calling again with the same arguments and
    ``out`` continues the run (with a larger ``trials``, extends it).

    Args:
        env: a Gymnasium environment made with ``render_mode="rgb_array"`` and a continuous,
            symmetric ``Box`` action space, or its id (made here by :func:`p2t.make`).
            ``None`` continues the run in ``out``, recreating its environment from the id it
            records.
        out: the run folder (new or empty, or a run to continue); default
            ``runs/<env>-seed<seed>-<time>``.
        seed: seed of every random stream of the run (default 1). It beats a ``seed=``
            override, as every explicit argument beats the overrides, which beat the
            defaults: the one precedence of the command line, Python and studies.
        trials: controlled trials after the random one (default 10).
        frame_skip: environment steps each decision is held for; only decision frames are
            rendered (default: p2t's for a well-known environment, :mod:`p2t.known`, e.g. 4
            for Pendulum-v1, whose steps are 0.05 s; else 1).
        target: the goal's image, or a function that puts the environment into the goal and
            returns its frame (default: p2t's own for well-known environments, see
            :mod:`p2t.known`; for any other, none: p2t then steers by the reward its model
            learns to predict, ``nmpc.cost`` in ``config.toml``).
        dt: seconds per environment step, if the environment does not say (``unwrapped.dt``).
        success_at: mean return that counts as success (default: p2t's for well-known
            environments, else none).
        frame_blur: pixels by which the camera's frames are blurred before PCA, for a camera
            whose moving parts are 1–2 pixels wide (default: p2t's for a well-known
            environment, e.g. 16 for dm_control's pendulum, else 0); the system's
            ``frame_blur`` in ``config.toml``.
        overrides: ``"key=value"`` settings of the run's configuration, as ``--set`` of the
            command line, e.g. ``"train.max_steps=5000"``, ``"system.image_side=32"``,
            over the general learner's defaults, the same for every environment (a run's
            ``config.toml`` shows them all).
        quiet: no progress on standard error.
        label: what progress lines call the run (default ``seed N``).
        dry_run: check every argument as a run would, write nothing, and return the
            configuration the run would have, as its ``config.toml`` text (a study checks its
            settings so before any run starts).

    Returns:
        The run: its folder, ``summary.json`` and table (for a dry run, its configuration).

    Raises:
        TypeError: a discrete (or otherwise non-``Box``) action space.
        ValueError: no ``rgb_array`` rendering, an asymmetric action space, a target image of
            another shape than the frames, episodes longer than the time limit, a bad
            override, or an ``out`` holding another run. Nothing is written to ``out`` then.
        KeyboardInterrupt: Ctrl-C; the run keeps its completed trials and continues when
            called again.
    """
    if env is None:
        return _continue(out, trials=trials, target=target, quiet=quiet)
    if isinstance(env, str):
        env = make(env)
    env_id = env.spec.id if env.spec is not None else None
    defaults = known(env_id)
    if frame_skip is None:
        frame_skip = defaults.frame_skip if defaults else 1
    if success_at is None and defaults is not None:
        success_at = defaults.success_at
    if frame_blur is None:
        frame_blur = defaults.frame_blur if defaults else 0.0
    result = _p2t.learn(
        env,
        out=None if out is None else str(out),
        target=_target(target, env_id),
        frame_skip=frame_skip,
        seed=seed,
        trials=trials,
        dt=dt,
        success_at=success_at,
        frame_blur=frame_blur,
        overrides=list(overrides),
        quiet=quiet,
        label=label,
        dry_run=dry_run,
    )
    if isinstance(result, str):
        return result
    summary, table, folder = result
    return Run(out=Path(folder), summary=summary, table=table)


def parse_seeds(text: str) -> list[int]:
    """A seed list as a person writes it: ``1..5`` (inclusive), ``1..=5`` or ``1,4,7``."""
    return list(_p2t.parse_seeds(text))


@dataclass(frozen=True)
class Seeds:
    """Several seeds of one configuration: each run in ``out/seed-N``, and the report over
    them in ``out``."""

    out: Path
    """The parent folder: ``aggregate.json``, ``learning_curves.png``, ``returns.png`` and a
    ``seed-N`` run folder per seed."""
    runs: list[Run]
    """The runs, in the order of the seeds."""
    aggregate: dict[str, Any]
    """``aggregate.json``: per trial the median and quartiles of the score across seeds and
    the success rate; per seed its first success, final score and wall time."""


def learn_seeds(
    env: Union[str, Callable[[], gymnasium.Env]],
    *,
    seeds: Sequence[int],
    out: Union[str, Path, None] = None,
    trials: Optional[int] = None,
    frame_skip: Optional[int] = None,
    target: Optional[Target] = None,
    dt: Optional[float] = None,
    success_at: Optional[float] = None,
    frame_blur: Optional[float] = None,
    overrides: Sequence[str] = (),
    quiet: bool = False,
) -> Seeds:
    """:func:`learn` for each of ``seeds``, one after another, into ``out/seed-N``, then the
    report over them in ``out``: ``aggregate.json``, ``learning_curves.png`` (score per trial)
    and ``returns.png`` (each seed's return against the environment steps of experience, with
    the success line and, for a well-known environment, its further lines, see
    :mod:`p2t.known`).

    A seed whose folder already holds its run (the same arguments) is continued, not
    started again, and left as it is once it has ``trials`` trials: seeds run elsewhere with
    the same arguments, e.g. side by side as ``--seed N --out OUT/seed-N``, join the report
    as they are; a folder holding a run of another configuration is an error.

    Args:
        env: an environment id, or a function that makes a fresh environment (one per seed).
        seeds: the seeds, e.g. ``range(1, 6)``.
        out: the parent folder (default ``runs/<env>-seeds<first>-<last>-<time>``).
        The others: as :func:`learn`.
    """
    seeds = list(seeds)
    if not seeds:
        raise ValueError("no seeds to run")
    env_id_given = env if isinstance(env, str) else None
    fresh = (lambda: make(env_id_given)) if env_id_given is not None else env
    first_env = fresh()
    env_id = first_env.spec.id if first_env.spec is not None else None
    if out is None:
        out = _p2t.default_out(env_id or type(first_env.unwrapped).__name__, seeds)
    out = Path(out)
    runs = []
    for i, seed in enumerate(seeds):
        runs.append(
            learn(
                first_env if i == 0 else fresh(),
                out=out / f"seed-{seed}",
                seed=seed,
                trials=trials,
                frame_skip=frame_skip,
                target=target,
                dt=dt,
                success_at=success_at,
                frame_blur=frame_blur,
                overrides=overrides,
                quiet=quiet,
            )
        )
    defaults = known(env_id)
    lines = list(defaults.also_at) if defaults is not None else []
    aggregate = _p2t.write_seeds_report(str(out), [str(r.out) for r in runs], lines=lines)
    return Seeds(out=out, runs=runs, aggregate=aggregate)


def _continue(
    out: Union[str, Path, None],
    *,
    trials: Optional[int],
    target: Optional[Target],
    quiet: bool,
) -> Run:
    """Continues the run in ``out`` with the configuration it was started with, its
    environment made again from the id it records."""
    if out is None:
        raise ValueError("pass an environment, or the out folder of a run to continue")
    env, env_id = recreate(Path(out))
    summary, table = _p2t.resume(
        env, out=str(out), target=_target(target, env_id), trials=trials, quiet=quiet
    )
    return Run(out=Path(out), summary=summary, table=table)


def _target(target: Optional[Target], env_id: Optional[str]) -> Optional[Target]:
    """The goal: the caller's, else p2t's own for a well-known environment, else none (the
    reward alone steers)."""
    if target is not None:
        return target
    defaults = known(env_id)
    return None if defaults is None else defaults.target


def recreate(out: Path) -> tuple[gymnasium.Env, str]:
    """The environment of the run in ``out``, made again from the id its configuration
    records."""
    system = _p2t.saved_system(str(out))
    if system is None:
        raise ValueError(f"{out} holds no run (no config.toml) to continue")
    params = system.get("params", {})
    if system.get("maker") != _p2t.GYMNASIUM_MAKER or "id" not in params:
        raise ValueError(
            f"the run in {out} is of {system.get('name')!r}, made by {system.get('maker')!r}: "
            "only runs of registered Gymnasium environments can be recreated from their id; "
            "pass the environment itself"
        )
    kwargs = dict(params.get("kwargs", {}))
    unrecorded = kwargs.pop("_unrecorded", [])
    if unrecorded:
        raise ValueError(
            f"{params['id']} was made with keyword arguments that a run cannot record "
            f"({', '.join(unrecorded)}): pass the environment itself to continue the run"
        )
    return make(params["id"], **kwargs), params["id"]
