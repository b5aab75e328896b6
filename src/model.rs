//! The runtime view of a model: coordinates, roles and the dynamics functions.

use crate::Lanes;
use core::fmt;

/// Kind of motion of a coordinate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointType {
    /// Rotation, rad.
    Revolute,
    /// Translation, m.
    Prismatic,
}

/// What drives a coordinate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// τ is an input (an actuator drives it).
    Actuated,
    /// Moves only under its own joint forces (friction).
    Passive,
    /// Held by a spring–damper (tyres, compliant mounts).
    SpringDamper,
}

impl Role {
    /// Lower-case name as used in TOML and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Actuated => "actuated",
            Role::Passive => "passive",
            Role::SpringDamper => "spring-damper",
        }
    }
}

impl JointType {
    /// Lower-case name as used in TOML and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            JointType::Revolute => "revolute",
            JointType::Prismatic => "prismatic",
        }
    }
}

/// One generalized coordinate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Coordinate<'a> {
    /// Name from the TOML (`boom`, `bounce`).
    pub name: &'a str,
    /// Revolute or prismatic.
    pub joint: JointType,
    /// Actuated, passive or spring–damper.
    pub role: Role,
}

/// Operation counts of one generated function, taken from the expression DAG.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FunctionOps {
    /// Function name (`mass_matrix`, `inverse_dynamics`, …).
    pub function: &'static str,
    /// Multiplications.
    pub mul: u32,
    /// Additions and subtractions.
    pub add: u32,
    /// Divisions.
    pub div: u32,
    /// sin/cos pairs.
    pub trig: u32,
    /// exp/tanh calls.
    pub transcendental: u32,
}

/// A slice of the wrong length was passed to a [`Model`] method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DimensionError {
    /// Argument name.
    pub argument: &'static str,
    /// Length expected (the model's DOF count, or its square).
    pub expected: usize,
    /// Length received.
    pub got: usize,
}

impl fmt::Display for DimensionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "argument `{}` has length {}, the model needs {}",
            self.argument, self.got, self.expected
        )
    }
}

#[cfg(feature = "std")]
impl std::error::Error for DimensionError {}

/// Checks a slice length.
#[inline]
pub fn check_len(
    argument: &'static str,
    got: usize,
    expected: usize,
) -> Result<(), DimensionError> {
    if got == expected {
        Ok(())
    } else {
        Err(DimensionError {
            argument,
            expected,
            got,
        })
    }
}

/// Equations of motion M(q) q̈ + V(q, q̇) + G(q) + F(q, q̇) = τ of a model whose
/// size is known at run time (generated or interpreted). Matrices are
/// row-major `dof × dof` slices. Generated models implement it by calling
/// their fixed-size functions, see [`FixedModel`].
pub trait Model {
    /// Model name (`feric8`).
    fn name(&self) -> &str;
    /// Number of free coordinates.
    fn dof(&self) -> usize;
    /// Coordinate `i`, in the order of every vector.
    fn coordinate(&self, i: usize) -> Option<Coordinate<'_>>;
    /// Operation counts per function (empty for interpreted models).
    fn op_counts(&self) -> &[FunctionOps];
    /// Mass matrix M(q) (armature included), row-major.
    fn mass_matrix(&self, q: &[f64], m: &mut [f64]) -> Result<(), DimensionError>;
    /// Coriolis and centrifugal terms V(q, q̇).
    fn coriolis(&self, q: &[f64], qd: &[f64], v: &mut [f64]) -> Result<(), DimensionError>;
    /// Gravity terms G(q).
    fn gravity(&self, q: &[f64], g: &mut [f64]) -> Result<(), DimensionError>;
    /// Joint forces F(q, q̇): springs, dampers, friction, offsets.
    fn joint_forces(&self, q: &[f64], qd: &[f64], f: &mut [f64]) -> Result<(), DimensionError>;
    /// Inverse dynamics τ = M q̈ + V + G + F.
    fn inverse_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        tau: &mut [f64],
    ) -> Result<(), DimensionError>;
    /// Forward dynamics q̈ = M⁻¹ (τ − V − G − F). `tau` holds a generalized
    /// force for every coordinate: actuator inputs on actuated coordinates,
    /// and normally 0 (an external force, if any) on passive and
    /// spring–damper ones, which move under F.
    fn forward_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        qdd: &mut [f64],
    ) -> Result<(), DimensionError>;
}

/// A generated model with its size known at compile time: every function
/// takes and returns stack arrays, allocates nothing and cannot panic.
pub trait FixedModel<const N: usize> {
    /// Model name.
    const NAME: &'static str;
    /// Coordinates in vector order.
    const COORDINATES: [Coordinate<'static>; N];
    /// Mass matrix M(q) (armature included).
    fn mass_matrix(&self, q: &[f64; N]) -> [[f64; N]; N];
    /// Coriolis and centrifugal terms V(q, q̇).
    fn coriolis(&self, q: &[f64; N], qd: &[f64; N]) -> [f64; N];
    /// Gravity terms G(q).
    fn gravity(&self, q: &[f64; N]) -> [f64; N];
    /// Joint forces F(q, q̇).
    fn joint_forces(&self, q: &[f64; N], qd: &[f64; N]) -> [f64; N];
    /// V + G + F, i.e. τ at q̈ = 0.
    fn bias(&self, q: &[f64; N], qd: &[f64; N]) -> [f64; N];
    /// Inverse dynamics τ = M q̈ + V + G + F.
    fn inverse_dynamics(&self, q: &[f64; N], qd: &[f64; N], qdd: &[f64; N]) -> [f64; N];
    /// Forward dynamics q̈ = M⁻¹ (τ − V − G − F).
    fn forward_dynamics(&self, q: &[f64; N], qd: &[f64; N], tau: &[f64; N]) -> [f64; N];
    /// [`FixedModel::inverse_dynamics`] of `L` states at once, one per lane
    /// of [`Lanes`] (e.g. the residuals of many samples): lane i is bit for
    /// bit the inverse dynamics of lane i's inputs (a NaN result is NaN in
    /// both). Generated models run one body on all lanes; the default calls
    /// `inverse_dynamics` lane by lane.
    fn inverse_dynamics_lanes<const L: usize>(
        &self,
        q: &[Lanes<L>; N],
        qd: &[Lanes<L>; N],
        qdd: &[Lanes<L>; N],
    ) -> [Lanes<L>; N] {
        Lanes::per_lane(q, qd, qdd, |q, qd, qdd| self.inverse_dynamics(q, qd, qdd))
    }
    /// [`FixedModel::forward_dynamics`] of `L` states at once, one per lane
    /// of [`Lanes`]: lane i of the result is bit for bit the forward
    /// dynamics of lane i's inputs (a NaN result is NaN in both). Generated
    /// models run one body on all lanes (SIMD); the default calls
    /// `forward_dynamics` lane by lane.
    fn forward_dynamics_lanes<const L: usize>(
        &self,
        q: &[Lanes<L>; N],
        qd: &[Lanes<L>; N],
        tau: &[Lanes<L>; N],
    ) -> [Lanes<L>; N] {
        Lanes::per_lane(q, qd, tau, |q, qd, tau| self.forward_dynamics(q, qd, tau))
    }
    /// M⁻¹(q), i.e. ∂q̈/∂τ of forward dynamics. The default factors
    /// [`FixedModel::mass_matrix`] by LDLᵀ on the stack; generated models
    /// override it with unrolled code.
    fn mass_matrix_inverse(&self, q: &[f64; N]) -> [[f64; N]; N] {
        ldlt_inverse(&self.mass_matrix(q))
    }
    /// (∂τ/∂q, ∂τ/∂q̇) of [`FixedModel::inverse_dynamics`], row i = τ_i
    /// (∂τ/∂q̈ = M). Generated models override this with exact symbolic
    /// derivatives; the default is central differences (about 8 significant
    /// digits), for other implementations.
    fn inverse_dynamics_derivatives(
        &self,
        q: &[f64; N],
        qd: &[f64; N],
        qdd: &[f64; N],
    ) -> ([[f64; N]; N], [[f64; N]; N]) {
        let mut dq = [[0.0; N]; N];
        let mut dqd = [[0.0; N]; N];
        for j in 0..N {
            for (wrt, out) in [(0, &mut dq), (1, &mut dqd)] {
                let (mut xp, mut xm) = if wrt == 0 { (*q, *q) } else { (*qd, *qd) };
                let x = xp[j];
                let h = 1e-6 * (1.0 + if x < 0.0 { -x } else { x });
                xp[j] = x + h;
                xm[j] = x - h;
                let step = xp[j] - xm[j];
                let (tp, tm) = if wrt == 0 {
                    (
                        self.inverse_dynamics(&xp, qd, qdd),
                        self.inverse_dynamics(&xm, qd, qdd),
                    )
                } else {
                    (
                        self.inverse_dynamics(q, &xp, qdd),
                        self.inverse_dynamics(q, &xm, qdd),
                    )
                };
                for i in 0..N {
                    out[i][j] = (tp[i] - tm[i]) / step;
                }
            }
        }
        (dq, dqd)
    }
}

/// Inverse of a symmetric positive definite matrix by LDLᵀ, on the stack.
fn ldlt_inverse<const N: usize>(m: &[[f64; N]; N]) -> [[f64; N]; N] {
    let mut l = [[0.0; N]; N];
    let mut d = [0.0; N];
    for j in 0..N {
        let mut dj = m[j][j];
        for k in 0..j {
            dj -= l[j][k] * l[j][k] * d[k];
        }
        d[j] = dj;
        for i in (j + 1)..N {
            let mut s = m[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k] * d[k];
            }
            l[i][j] = s / dj;
        }
    }
    let mut inv = [[0.0; N]; N];
    for c in 0..N {
        let mut y = [0.0; N];
        y[c] = 1.0;
        for i in 0..N {
            for k in 0..i {
                y[i] -= l[i][k] * y[k];
            }
        }
        for i in 0..N {
            y[i] /= d[i];
        }
        for i in (0..N).rev() {
            for k in (i + 1)..N {
                y[i] -= l[k][i] * y[k];
            }
        }
        for i in 0..N {
            inv[i][c] = y[i];
        }
    }
    inv
}
