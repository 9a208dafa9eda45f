//! Runs, the same for every front end (the `p2t` command, Python's `p2t.learn`, studies): a
//! run's folder and everything in it ([`RunFolder`]: its layout, opening and continuing it,
//! what a run commits there, its records and summary), default folder names, seed lists and
//! the seeds' table and statistics, and running several runs on this machine's cores.
//!
//! **The rule for continuing a run:** the same arguments on a folder that holds a run continue
//! it after its last committed trial; a larger number of trials extends it. A folder holding a
//! run of another configuration is refused with the first setting that differs, and a
//! non-empty folder without a run is refused, never written into. `--resume DIR` (and
//! `p2t.learn(out=DIR)`) continues a run with the configuration it was started with.

mod folder;
mod records;
mod seeds;
mod state;
mod stats;
mod workers;

pub(crate) use folder::write_atomic;
pub use folder::{
    default_run_dir, default_seeds_dir, read_summary, ModelSource, OpenedRun, RunFolder,
    CONFIG_FILE, SUMMARY_FILE, TRIALS_FILE,
};
pub use records::{
    summary_table, EvaluationTally, ModelChoice, Summary, TrialRecord, TrialSummary,
};
pub(crate) use seeds::{check_distinct_seeds, parse_seeds_named};
pub use seeds::{parse_seeds, seed_table};
pub(crate) use state::RunState;
pub(crate) use stats::quantile;
pub use stats::{Aggregate, TrialStats};
pub use workers::on_workers;
