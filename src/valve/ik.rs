//! Inverse kinematics of a three-joint arm: end-point position → joint
//! angles.
//!
//! When the structure allows it (three revolute joints in a chain, the first
//! axis perpendicular to the other two, which are parallel: swing, boom,
//! stick of an excavator-like crane) the solution is closed form: the swing
//! angle turns the target into the arm plane, then boom and stick solve a
//! two-link triangle (law of cosines). Up to four solutions (arm forward or
//! over the top, elbow up or down); the one within the joint limits closest
//! to the previous pose wins, and a few Newton steps polish it. Otherwise a
//! damped Newton (Levenberg–Marquardt) iteration on the position Jacobian
//! solves it, started from the previous pose and, failing that, from a grid
//! of poses within the limits.

use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;
use std::fmt;
use sylva_codegen::{Dynamics, JointKind, Machine, Vec3};

/// A 3-vector.
pub type V3 = [f64; 3];

/// How [`Arm::solve`] finds joint angles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IkMethod {
    /// Swing angle + two-link triangle, then Newton polish.
    ClosedForm,
    /// Damped Newton on the position Jacobian.
    Newton,
}

impl IkMethod {
    /// `"closed-form"` or `"newton"`.
    pub fn as_str(self) -> &'static str {
        match self {
            IkMethod::ClosedForm => "closed-form",
            IkMethod::Newton => "newton",
        }
    }
}

/// Why a target cannot be reached.
#[derive(Clone, Debug, PartialEq)]
pub struct IkFailure {
    /// Human-readable reason (what limits it and by how much).
    pub reason: String,
}

impl fmt::Display for IkFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.reason)
    }
}

impl std::error::Error for IkFailure {}

#[derive(Clone, Debug)]
struct ClosedForm {
    o_s: V3,
    a_s: V3,
    u: V3,
    /// Offset of the end-point along u from the swing axis point o_s.
    h: f64,
    o_b: V3,
    b1: V3,
    b2: V3,
    c0: [f64; 2],
    d0: [f64; 2],
    /// +1 if the stick axis is along u, −1 if against it.
    stick_sign: f64,
}

/// A three-joint arm and the point it positions.
#[derive(Clone, Debug)]
pub struct Arm {
    dynamics: Dynamics,
    body: usize,
    point: Vec3,
    /// Joint index per free coordinate.
    joints: [usize; 3],
    names: [String; 3],
    limits: [Option<(f64, f64)>; 3],
    revolute: [bool; 3],
    /// Whether the end body moves with each coordinate.
    moves: [bool; 3],
    closed: Option<ClosedForm>,
}

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
fn unit(a: V3) -> V3 {
    let n = norm(a);
    [a[0] / n, a[1] / n, a[2] / n]
}
fn mat_vec(m: &[[f64; 3]; 3], v: V3) -> V3 {
    std::array::from_fn(|i| dot(m[i], v))
}
/// Rotation of v about the unit axis k by angle t (Rodrigues).
fn rotate(k: V3, t: f64, v: V3) -> V3 {
    let (s, c) = t.sin_cos();
    let kv = cross(k, v);
    let kd = dot(k, v) * (1.0 - c);
    std::array::from_fn(|i| v[i] * c + kv[i] * s + k[i] * kd)
}

/// Whether body `b` is `a` or moves with joint `a` (a descendant).
pub(crate) fn moves_with(m: &Machine, a: usize, b: usize) -> bool {
    let mut cur = Some(b);
    while let Some(i) = cur {
        if i == a {
            return true;
        }
        cur = m.joints[i].parent;
    }
    false
}

fn deg(x: f64) -> f64 {
    x.to_degrees()
}

impl Arm {
    /// The arm of `dynamics` (exactly three free coordinates; every other
    /// joint locked) positioning `point` (in the frame of body `body`).
    pub fn new(dynamics: Dynamics, body: usize, point: Vec3) -> Result<Arm, String> {
        let m = dynamics.machine();
        if dynamics.dof() != 3 {
            return Err(format!(
                "inverse kinematics of an end-point position needs exactly 3 free joints, model `{}` has {}",
                m.name,
                dynamics.dof()
            ));
        }
        if body >= m.joints.len() {
            return Err(format!(
                "body index {body} is not a link of model `{}`",
                m.name
            ));
        }
        let f = dynamics.free();
        let joints = [f[0], f[1], f[2]];
        let names = joints.map(|i| m.joints[i].name.clone());
        let limits = joints.map(|i| m.joints[i].limits);
        let revolute = joints.map(|i| m.joints[i].kind == JointKind::Revolute);
        let moves = joints.map(|i| moves_with(m, i, body));
        if let Some(k) = (0..3).find(|&k| !moves[k]) {
            return Err(format!(
                "the end-point (on link `{}`) does not move with joint `{}`: the 3 joints cannot position it",
                m.joints[body].name, names[k]
            ));
        }
        let mut arm = Arm {
            dynamics,
            body,
            point,
            joints,
            names,
            limits,
            revolute,
            moves,
            closed: None,
        };
        arm.closed = arm.closed_form();
        Ok(arm)
    }

    /// The same arm, always solved by damped Newton (for checks).
    pub fn newton_only(mut self) -> Arm {
        self.closed = None;
        self
    }

    /// How [`Arm::solve`] works for this arm.
    pub fn method(&self) -> IkMethod {
        if self.closed.is_some() {
            IkMethod::ClosedForm
        } else {
            IkMethod::Newton
        }
    }

    /// The dynamics the arm was built from.
    pub fn dynamics(&self) -> &Dynamics {
        &self.dynamics
    }

    /// Coordinate names, in order.
    pub fn names(&self) -> &[String; 3] {
        &self.names
    }

    /// Position limits of the coordinates (from the model).
    pub fn limits(&self) -> &[Option<(f64, f64)>; 3] {
        &self.limits
    }

    fn closed_form(&self) -> Option<ClosedForm> {
        let m = self.dynamics.machine();
        let [js, jb, jc] = self.joints;
        if !self.revolute.iter().all(|&r| r) || !moves_with(m, js, jb) || !moves_with(m, jb, jc) {
            return None;
        }
        let poses = self.dynamics.body_poses(&[0.0; 3]);
        let axis = |i: usize| unit(mat_vec(&poses[i].rotation, m.joints[i].axis));
        let (a_s, u, u_c) = (axis(js), axis(jb), axis(jc));
        if dot(a_s, u).abs() > 1e-9 || norm(cross(u, u_c)) > 1e-9 {
            return None;
        }
        let o_s = poses[js].origin;
        let o_b = poses[jb].origin;
        let o_c = poses[jc].origin;
        let p0 = self.forward(&[0.0; 3]);
        let b2 = a_s;
        let b1 = cross(b2, u);
        let plane = |x: V3| {
            let r = sub(x, o_b);
            [dot(r, b1), dot(r, b2)]
        };
        let c0 = plane(o_c);
        let e0 = plane(p0);
        let d0 = [e0[0] - c0[0], e0[1] - c0[1]];
        if c0[0].hypot(c0[1]) < 1e-9 || d0[0].hypot(d0[1]) < 1e-9 {
            return None;
        }
        Some(ClosedForm {
            o_s,
            a_s,
            u,
            h: dot(sub(p0, o_s), u),
            o_b,
            b1,
            b2,
            c0,
            d0,
            stick_sign: dot(u, u_c).signum(),
        })
    }

    /// End-point position (world = base frame at home) at joint values q.
    pub fn forward(&self, q: &[f64; 3]) -> V3 {
        self.dynamics.point_position(q, self.body, self.point)
    }

    /// Position Jacobian ∂p/∂q (row i = world axis i), from the joint axes:
    /// column k is `a_k × (p − o_k)` for a revolute joint, `a_k` for a
    /// prismatic one.
    pub fn jacobian(&self, q: &[f64; 3]) -> [[f64; 3]; 3] {
        let m = self.dynamics.machine();
        let poses = self.dynamics.body_poses(q);
        let p = poses[self.body].point(self.point);
        let mut j = [[0.0; 3]; 3];
        for k in 0..3 {
            if !self.moves[k] {
                continue;
            }
            let i = self.joints[k];
            let a = unit(mat_vec(&poses[i].rotation, m.joints[i].axis));
            let col = if self.revolute[k] {
                cross(a, sub(p, poses[i].origin))
            } else {
                a
            };
            for (r, row) in j.iter_mut().enumerate() {
                row[k] = col[r];
            }
        }
        j
    }

    /// Smallest singular value of the Jacobian, m/rad (0 at a singular pose).
    pub fn min_singular_value(&self, q: &[f64; 3]) -> f64 {
        let j = self.jacobian(q);
        let m = Matrix3::from_fn(|r, c| j[r][c]);
        m.singular_values().min()
    }

    /// Joint rates q̇ = J⁻¹ ṗ for the end-point velocity `v`; `None` at a
    /// singular pose.
    pub fn rates(&self, q: &[f64; 3], v: V3) -> Option<[f64; 3]> {
        let j = self.jacobian(q);
        let m = Matrix3::from_fn(|r, c| j[r][c]);
        let x = m.lu().solve(&Vector3::from(v))?;
        Some([x[0], x[1], x[2]])
    }

    /// Joint accelerations q̈ = J⁻¹ (p̈ − J̇ q̇) for the end-point acceleration
    /// `a`; J̇ q̇ by a central difference of J along q̇.
    pub fn accelerations(&self, q: &[f64; 3], qd: &[f64; 3], a: V3) -> Option<[f64; 3]> {
        let speed = norm(*qd);
        let mut rhs = a;
        if speed > 0.0 {
            let eps = 1e-5;
            let dir = qd.map(|v| v / speed);
            let jp = self.jacobian(&std::array::from_fn(|k| q[k] + eps * dir[k]));
            let jm = self.jacobian(&std::array::from_fn(|k| q[k] - eps * dir[k]));
            for r in 0..3 {
                let jdot_qd: f64 = (0..3)
                    .map(|c| (jp[r][c] - jm[r][c]) / (2.0 * eps) * speed * qd[c])
                    .sum();
                rhs[r] -= jdot_qd;
            }
        }
        self.rates(q, rhs)
    }

    fn within(&self, k: usize, v: f64) -> bool {
        match self.limits[k] {
            Some((lo, hi)) => v >= lo - 1e-9 && v <= hi + 1e-9,
            None => true,
        }
    }

    /// The 2π-shift of a revolute value within the limits closest to `reference`.
    fn wrap(&self, k: usize, v: f64, reference: f64) -> Option<f64> {
        if !self.revolute[k] {
            return self.within(k, v).then_some(v);
        }
        let base = v + 2.0 * PI * ((reference - v) / (2.0 * PI)).round();
        [0.0, 1.0, -1.0, 2.0, -2.0]
            .iter()
            .map(|s| base + s * 2.0 * PI)
            .filter(|&x| self.within(k, x))
            .min_by(|a, b| (a - reference).abs().total_cmp(&(b - reference).abs()))
    }

    fn residual(&self, q: &[f64; 3], target: V3) -> f64 {
        norm(sub(target, self.forward(q)))
    }

    /// Joint values that put the end-point at `target`, the solution closest
    /// to `reference` (the previous pose along a path) within the limits.
    pub fn solve(&self, target: V3, reference: &[f64; 3]) -> Result<[f64; 3], IkFailure> {
        let tol = 1e-9 * (1.0 + norm(target));
        match &self.closed {
            Some(cf) => {
                let q = self.closed_solve(cf, target, reference)?;
                let q = self.newton(target, q, 4).0;
                let r = self.residual(&q, target);
                if r <= tol.max(1e-7) {
                    Ok(q)
                } else {
                    // should not happen; fall back to the general solver
                    self.newton_solve(target, reference, tol)
                }
            }
            None => self.newton_solve(target, reference, tol),
        }
    }

    fn closed_solve(
        &self,
        cf: &ClosedForm,
        target: V3,
        reference: &[f64; 3],
    ) -> Result<[f64; 3], IkFailure> {
        let w = sub(target, cf.o_s);
        let v = cross(cf.a_s, cf.u);
        let (wu, wv) = (dot(w, cf.u), dot(w, v));
        let r = wu.hypot(wv);
        if r < cf.h.abs() {
            return Err(IkFailure {
                reason: format!(
                    "it is {r:.3} m from the `{}` axis, closer than the arm's side offset {:.3} m",
                    self.names[0],
                    cf.h.abs()
                ),
            });
        }
        let psi = wv.atan2(wu);
        let delta = (cf.h / r).clamp(-1.0, 1.0).acos();
        let (l1, l2) = (cf.c0[0].hypot(cf.c0[1]), cf.d0[0].hypot(cf.d0[1]));
        let (th1, th2) = (cf.c0[1].atan2(cf.c0[0]), cf.d0[1].atan2(cf.d0[0]));
        let mut candidates = Vec::new();
        let mut geometric: Option<String> = None;
        for phi in [psi + delta, psi - delta] {
            let tp = sub(target, cf.o_s);
            let tp = rotate(cf.a_s, -phi, tp);
            let tp = [
                tp[0] + cf.o_s[0] - cf.o_b[0],
                tp[1] + cf.o_s[1] - cf.o_b[1],
                tp[2] + cf.o_s[2] - cf.o_b[2],
            ];
            let t = [dot(tp, cf.b1), dot(tp, cf.b2)];
            let rho = t[0].hypot(t[1]);
            let kappa = (rho * rho - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
            if kappa.abs() > 1.0 + 1e-12 {
                let msg = if kappa > 0.0 {
                    format!(
                        "it is {rho:.3} m from the `{}` axis, beyond the {:.3} m the stretched arm reaches",
                        self.names[1],
                        l1 + l2
                    )
                } else {
                    format!(
                        "it is {rho:.3} m from the `{}` axis, closer than the {:.3} m of the folded arm",
                        self.names[1],
                        (l1 - l2).abs()
                    )
                };
                geometric.get_or_insert(msg);
                continue;
            }
            let e = kappa.clamp(-1.0, 1.0).acos();
            for g in [th1 - th2 + e, th1 - th2 - e] {
                let (s, c) = g.sin_cos();
                let f = [
                    cf.c0[0] + c * cf.d0[0] - s * cf.d0[1],
                    cf.c0[1] + s * cf.d0[0] + c * cf.d0[1],
                ];
                let beta = t[1].atan2(t[0]) - f[1].atan2(f[0]);
                candidates.push([phi, beta, g * cf.stick_sign]);
            }
        }
        if candidates.is_empty() {
            return Err(IkFailure {
                reason: geometric.unwrap_or_else(|| "no solution".into()),
            });
        }
        let mut best: Option<([f64; 3], f64)> = None;
        for c in &candidates {
            let w: Option<Vec<f64>> = (0..3).map(|k| self.wrap(k, c[k], reference[k])).collect();
            if let Some(w) = w {
                let q = [w[0], w[1], w[2]];
                let d: f64 = (0..3).map(|k| (q[k] - reference[k]).powi(2)).sum();
                if best.is_none_or(|(_, bd)| d < bd) {
                    best = Some((q, d));
                }
            }
        }
        match best {
            Some((q, _)) => Ok(q),
            None => Err(IkFailure {
                reason: self.limit_reason(&candidates, reference),
            }),
        }
    }

    /// Which limits rule out the geometric solutions.
    fn limit_reason(&self, candidates: &[[f64; 3]], reference: &[f64; 3]) -> String {
        let mut parts = Vec::new();
        for c in candidates {
            let mut bad = Vec::new();
            for k in 0..3 {
                let v = if self.revolute[k] {
                    c[k] + 2.0 * PI * ((reference[k] - c[k]) / (2.0 * PI)).round()
                } else {
                    c[k]
                };
                if self.wrap(k, c[k], reference[k]).is_none()
                    && let Some((lo, hi)) = self.limits[k]
                {
                    bad.push(format!(
                        "{} = {:.1} deg (limits {:.1} to {:.1} deg)",
                        self.names[k],
                        deg(v),
                        deg(lo),
                        deg(hi)
                    ));
                }
            }
            if !bad.is_empty() {
                parts.push(bad.join(" and "));
            }
        }
        parts.dedup();
        format!(
            "the arm reaches it only outside the joint limits: {}",
            parts.join("; or ")
        )
    }

    fn clamp(&self, q: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|k| match self.limits[k] {
            Some((lo, hi)) => q[k].clamp(lo, hi),
            None => q[k],
        })
    }

    /// Levenberg–Marquardt from `start`; returns the pose and the residual.
    fn newton(&self, target: V3, start: [f64; 3], iterations: usize) -> ([f64; 3], f64) {
        let mut q = self.clamp(start);
        let mut r = self.residual(&q, target);
        let mut lambda = 1e-6;
        let tol = 1e-12 * (1.0 + norm(target));
        for _ in 0..iterations {
            if r <= tol {
                break;
            }
            let j = self.jacobian(&q);
            let jm = Matrix3::from_fn(|a, b| j[a][b]);
            let e = Vector3::from(sub(target, self.forward(&q)));
            let jtj = jm.transpose() * jm;
            let scale = jtj.diagonal().max().max(1e-12);
            let mut improved = false;
            for _ in 0..12 {
                let a = jtj + Matrix3::identity() * (lambda * scale);
                let Some(dq) = a.lu().solve(&(jm.transpose() * e)) else {
                    lambda *= 10.0;
                    continue;
                };
                let cand = self.clamp([q[0] + dq[0], q[1] + dq[1], q[2] + dq[2]]);
                let rc = self.residual(&cand, target);
                if rc < r {
                    q = cand;
                    r = rc;
                    lambda = (lambda / 10.0).max(1e-12);
                    improved = true;
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        (q, r)
    }

    fn newton_solve(
        &self,
        target: V3,
        reference: &[f64; 3],
        tol: f64,
    ) -> Result<[f64; 3], IkFailure> {
        let (q, r) = self.newton(target, *reference, 100);
        if r <= tol {
            return Ok(q);
        }
        // multi-start over a grid within the limits
        let span = |k: usize| {
            self.limits[k].unwrap_or(if self.revolute[k] {
                (-PI, PI)
            } else {
                (-1.0, 1.0)
            })
        };
        let mut best = (q, r);
        let mut found: Option<([f64; 3], f64)> = None;
        let levels = [0.1, 0.5, 0.9];
        for &f0 in &levels {
            for &f1 in &levels {
                for &f2 in &levels {
                    let start: [f64; 3] = std::array::from_fn(|k| {
                        let (lo, hi) = span(k);
                        lo + [f0, f1, f2][k] * (hi - lo)
                    });
                    let (q, r) = self.newton(target, start, 100);
                    if r < best.1 {
                        best = (q, r);
                    }
                    if r <= tol {
                        let d: f64 = (0..3).map(|k| (q[k] - reference[k]).powi(2)).sum();
                        if found.is_none_or(|(_, fd)| d < fd) {
                            found = Some((q, d));
                        }
                    }
                }
            }
        }
        match found {
            Some((q, _)) => Ok(q),
            None => Err(IkFailure {
                reason: format!(
                    "the closest the end-point gets within the joint limits is {:.3} m away (at {})",
                    best.1,
                    (0..3)
                        .map(|k| if self.revolute[k] {
                            format!("{} = {:.1} deg", self.names[k], deg(best.0[k]))
                        } else {
                            format!("{} = {:.3} m", self.names[k], best.0[k])
                        })
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            }),
        }
    }
}
