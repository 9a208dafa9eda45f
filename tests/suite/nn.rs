//! The hand-written network passes: batched forward agrees with the one-sample forward, the
//! backward pass with central differences (in f64, on an independent f64 forward), Adam and the
//! orthogonal initialisation behave as specified.

use p2t::nn::{Adam, AdamConfig, Mlp, MlpWorkspace};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// An independent f64 forward pass over the network's (f32) weights.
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

fn random_net(sizes: &[usize], seed: u64) -> Mlp {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut mlp = Mlp::orthogonal(sizes, &mut rng);
    // Non-zero biases, so that their gradients are exercised too.
    for t in mlp.tensors_mut() {
        for v in t.iter_mut() {
            let noise: f64 = StandardNormal.sample(&mut rng);
            *v += 0.3 * noise as f32;
        }
    }
    mlp
}

fn random_vec(n: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let v: f64 = StandardNormal.sample(&mut rng);
            v as f32
        })
        .collect()
}

/// `Σ_rows Σ_j c_j · y_j` with fixed random weights `c`: a loss whose gradient reaches every
/// output.
fn probe_loss(mlp: &Mlp, x: &[f32], batch: usize, c: &[f32]) -> f64 {
    let n_in = mlp.n_in();
    (0..batch)
        .map(|r| {
            let row: Vec<f64> = x[r * n_in..(r + 1) * n_in]
                .iter()
                .map(|&v| v as f64)
                .collect();
            forward_f64(mlp, &row)
                .iter()
                .zip(&c[r * mlp.n_out()..])
                .map(|(y, c)| y * *c as f64)
                .sum::<f64>()
        })
        .sum()
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 32,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
            "proptest-regressions/nn.txt"
        ))),
        // A fixed seed: the same cases on every run, so a failure reproduces.
        rng_seed: proptest::test_runner::RngSeed::Fixed(1),
        ..ProptestConfig::default()
    })]

    #[test]
    fn backward_matches_central_differences(
        sizes in prop::collection::vec(1usize..7, 2..5),
        batch in 1usize..6,
        seed in 0u64..10_000,
    ) {
        let mlp = random_net(&sizes, seed);
        let x = random_vec(batch * mlp.n_in(), seed + 1);
        let c = random_vec(batch * mlp.n_out(), seed + 2);
        let mut ws = MlpWorkspace::new();
        mlp.forward_batch(&x, batch, &mut ws);
        let mut grad = Mlp::zeros(&mlp.sizes());
        let mut d_in = vec![0.0; x.len()];
        mlp.backward_batch(&x, &mut ws, &c, &mut grad, Some(&mut d_in));

        // Parameters: perturb in f64 is not possible on f32 storage, so perturb by h exactly
        // representable in f32 and difference the f64 loss; h = 2⁻¹⁶ keeps the truncation error
        // of a piecewise linear function at zero unless a ReLU kink lies within h.
        let h = 1.0f32 / 65536.0;
        let flat = mlp.params_flat();
        let analytic = grad.params_flat();
        let mut probe = mlp.clone();
        let mut kinks = 0;
        for i in 0..flat.len() {
            let mut p = flat.clone();
            p[i] = flat[i] + h;
            probe.set_params_flat(&p).unwrap();
            let up = probe_loss(&probe, &x, batch, &c);
            p[i] = flat[i] - h;
            probe.set_params_flat(&p).unwrap();
            let down = probe_loss(&probe, &x, batch, &c);
            let numeric = (up - down) / (2.0 * h as f64);
            let err = (numeric - analytic[i] as f64).abs();
            if err > 1e-4 * (1.0 + numeric.abs()) {
                kinks += 1;
            }
        }
        // A ReLU kink inside ±h breaks the difference for a parameter or two; never more.
        prop_assert!(kinks * 20 <= flat.len().max(20), "{kinks} of {} parameters disagree", flat.len());

        for j in 0..x.len() {
            let mut xp = x.clone();
            xp[j] = x[j] + h;
            let up = probe_loss(&mlp, &xp, batch, &c);
            xp[j] = x[j] - h;
            let down = probe_loss(&mlp, &xp, batch, &c);
            let numeric = (up - down) / (2.0 * h as f64);
            prop_assert!((numeric - d_in[j] as f64).abs() < 1e-3 * (1.0 + numeric.abs()),
                "d_in[{j}]: {numeric} vs {}", d_in[j]);
        }
    }

    #[test]
    fn batched_forward_equals_row_by_row(
        sizes in prop::collection::vec(1usize..9, 2..5),
        batch in 1usize..9,
        seed in 0u64..10_000,
    ) {
        let mlp = random_net(&sizes, seed);
        let x = random_vec(batch * mlp.n_in(), seed + 1);
        let mut ws = MlpWorkspace::new();
        let y = mlp.forward_batch(&x, batch, &mut ws).to_vec();
        for r in 0..batch {
            let one = mlp.forward_one(&x[r * mlp.n_in()..(r + 1) * mlp.n_in()]);
            for (a, b) in one.iter().zip(&y[r * mlp.n_out()..]) {
                prop_assert!((a - b).abs() <= 1e-5 * (1.0 + a.abs()));
            }
        }
    }
}

#[test]
fn backward_accumulates_into_the_gradient() {
    let mlp = random_net(&[3, 4, 2], 5);
    let x = random_vec(6, 6);
    let c = random_vec(4, 7);
    let mut ws = MlpWorkspace::new();
    let mut once = Mlp::zeros(&mlp.sizes());
    mlp.forward_batch(&x, 2, &mut ws);
    mlp.backward_batch(&x, &mut ws, &c, &mut once, None);
    let mut twice = once.clone();
    mlp.backward_batch(&x, &mut ws, &c, &mut twice, None);
    for (a, b) in once.params_flat().iter().zip(twice.params_flat()) {
        assert!((2.0 * a - b).abs() < 1e-6);
    }
}

#[test]
fn adam_first_step_moves_each_parameter_by_lr_against_its_gradient_sign() {
    let config = AdamConfig::default();
    let mut adam = Adam::new(config, 3);
    let mut params = vec![1.0f32, -2.0, 0.5];
    let grads = [0.3f32, -4.0, 0.0];
    adam.update([(params.as_mut_slice(), grads.as_slice())]);
    // m̂ = g, v̂ = g², so the step is lr · g/(|g| + eps).
    assert!((params[0] - (1.0 - 1e-3)).abs() < 1e-6);
    assert!((params[1] - (-2.0 + 1e-3)).abs() < 1e-6);
    assert_eq!(params[2], 0.5);
    assert_eq!(adam.steps(), 1);
}

#[test]
fn adam_minimises_a_quadratic() {
    let config = AdamConfig {
        lr: 0.05,
        ..AdamConfig::default()
    };
    let mut adam = Adam::new(config, 2);
    let mut p = vec![3.0f32, -1.5];
    for _ in 0..2000 {
        let g = [2.0 * (p[0] - 1.0), 8.0 * (p[1] + 0.5)];
        adam.update([(p.as_mut_slice(), g.as_slice())]);
    }
    assert!(
        (p[0] - 1.0).abs() < 1e-3 && (p[1] + 0.5).abs() < 1e-3,
        "{p:?}"
    );
}

/// A minibatch's halves go to Adam apart and are summed as they are read: over pieces and
/// tensors of several sizes, the weights must be exactly those of adding them first.
#[test]
fn adam_on_two_gradient_halves_is_adam_on_their_sum() {
    let sizes = [3usize, 20_000, 1];
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut draw = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.0..1.0)).collect() };
    let start: Vec<Vec<f32>> = sizes.iter().map(|&n| draw(n)).collect();
    let halves: Vec<[Vec<f32>; 2]> = (0..5)
        .map(|_| [draw(sizes.iter().sum()), draw(sizes.iter().sum())])
        .collect();
    let split = |flat: &[f32]| -> Vec<Vec<f32>> {
        let mut at = 0;
        sizes
            .iter()
            .map(|&n| {
                at += n;
                flat[at - n..at].to_vec()
            })
            .collect()
    };
    let config = AdamConfig::default();
    let (mut summed, mut added) = (start.clone(), start);
    let (mut adam_summed, mut adam_added) = (Adam::new(config, 20_004), Adam::new(config, 20_004));
    for [a, b] in &halves {
        let (a, b) = (split(a), split(b));
        let tensors = summed.iter_mut().zip(a.iter().zip(&b));
        adam_summed.update_summed(
            tensors.map(|(p, (a, b))| (p.as_mut_slice(), a.as_slice(), b.as_slice())),
        );
        let sums: Vec<Vec<f32>> = a
            .iter()
            .zip(&b)
            .map(|(a, b)| a.iter().zip(b).map(|(a, b)| a + b).collect())
            .collect();
        adam_added.update(
            added
                .iter_mut()
                .zip(&sums)
                .map(|(p, g)| (p.as_mut_slice(), g.as_slice())),
        );
    }
    assert_eq!(summed, added);
    assert_eq!(adam_summed.steps(), 5);
}

#[test]
fn adam_rejects_bad_hyperparameters_by_name() {
    let bad = AdamConfig {
        beta2: 1.0,
        ..AdamConfig::default()
    };
    let msg = bad.validate().unwrap_err().to_string();
    assert!(msg.contains("beta2"), "{msg}");
}

#[test]
fn orthogonal_init_has_zero_biases_and_is_seeded() {
    let a = Mlp::orthogonal(&[5, 100, 100, 2], &mut ChaCha8Rng::seed_from_u64(1));
    let b = Mlp::orthogonal(&[5, 100, 100, 2], &mut ChaCha8Rng::seed_from_u64(1));
    let c = Mlp::orthogonal(&[5, 100, 100, 2], &mut ChaCha8Rng::seed_from_u64(2));
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert!(a
        .layers()
        .iter()
        .all(|l| l.bias().iter().all(|&v| v == 0.0)));
    assert_eq!(a.n_params(), 10_902);
    // 100×100 is square: WᵀW = I.
    let w = a.layers()[1].weight();
    for i in 0..100 {
        let norm: f32 = (0..100).map(|k| w[k * 100 + i] * w[k * 100 + i]).sum();
        assert!((norm - 1.0).abs() < 1e-4);
    }
}

#[test]
fn flat_parameters_round_trip() {
    let mut mlp = random_net(&[2, 3, 1], 3);
    let flat = mlp.params_flat();
    assert_eq!(flat.len(), mlp.n_params());
    let doubled: Vec<f32> = flat.iter().map(|v| 2.0 * v).collect();
    mlp.set_params_flat(&doubled).unwrap();
    assert_eq!(mlp.params_flat(), doubled);
    assert!(mlp.set_params_flat(&flat[1..]).is_err());
}

#[test]
fn weight_decay_shrinks_parameters_by_lr_times_decay() {
    let config = AdamConfig {
        lr: 0.01,
        weight_decay: 0.5,
        ..AdamConfig::default()
    };
    let mut adam = Adam::new(config, 1);
    let mut p = vec![2.0f32];
    for _ in 0..10 {
        adam.update([(p.as_mut_slice(), [0.0f32].as_slice())]);
    }
    let expected = 2.0 * (1.0f32 - 0.005).powi(10);
    assert!((p[0] - expected).abs() < 1e-6, "{} vs {expected}", p[0]);
    let bad = AdamConfig {
        weight_decay: -1.0,
        ..AdamConfig::default()
    };
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("weight_decay"));
}
