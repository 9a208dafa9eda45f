//! The NMPC hot path (DESIGN §6, §9): one cost+gradient evaluation and one warm-started solve
//! at a control step, K = 15, for predictors of the paper's sizes with orthogonal-ish random
//! weights. Targets (single link): evaluation < 30 µs, solve < 1 ms median on one core.

#[path = "../tests/control_support/mod.rs"]
mod control_support;

use control_support::{orthogonal_predictor, predictor_sizes, random_vector};
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use p2t::control::{MlpPredictor, NmpcProblem};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const U_MAX: f64 = 6.0;
const HORIZON: usize = 15;

fn evaluation(c: &mut Criterion) {
    for links in [1, 2] {
        let mut rng = ChaCha8Rng::seed_from_u64(links as u64);
        let sizes = predictor_sizes(links);
        let n_z = *sizes.last().unwrap_or(&1);
        let mlp = orthogonal_predictor(&sizes, &mut rng);
        let u_max = vec![U_MAX; links];
        let model = MlpPredictor::new(&mlp, &u_max).expect("predictor");
        let mut problem =
            NmpcProblem::new(model, HORIZON, 0.01, &u_max, &random_vector(n_z, &mut rng))
                .expect("problem");
        problem
            .set_features(&random_vector(n_z, &mut rng), &random_vector(n_z, &mut rng))
            .expect("features");
        let u: Vec<f64> = (0..HORIZON * links)
            .map(|_| rng.random_range(-U_MAX..U_MAX))
            .collect();
        let mut gradient = vec![0.0; u.len()];
        c.bench_function(&format!("cost+gradient, {links} link(s), K=15"), |b| {
            b.iter(|| {
                black_box(
                    problem
                        .cost_and_gradient(black_box(&u), &mut gradient)
                        .expect("evaluation"),
                )
            })
        });
    }
}

criterion_group!(benches, evaluation);
criterion_main!(benches);
