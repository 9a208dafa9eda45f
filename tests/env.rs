//! Physics of the two arms: conservation, small-angle period, integrator order, saturation,
//! and what the swing-up preset's torque can and cannot do.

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
        err.contains("pendulum, double-pendulum, pendulum-gravity, pendulum-swingup"),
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

/// Largest angle from "down" (degrees, wrapped to [0°, 180°]) reached over `periods` periods
/// from rest when `policy` picks each period's torque from the state.
fn swingup_largest_angle(
    config: EnvConfig,
    periods: usize,
    policy: impl Fn(&[f64]) -> f64,
) -> (f64, Option<usize>) {
    let mut env = Pendulum::new(config).unwrap();
    let (mut largest, mut first_up) = (0.0f64, None);
    for k in 1..=periods {
        let u = policy(env.state().unwrap());
        env.step(&[u]).unwrap();
        let from_down = 180.0 - p2t::env::angle_errors_deg(&env)[0];
        largest = largest.max(from_down);
        if from_down > 170.0 && first_up.is_none() {
            first_up = Some(k);
        }
    }
    (largest, first_up)
}

/// The swing-up preset is under-actuated: the largest torque held from rest, either way,
/// rocks the rod to 46° and back, never past 90° (where gravity's 4.9 N·m outweigh 2 N·m).
#[test]
fn swingup_held_torque_never_lifts_the_rod_past_90_degrees() {
    let config = Preset::PendulumSwingup.env_config();
    let u_max = config.u_max[0];
    for u in [u_max, -u_max] {
        let (largest, _) = swingup_largest_angle(config.clone(), 100, |_| u);
        assert!(largest < 90.0, "u = {u}: reached {largest:.1}°");
        assert!(largest > 30.0, "u = {u}: reached only {largest:.1}°");
    }
}

/// Pumping in step with the rate, `u = u_max · sign(ω)` decided once a period, adds energy
/// every swing and brings the swing-up rod within 10° of "up" after 15 periods (3.0 s), so
/// the task is possible, and needs swings; at the other presets' friction of 1 N·m·s/rad the
/// same pumping stalls at 40°.
#[test]
fn swingup_pumping_in_step_with_the_rate_reaches_the_top() {
    let config = Preset::PendulumSwingup.env_config();
    let u_max = config.u_max[0];
    let pump = |x: &[f64]| if x[1] < 0.0 { -u_max } else { u_max };
    let (largest, first_up) = swingup_largest_angle(config.clone(), 100, pump);
    let first_up = first_up.unwrap_or_else(|| panic!("pumping reached only {largest:.1}°"));
    let seconds = first_up as f64 * config.dt;
    assert!(
        first_up > 5,
        "up after {seconds} s: not a swing-up any more"
    );
    assert!(seconds <= 6.0, "up only after {seconds} s");

    let damped = EnvConfig {
        friction: vec![1.0],
        ..config
    };
    let (largest, _) = swingup_largest_angle(damped, 100, pump);
    assert!(largest < 45.0, "friction 1: pumping reached {largest:.1}°");
}
