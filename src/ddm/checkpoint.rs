//! A trained model on disk: one folder with `weights.safetensors` (every network tensor and the
//! PCA mean and components) and `model.json` (format version, configurations, sizes, parameter
//! count, and the spec of the system it was trained on: its torque limits, image side, name).
//!
//! Tensor names follow PyTorch's `state_dict` (`encoder.0.weight` is `n_out × n_in`), so the
//! file loads into an equivalent `nn.Sequential` by name.

use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use super::{Ddm, DdmConfig, DdmNets, RewardFit, RewardHead, TrainConfig};
use crate::env::SystemSpec;
use crate::nn::{Linear, Mlp};
use crate::pca::Pca;
use crate::{Error, Result};

/// Version of the checkpoint layout; bumped on any incompatible change (2: the system's spec
/// instead of a preset, image side and torque limits).
pub(crate) const MODEL_FORMAT_VERSION: u32 = 2;

const WEIGHTS: &str = "weights.safetensors";
const META: &str = "model.json";

/// Layer widths of the three networks, input first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct NetSizes {
    encoder: Vec<usize>,
    decoder: Vec<usize>,
    predictor: Vec<usize>,
}

/// The contents of `model.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelMeta {
    format_version: u32,
    system: SystemSpec,
    ddm: DdmConfig,
    train: Option<TrainConfig>,
    sizes: NetSizes,
    n_params: usize,
    /// The reward head's widths and standardisation, where the model has one (its tensors are
    /// `reward.*`); absent from models saved before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    reward: Option<RewardMeta>,
    /// How many companion models lie beside it in `member-1/`, `member-2/`, … (design §6);
    /// absent for none.
    #[serde(default, skip_serializing_if = "is_zero")]
    companions: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// The folder of companion `j` (from 1) inside a model's folder.
fn companion_dir(dir: &Path, j: usize) -> std::path::PathBuf {
    dir.join(format!("member-{j}"))
}

/// What `model.json` records of a reward head beside its tensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RewardMeta {
    sizes: Vec<usize>,
    mean: f64,
    scale: f64,
    goal_scale: f64,
    fit: RewardFit,
}

/// A tensor ready to be written: name, shape, dtype and little-endian bytes.
struct Owned {
    name: String,
    shape: Vec<usize>,
    dtype: Dtype,
    bytes: Vec<u8>,
}

fn f32_tensor(name: String, shape: Vec<usize>, data: &[f32]) -> Owned {
    Owned {
        name,
        shape,
        dtype: Dtype::F32,
        bytes: data.iter().flat_map(|v| v.to_le_bytes()).collect(),
    }
}

fn net_tensors(prefix: &str, mlp: &Mlp, out: &mut Vec<Owned>) {
    for (i, layer) in mlp.layers().iter().enumerate() {
        // Linear layers sit at even indices of Sequential(Linear, ReLU, Linear, ReLU, Linear).
        let at = 2 * i;
        out.push(f32_tensor(
            format!("{prefix}.{at}.weight"),
            vec![layer.n_out(), layer.n_in()],
            layer.weight(),
        ));
        out.push(f32_tensor(
            format!("{prefix}.{at}.bias"),
            vec![layer.n_out()],
            layer.bias(),
        ));
    }
}

impl Ddm {
    /// Writes the model into folder `dir` (created if missing), its companions into
    /// `member-1/`, `member-2/`, … inside it.
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        for (j, companion) in self.companions.iter().enumerate() {
            companion.save(&companion_dir(dir, j + 1))?;
        }
        let mut tensors = Vec::new();
        net_tensors("encoder", self.nets.encoder(), &mut tensors);
        net_tensors("decoder", self.nets.decoder(), &mut tensors);
        net_tensors("predictor", self.nets.predictor(), &mut tensors);
        if let Some(head) = &self.reward {
            net_tensors("reward", head.net(), &mut tensors);
        }
        let (d, k) = (self.pca.input_dim(), self.pca.n_components());
        tensors.push(f32_tensor("pca.mean".into(), vec![d], self.pca.mean()));
        tensors.push(f32_tensor(
            "pca.components".into(),
            vec![k, d],
            self.pca.components(),
        ));
        tensors.push(Owned {
            name: "pca.explained_variance".into(),
            shape: vec![k],
            dtype: Dtype::F64,
            bytes: self
                .pca
                .explained_variance()
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect(),
        });
        if self.pca.blur() > 0.0 {
            tensors.push(f32_tensor(
                "pca.blur_gain".into(),
                vec![1],
                &[self.pca.blur_gain()],
            ));
        }
        let weights_path = dir.join(WEIGHTS);
        let views = tensors
            .iter()
            .map(|t| {
                TensorView::new(t.dtype, t.shape.clone(), &t.bytes).map(|v| (t.name.clone(), v))
            })
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|e| Error::invalid(format!("{}: {e}", weights_path.display())))?;
        let bytes = safetensors::serialize(views, None)
            .map_err(|e| Error::invalid(format!("{}: {e}", weights_path.display())))?;
        std::fs::write(&weights_path, bytes).map_err(|e| Error::io(&weights_path, e))?;
        let meta = ModelMeta {
            format_version: MODEL_FORMAT_VERSION,
            system: self.system.clone(),
            ddm: self.config.clone(),
            train: self.trained_with.clone(),
            sizes: NetSizes {
                encoder: self.nets.encoder().sizes(),
                decoder: self.nets.decoder().sizes(),
                predictor: self.nets.predictor().sizes(),
            },
            n_params: self.n_params(),
            reward: self.reward.as_ref().map(|head| RewardMeta {
                sizes: head.net().sizes(),
                mean: head.mean(),
                scale: head.scale(),
                goal_scale: head.goal_scale(),
                fit: *head.fit(),
            }),
            companions: self.companions.len(),
        };
        let meta_path = dir.join(META);
        let json = serde_json::to_string_pretty(&meta)
            .map_err(|e| Error::invalid(format!("{}: {e}", meta_path.display())))?;
        std::fs::write(&meta_path, json + "\n").map_err(|e| Error::io(&meta_path, e))
    }

    /// Reads a model folder written by [`Ddm::save`], checking the format version and that every
    /// tensor has the shape the configuration implies.
    pub fn load(dir: &Path) -> Result<Ddm> {
        let meta_path = dir.join(META);
        let text = std::fs::read_to_string(&meta_path).map_err(|e| Error::io(&meta_path, e))?;
        let corrupt = |path: &Path, message: String| Error::Corrupt {
            path: path.to_path_buf(),
            message,
        };
        let meta = serde_json::from_str(&text)
            .map(blur_of_the_camera)
            .and_then(serde_json::from_value::<ModelMeta>)
            .map_err(|e| corrupt(&meta_path, e.to_string()))?;
        check_meta(&meta).map_err(|m| corrupt(&meta_path, m))?;

        let weights_path = dir.join(WEIGHTS);
        let bytes = std::fs::read(&weights_path).map_err(|e| Error::io(&weights_path, e))?;
        let file = SafeTensors::deserialize(&bytes)
            .map_err(|e| corrupt(&weights_path, format!("not a valid safetensors file: {e}")))?;
        let read = |name: &str, shape: &[usize], dtype: Dtype| -> Result<Vec<u8>> {
            let view = file
                .tensor(name)
                .map_err(|_| corrupt(&weights_path, format!("tensor '{name}' is missing")))?;
            if view.dtype() != dtype || view.shape() != shape {
                return Err(corrupt(
                    &weights_path,
                    format!(
                        "tensor '{name}' is {:?} {:?}, expected {dtype:?} {shape:?}",
                        view.dtype(),
                        view.shape()
                    ),
                ));
            }
            Ok(view.data().to_vec())
        };
        let as_f32 = |b: Vec<u8>| -> Vec<f32> {
            b.chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect()
        };
        // `read` checks each tensor's shape against `sizes`, and `check_meta` matched `sizes` to
        // the configuration; the constructors hold the networks to both, so a failure of theirs
        // here would mean a file this code cannot have written.
        let in_weights = |e: Error| corrupt(&weights_path, e.to_string());
        let read_net = |prefix: &str, sizes: &[usize]| -> Result<Mlp> {
            let layers = sizes
                .windows(2)
                .enumerate()
                .map(|(i, w)| {
                    let (n_in, n_out, at) = (w[0], w[1], 2 * i);
                    let weight =
                        read(&format!("{prefix}.{at}.weight"), &[n_out, n_in], Dtype::F32)?;
                    let bias = read(&format!("{prefix}.{at}.bias"), &[n_out], Dtype::F32)?;
                    Linear::from_parts(n_in, n_out, as_f32(weight), as_f32(bias))
                        .map_err(in_weights)
                })
                .collect::<Result<Vec<_>>>()?;
            Mlp::from_layers(layers).map_err(in_weights)
        };
        let nets = DdmNets::from_parts(
            &meta.ddm,
            meta.system.n_controls,
            read_net("encoder", &meta.sizes.encoder)?,
            read_net("decoder", &meta.sizes.decoder)?,
            read_net("predictor", &meta.sizes.predictor)?,
        )
        .map_err(in_weights)?;
        let reward = match &meta.reward {
            Some(r) => Some(
                RewardHead::from_parts(
                    read_net("reward", &r.sizes)?,
                    meta.ddm.z_dim,
                    meta.system.n_controls,
                    r.mean,
                    r.scale,
                    r.goal_scale,
                    r.fit,
                )
                .map_err(in_weights)?,
            ),
            None => None,
        };
        let (d, k) = (meta.system.frame_len(), meta.ddm.pca_dim);
        let mean = as_f32(read("pca.mean", &[d], Dtype::F32)?);
        let components = as_f32(read("pca.components", &[k, d], Dtype::F32)?);
        let variance = read("pca.explained_variance", &[k], Dtype::F64)?
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect();
        let blur_gain = if meta.system.frame_blur > 0.0 {
            as_f32(read("pca.blur_gain", &[1], Dtype::F32)?)[0]
        } else {
            1.0
        };
        let all_finite = nets.params_flat().iter().all(|v| v.is_finite())
            && reward
                .iter()
                .all(|head| head.net().tensors().flatten().all(|v| v.is_finite()))
            && mean.iter().chain(&components).all(|v| v.is_finite());
        if !all_finite {
            return Err(corrupt(
                &weights_path,
                "holds NaN or infinite weights".into(),
            ));
        }
        let pca = Pca::from_parts(d, mean, components, variance)
            .with_blur(meta.system.frame_blur, blur_gain)
            .map_err(in_weights)?;
        let companions = (1..=meta.companions)
            .map(|j| Ddm::load(&companion_dir(dir, j)))
            .collect::<Result<Vec<_>>>()?;
        Ddm {
            config: meta.ddm,
            system: meta.system,
            pca,
            nets,
            trained_with: meta.train,
            reward,
            companions: Vec::new(),
        }
        .with_companions(companions)
        .map_err(|e| corrupt(&meta_path, e.to_string()))
    }
}

/// `model.json` as today's: a model saved before the camera's blur was the system's
/// (`system.frame_blur`) kept it as `ddm.pca_blur`.
fn blur_of_the_camera(mut meta: serde_json::Value) -> serde_json::Value {
    let blur = meta
        .get_mut("ddm")
        .and_then(serde_json::Value::as_object_mut)
        .and_then(|ddm| ddm.remove("pca_blur"));
    if let (Some(blur), Some(system)) = (
        blur,
        meta.get_mut("system")
            .and_then(serde_json::Value::as_object_mut),
    ) {
        system.insert("frame_blur".into(), blur);
    }
    meta
}

/// The checks of `model.json` on its own: version, configurations and derived sizes.
fn check_meta(meta: &ModelMeta) -> std::result::Result<(), String> {
    if meta.format_version != MODEL_FORMAT_VERSION {
        return Err(format!(
            "model format version {} is not the supported {MODEL_FORMAT_VERSION}",
            meta.format_version
        ));
    }
    meta.ddm.validate().map_err(|e| e.to_string())?;
    if let Some(train) = &meta.train {
        train.validate().map_err(|e| e.to_string())?;
    }
    meta.system.validate().map_err(|e| format!("system.{e}"))?;
    let n_u = meta.system.n_controls;
    let expected = NetSizes {
        encoder: meta.ddm.encoder_sizes().to_vec(),
        decoder: meta.ddm.decoder_sizes().to_vec(),
        predictor: meta.ddm.predictor_sizes(n_u).to_vec(),
    };
    if meta.sizes != expected {
        return Err(format!(
            "network sizes {:?} do not match the configuration, which implies {expected:?}",
            meta.sizes
        ));
    }
    if meta.n_params != meta.ddm.n_params(n_u) {
        return Err(format!(
            "n_params {} does not match the configuration's {}",
            meta.n_params,
            meta.ddm.n_params(n_u)
        ));
    }
    if meta.system.frame_len() < meta.ddm.pca_dim {
        return Err(format!(
            "image_side {} cannot hold {} principal components",
            meta.system.image_side, meta.ddm.pca_dim
        ));
    }
    Ok(())
}
