//! PCA invariants (§4): orthonormal components, descending variances, reconstruction error
//! non-increasing in k, exact inversion at full rank.

use p2t::env::{Preset, Renderer};
use p2t::pca::Pca;
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;

/// `n` rows of `d` values, correlated so that the spectrum is not flat.
fn data(n: usize, d: usize, seed: u64) -> Vec<f32> {
    (0..n * d)
        .map(|i| {
            let (r, c) = ((i / d) as f64, (i % d) as f64);
            let s = seed as f64;
            ((r * 0.37 + c * 0.11 + s).sin() * (1.0 + c * 0.2) + (r * c * 0.013 + s).cos()) as f32
        })
        .collect()
}

fn reconstruction_error(pca: &Pca, x: &[f32]) -> f64 {
    let back = pca.inverse_batch(&pca.transform_batch(x));
    back.iter()
        .zip(x)
        .map(|(a, b)| (*a as f64 - *b as f64).powi(2))
        .sum()
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 24,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
            "proptest-regressions/pca.txt"
        ))),
        // A fixed seed: the same cases on every run, so a failure reproduces.
        rng_seed: proptest::test_runner::RngSeed::Fixed(1),
        ..ProptestConfig::default()
    })]

    #[test]
    fn components_are_orthonormal_and_variances_descend(
        n in 3usize..40, d in 2usize..30, seed in 0u64..1000, wide in any::<bool>()
    ) {
        // Both code paths: covariance (n ≥ d) and Gram (n < d).
        let (n, d) = if wide { (n.min(d), d.max(n)) } else { (n.max(d), d.min(n)) };
        let k = n.min(d).min(6);
        let x = data(n, d, seed);
        let pca = Pca::fit(&x, d, k).unwrap();
        let c = pca.components();
        for a in 0..k {
            for b in 0..k {
                let dot: f64 = (0..d).map(|j| c[a * d + j] as f64 * c[b * d + j] as f64).sum();
                let want = if a == b { 1.0 } else { 0.0 };
                // Components of (numerically) zero variance may be any unit vector; only the
                // meaningful ones must be orthonormal.
                if pca.explained_variance()[a.max(b)] > 1e-6 {
                    prop_assert!((dot - want).abs() < 1e-4, "<c{a}, c{b}> = {dot}");
                }
            }
        }
        let v = pca.explained_variance();
        prop_assert!(v.windows(2).all(|w| w[0] >= w[1] - 1e-9), "{v:?}");
        prop_assert!(v.iter().all(|&x| x >= 0.0));
    }

    #[test]
    fn reconstruction_error_does_not_grow_with_k(n in 10usize..40, d in 3usize..20, seed in 0u64..1000) {
        let x = data(n, d, seed);
        let errors: Vec<f64> = (1..=n.min(d))
            .map(|k| reconstruction_error(&Pca::fit(&x, d, k).unwrap(), &x))
            .collect();
        let scale = errors[0].max(1.0);
        prop_assert!(errors.windows(2).all(|w| w[1] <= w[0] + 1e-5 * scale), "{errors:?}");
    }
}

#[test]
fn full_rank_projection_inverts_exactly() {
    let (n, d) = (50, 12);
    let x = data(n, d, 3);
    let pca = Pca::fit(&x, d, d).unwrap();
    let back = pca.inverse_batch(&pca.transform_batch(&x));
    for (a, b) in back.iter().zip(&x) {
        assert!((a - b).abs() < 1e-4, "{a} vs {b}");
    }
    // One frame at a time agrees with the batch, to rounding: the matrix kernels are chosen by
    // shape, so a row's last bits may depend on how many rows share the product.
    let one = pca.transform(&x[..d]);
    for (a, b) in one.iter().zip(&pca.transform_batch(&x)[..d]) {
        assert!((a - b).abs() <= 1e-5 * (1.0 + b.abs()), "{a} vs {b}");
    }
}

#[test]
fn variances_sum_to_at_most_the_total_variance() {
    let (n, d) = (40, 10);
    let x = data(n, d, 9);
    let pca = Pca::fit(&x, d, d).unwrap();
    let mut total = 0.0;
    for j in 0..d {
        let col: Vec<f64> = (0..n).map(|i| x[i * d + j] as f64).collect();
        let m = col.iter().sum::<f64>() / n as f64;
        total += col.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    }
    let explained: f64 = pca.explained_variance().iter().sum();
    assert!(
        (explained - total).abs() < 1e-4 * total,
        "{explained} vs {total}"
    );
}

#[test]
fn fit_rejects_impossible_dimensions() {
    let x = data(5, 4, 0);
    assert!(Pca::fit(&x, 4, 0).is_err());
    assert!(Pca::fit(&x, 4, 5).is_err());
    assert!(Pca::fit(&x[..7], 4, 2).is_err());
    let mut bad = x.clone();
    bad[3] = f32::NAN;
    assert!(Pca::fit(&bad, 4, 2).is_err());
}

#[test]
fn the_extra_target_frame_is_part_of_the_fit() {
    let config = Preset::Pendulum.env_config();
    let renderer = Renderer::new(&config);
    let d = config.image_side * config.image_side;
    // Frames only from the lower half of the circle, plus the target "up" frame.
    let frames: Vec<f32> = (0..30)
        .flat_map(|i| renderer.render(&[-1.2 + 2.4 * i as f64 / 29.0]))
        .collect();
    let target = renderer.render(&[std::f64::consts::PI]);
    let with = Pca::fit_with_extra(&frames, &target, d, 8).unwrap();
    let without = Pca::fit(&frames, d, 8).unwrap();
    let err = |p: &Pca| reconstruction_error(p, &target);
    assert!(
        err(&with) < 0.9 * err(&without),
        "{} vs {}",
        err(&with),
        err(&without)
    );
}
