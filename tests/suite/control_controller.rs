//! The NMPC controller: warm starts, the first start of an episode, resets, the last torques
//! fed back, ε-greedy, config.

use crate::control_support::{orthogonal_predictor, predictor_sizes_for, random_vector};
use p2t::control::{
    minimize_bounded, MlpPredictor, NmpcConfig, NmpcController, NmpcProblem, SimulatorModel,
    SolveStop, REAL_TIME_MAX_ITER,
};
use p2t::env::Preset;
use p2t::nn::Mlp;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const U_MAX: f64 = 6.0;

fn predictor(links: usize, seed: u64) -> (Mlp, usize) {
    predictor_for(links, seed, false)
}

/// A predictor of the paper's layout, or one that also takes the previous torque.
fn predictor_for(links: usize, seed: u64, previous_torque: bool) -> (Mlp, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sizes = predictor_sizes_for(links, previous_torque);
    (
        orthogonal_predictor(&sizes, &mut rng),
        sizes[sizes.len() - 1],
    )
}

fn greedy() -> NmpcConfig {
    NmpcConfig {
        epsilon: 0.0,
        ..NmpcConfig::default()
    }
}

#[test]
fn warm_start_needs_fewer_iterations_than_a_cold_start() {
    // After a solve, the next problem is the one one period later along the predicted path:
    // features (z_0, ẑ_1). The shifted plan is then nearly optimal; a cold start is not.
    // Iterations to convergence are compared, so the default cap is lifted.
    let uncapped = NmpcConfig {
        max_iter: 200,
        ..greedy()
    };
    let (mut warm_total, mut cold_total) = (0, 0);
    for seed in 0..4 {
        let (mlp, n_z) = predictor(1, seed);
        let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
        let z_ref = random_vector(n_z, &mut rng);
        let model = MlpPredictor::new(&mlp, &[U_MAX]).unwrap();
        let mut controller = NmpcController::new(model, &[U_MAX], &z_ref, &uncapped).unwrap();
        let (z_prev, z_now) = (random_vector(n_z, &mut rng), random_vector(n_z, &mut rng));
        controller.plan(&z_prev, &z_now, &mut rng).unwrap();
        let z_next = controller.problem().predictions()[..n_z].to_vec();
        let warm = controller.plan(&z_now, &z_next, &mut rng).unwrap();
        let warm_iterations = warm.solves[warm.best].iterations;

        let model = MlpPredictor::new(&mlp, &[U_MAX]).unwrap();
        let mut cold = NmpcProblem::new(model, 15, 0.01, &[U_MAX], &z_ref).unwrap();
        // `plan` does not apply its torques, so the controller's last torques stayed zero.
        cold.set_features(&z_now, &z_next, &[0.0]).unwrap();
        let (lower, upper) = cold.bounds();
        let settings = uncapped.solver_settings();
        let cold = minimize_bounded(&mut cold, &[0.0; 15], &lower, &upper, &settings).unwrap();
        assert!(
            cold.report.stop.converged(),
            "seed {seed}: {:?}",
            cold.report
        );
        assert!(
            warm_iterations < cold.report.iterations,
            "seed {seed}: warm {warm_iterations}, cold {}",
            cold.report.iterations
        );
        warm_total += warm_iterations;
        cold_total += cold.report.iterations;
    }
    assert!(
        2 * warm_total <= cold_total,
        "warm {warm_total}, cold {cold_total}"
    );
}

#[test]
fn the_first_solve_at_rest_leaves_the_stationary_zero_sequence() {
    // The oracle on the pendulum without gravity is symmetric about "down": at rest the
    // gradient at u = 0 is zero (design §8), so only a non-zero start can move.
    let config = Preset::Pendulum.env_config();
    let model = SimulatorModel::new(&config, 0.3).unwrap();
    let rest = model.features(&[0.0, 0.0]);
    let z_ref = model.target_features();
    let mut problem = NmpcProblem::new(model, 15, 0.01, &[U_MAX], &z_ref).unwrap();
    problem.set_features(&rest, &rest, &[0.0]).unwrap();
    let mut gradient = vec![1.0; 15];
    let zero_cost = problem
        .cost_and_gradient(&[0.0; 15], &mut gradient)
        .unwrap();
    // Zero up to the rounding of the finite differences through the simulator.
    assert!(gradient.iter().all(|&g| g.abs() < 1e-12), "{gradient:?}");
    let (lower, upper) = problem.bounds();
    let settings = greedy().solver_settings();
    let stuck = minimize_bounded(&mut problem, &[0.0; 15], &lower, &upper, &settings).unwrap();
    assert_eq!(stuck.report.iterations, 0);
    assert_eq!(stuck.x, vec![0.0; 15]);

    let model = SimulatorModel::new(&config, 0.3).unwrap();
    let mut controller = NmpcController::new(model, &[U_MAX], &z_ref, &greedy()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let plan = controller.plan(&rest, &rest, &mut rng).unwrap();
    assert!(plan.solves[plan.best].cost < zero_cost - 1.0);
    assert!(plan.torques[0].abs() > 1.0);
}

fn f32s(v: Vec<f64>) -> Vec<f32> {
    v.into_iter().map(|x| x as f32).collect()
}

#[test]
fn reset_makes_the_next_step_like_a_fresh_episode() {
    // With the previous torque as an input, this also needs the last torques forgotten.
    for previous_torque in [false, true] {
        reset_is_a_fresh_episode(previous_torque);
    }
}

fn reset_is_a_fresh_episode(previous_torque: bool) {
    let (mlp, n_z) = predictor_for(2, 3, previous_torque);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let z_ref: Vec<f32> = random_vector(n_z, &mut rng)
        .iter()
        .map(|&v| v as f32)
        .collect();
    let z: Vec<Vec<f32>> = (0..3)
        .map(|_| {
            random_vector(n_z, &mut rng)
                .iter()
                .map(|&v| v as f32)
                .collect()
        })
        .collect();
    let config = greedy();
    let u_max = [U_MAX, U_MAX];
    let mut used = NmpcController::from_predictor(&mlp, &u_max, z_ref.clone(), &config).unwrap();
    let mut fresh = NmpcController::from_predictor(&mlp, &u_max, z_ref, &config).unwrap();
    let mut rng_used = ChaCha8Rng::seed_from_u64(1);
    used.act(&z[0], &z[1], &mut rng_used).unwrap();
    assert_ne!(used.last_torques(), &[0.0, 0.0]);
    used.reset();
    assert_eq!(used.last_torques(), &[0.0, 0.0]);
    let after_reset = used
        .act(&z[1], &z[2], &mut ChaCha8Rng::seed_from_u64(2))
        .unwrap();
    let first = fresh
        .act(&z[1], &z[2], &mut ChaCha8Rng::seed_from_u64(2))
        .unwrap();
    assert_eq!(after_reset.torques, first.torques);
    assert_eq!(
        after_reset.solve.map(|s| s.cost),
        first.solve.map(|s| s.cost)
    );
}

#[test]
fn the_controller_feeds_back_the_torques_it_returned() {
    for previous_torque in [false, true] {
        for links in [1, 2] {
            let (mlp, n_z) = predictor_for(links, 8, previous_torque);
            let mut rng = ChaCha8Rng::seed_from_u64(8);
            let z_ref = f32s(random_vector(n_z, &mut rng));
            let z: Vec<Vec<f32>> = (0..13)
                .map(|_| f32s(random_vector(n_z, &mut rng)))
                .collect();
            let u_max = vec![U_MAX; links];
            let config = NmpcConfig {
                epsilon: 0.5,
                ..NmpcConfig::default()
            };
            let mut c = NmpcController::from_predictor(&mlp, &u_max, z_ref, &config).unwrap();
            let zero = vec![0.0; links];
            assert_eq!(c.last_torques(), &zero[..]);
            let (mut planned, mut random) = (0, 0);
            let mut returned = zero.clone();
            for t in 0..12 {
                let action = c.act(&z[t], &z[t + 1], &mut rng).unwrap();
                if action.random {
                    random += 1;
                } else {
                    // This solve started from the torques the step before returned.
                    assert_eq!(c.problem().u_prev(), &returned[..], "step {t}");
                    planned += 1;
                }
                returned = action.torques;
                assert_eq!(c.last_torques(), &returned[..], "step {t}");
            }
            assert!(
                planned > 0 && random > 0,
                "{planned} planned, {random} random"
            );
            assert_ne!(returned, zero);

            // A fresh episode starts from rest.
            c.reset();
            assert_eq!(c.last_torques(), &zero[..]);
            c.set_epsilon(0.0).unwrap();
            c.act(&z[0], &z[1], &mut rng).unwrap();
            assert_eq!(c.problem().u_prev(), &zero[..]);

            // The next plan is solved from the last returned torques: its cost is the cost of
            // its torques in a problem given them by hand.
            let applied = c.act(&z[1], &z[2], &mut rng).unwrap().torques;
            let plan = c.plan(&z_wide(&z[2]), &z_wide(&z[3]), &mut rng).unwrap();
            assert_eq!(c.problem().u_prev(), &applied[..]);
            let z_ref = c.problem().z_ref().to_vec();
            let model = MlpPredictor::new(&mlp, &u_max).unwrap();
            let mut by_hand = NmpcProblem::new(model, 15, 0.01, &u_max, &z_ref).unwrap();
            by_hand
                .set_features(&z_wide(&z[2]), &z_wide(&z[3]), &applied)
                .unwrap();
            let with_applied = by_hand.cost(&plan.torques).unwrap();
            let solved = plan.solves[plan.best].cost;
            assert!((with_applied - solved).abs() <= 1e-12 * solved.abs().max(1.0));
            // And they matter exactly when the predictor takes them.
            by_hand
                .set_features(&z_wide(&z[2]), &z_wide(&z[3]), &zero)
                .unwrap();
            let at_rest = by_hand.cost(&plan.torques).unwrap();
            assert_eq!(at_rest == with_applied, !previous_torque);
        }
    }
}

fn z_wide(z: &[f32]) -> Vec<f64> {
    z.iter().map(|&v| f64::from(v)).collect()
}

#[test]
fn epsilon_greedy_draws_random_torques_at_rate_epsilon() {
    let (mlp, n_z) = predictor(1, 4);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let z_ref: Vec<f32> = random_vector(n_z, &mut rng)
        .iter()
        .map(|&v| v as f32)
        .collect();
    let z: Vec<f32> = random_vector(n_z, &mut rng)
        .iter()
        .map(|&v| v as f32)
        .collect();
    let run = |epsilon: f64, seed: u64| {
        let config = NmpcConfig {
            epsilon,
            ..NmpcConfig::default()
        };
        let mut c = NmpcController::from_predictor(&mlp, &[U_MAX], z_ref.clone(), &config).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..400)
            .map(|_| c.act(&z, &z, &mut rng).unwrap())
            .collect::<Vec<_>>()
    };
    let actions = run(0.2, 7);
    let random = actions.iter().filter(|a| a.random).count();
    // Binomial(400, 0.2): mean 80, standard deviation 8; ±4σ.
    assert!(
        (48..=112).contains(&random),
        "{random} random actions of 400"
    );
    for a in &actions {
        assert!(a.torques.iter().all(|u| u.abs() <= U_MAX));
        assert_eq!(a.random, a.solve.is_none());
    }
    assert!(run(0.0, 7).iter().all(|a| !a.random));
    assert!(run(1.0, 7).iter().all(|a| a.random));
    // Same seed, same actions (all but the timings).
    let key = |a: &p2t::control::Action| (a.torques.clone(), a.random, a.solve.map(|s| s.cost));
    let again = run(0.2, 7);
    assert!(actions.iter().zip(&again).all(|(a, b)| key(a) == key(b)));
}

#[test]
fn multi_start_is_never_worse_than_a_single_start() {
    let (mlp, n_z) = predictor(1, 6);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let z_ref = random_vector(n_z, &mut rng);
    let (z_prev, z_now) = (random_vector(n_z, &mut rng), random_vector(n_z, &mut rng));
    let plan_with = |multi_start: bool| {
        let config = NmpcConfig {
            multi_start,
            ..greedy()
        };
        let model = MlpPredictor::new(&mlp, &[U_MAX]).unwrap();
        let mut c = NmpcController::new(model, &[U_MAX], &z_ref, &config).unwrap();
        c.plan(&z_prev, &z_now, &mut ChaCha8Rng::seed_from_u64(0))
            .unwrap()
    };
    let (single, multi) = (plan_with(false), plan_with(true));
    assert_eq!(multi.solves.len(), 3);
    assert!(multi.solves[multi.best].cost <= single.solves[single.best].cost);
    assert!(multi
        .solves
        .iter()
        .all(|s| s.cost >= multi.solves[multi.best].cost));
}

#[test]
fn config_defaults_validation_and_serde() {
    let config = NmpcConfig::default();
    assert_eq!(
        (config.horizon, config.lambda, config.epsilon),
        (15, 0.01, 0.2)
    );
    config.validate().unwrap();
    let zero = NmpcConfig {
        horizon: 0,
        ..config.clone()
    };
    assert_eq!(
        zero.validate().unwrap_err().to_string(),
        "horizon must be at least 1, got 0"
    );
    let bad_eps = NmpcConfig {
        epsilon: 1.5,
        ..config.clone()
    };
    assert_eq!(
        bad_eps.validate().unwrap_err().to_string(),
        "epsilon must be between 0 and 1, got 1.5"
    );
    let nan_lambda = NmpcConfig {
        lambda: f64::NAN,
        ..config.clone()
    };
    assert!(nan_lambda
        .validate()
        .unwrap_err()
        .to_string()
        .starts_with("lambda"));
    let (mlp, n_z) = predictor(1, 0);
    assert!(NmpcController::from_predictor(&mlp, &[U_MAX], vec![0.0; n_z], &zero).is_err());

    let text = toml::to_string(&config).unwrap();
    assert_eq!(toml::from_str::<NmpcConfig>(&text).unwrap(), config);
    assert_eq!(toml::from_str::<NmpcConfig>("").unwrap(), config);
    let partial: NmpcConfig = toml::from_str("horizon = 20\nmulti_start = true").unwrap();
    assert_eq!((partial.horizon, partial.multi_start), (20, true));
    assert!(toml::from_str::<NmpcConfig>("horizn = 20").is_err());
}

#[test]
fn the_default_cap_bounds_every_solve_and_reports_it() {
    let mut longest_uncapped = 0;
    for seed in 0..4 {
        let (mlp, n_z) = predictor(1, seed);
        let mut rng = ChaCha8Rng::seed_from_u64(200 + seed);
        let z_ref = random_vector(n_z, &mut rng);
        let (z_prev, z_now) = (random_vector(n_z, &mut rng), random_vector(n_z, &mut rng));
        let solve = |config: &NmpcConfig| {
            let model = MlpPredictor::new(&mlp, &[U_MAX]).unwrap();
            let mut controller = NmpcController::new(model, &[U_MAX], &z_ref, config).unwrap();
            let plan = controller
                .plan(&z_prev, &z_now, &mut ChaCha8Rng::seed_from_u64(seed))
                .unwrap();
            plan.solves[plan.best]
        };
        let capped = solve(&greedy());
        assert!(capped.iterations <= REAL_TIME_MAX_ITER, "{capped:?}");
        let uncapped = solve(&NmpcConfig {
            max_iter: 500,
            ..greedy()
        });
        if uncapped.iterations > REAL_TIME_MAX_ITER {
            assert_eq!(capped.stop, SolveStop::IterationCap, "{capped:?}");
            assert!(
                capped.cost >= uncapped.cost - 1e-9,
                "{capped:?} {uncapped:?}"
            );
        }
        longest_uncapped = longest_uncapped.max(uncapped.iterations);
    }
    assert!(
        longest_uncapped > REAL_TIME_MAX_ITER,
        "no cold solve needed more than the cap ({longest_uncapped}): the test shows nothing"
    );
}
