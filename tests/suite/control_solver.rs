//! L-BFGS-B through our wrapper: feasibility, monotone descent, the known optimum of a convex
//! quadratic, and the reasons it reports.

use crate::control_support::{orthogonal_predictor, predictor_sizes, random_vector};
use p2t::control::{
    minimize_bounded, MlpPredictor, NmpcProblem, Objective, SolveStop, SolverSettings,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `½ Σ a_i (x_i − c_i)²`, every evaluated point recorded.
struct Quadratic {
    a: Vec<f64>,
    c: Vec<f64>,
    evaluated: Vec<Vec<f64>>,
}

impl Objective for Quadratic {
    fn dim(&self) -> usize {
        self.a.len()
    }

    fn cost(&mut self, x: &[f64]) -> p2t::Result<f64> {
        self.evaluated.push(x.to_vec());
        Ok(x.iter()
            .zip(&self.a)
            .zip(&self.c)
            .map(|((x, a), c)| 0.5 * a * (x - c).powi(2))
            .sum())
    }

    fn cost_and_gradient(&mut self, x: &[f64], gradient: &mut [f64]) -> p2t::Result<f64> {
        for (i, g) in gradient.iter_mut().enumerate() {
            *g = self.a[i] * (x[i] - self.c[i]);
        }
        self.cost(x)
    }
}

#[test]
fn convex_quadratic_reaches_the_clamped_optimum() {
    // Unconstrained minimum c; half of it lies outside the box [-1, 1]^8, so the constrained
    // optimum is c clamped to the box.
    let n = 8;
    let mut q = Quadratic {
        a: (1..=n).map(|i| i as f64).collect(),
        c: vec![0.5, -3.0, 0.25, 2.0, -0.75, 1.5, 0.0, -1.25],
        evaluated: Vec::new(),
    };
    let (lower, upper) = (vec![-1.0; n], vec![1.0; n]);
    // Only the gradient test: the default relative cost-reduction test stops at ~1e-6 here.
    let settings = SolverSettings {
        gradient_tolerance: 1e-10,
        cost_tolerance: 0.0,
        ..SolverSettings::default()
    };
    let solution = minimize_bounded(&mut q, &[0.9; 8], &lower, &upper, &settings).unwrap();
    for (x, c) in solution.x.iter().zip(&q.c) {
        assert!((x - c.clamp(-1.0, 1.0)).abs() < 1e-8, "{x} vs {c}");
    }
    assert_eq!(
        solution.report.stop,
        SolveStop::Gradient,
        "{:?}",
        solution.report
    );
    assert!(solution.report.cost < solution.report.initial_cost);
    assert_eq!(solution.report.evaluations, q.evaluated.len());
}

#[test]
fn starts_at_a_stationary_point_stop_at_once() {
    let mut q = Quadratic {
        a: vec![1.0; 3],
        c: vec![0.0; 3],
        evaluated: Vec::new(),
    };
    let s = minimize_bounded(
        &mut q,
        &[0.0; 3],
        &[-1.0; 3],
        &[1.0; 3],
        &SolverSettings::default(),
    )
    .unwrap();
    assert_eq!(s.report.stop, SolveStop::Gradient);
    assert_eq!(s.report.iterations, 0);
}

fn nmpc_problem(links: usize, seed: u64) -> NmpcProblem<MlpPredictor> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sizes = predictor_sizes(links);
    let n_z = sizes[sizes.len() - 1];
    let mlp = orthogonal_predictor(&sizes, &mut rng);
    let u_max = vec![6.0; links];
    let model = MlpPredictor::new(&mlp, &u_max).unwrap();
    let mut problem =
        NmpcProblem::new(model, 15, 0.01, &u_max, &random_vector(n_z, &mut rng)).unwrap();
    problem
        .set_features(
            &random_vector(n_z, &mut rng),
            &random_vector(n_z, &mut rng),
            &vec![0.0; links],
        )
        .unwrap();
    problem
}

/// Records every point the solver evaluates.
struct Recording<'a, O> {
    inner: &'a mut O,
    points: Vec<Vec<f64>>,
}

impl<O: Objective> Objective for Recording<'_, O> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn cost(&mut self, x: &[f64]) -> p2t::Result<f64> {
        self.points.push(x.to_vec());
        self.inner.cost(x)
    }
    fn cost_and_gradient(&mut self, x: &[f64], g: &mut [f64]) -> p2t::Result<f64> {
        self.points.push(x.to_vec());
        self.inner.cost_and_gradient(x, g)
    }
}

#[test]
fn nmpc_solves_stay_in_bounds_and_descend_monotonically() {
    for links in [1, 2] {
        let mut problem = nmpc_problem(links, 11);
        let (lower, upper) = problem.bounds();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let x0: Vec<f64> = (0..problem.dim())
            .map(|_| rng.random_range(-6.0..6.0))
            .collect();
        // The solver is deterministic, so a run capped at k iterations is a prefix of one
        // capped at k + 1: the cost after k iterations must not rise with k.
        let mut previous = f64::INFINITY;
        for cap in 1..=12 {
            let settings = SolverSettings {
                max_iter: cap,
                ..SolverSettings::default()
            };
            let mut recording = Recording {
                inner: &mut problem,
                points: Vec::new(),
            };
            let s = minimize_bounded(&mut recording, &x0, &lower, &upper, &settings).unwrap();
            for p in recording.points.iter().chain([&s.x]) {
                assert!(
                    p.iter().all(|v| (-6.0..=6.0).contains(v)),
                    "left the bounds: {p:?}"
                );
            }
            assert!(
                s.report.cost <= previous,
                "cap {cap}: {} > {previous}",
                s.report.cost
            );
            assert!(s.report.cost <= s.report.initial_cost);
            assert!(s.report.iterations <= cap);
            if s.report.iterations == cap && !s.report.stop.converged() {
                assert_eq!(s.report.stop, SolveStop::IterationCap);
            }
            previous = s.report.cost;
        }
    }
}

#[test]
fn bad_settings_are_named() {
    let mut q = Quadratic {
        a: vec![1.0],
        c: vec![0.0],
        evaluated: Vec::new(),
    };
    let zero_iter = SolverSettings {
        max_iter: 0,
        ..SolverSettings::default()
    };
    let e = minimize_bounded(&mut q, &[0.0], &[-1.0], &[1.0], &zero_iter).unwrap_err();
    assert_eq!(e.to_string(), "max_iter must be at least 1, got 0");
    let e =
        minimize_bounded(&mut q, &[0.0], &[1.0], &[-1.0], &SolverSettings::default()).unwrap_err();
    assert!(e.to_string().contains("exceeds"), "{e}");
    assert!(minimize_bounded(
        &mut q,
        &[0.0, 1.0],
        &[-1.0],
        &[1.0],
        &SolverSettings::default()
    )
    .is_err());
}
