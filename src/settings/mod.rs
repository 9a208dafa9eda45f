//! A run's settings: the one configuration of a learning run ([`LearnConfig`], every run
//! folder's `config.toml`), the table of presets that holds every default that differs
//! between systems, and the one function that puts a run's settings together for every front
//! end ([`assemble`]: the command line, Python's `p2t.learn`, studies).
//!
//! **The precedence, lowest first:** the system's defaults under its learner (a preset's own,
//! or the general learner's), then a configuration file, then `key=value` overrides, then the
//! explicit arguments (`seed`, `trials`). So `--seed 1 --set seed=5` learns seed 1, from the
//! command line, from Python and in a study alike.

mod assemble;
mod config;
mod legacy;
mod presets;

pub use assemble::{assemble, preset_named_in, Request, SystemSource};
pub use config::{LearnConfig, Learner, ModelChoiceRule};
pub(crate) use legacy::read_config;
pub use presets::{oracle_nmpc, paper_ddm, preset_nmpc};
