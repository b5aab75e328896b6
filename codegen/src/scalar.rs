//! The scalar trait the Newton–Euler recursion is written over.
//!
//! `f64` is the numeric reference; [`crate::Expr`] records a symbolic DAG.
//! Both run the very same recursion, so generated code and the interpreted
//! model cannot drift apart.

use core::ops::{Add, Div, Mul, Neg, Sub};

/// Arithmetic the dynamics needs.
pub trait Scalar:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// A constant.
    fn from_f64(x: f64) -> Self;
    /// sin and cos of the same angle.
    fn sin_cos(self) -> (Self, Self);
    /// e^x.
    fn exp(self) -> Self;
    /// tanh(x).
    fn tanh(self) -> Self;
    /// |x|.
    fn abs(self) -> Self;
    /// The sign of x: 1, −1, or 0 at 0 (the derivative of |x|).
    fn sign(self) -> Self;
    /// The constant value, when known at generation time.
    fn as_const(self) -> Option<f64>;
    /// Attach a human name to a value (a hint for generated code).
    fn label(self, _name: &str) -> Self {
        self
    }
    /// Mark the start of a block of work (a `// link boom` header in generated code).
    fn section(_name: &str) {}
    /// [`Scalar::label`] with the name built only when it is used: on
    /// `f64` the closure never runs (no formatting in numeric code).
    fn label_with(self, name: impl FnOnce() -> String) -> Self {
        self.label(&name())
    }
    /// [`Scalar::section`] with the name built only when it is used.
    fn section_with(name: impl FnOnce() -> String) {
        Self::section(&name())
    }

    /// 0.
    fn zero() -> Self {
        Self::from_f64(0.0)
    }
    /// 1.
    fn one() -> Self {
        Self::from_f64(1.0)
    }
}

impl Scalar for f64 {
    fn from_f64(x: f64) -> Self {
        x
    }
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
    fn exp(self) -> Self {
        f64::exp(self)
    }
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
    fn abs(self) -> Self {
        f64::abs(self)
    }
    fn sign(self) -> Self {
        sign(self)
    }
    fn as_const(self) -> Option<f64> {
        Some(self)
    }
    #[inline(always)]
    fn label_with(self, _name: impl FnOnce() -> String) -> Self {
        self
    }
    #[inline(always)]
    fn section_with(_name: impl FnOnce() -> String) {}
}

/// The sign of x: 1, −1, or 0 at 0 (and NaN for NaN).
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else if x.is_nan() {
        x
    } else {
        0.0
    }
}

/// 3-vector over a scalar.
pub type V3<S> = [S; 3];
/// 3×3 matrix over a scalar, row-major.
pub type M3<S> = [[S; 3]; 3];

/// Constant vector.
pub fn v3c<S: Scalar>(v: [f64; 3]) -> V3<S> {
    [S::from_f64(v[0]), S::from_f64(v[1]), S::from_f64(v[2])]
}

/// Constant matrix.
pub fn m3c<S: Scalar>(m: [[f64; 3]; 3]) -> M3<S> {
    [v3c(m[0]), v3c(m[1]), v3c(m[2])]
}

/// a + b.
pub fn add<S: Scalar>(a: V3<S>, b: V3<S>) -> V3<S> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// a · s.
pub fn scale<S: Scalar>(a: V3<S>, s: S) -> V3<S> {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// a × b.
pub fn cross<S: Scalar>(a: V3<S>, b: V3<S>) -> V3<S> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// a · b.
pub fn dot<S: Scalar>(a: V3<S>, b: V3<S>) -> S {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// M v.
pub fn mul_mv<S: Scalar>(m: &M3<S>, v: V3<S>) -> V3<S> {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

/// Mᵀ v.
pub fn mul_mtv<S: Scalar>(m: &M3<S>, v: V3<S>) -> V3<S> {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

/// A B.
pub fn mul_mm<S: Scalar>(a: &M3<S>, b: &M3<S>) -> M3<S> {
    let mut r = [[S::zero(); 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, e) in row.iter_mut().enumerate() {
            *e = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    r
}

/// Rotation by angle (given as sin, cos) about a unit axis, Rodrigues' formula.
/// Exact for the coordinate axes: constant folding removes every zero term.
pub fn axis_rotation<S: Scalar>(axis: [f64; 3], s: S, c: S) -> M3<S> {
    let [x, y, z] = axis;
    let one_c = S::one() - c;
    let k = |v: f64| S::from_f64(v);
    let rot = |i: usize, j: usize| -> S {
        let e = [x, y, z];
        let outer = k(e[i] * e[j]) * one_c;
        let diag = if i == j { c } else { S::zero() };
        // skew(e) entries: [0,-z,y; z,0,-x; -y,x,0]
        let skew = match (i, j) {
            (0, 1) => -z,
            (0, 2) => y,
            (1, 0) => z,
            (1, 2) => -x,
            (2, 0) => -y,
            (2, 1) => x,
            _ => 0.0,
        };
        diag + outer + k(skew) * s
    };
    // For coordinate axes use the exact sparse form (no 1 − c terms).
    if let Some(a) = (0..3).find(|&a| axis[a] == 1.0 || axis[a] == -1.0)
        && axis.iter().enumerate().all(|(i, v)| i == a || *v == 0.0)
    {
        let sg = axis[a];
        let sn = if sg < 0.0 { -s } else { s };
        let o = S::one();
        let z0 = S::zero();
        return match a {
            0 => [[o, z0, z0], [z0, c, -sn], [z0, sn, c]],
            1 => [[c, z0, sn], [z0, o, z0], [-sn, z0, c]],
            _ => [[c, -sn, z0], [sn, c, z0], [z0, z0, o]],
        };
    }
    [
        [rot(0, 0), rot(0, 1), rot(0, 2)],
        [rot(1, 0), rot(1, 1), rot(1, 2)],
        [rot(2, 0), rot(2, 1), rot(2, 2)],
    ]
}
