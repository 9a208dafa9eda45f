//! The NMPC problem of eq. 7: its cost against a naive rollout, its gradient against finite
//! differences, for predictors with and without the previous torque as an input.

use crate::control_support::{
    orthogonal_predictor, predictor_sizes, predictor_sizes_for, random_vector,
};
use p2t::control::{LatentModel, MlpPredictor, MlpTape, NmpcProblem};
use p2t::nn::Mlp;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const U_MAX: f64 = 6.0;

struct Case {
    mlp: Mlp,
    previous_torque: bool,
    problem: NmpcProblem<MlpPredictor>,
    z_prev: Vec<f64>,
    z_now: Vec<f64>,
    u_prev: Vec<f64>,
    z_ref: Vec<f64>,
    u: Vec<f64>,
    lambda: f64,
}

fn case(links: usize, horizon: usize, seed: u64, previous_torque: bool) -> Case {
    case_on(links, horizon, seed, false, previous_torque)
}

fn case_on(links: usize, horizon: usize, seed: u64, portable: bool, previous_torque: bool) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sizes = predictor_sizes_for(links, previous_torque);
    let n_z = *sizes.last().unwrap();
    let mlp = orthogonal_predictor(&sizes, &mut rng);
    let u_max = vec![U_MAX; links];
    let lambda = rng.random_range(0.0..0.1);
    let z_ref = random_vector(n_z, &mut rng);
    let mut model = MlpPredictor::new(&mlp, &u_max).unwrap();
    assert_eq!(model.uses_previous_torque(), previous_torque);
    if portable {
        model = model.portable();
    }
    let mut problem = NmpcProblem::new(model, horizon, lambda, &u_max, &z_ref).unwrap();
    let (z_prev, z_now) = (random_vector(n_z, &mut rng), random_vector(n_z, &mut rng));
    let u_prev: Vec<f64> = (0..links)
        .map(|_| rng.random_range(-U_MAX..U_MAX))
        .collect();
    problem.set_features(&z_prev, &z_now, &u_prev).unwrap();
    let u: Vec<f64> = (0..horizon * links)
        .map(|_| rng.random_range(-U_MAX..U_MAX))
        .collect();
    Case {
        mlp,
        previous_torque,
        problem,
        z_prev,
        z_now,
        u_prev,
        z_ref,
        u,
        lambda,
    }
}

/// Eq. 7 by the plainest possible rollout, through `Mlp::forward_one` (f32).
fn naive_cost(c: &Case, links: usize) -> f64 {
    let (mut z_prev, mut z_now) = (c.z_prev.clone(), c.z_now.clone());
    let mut u_prev = c.u_prev.clone();
    let mut cost = 0.0;
    for u_k in c.u.chunks(links) {
        let torques: Vec<f64> = if c.previous_torque {
            u_prev.iter().chain(u_k).copied().collect()
        } else {
            u_k.to_vec()
        };
        let input: Vec<f32> = z_prev
            .iter()
            .chain(&z_now)
            .map(|&v| v as f32)
            .chain(torques.iter().map(|&u| (u / U_MAX) as f32))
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
        u_prev = u_k.to_vec();
    }
    cost
}

#[test]
fn cost_matches_a_naive_rollout() {
    for previous_torque in [false, true] {
        for links in [1, 2] {
            for seed in 0..4 {
                let mut c = case(links, 15, seed, previous_torque);
                let fast = c.problem.cost(&c.u.clone()).unwrap();
                let naive = naive_cost(&c, links);
                // The naive rollout runs in f32: agreement to ~1e-5 relative over 15 steps.
                assert!(
                    (fast - naive).abs() <= 1e-4 * naive.abs().max(1.0),
                    "previous torque {previous_torque}, links {links} seed {seed}: \
                     {fast} vs {naive}"
                );
            }
        }
    }
}

#[test]
fn the_last_torque_matters_only_to_a_predictor_that_takes_it() {
    for previous_torque in [false, true] {
        for links in [1, 2] {
            let mut c = case(links, 15, 5, previous_torque);
            let u = c.u.clone();
            let with_last = c.problem.cost(&u).unwrap();
            let zero = vec![0.0; links];
            c.problem.set_features(&c.z_prev, &c.z_now, &zero).unwrap();
            assert_eq!(c.problem.u_prev(), &zero[..]);
            let at_rest = c.problem.cost(&u).unwrap();
            if previous_torque {
                assert!(
                    (with_last - at_rest).abs() > 1e-6,
                    "links {links}: {with_last} vs {at_rest}"
                );
            } else {
                assert_eq!(with_last, at_rest, "links {links}");
            }
        }
    }
}

/// Checks a derivative `g` of `f` at 0 against finite differences.
///
/// With ReLU the rollout is piecewise affine in `u`, so the cost is piecewise quadratic, and
/// the central difference and both one-sided three-point formulas are exact on a quadratic
/// piece: only rounding remains (about `10 ε |J| / h ≈ 2e-10 |J|` for `h = 1e-5`). A kink
/// can fall inside one stencil, but almost never inside the forward *and* the backward one,
/// so the coordinate passes when any of the three agrees to `1e-6 (1 + |g| + |J|)`: several
/// orders above rounding, and far below the O(1) error of any wrong term.
fn derivative_ok(mut f: impl FnMut(f64) -> f64, g: f64) -> bool {
    let h = 1e-5;
    let (f0, fp, fm, fp2, fm2) = (f(0.0), f(h), f(-h), f(2.0 * h), f(-2.0 * h));
    let central = (fp - fm) / (2.0 * h);
    let forward = (-3.0 * f0 + 4.0 * fp - fp2) / (2.0 * h);
    let backward = (3.0 * f0 - 4.0 * fm + fm2) / (2.0 * h);
    let tolerance = 1e-6 * (1.0 + g.abs() + f0.abs());
    [central, forward, backward]
        .iter()
        .any(|fd| (fd - g).abs() <= tolerance)
}

/// Checks `gradient[i]` against finite differences of `cost` along coordinate `i`.
fn gradient_coordinate_ok(
    problem: &mut NmpcProblem<MlpPredictor>,
    u: &[f64],
    i: usize,
    g: f64,
) -> bool {
    let mut v = u.to_vec();
    derivative_ok(
        |offset| {
            v[i] = u[i] + offset;
            problem.cost(&v).unwrap()
        },
        g,
    )
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 24,
        // A fixed seed: the same cases on every run, so a failure reproduces.
        rng_seed: proptest::test_runner::RngSeed::Fixed(1),
        ..ProptestConfig::default()
    })]

    /// Both input layouts in every case: with the previous torque, `∂J/∂u_k` also collects
    /// the path through step `k + 1`, and step 0 reads the non-zero `u_prev`.
    #[test]
    fn gradient_matches_finite_differences(
        links in 1usize..=2,
        horizon in 1usize..=15,
        seed in any::<u64>(),
        portable in any::<bool>(),
    ) {
        for previous_torque in [false, true] {
            let mut c = case_on(links, horizon, seed, portable, previous_torque);
            let u = c.u.clone();
            let mut gradient = vec![0.0; u.len()];
            let cost = c.problem.cost_and_gradient(&u, &mut gradient).unwrap();
            prop_assert_eq!(cost, c.problem.cost(&u).unwrap());
            for (i, &g) in gradient.iter().enumerate() {
                prop_assert!(
                    gradient_coordinate_ok(&mut c.problem, &u, i, g),
                    "previous torque {}: coordinate {} of {}: gradient {}",
                    previous_torque, i, u.len(), g
                );
            }
        }
    }
}

/// `g_nextᵀ f(x)` for the concatenated inputs `x = [z_prev, z_now, u_prev, u]`.
fn weighted_step(model: &mut MlpPredictor, x: &[f64], g_next: &[f64], tape: &mut MlpTape) -> f64 {
    let (n_z, n_u) = (model.n_z(), model.n_u());
    let (z_prev, rest) = x.split_at(n_z);
    let (z_now, rest) = rest.split_at(n_z);
    let (u_prev, u) = rest.split_at(n_u);
    let mut z_next = vec![0.0; n_z];
    model
        .step(z_prev, z_now, u_prev, u, &mut z_next, tape)
        .unwrap();
    z_next.iter().zip(g_next).map(|(a, b)| a * b).sum()
}

#[test]
fn step_vjp_matches_finite_differences_in_every_input() {
    // The problem's gradient never reads ∂f/∂u_prev at step 0 (u_prev is fixed), so check
    // the model's adjoint of each input, that one included, on its own.
    for (previous_torque, change) in [(false, false), (true, false), (true, true)] {
        for links in [1, 2] {
            let mut rng = ChaCha8Rng::seed_from_u64(11 + links as u64);
            let sizes = predictor_sizes_for(links, previous_torque);
            let n_z = *sizes.last().unwrap();
            let mlp = orthogonal_predictor(&sizes, &mut rng);
            let mut model = MlpPredictor::new(&mlp, &vec![U_MAX; links])
                .unwrap()
                .predicting_change(change);
            let torques = |rng: &mut ChaCha8Rng| -> Vec<f64> {
                (0..links)
                    .map(|_| rng.random_range(-U_MAX..U_MAX))
                    .collect()
            };
            // Inputs z_prev, z_now, u_prev, u, concatenated.
            let mut x = random_vector(2 * n_z, &mut rng);
            x.extend(torques(&mut rng));
            x.extend(torques(&mut rng));
            let g_next = random_vector(n_z, &mut rng);
            let mut tape = model.new_tape();
            weighted_step(&mut model, &x, &g_next, &mut tape);
            // Adds into non-zero accumulators.
            let mut g = vec![1.0; x.len()];
            {
                let (g_z, g_torques) = g.split_at_mut(2 * n_z);
                let (g_prev, g_now) = g_z.split_at_mut(n_z);
                let (g_u_prev, g_u) = g_torques.split_at_mut(links);
                model.step_vjp(&tape, &g_next, g_prev, g_now, g_u_prev, g_u);
            }
            for (i, g) in g.iter().enumerate() {
                let g = g - 1.0;
                if !previous_torque && (2 * n_z..2 * n_z + links).contains(&i) {
                    assert_eq!(g, 0.0, "input {i} is ignored by the paper's layout");
                }
                let mut v = x.clone();
                let mut scratch = model.new_tape();
                let ok = derivative_ok(
                    |offset| {
                        v[i] = x[i] + offset;
                        weighted_step(&mut model, &v, &g_next, &mut scratch)
                    },
                    g,
                );
                assert!(
                    ok,
                    "previous torque {previous_torque}, change {change}, {links} link(s): \
                     input {i}: {g}"
                );
            }
        }
    }
}

#[test]
fn portable_and_simd_kernels_agree() {
    for previous_torque in [false, true] {
        for links in [1, 2] {
            let mut fast = case_on(links, 15, 3, false, previous_torque);
            let mut plain = case_on(links, 15, 3, true, previous_torque);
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
}

#[test]
fn predictions_follow_the_rollout() {
    let mut c = case(1, 3, 7, false);
    let u = c.u.clone();
    c.problem.cost(&u).unwrap();
    assert_eq!(c.problem.predictions().len(), 3 * 2);
    assert!(c.problem.predictions().iter().all(|v| v.is_finite()));
}

#[test]
fn the_input_layout_is_read_off_the_predictor() {
    for links in [1, 2] {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let u_max = vec![U_MAX; links];
        for previous_torque in [false, true] {
            let mlp = orthogonal_predictor(&predictor_sizes_for(links, previous_torque), &mut rng);
            let model = MlpPredictor::new(&mlp, &u_max).unwrap();
            assert_eq!(model.uses_previous_torque(), previous_torque);
        }
        // Neither 2·n_z + n_u nor 2·n_z + 2·n_u inputs.
        let n_z = 2 * links;
        for n_in in [2 * n_z, 2 * n_z + 3 * links] {
            let mlp = orthogonal_predictor(&[n_in, 20, n_z], &mut rng);
            let message = MlpPredictor::new(&mlp, &u_max).unwrap_err().to_string();
            assert_eq!(
                message,
                format!(
                    "a predictor with {n_z} output feature(s) and {links} torque(s) needs {} \
                     inputs (z_prev, z_now, u) or {} (z_prev, z_now, u_prev, u), got {n_in}",
                    2 * n_z + links,
                    2 * n_z + 2 * links
                )
            );
        }
    }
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
    assert!(problem.set_features(&[0.0], &[0.0, 0.0], &[0.0]).is_err());
    assert!(problem
        .set_features(&[f64::NAN, 0.0], &[0.0, 0.0], &[0.0])
        .is_err());
    assert_eq!(
        problem
            .set_features(&[0.0, 0.0], &[0.0, 0.0], &[0.0, 0.0])
            .unwrap_err()
            .to_string(),
        "u_prev must have 1 value(s), got 2"
    );
    assert!(problem
        .set_features(&[0.0, 0.0], &[0.0, 0.0], &[f64::INFINITY])
        .is_err());
    assert!(problem.cost(&[0.0; 14]).is_err());
}

/// The feature-rate penalty adds `μ Σ_{k=1..K} ‖ẑ_k − ẑ_{k−1}‖²` over the predictions of the
/// same rollout (`ẑ_0 = z_0`), and its gradient still matches finite differences.
#[test]
fn the_rate_penalty_adds_the_steps_of_the_predictions_and_keeps_the_gradient_exact() {
    for previous_torque in [false, true] {
        for links in [1, 2] {
            let mut c = case(links, 12, 21 + links as u64, previous_torque);
            let u = c.u.clone();
            let plain = c.problem.cost(&u).unwrap();
            let n_z = c.z_now.len();
            let mut rows = c.z_now.clone();
            rows.extend_from_slice(c.problem.predictions());
            let steps: f64 = rows
                .chunks_exact(n_z)
                .zip(rows.chunks_exact(n_z).skip(1))
                .map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>())
                .sum();
            let mu = 0.7;
            let mut problem = c.problem.with_rate_weight(mu).unwrap();
            let with_rate = problem.cost(&u).unwrap();
            assert!(
                (with_rate - plain - mu * steps).abs() <= 1e-9 * with_rate.abs().max(1.0),
                "{with_rate} against {plain} + {mu}·{steps}"
            );
            let mut gradient = vec![0.0; u.len()];
            problem.cost_and_gradient(&u, &mut gradient).unwrap();
            for (i, &g) in gradient.iter().enumerate() {
                assert!(
                    gradient_coordinate_ok(&mut problem, &u, i, g),
                    "previous torque {previous_torque}, links {links}: coordinate {i}: {g}"
                );
            }
        }
    }
    let c = case(1, 3, 0, false);
    let err = c.problem.with_rate_weight(-1.0).err().unwrap().to_string();
    assert!(err.starts_with("rate_weight"), "{err}");
}

/// A reward head of random weights for `links` torques and `n_z` features, its goal scale
/// `goal_scale`.
fn random_reward_head(
    n_z: usize,
    links: usize,
    goal_scale: f64,
    rng: &mut ChaCha8Rng,
) -> p2t::ddm::RewardHead {
    let width = p2t::ddm::RewardHead::input(n_z, links).width();
    let net = orthogonal_predictor(&[width, 16, 16, 1], rng);
    let fit = p2t::ddm::RewardFit {
        rmse: 0.1,
        r2: 0.9,
        train_periods: 90,
        validation_periods: 10,
    };
    p2t::ddm::RewardHead::from_parts(net, n_z, links, -3.0, 2.0, goal_scale, fit).unwrap()
}

/// A case's problem with a reward head added (weight `w`, the goal kept where `with_goal`).
fn with_reward(
    c: Case,
    links: usize,
    seed: u64,
    w: f64,
    with_goal: bool,
) -> (Case, p2t::ddm::RewardHead) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let head = random_reward_head(c.z_ref.len(), links, 0.7, &mut rng);
    let problem = c.problem.clone().with_reward(&head, w, with_goal).unwrap();
    (Case { problem, ..c }, head)
}

#[test]
fn the_reward_term_is_minus_the_weighted_standardised_rewards_of_the_rollout() {
    for with_goal in [true, false] {
        for links in [1, 2] {
            let plain = case(links, 6, 3, true);
            let u = plain.u.clone();
            let goal_and_torques = naive_cost(&plain, links);
            let torques = plain.lambda * u.iter().map(|v| v * v).sum::<f64>();
            let (mut c, head) = with_reward(plain, links, 3, 1.5, with_goal);
            let fast = c.problem.cost(&u).unwrap();
            // The predictions of the evaluation just made, with z_0 in front.
            let mut features = vec![c.z_now.clone()];
            let n_z = c.z_ref.len();
            features.extend(c.problem.predictions().chunks(n_z).map(<[f64]>::to_vec));
            let rewards: f64 = (0..6)
                .map(|k| {
                    let z_k: Vec<f32> = features[k].iter().map(|&v| v as f32).collect();
                    let z_next: Vec<f32> = features[k + 1].iter().map(|&v| v as f32).collect();
                    let u_k: Vec<f32> = u[k * links..(k + 1) * links]
                        .iter()
                        .map(|&v| (v / U_MAX) as f32)
                        .collect();
                    (head.predict(&z_k, &z_next, &u_k) - head.mean()) / head.scale()
                })
                .sum();
            let goal = if with_goal {
                goal_and_torques - torques
            } else {
                0.0
            };
            let naive = goal + torques - 1.5 * head.goal_scale() * rewards;
            assert!(
                (fast - naive).abs() <= 1e-4 * naive.abs().max(1.0),
                "goal {with_goal}, links {links}: {fast} vs {naive}"
            );
        }
    }
}

#[test]
fn the_gradient_with_a_reward_term_matches_finite_differences() {
    for with_goal in [true, false] {
        for links in [1, 2] {
            for (horizon, seed) in [(1, 7), (4, 8), (9, 9)] {
                let (mut c, _) = with_reward(
                    case(links, horizon, seed, true),
                    links,
                    seed,
                    0.8,
                    with_goal,
                );
                let u = c.u.clone();
                let mut gradient = vec![0.0; u.len()];
                let cost = c.problem.cost_and_gradient(&u, &mut gradient).unwrap();
                assert_eq!(cost, c.problem.cost(&u).unwrap());
                for (i, &g) in gradient.iter().enumerate() {
                    assert!(
                        gradient_coordinate_ok(&mut c.problem, &u, i, g),
                        "goal {with_goal}, links {links}, horizon {horizon}: coordinate {i}: \
                         gradient {g}"
                    );
                }
            }
        }
    }
}
