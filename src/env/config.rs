//! Physical parameters of an environment and the named presets of §2.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

use crate::{Error, Result};

/// The named systems of §2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// One link in a horizontal plane (g = 0), the paper's single pendulum.
    Pendulum,
    /// Two links in a horizontal plane, a torque at each joint, the paper's double pendulum.
    DoublePendulum,
    /// The single link under gravity, strong enough (±6 N·m) to lift itself from rest.
    PendulumGravity,
    /// The single link under gravity, too weak (±2 N·m against a peak gravity torque of
    /// 4.9 N·m) to lift itself, with little friction (0.1 N·m·s/rad): the under-actuated
    /// swing-up, which must pump energy in over several swings.
    PendulumSwingup,
    /// A pole on a cart that runs on a rail with stops at its ends, one force on the cart
    /// (design §2): the benchmark of data-efficient control (PILCO's cart-pole), under-actuated
    /// twice over: the free pole must be swung up and balanced, and the cart brought back to
    /// its mark.
    CartpoleSwingup,
}

impl Preset {
    /// Every preset, in the order `--help` lists them.
    pub const ALL: [Preset; 5] = [
        Preset::Pendulum,
        Preset::DoublePendulum,
        Preset::PendulumGravity,
        Preset::PendulumSwingup,
        Preset::CartpoleSwingup,
    ];

    /// The preset `config` is, or for changed physics the preset of its kind (the same number
    /// of links, with or without gravity): the name a run of it carries.
    pub fn of(config: &EnvConfig) -> Preset {
        let kind = |p: &Preset| {
            let c = p.env_config();
            c.links == config.links
                && (c.gravity > 0.0) == (config.gravity > 0.0)
                && c.cart.is_some() == config.cart.is_some()
        };
        Preset::ALL
            .iter()
            .find(|p| p.env_config() == *config)
            .or_else(|| Preset::ALL.iter().find(|p| kind(p)))
            .copied()
            .unwrap_or(Preset::Pendulum)
    }

    /// The name used on the command line and in config files.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Pendulum => "pendulum",
            Preset::DoublePendulum => "double-pendulum",
            Preset::PendulumGravity => "pendulum-gravity",
            Preset::PendulumSwingup => "pendulum-swingup",
            Preset::CartpoleSwingup => "cartpole-swingup",
        }
    }

    /// The physical parameters of this preset (§2's table).
    pub fn env_config(self) -> EnvConfig {
        match self {
            Preset::Pendulum => EnvConfig::single_link(0.0),
            Preset::PendulumGravity => EnvConfig::single_link(9.81),
            // Gymnasium's Pendulum-v1 allows 0.40 of its peak gravity torque and dm_control's
            // 0.20, both with little or no friction; ±2 N·m is 0.41 of ours. At the other
            // presets' friction of 1 N·m·s/rad even pumping in step with the rate stalls
            // near 40° (design §8), so the swing-up needs the low friction too.
            Preset::PendulumSwingup => EnvConfig {
                u_max: vec![2.0],
                friction: vec![0.1],
                ..EnvConfig::single_link(9.81)
            },
            Preset::CartpoleSwingup => EnvConfig::cartpole(),
            Preset::DoublePendulum => EnvConfig {
                cart: None,
                links: 2,
                gravity: 0.0,
                length: vec![1.0, 1.0],
                mass: vec![1.0, 1.0],
                friction: vec![1.0, 1.0],
                u_max: vec![6.0, 6.0],
                dt: 0.2,
                substeps: 80,
                image_side: 48,
                line_width: 2.5,
            },
        }
    }
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Preset {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                let known: Vec<_> = Preset::ALL.iter().map(|p| p.name()).collect();
                Error::invalid(format!(
                    "unknown environment '{s}' (known: {})",
                    known.join(", ")
                ))
            })
    }
}

/// Physical and camera parameters of a one- or two-link arm of uniform rods (§2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvConfig {
    /// Number of links: 1 or 2.
    pub links: usize,
    /// Gravitational acceleration in m/s² (0 for the paper's planar systems).
    pub gravity: f64,
    /// Length of each link in metres.
    pub length: Vec<f64>,
    /// Mass of each link in kilograms.
    pub mass: Vec<f64>,
    /// Viscous friction of each joint in N·m·s/rad.
    pub friction: Vec<f64>,
    /// Torque limit of each joint in N·m; larger torques saturate.
    pub u_max: Vec<f64>,
    /// Control period in seconds (the camera's frame interval).
    pub dt: f64,
    /// RK4 sub-steps per control period.
    pub substeps: usize,
    /// Side of the square camera image in pixels.
    pub image_side: usize,
    /// Drawn width of a link in pixels.
    pub line_width: f64,
    /// The cart the link is mounted on, for a cart-pole; `None` (left out of files) for an
    /// arm on a fixed base. With a cart, the link is the pole, `u_max` limits the force on the
    /// cart (N) and the pole's `friction` is its joint's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cart: Option<CartConfig>,
}

/// The cart of a cart-pole and its rail (design §2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CartConfig {
    /// Mass of the cart in kilograms.
    pub mass: f64,
    /// Viscous friction of the cart against the ground, N per m/s.
    pub friction: f64,
    /// Distance from the rail's centre (the mark, where the cart starts) to each stop, metres.
    pub rail_half_length: f64,
}

/// Stiffness of the rail's stops, N/m: a cart at 3 m/s is stopped within about 7 cm.
pub(crate) const STOP_STIFFNESS: f64 = 2_000.0;

/// Damping of the rail's stops, N per m/s: about critical for the cart-pole's 1 kg, so a cart
/// that hits a stop stays against it instead of bouncing back.
pub(crate) const STOP_DAMPING: f64 = 90.0;

impl EnvConfig {
    fn single_link(gravity: f64) -> Self {
        EnvConfig {
            links: 1,
            gravity,
            length: vec![1.0],
            mass: vec![1.0],
            friction: vec![1.0],
            u_max: vec![6.0],
            dt: 0.2,
            substeps: 40,
            image_side: 40,
            line_width: 2.5,
            cart: None,
        }
    }

    /// The cart-pole of PILCO's benchmark as the authors' code runs it (Deisenroth & Rasmussen
    /// 2011; `scenarios/cartPole` of their code): a uniform pole of 0.5 m and 0.5 kg on a
    /// 0.5 kg cart with 0.1 N/(m/s) of friction, ±10 N on the cart held over each 0.1 s
    /// period, g = 9.82 m/s² as theirs, on a rail of ±1 m between stops.
    fn cartpole() -> Self {
        EnvConfig {
            links: 1,
            gravity: 9.82,
            length: vec![0.5],
            mass: vec![0.5],
            friction: vec![0.0],
            u_max: vec![10.0],
            dt: 0.1,
            substeps: 20,
            image_side: 48,
            line_width: 2.5,
            cart: Some(CartConfig {
                mass: 0.5,
                friction: 0.1,
                rail_half_length: 1.0,
            }),
        }
    }

    /// Rejects parameters that make no physical sense, naming the field.
    pub fn validate(&self) -> Result<()> {
        if !(1..=2).contains(&self.links) {
            return Err(Error::invalid(format!(
                "links must be 1 or 2, got {}",
                self.links
            )));
        }
        let per_link = [
            ("length", &self.length, false),
            ("mass", &self.mass, false),
            ("friction", &self.friction, true),
            ("u_max", &self.u_max, true),
        ];
        for (name, values, zero_ok) in per_link {
            if values.len() != self.links {
                return Err(Error::invalid(format!(
                    "{name} needs one value per link ({}), got {}",
                    self.links,
                    values.len()
                )));
            }
            for &v in values.iter() {
                let ok = v.is_finite() && if zero_ok { v >= 0.0 } else { v > 0.0 };
                if !ok {
                    let bound = if zero_ok { "≥ 0" } else { "> 0" };
                    return Err(Error::invalid(format!(
                        "{name} must be finite and {bound}, got {v}"
                    )));
                }
            }
        }
        if !(self.gravity.is_finite() && self.gravity >= 0.0) {
            return Err(Error::invalid(format!(
                "gravity must be finite and ≥ 0, got {}",
                self.gravity
            )));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(Error::invalid(format!(
                "dt must be finite and > 0, got {}",
                self.dt
            )));
        }
        if self.substeps == 0 {
            return Err(Error::invalid("substeps must be at least 1, got 0"));
        }
        if !(8..=512).contains(&self.image_side) {
            return Err(Error::invalid(format!(
                "image_side must be between 8 and 512 pixels, got {}",
                self.image_side
            )));
        }
        if !(self.line_width.is_finite() && self.line_width > 0.0) {
            return Err(Error::invalid(format!(
                "line_width must be finite and > 0, got {}",
                self.line_width
            )));
        }
        if let Some(cart) = &self.cart {
            cart.validate()
                .map_err(|e| Error::invalid(format!("cart.{e}")))?;
            if self.links != 1 {
                return Err(Error::invalid(format!(
                    "a cart carries 1 pole (links = 1), got links = {}",
                    self.links
                )));
            }
        }
        Ok(())
    }

    /// Dimension of the true state: an angle and a rate per link, and for a cart-pole the
    /// cart's position and velocity after them (design §2).
    pub fn state_dim(&self) -> usize {
        2 * self.links + if self.cart.is_some() { 2 } else { 0 }
    }

    /// The state the method starts every episode from: at rest, hanging "down" (the cart at
    /// its mark).
    pub fn rest_state(&self) -> Vec<f64> {
        vec![0.0; self.state_dim()]
    }
}

impl CartConfig {
    fn validate(&self) -> Result<()> {
        for (name, value, zero_ok) in [
            ("mass", self.mass, false),
            ("friction", self.friction, true),
            ("rail_half_length", self.rail_half_length, false),
        ] {
            let ok = value.is_finite() && if zero_ok { value >= 0.0 } else { value > 0.0 };
            if !ok {
                let bound = if zero_ok { "≥ 0" } else { "> 0" };
                return Err(Error::invalid(format!(
                    "{name} must be finite and {bound}, got {value}"
                )));
            }
        }
        Ok(())
    }
}
