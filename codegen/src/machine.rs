//! The resolved, immutable machine: every quantity in SI, every frame explicit.
//!
//! A [`Machine`] is what the TOML parser produces and what the Newton–Euler
//! recursion, the generator and the interpreted model consume. It is a tree of
//! joints (a chain in the common case); joint `i` moves body `i` relative to
//! body `parent[i]` (or the world when `parent` is `None`).

/// A 3×3 matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];
/// A 3-vector.
pub type Vec3 = [f64; 3];

/// Identity rotation.
pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Kind of joint motion along/about the joint axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis (rad).
    Revolute,
    /// Translation along the axis (m).
    Prismatic,
}

/// What drives a coordinate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Role {
    /// Driven by an actuator: τ is an input.
    Actuated,
    /// Free: moves only under its own joint forces (friction, etc.).
    Passive,
    /// Held by a spring–damper: F = k (q − rest) + b q̇ (+ preload).
    SpringDamper {
        /// Stiffness, N/m or N·m/rad.
        stiffness: f64,
        /// Damping, N·s/m or N·m·s/rad.
        damping: f64,
        /// Position at which the spring is relaxed, before preload.
        rest: f64,
        /// Cubic stiffness k₃ of a progressive (k₃ > 0) or softening spring:
        /// F += k₃ (q − rest)³, N/m³ or N·m/rad³.
        stiffness_cubic: f64,
        /// When true, a constant preload makes the home pose an equilibrium.
        preload_equilibrium: bool,
    },
}

impl Role {
    /// Rest position of a spring–damper (0 for the other roles).
    pub fn rest(&self) -> f64 {
        match self {
            Role::SpringDamper { rest, .. } => *rest,
            _ => 0.0,
        }
    }
}

/// Stribeck extension of Coulomb friction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stribeck {
    /// Break-away (static) friction level, N or N·m (≥ Coulomb level).
    pub static_friction: f64,
    /// Stribeck velocity, m/s or rad/s (> 0).
    pub velocity: f64,
}

/// A force periodic in the joint position: F += A sin(2π q / P + φ)
/// (cogging of a slewing drive's pinion and ring, an eccentric or bent
/// part, uneven tooth mesh). Conservative: no velocity or load in it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ripple {
    /// Amplitude A, N·m or N.
    pub amplitude: f64,
    /// Period P, rad or m (> 0).
    pub period: f64,
    /// Phase φ at q = 0, rad.
    pub phase: f64,
}

/// The power, W, over which load-dependent friction blends from its
/// driving to its back-driven μ (`coulomb_load_back`).
pub const LOAD_POWER_SMOOTHING: f64 = 10.0;

/// Joint effects generated into the joint-force term F(q, q̇) and into M.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct JointEffects {
    /// Viscous friction coefficient b: F += b q̇.
    pub viscous: f64,
    /// Half the difference of the viscous coefficients moving up and down,
    /// (b₊ − b₋)/2: F += a |q̇|, |q̇| smoothed like the Coulomb sign as
    /// q̇ tanh(q̇/ε) (a hydraulic circuit throttled more one way; a
    /// cylinder's unequal areas). |a| ≤ b, checked by the parser.
    pub viscous_asymmetry: f64,
    /// Quadratic (velocity-squared) damping c: F += c q̇ |q̇| (orifice
    /// losses, drag), with |q̇| smoothed like the Coulomb sign:
    /// c q̇² tanh(q̇ / ε).
    pub quadratic_damping: f64,
    /// Coulomb friction level Fc: F += Fc tanh(q̇ / ε) (smooth).
    pub coulomb: f64,
    /// Half the difference of the Coulomb levels moving up and down,
    /// (F₊ − F₋)/2: F += c tanh²(q̇/ε), a force while the joint moves either
    /// way, none at rest (a cylinder's seals that grip harder one way).
    /// |c| ≤ Fc, checked by the parser.
    pub coulomb_asymmetry: f64,
    /// Regularisation velocity ε of the smooth sign, m/s or rad/s.
    pub coulomb_smoothing: f64,
    /// Change of the Coulomb level along the stroke, N·m/rad or N/m: the
    /// level is max(0, Fc + s q) (friction that depends on the position,
    /// e.g. a cylinder's seal load changing with its lever arm; where the
    /// line would turn negative the friction is zero, since friction cannot
    /// push). The clamp is emitted only where it can act: for a joint
    /// without limits, or with the line negative at one of them.
    pub coulomb_slope: f64,
    /// Friction that grows with the drive force, μ (dimensionless): the
    /// Coulomb level is Fc + μ |τ|, τ the joint's actuator force (seals
    /// pressed by the cylinder pressure; gear friction under load). Not in
    /// F(q, q̇): it enters inverse dynamics in closed form,
    /// τ = (u + a |u|) / (1 − a²) with a = μ tanh(q̇/ε) and u the τ without
    /// it, and forward dynamics as τ − a |τ|. 0 ≤ μ < 1 on an actuated
    /// joint, checked by the parser.
    pub coulomb_load: f64,
    /// The same friction's μ while the joint is back-driven (τ q̇ < 0: the
    /// load drives the actuator, as when a slewing drive brakes the
    /// crane), when it differs from `coulomb_load` (a gearbox loses more
    /// power one way than the other); the two blend over τ q̇ within
    /// ±[`LOAD_POWER_SMOOTHING`] W. `None`: `coulomb_load` both ways.
    pub coulomb_load_back: Option<f64>,
    /// Optional Stribeck term: F += (Fs − Fc) exp(−(q̇/vs)²) tanh(q̇/ε).
    pub stribeck: Option<Stribeck>,
    /// Reflected rotor inertia added to M_ii, kg·m² or kg.
    pub armature: f64,
    /// Constant generalized force offset: F += offset.
    pub offset: f64,
    /// A spring on the joint, N·m/rad or N/m: F += k (q − spring_rest)
    /// (a boom's balance or gas spring, hose stiffness on a passive joint;
    /// a spring–damper coordinate has its own `stiffness` instead).
    /// Negative for a linkage that pushes away from its rest.
    pub spring_stiffness: f64,
    /// Position at which the joint spring is relaxed, rad or m.
    pub spring_rest: f64,
    /// Optional force periodic in the position (cogging).
    pub ripple: Option<Ripple>,
}

impl JointEffects {
    /// Whether the joint has friction that grows with its drive force
    /// (`coulomb_load` or `coulomb_load_back`).
    pub fn has_load_friction(&self) -> bool {
        self.coulomb_load != 0.0 || self.coulomb_load_back.is_some_and(|b| b != 0.0)
    }
}

/// A rigid transform: a point p in the child frame maps to `rotation * p + translation`
/// in the parent frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Rotation parent ← child.
    pub rotation: Mat3,
    /// Origin of the child expressed in the parent.
    pub translation: Vec3,
}

impl Transform {
    /// The identity transform.
    pub const IDENTITY: Transform = Transform {
        rotation: IDENTITY,
        translation: [0.0; 3],
    };
}

/// Mass properties of one body.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// Mass, kg (≥ 0; 0 for virtual bodies of base coordinates).
    pub mass: f64,
    /// Centre of mass in the body frame, m.
    pub com: Vec3,
    /// Inertia tensor about the COM in body axes, kg·m² (symmetric; off-diagonals
    /// are the tensor entries, i.e. −∫xy dm).
    pub inertia: Mat3,
}

impl Body {
    /// A massless body.
    pub const MASSLESS: Body = Body {
        mass: 0.0,
        com: [0.0; 3],
        inertia: [[0.0; 3]; 3],
    };
}

/// One joint (= one generalized coordinate) and the body it carries.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Coordinate name (unique, a Rust identifier), e.g. `boom`, `bounce`.
    pub name: String,
    /// Index of the parent joint's body, `None` for the world.
    pub parent: Option<usize>,
    /// Fixed transform parent body frame ← joint frame at q = 0.
    pub origin: Transform,
    /// Unit axis of motion in the joint frame.
    pub axis: Vec3,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Actuated, passive or spring–damper.
    pub role: Role,
    /// Friction, armature, offset.
    pub effects: JointEffects,
    /// Optional position limits (lo, hi).
    pub limits: Option<(f64, f64)>,
    /// The body moved by this joint; its frame is the joint frame after motion.
    pub body: Body,
    /// Locked value when this coordinate is removed in a variant.
    pub locked: Option<f64>,
}

impl Joint {
    /// Whether the Coulomb level Fc + s q (`coulomb_slope`) can reach zero
    /// somewhere the joint may go: it has no limits, or the line is
    /// negative at one of them. Only then is the level clamped at zero.
    pub fn coulomb_level_can_vanish(&self) -> bool {
        let fx = &self.effects;
        fx.coulomb_slope != 0.0
            && self.limits.is_none_or(|(lo, hi)| {
                [lo, hi]
                    .iter()
                    .any(|q| fx.coulomb + fx.coulomb_slope * q < 0.0)
            })
    }
}

/// A named reduced model: the same machine with some coordinates locked.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    /// Variant name, e.g. `feric5`.
    pub name: String,
    /// Short description.
    pub description: String,
    /// (joint index, locked value).
    pub locks: Vec<(usize, f64)>,
}

/// Stiffness and damping between two spring–damper coordinates: a base on
/// tyres that are not symmetric about its centre of mass couples bounce,
/// roll and pitch. F_a += k (q_b − rest_b) + b q̇_b and F_b += k (q_a −
/// rest_a) + b q̇_a (a symmetric stiffness matrix).
#[derive(Clone, Debug, PartialEq)]
pub struct SpringCoupling {
    /// First coordinate (joint name).
    pub a: String,
    /// Second coordinate (joint name).
    pub b: String,
    /// Off-diagonal stiffness, N/rad, N·m/m or N·m/rad.
    pub stiffness: f64,
    /// Off-diagonal damping.
    pub damping: f64,
}

/// One tyre of a compliant base as resolved (its stiffness scale applied):
/// a vertical spring–damper at (x, y) of the base frame, whose deflection is
/// bounce + y·roll − x·pitch.
#[derive(Clone, Debug, PartialEq)]
pub struct TyreSpring {
    /// Name (`tyre #N` when the file gives none).
    pub name: String,
    /// Position in the base frame, m.
    pub position: [f64; 2],
    /// Vertical stiffness, N/m.
    pub stiffness: f64,
    /// Vertical damping, N·s/m.
    pub damping: f64,
}

impl TyreSpring {
    /// ∂(deflection)/∂(bounce, roll, pitch).
    pub fn lever(&self) -> [(&'static str, f64); 3] {
        [
            ("bounce", 1.0),
            ("roll", self.position[1]),
            ("pitch", -self.position[0]),
        ]
    }
}

/// The whole machine.
#[derive(Clone, Debug, PartialEq)]
pub struct Machine {
    /// Model name (a Rust identifier), e.g. `feric8`.
    pub name: String,
    /// Human description.
    pub description: String,
    /// Gravity vector in the world frame, m/s² (includes terrain slope).
    pub gravity: Vec3,
    /// Joints in topological order (parents before children).
    pub joints: Vec<Joint>,
    /// Named variants defined in the file.
    pub variants: Vec<Variant>,
    /// Couplings between spring–damper coordinates (off-diagonal terms).
    pub couplings: Vec<SpringCoupling>,
    /// The tyres a compliant base was resolved from (empty for totals).
    pub tyres: Vec<TyreSpring>,
}

impl Machine {
    /// Indices of the free (unlocked) coordinates, in order.
    pub fn free(&self) -> Vec<usize> {
        (0..self.joints.len())
            .filter(|&i| self.joints[i].locked.is_none())
            .collect()
    }

    /// Number of free coordinates.
    pub fn dof(&self) -> usize {
        self.joints.iter().filter(|j| j.locked.is_none()).count()
    }

    /// The machine with a variant's locks applied, renamed to the variant.
    pub fn variant(&self, name: &str) -> Option<Machine> {
        let v = self.variants.iter().find(|v| v.name == name)?;
        let mut m = self.clone();
        m.name = v.name.clone();
        if !v.description.is_empty() {
            m.description = v.description.clone();
        }
        for &(i, val) in &v.locks {
            m.joints[i].locked = Some(val);
        }
        Some(m)
    }

    /// Total mass of all bodies, kg.
    pub fn total_mass(&self) -> f64 {
        self.joints.iter().map(|j| j.body.mass).sum()
    }
}
