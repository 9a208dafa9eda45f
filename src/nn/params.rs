//! The parameters of an [`Mlp`] as one list of tensors or one flat vector: what the optimiser
//! steps, what a checkpoint stores and what a finite-difference gradient check perturbs.

use super::Mlp;
use crate::{Error, Result};

impl Mlp {
    /// The parameter tensors in a fixed order: for each layer its weight, then its bias.
    pub fn tensors(&self) -> impl Iterator<Item = &[f32]> {
        self.layers().iter().flat_map(|l| [l.weight(), l.bias()])
    }

    /// The parameter tensors, mutably, in the order of [`Mlp::tensors`].
    pub fn tensors_mut(&mut self) -> impl Iterator<Item = &mut [f32]> {
        self.params_mut().flat_map(|(weight, bias)| [weight, bias])
    }

    /// Sets every parameter to zero (a gradient accumulator between steps).
    pub fn fill_zero(&mut self) {
        self.tensors_mut().for_each(|t| t.fill(0.0));
    }

    /// All parameters in the order of [`Mlp::tensors`], concatenated.
    pub fn params_flat(&self) -> Vec<f32> {
        self.tensors().flatten().copied().collect()
    }

    /// Overwrites all parameters from a vector laid out as [`Mlp::params_flat`].
    pub fn set_params_flat(&mut self, flat: &[f32]) -> Result<()> {
        if flat.len() != self.n_params() {
            return Err(Error::invalid(format!(
                "a network of {} parameters cannot take {} values",
                self.n_params(),
                flat.len()
            )));
        }
        let mut offset = 0;
        for t in self.tensors_mut() {
            t.copy_from_slice(&flat[offset..offset + t.len()]);
            offset += t.len();
        }
        Ok(())
    }
}
