//! A second, independent set of greedy episodes for a trial's model: how much of a trial's
//! "success" or "miss" is its one test episode's luck (design §7).
//!
//! A trial is scored by `test_episodes` greedy episodes (one, in the presets) from the run's
//! test streams. A bar about *staying* solved is then judged on one start per trial. These
//! episodes start from streams no trial of the run draws from, and nothing learns from them:
//! they are not experience, and a run's `env_steps` does not count them.

use crate::data::Episode;
use crate::ddm::Ddm;
use crate::env::{checked_target_frame, Env};
use crate::runs::EvaluationTally;
use crate::settings::LearnConfig;
use crate::Result;

use super::episode::{controlled_episode, greedy_controller, median};
use super::score::score_episodes;
use super::streams::{stream_rng, Stream};

/// One evaluation episode's outcome under the system's measure.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluated {
    /// The episode's index within the trial's evaluation set (its streams).
    pub episode: usize,
    /// The measure's value for this episode alone.
    pub score: f64,
    /// Whether it counts as success.
    pub success: bool,
}

/// The tally `trials.csv` shows of `evaluated` (at least one episode).
pub fn tally(evaluated: &[Evaluated]) -> EvaluationTally {
    let scores: Vec<f64> = evaluated.iter().map(|e| e.score).collect();
    EvaluationTally {
        episodes: evaluated.len(),
        successes: evaluated.iter().filter(|e| e.success).count(),
        score_median: median(&scores),
    }
}

/// `episodes` greedy episodes of `ddm`, trial `trial`'s model of the run configured by
/// `config`, on `env`, each from its own evaluation streams ([`Stream::Evaluate`],
/// [`Stream::EvaluateStart`]) and scored alone as the trial's test episodes are scored.
/// `on_episode(i)` is told after each (progress); an error it returns (the caller wants to
/// stop) ends the evaluation and is returned.
pub fn evaluate_model(
    config: &LearnConfig,
    ddm: &Ddm,
    env: &mut dyn Env,
    trial: usize,
    episodes: usize,
    mut on_episode: impl FnMut(usize) -> Result<()>,
) -> Result<Vec<Evaluated>> {
    let target = checked_target_frame(env)?;
    let mut controller = greedy_controller(&config.nmpc, ddm, target.as_deref())?;
    let measure = &config.system.measure;
    (0..episodes)
        .map(|i| {
            let index = i as u64;
            let played = controlled_episode(
                env,
                ddm,
                &mut controller,
                config.test_steps,
                &mut stream_rng(config.seed, Stream::Evaluate, trial, index),
                &mut stream_rng(config.seed, Stream::EvaluateStart, trial, index),
                |_| Ok(()),
            )?;
            let seen: [&Episode; 1] = [&played.episode];
            let score = score_episodes(&seen, measure, env.n_links(), config.score_steps)?.score;
            on_episode(i + 1)?;
            Ok(Evaluated {
                episode: i,
                score,
                success: measure.is_success(score),
            })
        })
        .collect()
}
