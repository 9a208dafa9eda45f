"""The peers harness: its smoke version end to end (run, resume, report) and its parts.

Run with the peers' environment: ``benchmarks/peers/.venv/bin/python -m pytest -q
benchmarks/peers`` (``scripts/test`` does).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import peers  # noqa: E402

PEERS = [sys.executable, str(HERE / "peers.py")]


def peers_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*PEERS, *args], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory) -> Path:
    """The smoke version on Pendulum-v1, seed 1, every agent, two at a time."""
    out = tmp_path_factory.mktemp("peers") / "out"
    done = peers_cli("run", "--quick", "--env", "Pendulum-v1", "--seeds", "1", "--out", str(out))
    assert done.returncode == 0, done.stderr
    return out


def test_every_agent_is_evaluated_within_the_budget_at_the_steps_it_used(quick_run: Path):
    bench = peers.quick(peers.BENCHES["Pendulum-v1"])
    for agent in peers.AGENTS:
        result = json.loads(peers.result_path(quick_run, bench, agent, 1).read_text())
        steps = [e["env_steps"] for e in result["evaluations"]]
        if agent == "p2t":
            # Counted whole: trial 2's own 1 000 steps chose its model, so it rests on 3 000,
            # over the budget of 2 000, and only trial 1 is evaluated.
            assert steps == [1000], steps
        else:
            assert steps == [1000, 2000], agent
        for e in result["evaluations"]:
            assert len(e["returns"]) == 2
            # Pendulum-v1's return per 200-step episode lies in [-16.3 * 200, 0].
            assert all(-3300 < r <= 0 for r in e["returns"]), (agent, e["returns"])
            assert math.isclose(e["mean_return"], float(np.mean(e["returns"])))
        walls = [e["wall_s"] for e in result["evaluations"]]
        assert 0 < walls[0] and walls == sorted(walls), (agent, walls)
        assert result["peak_rss_mib"] > 50
        assert result["settings"] == peers.settings(bench, agent)


def test_a_finished_run_is_not_run_again(quick_run: Path):
    again = peers_cli("run", "--quick", "--env", "Pendulum-v1", "--seeds", "1", "--out",
                      str(quick_run))
    assert again.returncode == 0, again.stderr
    assert "0 runs to do" in again.stderr


def test_a_run_of_other_settings_is_refused(quick_run: Path, tmp_path: Path):
    bench = peers.quick(peers.BENCHES["Pendulum-v1"])
    source = peers.result_path(quick_run, bench, "sac-state", 1)
    out = tmp_path / "out"
    copy = peers.result_path(out, bench, "sac-state", 1)
    copy.parent.mkdir(parents=True)
    result = json.loads(source.read_text())
    result["settings"]["budget"] = 123
    copy.write_text(json.dumps(result))
    refused = peers_cli("run", "--quick", "--env", "Pendulum-v1", "--agents", "sac-state",
                        "--seeds", "1", "--out", str(out))
    assert refused.returncode != 0
    assert "other settings" in refused.stderr


def test_a_p2t_result_says_what_made_it_and_another_learners_is_refused_as_stale(
        quick_run: Path, tmp_path: Path):
    bench = peers.quick(peers.BENCHES["Pendulum-v1"])
    made = json.loads(peers.result_path(quick_run, bench, "p2t", 1).read_text())
    assert made["p2t"]["commit"] == peers.p2t_commit()
    assert made["p2t"]["learner"] == peers.p2t_learner() is not None
    assert len(made["p2t"]["config_sha256"]) == 64
    out = tmp_path / "out"
    copy = peers.result_path(out, bench, "p2t", 1)
    copy.parent.mkdir(parents=True)
    args = ("run", "--quick", "--env", "Pendulum-v1", "--agents", "p2t", "--seeds", "1",
            "--out", str(out))
    # Another commit with the same learner files (a commit of docs or results) stands.
    made["p2t"]["commit"] = "0" * 40
    copy.write_text(json.dumps(made))
    kept = peers_cli(*args)
    assert kept.returncode == 0 and "0 runs to do" in kept.stderr, kept.stderr
    made["p2t"]["learner"] = "f" * 16
    copy.write_text(json.dumps(made))
    refused = peers_cli(*args)
    assert refused.returncode != 0
    assert "is stale: p2t at 000000000000 made it with other learner files" in refused.stderr, \
        refused.stderr
    kept = peers_cli(*args, "--accept-stale")
    assert kept.returncode == 0 and "0 runs to do" in kept.stderr, kept.stderr
    page = tmp_path / "page" / "peers.md"
    assert peers_cli("report", "--quick", "--out", str(out), "--page", str(page)).returncode == 0
    assert "**Stale** for this checkout (seeds 1)" in page.read_text()


def test_a_result_without_a_maker_is_stale():
    assert "does not say" in peers.stale_reason({"agent": "p2t"}, "abc")
    assert peers.stale_reason({"agent": "sac-state"}, "abc") is None
    fresh = {"agent": "p2t", "p2t": {"commit": "abc"}}
    assert peers.stale_reason(fresh, "abc") is None
    changed = {"agent": "p2t", "p2t": {"commit": "abc+changes-123"}}
    assert peers.stale_reason(changed, "abc+changes-123") is None
    assert "uncommitted" in peers.stale_reason(changed, "abc+changes-456")
    assert "uncommitted" in peers.stale_reason(changed, "abc")
    # A result from before results named their learner: its commit's learner files are read
    # from this checkout's history, and one it does not hold is stale.
    assert "other learner files" in peers.stale_reason(
        {"agent": "p2t", "p2t": {"commit": "0" * 40}}, "abc", peers.p2t_learner())


def test_a_result_names_the_checkout_its_run_began_with(tmp_path: Path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.toml").write_text("seed = 1\n")
    began = peers.provenance(tmp_path, "abc", "def")
    assert (began["commit"], began["learner"]) == ("abc", "def"), \
        "a commit made while the run went on does not stand for it"
    now = peers.provenance(tmp_path)
    assert (now["commit"], now["learner"]) == (peers.p2t_commit(), peers.p2t_learner())
    assert began["config_sha256"] == now["config_sha256"] is not None


def test_the_learner_is_its_files_and_not_the_commit(tmp_path: Path):
    repo = tmp_path / "repo"
    (repo / "src").mkdir(parents=True)
    (repo / "docs").mkdir()

    def commit(path: str, text: str) -> str:
        (repo / path).write_text(text)
        for args in (["add", "-A"], ["-c", "user.name=t", "-c", "user.email=t@t", "commit",
                                     "-q", "-m", path]):
            subprocess.run(["git", "-C", str(repo), *args], check=True)
        return peers.git("rev-parse", "HEAD", repository=repo)

    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    first = commit("src/lib.rs", "fn a() {}")
    docs = commit("docs/x.md", "words")
    code = commit("src/lib.rs", "fn b() {}")
    learners = [peers.learner_at(c, repository=repo) for c in (first, docs, code)]
    assert learners[0] is not None and learners[0] == learners[1] != learners[2]
    assert peers.learner_at("0" * 40, repository=repo) is None
    assert len(peers.learner_at("HEAD")) == 16


def test_the_report_has_every_agent(quick_run: Path, tmp_path: Path):
    page = tmp_path / "page" / "peers.md"
    done = peers_cli("report", "--quick", "--out", str(quick_run), "--page", str(page))
    assert done.returncode == 0, done.stdout + done.stderr
    text = page.read_text()
    for label in ("p2t (from pixels)", "SAC from the state", "SAC from pixels"):
        assert f"| {label} | 1 |" in text
    assert "p2t against SAC from the state" in text
    assert (page.parent / "peers_pendulum_v1.png").stat().st_size > 10_000


def test_a_p2t_setting_is_run_with_and_recorded_and_a_result_without_it_is_not_reused(
        quick_run: Path):
    bench = peers.with_p2t_settings(peers.BENCHES["Pendulum-v1"], ["nmpc.cost=goal+reward"])
    assert bench.p2t_overrides[-1] == "nmpc.cost=goal+reward"
    assert peers.settings(bench, "p2t")["p2t_overrides"] == ["nmpc.cost=goal+reward"]
    assert peers.settings(bench, "sac-state")["p2t_overrides"] == []
    refused = peers_cli("run", "--quick", "--env", "Pendulum-v1", "--agents", "p2t", "--seeds",
                        "1", "--out", str(quick_run), "--p2t-set", "nmpc.cost=goal+reward")
    assert refused.returncode != 0 and "other settings" in refused.stderr
    bad = peers_cli("run", "--p2t-set", "nmpc.cost")
    assert bad.returncode != 0 and "KEY=VALUE" in bad.stderr


def test_bad_arguments_are_refused_with_the_fix():
    bad = peers_cli("run", "--agents", "ppo")
    assert bad.returncode == 2 and "choose from p2t, sac-state, sac-pixels" in bad.stderr
    empty = peers_cli("report", "--out", "/nonexistent/peers")
    assert empty.returncode == 1 and "no finished runs" in empty.stdout


def test_p2t_is_evaluated_at_the_first_trial_to_reach_each_multiple_and_at_the_budget():
    bench = peers.BENCHES["dm_control/pendulum-swingup-v0"]
    assert (bench.budget, bench.eval_every) == (100_000, 10_000)
    evaluated, last = [], 0
    # Trial 1 rests on 5 000 steps, and every trial after it on 5 000 more (its own data
    # episodes chose its model); one of 7 500 more is a longer trial.
    for steps in (5_000, 15_000, 20_000, 25_000, 32_500, 37_500, 40_000, 100_000, 105_000):
        if peers.evaluation_due(steps, last, bench):
            evaluated.append(steps)
            last = steps
    assert evaluated == [15_000, 20_000, 32_500, 40_000, 100_000]
    pendulum = peers.BENCHES["Pendulum-v1"]
    every = [s for s in range(1_000, 21_000, 1_000) if peers.evaluation_due(s, s - 1_000, pendulum)]
    assert every == list(range(1_000, 21_000, 1_000)), "p2t's every trial on Pendulum-v1"


def test_the_cart_pole_is_posed_as_a_new_user_poses_it():
    bench = peers.BENCHES["dm_control/cartpole-swingup-v0"]
    assert bench.frame_skip == 20 and bench.budget == 100_000
    assert "dm_control/cartpole-swingup-v0" not in __import__("p2t").KNOWN
    assert bench.p2t_overrides == ()


def test_the_published_curves_give_their_papers_figures():
    import statistics

    import report

    for env_id in ("dm_control/pendulum-swingup-v0", "dm_control/cartpole-swingup-v0"):
        curves = report.published(peers.BENCHES[env_id])
        assert set(curves) == {"DreamerV3", "DrQ-v2", "MR.Q"}, env_id
        for entry in curves.values():
            assert len(entry["source"]["commit"]) == 40 and entry["source"]["path"]
            for curve in entry["seeds"].values():
                assert curve["steps"] == sorted(curve["steps"]) and curve["steps"][-1] <= 150_000
    mrq = list(report.published(peers.BENCHES["dm_control/pendulum-swingup-v0"])["MR.Q"]
               ["seeds"].values())
    # MR.Q's median seed first reaches 700 at 75 000 steps, and the median at 50 000 is 42.
    assert report.median_or_none([report.first_at(c, 700.0) for c in mrq]) == 75_000
    assert round(statistics.median(report.score_at(c, 50_000) for c in mrq)) == 42
    lines = "\n".join(report.published_lines(peers.BENCHES["dm_control/pendulum-swingup-v0"],
                                              report.published(peers.BENCHES[
                                                  "dm_control/pendulum-swingup-v0"])))
    assert "| MR.Q (published) | 10 | 42 (" in lines and "| 75 000 |" in lines


def test_episodes_that_end_together_are_one_published_evaluation():
    import report

    curve = {"steps": [8002, 8004, 8016, 16018, 30000], "scores": [1.0, 3.0, 8.0, 5.0, 7.0]}
    assert report.as_evaluations(curve) == {"steps": [8016, 16018, 30000],
                                            "scores": [4.0, 5.0, 7.0]}
    dreamer = report.published(peers.BENCHES["dm_control/pendulum-swingup-v0"])["DreamerV3"]
    # Its 8 parallel environments end their episodes together: one score per 8 episodes.
    first = next(iter(dreamer["seeds"].values()))
    assert first["steps"][:2] == [8016, 16032]


def test_the_published_curves_are_read_from_each_source_as_its_axis_counts(tmp_path: Path):
    import gzip

    import published

    tasks = published.TASKS.values()
    dreamer = tmp_path / "dreamerv3.json.gz"
    dreamer.write_bytes(gzip.compress(json.dumps(
        [{"task": d, "seed": s, "xs": [8002, 160_000], "ys": [3, 7.25]}
         for d, _, _ in tasks for s in (1, 0)]).encode()))
    drq = tmp_path / "drqv2"
    drq.mkdir()
    for _, task, _ in tasks:
        (drq / f"dmc_{task}.csv").write_text(
            "frame,episode_reward,seed\n20000,5.04,2\n0,1.0,2\n0,2.0,10\n")
    mrq = tmp_path / "mrq.txt"
    mrq.write_text("".join(
        f"{'-' * 20}\nEnv: {env}\nTimestep\tSeed 0\t\tSeed 1\n0\t\t1.5\t\t2.0\n"
        f"80000\t\t9.0\t\t8.0\n" for _, _, env in tasks) + "-" * 20 + "\n")
    curves = published.build(dreamer, drq, mrq)["curves"]
    assert set(curves) == set(published.TASKS)
    reacher = curves["dm_control/reacher-easy-v0"]
    # DreamerV3's frames are environment steps already; the cut drops 160 000.
    assert list(reacher["DreamerV3"]["seeds"]) == ["0", "1"]
    assert reacher["DreamerV3"]["seeds"]["0"] == {"steps": [8002], "scores": [3.0]}
    # DrQ-v2's rows are sorted by frame, its seeds by number, not by text.
    assert list(reacher["DrQ-v2"]["seeds"]) == ["2", "10"]
    assert reacher["DrQ-v2"]["seeds"]["2"] == {"steps": [0, 20000], "scores": [1.0, 5.0]}
    assert reacher["DrQ-v2"]["source"]["path"] == "curves/dmc_reacher_easy.csv"
    # MR.Q's timesteps are of action repeat 2: 80 000 of them are 160 000 steps, past the cut.
    assert reacher["MR.Q"]["seeds"] == {"0": {"steps": [0], "scores": [1.5]},
                                        "1": {"steps": [0], "scores": [2.0]}}


def test_decisions_hold_the_action_and_sum_the_rewards():
    raw = gym.make("Pendulum-v1")
    held = peers.Decisions(gym.make("Pendulum-v1"), 4)
    raw.reset(seed=3)
    held.reset(seed=3)
    action = np.array([0.7], dtype=np.float32)
    total = sum(raw.step(action)[1] for _ in range(4))
    _, reward, _, _, _ = held.step(action)
    assert math.isclose(reward, total, rel_tol=1e-12)
    # 200 steps = 50 decisions of 4, the last one truncated.
    for i in range(49):
        *_, truncated, _ = held.step(action)
        assert truncated == (i == 48)


def test_frames_stack_the_newest_gray_frames():
    env = peers.Frames(peers.Decisions(gym.make("Pendulum-v1", render_mode="rgb_array"), 4), 40)
    first, _ = env.reset(seed=0)
    assert first.shape == (3, 40, 40) and first.dtype == np.uint8
    assert (first[0] == first[2]).all()
    moved, *_ = env.step(np.array([2.0], dtype=np.float32))
    assert (moved[1] == first[2]).all() and not (moved[2] == first[2]).all()


def test_the_evaluation_starts_are_the_same_for_everyone():
    env = gym.make("Pendulum-v1")
    zero = lambda _obs: np.zeros(1, dtype=np.float32)  # noqa: E731
    assert peers.evaluate(env, lambda: None, zero, 3) == peers.evaluate(env, lambda: None, zero, 3)
    starts = []
    for i in range(3):
        obs, _ = env.reset(seed=peers.EVAL_SEED + i)
        starts.append(obs)
    assert not np.allclose(starts[0], starts[1])


def test_a_run_is_claimed_once_and_a_dead_claim_is_taken_over(tmp_path: Path):
    marker = tmp_path / "running"
    assert peers.claim(marker)
    assert not peers.claim(marker), "this live process holds it"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    marker.write_text(str(dead.pid))
    assert peers.claim(marker)
    assert marker.read_text() == str(os.getpid())
