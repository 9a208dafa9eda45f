//! Studies: "does option X help, over 20 seeds?" as one command (design §10).
//!
//! A study is a base configuration (a preset, or a Gymnasium environment id), named settings
//! of `--set` overrides crossed with an optional grid, and a list of seeds. Every setting ×
//! seed is one ordinary run folder (`OUT/<setting>/seed-<N>`), exactly as `p2t learn` would
//! write it, so runs are independent and reproducible by their configuration: they fan out
//! over this machine's cores ([`run_local`]) or, from Python, over a Ray cluster, and a study
//! killed and started again skips its finished runs and continues the others. The report
//! ([`write_report`]) is computed from the run folders alone.

mod report;
mod run;
mod spec;

pub use report::{write_report, Report, StudyRow};
pub use run::run_local;
pub use run::{prepare_folder, run_preset, run_status, saved_study, LocalOutcome, RunStatus};
pub use spec::STUDY_FILE;
pub use spec::{Base, PlannedRun, Seeds, Setting, SettingFile, Study, StudyFile};
