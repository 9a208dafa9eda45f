//! A system whose episodes start near the top: the balance rung of the ladder, where a learned
//! model's controller is asked to hold a pole it did not have to swing up.

use rand::RngCore;

use super::{Env, Step, SystemSpec};
use crate::{Error, Result};

/// The state of one pole `offset_deg` off upright, at rest, on a cart at `x` where there is
/// one (p2t's layout: `[θ, ω]` for a pole alone, `[θ, ω, x, v]` on a cart; θ = 0 hanging).
pub fn pole_off_upright(state_dim: usize, offset_deg: f64, x: f64) -> Result<Vec<f64>> {
    let mut state = vec![0.0; state_dim];
    match state_dim {
        2 => {}
        4 => state[2] = x,
        other => {
            return Err(Error::Unsupported(format!(
                "a start off upright needs one pole, alone (2 states) or on a cart (4); this \
                 system has {other} states"
            )))
        }
    }
    state[0] = std::f64::consts::PI + offset_deg.to_radians();
    Ok(state)
}

/// An angle off upright in `(−180°, 180°]`, from a pole angle θ (radians, 0 hanging).
pub fn off_upright_deg(theta: f64) -> f64 {
    let deg = (theta.to_degrees() - 180.0).rem_euclid(360.0);
    if deg > 180.0 {
        deg - 360.0
    } else {
        deg
    }
}

/// Periods after the first of `thetas` (pole angles, radians, 0 hanging; one per period from
/// the start) before the pole first leaves `band_deg` of upright; all of them if it never does.
pub fn periods_within_upright(thetas: impl IntoIterator<Item = f64>, band_deg: f64) -> usize {
    let mut after_start = thetas.into_iter().skip(1);
    let mut held = 0;
    for theta in &mut after_start {
        if off_upright_deg(theta).abs() > band_deg {
            return held;
        }
        held += 1;
    }
    held
}

/// `inner` with every episode started `offset_deg` off upright, at rest (the cart, if any, on
/// its mark): [`Env::reset`] resets `inner` and then puts it there. Everything else is
/// `inner`'s.
pub struct StartedOffUpright {
    inner: Box<dyn Env>,
    start: Vec<f64>,
}

impl StartedOffUpright {
    /// Refuses a system that is not one pole or cannot be put into a state.
    pub fn new(mut inner: Box<dyn Env>, offset_deg: f64) -> Result<Self> {
        if !offset_deg.is_finite() {
            return Err(Error::invalid(format!(
                "the start's offset from upright must be finite, got {offset_deg}"
            )));
        }
        let start = pole_off_upright(inner.state_dim(), offset_deg, 0.0)
            .map_err(|e| Error::Unsupported(format!("system '{}': {e}", inner.spec().name)))?;
        inner.set_state(&start)?;
        Ok(StartedOffUpright { inner, start })
    }
}

impl Env for StartedOffUpright {
    fn spec(&self) -> &SystemSpec {
        self.inner.spec()
    }
    fn reset(&mut self, rng: &mut dyn RngCore) -> Result<()> {
        self.inner.reset(rng)?;
        self.inner.set_state(&self.start)
    }
    fn step(&mut self, inputs: &[f64]) -> Result<Step> {
        self.inner.step(inputs)
    }
    fn render(&self) -> Vec<f32> {
        self.inner.render()
    }
    fn target_frame(&self) -> Option<Vec<f32>> {
        self.inner.target_frame()
    }
    fn state(&self) -> Option<&[f64]> {
        self.inner.state()
    }
    fn link_angles(&self) -> Option<Vec<f64>> {
        self.inner.link_angles()
    }
    fn render_pose(&self, angles: &[f64]) -> Option<Vec<f32>> {
        self.inner.render_pose(angles)
    }
    fn set_state(&mut self, state: &[f64]) -> Result<()> {
        self.inner.set_state(state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_start_off_upright_is_one_pole_at_rest_and_nothing_else() {
        let pi = std::f64::consts::PI;
        assert_eq!(pole_off_upright(2, 0.0, 0.3).unwrap(), [pi, 0.0]);
        let cart = pole_off_upright(4, -90.0, 0.3).unwrap();
        assert!((cart[0] - pi / 2.0).abs() < 1e-12 && cart[1..] == [0.0, 0.3, 0.0]);
        let err = pole_off_upright(6, 3.0, 0.0).unwrap_err().to_string();
        assert!(err.contains("6 states"), "{err}");
    }

    #[test]
    fn every_episode_starts_where_it_was_asked_to() {
        let config = crate::env::Preset::CartpoleSwingup.env_config();
        let env = crate::env::make_env(&config).unwrap();
        let mut posed = StartedOffUpright::new(env, 10.0).unwrap();
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        posed.step(&[10.0]).unwrap();
        posed.reset(&mut rng).unwrap();
        let start = posed.state().unwrap().to_vec();
        assert_eq!(start, pole_off_upright(4, 10.0, 0.0).unwrap());
        assert!(StartedOffUpright::new(crate::env::make_env(&config).unwrap(), f64::NAN).is_err());
    }

    #[test]
    fn angles_off_upright_wrap_to_a_half_turn_either_side() {
        let pi = std::f64::consts::PI;
        assert!((off_upright_deg(pi) - 0.0).abs() < 1e-12);
        assert!((off_upright_deg(pi + 0.1) - 0.1f64.to_degrees()).abs() < 1e-9);
        assert!((off_upright_deg(pi - 0.1) + 0.1f64.to_degrees()).abs() < 1e-9);
        assert!((off_upright_deg(0.0) - 180.0).abs() < 1e-9);
        assert!((off_upright_deg(3.0 * pi + 0.2) - 0.2f64.to_degrees()).abs() < 1e-9);
    }

    #[test]
    fn the_periods_held_count_from_the_start_to_the_first_leaving_the_band() {
        let up = std::f64::consts::PI;
        let deg = |d: f64| up + d.to_radians();
        assert_eq!(
            periods_within_upright([deg(20.0), deg(3.0), deg(-14.0), deg(16.0), deg(1.0)], 15.0),
            2
        );
        assert_eq!(periods_within_upright([deg(0.0), deg(5.0)], 15.0), 1);
        assert_eq!(periods_within_upright([deg(0.0)], 15.0), 0);
        assert_eq!(periods_within_upright([deg(0.0), 0.0], 15.0), 0);
    }
}
