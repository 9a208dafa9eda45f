//! The adaptive learning loop (Algorithm 1, design §7): an agent that has never seen the
//! system, and never sees its state, learns to move it to the target from pixels alone.
//!
//! ```text
//! trial 0:   random torques ─▶ data
//! trial k:   fit PCA, train DDM on all data ─▶ greedy test episode (scored, not kept)
//!            ─▶ ε-greedy NMPC episodes appended to the data
//! ```
//!
//! Everything a run produces lives in its [`RunFolder`]; each trial is committed atomically, so a
//! run killed at any moment resumes after its last completed trial and ends with the same
//! numbers as an uninterrupted one (every random stream derives from the seed and the trial).

mod blur_choice;
mod cost_agreement;
mod episode;
mod evaluate;
mod figures;
mod fit;
mod model_choice;
mod observer;
mod record;
mod schedule;
mod score;
mod streams;

pub use cost_agreement::cost_agreement;
pub use episode::{
    controlled_episode, greedy_controller, median, ControlledEpisode, PixelController,
};
pub use evaluate::{evaluate_model, tally, Evaluated};
pub(crate) use figures::write_run_figures;
pub use figures::{write_curves_figure, write_seeds_report};
pub use observer::{Event, Observer, Quiet};
pub use score::{score_episodes, EpisodeScore};
pub use streams::Stream;

use std::time::Instant;

use crate::env::{checked_target_frame, Env};
use crate::runs::{RunFolder, RunState, Summary};
use crate::settings::LearnConfig;
use crate::{Error, Result};
use fit::fit_model;
use model_choice::Evidence;
use observer::tell;
use record::{test_csv, trial_record, TrialTimes};
use schedule::{first, random_trial, Tested, Trial};

/// Runs (or continues) the learning loop of `config` on `env` in `run` until `config.trials`
/// controlled trials are done, and returns the summary. A fresh folder starts with the random
/// trial; a folder with completed trials continues after the last of them.
///
/// The loop takes its system from the caller, as a training loop takes a Gymnasium `env`: any
/// [`Env`] will do, p2t's presets ([`crate::env::make`]) or a system defined elsewhere. `env`
/// must be the system `config.system` describes (its spec is compared); to continue a run of a
/// system of one's own, pass [`RunFolder::saved_config`] and a new instance of that system.
pub fn learn(
    config: &LearnConfig,
    run: &RunFolder,
    env: &mut dyn Env,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    config.validate()?;
    check_system(config, env)?;
    check_what_steers(config, env)?;
    let target = checked_target_frame(env)?;
    let target = target.as_deref();
    let started = Instant::now();
    let mut state = RunState::load_or_start(run, config)?;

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
    let rule = config.model_choice.strategy();

    for number in state.completed_trials + 1..=config.trials {
        tell(
            observer,
            Event::TrialStarted {
                trial: number,
                trials: config.trials,
                frames: data.len(),
            },
        )?;
        // Update the DDM with all data collected so far.
        let previous = if rule.needs_previous() {
            model.take()
        } else {
            None
        };
        let (retrained, report, fit_times) = fit_model(config, &data, target, number, observer)?;
        let controlled = Instant::now();
        let trial = Trial {
            config,
            state: &state,
            number,
        };
        let chosen = rule.choose(
            retrained,
            previous,
            Evidence {
                trial: &trial,
                data: &data,
                target,
                env: &mut *env,
                observer: &mut *observer,
            },
        )?;
        let ddm = chosen.ddm;

        // Greedy test episodes (ε = 0, not added to the data): the trial's score.
        let Tested {
            episodes: tests,
            score,
            mut controller,
            z_ref,
        } = trial.test(&ddm, target, config.test_episodes, env, observer)?;
        // A second set of starts for the same model, which nothing learns from.
        let evaluation = match config.evaluation_episodes {
            0 => None,
            n => {
                let evaluated = evaluate_model(config, &ddm, env, number, n, |i| {
                    tell(
                        observer,
                        Event::Episode {
                            label: "evaluation",
                            step: i,
                            steps: n,
                        },
                    )
                })?;
                Some(tally(&evaluated))
            }
        };

        // ε-greedy NMPC trial, appended to the data.
        let mut refit_seconds = 0.0;
        let fresh = match chosen.explored {
            Some(fresh) => fresh,
            None if config.refit_steps > 0 => {
                let (fresh, seconds) =
                    trial.explore_refitting(&ddm, &data, target, env, observer)?;
                refit_seconds = seconds;
                fresh
            }
            None => {
                controller.set_epsilon(config.nmpc.epsilon)?;
                trial.explore(&ddm, &mut controller, env, observer)?
            }
        };

        // Episodes whose outcome chose the tested model are experience its score rests on.
        let consulted = &fresh[..chosen.consulted.min(fresh.len())];
        let test = first(tests)?;
        let mut record = trial_record(
            number,
            &data,
            consulted,
            &ddm,
            z_ref.as_deref(),
            &report,
            config.train.alpha as f64,
            TrialTimes {
                train: fit_times.train + refit_seconds,
                control: controlled.elapsed().as_secs_f64() - refit_seconds,
                ..fit_times
            },
            &test,
            &score,
            &config.system.measure,
            chosen.choice,
        );
        record.evaluation = evaluation;
        data.extend(fresh)?;
        let test_csv = test_csv(&config.system, &test);
        state.commit_trial(run, &data, &ddm, &test_csv, record.clone(), started)?;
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
            // A finished run continued without new trials: its figures show the last
            // committed trial's first test again (same model, same streams).
            None => {
                let last = Trial {
                    config,
                    state: &state,
                    number: state.completed_trials,
                };
                first(last.test(ddm, target, 1, env, observer)?.episodes)?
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

/// Refuses a system that gives nothing to steer by, neither a goal frame nor a reward it is
/// scored by (a return's rewards, or a final cost's negated: [`crate::env::Measure::reports_reward`]), or
/// not what `nmpc.cost` asks for:
/// what [`learn`] checks first, for a front end to check before it writes anything.
pub fn check_what_steers(config: &LearnConfig, env: &dyn Env) -> Result<()> {
    let has_goal = checked_target_frame(env)?.is_some();
    let has_reward = config.system.measure.reports_reward();
    if !has_goal && !has_reward {
        return Err(Error::invalid(format!(
            "system '{}' gives neither a goal frame (Env::target_frame) nor a reward it is \
             scored by (its measure is {}): p2t steers by one or both",
            env.spec().name,
            config.system.measure.name()
        )));
    }
    config
        .nmpc
        .cost
        .resolve(has_goal, has_reward)
        .map(|_| ())
        .map_err(|e| Error::invalid(format!("system '{}': {e}", env.spec().name)))
}
