//! Run management, the same for every front end (the `p2t` command, Python's `p2t.learn`,
//! studies): where a run's folder is, whether a folder starts a run or continues one, seed
//! lists, the seeds' table, and running several runs on this machine's cores.
//!
//! **The rule for continuing a run:** the same arguments on a folder that holds a run continue
//! it after its last committed trial; a larger number of trials extends it. A folder holding a
//! run of another configuration is refused with the first setting that differs, and a
//! non-empty folder without a run is refused, never written into. `--resume DIR` (and
//! `p2t.learn(out=DIR)`) continues a run with the configuration it was started with.

mod folder;
mod seeds;
mod workers;

pub use folder::{default_run_dir, default_seeds_dir, open_or_continue, read_summary, OpenedRun};
pub(crate) use seeds::{check_distinct_seeds, parse_seeds_named};
pub use seeds::{parse_seeds, seed_table};
pub(crate) use workers::on_workers;
