//! `p2t collect`, `train`, `predict` and `latent` end to end in a temporary folder on a tiny
//! budget, and their one-line errors on bad input.

use std::path::Path;

use assert_cmd::Command;

use crate::run_support::one_line_error;

fn p2t(dir: &Path) -> Command {
    let mut cmd = Command::cargo_bin("p2t").unwrap();
    cmd.current_dir(dir);
    cmd
}

fn is_png(path: &Path) -> bool {
    std::fs::read(path).is_ok_and(|b| b.starts_with(b"\x89PNG\r\n\x1a\n") && b.len() > 1000)
}

#[test]
fn collect_train_predict_latent_on_a_tiny_budget() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    p2t(d)
        .args([
            "collect",
            "--env",
            "pendulum",
            "--episodes",
            "3",
            "--steps",
            "40",
        ])
        .args(["--seed", "2", "--out", "data"])
        .assert()
        .success();
    for f in [
        "frames.npy",
        "states.npy",
        "controls.npy",
        "episodes.npy",
        "meta.json",
    ] {
        assert!(d.join("data").join(f).is_file(), "{f}");
    }
    let data = p2t::data::Dataset::load(&d.join("data")).unwrap();
    assert_eq!((data.len(), data.episode_starts()), (123, &[0, 41, 82][..]));

    let out = p2t(d)
        .args(["train", "--data", "data", "--out", "model"])
        .args([
            "--set",
            "train.max_steps=20",
            "--set",
            "train.init_probe_steps=5",
            "--set",
            "train.eval_every=5",
            "--set",
            "ddm.pca_dim=20",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(
        log.contains("epoch") && log.contains("validation R"),
        "{log}"
    );
    let ddm = p2t::ddm::Ddm::load(&d.join("model")).unwrap();
    assert_eq!(ddm.config().pca_dim, 20);
    assert_eq!(ddm.trained_with().map(|t| t.max_steps), Some(20));
    let report = std::fs::read_to_string(d.join("model/training.json")).unwrap();
    assert!(report.contains("\"steps\": 20"), "{report}");

    p2t(d)
        .args([
            "predict", "--model", "model", "--data", "data", "--steps", "4",
        ])
        .args(["--out", "strip.png"])
        .assert()
        .success();
    assert!(is_png(&d.join("strip.png")));
    p2t(d)
        .args([
            "latent",
            "--model",
            "model",
            "--out",
            "latent.png",
            "--points",
            "36",
        ])
        .assert()
        .success();
    assert!(is_png(&d.join("latent.png")));

    // Bad input: one line, non-zero exit.
    let bad_key = p2t(d)
        .args([
            "train",
            "--data",
            "data",
            "--out",
            "m2",
            "--set",
            "train.learning_rate=1",
        ])
        .output()
        .unwrap();
    assert!(one_line_error(bad_key).contains("unknown key 'train.learning_rate'"));
    // A key without its section, as `p2t train` once took them, is told the one it means.
    let flat = p2t(d)
        .args([
            "train",
            "--data",
            "data",
            "--out",
            "m2",
            "--set",
            "max_steps=5",
        ])
        .output()
        .unwrap();
    assert!(one_line_error(flat).contains("did you mean train.max_steps?"));
    let bad_value = p2t(d)
        .args([
            "train",
            "--data",
            "data",
            "--out",
            "m2",
            "--set",
            "train.batch_size=0",
        ])
        .output()
        .unwrap();
    assert!(one_line_error(bad_value).contains("batch_size must be at least 1"));
    let missing = p2t(d)
        .args(["train", "--data", "nowhere", "--out", "m2"])
        .output()
        .unwrap();
    assert!(one_line_error(missing).contains("nowhere"));
    let no_model = p2t(d)
        .args([
            "predict", "--model", "nowhere", "--data", "data", "--out", "x.png",
        ])
        .output()
        .unwrap();
    assert!(one_line_error(no_model).contains("nowhere"));
    let bad_start = p2t(d)
        .args([
            "predict", "--model", "model", "--data", "data", "--start", "0",
        ])
        .args(["--out", "x.png"])
        .output()
        .unwrap();
    assert!(one_line_error(bad_start).contains("--start 0"));
}

#[test]
fn latent_draws_one_panel_per_link_for_the_double_pendulum() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    p2t(d)
        .args([
            "collect",
            "--env",
            "double-pendulum",
            "--episodes",
            "2",
            "--steps",
            "30",
        ])
        .args(["--out", "data"])
        .assert()
        .success();
    p2t(d)
        .args([
            "train",
            "--data",
            "data",
            "--out",
            "model",
            "--set",
            "train.max_steps=3",
            "--set",
            "train.init_candidates=1",
        ])
        .args([
            "--set",
            "ddm.pca_dim=16",
            "--set",
            "ddm.hidden=16",
            "--set",
            "ddm.pred_hidden=16",
        ])
        .assert()
        .success();
    let out = p2t(d)
        .args([
            "latent",
            "--model",
            "model",
            "--out",
            "latent.png",
            "--points",
            "24",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(log.contains("link 1") && log.contains("link 2"), "{log}");
    assert!(is_png(&d.join("latent.png")));
}

#[test]
fn info_shows_the_parameter_counts() {
    let dir = tempfile::tempdir().unwrap();
    let out = p2t(dir.path())
        .args(["info", "--env", "double-pendulum"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("440008"));
    let out = p2t(dir.path()).args(["info"]).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("26404"));
}

/// The model rung at the top end to end: the oracle's episodes of the cart-pole as a dataset
/// (played again exactly, so every one ends balanced where its plan did), a model trained on
/// them with a rollout and the constant-velocity guess, and `p2t fall` putting the true fall
/// beside the predicted one: the truth falls from every start off upright and stays at 0°.
#[test]
fn the_oracles_data_train_a_model_whose_fall_from_the_top_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    p2t(d)
        .args([
            "collect",
            "--env",
            "cartpole-swingup",
            "--oracle",
            "--episodes",
            "2",
        ])
        .args(["--steps", "30", "--epsilon", "0.2", "--out", "data"])
        .assert()
        .success();
    let data = p2t::data::Dataset::load(&d.join("data")).unwrap();
    assert_eq!((data.len(), data.episode_starts()), (62, &[0, 31][..]));
    p2t(d)
        .args(["train", "--data", "data", "--out", "model"])
        .args([
            "--set",
            "train.max_steps=10",
            "--set",
            "train.init_candidates=1",
        ])
        .args([
            "--set",
            "train.rollout_steps=3",
            "--set",
            "ddm.predict_change=true",
        ])
        .args(["--set", "ddm.pca_dim=10"])
        .assert()
        .success();
    let out = p2t(d)
        .args([
            "fall",
            "--model",
            "model",
            "--offsets",
            "0,5",
            "--periods",
            "4",
        ])
        .args(["--csv", "fall.csv"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("| 5° | 4 |") && table.contains("mean |predicted − true|"),
        "{table}"
    );
    let csv = std::fs::read_to_string(d.join("fall.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 8);
    let true_deg = |start: f64, period: f64| {
        rows.iter()
            .find(|r| r[0] == start && r[1] == period)
            .unwrap()[2]
    };
    assert_eq!(true_deg(0.0, 4.0), 0.0, "upright at rest stays");
    let (first, last) = (true_deg(5.0, 1.0), true_deg(5.0, 4.0));
    assert!(
        5.0 < first && first < last,
        "the pole falls: {first}° then {last}°"
    );

    // A held push tips even the upright pole: the rung of what a force does at the top.
    let out = p2t(d)
        .args([
            "fall",
            "--model",
            "model",
            "--offsets",
            "0",
            "--periods",
            "3",
        ])
        .args(["--force", "2", "--csv", "pushed.csv"])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("a force of 2 held"));
    let pushed = std::fs::read_to_string(d.join("pushed.csv")).unwrap();
    let tipped: f64 = pushed
        .lines()
        .nth(3)
        .unwrap()
        .split(',')
        .nth(2)
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        tipped.abs() > 5.0,
        "pushed for 3 periods the pole leaves upright: {tipped}°"
    );

    // The balance rung: the same model's controller from a pole 5° off upright at rest.
    let out = p2t(d)
        .args(["control", "--model", "model", "--start-deg", "5"])
        .args(["--steps", "4", "--out", "held.csv"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains("within 15° of upright for") && said.contains("of 4 periods"),
        "{said}"
    );
    let held = std::fs::read_to_string(d.join("held.csv")).unwrap();
    let first_row: Vec<f64> = held
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(
        (first_row[1] - (std::f64::consts::PI + 5f64.to_radians())).abs() < 1e-9,
        "the episode starts 5° off upright: {first_row:?}"
    );

    // The middle rung: the true dynamics planned on with the same model's cost.
    let out = p2t(d)
        .args([
            "control",
            "--oracle",
            "--cost-of",
            "model",
            "--start-deg",
            "5",
        ])
        .args(["--steps", "2", "--out", "truth.csv"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(
        said.contains("true dynamics with the cost of model"),
        "{said}"
    );
    let truth = std::fs::read_to_string(d.join("truth.csv")).unwrap();
    assert_eq!(
        truth.lines().count(),
        4,
        "a header, the start and two steps"
    );
    let err = one_line_error(
        p2t(d)
            .args(["control", "--oracle", "--start-deg", "5", "--out", "x.csv"])
            .output()
            .unwrap(),
    );
    assert!(err.contains("--start-deg needs --model"), "{err}");
}

#[test]
fn fall_and_oracle_collection_refuse_what_they_cannot_do() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let err = one_line_error(
        p2t(d)
            .args(["collect", "--oracle", "--epsilon", "1.5", "--out", "data"])
            .output()
            .unwrap(),
    );
    assert!(err.contains("--epsilon must be between 0 and 1"), "{err}");
    let err = one_line_error(
        p2t(d)
            .args(["fall", "--model", "missing", "--offsets", "200"])
            .output()
            .unwrap(),
    );
    assert!(err.contains("within ±180"), "{err}");
}
