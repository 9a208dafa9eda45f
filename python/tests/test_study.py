"""Studies: local and on a Ray cluster the test starts, against the same runs made one by one;
bad input refused before anything runs."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Iterator

import pytest

import p2t
from conftest import TINY, result_columns

SEEDS = [3, 4]
HORIZONS = [5, 8]


def gym_study(tmp: Path) -> Path:
    """Two settings (NMPC horizons) × two seeds of one tiny trial on Pendulum-v1."""
    path = tmp / "gym.toml"
    sets = ", ".join(f'"{s}"' for s in TINY)
    path.write_text(
        'description = "horizon, tiny"\ngymnasium = "Pendulum-v1"\n'
        f"seeds = {SEEDS}\ntrials = 1\nset = [{sets}]\n\n"
        f'[grid]\n"nmpc.horizon" = {HORIZONS}\n'
    )
    return path


def preset_study(tmp: Path) -> Path:
    """Two settings × two seeds of one tiny trial on p2t's pendulum preset."""
    path = tmp / "preset.toml"
    sets = ", ".join(
        f'"{s}"'
        for s in [
            "episodes_per_trial=2",
            "episode_steps=15",
            "test_steps=15",
            "ddm.pca_dim=8",
            "train.max_steps=60",
            "train.init_probe_steps=20",
        ]
    )
    path.write_text(
        f'env = "pendulum"\nseeds = "1..2"\ntrials = 1\nset = [{sets}]\n\n'
        '[[setting]]\nname = "previous-torque"\n\n'
        '[[setting]]\nname = "paper"\nset = ["ddm.previous_torque=false"]\n'
    )
    return path


def numbers(out: Path) -> list[dict[str, str]]:
    """``study.csv`` without the wall time."""
    with open(out / "study.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        del row["wall_seconds"]
    return rows


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    """A Ray cluster of two CPUs on this machine, for this module's tests."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, logging_level="warning")
    yield
    ray.shutdown()


def test_a_study_gives_the_numbers_of_its_runs_made_one_by_one_locally_and_on_ray(
    tmp_path: Path, local_ray: None
) -> None:
    path = gym_study(tmp_path)
    local = p2t.study(path, tmp_path / "local", workers=2, quiet=True)
    on_ray = p2t.study(path, tmp_path / "ray", ray=True, quiet=True)
    assert local.failures == [] and on_ray.failures == []
    rows = numbers(local.out)
    assert rows == numbers(on_ray.out)
    assert [(r["setting"], r["seed"]) for r in rows] == [
        (f"nmpc.horizon={k}", str(s)) for k in HORIZONS for s in SEEDS
    ]
    for row in rows:
        horizon = row["setting"].split("=")[1]
        alone = tmp_path / f"alone-{horizon}-{row['seed']}"
        run = p2t.learn(
            "Pendulum-v1",
            out=alone,
            seed=int(row["seed"]),
            trials=1,
            overrides=[*TINY, f"nmpc.horizon={horizon}"],
            quiet=True,
        )
        assert run is not None
        in_study = local.out / row["setting"] / f"seed-{row['seed']}"
        for folder in (in_study, on_ray.out / row["setting"] / f"seed-{row['seed']}"):
            assert (folder / "config.toml").read_text() == (alone / "config.toml").read_text()
            assert result_columns((folder / "trials.csv").read_text()) == result_columns(
                (alone / "trials.csv").read_text()
            )
        assert float(row["final_score"]) == run.summary["final_score"]
        assert row["trials_done"] == "1"
    # Again: every run is skipped, and the report is the same file.
    before = (local.out / "study.csv").read_bytes(), (local.out / "summary.md").read_bytes()
    again = p2t.study(path, local.out, quiet=True)
    assert again.summary == local.summary
    assert ((local.out / "study.csv").read_bytes(), (local.out / "summary.md").read_bytes()) == before


def test_a_preset_study_on_ray_matches_the_local_one(tmp_path: Path, local_ray: None) -> None:
    path = preset_study(tmp_path)
    local = p2t.study(path, tmp_path / "local", workers=1, quiet=True)
    on_ray = p2t.study(path, tmp_path / "ray", ray=True, quiet=True)
    assert numbers(local.out) == numbers(on_ray.out)
    assert len(numbers(local.out)) == 4
    summary = json.loads((on_ray.out / "paper" / "seed-2" / "summary.json").read_text())
    assert summary["seed"] == 2 and len(summary["trials"]) == 1
    assert "| paper (`ddm.previous_torque=false`) | 2 of 2 |" in on_ray.summary


@pytest.mark.parametrize(
    "body, message",
    [
        ('gymnasium = "Pendulum-v1"\nseeds = [1]\n[grid]\n"nmpc.horizont" = [5]\n', "horizont"),
        ('gymnasium = "NoSuchEnv-v9"\nseeds = [1]\n[grid]\n"nmpc.horizon" = [5]\n', "NoSuchEnv"),
        ('gymnasium = "Pendulum-v1"\nseeds = [1]\n', "no settings"),
        ('gymnasium = "Pendulum-v1"\nseeds = [1]\n[grid]\n"nmpc.horizon" = []\n', "no values"),
        ('gymnasium = "Pendulum-v1"\nseeds = [-1]\n[grid]\n"nmpc.horizon" = [5]\n', "out of range"),
        ('env = "pendulum"\nseeds = "1..2"\n[grid]\n"train.max_stepz" = [5]\n', "max_stepz"),
    ],
)
def test_bad_studies_are_refused_before_anything_runs(
    tmp_path: Path, body: str, message: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(body)
    with pytest.raises(ValueError, match=message):
        p2t.study(path, tmp_path / "out", quiet=True)
    assert not (tmp_path / "out").exists()


def test_a_ray_address_that_does_not_answer_is_refused_before_anything_runs(
    tmp_path: Path,
) -> None:
    with pytest.raises(ValueError, match="does not answer"):
        p2t.study(preset_study(tmp_path), tmp_path / "out", ray="127.0.0.1:1", quiet=True)
    assert not (tmp_path / "out").exists()


def test_the_command_line_runs_a_study(tmp_path: Path) -> None:
    from p2t.cli import main

    path = preset_study(tmp_path)
    assert main(["study", str(path), "--out", str(tmp_path / "cli"), "--quiet"]) == 0
    assert len(numbers(tmp_path / "cli")) == 4
    assert (tmp_path / "cli" / "study.png").is_file()


def test_one_study_runs_a_preset_and_a_gymnasium_environment_each_as_its_own_run(
    tmp_path: Path,
) -> None:
    path = tmp_path / "suite.toml"
    sets = ", ".join(f'"{s}"' for s in TINY)
    path.write_text(
        f'description = "two systems"\nlearner = "general"\nseeds = [2]\ntrials = 1\n'
        f"set = [{sets}]\n\n"
        '[[setting]]\nname = "pendulum"\nenv = "pendulum"\n\n'
        '[[setting]]\nname = "Pendulum-v1"\ngymnasium = "Pendulum-v1"\n'
    )
    result = p2t.study(path, tmp_path / "suite", workers=1, quiet=True)
    assert result.failures == []
    # Each run is the one its own command makes: the preset's under the general learner ...
    preset = tmp_path / "suite" / "pendulum" / "seed-2" / "config.toml"
    assert 'name = "pendulum"' in preset.read_text() and "\nsamples = 256\n" in preset.read_text()
    # ... and Pendulum-v1's as p2t.learn makes it.
    alone = p2t.learn("Pendulum-v1", out=tmp_path / "alone", seed=2, trials=1, overrides=TINY,
                      quiet=True)
    assert alone is not None
    gym = tmp_path / "suite" / "Pendulum-v1" / "seed-2"
    assert result_columns((gym / "trials.csv").read_text()) == result_columns(
        (alone.out / "trials.csv").read_text()
    )
    # Degrees and returns share no axis: a figure per measure, each system in its row.
    assert "`pendulum` (a p2t preset), `Pendulum-v1` (Gymnasium)" in result.summary
    assert "| pendulum | pendulum | error_deg (" in result.summary
    figures = sorted(p.name for p in (tmp_path / "suite").glob("study*.png"))
    assert figures == ["study-Pendulum-v1.png", "study-pendulum.png"]
