//! Training speed of the DDM (design §9): one epoch over 5 000 triples at batch 128 for both
//! architectures, the bare Adam step (joint loss, gradient, update) on one thread, and the
//! PCA fit.
//!
//! Run with `cargo bench --bench ddm`.

use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use p2t::data::{collect_random, Dataset};
use p2t::ddm::{train, Ddm, DdmConfig, JointLoss, LossOptions, TrainConfig, TripleBatch};
use p2t::env::{make_env, Preset};
use p2t::nn::Adam;
use p2t::pca::Pca;

/// 50 random episodes of 100 steps: 5 050 frames, 5 000 triples.
fn setup(preset: Preset) -> (Dataset, Ddm) {
    let config = preset.env_config();
    let mut env = make_env(&config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut data = Dataset::for_env(env.as_ref(), 0).unwrap();
    let mut start = ChaCha8Rng::seed_from_u64(1);
    data.extend(collect_random(env.as_mut(), 50, 100, &mut rng, &mut start).unwrap())
        .unwrap();
    let ddm_config = DdmConfig::for_preset(preset);
    // The timing does not depend on the quality of the basis: fit it on the first frames.
    let d = data.frame_len();
    let subset = &data.frames()[..(ddm_config.pca_dim + 100) * d];
    let pca = Pca::fit(subset, d, ddm_config.pca_dim).unwrap();
    let ddm = Ddm::new(&ddm_config, pca, env.spec(), &mut rng).unwrap();
    (data, ddm)
}

fn one_epoch(parallel: bool) -> TrainConfig {
    TrainConfig {
        max_steps: 5000usize.div_ceil(128),
        validation_fraction: 0.0,
        parallel,
        ..TrainConfig::default()
    }
}

/// A fixed minibatch of 128 random triples in PCA space and one Adam step on it.
fn adam_step_bench(c: &mut Criterion, name: &str, ddm: &Ddm, data: &Dataset) {
    let p = ddm.pca().n_components();
    let projected = ddm
        .pca()
        .transform_batch(&data.frames()[..(3 * 128) * data.frame_len()]);
    assert_eq!(projected.len(), 3 * 128 * p);
    let controls = vec![0.3f32; 128 * ddm.n_controls()];
    let mut nets = ddm.nets().clone();
    let mut grad = nets.zeros_like();
    let mut loss = JointLoss::new();
    let mut adam = Adam::new(TrainConfig::default().adam(), nets.n_params());
    let options = LossOptions {
        alpha: 1.0,
        stop_gradient_target: false,
    };
    c.bench_function(name, |b| {
        b.iter(|| {
            grad.fill_zero();
            let batch = TripleBatch {
                len: 128,
                frames: &projected,
                controls: &controls,
            };
            loss.evaluate(&nets, batch, options, Some((&mut grad, 1.0 / 128.0)));
            adam.update(nets.tensors_mut().zip(grad.tensors()));
        })
    });
}

fn bench(c: &mut Criterion) {
    let (single_data, single) = setup(Preset::Pendulum);
    adam_step_bench(
        c,
        "adam_step/pendulum_b128_one_thread",
        &single,
        &single_data,
    );
    for parallel in [false, true] {
        let name = format!(
            "epoch/pendulum_5000_triples_b128_{}",
            if parallel {
                "two_threads"
            } else {
                "one_thread"
            }
        );
        c.bench_function(&name, |b| {
            b.iter(|| {
                let mut ddm = single.clone();
                let mut rng = ChaCha8Rng::seed_from_u64(1);
                train(
                    &mut ddm,
                    &single_data,
                    &one_epoch(parallel),
                    &mut rng,
                    |_| Ok(()),
                )
                .unwrap()
            })
        });
    }
    c.bench_function("epoch/pendulum_projection_only", |b| {
        b.iter(|| single.pca().transform_batch(single_data.frames()))
    });

    let (double_data, double) = setup(Preset::DoublePendulum);
    adam_step_bench(
        c,
        "adam_step/double_pendulum_b128_one_thread",
        &double,
        &double_data,
    );
    for parallel in [false, true] {
        let name = format!(
            "epoch/double_pendulum_5000_triples_b128_{}",
            if parallel {
                "two_threads"
            } else {
                "one_thread"
            }
        );
        c.bench_function(&name, |b| {
            b.iter(|| {
                let mut ddm = double.clone();
                let mut rng = ChaCha8Rng::seed_from_u64(1);
                train(
                    &mut ddm,
                    &double_data,
                    &one_epoch(parallel),
                    &mut rng,
                    |_| Ok(()),
                )
                .unwrap()
            })
        });
    }
}

/// The PCA fits of §4 at the sizes of a few trials: 2 000 pendulum frames of 40×40 to 100
/// components, and 2 020 two-link frames of 48×48 to 512 (two trials; with more frames than
/// pixels the fit works on the 2 304 × 2 304 covariance instead and costs about the same).
fn pca_fit_bench(c: &mut Criterion) {
    let config = Preset::Pendulum.env_config();
    let renderer = p2t::env::Renderer::new(&config);
    let frames: Vec<f32> = (0..2000)
        .flat_map(|i| renderer.render(&[i as f64 * 0.7]))
        .collect();
    c.bench_function("pca fit 2000x1600 to 100", |b| {
        b.iter(|| Pca::fit(&frames, 1600, 100).unwrap())
    });
    let config = Preset::DoublePendulum.env_config();
    let renderer = p2t::env::Renderer::new(&config);
    let frames: Vec<f32> = (0..2020)
        .flat_map(|i| renderer.render(&[i as f64 * 0.7, i as f64 * 1.3]))
        .collect();
    c.bench_function("pca fit 2020x2304 to 512", |b| {
        b.iter(|| Pca::fit(&frames, 2304, 512).unwrap())
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(4));
    targets = bench, pca_fit_bench
}
criterion_main!(benches);
