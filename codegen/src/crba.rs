//! Composite-rigid-body algorithm (Walker–Orin, Featherstone ch. 6) for the
//! mass matrix, written over any [`Scalar`] in the local joint frames of the
//! Newton–Euler recursion.
//!
//! Inward pass: the composite inertia of each subtree (mass, first moment and
//! rotational inertia about the joint-frame origin) is moved into the parent
//! frame and added. Then, for each free coordinate j, the spatial force that a
//! unit q̈_j needs, F_j = I_j^c s_j, is carried to every ancestor i, and
//! M_ij = s_i · F_j. This needs n composite transforms and n(n−1)/2 force
//! transforms, where the Newton–Euler columns of [`Dynamics::mass_matrix`]
//! run a full outward and inward pass per column.
//!
//! A revolute joint whose fixed frame is `A · Rot(axis, θ0)` with `A` a signed
//! permutation (every modified Denavit–Hartenberg frame with α a multiple of
//! 90°) rotates inertias by the double-angle formulas of q + θ0, which costs
//! about half a general 3 × 3 congruence.

use crate::dynamics::Dynamics;
use crate::machine::JointKind;
use crate::rnea::snap;
use crate::scalar::*;

/// Composite inertia of a subtree about its frame origin, in that frame.
#[derive(Clone, Copy)]
struct Composite<S> {
    /// Mass (a model constant).
    m: f64,
    /// First moment m·c.
    h: V3<S>,
    /// Rotational inertia about the frame origin (symmetric, stored full).
    j: M3<S>,
}

/// How a joint's rotation parent ← body is built.
enum Rotation {
    /// `perm · Rot(e_k, q + θ0)` with `perm` a signed permutation.
    Axis { perm: [[f64; 3]; 3], k: usize },
    /// A constant signed permutation (prismatic joints).
    Perm([[f64; 3]; 3]),
    /// Anything else: the general congruence R J Rᵀ.
    General,
}

fn is_signed_permutation(m: &[[f64; 3]; 3]) -> bool {
    let unit = |x: f64| x == 0.0 || x == 1.0 || x == -1.0;
    m.iter().flatten().all(|&x| unit(x))
        && m.iter()
            .all(|r| r.iter().filter(|&&x| x != 0.0).count() == 1)
}

/// `r0 = perm · Rot(e_k, θ0)` for a coordinate axis ±e_k, if such a split exists.
fn split_rotation(r0: [[f64; 3]; 3], axis: [f64; 3]) -> Rotation {
    let Some(k) = (0..3).find(|&k| axis[k].abs() == 1.0) else {
        return Rotation::General;
    };
    if (0..3).any(|i| i != k && axis[i] != 0.0) {
        return Rotation::General;
    }
    let (u, v) = ((k + 1) % 3, (k + 2) % 3);
    let mut candidates = vec![0.0];
    for row in &r0 {
        if row[u] != 0.0 || row[v] != 0.0 {
            candidates.push(row[v].atan2(row[u]));
        }
    }
    for phi in candidates {
        // perm = r0 · Rot(e_k, φ), θ0 = −φ (in the positive-axis sense)
        let (s, c) = phi.sin_cos();
        let mut p = r0;
        for row in &mut p {
            let (a, b) = (row[u], row[v]);
            row[u] = snap(a * c + b * s);
            row[v] = snap(-a * s + b * c);
            row[k] = snap(row[k]);
        }
        if is_signed_permutation(&p) {
            return Rotation::Axis { perm: p, k };
        }
    }
    Rotation::General
}

fn add_m3<S: Scalar>(a: &M3<S>, b: &M3<S>) -> M3<S> {
    let mut r = *a;
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[i][j] + b[i][j];
        }
    }
    r
}

fn transpose(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut r = *a;
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[j][i];
        }
    }
    r
}

/// A J Aᵀ for symmetric J (upper triangle computed, mirrored).
fn congruence<S: Scalar>(a: &M3<S>, j: &M3<S>) -> M3<S> {
    let aj = mul_mm(a, j);
    let mut r = [[S::zero(); 3]; 3];
    for i in 0..3 {
        for k in i..3 {
            let x = aj[i][0] * a[k][0] + aj[i][1] * a[k][1] + aj[i][2] * a[k][2];
            r[i][k] = x;
            r[k][i] = x;
        }
    }
    r
}

/// Rot(e_k, θ) J Rot(e_k, θ)ᵀ from cos θ and sin θ. The products c², s², cs
/// depend on q only; the entries of J, which come down the composite chain,
/// enter at most three operations deep.
fn rotate_about_axis<S: Scalar>(j: &M3<S>, k: usize, s: S, c: S) -> M3<S> {
    let (u, v) = ((k + 1) % 3, (k + 2) % 3);
    let (a, b, d) = (j[u][u], j[v][v], j[u][v]);
    let (e, f) = (j[u][k], j[v][k]);
    let cc = c * c;
    let ss = s * s;
    let cs = s * c;
    let cs2 = S::from_f64(2.0) * cs;
    let c2 = cc - ss;
    let mut r = *j;
    r[u][u] = cc * a + (ss * b - cs2 * d);
    r[v][v] = ss * a + (cc * b + cs2 * d);
    let uv = cs * (a - b) + c2 * d;
    r[u][v] = uv;
    r[v][u] = uv;
    let uk = c * e - s * f;
    let vk = s * e + c * f;
    r[u][k] = uk;
    r[k][u] = uk;
    r[v][k] = vk;
    r[k][v] = vk;
    r
}

impl Dynamics {
    /// Rotation parent ← body, origin in the parent, and the rotation's
    /// split (see [`split_rotation`]) of every joint frame.
    #[allow(clippy::type_complexity)]
    fn joint_frames<S: Scalar>(&self, q: &[S]) -> (Vec<M3<S>>, Vec<V3<S>>, Vec<Rotation>) {
        let machine = self.machine();
        S::section("joint frames");
        let qa = self.joint_positions(q);
        let nj = machine.joints.len();
        let mut rot: Vec<M3<S>> = Vec::with_capacity(nj);
        let mut pos: Vec<V3<S>> = Vec::with_capacity(nj);
        let mut split: Vec<Rotation> = Vec::with_capacity(nj);
        for (i, j) in machine.joints.iter().enumerate() {
            let axis = j.axis.map(snap);
            let r0f = j.origin.rotation.map(|r| r.map(snap));
            let r0: M3<S> = m3c(r0f);
            let p0: V3<S> = v3c(j.origin.translation.map(snap));
            match j.kind {
                JointKind::Revolute => {
                    let (s, c) = qa[i].sin_cos();
                    rot.push(mul_mm(&r0, &axis_rotation(axis, s, c)));
                    pos.push(p0);
                    split.push(split_rotation(r0f, axis));
                }
                JointKind::Prismatic => {
                    rot.push(r0);
                    pos.push(add(p0, mul_mv(&r0, scale(v3c(axis), qa[i]))));
                    split.push(if is_signed_permutation(&r0f) {
                        Rotation::Perm(r0f)
                    } else {
                        Rotation::General
                    });
                }
            }
        }
        (rot, pos, split)
    }

    /// Gravity terms G(q) from composite first moments: G_i = e_i · (g_i × h_i)
    /// for a revolute joint and −M_i e_i · g_i for a prismatic one, with h_i
    /// the first moment of the subtree about the joint origin, M_i its mass
    /// and g_i gravity, all in the joint frame. The same vector as
    /// [`Dynamics::gravity`] (to rounding) in about two thirds of the work.
    pub fn gravity_composite<S: Scalar>(&self, q: &[S]) -> Vec<S> {
        let machine = self.machine();
        let nj = machine.joints.len();
        let (rot, pos, _) = self.joint_frames(q);
        // gravity in every joint frame, root to tip
        S::section("gravity in the joint frames");
        let mut g: Vec<V3<S>> = Vec::with_capacity(nj);
        for (i, j) in machine.joints.iter().enumerate() {
            let gp = match j.parent {
                Some(p) => g[p],
                None => v3c(machine.gravity),
            };
            g.push(mul_mtv(&rot[i], gp));
        }
        // composite mass and first moment, tip to root
        let mut mass: Vec<f64> = machine.joints.iter().map(|j| j.body.mass).collect();
        let mut h: Vec<V3<S>> = machine
            .joints
            .iter()
            .map(|j| v3c(j.body.com.map(|x| j.body.mass * x)))
            .collect();
        for i in (0..nj).rev() {
            let Some(p) = machine.joints[i].parent else {
                continue;
            };
            if mass[i] == 0.0 {
                continue;
            }
            S::section_with(|| format!("composite {}", machine.joints[i].name));
            let hp = add(mul_mv(&rot[i], h[i]), scale(pos[i], S::from_f64(mass[i])));
            h[p] = add(h[p], hp);
            mass[p] += mass[i];
        }
        S::section("G");
        self.free()
            .iter()
            .map(|&i| {
                let j = &machine.joints[i];
                let e: V3<S> = v3c(j.axis.map(snap));
                match j.kind {
                    JointKind::Revolute => dot(e, cross(g[i], h[i])),
                    JointKind::Prismatic => -(S::from_f64(mass[i]) * dot(e, g[i])),
                }
            })
            .collect()
    }

    /// Mass matrix M(q) (armature included) by the composite-rigid-body
    /// algorithm: the same matrix as [`Dynamics::mass_matrix`] (to rounding)
    /// for far fewer operations.
    pub fn mass_matrix_crba<S: Scalar>(&self, q: &[S]) -> Vec<Vec<S>> {
        let machine = self.machine();
        let nj = machine.joints.len();
        let (rot, pos, split) = self.joint_frames(q);
        // composite inertias, tip to root
        let mut comp: Vec<Composite<S>> = machine
            .joints
            .iter()
            .map(|j| {
                let b = &j.body;
                let c = b.com;
                let cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
                let mut jo = b.inertia;
                for (r, row) in jo.iter_mut().enumerate() {
                    for (k, x) in row.iter_mut().enumerate() {
                        let delta = if r == k { cc } else { 0.0 };
                        *x += b.mass * (delta - c[r] * c[k]);
                    }
                }
                Composite {
                    m: b.mass,
                    h: v3c(c.map(|x| b.mass * x)),
                    j: m3c(jo),
                }
            })
            .collect();
        for i in (0..nj).rev() {
            let Some(p) = machine.joints[i].parent else {
                continue;
            };
            let ci = comp[i];
            if ci.m == 0.0
                && ci.h.iter().all(|x| x.as_const() == Some(0.0))
                && ci.j.iter().flatten().all(|x| x.as_const() == Some(0.0))
            {
                continue;
            }
            S::section_with(|| format!("composite {}", machine.joints[i].name));
            let r = &rot[i];
            let pv = pos[i];
            let hr = mul_mv(r, ci.h);
            let jr = match split[i] {
                Rotation::Axis { perm, k } => {
                    // Rot(e_k, ±q + θ0) = permᵀ · rot: read its cos and sin off rot
                    let (u, v) = ((k + 1) % 3, (k + 2) % 3);
                    let local = mul_mm(&m3c(transpose(&perm)), r);
                    let (c, s) = (local[u][u], local[v][u]);
                    congruence(&m3c(perm), &rotate_about_axis(&ci.j, k, s, c))
                }
                Rotation::Perm(perm) => congruence(&m3c(perm), &ci.j),
                Rotation::General => congruence(r, &ci.j),
            };
            // shift from the child origin to the parent origin (parent axes):
            // J += m(|p|²1 − p pᵀ) + 2(p·h)1 − p hᵀ − h pᵀ, with h = R h_child;
            // the diagonal without the terms that cancel: Σ_{k≠a} p_k (m p_k + 2 h_k)
            let mm = S::from_f64(ci.m);
            let two = S::from_f64(2.0);
            let mut shift = [[S::zero(); 3]; 3];
            for a in 0..3 {
                let mut d = S::zero();
                for k in (0..3).filter(|&k| k != a) {
                    d = d + pv[k] * (mm * pv[k] + two * hr[k]);
                }
                shift[a][a] = d;
                for b in (a + 1)..3 {
                    let x = -(mm * (pv[a] * pv[b]) + (pv[a] * hr[b] + hr[a] * pv[b]));
                    shift[a][b] = x;
                    shift[b][a] = x;
                }
            }
            let parent = comp[p];
            comp[p] = Composite {
                m: parent.m + ci.m,
                h: add(parent.h, add(hr, scale(pv, mm))),
                j: add_m3(&add_m3(&parent.j, &shift), &jr),
            };
        }
        // columns: the force of a unit q̈_j, carried to every ancestor
        let free = self.free();
        let n = free.len();
        let mut slot = vec![None; nj];
        for (k, &i) in free.iter().enumerate() {
            slot[i] = Some(k);
        }
        let project = |i: usize, f: V3<S>, nm: V3<S>| -> S {
            let e: V3<S> = v3c(machine.joints[i].axis.map(snap));
            match machine.joints[i].kind {
                JointKind::Revolute => dot(e, nm),
                JointKind::Prismatic => dot(e, f),
            }
        };
        let mut m = vec![vec![S::zero(); n]; n];
        for (col, &i) in free.iter().enumerate() {
            let jt = &machine.joints[i];
            S::section_with(|| format!("column {}", jt.name));
            let e: V3<S> = v3c(jt.axis.map(snap));
            let c = comp[i];
            let (mut f, mut nm) = match jt.kind {
                JointKind::Revolute => (cross(e, c.h), mul_mv(&c.j, e)),
                JointKind::Prismatic => (scale(e, S::from_f64(c.m)), cross(c.h, e)),
            };
            m[col][col] = project(i, f, nm) + S::from_f64(jt.effects.armature);
            let mut k = i;
            while let Some(p) = machine.joints[k].parent {
                let rf = mul_mv(&rot[k], f);
                let rn = add(mul_mv(&rot[k], nm), cross(pos[k], rf));
                f = rf;
                nm = rn;
                if let Some(row) = slot[p] {
                    let x = project(p, f, nm);
                    m[row][col] = x;
                    m[col][row] = x;
                }
                k = p;
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mdh_frames_split_into_a_permutation_and_an_angle() {
        // Rx(90°) Rz(55°)
        let (s, c) = 55f64.to_radians().sin_cos();
        let r0 = [[c, -s, 0.0], [0.0, 0.0, -1.0], [s, c, 0.0]].map(|r| r.map(snap));
        match split_rotation(r0, [0.0, 0.0, 1.0]) {
            Rotation::Axis { perm, k } => {
                assert_eq!(k, 2);
                assert_eq!(perm, [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]);
            }
            _ => panic!("not split"),
        }
    }

    /// Every machine (and variant) the repository ships, as `Dynamics`.
    fn all_models() -> Vec<(String, Dynamics)> {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
        let mut out = Vec::new();
        for dir in ["model", "tests/models"] {
            let mut files: Vec<_> = std::fs::read_dir(format!("{root}/{dir}"))
                .unwrap()
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                .collect();
            files.sort();
            for f in files {
                let m = crate::load_machine(&f).unwrap();
                for v in &m.variants {
                    out.push((v.name.clone(), Dynamics::new(m.variant(&v.name).unwrap())));
                }
                out.push((m.name.clone(), Dynamics::new(m)));
            }
        }
        // skewed axes and general fixed rotations (no permutation split)
        let mut m = crate::load_machine(format!("{root}/model/feric.toml").as_ref()).unwrap();
        let n = |v: [f64; 3]| {
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            v.map(|x| x / l)
        };
        let r = {
            let (s, c) = 0.7f64.sin_cos();
            let rx = [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]];
            let (s, c) = 0.4f64.sin_cos();
            let rz = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
            let mut p = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    p[i][j] = (0..3).map(|k| rx[i][k] * rz[k][j]).sum();
                }
            }
            p
        };
        m.joints[0].axis = n([0.2, -0.3, 1.0]);
        m.joints[0].origin.rotation = r;
        m.joints[4].axis = n([0.3, -0.5, 0.8]);
        m.joints[5].origin.rotation = r;
        m.joints[6].axis = n([1.0, 1.0, 0.0]);
        out.push(("skewed".into(), Dynamics::new(m)));
        out
    }

    #[test]
    fn crba_and_composite_gravity_equal_newton_euler_on_every_model() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut uniform = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
        };
        let models = all_models();
        assert!(models.len() >= 10, "{} models", models.len());
        for (name, d) in &models {
            for _ in 0..50 {
                let q: Vec<f64> = (0..d.dof()).map(|_| uniform()).collect();
                let (g, gc) = (d.gravity(&q), d.gravity_composite(&q));
                let gs = g.iter().fold(1.0f64, |m, x| m.max(x.abs()));
                for (i, (x, y)) in g.iter().zip(&gc).enumerate() {
                    assert!(
                        (x - y).abs() <= 1e-12 * gs,
                        "{name} G[{i}] at {q:?}: RNEA {x} vs composite {y}"
                    );
                }
                let a = d.mass_matrix(&q);
                let b = d.mass_matrix_crba(&q);
                let scale = a.iter().flatten().fold(1.0f64, |m, x| m.max(x.abs()));
                for (i, (ra, rb)) in a.iter().zip(&b).enumerate() {
                    for (j, (x, y)) in ra.iter().zip(rb).enumerate() {
                        assert!(
                            (x - y).abs() <= 1e-12 * scale,
                            "{name} M[{i}][{j}] at {q:?}: RNEA {x} vs CRBA {y}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn double_angle_rotation_is_the_congruence() {
        let j = [[3.0, 0.2, -0.4], [0.2, 5.0, 0.7], [-0.4, 0.7, 4.0]];
        for k in 0..3 {
            let mut axis = [0.0; 3];
            axis[k] = 1.0;
            let (s, c) = 0.83f64.sin_cos();
            let r = axis_rotation(axis, s, c);
            let want = congruence(&r, &j);
            let got = rotate_about_axis(&j, k, s, c);
            for a in 0..3 {
                for b in 0..3 {
                    assert!((want[a][b] - got[a][b]).abs() < 1e-12, "axis {k} ({a},{b})");
                }
            }
        }
    }
}
