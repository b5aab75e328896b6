//! Locked joints removed before generation: a body held by a locked joint
//! moves rigidly with its parent, so its mass properties are merged into the
//! parent body (or dropped when the chain of locked joints reaches the
//! world), and the joints below it hang from the parent through the
//! composed fixed transform. The equations of motion over the free
//! coordinates are the same; the recursion just has fewer links (feric3
//! carries the locked pin and head as part of the stick).

#![allow(clippy::needless_range_loop)] // index loops mirror the formulas

use crate::machine::{Body, JointKind, Machine, Mat3, Transform, Vec3};

fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

fn mat_vec(a: &Mat3, v: Vec3) -> Vec3 {
    [0, 1, 2].map(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

/// `a ∘ b`: first b (child → middle), then a (middle → parent).
fn compose(a: &Transform, b: &Transform) -> Transform {
    let t = mat_vec(&a.rotation, b.translation);
    Transform {
        rotation: mat_mul(&a.rotation, &b.rotation),
        translation: [0, 1, 2].map(|i| t[i] + a.translation[i]),
    }
}

/// Rotation by `angle` about the unit `axis` (Rodrigues).
fn axis_angle(axis: Vec3, angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    let [x, y, z] = axis;
    let t = 1.0 - c;
    [
        [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
        [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
        [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
    ]
}

/// Inertia about the centre of mass of a body, moved to a point at offset d
/// from it: I + m (|d|² 1 − d dᵀ).
fn shifted(inertia: &Mat3, m: f64, d: Vec3) -> Mat3 {
    let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let mut r = *inertia;
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] += m * (if i == j { dd } else { 0.0 } - d[i] * d[j]);
        }
    }
    r
}

/// The union of two bodies given in the same frame.
fn merge(a: &Body, b: &Body) -> Body {
    let m = a.mass + b.mass;
    if m == 0.0 {
        let mut inertia = a.inertia;
        for i in 0..3 {
            for j in 0..3 {
                inertia[i][j] += b.inertia[i][j];
            }
        }
        return Body {
            mass: 0.0,
            com: a.com,
            inertia,
        };
    }
    let com = [0, 1, 2].map(|i| (a.mass * a.com[i] + b.mass * b.com[i]) / m);
    let d = |c: Vec3| [0, 1, 2].map(|i| c[i] - com[i]);
    let ia = shifted(&a.inertia, a.mass, d(a.com));
    let ib = shifted(&b.inertia, b.mass, d(b.com));
    let mut inertia = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            inertia[i][j] = ia[i][j] + ib[i][j];
        }
    }
    Body {
        mass: m,
        com,
        inertia,
    }
}

/// A body expressed in another frame (`t`: that frame ← the body's frame).
fn moved(b: &Body, t: &Transform) -> Body {
    let r = &t.rotation;
    let rt = [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[j][i]));
    let com = {
        let c = mat_vec(r, b.com);
        [0, 1, 2].map(|i| c[i] + t.translation[i])
    };
    Body {
        mass: b.mass,
        com,
        inertia: mat_mul(&mat_mul(r, &b.inertia), &rt),
    }
}

/// The machine without its locked joints (see the module documentation).
/// The free joints keep their order, names and effects.
pub fn without_locked_joints(machine: &Machine) -> Machine {
    // where each original body ended up: (new joint index or the world,
    // transform from its frame to that body's frame)
    let mut host: Vec<(Option<usize>, Transform)> = Vec::with_capacity(machine.joints.len());
    let mut out = Machine {
        joints: Vec::new(),
        variants: Vec::new(),
        ..machine.clone()
    };
    for j in &machine.joints {
        let (parent, above) = match j.parent {
            Some(p) => host[p],
            None => (None, Transform::IDENTITY),
        };
        match j.locked {
            None => {
                let mut joint = j.clone();
                joint.parent = parent;
                joint.origin = compose(&above, &j.origin);
                host.push((Some(out.joints.len()), Transform::IDENTITY));
                out.joints.push(joint);
            }
            Some(v) => {
                let motion = match j.kind {
                    JointKind::Revolute => Transform {
                        rotation: axis_angle(j.axis, v),
                        translation: [0.0; 3],
                    },
                    JointKind::Prismatic => Transform {
                        rotation: Transform::IDENTITY.rotation,
                        translation: j.axis.map(|a| a * v),
                    },
                };
                let t = compose(&above, &compose(&j.origin, &motion));
                if let Some(h) = parent {
                    let body = moved(&j.body, &t);
                    out.joints[h].body = merge(&out.joints[h].body, &body);
                }
                host.push((parent, t));
            }
        }
    }
    // a coupling to a locked coordinate is a constant force on the other
    let full = crate::Dynamics::new(machine.clone());
    out.couplings.retain(|cp| {
        let (Some(a), Some(b)) = (full.spring(&cp.a), full.spring(&cp.b)) else {
            return false;
        };
        match (a.0, b.0) {
            (Some(_), Some(_)) => true,
            (None, None) => false,
            (Some(_), None) | (None, Some(_)) => {
                let (free, locked) = if a.0.is_some() {
                    (&cp.a, b)
                } else {
                    (&cp.b, a)
                };
                if let Some(j) = out.joints.iter_mut().find(|j| &j.name == free) {
                    j.effects.offset += cp.stiffness * (locked.1 - locked.2);
                }
                false
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Dynamics;

    #[test]
    fn merged_variants_have_the_same_dynamics() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
        let m = crate::load_machine(format!("{root}/model/feric.toml").as_ref()).unwrap();
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut uniform = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut variants: Vec<Machine> = m
            .variants
            .iter()
            .map(|v| m.variant(&v.name).unwrap())
            .collect();
        // locks away from zero and in the middle of the chain too
        let mut mid = m.clone();
        mid.joints[4].locked = Some(0.4);
        mid.joints[7].locked = Some(-0.7);
        mid.joints[0].locked = Some(0.02);
        variants.push(mid);
        for v in variants {
            let full = Dynamics::new(v.clone());
            let reduced = Dynamics::new(without_locked_joints(&v));
            assert_eq!(reduced.machine().joints.len(), full.dof(), "{}", v.name);
            for _ in 0..30 {
                let n = full.dof();
                let q: Vec<f64> = (0..n).map(|_| uniform()).collect();
                let qd: Vec<f64> = (0..n).map(|_| uniform()).collect();
                let qdd: Vec<f64> = (0..n).map(|_| uniform()).collect();
                let a = full.inverse_dynamics(&q, &qd, &qdd);
                let b = reduced.inverse_dynamics(&q, &qd, &qdd);
                let s = a.iter().fold(1.0f64, |m, x| m.max(x.abs()));
                for i in 0..n {
                    assert!(
                        (a[i] - b[i]).abs() < 1e-10 * s,
                        "{} tau[{i}]: {} vs {}",
                        v.name,
                        a[i],
                        b[i]
                    );
                }
                let (ma, mb) = (full.mass_matrix(&q), reduced.mass_matrix(&q));
                for i in 0..n {
                    for j in 0..n {
                        assert!(
                            (ma[i][j] - mb[i][j]).abs() < 1e-10 * s.max(1.0),
                            "{} M",
                            v.name
                        );
                    }
                }
            }
            assert_eq!(full.preload().len(), reduced.preload().len());
            for (a, b) in full.preload().iter().zip(reduced.preload()) {
                assert!(
                    (a - b).abs() < 1e-9 * a.abs().max(1.0),
                    "{} preload {a} vs {b}",
                    v.name
                );
            }
        }
    }
}
