"""dm_control's tasks through Shimmy (the ``dmc`` extra): made as p2t makes them, their goal
frames from a pose, learned and continued from their id."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

import p2t
from conftest import TINY

PENDULUM = "dm_control/pendulum-swingup-v0"

SHORT = [*TINY, "episode_steps=10", "test_episodes=1", "test_steps=10"]
"""The tiny budget with short evaluation episodes (a whole one is 100 frames of MuJoCo's
software renderer)."""


def test_a_dm_control_task_is_made_with_whole_episodes_and_small_frames() -> None:
    env = p2t.make(PENDULUM)
    env.reset(seed=0)
    assert env.spec.max_episode_steps == 1000
    assert env.render().shape == (64, 64, 3)
    assert p2t.KNOWN[PENDULUM].frame_skip == 10


def test_the_goal_frame_is_the_pose_it_names() -> None:
    env = p2t.make(PENDULUM)
    upright = p2t.KNOWN[PENDULUM].target(env)
    assert env.unwrapped._env.physics.named.data.xmat["pole", "zz"] == pytest.approx(1.0)
    again = p2t.dm_control_pose({"hinge": 0.0})(env)
    hanging = p2t.dm_control_pose({"hinge": np.pi})(env)
    assert np.array_equal(upright, again)
    assert np.abs(upright.astype(int) - hanging).sum() > 1000
    with pytest.raises(ValueError, match="no joint 'elbow' in this task; its joints: \\['hinge'\\]"):
        p2t.dm_control_pose({"elbow": 0.0})(env)


def test_a_dm_control_task_is_learned_and_continued_from_its_id(tmp_path: Path) -> None:
    out = tmp_path / "dmc"
    first = p2t.learn(PENDULUM, out=out, seed=2, trials=1, overrides=SHORT, quiet=True)
    assert first is not None
    assert first.summary["measure"] == {"kind": "return", "success_at": 700.0}
    # The random trial's two episodes of 10 decisions of 10 steps.
    assert [t["env_steps"] for t in first.summary["trials"]] == [200]
    grown = p2t.learn(out=out, trials=2, quiet=True)
    # Trial 2's own episodes chose its model (better-episodes): 200 more steps behind it.
    assert [t["env_steps"] for t in grown.summary["trials"]] == [200, 600]
    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert len(rows) == 2
    # The camera's thin pole: its frames are blurred before PCA.
    assert "\nframe_blur = 16.0\n" in (out / "config.toml").read_text()
