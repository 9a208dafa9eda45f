//! A run on disk: its folder, what it has committed (and how a trial is committed so that a
//! killed run resumes), the records of its trials, and the statistics over several seeds.

mod records;
mod run_dir;
mod state;
mod stats;

pub use records::{summary_table, ModelChoice, Summary, TrialRecord, TrialSummary};
pub(crate) use records::{trial_record, TrialTimes};
pub(crate) use run_dir::write_atomic;
pub use run_dir::RunDir;
pub(crate) use state::stream_rng;
pub use state::{ModelSource, RunState, Stream, CONFIG_FILE};
pub(crate) use stats::quantile;
pub use stats::{Aggregate, TrialStats};
