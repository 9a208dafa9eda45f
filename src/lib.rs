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
//! - [`env`]: the single and double pendulum (uniform rods, friction, torque limits, RK4) and
//!   the renderer that turns a state into the grayscale image the learner sees.
//! - [`data`]: trajectories and datasets, and the CSV formats of the command-line tool.
//! - [`pca`]: the fixed linear front end that reduces frames to their principal components.
//! - [`ddm`]: the deep dynamical model — encoder, decoder, predictor — and its joint training.
//! - [`nn`]: the small perceptrons, their batched passes and Adam, by hand.
//! - [`control`]: latent-space NMPC (eq. 7) with L-BFGS-B, warm starts and ε-greedy
//!   exploration, and the oracle check that drives it with the true dynamics.
//! - [`learn`]: the adaptive loop of Algorithm 1, its run folders, resume and statistics.
//! - [`config`]: configuration files and `--set key=value` overrides.
//! - [`report`]: images, animations and figures.
//!
//! The `p2t` binary is a thin shell over these modules (`src/cli`). Section numbers in comments
//! (`§3`) refer to the design notes; equation numbers (`eq. 6`) to the paper.

pub mod cli;
pub mod config;
pub mod control;
pub mod data;
pub mod ddm;
pub mod env;
pub mod error;
pub mod learn;
pub mod nn;
pub mod pca;
pub mod report;

pub use error::{Error, Result};
