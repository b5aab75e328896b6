//! Iterative Newton–Euler (paper Eq. 4–12, Craig ch. 6) over any [`Scalar`].
//!
//! Outward pass: angular velocity/acceleration and linear acceleration of
//! every body, then the net force and moment at its centre of mass. Inward
//! pass: the force/moment each body receives from its parent, projected on
//! the joint axis. Gravity enters as an upward acceleration of the world
//! (Eq. 4), so passing a zero gravity vector removes it. Base coordinates
//! (bounce, pitch, roll) are ordinary joints of the chain, which is how the
//! paper's Eq. 5–12 for the compliant base fall out of the same code.

use crate::machine::{JointKind, Machine};
use crate::scalar::*;

/// Per-body kinematic and force quantities of one recursion (body frame).
#[derive(Clone, Copy, Debug)]
pub struct BodyTerms<S> {
    /// Rotation parent ← body.
    pub rot: M3<S>,
    /// Origin of the body frame in the parent frame.
    pub pos: V3<S>,
    /// Angular velocity.
    pub w: V3<S>,
    /// Angular acceleration.
    pub wd: V3<S>,
    /// Linear acceleration of the frame origin (includes −gravity).
    pub vd: V3<S>,
    /// Force the parent exerts on this body (f_i).
    pub f: V3<S>,
    /// Moment the parent exerts on this body about its origin (n_i).
    pub n: V3<S>,
}

/// Snaps values within 1e-14 of 0 or ±1 to the exact value, so frames built
/// from degrees (cos 90° = 6e-17) give exact zeros to fold.
pub fn snap(x: f64) -> f64 {
    for t in [0.0, 1.0, -1.0] {
        if (x - t).abs() < 1e-14 {
            return t;
        }
    }
    x
}

fn snap3(v: [f64; 3]) -> [f64; 3] {
    v.map(snap)
}

/// Joint generalized forces τ = M(q)q̈ + V(q,q̇) + G(q) of the rigid bodies
/// (no joint friction, springs or armature). Slices are indexed by joint and
/// hold every joint, locked ones included (as constants).
pub fn rnea<S: Scalar>(m: &Machine, q: &[S], qd: &[S], qdd: &[S], gravity: V3<S>) -> Vec<S> {
    rnea_terms(m, q, qd, qdd, gravity).0
}

/// [`rnea`] that also returns every body's terms (for kinematics and tests).
pub fn rnea_terms<S: Scalar>(
    m: &Machine,
    q: &[S],
    qd: &[S],
    qdd: &[S],
    gravity: V3<S>,
) -> (Vec<S>, Vec<BodyTerms<S>>) {
    let n = m.joints.len();
    let z = S::zero();
    let zero3 = [z; 3];
    let mut t: Vec<BodyTerms<S>> = Vec::with_capacity(n);
    let mut force_c: Vec<(V3<S>, V3<S>)> = Vec::with_capacity(n);
    let world_vd = [-gravity[0], -gravity[1], -gravity[2]];
    for (i, j) in m.joints.iter().enumerate() {
        S::section_with(|| format!("link {}", j.name));
        let name = &j.name;
        let axis = snap3(j.axis);
        let e: V3<S> = v3c(axis);
        let r0: M3<S> = m3c(j.origin.rotation.map(snap3));
        let p0: V3<S> = v3c(snap3(j.origin.translation));
        let (wp, wdp, vdp) = match j.parent {
            Some(p) => (t[p].w, t[p].wd, t[p].vd),
            None => (zero3, zero3, world_vd),
        };
        let (rot, pos) = match j.kind {
            JointKind::Revolute => {
                let (s, c) = q[i].sin_cos();
                let s = s.label_with(|| format!("s_{name}"));
                let c = c.label_with(|| format!("c_{name}"));
                (mul_mm(&r0, &axis_rotation(axis, s, c)), p0)
            }
            JointKind::Prismatic => (r0, add(p0, mul_mv(&r0, scale(e, q[i])))),
        };
        let lab = |v: V3<S>, what: &str| -> V3<S> {
            [
                v[0].label_with(|| format!("{what}_{name}_x")),
                v[1].label_with(|| format!("{what}_{name}_y")),
                v[2].label_with(|| format!("{what}_{name}_z")),
            ]
        };
        let w_in = mul_mtv(&rot, wp);
        let wd_in = mul_mtv(&rot, wdp);
        let lin = add(vdp, add(cross(wdp, pos), cross(wp, cross(wp, pos))));
        let vd_in = mul_mtv(&rot, lin);
        let (w, wd, vd) = match j.kind {
            JointKind::Revolute => (
                add(w_in, scale(e, qd[i])),
                add(wd_in, add(cross(w_in, scale(e, qd[i])), scale(e, qdd[i]))),
                vd_in,
            ),
            JointKind::Prismatic => {
                let w = w_in;
                let extra = add(
                    scale(cross(w, e), S::from_f64(2.0) * qd[i]),
                    scale(e, qdd[i]),
                );
                (w, wd_in, add(vd_in, extra))
            }
        };
        let (w, wd, vd) = (lab(w, "w"), lab(wd, "wd"), lab(vd, "vd"));
        let b = &j.body;
        let (fc, nc) = if b.mass == 0.0 && b.inertia.iter().flatten().all(|&x| x == 0.0) {
            (zero3, zero3)
        } else {
            let c = v3c(b.com);
            let vdc = add(vd, add(cross(wd, c), cross(w, cross(w, c))));
            let fc = scale(vdc, S::from_f64(b.mass));
            let inertia: M3<S> = m3c(b.inertia);
            let nc = add(mul_mv(&inertia, wd), cross(w, mul_mv(&inertia, w)));
            (lab(fc, "fc"), lab(nc, "nc"))
        };
        force_c.push((fc, nc));
        t.push(BodyTerms {
            rot,
            pos,
            w,
            wd,
            vd,
            f: zero3,
            n: zero3,
        });
    }
    // inward pass: children have larger indices than parents
    let mut f: Vec<V3<S>> = force_c.iter().map(|x| x.0).collect();
    let mut nm: Vec<V3<S>> = Vec::with_capacity(n);
    for (i, j) in m.joints.iter().enumerate() {
        nm.push(add(force_c[i].1, cross(v3c(j.body.com), force_c[i].0)));
    }
    let mut tau = vec![S::zero(); n];
    for i in (0..n).rev() {
        let j = &m.joints[i];
        S::section_with(|| format!("link {} (inward)", j.name));
        let name = &j.name;
        let fi = [
            f[i][0].label_with(|| format!("f_{name}_x")),
            f[i][1].label_with(|| format!("f_{name}_y")),
            f[i][2].label_with(|| format!("f_{name}_z")),
        ];
        let ni = [
            nm[i][0].label_with(|| format!("n_{name}_x")),
            nm[i][1].label_with(|| format!("n_{name}_y")),
            nm[i][2].label_with(|| format!("n_{name}_z")),
        ];
        let e: V3<S> = v3c(snap3(j.axis));
        tau[i] = match j.kind {
            JointKind::Revolute => dot(e, ni),
            JointKind::Prismatic => dot(e, fi),
        }
        .label_with(|| format!("tau_{name}"));
        t[i].f = fi;
        t[i].n = ni;
        if let Some(p) = j.parent {
            let rf = mul_mv(&t[i].rot, fi);
            let rn = mul_mv(&t[i].rot, ni);
            f[p] = add(f[p], rf);
            nm[p] = add(nm[p], add(rn, cross(t[i].pos, rf)));
        }
    }
    (tau, t)
}
