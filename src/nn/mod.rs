//! Small fully connected networks, written by hand over `faer`'s matrix products (§9: for nets this
//! small, per-operation framework overhead dominates; see design §9's measurements).
//!
//! - [`Mlp`]: the paper's `Linear–ReLU–Linear–ReLU–Linear` perceptron, row-major weights.
//! - batched passes ([`Mlp::forward_batch`], [`Mlp::backward_batch`]) over a reusable
//!   [`MlpWorkspace`], one `sgemm` per layer and direction;
//! - [`Mlp::orthogonal`]: the paper's orthogonal initialisation;
//! - [`Adam`]: the paper's optimiser;
//! - flat parameter views for optimisers, checkpoints and gradient checks.

mod adam;
#[cfg(target_arch = "x86_64")]
mod amx;
mod batch;
mod gemm;
mod init;
mod mlp;
mod narrow;
mod params;
mod simd;

pub use adam::{Adam, AdamConfig};
pub use batch::MlpWorkspace;
pub(crate) use gemm::sgemm_f32;
pub use gemm::MatmulKernels;
pub use mlp::{Linear, Mlp};
