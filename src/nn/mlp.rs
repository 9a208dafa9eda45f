//! The paper's `Linear–ReLU–Linear–ReLU–Linear` perceptrons.
//!
//! The fields are private so that the shapes are checked once, where a layer or a network is
//! built ([`Linear::from_parts`], [`Mlp::from_layers`], or the constructors that produce
//! consistent shapes by design), and every pass after that can rely on them. Parameter
//! *values* stay writable through slices ([`Mlp::tensors_mut`], [`Mlp::layer_params_mut`]),
//! which cannot change a length.

use crate::{Error, Result};

/// One affine layer `y = W x + b`.
///
/// `weight` is row-major `n_out × n_in` (row `o` holds the weights into output `o`), the layout
/// PyTorch uses, so checkpoints read the same way in both. Invariant: `weight` holds
/// `n_in · n_out` values and `bias` holds `n_out`.
#[derive(Debug, Clone, PartialEq)]
pub struct Linear {
    n_in: usize,
    n_out: usize,
    weight: Vec<f32>,
    bias: Vec<f32>,
}

impl Linear {
    /// A layer of zeros.
    pub fn zeros(n_in: usize, n_out: usize) -> Self {
        Linear {
            n_in,
            n_out,
            weight: vec![0.0; n_in * n_out],
            bias: vec![0.0; n_out],
        }
    }

    /// A layer from its weights (row-major `n_out × n_in`) and biases; fails, naming the
    /// tensor, unless they hold exactly `n_in · n_out` and `n_out` values.
    pub fn from_parts(n_in: usize, n_out: usize, weight: Vec<f32>, bias: Vec<f32>) -> Result<Self> {
        let Some(n_weights) = n_in.checked_mul(n_out) else {
            return Err(Error::invalid(format!(
                "a layer of {n_in} inputs and {n_out} outputs is too large"
            )));
        };
        if weight.len() != n_weights {
            return Err(Error::invalid(format!(
                "a {n_out}×{n_in} layer needs {n_weights} weights, got {}",
                weight.len()
            )));
        }
        if bias.len() != n_out {
            return Err(Error::invalid(format!(
                "a layer of {n_out} outputs needs {n_out} biases, got {}",
                bias.len()
            )));
        }
        Ok(Linear {
            n_in,
            n_out,
            weight,
            bias,
        })
    }

    /// Input width.
    #[inline]
    pub fn n_in(&self) -> usize {
        self.n_in
    }

    /// Output width.
    #[inline]
    pub fn n_out(&self) -> usize {
        self.n_out
    }

    /// The weights, row-major `n_out × n_in`.
    #[inline]
    pub fn weight(&self) -> &[f32] {
        &self.weight
    }

    /// The biases, one per output.
    #[inline]
    pub fn bias(&self) -> &[f32] {
        &self.bias
    }

    /// Weights and biases, mutably: as slices, so that their lengths stay what was checked.
    #[inline]
    pub(crate) fn params_mut(&mut self) -> (&mut [f32], &mut [f32]) {
        (&mut self.weight, &mut self.bias)
    }

    /// Number of trainable parameters.
    pub fn n_params(&self) -> usize {
        self.weight.len() + self.bias.len()
    }

    /// `out = W x + b` for a single input.
    pub fn forward_one(&self, x: &[f32], out: &mut [f32]) {
        debug_assert_eq!(x.len(), self.n_in);
        debug_assert_eq!(out.len(), self.n_out);
        for (o, (row, b)) in out
            .iter_mut()
            .zip(self.weight.chunks_exact(self.n_in).zip(&self.bias))
        {
            *o = b + row.iter().zip(x).map(|(w, v)| w * v).sum::<f32>();
        }
    }
}

/// A multilayer perceptron with ReLU between layers and a linear output layer.
///
/// Invariant: each layer takes as many inputs as the one before has outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    layers: Vec<Linear>,
}

impl Mlp {
    /// A network of zeros with the given layer widths, e.g. `[5, 100, 100, 2]`.
    pub fn zeros(sizes: &[usize]) -> Self {
        Mlp {
            layers: sizes
                .windows(2)
                .map(|w| Linear::zeros(w[0], w[1]))
                .collect(),
        }
    }

    /// A network of `layers`, input first; fails, naming the pair, where a layer does not take
    /// as many inputs as the one before it has outputs.
    pub fn from_layers(layers: Vec<Linear>) -> Result<Self> {
        for (i, pair) in layers.windows(2).enumerate() {
            if pair[0].n_out != pair[1].n_in {
                return Err(Error::invalid(format!(
                    "layer {i} has {} outputs but layer {} takes {} inputs",
                    pair[0].n_out,
                    i + 1,
                    pair[1].n_in
                )));
            }
        }
        Ok(Mlp { layers })
    }

    /// The layers, input first.
    #[inline]
    pub fn layers(&self) -> &[Linear] {
        &self.layers
    }

    /// Weights and biases of layer `i`, mutably (see [`Linear::params_mut`]).
    ///
    /// # Panics
    /// If `i` is not below `layers().len()`.
    #[inline]
    pub(crate) fn layer_params_mut(&mut self, i: usize) -> (&mut [f32], &mut [f32]) {
        self.layers[i].params_mut()
    }

    /// Weights and biases of every layer, mutably, input first.
    pub(crate) fn params_mut(&mut self) -> impl Iterator<Item = (&mut [f32], &mut [f32])> {
        self.layers.iter_mut().map(Linear::params_mut)
    }

    /// Layer widths, input first.
    pub fn sizes(&self) -> Vec<usize> {
        let mut sizes = vec![self.n_in()];
        sizes.extend(self.layers.iter().map(|l| l.n_out));
        sizes
    }

    /// Input width.
    pub fn n_in(&self) -> usize {
        self.layers.first().map_or(0, |l| l.n_in)
    }

    /// Output width.
    pub fn n_out(&self) -> usize {
        self.layers.last().map_or(0, |l| l.n_out)
    }

    /// Number of trainable parameters.
    pub fn n_params(&self) -> usize {
        self.layers.iter().map(Linear::n_params).sum()
    }

    /// Forward pass for a single input; simple and allocating, for tests and tools.
    pub fn forward_one(&self, x: &[f32]) -> Vec<f32> {
        let mut h = x.to_vec();
        let last = self.layers.len().saturating_sub(1);
        for (i, layer) in self.layers.iter().enumerate() {
            let mut out = vec![0.0; layer.n_out];
            layer.forward_one(&h, &mut out);
            if i < last {
                out.iter_mut().for_each(|v| *v = v.max(0.0));
            }
            h = out;
        }
        h
    }
}

#[cfg(test)]
mod tests {
    use super::{Linear, Mlp};

    #[test]
    fn from_parts_checks_the_lengths() {
        assert!(Linear::from_parts(2, 3, vec![0.0; 6], vec![0.0; 3]).is_ok());
        let short = Linear::from_parts(2, 3, vec![0.0; 5], vec![0.0; 3]).unwrap_err();
        assert_eq!(short.to_string(), "a 3×2 layer needs 6 weights, got 5");
        let bias = Linear::from_parts(2, 3, vec![0.0; 6], vec![0.0; 2]).unwrap_err();
        assert_eq!(
            bias.to_string(),
            "a layer of 3 outputs needs 3 biases, got 2"
        );
        assert!(Linear::from_parts(usize::MAX, 2, Vec::new(), vec![0.0; 2]).is_err());
    }

    #[test]
    fn from_layers_checks_that_the_widths_chain() {
        let chained = vec![Linear::zeros(4, 3), Linear::zeros(3, 2)];
        assert_eq!(Mlp::from_layers(chained).unwrap().sizes(), [4, 3, 2]);
        let broken = vec![Linear::zeros(4, 3), Linear::zeros(5, 2)];
        assert_eq!(
            Mlp::from_layers(broken).unwrap_err().to_string(),
            "layer 0 has 3 outputs but layer 1 takes 5 inputs"
        );
    }
}
