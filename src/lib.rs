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
//! use sylva::models::feric8::{self, Feric8};
//!
//! // FERIC at its home pose q = 0, at rest.
//! let (q, qd) = ([0.0; 8], [0.0; 8]);
//! // Inverse dynamics: the generalized forces that hold the pose.
//! let tau = Feric8.inverse_dynamics(&q, &qd, &[0.0; 8]);
//! // The tyre preload balances the base, the swing axis is vertical and the
//! // head hangs straight down: only the boom and stick carry the arm.
//! for (i, c) in feric8::COORDINATES.iter().enumerate() {
//!     match c.name {
//!         "boom" | "stick" => assert!(tau[i] > 1e4, "{}: {}", c.name, tau[i]),
//!         _ => assert!(tau[i].abs() < 1e-6, "{}: {}", c.name, tau[i]),
//!     }
//! }
//! // Forward dynamics with those forces: the machine stays at rest.
//! let qdd = Feric8.forward_dynamics(&q, &qd, &tau);
//! assert!(qdd.iter().all(|a| a.abs() < 1e-9));
//! ```
#![warn(missing_docs)]
#![cfg_attr(not(feature = "std"), no_std)]

extern crate self as sylva;

pub mod lanes;
pub mod math;
mod model;
mod slices;

pub use lanes::Lanes;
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
pub mod data;
#[cfg(feature = "tooling")]
pub mod diagnose;
#[cfg(feature = "tooling")]
pub mod estimate;
#[cfg(feature = "tooling")]
pub mod excite;
#[cfg(feature = "tooling")]
pub mod plot;
#[cfg(feature = "tooling")]
pub mod sim;
#[cfg(feature = "tooling")]
pub mod urdf;
#[cfg(feature = "tooling")]
pub mod validate;
#[cfg(feature = "tooling")]
pub mod valve;
#[cfg(feature = "tooling")]
pub mod workspace;
