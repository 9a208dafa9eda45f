//! Joint training of encoder, decoder and predictor (paper §3.2, eqs. 5–6): Adam on minibatches
//! of triples, a held-out validation split, early stopping on it, and a hard step cap.

use rand::seq::SliceRandom;
use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::loss::{Ahead, JointLoss, LossOptions, LossTerms, TripleBatch};
use super::{Ddm, DdmNets, PredictorInput, TrainConfig};
use crate::data::{Dataset, Triple};
use crate::nn::Adam;
use crate::{Error, Result};

/// Why training ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrainingStop {
    /// `max_steps` Adam steps were taken.
    MaxSteps,
    /// The validation loss did not improve in `patience` evaluations.
    EarlyStop,
}

/// The loss after one pass over the training triples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpochReport {
    /// 1-based epoch number.
    pub epoch: usize,
    /// Adam steps taken so far.
    pub step: usize,
    /// Mean loss terms of this epoch's minibatches, as computed during their steps.
    pub train: LossTerms,
    /// Validation loss terms at the last evaluation of this epoch, if there was one.
    pub validation: Option<LossTerms>,
    /// Best validation total so far (eq. 6 with the training α).
    pub best_validation: Option<f64>,
}

/// How far a cold start ([`train_fresh`]) is, in Adam steps over its whole budget: the
/// initialisation probes first, then the training of the chosen one.
#[derive(Debug, Clone, Copy)]
pub struct ColdStartProgress<'a> {
    /// Adam steps taken so far, probes included.
    pub done: usize,
    /// The most steps the cold start can take: every probe and `max_steps`.
    pub budget: usize,
    /// The epoch just finished by the final training; `None` while probing.
    pub epoch: Option<&'a EpochReport>,
}

/// What a call of [`train`] did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Adam steps taken.
    pub steps: usize,
    /// Epochs begun.
    pub epochs: usize,
    /// Why it stopped.
    pub stop: TrainingStop,
    /// Training and validation triples.
    pub train_triples: usize,
    pub validation_triples: usize,
    /// Step whose weights were kept (the best validation, or the last step without one).
    pub best_step: usize,
    /// Loss terms of the kept weights on the training triples.
    pub train: LossTerms,
    /// Loss terms of the kept weights on the validation triples, if any.
    pub validation: Option<LossTerms>,
    /// One entry per epoch.
    pub history: Vec<EpochReport>,
}

/// Frames in PCA space, controls divided by their limits, and the triples split in two.
struct TrainingSet {
    pca_dim: usize,
    /// The predictor's input layout: whether each triple's control block is `(u_{t−1}, u_t)`
    /// rather than `u_t`.
    input: PredictorInput,
    projected: Vec<f32>,
    controls: Vec<f32>,
    /// `u_{−1} = 0` of a triple at an episode start, where the system was at rest.
    at_rest: Vec<f32>,
    /// For each row, the end (exclusive) of its episode: where a rollout stops counting.
    episode_end: Vec<usize>,
    /// Steps of the rollout beyond `x_{t+1}` (`rollout_steps − 1`), and their weight β.
    ahead_steps: usize,
    ahead_weight: f32,
    train: Vec<Triple>,
    validation: Vec<Triple>,
}

impl TrainingSet {
    fn new<R: Rng + ?Sized>(
        ddm: &Ddm,
        data: &Dataset,
        config: &TrainConfig,
        rng: &mut R,
    ) -> Result<Self> {
        let fraction = config.validation_fraction;
        if data.frame_len() != ddm.pca.input_dim() {
            return Err(Error::invalid(format!(
                "the model reads frames of {} pixels, the dataset holds frames of {}",
                ddm.pca.input_dim(),
                data.frame_len()
            )));
        }
        if data.n_controls() != ddm.n_controls() {
            return Err(Error::invalid(format!(
                "the model takes {} control(s), the dataset has {}",
                ddm.n_controls(),
                data.n_controls()
            )));
        }
        let mut triples = data.triples();
        if triples.is_empty() {
            return Err(Error::invalid(
                "the dataset holds no triple (every episode needs at least 2 frames)",
            ));
        }
        triples.shuffle(rng);
        let n_val = if fraction > 0.0 && triples.len() >= 2 {
            ((fraction * triples.len() as f64).round() as usize).clamp(1, triples.len() - 1)
        } else {
            0
        };
        let train = triples.split_off(n_val);
        let controls = data
            .controls()
            .chunks_exact(ddm.n_controls())
            .flat_map(|u| ddm.normalize_control(u))
            .collect();
        Ok(TrainingSet {
            pca_dim: ddm.pca.n_components(),
            input: ddm.predictor_input(),
            projected: ddm.pca.transform_batch(data.frames()),
            controls,
            at_rest: vec![0.0; ddm.n_controls()],
            episode_end: data
                .episodes()
                .flat_map(|rows| std::iter::repeat_n(rows.end, rows.len()))
                .collect(),
            ahead_steps: config.rollout_steps.saturating_sub(1),
            ahead_weight: config.rollout_weight,
            train,
            validation: triples,
        })
    }

    /// Gathers `triples` into the fused layout of [`TripleBatch`].
    fn gather(&self, triples: &[Triple], frames: &mut Vec<f32>, controls: &mut Vec<f32>) {
        let (p, n_u) = (self.pca_dim, self.input.n_u());
        frames.clear();
        controls.clear();
        for pick in [|t: &Triple| t.prev, |t: &Triple| t.now, |t: &Triple| t.next] {
            for t in triples {
                let row = pick(t);
                frames.extend_from_slice(&self.projected[row * p..(row + 1) * p]);
            }
        }
        let row = |i: usize| &self.controls[i * n_u..(i + 1) * n_u];
        for t in triples {
            // At an episode start (x_{−1} = x_0) the system was at rest: u_{−1} = 0.
            let u_prev = if t.prev == t.now {
                &self.at_rest
            } else {
                row(t.prev)
            };
            self.input.extend_controls(u_prev, row(t.now), controls);
        }
    }

    /// Gathers the rollout's frames, control blocks and presence for `triples` into the
    /// step-major layout of [`Ahead`]. A step past its episode's end repeats the episode's
    /// last row, with presence 0, so that every triple keeps its place in the batch.
    fn gather_ahead(&self, triples: &[Triple], buffers: &mut AheadBuffers) {
        let (p, n_u) = (self.pca_dim, self.input.n_u());
        buffers.frames.clear();
        buffers.controls.clear();
        buffers.present.clear();
        let row = |i: usize| &self.controls[i * n_u..(i + 1) * n_u];
        for j in 1..=self.ahead_steps {
            for t in triples {
                let last = self.episode_end[t.now] - 1;
                let target = t.next + j;
                let clamp = |r: usize| r.min(last);
                buffers.present.push(if target <= last { 1.0 } else { 0.0 });
                let frame = clamp(target);
                buffers
                    .frames
                    .extend_from_slice(&self.projected[frame * p..(frame + 1) * p]);
                // Step j predicts x_{t+1+j} from the frame at t+j under u_{t+j}.
                let (before, at) = (clamp(t.now + j - 1), clamp(t.next + j - 1));
                self.input
                    .extend_controls(row(before), row(at), &mut buffers.controls);
            }
        }
    }
}

/// The rollout's gathered inputs (see [`Ahead`]).
#[derive(Debug, Default)]
struct AheadBuffers {
    frames: Vec<f32>,
    controls: Vec<f32>,
    present: Vec<f32>,
}

impl AheadBuffers {
    fn view(&self, set: &TrainingSet) -> Option<Ahead<'_>> {
        (set.ahead_steps > 0).then_some(Ahead {
            steps: set.ahead_steps,
            frames: &self.frames,
            controls: &self.controls,
            present: &self.present,
            weight: set.ahead_weight,
        })
    }
}

/// One half of a minibatch: its buffers, workspace and gradient.
struct Worker {
    frames: Vec<f32>,
    controls: Vec<f32>,
    ahead: AheadBuffers,
    loss: JointLoss,
    grad: DdmNets,
}

impl Worker {
    fn new(nets: &DdmNets) -> Self {
        Worker {
            frames: Vec::new(),
            controls: Vec::new(),
            ahead: AheadBuffers::default(),
            loss: JointLoss::new(),
            grad: nets.zeros_like(),
        }
    }

    fn run(
        &mut self,
        set: &TrainingSet,
        triples: &[Triple],
        nets: &DdmNets,
        options: LossOptions,
        scale: f32,
    ) -> LossTerms {
        set.gather(triples, &mut self.frames, &mut self.controls);
        set.gather_ahead(triples, &mut self.ahead);
        self.grad.fill_zero();
        let batch = TripleBatch {
            len: triples.len(),
            frames: &self.frames,
            controls: &self.controls,
            ahead: self.ahead.view(set),
        };
        self.loss
            .evaluate(nets, batch, options, Some((&mut self.grad, scale)))
    }
}

/// Mean loss terms of `nets` over `triples`, in chunks of `chunk`.
fn mean_loss(
    set: &TrainingSet,
    triples: &[Triple],
    nets: &DdmNets,
    options: LossOptions,
    chunk: usize,
    worker: &mut Worker,
) -> LossTerms {
    let mut sum = LossTerms::default();
    for part in triples.chunks(chunk.max(1)) {
        set.gather(part, &mut worker.frames, &mut worker.controls);
        set.gather_ahead(part, &mut worker.ahead);
        let batch = TripleBatch {
            len: part.len(),
            frames: &worker.frames,
            controls: &worker.controls,
            ahead: worker.ahead.view(set),
        };
        sum = sum.add(&worker.loss.evaluate(nets, batch, options, None));
    }
    sum.scaled(1.0 / triples.len().max(1) as f64)
}

/// A cold start: tries `config.init_candidates` orthogonal initialisations (the current
/// weights of `ddm` first), trains each for `config.init_probe_steps` (as many at a time as
/// there are threads, each from the stream as it stood after its own initialisation was drawn,
/// so the choice does not depend on the threads), keeps the one with the lowest validation
/// loss, and trains it
/// with `config` ([`train`]). Returns the report of that final training. `progress` is told
/// after each round of probes and each epoch of the final training; an error it returns
/// (the caller wants to stop, e.g. on an interrupt) ends training and is returned.
///
/// ## Reference
/// Our addition (§5): the paper uses one orthogonal initialisation (§3.3).
pub fn train_fresh<R: Rng + Clone + Send + Sync>(
    ddm: &mut Ddm,
    data: &Dataset,
    config: &TrainConfig,
    rng: &mut R,
    mut progress: impl FnMut(ColdStartProgress<'_>) -> Result<()>,
) -> Result<TrainReport> {
    config.validate()?;
    let budget = config.cold_start_budget();
    let probe_steps = budget - config.max_steps;
    if config.init_candidates > 1 {
        let probe = TrainConfig {
            max_steps: config.init_probe_steps,
            patience: 0,
            ..config.clone()
        };
        // Each candidate's weights and the stream its probe starts from, drawn in order, so
        // that the probes can then run side by side and still give what they give one by one.
        let mut candidates = vec![(ddm.clone(), rng.clone())];
        for _ in 1..config.init_candidates {
            let mut candidate = ddm.clone();
            candidate.nets = DdmNets::orthogonal(&ddm.config, ddm.n_controls(), rng);
            candidates.push((candidate, rng.clone()));
        }
        // As many probes at a time as there are threads, reporting between rounds.
        let round = rayon::current_num_threads().max(1);
        let mut best: Option<(f64, DdmNets)> = None;
        let mut done = 0;
        for chunk in candidates.chunks(round) {
            let probed: Vec<(f64, DdmNets)> = chunk
                .par_iter()
                .map(|(candidate, stream)| {
                    let (mut candidate, mut stream) = (candidate.clone(), stream.clone());
                    let report = train(&mut candidate, data, &probe, &mut stream, |_| Ok(()))?;
                    let loss = report
                        .validation
                        .unwrap_or(report.train)
                        .total(config.alpha as f64);
                    Ok((loss, candidate.nets))
                })
                .collect::<Result<_>>()?;
            for (loss, nets) in probed {
                if best.as_ref().is_none_or(|(b, _)| loss < *b) {
                    best = Some((loss, nets));
                }
            }
            done += chunk.len() * config.init_probe_steps;
            progress(ColdStartProgress {
                done,
                budget,
                epoch: None,
            })?;
        }
        if let Some((_, nets)) = best {
            ddm.nets = nets;
        }
    }
    train(ddm, data, config, rng, |epoch| {
        progress(ColdStartProgress {
            done: probe_steps + epoch.step,
            budget,
            epoch: Some(epoch),
        })
    })
}

/// The episodes a model is fitted to: `data` as recorded, and with its mirror image as well
/// where `config.mirror` asks ([`Dataset::with_mirror`]).
pub fn training_data<'a>(
    data: &'a Dataset,
    config: &TrainConfig,
) -> Result<std::borrow::Cow<'a, Dataset>> {
    Ok(if config.mirror {
        std::borrow::Cow::Owned(data.with_mirror()?)
    } else {
        std::borrow::Cow::Borrowed(data)
    })
}

/// Trains `ddm` on the triples of `data`, continuing from its current weights (a fresh
/// [`Ddm::new`] is a cold start; the learning loop decides which it wants).
///
/// Each epoch visits the training triples in a new random order in minibatches of
/// `batch_size`; every `eval_every` steps the validation loss is evaluated and the best weights
/// are remembered; training stops after `patience` evaluations without improvement or at
/// `max_steps`, and the best weights are kept. All random draws (split, order) come from `rng`,
/// so the same data, configuration and seed give bit-identical weights on the same machine,
/// with `parallel` on or off. `progress` is called after every epoch; an error it returns
/// (the caller wants to stop, e.g. on an interrupt) ends training and is returned.
///
/// ## Reference
/// Paper §3.2 (eq. 6, 7), §3.3 (Adam), design §5; the validation split and early stopping are
/// our additions (§5).
pub fn train<R: Rng + ?Sized>(
    ddm: &mut Ddm,
    data: &Dataset,
    config: &TrainConfig,
    rng: &mut R,
    mut progress: impl FnMut(&EpochReport) -> Result<()>,
) -> Result<TrainReport> {
    config.validate()?;
    let set = TrainingSet::new(ddm, data, config, rng)?;
    let options = LossOptions {
        alpha: config.alpha,
        stop_gradient_target: config.stop_gradient_target,
    };
    let alpha = config.alpha as f64;
    let mut adam = Adam::new(config.adam(), ddm.n_params());
    let mut workers = [Worker::new(&ddm.nets), Worker::new(&ddm.nets)];
    let mut order = set.train.clone();
    let mut history = Vec::new();
    let mut best: Option<(f64, usize, DdmNets)> = None;
    let mut evaluations_without_gain = 0;
    let mut step = 0;
    let mut epoch = 0;
    let stop = 'training: loop {
        epoch += 1;
        order.shuffle(rng);
        let mut epoch_sum = LossTerms::default();
        let mut epoch_triples = 0;
        let mut validation = None;
        let mut stop = None;
        for minibatch in order.chunks(config.batch_size) {
            let terms = gradient_step(&set, minibatch, ddm, options, config.parallel, &mut workers);
            if !terms.is_finite() {
                return Err(Error::NonFinite(format!(
                    "training loss at step {} ({terms:?}); try a smaller lr",
                    step + 1
                )));
            }
            let [first, second] = &workers;
            adam.set_lr(config.lr_at(step));
            if minibatch.len() > 1 {
                let halves = first.grad.tensors().zip(second.grad.tensors());
                let tensors = ddm.nets.tensors_mut().zip(halves);
                adam.update_summed(tensors.map(|(p, (a, b))| (p, a, b)));
            } else {
                adam.update(ddm.nets.tensors_mut().zip(first.grad.tensors()));
            }
            step += 1;
            epoch_sum = epoch_sum.add(&terms);
            epoch_triples += minibatch.len();
            let at_cap = step >= config.max_steps;
            if !set.validation.is_empty() && (step % config.eval_every == 0 || at_cap) {
                let v = mean_loss(
                    &set,
                    &set.validation,
                    &ddm.nets,
                    options,
                    512,
                    &mut workers[0],
                );
                validation = Some(v);
                if best.as_ref().is_none_or(|(b, _, _)| v.total(alpha) < *b) {
                    best = Some((v.total(alpha), step, ddm.nets.clone()));
                    evaluations_without_gain = 0;
                } else {
                    evaluations_without_gain += 1;
                }
                if config.patience > 0 && evaluations_without_gain >= config.patience {
                    stop = Some(TrainingStop::EarlyStop);
                }
            }
            if at_cap {
                stop = stop.or(Some(TrainingStop::MaxSteps));
            }
            if stop.is_some() {
                break;
            }
        }
        let report = EpochReport {
            epoch,
            step,
            train: epoch_sum.scaled(1.0 / epoch_triples.max(1) as f64),
            validation,
            best_validation: best.as_ref().map(|(b, _, _)| *b),
        };
        progress(&report)?;
        history.push(report);
        if let Some(stop) = stop {
            break 'training stop;
        }
    };
    let best_step = match best {
        Some((_, best_step, nets)) => {
            ddm.nets = nets;
            best_step
        }
        None => step,
    };
    ddm.trained_with = Some(config.clone());
    let train = mean_loss(&set, &set.train, &ddm.nets, options, 512, &mut workers[0]);
    let validation = (!set.validation.is_empty()).then(|| {
        mean_loss(
            &set,
            &set.validation,
            &ddm.nets,
            options,
            512,
            &mut workers[0],
        )
    });
    Ok(TrainReport {
        steps: step,
        epochs: epoch,
        stop,
        train_triples: set.train.len(),
        validation_triples: set.validation.len(),
        best_step,
        train,
        validation,
        history,
    })
}

/// The summed loss terms of a minibatch with its gradient left in `workers[0]` (and, for the
/// second half, `workers[1]`, to be added). The split into halves is the same whether or not
/// they run in parallel, so `parallel` changes speed, never results.
fn gradient_step(
    set: &TrainingSet,
    minibatch: &[Triple],
    ddm: &Ddm,
    options: LossOptions,
    parallel: bool,
    workers: &mut [Worker; 2],
) -> LossTerms {
    let scale = 1.0 / minibatch.len() as f32;
    let nets = &ddm.nets;
    let [first, second] = workers;
    if minibatch.len() < 2 {
        return first.run(set, minibatch, nets, options, scale);
    }
    let (a, b) = minibatch.split_at(minibatch.len().div_ceil(2));
    let (terms_a, terms_b) = if parallel {
        rayon::join(
            || first.run(set, a, nets, options, scale),
            || second.run(set, b, nets, options, scale),
        )
    } else {
        let terms_a = first.run(set, a, nets, options, scale);
        (terms_a, second.run(set, b, nets, options, scale))
    };
    terms_a.add(&terms_b)
}
