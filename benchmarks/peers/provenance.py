"""What made a p2t result: the checkout's commit, its learner's files and its run's
configuration, and whether the result still stands for the p2t this harness runs from (a
result another learner made is stale)."""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path
from typing import Any, Optional

REPOSITORY = Path(__file__).resolve().parents[2]

LEARNER = ("src", "python/p2t", "python/src", "python/Cargo.toml", "python/pyproject.toml",
           "Cargo.toml", "Cargo.lock")
"""The files whose content is p2t's learner: the Rust crate, its Python package and bindings,
and their dependencies' pins. A commit that changes none of them (docs, results, tests, this
harness) learns the same, so its results stand for it; the harness's own settings are checked
apart (``settings`` in a result)."""


def git(*args: str, repository: Path = REPOSITORY) -> Optional[str]:
    """The output of a git command in ``repository`` (this checkout), or ``None`` where it
    fails."""
    try:
        done = subprocess.run(["git", "-C", str(repository), *args], capture_output=True,
                              text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def with_changes(name: str, changes: Optional[str]) -> str:
    """``name``, followed by ``+changes-HASH`` where ``changes`` (a diff) is not empty: HASH
    is of the difference, so the same uncommitted changes give the same name."""
    if not changes:
        return name
    return f"{name}+changes-{hashlib.sha256(changes.encode()).hexdigest()[:12]}"


def p2t_commit() -> Optional[str]:
    """The commit of the p2t checkout this harness runs from (``None`` outside a git checkout),
    with ``+changes-HASH`` where tracked files differ from it: what a p2t result is made by."""
    head = git("rev-parse", "HEAD")
    if head is None:
        return None
    return with_changes(head, git("diff", "HEAD", "--binary"))


def learner_at(commit: str, repository: Path = REPOSITORY) -> Optional[str]:
    """The learner of ``commit`` (``None`` where ``repository`` does not hold it): the SHA-256
    of its learner files' entries (each file's object hash), so that two commits with the same
    learner files have the same learner."""
    listing = git("ls-tree", "-r", commit, "--", *LEARNER, repository=repository)
    if not listing:
        return None
    return hashlib.sha256(listing.encode()).hexdigest()[:16]


def p2t_learner() -> Optional[str]:
    """The learner of this checkout, uncommitted changes to its files included."""
    head = learner_at("HEAD")
    if head is None:
        return None
    return with_changes(head, git("diff", "HEAD", "--binary", "--", *LEARNER))


def provenance(folder: Path, commit: Optional[str] = None,
               learner: Optional[str] = None) -> dict[str, Optional[str]]:
    """What a p2t result was made by: the checkout's commit and its learner (``commit`` and
    ``learner`` where they were read as the run began; the checkout's now otherwise), and the
    SHA-256 of the run's ``config.toml`` (the whole configuration p2t ran with)."""
    config = folder / "run" / "config.toml"
    return {
        "commit": commit or p2t_commit(),
        "learner": learner or p2t_learner(),
        "config_sha256": hashlib.sha256(config.read_bytes()).hexdigest() if config.is_file()
        else None,
    }


def stale_reason(result: dict[str, Any], current: Optional[str],
                 learner: Optional[str] = None) -> Optional[str]:
    """Why a p2t result may not stand for the p2t of commit ``current`` and learner
    ``learner`` (``None`` if it may): made by another learner, from uncommitted changes to it,
    or before results said what made them. A result of another commit whose learner files are
    the same stands."""
    if result.get("agent") != "p2t":
        return None
    made = result.get("p2t") or {}
    made_by = made.get("commit")
    if made_by is None:
        return "it does not say which p2t made it"
    if current is not None and made_by == current:
        return None
    made_learner = made.get("learner")
    if made_learner is None and "+changes" not in made_by:
        made_learner = learner_at(made_by)
    if made_learner is not None and learner is not None and made_learner == learner:
        return None
    if "+changes" in made_by:
        return f"p2t at {made_by[:12]} with other uncommitted changes made it"
    return (f"p2t at {made_by[:12]} made it with other learner files, and this is "
            f"{(current or 'no checkout')[:12]}")
