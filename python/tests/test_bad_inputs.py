"""Environments and arguments p2t cannot learn from: each a clear Python exception, raised
before anything is written to ``out``."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import gymnasium
import numpy as np
import pytest

import p2t

from conftest import TINY


def pendulum(**kwargs: Any) -> gymnasium.Env:
    return gymnasium.make("Pendulum-v1", render_mode="rgb_array", **kwargs)


CASES: dict[str, tuple[Callable[[], dict[str, Any]], type[Exception], str]] = {
    "a discrete action space": (
        lambda: {"env": gymnasium.make("CartPole-v1", render_mode="rgb_array"),
                 "target": np.zeros((400, 600, 3), dtype=np.uint8)},
        TypeError,
        "must be a gymnasium.spaces.Box, got Discrete(2)",
    ),
    "no rgb_array rendering": (
        lambda: {"env": gymnasium.make("Pendulum-v1")},
        ValueError,
        'render_mode="rgb_array"',
    ),
    "a target of the wrong shape": (
        lambda: {"env": pendulum(), "target": np.zeros((10, 10, 3), dtype=np.uint8)},
        ValueError,
        "the target image has shape (10, 10, 3), but Pendulum-v1 renders images of shape "
        "(500, 500, 3)",
    ),
    "an asymmetric action space": (
        lambda: {"env": gymnasium.wrappers.RescaleAction(pendulum(), 0.0, 1.0)},
        ValueError,
        "RescaleAction",
    ),
    "a goal frame asked of an environment that has none": (
        lambda: {"env": gymnasium.make("MountainCarContinuous-v0", render_mode="rgb_array"),
                 "overrides": ["nmpc.cost=goal"]},
        ValueError,
        "needs a goal frame",
    ),
    "episodes past the time limit": (
        lambda: {"env": pendulum(), "overrides": [*TINY, "episode_steps=60"]},
        ValueError,
        "episode_steps = 60 decisions × frame_skip 4 = 240 steps exceed Pendulum-v1's time "
        "limit of 200 steps",
    ),
    "an unknown setting": (
        lambda: {"env": pendulum(), "overrides": ["train.max_step=5"]},
        ValueError,
        "max_step",
    ),
    "a system field that follows from the environment": (
        lambda: {"env": pendulum(), "overrides": ["system.u_max=[3.0]"]},
        ValueError,
        "system.u_max follows from the environment",
    ),
    "a zero frame skip": (
        lambda: {"env": pendulum(), "frame_skip": 0},
        ValueError,
        "frame_skip must be at least 1",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_is_refused_and_nothing_is_written(case: str, tmp_path: Path) -> None:
    make, error, words = CASES[case]
    arguments = {"overrides": TINY, "trials": 1, "quiet": True, **make()}
    out = tmp_path / "run"
    with pytest.raises(error) as caught:
        p2t.learn(out=out, **arguments)
    assert words in str(caught.value)
    assert not out.exists(), f"{case}: {out} was written"


def test_a_folder_holding_other_files_is_refused(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="is not empty"):
        p2t.learn("Pendulum-v1", out=tmp_path, overrides=TINY, trials=1, quiet=True)
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


def test_continuing_a_folder_without_a_run_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="holds no run"):
        p2t.learn(out=tmp_path / "nowhere", trials=2)
