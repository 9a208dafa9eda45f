//! # p2t — pixels to torques
//!
//! Learns a closed-loop feedback controller for a physical system from camera images alone,
//! after Assael, Wahlström, Schön & Deisenroth (2015), *Data-Efficient Learning of Feedback
//! Policies from Image Pixels using Deep Dynamical Models*.
//!
//! A frame travels through the crate in the order of the method:
//!
//! ```text
//! env (simulate, render) ─frames,u─▶ data (episodes, triples) ─▶ pca ─▶ ddm (encoder, decoder,
//! predictor; joint training) ─▶ control (latent NMPC, ε-greedy) ─▶ learn (Algorithm 1) ─▶ report
//! ```
//!
//! - [`env`]: the [`env::Env`] boundary any system plugs into (a self-describing spec, reset,
//!   step, render, the target frame; true state, angles and poses optional), and p2t's own
//!   single and double pendulum (uniform rods, friction, torque limits, RK4) with their camera.
//! - [`data`]: trajectories and datasets, and the CSV formats of the command-line tool.
//! - [`pca`]: the fixed linear front end that reduces frames to their principal components.
//! - [`ddm`]: the deep dynamical model — encoder, decoder, predictor — and its joint training.
//! - [`nn`]: the small perceptrons, their batched passes and Adam, by hand.
//! - [`control`]: latent-space NMPC (eq. 7) with L-BFGS-B, warm starts and ε-greedy
//!   exploration, and the oracle check that drives it with the true dynamics.
//! - [`settings`]: a run's configuration, the table of presets, and the one function that puts
//!   a run's settings together for every front end (defaults, file, overrides, arguments).
//! - [`runs`]: a run's folder (its layout, opening and continuing it, what a run commits
//!   there, its records and summary), seed lists, and running several runs on the cores.
//! - [`learn`]: the adaptive loop of Algorithm 1 over any `Env`, scoring by the system's own
//!   measure, and the events it tells as it goes.
//! - [`progress`]: those events shown to a person, as bars on a terminal or as lines.
//! - [`config`]: configuration files and `--set key=value` overrides.
//! - [`report`]: images, animations, learning curves and the model's figures.
//!
//! The `p2t` binary is a thin shell over these modules (`src/cli`, the binary's own). Section numbers in comments
//! (`design §3`, or `§3` inside a module) refer to the project's design document,
//! `docs/design.md`; equation numbers (`eq. 6`) to the paper.

pub mod config;
pub mod control;
pub mod data;
pub mod ddm;
pub mod env;
pub mod error;
pub mod learn;
pub mod nn;
pub mod pca;
pub mod progress;
pub mod report;
pub mod runs;
pub mod settings;
pub mod study;

pub use error::{Error, Result};

/// The README's own-system example compiles as written (`cargo test --doc`).
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeExample;
