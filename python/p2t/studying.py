"""Studies: a grid of settings × seeds as one call, on this machine or on a Ray cluster.

A study file (TOML, see ``p2t study --help`` or docs/guide.md) names a base — a p2t preset
(``env = "pendulum"``) or a Gymnasium environment (``gymnasium = "Pendulum-v1"``), which a
setting may name for itself, so that one study covers several systems — named settings of
configuration overrides (``[[setting]]``) and an optional ``[grid]``, and the seeds. Every
setting × seed is one ordinary run folder, ``OUT/<setting>/seed-<N>``, exactly as ``p2t
learn`` (or :func:`p2t.learn`) writes it; the runs are independent, so they fan out:
over this machine's cores (a process pool) or, with ``ray=``, one Ray task each. A task's
only result is its run folder, which must therefore be on storage every node shares. Calling
the study again skips finished runs and continues unfinished ones; the report
(``study.csv``, ``summary.md``, ``study.png``) is written from the run folders alone.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import socket
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Union

from . import _p2t

RayTarget = Union[None, bool, str]
"""``None``: this machine's cores. ``True``: Ray, ``ray.init()`` with its defaults (or the
cluster this process is already connected to). A string: the address of a running cluster,
e.g. ``"auto"`` on one of its nodes or ``"HEAD_IP:6379"``."""


@dataclass(frozen=True)
class StudyResult:
    """A finished (or partly finished) study."""

    out: Path
    """The study folder: one run folder per setting × seed, ``study.csv``, ``summary.md``,
    ``study.png``."""
    summary: str
    """``summary.md``: one row per setting, then the score per trial."""
    failures: list[tuple[str, int, str]]
    """Runs that raised: setting, seed and the error, one line each."""

    def __str__(self) -> str:
        return self.summary


def study(
    path: Union[str, Path],
    out: Union[str, Path],
    *,
    ray: RayTarget = None,
    workers: Optional[int] = None,
    quiet: bool = False,
) -> StudyResult:
    """Runs every run of the study file ``path`` into the folder ``out``, and its report.

    Bad input — an unknown configuration key, an empty grid, a seed out of range, an unknown
    environment, a Ray address that does not answer — raises before any run starts, and
    nothing is written. A run that fails does not stop the others; the report covers what
    finished, and :class:`StudyResult` lists the failures (calling again retries them).

    Args:
        path: the study file.
        out: the study folder (new or empty, or this same study to continue).
        ray: where the runs go: ``None`` this machine's cores; ``True`` Ray with
            ``ray.init()``'s defaults (or the cluster already connected); an address
            string, a running cluster (``"auto"``, ``"HEAD_IP:6379"``).
        workers: runs at a time on this machine (default: its cores); not used with Ray,
            which schedules one CPU per run.
        quiet: no progress on standard error.

    Returns:
        The study folder, ``summary.md`` and the failed runs.
    """
    path, out = Path(path), Path(out)
    if workers is not None and workers < 1:
        raise ValueError("workers must be at least 1")
    plan = _p2t.study_plan(str(path), str(out))
    _check_gymnasium(plan)
    if ray is not None and ray is not False:
        _connect(ray)
    _p2t.study_prepare(str(path), str(out))
    runs = plan["runs"]
    pending = [r for r in runs if r["status"] != "done"]
    say = _Say(quiet, len(runs))
    local_workers = _workers(workers, pending)
    where = "on Ray" if ray not in (None, False) else f"on {local_workers} core(s)"
    say.line(
        f"p2t study: {_count(len(plan['settings']), 'setting')} × "
        f"{_count(len(plan['seeds']), 'seed')} of {plan['base_name']} {where} -> {out}"
    )
    if len(pending) < len(runs):
        say.line(f"p2t study: {len(runs) - len(pending)} of {len(runs)} runs already finished")
    if ray not in (None, False):
        failures = _run_on_ray(plan, pending, out, say)
    else:
        failures = _run_locally(plan, pending, out, local_workers, say)
    summary = _p2t.study_report(str(out))
    if not quiet:
        print(summary, file=sys.stderr)
        print(f"report in {out} (study.csv, summary.md, study.png)", file=sys.stderr)
    return StudyResult(out=out, summary=summary, failures=failures)


def run_one(out: str, run: dict[str, Any], quiet: bool) -> str:
    """Runs (or continues) one run of a study and returns its run folder: what a local worker
    and a Ray task execute. Importable by name, so that Ray workers find it in the package."""
    base = run["base"]
    if base["kind"] == "preset":
        _p2t.study_run_preset(out, run["setting"], run["seed"], quiet=quiet)
        return run["dir"]
    from .learning import learn

    learn(base["id"], **learn_arguments(run), quiet=quiet,
          label=f"{run['setting']} seed {run['seed']}")
    return run["dir"]


def learn_arguments(run: dict[str, Any]) -> dict[str, Any]:
    """The arguments of :func:`p2t.learn` that a Gymnasium run of a study's plan is run (and
    checked) with: its folder, seed, trials, frame skip, success threshold and overrides."""
    base = run["base"]
    return {
        "out": run["dir"],
        "seed": run["seed"],
        "trials": run["trials"],
        "frame_skip": base["frame_skip"],
        "success_at": base["success_at"],
        "overrides": run["overrides"],
    }


def _count(n: int, thing: str) -> str:
    return f"{n} {thing}{'' if n == 1 else 's'}"


def _workers(workers: Optional[int], pending: list[dict[str, Any]]) -> int:
    cores = os.cpu_count() or 1
    return max(1, min(workers or cores, len(pending) or 1))


def _check_gymnasium(plan: dict[str, Any]) -> None:
    """Every setting of a Gymnasium environment checked as its runs will be, before any runs:
    the environment id, each override, the frame skip against the time limit."""
    firsts = {}
    for run in plan["runs"]:
        if run["base"]["kind"] == "gymnasium":
            firsts.setdefault(run["setting"], run)
    ids = {run["base"]["id"] for run in firsts.values()}
    for env_id in sorted(ids):
        _check_settings_of(env_id, [r for r in firsts.values() if r["base"]["id"] == env_id])


def _check_settings_of(env_id: str, runs: list[dict[str, Any]]) -> None:
    """The first run of each of these settings, all of ``env_id``, checked as a dry run."""
    import gymnasium

    from .known import make
    from .learning import learn

    try:
        env = make(env_id)
    except gymnasium.error.Error as e:
        raise ValueError(f"gymnasium = {env_id!r}: {e}") from None
    try:
        for run in runs:
            try:
                learn(env, **learn_arguments(run), quiet=True, dry_run=True)
            except (ValueError, TypeError) as e:
                raise type(e)(f"setting '{run['setting']}': {e}") from None
    finally:
        env.close()


def _connect(ray_target: Union[bool, str]) -> None:
    """Connects to Ray, or says in one line why not. An address that does not answer is
    refused after a few seconds (Ray itself would keep retrying)."""
    try:
        import ray
    except ImportError:
        raise ValueError(
            "running a study on Ray needs the ray package: pip install 'ray[default]'"
        ) from None
    if isinstance(ray_target, str) and ray_target != "auto":
        _check_answers(ray_target)
    if ray.is_initialized():
        return
    address = ray_target if isinstance(ray_target, str) else None
    try:
        ray.init(address=address, logging_level="warning", log_to_driver=True)
    except (ConnectionError, RuntimeError, ValueError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ValueError(f"cannot reach a Ray cluster at {ray_target!r}: {first}") from None


def _check_answers(address: str, timeout: float = 5.0) -> None:
    """Refuses an address whose port does not accept a connection within ``timeout``."""
    hostport = address.split("://", 1)[-1]
    host, sep, port_text = hostport.rpartition(":")
    if not sep or not port_text.isdigit():
        raise ValueError(
            f"a Ray address is HOST:PORT (e.g. 10.0.0.5:6379), 'auto' or ray://HOST:PORT; "
            f"got {address!r}"
        )
    try:
        with socket.create_connection((host, int(port_text)), timeout=timeout):
            pass
    except OSError as e:
        raise ValueError(
            f"the Ray cluster at {address} does not answer ({e.strerror or e}); is `ray start "
            "--head` running there, and is the port open?"
        ) from None


class _Say:
    """Progress lines of the study as a whole: one per finished run."""

    def __init__(self, quiet: bool, total: int) -> None:
        self.quiet = quiet
        self.total = total
        self.done = 0

    def line(self, text: str) -> None:
        if not self.quiet:
            print(text, file=sys.stderr, flush=True)

    def finished(self, run: dict[str, Any], error: Optional[str]) -> None:
        self.done += 1
        what = _outcome(Path(run["dir"])) if error is None else f"failed: {error}"
        self.line(f"[{self.done}/{self.total}] {run['setting']} seed {run['seed']}: {what}")


def _outcome(run_dir: Path) -> str:
    """A finished run in a few words, from its ``summary.json``."""
    import json

    summary = json.loads((run_dir / "summary.json").read_text())
    first = summary.get("first_success_trial")
    final = summary.get("final_score")
    text = "no success" if first is None else f"first success trial {first}"
    if final is not None:
        text += f", final {final:.2f}"
    return text + f" ({summary['wall_seconds']:.0f} s)"


def _one_line(error: BaseException) -> str:
    text = str(error).strip()
    return (text.splitlines()[0] if text else type(error).__name__)[:500]


def _run_locally(
    plan: dict[str, Any],
    pending: list[dict[str, Any]],
    out: Path,
    workers: int,
    say: _Say,
) -> list[tuple[str, int, str]]:
    """The runs in a pool of ``workers`` processes (each run alone in its process, as one
    ``p2t learn``), or in this process when one worker suffices."""
    failures: list[tuple[str, int, str]] = []
    # Several runs' progress bars would overwrite each other: the pool reports whole runs.
    quiet = say.quiet or workers > 1
    if workers == 1:
        for run in pending:
            error = None
            try:
                run_one(str(out), run, quiet)
            except KeyboardInterrupt:
                raise
            except Exception as e:  # noqa: BLE001 - a failed run is reported, the rest go on
                error = _one_line(e)
                failures.append((run["setting"], run["seed"], error))
            say.finished(run, error)
        return failures
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context) as pool:
        futures = {
            pool.submit(run_one, str(out), run, quiet): run for run in pending
        }
        for future in concurrent.futures.as_completed(futures):
            run = futures[future]
            error = None
            try:
                future.result()
            except Exception as e:  # noqa: BLE001 - a failed run is reported, the rest go on
                error = _one_line(e)
                failures.append((run["setting"], run["seed"], error))
            say.finished(run, error)
    return failures


def _run_on_ray(
    plan: dict[str, Any], pending: list[dict[str, Any]], out: Path, say: _Say
) -> list[tuple[str, int, str]]:
    """Each run a Ray task of one CPU; the task hands back its run folder only."""
    import ray

    task = ray.remote(num_cpus=1)(run_one)
    refs = {task.remote(str(out), run, True): run for run in pending}
    failures: list[tuple[str, int, str]] = []
    remaining = list(refs)
    while remaining:
        ready, remaining = ray.wait(remaining, num_returns=1)
        for ref in ready:
            run = refs[ref]
            error = None
            try:
                ray.get(ref)
            except Exception as e:  # noqa: BLE001 - a failed run is reported, the rest go on
                cause = getattr(e, "cause", None) or e
                error = _one_line(cause)
                failures.append((run["setting"], run["seed"], error))
            say.finished(run, error)
    return failures
