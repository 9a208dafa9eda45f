//! The adaptive learning loop (Algorithm 1, design §7): an agent that has never seen the
//! system, and never sees its state, learns to move it to the target from pixels alone.
//!
//! ```text
//! trial 0:   random torques ─▶ data
//! trial k:   fit PCA, train DDM on all data ─▶ greedy test episode (scored, not kept)
//!            ─▶ ε-greedy NMPC episodes appended to the data
//! ```
//!
//! Everything a run produces lives in its [`RunDir`]; each trial is committed atomically, so a
//! run killed at any moment resumes after its last completed trial and ends with the same
//! numbers as an uninterrupted one (every random stream derives from the seed and the trial).

mod aggregate;
mod config;
mod cost_agreement;
mod episode;
mod figures;
mod model_choice;
mod progress;
mod records;
mod run_dir;
mod score;
mod state;
mod warm_start;

pub(crate) use aggregate::quantile;
pub use aggregate::{check_distinct_seeds, parse_seeds, parse_seeds_named, Aggregate, TrialStats};
pub use config::{LearnConfig, Learner};
pub use cost_agreement::{cost_agreement, rank_correlation};
pub(crate) use episode::median;
pub use episode::{controlled_episode, ControlledEpisode, PixelController};
pub use figures::{
    write_learning_curve, write_learning_curves, write_run_figures, write_seeds_report,
    write_step_curves,
};
pub use model_choice::{
    distance_to_target, newest_episodes, open_loop_error, ModelChoice, ModelChoiceRule,
};
pub use progress::{Event, LineSink, Observer, ProgressDisplay, Quiet, RunProgress};
pub use records::{summary_table, trials_csv, Summary, TrialRecord, TrialSummary};
pub use run_dir::{timestamp_utc, write_atomic, RunDir};
pub use score::{score_episodes, EpisodeScore};
pub use state::{latest_checkpoint, ModelSource, RunState, Stream};
pub use warm_start::carry_across_pca;

use records::TrialTimes;
use std::time::Instant;

use crate::control::NmpcController;
use crate::data::{collect_random_held, Dataset, Episode};
use crate::ddm::{train, train_fresh, ColdStartProgress, Ddm, TrainConfig};
use crate::env::Env;
use crate::pca::Pca;
use crate::{Error, Result};

/// Runs (or continues) the learning loop of `config` on `env` in `run` until `config.trials`
/// controlled trials are done, and returns the summary. A fresh folder starts with the random
/// trial; a folder with completed trials continues after the last of them.
///
/// The loop takes its system from the caller, as a training loop takes a Gymnasium `env`: any
/// [`Env`] will do, p2t's presets ([`crate::env::make`]) or a system defined elsewhere. `env`
/// must be the system `config.system` describes (its spec is compared); to continue a run of a
/// system of one's own, pass [`RunState::saved_config`] and a new instance of that system.
pub fn learn(
    config: &LearnConfig,
    run: &RunDir,
    env: &mut dyn Env,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    config.validate()?;
    check_system(config, env)?;
    let started = Instant::now();
    let mut state = RunState::load_or_start(run, config)?;
    let target = target_frame(env)?;

    // Trial 0: follow a random control strategy and record data.
    let mut data = match state.load_dataset(run)? {
        Some(data) => data,
        None => {
            let data = random_trial(config, env, observer)?;
            state.commit_random_trial(run, &data, started)?;
            data
        }
    };
    let mut model = state.load_model(run)?;
    let mut last_test = None;

    for trial in state.completed_trials + 1..=config.trials {
        tell(
            observer,
            Event::TrialStarted {
                trial,
                trials: config.trials,
                frames: data.len(),
            },
        )?;
        // Update the DDM with all data collected so far.
        let previous = match config.model_choice {
            ModelChoiceRule::Retrained => None,
            _ => model.clone(),
        };
        let (retrained, report, fit_times) =
            fit_model(config, &data, &target, model.take(), trial, observer)?;
        let controlled = Instant::now();
        let (ddm, explored, model_choice) = match config.model_choice {
            ModelChoiceRule::Retrained => (retrained, None, None),
            ModelChoiceRule::BetterPrediction => {
                let (ddm, choice) = model_choice::choose_by_prediction(
                    retrained,
                    previous,
                    &data,
                    config.episodes_per_trial,
                    config.nmpc.horizon,
                );
                (ddm, None, choice)
            }
            ModelChoiceRule::BetterEpisodes => {
                // The retrained model explores first; its episodes are the evidence.
                let mut explorer =
                    greedy_controller(&config.nmpc, &retrained, retrained.encode(&target))?;
                explorer.set_epsilon(config.nmpc.epsilon)?;
                let fresh = data_episodes(
                    config,
                    &state,
                    &retrained,
                    &mut explorer,
                    env,
                    trial,
                    observer,
                )?;
                let used_before = state
                    .records
                    .last()
                    .and_then(|r| r.model_choice)
                    .and_then(|c| c.used_error());
                let (ddm, choice) = model_choice::choose_by_episodes(
                    retrained,
                    previous.map(|p| (p, used_before)),
                    &fresh,
                    &target,
                    config.score_steps,
                );
                (ddm, Some(fresh), choice)
            }
        };

        // Greedy test episodes (ε = 0, not added to the data): the trial's score.
        let z_ref = ddm.encode(&target);
        let mut controller = greedy_controller(&config.nmpc, &ddm, z_ref.clone())?;
        let tests = test_episodes(
            config,
            &state,
            &ddm,
            &mut controller,
            env,
            trial,
            config.test_episodes,
            observer,
        )?;
        let score = score_tests(config, env, &tests)?;

        // ε-greedy NMPC trial, appended to the data.
        let fresh = match explored {
            Some(fresh) => fresh,
            None => {
                controller.set_epsilon(config.nmpc.epsilon)?;
                data_episodes(config, &state, &ddm, &mut controller, env, trial, observer)?
            }
        };

        let test = first(tests)?;
        let record = records::trial_record(
            trial,
            &data,
            &ddm,
            &z_ref,
            &report,
            config.train.alpha as f64,
            TrialTimes {
                control: controlled.elapsed().as_secs_f64(),
                ..fit_times
            },
            &test,
            &score,
            &config.system.measure,
            model_choice,
        );
        data.extend(fresh)?;
        state.commit_trial(run, config, &data, &ddm, &test, record.clone(), started)?;
        tell(
            observer,
            Event::TrialDone {
                record: &record,
                measure: &config.system.measure,
            },
        )?;
        model = Some(ddm);
        last_test = Some(test);
    }
    if let Some(ddm) = &model {
        let test = match last_test {
            Some(test) => test,
            // Resumed after the last trial: replay its test episode (same model, same stream).
            None => {
                let mut controller = greedy_controller(&config.nmpc, ddm, ddm.encode(&target))?;
                let trial = state.completed_trials;
                first(test_episodes(
                    config,
                    &state,
                    ddm,
                    &mut controller,
                    env,
                    trial,
                    1,
                    observer,
                )?)?
            }
        };
        write_run_figures(run, config, &state.records, ddm, &data, &test, env)?;
    }
    Ok(state.summary(config))
}

/// Refuses a system other than the one the configuration (and so the run) describes.
fn check_system(config: &LearnConfig, env: &dyn Env) -> Result<()> {
    let spec = env.spec();
    spec.validate()
        .map_err(|e| Error::invalid(format!("the system's spec: {e}")))?;
    match config.system.first_difference(spec) {
        None => Ok(()),
        Some(field) => Err(Error::invalid(format!(
            "the configuration describes system '{}', but the environment given is '{}' \
             (they differ in {field})",
            config.system, spec
        ))),
    }
}

/// The target frame, checked against the spec's image size.
fn target_frame(env: &dyn Env) -> Result<Vec<f32>> {
    let target = env.target_frame();
    let frame_len = env.spec().frame_len();
    if target.len() != frame_len || target.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(format!(
            "system '{}' gave a target frame of {} values, expected {frame_len} finite ones",
            env.spec().name,
            target.len()
        )));
    }
    Ok(target)
}

/// The trial's `episodes_per_trial` ε-greedy episodes under `controller`, each from its own
/// seeded streams: the data the next trial trains on. Where the system can be copied
/// ([`Env::replica`]) they run side by side, as many at a time as there are threads, each
/// under its own copy of `controller`; since every episode starts from `reset` with its own
/// streams and a reset controller, they give what they give one after another.
fn data_episodes(
    config: &LearnConfig,
    state: &RunState,
    ddm: &Ddm,
    controller: &mut NmpcController,
    env: &mut dyn Env,
    trial: usize,
    observer: &mut dyn Observer,
) -> Result<Vec<Episode>> {
    let exploration = Exploration {
        config,
        state,
        ddm,
        trial,
    };
    let width = rayon::current_num_threads().min(config.episodes_per_trial);
    if width > 1 {
        if let Some(mut replicas) = (0..width)
            .map(|_| env.replica())
            .collect::<Option<Vec<_>>>()
        {
            return exploration.side_by_side(controller, &mut replicas, observer);
        }
    }
    exploration.in_turn(controller, env, observer)
}

/// What a trial's ε-greedy episodes share: the run, the model and the trial.
struct Exploration<'a> {
    config: &'a LearnConfig,
    state: &'a RunState,
    ddm: &'a Ddm,
    trial: usize,
}

impl Exploration<'_> {
    /// Episode `e`, from its own streams.
    fn episode(
        &self,
        controller: &mut NmpcController,
        env: &mut dyn Env,
        e: usize,
        on_step: impl FnMut(usize) -> Result<()>,
    ) -> Result<ControlledEpisode> {
        controlled_episode(
            env,
            self.ddm,
            controller,
            self.config.episode_steps,
            &mut self.state.rng(Stream::Explore, self.trial, e as u64),
            &mut self.state.rng(Stream::Start, self.trial, e as u64),
            on_step,
        )
    }

    /// The episodes one after another on `env`, progress told at every step.
    fn in_turn(
        &self,
        controller: &mut NmpcController,
        env: &mut dyn Env,
        observer: &mut dyn Observer,
    ) -> Result<Vec<Episode>> {
        let steps = self.config.episode_steps;
        (0..self.config.episodes_per_trial)
            .map(|e| {
                let run_e = self.episode(controller, env, e, |step| {
                    episode_progress(observer, "ε-greedy", step, steps)
                })?;
                Ok(run_e.episode)
            })
            .collect()
    }

    /// The episodes in rounds of one per replica, run on the cores at once; progress is told
    /// after each round, in steps of all the trial's episodes.
    fn side_by_side(
        &self,
        controller: &NmpcController,
        replicas: &mut [Box<dyn Env>],
        observer: &mut dyn Observer,
    ) -> Result<Vec<Episode>> {
        use rayon::prelude::*;
        let (n, steps) = (self.config.episodes_per_trial, self.config.episode_steps);
        let mut fresh = Vec::with_capacity(n);
        let indices: Vec<usize> = (0..n).collect();
        for round in indices.chunks(replicas.len()) {
            let done: Vec<Result<ControlledEpisode>> = round
                .par_iter()
                .zip(replicas.par_iter_mut())
                .map(|(&e, env)| self.episode(&mut controller.clone(), env.as_mut(), e, |_| Ok(())))
                .collect();
            for run_e in done {
                fresh.push(run_e?.episode);
            }
            episode_progress(
                observer,
                "ε-greedy episodes",
                fresh.len() * steps,
                n * steps,
            )?;
        }
        Ok(fresh)
    }
}

/// The greedy (ε = 0) controller of a model with the settings `nmpc`: latent NMPC toward
/// `z_ref`, the target frame's feature.
pub fn greedy_controller(
    nmpc: &crate::control::NmpcConfig,
    ddm: &Ddm,
    z_ref: Vec<f32>,
) -> Result<NmpcController> {
    let mut controller = NmpcController::from_predictor(ddm.predictor(), ddm.u_max(), z_ref, nmpc)?;
    controller.set_epsilon(0.0)?;
    Ok(controller)
}

/// The first `count` greedy test episodes of `trial`, each from its own seeded streams (a
/// replay needs only the first of them).
#[allow(clippy::too_many_arguments)]
fn test_episodes(
    config: &LearnConfig,
    state: &RunState,
    ddm: &Ddm,
    controller: &mut NmpcController,
    env: &mut dyn Env,
    trial: usize,
    count: usize,
    observer: &mut dyn Observer,
) -> Result<Vec<ControlledEpisode>> {
    (0..count as u64)
        .map(|i| {
            controlled_episode(
                env,
                ddm,
                controller,
                config.test_steps,
                &mut state.rng(Stream::Test, trial, i),
                &mut state.rng(Stream::TestStart, trial, i),
                |step| episode_progress(observer, "test", step, config.test_steps),
            )
        })
        .collect()
}

/// The trial's score: the system's measure over its test episodes.
fn score_tests(
    config: &LearnConfig,
    env: &dyn Env,
    tests: &[ControlledEpisode],
) -> Result<EpisodeScore> {
    let episodes: Vec<&Episode> = tests.iter().map(|t| &t.episode).collect();
    score_episodes(
        &episodes,
        &config.system.measure,
        env.n_links(),
        config.score_steps,
    )
}

/// The first test episode: the one a trial's records, CSV and GIF show.
fn first(tests: Vec<ControlledEpisode>) -> Result<ControlledEpisode> {
    tests
        .into_iter()
        .next()
        .ok_or_else(|| Error::invalid("test_episodes must be at least 1, got 0"))
}

fn episode_progress(
    observer: &mut dyn Observer,
    label: &str,
    step: usize,
    steps: usize,
) -> Result<()> {
    tell(observer, Event::Episode { label, step, steps })
}

/// Tells `observer` of `event`, then asks whether to go on.
fn tell(observer: &mut dyn Observer, event: Event<'_>) -> Result<()> {
    observer.on(event);
    observer.proceed()
}

/// Trial 0: `episodes_per_trial` episodes of uniform random torques.
fn random_trial(
    config: &LearnConfig,
    env: &mut dyn Env,
    observer: &mut dyn Observer,
) -> Result<Dataset> {
    let mut data = Dataset::for_env(env, config.seed)?;
    let mut rng = state::stream_rng(config.seed, Stream::Explore, 0, 0);
    let mut start = state::stream_rng(config.seed, Stream::Start, 0, 0);
    let episodes: Vec<Episode> = collect_random_held(
        env,
        config.episodes_per_trial,
        config.episode_steps,
        config.explore_hold,
        &mut rng,
        &mut start,
    )?;
    data.extend(episodes)?;
    tell(
        observer,
        Event::Note {
            message: &format!("trial 0: {} frames under random torques", data.len()),
        },
    )?;
    Ok(data)
}

/// PCA on all frames (and the target frame if configured), then the DDM trained on all
/// triples: from the previous trial's weights carried across the new PCA basis when
/// `warm_start` is on, otherwise from a fresh orthogonal initialisation.
fn fit_model(
    config: &LearnConfig,
    data: &Dataset,
    target: &[f32],
    previous: Option<Ddm>,
    trial: usize,
    observer: &mut dyn Observer,
) -> Result<(Ddm, crate::ddm::TrainReport, TrialTimes)> {
    let d = data.frame_len();
    let started = Instant::now();
    let extra = if config.pca_include_target {
        target
    } else {
        &[]
    };
    let pca = Pca::fit_blurred(
        data.frames(),
        extra,
        d,
        config.ddm.pca_dim,
        config.ddm.pca_blur,
    )?;
    let pca_seconds = started.elapsed().as_secs_f64();
    let trained = Instant::now();
    let seed = config.seed;
    let (mut ddm, train_config, warm) = match previous {
        Some(mut ddm) if config.warm_start => {
            carry_across_pca(&mut ddm, pca)?;
            let tc = TrainConfig {
                max_steps: config.warm_max_steps,
                ..config.train.clone()
            };
            (ddm, tc, true)
        }
        _ => {
            let mut rng = state::stream_rng(seed, Stream::Init, trial, 0);
            let ddm = Ddm::new(&config.ddm, pca, &config.system, &mut rng)?;
            (ddm, config.train.clone(), false)
        }
    };
    let mut rng = state::stream_rng(seed, Stream::Train, trial, 0);
    let alpha = train_config.alpha as f64;
    let mut report_progress = |progress: ColdStartProgress<'_>| {
        tell(
            observer,
            Event::Training {
                step: progress.done,
                max_steps: progress.budget,
                probing: progress.epoch.is_none(),
                val_loss: progress
                    .epoch
                    .and_then(|e| e.validation)
                    .map(|v| v.total(alpha)),
            },
        )
    };
    let report = if warm {
        let budget = train_config.max_steps;
        train(&mut ddm, data, &train_config, &mut rng, |epoch| {
            report_progress(ColdStartProgress {
                done: epoch.step,
                budget,
                epoch: Some(epoch),
            })
        })?
    } else {
        train_fresh(&mut ddm, data, &train_config, &mut rng, report_progress)?
    };
    let times = TrialTimes {
        pca: pca_seconds,
        train: trained.elapsed().as_secs_f64(),
        control: 0.0,
    };
    Ok((ddm, report, times))
}
