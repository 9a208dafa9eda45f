//! Which model a trial uses: the retrained one, or the previous trial's where that one looks
//! better (design §7). Options for staying solved once solved, decided from what the agent
//! observed only — frames and torques, never the state or the test score.
//!
//! A retrained model can be worse than the one it replaces (another fold of the feature
//! circle, a predictor that drifts near the target), and a controller that held the target
//! then loses it. Three rules compare the models:
//! - `better-prediction`: both predict the newest episodes open loop over the controller's
//!   horizon, decoded to pixels (each model through its own PCA). The retrained model has
//!   trained on those episodes and the previous one has not, so this leans to the new model.
//! - `better-episodes`: the retrained model drives the trial's ε-greedy data episodes first;
//!   how far their last frames are from the target frame, in pixels, is compared with the same
//!   for the episodes of the model in use before. The worse of the two is not used for the
//!   trial's test. The frames are compared as the PCA sees them: blurred by the system's
//!   `frame_blur` where the camera needs it (a pole 1–2 pixels wide, whose raw distance to the goal frame
//!   does not grow with the angle to it), raw otherwise. Where the plan steers by the reward,
//!   the episodes are judged by the system's measure on the rewards they reported instead.
//! - `better-greedy`: each model drives one of the trial's data episodes greedily (ε = 0),
//!   both from the same start, judged as `better-episodes` judges; the better one drives the
//!   rest, ε-greedy, and the test. The previous model is measured afresh every trial, on the
//!   start the retrained one faced, where `better-episodes` compares with what it did when it
//!   was new (kept for three trials, its evidence was three trials old), and ε's random torques,
//!   which could drop a pole either model held, judge neither.
//! - `paired-episodes`: the trial's data episodes in pairs from one start, ε-greedy, the
//!   retrained model driving one of each pair and the previous model the other; the model
//!   whose episodes fell less short of the task drives the rest and the test. As in
//!   `better-greedy` the previous model is measured afresh every trial, but on half the
//!   episodes rather than one, and under the exploration the data are collected with. Where
//!   starts are random, `better-episodes` sets a model's episodes from one trial's starts
//!   against a record its rival set on other starts when it was new: a lucky record then
//!   stands for the rest of the run (docs/results.md, "One model all run").

use std::ops::Range;

use super::episode::greedy_controller;
use super::observer::Observer;
use super::schedule::Trial;
use super::score::shortfall;
use crate::control::NmpcController;
use crate::data::{Dataset, Episode};
use crate::ddm::Ddm;
use crate::env::{Env, Measure};
use crate::pca::{GaussianBlur, Pca};
use crate::runs::ModelChoice;
use crate::settings::{LearnConfig, ModelChoiceRule};
use crate::Result;

impl ModelChoiceRule {
    /// The rule as the loop applies it.
    pub(crate) fn strategy(self) -> &'static dyn ChooseModel {
        match self {
            ModelChoiceRule::Retrained => &UseRetrained,
            ModelChoiceRule::BetterPrediction => &ByPrediction,
            ModelChoiceRule::BetterEpisodes => &ByEpisodes,
            ModelChoiceRule::BetterGreedy => &ByGreedy,
            ModelChoiceRule::PairedEpisodes => &ByPairs,
        }
    }
}

/// What a rule may look at to compare the models: the trial (its settings and streams), the
/// data so far, the target frame and the system itself.
pub(crate) struct Evidence<'a> {
    pub(crate) trial: &'a Trial<'a>,
    pub(crate) data: &'a Dataset,
    pub(crate) target: Option<&'a [f32]>,
    pub(crate) env: &'a mut dyn Env,
    pub(crate) observer: &'a mut dyn Observer,
}

/// The model a trial uses, with the trial's data episodes where the rule ran them already
/// (the first `consulted` of them its evidence), and what the comparison saw.
pub(crate) struct Chosen {
    pub(crate) ddm: Ddm,
    pub(crate) explored: Option<Vec<Episode>>,
    /// How many of `explored`, from the first, the comparison read: experience the trial's
    /// score rests on (0 where nothing was compared).
    pub(crate) consulted: usize,
    pub(crate) choice: Option<ModelChoice>,
}

/// A way of choosing between the retrained model and the one in use before it.
pub(crate) trait ChooseModel {
    /// Whether the rule looks at the previous model (the loop keeps a copy of it only then).
    fn needs_previous(&self) -> bool {
        true
    }

    fn choose(
        &self,
        retrained: Ddm,
        previous: Option<Ddm>,
        evidence: Evidence<'_>,
    ) -> Result<Chosen>;
}

/// `retrained`: every trial uses its retrained model (the paper).
struct UseRetrained;

impl ChooseModel for UseRetrained {
    fn needs_previous(&self) -> bool {
        false
    }

    fn choose(&self, retrained: Ddm, _: Option<Ddm>, _: Evidence<'_>) -> Result<Chosen> {
        Ok(Chosen {
            ddm: retrained,
            explored: None,
            consulted: 0,
            choice: None,
        })
    }
}

/// `better-prediction`.
struct ByPrediction;

impl ChooseModel for ByPrediction {
    fn choose(
        &self,
        retrained: Ddm,
        previous: Option<Ddm>,
        evidence: Evidence<'_>,
    ) -> Result<Chosen> {
        let config = evidence.trial.config;
        let (ddm, choice) = choose_by_prediction(
            retrained,
            previous,
            evidence.data,
            config.episodes_per_trial,
            config.nmpc.horizon,
        );
        Ok(Chosen {
            ddm,
            explored: None,
            consulted: 0,
            choice,
        })
    }
}

/// `better-episodes`: the retrained model explores first; its episodes are the evidence.
struct ByEpisodes;

impl ChooseModel for ByEpisodes {
    fn choose(
        &self,
        retrained: Ddm,
        previous: Option<Ddm>,
        evidence: Evidence<'_>,
    ) -> Result<Chosen> {
        let Evidence {
            trial,
            target,
            env,
            observer,
            ..
        } = evidence;
        let config = trial.config;
        let mut explorer = exploring_controller(config, &retrained, target)?;
        let fresh = trial.explore(&retrained, &mut explorer, env, observer)?;
        let judge = EpisodeJudge::for_plan(config, target, &retrained)?;
        let used_before = trial
            .state
            .records
            .last()
            .and_then(|r| r.model_choice)
            .and_then(|c| c.used_error());
        let (ddm, choice) = choose_by_episodes(
            retrained,
            previous.map(|p| (p, used_before)),
            &fresh,
            &judge,
            config.score_steps,
        );
        let compared = choice.is_some_and(|c| c.previous_error.is_some());
        Ok(Chosen {
            ddm,
            consulted: if compared { fresh.len() } else { 0 },
            explored: Some(fresh),
            choice,
        })
    }
}

/// `better-greedy`: one greedy data episode each from the trial's first start, then the
/// better model's ε-greedy rest.
struct ByGreedy;

impl ChooseModel for ByGreedy {
    fn choose(
        &self,
        retrained: Ddm,
        previous: Option<Ddm>,
        evidence: Evidence<'_>,
    ) -> Result<Chosen> {
        let Some(previous) = previous else {
            return UseRetrained.choose(retrained, None, evidence);
        };
        let Evidence {
            trial,
            target,
            env,
            observer,
            ..
        } = evidence;
        let judged = vec![
            trial.greedy_data_episode(
                &retrained,
                target,
                (0, 0),
                env,
                observer,
                "greedy, retrained",
            )?,
            trial.greedy_data_episode(
                &previous,
                target,
                (1, 0),
                env,
                observer,
                "greedy, previous",
            )?,
        ];
        let models = (retrained, previous);
        choose_on_judged(models, judged, 1, trial, target, env, observer)
    }
}

/// `paired-episodes`: `episodes_per_trial / 2` pairs of ε-greedy data episodes, each pair
/// from one start, the retrained model's first; then the better model's rest.
struct ByPairs;

impl ChooseModel for ByPairs {
    fn choose(
        &self,
        retrained: Ddm,
        previous: Option<Ddm>,
        evidence: Evidence<'_>,
    ) -> Result<Chosen> {
        let pairs = evidence.trial.config.episodes_per_trial / 2;
        let Some(previous) = previous.filter(|_| pairs > 0) else {
            return UseRetrained.choose(retrained, None, evidence);
        };
        let Evidence {
            trial,
            target,
            env,
            observer,
            ..
        } = evidence;
        let config = trial.config;
        let mut judged = Vec::with_capacity(2 * pairs);
        for (model, first, label) in [
            (&retrained, 0, "ε-greedy, retrained"),
            (&previous, pairs, "ε-greedy, previous"),
        ] {
            let mut explorer = exploring_controller(config, model, target)?;
            for start in 0..pairs {
                judged.push(trial.data_episode_from(
                    model,
                    &mut explorer,
                    (first + start, start),
                    env,
                    observer,
                    label,
                )?);
            }
        }
        let models = (retrained, previous);
        choose_on_judged(models, judged, pairs, trial, target, env, observer)
    }
}

/// The model of `(retrained, previous)` whose `judged` data episodes (the retrained model's
/// first `split`, the previous model's the rest) fell less short of the task, with the
/// trial's data episodes: the judged ones, then the chosen model's ε-greedy rest.
fn choose_on_judged(
    (retrained, previous): (Ddm, Ddm),
    judged: Vec<Episode>,
    split: usize,
    trial: &Trial<'_>,
    target: Option<&[f32]>,
    env: &mut dyn Env,
    observer: &mut dyn Observer,
) -> Result<Chosen> {
    let config = trial.config;
    let judge = EpisodeJudge::for_plan(config, target, &retrained)?;
    let retrained_error = judge.error(&judged[..split], config.score_steps);
    let previous_error = judge.error(&judged[split..], config.score_steps);
    let (ddm, choice) = pick(retrained, previous, retrained_error, previous_error);
    let mut explorer = exploring_controller(config, &ddm, target)?;
    let consulted = judged.len();
    let fresh = trial.explore_after(judged, &ddm, &mut explorer, env, observer)?;
    Ok(Chosen {
        ddm,
        explored: Some(fresh),
        consulted,
        choice,
    })
}

/// The ε-greedy controller of `config` on `ddm` toward `target`: a trial's data episodes'.
fn exploring_controller(
    config: &LearnConfig,
    ddm: &Ddm,
    target: Option<&[f32]>,
) -> Result<NmpcController> {
    let mut controller = greedy_controller(&config.nmpc, ddm, target)?;
    controller.set_epsilon(config.nmpc.epsilon)?;
    Ok(controller)
}

/// The mean squared pixel error of `ddm`'s open-loop predictions, 1 to `horizon` periods
/// ahead under the recorded torques, from every start of `episodes` that has the frames; NaN
/// if none has.
pub(crate) fn open_loop_error(
    ddm: &Ddm,
    data: &Dataset,
    episodes: &[Range<usize>],
    horizon: usize,
) -> f64 {
    let mut errors = Vec::new();
    for rows in episodes {
        let last_start = rows.end.saturating_sub(horizon + 1);
        for t in rows.start + 1..=last_start {
            let controls: Vec<Vec<f64>> =
                (t..t + horizon).map(|i| data.control(i).to_vec()).collect();
            let predicted = ddm.rollout(
                data.frame(t - 1),
                data.frame(t),
                data.control(t - 1),
                &controls,
            );
            for (k, frame) in predicted.iter().enumerate() {
                errors.push(mean_squared(frame, data.frame(t + 1 + k)));
            }
        }
    }
    mean(&errors)
}

/// Frames as the learner's PCA sees them: blurred by its Gaussian, or raw.
pub(crate) struct FrameView(Option<GaussianBlur>);

impl FrameView {
    /// The view of `pca`: its frames blurred as it blurs them (the camera's `frame_blur`).
    pub(crate) fn of(pca: &Pca) -> Self {
        let side = (pca.input_dim() as f64).sqrt().round() as usize;
        Self::new(pca.blur(), side)
    }

    /// The view of frames `side × side` under a blur of `blur` pixels (0: raw).
    pub(crate) fn new(blur: f32, side: usize) -> Self {
        FrameView((blur > 0.0).then(|| GaussianBlur::new(side, blur)))
    }

    /// `frame` as seen.
    pub(crate) fn frame(&self, frame: &[f32]) -> Vec<f32> {
        match &self.0 {
            Some(blur) => blur.apply(frame),
            None => frame.to_vec(),
        }
    }
}

/// The mean squared pixel distance of the last `last` frames of each episode, as `seen`, to
/// `target` (seen so already), averaged over the episodes: how near the target they ended, as
/// the camera saw it.
pub(crate) fn distance_to_target(
    episodes: &[Episode],
    target: &[f32],
    last: usize,
    seen: &FrameView,
) -> f64 {
    let d = target.len();
    let distances: Vec<f64> = episodes
        .iter()
        .flat_map(|e| {
            let frames = e.frames.len() / d.max(1);
            (frames.saturating_sub(last)..frames)
                .map(move |i| mean_squared(&seen.frame(&e.frames[i * d..(i + 1) * d]), target))
        })
        .collect();
    mean(&distances)
}

/// What judges a model's episodes in `better-episodes`: the cost the plan steers by.
pub(crate) enum EpisodeJudge<'a> {
    /// Where the plan steers by the goal frame alone: how near the target, as `seen`, the
    /// episodes' last frames came ([`distance_to_target`]).
    Goal { target: Vec<f32>, seen: FrameView },
    /// Where the plan steers by the reward (alone or beside the goal frame), or the system
    /// gives no goal frame: the system's measure on the rewards the episodes reported
    /// ([`shortfall`]). A goal frame's distance would judge by a cost the plan does not
    /// minimise alone: on dm_control's cart-pole it kept the previous model in 7 and 9 of 10
    /// trials under `goal+reward` (docs/results.md, "Judged by the plan's cost").
    Measure(&'a Measure),
}

impl<'a> EpisodeJudge<'a> {
    /// The judge for `config`'s plan toward `target` with `ddm` (whose reward head the plan
    /// may use), its frames seen as `ddm`'s PCA sees them.
    pub(crate) fn for_plan(
        config: &'a LearnConfig,
        target: Option<&[f32]>,
        ddm: &Ddm,
    ) -> Result<Self> {
        let (_, steers_by_reward) = config
            .nmpc
            .cost
            .resolve(target.is_some(), ddm.reward().is_some())?;
        let measure = &config.system.measure;
        Ok(match target {
            Some(target) if !judges_by_rewards(true, steers_by_reward, measure) => {
                let seen = FrameView::of(ddm.pca());
                EpisodeJudge::Goal {
                    target: seen.frame(target),
                    seen,
                }
            }
            _ => EpisodeJudge::Measure(measure),
        })
    }

    /// How far `episodes` fell short of the task, averaged over them (lower is better);
    /// `last` is the tail of frames or steps the goal distance and a final cost read.
    pub(crate) fn error(&self, episodes: &[Episode], last: usize) -> f64 {
        match self {
            EpisodeJudge::Goal { target, seen } => distance_to_target(episodes, target, last, seen),
            EpisodeJudge::Measure(measure) => mean(
                &episodes
                    .iter()
                    .filter_map(|e| shortfall(e, measure, last))
                    .collect::<Vec<_>>(),
            ),
        }
    }
}

/// Whether episodes are judged by the measure on their rewards rather than by the goal
/// frame's distance: where there is no goal frame, or where the plan steers by the reward and
/// the measure is read from the rewards.
fn judges_by_rewards(has_goal: bool, steers_by_reward: bool, measure: &Measure) -> bool {
    !has_goal || (steers_by_reward && measure.reports_reward())
}

fn mean_squared(a: &[f32], b: &[f32]) -> f64 {
    let sum: f64 = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| ((x - y) as f64).powi(2))
        .sum();
    sum / b.len().max(1) as f64
}

fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        f64::NAN
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}

/// The rows of the last `count` episodes of `data`: the newest experience.
pub(crate) fn newest_episodes(data: &Dataset, count: usize) -> Vec<Range<usize>> {
    let all: Vec<Range<usize>> = data.episodes().collect();
    all[all.len().saturating_sub(count)..].to_vec()
}

/// `better-prediction`: `retrained`, unless `previous` predicts the newest `episodes` open
/// loop over `horizon` periods (fewer, where episodes are shorter) strictly better.
fn choose_by_prediction(
    retrained: Ddm,
    previous: Option<Ddm>,
    data: &Dataset,
    episodes: usize,
    horizon: usize,
) -> (Ddm, Option<ModelChoice>) {
    let Some(previous) = previous else {
        return (retrained, None);
    };
    let newest = newest_episodes(data, episodes);
    let shortest = newest.iter().map(|r| r.len()).min().unwrap_or(0);
    let horizon = horizon.min(shortest.saturating_sub(2)).max(1);
    let retrained_error = open_loop_error(&retrained, data, &newest, horizon);
    let previous_error = open_loop_error(&previous, data, &newest, horizon);
    pick(retrained, previous, retrained_error, previous_error)
}

/// `better-episodes`: `retrained`, unless the model in use before it (`previous`, whose
/// episodes' error the last trial recorded as `previous_error`) fell strictly less short of
/// the task by `judge` than `retrained` did in `fresh`.
fn choose_by_episodes(
    retrained: Ddm,
    previous: Option<(Ddm, Option<f64>)>,
    fresh: &[Episode],
    judge: &EpisodeJudge<'_>,
    last: usize,
) -> (Ddm, Option<ModelChoice>) {
    let retrained_error = judge.error(fresh, last);
    match previous {
        Some((previous, Some(previous_error))) => {
            pick(retrained, previous, retrained_error, previous_error)
        }
        _ => (
            retrained,
            Some(ModelChoice {
                retrained_error,
                previous_error: None,
                kept_previous: false,
            }),
        ),
    }
}

fn pick(
    retrained: Ddm,
    previous: Ddm,
    retrained_error: f64,
    previous_error: f64,
) -> (Ddm, Option<ModelChoice>) {
    let kept_previous = previous_error < retrained_error;
    let choice = ModelChoice {
        retrained_error,
        previous_error: Some(previous_error),
        kept_previous,
    };
    (
        if kept_previous { previous } else { retrained },
        Some(choice),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A frame of `side²` pixels, dark but for a vertical line one pixel wide at `column`.
    fn line_at(side: usize, column: usize) -> Vec<f32> {
        (0..side * side)
            .map(|i| if i % side == column { 1.0 } else { 0.0 })
            .collect()
    }

    fn ended_at(frame: Vec<f32>) -> Episode {
        Episode {
            frames: frame,
            ..Episode::default()
        }
    }

    fn ended_with_costs(costs: &[f64]) -> Episode {
        // Row 0's reward is the start's; a final cost's steps report it negated.
        let rewards = std::iter::once(0.0)
            .chain(costs.iter().map(|c| -c))
            .collect();
        Episode {
            rewards,
            ..Episode::default()
        }
    }

    #[test]
    fn the_rewards_judge_where_the_plan_steers_by_them_and_the_goal_frame_otherwise() {
        let final_cost = Measure::FinalCost {
            name: "distance_m".into(),
            success_below: 0.1,
        };
        assert!(!judges_by_rewards(true, false, &final_cost));
        assert!(judges_by_rewards(true, true, &final_cost));
        assert!(judges_by_rewards(false, false, &final_cost));
        assert!(
            !judges_by_rewards(true, true, &Measure::AngleError),
            "an angle error is read from the state, which the agent does not see"
        );
    }

    #[test]
    fn a_final_cost_judges_episodes_by_their_last_steps_and_a_return_by_all() {
        let final_cost = Measure::FinalCost {
            name: "distance_m".into(),
            success_below: 0.1,
        };
        // Near the top at the end, after a long swing: lower than an episode that ends far.
        let held = ended_with_costs(&[1.0, 1.0, 1.0, 0.1, 0.1]);
        let lost = ended_with_costs(&[0.1, 0.1, 0.1, 1.0, 1.0]);
        let judge = EpisodeJudge::Measure(&final_cost);
        let held_error = judge.error(std::slice::from_ref(&held), 2);
        assert!((held_error - 0.1).abs() < 1e-12, "{held_error}");
        assert!(held_error < judge.error(std::slice::from_ref(&lost), 2));
        let both = judge.error(&[held.clone(), lost.clone()], 2);
        assert!(
            (both - 0.55).abs() < 1e-12,
            "the mean over episodes: {both}"
        );
        let by_return = EpisodeJudge::Measure(&Measure::Return { success_at: None });
        assert!(
            (by_return.error(std::slice::from_ref(&held), 2) - 3.2).abs() < 1e-12,
            "minus the whole return"
        );
    }

    #[test]
    fn a_blurred_view_says_how_near_a_thin_part_ended_where_raw_pixels_cannot() {
        let side = 24;
        let target = line_at(side, 10);
        let (near, far) = (ended_at(line_at(side, 12)), ended_at(line_at(side, 22)));
        let raw = FrameView::new(0.0, side);
        let [raw_near, raw_far] = [&near, &far]
            .map(|e| distance_to_target(std::slice::from_ref(e), &raw.frame(&target), 1, &raw));
        assert_eq!(
            raw_near, raw_far,
            "lines that do not overlap are equally far"
        );
        let blurred = FrameView::new(4.0, side);
        let seen_target = blurred.frame(&target);
        let [near_d, far_d] = [&near, &far]
            .map(|e| distance_to_target(std::slice::from_ref(e), &seen_target, 1, &blurred));
        assert!(near_d < 0.5 * far_d, "blurred: {near_d} against {far_d}");
    }
}
