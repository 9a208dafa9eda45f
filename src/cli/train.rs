//! `p2t train`: fit the PCA and train a DDM on a dataset folder, write a model folder.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::{Context, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use p2t::config::apply_overrides;
use p2t::data::Dataset;
use p2t::ddm::{train_fresh, Ddm, DdmConfig, EpochReport, LossTerms, TrainConfig};
use p2t::env::Preset;
use p2t::pca::Pca;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Dataset folder written by `p2t collect`.
    #[arg(long)]
    pub data: PathBuf,
    /// Output model folder (weights.safetensors, model.json, training.json).
    #[arg(long)]
    pub out: PathBuf,
    /// Override a training or architecture parameter, e.g. `--set train.max_steps=5000` or
    /// `--set ddm.z_dim=4` (repeatable; the keys of a run's config.toml, `train.*` and
    /// `ddm.*`, as `p2t learn --set` takes them).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Seed of the initial weights, the validation split and the minibatch order.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

pub fn run(args: Args) -> Result<()> {
    let data = Dataset::load(&args.data)?;
    // Architecture defaults: a preset's own; for another system, those of the p2t arm with
    // its number of controls.
    let system = data.system();
    let preset = match system.preset_parts() {
        Ok((preset, _)) => preset,
        Err(_) if system.n_controls == 2 => Preset::DoublePendulum,
        Err(_) => Preset::Pendulum,
    };
    let defaults = Settings {
        ddm: p2t::settings::paper_ddm(preset),
        train: TrainConfig::default(),
    };
    let Settings {
        ddm: ddm_config,
        train: train_config,
    } = apply_overrides(&defaults, &args.set)?;
    ddm_config.validate()?;
    train_config.validate()?;

    let data = p2t::ddm::training_data(&data, &train_config)?.into_owned();
    let (d, k) = (data.frame_len(), ddm_config.pca_dim);
    let pca = Pca::fit_blurred(data.frames(), &[], d, k, system.frame_blur)
        .with_context(|| format!("fitting the PCA on {}", args.data.display()))?;
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let mut ddm = Ddm::new(&ddm_config, pca, system, &mut rng)?;
    eprintln!(
        "training a DDM of {} parameters on {} frames of {system}",
        ddm.n_params(),
        data.len()
    );
    let report = if std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new(train_config.cold_start_budget() as u64);
        if let Ok(style) =
            indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} steps {msg} [{elapsed}]")
        {
            bar.set_style(style);
        }
        let report = train_fresh(&mut ddm, &data, &train_config, &mut rng, |p| {
            bar.set_position(p.done as u64);
            bar.set_message(match p.epoch {
                Some(e) => epoch_line(e, train_config.alpha),
                None => "trying initialisations".into(),
            });
            Ok(())
        })?;
        bar.finish_and_clear();
        report
    } else {
        train_fresh(&mut ddm, &data, &train_config, &mut rng, |p| {
            match p.epoch {
                Some(e) => eprintln!("{}", epoch_line(e, train_config.alpha)),
                None => eprintln!("initialisations tried: step {}/{}", p.done, p.budget),
            }
            Ok(())
        })?
    };
    ddm.save(&args.out)?;
    let report_path = args.out.join("training.json");
    std::fs::write(&report_path, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("writing {}", report_path.display()))?;
    let validation = report.validation.map_or("no validation split".into(), |v| {
        format!("validation {}", terms(&v))
    });
    eprintln!(
        "stopped after {} steps ({:?}), kept step {}: train {}, {validation} -> {}",
        report.steps,
        report.stop,
        report.best_step,
        terms(&report.train),
        args.out.display()
    );
    Ok(())
}

/// Applies one `key=value` to whichever configuration has the key.
/// What `p2t train --set` overrides: the `ddm` and `train` sections of a run's
/// `config.toml`, with the same dotted keys.
#[derive(serde::Serialize, serde::Deserialize)]
struct Settings {
    ddm: DdmConfig,
    train: TrainConfig,
}

fn terms(t: &LossTerms) -> String {
    format!(
        "R {:.3} P {:.3} L {:.4}",
        t.reconstruction, t.prediction, t.consistency
    )
}

fn epoch_line(e: &EpochReport, alpha: f32) -> String {
    let mut line = format!(
        "epoch {:>4} step {:>6}  train {} (total {:.3})",
        e.epoch,
        e.step,
        terms(&e.train),
        e.train.total(alpha as f64)
    );
    if let Some(v) = &e.validation {
        line.push_str(&format!(
            "  validation {} (total {:.3})",
            terms(v),
            v.total(alpha as f64)
        ));
    }
    line
}
