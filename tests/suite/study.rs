//! `p2t study` end to end, on tiny budgets: the same numbers as the runs made one by one, a
//! killed study continued to them, the report written again unchanged, bad input refused.

use crate::run_support::p2t;
use crate::run_support::{assert_success, json, one_line_error, read, result_columns};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// Overrides of every run: a few short episodes and a few Adam steps.
const TINY: &[&str] = &[
    "episodes_per_trial=2",
    "episode_steps=15",
    "test_steps=15",
    "ddm.pca_dim=8",
    "train.max_steps=60",
    "train.eval_every=20",
    "train.init_probe_steps=20",
];

/// Two settings × two seeds of two trials on the pendulum.
fn study_file(dir: &Path) -> PathBuf {
    let set: Vec<String> = TINY.iter().map(|s| format!("\"{s}\"")).collect();
    let text = format!(
        "description = \"previous torque, tiny\"\nenv = \"pendulum\"\nseeds = \"1..2\"\n\
         trials = 2\nset = [{}]\n\n[[setting]]\nname = \"previous-torque\"\n\n[[setting]]\n\
         name = \"paper\"\nset = [\"ddm.previous_torque=false\"]\n",
        set.join(", ")
    );
    let path = dir.join("tiny.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn study(file: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    p2t()
        .arg("study")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// `study.csv` without its wall-time column.
fn study_numbers(out: &Path) -> Vec<String> {
    read(&out.join("study.csv"))
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

#[test]
fn a_study_gives_the_numbers_of_its_runs_made_one_by_one() {
    let dir = tempfile::tempdir().unwrap();
    let file = study_file(dir.path());
    let out = dir.path().join("study");
    assert_success(&study(&file, &out, &["--workers", "2"]));
    let rows = study_numbers(&out);
    assert_eq!(rows.len(), 5, "{rows:?}");
    assert!(rows[0].starts_with("setting,seed,trials_done,first_success_trial"));

    for (i, (setting, extra)) in [
        ("previous-torque", None),
        ("paper", Some("ddm.previous_torque=false")),
    ]
    .into_iter()
    .enumerate()
    {
        for (j, seed) in ["1", "2"].into_iter().enumerate() {
            let alone = dir.path().join(format!("alone-{setting}-{seed}"));
            let mut cmd = p2t();
            cmd.args([
                "learn", "--env", "pendulum", "--seed", seed, "--trials", "2",
            ]);
            for set in TINY.iter().copied().chain(extra) {
                cmd.args(["--set", set]);
            }
            assert_success(&cmd.arg("--out").arg(&alone).output().unwrap());
            let in_study = out.join(setting).join(format!("seed-{seed}"));
            assert_eq!(
                read(&alone.join("config.toml")),
                read(&in_study.join("config.toml"))
            );
            assert_eq!(
                result_columns(&read(&alone.join("trials.csv"))),
                result_columns(&read(&in_study.join("trials.csv"))),
                "{setting} seed {seed}"
            );
            // The study's row holds the lone run's numbers.
            let summary = json(&alone.join("summary.json"));
            let row = &rows[1 + 2 * i + j];
            let cell = |v: &serde_json::Value| {
                if v.is_null() {
                    String::new()
                } else {
                    v.to_string()
                }
            };
            let expected_prefix = format!(
                "{setting},{seed},2,{},{},{},{}",
                cell(&summary["first_success_trial"]),
                cell(&summary["frames_to_success"]),
                cell(&summary["env_steps_to_success"]),
                cell(&summary["final_score"]),
            );
            assert!(
                row.starts_with(&expected_prefix),
                "{row} against {expected_prefix}"
            );
        }
    }

    // Running it again skips every run, and writes the same report.
    let before: Vec<Vec<u8>> = ["study.csv", "summary.md", "study.png"]
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    let again = study(&file, &out, &[]);
    assert_success(&again);
    assert!(String::from_utf8_lossy(&again.stderr).contains("4 of 4 runs were already finished"));
    let report_only = study(&file, &out, &["--report-only"]);
    assert_success(&report_only);
    for (name, bytes) in ["study.csv", "summary.md", "study.png"].iter().zip(&before) {
        assert!(
            &std::fs::read(out.join(name)).unwrap() == bytes,
            "{name} changed"
        );
    }
    let summary = read(&out.join("summary.md"));
    assert!(
        summary.contains("| paper (`ddm.previous_torque=false`) | 2 of 2 |"),
        "{summary}"
    );
}

#[test]
fn a_killed_study_continues_to_the_same_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let file = study_file(dir.path());
    let whole = dir.path().join("whole");
    assert_success(&study(&file, &whole, &["--workers", "2"]));

    // One run at a time, killed once the second run has committed its first trial.
    let out = dir.path().join("killed");
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("p2t"))
        .arg("study")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--workers", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let second = out.join("previous-torque/seed-2/state.json");
    let started = Instant::now();
    while started.elapsed() < Duration::from_secs(60) && child.try_wait().unwrap().is_none() {
        let committed =
            second.is_file() && json(&second)["completed_trials"].as_u64().unwrap_or(0) >= 1;
        if committed {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let _ = child.kill();
    let _ = child.wait();
    assert!(
        !out.join("study.csv").exists(),
        "the study ended before it was killed"
    );

    let resumed = study(&file, &out, &[]);
    assert_success(&resumed);
    assert!(String::from_utf8_lossy(&resumed.stderr).contains("1 of 4 runs were already finished"));
    assert_eq!(study_numbers(&whole), study_numbers(&out));
}

/// The study files the docs quote must keep parsing, every setting's configuration
/// resolving, as the defaults and keys they override change.
#[test]
fn every_shipped_study_file_is_valid() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 5, "{files:?}");
    for path in &files {
        let study = p2t::study::Study::read(path).unwrap_or_else(|e| panic!("{e}"));
        assert!(!study.settings.is_empty(), "{}", path.display());
    }
}

#[test]
fn bad_studies_are_refused_in_one_line_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "env = \"pendulum\"\nseeds = \"1..2\"\n[[setting]]\nname = \"a\"\nset = [\"nmpc.horizont=8\"]\n",
            "unknown key 'nmpc.horizont'",
        ),
        (
            "env = \"pendulum\"\nseeds = \"1..2\"\n",
            "no settings",
        ),
        (
            "env = \"pendulum\"\nseeds = \"1..2\"\n[grid]\n\"nmpc.horizon\" = []\n",
            "lists no values",
        ),
        (
            "env = \"pendulum\"\nseeds = [1, -1]\n[grid]\n\"nmpc.horizon\" = [8]\n",
            "out of range",
        ),
        (
            "env = \"pendulum\"\nseeds = \"3..1\"\n[grid]\n\"nmpc.horizon\" = [8]\n",
            "empty",
        ),
    ];
    for (i, (text, expected)) in cases.iter().enumerate() {
        let file = dir.path().join(format!("bad-{i}.toml"));
        std::fs::write(&file, text).unwrap();
        let out = dir.path().join(format!("out-{i}"));
        let stderr = one_line_error(study(&file, &out, &[]));
        assert!(stderr.contains(expected), "{text}: {stderr}");
        assert!(!out.exists(), "{text}: the study folder was created");
    }

    // A folder that holds another study is refused, and left as it was.
    let good = study_file(dir.path());
    let other = dir.path().join("other.toml");
    std::fs::write(
        &other,
        read(&good).replace("seeds = \"1..2\"", "seeds = \"1..3\""),
    )
    .unwrap();
    let out = dir.path().join("taken");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::copy(&other, out.join("study.toml")).unwrap();
    let stderr = one_line_error(study(&good, &out, &[]));
    assert!(stderr.contains("holds another study"), "{stderr}");
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 1);
}

#[test]
fn a_study_over_two_systems_reports_each_by_its_own_measure() {
    let dir = tempfile::tempdir().unwrap();
    let set: Vec<String> = TINY.iter().map(|s| format!("\"{s}\"")).collect();
    let file = dir.path().join("two.toml");
    std::fs::write(
        &file,
        format!(
            "seeds = \"1\"\ntrials = 1\nset = [{}]\n[[setting]]\nname = \"arm\"\n\
             env = \"pendulum\"\n[[setting]]\nname = \"cart\"\nenv = \"cartpole-swingup\"\n",
            set.join(", ")
        ),
    )
    .unwrap();
    let out = dir.path().join("study");
    assert_success(&study(&file, &out, &["--workers", "1"]));
    let summary = read(&out.join("summary.md"));
    assert!(
        summary.contains("Systems `pendulum` (a p2t preset), `cartpole-swingup` (a p2t preset)"),
        "{summary}"
    );
    assert!(
        summary.contains("| arm | pendulum | error_deg ("),
        "{summary}"
    );
    assert!(
        summary.contains("| cart | cartpole-swingup | tip_distance_m ("),
        "{summary}"
    );
    assert!(out.join("study-arm.png").is_file() && out.join("study-cart.png").is_file());
    assert!(
        !out.join("study.png").exists(),
        "degrees and metres share no axis"
    );
    // Each run is the one `p2t learn` makes of its own system.
    let cart = json(&out.join("cart/seed-1/summary.json"));
    assert_eq!(cart["system"], "cartpole-swingup", "{cart}");
}
