//! Training speed of the DDM (design §9): one epoch over 5 000 triples at batch 128 for both
//! architectures, the bare Adam step (joint loss, gradient, update) on one thread, and the
//! PCA fit.
//!
//! Run with `cargo bench --bench ddm`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use p2t::data::{collect_random, Dataset};
use p2t::ddm::{train, Ddm, JointLoss, LossOptions, TrainConfig, TripleBatch};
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
    let ddm_config = p2t::settings::paper_ddm(preset);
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

/// Floating-point operations of one joint-loss step on `batch` triples: two per multiply–add of
/// every layer's forward pass, weight gradient and input gradient (all but the encoder's first
/// layer, whose input is data). The encoder runs on `3·batch` rows, the decoder on `2·batch`,
/// the predictor on `batch`. Criterion reports the throughput in these units, so its
/// "elem/s" is the achieved FLOP/s.
fn step_flops(ddm: &Ddm, batch: usize) -> u64 {
    let [encoder, decoder, predictor] = ddm.nets().nets();
    let mut flops = 0;
    for (net, rows, data_input) in [
        (encoder, 3, true),
        (decoder, 2, false),
        (predictor, 1, false),
    ] {
        for (i, layer) in net.layers().iter().enumerate() {
            let passes = if i == 0 && data_input { 2 } else { 3 };
            flops += 2 * passes * rows * batch * layer.n_in() * layer.n_out();
        }
    }
    flops as u64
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
    let mut group = c.benchmark_group("adam_step");
    group.throughput(Throughput::Elements(step_flops(ddm, 128)));
    group.bench_function(name, |b| {
        b.iter(|| {
            grad.fill_zero();
            let batch = TripleBatch {
                len: 128,
                frames: &projected,
                controls: &controls,
                ahead: None,
            };
            loss.evaluate(&nets, batch, options, Some((&mut grad, 1.0 / 128.0)));
            adam.update(nets.tensors_mut().zip(grad.tensors()));
        })
    });
    group.finish();
}

/// One epoch of [`train`] over the 5 000 triples (40 steps, the set-up of projecting the frames
/// and the final losses included), on one thread or with each minibatch split over two. The
/// throughput counts the 40 steps' FLOPs only.
fn epoch_bench(c: &mut Criterion, system: &str, ddm: &Ddm, data: &Dataset) {
    let steps = one_epoch(false).max_steps as u64;
    let mut group = c.benchmark_group("epoch");
    group.throughput(Throughput::Elements(steps * step_flops(ddm, 128)));
    for (parallel, threads) in [(false, "one_thread"), (true, "two_threads")] {
        let name = format!("{system}_5000_triples_b128_{threads}");
        group.bench_function(&name, |b| {
            b.iter(|| {
                let mut ddm = ddm.clone();
                let mut rng = ChaCha8Rng::seed_from_u64(1);
                train(&mut ddm, data, &one_epoch(parallel), &mut rng, |_| Ok(())).unwrap()
            })
        });
    }
    group.finish();
}

fn bench(c: &mut Criterion) {
    let (single_data, single) = setup(Preset::Pendulum);
    adam_step_bench(c, "pendulum_b128_one_thread", &single, &single_data);
    epoch_bench(c, "pendulum", &single, &single_data);
    c.bench_function("epoch/pendulum_projection_only", |b| {
        b.iter(|| single.pca().transform_batch(single_data.frames()))
    });

    let (double_data, double) = setup(Preset::DoublePendulum);
    adam_step_bench(c, "double_pendulum_b128_one_thread", &double, &double_data);
    epoch_bench(c, "double_pendulum", &double, &double_data);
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
