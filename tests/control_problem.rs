//! The NMPC problem of eq. 7: its cost against a naive rollout, its gradient against finite
//! differences.

mod control_support;

use control_support::{orthogonal_predictor, predictor_sizes, random_vector};
use p2t::control::{MlpPredictor, NmpcProblem};
use p2t::nn::Mlp;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const U_MAX: f64 = 6.0;

struct Case {
    mlp: Mlp,
    problem: NmpcProblem<MlpPredictor>,
    z_prev: Vec<f64>,
    z_now: Vec<f64>,
    z_ref: Vec<f64>,
    u: Vec<f64>,
    lambda: f64,
}

fn case(links: usize, horizon: usize, seed: u64) -> Case {
    case_on(links, horizon, seed, false)
}

fn case_on(links: usize, horizon: usize, seed: u64, portable: bool) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sizes = predictor_sizes(links);
    let n_z = *sizes.last().unwrap();
    let mlp = orthogonal_predictor(&sizes, &mut rng);
    let u_max = vec![U_MAX; links];
    let lambda = rng.random_range(0.0..0.1);
    let z_ref = random_vector(n_z, &mut rng);
    let mut model = MlpPredictor::new(&mlp, &u_max).unwrap();
    if portable {
        model = model.portable();
    }
    let mut problem = NmpcProblem::new(model, horizon, lambda, &u_max, &z_ref).unwrap();
    let (z_prev, z_now) = (random_vector(n_z, &mut rng), random_vector(n_z, &mut rng));
    problem.set_features(&z_prev, &z_now).unwrap();
    let u: Vec<f64> = (0..horizon * links)
        .map(|_| rng.random_range(-U_MAX..U_MAX))
        .collect();
    Case {
        mlp,
        problem,
        z_prev,
        z_now,
        z_ref,
        u,
        lambda,
    }
}

/// Eq. 7 by the plainest possible rollout, through `Mlp::forward_one` (f32).
fn naive_cost(c: &Case, links: usize) -> f64 {
    let (mut z_prev, mut z_now) = (c.z_prev.clone(), c.z_now.clone());
    let mut cost = 0.0;
    for u_k in c.u.chunks(links) {
        let input: Vec<f32> = z_prev
            .iter()
            .chain(&z_now)
            .map(|&v| v as f32)
            .chain(u_k.iter().map(|&u| (u / U_MAX) as f32))
            .collect();
        let z_next: Vec<f64> = c
            .mlp
            .forward_one(&input)
            .iter()
            .map(|&v| v as f64)
            .collect();
        cost += z_next
            .iter()
            .zip(&c.z_ref)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>();
        cost += c.lambda * u_k.iter().map(|u| u * u).sum::<f64>();
        z_prev = std::mem::replace(&mut z_now, z_next);
    }
    cost
}

#[test]
fn cost_matches_a_naive_rollout() {
    for links in [1, 2] {
        for seed in 0..4 {
            let mut c = case(links, 15, seed);
            let fast = c.problem.cost(&c.u.clone()).unwrap();
            let naive = naive_cost(&c, links);
            // The naive rollout runs in f32: agreement to ~1e-5 relative over 15 steps.
            assert!(
                (fast - naive).abs() <= 1e-4 * naive.abs().max(1.0),
                "links {links} seed {seed}: {fast} vs {naive}"
            );
        }
    }
}

/// Checks `gradient[i]` against finite differences of `cost` along coordinate `i`.
///
/// With ReLU the rollout is piecewise affine in `u`, so the cost is piecewise quadratic, and
/// the central difference and both one-sided three-point formulas are exact on a quadratic
/// piece: only rounding remains (about `10 ε |J| / h ≈ 2e-10 |J|` for `h = 1e-5`). A kink
/// can fall inside one stencil, but almost never inside the forward *and* the backward one,
/// so the coordinate passes when any of the three agrees to `1e-6 (1 + |g| + |J|)`: several
/// orders above rounding, and far below the O(1) error of any wrong term.
fn gradient_coordinate_ok(
    problem: &mut NmpcProblem<MlpPredictor>,
    u: &[f64],
    i: usize,
    g: f64,
) -> bool {
    let h = 1e-5;
    let mut at = |offset: f64| {
        let mut v = u.to_vec();
        v[i] += offset;
        problem.cost(&v).unwrap()
    };
    let (f0, fp, fm, fp2, fm2) = (at(0.0), at(h), at(-h), at(2.0 * h), at(-2.0 * h));
    let central = (fp - fm) / (2.0 * h);
    let forward = (-3.0 * f0 + 4.0 * fp - fp2) / (2.0 * h);
    let backward = (3.0 * f0 - 4.0 * fm + fm2) / (2.0 * h);
    let tolerance = 1e-6 * (1.0 + g.abs() + f0.abs());
    [central, forward, backward]
        .iter()
        .any(|fd| (fd - g).abs() <= tolerance)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn gradient_matches_finite_differences(
        links in 1usize..=2,
        horizon in 1usize..=15,
        seed in any::<u64>(),
        portable in any::<bool>(),
    ) {
        let mut c = case_on(links, horizon, seed, portable);
        let u = c.u.clone();
        let mut gradient = vec![0.0; u.len()];
        let cost = c.problem.cost_and_gradient(&u, &mut gradient).unwrap();
        prop_assert_eq!(cost, c.problem.cost(&u).unwrap());
        for (i, &g) in gradient.iter().enumerate() {
            prop_assert!(
                gradient_coordinate_ok(&mut c.problem, &u, i, g),
                "coordinate {} of {}: gradient {}", i, u.len(), g
            );
        }
    }
}

#[test]
fn portable_and_simd_kernels_agree() {
    for links in [1, 2] {
        let mut fast = case_on(links, 15, 3, false);
        let mut plain = case_on(links, 15, 3, true);
        let u = fast.u.clone();
        let (mut g_fast, mut g_plain) = (vec![0.0; u.len()], vec![0.0; u.len()]);
        let j_fast = fast.problem.cost_and_gradient(&u, &mut g_fast).unwrap();
        let j_plain = plain.problem.cost_and_gradient(&u, &mut g_plain).unwrap();
        // Only the rounding differs (fused multiply–add, summation order).
        assert!((j_fast - j_plain).abs() <= 1e-10 * j_plain.abs().max(1.0));
        for (a, b) in g_fast.iter().zip(&g_plain) {
            assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{a} vs {b}");
        }
    }
}

#[test]
fn predictions_follow_the_rollout() {
    let mut c = case(1, 3, 7);
    let u = c.u.clone();
    c.problem.cost(&u).unwrap();
    assert_eq!(c.problem.predictions().len(), 3 * 2);
    assert!(c.problem.predictions().iter().all(|v| v.is_finite()));
}

#[test]
fn bad_inputs_are_named() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mlp = orthogonal_predictor(&predictor_sizes(1), &mut rng);
    let model = || MlpPredictor::new(&mlp, &[U_MAX]).unwrap();
    let err = |r: Result<NmpcProblem<MlpPredictor>, p2t::Error>| r.err().unwrap().to_string();
    assert_eq!(
        err(NmpcProblem::new(model(), 0, 0.01, &[U_MAX], &[0.0, 0.0])),
        "horizon must be at least 1, got 0"
    );
    assert!(err(NmpcProblem::new(model(), 15, -1.0, &[U_MAX], &[0.0, 0.0])).starts_with("lambda"));
    assert!(
        err(NmpcProblem::new(model(), 15, 0.01, &[U_MAX], &[0.0])).starts_with("z_ref must have 2")
    );
    assert!(MlpPredictor::new(&mlp, &[U_MAX, U_MAX]).is_err());
    let mut problem = NmpcProblem::new(model(), 15, 0.01, &[U_MAX], &[0.0, 0.0]).unwrap();
    assert!(problem.set_features(&[0.0], &[0.0, 0.0]).is_err());
    assert!(problem.set_features(&[f64::NAN, 0.0], &[0.0, 0.0]).is_err());
    assert!(problem.cost(&[0.0; 14]).is_err());
}
