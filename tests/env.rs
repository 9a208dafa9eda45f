//! Physics of the two arms: conservation, small-angle period, integrator order, saturation.

use p2t::env::{DoublePendulum, Env, EnvConfig, Pendulum, Preset};
use proptest::prelude::*;

fn frictionless(preset: Preset, gravity: f64) -> EnvConfig {
    let mut c = preset.env_config();
    c.friction = vec![0.0; c.links];
    c.gravity = gravity;
    c
}

/// Relative energy drift over `seconds` without friction or torque.
fn pendulum_drift(gravity: f64, init: [f64; 2], seconds: f64) -> f64 {
    let mut env = Pendulum::new(frictionless(Preset::Pendulum, gravity)).unwrap();
    env.set_state(&init).unwrap();
    let e0 = env.energy();
    let steps = (seconds / env.dt()).round() as usize;
    for _ in 0..steps {
        env.step(&[0.0]).unwrap();
    }
    (env.energy() - e0).abs() / e0
}

fn double_drift(gravity: f64, init: [f64; 4], seconds: f64) -> f64 {
    let mut env = DoublePendulum::new(frictionless(Preset::DoublePendulum, gravity)).unwrap();
    env.set_state(&init).unwrap();
    let e0 = env.energy();
    let steps = (seconds / env.dt()).round() as usize;
    for _ in 0..steps {
        env.step(&[0.0, 0.0]).unwrap();
    }
    (env.energy() - e0).abs() / e0
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 12,
        // A fixed seed: the same cases on every run, so a failure reproduces.
        rng_seed: proptest::test_runner::RngSeed::Fixed(1),
        ..ProptestConfig::default()
    })]

    #[test]
    fn single_link_conserves_energy(q in -3.0f64..3.0, w in 0.5f64..4.0, g in prop::sample::select(vec![0.0, 9.81])) {
        let drift = pendulum_drift(g, [q, w], 100.0);
        prop_assert!(drift < 1e-6, "relative drift {drift:e}");
    }

    /// The two-link preset moves in a horizontal plane (g = 0). Under gravity a frictionless
    /// double pendulum whips its outer link to ~15 rad/s and the 5 ms step drifts ~1e-4; the
    /// presets never simulate that case.
    #[test]
    fn two_links_conserve_energy(
        q1 in -3.0f64..3.0, q2 in -3.0f64..3.0,
        w1 in -3.0f64..3.0, w2 in -3.0f64..3.0,
    ) {
        prop_assume!(w1.abs() + w2.abs() > 0.3);
        let drift = double_drift(0.0, [q1, q2, w1, w2], 100.0);
        prop_assert!(drift < 1e-6, "relative drift {drift:e}");
    }
}

#[test]
fn small_angle_period_matches_the_rod_formula() {
    let mut config = frictionless(Preset::PendulumGravity, 9.81);
    config.dt = 0.005;
    let mut env = Pendulum::new(config).unwrap();
    env.set_state(&[0.01, 0.0]).unwrap();
    // Upward zero crossings of θ, linearly interpolated.
    let mut crossings = Vec::new();
    let mut prev = env.state().unwrap()[0];
    for k in 1..=4000 {
        env.step(&[0.0]).unwrap();
        let now = env.state().unwrap()[0];
        if prev < 0.0 && now >= 0.0 {
            let frac = -prev / (now - prev);
            crossings.push((k as f64 - 1.0 + frac) * 0.005);
        }
        prev = now;
    }
    assert!(crossings.len() >= 4, "too few oscillations: {crossings:?}");
    let n = crossings.len() - 1;
    let measured = (crossings[n] - crossings[0]) / n as f64;
    let expected = 2.0 * std::f64::consts::PI * (2.0f64 * 1.0 / (3.0 * 9.81)).sqrt();
    let rel = (measured - expected).abs() / expected;
    assert!(rel < 0.005, "period {measured} vs {expected} ({rel:e})");
}

/// Final angle after 2 s of a swinging, torqued, frictional link with `substeps` per period.
fn final_angle(substeps: usize) -> f64 {
    let mut config = Preset::PendulumGravity.env_config();
    config.substeps = substeps;
    let mut env = Pendulum::new(config).unwrap();
    env.set_state(&[2.0, 3.0]).unwrap();
    for k in 0..10 {
        env.step(&[if k % 2 == 0 { 5.0 } else { -4.0 }]).unwrap();
    }
    env.state().unwrap()[0]
}

#[test]
fn rk4_error_shrinks_sixteenfold_when_the_step_halves() {
    let reference = final_angle(4096);
    let coarse = (final_angle(2) - reference).abs();
    let fine = (final_angle(4) - reference).abs();
    let ratio = coarse / fine;
    assert!(
        (12.0..20.0).contains(&ratio),
        "error ratio {ratio} ({coarse:e} / {fine:e})"
    );
}

#[test]
fn torques_saturate_at_the_limit() {
    let mut env = Pendulum::new(Preset::Pendulum.env_config()).unwrap();
    assert_eq!(env.step(&[100.0]).unwrap().applied, vec![6.0]);
    assert_eq!(env.step(&[-7.5]).unwrap().applied, vec![-6.0]);
    assert_eq!(env.step(&[2.5]).unwrap().applied, vec![2.5]);
    let mut arm = DoublePendulum::new(Preset::DoublePendulum.env_config()).unwrap();
    assert_eq!(arm.step(&[9.0, -9.0]).unwrap().applied, vec![6.0, -6.0]);
}

#[test]
fn constant_torque_reaches_the_terminal_rate() {
    for (u, expected) in [(3.0, 3.0), (-2.0, -2.0), (50.0, 6.0)] {
        let mut env = Pendulum::new(Preset::Pendulum.env_config()).unwrap();
        for _ in 0..50 {
            env.step(&[u]).unwrap();
        }
        let rate = env.state().unwrap()[1];
        assert!(
            (rate - expected).abs() < 1e-6,
            "u = {u}: rate {rate}, expected {expected}"
        );
    }
}

#[test]
fn non_finite_inputs_are_errors() {
    let mut env = Pendulum::new(Preset::Pendulum.env_config()).unwrap();
    assert!(env.step(&[f64::NAN]).is_err());
    assert!(env.step(&[f64::INFINITY]).is_err());
    assert!(env.set_state(&[f64::NAN, 0.0]).is_err());
    assert!(env.set_state(&[0.0]).is_err());
    assert!(env.step(&[1.0, 2.0]).is_err());
}

#[test]
fn invalid_configurations_are_rejected_with_the_field_named() {
    let mut c = Preset::Pendulum.env_config();
    c.substeps = 0;
    let err = Pendulum::new(c).unwrap_err().to_string();
    assert!(err.contains("substeps"), "{err}");
    let mut c = Preset::DoublePendulum.env_config();
    c.mass = vec![1.0];
    let err = DoublePendulum::new(c).unwrap_err().to_string();
    assert!(err.contains("mass"), "{err}");
    let err = "cartpole".parse::<Preset>().unwrap_err().to_string();
    assert!(
        err.contains("pendulum, double-pendulum, pendulum-gravity"),
        "{err}"
    );
}

#[test]
fn errors_are_measured_to_the_upright_target() {
    let mut env = Pendulum::new(Preset::Pendulum.env_config()).unwrap();
    env.set_state(&[std::f64::consts::PI + 0.1, 0.0]).unwrap();
    assert!((p2t::env::angle_errors_deg(&env)[0] - 0.1f64.to_degrees()).abs() < 1e-9);
    env.set_state(&[-std::f64::consts::PI, 0.0]).unwrap();
    assert!(p2t::env::angle_errors_deg(&env)[0] < 1e-9);
    let mut arm = DoublePendulum::new(Preset::DoublePendulum.env_config()).unwrap();
    arm.set_state(&[std::f64::consts::PI, 0.0, 0.0, 0.0])
        .unwrap();
    let e = p2t::env::angle_errors_deg(&arm);
    assert!(e[0] < 1e-9 && e[1] < 1e-9, "{e:?}");
    arm.set_state(&[std::f64::consts::PI, std::f64::consts::PI, 0.0, 0.0])
        .unwrap();
    assert!((p2t::env::angle_errors_deg(&arm)[1] - 180.0).abs() < 1e-9);
}
