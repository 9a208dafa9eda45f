//! The definition of the command-line interface and the glue to the library; no method lives
//! here.

mod collect;
mod control;
mod curves;
mod evaluate;
mod fall;
mod info;
mod latent;
mod learn;
mod predict;
mod render;
mod simulate;
mod study;
mod train;

use anyhow::Result;
use clap::{Parser, Subcommand};

use p2t::env::{EnvConfig, Preset};

/// p2t — pixels to torques: learn a feedback controller from camera images alone.
#[derive(Debug, Parser)]
#[command(name = "p2t", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands, one per stage of the method.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Learn to bring the system to its target from pixels alone (Algorithm 1): the main job.
    ///
    /// A random trial, then controlled trials, each retraining the model on everything seen
    /// and scoring it in a greedy test episode by the system's own measure.
    ///
    /// Your own system: this command runs p2t's presets. A system of your own (another
    /// crate's simulator, a rig with a camera) plugs into the same loop from Rust: implement
    /// `p2t::env::Env` (a spec, reset, step, render, target_frame) and call
    /// `p2t::learn::learn` with it; see examples/custom_system.rs and docs/guide.md, "Bring your
    /// own system". Its run folders are the same; `--resume` on one says that p2t cannot
    /// recreate a system made elsewhere.
    Learn(learn::Args),
    /// Run a study: named settings (and a grid) of overrides × seeds, one run folder each, and
    /// one report (study.csv, summary.md, study.png); on this machine's cores or on Ray.
    Study(study::Args),
    /// Simulate a system under a given torque sequence and write its trajectory as CSV.
    Simulate(simulate::Args),
    /// Render a pose as PNG, or a simulated trajectory as an animated GIF.
    Render(render::Args),
    /// Show a preset's parameters.
    Info(info::Args),
    /// Run the NMPC controller from rest and record the episode as CSV and GIF.
    Control(control::Args),
    /// A run's last model on a second, independent set of starts: how much of its last
    /// score is its one test episode's luck (nothing learns from these episodes).
    Evaluate(evaluate::Args),
    /// Record random-torque episodes from rest as a dataset folder.
    Collect(collect::Args),
    /// Fit the PCA and train the deep dynamical model on a dataset.
    Train(train::Args),
    /// Draw open-loop predicted frames against the true ones.
    Predict(predict::Args),
    /// Draw the learned features of frames along a full turn.
    Latent(latent::Args),
    /// The model rung at the top: from a few degrees off upright, at rest and with no force,
    /// the true fall beside the model's prediction of it.
    Fall(fall::Args),
    /// Draw the learning curves of finished runs from their summaries alone (`summary.json`,
    /// as results/ keeps them): each seed's score per trial, the median and quartiles.
    Curves(curves::Args),
}

/// Parses the command line and runs the chosen subcommand.
pub fn run() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Learn(args) => learn::run(args),
        Command::Study(args) => study::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::Render(args) => render::run(args),
        Command::Info(args) => info::run(args),
        Command::Control(args) => control::run(args),
        Command::Evaluate(args) => evaluate::run(args),
        Command::Collect(args) => collect::run(args),
        Command::Train(args) => train::run(args),
        Command::Predict(args) => predict::run(args),
        Command::Latent(args) => latent::run(args),
        Command::Fall(args) => fall::run(args),
        Command::Curves(args) => curves::run(args),
    }
}

/// Resolves an `--env` name to its preset configuration.
pub(crate) fn env_config(name: &str) -> Result<(Preset, EnvConfig)> {
    let preset: Preset = name.parse()?;
    Ok((preset, preset.env_config()))
}

/// The learned model at `path` (a run folder or a checkpoint folder) and where it was found,
/// errors naming the command-line `flag` that gave it.
pub(crate) fn load_model(
    path: &std::path::Path,
    flag: &str,
) -> Result<(p2t::runs::ModelSource, p2t::ddm::Ddm)> {
    use anyhow::Context;
    let source = p2t::runs::ModelSource::find(path).context(flag.to_string())?;
    let ddm = p2t::ddm::Ddm::load(&source.checkpoint)
        .with_context(|| format!("loading the model in {}", source.checkpoint.display()))?;
    Ok((source, ddm))
}
