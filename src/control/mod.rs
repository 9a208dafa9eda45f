//! Latent-space NMPC (design §6): choose the torques whose predicted features come closest to
//! the target's, apply the first, repeat at the next frame.
//!
//! Three parts, kept apart so each can be checked alone:
//!
//! - the **problem** ([`NmpcProblem`]): the cost of eq. 7 of a torque sequence under a
//!   [`LatentModel`] and its exact gradient by reverse mode, allocation-free;
//! - the **solver** ([`minimize_bounded`]): L-BFGS-B over any [`Objective`], which reports why
//!   it stopped ([`SolveStop`]) and knows nothing of pendulums;
//! - the **controller** ([`NmpcController`]): warm starts, multi-start, episode resets and
//!   ε-greedy exploration, configured by [`NmpcConfig`].
//!
//! The same problem and controller run on the learned predictor ([`MlpPredictor`]) and on the
//! true dynamics ([`SimulatorModel`], the oracle check of [`oracle_episode`]).
//!
//! ## Reference
//! Paper §4 (eq. 7, Algorithm 1); design §6 and §8.

mod config;
mod controller;
mod ensemble;
mod learned_cost;
mod mlp_model;
mod model;
mod oracle;
mod problem;
mod solver;

pub use config::{CostTerms, NmpcConfig, REAL_TIME_MAX_ITER};
pub use controller::{Action, NmpcController, Plan};
pub use ensemble::{Ensemble, EnsembleTape};
pub use learned_cost::{learned_cost_episode, LearnedCostTape, TrueDynamicsLearnedCost};
pub use mlp_model::{MlpPredictor, MlpTape};
pub use model::LatentModel;
pub use oracle::{
    oracle_episode, oracle_episode_exploring, OracleEpisode, SimulatorModel, SimulatorTape,
};
pub use problem::NmpcProblem;
pub use solver::{minimize_bounded, Objective, Solution, SolveReport, SolveStop, SolverSettings};
