//! `p2t control`: run the NMPC controller on a system and record the episode, with the true
//! dynamics (the oracle check) or with a model learned by `p2t learn`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use p2t::control::{learned_cost_episode, oracle_episode, NmpcConfig, OracleEpisode, SolveReport};
use p2t::data::episode_csv;
use p2t::ddm::Ddm;
use p2t::env::{
    make_env, periods_within_upright, pole_off_upright, Env, Measure, Renderer, StartedOffUpright,
};
use p2t::learn::{controlled_episode, greedy_controller, median, score_episodes, Stream};
use p2t::report::{write_gif, GifFrame};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Environment preset: pendulum, double-pendulum, pendulum-gravity, pendulum-swingup
    /// or cartpole-swingup
    /// (default: the model's, or pendulum with --oracle).
    #[arg(long)]
    pub env: Option<String>,
    /// Control with the true dynamics instead of a learned model (the oracle check).
    #[arg(long, conflicts_with = "model")]
    pub oracle: bool,
    /// A learned model: a run folder of `p2t learn` (its latest checkpoint, system and NMPC
    /// settings) or a checkpoint folder (`RUN/checkpoints/trial-K`, or `p2t train --out`).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// With --oracle: plan on the true dynamics with this learned model's cost instead of the
    /// oracle's, the distance of the features of the frames the true states would give to the
    /// goal frame's (the ladder's middle rung; a run or checkpoint folder, as --model).
    #[arg(long, value_name = "MODEL", requires = "oracle")]
    pub cost_of: Option<PathBuf>,
    /// Output CSV (`t,q1,w1,u1` or `t,q1,q2,w1,w2,u1,u2`); the animation goes beside it as
    /// `.gif`.
    #[arg(long)]
    pub out: PathBuf,
    /// Control periods to run, from rest.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub steps: u32,
    /// Seed of the first initial torque sequence.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Override one NMPC setting, e.g. `--set nmpc.max_iter=20` (the keys of a run's
    /// config.toml, `nmpc.*`, as `p2t learn --set` takes them; repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Start the pole this many degrees off upright, at rest (the cart on its mark), instead
    /// of hanging: the balance rung, whether the learned model's controller (or, with
    /// --cost-of, the learned cost on the true dynamics) holds a pole it did not swing up
    /// (one pole, alone or on a cart).
    #[arg(
        long,
        value_name = "DEG",
        requires = "model",
        allow_negative_numbers = true
    )]
    pub start_deg: Option<f64>,
    /// Enlarge the animation this many times.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=32))]
    pub scale: u32,
}

/// What one controlled episode produced, whichever model drove it.
struct Outcome {
    /// The episode as CSV (the `simulate` format for p2t's arms).
    csv: String,
    /// What the camera saw, `side²` values per frame.
    frames: Vec<f32>,
    side: usize,
    dt: f64,
    measure: Measure,
    score: f64,
    /// Periods from the start the pole stayed within 15° of upright, for a start off upright.
    held: Option<usize>,
    /// Medians over the planned decisions: solver iterations, evaluations, wall time (ms).
    iterations: f64,
    evaluations: f64,
    control_ms: f64,
}

pub fn run(args: Args) -> Result<()> {
    if args.start_deg.is_some() && args.model.is_none() && args.cost_of.is_none() {
        bail!("--start-deg needs --model, or --oracle with --cost-of: the oracle alone starts at rest");
    }
    let (label, nmpc, outcome) = match &args.model {
        Some(model) => learned(&args, model)?,
        None if args.cost_of.is_some() => true_dynamics_learned_cost(&args)?,
        None if args.oracle => oracle(&args)?,
        None => bail!(
            "control needs a model: pass --model DIR (a run folder of `p2t learn` or a checkpoint) \
             or --oracle to control with the true dynamics"
        ),
    };
    std::fs::write(&args.out, &outcome.csv)
        .with_context(|| format!("writing {}", args.out.display()))?;
    let gif_path = args.out.with_extension("gif");
    write_animation(&gif_path, &outcome, args.scale as usize)?;
    let start = match args.start_deg {
        Some(deg) => format!("{deg}° off upright at rest"),
        None => "rest".to_string(),
    };
    eprintln!(
        "{label} (K = {}, λ = {}), {} steps from {start}; median solve {:.0} iteration(s), {:.0} \
         evaluation(s), {:.2} ms",
        nmpc.horizon,
        nmpc.lambda,
        args.steps,
        outcome.iterations,
        outcome.evaluations,
        outcome.control_ms,
    );
    let score = match &outcome.measure {
        Measure::AngleError => format!(
            "final error {:.2}° (mean of the last {} steps)",
            outcome.score,
            (args.steps as usize).min(10)
        ),
        Measure::FinalCost { name, .. } => format!(
            "final {name} {:.4} (mean of the last {} steps)",
            outcome.score,
            (args.steps as usize).min(10)
        ),
        Measure::Return { .. } => format!("return {:.3}", outcome.score),
    };
    if let Some(held) = outcome.held {
        println!(
            "the pole stayed within 15° of upright for {held} of {} periods",
            args.steps
        );
    }
    println!("{score} -> {}, {}", args.out.display(), gif_path.display());
    Ok(())
}

/// The oracle check: the same NMPC, with the preset's learner settings, driven by the
/// simulator's own dynamics, so that it checks the controller `p2t learn` would run.
fn oracle(args: &Args) -> Result<(String, NmpcConfig, Outcome)> {
    let (preset, env) = super::env_config(args.env.as_deref().unwrap_or("pendulum"))?;
    let nmpc = nmpc_config(&p2t::settings::oracle_nmpc(preset), &args.set)?;
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let episode = oracle_episode(&env, &nmpc, args.steps as usize, &mut rng)
        .with_context(|| format!("oracle NMPC on {preset}"))?;
    Ok((
        format!("{preset}: oracle NMPC"),
        nmpc,
        oracle_outcome(&env, &episode),
    ))
}

/// What an episode on the true dynamics produced, its frames drawn by the system's camera.
fn oracle_outcome(env: &p2t::env::EnvConfig, episode: &OracleEpisode) -> Outcome {
    let median_of =
        |f: fn(&SolveReport) -> f64| median(&episode.solves.iter().map(f).collect::<Vec<_>>());
    let renderer = Renderer::new(env);
    let trajectory = &episode.trajectory;
    let frames = (0..trajectory.states.len())
        .flat_map(|i| {
            renderer.render_at(&trajectory.absolute_angles(i), trajectory.cart_position(i))
        })
        .collect();
    let measure = Measure::of_config(env);
    Outcome {
        csv: trajectory.to_csv(),
        frames,
        side: env.image_side,
        dt: env.dt,
        score: episode.final_score(&measure),
        measure,
        iterations: median_of(|s| s.iterations as f64),
        evaluations: median_of(|s| s.evaluations as f64),
        control_ms: median_of(|s| s.elapsed.as_secs_f64() * 1e3),
        held: None,
    }
}

/// The ladder's middle rung: the NMPC on the true dynamics with a learned model's cost, from
/// rest or from a pole off upright.
fn true_dynamics_learned_cost(args: &Args) -> Result<(String, NmpcConfig, Outcome)> {
    let path = args.cost_of.as_deref().context("--cost-of")?;
    let (source, ddm) = super::load_model(path, "--cost-of")?;
    let (preset, env) = match &args.env {
        Some(name) => super::env_config(name)?,
        None => ddm
            .system()
            .preset_parts()
            .context("--cost-of needs a model of one of p2t's presets, which it simulates")?,
    };
    let base = match &source.run_config {
        Some(run) => run.nmpc.clone(),
        None => p2t::settings::preset_nmpc(preset),
    };
    let nmpc = nmpc_config(&base, &args.set)?;
    let start = match args.start_deg {
        Some(deg) => pole_off_upright(env.state_dim(), deg, 0.0).context("--start-deg")?,
        None => env.rest_state(),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let episode = learned_cost_episode(&env, &ddm, &nmpc, &start, args.steps as usize, &mut rng)
        .with_context(|| format!("NMPC on the true dynamics of {preset} with a learned cost"))?;
    let mut outcome = oracle_outcome(&env, &episode);
    outcome.held = args
        .start_deg
        .map(|_| held_upright(&episode.trajectory.states));
    Ok((
        format!(
            "{preset}: NMPC on the true dynamics with the cost of {}",
            path.display()
        ),
        nmpc,
        outcome,
    ))
}

/// A greedy episode under the latent NMPC of a learned model, from pixels only.
fn learned(args: &Args, model: &Path) -> Result<(String, NmpcConfig, Outcome)> {
    let (source, ddm) = super::load_model(model, "--model")?;
    // Without a run's own settings, the preset's learner settings (the library's for a
    // system made outside p2t), on the goal frame alone for a model with no reward head
    // (`p2t train`'s): the cart-pole's learner plans on its reward too.
    let for_this_model = |nmpc: NmpcConfig| match ddm.reward() {
        Some(_) => nmpc,
        None => NmpcConfig {
            cost: p2t::control::CostTerms::Goal,
            ..nmpc
        },
    };
    let preset_nmpc = |spec: &p2t::env::SystemSpec| match spec.preset_parts() {
        Ok((preset, _)) => for_this_model(p2t::settings::preset_nmpc(preset)),
        Err(_) => NmpcConfig::default(),
    };
    let (mut env, base_nmpc) = match (&args.env, &source.run_config) {
        (Some(name), _) => {
            let (preset, config) = super::env_config(name)?;
            (
                make_env(&config)?,
                for_this_model(p2t::settings::preset_nmpc(preset)),
            )
        }
        (None, Some(run)) => (p2t::env::make(&run.system)?, run.nmpc.clone()),
        (None, None) => (p2t::env::make(ddm.system())?, preset_nmpc(ddm.system())),
    };
    if let Some(deg) = args.start_deg {
        env = Box::new(StartedOffUpright::new(env, deg).context("--start-deg")?);
    }
    check_model_fits(&ddm, env.as_ref())?;
    let nmpc = nmpc_config(&base_nmpc, &args.set)?;
    let goal = p2t::env::required_target_frame(env.as_ref())?;
    let mut controller = greedy_controller(&nmpc, &ddm, Some(&goal))?;
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let mut start = Stream::TestStart.rng(args.seed, 0, 0);
    let steps = args.steps as usize;
    let episode = controlled_episode(
        env.as_mut(),
        &ddm,
        &mut controller,
        steps,
        &mut rng,
        &mut start,
        |_| Ok(()),
    )?;
    let spec = env.spec().clone();
    let score = score_episodes(
        &[&episode.episode],
        &spec.measure,
        env.n_links(),
        steps.min(10),
    )?;
    let (iterations, evaluations) = episode.solver_effort_median();
    let csv = if spec.is_preset() {
        episode.trajectory(spec.n_controls, spec.dt).to_csv()
    } else {
        episode_csv(&episode.episode, spec.n_controls, spec.dt)
    };
    let outcome = Outcome {
        csv,
        side: spec.image_side,
        dt: spec.dt,
        measure: spec.measure.clone(),
        score: score.score,
        iterations,
        evaluations,
        control_ms: episode.control_ms_median(),
        held: args.start_deg.map(|_| {
            let rows = episode.episode.states.chunks_exact(env.state_dim().max(1));
            periods_within_upright(rows.map(|s| s[0]), HELD_BAND_DEG)
        }),
        frames: episode.episode.frames,
    };
    Ok((
        format!("{}: learned NMPC from {}", spec, model.display()),
        nmpc,
        outcome,
    ))
}

/// How far off upright a pole may lean and still count as held, for the balance rung.
const HELD_BAND_DEG: f64 = 15.0;

/// Periods a recorded trajectory's pole stays within [`HELD_BAND_DEG`] of upright.
fn held_upright(states: &[Vec<f64>]) -> usize {
    periods_within_upright(states.iter().map(|s| s[0]), HELD_BAND_DEG)
}

/// Refuses a model whose images or torques do not match the system it would control.
fn check_model_fits(ddm: &Ddm, env: &dyn Env) -> Result<()> {
    if ddm.image_side() != env.image_side() {
        bail!(
            "the model sees {0}×{0} images, the system renders {1}×{1}",
            ddm.image_side(),
            env.image_side()
        );
    }
    if ddm.n_controls() != env.n_controls() {
        bail!(
            "the model has {} torque input(s), the system {} joint(s)",
            ddm.n_controls(),
            env.n_controls()
        );
    }
    Ok(())
}

fn nmpc_config(base: &NmpcConfig, overrides: &[String]) -> Result<NmpcConfig> {
    Ok(base.with_overrides(overrides)?)
}

/// The camera's view of the episode as a GIF.
fn write_animation(path: &Path, outcome: &Outcome, scale: usize) -> Result<()> {
    let side = outcome.side;
    let gif_frames: Vec<GifFrame> = outcome
        .frames
        .chunks_exact(side * side)
        .map(|pixels| GifFrame {
            pixels,
            width: side,
            height: side,
        })
        .collect();
    write_gif(path, &gif_frames, outcome.dt, scale)?;
    Ok(())
}
