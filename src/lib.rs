//! sylva: generated, allocation-free dynamics for articulated machines.
//!
//! A machine is described in TOML (see `docs/model-format.md`); the build
//! script turns it into straight-line Rust for M(q), V(q, q̇), G(q), the
//! joint forces F(q, q̇), fused inverse dynamics and forward dynamics. The
//! built-in models live in [`models`]; any TOML can also be evaluated at run
//! time with [`InterpretedModel`] (feature `tooling`).
//!
//! ```
//! use sylva::FixedModel;
//! use sylva::models::feric8::Feric8;
//! let q = [0.0; 8];
//! let tau = Feric8.inverse_dynamics(&q, &[0.0; 8], &[0.0; 8]);
//! // at the home pose gravity is balanced by the tyre preload and the
//! // actuators alone hold the arm
//! assert!(tau[0].abs() < 1e-6);
//! ```
#![warn(missing_docs)]

extern crate self as sylva;

mod model;
mod slices;

pub use model::*;
pub use slices::{as_array, as_array_mut, write_matrix};

/// Built-in models generated from `model/*.toml` at build time.
#[allow(missing_docs)]
pub mod models {
    include!(concat!(env!("OUT_DIR"), "/sylva_models.rs"));
}

/// A built-in (generated) model by name.
pub fn builtin(name: &str) -> Option<&'static (dyn Model + Sync)> {
    models::ALL.iter().copied().find(|m| m.name() == name)
}

#[cfg(feature = "tooling")]
mod interpreted;
#[cfg(feature = "tooling")]
pub use interpreted::InterpretedModel;

#[cfg(feature = "tooling")]
pub mod cli;
#[cfg(feature = "tooling")]
pub mod sim;
#[cfg(feature = "tooling")]
pub mod urdf;
