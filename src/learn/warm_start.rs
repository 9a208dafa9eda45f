//! Carrying a trained DDM across a PCA refit, so a warm start continues from the same function.
//!
//! Each trial refits PCA on all data (§4), and a new basis may rotate, flip or reorder the
//! components, so old encoder weights would read the new coefficients wrongly. Within the new
//! subspace `x ≈ μ_new + C_newᵀ y_new`, hence the old coefficients are an affine function of
//! the new ones, `y_old = T y_new + s` with `T = C_old C_newᵀ` and `s = C_old (μ_new − μ_old)`.
//! Folding that map into the encoder's first layer and its inverse into the decoder's last
//! layer leaves the model's frame-to-frame behaviour unchanged up to what the old subspace
//! could not represent.

use crate::ddm::Ddm;
use crate::pca::Pca;
use crate::Result;
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// Replaces `ddm`'s PCA by `new`, rewriting the encoder's first and the decoder's last layer so
/// that encodings and decodings of frames stay (almost) what they were.
pub(crate) fn carry_across_pca(ddm: &mut Ddm, new: Pca) -> Result<()> {
    let old = ddm.pca().clone();
    let (k, d) = (old.n_components(), old.input_dim());
    let t = basis_change(&old, &new); // k × k, row-major: T[i][j] = c_old_i · c_new_j
    let mean_shift: Vec<f64> = new
        .mean()
        .iter()
        .zip(old.mean())
        .map(|(a, b)| *a as f64 - *b as f64)
        .collect();
    let s = project(old.components(), &mean_shift, k, d); // C_old (μ_new − μ_old)
    let back: Vec<f64> = project(new.components(), &mean_shift, k, d)
        .into_iter()
        .map(|v| -v)
        .collect(); // C_new (μ_old − μ_new)
    ddm.set_pca(new)?;
    let [encoder, decoder, _] = ddm.nets_mut().nets_mut();
    if !encoder.layers().is_empty() {
        let (weight, bias) = encoder.layer_params_mut(0);
        fold_into_input(weight, bias, &t, &s, k);
    }
    if let Some(last) = decoder.layers().len().checked_sub(1) {
        let n_in = decoder.layers()[last].n_in();
        let (weight, bias) = decoder.layer_params_mut(last);
        fold_into_output(weight, bias, n_in, &t, &back, k);
    }
    Ok(())
}

/// `T = C_old C_newᵀ` in f64.
fn basis_change(old: &Pca, new: &Pca) -> Vec<f64> {
    let (k, d) = (old.n_components(), old.input_dim());
    let a: Vec<f64> = old.components().iter().map(|&v| v as f64).collect();
    let b: Vec<f64> = new.components().iter().map(|&v| v as f64).collect();
    let mut t = vec![0.0f64; k * k];
    let (a, b) = (
        MatRef::from_row_major_slice(&a, k, d),
        MatRef::from_row_major_slice(&b, k, d),
    );
    let product = MatMut::from_row_major_slice_mut(&mut t, k, k);
    matmul(product, Accum::Replace, a, b.transpose(), 1.0, Par::Seq);
    t
}

/// `C v` for row-major `C` (`k × d`).
fn project(components: &[f32], v: &[f64], k: usize, d: usize) -> Vec<f64> {
    (0..k)
        .map(|i| {
            components[i * d..(i + 1) * d]
                .iter()
                .zip(v)
                .map(|(c, x)| *c as f64 * x)
                .sum()
        })
        .collect()
}

/// A layer reading `y_old = T y_new + s` becomes one reading `y_new`: `W' = W T`, `b' = b + W s`.
///
/// `weight` is the layer's row-major `n_out × k` matrix and `bias` its `n_out` biases; both are
/// rewritten in place, so the layer keeps its shape.
fn fold_into_input(weight: &mut [f32], bias: &mut [f32], t: &[f64], s: &[f64], k: usize) {
    debug_assert_eq!(weight.len(), bias.len() * k);
    let mut folded = vec![0.0f32; weight.len()];
    for (o, b) in bias.iter_mut().enumerate() {
        let row = &weight[o * k..(o + 1) * k];
        for j in 0..k {
            folded[o * k + j] = (0..k).map(|i| row[i] as f64 * t[i * k + j]).sum::<f64>() as f32;
        }
        let shift: f64 = row.iter().zip(s).map(|(w, s)| *w as f64 * s).sum();
        *b = (*b as f64 + shift) as f32;
    }
    weight.copy_from_slice(&folded);
}

/// A layer writing `y_old` becomes one writing `y_new = Tᵀ y_old + c`: `W' = Tᵀ W`,
/// `b' = Tᵀ b + c`.
///
/// `weight` is the layer's row-major `k × n_in` matrix and `bias` its `k` biases; both are
/// rewritten in place, so the layer keeps its shape.
fn fold_into_output(
    weight: &mut [f32],
    bias: &mut [f32],
    n_in: usize,
    t: &[f64],
    c: &[f64],
    k: usize,
) {
    debug_assert_eq!((weight.len(), bias.len()), (k * n_in, k));
    let mut folded = vec![0.0f32; weight.len()];
    let mut folded_bias = vec![0.0f32; k];
    for j in 0..k {
        for h in 0..n_in {
            folded[j * n_in + h] = (0..k)
                .map(|i| t[i * k + j] * weight[i * n_in + h] as f64)
                .sum::<f64>() as f32;
        }
        folded_bias[j] = ((0..k).map(|i| t[i * k + j] * bias[i] as f64).sum::<f64>() + c[j]) as f32;
    }
    weight.copy_from_slice(&folded);
    bias.copy_from_slice(&folded_bias);
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::env::{Env, Pendulum, Preset};
    use rand::SeedableRng;

    fn frames_at(env: &mut Pendulum, angles: impl Iterator<Item = f64>) -> Vec<f32> {
        angles
            .flat_map(|a| {
                env.set_state(&[a, 0.0]).unwrap();
                env.render()
            })
            .collect()
    }

    #[test]
    fn encodings_survive_a_refit() {
        let mut env = Pendulum::new(Preset::Pendulum.env_config()).unwrap();
        let first = frames_at(&mut env, (0..300).map(|i| i as f64 * 0.021));
        let more = frames_at(&mut env, (0..600).map(|i| i as f64 * 0.0107 + 0.3));
        let mut all = first.clone();
        all.extend_from_slice(&more);
        let config = crate::learn::paper_ddm(Preset::Pendulum);
        let pca = Pca::fit(&first, 1600, config.pca_dim).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let system =
            crate::env::SystemSpec::preset(Preset::Pendulum, &Preset::Pendulum.env_config())
                .unwrap();
        let mut ddm = Ddm::new(&config, pca, &system, &mut rng).unwrap();
        let probe = frames_at(&mut env, (0..20).map(|i| i as f64 * 0.31));
        let before = ddm.encode_batch(&probe);
        let decoded_before = ddm.decode_batch(&before);
        carry_across_pca(&mut ddm, Pca::fit(&all, 1600, config.pca_dim).unwrap()).unwrap();
        let after = ddm.encode_batch(&probe);
        let scale = before.iter().map(|v| v.abs()).fold(0.0f32, f32::max);
        let drift = before
            .iter()
            .zip(&after)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(
            drift < 0.02 * scale,
            "encodings moved by {drift} (scale {scale})"
        );
        let decoded_after = ddm.decode_batch(&after);
        let err = decoded_before
            .iter()
            .zip(&decoded_after)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(err < 0.05, "decodings moved by {err}");
    }
}
