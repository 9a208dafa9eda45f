//! Physics of the two arms: conservation, small-angle period, integrator order, saturation,
//! and what the swing-up preset's torque can and cannot do.

use p2t::env::{CartPole, DoublePendulum, Env, EnvConfig, Pendulum, Preset};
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

// ---- The cart-pole ----

fn cartpole(friction: f64) -> CartPole {
    let mut config = Preset::CartpoleSwingup.env_config();
    if let Some(cart) = config.cart.as_mut() {
        cart.friction = friction;
    }
    CartPole::new(config).unwrap()
}

/// The preset's pole length, metres.
fn pole_length() -> f64 {
    Preset::CartpoleSwingup.env_config().length[0]
}

/// Horizontal momentum of the cart and pole, `(M + m) ẋ + (m l/2) cos θ θ̇`.
fn cartpole_momentum(state: &[f64]) -> f64 {
    let (big_m, m, l) = (0.5, 0.5, pole_length());
    (big_m + m) * state[3] + m * l / 2.0 * state[0].cos() * state[1]
}

/// Without friction or force, and clear of the stops, energy and horizontal momentum stay.
#[test]
fn cartpole_conserves_energy_and_momentum_without_friction() {
    let mut env = cartpole(0.0);
    // Zero momentum: the centre of mass stays put, and the cart clear of the stops.
    let v = -0.5 * pole_length() / 2.0 * 2.5f64.cos() * 1.0;
    env.set_state(&[2.5, 1.0, 0.0, v]).unwrap();
    let (e0, p0) = (env.energy(), cartpole_momentum(env.state().unwrap()));
    for _ in 0..100 {
        env.step(&[0.0]).unwrap();
        let x = env.state().unwrap()[2];
        assert!(x.abs() < 1.0, "reached a stop at x = {x}");
    }
    let drift = (env.energy() - e0).abs() / e0;
    let momentum = cartpole_momentum(env.state().unwrap());
    assert!(drift < 1e-6, "relative energy drift {drift:e}");
    assert!((momentum - p0).abs() < 1e-6, "momentum {p0} -> {momentum}");
}

/// The cart-pole's derivative by Newton–Euler: the pole's centre of mass accelerates under
/// gravity and the pivot's force `(f_x, f_y)`, which turns it about that centre and pushes
/// back on the cart. Unknowns `(ẍ, θ̈, f_x, f_y)`, solved by Gaussian elimination.
fn newton_euler(s: [f64; 4], u: f64) -> [f64; 4] {
    let (big_m, m, l, b, g) = (0.5, 0.5, pole_length(), 0.1, 9.82);
    let (th, w, v) = (s[0], s[1], s[3]);
    let (sin, cos) = th.sin_cos();
    let h = l / 2.0;
    let inertia = m * l * l / 12.0;
    // Rows: cart  M ẍ + f_x = u − b v
    //       pole x  m (ẍ + h cos θ̈ − h sin ω²) − f_x = 0
    //       pole y  m (h sin θ̈ + h cos ω²) − f_y = −m g
    //       turn    I θ̈ = r_x f_y − r_y f_x, r = pivot − centre = (−h sin, h cos)
    let mut a = [
        [big_m, 0.0, 1.0, 0.0, u - b * v],
        [m, m * h * cos, -1.0, 0.0, m * h * sin * w * w],
        [0.0, m * h * sin, 0.0, -1.0, -m * g - m * h * cos * w * w],
        [0.0, inertia, h * cos, h * sin, 0.0],
    ];
    for col in 0..4 {
        let pivot = (col..4)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .unwrap();
        a.swap(col, pivot);
        let pivot_row = a[col];
        for (row, values) in a.iter_mut().enumerate() {
            if row != col {
                let f = values[col] / pivot_row[col];
                for (v, p) in values.iter_mut().zip(pivot_row).skip(col) {
                    *v -= f * p;
                }
            }
        }
    }
    let x_acc = a[0][4] / a[0][0];
    let th_acc = a[1][4] / a[1][1];
    [w, th_acc, v, x_acc]
}

/// The simulator against Newton–Euler's equations integrated by the explicit midpoint rule at
/// a 50th of the simulator's sub-step: after 2 s of changing force, the same state to 1e-5.
#[test]
fn cartpole_matches_newton_euler_under_an_independent_integrator() {
    let mut env = cartpole(0.1);
    let mut reference = [0.3, -1.0, 0.1, 0.0];
    env.set_state(&reference).unwrap();
    let config = Preset::CartpoleSwingup.env_config();
    let periods = (2.0 / config.dt).round() as usize;
    let forces = [3.0, -5.0, 1.5, 4.0, -1.0, -3.5, 5.0, -4.0, -2.0, 2.5];
    let h = config.dt / config.substeps as f64 / 50.0;
    for &u in forces.iter().cycle().take(periods) {
        env.step(&[u]).unwrap();
        for _ in 0..50 * config.substeps {
            let k1 = newton_euler(reference, u);
            let mid: [f64; 4] = std::array::from_fn(|i| reference[i] + 0.5 * h * k1[i]);
            let k2 = newton_euler(mid, u);
            reference = std::array::from_fn(|i| reference[i] + h * k2[i]);
        }
    }
    let state = env.state().unwrap();
    assert!(
        reference[2].abs() < 1.0,
        "the reference reached a stop: {reference:?}"
    );
    // RK4 at the simulator's 5-ms sub-step leaves a few 1e-6 after 2 s of the 0.5-m pole.
    for i in 0..4 {
        assert!(
            (state[i] - reference[i]).abs() < 1e-5,
            "component {i}: {} against {}",
            state[i],
            reference[i]
        );
    }
}

/// The rail's stops: a cart pushed with full force against one stays against it, within a
/// few centimetres, and comes to rest there.
#[test]
fn the_rail_stops_hold_the_cart() {
    for u in [10.0, -10.0] {
        let mut env = cartpole(0.1);
        let mut furthest = 0.0f64;
        for _ in 0..50 {
            env.step(&[u]).unwrap();
            furthest = furthest.max(env.state().unwrap()[2].abs());
        }
        let s = env.state().unwrap();
        assert!(furthest < 1.1, "u = {u}: the cart went {furthest} m out");
        assert!((s[2].abs() - 1.0).abs() < 0.02, "u = {u}: x = {}", s[2]);
        assert!(s[3].abs() < 0.05, "u = {u}: still moving at {} m/s", s[3]);
    }
}

/// Largest angle of the pole from "down" (degrees) from rest under `policy`, until the cart
/// first reaches a stop or 100 periods have passed.
fn cartpole_largest_angle_on_the_rail(policy: impl Fn(&[f64]) -> f64) -> f64 {
    let mut env = cartpole(0.1);
    let mut largest = 0.0f64;
    for _ in 0..100 {
        let u = policy(env.state().unwrap());
        env.step(&[u]).unwrap();
        if env.state().unwrap()[2].abs() >= 1.0 {
            break;
        }
        largest = largest.max(180.0 - p2t::env::angle_errors_deg(&env)[0]);
    }
    largest
}

/// The cart-pole swing-up needs swings: no constant force from rest, of any size, brings the
/// pole within 10° of upright before the cart reaches the end of the rail.
#[test]
fn cartpole_no_constant_force_lifts_the_pole_before_the_stop() {
    for k in -20..=20 {
        let u = k as f64 * 0.5;
        let largest = cartpole_largest_angle_on_the_rail(|_| u);
        assert!(largest < 170.0, "u = {u}: reached {largest:.1}°");
    }
}

/// …while pumping does: pushing the cart against the pole's swing with 5 N,
/// `−5 · sign(ω cos θ)`, and drawing it back to the mark (`− 10 x − 4 ẋ`), decided once a
/// period, brings the pole within 10° of upright with the cart inside ±0.5 m.
#[test]
fn cartpole_pumping_lifts_the_pole_on_the_rail() {
    let pump = |s: &[f64]| {
        let swing = if s[1] * s[0].cos() > 0.0 { -5.0 } else { 5.0 };
        (swing - 10.0 * s[2] - 4.0 * s[3]).clamp(-10.0, 10.0)
    };
    let largest = cartpole_largest_angle_on_the_rail(pump);
    assert!(largest > 170.0, "pumping reached only {largest:.1}°");
}
