//! A system defined outside the crate (`examples/custom_system.rs`, a cart on a rail) learned
//! by the same loop on a tiny budget: its run folder, its own measure, resume after `kill -9`
//! with identical numbers, and the one-line error of p2t's own commands, which cannot make a
//! cart.

use crate::run_support::{assert_same_files, assert_success, json, read, result_columns};
use assert_cmd::Command;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// The example's binary, which `cargo test` builds beside the test binaries.
fn example() -> PathBuf {
    let deps = std::env::current_exe().unwrap();
    let profile = deps.parent().and_then(Path::parent).unwrap();
    let path = profile
        .join("examples")
        .join(format!("custom_system{}", std::env::consts::EXE_SUFFIX));
    assert!(path.is_file(), "{} is not built", path.display());
    path
}

fn tiny(out: &Path, extra: &[&str]) -> std::process::Output {
    std::process::Command::new(example())
        .args(["--tiny", "--seed", "4"])
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn a_system_from_outside_the_crate_learns_with_its_own_measure() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cart");
    let output = tiny(&out, &[]);
    assert_success(&output);
    let table = String::from_utf8_lossy(&output.stdout);
    assert!(table.contains("test distance_m"), "{table}");

    for file in [
        "config.toml",
        "trials.csv",
        "summary.json",
        "learning_curve.png",
        "prediction.png",
        "test_trial.gif",
        "tests/trial-2.csv",
        "dataset/rewards.npy",
        "checkpoints/trial-2/model.json",
    ] {
        assert!(out.join(file).is_file(), "missing {file}");
    }
    assert!(
        !out.join("latent.png").exists(),
        "a cart has no angles to sweep"
    );
    let trials = read(&out.join("trials.csv"));
    let header = trials.lines().next().unwrap();
    assert!(header.contains("test_distance_m"), "{header}");
    assert!(!header.contains("angle"), "{header}");

    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["system"], "cart");
    assert_eq!(summary["measure"]["kind"], "final_cost");
    assert_eq!(summary["measure"]["name"], "distance_m");
    let score = summary["trials"][1]["score"].as_f64().unwrap();
    assert!(score.is_finite() && score >= 0.0, "{score}");

    let config = read(&out.join("config.toml"));
    assert!(
        config.contains("maker = \"examples/custom_system.rs\"")
            && config.contains("test_episodes = 2"),
        "{config}"
    );
    // The test CSV is the generic one: time, the cart's state, the force, the reward.
    let test = read(&out.join("tests/trial-2.csv"));
    assert!(test.starts_with("t,s1,s2,u1,reward\n"), "{test}");
}

/// Runs the example on `out` and kills it with SIGKILL once `ready` holds (or it ends).
fn run_and_kill(out: &Path, ready: impl Fn(&Path) -> bool) {
    let mut child = std::process::Command::new(example())
        .args(["--tiny", "--seed", "4", "--trials", "3", "--out"])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !ready(out) && start.elapsed() < Duration::from_secs(60) {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let _ = child.kill();
    let _ = child.wait();
}

#[test]
fn a_killed_run_of_the_system_resumes_to_the_same_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    assert_success(&tiny(&whole, &["--trials", "3"]));

    let killed = dir.path().join("killed");
    run_and_kill(&killed, |d| d.join("checkpoints/trial-1").is_dir());
    let completed = json(&killed.join("state.json"))["completed_trials"]
        .as_u64()
        .unwrap();
    assert!(completed < 3, "the kill came too late to interrupt the run");
    // Started again on the same folder, the example continues the run.
    assert_success(&tiny(&killed, &["--trials", "3"]));

    assert_eq!(
        result_columns(&read(&whole.join("trials.csv"))),
        result_columns(&read(&killed.join("trials.csv")))
    );
    assert_same_files(
        &whole,
        &killed,
        &[
            "dataset/frames.npy",
            "dataset/rewards.npy",
            "tests/trial-3.csv",
            "checkpoints/trial-3/weights.safetensors",
        ],
    );
}

#[test]
fn p2t_itself_says_in_one_line_that_it_cannot_recreate_the_system() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cart");
    assert_success(&tiny(&out, &[]));
    for args in [
        vec!["learn", "--resume"],
        vec!["control", "--out", "/dev/null", "--model"],
    ] {
        let output = Command::cargo_bin("p2t")
            .unwrap()
            .args(&args)
            .arg(&out)
            .output()
            .unwrap();
        assert!(!output.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&output.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(
            err.contains("cart")
                && err.contains("examples/custom_system.rs")
                && err.contains("cannot be recreated"),
            "{err}"
        );
    }
}
