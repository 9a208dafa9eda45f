"""``python -m p2t``: the command line of the Python package."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Optional, Sequence

from . import _p2t
from .known import KNOWN

if TYPE_CHECKING:
    from .learning import Run

DESCRIPTION = """\
Learn a feedback controller for a Gymnasium environment from its rendered frames alone:
a random trial, then controlled trials, each retraining p2t's deep dynamical model on all
frames so far and scoring its NMPC by the mean return of evaluation episodes from the
environment's random starts. The run folder gets config.toml, trials.csv (with the
environment steps of experience), summary.json, figures and checkpoints."""

EPILOG = f"""\
environments p2t knows the goal of: {", ".join(sorted(KNOWN))}; any other Gymnasium
environment is learned from its reward alone (to give it a goal frame as well, use the
Python function p2t.learn(env, target=...)).

examples:
  python -m p2t learn --env Pendulum-v1 --seed 1 --trials 3 --out runs/pendulum-v1
  python -m p2t learn --resume runs/pendulum-v1 --trials 5
  python -m p2t learn --env Pendulum-v1 --seeds 1..5 --out runs/pendulum-v1-seeds
  python -m p2t learn --env Pendulum-v1 --set train.max_steps=5000 --set nmpc.horizon=20"""


def parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m p2t``."""
    top = argparse.ArgumentParser(
        prog="python -m p2t",
        description="p2t, pixels to torques: learn a feedback controller from rendered frames "
        "alone (learn), and compare settings over many seeds (study).",
    )
    commands = top.add_subparsers(dest="command", required=True, metavar="COMMAND")
    learn = commands.add_parser(
        "learn",
        help="learn an environment from its frames",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    learn.add_argument("--env", metavar="ID", help="Gymnasium environment id, e.g. Pendulum-v1")
    learn.add_argument(
        "--seed", type=int, help="seed of every random stream of the run (default 1)"
    )
    learn.add_argument(
        "--seeds",
        metavar="A..B",
        help="run each of these seeds (1..5 or 1,3,5) into OUT/seed-N, one after another, "
        "then write aggregate.json, learning_curves.png and returns.png (return against "
        "environment steps, a curve per seed) in OUT; a seed whose folder holds its run "
        "already is continued, not repeated",
    )
    learn.add_argument(
        "--trials", type=int, help="controlled trials after the random one (default 10)"
    )
    learn.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="run folder (new or empty; the same arguments on it again continue the run); "
        "default runs/<env>-seed<N>-<time>",
    )
    learn.add_argument(
        "--frame-skip",
        type=int,
        metavar="N",
        help="environment steps each decision is held for (default 4 for Pendulum-v1, else 1)",
    )
    learn.add_argument(
        "--success-at",
        type=float,
        metavar="RETURN",
        help="mean evaluation return that counts as success (default -200 for Pendulum-v1)",
    )
    learn.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one configuration value, e.g. --set train.max_steps=5000 or "
        "--set test_episodes=5 (keys as in a run's config.toml; repeatable)",
    )
    learn.add_argument(
        "--resume",
        type=Path,
        metavar="DIR",
        help="continue the run in DIR with its own configuration (with --trials, up to that "
        "many trials)",
    )
    learn.add_argument("--quiet", action="store_true", help="no progress on standard error")
    add_study(commands)
    return top


STUDY_DESCRIPTION = """\
Run a study: every named setting (and grid combination) of configuration overrides, over
every seed, each run an ordinary run folder OUT/<setting>/seed-<N>, then one report:
study.csv (one row per setting × seed), summary.md (one row per setting) and study.png.
Running it again skips finished runs and continues unfinished ones."""

STUDY_EPILOG = """\
a study file:
  description = "Does the previous torque help the predictor?"
  env = "pendulum"                # a p2t preset; or gymnasium = "Pendulum-v1"
  seeds = "1..5"                  # or "1,4,7", or [1, 4, 7]
  trials = 3                      # controlled trials per run (default: the base's)
  set = ["train.max_steps=3000"]  # overrides of every run (optional)
  [[setting]]
  name = "previous-torque"
  [[setting]]
  name = "paper"
  set = ["ddm.previous_torque=false"]
  [grid]                          # optional: every value crossed with every setting
  "nmpc.horizon" = [8, 15]

examples:
  python -m p2t study studies/previous_torque.toml --out runs/previous-torque
  python -m p2t study STUDY.toml --out /shared/study --ray auto       # on a Ray cluster node
  python -m p2t study STUDY.toml --out /shared/study --ray 10.0.0.5:6379"""


def add_study(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """``python -m p2t study``."""
    study = commands.add_parser(
        "study",
        help="run a grid of settings × seeds, locally or on Ray, as one table",
        description=STUDY_DESCRIPTION,
        epilog=STUDY_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    study.add_argument("study", type=Path, metavar="STUDY.toml", help="the study file")
    study.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="the study folder (new or empty, or this study's, to continue it); with --ray on "
        "storage every node shares",
    )
    study.add_argument(
        "--ray",
        nargs="?",
        const=True,
        default=None,
        metavar="ADDRESS",
        help="run each run as a Ray task: alone, ray.init()'s defaults; with ADDRESS a running "
        "cluster ('auto' on one of its nodes, or HEAD_IP:6379)",
    )
    study.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="runs at a time on this machine (default: its cores; not with --ray)",
    )
    study.add_argument("--quiet", action="store_true", help="no progress on standard error")


def run_study(args: argparse.Namespace) -> int:
    """``python -m p2t study``."""
    from .studying import study

    if args.ray is not None and args.workers is not None:
        print("error: --workers is for this machine; Ray schedules the runs itself",
              file=sys.stderr)
        return 2
    result = study(args.study, args.out, ray=args.ray, workers=args.workers, quiet=args.quiet)
    if args.quiet:
        print(result.summary)
    if result.failures:
        for setting, seed, error in result.failures:
            print(f"{setting} seed {seed} failed: {error}", file=sys.stderr)
        print(f"error: {len(result.failures)} runs failed; run the same command again to retry "
              "them", file=sys.stderr)
        return 1
    return 0


def run_learn(args: argparse.Namespace) -> int:
    """``python -m p2t learn``."""
    from .learning import learn

    if args.resume is not None:
        given = [
            flag
            for flag, value in [
                ("--env", args.env),
                ("--seed", args.seed),
                ("--seeds", args.seeds),
                ("--out", args.out),
                ("--frame-skip", args.frame_skip),
                ("--success-at", args.success_at),
            ]
            if value is not None
        ] + (["--set"] if args.overrides else [])
        if given:
            print(f"error: --resume takes the run's own settings; drop {', '.join(given)}",
                  file=sys.stderr)
            return 2
        run = learn(None, out=args.resume, trials=args.trials, quiet=args.quiet)
    elif args.seeds is not None:
        if args.env is None:
            print("error: pass --env ID", file=sys.stderr)
            return 2
        if args.seed is not None:
            print("error: pass --seed or --seeds, not both", file=sys.stderr)
            return 2
        return run_seeds(args)
    else:
        if args.env is None:
            print("error: pass --env ID (or --resume DIR)", file=sys.stderr)
            return 2
        run = learn(
            args.env,
            out=args.out,
            seed=args.seed,
            trials=args.trials,
            frame_skip=args.frame_skip,
            success_at=args.success_at,
            overrides=args.overrides,
            quiet=args.quiet,
        )
    print(f"{run.table}; results in {run.out}")
    return 0


def run_seeds(args: argparse.Namespace) -> int:
    """``python -m p2t learn --seeds A..B``: each seed in turn, then the report over them,
    and a table per seed: the environment steps to the first trial at or above each line of
    the figure, and the final return."""
    from .learning import learn_seeds, parse_seeds

    seeds = learn_seeds(
        args.env,
        seeds=parse_seeds(args.seeds),
        out=args.out,
        trials=args.trials,
        frame_skip=args.frame_skip,
        success_at=args.success_at,
        overrides=args.overrides,
        quiet=args.quiet,
    )
    for line in seed_table(seeds.runs, also_at=_also_at(args.env)):
        print(line)
    print(f"figure in {seeds.out / 'returns.png'}; aggregate in {seeds.out / 'aggregate.json'}")
    return 0


def _also_at(env_id: str) -> list[float]:
    defaults = KNOWN.get(env_id)
    return list(defaults.also_at) if defaults is not None else []


def seed_table(runs: Sequence["Run"], also_at: Sequence[float] = ()) -> list[str]:
    """Lines of the table ``p2t learn --seeds`` prints, one per run: the first successful
    trial, the environment steps behind it and, for returns, behind the first trial reaching
    each of ``also_at``; the final score; wall time."""
    return _p2t.seed_table([str(r.out) for r in runs], also_at=[float(x) for x in also_at]).splitlines()


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Runs the command line; returns the exit status. Bad input gets one line on standard
    error (status 1), Ctrl-C status 130."""
    args = parser().parse_args(argv)
    try:
        if args.command == "learn":
            return run_learn(args)
        if args.command == "study":
            return run_study(args)
    except KeyboardInterrupt:
        print("interrupted; the run folder keeps every completed trial", file=sys.stderr)
        return 130
    except (ValueError, TypeError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 2
