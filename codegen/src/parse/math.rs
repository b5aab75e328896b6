//! Small fixed-size linear algebra for frame construction and mass properties.

use crate::machine::{Body, Mat3, Vec3};

pub(crate) fn rot_x(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}

pub(crate) fn rot_y(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

pub(crate) fn rot_z(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

pub(crate) fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

pub(crate) fn mul_vec(a: &Mat3, v: &Vec3) -> Vec3 {
    let mut r = [0.0; 3];
    for (x, row) in r.iter_mut().zip(a) {
        *x = row[0] * v[0] + row[1] * v[1] + row[2] * v[2];
    }
    r
}

pub(crate) fn transpose(a: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in a.iter().enumerate() {
        for (j, x) in row.iter().enumerate() {
            r[j][i] = *x;
        }
    }
    r
}

pub(crate) fn norm(v: &Vec3) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The inertia tensor from moments and products, with the product convention
/// `Ixy = ∫ x y dm` (Craig; Table I of the reference paper).
pub(crate) fn inertia_tensor(ixx: f64, iyy: f64, izz: f64, ixy: f64, iyz: f64, izx: f64) -> Mat3 {
    [[ixx, -ixy, -izx], [-ixy, iyy, -iyz], [-izx, -iyz, izz]]
}

/// Why an inertia tensor is not physically possible, if it is not.
///
/// Requires the tensor to be positive semidefinite and its principal moments
/// to satisfy the triangle inequality, i.e. `½ tr(I) E − I` positive
/// semidefinite. Principal minors are compared with a relative tolerance of
/// 1e-9·tr(I) (squared / cubed for the 2×2 / 3×3 minors) so that rod-like
/// bodies (`ixx = 0`, `iyy = izz`) pass.
pub(crate) fn inertia_problem(i: &Mat3) -> Option<String> {
    const NAMES: [&str; 3] = ["ixx", "iyy", "izz"];
    let tr = i[0][0] + i[1][1] + i[2][2];
    let scale = i[0][0].abs() + i[1][1].abs() + i[2][2].abs();
    let t1 = 1e-9 * scale;
    let t2 = t1 * scale;
    let t3 = t2 * scale;
    for (k, name) in NAMES.iter().enumerate() {
        if i[k][k] < -t1 {
            return Some(format!(
                "moment of inertia {name} = {} is negative",
                i[k][k]
            ));
        }
    }
    if psd_violation(i, t1, t2, t3) {
        return Some(
            "inertia tensor is not positive semidefinite (the products of inertia are too \
             large for the moments)"
                .to_string(),
        );
    }
    let mut j = [[0.0; 3]; 3];
    for (r, row) in j.iter_mut().enumerate() {
        for (c, x) in row.iter_mut().enumerate() {
            let e = if r == c { 0.5 * tr } else { 0.0 };
            *x = e - i[r][c];
        }
    }
    for (k, name) in NAMES.iter().enumerate() {
        if j[k][k] < -t1 {
            let others: Vec<&str> = NAMES
                .iter()
                .enumerate()
                .filter(|&(o, _)| o != k)
                .map(|(_, n)| *n)
                .collect();
            return Some(format!(
                "moments of inertia violate the triangle inequality: {name} = {} exceeds {} + {} = {}",
                i[k][k],
                others.first().copied().unwrap_or(""),
                others.get(1).copied().unwrap_or(""),
                tr - i[k][k]
            ));
        }
    }
    if psd_violation(&j, t1, t2, t3) {
        return Some(
            "principal moments of inertia violate the triangle inequality \
             (I1 <= I2 + I3 must hold for every ordering)"
                .to_string(),
        );
    }
    None
}

/// True if some principal minor of the symmetric matrix `m` is below its
/// (negative) tolerance.
fn psd_violation(m: &Mat3, t1: f64, t2: f64, t3: f64) -> bool {
    let d = [m[0][0], m[1][1], m[2][2]];
    if d.iter().any(|&x| x < -t1) {
        return true;
    }
    let minors = [
        m[0][0] * m[1][1] - m[0][1] * m[1][0],
        m[1][1] * m[2][2] - m[1][2] * m[2][1],
        m[0][0] * m[2][2] - m[0][2] * m[2][0],
    ];
    if minors.iter().any(|&x| x < -t2) {
        return true;
    }
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    det < -t3
}

/// `m (|r|² E − r rᵀ)`: inertia of a point mass `m` at `r` about the origin.
fn point_inertia(m: f64, r: &Vec3) -> Mat3 {
    let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let mut out = [[0.0; 3]; 3];
    for (a, row) in out.iter_mut().enumerate() {
        for (b, x) in row.iter_mut().enumerate() {
            let e = if a == b { r2 } else { 0.0 };
            *x = m * (e - r[a] * r[b]);
        }
    }
    out
}

/// Rigidly joins two bodies expressed in the same frame: total mass, combined
/// COM, and inertia about the new COM by the parallel-axis theorem.
pub(crate) fn merge(a: &Body, b: &Body) -> Body {
    let mass = a.mass + b.mass;
    if mass <= 0.0 {
        // Two massless bodies: only their (rotational) inertias add.
        let mut inertia = a.inertia;
        for (row, brow) in inertia.iter_mut().zip(&b.inertia) {
            for (x, y) in row.iter_mut().zip(brow) {
                *x += *y;
            }
        }
        return Body {
            mass: 0.0,
            com: a.com,
            inertia,
        };
    }
    let mut com = [0.0; 3];
    for (k, c) in com.iter_mut().enumerate() {
        *c = (a.mass * a.com[k] + b.mass * b.com[k]) / mass;
    }
    let ra = [a.com[0] - com[0], a.com[1] - com[1], a.com[2] - com[2]];
    let rb = [b.com[0] - com[0], b.com[1] - com[1], b.com[2] - com[2]];
    let pa = point_inertia(a.mass, &ra);
    let pb = point_inertia(b.mass, &rb);
    let mut inertia = [[0.0; 3]; 3];
    for (r, row) in inertia.iter_mut().enumerate() {
        for (c, x) in row.iter_mut().enumerate() {
            *x = a.inertia[r][c] + pa[r][c] + b.inertia[r][c] + pb[r][c];
        }
    }
    Body { mass, com, inertia }
}

pub(crate) fn body_is_finite(b: &Body) -> bool {
    b.mass.is_finite()
        && b.com.iter().all(|x| x.is_finite())
        && b.inertia.iter().flatten().all(|x| x.is_finite())
}
