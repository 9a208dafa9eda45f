"""p2t.learn on Gymnasium's Pendulum-v1, on a tiny budget: the run folder, the counts of
experience, the evaluation return, reproducibility by seed, and continuing a run."""

from __future__ import annotations

import csv
import io
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import p2t

from conftest import TINY, result_columns


def test_a_run_writes_the_folder_of_the_rust_presets(tiny_run: p2t.Run) -> None:
    out = tiny_run.out
    for name in [
        "config.toml",
        "trials.csv",
        "summary.json",
        "learning_curve.png",
        "prediction.png",
        "test_trial.gif",
        "tests/trial-2.csv",
        "dataset/frames.npy",
        "checkpoints/trial-2/model.json",
    ]:
        assert (out / name).is_file(), name
    assert not (out / "latent.png").exists(), "Pendulum-v1 has no link angles to sweep"
    frames = np.load(out / "dataset" / "frames.npy")
    assert frames.shape[1] == 40 * 40 and 0.0 <= frames.min() and frames.max() <= 1.0
    config = (out / "config.toml").read_text()
    assert 'maker = "gymnasium"' in config and 'id = "Pendulum-v1"' in config
    assert "steps_per_decision = 4" in config and "frame_skip = 4" in config


def test_trials_count_every_step_their_score_rests_on(tiny_run: p2t.Run) -> None:
    rows = list(csv.DictReader((tiny_run.out / "trials.csv").open()))
    # Trial k trains on k trials of 2 episodes × 15 decisions × 4 steps; from trial 2 on, its
    # own 2 episodes, run before its tests, chose between two models (better-episodes), so
    # they count too. Evaluation episodes do not.
    assert rows[0]["previous_model_error"] == "", "trial 1 had no model to compare"
    assert rows[1]["previous_model_error"] != ""
    assert [r["env_steps"] for r in rows] == ["120", "360"]
    assert [r["frames"] for r in rows] == ["32", "96"]
    assert [t["env_steps"] for t in tiny_run.summary["trials"]] == [120, 360]


def test_the_score_is_the_return_of_whole_evaluation_episodes(tmp_path: Path) -> None:
    run = p2t.learn("Pendulum-v1", out=tmp_path / "one", seed=3, trials=1,
                    overrides=[*TINY, "test_episodes=1"], quiet=True)
    config = (run.out / "config.toml").read_text()
    # Pendulum-v1's 200 steps are 50 decisions of 4 steps.
    assert "\ntest_steps = 50\n" in config and "\ntest_episodes = 1\n" in config
    rows = list(csv.DictReader((run.out / "tests" / "trial-1.csv").open()))
    assert len(rows) == 51
    rewards = np.array([float(r["reward"]) for r in rows])
    # Each decision sums 4 steps of Pendulum-v1's reward, each in [-16.28, 0].
    assert rewards[0] == 0.0 and np.all(rewards <= 0.0) and np.all(rewards >= -4 * 16.28)
    assert run.summary["measure"] == {"kind": "return", "success_at": -200.0}
    assert run.summary["trials"][0]["score"] == pytest.approx(rewards.sum(), rel=1e-12)


def test_the_score_is_the_mean_over_the_evaluation_episodes(tiny_run: p2t.Run) -> None:
    # Two evaluation episodes from two random starts; the CSV holds the first one only.
    rows = list(csv.DictReader((tiny_run.out / "tests" / "trial-2.csv").open()))
    first = sum(float(r["reward"]) for r in rows)
    score = tiny_run.summary["trials"][1]["score"]
    assert -16.28 * 200 <= score <= 0.0
    assert score != pytest.approx(first, rel=1e-9), "the second episode starts elsewhere"


def test_the_same_seed_gives_the_same_run(tiny_run: p2t.Run, tmp_path: Path) -> None:
    again = p2t.learn("Pendulum-v1", out=tmp_path / "again", seed=3, trials=2, overrides=TINY,
                      quiet=True)
    assert result_columns((again.out / "trials.csv").read_text()) == result_columns(
        (tiny_run.out / "trials.csv").read_text()
    )
    for name in ["dataset/frames.npy", "dataset/controls.npy", "tests/trial-2.csv"]:
        assert (again.out / name).read_bytes() == (tiny_run.out / name).read_bytes(), name
    other = p2t.learn("Pendulum-v1", out=tmp_path / "other", seed=4, trials=1, overrides=TINY,
                      quiet=True)
    assert (other.out / "dataset/controls.npy").read_bytes() != (
        tiny_run.out / "dataset/controls.npy"
    ).read_bytes()


def test_the_same_call_on_the_same_folder_continues_the_run(
    tiny_run: p2t.Run, tmp_path: Path
) -> None:
    out = tmp_path / "grown"
    first = p2t.learn("Pendulum-v1", out=out, seed=3, trials=1, overrides=TINY, quiet=True)
    assert len(first.summary["trials"]) == 1
    grown = p2t.learn("Pendulum-v1", out=out, seed=3, trials=2, overrides=TINY, quiet=True)
    assert result_columns((grown.out / "trials.csv").read_text()) == result_columns(
        (tiny_run.out / "trials.csv").read_text()
    )
    with pytest.raises(ValueError, match="seed is 3, not 5"):
        p2t.learn("Pendulum-v1", out=out, seed=5, trials=2, overrides=TINY, quiet=True)
    # Without an environment, the run is continued from the id it records.
    more = p2t.learn(out=out, trials=3, quiet=True)
    assert [t["trial"] for t in more.summary["trials"]] == [1, 2, 3]


def test_progress_reaches_pythons_standard_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    p2t.learn("Pendulum-v1", out=tmp_path / "loud", seed=3, trials=1, overrides=TINY)
    err = capsys.readouterr().err
    assert "p2t: learning Pendulum-v1 (gymnasium) seed 3" in err
    assert "trial 1/1: training on 32 frames" in err
    assert "trial 1: test return" in err


def test_the_command_line_learns_and_explains_itself(tmp_path: Path) -> None:
    out = tmp_path / "cli"
    sets = [arg for item in TINY for arg in ("--set", item)]
    done = subprocess.run(
        [sys.executable, "-m", "p2t", "learn", "--env", "Pendulum-v1", "--seed", "3",
         "--trials", "1", "--out", str(out), "--quiet", *sets],
        capture_output=True, text=True, check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "test return" in done.stdout and str(out) in done.stdout
    assert (out / "checkpoints" / "trial-1" / "model.json").is_file()
    usage = subprocess.run([sys.executable, "-m", "p2t", "learn", "--help"],
                           capture_output=True, text=True, check=True).stdout
    for flag in ["--env", "--seed", "--trials", "--out", "--frame-skip", "--set", "--resume"]:
        assert flag in usage, flag
    bad = subprocess.run([sys.executable, "-m", "p2t", "learn", "--env", "CartPole-v1",
                          "--out", str(tmp_path / "cart")],
                         capture_output=True, text=True, check=False)
    assert bad.returncode == 1 and bad.stderr.startswith("error: ")
    assert len(bad.stderr.strip().splitlines()) == 1, bad.stderr


def test_ctrl_c_stops_a_run_at_once_keeping_what_it_committed(tmp_path: Path) -> None:
    out = tmp_path / "interrupted"
    long = [*TINY, "train.max_steps=1000000", "train.patience=0"]
    sets = [arg for item in long for arg in ("--set", item)]
    # A program started in the background by a non-interactive shell (as CI may start the
    # suite) inherits SIGINT ignored, and Python then keeps ignoring it; a terminal's Ctrl-C
    # reaches a program whose SIGINT is at its default, so the child starts with that.
    child = subprocess.Popen(
        [sys.executable, "-m", "p2t", "learn", "--env", "Pendulum-v1", "--seed", "3",
         "--trials", "1", "--out", str(out), *sets],
        stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert child.stderr is not None
    for line in child.stderr:
        if "training on" in line:
            break
    time.sleep(1.0)  # inside the training proper, past the initial probes
    sent = time.monotonic()
    child.send_signal(signal.SIGINT)  # as Ctrl-C sends
    try:
        child.wait(timeout=10)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()
        pytest.fail("Ctrl-C did not stop the run within 10 s")
    stopped_after = time.monotonic() - sent
    assert child.returncode == 130, child.stderr.read()
    assert stopped_after < 2.0, f"took {stopped_after:.1f} s to stop"
    state = json.loads((out / "state.json").read_text())
    assert state["completed_trials"] == 0 and state["dataset_rows"] == 32


class InterruptedStream(io.StringIO):
    """A non-terminal ``sys.stderr`` whose write of the first trial's line raises
    ``KeyboardInterrupt``, as Python's own stream does when Ctrl-C arrives during a flush."""

    def write(self, text: str) -> int:
        if "training on" in text:
            raise KeyboardInterrupt
        return super().write(text)


def test_an_interrupt_raised_while_progress_is_written_stops_the_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sys, "stderr", InterruptedStream())
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        p2t.learn("Pendulum-v1", out=out, seed=3, trials=2, overrides=TINY)
    state = json.loads((out / "state.json").read_text())
    assert state["completed_trials"] == 0, "the run stopped before its first trial"


def test_pendulum_v1_is_learned_by_the_general_learner(tiny_run: p2t.Run) -> None:
    assert p2t.KNOWN["Pendulum-v1"].frame_blur == 0.0, "its camera needs no blur"
    config = (tiny_run.out / "config.toml").read_text()
    # The general learner's settings apply where the caller sets nothing ...
    for line in ["explore_hold = 5", "pca_include_target = true", "horizon = 8",
                 "multi_start = true", "samples = 256", "sample_hold = 2", "lr = 0.001\n",
                 'model_choice = "better-episodes"', "frame_blur = 0.0"]:
        assert f"\n{line}" in config, line
    # ... and the caller's own overrides win (TINY sets both of these).
    assert "\nmax_steps = 60\n" in config and "\ninit_probe_steps = 20\n" in config


def test_several_seeds_run_into_their_folders_and_share_a_figure(tmp_path: Path) -> None:
    out = tmp_path / "seeds"
    seeds = p2t.learn_seeds("Pendulum-v1", seeds=[3, 4], out=out, trials=1,
                            overrides=TINY, quiet=True)
    assert [r.out for r in seeds.runs] == [out / "seed-3", out / "seed-4"]
    for name in ["aggregate.json", "learning_curves.png", "returns.png"]:
        assert (out / name).is_file(), name
    aggregate = json.loads((out / "aggregate.json").read_text())
    assert aggregate["seeds"] == [3, 4] and aggregate == seeds.aggregate
    assert (out / "returns.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # A seed whose folder holds its run is kept as it is, not run again.
    done = (out / "seed-3" / "trials.csv").stat().st_mtime_ns
    again = p2t.learn_seeds("Pendulum-v1", seeds=[3, 4], out=out, trials=1,
                            overrides=TINY, quiet=True)
    assert (out / "seed-3" / "trials.csv").stat().st_mtime_ns == done
    assert again.aggregate == seeds.aggregate


def test_the_command_line_runs_several_seeds(tmp_path: Path) -> None:
    out = tmp_path / "cli-seeds"
    sets = [arg for item in TINY for arg in ("--set", item)]
    done = subprocess.run(
        [sys.executable, "-m", "p2t", "learn", "--env", "Pendulum-v1", "--seeds", "3..4",
         "--trials", "1", "--out", str(out), "--quiet", *sets],
        capture_output=True, text=True, check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "steps to >= -250" in done.stdout and "returns.png" in done.stdout
    assert (out / "seed-3" / "summary.json").is_file() and (out / "returns.png").is_file()
    both = subprocess.run(
        [sys.executable, "-m", "p2t", "learn", "--env", "Pendulum-v1", "--seeds", "3..4",
         "--seed", "2", "--out", str(tmp_path / "both")],
        capture_output=True, text=True, check=False,
    )
    assert both.returncode == 2 and "not both" in both.stderr
    assert p2t.learning.parse_seeds("1..3") == [1, 2, 3]
    assert p2t.learning.parse_seeds("5,2") == [5, 2]
    for bad in ["3..1", "1,1", "a..b", ""]:
        with pytest.raises(ValueError):
            p2t.learning.parse_seeds(bad)


def test_a_run_stops_at_sigterm(tmp_path: Path) -> None:
    """`kill` stops a run at once (pygame's SDL would otherwise swallow SIGTERM)."""
    out = tmp_path / "killed"
    args = ["learn", "--env", "Pendulum-v1", "--trials", "50", "--quiet", "--out", str(out)]
    for item in TINY:
        args += ["--set", item]
    child = subprocess.Popen([sys.executable, "-m", "p2t", *args])
    started = time.monotonic()
    while not (out / "state.json").exists() and time.monotonic() - started < 60:
        time.sleep(0.05)
    assert child.poll() is None, "the run ended before it was signalled"
    child.send_signal(signal.SIGTERM)
    assert child.wait(timeout=5) == -signal.SIGTERM


def _cli_binary() -> Path:
    """The `p2t` command as scripts/test builds it (`cargo test --release` builds it first)."""
    target = Path(os.environ.get("CARGO_TARGET_DIR", "target"))
    binary = (Path(__file__).resolve().parents[2] / target / "release" / "p2t")
    assert binary.is_file(), f"build the command first: cargo build --release ({binary})"
    return binary


def _setting(config: str, key: str) -> str:
    """The value of a top-level `key = value` line of a config.toml text, or of `section.key`."""
    section, _, name = key.rpartition(".")
    block = config if not section else config.split(f"\n[{section}]\n", 1)[1].split("\n[", 1)[0]
    return re.search(rf"^{re.escape(name)} = (.*)$", block, re.M).group(1)


def test_the_command_line_python_and_a_study_put_settings_together_alike(tmp_path: Path) -> None:
    """One precedence for every front end: the defaults, then a file, then the overrides,
    then the explicit arguments, so `--seed 1 --set seed=5` learns seed 1 everywhere."""
    sets = ["seed=5", "trials=4", "nmpc.horizon=8"]
    study = tmp_path / "study.toml"

    # A preset: the command line and a study of it.
    cli = subprocess.run(
        [str(_cli_binary()), "learn", "--env", "pendulum", "--seed", "1", "--trials", "2",
         *[arg for s in sets for arg in ("--set", s)], "--dry-run"],
        capture_output=True, text=True, check=True,
    ).stdout
    study.write_text(f'env = "pendulum"\nseeds = "1"\ntrials = 2\nset = {sets!r}\n'
                     '[[setting]]\nname = "a"\n'.replace("'", '"'))
    plan = p2t._p2t.study_plan(str(study), str(tmp_path / "preset-study"))
    assert plan["runs"][0]["config"] == cli
    assert [_setting(cli, k) for k in ["seed", "trials", "nmpc.horizon"]] == ["1", "2", "8"]

    # A Gymnasium environment: Python's p2t.learn and a study of it, which runs p2t.learn.
    python = p2t.learn("Pendulum-v1", seed=1, trials=2, overrides=sets, dry_run=True)
    study.write_text(study.read_text().replace('env = "pendulum"', 'gymnasium = "Pendulum-v1"'))
    plan = p2t._p2t.study_plan(str(study), str(tmp_path / "gym-study"))
    from p2t.studying import learn_arguments

    in_study = p2t.learn("Pendulum-v1", **learn_arguments(plan["runs"][0]), dry_run=True)
    assert in_study == python
    assert [_setting(python, k) for k in ["seed", "trials", "nmpc.horizon"]] == ["1", "2", "8"]
    # Without an explicit seed, the override is the highest layer that names one.
    assert _setting(p2t.learn("Pendulum-v1", overrides=sets, dry_run=True), "seed") == "5"
    assert not (tmp_path / "gym-study").exists(), "a dry run writes nothing"


class _FallsAfter(gymnasium.Env):
    """A bar pushed along a track that ends every episode itself (``terminated``) after
    ``end`` steps, as a body that falls does; its frame shows where the bar is."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, end: int) -> None:
        self.end = end
        self.render_mode = "rgb_array"
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = gymnasium.spaces.Box(-10.0, 10.0, (1,), np.float32)
        self.x, self.taken = 0.0, 0

    def reset(self, *, seed=None, options=None):  # type: ignore[no-untyped-def]
        super().reset(seed=seed)
        self.x, self.taken = 0.0, 0
        return np.array([self.x], np.float32), {}

    def step(self, action):  # type: ignore[no-untyped-def]
        assert self.taken < self.end, "stepped after the episode ended"
        self.x = float(np.clip(self.x + 0.5 * float(action[0]), -5.0, 5.0))
        self.taken += 1
        return np.array([self.x], np.float32), -abs(self.x - 2.0), self.taken == self.end, False, {}

    def render(self) -> np.ndarray:
        frame = np.zeros((24, 24, 3), np.uint8)
        frame[:, int(round(11.5 + 2 * self.x))] = 255
        return frame


def test_an_episode_the_environment_ends_stops_there(tmp_path: Path) -> None:
    env = _FallsAfter(end=5)
    goal = np.zeros((24, 24, 3), np.uint8)
    goal[:, 16] = 255
    run = p2t.learn(env, out=tmp_path / "falls", target=goal, seed=2, trials=1, quiet=True,
                    overrides=[*TINY, "test_steps=15"])
    # 2 episodes × 15 decisions a trial, spent in episodes of 5: 6 of 6 frames each.
    starts = np.load(run.out / "dataset" / "episodes.npy")
    assert list(starts) == list(range(0, 72, 6)), "no frame after an end, the next one afresh"
    assert [t["env_steps"] for t in run.summary["trials"]] == [30], "the steps taken"
    assert np.load(run.out / "dataset" / "frames.npy").shape[0] == 72


def test_an_environment_without_a_goal_frame_is_learned_from_its_reward(tmp_path: Path) -> None:
    """MountainCarContinuous-v0 has no goal frame p2t knows: each trial's model predicts its
    reward, and the plan steers by that alone; a model keeps its reward head."""
    env = gymnasium.make("MountainCarContinuous-v0", render_mode="rgb_array")
    run = p2t.learn(env, out=tmp_path / "run", trials=1, quiet=True,
                    overrides=TINY)
    rows = list(csv.DictReader(open(run.out / "trials.csv")))
    assert rows[0]["target_feature_gap"] == ""
    assert 0.0 < float(rows[0]["reward_r2"]) <= 1.0
    controller = p2t.Controller(p2t.Model.load(run.out), None)
    env.reset(seed=0)
    assert controller.act(env.render()).shape == (1,)
