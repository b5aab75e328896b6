//! The file format as plain serde structs (first parsing pass).
//!
//! Field names are the TOML keys; see `docs/model-format.md`.

use std::collections::BTreeMap;

use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFile {
    pub machine: RawHeader,
    pub gravity: Option<RawGravity>,
    pub base: Option<RawBase>,
    #[serde(default)]
    pub link: Vec<RawLink>,
    #[serde(default)]
    pub payload: Vec<RawPayload>,
    #[serde(default)]
    pub coupling: Vec<RawCoupling>,
    #[serde(default)]
    pub variant: Vec<RawVariant>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawHeader {
    pub name: String,
    #[serde(default)]
    pub description: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawGravity {
    pub g: Option<f64>,
    pub slope_roll: Option<f64>,
    pub slope_roll_deg: Option<f64>,
    pub slope_pitch: Option<f64>,
    pub slope_pitch_deg: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawInertia {
    pub ixx: f64,
    pub iyy: f64,
    pub izz: f64,
    #[serde(default)]
    pub ixy: f64,
    #[serde(default)]
    pub iyz: f64,
    #[serde(default)]
    pub izx: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawBaseSd {
    pub bounce: Option<f64>,
    pub roll: Option<f64>,
    pub pitch: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawBase {
    pub mass: f64,
    pub com: Option<[f64; 3]>,
    pub inertia: RawInertia,
    pub dofs: Vec<String>,
    pub stiffness: Option<RawBaseSd>,
    pub damping: Option<RawBaseSd>,
    /// Multiplicative corrections of the resolved stiffness/damping per dof
    /// (written by `sylva diagnose --apply` for tyre-derived bases).
    pub stiffness_scale: Option<RawBaseSd>,
    pub damping_scale: Option<RawBaseSd>,
    /// Cubic stiffness per dof (progressive tyres): F += k₃ q³, N/m³ or
    /// N·m/rad³.
    pub stiffness_cubic: Option<RawBaseSd>,
    /// Constant generalized force per dof added to the spring–damper force
    /// (N, N·m): the home pose then is not an equilibrium by this much
    /// (written by `sylva diagnose --apply`).
    pub offset: Option<RawBaseSd>,
    #[serde(default)]
    pub tyre: Vec<RawTyre>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTyre {
    pub name: Option<String>,
    pub position: [f64; 2],
    pub stiffness: Option<f64>,
    pub stiffness_kg_per_mm: Option<f64>,
    pub damping: Option<f64>,
    pub damping_ratio: Option<f64>,
    pub supported_mass: Option<f64>,
    /// Factor on this tyre's stiffness (written by `sylva diagnose --apply`).
    pub stiffness_scale: Option<f64>,
    /// Factor on this tyre's resolved damping (written by `sylva diagnose --apply`).
    pub damping_scale: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum RawKind {
    Revolute,
    Prismatic,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum RawRole {
    Actuated,
    Passive,
    SpringDamper,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawLink {
    pub name: String,
    pub parent: Option<String>,
    pub joint: RawKind,
    pub role: RawRole,
    // Modified Denavit–Hartenberg.
    pub a: Option<f64>,
    pub alpha: Option<f64>,
    pub alpha_deg: Option<f64>,
    pub d: Option<f64>,
    pub theta: Option<f64>,
    pub theta_deg: Option<f64>,
    // Explicit origin.
    pub origin_xyz: Option<[f64; 3]>,
    pub origin_rpy: Option<[f64; 3]>,
    pub origin_rpy_deg: Option<[f64; 3]>,
    pub axis: Option<[f64; 3]>,
    // Body.
    pub mass: f64,
    pub com: Option<[f64; 3]>,
    pub inertia: Option<RawInertia>,
    // Limits.
    pub limits: Option<[f64; 2]>,
    pub limits_deg: Option<[f64; 2]>,
    // Spring–damper role.
    pub stiffness: Option<f64>,
    pub stiffness_cubic: Option<f64>,
    pub damping: Option<f64>,
    pub rest: Option<f64>,
    pub rest_deg: Option<f64>,
    pub preload_equilibrium: Option<bool>,
    // Joint effects.
    pub viscous: Option<f64>,
    pub viscous_asymmetry: Option<f64>,
    pub quadratic_damping: Option<f64>,
    pub coulomb: Option<f64>,
    pub coulomb_asymmetry: Option<f64>,
    pub coulomb_smoothing: Option<f64>,
    pub coulomb_slope: Option<f64>,
    pub coulomb_load: Option<f64>,
    pub coulomb_load_back: Option<f64>,
    pub stribeck_static: Option<f64>,
    pub stribeck_velocity: Option<f64>,
    pub armature: Option<f64>,
    pub offset: Option<f64>,
    pub spring_stiffness: Option<f64>,
    pub spring_rest: Option<f64>,
    pub spring_rest_deg: Option<f64>,
    pub ripple_amplitude: Option<f64>,
    pub ripple_period: Option<f64>,
    pub ripple_period_deg: Option<f64>,
    pub ripple_phase: Option<f64>,
    pub ripple_phase_deg: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPayload {
    pub name: Option<String>,
    pub link: String,
    pub mass: f64,
    pub com: Option<[f64; 3]>,
    pub inertia: Option<RawInertia>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCoupling {
    pub joints: [String; 2],
    pub stiffness: Option<f64>,
    pub damping: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawVariant {
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub lock: BTreeMap<String, f64>,
    #[serde(default)]
    pub lock_deg: BTreeMap<String, f64>,
}
