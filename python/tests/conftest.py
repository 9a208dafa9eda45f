"""Shared by the Python tests: a tiny learning budget (seconds, not minutes) and one tiny
Pendulum-v1 run that several tests read."""

from __future__ import annotations

from pathlib import Path

import pytest

import p2t

TINY: list[str] = [
    "episodes_per_trial=2",
    "episode_steps=15",
    "test_episodes=2",
    "ddm.pca_dim=8",
    "ddm.hidden=16",
    "ddm.pred_hidden=16",
    "train.max_steps=60",
    "train.eval_every=20",
    "train.init_probe_steps=20",
]
"""Overrides that make a Pendulum-v1 run take about two seconds: two data episodes of 15
decisions per trial, small networks, 60 training steps; evaluation keeps Pendulum-v1's whole
episodes (50 decisions of 4 steps), two of them per trial."""


def result_columns(csv: str) -> list[list[str]]:
    """The columns of ``trials.csv`` that are results, not timings."""
    lines = csv.strip().splitlines()
    header = lines[0].split(",")
    timing = {"pca_seconds", "train_seconds", "control_ms_median", "control_seconds"}
    keep = [i for i, name in enumerate(header) if name not in timing]
    return [[row.split(",")[i] for i in keep] for row in lines]


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> p2t.Run:
    """A finished two-trial Pendulum-v1 run on the tiny budget, seed 3."""
    out: Path = tmp_path_factory.mktemp("runs") / "pendulum"
    return p2t.learn("Pendulum-v1", out=out, seed=3, trials=2, overrides=TINY, quiet=True)
