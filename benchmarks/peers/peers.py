"""p2t beside Stable-Baselines3 on the same environments, budgets and evaluation.

    python benchmarks/peers/peers.py run [--env ENV ...] [--agents A,B] [--seeds 1..5]
                                         [--out runs/peers] [--jobs 2] [--quick]
    python benchmarks/peers/peers.py report [--out runs/peers] [--page docs/peers.md]

``run`` alone is the whole comparison (seeds 1-5 on Pendulum-v1, 1-3 on dm_control's
pendulum and cart-pole swing-ups); ``--quick`` a smoke version of about a minute.

Three agents learn each environment (``AGENTS``): SAC from the state, SAC from the frames p2t
sees, and p2t. Every agent of an environment gets the same budget of environment steps per
seed and is scored at the same steps by one evaluator (:func:`evaluate`): the mean return of
``EVAL_EPISODES`` whole episodes from ``env.reset(seed=EVAL_SEED + i)``, the same starts for
every agent and seed. Each (environment, agent, seed) runs in a process of its own, so that
its peak memory is its own; it writes ``result.json`` when done, and a run that has one is
not run again (``run`` is resumable by seed). ``report`` writes the table and figures.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from collections import deque
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Callable, Optional

import gymnasium as gym
import numpy as np

# The comparison's definitions, here too for those who import this module (its tests).
from benches import AGENTS, BENCHES, EVAL_EPISODES, EVAL_SEED, FRAME_STACK, Bench, quick  # noqa: F401
from provenance import git, learner_at, p2t_commit, p2t_learner, provenance, stale_reason  # noqa: F401
from report import write_report

# ---------------------------------------------------------------------------------------
# Environments


def make_env(env_id: str) -> gym.Env:
    """The environment as p2t makes it (``p2t.make``: dm_control's tasks through Shimmy, 64×64
    frames, their 1 000-step episodes as a time limit), rendering frames."""
    import p2t

    return p2t.make(env_id)


def goal_frame(bench: Bench) -> np.ndarray:
    """The frame of the goal p2t steers to: its pose where the bench gives one, else
    ``p2t.KNOWN``'s (the pole upright at rest)."""
    import p2t

    env = make_env(bench.env_id)
    if bench.goal_pose is not None:
        return p2t.dm_control_pose(dict(bench.goal_pose))(env)
    return p2t.KNOWN[bench.env_id].target(env)


class Decisions(gym.Wrapper):
    """Holds each action for ``skip`` environment steps; the reward is their sum."""

    def __init__(self, env: gym.Env, skip: int):
        super().__init__(env)
        self.skip = skip

    def step(self, action):
        total = 0.0
        for _ in range(self.skip):
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            if terminated or truncated:
                break
        return obs, total, terminated, truncated, info


class Frames(gym.Wrapper):
    """Observations of the last ``FRAME_STACK`` rendered frames, each as p2t reads it
    (gray, ``side`` × ``side``), as uint8 channels."""

    def __init__(self, env: gym.Env, side: int):
        super().__init__(env)
        self.side = side
        self.stack: deque[np.ndarray] = deque(maxlen=FRAME_STACK)
        self.observation_space = gym.spaces.Box(0, 255, (FRAME_STACK, side, side), np.uint8)

    def frame(self) -> np.ndarray:
        import p2t

        gray = p2t.frame(self.env.render(), self.side)
        return np.round(gray * 255.0).astype(np.uint8)

    def reset(self, **kwargs):
        _, info = self.env.reset(**kwargs)
        first = self.frame()
        for _ in range(FRAME_STACK):
            self.stack.append(first)
        return np.stack(self.stack), info

    def step(self, action):
        _, reward, terminated, truncated, info = self.env.step(action)
        self.stack.append(self.frame())
        return np.stack(self.stack), reward, terminated, truncated, info


def agent_env(bench: Bench, agent: str) -> gym.Env:
    """The environment as ``agent`` acts in it: state SAC at every step, from the flat state;
    pixel SAC and p2t once a decision."""
    env = make_env(bench.env_id)
    if agent == "sac-state":
        return gym.wrappers.FlattenObservation(env) if isinstance(
            env.observation_space, gym.spaces.Dict
        ) else env
    env = Decisions(env, bench.frame_skip)
    return Frames(env, bench.side) if agent == "sac-pixels" else env


# ---------------------------------------------------------------------------------------
# Evaluation: one protocol for every agent


def evaluate(env: gym.Env, reset: Callable[[], None], act: Callable[[Any], np.ndarray],
             episodes: int) -> list[float]:
    """The return of each of ``episodes`` whole episodes from ``reset(seed=EVAL_SEED + i)``."""
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED + i)
        reset()
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(obs))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return returns


@dataclass
class Evaluation:
    env_steps: int
    wall_s: float
    """Seconds of learning behind the evaluated policy, evaluations excluded."""
    mean_return: float
    returns: list[float]
    cost_agreement: Optional[float] = None
    """p2t's diagnostic of its trial (``trials.csv``): Spearman's ρ of each trained-on frame's
    feature distance to the goal against minus its reward. Near 0, the cost it minimises does
    not lead to the goal."""


# ---------------------------------------------------------------------------------------
# Agents


def run_sac(bench: Bench, agent: str, seed: int, threads: int) -> list[Evaluation]:
    import torch

    # torch's optimisers import Triton when first made. Triton's LLVM loaded after Mesa's (the
    # software EGL that MuJoCo renders with) crashes the process; loaded first, both work.
    import torch._dynamo  # noqa: F401
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger

    torch.set_num_threads(threads)
    skip = 1 if agent == "sac-state" else bench.frame_skip
    budget = bench.budget_of(agent)
    env = agent_env(bench, agent)
    eval_env = agent_env(bench, agent)
    policy = "MlpPolicy" if agent == "sac-state" else "CnnPolicy"
    model = SAC(policy, env, seed=seed, device="cpu", buffer_size=budget // skip, verbose=0,
                **bench.sac)
    # No log output: SB3's default logger makes a /tmp/SB3-<time> folder per run, even silent.
    model.set_logger(Logger(folder=None, output_formats=[]))
    evaluations: list[Evaluation] = []

    class EvalAtSteps(BaseCallback):
        def __init__(self):
            super().__init__()
            self.start = time.perf_counter()
            self.paused = 0.0

        def _on_step(self) -> bool:
            steps = self.num_timesteps * skip
            if steps % bench.eval_every == 0:
                t = time.perf_counter()
                returns = evaluate(
                    eval_env,
                    lambda: None,
                    lambda obs: model.predict(obs, deterministic=True)[0],
                    bench.eval_episodes,
                )
                evaluations.append(Evaluation(steps, t - self.start - self.paused,
                                              float(np.mean(returns)), returns))
                progress(bench, agent, seed, evaluations[-1])
                self.paused += time.perf_counter() - t
            return True

    model.learn(total_timesteps=budget // skip, callback=EvalAtSteps())
    return evaluations


def run_p2t(bench: Bench, seed: int, folder: Path) -> list[Evaluation]:
    import p2t

    env = make_env(bench.env_id)
    target = goal_frame(bench)
    # p2t's own evaluation (10 episodes a trial, from its own seeded starts) is replaced by the
    # shared one below; each of its episodes has its own stream, so learning is unchanged.
    overrides = ["test_episodes=1", *bench.p2t_overrides]
    eval_env = agent_env(bench, "p2t")
    evaluations = []
    # A run interrupted before its result was written starts again: its earlier trials' models,
    # which the evaluations need, are gone.
    shutil.rmtree(folder / "run", ignore_errors=True)
    # p2t keeps its newest model only: the run is extended a trial at a time (as calling
    # p2t.learn again with more trials does, giving the numbers of an uninterrupted run), and
    # the first trial's model to reach each multiple of eval_every is evaluated before the
    # next trial, at the steps its trials.csv counts whole (its own episodes that chose its
    # model included); a model resting on more steps than the budget is not evaluated, and
    # ends the run.
    trials = 0
    last_evaluated = 0
    while True:
        trials += 1
        p2t.learn(env, out=folder / "run", seed=seed, trials=trials,
                  frame_skip=bench.frame_skip, target=target,
                  overrides=overrides, quiet=True)
        with open(folder / "run" / "trials.csv", newline="") as f:
            records = list(csv.DictReader(f))
        steps = int(records[-1]["env_steps"])
        if steps > bench.budget:
            break
        if not evaluation_due(steps, last_evaluated, bench):
            continue
        last_evaluated = steps
        controller = p2t.Controller(p2t.Model.load(folder / "run"), target)
        returns = evaluate(eval_env, controller.reset,
                           lambda _: controller.act(eval_env.render()), bench.eval_episodes)
        agreement = records[-1].get("cost_agreement")
        evaluations.append(Evaluation(steps, learning_seconds(records),
                                      float(np.mean(returns)), returns,
                                      float(agreement) if agreement else None))
        progress(bench, "p2t", seed, evaluations[-1])
        if evaluations[-1].env_steps == bench.budget:
            break
    return evaluations


def evaluation_due(steps: int, last_evaluated: int, bench: Bench) -> bool:
    """Whether p2t's model resting on ``steps`` is evaluated, the last evaluated resting on
    ``last_evaluated`` (0: none yet): the first model to reach each multiple of
    ``eval_every`` is, and the one at the budget; one past the budget is not."""
    if steps > bench.budget:
        return False
    return steps == bench.budget or steps // bench.eval_every > last_evaluated // bench.eval_every


def learning_seconds(records: list[dict[str, str]]) -> float:
    """Seconds of learning behind the newest trial's model, from p2t's own timings: every
    earlier trial whole (PCA, training, episodes), then this trial's PCA and training."""
    done = sum(
        float(r[k]) for r in records[:-1] for k in ("pca_seconds", "train_seconds", "control_seconds")
    )
    return done + float(records[-1]["pca_seconds"]) + float(records[-1]["train_seconds"])


def progress(bench: Bench, agent: str, seed: int, e: Evaluation) -> None:
    print(f"{bench.env_id} {agent} seed {seed}: {e.env_steps:>6} steps, {e.wall_s:7.1f} s, "
          f"return {e.mean_return:8.1f}", file=sys.stderr, flush=True)


def run_one(bench: Bench, agent: str, seed: int, folder: Path, threads: int) -> dict[str, Any]:
    """One agent on one environment and seed, in this process; its result."""
    folder.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    # The checkout as the run starts: it may be committed to while the run takes its minutes,
    # and the result is of the learner that began it.
    checkout = (p2t_commit(), p2t_learner()) if agent == "p2t" else None
    if agent == "p2t":
        evaluations = run_p2t(bench, seed, folder)
    else:
        evaluations = run_sac(bench, agent, seed, threads)
    made_by = {"p2t": provenance(folder, *checkout)} if checkout else {}
    return {
        "env": bench.env_id,
        "agent": agent,
        "seed": seed,
        **made_by,
        "settings": settings(bench, agent),
        "evaluations": [asdict(e) for e in evaluations],
        "process_wall_s": time.perf_counter() - start,
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "threads": threads,
        "cpu": cpu_name(),
    }


def settings(bench: Bench, agent: str) -> dict[str, Any]:
    """What a result depends on: a result with other settings is not reused."""
    return {
        "budget": bench.budget_of(agent),
        "eval_every": bench.eval_every,
        "eval_episodes": bench.eval_episodes,
        "frame_skip": 1 if agent == "sac-state" else bench.frame_skip,
        "side": bench.side,
        "p2t_overrides": list(bench.p2t_overrides) if agent == "p2t" else [],
        "sac": bench.sac if agent != "p2t" else {},
        # Only where the bench poses its goal itself, so that the results of the others match.
        **({"goal_pose": dict(bench.goal_pose)} if bench.goal_pose and agent == "p2t" else {}),
    }


def cpu_name() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


# ---------------------------------------------------------------------------------------
# The command line


def parse_seeds(text: str) -> list[int]:
    """``--seeds`` as p2t's own commands read it (``1..5``, ``1,4,7``)."""
    from p2t.learning import parse_seeds as p2t_parse_seeds

    try:
        return p2t_parse_seeds(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def result_path(out: Path, bench: Bench, agent: str, seed: int) -> Path:
    return out / bench.slug / agent / f"seed-{seed}" / "result.json"


def pending(out: Path, bench: Bench, agent: str, seed: int, accept_stale: bool = False) -> bool:
    """Whether this run still has to be done; a finished one of other settings is an error, and
    so is a p2t result another p2t made (stale), unless ``accept_stale``."""
    path = result_path(out, bench, agent, seed)
    if not path.is_file():
        return True
    result = json.loads(path.read_text())
    saved = result["settings"]
    if saved != settings(bench, agent):
        raise SystemExit(
            f"error: {path} holds a run of other settings ({saved}); use another --out, or "
            "remove it to run it again"
        )
    reason = stale_reason(result, p2t_commit(), p2t_learner())
    if reason and not accept_stale:
        raise SystemExit(
            f"error: {path} is stale: {reason}; remove it to run it again, or pass "
            "--accept-stale to keep it (the report marks it stale)"
        )
    return False


def command_run(args: argparse.Namespace) -> int:
    benches = [with_p2t_settings(BENCHES[e], args.p2t_set) for e in args.env]
    if args.quick:
        benches = [quick(b) for b in benches]
    out = Path(args.out)
    jobs = [(b, a, s) for b in benches for a in args.agents for s in (args.seeds or b.seeds)
            if pending(out, b, a, s, args.accept_stale)]
    print(f"{len(jobs)} runs to do in {out} ({args.jobs} at a time)", file=sys.stderr)
    threads = args.threads or max(1, (os.cpu_count() or 1) // args.jobs)
    running: list[tuple[subprocess.Popen, str]] = []
    failed = []
    while jobs or running:
        while jobs and len(running) < args.jobs:
            bench, agent, seed = jobs.pop(0)
            cmd = [sys.executable, __file__, "one", "--env", bench.env_id, "--agent", agent,
                   "--seed", str(seed), "--out", str(out), "--threads", str(threads)]
            if args.quick:
                cmd.append("--quick")
            if args.accept_stale:
                cmd.append("--accept-stale")
            for setting in args.p2t_set:
                cmd += ["--p2t-set", setting]
            env = {**os.environ, "RAYON_NUM_THREADS": str(threads),
                   "OMP_NUM_THREADS": str(threads)}
            running.append((subprocess.Popen(cmd, env=env), f"{bench.env_id} {agent} {seed}"))
        time.sleep(0.5)
        for proc, name in list(running):
            if proc.poll() is not None:
                running.remove((proc, name))
                if proc.returncode != 0:
                    failed.append(name)
    if failed:
        print(f"error: failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


def claim(marker: Path) -> bool:
    """Takes the run whose marker this is for this process, unless a live process holds it (a
    marker left by a killed run is taken over)."""
    try:
        with open(marker, "x") as f:
            f.write(str(os.getpid()))
        return True
    except FileExistsError:
        try:
            os.kill(int(marker.read_text()), 0)
            return False
        except PermissionError:
            return False
        except (ProcessLookupError, ValueError):
            marker.write_text(str(os.getpid()))
            return True


def with_p2t_settings(bench: Bench, settings: list[str]) -> Bench:
    """``bench`` with p2t also run under ``settings`` (``KEY=VALUE``, the keys of a run's
    config.toml), which its results record: a result made without them is not reused."""
    bad = [s for s in settings if "=" not in s]
    if bad:
        raise SystemExit(f"error: --p2t-set takes KEY=VALUE, got {bad[0]!r}")
    return replace(bench, p2t_overrides=(*bench.p2t_overrides, *settings))


def command_one(args: argparse.Namespace) -> int:
    bench = with_p2t_settings(BENCHES[args.env], args.p2t_set)
    if args.quick:
        bench = quick(bench)
    path = result_path(Path(args.out), bench, args.agent, args.seed)
    # Another `run` on the same folder may have done this run, or be doing it, since this one
    # listed it: two of them can share the work.
    if not pending(Path(args.out), bench, args.agent, args.seed, args.accept_stale):
        return 0
    path.parent.mkdir(parents=True, exist_ok=True)
    marker = path.with_name("running")
    if not claim(marker):
        print(f"{args.env} {args.agent} {args.seed}: another run is doing it", file=sys.stderr)
        return 0
    try:
        result = run_one(bench, args.agent, args.seed, path.parent, args.threads)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(result, indent=1))
        tmp.replace(path)
    finally:
        marker.unlink()
    return 0


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run the agents (skips runs already done)")
    run.add_argument("--env", action="append", choices=list(BENCHES),
                     help="environment (repeatable; default: all)")
    run.add_argument("--agents", default=",".join(AGENTS),
                     type=lambda s: [a for a in s.split(",") if a],
                     help=f"comma-separated (default: {','.join(AGENTS)})")
    run.add_argument("--seeds", type=parse_seeds,
                     help="e.g. 1..5 or 1,4 (default: 1..5 on Pendulum-v1, 1..3 on dm_control's)")
    run.add_argument("--out", help="default runs/peers (runs/peers-quick with --quick)")
    run.add_argument("--jobs", type=int, default=2, help="runs side by side")
    run.add_argument("--threads", type=int, help="threads per run (default: cores / jobs)")
    run.add_argument("--quick", action="store_true", help="a minutes-long smoke version")
    run.add_argument("--accept-stale", action="store_true",
                     help="keep p2t results another p2t commit made (reported as stale)")
    one = sub.add_parser("one", help=argparse.SUPPRESS)
    one.add_argument("--env", required=True, choices=list(BENCHES))
    one.add_argument("--agent", required=True, choices=AGENTS)
    one.add_argument("--seed", type=int, required=True)
    one.add_argument("--out", required=True)
    one.add_argument("--threads", type=int, default=1)
    one.add_argument("--quick", action="store_true")
    one.add_argument("--accept-stale", action="store_true")
    for command in (run, one):
        command.add_argument("--p2t-set", action="append", default=[], metavar="KEY=VALUE",
                             help="a setting p2t also runs with, e.g. nmpc.cost=goal+reward "
                                  "(repeatable; recorded in its results)")
    report = sub.add_parser("report", help="the table and figures of the runs in --out")
    report.add_argument("--out", help="default runs/peers (runs/peers-quick with --quick)")
    report.add_argument("--page", default="docs/peers.md")
    report.add_argument("--quick", action="store_true", help="report a --quick run")
    args = parser.parse_args(argv)
    if getattr(args, "out", None) is None:
        args.out = "runs/peers-quick" if args.quick else "runs/peers"
    if args.command == "run":
        args.env = args.env or list(BENCHES)
        bad = [a for a in args.agents if a not in AGENTS]
        if bad:
            parser.error(f"unknown agents {bad}; choose from {', '.join(AGENTS)}")
        if args.jobs < 1:
            parser.error("--jobs must be at least 1")
        return command_run(args)
    if args.command == "one":
        return command_one(args)
    return write_report(Path(args.out), Path(args.page), quick_run=args.quick)


if __name__ == "__main__":
    sys.exit(main())
