"""What made a p2t result: the checkout's commit and its run's configuration, and whether the
result still stands for the p2t this harness runs from (a result another p2t made is stale)."""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path
from typing import Any, Optional

REPOSITORY = Path(__file__).resolve().parents[2]


def p2t_commit() -> Optional[str]:
    """The commit of the p2t checkout this harness runs from (``None`` outside a git checkout),
    with ``+changes-HASH`` where tracked files differ from it (HASH: of the difference, so the
    same uncommitted changes give the same name): what a p2t result is made by."""
    def git(*args: str) -> Optional[str]:
        try:
            done = subprocess.run(["git", "-C", str(REPOSITORY), *args], capture_output=True,
                                  text=True, timeout=30)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    head = git("rev-parse", "HEAD")
    if head is None:
        return None
    changes = git("diff", "HEAD", "--binary")
    if not changes:
        return head
    return f"{head}+changes-{hashlib.sha256(changes.encode()).hexdigest()[:12]}"


def provenance(folder: Path) -> dict[str, Optional[str]]:
    """What a p2t result was made by: the checkout's commit and the SHA-256 of the run's
    ``config.toml`` (the whole configuration p2t ran with)."""
    config = folder / "run" / "config.toml"
    return {
        "commit": p2t_commit(),
        "config_sha256": hashlib.sha256(config.read_bytes()).hexdigest() if config.is_file()
        else None,
    }


def stale_reason(result: dict[str, Any], current: Optional[str]) -> Optional[str]:
    """Why a p2t result may not stand for the p2t of commit ``current`` (``None`` if it may):
    made by another commit, from uncommitted changes, or before results said what made them."""
    if result.get("agent") != "p2t":
        return None
    made_by = (result.get("p2t") or {}).get("commit")
    if made_by is None:
        return "it does not say which p2t made it"
    if current is not None and made_by == current:
        return None
    if "+changes" in made_by:
        return f"p2t at {made_by[:12]} with other uncommitted changes made it"
    return f"p2t at {made_by[:12]} made it, and this is {(current or 'no checkout')[:12]}"
