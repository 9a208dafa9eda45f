//! `p2t control` end to end in a temporary folder.

use crate::run_support::p2t;

#[test]
fn oracle_control_writes_the_trajectory_and_its_animation() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("swing.csv");
    let output = p2t()
        .args([
            "control", "--env", "pendulum", "--oracle", "--steps", "40", "--out",
        ])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("final error"), "{stdout}");

    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,q1,w1,u1"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 41);
    assert!(rows.iter().all(|r| r.len() == 4 && r[3].abs() <= 6.0));
    // Swung up: the last angle is within 10° of π (mod 2π).
    let q = rows[40][1].rem_euclid(std::f64::consts::TAU);
    assert!(
        (q - std::f64::consts::PI).abs().to_degrees() < 10.0,
        "q = {q}"
    );

    let gif = std::fs::read(dir.path().join("swing.gif")).unwrap();
    assert_eq!(&gif[..6], b"GIF89a");
}

/// The oracle runs the controller the preset's learner runs (K = 8 on the swing-up), and
/// `--set` still overrides it.
#[test]
fn oracle_control_uses_the_preset_learner_settings() {
    let dir = tempfile::tempdir().unwrap();
    let run = |extra: &[&str]| {
        let output = p2t()
            .args(["control", "--env", "pendulum-swingup", "--oracle", "--out"])
            .arg(dir.path().join("up.csv"))
            .args(extra)
            .output()
            .unwrap();
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        String::from_utf8_lossy(&output.stderr).into_owned()
    };
    let stderr = run(&[]);
    assert!(stderr.contains("(K = 8,"), "{stderr}");
    let stderr = run(&["--steps", "5", "--set", "nmpc.horizon=15"]);
    assert!(stderr.contains("(K = 15,"), "{stderr}");
}

#[test]
fn unknown_environment_is_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let output = p2t()
        .args(["control", "--env", "pendulm", "--oracle", "--out"])
        .arg(dir.path().join("x.csv"))
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("unknown environment 'pendulm'"), "{stderr}");
}

#[test]
fn without_oracle_a_learned_model_is_asked_for() {
    let dir = tempfile::tempdir().unwrap();
    let output = p2t()
        .args(["control", "--env", "pendulum", "--out"])
        .arg(dir.path().join("x.csv"))
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("--model DIR") && stderr.contains("--oracle"),
        "{stderr}"
    );
    assert!(!dir.path().join("x.csv").exists());
}
