//! p2t's integration tests, as one binary: each module below was a test binary of its own,
//! and each linked the whole crate; one link instead of sixteen (docs/guide.md, "Tests").
//! `cargo test --release --test suite MODULE::` runs one module's tests.

mod cli_ddm;
mod cli_env;
mod control_cli;
mod control_controller;
mod control_ensemble;
mod control_oracle;
mod control_problem;
mod control_solver;
mod control_support;
mod custom_system;
mod dataset;
mod ddm;
mod env;
mod learn;
mod nn;
mod pca;
mod render;
mod run_support;
mod study;
