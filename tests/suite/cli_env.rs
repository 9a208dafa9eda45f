//! `p2t simulate`, `p2t render` and `p2t info` end to end, including their bad-input errors.

use crate::run_support::{one_line_error, p2t};
use std::path::Path;

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn simulate_writes_one_row_per_period_boundary() {
    let dir = tempfile::tempdir().unwrap();
    let controls = write(dir.path(), "u.csv", "u1\n1\n-9\n0.5\n");
    let out = dir.path().join("traj.csv");
    p2t()
        .args(["simulate", "--env", "pendulum", "--init", "0.1,0"])
        .arg("--controls")
        .arg(&controls)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "t,q1,w1,u1");
    assert_eq!(lines.len(), 5);
    assert!(lines[1].starts_with("0,0.1,0,1"), "{}", lines[1]);
    let row2: Vec<f64> = lines[2].split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!(row2[0], 0.2);
    assert_eq!(row2[3], -6.0, "the torque is clamped to the limit");
    assert!(
        lines[4].ends_with(",0"),
        "no torque after the last boundary"
    );
}

#[test]
fn simulate_two_links_without_header() {
    let dir = tempfile::tempdir().unwrap();
    let controls = write(dir.path(), "u.csv", "1,2\n3,-4\n");
    let out = dir.path().join("traj.csv");
    p2t()
        .args(["simulate", "--env", "double-pendulum", "--init", "0,0,0,0"])
        .arg("--controls")
        .arg(&controls)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.starts_with("t,q1,q2,w1,w2,u1,u2\n0,0,0,0,0,1,2\n"),
        "{text}"
    );
    assert_eq!(text.lines().count(), 4);
}

#[test]
fn render_writes_a_png_of_the_camera_size() {
    let dir = tempfile::tempdir().unwrap();
    for (env, angles, side) in [("pendulum", "1.0", 40), ("double-pendulum", "1.0,-0.5", 48)] {
        let out = dir.path().join(format!("{env}.png"));
        p2t()
            .args(["render", "--env", env, "--angles", angles])
            .arg("--out")
            .arg(&out)
            .assert()
            .success();
        let decoder =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&out).unwrap()));
        let reader = decoder.read_info().unwrap();
        let info = reader.info();
        assert_eq!((info.width, info.height), (side, side));
        assert_eq!(info.color_type, png::ColorType::Grayscale);
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
    }
}

#[test]
fn render_animates_a_simulated_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let controls = write(dir.path(), "u.csv", "6\n6\n6\n");
    let traj = dir.path().join("traj.csv");
    p2t()
        .args(["simulate", "--controls"])
        .arg(&controls)
        .arg("--out")
        .arg(&traj)
        .assert()
        .success();
    let gif = dir.path().join("anim.gif");
    p2t()
        .args(["render", "--scale", "2", "--trajectory"])
        .arg(&traj)
        .arg("--out")
        .arg(&gif)
        .assert()
        .success();
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::Indexed);
    let mut decoder = options
        .read_info(std::fs::File::open(&gif).unwrap())
        .unwrap();
    assert_eq!((decoder.width(), decoder.height()), (80, 80));
    let mut frames = 0;
    while decoder.read_next_frame().unwrap().is_some() {
        frames += 1;
    }
    assert_eq!(frames, 4, "one frame per period boundary");
}

#[test]
fn info_shows_the_preset() {
    let out = p2t()
        .args(["info", "--env", "pendulum-gravity"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("9.81"), "{text}");
    assert!(text.contains("40×40"), "{text}");
    assert!(text.contains("K = 8 periods (1.6 s)"), "{text}");
}

#[test]
fn info_shows_the_swingup_preset_and_its_shorter_horizon() {
    let out = p2t()
        .args(["info", "--env", "pendulum-swingup"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("±2 N·m"), "{text}");
    assert!(text.contains("0.1 N·m·s/rad"), "{text}");
    assert!(text.contains("K = 8 periods (1.6 s)"), "{text}");
}

#[test]
fn bad_input_gets_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.csv");
    let good = write(dir.path(), "good.csv", "1\n2\n");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["info".into(), "--env".into(), "cartpole".into()],
            "known: pendulum, double-pendulum, pendulum-gravity, pendulum-swingup",
        ),
        (
            vec![
                "simulate".into(),
                "--controls".into(),
                write(dir.path(), "cols.csv", "1\n2,3\n")
                    .display()
                    .to_string(),
            ],
            "cols.csv:2: expected 1 column(s), found 2",
        ),
        (
            vec![
                "simulate".into(),
                "--controls".into(),
                write(dir.path(), "word.csv", "u1\n1\nabc\n")
                    .display()
                    .to_string(),
            ],
            "word.csv:3: field 1: 'abc' is not a number",
        ),
        (
            vec![
                "simulate".into(),
                "--controls".into(),
                write(dir.path(), "nan.csv", "1\nNaN\n")
                    .display()
                    .to_string(),
            ],
            "nan.csv:2: field 1: 'NaN' is not finite",
        ),
        (
            vec![
                "simulate".into(),
                "--controls".into(),
                write(dir.path(), "inf.csv", "inf\n").display().to_string(),
            ],
            "inf.csv:1: field 1: 'inf' is not finite",
        ),
        (
            vec![
                "simulate".into(),
                "--controls".into(),
                dir.path().join("missing.csv").display().to_string(),
            ],
            "missing.csv",
        ),
        (
            vec![
                "simulate".into(),
                "--init".into(),
                "0,1,2".into(),
                "--controls".into(),
                good.display().to_string(),
            ],
            "--init: pendulum expects 2 values",
        ),
        (
            vec![
                "simulate".into(),
                "--init".into(),
                "0,x".into(),
                "--controls".into(),
                good.display().to_string(),
            ],
            "--init: value 2: 'x' is not a number",
        ),
        (
            vec![
                "render".into(),
                "--env".into(),
                "double-pendulum".into(),
                "--angles".into(),
                "1".into(),
            ],
            "double-pendulum has 2 joint(s)",
        ),
        (
            vec![
                "render".into(),
                "--trajectory".into(),
                good.display().to_string(),
            ],
            "expected the header",
        ),
    ];
    for (args, expected) in cases {
        let mut cmd = p2t();
        cmd.args(&args).arg("--out").arg(&out);
        if args[0] == "info" {
            cmd = p2t();
            cmd.args(&args);
        }
        let err = one_line_error(cmd.output().unwrap());
        assert!(
            err.contains(expected),
            "{args:?}: expected '{expected}' in: {err}"
        );
    }
    assert!(!out.exists(), "nothing is written on bad input");
}

/// The cart-pole through the commands: its state columns, the force clamped to ±10 N, a GIF
/// of its trajectory, a frame with the cart off its mark, its parameters, and the oracle.
#[test]
fn the_cartpole_is_simulated_rendered_described_and_controlled() {
    let dir = tempfile::tempdir().unwrap();
    let controls = write(dir.path(), "u.csv", "u1\n4\n-30\n");
    let traj = dir.path().join("traj.csv");
    p2t()
        .args([
            "simulate",
            "--env",
            "cartpole-swingup",
            "--init",
            "0,0,0.2,0",
        ])
        .arg("--controls")
        .arg(&controls)
        .arg("--out")
        .arg(&traj)
        .assert()
        .success();
    let text = std::fs::read_to_string(&traj).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "t,q1,w1,x,v,u1");
    assert!(lines[1].starts_with("0,0,0,0.2,0,4"), "{}", lines[1]);
    let row2: Vec<f64> = lines[2].split(',').map(|v| v.parse().unwrap()).collect();
    assert!(
        row2[3] > 0.2 && row2[4] > 0.0,
        "4 N push the cart along +x: {row2:?}"
    );
    assert_eq!(row2[5], -10.0, "the force is clamped to the limit");

    let gif = dir.path().join("traj.gif");
    p2t()
        .args(["render", "--env", "cartpole-swingup", "--trajectory"])
        .arg(&traj)
        .arg("--out")
        .arg(&gif)
        .assert()
        .success();
    assert!(std::fs::read(&gif).unwrap().starts_with(b"GIF89a"));
    let err = one_line_error(
        p2t()
            .args(["render", "--env", "pendulum", "--trajectory"])
            .arg(&traj)
            .arg("--out")
            .arg(dir.path().join("no.gif"))
            .output()
            .unwrap(),
    );
    assert!(err.contains("on a cart"), "{err}");

    let png = dir.path().join("frame.png");
    p2t()
        .args([
            "render",
            "--env",
            "cartpole-swingup",
            "--angles",
            "3.1",
            "--cart",
            "-0.5",
        ])
        .arg("--out")
        .arg(&png)
        .assert()
        .success();
    let err = one_line_error(
        p2t()
            .args([
                "render", "--env", "pendulum", "--angles", "1", "--cart", "0.5",
            ])
            .arg("--out")
            .arg(dir.path().join("no.png"))
            .output()
            .unwrap(),
    );
    assert!(err.contains("has no cart"), "{err}");

    let info = p2t()
        .args(["info", "--env", "cartpole-swingup"])
        .output()
        .unwrap();
    let info = String::from_utf8(info.stdout).unwrap();
    assert!(info.contains("rail ±1 m between stops"), "{info}");
    assert!(info.contains("force limit   ±10 N"), "{info}");
    assert!(info.contains("tip_distance_m"), "{info}");

    let out = p2t()
        .args([
            "control",
            "--oracle",
            "--env",
            "cartpole-swingup",
            "--steps",
            "40",
        ])
        .arg("--out")
        .arg(dir.path().join("oracle.csv"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let said = String::from_utf8(out.stdout).unwrap();
    let tip: f64 = said
        .strip_prefix("final tip_distance_m ")
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{said}"));
    assert!(tip < 0.1, "{said}");
}
