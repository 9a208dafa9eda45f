//! What a run, dataset or model records about its system (design §2): a self-describing spec,
//! and the task measure a system's test episodes are scored by.

use serde::{Deserialize, Serialize};
use std::fmt;

use super::{EnvConfig, Preset};
use crate::{Error, Result};

fn one_step() -> usize {
    1
}

fn is_one_step(steps: &usize) -> bool {
    *steps == 1
}

/// The maker of p2t's own systems; any other maker names a system defined outside the crate.
pub(crate) const PRESET_MAKER: &str = "preset";

/// Everything the learner may know about a system before it has seen a frame, and what
/// recreates it: a name, how it was made, the controls and their limits, the control period,
/// the image side, the task measure, and the maker's own parameters.
///
/// A built-in preset is one kind of spec (`maker = "preset"`, `params` its physics, from which
/// [`crate::env::make`] builds it again); an external system names its maker, and only that
/// maker can build it again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemSpec {
    /// Name of the system, e.g. `pendulum` or `cart`.
    pub name: String,
    /// Who builds it: `preset` for p2t's own systems, otherwise the external maker's name.
    pub maker: String,
    /// Number of torque (or force) inputs.
    pub n_controls: usize,
    /// Symmetric limits `|u_i| ≤ u_max_i`; larger inputs saturate.
    pub u_max: Vec<f64>,
    /// Control period in seconds: the camera's frame interval, each input held over it.
    pub dt: f64,
    /// Steps of the system's own clock in one control period: a decision is held for this
    /// many of them (a Gymnasium environment's `frame_skip`; 1 for p2t's presets, whose
    /// period is one step). Experience is counted in these steps (`env_steps` in
    /// `trials.csv`), the unit in which other agents' sample efficiency is reported. Left out
    /// of files when 1, so specs written before it existed read the same.
    #[serde(default = "one_step", skip_serializing_if = "is_one_step")]
    pub steps_per_decision: usize,
    /// Side of the square grayscale camera image in pixels.
    pub image_side: usize,
    /// How a test episode is scored, and what counts as success.
    pub measure: Measure,
    /// Pixels (σ of a Gaussian) by which this camera's frames are blurred before the PCA sees
    /// them, 0 for none. A camera whose moving parts are 1–2 pixels wide needs it: unblurred,
    /// frames of such a part at poses that do not overlap are all about equally far apart, and
    /// the learned cost does not lead to the goal (docs/results.md, "dm_control's pendulum").
    /// It is the camera's, not the learner's: the PCA is fitted to blurred frames and the model
    /// choice compares frames blurred the same way, both reading it here (design §3).
    #[serde(default, serialize_with = "crate::config::f32_as_typed")]
    pub frame_blur: f32,
    /// Whatever parameters recreate the system (for a preset, its [`EnvConfig`]).
    #[serde(default)]
    pub params: toml::Table,
}

impl SystemSpec {
    /// The spec of p2t's arm `config`, named after `preset`.
    pub fn preset(preset: Preset, config: &EnvConfig) -> Result<Self> {
        config.validate()?;
        let params = match toml::Value::try_from(config) {
            Ok(toml::Value::Table(table)) => table,
            _ => return Err(Error::invalid("the arm's parameters are not a table")),
        };
        Ok(SystemSpec {
            name: preset.name().to_string(),
            maker: PRESET_MAKER.to_string(),
            n_controls: config.links,
            u_max: config.u_max.clone(),
            dt: config.dt,
            steps_per_decision: 1,
            image_side: config.image_side,
            measure: Measure::of_config(config),
            frame_blur: 0.0,
            params,
        })
    }

    /// Whether p2t itself can build this system again.
    pub fn is_preset(&self) -> bool {
        self.maker == PRESET_MAKER
    }

    /// For a preset spec: its preset and physics. Errors for an external system.
    pub fn preset_parts(&self) -> Result<(Preset, EnvConfig)> {
        if !self.is_preset() {
            return Err(Error::CannotRecreate {
                name: self.name.clone(),
                maker: self.maker.clone(),
            });
        }
        let preset: Preset = self.name.parse()?;
        let config: EnvConfig =
            toml::Value::Table(self.params.clone())
                .try_into()
                .map_err(|e: toml::de::Error| {
                    Error::invalid(format!("params.{}", e.message().trim()))
                })?;
        config
            .validate()
            .map_err(|e| Error::invalid(format!("params.{e}")))?;
        Ok((preset, config))
    }

    /// The same spec with its summary fields (`n_controls`, `u_max`, `dt`, `image_side`,
    /// `measure`) derived again from `params`, for a preset whose physics were overridden.
    /// A summary field edited by hand, that its params contradict, is an error that names it:
    /// a preset's physics live in `params` only.
    pub(crate) fn rederived(&self, before: &SystemSpec) -> Result<SystemSpec> {
        if !self.is_preset() {
            return Ok(self.clone());
        }
        let (preset, config) = self.preset_parts()?;
        let derived = SystemSpec {
            frame_blur: self.frame_blur,
            ..SystemSpec::preset(preset, &config)?
        };
        let edited = |field: &str| {
            Error::invalid(format!(
                "system.{field} of a preset follows from its physics: set system.params.{} instead",
                if field == "n_controls" {
                    "links"
                } else {
                    field
                }
            ))
        };
        if self.n_controls != before.n_controls && self.n_controls != derived.n_controls {
            return Err(edited("n_controls"));
        }
        if self.u_max != before.u_max && self.u_max != derived.u_max {
            return Err(edited("u_max"));
        }
        if self.dt != before.dt && self.dt != derived.dt {
            return Err(edited("dt"));
        }
        if self.image_side != before.image_side && self.image_side != derived.image_side {
            return Err(edited("image_side"));
        }
        Ok(derived)
    }

    /// Rejects a spec the learner cannot work with, naming the field.
    pub fn validate(&self) -> Result<()> {
        if self.name.trim().is_empty() {
            return Err(Error::invalid("name must not be empty"));
        }
        if self.maker.trim().is_empty() {
            return Err(Error::invalid("maker must not be empty"));
        }
        if self.n_controls == 0 {
            return Err(Error::invalid("n_controls must be at least 1, got 0"));
        }
        if self.u_max.len() != self.n_controls {
            return Err(Error::invalid(format!(
                "u_max needs one limit per control ({}), got {}",
                self.n_controls,
                self.u_max.len()
            )));
        }
        if let Some(bad) = self.u_max.iter().find(|u| !(u.is_finite() && **u > 0.0)) {
            return Err(Error::invalid(format!(
                "u_max must be finite and > 0, got {bad}"
            )));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(Error::invalid(format!(
                "dt must be finite and > 0, got {}",
                self.dt
            )));
        }
        if self.steps_per_decision == 0 {
            return Err(Error::invalid(
                "steps_per_decision must be at least 1, got 0",
            ));
        }
        if !(8..=512).contains(&self.image_side) {
            return Err(Error::invalid(format!(
                "image_side must be between 8 and 512 pixels, got {}",
                self.image_side
            )));
        }
        self.measure
            .validate()
            .map_err(|e| Error::invalid(format!("measure.{e}")))?;
        if !(self.frame_blur.is_finite() && self.frame_blur >= 0.0) {
            return Err(Error::invalid(format!(
                "frame_blur must be 0 or more pixels, got {}",
                self.frame_blur
            )));
        }
        if self.is_preset() {
            if self.steps_per_decision != 1 {
                return Err(Error::invalid(format!(
                    "steps_per_decision of a preset must be 1 (its control period is one step of \
                     its simulation), got {}",
                    self.steps_per_decision
                )));
            }
            self.preset_parts()?;
        }
        Ok(())
    }

    /// Pixels per frame, `image_side²`.
    pub fn frame_len(&self) -> usize {
        self.image_side * self.image_side
    }

    /// The first field in which `other` differs from `self`, for an error message.
    pub fn first_difference(&self, other: &SystemSpec) -> Option<&'static str> {
        [
            ("name", self.name == other.name),
            ("maker", self.maker == other.maker),
            ("n_controls", self.n_controls == other.n_controls),
            ("u_max", self.u_max == other.u_max),
            ("dt", self.dt == other.dt),
            (
                "steps_per_decision",
                self.steps_per_decision == other.steps_per_decision,
            ),
            ("image_side", self.image_side == other.image_side),
            ("measure", self.measure == other.measure),
            ("frame_blur", self.frame_blur == other.frame_blur),
            ("params", self.params == other.params),
        ]
        .into_iter()
        .find(|(_, same)| !same)
        .map(|(field, _)| field)
    }
}

impl fmt::Display for SystemSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_preset() {
            f.write_str(&self.name)
        } else {
            write!(f, "{} ({})", self.name, self.maker)
        }
    }
}

/// A system's own task measure: how its greedy test episodes are scored, and what counts as
/// success. The loop never optimises it directly (the controller's cost is defined on features
/// of the target frame); it is how a person reads the learning curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Measure {
    /// p2t's arms (paper Fig. 5): per link, the mean absolute angle error to "up" over the
    /// episode's last `score_steps` states, in degrees; the larger link's counts. Needs
    /// [`Env::link_angles`](super::Env::link_angles). Success: below 10°.
    AngleError,
    /// The mean over the episode's last `score_steps` steps of a cost the system reports with
    /// each step (as its negative reward), e.g. a distance to a mark. Success: below
    /// `success_below`.
    FinalCost {
        /// What the cost is, with its unit, e.g. `distance_m`: the column name in `trials.csv`.
        name: String,
        /// Success threshold.
        success_below: f64,
    },
    /// The return: the sum of the rewards of the whole episode, as Gymnasium evaluates.
    /// Success: at or above `success_at`, where the system names a threshold.
    Return {
        /// Success threshold, if the system has one.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        success_at: Option<f64>,
    },
}

/// The angle error that counts as success (paper Fig. 5: the dashed 10° line).
pub(crate) const SUCCESS_DEG: f64 = 10.0;

/// The cart-pole's success: the pole's tip within 10 cm of where it stands upright above the
/// mark, on average over the last steps (design §7). For the 0.6-m pole that is the pole
/// within about 10° of upright with the cart on its mark (the chord of 10° is 10.5 cm), or
/// upright with the cart within 10 cm.
pub(crate) const TIP_SUCCESS_M: f64 = 0.1;

impl Measure {
    /// The measure of p2t's system `config`: the angle error for an arm, the pole tip's
    /// distance to its goal for a cart-pole (the angle alone would score a pole balanced at
    /// the end of the rail as a success).
    pub fn of_config(config: &EnvConfig) -> Measure {
        if config.cart.is_some() {
            Measure::FinalCost {
                name: "tip_distance_m".into(),
                success_below: TIP_SUCCESS_M,
            }
        } else {
            Measure::AngleError
        }
    }

    /// The measure's name: the column of `trials.csv` (after `test_`) and the key in
    /// `summary.json`.
    pub fn name(&self) -> &str {
        match self {
            Measure::AngleError => "error_deg",
            Measure::FinalCost { name, .. } => name,
            Measure::Return { .. } => "return",
        }
    }

    /// Whether the system reports a reward with each step that its score is made of: a
    /// return's rewards, or a final cost's negated (an arm's angle error is read from its
    /// state, and its steps report none).
    pub fn reports_reward(&self) -> bool {
        !matches!(self, Measure::AngleError)
    }

    /// Whether smaller scores are better (errors and costs) or larger (returns).
    pub(crate) fn lower_is_better(&self) -> bool {
        !matches!(self, Measure::Return { .. })
    }

    /// The success threshold, if any.
    pub fn threshold(&self) -> Option<f64> {
        match self {
            Measure::AngleError => Some(SUCCESS_DEG),
            Measure::FinalCost { success_below, .. } => Some(*success_below),
            Measure::Return { success_at } => *success_at,
        }
    }

    /// Whether `score` is a success under this measure.
    pub fn is_success(&self, score: f64) -> bool {
        match (self.threshold(), self.lower_is_better()) {
            (Some(t), true) => score < t,
            (Some(t), false) => score >= t,
            (None, _) => false,
        }
    }

    /// A phrase for figures and messages, e.g. "test error (degrees)".
    pub fn label(&self) -> String {
        match self {
            Measure::AngleError => "test error (degrees)".into(),
            Measure::FinalCost { name, .. } => format!("test {name} (mean of the last steps)"),
            Measure::Return { .. } => "test return".into(),
        }
    }

    /// The success rule in words, e.g. "< 10°".
    pub fn success_rule(&self) -> String {
        match (self.threshold(), self.lower_is_better()) {
            (Some(t), true) if *self == Measure::AngleError => format!("< {t}°"),
            (Some(t), true) => format!("< {t}"),
            (Some(t), false) => format!("≥ {t}"),
            (None, _) => "none".into(),
        }
    }

    fn validate(&self) -> Result<()> {
        match self {
            Measure::AngleError => Ok(()),
            Measure::FinalCost {
                name,
                success_below,
            } => {
                let plain =
                    !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
                if !plain {
                    return Err(Error::invalid(format!(
                        "name must be a plain word of letters, digits and '_', got '{name}'"
                    )));
                }
                if !success_below.is_finite() {
                    return Err(Error::invalid(format!(
                        "success_below must be finite, got {success_below}"
                    )));
                }
                Ok(())
            }
            Measure::Return { success_at } => match success_at {
                Some(t) if !t.is_finite() => Err(Error::invalid(format!(
                    "success_at must be finite, got {t}"
                ))),
                _ => Ok(()),
            },
        }
    }
}
