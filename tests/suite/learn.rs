//! `p2t learn` end to end on a tiny budget: every file of the run folder, resume after
//! `kill -9` with identical numbers, many seeds, and bad input.

use crate::run_support::p2t;
use crate::run_support::{
    assert_same_files, assert_success, json, one_line_error, read, result_columns,
};
use p2t::settings::{assemble, Request, SystemSource};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// A budget small enough for the test suite: a few short episodes and a few Adam steps.
const TINY: &[&str] = &[
    "--set",
    "episodes_per_trial=2",
    "--set",
    "episode_steps=15",
    "--set",
    "test_steps=15",
    "--set",
    "ddm.pca_dim=8",
    "--set",
    "train.max_steps=60",
    "--set",
    "train.eval_every=20",
    "--set",
    "train.init_probe_steps=20",
];

fn learn(out: &Path, extra: &[&str]) -> std::process::Output {
    p2t()
        .args(["learn", "--trials", "3", "--seed", "5"])
        .args(TINY)
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// `p2t learn` with the tiny budget, `trials` controlled trials and `seed`.
fn tiny_run(out: &Path, trials: usize, seed: u64) -> std::process::Output {
    p2t()
        .args([
            "learn",
            "--trials",
            &trials.to_string(),
            "--seed",
            &seed.to_string(),
        ])
        .args(TINY)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// The summary without its timings.
fn summary_results(path: &Path) -> serde_json::Value {
    let mut s = json(path);
    s.as_object_mut().unwrap().remove("wall_seconds");
    for t in s["trials"].as_array_mut().unwrap() {
        let t = t.as_object_mut().unwrap();
        t.remove("train_seconds");
        t.remove("control_ms_median");
    }
    s
}

#[test]
fn a_tiny_run_writes_every_file_of_the_run_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let result = learn(&out, &[]);
    assert_success(&result);
    for file in [
        "config.toml",
        "state.json",
        "dataset/frames.npy",
        "dataset/states.npy",
        "dataset/controls.npy",
        "dataset/rewards.npy",
        "dataset/angles.npy",
        "dataset/episodes.npy",
        "dataset/meta.json",
        "trials.csv",
        "summary.json",
        "learning_curve.png",
        "prediction.png",
        "latent.png",
        "test_trial.gif",
        "tests/trial-1.csv",
        "tests/trial-2.csv",
        "tests/trial-3.csv",
        "checkpoints/trial-3/model.json",
        "checkpoints/trial-3/weights.safetensors",
    ] {
        let path = out.join(file);
        assert!(path.is_file(), "missing {file}");
        assert!(std::fs::metadata(&path).unwrap().len() > 0, "empty {file}");
    }
    assert!(
        !out.join("checkpoints/trial-2").exists(),
        "only the last checkpoint is kept"
    );

    let config = read(&out.join("config.toml"));
    assert!(
        config.contains("seed = 5") && config.contains("episode_steps = 15"),
        "{config}"
    );

    let trials = read(&out.join("trials.csv"));
    let lines: Vec<&str> = trials.lines().collect();
    assert_eq!(lines.len(), 4, "{trials}");
    assert!(
        lines[0].starts_with("trial,frames,env_steps,pca_seconds,train_seconds"),
        "{}",
        lines[0]
    );
    for column in [
        "test_error_deg",
        "control_ms_median",
        "control_evaluations_median",
        "target_feature_gap",
        "data_max_angle1_deg",
        "val_p",
        "cost_agreement",
    ] {
        assert!(lines[0].contains(column), "no {column} column");
    }
    // Trial k trains on the random trial and k − 1 ε-greedy trials: 2 episodes of 16 frames each.
    let frames: Vec<&str> = lines[1..]
        .iter()
        .map(|l| l.split(',').nth(1).unwrap())
        .collect();
    assert_eq!(frames, ["32", "64", "96"]);
    // A preset's decision is one step of its simulation: 15 steps per episode.
    let env_steps: Vec<&str> = lines[1..]
        .iter()
        .map(|l| l.split(',').nth(2).unwrap())
        .collect();
    assert_eq!(env_steps, ["30", "60", "90"]);

    let summary = json(&out.join("summary.json"));
    for key in [
        "system",
        "measure",
        "seed",
        "parameters",
        "frames_per_trial",
        "trials",
        "first_success_trial",
        "frames_to_success",
        "wall_seconds",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}: {summary}");
    }
    assert_eq!(summary["system"], "pendulum");
    assert_eq!(summary["measure"]["kind"], "angle_error");
    assert_eq!(summary["seed"], 5);
    assert_eq!(summary["trials"].as_array().unwrap().len(), 3);

    // The test episode can be re-scored from its CSV without trusting the summary.
    let test = read(&out.join("tests/trial-3.csv"));
    let rows: Vec<Vec<f64>> = test
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 16);
    let rescored: f64 = rows[6..]
        .iter()
        .map(|r| {
            let d = (r[1] - std::f64::consts::PI).rem_euclid(std::f64::consts::TAU);
            d.min(std::f64::consts::TAU - d).to_degrees()
        })
        .sum::<f64>()
        / 10.0;
    let reported = summary["trials"][2]["score"].as_f64().unwrap();
    assert!(
        (rescored - reported).abs() < 1e-6,
        "{rescored} vs {reported}"
    );
}

/// Runs `p2t` with `args` and kills it with SIGKILL as soon as `ready` holds for the run
/// folder `out` (or after a minute, or when it ends by itself).
fn run_and_kill(args: &[&str], out: &Path, ready: impl Fn(&Path) -> bool) {
    let mut cmd = std::process::Command::new(assert_cmd::cargo::cargo_bin("p2t"));
    cmd.args(args).arg(out);
    let mut child = cmd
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
    let _ = child.kill(); // SIGKILL on Unix
    let _ = child.wait();
}

fn completed_trials(out: &Path) -> u64 {
    json(&out.join("state.json"))["completed_trials"]
        .as_u64()
        .unwrap()
}

fn resume(out: &Path) {
    let result = p2t().args(["learn", "--resume"]).arg(out).output().unwrap();
    assert_success(&result);
}

#[test]
fn a_killed_run_resumes_to_the_same_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    assert!(learn(&whole, &[]).status.success());

    // Killed during trial 2 (its checkpoint of trial 1 exists, trial 2's does not yet).
    let killed = dir.path().join("killed");
    let mut fresh = vec!["learn", "--trials", "3", "--seed", "5"];
    fresh.extend_from_slice(TINY);
    fresh.push("--out");
    run_and_kill(&fresh, &killed, |d| d.join("checkpoints/trial-1").is_dir());
    assert!(
        completed_trials(&killed) < 3,
        "the first kill came too late to interrupt the run"
    );
    // Killed again during the resumed run, as soon as trial 2's test episode is written.
    run_and_kill(&["learn", "--resume"], &killed, |d| {
        d.join("tests/trial-2.csv").exists()
    });
    assert!(
        completed_trials(&killed) < 3,
        "the second kill came too late to interrupt the run"
    );
    resume(&killed);

    assert_eq!(
        result_columns(&read(&whole.join("trials.csv"))),
        result_columns(&read(&killed.join("trials.csv")))
    );
    assert_eq!(
        summary_results(&whole.join("summary.json")),
        summary_results(&killed.join("summary.json"))
    );
    assert_same_files(
        &whole,
        &killed,
        &[
            "dataset/frames.npy",
            "dataset/controls.npy",
            "tests/trial-3.csv",
            "checkpoints/trial-3/weights.safetensors",
        ],
    );
}

#[test]
fn resuming_a_finished_run_extends_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    assert_success(&tiny_run(&out, 1, 2));
    let more = p2t()
        .args(["learn", "--trials", "2", "--resume"])
        .arg(&out)
        .output()
        .unwrap();
    assert_success(&more);
    assert_eq!(read(&out.join("trials.csv")).lines().count(), 3);

    // The same arguments on the folder continue its run; a larger --trials extends it.
    let again = tiny_run(&out, 3, 2);
    assert_success(&again);
    assert!(String::from_utf8_lossy(&again.stderr).contains("continuing"));
    assert_eq!(read(&out.join("trials.csv")).lines().count(), 4);
    // Other arguments are refused, naming the first setting that differs.
    let err = one_line_error(tiny_run(&out, 3, 7));
    assert!(err.contains("whose seed is 2, not 7"), "{err}");
    assert_eq!(read(&out.join("trials.csv")).lines().count(), 4);
}

#[test]
fn many_seeds_write_an_aggregate() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("seeds");
    let result = p2t()
        .args(["learn", "--trials", "2", "--seeds", "1..2"])
        .args(TINY)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_success(&result);
    for file in [
        "aggregate.json",
        "learning_curves.png",
        "seed-1/summary.json",
        "seed-2/summary.json",
    ] {
        assert!(out.join(file).is_file(), "missing {file}");
    }
    let aggregate = json(&out.join("aggregate.json"));
    assert_eq!(aggregate["seeds"], serde_json::json!([1, 2]));
    let per_trial = aggregate["per_trial"].as_array().unwrap();
    assert_eq!(per_trial.len(), 2);
    assert_eq!(per_trial[0]["runs"], 2);
    // Each seed's run equals the same seed run alone.
    let alone = dir.path().join("alone");
    let single = p2t()
        .args(["learn", "--trials", "2", "--seed", "2"])
        .args(TINY)
        .arg("--out")
        .arg(&alone)
        .output()
        .unwrap();
    assert!(single.status.success());
    assert_eq!(
        summary_results(&alone.join("summary.json")),
        summary_results(&out.join("seed-2/summary.json"))
    );
    // The curves drawn from the summaries alone, as results/ keeps them, are the figure the
    // run drew.
    let only_summaries = dir.path().join("kept");
    for seed in ["seed-1", "seed-2"] {
        std::fs::create_dir_all(only_summaries.join(seed)).unwrap();
        std::fs::copy(
            out.join(seed).join("summary.json"),
            only_summaries.join(seed).join("summary.json"),
        )
        .unwrap();
    }
    let drawn = dir.path().join("drawn.png");
    assert_success(
        &p2t()
            .arg("curves")
            .arg(&only_summaries)
            .arg("--out")
            .arg(&drawn)
            .output()
            .unwrap(),
    );
    assert_eq!(
        std::fs::read(&drawn).unwrap(),
        std::fs::read(out.join("learning_curves.png")).unwrap()
    );
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let refused = p2t()
        .arg("curves")
        .arg(&empty)
        .arg("--out")
        .arg(&drawn)
        .output()
        .unwrap();
    let err = one_line_error(refused);
    assert!(err.contains("seed-N/summary.json"), "{err}");
}

#[test]
fn a_preset_under_the_general_learner_runs_the_general_learners_settings() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    assert_success(&learn(
        &out,
        &["--env", "pendulum-gravity", "--learner", "general"],
    ));
    let config = read(&out.join("config.toml"));
    for line in [
        "horizon = 8",
        "samples = 256",
        "multi_start = true",
        "explore_hold = 5",
    ] {
        assert!(config.contains(&format!("\n{line}\n")), "{line}: {config}");
    }
    // The preset's own learner is otherwise: one start, no sampled plans.
    let own = dir.path().join("own");
    assert_success(&learn(&own, &["--env", "pendulum-gravity"]));
    assert!(read(&own.join("config.toml")).contains("\nsamples = 0\n"));

    let refused = learn(&dir.path().join("x"), &["--learner", "paper"]);
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(err.contains("[possible values: preset, general]"), "{err}");
}

#[test]
fn bad_input_is_refused_with_one_line_and_nothing_is_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let err = one_line_error(learn(&out, &["--set", "train.learning_rate=1"]));
    assert!(err.contains("unknown key 'train.learning_rate'"), "{err}");
    let err = one_line_error(learn(&out, &["--set", "nmpc.horizon=0"]));
    assert!(err.contains("horizon must be at least 1"), "{err}");
    let err = one_line_error(learn(&out, &["--set", "nmpc.horizon=-1"]));
    assert!(err.contains("nmpc.horizon"), "{err}");
    let err = one_line_error(learn(&out, &["--set", "nmpc.epsilon=2"]));
    assert!(err.contains("epsilon"), "{err}");
    let err = one_line_error(learn(&out, &["--env", "cartpole"]));
    assert!(err.contains("known: pendulum"), "{err}");
    assert!(
        !out.exists(),
        "nothing is created for a refused configuration"
    );

    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "mine").unwrap();
    let err = one_line_error(learn(&out, &[]));
    assert!(
        err.contains("not empty") && err.contains("holds no p2t run"),
        "{err}"
    );
    assert_eq!(read(&out.join("keep.txt")), "mine");

    let err = one_line_error(
        p2t()
            .args(["learn", "--resume"])
            .arg(&out)
            .output()
            .unwrap(),
    );
    assert!(err.contains("not a p2t run folder"), "{err}");
    let err = one_line_error(
        p2t()
            .args(["learn", "--resume"])
            .arg(dir.path().join("nowhere"))
            .output()
            .unwrap(),
    );
    assert!(err.contains("no such folder"), "{err}");
    std::fs::write(out.join("config.toml"), "seed = \"one\"").unwrap();
    let err = one_line_error(
        p2t()
            .args(["learn", "--resume"])
            .arg(&out)
            .output()
            .unwrap(),
    );
    assert!(err.contains("config.toml"), "{err}");
    assert_eq!(read(&out.join("keep.txt")), "mine");
}

#[test]
fn a_tiny_two_link_run_scores_both_links() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let result = p2t()
        .args([
            "learn",
            "--env",
            "double-pendulum",
            "--trials",
            "2",
            "--seed",
            "3",
        ])
        .args(TINY)
        .args(["--set", "ddm.hidden=16", "--set", "ddm.pred_hidden=16"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_success(&result);
    let trials = read(&out.join("trials.csv"));
    let header = trials.lines().next().unwrap();
    for column in [
        "test_error_link1_deg",
        "test_error_link2_deg",
        "data_max_angle2_deg",
    ] {
        assert!(header.contains(column), "no {column}: {header}");
    }
    let test = read(&out.join("tests/trial-2.csv"));
    assert!(test.starts_with("t,q1,q2,w1,w2,u1,u2\n"), "{test}");
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["system"], "double-pendulum");
    let trial = &summary["trials"][1];
    let links: Vec<f64> = trial["score_per_link"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(links.len(), 2);
    assert_eq!(
        trial["score"].as_f64().unwrap(),
        links[0].max(links[1]),
        "the larger link error counts"
    );
    for file in [
        "latent.png",
        "prediction.png",
        "test_trial.gif",
        "learning_curve.png",
    ] {
        assert!(out.join(file).is_file(), "missing {file}");
    }
}

#[test]
fn a_learned_model_controls_again_from_its_run_or_checkpoint_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    assert_success(&tiny_run(&out, 1, 2));
    let control = |model: &Path, extra: &[&str], csv: &Path| {
        p2t()
            .args(["control", "--steps", "12", "--model"])
            .arg(model)
            .args(extra)
            .arg("--out")
            .arg(csv)
            .output()
            .unwrap()
    };
    for (model, name) in [
        (out.clone(), "from-run.csv"),
        (out.join("checkpoints/trial-1"), "from-checkpoint.csv"),
    ] {
        let csv = dir.path().join(name);
        let result = control(&model, &["--set", "nmpc.max_iter=5"], &csv);
        assert_success(&result);
        let stdout = String::from_utf8_lossy(&result.stdout);
        assert!(stdout.contains("final error"), "{stdout}");
        let text = read(&csv);
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("t,q1,w1,u1"));
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), 13, "{text}");
        assert!(rows.iter().all(|r| r[3].abs() <= 6.0), "{text}");
        assert!(csv.with_extension("gif").is_file());
    }

    let csv = dir.path().join("bad.csv");
    let missing = one_line_error(control(&dir.path().join("nowhere"), &[], &csv));
    assert!(missing.contains("no such folder"), "{missing}");
    let not_a_model = one_line_error(control(dir.path(), &[], &csv));
    assert!(not_a_model.contains("loading the model"), "{not_a_model}");
    let wrong_system = one_line_error(control(&out, &["--env", "double-pendulum"], &csv));
    assert!(wrong_system.contains("images"), "{wrong_system}");
    let unknown_key = one_line_error(control(&out, &["--set", "nmpc.max_iterations=5"], &csv));
    assert!(unknown_key.contains("max_iterations"), "{unknown_key}");
    let bad_value = one_line_error(control(&out, &["--set", "nmpc.max_iter=0"], &csv));
    assert!(bad_value.contains("max_iter"), "{bad_value}");
    assert!(!csv.exists());
}

/// The model-choice columns of a run's `trials.csv`: retrained and previous error, and the
/// choice, per trial.
fn choice_columns(out: &Path) -> Vec<[String; 3]> {
    let csv = read(&out.join("trials.csv"));
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let at = [
        column("retrained_model_error"),
        column("previous_model_error"),
        column("kept_previous_model"),
    ];
    lines
        .map(|l| {
            let row: Vec<&str> = l.split(',').collect();
            at.map(|i| row[i].to_string())
        })
        .collect()
}

#[test]
fn a_model_choice_compares_both_models_and_keeps_the_lower_error() {
    let dir = tempfile::tempdir().unwrap();
    for rule in ["better-prediction", "better-episodes"] {
        let out = dir.path().join(rule);
        assert_success(&learn(&out, &["--set", &format!("model_choice={rule}")]));
        let rows = choice_columns(&out);
        assert_eq!(rows.len(), 3);
        // The first controlled trial has no previous model to compare with.
        assert_eq!(rows[0][1], "", "{rule}: {rows:?}");
        assert_eq!(
            rows[0][2],
            if rule == "better-episodes" {
                "false"
            } else {
                ""
            }
        );
        for row in &rows[1..] {
            let r: f64 = row[0].parse().unwrap();
            let p: f64 = row[1].parse().unwrap();
            assert!(
                r.is_finite() && p.is_finite() && r > 0.0 && p > 0.0,
                "{row:?}"
            );
            assert_eq!(row[2], (p < r).to_string(), "{rule}: {row:?}");
        }
    }
    // Under the default rule the columns stay empty.
    let plain = dir.path().join("plain");
    assert_success(&learn(&plain, &[]));
    assert!(choice_columns(&plain)
        .iter()
        .all(|r| r.iter().all(String::is_empty)));
}

/// A cart-pole run of the tiny budget under `rule`, planning on the reward beside the goal
/// (the preset's cost), with `extra` settings: its folder and its dataset.
fn cartpole_run_under(dir: &Path, rule: &str, extra: &[&str]) -> (PathBuf, p2t::data::Dataset) {
    let out = dir.join("run");
    let choice = format!("model_choice={rule}");
    let mut args = vec!["--env", "cartpole-swingup", "--set", &choice];
    args.extend([
        "--set",
        "nmpc.cost=goal+reward",
        "--set",
        "evaluation_episodes=0",
    ]);
    args.extend(extra);
    assert_success(&learn(&out, &args));
    let data = p2t::data::Dataset::load(&out.join("dataset")).unwrap();
    (out, data)
}

/// The tip's mean distance over an episode's last 10 steps: its rewards negated (row 0 is
/// the start's), the final cost a judge reads where the plan steers by the reward.
fn final_cost(data: &p2t::data::Dataset, rows: &std::ops::Range<usize>) -> f64 {
    let steps = &data.rewards()[rows.start + 1..rows.end];
    -steps[steps.len() - 10..].iter().sum::<f64>() / 10.0
}

/// The whole-number column `name` of `out`'s trials.csv, a value a trial.
fn int_column(out: &Path, name: &str) -> Vec<usize> {
    let csv = read(&out.join("trials.csv"));
    let column = csv
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|h| h == name)
        .unwrap();
    csv.lines()
        .skip(1)
        .map(|l| l.split(',').nth(column).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn where_the_plan_steers_by_the_reward_better_episodes_judges_by_the_final_cost() {
    let dir = tempfile::tempdir().unwrap();
    let (out, data) = cartpole_run_under(dir.path(), "better-episodes", &[]);
    let episodes: Vec<_> = data.episodes().collect();
    // The final cost, averaged over a trial's 2 data episodes.
    let final_cost = |rows| final_cost(&data, rows);
    let rows = choice_columns(&out);
    assert_eq!(rows.len(), 3);
    for (trial, row) in rows.iter().enumerate() {
        let own = &episodes[2 * (trial + 1)..2 * (trial + 2)];
        let expected = own.iter().map(final_cost).sum::<f64>() / 2.0;
        let recorded: f64 = row[0].parse().unwrap();
        assert!(
            (recorded - expected).abs() < 1e-5,
            "trial {}: recorded {recorded}, the episodes' final cost {expected}",
            trial + 1
        );
    }
}

#[test]
fn better_greedy_judges_each_model_by_a_greedy_data_episode_from_one_start() {
    let dir = tempfile::tempdir().unwrap();
    let (out, data) = cartpole_run_under(
        dir.path(),
        "better-greedy",
        &["--set", "episodes_per_trial=3"],
    );
    let episodes: Vec<_> = data.episodes().collect();
    assert_eq!(
        episodes.len(),
        3 * 4,
        "3 data episodes a trial, the judged ones among them"
    );
    // The plan steers by the reward, so the judge reads the final cost.
    let final_cost = |rows| final_cost(&data, rows);
    let env_steps = int_column(&out, "env_steps");
    let rows = choice_columns(&out);
    assert_eq!(rows.len(), 3);
    assert_eq!(
        rows[0],
        ["", "", ""].map(String::from),
        "trial 1 has no previous model"
    );
    for (k, row) in rows.iter().enumerate().skip(1) {
        let (retrained, previous) = (&episodes[3 * (k + 1)], &episodes[3 * (k + 1) + 1]);
        assert_eq!(
            data.frame(retrained.start),
            data.frame(previous.start),
            "trial {}: both models start where the other did",
            k + 1
        );
        let [r, p]: [f64; 2] = [0, 1].map(|i| row[i].parse().unwrap());
        assert!(
            (r - final_cost(retrained)).abs() < 1e-5,
            "trial {}: {row:?}",
            k + 1
        );
        assert!(
            (p - final_cost(previous)).abs() < 1e-5,
            "trial {}: {row:?}",
            k + 1
        );
        assert_eq!(row[2], (p < r).to_string(), "{row:?}");
        // Its score rests on the data it trained on and the two judged episodes (15
        // decisions each), not on the third, which ran after the choice.
        let trained_on: usize = episodes[..3 * (k + 1)].iter().map(|e| e.len() - 1).sum();
        assert_eq!(env_steps[k], trained_on + 2 * 15, "trial {}", k + 1);
    }
}

#[test]
fn paired_episodes_judges_both_models_afresh_on_pairs_of_data_episodes_from_one_start() {
    let dir = tempfile::tempdir().unwrap();
    let (out, data) = cartpole_run_under(
        dir.path(),
        "paired-episodes",
        &["--set", "episodes_per_trial=5"],
    );
    let episodes: Vec<_> = data.episodes().collect();
    assert_eq!(
        episodes.len(),
        5 * 4,
        "5 data episodes a trial, the pairs among them"
    );
    let mean_cost = |rows: &[std::ops::Range<usize>]| {
        rows.iter().map(|r| final_cost(&data, r)).sum::<f64>() / rows.len() as f64
    };
    let env_steps = int_column(&out, "env_steps");
    let rows = choice_columns(&out);
    assert_eq!(rows.len(), 3);
    assert_eq!(
        rows[0],
        ["", "", ""].map(String::from),
        "trial 1 has no previous model"
    );
    for (k, row) in rows.iter().enumerate().skip(1) {
        let own = &episodes[5 * (k + 1)..5 * (k + 2)];
        for pair in 0..2 {
            assert_eq!(
                data.frame(own[pair].start),
                data.frame(own[2 + pair].start),
                "trial {}: pair {pair} starts where its partner did",
                k + 1
            );
        }
        let [r, p]: [f64; 2] = [0, 1].map(|i| row[i].parse().unwrap());
        assert!(
            (r - mean_cost(&own[..2])).abs() < 1e-5,
            "trial {}: {row:?}",
            k + 1
        );
        assert!(
            (p - mean_cost(&own[2..4])).abs() < 1e-5,
            "trial {}: {row:?}",
            k + 1
        );
        assert_eq!(row[2], (p < r).to_string(), "{row:?}");
        // The score rests on the data trained on and the four judged episodes (15 decisions
        // each), not on the fifth, which ran after the choice.
        let trained_on: usize = episodes[..5 * (k + 1)].iter().map(|e| e.len() - 1).sum();
        assert_eq!(env_steps[k], trained_on + 4 * 15, "trial {}", k + 1);
    }
}

#[test]
fn a_killed_run_under_a_model_choice_resumes_to_the_same_numbers() {
    let dir = tempfile::tempdir().unwrap();
    for rule in ["better-episodes", "better-greedy", "paired-episodes"] {
        let choice = format!("model_choice={rule}");
        assert_resumes_to_the_same_numbers(dir.path(), rule, &["--set", &choice]);
    }
}

/// A tiny run of 3 trials with `set`, beside the same stopped after trial 2 and resumed to 3:
/// their results agree, row by row.
fn assert_resumes_to_the_same_numbers(dir: &Path, name: &str, set: &[&str]) {
    let whole = dir.join(format!("{name}-whole"));
    assert_success(&learn(&whole, set));
    let part = dir.join(format!("{name}-part"));
    assert_success(
        &p2t()
            .args(["learn", "--trials", "2", "--seed", "5"])
            .args(TINY)
            .args(set)
            .arg("--out")
            .arg(&part)
            .output()
            .unwrap(),
    );
    assert_success(
        &p2t()
            .args(["learn", "--resume"])
            .arg(&part)
            .args(["--trials", "3"])
            .output()
            .unwrap(),
    );
    assert_eq!(
        result_columns(&read(&whole.join("trials.csv"))),
        result_columns(&read(&part.join("trials.csv"))),
        "{name}"
    );
}

/// A preset behind a wrapper that cannot be copied (`Env::replica` left at its default), like
/// a rig or a Gymnasium process: its episodes run one after another.
struct Uncopyable(Box<dyn p2t::env::Env>);

impl p2t::env::Env for Uncopyable {
    fn spec(&self) -> &p2t::env::SystemSpec {
        self.0.spec()
    }
    fn reset(&mut self, rng: &mut dyn rand::RngCore) -> p2t::Result<()> {
        self.0.reset(rng)
    }
    fn step(&mut self, inputs: &[f64]) -> p2t::Result<p2t::env::Step> {
        self.0.step(inputs)
    }
    fn render(&self) -> Vec<f32> {
        self.0.render()
    }
    fn target_frame(&self) -> Option<Vec<f32>> {
        self.0.target_frame()
    }
    fn state(&self) -> Option<&[f64]> {
        self.0.state()
    }
    fn link_angles(&self) -> Option<Vec<f64>> {
        self.0.link_angles()
    }
}

#[test]
fn episodes_side_by_side_give_what_they_give_one_after_another() {
    use p2t::learn::{learn, Quiet};
    use p2t::runs::RunFolder;
    let overrides: Vec<String> = tiny_overrides(&["episodes_per_trial=5", "trials=2"]);
    let config = assemble(&Request {
        overrides: &overrides,
        ..Request::new(SystemSource::Preset(p2t::env::Preset::Pendulum))
    })
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, copyable: bool| {
        let env = p2t::env::make(&config.system).unwrap();
        assert!(env.replica().is_some(), "a preset can be copied");
        let mut env: Box<dyn p2t::env::Env> = if copyable {
            env
        } else {
            Box::new(Uncopyable(env))
        };
        let out = dir.path().join(name);
        // Three threads for five episodes: rounds of three and two.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        pool.install(|| {
            let run = RunFolder::create(&out).unwrap();
            learn(&config, &run, env.as_mut(), &mut Quiet).unwrap()
        });
        out
    };
    let (side_by_side, in_turn) = (run("side-by-side", true), run("in-turn", false));
    assert_eq!(
        result_columns(&read(&side_by_side.join("trials.csv"))),
        result_columns(&read(&in_turn.join("trials.csv")))
    );
    assert_same_files(
        &side_by_side,
        &in_turn,
        &[
            "dataset/frames.npy",
            "dataset/controls.npy",
            "dataset/states.npy",
        ],
    );
}

/// The tiny run's overrides (`TINY` without its `--set`s), then `extra`.
fn tiny_overrides(extra: &[&str]) -> Vec<String> {
    TINY.chunks(2)
        .map(|pair| pair[1])
        .chain(extra.iter().copied())
        .map(String::from)
        .collect()
}

/// The pendulum preset dressed as a system of one's own (its own name and maker): with a
/// camera blur in its spec, or ending every episode itself after `ends_after` periods, as a
/// body that falls does.
struct OwnPendulum {
    inner: Box<dyn p2t::env::Env>,
    spec: p2t::env::SystemSpec,
    ends_after: Option<usize>,
    taken: usize,
    /// Whether it gives its goal frame; without one it may report a reward instead.
    goal: bool,
    /// Reports `−cos θ` (1 upright, −1 hanging) as each period's reward.
    rewarded: bool,
}

impl OwnPendulum {
    fn new(name: &str, frame_blur: f32, ends_after: Option<usize>) -> Self {
        let inner = p2t::env::make_env(&p2t::env::Preset::Pendulum.env_config()).unwrap();
        let spec = p2t::env::SystemSpec {
            name: name.into(),
            maker: "tests".into(),
            params: Default::default(),
            frame_blur,
            ..inner.spec().clone()
        };
        OwnPendulum {
            inner,
            spec,
            ends_after,
            taken: 0,
            goal: true,
            rewarded: false,
        }
    }

    /// The same, with no goal frame, scored by its return where it reports the reward
    /// `−cos θ` (`rewarded`), by its angle error where it reports none.
    fn without_goal(name: &str, rewarded: bool) -> Self {
        let mut own = Self::new(name, 0.0, None);
        own.goal = false;
        own.rewarded = rewarded;
        if rewarded {
            own.spec.measure = p2t::env::Measure::Return { success_at: None };
        }
        own
    }
}

impl p2t::env::Env for OwnPendulum {
    fn spec(&self) -> &p2t::env::SystemSpec {
        &self.spec
    }
    fn reset(&mut self, rng: &mut dyn rand::RngCore) -> p2t::Result<()> {
        self.taken = 0;
        self.inner.reset(rng)
    }
    fn step(&mut self, inputs: &[f64]) -> p2t::Result<p2t::env::Step> {
        assert!(
            self.ends_after.is_none_or(|end| self.taken < end),
            "stepped after the episode ended"
        );
        self.taken += 1;
        let step = self.inner.step(inputs)?;
        let angle = self.inner.link_angles().map_or(0.0, |a| a[0]);
        Ok(p2t::env::Step {
            terminated: self.ends_after == Some(self.taken),
            reward: if self.rewarded {
                -angle.cos()
            } else {
                step.reward
            },
            ..step
        })
    }
    fn render(&self) -> Vec<f32> {
        self.inner.render()
    }
    fn target_frame(&self) -> Option<Vec<f32>> {
        self.goal.then(|| self.inner.target_frame()).flatten()
    }
    fn link_angles(&self) -> Option<Vec<f64>> {
        self.inner.link_angles()
    }
}

#[test]
fn a_systems_own_camera_blur_is_what_its_model_sees() {
    use p2t::learn::{learn, Quiet};
    use p2t::runs::RunFolder;
    let mut rig = OwnPendulum::new("blurred-rig", 2.0, None);
    let overrides = tiny_overrides(&["trials=1", "train.max_steps=40"]);
    let config = assemble(&Request {
        overrides: &overrides,
        ..Request::new(SystemSource::Own(rig.spec.clone()))
    })
    .unwrap();
    assert_eq!(
        config.system.frame_blur, 2.0,
        "the configuration takes the system's blur"
    );
    let dir = tempfile::tempdir().unwrap();
    let folder = RunFolder::create(dir.path()).unwrap();
    learn(&config, &folder, &mut rig, &mut Quiet).unwrap();
    assert!(read(&dir.path().join("config.toml")).contains("frame_blur = 2.0"));
    let model = p2t::ddm::Ddm::load(&dir.path().join("checkpoints/trial-1")).unwrap();
    assert_eq!(
        model.pca().blur(),
        2.0,
        "the PCA was fitted to blurred frames"
    );
    assert!(model.pca().blur_gain() > 1.0);
    let saved = RunFolder::open(dir.path()).unwrap().saved_config().unwrap();
    assert_eq!(saved, config);
}

/// With `blur_candidates`, each trial's PCA sees the blur the reward prefers: the chosen blur
/// is the model's, and is recorded per trial; a negative candidate is refused.
#[test]
fn a_blur_chosen_by_the_reward_is_the_models_and_is_recorded_per_trial() {
    use p2t::learn::{learn, Quiet};
    use p2t::runs::RunFolder;
    let mut rig = OwnPendulum::without_goal("rewarded-rig", true);
    rig.goal = true;
    let overrides = tiny_overrides(&["trials=2", "blur_candidates=[0.0, 1.5]"]);
    let config = assemble(&Request {
        overrides: &overrides,
        ..Request::new(SystemSource::Own(rig.spec.clone()))
    })
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let folder = RunFolder::create(dir.path()).unwrap();
    learn(&config, &folder, &mut rig, &mut Quiet).unwrap();
    let text = read(&dir.path().join("trials.csv"));
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let at = header.iter().position(|h| *h == "frame_blur").unwrap();
    for (trial, row) in text.lines().skip(1).enumerate() {
        let blur: f32 = row.split(',').nth(at).unwrap().parse().unwrap();
        assert!(blur == 0.0 || blur == 1.5, "{row}");
        let model =
            p2t::ddm::Ddm::load(&dir.path().join(format!("checkpoints/trial-{}", trial + 1)));
        if let Ok(model) = model {
            assert_eq!(model.pca().blur(), blur, "the model sees the blur recorded");
            assert_eq!(model.system().frame_blur, blur);
        }
    }

    let bad = tiny_overrides(&["blur_candidates=[-1.0]"]);
    let err = assemble(&Request {
        overrides: &bad,
        ..Request::new(SystemSource::Own(rig.spec.clone()))
    })
    .and_then(|c| c.validate().map(|_| c))
    .unwrap_err();
    assert!(err.to_string().contains("blur_candidates"), "{err}");
}

#[test]
fn an_episode_the_system_ends_stops_there_and_the_trial_spends_its_budget_in_more() {
    use p2t::learn::{learn, Quiet};
    use p2t::runs::RunFolder;
    let mut env = OwnPendulum::new("falls-after-7", 0.0, Some(7));
    let rest_frame = env.inner.render();
    // Two episodes of 15 decisions a trial: 30 decisions, spent as 7 + 7 + 7 + 7 + 2.
    let overrides = tiny_overrides(&["trials=1", "train.max_steps=40"]);
    let config = assemble(&Request {
        overrides: &overrides,
        ..Request::new(SystemSource::Own(env.spec.clone()))
    })
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let folder = RunFolder::create(dir.path()).unwrap();
    let summary = learn(&config, &folder, &mut env, &mut Quiet).unwrap();
    assert_eq!(
        summary.trials[0].env_steps, 30,
        "the random trial's 30 steps, each taken"
    );
    let data = p2t::data::Dataset::load(&dir.path().join("dataset")).unwrap();
    let lengths: Vec<usize> = data.episodes().map(|rows| rows.len()).collect();
    let one_trial = [8, 8, 8, 8, 3];
    assert_eq!(
        lengths,
        [one_trial, one_trial].concat(),
        "no frame after an end"
    );
    assert_eq!(data.env_steps(), 60);
    for rows in data.episodes() {
        assert_eq!(
            data.frame(rows.start),
            rest_frame,
            "each episode starts afresh"
        );
    }
}

#[test]
fn a_refit_between_episodes_changes_the_later_episodes_and_not_the_tested_model() {
    use p2t::learn::{learn, Quiet};
    use p2t::runs::RunFolder;
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, refit: &str| {
        let overrides = tiny_overrides(&["trials=1", "episodes_per_trial=3", refit]);
        let config = assemble(&Request {
            overrides: &overrides,
            ..Request::new(SystemSource::Preset(p2t::env::Preset::Pendulum))
        })
        .unwrap();
        let mut env = p2t::env::make(&config.system).unwrap();
        let out = dir.path().join(name);
        let folder = RunFolder::create(&out).unwrap();
        learn(&config, &folder, env.as_mut(), &mut Quiet).unwrap();
        (
            out.clone(),
            p2t::data::Dataset::load(&out.join("dataset")).unwrap(),
        )
    };
    let (once, data_once) = run("once", "refit_steps=0");
    let (refitted, data_refitted) = run("refitted", "refit_steps=40");
    assert_same_files(
        &once,
        &refitted,
        &["checkpoints/trial-1/weights.safetensors"],
    );
    let episodes: Vec<_> = data_once.episodes().collect();
    assert_eq!(episodes, data_refitted.episodes().collect::<Vec<_>>());
    let controls = |data: &p2t::data::Dataset, rows: &std::ops::Range<usize>| {
        rows.clone()
            .flat_map(|i| data.control(i).to_vec())
            .collect::<Vec<f64>>()
    };
    let trial_1 = &episodes[episodes.len() - 3..];
    assert_eq!(
        controls(&data_once, &trial_1[0]),
        controls(&data_refitted, &trial_1[0]),
        "the first episode plans with the trial's model either way"
    );
    for rows in &trial_1[1..] {
        assert_ne!(
            controls(&data_once, rows),
            controls(&data_refitted, rows),
            "a later episode plans with the refitted model"
        );
    }
}

#[test]
fn a_refit_is_refused_where_the_model_choice_judges_the_data_episodes() {
    let overrides = tiny_overrides(&["refit_steps=40", "model_choice=better-episodes"]);
    let err = assemble(&Request {
        overrides: &overrides,
        ..Request::new(SystemSource::Preset(p2t::env::Preset::Pendulum))
    })
    .map(|_| ())
    .unwrap_err()
    .to_string();
    assert!(err.contains("refit_steps (40)"), "{err}");
    assert!(err.contains("better-episodes"), "{err}");
}

/// A system with no goal frame that reports a reward is learned from the reward alone
/// (`nmpc.cost = "auto"`): each trial's model has a reward head, whose held-out error the
/// trial records, and the goal's diagnostics are left empty. One that gives neither is refused
/// before anything runs, as is a cost that asks for the goal it does not give.
#[test]
fn a_system_without_a_goal_frame_is_learned_from_its_reward_or_refused() {
    use p2t::learn::{learn, Quiet};
    use p2t::runs::RunFolder;
    let config_of = |env: &OwnPendulum, cost: &str| {
        let overrides = tiny_overrides(&["trials=2", "train.max_steps=40", cost]);
        assemble(&Request {
            overrides: &overrides,
            ..Request::new(SystemSource::Own(env.spec.clone()))
        })
        .unwrap()
    };
    let mut rewarded = OwnPendulum::without_goal("no-goal-rewarded", true);
    let config = config_of(&rewarded, "nmpc.cost=auto");
    let dir = tempfile::tempdir().unwrap();
    let folder = RunFolder::create(dir.path()).unwrap();
    let summary = learn(&config, &folder, &mut rewarded, &mut Quiet).unwrap();
    assert_eq!(summary.trials.len(), 2);
    let csv = read(&dir.path().join("trials.csv"));
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for row in csv.lines().skip(1) {
        let cell = |name: &str| {
            let i = header.iter().position(|h| *h == name).unwrap();
            row.split(',').nth(i).unwrap().to_string()
        };
        assert_eq!(cell("target_feature_gap"), "", "no goal, no gap: {row}");
        assert_eq!(cell("cost_agreement"), "", "no goal, no agreement: {row}");
        let r2: f64 = cell("reward_r2").parse().unwrap();
        assert!(r2 > 0.0 && r2 <= 1.0, "the reward head's held-out R² {r2}");
    }
    let model = p2t::ddm::Ddm::load(&dir.path().join("checkpoints/trial-2")).unwrap();
    assert!(model.reward().is_some(), "the model keeps its reward head");

    // The refusal, and whether anything was written before it.
    let refusal = |mut env: OwnPendulum, cost: &str| {
        let config = config_of(&env, cost);
        let dir = tempfile::tempdir().unwrap();
        let folder = RunFolder::create(dir.path()).unwrap();
        let err = learn(&config, &folder, &mut env, &mut Quiet).unwrap_err();
        let written = std::fs::read_dir(dir.path()).unwrap().next().is_some();
        (err.to_string(), written)
    };
    let (err, written) = refusal(
        OwnPendulum::without_goal("no-goal-rewarded", true),
        "nmpc.cost=goal",
    );
    assert!(err.contains("needs a goal frame") && !written, "{err}");
    let (err, written) = refusal(
        OwnPendulum::without_goal("no-goal-no-reward", false),
        "nmpc.cost=auto",
    );
    assert!(
        err.contains("neither a goal frame") && err.contains("nor a reward") && !err.contains('\n'),
        "{err}"
    );
    assert!(!written, "nothing written before the refusal");
}

/// A preset scored by a final cost reports it, negated, as its reward (the cart-pole's tip
/// distance), so the reward may steer it; an arm's steps report none, so asking for the reward
/// there is refused before anything runs.
#[test]
fn a_final_cost_is_a_reward_to_steer_by_and_an_angle_error_is_not() {
    let check = |preset: p2t::env::Preset| {
        let overrides = vec!["nmpc.cost=goal+reward".to_string()];
        let config = assemble(&Request {
            overrides: &overrides,
            ..Request::new(SystemSource::Preset(preset))
        })
        .unwrap();
        let env = p2t::env::make(&config.system).unwrap();
        p2t::learn::check_what_steers(&config, env.as_ref())
    };
    check(p2t::env::Preset::CartpoleSwingup).expect("the cart-pole reports its reward");
    let err = check(p2t::env::Preset::Pendulum).unwrap_err().to_string();
    assert!(err.contains("needs the reward"), "{err}");
}

/// Evaluation episodes are a second set of starts that nothing learns from: a run that asks
/// for them trains, tests and saves exactly what one without them does (its experience
/// counts none of them), tallies them per trial, and `p2t evaluate` on the finished run
/// replays its last trial's set to the same tally.
#[test]
fn evaluation_episodes_change_nothing_learned_and_p2t_evaluate_replays_them() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain");
    let evaluated = dir.path().join("evaluated");
    assert_success(&learn(&plain, &[]));
    assert_success(&learn(&evaluated, &["--set", "evaluation_episodes=3"]));
    // Every column but the timings and the evaluation's own.
    let columns = |run: &Path| -> Vec<Vec<String>> {
        let text = read(&run.join("trials.csv"));
        let names: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        let kept = |h: &str| {
            !h.starts_with("eval_") && !h.ends_with("_seconds") && h != "control_ms_median"
        };
        text.lines()
            .skip(1)
            .map(|row| {
                row.split(',')
                    .zip(&names)
                    .filter(|(_, h)| kept(h))
                    .map(|(v, _)| v.to_string())
                    .collect()
            })
            .collect()
    };
    assert_eq!(
        columns(&plain),
        columns(&evaluated),
        "the same run either way"
    );
    assert_same_files(
        &plain,
        &evaluated,
        &[
            "checkpoints/trial-3/weights.safetensors",
            "checkpoints/trial-3/model.json",
            "dataset/frames.npy",
            "dataset/controls.npy",
        ],
    );

    let text = read(&evaluated.join("trials.csv"));
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let at = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let last: Vec<&str> = text.lines().last().unwrap().split(',').collect();
    assert_eq!(last[at("eval_episodes")], "3");
    let successes: usize = last[at("eval_successes")].parse().unwrap();
    assert!(successes <= 3);
    let median: f64 = last[at("eval_score_median")].parse().unwrap();
    let plain_text = read(&plain.join("trials.csv"));
    let plain_last: Vec<&str> = plain_text.lines().last().unwrap().split(',').collect();
    assert_eq!(
        plain_last[at("eval_episodes")],
        "",
        "none asked for, none run"
    );

    let csv = dir.path().join("evaluation.csv");
    let replay = p2t()
        .args(["evaluate", "--episodes", "3", "--run"])
        .arg(&evaluated)
        .arg("--out")
        .arg(&csv)
        .output()
        .unwrap();
    assert_success(&replay);
    let stdout = String::from_utf8_lossy(&replay.stdout);
    assert!(
        stdout.contains(&format!("{successes} of 3 evaluation episodes succeed")),
        "{stdout}"
    );
    let scores: Vec<f64> = read(&csv)
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    let mut sorted = scores.clone();
    sorted.sort_by(f64::total_cmp);
    assert!(
        (sorted[1] - median).abs() < 1e-3,
        "the run's median {median}, the replay's {scores:?}"
    );

    let not_a_run = one_line_error(
        p2t()
            .args(["evaluate", "--run"])
            .arg(evaluated.join("checkpoints/trial-3"))
            .output()
            .unwrap(),
    );
    assert!(not_a_run.contains("not a checkpoint"), "{not_a_run}");
    let unknown_key = one_line_error(
        p2t()
            .args(["evaluate", "--set", "nmpc.horizn=3", "--run"])
            .arg(&evaluated)
            .output()
            .unwrap(),
    );
    assert!(unknown_key.contains("horizn"), "{unknown_key}");
}

/// Trial 1's model of a tiny cart-pole run of one trial with `extra` settings.
fn first_model(dir: &Path, name: &str, extra: &[&str]) -> p2t::ddm::Ddm {
    let out = dir.join(name);
    let mut args = vec![
        "--env",
        "cartpole-swingup",
        "--trials",
        "1",
        "--set",
        "evaluation_episodes=0",
    ];
    args.extend(extra);
    assert_success(
        &p2t()
            .args(["learn", "--seed", "5"])
            .args(TINY)
            .args(&args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap(),
    );
    p2t::ddm::Ddm::load(&out.join("checkpoints/trial-1")).unwrap()
}

#[test]
fn an_ensemble_trains_members_apart_plans_on_them_together_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let single = first_model(dir.path(), "single", &[]);
    let pair = first_model(dir.path(), "pair", &["--set", "ensemble=2"]);
    // Member 0 is the model a run without an ensemble trains; the other is its own.
    assert!(single.companions().is_empty());
    assert_eq!(pair.companions().len(), 1);
    assert_eq!(pair.nets(), single.nets());
    let companion = &pair.companions()[0];
    assert_ne!(companion.nets(), pair.nets());
    assert_eq!(companion.pca(), pair.pca());
    assert_eq!(companion.reward().is_some(), pair.reward().is_some());
    // The plans differ: the same model beside another tests differently.
    let tested = |name: &str| read(&dir.path().join(name).join("tests/trial-1.csv"));
    assert_ne!(tested("single"), tested("pair"));

    // Stopped after trial 2 and resumed, it gives what it gives uninterrupted.
    assert_resumes_to_the_same_numbers(dir.path(), "ensemble", &["--set", "ensemble=2"]);
}

#[test]
fn an_ensemble_of_none_or_one_that_refits_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    for (set, words) in [
        (vec!["--set", "ensemble=0"], "ensemble must be at least 1"),
        (
            vec!["--set", "ensemble=2", "--set", "refit_steps=10"],
            "needs ensemble = 1",
        ),
    ] {
        let out = learn(&dir.path().join("refused"), &set);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(words), "{err}");
    }
}
