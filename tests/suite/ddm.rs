//! The deep dynamical model (§5): parameter counts, the exact gradient of eq. 6, deterministic
//! training, what training achieves on the pendulum, checkpoints and configuration.

use p2t::config::apply_overrides;
use p2t::data::{collect_random, Dataset};
use p2t::ddm::{
    latent_sweep, train, train_fresh, winding_number, Ahead, Ddm, DdmConfig, DdmNets, JointLoss,
    LossOptions, TrainConfig, TripleBatch,
};
use p2t::env::{make_env, Preset, SystemSpec};
use p2t::nn::{Mlp, MlpWorkspace};
use p2t::pca::Pca;
use p2t::settings::LearnConfig;
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn random_dataset(preset: Preset, episodes: usize, steps: usize, seed: u64) -> Dataset {
    let config = preset.env_config();
    let mut env = make_env(&config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut data = Dataset::for_env(env.as_ref(), seed).unwrap();
    let mut start = ChaCha8Rng::seed_from_u64(seed + 1000);
    data.extend(collect_random(env.as_mut(), episodes, steps, &mut rng, &mut start).unwrap())
        .unwrap();
    data
}

fn model_for(data: &Dataset, config: &DdmConfig, seed: u64) -> Ddm {
    model_seeing(data.system(), data, config, seed)
}

/// A fresh model of `data` for a system whose camera is `system`'s (its blur included).
fn model_seeing(system: &SystemSpec, data: &Dataset, config: &DdmConfig, seed: u64) -> Ddm {
    let (d, k) = (data.frame_len(), config.pca_dim);
    let pca = Pca::fit_blurred(data.frames(), &[], d, k, system.frame_blur).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Ddm::new(config, pca, system, &mut rng).unwrap()
}

#[test]
fn the_papers_architectures_have_the_papers_parameter_counts() {
    assert_eq!(
        p2t::settings::paper_ddm(Preset::Pendulum).n_params(1),
        26_404
    );
    assert_eq!(
        p2t::settings::paper_ddm(Preset::PendulumGravity).n_params(1),
        26_404
    );
    assert_eq!(
        p2t::settings::paper_ddm(Preset::DoublePendulum).n_params(2),
        440_008
    );
    let data = random_dataset(Preset::Pendulum, 2, 60, 0);
    assert_eq!(
        model_for(&data, &DdmConfig::default(), 0).n_params(),
        26_404
    );
    // The previous-torque option widens only the predictor's first layer: n_u · pred_hidden.
    let with_previous = DdmConfig {
        previous_torque: true,
        ..p2t::settings::paper_ddm(Preset::Pendulum)
    };
    assert_eq!(with_previous.n_params(1), 26_404 + 100);
    assert_eq!(with_previous.predictor_sizes(1), [6, 100, 100, 2]);
    let two = DdmConfig {
        previous_torque: true,
        ..p2t::settings::paper_ddm(Preset::DoublePendulum)
    };
    assert_eq!(two.n_params(2), 440_008 + 400);
}

// ---------------------------------------------------------------------------------------------
// The gradient of eq. 6, against central differences of an independent f64 implementation.

fn forward_f64(mlp: &Mlp, x: &[f64]) -> Vec<f64> {
    let mut h = x.to_vec();
    for (i, layer) in mlp.layers().iter().enumerate() {
        let mut out: Vec<f64> = (0..layer.n_out())
            .map(|o| {
                layer.bias()[o] as f64
                    + (0..layer.n_in())
                        .map(|j| layer.weight()[o * layer.n_in() + j] as f64 * h[j])
                        .sum::<f64>()
            })
            .collect();
        if i + 1 < mlp.layers().len() {
            out.iter_mut().for_each(|v| *v = v.max(0.0));
        }
        h = out;
    }
    h
}

fn sq(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| (a - b).powi(2)).sum()
}

/// Eq. 6 averaged over the batch, written out directly; with `stop_gradient_target` the target
/// encoding comes from the fixed networks `frozen`.
fn joint_loss_f64(
    nets: &DdmNets,
    frozen: &DdmNets,
    batch: &TripleBatch,
    alpha: f64,
    stop_gradient_target: bool,
) -> f64 {
    joint_loss_f64_predicting(nets, frozen, batch, alpha, stop_gradient_target, false)
}

/// [`joint_loss_f64`] for a predictor of ẑ_{t+1} or, with `change`, of its change from the
/// constant-velocity guess.
fn joint_loss_f64_predicting(
    nets: &DdmNets,
    frozen: &DdmNets,
    batch: &TripleBatch,
    alpha: f64,
    stop_gradient_target: bool,
    change: bool,
) -> f64 {
    let b = batch.len;
    let p = nets.encoder().n_in();
    let n_u = batch.controls.len() / b;
    let row = |k: usize, i: usize| -> Vec<f64> {
        batch.frames[(k * b + i) * p..(k * b + i + 1) * p]
            .iter()
            .map(|&v| v as f64)
            .collect()
    };
    let mut total = 0.0;
    for i in 0..b {
        let (x_prev, x_now, x_next) = (row(0, i), row(1, i), row(2, i));
        let z_prev = forward_f64(nets.encoder(), &x_prev);
        let z_now = forward_f64(nets.encoder(), &x_now);
        let target_net = if stop_gradient_target { frozen } else { nets };
        let z_next = forward_f64(target_net.encoder(), &x_next);
        let mut input = z_prev.clone();
        input.extend(&z_now);
        input.extend(
            batch.controls[i * n_u..(i + 1) * n_u]
                .iter()
                .map(|&u| u as f64),
        );
        let mut z_hat = forward_f64(nets.predictor(), &input);
        if change {
            z_hat
                .iter_mut()
                .zip(z_prev.iter().zip(&z_now))
                .for_each(|(z, (p, n))| *z += 2.0 * n - p);
        }
        total += sq(&forward_f64(nets.decoder(), &z_now), &x_now)
            + sq(&forward_f64(nets.decoder(), &z_hat), &x_next)
            + alpha * sq(&z_hat, &z_next);
    }
    total / b as f64
}

fn small_nets(p: usize, z: usize, h: usize, hp: usize, n_u: usize, seed: u64) -> DdmNets {
    let config = DdmConfig {
        pca_dim: p,
        z_dim: z,
        hidden: h,
        pred_hidden: hp,
        previous_torque: false,
        predict_change: false,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut nets = DdmNets::orthogonal(&config, n_u, &mut rng);
    let mut flat = nets.params_flat();
    for v in flat.iter_mut() {
        let noise: f64 = StandardNormal.sample(&mut rng);
        *v += 0.2 * noise as f32;
    }
    nets.set_params_flat(&flat).unwrap();
    nets
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 24,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
            "proptest-regressions/ddm.txt"
        ))),
        // A fixed seed: the same cases on every run, so a failure reproduces.
        rng_seed: proptest::test_runner::RngSeed::Fixed(1),
        ..ProptestConfig::default()
    })]

    /// Every parameter's gradient, for random small nets, inputs, α and both target modes.
    /// The analytic gradient is f32; the reference loss is f64 and differenced with a step of
    /// 2⁻¹⁶ (exact in f32). The loss is piecewise quadratic, so central differences are exact
    /// up to f64 rounding except where a ReLU kink lies within the step: a few such parameters
    /// are tolerated, a wrong formula fails most of its tensor.
    #[test]
    fn joint_loss_gradient_matches_central_differences(
        p in 1usize..6, z in 1usize..4, h in 1usize..6, hp in 1usize..6, n_u in 1usize..3,
        b in 1usize..5, alpha in 0.0f32..3.0, stop in any::<bool>(), seed in 0u64..10_000,
    ) {
        let nets = small_nets(p, z, h, hp, n_u, seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        let mut draw = |n: usize| -> Vec<f32> {
            (0..n).map(|_| { let v: f64 = StandardNormal.sample(&mut rng); v as f32 }).collect()
        };
        let frames = draw(3 * b * p);
        let controls = draw(b * n_u);
        let batch = TripleBatch { len: b, frames: &frames, controls: &controls, ahead: None };
        let options = LossOptions { alpha, stop_gradient_target: stop };
        let mut grad = nets.zeros_like();
        let mut loss = JointLoss::new();
        let terms = loss.evaluate(&nets, batch, options, Some((&mut grad, 1.0 / b as f32)));
        let reference = joint_loss_f64(&nets, &nets, &batch, alpha as f64, stop);
        let ours = terms.total(alpha as f64) / b as f64;
        prop_assert!((ours - reference).abs() <= 1e-4 * (1.0 + reference.abs()), "{ours} vs {reference}");

        let step = 1.0f32 / 65536.0;
        let flat = nets.params_flat();
        let analytic = grad.params_flat();
        let mut probe = nets.clone();
        let mut disagree = 0;
        for i in 0..flat.len() {
            let mut q = flat.clone();
            q[i] = flat[i] + step;
            probe.set_params_flat(&q).unwrap();
            let up = joint_loss_f64(&probe, &nets, &batch, alpha as f64, stop);
            q[i] = flat[i] - step;
            probe.set_params_flat(&q).unwrap();
            let down = joint_loss_f64(&probe, &nets, &batch, alpha as f64, stop);
            let numeric = (up - down) / (2.0 * step as f64);
            if (numeric - analytic[i] as f64).abs() > 1e-3 * (1.0 + numeric.abs()) {
                disagree += 1;
            }
        }
        prop_assert!(disagree * 20 <= flat.len().max(20), "{disagree} of {} parameters disagree", flat.len());
    }
}

/// The two-link nets' products are large enough for the tile units where the CPU has them
/// (`p2t info` says which kernels run). Their passes must still match an f64 reference to
/// f32-like accuracy: the decoder's frames from a batch of features within 3e-5 of their size
/// (bf16 operands alone carry 2⁻⁹ ≈ 2e-3 of each value), and the joint gradient the reference loss's
/// directional derivative.
#[test]
fn the_two_link_nets_passes_and_gradient_match_the_f64_reference() {
    let config = p2t::settings::paper_ddm(Preset::DoublePendulum);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let nets = DdmNets::orthogonal(&config, 2, &mut rng);
    let b = 128;
    let mut draw = |n: usize, scale: f64| -> Vec<f32> {
        (0..n)
            .map(|_| {
                let v: f64 = StandardNormal.sample(&mut rng);
                (scale * v) as f32
            })
            .collect()
    };
    let features = draw(2 * b * config.z_dim, 1.0);
    let mut workspace = MlpWorkspace::new();
    let decoded = nets
        .decoder()
        .forward_batch(&features, 2 * b, &mut workspace);
    for (z, frame) in features
        .chunks(config.z_dim)
        .zip(decoded.chunks(config.pca_dim))
    {
        let z: Vec<f64> = z.iter().map(|&v| v as f64).collect();
        let want = forward_f64(nets.decoder(), &z);
        let got: Vec<f64> = frame.iter().map(|&v| v as f64).collect();
        let relative = (sq(&got, &want) / sq(&want, &vec![0.0; want.len()])).sqrt();
        assert!(
            relative < 3e-5,
            "decoded frame off by {relative:.1e} of its size"
        );
    }

    let frames = draw(3 * b * config.pca_dim, 1.0);
    let controls = draw(b * 2, 0.5);
    let batch = TripleBatch {
        len: b,
        frames: &frames,
        controls: &controls,
        ahead: None,
    };
    let options = LossOptions {
        alpha: 1.0,
        stop_gradient_target: false,
    };
    let mut grad = nets.zeros_like();
    JointLoss::new().evaluate(&nets, batch, options, Some((&mut grad, 1.0 / b as f32)));
    let direction = draw(nets.params_flat().len(), 1.0);
    let flat = nets.params_flat();
    let along = |t: f64| {
        let moved: Vec<f32> = flat
            .iter()
            .zip(&direction)
            .map(|(p, d)| p + (t as f32) * d)
            .collect();
        let mut probe = nets.clone();
        probe.set_params_flat(&moved).unwrap();
        joint_loss_f64(&probe, &probe, &batch, 1.0, false)
    };
    // Small enough that few ReLUs change sides, large against the weights' f32 spacing.
    let step = 1e-5;
    let numeric = (along(step) - along(-step)) / (2.0 * step);
    let analytic: f64 = grad
        .params_flat()
        .iter()
        .zip(&direction)
        .map(|(g, d)| *g as f64 * *d as f64)
        .sum();
    let relative = (numeric - analytic).abs() / numeric.abs();
    assert!(
        relative < 1e-3,
        "directional derivative {analytic} against {numeric}: {relative:.1e}"
    );
}

/// The rollout's term of the loss written out directly (paper-layout controls): from
/// `â_0 = z_t`, `â_1 = ẑ_{t+1}`, each step's prediction against the encoding, by `frozen`, of
/// the frame ahead, weighted by its presence and β, averaged over the batch.
fn rollout_loss_f64(nets: &DdmNets, frozen: &DdmNets, batch: &TripleBatch, change: bool) -> f64 {
    let ahead = batch.ahead.expect("a rollout");
    let b = batch.len;
    let p = nets.encoder().n_in();
    let n_u = batch.controls.len() / b;
    let frame = |frames: &[f32], k: usize, i: usize| -> Vec<f64> {
        frames[(k * b + i) * p..(k * b + i + 1) * p]
            .iter()
            .map(|&v| v as f64)
            .collect()
    };
    let step = |a: &[f64], c: &[f64], u: &[f32]| -> Vec<f64> {
        let mut input = a.to_vec();
        input.extend(c);
        input.extend(u.iter().map(|&u| u as f64));
        let mut next = forward_f64(nets.predictor(), &input);
        if change {
            next.iter_mut()
                .zip(a.iter().zip(c))
                .for_each(|(n, (a, c))| *n += 2.0 * c - a);
        }
        next
    };
    let mut total = 0.0;
    for i in 0..b {
        let z_prev = forward_f64(nets.encoder(), &frame(batch.frames, 0, i));
        let z_now = forward_f64(nets.encoder(), &frame(batch.frames, 1, i));
        let mut sequence = vec![
            z_now.clone(),
            step(&z_prev, &z_now, &batch.controls[i * n_u..(i + 1) * n_u]),
        ];
        for j in 0..ahead.steps {
            let u = &ahead.controls[(j * b + i) * n_u..(j * b + i + 1) * n_u];
            let next = step(&sequence[j], &sequence[j + 1], u);
            let target = forward_f64(frozen.encoder(), &frame(ahead.frames, j, i));
            total += ahead.weight as f64 * ahead.present[j * b + i] as f64 * sq(&next, &target);
            sequence.push(next);
        }
    }
    total / b as f64
}

/// With a rollout of three predictions beyond ẑ_{t+1}, one of them past an episode's end, the
/// loss's gradient is the directional derivative of eq. 6 and the rollout's term written out
/// in f64 (the rollout's targets held), and the rollout's value is its term: for a predictor
/// of ẑ_{t+1} and for one of the change from the constant-velocity guess.
#[test]
fn the_rollout_gradient_matches_its_f64_reference() {
    for change in [false, true] {
        rollout_gradient_matches_its_f64_reference(change);
    }
}

fn rollout_gradient_matches_its_f64_reference(change: bool) {
    let (p, z, b, steps) = (6, 3, 4, 3);
    let plain = small_nets(p, z, 7, 9, 1, 5);
    let config = DdmConfig {
        pca_dim: p,
        z_dim: z,
        hidden: 7,
        pred_hidden: 9,
        previous_torque: false,
        predict_change: change,
    };
    let [encoder, decoder, predictor] = plain.nets().map(|n| n.clone());
    let nets = DdmNets::from_parts(&config, 1, encoder, decoder, predictor).unwrap();
    let wave = |n: usize, phase: f32| -> Vec<f32> {
        (0..n)
            .map(|i| 0.3 * (i as f32 * 0.37 + phase).sin())
            .collect()
    };
    let frames = wave(3 * b * p, 0.0);
    let controls = wave(b, 1.0);
    let ahead_frames = wave(steps * b * p, 2.0);
    let ahead_controls = wave(steps * b, 3.0);
    let mut present = vec![1.0f32; steps * b];
    present[steps * b - 1] = 0.0;
    let ahead = Ahead {
        steps,
        frames: &ahead_frames,
        controls: &ahead_controls,
        present: &present,
        weight: 0.7,
    };
    let with = TripleBatch {
        len: b,
        frames: &frames,
        controls: &controls,
        ahead: Some(ahead),
    };
    let options = LossOptions {
        alpha: 1.0,
        stop_gradient_target: false,
    };
    let gradient = |batch: TripleBatch| {
        let mut grad = nets.zeros_like();
        let terms =
            JointLoss::new().evaluate(&nets, batch, options, Some((&mut grad, 1.0 / b as f32)));
        (terms, grad.params_flat())
    };
    let (terms, g_with) = gradient(with);
    let reference = rollout_loss_f64(&nets, &nets, &with, change);
    let value = terms.rollout / b as f64;
    assert!(
        (value - reference).abs() < 1e-4 * reference,
        "change {change}: rollout {value} against {reference}"
    );

    let flat = nets.params_flat();
    let direction: Vec<f32> = (0..flat.len())
        .map(|i| ((i * 7919) % 13) as f32 / 6.0 - 1.0)
        .collect();
    let along = |t: f64| {
        let moved: Vec<f32> = flat
            .iter()
            .zip(&direction)
            .map(|(p, d)| p + (t as f32) * d)
            .collect();
        let mut probe = nets.clone();
        probe.set_params_flat(&moved).unwrap();
        joint_loss_f64_predicting(&probe, &probe, &with, 1.0, false, change)
            + rollout_loss_f64(&probe, &nets, &with, change)
    };
    // Central differences at h and h/2, extrapolated (Richardson) so that the h² term
    // cancels; h stays large against the f32 spacing of the moved weights.
    let central = |h: f64| (along(h) - along(-h)) / (2.0 * h);
    let h = 4e-4;
    let numeric = (4.0 * central(h / 2.0) - central(h)) / 3.0;
    let analytic: f64 = g_with
        .iter()
        .zip(&direction)
        .map(|(g, d)| *g as f64 * *d as f64)
        .sum();
    // A ReLU that changes sides within ±h leaves errors of a few 1e-3 on nets this small;
    // a wrong term in the adjoint leaves errors of order 1.
    let relative = (numeric - analytic).abs() / numeric.abs();
    assert!(
        relative < 1e-2,
        "change {change}: directional derivative {analytic} against {numeric}: {relative:.1e}"
    );
}

#[test]
fn stop_gradient_changes_only_the_encoder_gradient() {
    let nets = small_nets(4, 2, 5, 5, 1, 11);
    let frames: Vec<f32> = (0..3 * 3 * 4).map(|i| (i as f32 * 0.3).sin()).collect();
    let controls = [0.5f32, -0.2, 0.9];
    let batch = TripleBatch {
        len: 3,
        frames: &frames,
        controls: &controls,
        ahead: None,
    };
    let mut grads = Vec::new();
    for stop in [false, true] {
        let mut grad = nets.zeros_like();
        let options = LossOptions {
            alpha: 1.0,
            stop_gradient_target: stop,
        };
        JointLoss::new().evaluate(&nets, batch, options, Some((&mut grad, 1.0 / 3.0)));
        grads.push(grad);
    }
    assert_eq!(grads[0].decoder(), grads[1].decoder());
    assert_eq!(grads[0].predictor(), grads[1].predictor());
    assert_ne!(grads[0].encoder(), grads[1].encoder());
}

// ---------------------------------------------------------------------------------------------
// Training.

fn quick(max_steps: usize) -> TrainConfig {
    TrainConfig {
        max_steps,
        eval_every: 50,
        ..TrainConfig::default()
    }
}

#[test]
fn training_is_bit_identical_for_the_same_seed_with_or_without_threads() {
    let data = random_dataset(Preset::Pendulum, 3, 40, 3);
    let run = |parallel: bool, seed: u64| {
        let mut ddm = model_for(&data, &DdmConfig::default(), 1);
        let config = TrainConfig {
            parallel,
            ..quick(60)
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let report = train(&mut ddm, &data, &config, &mut rng, |_| Ok(())).unwrap();
        (ddm.nets().params_flat(), report)
    };
    let (a, report) = run(true, 5);
    let (b, _) = run(true, 5);
    let (c, _) = run(false, 5);
    let (d, _) = run(true, 6);
    assert!(a == b && a == c, "same seed, different weights");
    assert_ne!(a, d);
    assert_eq!(report.steps, 60);
    assert_eq!(report.validation_triples, 12);
    assert_eq!(report.train_triples, 108);
}

#[test]
fn training_reports_every_term_and_lowers_the_loss() {
    let data = random_dataset(Preset::Pendulum, 3, 40, 4);
    let mut ddm = model_for(&data, &DdmConfig::default(), 2);
    let mut epochs = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let report = train(&mut ddm, &data, &quick(200), &mut rng, |e| {
        epochs.push(*e);
        Ok(())
    })
    .unwrap();
    assert_eq!(epochs.len(), report.history.len());
    let first = epochs.first().unwrap().train;
    let last = report.train;
    assert!(
        last.total(1.0) < 0.8 * first.total(1.0),
        "{first:?} → {last:?}"
    );
    assert!(last.reconstruction > 0.0 && last.prediction > 0.0 && last.consistency > 0.0);
    let validation = report.validation.unwrap();
    assert!(validation.total(1.0).is_finite());
    assert!(epochs.iter().any(|e| e.validation.is_some()));
}

#[test]
fn early_stopping_keeps_the_best_weights() {
    let data = random_dataset(Preset::Pendulum, 3, 40, 5);
    let mut ddm = model_for(&data, &DdmConfig::default(), 3);
    let config = TrainConfig {
        lr: 0.05, // far too large: the validation loss soon stops improving
        patience: 2,
        eval_every: 10,
        max_steps: 100_000,
        ..TrainConfig::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let report = train(&mut ddm, &data, &config, &mut rng, |_| Ok(()));
    let report = match report {
        Ok(r) => r,
        Err(e) => panic!("{e}"),
    };
    assert_eq!(report.stop, p2t::ddm::TrainingStop::EarlyStop);
    assert!(report.steps < 100_000);
    let best = report
        .history
        .iter()
        .filter_map(|e| e.best_validation)
        .fold(f64::INFINITY, f64::min);
    let kept = report.validation.unwrap().total(1.0);
    assert!(
        (kept - best).abs() <= 1e-6 * best,
        "kept {kept}, best {best}"
    );
}

/// Open-loop prediction error over `horizon` steps, summed over starts every 3 rows of every
/// episode, for the model and for repeating the last frame; returns their ratio.
fn prediction_ratio(ddm: &Ddm, data: &Dataset, horizon: usize) -> f64 {
    let sq = |a: &[f32], b: &[f32]| -> f64 {
        a.iter().zip(b).map(|(a, b)| ((a - b) as f64).powi(2)).sum()
    };
    let (mut model, mut repeat) = (0.0, 0.0);
    for rows in data.episodes() {
        for t in (rows.start + 1..rows.end - horizon).step_by(3) {
            let controls: Vec<Vec<f64>> =
                (t..t + horizon).map(|i| data.control(i).to_vec()).collect();
            let predicted = ddm.rollout(
                data.frame(t - 1),
                data.frame(t),
                data.control(t - 1),
                &controls,
            );
            for (k, frame) in predicted.iter().enumerate() {
                model += sq(frame, data.frame(t + 1 + k));
                repeat += sq(data.frame(t), data.frame(t + 1 + k));
            }
        }
    }
    repeat / model
}

/// Trains a model of `config` on 1 000 random `pendulum` frames (g = 0) and returns the winding
/// of its feature curve over a full turn and its 1- and 8-step prediction ratios against
/// "repeat the last frame" on three held-out episodes.
fn learn_random_pendulum(
    config: &DdmConfig,
    train_config: &TrainConfig,
    seed: u64,
) -> (f64, f64, f64, f64) {
    let data = random_dataset(Preset::Pendulum, 10, 99, seed);
    assert_eq!(data.len(), 1000);
    let held_out = random_dataset(Preset::Pendulum, 3, 99, 100 + seed);
    let mut ddm = model_for(&data, config, seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    train_fresh(&mut ddm, &data, train_config, &mut rng, |_| Ok(())).unwrap();
    let env = p2t::env::make(data.system()).unwrap();
    let sweep = latent_sweep(&ddm, env.as_ref(), 0, 360).unwrap();
    let winding = winding_number(&sweep.z);
    let one = prediction_ratio(&ddm, &held_out, 1);
    let eight = prediction_ratio(&ddm, &held_out, 8);
    let eight_seen = prediction_ratio(&ddm, &data, 8);
    eprintln!(
        "seed {seed}: winding {winding:.3}, held-out 1-step ratio {one:.2}, 8-step {eight:.2}; \
         8-step on the training frames {eight_seen:.2}"
    );
    (winding, one, eight, eight_seen)
}

/// The model `p2t learn` trains (the predictor also reads the previous torque, and the loop's
/// training settings), trained on 1 000 random frames. The latent curve of a full turn winds
/// exactly once around its centre (paper Fig. 4) for seeds 1–4. A fold into a figure eight
/// (winding 0) remains possible: the earlier settings (lr 1e-3, 6 000 steps, 1 000-step probes)
/// folded seed 5 of seeds 3–6, and 5 000 steps after 500-step probes folded seed 3 — which is
/// why every trial retrains from fresh initialisations. Its 8-step open-loop predictions on
/// the training frames are at least 3× better than repeating the last frame (measured 8.3,
/// 7.1, 6.0, 9.7× for seeds 1–4), and on held-out episodes at least 3× over one step and 2.5×
/// over eight (measured 13.6, 9.8, 7.5, 10.2× and 6.9, 4.0, 3.6, 6.2×: what remains is mostly
/// the decoder's blur, which bounds the ratio where the held-out arm moves slowly).
#[test]
fn on_random_pendulum_frames_the_model_learns_the_angle_and_predicts() {
    let config = DdmConfig {
        previous_torque: true,
        ..DdmConfig::default()
    };
    let train_config = LearnConfig::for_preset(Preset::Pendulum).train;
    let mut windings = Vec::new();
    for seed in 1..=4u64 {
        let (winding, one, eight, eight_seen) = learn_random_pendulum(&config, &train_config, seed);
        windings.push(winding.abs().round());
        assert!(one >= 3.0, "seed {seed}: 1-step ratio {one}");
        assert!(eight >= 2.5, "seed {seed}: 8-step ratio {eight}");
        assert!(
            eight_seen >= 3.0,
            "seed {seed}: 8-step ratio on the training frames {eight_seen}"
        );
    }
    assert_eq!(windings, [1.0; 4], "windings of seeds 1–4");
}

/// The paper's predictor, `(z_{t−1}, z_t, u_t)`, learns the angle as well, but cannot reach
/// those prediction bars: with a fresh random torque every period the angular rate is not
/// determined by two frames (it depends on the unseen previous torque, ±0.9 rad/s here), so
/// even the true physics started from the exact angle and the best two-frame rate estimate
/// beats "repeat the last frame" by only 1.37× over eight steps on this data. The trained model
/// reaches 1.4–1.6×.
#[test]
fn the_papers_predictor_learns_the_angle_but_not_the_rate() {
    for seed in 1..=3u64 {
        let train_config = TrainConfig {
            max_steps: 3000,
            ..TrainConfig::default()
        };
        let (winding, one, eight, _) =
            learn_random_pendulum(&DdmConfig::default(), &train_config, seed);
        assert!(
            (winding.abs() - 1.0).abs() < 1e-6,
            "seed {seed}: winding {winding}"
        );
        assert!(one >= 1.8, "seed {seed}: 1-step ratio {one}");
        assert!(eight >= 1.25, "seed {seed}: 8-step ratio {eight}");
    }
}

// ---------------------------------------------------------------------------------------------
// Checkpoints and configuration.

#[test]
fn a_checkpoint_round_trip_gives_identical_predictions() {
    let data = random_dataset(Preset::DoublePendulum, 2, 20, 6);
    let config = DdmConfig {
        pca_dim: 16,
        hidden: 12,
        pred_hidden: 10,
        ..p2t::settings::paper_ddm(Preset::DoublePendulum)
    };
    let mut ddm = model_for(&data, &config, 4);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    train(&mut ddm, &data, &quick(5), &mut rng, |_| Ok(())).unwrap();
    let dir = tempfile::tempdir().unwrap();
    ddm.save(dir.path()).unwrap();
    let back = Ddm::load(dir.path()).unwrap();
    assert_eq!(back, ddm);
    let controls = vec![vec![1.0, -2.0]; 4];
    assert_eq!(
        back.rollout(data.frame(3), data.frame(4), data.control(3), &controls),
        ddm.rollout(data.frame(3), data.frame(4), data.control(3), &controls)
    );
    let json = std::fs::read_to_string(dir.path().join("model.json")).unwrap();
    assert!(
        json.contains("\"format_version\": 2") && json.contains("\"name\": \"double-pendulum\"")
    );
}

/// A model fitted to blurred frames keeps its blur and its gain through a checkpoint: it
/// projects raw frames as it did.
#[test]
fn a_blurred_models_checkpoint_projects_frames_as_before() {
    let data = random_dataset(Preset::Pendulum, 2, 30, 8);
    let config = DdmConfig {
        pca_dim: 12,
        ..DdmConfig::default()
    };
    let camera = SystemSpec {
        frame_blur: 3.0,
        ..data.system().clone()
    };
    let ddm = model_seeing(&camera, &data, &config, 2);
    assert_eq!(ddm.pca().blur(), 3.0);
    assert!(ddm.pca().blur_gain() > 1.0);
    let dir = tempfile::tempdir().unwrap();
    ddm.save(dir.path()).unwrap();
    let back = Ddm::load(dir.path()).unwrap();
    assert_eq!(back, ddm);
    assert_eq!(back.encode(data.frame(7)), ddm.encode(data.frame(7)));

    // A model saved before the blur was the camera's kept it as the DDM's `pca_blur`.
    let meta_path = dir.path().join("model.json");
    let mut meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&meta_path).unwrap()).unwrap();
    let blur = meta["system"].as_object_mut().unwrap().remove("frame_blur");
    meta["ddm"]
        .as_object_mut()
        .unwrap()
        .insert("pca_blur".into(), blur.unwrap());
    std::fs::write(&meta_path, meta.to_string()).unwrap();
    assert_eq!(Ddm::load(dir.path()).unwrap(), ddm);

    let unblurred = Pca::fit_blurred(data.frames(), &[], data.frame_len(), 12, 0.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let err = Ddm::new(&config, unblurred, &camera, &mut rng)
        .unwrap_err()
        .to_string();
    assert!(err.contains("frame_blur"), "{err}");
}

#[test]
fn a_corrupted_or_mismatched_checkpoint_is_an_error_naming_the_file() {
    let data = random_dataset(Preset::Pendulum, 2, 60, 7);
    let ddm = model_for(&data, &DdmConfig::default(), 5);
    let dir = tempfile::tempdir().unwrap();
    ddm.save(dir.path()).unwrap();
    let weights = dir.path().join("weights.safetensors");
    let meta = dir.path().join("model.json");
    let good_weights = std::fs::read(&weights).unwrap();
    let good_meta = std::fs::read_to_string(&meta).unwrap();

    std::fs::write(&weights, &good_weights[..good_weights.len() / 2]).unwrap();
    let err = Ddm::load(dir.path()).unwrap_err().to_string();
    assert!(err.contains("weights.safetensors"), "{err}");

    std::fs::write(&weights, &good_weights).unwrap();
    std::fs::write(&meta, good_meta.replace("\"hidden\": 50", "\"hidden\": 51")).unwrap();
    let err = Ddm::load(dir.path()).unwrap_err().to_string();
    assert!(err.contains("model.json") && err.contains("sizes"), "{err}");

    std::fs::write(
        &meta,
        good_meta.replace("\"format_version\": 2", "\"format_version\": 9"),
    )
    .unwrap();
    let err = Ddm::load(dir.path()).unwrap_err().to_string();
    assert!(
        err.contains("model.json") && err.contains("version 9"),
        "{err}"
    );

    std::fs::write(&meta, &good_meta[..good_meta.len() / 2]).unwrap();
    let err = Ddm::load(dir.path()).unwrap_err().to_string();
    assert!(err.contains("model.json"), "{err}");

    std::fs::write(&meta, &good_meta).unwrap();
    assert!(Ddm::load(dir.path()).is_ok());
}

#[test]
fn configs_validate_by_field_name_and_set_by_key() {
    let set = |config: &TrainConfig, item: &str| apply_overrides(config, &[item.to_string()]);
    let mut train = set(&TrainConfig::default(), "batch_size=0").unwrap();
    assert_eq!(
        train.validate().unwrap_err().to_string(),
        "batch_size must be at least 1, got 0"
    );
    train = set(&train, "lr=3e-4").unwrap();
    train = set(&train, "stop_gradient_target=true").unwrap();
    assert_eq!((train.lr, train.stop_gradient_target), (3e-4, true));
    let err = set(&train, "learning_rate=1").unwrap_err().to_string();
    assert!(err.contains("unknown key 'learning_rate'"), "{err}");
    assert!(set(&train, "batch_size=many").is_err());

    let mut ddm = apply_overrides(&DdmConfig::default(), &["z_dim=3".to_string()]).unwrap();
    assert_eq!(ddm.z_dim, 3);
    ddm.z_dim = 0;
    assert!(ddm.validate().unwrap_err().to_string().contains("z_dim"));
    // Unknown fields in a file are rejected too.
    assert!(toml::from_str::<DdmConfig>(
        "pca_dim = 1\nz_dim = 1\nhidden = 1\npred_hidden = 1\nwidth = 2"
    )
    .is_err());
}

// ---------------------------------------------------------------------------------------------
// The reward head.

/// `data` with each period's reward set to `reward(angle)` of the frame it ends at (0 at an
/// episode's first frame, which no period led to).
fn rewarded(data: &Dataset, reward: impl Fn(f64) -> f64) -> Dataset {
    let mut out = Dataset::new(data.system().clone(), data.state_dim(), data.n_links(), 0).unwrap();
    for rows in data.episodes() {
        let mut episode = data.episode(rows);
        for (t, r) in episode.rewards.iter_mut().enumerate().skip(1) {
            *r = reward(episode.angles[t]);
        }
        out.push_episode(episode).unwrap();
    }
    out
}

/// On features that have learned the pendulum's angle, a head fitted to a reward of the angle
/// predicts the held-out periods' rewards (R² measured 0.999), the same seed fits the same
/// head, a checkpoint keeps it, and rewards that never vary give no head at all.
#[test]
fn the_reward_head_learns_a_reward_of_the_angle_from_the_features() {
    use p2t::ddm::{fit_reward_head, RewardConfig};
    let data = random_dataset(Preset::Pendulum, 10, 99, 1);
    let config = DdmConfig {
        previous_torque: true,
        ..DdmConfig::default()
    };
    let mut ddm = model_for(&data, &config, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    train_fresh(&mut ddm, &data, &quick(3000), &mut rng, |_| Ok(())).unwrap();
    let data = rewarded(&data, |angle| angle.cos());
    let fit = |seed: u64| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        fit_reward_head(&ddm, &data, None, &RewardConfig::default(), &mut rng)
            .unwrap()
            .expect("rewards that vary give a head")
    };
    let head = fit(3);
    let quality = *head.fit();
    eprintln!("reward head: {quality:?}");
    assert!(quality.r2 >= 0.9, "held-out R² {}", quality.r2);
    assert_eq!(quality.train_periods + quality.validation_periods, 990);
    assert_eq!(fit(3), head);
    assert_ne!(fit(4), head);

    let with_head = ddm.clone().with_reward(Some(head)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    with_head.save(dir.path()).unwrap();
    assert_eq!(Ddm::load(dir.path()).unwrap(), with_head);

    let flat = rewarded(&data, |_| 0.5);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let none = fit_reward_head(&ddm, &flat, None, &RewardConfig::default(), &mut rng).unwrap();
    assert!(none.is_none());
}
