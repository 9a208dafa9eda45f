//! The NMPC hot path (design §6, §9): one cost+gradient evaluation and one warm-started solve
//! at a control step, K = 15, for predictors of the paper's sizes with orthogonal-ish random
//! weights. Targets (single link): evaluation < 30 µs, solve < 1 ms median on one core.
//!
//! "A control step" is taken from a closed loop whose next features are `(z_0, ẑ_1 + e)`: the
//! model's own prediction plus a model error `e`. With `e = 0` the shifted warm start is as
//! good as it gets; with `e` uniform in ±0.05 (a few per cent of the feature scale) it is
//! not, and the solve takes more iterations. The iteration counts are printed alongside.
//!
//! The evaluation is timed for both input layouts: the paper's `[z_prev, z_now, u]` and the
//! one with the previous torque, `[z_prev, z_now, u_prev, u]`.
//!
//! Random predictors are smooth in a way trained ones are not, so the last group times the
//! decisions of a closed loop with a predictor *trained on real frames* (random-torque data of
//! the preset, the learning loop's architecture, loss and training): the landscape `p2t learn`
//! meets, at the default iteration cap and at 100.

#[path = "../tests/suite/control_support.rs"]
mod control_support;

use std::time::{Duration, Instant};

use control_support::{orthogonal_predictor, predictor_sizes_for, random_vector};
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use p2t::control::{
    minimize_bounded, MlpPredictor, NmpcConfig, NmpcController, NmpcProblem, Objective,
    SolverSettings,
};
use p2t::data::{collect_random, Dataset};
use p2t::ddm::{train_fresh, Ddm, TrainConfig};
use p2t::env::{Env, Preset};
use p2t::learn::{controlled_episode, score_episodes};
use p2t::pca::Pca;
use p2t::settings::LearnConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const U_MAX: f64 = 6.0;
const HORIZON: usize = 15;

struct Setup {
    problem: NmpcProblem<MlpPredictor>,
    /// A warm start: the previous step's plan shifted by one period.
    warm_start: Vec<f64>,
    u: Vec<f64>,
}

fn setup(links: usize, model_error: f64, previous_torque: bool) -> Setup {
    let mut rng = ChaCha8Rng::seed_from_u64(links as u64);
    let sizes = predictor_sizes_for(links, previous_torque);
    let n_z = sizes[sizes.len() - 1];
    let mlp = orthogonal_predictor(&sizes, &mut rng);
    let u_max = vec![U_MAX; links];
    let z_ref = random_vector(n_z, &mut rng);
    let config = NmpcConfig {
        epsilon: 0.0,
        ..NmpcConfig::default()
    };
    let model = MlpPredictor::new(&mlp, &u_max).expect("predictor");
    let mut controller = NmpcController::new(model, &u_max, &z_ref, &config).expect("controller");
    let (mut z_prev, mut z_now) = (random_vector(n_z, &mut rng), random_vector(n_z, &mut rng));
    let mut iterations = Vec::new();
    let mut plan = Vec::new();
    for _ in 0..30 {
        // `plan` solves from the controller's last torques, zero here (`act` would update
        // them): fine for features to benchmark on.
        let p = controller.plan(&z_prev, &z_now, &mut rng).expect("plan");
        iterations.push(p.solves[p.best].iterations);
        plan = p.torques;
        let z_next: Vec<f64> = controller.problem().predictions()[..n_z]
            .iter()
            .map(|z| z + model_error * rng.random_range(-1.0..=1.0))
            .collect();
        z_prev = std::mem::replace(&mut z_now, z_next);
    }
    let warm_iterations = &mut iterations[1..];
    warm_iterations.sort_unstable();
    eprintln!(
        "{links} link(s), model error ±{model_error}: iterations of the 29 warm-started \
         solves of a closed loop: median {}, range {}–{}",
        warm_iterations[warm_iterations.len() / 2],
        warm_iterations[0],
        warm_iterations[warm_iterations.len() - 1]
    );
    let mut warm_start = plan[links..].to_vec();
    warm_start.extend_from_slice(&plan[plan.len() - links..]);
    let model = MlpPredictor::new(&mlp, &u_max).expect("predictor");
    let mut problem = NmpcProblem::new(model, HORIZON, 0.01, &u_max, &z_ref).expect("problem");
    problem
        .set_features(&z_prev, &z_now, &plan[..links])
        .expect("features");
    let u = (0..HORIZON * links)
        .map(|_| rng.random_range(-U_MAX..U_MAX))
        .collect();
    Setup {
        problem,
        warm_start,
        u,
    }
}

fn nmpc(c: &mut Criterion) {
    for links in [1, 2] {
        for previous_torque in [false, true] {
            let Setup { mut problem, u, .. } = setup(links, 0.0, previous_torque);
            let mut gradient = vec![0.0; u.len()];
            let layout = if previous_torque {
                ", previous torque"
            } else {
                ""
            };
            c.bench_function(
                &format!("cost+gradient, {links} link(s), K=15{layout}"),
                |b| {
                    b.iter(|| {
                        black_box(
                            problem
                                .cost_and_gradient(black_box(&u), &mut gradient)
                                .expect("evaluation"),
                        )
                    })
                },
            );
        }
        for model_error in [0.0, 0.05] {
            warm_solve(c, links, model_error);
        }
    }
    solver_overhead(c);
}

fn warm_solve(c: &mut Criterion, links: usize, model_error: f64) {
    {
        let Setup {
            mut problem,
            warm_start,
            ..
        } = setup(links, model_error, false);
        let (lower, upper) = problem.bounds();
        let settings = NmpcConfig::default().solver_settings();
        let once =
            minimize_bounded(&mut problem, &warm_start, &lower, &upper, &settings).expect("solve");
        eprintln!(
            "{links} link(s), model error ±{model_error}: the benchmarked solve: {:?}",
            once.report
        );
        let name = format!("warm-started solve, {links} link(s), K=15, model error ±{model_error}");
        c.bench_function(&name, |b| {
            b.iter(|| {
                minimize_bounded(
                    &mut problem,
                    black_box(&warm_start),
                    &lower,
                    &upper,
                    &settings,
                )
                .expect("solve")
            })
        });
    }
}

/// basin's cost per solve beyond the evaluations: a 15-variable quadratic whose evaluations
/// cost nanoseconds, solved to the same tolerances.
fn solver_overhead(c: &mut Criterion) {
    struct Bowl;
    impl Objective for Bowl {
        fn dim(&self) -> usize {
            HORIZON
        }
        fn cost(&mut self, x: &[f64]) -> p2t::Result<f64> {
            Ok(x.iter()
                .enumerate()
                .map(|(i, v)| (i + 1) as f64 * (v - 0.5).powi(2))
                .sum())
        }
        fn cost_and_gradient(&mut self, x: &[f64], g: &mut [f64]) -> p2t::Result<f64> {
            for (i, (g, v)) in g.iter_mut().zip(x).enumerate() {
                *g = 2.0 * (i + 1) as f64 * (v - 0.5);
            }
            self.cost(x)
        }
    }
    let (lower, upper) = (vec![-U_MAX; HORIZON], vec![U_MAX; HORIZON]);
    let settings = SolverSettings::default();
    let once =
        minimize_bounded(&mut Bowl, &[0.0; HORIZON], &lower, &upper, &settings).expect("solve");
    eprintln!("overhead solve: {:?}", once.report);
    c.bench_function("solver overhead, 15-variable quadratic", |b| {
        b.iter(|| {
            minimize_bounded(
                &mut Bowl,
                black_box(&[0.0; HORIZON]),
                &lower,
                &upper,
                &settings,
            )
            .expect("solve")
        })
    });
}

/// A DDM of `preset`'s learning configuration trained on `episodes` random episodes: as a
/// learning run trains it (best of the initialisation candidates, up to `max_steps` Adam
/// steps, early stopping), and the system it was trained on.
fn trained_model(preset: Preset, episodes: usize, max_steps: usize) -> (Ddm, Box<dyn Env>) {
    let config = LearnConfig::for_preset(preset);
    let mut env = p2t::env::make(&config.system).expect("env");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut start = ChaCha8Rng::seed_from_u64(2);
    let mut data = Dataset::for_env(env.as_ref(), 1).expect("dataset");
    let episodes = collect_random(
        env.as_mut(),
        episodes,
        config.episode_steps,
        &mut rng,
        &mut start,
    )
    .expect("random episodes");
    data.extend(episodes).expect("dataset");
    let pca = Pca::fit(data.frames(), data.frame_len(), config.ddm.pca_dim).expect("pca");
    let mut ddm = Ddm::new(&config.ddm, pca, &config.system, &mut rng).expect("ddm");
    let train_config = TrainConfig {
        max_steps,
        ..config.train.clone()
    };
    train_fresh(&mut ddm, &data, &train_config, &mut rng, |_| Ok(())).expect("training");
    (ddm, env)
}

/// Decisions of a greedy closed loop from rest on the trained model, at the default
/// iteration cap and at 100 (scipy's `maxiter` is 15 000: in effect none). Prints the medians
/// over one 100-step episode and times the solve of each decision of a continuing loop.
fn closed_loop(c: &mut Criterion) {
    // One link: 1 010 random frames and the learning loop's full training (about 15 s), a
    // model that swings the rod up. Two links: the same frames and a 3 000-step cap (about
    // 30 s), a model of a first trial, which does not yet succeed.
    for (preset, max_steps) in [(Preset::Pendulum, 10_000), (Preset::DoublePendulum, 3_000)] {
        let (ddm, mut env) = trained_model(preset, 10, max_steps);
        let target = env.target_frame().expect("a preset has a goal frame");
        for max_iter in [NmpcConfig::default().max_iter, 100] {
            let config = NmpcConfig {
                epsilon: 0.0,
                max_iter,
                ..NmpcConfig::default()
            };
            let mut controller =
                NmpcController::from_ddm(&ddm, Some(&target), &config).expect("controller");
            let mut rng = ChaCha8Rng::seed_from_u64(0);
            let episode = controlled_episode(
                env.as_mut(),
                &ddm,
                &mut controller,
                100,
                &mut rng,
                &mut ChaCha8Rng::seed_from_u64(0),
                |_| Ok(()),
            )
            .expect("episode");
            let (iterations, evaluations) = episode.solver_effort_median();
            let measure = &env.spec().measure;
            let score =
                score_episodes(&[&episode.episode], measure, env.n_links(), 10).expect("score");
            eprintln!(
                "{preset}, trained predictor, max_iter {max_iter}: median decision {:.3} ms, \
                 {iterations} iterations, {evaluations} evaluations; final error {:.2}°",
                episode.control_ms_median(),
                score.score
            );
            let name =
                format!("closed-loop decision, {preset}, trained predictor, max_iter {max_iter}");
            let rest = vec![0.0; env.state_dim()];
            let mut step = 0usize;
            let mut z_prev: Option<Vec<f32>> = None;
            c.bench_function(&name, |b| {
                b.iter_custom(|iters| {
                    let mut solving = Duration::ZERO;
                    for _ in 0..iters {
                        if step.is_multiple_of(100) {
                            env.set_state(&rest).expect("reset");
                            controller.reset();
                            z_prev = None;
                        }
                        let z_now = ddm.encode(&env.render());
                        let previous = z_prev.take().unwrap_or_else(|| z_now.clone());
                        let started = Instant::now();
                        let action = controller.act(&previous, &z_now, &mut rng).expect("act");
                        solving += started.elapsed();
                        env.step(&action.torques).expect("step");
                        z_prev = Some(z_now);
                        step += 1;
                    }
                    solving
                })
            });
        }
    }
}

criterion_group!(benches, nmpc, closed_loop);
criterion_main!(benches);
