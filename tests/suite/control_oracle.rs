//! The oracle check: the NMPC each preset's learner runs (the cart-pole's over the 12 periods
//! the true dynamics need, `settings::oracle_nmpc`), driven by the true dynamics,
//! swings every preset up from rest.

use p2t::control::oracle_episode;
use p2t::env::Preset;
use p2t::settings::LearnConfig;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn final_error(preset: Preset) -> f64 {
    let nmpc = p2t::settings::oracle_nmpc(preset);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let episode = oracle_episode(&preset.env_config(), &nmpc, 100, &mut rng).unwrap();
    assert_eq!(episode.trajectory.steps(), 100);
    assert_eq!(episode.solves.len(), 100);
    episode.final_error_deg()
}

#[test]
fn oracle_swings_up_the_planar_pendulum() {
    let error = final_error(Preset::Pendulum);
    assert!(error < 10.0, "final error {error}°");
}

#[test]
fn oracle_swings_up_the_pendulum_under_gravity() {
    let error = final_error(Preset::PendulumGravity);
    assert!(error < 10.0, "final error {error}°");
}

#[test]
fn oracle_swings_up_the_double_pendulum() {
    let error = final_error(Preset::DoublePendulum);
    assert!(error < 10.0, "final error {error}°");
}

/// The under-actuated rod must be pumped (tests/env.rs); the oracle pumps it up and holds it.
#[test]
fn oracle_pumps_the_under_actuated_pendulum_up_and_holds_it() {
    let error = final_error(Preset::PendulumSwingup);
    assert!(error < 10.0, "final error {error}°");
}

/// The cart-pole must be swung up as well, and its cart brought back to the mark: from each of
/// five first sequences the oracle ends with the pole's tip within 10 cm of its goal.
#[test]
fn oracle_swings_up_the_cartpole_and_brings_the_cart_back() {
    let preset = Preset::CartpoleSwingup;
    let config = LearnConfig::for_preset(preset);
    for seed in 0..5 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let nmpc = p2t::settings::oracle_nmpc(preset);
        let episode = oracle_episode(&preset.env_config(), &nmpc, 60, &mut rng).unwrap();
        let tip = episode.final_score(&config.system.measure);
        assert!(
            config.system.measure.is_success(tip),
            "seed {seed}: tip {tip} m from its goal"
        );
        let cart = episode.trajectory.cart_position(episode.trajectory.steps());
        assert!(cart.abs() < 0.1, "seed {seed}: cart {cart} m from the mark");
    }
}
