"""Writes ``published.json``: the published learning curves from pixels of DreamerV3, DrQ-v2 and
MR.Q on dm_control tasks, per seed, read from their authors' released score files and cut to at
most 150 000 environment steps (steps of the 1000-step episode).

The sources, at the commits recorded in each entry:

- DreamerV3: ``danijar/dreamerv3``, ``scores/dmc_vision-dreamerv3.json.gz`` (a gzipped JSON list
  of runs, each with ``task``, ``seed``, ``xs`` and ``ys``);
- DrQ-v2: ``facebookresearch/drqv2``, ``curves/dmc_<task>.csv`` (one CSV per task, with
  columns ``seed``, ``frame`` and ``episode_reward``);
- MR.Q: ``facebookresearch/MRQ``, ``results/dmc-visual_results.txt`` (per task an ``Env:``
  line, then a table of ``Timestep`` against ``Seed 0`` ... ``Seed 9``).

Each source may be given as a git directory (a clone, or its ``.git``, or a bare repository:
the file is read at the recorded commit), as a checkout (the file is read at its path under
it), or, for DreamerV3 and MR.Q, as the file itself; DrQ-v2's may also be the folder holding its
CSV files. Scores are rounded to one decimal. Run from the repository root:

    python3 benchmarks/peers/published.py --dreamerv3 PATH --drqv2 PATH --mrq PATH \\
        [--out benchmarks/peers/published.json]
"""

from __future__ import annotations

import argparse
import csv
import gzip
import io
import json
import subprocess
from pathlib import Path

MAX_STEPS = 150_000

TASKS = {
    # The environment's id: its name in DreamerV3's, DrQ-v2's and MR.Q's files.
    "dm_control/pendulum-swingup-v0": ("dmc_pendulum_swingup", "pendulum_swingup",
                                       "Dmc-visual-pendulum-swingup"),
    "dm_control/cartpole-swingup-v0": ("dmc_cartpole_swingup", "cartpole_swingup",
                                       "Dmc-visual-cartpole-swingup"),
    "dm_control/reacher-easy-v0": ("dmc_reacher_easy", "reacher_easy",
                                   "Dmc-visual-reacher-easy"),
}

NOTE = ("Published learning curves from pixels (dm_control visual tasks) of DreamerV3, DrQ-v2 "
        "and MR.Q, per seed, read from the authors' released score files and cut to at most "
        "150 000 environment steps (steps of the 1000-step episode).")

DREAMERV3 = {
    "repository": "danijar/dreamerv3",
    "commit": "e3f02248693a79dc8b0ebd62c93683888ddaccfe",
    "path": "scores/dmc_vision-dreamerv3.json.gz",
    "unit": "x ('xs') counts environment frames, i.e. steps of the 1000-step dm_control episode "
            "with action repeat 2 already multiplied in (the same files put Atari100k at 400k "
            "frames); no conversion. Scores ('ys') are training-episode returns, one per episode "
            "(8 parallel envs, so blocks of 8 episodes about 8016 steps apart; the counter "
            "includes each episode's reset step), not separate evaluations.",
}

DRQV2 = {
    "repository": "facebookresearch/drqv2",
    "commit": "c0c650b76c6e5d22a7eb5f2edffd1440fe94f8ef",
    "path": "curves/dmc_{task}.csv",
    "unit": "x ('frame') counts environment frames = steps of the 1000-step episode (train.py: "
            "global_frame = global_step * action_repeat, action_repeat 2); no conversion. Scores "
            "('episode_reward') are evaluation returns every 20 000 frames.",
}

MRQ = {
    "repository": "facebookresearch/MRQ",
    "commit": "8a44a7d4b1cf117e5da4bf8214d35b02aa68d68b",
    "path": "results/dmc-visual_results.txt",
    "unit": "x ('Timestep') counts agent steps with action repeat 2 (env_preprocessing.py: "
            "max_ep_timesteps = 1000 // action_repeat; 500k timesteps = 1M frames); converted to "
            "environment steps as 2 * Timestep. Scores are evaluation returns every 5 000 "
            "timesteps (10 000 environment steps).",
}
MRQ_STEPS_PER_TIMESTEP = 2


def read_source(given: Path, commit: str, path: str) -> bytes:
    """The bytes of ``path`` at ``commit`` where ``given`` is a git directory, else of ``path``
    under ``given``, else of ``given`` itself (a file, or a folder holding ``path``'s file)."""
    if given.is_file():
        return given.read_bytes()
    for git_dir in (given, given / ".git"):
        if (git_dir / "HEAD").is_file() and (git_dir / "objects").is_dir():
            return subprocess.run(["git", f"--git-dir={git_dir}", "show", f"{commit}:{path}"],
                                  check=True, capture_output=True).stdout
    for candidate in (given / path, given / Path(path).name):
        if candidate.is_file():
            return candidate.read_bytes()
    raise FileNotFoundError(f"{path} in {given}")


def curve(points: list[tuple[int, float]]) -> dict[str, list]:
    """A seed's curve from its (environment steps, score) points, cut at ``MAX_STEPS``."""
    kept = [(x, s) for x, s in points if x <= MAX_STEPS]
    return {"steps": [x for x, _ in kept], "scores": [round(float(s), 1) for _, s in kept]}


def entry(source: dict[str, str], seeds: dict[str, dict[str, list]], **fill: str) -> dict:
    return {"source": {**source, "path": source["path"].format(**fill)}, "seeds": seeds}


def dreamerv3(data: bytes, task: str) -> dict[str, dict[str, list]]:
    runs = [r for r in json.loads(gzip.decompress(data)) if r["task"] == task]
    return {str(r["seed"]): curve(list(zip(r["xs"], r["ys"])))
            for r in sorted(runs, key=lambda r: r["seed"])}


def drqv2(data: bytes) -> dict[str, dict[str, list]]:
    points: dict[str, list[tuple[int, float]]] = {}
    for row in csv.DictReader(io.StringIO(data.decode())):
        points.setdefault(row["seed"], []).append((int(row["frame"]),
                                                   float(row["episode_reward"])))
    return {seed: curve(sorted(p)) for seed, p in sorted(points.items(),
                                                         key=lambda kv: int(kv[0]))}


def mrq(data: bytes, env: str) -> dict[str, dict[str, list]]:
    lines = iter(data.decode().splitlines())
    for line in lines:
        if line.strip() == f"Env: {env}":
            break
    else:
        raise KeyError(env)
    header = next(lines).split("\t")
    seeds = [name.removeprefix("Seed ").strip() for name in header[1:] if name.strip()]
    points: dict[str, list[tuple[int, float]]] = {seed: [] for seed in seeds}
    for line in lines:
        if not line.strip() or line.startswith("-"):
            break
        timestep, *scores = line.split()
        for seed, score in zip(seeds, scores, strict=True):
            points[seed].append((MRQ_STEPS_PER_TIMESTEP * int(timestep), float(score)))
    return {seed: curve(p) for seed, p in points.items()}


def build(dreamerv3_source: Path, drqv2_source: Path, mrq_source: Path) -> dict:
    dreamer_data = read_source(dreamerv3_source, DREAMERV3["commit"], DREAMERV3["path"])
    mrq_data = read_source(mrq_source, MRQ["commit"], MRQ["path"])
    curves = {}
    for env_id, (dreamer_task, drq_task, mrq_env) in TASKS.items():
        drq_data = read_source(drqv2_source, DRQV2["commit"],
                               DRQV2["path"].format(task=drq_task))
        curves[env_id] = {
            "DreamerV3": entry(DREAMERV3, dreamerv3(dreamer_data, dreamer_task)),
            "DrQ-v2": entry(DRQV2, drqv2(drq_data), task=drq_task),
            "MR.Q": entry(MRQ, mrq(mrq_data, mrq_env)),
        }
    return {"note": NOTE, "curves": curves}


def dumps(value, indent: int = 0) -> str:
    """JSON with two-space indents, each list of numbers on one line."""
    if isinstance(value, dict) and value:
        pad = "  " * (indent + 1)
        items = [f"{pad}{json.dumps(k)}: {dumps(v, indent + 1)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + "  " * indent + "}"
    return json.dumps(value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dreamerv3", type=Path, required=True,
                        help="danijar/dreamerv3's git directory or checkout, or the scores file")
    parser.add_argument("--drqv2", type=Path, required=True,
                        help="facebookresearch/drqv2's git directory or checkout, or its curves")
    parser.add_argument("--mrq", type=Path, required=True,
                        help="facebookresearch/MRQ's git directory or checkout, or the results "
                             "file")
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).resolve().parent / "published.json")
    args = parser.parse_args()
    args.out.write_text(dumps(build(args.dreamerv3, args.drqv2, args.mrq)) + "\n")


if __name__ == "__main__":
    main()
