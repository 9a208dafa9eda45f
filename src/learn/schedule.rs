//! The episodes of a trial, each from its own seeded streams so that a resumed trial runs
//! what an uninterrupted one would: the random trial's, the greedy tests, and the ε-greedy
//! data episodes (side by side on the cores where the system can be copied).

use std::ops::Range;
use std::time::Instant;

use crate::control::NmpcController;
use crate::data::{collect_random_held, Dataset, Episode};
use crate::ddm::{train, training_data, Ddm, TrainConfig, TrainReport};
use crate::env::Env;
use crate::{Error, Result};

use super::episode::{controlled_episode, greedy_controller, ControlledEpisode};
use super::fit::with_reward_head;
use super::observer::{tell, Event, Observer};
use super::score::{score_episodes, EpisodeScore};
use super::streams::{stream_rng, Stream};
use crate::runs::RunState;
use crate::settings::LearnConfig;

/// Trial 0: `episodes_per_trial` episodes of random torques, each held `explore_hold`
/// periods; where the system ends episodes itself, more of them until the trial's decisions
/// are spent ([`decisions_left`]).
pub(crate) fn random_trial(
    config: &LearnConfig,
    env: &mut dyn Env,
    observer: &mut dyn Observer,
) -> Result<Dataset> {
    let mut data = Dataset::for_env(env, config.seed)?;
    let mut rng = stream_rng(config.seed, Stream::Explore, 0, 0);
    let mut start = stream_rng(config.seed, Stream::Start, 0, 0);
    let (steps, hold) = (config.episode_steps, config.explore_hold);
    let mut episodes: Vec<Episode> = collect_random_held(
        env,
        config.episodes_per_trial,
        steps,
        hold,
        &mut rng,
        &mut start,
    )?;
    while let Some(left) = decisions_left(config, &episodes) {
        episodes.extend(collect_random_held(
            env,
            1,
            left.min(steps),
            hold,
            &mut rng,
            &mut start,
        )?);
    }
    data.extend(episodes)?;
    tell(
        observer,
        Event::Note {
            message: &format!("trial 0: {} frames under random torques", data.len()),
        },
    )?;
    Ok(data)
}

/// One controlled trial's episodes: the run's settings, its committed state (the streams)
/// and the trial's number.
pub(crate) struct Trial<'a> {
    pub(crate) config: &'a LearnConfig,
    pub(crate) state: &'a RunState,
    pub(crate) number: usize,
}

/// A trial's greedy tests: their episodes, their score under the system's measure, and the
/// controller that ran them (toward `z_ref`, the target's feature), for the trial's ε-greedy
/// episodes.
pub(crate) struct Tested {
    pub(crate) episodes: Vec<ControlledEpisode>,
    pub(crate) score: EpisodeScore,
    pub(crate) controller: NmpcController,
    /// The goal frame's feature (`None` for a system without one).
    pub(crate) z_ref: Option<Vec<f32>>,
}

impl Trial<'_> {
    /// The trial's first `count` greedy test episodes of `ddm` toward `target` (ε = 0, not
    /// added to the data; a replay needs only the first), scored by the system's measure.
    pub fn test(
        &self,
        ddm: &Ddm,
        target: Option<&[f32]>,
        count: usize,
        env: &mut dyn Env,
        observer: &mut dyn Observer,
    ) -> Result<Tested> {
        let z_ref = target.map(|t| ddm.encode(t));
        let mut controller = greedy_controller(&self.config.nmpc, ddm, target)?;
        let steps = self.config.test_steps;
        let episodes = (0..count as u64)
            .map(|i| {
                controlled_episode(
                    env,
                    ddm,
                    &mut controller,
                    steps,
                    &mut self.rng(Stream::Test, i),
                    &mut self.rng(Stream::TestStart, i),
                    |step| episode_progress(observer, "test", step, steps),
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let seen: Vec<&Episode> = episodes.iter().map(|t| &t.episode).collect();
        let score = score_episodes(
            &seen,
            &self.config.system.measure,
            env.n_links(),
            self.config.score_steps,
        )?;
        Ok(Tested {
            episodes,
            score,
            controller,
            z_ref,
        })
    }

    /// This trial's generator for `stream` and episode `index`, from the run's seed.
    fn rng(&self, stream: Stream, index: u64) -> rand_chacha::ChaCha8Rng {
        stream_rng(self.state.seed, stream, self.number, index)
    }

    /// The trial's `episodes_per_trial` ε-greedy episodes under `controller`: the data the
    /// next trial trains on. Where the system can be copied ([`Env::replica`]) they run side
    /// by side, as many at a time as there are threads, each under its own copy of
    /// `controller`; since every episode starts from `reset` with its own streams and a reset
    /// controller, they give what they give one after another.
    pub(crate) fn explore(
        &self,
        ddm: &Ddm,
        controller: &mut NmpcController,
        env: &mut dyn Env,
        observer: &mut dyn Observer,
    ) -> Result<Vec<Episode>> {
        self.explore_after(Vec::new(), ddm, controller, env, observer)
    }

    /// The rest of the trial's data episodes after `done`, its first ones, which ran already:
    /// ε-greedy under `controller` as in [`Trial::explore`], numbered on from `done`, so that
    /// each draws from the streams its number gives.
    pub(crate) fn explore_after(
        &self,
        done: Vec<Episode>,
        ddm: &Ddm,
        controller: &mut NmpcController,
        env: &mut dyn Env,
        observer: &mut dyn Observer,
    ) -> Result<Vec<Episode>> {
        let numbers =
            done.len().min(self.config.episodes_per_trial)..self.config.episodes_per_trial;
        let width = rayon::current_num_threads().min(numbers.len());
        let replicas = (width > 1)
            .then(|| {
                (0..width)
                    .map(|_| env.replica())
                    .collect::<Option<Vec<_>>>()
            })
            .flatten();
        let mut fresh = done;
        fresh.extend(match replicas {
            Some(mut replicas) => {
                self.side_by_side(ddm, controller, numbers, &mut replicas, observer)?
            }
            None => self.in_turn(ddm, controller, numbers, env, observer)?,
        });
        // Episodes the system ended early leave decisions of the trial's budget: more
        // episodes, each from its own streams, until it is spent.
        while let Some(left) = decisions_left(self.config, &fresh) {
            let e = fresh.len();
            let steps = left.min(self.config.episode_steps);
            let more = self.episode(ddm, controller, env, e, steps, |step| {
                episode_progress(observer, "ε-greedy", step, steps)
            })?;
            fresh.push(more.episode);
        }
        Ok(fresh)
    }

    /// ε-greedy episode `e` of at most `steps` decisions, from its own streams.
    fn episode(
        &self,
        ddm: &Ddm,
        controller: &mut NmpcController,
        env: &mut dyn Env,
        e: usize,
        steps: usize,
        on_step: impl FnMut(usize) -> Result<()>,
    ) -> Result<ControlledEpisode> {
        self.episode_from(ddm, controller, env, (e, e), steps, on_step)
    }

    /// Data episode `e` of at most `steps` decisions, started as data episode `start` is
    /// (`numbers = (e, start)`): two episodes of one start compare two controllers on it.
    fn episode_from(
        &self,
        ddm: &Ddm,
        controller: &mut NmpcController,
        env: &mut dyn Env,
        (e, start): (usize, usize),
        steps: usize,
        on_step: impl FnMut(usize) -> Result<()>,
    ) -> Result<ControlledEpisode> {
        controlled_episode(
            env,
            ddm,
            controller,
            steps,
            &mut self.rng(Stream::Explore, e as u64),
            &mut self.rng(Stream::Start, start as u64),
            on_step,
        )
    }

    /// Data episode `e`, greedy (ε = 0) under `ddm` toward `target`, from the start of data
    /// episode `start`: a model's evidence in `better-greedy` (design §7), which is data like
    /// the trial's other episodes.
    pub(crate) fn greedy_data_episode(
        &self,
        ddm: &Ddm,
        target: Option<&[f32]>,
        (e, start): (usize, usize),
        env: &mut dyn Env,
        observer: &mut dyn Observer,
        label: &str,
    ) -> Result<Episode> {
        let mut controller = greedy_controller(&self.config.nmpc, ddm, target)?;
        self.data_episode_from(ddm, &mut controller, (e, start), env, observer, label)
    }

    /// Data episode `e` under `controller` (greedy or ε-greedy) on `ddm`, from the start of
    /// data episode `start`: two models' episodes from one start, in `better-greedy` and
    /// `paired-episodes` (design §7).
    pub(crate) fn data_episode_from(
        &self,
        ddm: &Ddm,
        controller: &mut NmpcController,
        (e, start): (usize, usize),
        env: &mut dyn Env,
        observer: &mut dyn Observer,
        label: &str,
    ) -> Result<Episode> {
        let steps = self.config.episode_steps;
        let run = self.episode_from(ddm, controller, env, (e, start), steps, |step| {
            episode_progress(observer, label, step, steps)
        })?;
        Ok(run.episode)
    }

    /// The trial's ε-greedy episodes one after another, each planned with a copy of `ddm`
    /// that was trained on after every episode before it ([`LearnConfig::refit_steps`]):
    /// the "retraining more often" of Kamthe & Deisenroth (2018), whose MPC puts each new
    /// transition into the model before the next plan, here once an episode and warm. The
    /// copy keeps `ddm`'s PCA; the refits draw from their own streams. Returns the episodes
    /// and the seconds the refits took.
    pub(crate) fn explore_refitting(
        &self,
        ddm: &Ddm,
        data: &Dataset,
        target: Option<&[f32]>,
        env: &mut dyn Env,
        observer: &mut dyn Observer,
    ) -> Result<(Vec<Episode>, f64)> {
        let config = self.config;
        let (n, full) = (config.episodes_per_trial, config.episode_steps);
        let mut model = ddm.clone();
        let mut seen = training_data(data, &config.train)?.into_owned();
        let mut fresh: Vec<Episode> = Vec::with_capacity(n);
        let mut refit_seconds = 0.0;
        let steps_of_next = |fresh: &[Episode]| match fresh.len() < n {
            true => Some(full),
            false => decisions_left(config, fresh).map(|left| left.min(full)),
        };
        while let Some(steps) = steps_of_next(&fresh) {
            if !fresh.is_empty() {
                let started = Instant::now();
                let report = self.refit(&mut model, &mut seen, &fresh, observer)?;
                // The refit moved the features the reward head reads.
                model = with_reward_head(config, model, &seen, target, (self.number, 0))?;
                refit_seconds += started.elapsed().as_secs_f64();
                let loss = report.validation.unwrap_or(report.train);
                let message = format!(
                    "refit after ε-greedy episode {} of trial {}: {} steps on {} frames, \
                     validation loss {:.3}",
                    fresh.len(),
                    self.number,
                    report.steps,
                    seen.len(),
                    loss.total(config.train.alpha as f64)
                );
                tell(observer, Event::Note { message: &message })?;
            }
            // ε-greedy: the configuration's ε, which a controller made from it has.
            let mut controller = NmpcController::from_ddm(&model, target, &config.nmpc)?;
            let e = fresh.len();
            let run_e = self.episode(&model, &mut controller, env, e, steps, |step| {
                episode_progress(observer, "ε-greedy", step, steps)
            })?;
            fresh.push(run_e.episode);
        }
        Ok((fresh, refit_seconds))
    }

    /// Adds the newest of `fresh` to `seen` and trains `model` on `seen` for `refit_steps`
    /// more steps from its weights, from the stream of the refit after that episode.
    fn refit(
        &self,
        model: &mut Ddm,
        seen: &mut Dataset,
        fresh: &[Episode],
        observer: &mut dyn Observer,
    ) -> Result<TrainReport> {
        if let Some(newest) = fresh.last() {
            seen.push_episode(newest.clone())?;
            if self.config.train.mirror {
                seen.push_episode(newest.mirrored(seen.image_side()))?;
            }
        }
        let refit = TrainConfig {
            max_steps: self.config.refit_steps,
            ..self.config.train.clone()
        };
        let mut rng = self.rng(Stream::Train, fresh.len() as u64);
        let alpha = refit.alpha as f64;
        train(model, seen, &refit, &mut rng, |epoch| {
            tell(
                observer,
                Event::Training {
                    step: epoch.step,
                    max_steps: refit.max_steps,
                    probing: false,
                    val_loss: epoch.validation.map(|v| v.total(alpha)),
                },
            )
        })
    }

    /// The episodes numbered `numbers` one after another on `env`, progress told at every
    /// step.
    fn in_turn(
        &self,
        ddm: &Ddm,
        controller: &mut NmpcController,
        numbers: Range<usize>,
        env: &mut dyn Env,
        observer: &mut dyn Observer,
    ) -> Result<Vec<Episode>> {
        let steps = self.config.episode_steps;
        numbers
            .map(|e| {
                let run_e = self.episode(ddm, controller, env, e, steps, |step| {
                    episode_progress(observer, "ε-greedy", step, steps)
                })?;
                Ok(run_e.episode)
            })
            .collect()
    }

    /// The episodes numbered `numbers` in rounds of one per replica, run on the cores at once;
    /// progress is told after each round, in steps of all those episodes.
    fn side_by_side(
        &self,
        ddm: &Ddm,
        controller: &NmpcController,
        numbers: Range<usize>,
        replicas: &mut [Box<dyn Env>],
        observer: &mut dyn Observer,
    ) -> Result<Vec<Episode>> {
        use rayon::prelude::*;
        let (n, steps) = (numbers.len(), self.config.episode_steps);
        let mut fresh = Vec::with_capacity(n);
        let indices: Vec<usize> = numbers.collect();
        for round in indices.chunks(replicas.len()) {
            let done: Vec<Result<ControlledEpisode>> = round
                .par_iter()
                .zip(replicas.par_iter_mut())
                .map(|(&e, env)| {
                    self.episode(ddm, &mut controller.clone(), env.as_mut(), e, steps, |_| {
                        Ok(())
                    })
                })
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

/// The decisions a trial's data episodes have yet to take, if any: a trial's budget is
/// `episodes_per_trial × episode_steps` decisions, so where the system ended some episodes
/// early (a body fell), further episodes follow until it is spent; a system that never ends
/// its episodes spends it in exactly `episodes_per_trial` of them.
fn decisions_left(config: &LearnConfig, episodes: &[Episode]) -> Option<usize> {
    let budget = config.episodes_per_trial * config.episode_steps;
    let spent: usize = episodes.iter().map(|e| e.len().saturating_sub(1)).sum();
    (spent < budget).then(|| budget - spent)
}

/// The first test episode: the one a trial's records, CSV and GIF show.
pub(crate) fn first(tests: Vec<ControlledEpisode>) -> Result<ControlledEpisode> {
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
