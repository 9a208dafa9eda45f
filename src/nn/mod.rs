//! Small fully connected networks, written by hand over `matrixmultiply` (§9: for nets this
//! small, per-operation framework overhead dominates; see DESIGN §9's measurements).

mod mlp;

pub use mlp::{Linear, Mlp};
