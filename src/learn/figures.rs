//! Which figures a run gets (design §7): every run the learning curve (paper Fig. 5), the
//! prediction strip (Fig. 3) and the test GIF; the latent figure (Fig. 4) only where the system
//! can draw a pose by its link angles. The plotting itself lives in [`crate::report`].

use super::episode::ControlledEpisode;
use crate::data::Dataset;
use crate::ddm::Ddm;
use crate::env::{Env, Measure};
use crate::report::{CurvePoint, StepCurve};
use crate::runs::{write_atomic, Aggregate, RunFolder, Summary, TrialRecord};
use crate::settings::LearnConfig;
use crate::Result;
use std::path::Path;

/// The curve points of a run's records.
fn points(records: &[TrialRecord]) -> Vec<CurvePoint> {
    records
        .iter()
        .map(|r| CurvePoint {
            trial: r.trial,
            frames: r.frames,
            score: r.score,
            per_link: r.score_per_link.clone(),
        })
        .collect()
}

/// `learning_curve.png` of a run's records.
pub(crate) fn write_learning_curve(
    path: &Path,
    records: &[TrialRecord],
    measure: &Measure,
    title: &str,
) -> Result<()> {
    crate::report::write_learning_curve(path, &points(records), measure, title)
}

/// `learning_curves.png` of several seeds' summaries.
pub(crate) fn write_learning_curves(
    path: &Path,
    summaries: &[Summary],
    aggregate: &Aggregate,
) -> Result<()> {
    let seeds: Vec<Vec<CurvePoint>> = summaries
        .iter()
        .map(|s| {
            s.trials
                .iter()
                .map(|t| CurvePoint {
                    trial: t.trial,
                    frames: t.frames,
                    score: t.score,
                    per_link: t.score_per_link.clone(),
                })
                .collect()
        })
        .collect();
    let band = aggregate.bands();
    let title = format!(
        "{}: {} over {} seeds",
        aggregate.system,
        aggregate.measure.label(),
        summaries.len()
    );
    crate::report::write_learning_curves(path, &seeds, &band, &aggregate.measure, &title)
}

/// The learning curves of finished runs from their summaries alone (the small files a results
/// folder keeps), as `learning_curves.png` draws them: a page's figure made from its data.
/// Refuses no summaries, and summaries of different systems or measures, which one chart
/// cannot share.
pub fn write_curves_figure(path: &Path, summaries: &[Summary]) -> Result<()> {
    let Some(first) = summaries.first() else {
        return Err(crate::Error::invalid("no run's summary to draw"));
    };
    if let Some(other) = summaries
        .iter()
        .find(|s| s.system != first.system || s.measure != first.measure)
    {
        return Err(crate::Error::invalid(format!(
            "one chart draws one system under one measure: {} (seed {}) and {} (seed {})",
            first.system, first.seed, other.system, other.seed
        )));
    }
    write_learning_curves(path, summaries, &Aggregate::from_summaries(summaries))
}

/// The multi-seed figure against environment steps (`returns.png` of a Gymnasium
/// environment's seeds): one curve per seed, with dashed lines at the measure's success
/// threshold and at each of `extra_lines`.
pub(crate) fn write_step_curves(
    path: &Path,
    summaries: &[Summary],
    extra_lines: &[f64],
) -> Result<()> {
    let measure = summaries
        .first()
        .map_or(Measure::AngleError, |s| s.measure.clone());
    let seeds: Vec<StepCurve> = summaries
        .iter()
        .map(|s| StepCurve {
            seed: s.seed,
            points: s.trials.iter().map(|t| (t.env_steps, t.score)).collect(),
        })
        .collect();
    let mut lines: Vec<f64> = measure.threshold().into_iter().collect();
    for &line in extra_lines {
        if !lines.contains(&line) {
            lines.push(line);
        }
    }
    let title = format!(
        "{}: {} over {} seed{}",
        summaries.first().map_or("", |s| s.system.as_str()),
        measure.label(),
        summaries.len(),
        if summaries.len() == 1 { "" } else { "s" }
    );
    crate::report::write_step_curves(path, &seeds, &measure, &lines, &title)
}

/// What a multi-seed run writes in its parent folder, from its seeds' summaries:
/// `aggregate.json` and `learning_curves.png`, and where the scores are returns, `returns.png`
/// (every seed against the environment steps behind each model, with the success line and a
/// dashed line at each of `extra_lines`). Returns the aggregate.
pub fn write_seeds_report(
    parent: &Path,
    summaries: &[Summary],
    extra_lines: &[f64],
) -> Result<Aggregate> {
    let aggregate = Aggregate::from_summaries(summaries);
    let json = serde_json::to_string_pretty(&aggregate)
        .map_err(|e| crate::Error::invalid(format!("cannot write aggregate.json: {e}")))?;
    write_atomic(&parent.join("aggregate.json"), json.as_bytes())?;
    write_learning_curves(&parent.join("learning_curves.png"), summaries, &aggregate)?;
    if matches!(aggregate.measure, Measure::Return { .. }) {
        write_step_curves(&parent.join("returns.png"), summaries, extra_lines)?;
    }
    Ok(aggregate)
}

/// Every figure of a finished run, from its last model: `learning_curve.png`,
/// `prediction.png` (paper Fig. 3, from the last recorded episode), `test_trial.gif`, and
/// `latent.png` (Fig. 4) where `env` can draw poses by link angles.
pub(crate) fn write_run_figures(
    run: &RunFolder,
    config: &LearnConfig,
    records: &[TrialRecord],
    ddm: &Ddm,
    data: &Dataset,
    test: &ControlledEpisode,
    env: &dyn Env,
) -> Result<()> {
    let title = format!(
        "{} seed {}: learning from pixels",
        config.system.name, config.seed
    );
    let measure = &config.system.measure;
    write_learning_curve(&run.join("learning_curve.png"), records, measure, &title)?;
    crate::report::write_test_gif(
        &run.join("test_trial.gif"),
        ddm,
        &test.episode,
        config.system.dt,
    )?;
    write_prediction(&run.join("prediction.png"), ddm, data)?;
    let links = env.n_links();
    let zero_pose = vec![0.0; links];
    if links == 0 || env.render_pose(&zero_pose).is_none() {
        return Ok(());
    }
    let sweeps = (0..links)
        .map(|link| crate::ddm::latent_sweep(ddm, env, link, 72))
        .collect::<Result<Vec<_>>>()?;
    crate::report::write_latent_figure(&run.join("latent.png"), &sweeps, links)
}

/// Steps of the open-loop prediction strip (paper Fig. 3 shows eight).
const STRIP_STEPS: usize = 8;

/// The prediction strip from the start in the last episode of `data` with the most motion.
fn write_prediction(path: &Path, ddm: &Ddm, data: &Dataset) -> Result<()> {
    let Some(last) = data.episodes().last() else {
        return Ok(());
    };
    let Some(start) = crate::report::most_motion(data, STRIP_STEPS, &[last]) else {
        return Ok(());
    };
    let title = format!("open-loop prediction from frame {start} of the last episode");
    crate::report::write_dataset_prediction(path, ddm, data, start, STRIP_STEPS, title)
}
