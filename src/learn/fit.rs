//! Updating the model with all data so far (Algorithm 1's first step of a trial): PCA on
//! every frame, then the DDM trained afresh on every triple.

use std::time::Instant;

use super::blur_choice::choose_blur;
use super::observer::{tell, Event, Observer};
use super::record::TrialTimes;
use super::streams::{stream_rng, Stream};
use crate::data::Dataset;
use crate::ddm::{fit_reward_head, train_fresh, training_data, Ddm, TrainReport};
use crate::env::SystemSpec;
use crate::pca::Pca;
use crate::settings::LearnConfig;
use crate::Result;

/// PCA on all frames (and the target frame if configured; with their mirror images where
/// `train.mirror` asks), blurred as the system's camera needs, then the DDM trained on all
/// triples from fresh orthogonal initialisations (the
/// paper's "retrain on all data"; continuing the previous trial's weights was measured and
/// dropped: docs/results.md, "Warm starts").
pub(crate) fn fit_model(
    config: &LearnConfig,
    data: &Dataset,
    target: Option<&[f32]>,
    trial: usize,
    observer: &mut dyn Observer,
) -> Result<(Ddm, TrainReport, TrialTimes)> {
    let d = data.frame_len();
    let started = Instant::now();
    let data = &*training_data(data, &config.train)?;
    let extra = match target {
        Some(target) if config.pca_include_target => target,
        _ => &[],
    };
    // The view the reward prefers, where the run asks for a choice; else the camera's own.
    let system = match choose_blur(config, data, target) {
        Some(choice) => {
            tell(
                observer,
                Event::Note {
                    message: &choice.describe(),
                },
            )?;
            SystemSpec {
                frame_blur: choice.blur,
                ..config.system.clone()
            }
        }
        None => config.system.clone(),
    };
    let pca = Pca::fit_blurred(
        data.frames(),
        extra,
        d,
        config.ddm.pca_dim,
        system.frame_blur,
    )?;
    let pca_seconds = started.elapsed().as_secs_f64();
    let trained = Instant::now();
    let (ddm, report) = train_member(config, &pca, &system, data, target, trial, 0, observer)?;
    let mut companions = Vec::with_capacity(config.ensemble.saturating_sub(1));
    for member in 1..config.ensemble {
        tell(
            observer,
            Event::Note {
                message: &format!(
                    "trial {trial}: ensemble member {} of {}",
                    member + 1,
                    config.ensemble
                ),
            },
        )?;
        let (companion, _) =
            train_member(config, &pca, &system, data, target, trial, member, observer)?;
        companions.push(companion);
    }
    let ddm = ddm.with_companions(companions)?;
    let times = TrialTimes {
        pca: pca_seconds,
        train: trained.elapsed().as_secs_f64(),
        control: 0.0,
    };
    Ok((ddm, report, times))
}

/// Ensemble member `member` of the trial (0 the model itself, design §6) on the shared
/// `pca`: its own initialisation, minibatch order and reward head, each from the stream of
/// the trial and the member, so that member 0 is the model a run without an ensemble trains.
#[allow(clippy::too_many_arguments)]
fn train_member(
    config: &LearnConfig,
    pca: &Pca,
    system: &SystemSpec,
    data: &Dataset,
    target: Option<&[f32]>,
    trial: usize,
    member: usize,
    observer: &mut dyn Observer,
) -> Result<(Ddm, TrainReport)> {
    let index = member as u64;
    let mut rng = stream_rng(config.seed, Stream::Init, trial, index);
    let mut ddm = Ddm::new(&config.ddm, pca.clone(), system, &mut rng)?;
    let mut rng = stream_rng(config.seed, Stream::Train, trial, index);
    let alpha = config.train.alpha as f64;
    let report = train_fresh(&mut ddm, data, &config.train, &mut rng, |progress| {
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
    })?;
    let ddm = with_reward_head(config, ddm, data, target, (trial, member))?;
    Ok((ddm, report))
}

/// `ddm` with a reward head fitted on its features to `data`'s rewards, from the stream of
/// the trial and the ensemble member (`(trial, member)`), where the rewards vary
/// ([`fit_reward_head`]); as it is where they do not.
pub(crate) fn with_reward_head(
    config: &LearnConfig,
    ddm: Ddm,
    data: &Dataset,
    target: Option<&[f32]>,
    (trial, member): (usize, usize),
) -> Result<Ddm> {
    let mut rng = stream_rng(config.seed, Stream::Reward, trial, member as u64);
    let z_ref = target.map(|t| ddm.encode(t));
    let head = fit_reward_head(&ddm, data, z_ref.as_deref(), &config.reward, &mut rng)?;
    match head {
        Some(head) => ddm.with_reward(Some(head)),
        None => Ok(ddm),
    }
}
