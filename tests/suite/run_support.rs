//! Shared by the end-to-end run tests: reading what a run folder holds, and asserting that a
//! command succeeded.

use std::path::Path;

use assert_cmd::Command;

/// The `p2t` binary of this build, as a command to run.
pub fn p2t() -> Command {
    Command::cargo_bin("p2t").unwrap()
}

/// Asserts a command succeeded, showing its error output if not.
pub fn assert_success(output: &std::process::Output) {
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
}

/// Asserts a command failed with exactly one line of error output, not a panic; returns it.
pub fn one_line_error(output: std::process::Output) -> String {
    assert!(!output.status.success(), "expected a failure");
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(
        stderr.trim_end().lines().count(),
        1,
        "not one line: {stderr}"
    );
    assert!(stderr.starts_with("error: "), "{stderr}");
    stderr
}

pub fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&read(path)).unwrap()
}

/// The columns of `trials.csv` that are results, not timings.
pub fn result_columns(csv: &str) -> Vec<Vec<String>> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let timing = [
        "pca_seconds",
        "train_seconds",
        "control_ms_median",
        "control_seconds",
    ];
    lines
        .map(|l| {
            l.split(',')
                .zip(&header)
                .filter(|(_, h)| !timing.contains(h))
                .map(|(v, _)| v.to_string())
                .collect()
        })
        .collect()
}

/// Asserts that each of `files` (paths relative to both run folders) is byte-identical in run
/// folders `a` and `b`, naming the first that differs.
pub fn assert_same_files(a: &Path, b: &Path, files: &[&str]) {
    for file in files {
        assert!(
            std::fs::read(a.join(file)).unwrap() == std::fs::read(b.join(file)).unwrap(),
            "{file} differs"
        );
    }
}
