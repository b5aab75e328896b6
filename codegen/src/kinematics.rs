//! Forward kinematics and energies over any [`Scalar`].
//!
//! Written independently of the Newton–Euler recursion: poses are composed
//! outward in the world frame and velocities are propagated in the world
//! frame, so the kinetic energy here is a check on the mass matrix there.
//!
//! The free functions take values for *every* joint (locked ones included,
//! at their lock value); the [`Dynamics`] methods take the free coordinates
//! and expand them like the equations of motion do.
//!
//! Energies, over the free coordinates q (locked joints held):
//! - kinetic T = Σ_bodies (½ m |v_c|² + ½ ω_bᵀ I_c ω_b) + Σ ½ armature q̇², so
//!   T = ½ q̇ᵀ M q̇ with the mass matrix M of [`Dynamics::mass_matrix`];
//! - gravity potential U_g = −Σ_bodies m g·p_c (world gravity `machine.gravity`,
//!   zero at the world origin), so G = ∂U_g/∂q;
//! - joint potential U_j = Σ_spring–dampers ½ k (q − rest)² + Σ (offset + preload) q,
//!   so ∂U_j/∂q = F(q, 0), the conservative part of the joint forces.
//!
//! With U = U_g + U_j, along any motion of M q̈ + V + G + F = τ:
//! d/dt (T + U) = q̇·τ − q̇·(F(q, q̇) − F(q, 0)), the last term being the power of
//! the dampers and friction.

use crate::dynamics::Dynamics;
use crate::machine::{JointKind, Machine, Role, Vec3};
use crate::rnea::snap;
use crate::scalar::*;

/// Pose of a body frame in the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose<S> {
    /// Rotation world ← body.
    pub rotation: M3<S>,
    /// Origin of the body frame in world coordinates.
    pub origin: V3<S>,
}

impl<S: Scalar> Pose<S> {
    /// World coordinates of a point given in the body frame.
    pub fn point(&self, p: V3<S>) -> V3<S> {
        add(mul_mv(&self.rotation, p), self.origin)
    }
}

/// Velocity of a body: its angular velocity and the velocity of its frame origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Twist<S> {
    /// Angular velocity ω.
    pub angular: V3<S>,
    /// Linear velocity v of the body-frame origin.
    pub linear: V3<S>,
}

impl<S: Scalar> Twist<S> {
    /// The same twist in body axes, given the body's pose (input in world axes).
    pub fn in_body(&self, pose: &Pose<S>) -> Twist<S> {
        Twist {
            angular: mul_mtv(&pose.rotation, self.angular),
            linear: mul_mtv(&pose.rotation, self.linear),
        }
    }

    /// Velocity (world axes) of a point at world offset `r` from the body origin.
    pub fn point_velocity(&self, r: V3<S>) -> V3<S> {
        add(self.linear, cross(self.angular, r))
    }
}

fn joint_frame<S: Scalar>(m: &Machine, i: usize) -> (M3<S>, V3<S>, V3<S>) {
    let j = &m.joints[i];
    (
        m3c(j.origin.rotation.map(|r| r.map(snap))),
        v3c(j.origin.translation.map(snap)),
        v3c(j.axis.map(snap)),
    )
}

/// World pose of every body, from the positions of every joint (locked
/// joints at their lock value).
pub fn body_poses<S: Scalar>(machine: &Machine, q: &[S]) -> Vec<Pose<S>> {
    let mut poses: Vec<Pose<S>> = Vec::with_capacity(machine.joints.len());
    for (i, j) in machine.joints.iter().enumerate() {
        let parent = match j.parent {
            Some(p) => poses[p],
            None => Pose {
                rotation: m3c(crate::machine::IDENTITY),
                origin: [S::zero(); 3],
            },
        };
        let (r0, p0, e) = joint_frame::<S>(machine, i);
        // joint frame at q = 0, in the world
        let rj = mul_mm(&parent.rotation, &r0);
        let oj = parent.point(p0);
        poses.push(match j.kind {
            JointKind::Revolute => {
                let (s, c) = q[i].sin_cos();
                Pose {
                    rotation: mul_mm(&rj, &axis_rotation(j.axis.map(snap), s, c)),
                    origin: oj,
                }
            }
            JointKind::Prismatic => Pose {
                rotation: rj,
                origin: add(oj, mul_mv(&rj, scale(e, q[i]))),
            },
        });
    }
    poses
}

/// World velocity of every body (world axes), from the positions and rates of
/// every joint (locked joints: lock value and rate 0).
pub fn body_velocities<S: Scalar>(machine: &Machine, q: &[S], qd: &[S]) -> Vec<Twist<S>> {
    let poses = body_poses(machine, q);
    let zero = [S::zero(); 3];
    let mut tw: Vec<Twist<S>> = Vec::with_capacity(machine.joints.len());
    for (i, j) in machine.joints.iter().enumerate() {
        let (w_p, v_p, o_p, r_p) = match j.parent {
            Some(p) => (
                tw[p].angular,
                tw[p].linear,
                poses[p].origin,
                poses[p].rotation,
            ),
            None => (zero, zero, zero, m3c(crate::machine::IDENTITY)),
        };
        let (r0, _, e) = joint_frame::<S>(machine, i);
        let axis = mul_mv(&mul_mm(&r_p, &r0), e);
        let r = sub3(poses[i].origin, o_p);
        let v = add(v_p, cross(w_p, r));
        tw.push(match j.kind {
            JointKind::Revolute => Twist {
                angular: add(w_p, scale(axis, qd[i])),
                linear: v,
            },
            JointKind::Prismatic => Twist {
                angular: w_p,
                linear: add(v, scale(axis, qd[i])),
            },
        });
    }
    tw
}

fn sub3<S: Scalar>(a: V3<S>, b: V3<S>) -> V3<S> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// World position of every body's centre of mass.
pub fn com_positions<S: Scalar>(machine: &Machine, q: &[S]) -> Vec<V3<S>> {
    body_poses(machine, q)
        .iter()
        .zip(&machine.joints)
        .map(|(p, j)| p.point(v3c(j.body.com)))
        .collect()
}

/// World position of a point fixed in body `body` (given in that body's frame).
///
/// # Panics
/// If `body` is not a joint index of the machine.
pub fn point_position<S: Scalar>(machine: &Machine, q: &[S], body: usize, point: Vec3) -> V3<S> {
    body_poses(machine, q)[body].point(v3c(point))
}

/// Kinetic energy of the rigid bodies (no armature) from every joint's
/// position and rate.
pub fn rigid_kinetic_energy<S: Scalar>(machine: &Machine, q: &[S], qd: &[S]) -> S {
    let poses = body_poses(machine, q);
    let tw = body_velocities(machine, q, qd);
    let half = S::from_f64(0.5);
    let mut t = S::zero();
    for ((j, p), w) in machine.joints.iter().zip(&poses).zip(&tw) {
        let b = &j.body;
        if b.mass == 0.0 && b.inertia.iter().flatten().all(|&x| x == 0.0) {
            continue;
        }
        let rc = mul_mv(&p.rotation, v3c(b.com));
        let vc = w.point_velocity(rc);
        let wb = mul_mtv(&p.rotation, w.angular);
        let iw = mul_mv(&m3c(b.inertia), wb);
        t = t + half * (S::from_f64(b.mass) * dot(vc, vc) + dot(wb, iw));
    }
    t
}

/// Gravity potential −Σ m g·p_c of the bodies from every joint's position.
pub fn gravity_potential<S: Scalar>(machine: &Machine, q: &[S]) -> S {
    let g: V3<S> = v3c(machine.gravity);
    com_positions(machine, q)
        .iter()
        .zip(&machine.joints)
        .fold(S::zero(), |u, (pc, j)| {
            u - S::from_f64(j.body.mass) * dot(g, *pc)
        })
}

impl Dynamics {
    /// Positions of every joint from the free coordinates (locked joints at
    /// their lock value), the input of the free kinematics functions.
    pub fn joint_positions<S: Scalar>(&self, q: &[S]) -> Vec<S> {
        self.expand_all(q, true)
    }

    /// Rates of every joint from the free rates (0 for locked joints).
    pub fn joint_rates<S: Scalar>(&self, qd: &[S]) -> Vec<S> {
        self.expand_all(qd, false)
    }

    fn expand_all<S: Scalar>(&self, x: &[S], positions: bool) -> Vec<S> {
        let mut free = x.iter();
        self.machine()
            .joints
            .iter()
            .map(|j| match j.locked {
                Some(v) => S::from_f64(if positions { v } else { 0.0 }),
                None => *free.next().expect("one value per free coordinate"),
            })
            .collect()
    }

    /// World pose of every body (indexed by joint) at free coordinates q.
    pub fn body_poses<S: Scalar>(&self, q: &[S]) -> Vec<Pose<S>> {
        body_poses(self.machine(), &self.joint_positions(q))
    }

    /// World velocity (world axes) of every body at free coordinates q, q̇;
    /// [`Twist::in_body`] gives body axes.
    pub fn body_velocities<S: Scalar>(&self, q: &[S], qd: &[S]) -> Vec<Twist<S>> {
        body_velocities(
            self.machine(),
            &self.joint_positions(q),
            &self.joint_rates(qd),
        )
    }

    /// World position of a point fixed in body `body` (joint index, locked
    /// joints included), given in that body's frame.
    pub fn point_position<S: Scalar>(&self, q: &[S], body: usize, point: Vec3) -> V3<S> {
        point_position(self.machine(), &self.joint_positions(q), body, point)
    }

    /// World position of a point of the last body (the tip of a chain, e.g.
    /// the processing head), given in that body's frame.
    pub fn end_point<S: Scalar>(&self, q: &[S], point: Vec3) -> V3<S> {
        self.point_position(q, self.machine().joints.len() - 1, point)
    }

    /// Kinetic energy T = ½ q̇ᵀ M q̇: the rigid bodies plus the reflected
    /// armature ½ a q̇² of every free coordinate.
    pub fn kinetic_energy<S: Scalar>(&self, q: &[S], qd: &[S]) -> S {
        let rigid = rigid_kinetic_energy(
            self.machine(),
            &self.joint_positions(q),
            &self.joint_rates(qd),
        );
        self.free().iter().zip(qd).fold(rigid, |t, (&i, &v)| {
            let a = self.machine().joints[i].effects.armature;
            if a == 0.0 {
                t
            } else {
                t + S::from_f64(0.5 * a) * v * v
            }
        })
    }

    /// Gravity potential U_g = −Σ m g·p_c (zero at the world origin); G = ∂U_g/∂q.
    pub fn gravity_potential_energy<S: Scalar>(&self, q: &[S]) -> S {
        gravity_potential(self.machine(), &self.joint_positions(q))
    }

    /// Joint potential U_j = Σ ½ k (q − rest)² + ¼ k₃ (q − rest)⁴ over spring–damper coordinates,
    /// Σ ½ k (q − spring_rest)² over joint springs,
    /// Σ k_ab (q_a − rest_a)(q_b − rest_b) over their couplings,
    /// plus Σ (offset + preload) q over all free coordinates (constant
    /// generalized forces are conservative); ∂U_j/∂q = F(q, 0).
    pub fn joint_potential_energy<S: Scalar>(&self, q: &[S]) -> S {
        let c = S::from_f64;
        let mut u = S::zero();
        for (k, (&i, &x)) in self.free().iter().zip(q).enumerate() {
            let j = &self.machine().joints[i];
            if let Role::SpringDamper {
                stiffness,
                rest,
                stiffness_cubic,
                ..
            } = j.role
            {
                let d = x - c(rest);
                u = u + c(0.5 * stiffness) * d * d;
                if stiffness_cubic != 0.0 {
                    u = u + c(0.25 * stiffness_cubic) * d * d * d * d;
                }
            }
            let fx = &j.effects;
            if fx.spring_stiffness != 0.0 {
                let d = x - c(fx.spring_rest);
                u = u + c(0.5 * fx.spring_stiffness) * d * d;
            }
            if let Some(r) = fx.ripple {
                // −A/w cos(w q + φ): its gradient is the ripple's force
                let w = std::f64::consts::TAU / r.period;
                u = u - c(r.amplitude / w) * (x * c(w) + c(r.phase)).sin_cos().1;
            }
            let p = j.effects.offset + self.preload()[k];
            if p != 0.0 {
                u = u + c(p) * x;
            }
        }
        // couplings: k x_a x_b (a locked partner: a constant force)
        for cp in &self.machine().couplings {
            let (Some(a), Some(b)) = (self.spring(&cp.a), self.spring(&cp.b)) else {
                continue;
            };
            if a.0.is_some() || b.0.is_some() {
                u = u + c(cp.stiffness) * Dynamics::deflection(a, q) * Dynamics::deflection(b, q);
            }
        }
        u
    }

    /// Total potential U = U_g + U_j, so that d/dt (T + U) = q̇·τ − q̇·(F(q, q̇) − F(q, 0))
    /// (see the module documentation).
    pub fn potential_energy<S: Scalar>(&self, q: &[S]) -> S {
        self.gravity_potential_energy(q) + self.joint_potential_energy(q)
    }
}
