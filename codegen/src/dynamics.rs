//! M, V, G, F, τ and forward dynamics over the free coordinates, written once
//! over [`Scalar`]: the interpreted model runs it on `f64`, the generator on
//! [`crate::Expr`]. M, V and G come from the one Newton–Euler recursion by
//! zeroing inputs (SymPyBotics style): M column j = τ(q, 0, e_j, g = 0),
//! V = τ(q, q̇, 0, g = 0), G = τ(q, 0, 0, g).

use crate::machine::{LOAD_POWER_SMOOTHING, Machine, Role};
use crate::rnea::rnea;
use crate::scalar::Scalar;

/// A machine prepared for evaluating its equations of motion
/// M(q) q̈ + V(q, q̇) + G(q) + F(q, q̇) = τ over its free coordinates.
#[derive(Clone, Debug)]
pub struct Dynamics {
    machine: Machine,
    free: Vec<usize>,
    /// Constant generalized force per free coordinate that makes the home
    /// pose (q = 0, locked coordinates at their lock values) an equilibrium
    /// of every spring–damper coordinate that asks for it.
    preload: Vec<f64>,
}

impl Dynamics {
    /// Prepares a machine (with its locks already applied).
    pub fn new(machine: Machine) -> Self {
        let free = machine.free();
        let mut d = Dynamics {
            preload: vec![0.0; free.len()],
            free,
            machine,
        };
        let zeros = vec![0.0; d.free.len()];
        let g_home = d.gravity(&zeros);
        for (k, &i) in d.free.iter().enumerate() {
            if let Role::SpringDamper {
                stiffness,
                rest,
                stiffness_cubic,
                preload_equilibrium: true,
                ..
            } = d.machine.joints[i].role
            {
                // G + k (0 − rest) + k₃ (0 − rest)³ + p = 0 at home
                d.preload[k] = -g_home[k] + stiffness * rest + stiffness_cubic * rest.powi(3);
            }
        }
        d
    }

    /// The machine.
    pub fn machine(&self) -> &Machine {
        &self.machine
    }

    /// Joint indices of the free coordinates.
    pub fn free(&self) -> &[usize] {
        &self.free
    }

    /// Number of free coordinates.
    pub fn dof(&self) -> usize {
        self.free.len()
    }

    /// Preload per free coordinate (see [`Dynamics::new`]).
    pub fn preload(&self) -> &[f64] {
        &self.preload
    }

    fn gravity_vec<S: Scalar>(&self) -> [S; 3] {
        let g = self.machine.gravity;
        [S::from_f64(g[0]), S::from_f64(g[1]), S::from_f64(g[2])]
    }

    /// Expands free-coordinate values to all joints; locked joints get
    /// `locked(value)` (their lock value for positions, 0 for rates).
    fn expand<S: Scalar>(&self, x: &[S], positions: bool) -> Vec<S> {
        let mut k = 0;
        self.machine
            .joints
            .iter()
            .map(|j| match j.locked {
                Some(v) => S::from_f64(if positions { v } else { 0.0 }),
                None => {
                    let v = x[k];
                    k += 1;
                    v
                }
            })
            .collect()
    }

    fn restrict<S: Scalar>(&self, tau: Vec<S>) -> Vec<S> {
        self.free.iter().map(|&i| tau[i]).collect()
    }

    fn rnea_free<S: Scalar>(&self, q: &[S], qd: &[S], qdd: &[S], gravity: bool) -> Vec<S> {
        let z = [S::zero(); 3];
        let g = if gravity { self.gravity_vec() } else { z };
        let tau = rnea(
            &self.machine,
            &self.expand(q, true),
            &self.expand(qd, false),
            &self.expand(qdd, false),
            g,
        );
        self.restrict(tau)
    }

    fn zeros<S: Scalar>(&self) -> Vec<S> {
        vec![S::zero(); self.dof()]
    }

    /// Mass matrix including armature, row-major `n × n`, symmetric.
    pub fn mass_matrix<S: Scalar>(&self, q: &[S]) -> Vec<Vec<S>> {
        let n = self.dof();
        let z = self.zeros::<S>();
        let mut m = vec![vec![S::zero(); n]; n];
        for j in 0..n {
            S::section_with(|| format!("column {}", self.machine.joints[self.free[j]].name));
            let mut e = z.clone();
            e[j] = S::one();
            let col = self.rnea_free(q, &z, &e, false);
            // lower triangle from the recursion; mirror for symmetry
            for i in j..n {
                m[i][j] = col[i];
                m[j][i] = col[i];
            }
        }
        for (k, &i) in self.free.iter().enumerate() {
            let a = self.machine.joints[i].effects.armature;
            if a != 0.0 {
                m[k][k] = m[k][k] + S::from_f64(a);
            }
        }
        m
    }

    /// Coriolis and centrifugal terms V(q, q̇).
    pub fn coriolis<S: Scalar>(&self, q: &[S], qd: &[S]) -> Vec<S> {
        let z = self.zeros::<S>();
        self.rnea_free(q, qd, &z, false)
    }

    /// Gravity terms G(q).
    pub fn gravity<S: Scalar>(&self, q: &[S]) -> Vec<S> {
        let z = self.zeros::<S>();
        self.rnea_free(q, &z, &z, true)
    }

    /// Joint forces F(q, q̇): springs, dampers (with preload), friction,
    /// offsets; not the friction that grows with the drive force (it needs
    /// τ: [`Dynamics::with_load_friction`]).
    pub fn joint_forces<S: Scalar>(&self, q: &[S], qd: &[S]) -> Vec<S> {
        let mut out: Vec<S> = self
            .free
            .iter()
            .enumerate()
            .map(|(k, &i)| {
                let j = &self.machine.joints[i];
                S::section_with(|| format!("joint {}", j.name));
                let c = S::from_f64;
                let mut f = S::zero();
                if let Role::SpringDamper {
                    stiffness,
                    damping,
                    rest,
                    stiffness_cubic,
                    ..
                } = j.role
                {
                    let dx = q[k] - c(rest);
                    f = f + c(stiffness) * dx + c(damping) * qd[k];
                    if stiffness_cubic != 0.0 {
                        f = f + c(stiffness_cubic) * dx * dx * dx;
                    }
                }
                let fx = &j.effects;
                if fx.spring_stiffness != 0.0 {
                    f = f + c(fx.spring_stiffness) * (q[k] - c(fx.spring_rest));
                }
                if let Some(r) = fx.ripple {
                    let w = std::f64::consts::TAU / r.period;
                    f = f + c(r.amplitude) * (q[k] * c(w) + c(r.phase)).sin_cos().0;
                }
                f = f + c(fx.viscous) * qd[k];
                if fx.viscous_asymmetry != 0.0 {
                    // a |q̇| with the smooth sign of the Coulomb term
                    let sign = (qd[k] * c(1.0 / fx.coulomb_smoothing)).tanh();
                    f = f + c(fx.viscous_asymmetry) * qd[k] * sign;
                }
                if fx.quadratic_damping != 0.0 {
                    // c q̇ |q̇| with the smooth sign of the Coulomb term
                    let sign = (qd[k] * c(1.0 / fx.coulomb_smoothing)).tanh();
                    f = f + c(fx.quadratic_damping) * qd[k] * qd[k] * sign;
                }
                if fx.coulomb != 0.0
                    || fx.coulomb_slope != 0.0
                    || fx.coulomb_asymmetry != 0.0
                    || fx.stribeck.is_some()
                {
                    let sign = (qd[k] * c(1.0 / fx.coulomb_smoothing)).tanh();
                    if fx.coulomb_asymmetry != 0.0 {
                        // c |sign|, smooth: c sign²
                        f = f + c(fx.coulomb_asymmetry) * sign * sign;
                    }
                    let mut level = c(fx.coulomb);
                    if fx.coulomb_slope != 0.0 {
                        level = level + c(fx.coulomb_slope) * q[k];
                        if j.coulomb_level_can_vanish() {
                            // held at zero where the line turns negative:
                            // max(0, x) = (x + |x|)/2
                            level = (level + level.abs()) * c(0.5);
                        }
                    }
                    if let Some(st) = fx.stribeck {
                        let r = qd[k] * c(1.0 / st.velocity);
                        level = level + c(st.static_friction - fx.coulomb) * (-(r * r)).exp();
                    }
                    f = f + level * sign;
                }
                f + c(fx.offset + self.preload[k])
            })
            .collect();
        // couplings of two coordinates (an asymmetric tyre layout, a hose
        // bundle over two joints)
        for cp in &self.machine.couplings {
            let (Some(a), Some(b)) = (self.spring(&cp.a), self.spring(&cp.b)) else {
                continue;
            };
            S::section_with(|| format!("coupling {}–{}", cp.a, cp.b));
            let c = S::from_f64;
            // (deflection, velocity) of a coordinate: free, or locked in place
            let state = |s: (Option<usize>, f64, f64)| {
                (Self::deflection(s, q), s.0.map_or(S::zero(), |k| qd[k]))
            };
            let ((xa, va), (xb, vb)) = (state(a), state(b));
            for (target, x, v) in [(a.0, xb, vb), (b.0, xa, va)] {
                if let Some(k) = target {
                    out[k] = out[k] + c(cp.stiffness) * x + c(cp.damping) * v;
                }
            }
        }
        out
    }

    /// q − rest of a coordinate from [`Dynamics::spring`] (its locked
    /// value when it is locked).
    pub(crate) fn deflection<S: Scalar>(s: (Option<usize>, f64, f64), q: &[S]) -> S {
        match s.0 {
            Some(k) => q[k] - S::from_f64(s.2),
            None => S::from_f64(s.1 - s.2),
        }
    }

    /// A spring–damper coordinate by name: (free index, or `None` when
    /// locked; its locked value; its rest position).
    pub(crate) fn spring(&self, name: &str) -> Option<(Option<usize>, f64, f64)> {
        let i = self.machine.joints.iter().position(|j| j.name == name)?;
        let j = &self.machine.joints[i];
        Some((
            self.free.iter().position(|&f| f == i),
            j.locked.unwrap_or(0.0),
            j.role.rest(),
        ))
    }

    /// Everything but inertia: V + G + F (τ(q, q̇, q̈ = 0) unless a joint has
    /// load-dependent friction).
    pub fn bias<S: Scalar>(&self, q: &[S], qd: &[S]) -> Vec<S> {
        let z = self.zeros::<S>();
        let rigid = self.rnea_free(q, qd, &z, true);
        let f = self.joint_forces(q, qd);
        rigid.into_iter().zip(f).map(|(a, b)| a + b).collect()
    }

    /// Inverse dynamics τ = M q̈ + V + G + F in one recursion, with the
    /// friction that grows with the drive force in closed form
    /// ([`Dynamics::with_load_friction`]).
    pub fn inverse_dynamics<S: Scalar>(&self, q: &[S], qd: &[S], qdd: &[S]) -> Vec<S> {
        let rigid = self.rnea_free(q, qd, qdd, true);
        let f = self.joint_forces(q, qd);
        S::section("armature");
        let u = rigid
            .into_iter()
            .zip(f)
            .enumerate()
            .map(|(k, (a, b))| {
                let arm = self.machine.joints[self.free[k]].effects.armature;
                a + b + S::from_f64(arm) * qdd[k]
            })
            .collect();
        self.with_load_friction(qd, u)
    }

    /// a = μ tanh(q̇/ε) of free coordinate `k`, or `None` without
    /// load-dependent friction (`coulomb_load`). With a back-driven μ
    /// (`coulomb_load_back`) μ blends from the driving to the back-driven
    /// one as the power `power` (τ q̇, or u q̇: the same sign) turns
    /// negative, over ±[`LOAD_POWER_SMOOTHING`] W.
    fn load_share<S: Scalar>(&self, k: usize, qd: &[S], power: S) -> Option<S> {
        let fx = &self.machine.joints[self.free[k]].effects;
        fx.has_load_friction().then(|| {
            let sign = (qd[k] * S::from_f64(1.0 / fx.coulomb_smoothing)).tanh();
            match fx.coulomb_load_back {
                None => S::from_f64(fx.coulomb_load) * sign,
                Some(back) => {
                    let (f, b) = (S::from_f64(fx.coulomb_load), S::from_f64(back));
                    let half = S::from_f64(0.5);
                    let w = half + half * (power * S::from_f64(1.0 / LOAD_POWER_SMOOTHING)).tanh();
                    (b + (f - b) * w) * sign
                }
            }
        })
    }

    /// Whether any coordinate has friction that grows with its drive force.
    pub fn has_load_friction(&self) -> bool {
        self.free
            .iter()
            .any(|&i| self.machine.joints[i].effects.has_load_friction())
    }

    /// The drive forces τ that make u = M q̈ + V + G + F: τ = u + a |τ| on
    /// a joint with load-dependent friction (a = μ tanh(q̇/ε), |a| < 1), in
    /// closed form τ = (u + a |u|) / (1 − a²) (τ has the sign of u).
    pub fn with_load_friction<S: Scalar>(&self, qd: &[S], u: Vec<S>) -> Vec<S> {
        u.into_iter()
            .enumerate()
            .map(|(k, u)| match self.load_share(k, qd, u * qd[k]) {
                Some(a) => {
                    S::section_with(|| {
                        format!("load friction {}", self.machine.joints[self.free[k]].name)
                    });
                    (u + a * u.abs()) / (S::one() - a * a)
                }
                None => u,
            })
            .collect()
    }

    /// The drive forces net of load-dependent friction, τ − a |τ| (what
    /// accelerates the machine against M q̈ + V + G + F).
    pub fn net_of_load_friction<S: Scalar>(&self, qd: &[S], tau: &[S]) -> Vec<S> {
        tau.iter()
            .enumerate()
            .map(|(k, &t)| match self.load_share(k, qd, t * qd[k]) {
                Some(a) => t - a * t.abs(),
                None => t,
            })
            .collect()
    }

    /// Forward dynamics q̈ = M⁻¹ (τ − a |τ| − V − G − F) by an LDLᵀ
    /// factorisation of M (exact zeros of M fold away in generated code).
    pub fn forward_dynamics<S: Scalar>(&self, q: &[S], qd: &[S], tau: &[S]) -> Vec<S> {
        let m = self.mass_matrix(q);
        let b = self.bias(q, qd);
        S::section("LDLt solve");
        let tau = self.net_of_load_friction(qd, tau);
        let rhs: Vec<S> = tau.iter().zip(b).map(|(&t, b)| t - b).collect();
        ldlt_solve(m, rhs)
    }
}

/// Solves M x = b for symmetric positive definite M by LDLᵀ, over any scalar.
pub fn ldlt_solve<S: Scalar>(m: Vec<Vec<S>>, b: Vec<S>) -> Vec<S> {
    let n = b.len();
    let mut l = vec![vec![S::zero(); n]; n];
    let mut d = vec![S::zero(); n];
    let mut dinv = vec![S::zero(); n];
    for j in 0..n {
        let mut dj = m[j][j];
        for k in 0..j {
            dj = dj - l[j][k] * l[j][k] * d[k];
        }
        d[j] = dj;
        dinv[j] = S::one() / dj;
        for i in (j + 1)..n {
            let mut s = m[i][j];
            for k in 0..j {
                s = s - l[i][k] * l[j][k] * d[k];
            }
            l[i][j] = s * dinv[j];
        }
    }
    // L y = b
    let mut y = b;
    for i in 0..n {
        for k in 0..i {
            y[i] = y[i] - l[i][k] * y[k];
        }
    }
    // D z = y, Lᵀ x = z
    for i in 0..n {
        y[i] = y[i] * dinv[i];
    }
    for i in (0..n).rev() {
        for k in (i + 1)..n {
            y[i] = y[i] - l[k][i] * y[k];
        }
    }
    y
}
