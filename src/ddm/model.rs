//! The deep dynamical model (paper §3, eq. 3): PCA front end, encoder, decoder and predictor.

use rand::Rng;

use super::{DdmConfig, PredictorInput};
use crate::env::SystemSpec;
use crate::nn::{Mlp, MlpWorkspace};
use crate::pca::Pca;
use crate::{Error, Result};

/// The three networks of the DDM. The same type holds their gradients during training.
///
/// Invariant: the widths are those a [`DdmConfig`] implies for some number of controls, so the
/// encoder's output, the decoder's input and the predictor's output agree, and the predictor
/// reads a row laid out as `input` says. The fields are private so that this is checked
/// once, where the networks are built ([`DdmNets::orthogonal`], [`DdmNets::from_parts`],
/// [`DdmNets::zeros_like`]); the training loss and the checkpoint writer rely on it.
#[derive(Debug, Clone, PartialEq)]
pub struct DdmNets {
    /// `f_enc`: PCA coefficients → z (eq. 3a).
    encoder: Mlp,
    /// `f_dec`: z → PCA coefficients (eq. 3b, 3d).
    decoder: Mlp,
    /// `f_pred`: `(z_{t−1}, z_t, u_t/u_max)` → ẑ_{t+1} (eq. 3c), laid out by `input`.
    predictor: Mlp,
    /// The predictor's input layout, kept with the networks so that the loss, which sees
    /// only them, lays out its rows the way the model does.
    input: PredictorInput,
}

impl DdmNets {
    /// Orthogonally initialised networks with zero biases (paper §3.3).
    pub fn orthogonal<R: Rng + ?Sized>(config: &DdmConfig, n_u: usize, rng: &mut R) -> Self {
        DdmNets {
            encoder: Mlp::orthogonal(&config.encoder_sizes(), rng),
            decoder: Mlp::orthogonal(&config.decoder_sizes(), rng),
            predictor: Mlp::orthogonal(&config.predictor_sizes(n_u), rng),
            input: config.predictor_input(n_u),
        }
    }

    /// Networks built elsewhere (read from a file, say); fails, naming the network, unless
    /// each has the widths `config` implies for `n_u` controls.
    pub fn from_parts(
        config: &DdmConfig,
        n_u: usize,
        encoder: Mlp,
        decoder: Mlp,
        predictor: Mlp,
    ) -> Result<Self> {
        let expected = [
            ("encoder", config.encoder_sizes()),
            ("decoder", config.decoder_sizes()),
            ("predictor", config.predictor_sizes(n_u)),
        ];
        for ((name, want), net) in expected.iter().zip([&encoder, &decoder, &predictor]) {
            if net.sizes() != want {
                return Err(Error::invalid(format!(
                    "the {name} has widths {:?} but the configuration implies {want:?}",
                    net.sizes()
                )));
            }
        }
        Ok(DdmNets {
            encoder,
            decoder,
            predictor,
            input: config.predictor_input(n_u),
        })
    }

    /// Networks of zeros shaped like `self` (a gradient accumulator).
    pub fn zeros_like(&self) -> Self {
        DdmNets {
            encoder: Mlp::zeros(&self.encoder.sizes()),
            decoder: Mlp::zeros(&self.decoder.sizes()),
            predictor: Mlp::zeros(&self.predictor.sizes()),
            input: self.input,
        }
    }

    /// `f_enc`: PCA coefficients → z (eq. 3a).
    pub fn encoder(&self) -> &Mlp {
        &self.encoder
    }

    /// `f_dec`: z → PCA coefficients (eq. 3b, 3d).
    pub fn decoder(&self) -> &Mlp {
        &self.decoder
    }

    /// `f_pred`: `(z_{t−1}, z_t, u_t/u_max)` → ẑ_{t+1} (eq. 3c), its input laid out by
    /// [`DdmNets::predictor_input`].
    pub fn predictor(&self) -> &Mlp {
        &self.predictor
    }

    /// The layout of the predictor's input row.
    pub(crate) fn predictor_input(&self) -> PredictorInput {
        self.input
    }

    /// The networks in their fixed order: encoder, decoder, predictor.
    pub fn nets(&self) -> [&Mlp; 3] {
        [&self.encoder, &self.decoder, &self.predictor]
    }

    /// The networks, mutably, in the order of [`DdmNets::nets`]: for the crate's own passes
    /// that write weights or gradients in place. Only within the crate, because assigning a
    /// network of other widths through it would break the invariant the constructors checked;
    /// callers change values, never shapes.
    pub(crate) fn nets_mut(&mut self) -> [&mut Mlp; 3] {
        [&mut self.encoder, &mut self.decoder, &mut self.predictor]
    }

    /// The parameter tensors of the three networks in the order of [`DdmNets::params_flat`]
    /// (what an optimiser pairs with a gradient of the same shape).
    pub fn tensors(&self) -> impl Iterator<Item = &[f32]> {
        self.nets().into_iter().flat_map(Mlp::tensors)
    }

    /// The parameter tensors, mutably, in the order of [`DdmNets::tensors`].
    pub fn tensors_mut(&mut self) -> impl Iterator<Item = &mut [f32]> {
        self.nets_mut().into_iter().flat_map(Mlp::tensors_mut)
    }

    /// Trainable parameters of all three networks.
    pub fn n_params(&self) -> usize {
        self.nets().iter().map(|n| n.n_params()).sum()
    }

    /// All parameters, encoder then decoder then predictor, flattened.
    pub fn params_flat(&self) -> Vec<f32> {
        self.nets().iter().flat_map(|n| n.params_flat()).collect()
    }

    /// Overwrites all parameters from the layout of [`DdmNets::params_flat`].
    pub fn set_params_flat(&mut self, flat: &[f32]) -> Result<()> {
        if flat.len() != self.n_params() {
            return Err(Error::invalid(format!(
                "the DDM has {} parameters, got {} values",
                self.n_params(),
                flat.len()
            )));
        }
        let mut offset = 0;
        for net in self.nets_mut() {
            let n = net.n_params();
            net.set_params_flat(&flat[offset..offset + n])?;
            offset += n;
        }
        Ok(())
    }

    /// Sets every parameter to zero.
    pub fn fill_zero(&mut self) {
        self.nets_mut().into_iter().for_each(Mlp::fill_zero);
    }
}

/// A deep dynamical model: frames are projected by a fixed [`Pca`], encoded to low-dimensional
/// features, predicted forward from two features and a torque, and decoded back to frames.
///
/// ## Reference
/// Paper §3.1, eq. 3: `z_t = f_enc(x_t)`, `x̃_t = f_dec(z_t)`,
/// `ẑ_{t+1} = f_pred(z_{t−1}, z_t, u_t)`, `x̂_{t+1} = f_dec(ẑ_{t+1})`; design §5. The
/// predictor sees the torque divided by its limit (§8), so that all its inputs are O(1).
#[derive(Debug, Clone, PartialEq)]
pub struct Ddm {
    pub(crate) config: DdmConfig,
    pub(crate) system: SystemSpec,
    pub(crate) pca: Pca,
    pub(crate) nets: DdmNets,
    pub(crate) trained_with: Option<super::TrainConfig>,
    /// The reward head fitted on this model's features, where the system reports a reward.
    pub(crate) reward: Option<super::RewardHead>,
    /// Models trained on the same data from other initialisations, which its controller
    /// plans beside it (an ensemble, design §6); none for a model of its own.
    pub(crate) companions: Vec<Ddm>,
}

impl Ddm {
    /// A fresh model of `system` (its frames' side and its torque limits) over a fitted `pca`,
    /// orthogonally initialised from `rng`.
    pub fn new<R: Rng + ?Sized>(
        config: &DdmConfig,
        pca: Pca,
        system: &SystemSpec,
        rng: &mut R,
    ) -> Result<Self> {
        config.validate()?;
        system.validate()?;
        let image_side = system.image_side;
        if pca.n_components() != config.pca_dim {
            return Err(Error::invalid(format!(
                "pca_dim is {} but the PCA has {} components",
                config.pca_dim,
                pca.n_components()
            )));
        }
        if pca.input_dim() != image_side * image_side {
            return Err(Error::invalid(format!(
                "the PCA takes frames of {} pixels, not {image_side}×{image_side}",
                pca.input_dim()
            )));
        }
        if pca.blur() != system.frame_blur {
            return Err(Error::invalid(format!(
                "the PCA sees frames blurred by {} pixels, the system's camera by {}: fit it \
                 with the system's frame_blur",
                pca.blur(),
                system.frame_blur
            )));
        }
        let nets = DdmNets::orthogonal(config, system.n_controls, rng);
        Ok(Ddm {
            config: config.clone(),
            system: system.clone(),
            pca,
            nets,
            trained_with: None,
            reward: None,
            companions: Vec::new(),
        })
    }

    /// The architecture.
    pub fn config(&self) -> &DdmConfig {
        &self.config
    }

    /// The system the model was built for.
    pub fn system(&self) -> &SystemSpec {
        &self.system
    }

    /// Side of the square frames the model reads and writes.
    pub fn image_side(&self) -> usize {
        self.system.image_side
    }

    /// The PCA front end.
    pub fn pca(&self) -> &Pca {
        &self.pca
    }

    /// The three networks.
    pub fn nets(&self) -> &DdmNets {
        &self.nets
    }

    /// The predictor `f_pred`, whose input is `(z_{t−1}, z_t, u_t / u_max)` or, with the
    /// previous torque, `(z_{t−1}, z_t, u_{t−1} / u_max, u_t / u_max)`
    /// ([`Ddm::predictor_input`]).
    pub fn predictor(&self) -> &Mlp {
        self.nets.predictor()
    }

    /// The layout of the predictor's input row.
    pub(crate) fn predictor_input(&self) -> PredictorInput {
        self.nets.predictor_input()
    }

    /// The torque limits the predictor's control input is divided by.
    pub fn u_max(&self) -> &[f64] {
        &self.system.u_max
    }

    /// Number of controls.
    pub fn n_controls(&self) -> usize {
        self.system.n_controls
    }

    /// Dimension of z.
    pub fn z_dim(&self) -> usize {
        self.config.z_dim
    }

    /// Trainable parameters of the three networks (the PCA is fitted, not trained).
    pub fn n_params(&self) -> usize {
        self.nets.n_params()
    }

    /// The training configuration of the last [`train`](super::train) on this model.
    pub fn trained_with(&self) -> Option<&super::TrainConfig> {
        self.trained_with.as_ref()
    }

    /// The reward head fitted on this model's features ([`super::fit_reward_head`]), if any.
    pub fn reward(&self) -> Option<&super::RewardHead> {
        self.reward.as_ref()
    }

    /// The same model with `head` as its reward head (`None` removes it). The head must read
    /// this model's features and inputs.
    pub fn with_reward(mut self, head: Option<super::RewardHead>) -> Result<Self> {
        if let Some(head) = &head {
            let width = super::RewardHead::input(self.z_dim(), self.n_controls()).width();
            if head.net().n_in() != width {
                return Err(Error::invalid(format!(
                    "the reward head reads {} values, this model's periods have {width}",
                    head.net().n_in()
                )));
            }
        }
        self.reward = head;
        Ok(self)
    }

    /// The models trained beside this one that its controller plans with too (design §6).
    pub fn companions(&self) -> &[Ddm] {
        &self.companions
    }

    /// This model and its companions, in the order their features lie in a plan's.
    pub fn members(&self) -> impl Iterator<Item = &Ddm> {
        std::iter::once(self).chain(&self.companions)
    }

    /// The same model with `companions` to plan beside it: models of the same system, each
    /// with no companions of its own, and a reward head where this one has one.
    pub fn with_companions(mut self, companions: Vec<Ddm>) -> Result<Self> {
        for (j, other) in companions.iter().enumerate() {
            let what = |why: &str| Error::invalid(format!("companion {}: {why}", j + 1));
            if other.system != self.system {
                return Err(what("it models another system"));
            }
            if !other.companions.is_empty() {
                return Err(what("it has companions of its own"));
            }
            if other.reward.is_some() != self.reward.is_some() {
                return Err(what("one of the two has a reward head, the other none"));
            }
        }
        self.companions = companions;
        Ok(self)
    }

    /// The feature a plan reads for `frame`: every member's encoding of it, end to end (this
    /// model's alone where it has no companions).
    pub fn plan_features(&self, frame: &[f32]) -> Vec<f32> {
        self.members().flat_map(|m| m.encode(frame)).collect()
    }

    /// `z = f_enc(PCA(x))` for one frame of `side²` pixels.
    pub fn encode(&self, frame: &[f32]) -> Vec<f32> {
        self.encode_batch(frame)
    }

    /// Encodes `n` frames (`n × side²`) to `n × z_dim`.
    pub fn encode_batch(&self, frames: &[f32]) -> Vec<f32> {
        let projected = self.pca.transform_batch(frames);
        let n = projected.len() / self.config.pca_dim;
        let mut ws = MlpWorkspace::new();
        self.nets
            .encoder()
            .forward_batch(&projected, n, &mut ws)
            .to_vec()
    }

    /// `x̃ = PCA⁻¹(f_dec(z))`: the frame a feature stands for.
    pub fn decode(&self, z: &[f32]) -> Vec<f32> {
        self.decode_batch(z)
    }

    /// Decodes `n` features (`n × z_dim`) to `n × side²` frames.
    pub(crate) fn decode_batch(&self, z: &[f32]) -> Vec<f32> {
        let n = z.len() / self.config.z_dim;
        let mut ws = MlpWorkspace::new();
        let coefficients = self.nets.decoder().forward_batch(z, n, &mut ws);
        self.pca.inverse_batch(coefficients)
    }

    /// The predictor's control input: each torque divided by its limit.
    pub(crate) fn normalize_control(&self, u: &[f64]) -> Vec<f32> {
        u.iter()
            .zip(&self.system.u_max)
            .map(|(u, m)| (u / m) as f32)
            .collect()
    }

    /// Whether the predictor also reads the previous torque ([`DdmConfig::previous_torque`]).
    pub fn uses_previous_torque(&self) -> bool {
        self.config.previous_torque
    }

    /// The predictor's control input for torques in N·m: `u_t / u_max`, preceded by
    /// `u_{t−1} / u_max` when the model reads the previous torque
    /// ([`PredictorInput::extend_controls`]).
    pub(crate) fn control_input(&self, u_prev: &[f64], u: &[f64]) -> Vec<f32> {
        let layout = self.predictor_input();
        let mut input = Vec::with_capacity(layout.control_width());
        let (u_prev, u) = (self.normalize_control(u_prev), self.normalize_control(u));
        layout.extend_controls(&u_prev, &u, &mut input);
        input
    }

    /// `ẑ_{t+1} = f_pred(z_{t−1}, z_t, u_t / u_max)` for a torque `u` in N·m (eq. 3c);
    /// `u_prev`, the torque of the period before (0 at rest), is read only by a model with
    /// [`DdmConfig::previous_torque`].
    ///
    /// # Panics
    /// If `z_prev` or `z_now` does not hold [`Ddm::z_dim`] values, or `u` (and, with the
    /// previous torque, `u_prev`) fewer than [`Ddm::n_controls`].
    pub fn predict(&self, z_prev: &[f32], z_now: &[f32], u_prev: &[f64], u: &[f64]) -> Vec<f32> {
        let layout = self.predictor_input();
        let mut input = vec![0.0; layout.width()];
        layout.write(z_prev, z_now, &self.control_input(u_prev, u), &mut input);
        let mut z_next = self.nets.predictor().forward_one(&input);
        layout.add_guess(z_prev, z_now, &mut z_next);
        z_next
    }

    /// Open-loop prediction: from frames `x_{t−1}`, `x_t`, the torque `u_prev` applied
    /// between them, and torques `u_t … u_{t+K−1}`, the predicted features
    /// `ẑ_{t+1} … ẑ_{t+K}` (each fed back as input; paper Fig. 3).
    pub(crate) fn rollout_latent(
        &self,
        frame_prev: &[f32],
        frame_now: &[f32],
        u_prev: &[f64],
        controls: &[Vec<f64>],
    ) -> Vec<Vec<f32>> {
        let mut z_prev = self.encode(frame_prev);
        let mut z_now = self.encode(frame_now);
        let mut u_prev = u_prev.to_vec();
        let mut out = Vec::with_capacity(controls.len());
        for u in controls {
            let z_next = self.predict(&z_prev, &z_now, &u_prev, u);
            out.push(z_next.clone());
            z_prev = std::mem::replace(&mut z_now, z_next);
            u_prev.clone_from(u);
        }
        out
    }

    /// Open-loop predicted frames `x̂_{t+1} … x̂_{t+K}` (see [`Ddm::rollout_latent`]).
    pub fn rollout(
        &self,
        frame_prev: &[f32],
        frame_now: &[f32],
        u_prev: &[f64],
        controls: &[Vec<f64>],
    ) -> Vec<Vec<f32>> {
        self.rollout_latent(frame_prev, frame_now, u_prev, controls)
            .iter()
            .map(|z| self.decode(z))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn from_parts_takes_the_configured_widths_only() {
        let config = DdmConfig {
            pca_dim: 6,
            z_dim: 2,
            hidden: 5,
            pred_hidden: 4,
            previous_torque: false,
            predict_change: false,
        };
        let nets = DdmNets::orthogonal(&config, 1, &mut ChaCha8Rng::seed_from_u64(1));
        let [encoder, decoder, predictor] = nets.nets().map(Mlp::clone);
        let rebuilt = DdmNets::from_parts(
            &config,
            1,
            encoder.clone(),
            decoder.clone(),
            predictor.clone(),
        );
        assert_eq!(rebuilt.unwrap(), nets);
        let err = DdmNets::from_parts(&config, 2, encoder, decoder, predictor).unwrap_err();
        assert_eq!(
            err.to_string(),
            "the predictor has widths [5, 4, 4, 2] but the configuration implies [6, 4, 4, 2]"
        );
    }
}
