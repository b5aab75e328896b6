//! sylva-codegen: TOML machine description → symbolic Newton–Euler → Rust source.
//!
//! The pipeline is pure: [`load_machine`] / [`parse_machine`] give an immutable
//! [`Machine`]; [`generate`] turns a machine into Rust source text without
//! touching the disk; [`Builder`] is the thin build-script front end.
#![warn(missing_docs)]

mod builder;
mod crba;
mod dynamics;
mod emit;
pub mod expr;
mod generate;
mod kinematics;
mod ldlt;
mod machine;
mod parse;
mod reduce;
mod rnea;
mod scalar;

pub use builder::{BuildError, Builder, Written, write_if_changed};
pub use dynamics::{Dynamics, ldlt_solve};
pub use expr::{Expr, OpCount};
pub use generate::{Config, GenerateError, Generated, generate, type_name};
pub use kinematics::{
    Pose, Twist, body_poses, body_velocities, com_positions, gravity_potential, point_position,
    rigid_kinetic_energy,
};
pub use ldlt::Ldlt;
pub use machine::*;
pub use parse::{ModelError, load_machine, parse_machine};
pub use reduce::without_locked_joints;
pub use rnea::{BodyTerms, rnea, rnea_terms};
pub use scalar::{Scalar, add, cross, dot, mul_mm, mul_mtv, mul_mv, scale, sign};
