//! Updating the model with all data so far (Algorithm 1's first step of a trial): PCA on
//! every frame, then the DDM trained on every triple, from the previous trial's weights or
//! afresh.

use std::time::Instant;

use super::config::LearnConfig;
use super::observer::{tell, Event, Observer};
use super::store::{stream_rng, Stream, TrialTimes};
use super::warm_start::carry_across_pca;
use crate::data::Dataset;
use crate::ddm::{train, train_fresh, ColdStartProgress, Ddm, TrainConfig, TrainReport};
use crate::pca::Pca;
use crate::Result;

/// PCA on all frames (and the target frame if configured), then the DDM trained on all
/// triples: from the previous trial's weights carried across the new PCA basis when
/// `warm_start` is on, otherwise from a fresh orthogonal initialisation.
pub(crate) fn fit_model(
    config: &LearnConfig,
    data: &Dataset,
    target: &[f32],
    previous: Option<Ddm>,
    trial: usize,
    observer: &mut dyn Observer,
) -> Result<(Ddm, TrainReport, TrialTimes)> {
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
            let mut rng = stream_rng(seed, Stream::Init, trial, 0);
            let ddm = Ddm::new(&config.ddm, pca, &config.system, &mut rng)?;
            (ddm, config.train.clone(), false)
        }
    };
    let mut rng = stream_rng(seed, Stream::Train, trial, 0);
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
