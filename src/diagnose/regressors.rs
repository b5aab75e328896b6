//! The effect catalog's types and shared column builders: the kinds, a
//! candidate, the stacked layout, the trajectory, the model's partials,
//! the options; the families that build the candidates are in
//! `catalog/` (one file each) and in the files of the nonlinear effects.
//!
//! Every catalog effect changes the modelled generalized forces by
//! `Δτ = X(q, q̇, q̈) θ` — exactly for the effects the dynamics is linear in
//! (friction, armature, offsets, inertial parameters, base stiffness and
//! damping), to first order for the rest (terrain slope, sensor offsets),
//! which are refined afterwards. Columns are stacked sample-major over the
//! coordinates that carry a known generalized force and scaled by each
//! coordinate's weight, so one least-squares problem covers them all.

use rayon::prelude::*;
use sylva_codegen::{Dynamics, JointKind, Machine, Role, rnea_terms};

/// What a catalog effect is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EffectKind {
    /// Viscous friction b·q̇ on an actuated joint.
    Viscous,
    /// Quadratic (velocity-squared) damping c·q̇·|q̇| on a joint: orifice
    /// losses of a hydraulic drive, drag.
    QuadraticDamping,
    /// Smooth Coulomb friction Fc·tanh(q̇/ε).
    Coulomb,
    /// Stribeck bump (Fs − Fc)·exp(−(q̇/vs)²)·tanh(q̇/ε).
    Stribeck,
    /// Coulomb level that changes along the stroke: s·q·tanh(q̇/ε).
    CoulombSlope,
    /// Coulomb levels that differ by direction: c·|tanh(q̇/ε)| (computed
    /// c·tanh²(q̇/ε)), a force while moving either way, none at rest.
    CoulombAsymmetry,
    /// Viscous friction that differs by direction: a·|q̇| (a·q̇·tanh(q̇/ε)).
    ViscousAsymmetry,
    /// Friction that grows with the drive force: μ·|τ|·tanh(q̇/ε) on an
    /// actuated joint (seals pressed by the cylinder pressure, gears under
    /// load), fitted with the Coulomb level.
    CoulombLoad,
    /// The same friction larger (or smaller) by Δ while the drive is
    /// back-driven (τ q̇ < 0): a gearbox's losses differ with the direction
    /// of the power (a slewing drive braking the crane); `coulomb_load` μ
    /// while it drives, μ + Δ back-driven (`coulomb_load_back`). Fitted
    /// with `coulomb_load`, its companion.
    CoulombLoadFlow,
    /// Reflected rotor inertia on the diagonal of M.
    Armature,
    /// Constant generalized-force offset.
    Offset,
    /// A spring on an actuated or passive joint, k·(q − rest): a boom's
    /// balance or gas spring, hose stiffness on a passive joint. Fitted as
    /// k·q + c (rest = −c/k), judged on k.
    JointSpring,
    /// A force periodic in the joint position, A sin(2π q/P + φ): cogging
    /// of a slewing drive, an eccentric or bent part. Fitted as
    /// a sin(2π q/P) + b cos(2π q/P) at the period P that explains most of
    /// the residual (the setting `ripple_period`).
    Ripple,
    /// Extra rigid mass fixed to a link (payload, or the link's own mass/COM error).
    Payload,
    /// A payload picked up (or dropped) during the record: on from a time
    /// on (the setting `from_s`, the data's time `t`, s). The
    /// machine changed while it was recorded; undone on the data, not
    /// built into the model.
    PayloadChange,
    /// Gravity direction: ground roll and pitch.
    TerrainSlope,
    /// Gravity magnitude: the model's `g` off by a factor (a wrong site
    /// value or unit, or every weight off alike: a load cell's scale).
    GravityScale,
    /// Base stiffness error on the spring–damper coordinates.
    BaseStiffness,
    /// Base damping error on the spring–damper coordinates.
    BaseDamping,
    /// Progressive (or softening) springs on the spring–damper coordinates:
    /// a cubic term k₃·(q − rest)³ (tyres stiffen as they deflect).
    BaseCubicStiffness,
    /// Stiffness of one tyre of a base on `[[base.tyre]]` (a soft or
    /// under-inflated tyre): changes the base stiffness and couples bounce,
    /// roll and pitch.
    TyreStiffness,
    /// Damping of one tyre of a base on `[[base.tyre]]` (a worn shock
    /// absorber, a tyre of another make): changes the base damping and
    /// couples the velocities of bounce, roll and pitch.
    TyreDamping,
    /// Constant force on the spring–damper coordinates: the home pose is
    /// not an equilibrium (the preload does not follow a payload or the
    /// terrain, a shifted rest position).
    BaseOffset,
    /// Viscous damping of a passive joint.
    PassiveDamping,
    /// Angle/position sensor offset: q_measured = q_true + δ.
    SensorOffset,
    /// A link length off (modified DH `a`): the joint frame sits Δa
    /// farther along the parent frame's x, moving every link beyond it (a
    /// boom or stick longer than drawn, a pin bored elsewhere).
    LinkLength,
    /// A link offset off (modified DH `d`): the joint frame sits Δd
    /// farther along the joint axis (a crane pillar taller than drawn).
    LinkOffset,
    /// A link mounted tilted on a compliant base (a crane pillar on a bent
    /// chassis or mounting plate): its joint frame turned by a roll about
    /// the base's x and a pitch about its y, so that only what it carries
    /// sees gravity tilted (a terrain slope tilts the base too).
    MountTilt,
    /// A link's twist off (modified DH `α`): its joint frame turned about
    /// the parent's x axis (a pin bored askew across the arm).
    LinkTwist,
    /// A joint axis tilted in its joint frame (a misaligned pin bore): the
    /// link turns about an axis leaning by a small angle about the frame's
    /// x and y, the home geometry unchanged.
    AxisTilt,
    /// Torque-channel gain: the `tau` column reads `gain` times the
    /// generalized force (sensor calibration, cylinder area, lever arm).
    /// A property of the data, not of the model.
    TauGain,
    /// A torque channel whose gain changes along the stroke: it reads
    /// (gain + slope·q)·τ (a cylinder's lever arm drawn wrong: the force
    /// is converted with the wrong arm at every angle but one). A property
    /// of the data, not of the model.
    TauGainSlope,
    /// A torque channel that reads a share of another channel's force as
    /// well: τ_col = τ + c·τ_other (a calibration matrix with an
    /// off-diagonal term: pressures of one cylinder in another's force).
    /// Its target is `TO:FROM`. A property of the data, not of the model.
    TauCrosstalk,
    /// A torque channel whose bias drifts linearly in time (a pressure
    /// transducer warming up): reads τ + rate·(t − t_mid), t_mid the middle
    /// of the record (a constant bias is an `offset`). A property of the
    /// data, not of the model.
    TauDrift,
    /// Torque channels late by `delay` seconds against the angles (logger
    /// or sensor-filter lag): target `tau` for every channel, or one
    /// channel's name for its own delay on top. A property of the data,
    /// not of the model.
    TauDelay,
    /// Torque channels read through a first-order lag of time constant T
    /// (a sensor filter; target as for [`EffectKind::TauDelay`]). Found
    /// where a delay is, when it fits better. A property of the data, not
    /// of the model.
    TauLag,
    /// An angle (position) channel late by `delay` seconds against the
    /// torques (a sensor on a wireless node or its own logger): the model
    /// sees that coordinate's past state. A property of the data, not of
    /// the model.
    AngleDelay,
    /// Viscous friction that changes during the record as the machine
    /// warms up (oil, seals): b(t) = b̄ + Δ·(e^(−t/T) − mean), t from the
    /// record's start, T the time constant (its setting), b̄ the level the
    /// model holds. A property of the recording (the machine's state
    /// during it), undone in the data; the model keeps the mean.
    ViscousWarmup,
    /// Coulomb friction that changes during the record as the machine
    /// warms up, as [`EffectKind::ViscousWarmup`].
    CoulombWarmup,
    /// Bearing friction that grows with the force a joint carries: a
    /// Coulomb level r·|f|, f the linear force the joint transmits (for a
    /// prismatic joint its part across the axis), r = μ × the pin's
    /// radius. The model's friction cannot depend on it: undone in the
    /// data, named in a note.
    BearingFriction,
    /// Slide pads of a prismatic joint (a telescope's inner section in
    /// its outer one) whose friction grows with what they carry: a Coulomb
    /// level μ·(|f⊥ − b/L| + |b/L|), f⊥ the force the joint carries across
    /// its axis, b = m⊥ × a its bending moment as a force pair over unit
    /// length, L = L₀ − q the overlap between the pad at the joint's
    /// origin and the one fixed in its parent (L₀ its setting). The
    /// model's friction cannot depend on it: undone in the data, named in
    /// a note.
    PadFriction,
    /// A stiffness and damping between two joints (a hose bundle or a
    /// linkage spanning both): F_a += k q_b + b q̇_b, F_b += k q_a + b q̇_a,
    /// the off-diagonal of their stiffness; `[[coupling]]` in the model.
    /// Its target is `a+b`.
    JointCoupling,
    /// Coulomb friction with presliding (Dahl): after a reversal the
    /// friction changes sign over δ of travel (δ its setting, rad or m)
    /// rather than with the sign of the speed: a level c·z, z the Dahl
    /// state of the measured position, dz = (sign(dq) − z)|dq|/δ. The
    /// model's friction has no state: undone in the data, named in a note.
    CoulombPresliding,
    /// Tyres that can only push: where a tyre's linear force P − k·z − b·ż
    /// (P its share of the static load) turns negative, it has left the
    /// ground and carries nothing, while the model's linear tyre pulls the
    /// machine down. One share θ for every tyre (1: unilateral), its column
    /// Σ ∂z/∂q·min(F, 0). The rigid model cannot express it: undone in the
    /// data, named in a note.
    TyreLiftoff,
    /// The ground under a tyre settling during the record (soft soil): it
    /// sinks by S (1 − e^(−t/T)), T a setting, so the tyre's force falls
    /// by its stiffness times that. A property of the recording (where the
    /// machine stood), undone in the data.
    TyreSettling,
    /// A load hanging on a sling from a point of a link, which the model
    /// holds rigidly there: its swing pulls on the point with m·L·ü beyond
    /// the rigid load (u the sling's direction, simulated from the measured
    /// motion). The sling length, damping ratio and point are settings, the
    /// mass the parameter. The generated model has no unmeasured joints to
    /// hold it: undone in the data, named in a note.
    HangingLoad,
    /// A torque channel with hysteresis (a pressure transducer's, a load
    /// pin's): it reads low while the force rises and high while it falls,
    /// by `hysteresis` once the force has moved the loop's width, whatever
    /// the rate. Column: the mean of plays of half-widths up to the width
    /// (a setting) on the channel, less the channel, per half the width.
    /// A property of the data, not of the model.
    TauHysteresis,
    /// A torque channel that saturates softly towards the end of its range
    /// (an amplifier or converter near full scale): it reads
    /// τ − c·sign(τ)·(|τ| − k)³ beyond the knee k (a setting), exactly
    /// below it. A property of the data, not of the model.
    TauSaturation,
    /// An angle channel whose zero drifts from the record's start and
    /// settles, δ(1 − e^(−t/T)) (a sensor warming up after power-on), T a
    /// setting fitted with T·∂/∂T as its second column. A property of the
    /// data.
    AngleDrift,
    /// An angle channel whose error is periodic in the angle it reads (an
    /// eccentric encoder pinion or measuring wheel, a resolver's pole
    /// error): q + a sin(2πq/P) + b cos(2πq/P), P a setting. A property
    /// of the data, not of the model.
    AngleRipple,
    /// Play in an angle sensor's linkage (worn pins, a loose coupling): the
    /// reading lags the joint by g (half the clearance) with the sign of
    /// the motion, −g·tanh(q̇/ε), ε a setting. A property of the data.
    AnglePlay,
    /// A link that bends (an elastic boom): a hinge of compliance c at a
    /// distance along the link (a setting) turning everything beyond it by
    /// −c times the moment it carries (quasi-static). The generated model
    /// is rigid: undone in the data.
    LinkFlex,
    /// A hydraulic cylinder's end-of-stroke cushion at the upper end of a
    /// joint's stroke: an orifice force C·q̇²·S((q − q₀)/w) moving towards
    /// it (S a smoothstep; q₀, w settings), none moving away. The model's
    /// friction cannot depend on the position: undone in the data.
    CushionUpper,
    /// The cushion at the lower end: −C·q̇²·S((q₀ − q)/w) moving down.
    CushionLower,
    /// An angle (or position) channel that reads `gain` times the joint
    /// coordinate: a sensor scale error (a potentiometer's or an
    /// inclinometer's calibration, a wrong gear ratio of an encoder). A
    /// property of the data, not of the model.
    AngleGain,
    /// The logger's clock off its time stamps: the samples were taken
    /// `scale` times faster than stamped (a divider giving 50.5 Hz for
    /// 50), so every rate in the file is 1/scale, every acceleration
    /// 1/scale² of the machine's. A property of the data, not of the model.
    TimeScale,
    /// A compliant drive whose angle sensor sits on the drive side (an
    /// encoder on the slew motor or pinion): the link lags the measured
    /// angle by compliance · τ. A property of how the joint is measured,
    /// corrected when the data is loaded.
    DriveCompliance,
}

impl EffectKind {
    /// Name used in reports.
    pub fn as_str(self) -> &'static str {
        match self {
            EffectKind::Viscous => "viscous",
            EffectKind::QuadraticDamping => "quadratic_damping",
            EffectKind::Coulomb => "coulomb",
            EffectKind::Stribeck => "stribeck",
            EffectKind::CoulombSlope => "coulomb_slope",
            EffectKind::CoulombAsymmetry => "coulomb_asymmetry",
            EffectKind::ViscousAsymmetry => "viscous_asymmetry",
            EffectKind::CoulombLoad => "coulomb_load",
            EffectKind::CoulombLoadFlow => "coulomb_load_flow",
            EffectKind::Armature => "armature",
            EffectKind::Offset => "offset",
            EffectKind::JointSpring => "joint_spring",
            EffectKind::Ripple => "ripple",
            EffectKind::Payload => "payload",
            EffectKind::PayloadChange => "payload_change",
            EffectKind::TerrainSlope => "terrain_slope",
            EffectKind::GravityScale => "gravity_scale",
            EffectKind::BaseStiffness => "base_stiffness",
            EffectKind::BaseDamping => "base_damping",
            EffectKind::BaseCubicStiffness => "base_cubic_stiffness",
            EffectKind::TyreStiffness => "tyre_stiffness",
            EffectKind::TyreDamping => "tyre_damping",
            EffectKind::BaseOffset => "base_offset",
            EffectKind::PassiveDamping => "passive_damping",
            EffectKind::SensorOffset => "sensor_offset",
            EffectKind::LinkLength => "link_length",
            EffectKind::LinkOffset => "link_offset",
            EffectKind::MountTilt => "mount_tilt",
            EffectKind::LinkTwist => "link_twist",
            EffectKind::AxisTilt => "axis_tilt",
            EffectKind::TauGain => "tau_gain",
            EffectKind::TauGainSlope => "tau_gain_slope",
            EffectKind::TauCrosstalk => "tau_crosstalk",
            EffectKind::TauDelay => "tau_delay",
            EffectKind::TauDrift => "tau_drift",
            EffectKind::TauLag => "tau_lag",
            EffectKind::DriveCompliance => "drive_compliance",
            EffectKind::AngleGain => "angle_gain",
            EffectKind::AngleDelay => "angle_delay",
            EffectKind::ViscousWarmup => "viscous_warmup",
            EffectKind::CoulombWarmup => "coulomb_warmup",
            EffectKind::TyreSettling => "tyre_settling",
            EffectKind::TyreLiftoff => "tyre_liftoff",
            EffectKind::BearingFriction => "bearing_friction",
            EffectKind::PadFriction => "pad_friction",
            EffectKind::JointCoupling => "joint_coupling",
            EffectKind::CoulombPresliding => "coulomb_presliding",
            EffectKind::HangingLoad => "hanging_load",
            EffectKind::TauHysteresis => "tau_hysteresis",
            EffectKind::TauSaturation => "tau_saturation",
            EffectKind::AngleRipple => "angle_ripple",
            EffectKind::AngleDrift => "angle_drift",
            EffectKind::AnglePlay => "angle_play",
            EffectKind::LinkFlex => "link_flex",
            EffectKind::CushionUpper => "end_cushion_upper",
            EffectKind::CushionLower => "end_cushion_lower",
            EffectKind::TimeScale => "time_scale",
        }
    }

    /// Whether the model is re-linearised around the effect (built into it)
    /// rather than fitted linearly: the terrain slope, sensor offsets and
    /// link geometry enter the kinematics.
    pub fn is_nonlinear(self) -> bool {
        matches!(
            self,
            EffectKind::TerrainSlope
                | EffectKind::SensorOffset
                | EffectKind::LinkLength
                | EffectKind::LinkOffset
                | EffectKind::MountTilt
                | EffectKind::LinkTwist
                | EffectKind::AxisTilt
        )
    }

    /// Whether only the first parameter decides significance (a payload's
    /// mass, a joint spring's stiffness): the others (first moments, the
    /// force at q = 0) are what small model errors look like alone.
    pub fn judged_on_first(self) -> bool {
        matches!(
            self,
            EffectKind::Payload
                | EffectKind::PayloadChange
                | EffectKind::JointSpring
                | EffectKind::ViscousWarmup
                | EffectKind::CoulombWarmup
                | EffectKind::TyreSettling
                | EffectKind::AngleDrift
        )
    }

    /// Whether the effect is a rigid mass (its values the ten inertial
    /// parameters δπ, its covariance over the point mass (m, c)).
    pub fn is_mass(self) -> bool {
        matches!(self, EffectKind::Payload | EffectKind::PayloadChange)
    }

    /// Whether the effect is a property of the recording (corrected when
    /// the data is loaded) rather than of the model.
    pub fn is_sensor(self) -> bool {
        matches!(
            self,
            EffectKind::TauGain
                | EffectKind::TauGainSlope
                | EffectKind::TauCrosstalk
                | EffectKind::TauDrift
                | EffectKind::TauDelay
                | EffectKind::TauLag
                | EffectKind::DriveCompliance
                | EffectKind::AngleGain
                | EffectKind::AngleDelay
                | EffectKind::TimeScale
                | EffectKind::PayloadChange
                | EffectKind::ViscousWarmup
                | EffectKind::CoulombWarmup
                | EffectKind::TyreSettling
                | EffectKind::TyreLiftoff
                | EffectKind::BearingFriction
                | EffectKind::PadFriction
                | EffectKind::CoulombPresliding
                | EffectKind::HangingLoad
                | EffectKind::TauHysteresis
                | EffectKind::TauSaturation
                | EffectKind::AngleDrift
                | EffectKind::AngleRipple
                | EffectKind::AnglePlay
                | EffectKind::LinkFlex
                | EffectKind::CushionUpper
                | EffectKind::CushionLower
        )
    }

    /// Whether the effect changes in time as e^(−t/T), T its setting,
    /// fitted with T·∂/∂T as its second column.
    pub fn settles(self) -> bool {
        matches!(
            self,
            EffectKind::ViscousWarmup
                | EffectKind::CoulombWarmup
                | EffectKind::TyreSettling
                | EffectKind::AngleDrift
        )
    }
}

/// One catalog candidate: an effect at one place, with its regressor columns.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// Effect kind.
    pub kind: EffectKind,
    /// Coordinate or link it acts at (`"world"` for the terrain).
    pub target: String,
    /// Parameter names (SI units implied by the kind).
    pub params: Vec<String>,
    /// Columns (stacked, weighted), one per parameter.
    pub cols: Vec<Vec<f64>>,
    /// Fixed setting used to build the columns (Stribeck velocity, ε …), for the report.
    pub setting: Option<(String, f64)>,
    /// Coordinates (model order) the effect acts on directly.
    pub coords: Vec<usize>,
    /// Columns used only to refine the estimate (a payload's six inertia
    /// columns: the point-mass fit is nonlinear in the COM).
    pub extra: Vec<Vec<f64>>,
    /// Seconds a `payload_change` takes its load up over (0: at once);
    /// `None` for every other kind.
    pub take_up_s: Option<f64>,
    /// Further settings that shape the columns (a hanging load's sling
    /// length, damping ratio and point), by name; empty for most kinds.
    pub shape: Vec<(String, f64)>,
}

impl Candidate {
    /// A one-parameter effect at coordinate `coord` (a joint's friction,
    /// armature, offset, a sensor effect of its channel).
    pub(crate) fn single(
        kind: EffectKind,
        target: String,
        param: &str,
        col: Vec<f64>,
        setting: Option<(&str, f64)>,
        coord: usize,
    ) -> Candidate {
        Candidate {
            kind,
            target,
            params: vec![param.into()],
            cols: vec![col],
            setting: setting.map(|(k, v)| (k.into(), v)),
            coords: vec![coord],
            extra: Vec::new(),
            take_up_s: None,
            shape: Vec::new(),
        }
    }
}

/// Whether a joint moves all the time: a direction-dependent Coulomb
/// column tanh²(q̇/ε) is then nearly a constant, an offset; the two differ
/// only where the joint rests. Rest is |q̇| below 2 % of its RMS (ε of the
/// motion, not of a friction model: a smooth sign that is too wide sees
/// every reversal as a rest), and "all the time" a cos² ≥ 0.98 of that
/// column with a constant.
pub(crate) fn never_rests(qd: &[f64]) -> bool {
    let n = qd.len() as f64;
    let rms = (qd.iter().map(|v| v * v).sum::<f64>() / n.max(1.0)).sqrt();
    if rms <= 0.0 {
        return false;
    }
    let eps = 0.02 * rms;
    let (m1, m2) = qd.iter().fold((0.0, 0.0), |(a, b), v| {
        let s2 = (v / eps).tanh().powi(2);
        (a + s2, b + s2 * s2)
    });
    m2 > 0.0 && m1 * m1 / (n * m2) >= 0.98
}

/// Stacked layout of the least-squares problem.
///
/// Every series (one coordinate of a residual or column, over the samples)
/// is smoothed by the residual kernel of consistent filtering and kept at
/// every `stride`-th sample before it is stacked: the fit then sees the
/// same band as the noise floor, with far fewer rows.
#[derive(Clone, Debug)]
pub struct Layout {
    /// Model coordinates that give rows (known generalized force).
    pub rows: Vec<usize>,
    /// Weight (1/σ) per row coordinate.
    pub weight: Vec<f64>,
    /// Number of input samples.
    pub samples: usize,
    /// Residual kernel (weights summing to 1, centred); empty for none.
    pub kernel: Vec<f64>,
    /// Keep every `stride`-th smoothed sample (≥ 1).
    pub stride: usize,
    /// Input samples left out at each end: there the truncated residual
    /// kernel no longer composes with the state kernel into a derivative
    /// kernel, and raw q̈ noise leaks through.
    pub skip: usize,
}

impl Layout {
    /// A layout without smoothing or decimation.
    pub fn plain(rows: Vec<usize>, weight: Vec<f64>, samples: usize) -> Layout {
        Layout {
            rows,
            weight,
            samples,
            kernel: Vec::new(),
            stride: 1,
            skip: 0,
        }
    }
    /// Range of decimated samples kept (indices into the full decimated series).
    fn kept(&self) -> std::ops::Range<usize> {
        let stride = self.stride.max(1);
        let skip = self.skip.min(self.samples / 2);
        let i0 = skip.div_ceil(stride);
        let i1 = (self.samples - skip).div_ceil(stride).max(i0);
        i0..i1
    }
    /// Samples kept after decimation.
    pub fn out_samples(&self) -> usize {
        self.kept().len()
    }
    /// Input sample of output sample `i`.
    pub fn input_index(&self, i: usize) -> usize {
        (self.kept().start + i) * self.stride.max(1)
    }
    /// Stacked length.
    pub fn len(&self) -> usize {
        self.out_samples() * self.rows.len()
    }
    /// True when there is nothing to fit.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Position of model coordinate `c` among the rows.
    pub fn row_of(&self, c: usize) -> Option<usize> {
        self.rows.iter().position(|&r| r == c)
    }
    /// One series smoothed and decimated (renormalised kernel at the ends).
    pub fn post(&self, x: &[f64]) -> Vec<f64> {
        let stride = self.stride.max(1);
        let full: Vec<f64> = if self.kernel.len() <= 1 {
            x.iter().step_by(stride).copied().collect()
        } else {
            crate::data::filter::smooth_renormalised(x, &self.kernel, stride)
        };
        let k = self.kept();
        full[k.start.min(full.len())..k.end.min(full.len())].to_vec()
    }
    /// Stacks a per-coordinate, per-sample function (full model coordinate
    /// vectors) into a weighted column.
    pub fn stack(&self, per_sample: &[Vec<f64>]) -> Vec<f64> {
        self.stack_fn(per_sample.len(), |k, c| per_sample[k][c])
    }
    /// [`Layout::stack`] of `f(sample, coordinate)` over `count` samples.
    pub(crate) fn stack_fn(&self, count: usize, f: impl Fn(usize, usize) -> f64) -> Vec<f64> {
        let nr = self.rows.len();
        let mut out = vec![0.0; self.len()];
        let mut series = vec![0.0; count];
        for (ri, &c) in self.rows.iter().enumerate() {
            for (k, v) in series.iter_mut().enumerate() {
                *v = f(k, c);
            }
            if series.iter().all(|v| *v == 0.0) {
                continue;
            }
            for (k, v) in self.post(&series).into_iter().enumerate() {
                out[k * nr + ri] = v * self.weight[ri];
            }
        }
        out
    }
    /// A column non-zero only on coordinate `c`: `f(k)` at sample k.
    pub fn single(&self, c: usize, f: impl Fn(usize) -> f64) -> Option<Vec<f64>> {
        let ri = self.row_of(c)?;
        let nr = self.rows.len();
        let mut out = vec![0.0; self.len()];
        let series: Vec<f64> = (0..self.samples).map(f).collect();
        for (k, v) in self.post(&series).into_iter().enumerate() {
            out[k * nr + ri] = v * self.weight[ri];
        }
        Some(out)
    }
}

/// Trajectory in model (free) coordinates, sample-major.
pub struct Trajectory<'a> {
    /// Positions per sample.
    pub q: &'a [Vec<f64>],
    /// Velocities per sample.
    pub qd: &'a [Vec<f64>],
    /// Accelerations per sample.
    pub qdd: &'a [Vec<f64>],
    /// How each coordinate's q̈ was obtained (its smoothing is applied to
    /// joint-local effect signals, see [`Trajectory::seen`]).
    pub smooth: &'a [crate::data::DerivativeSource],
    /// Sample period, s.
    pub dt: f64,
    /// Time of the first sample, s.
    pub t0: f64,
}

impl Trajectory<'_> {
    /// A joint-local effect signal as the residual sees it. An effect that
    /// switches quickly (Coulomb friction at a velocity reversal) makes q̈
    /// jump; the differentiation smooths that jump away, so the residual
    /// holds the effect smoothed by the same filter. Applying the filter to
    /// the regressor keeps the estimate unbiased.
    pub fn seen(&self, c: usize, raw: Vec<f64>) -> Vec<f64> {
        match self.smooth.get(c) {
            Some(s) => s.smooth_like(&raw, self.dt),
            None => raw,
        }
    }
}

pub(crate) fn expand(m: &Machine, x: &[f64], positions: bool) -> Vec<f64> {
    let mut k = 0;
    m.joints
        .iter()
        .map(|j| match j.locked {
            Some(v) => {
                if positions {
                    v
                } else {
                    0.0
                }
            }
            None => {
                let v = x[k];
                k += 1;
                v
            }
        })
        .collect()
}

/// Generalized-force regressor of one body's ten inertial parameters
/// (m, m·c, inertia about the body origin: xx, yy, zz, xy, yz, xz as tensor
/// entries), for every free coordinate, at one state. Linear and exact.
/// Ten-parameter inertial regressors of several bodies at one state
/// (free coordinates in, one column per parameter and body out).
pub fn body_regressors(
    m: &Machine,
    free: &[usize],
    bodies: &[usize],
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
) -> Vec<[Vec<f64>; 10]> {
    let qa = expand(m, q, true);
    let qda = expand(m, qd, false);
    let qdda = expand(m, qdd, false);
    let (_, terms) = rnea_terms(m, &qa, &qda, &qdda, m.gravity);
    bodies
        .iter()
        .map(|&b| body_regressor(m, free, &terms, b))
        .collect()
}

fn body_regressor(
    m: &Machine,
    free: &[usize],
    terms: &[sylva_codegen::BodyTerms<f64>],
    body: usize,
) -> [Vec<f64>; 10] {
    let pos = free_positions(m, free);
    let nf = free.len();
    let mut flat = vec![0.0; 10 * nf];
    body_regressor_into(m, &pos, terms, body, &mut flat);
    std::array::from_fn(|p| flat[p * nf..(p + 1) * nf].to_vec())
}

/// Position of each joint among the free coordinates.
pub(crate) fn free_positions(m: &Machine, free: &[usize]) -> Vec<Option<usize>> {
    (0..m.joints.len())
        .map(|i| free.iter().position(|&f| f == i))
        .collect()
}

/// [`body_regressor`] into `out` (parameter-major, `10 × free`, zeroed by
/// the caller).
pub(crate) fn body_regressor_into(
    m: &Machine,
    free_pos: &[Option<usize>],
    terms: &[sylva_codegen::BodyTerms<f64>],
    body: usize,
    out: &mut [f64],
) {
    let nf = out.len() / 10;
    let t = &terms[body];
    let (w, wd, vd) = (t.w, t.wd, t.vd);
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    // wrench (f, n about origin) per unit parameter, body frame
    let mut wrenches = [([0.0; 3], [0.0; 3]); 10];
    wrenches[0] = (vd, [0.0; 3]);
    for a in 0..3 {
        let mut h = [0.0; 3];
        h[a] = 1.0;
        let f = {
            let x = cross(wd, h);
            let y = cross(w, cross(w, h));
            [x[0] + y[0], x[1] + y[1], x[2] + y[2]]
        };
        wrenches[1 + a] = (f, cross(h, vd));
    }
    let pairs = [(0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2)];
    for (p, &(a, b)) in pairs.iter().enumerate() {
        let mut inertia = [[0.0; 3]; 3];
        inertia[a][b] = 1.0;
        inertia[b][a] = 1.0;
        let mv = |v: [f64; 3]| {
            [
                inertia[0][0] * v[0] + inertia[0][1] * v[1] + inertia[0][2] * v[2],
                inertia[1][0] * v[0] + inertia[1][1] * v[1] + inertia[1][2] * v[2],
                inertia[2][0] * v[0] + inertia[2][1] * v[1] + inertia[2][2] * v[2],
            ]
        };
        let iw = mv(w);
        let a1 = mv(wd);
        let a2 = cross(w, iw);
        wrenches[4 + p] = ([0.0; 3], [a1[0] + a2[0], a1[1] + a2[1], a1[2] + a2[2]]);
    }
    for (p, &(f0, n0)) in wrenches.iter().enumerate() {
        wrench_tau(
            m,
            free_pos,
            terms,
            body,
            f0,
            n0,
            &mut out[p * nf..(p + 1) * nf],
        );
    }
}

/// The generalized forces (free coordinates, into `tau`) that hold a
/// wrench on `body`: force `f` and moment `n` about its origin, in its
/// frame. Entries of coordinates the wrench does not reach are left alone.
pub(crate) fn wrench_tau(
    m: &Machine,
    free_pos: &[Option<usize>],
    terms: &[sylva_codegen::BodyTerms<f64>],
    body: usize,
    f: [f64; 3],
    n: [f64; 3],
    tau: &mut [f64],
) {
    use sylva_codegen::{add, cross, dot, mul_mv};
    let (mut f, mut n) = (f, n);
    let mut k = body;
    loop {
        let j = &m.joints[k];
        if let Some(c) = free_pos[k] {
            tau[c] = match j.kind {
                JointKind::Revolute => dot(n, j.axis),
                JointKind::Prismatic => dot(f, j.axis),
            };
        }
        let Some(parent) = j.parent else { break };
        let rf = mul_mv(&terms[k].rot, f);
        n = add(mul_mv(&terms[k].rot, n), cross(terms[k].pos, rf));
        f = rf;
        k = parent;
    }
}

/// Plays in the hysteresis shape.
const PLAYS: usize = 16;

/// The shape of a channel's hysteresis of width `width` (N·m or N): the
/// mean of plays (backlash operators) of half-widths width·(i − ½)/16 run
/// along `tau` from its first value, less `tau`, over half the width; −1
/// once the force has risen by the width from rest (by twice it after a
/// reversal), +1 once it has fallen so (a Prandtl–Ishlinskii loop of
/// uniform density). The channel is smoothed first (a Gaussian of σ =
/// three samples): the narrow plays would follow its noise and put it
/// into the shape.
pub fn hysteresis_shape(tau: &[f64], width: f64) -> Vec<f64> {
    let kernel = crate::data::filter::Kernels::gaussian(3.0, 1.0).k0;
    let tau = &crate::data::filter::smooth_renormalised(tau, &kernel, 1);
    let r: Vec<f64> = (0..PLAYS)
        .map(|i| width * (i as f64 + 0.5) / PLAYS as f64)
        .collect();
    let mut y = [tau.first().copied().unwrap_or(0.0); PLAYS];
    tau.iter()
        .map(|&t| {
            let mut sum = 0.0;
            for (y, r) in y.iter_mut().zip(&r) {
                *y = y.clamp(t - r, t + r);
                sum += *y;
            }
            (sum / PLAYS as f64 - t) / (0.5 * width)
        })
        .collect()
}

/// The reading deficit of a channel saturating beyond the knee `knee`, per
/// unit of c: sign(τ)·(|τ| − knee)³ beyond it, 0 below (the first term of
/// any saturation that leaves the line with its slope, S·tanh(u/S) = u −
/// u³/(3S²) + …).
pub fn saturation_shape(tau: &[f64], knee: f64) -> Vec<f64> {
    tau.iter()
        .map(|&t| {
            let u = (t.abs() - knee).max(0.0);
            t.signum() * u * u * u
        })
        .collect()
}

/// The force a channel saturating with `c` beyond `knee` read as `read`:
/// the root u of |read| − knee = u − c·u³ on the rising branch (u below
/// 1/√(3c); held at the branch's top where the reading is past what the
/// curve reaches), by Newton's method from u = |read| − knee.
pub fn unsaturated(read: f64, c: f64, knee: f64) -> f64 {
    let over = read.abs() - knee;
    if over <= 0.0 || c <= 0.0 {
        return read;
    }
    let top = 1.0 / (3.0 * c).sqrt();
    if over >= top - c * top * top * top {
        return read.signum() * (knee + top);
    }
    let mut u = over;
    for _ in 0..50 {
        let f = u - c * u * u * u - over;
        let step = f / (1.0 - 3.0 * c * u * u);
        u = (u - step).clamp(0.0, top);
        if step.abs() <= 1e-12 * (1.0 + u) {
            break;
        }
    }
    read.signum() * (knee + u)
}

/// The target of a cross-talk: channel `to` reads a share of `from`.
pub fn crosstalk_target(to: &str, from: &str) -> String {
    format!("{to}:{from}")
}

/// The channels (`to`, `from`) of a cross-talk target.
pub fn crosstalk_channels(target: &str) -> Option<(&str, &str)> {
    target.split_once(':')
}

/// (τ(x(h)) − τ(x(−h))) / (2h) at sample `k`: the central difference of
/// the whole model along a change of the state, `shift(s, q, q̇, q̈)`
/// moving sample `k`'s state by s along it.
pub(crate) fn state_derivative(
    dynamics: &Dynamics,
    traj: &Trajectory<'_>,
    k: usize,
    h: f64,
    shift: impl Fn(f64, &mut [f64], &mut [f64], &mut [f64]),
) -> Vec<f64> {
    let shifted = |s: f64| {
        let (mut q, mut qd, mut qdd) = (traj.q[k].clone(), traj.qd[k].clone(), traj.qdd[k].clone());
        shift(s, &mut q, &mut qd, &mut qdd);
        dynamics.inverse_dynamics(&q, &qd, &qdd)
    };
    let (a, b) = (shifted(h), shifted(-h));
    a.iter().zip(&b).map(|(x, y)| (x - y) / (2.0 * h)).collect()
}

/// −∂τ/∂q_c, −∂τ/∂q̇_c, −∂τ/∂q̈_c of every coordinate c at every sample,
/// each computed once when first asked for: how the modelled generalized
/// forces change per unit of a reading that is too high (central
/// differences of the whole model; τ is quadratic in q̇ and linear in q̈,
/// so those two are exact). Every sensor-reading column (an offset, a
/// gain, a delay, a compliance, a periodic error) is a combination of
/// them.
pub struct Partials {
    /// Per coordinate, per partial (q, q̇, q̈): one vector per sample.
    cells: Vec<[std::sync::OnceLock<Vec<Vec<f64>>>; 3]>,
}

impl Partials {
    /// An empty cache for `n` coordinates.
    pub fn new(n: usize) -> Partials {
        Partials {
            cells: (0..n)
                .map(|_| std::array::from_fn(|_| std::sync::OnceLock::new()))
                .collect(),
        }
    }

    /// Partial `which` (0: q, 1: q̇, 2: q̈) of coordinate `c`, per sample.
    pub fn part(
        &self,
        dynamics: &Dynamics,
        traj: &Trajectory<'_>,
        c: usize,
        which: usize,
    ) -> &[Vec<f64>] {
        self.cells[c][which].get_or_init(|| {
            debug_assert_eq!(traj.q.len(), traj.qd.len());
            let h = 1e-6;
            (0..traj.q.len())
                .into_par_iter()
                .map(|k| {
                    let along =
                        state_derivative(dynamics, traj, k, h, |s, q, qd, qdd| match which {
                            0 => q[c] += s,
                            1 => qd[c] += s,
                            _ => qdd[c] += s,
                        });
                    along.into_iter().map(|x| -x).collect()
                })
                .collect()
        })
    }

    /// The generalized-force change per sample of coordinate `c`'s
    /// reading being `dir(k)` = (δq, δq̇, δq̈) too high; `used` says which
    /// of the three `dir` can make non-zero (the others are not computed).
    pub fn reading(
        &self,
        dynamics: &Dynamics,
        traj: &Trajectory<'_>,
        c: usize,
        used: [bool; 3],
        dir: impl Fn(usize) -> [f64; 3] + Sync,
    ) -> Vec<Vec<f64>> {
        let parts: Vec<Option<&[Vec<f64>]>> = (0..3)
            .map(|w| used[w].then(|| self.part(dynamics, traj, c, w)))
            .collect();
        (0..traj.q.len())
            .into_par_iter()
            .map(|k| {
                let d = dir(k);
                let mut out = vec![0.0; traj.q[k].len()];
                for (w, p) in parts.iter().enumerate() {
                    if let Some(p) = p {
                        for (o, x) in out.iter_mut().zip(&p[k]) {
                            *o += d[w] * x;
                        }
                    }
                }
                out
            })
            .collect()
    }
}

/// How much of the residual a column alone explains: (x·y)²/(x·x).
pub(crate) fn best_match(col: &[f64], residual: &[f64]) -> f64 {
    let (dot, nn) = col
        .iter()
        .zip(residual)
        .fold((0.0, 0.0), |(d, s), (x, y)| (d + x * y, s + x * x));
    if nn > 0.0 { dot * dot / nn } else { 0.0 }
}

/// Of the columns `col` builds at each setting (none where it cannot),
/// the setting and column that best match `residual` (the first of the
/// best).
pub(crate) fn best_setting(
    settings: impl IntoIterator<Item = f64>,
    residual: &[f64],
    col: impl Fn(f64) -> Option<Vec<f64>>,
) -> Option<(f64, Vec<f64>)> {
    let mut best: Option<(f64, f64, Vec<f64>)> = None;
    for x in settings {
        let Some(c) = col(x) else { continue };
        let score = best_match(&c, residual);
        if best.as_ref().is_none_or(|b| score > b.1) {
            best = Some((x, score, c));
        }
    }
    best.map(|b| (b.0, b.2))
}

/// [`best_match`] where the column's coefficient comes out positive (a
/// mass, a resistance), else 0.
pub(crate) fn positive_match(col: &[f64], residual: &[f64]) -> f64 {
    let dot: f64 = col.iter().zip(residual).map(|(x, y)| x * y).sum();
    if dot > 0.0 {
        best_match(col, residual)
    } else {
        0.0
    }
}

/// One effect's columns at several settings, each with its score: all of
/// them for the selection to choose from, or (a refit of given effects)
/// the one that best matches the residual.
pub(crate) fn only_best<X>(
    opts: &CatalogOptions,
    mut columns: Vec<X>,
    score: impl Fn(&X) -> f64,
) -> Vec<X> {
    if opts.only.is_some() && columns.len() > 1 {
        // the first of the best (a NaN score is never the best)
        let mut best = 0;
        for i in 1..columns.len() {
            if score(&columns[i]) > score(&columns[best]) || score(&columns[best]).is_nan() {
                best = i;
            }
        }
        columns = vec![columns.swap_remove(best)];
    }
    columns
}

/// The warm-up time constants to try for `kind` at `joint`, s: the settled
/// one, else the shares of the record's length.
pub(crate) fn warmup_times(
    opts: &CatalogOptions,
    kind: EffectKind,
    joint: &str,
    samples: usize,
    dt: f64,
) -> Vec<f64> {
    if let Some(&(_, _, t)) = opts
        .warmup_at
        .iter()
        .find(|(k, j, _)| *k == kind && j == joint)
    {
        return vec![t];
    }
    let length = samples.saturating_sub(1) as f64 * dt;
    opts.warmup_shares
        .iter()
        .map(|s| s * length)
        .filter(|t| *t > 0.0)
        .collect()
}

/// e^(−t_k/T) less its mean over the record, t_k = k·dt: the shape of a
/// friction level settling with time constant T (its mean is the level);
/// and T times its derivative in T, (t/T)·e^(−t/T), less its mean.
pub fn warmup_shape(samples: usize, dt: f64, time_constant: f64) -> [Vec<f64>; 2] {
    let centred = |f: &dyn Fn(f64) -> f64| {
        let w: Vec<f64> = (0..samples)
            .map(|k| f(k as f64 * dt / time_constant))
            .collect();
        let mean = w.iter().sum::<f64>() / samples.max(1) as f64;
        w.into_iter().map(|x| x - mean).collect::<Vec<f64>>()
    };
    [centred(&|x| (-x).exp()), centred(&|x| x * (-x).exp())]
}

/// `f` of the Newton–Euler terms of every body at each sample of `traj`
/// (the current model's, gravity included), in parallel.
fn per_sample_terms<T: Send>(
    dynamics: &Dynamics,
    traj: &Trajectory<'_>,
    f: impl Fn(&[sylva_codegen::BodyTerms<f64>]) -> T + Sync,
) -> Vec<T> {
    let m = dynamics.machine();
    (0..traj.q.len())
        .into_par_iter()
        .map(|k| {
            let (qa, qda, qdda) = (
                expand(m, &traj.q[k], true),
                expand(m, &traj.qd[k], false),
                expand(m, &traj.qdd[k], false),
            );
            f(&rnea_terms(m, &qa, &qda, &qdda, m.gravity).1)
        })
        .collect()
}

/// The linear force each free joint carries per sample, |f| (for a
/// prismatic joint its part across the axis), coordinate-major: the load
/// on its bearing.
pub fn carried_forces(dynamics: &Dynamics, traj: &Trajectory<'_>) -> Vec<Vec<f64>> {
    let m = dynamics.machine();
    let free = dynamics.free();
    let per: Vec<Vec<f64>> = per_sample_terms(dynamics, traj, |terms| {
        free.iter()
            .map(|&i| {
                let f = terms[i].f;
                let along = match m.joints[i].kind {
                    JointKind::Revolute => 0.0,
                    JointKind::Prismatic => {
                        let e = m.joints[i].axis;
                        f[0] * e[0] + f[1] * e[1] + f[2] * e[2]
                    }
                };
                (f.iter().map(|x| x * x).sum::<f64>() - along * along)
                    .max(0.0)
                    .sqrt()
            })
            .collect()
    });
    (0..free.len())
        .map(|c| per.iter().map(|v| v[c]).collect())
        .collect()
}

/// The Coulomb smoothing velocity ε of joint `j` (its model's, else 0.01
/// rad/s or m/s): what a friction column or a friction undone in the data
/// switches with, tanh(q̇/ε).
pub(crate) fn friction_smoothing(j: &sylva_codegen::Joint) -> f64 {
    let eps = j.effects.coulomb_smoothing;
    if eps > 0.0 { eps } else { 0.01 }
}

/// What a prismatic joint carries besides its drive at one sample: the
/// force across its axis and its bending moment as a force pair over unit
/// length (see [`carried_wrenches`]).
pub type Carried = [[f64; 3]; 2];

/// At each prismatic coordinate (`None` at the others), per sample, what
/// the joint carries besides its drive: the force across its axis f⊥ and
/// its bending moment as a force pair over unit length, b = m⊥ × a (a the
/// axis, m⊥ the moment about its origin across the axis), in its frame.
pub fn carried_wrenches(
    dynamics: &Dynamics,
    traj: &Trajectory<'_>,
) -> Vec<Option<Vec<[[f64; 3]; 2]>>> {
    let m = dynamics.machine();
    let free = dynamics.free();
    let prismatic: Vec<bool> = free
        .iter()
        .map(|&i| m.joints[i].kind == JointKind::Prismatic)
        .collect();
    if !prismatic.contains(&true) {
        return vec![None; free.len()];
    }
    let across = |v: [f64; 3], a: [f64; 3]| {
        let d = v[0] * a[0] + v[1] * a[1] + v[2] * a[2];
        [v[0] - d * a[0], v[1] - d * a[1], v[2] - d * a[2]]
    };
    let per: Vec<Vec<Carried>> = per_sample_terms(dynamics, traj, |terms| {
        free.iter()
            .zip(&prismatic)
            .filter(|x| *x.1)
            .map(|(&i, _)| {
                let a = m.joints[i].axis;
                let (f, n) = (across(terms[i].f, a), across(terms[i].n, a));
                let b = [
                    n[1] * a[2] - n[2] * a[1],
                    n[2] * a[0] - n[0] * a[2],
                    n[0] * a[1] - n[1] * a[0],
                ];
                [f, b]
            })
            .collect()
    });
    let mut next = 0;
    prismatic
        .iter()
        .map(|&p| {
            p.then(|| {
                let col = per.iter().map(|v| v[next]).collect();
                next += 1;
                col
            })
        })
        .collect()
}

/// The shortest presliding distance searched, rad or m (0.1 mrad, 0.1 mm):
/// below it the friction switches as a sharp sign does.
pub(crate) const PRESLIDING_MIN: f64 = 1e-4;

/// The presliding distances searched: from [`PRESLIDING_MIN`] on a grid
/// 2^½ apart, 13 of them (to 6.4 mrad or mm).
pub(crate) fn presliding_grid() -> impl Iterator<Item = f64> {
    (0..=12).map(|i| PRESLIDING_MIN * 2f64.powf(0.5 * i as f64))
}

/// The Dahl state of a position series for presliding distance `delta`:
/// z follows the sign of each step, closing on it by 1 − e^(−|Δq|/δ)
/// (exact for a steady step), from 0.
pub fn presliding_state(q: &[f64], delta: f64) -> Vec<f64> {
    let mut z = 0.0;
    let mut out = Vec::with_capacity(q.len());
    out.push(0.0);
    for w in q.windows(2) {
        let dq = w[1] - w[0];
        if dq != 0.0 {
            let s = dq.signum();
            z = s + (z - s) * (-dq.abs() / delta).exp();
        }
        out.push(z);
    }
    out.truncate(q.len());
    out
}

/// What two slide pads carry, `overlap` apart along the axis, for the
/// force across it and the bending moment `w` of [`carried_wrenches`]:
/// |f⊥ − b/L| + |b/L| (the far pad takes the moment over the overlap, the
/// near one the rest of the force). Infinite when the overlap is not
/// positive.
pub fn pad_load(w: &Carried, overlap: f64) -> f64 {
    if overlap <= 0.0 {
        return f64::INFINITY;
    }
    let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let [f, b] = *w;
    let far = [b[0] / overlap, b[1] / overlap, b[2] / overlap];
    norm([f[0] - far[0], f[1] - far[1], f[2] - far[2]]) + norm(far)
}

/// Each tyre's linear force per sample, N (positive pushing up): its share
/// P of the static load, the min-norm split of the generalized tyre force
/// at q = 0, q̇ = 0 (K·rest − preload − offset) over the tyres' levers, less k·z and
/// b·ż, z = ∂z/∂q · q. `None` without tyres on the spring coordinates.
pub fn tyre_forces(dynamics: &Dynamics, q: &[Vec<f64>], qd: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let m = dynamics.machine();
    let free = dynamics.free();
    let coord = |name: &str| {
        free.iter().position(|&i| {
            m.joints[i].name == name && matches!(m.joints[i].role, Role::SpringDamper { .. })
        })
    };
    let levers: Vec<Vec<(usize, f64)>> = m
        .tyres
        .iter()
        .map(|t| {
            t.lever()
                .iter()
                .filter_map(|&(n, l)| Some((coord(n)?, l)))
                .collect()
        })
        .collect();
    let coords: Vec<usize> = {
        let mut c: Vec<usize> = levers.iter().flatten().map(|x| x.0).collect();
        c.sort_unstable();
        c.dedup();
        c
    };
    if m.tyres.is_empty() || coords.is_empty() {
        return None;
    }
    // A[c][i] = ∂z_i/∂q_c; the generalized tyre force at home Q0 = K·rest − preload
    let a = nalgebra::DMatrix::from_fn(coords.len(), m.tyres.len(), |r, i| {
        levers[i]
            .iter()
            .find(|x| x.0 == coords[r])
            .map_or(0.0, |x| x.1)
    });
    let rest = |c: usize| m.joints[free[c]].role.rest();
    let q0 = nalgebra::DVector::from_fn(coords.len(), |r, _| {
        let c = coords[r];
        let k_rest: f64 = m
            .tyres
            .iter()
            .zip(&levers)
            .map(|(t, lv)| {
                let l_c = lv.iter().find(|x| x.0 == c).map_or(0.0, |x| x.1);
                let z_rest: f64 = lv.iter().map(|&(cc, l)| l * rest(cc)).sum();
                t.stiffness * l_c * z_rest
            })
            .sum();
        k_rest - dynamics.preload()[c] - m.joints[free[c]].effects.offset
    });
    let share = a.clone().pseudo_inverse(1e-12).ok()? * q0;
    Some(
        (0..q.len())
            .map(|k| {
                m.tyres
                    .iter()
                    .zip(&levers)
                    .enumerate()
                    .map(|(i, (t, lv))| {
                        let z: f64 = lv.iter().map(|&(c, l)| l * q[k][c]).sum();
                        let zd: f64 = lv.iter().map(|&(c, l)| l * qd[k][c]).sum();
                        share[i] - t.stiffness * z - t.damping * zd
                    })
                    .collect()
            })
            .collect(),
    )
}

/// Σ ∂z/∂q · min(F, 0) over the tyres, per sample and coordinate: what the
/// model's linear tyres pull where they should have left the ground.
pub fn liftoff_force(
    dynamics: &Dynamics,
    q: &[Vec<f64>],
    qd: &[Vec<f64>],
) -> Option<Vec<Vec<f64>>> {
    let forces = tyre_forces(dynamics, q, qd)?;
    let m = dynamics.machine();
    let free = dynamics.free();
    let coord = |name: &str| {
        free.iter().position(|&i| {
            m.joints[i].name == name && matches!(m.joints[i].role, Role::SpringDamper { .. })
        })
    };
    Some(
        forces
            .iter()
            .map(|f| {
                let mut v = vec![0.0; free.len()];
                for (t, &fi) in m.tyres.iter().zip(f) {
                    for &(n, l) in &t.lever() {
                        if let Some(c) = coord(n) {
                            v[c] += l * fi.min(0.0);
                        }
                    }
                }
                v
            })
            .collect(),
    )
}

/// 1 − e^(−t_k/T), t_k = k·dt: the shape of a settling from the record's
/// start; and T times its derivative in T, −(t/T)·e^(−t/T).
pub fn settling_shape(samples: usize, dt: f64, time_constant: f64) -> [Vec<f64>; 2] {
    let x = |k: usize| k as f64 * dt / time_constant;
    [
        (0..samples).map(|k| 1.0 - (-x(k)).exp()).collect(),
        (0..samples).map(|k| -x(k) * (-x(k)).exp()).collect(),
    ]
}

/// Parameters of a payload candidate: mass, first moments m·c and the
/// inertia change about the link origin (tensor entries).
pub const PAYLOAD_PARAMS: [&str; 10] = [
    "mass", "mx", "my", "mz", "ixx", "iyy", "izz", "ixy", "iyz", "ixz",
];

/// Parameters of the candidate catalog.
#[derive(Clone, Debug)]
pub struct CatalogOptions {
    /// Stribeck velocities tried: one candidate per velocity, the selection
    /// takes at most one per joint (with `only`: the one whose column best
    /// matches the residual).
    pub stribeck_velocities: Vec<f64>,
    /// Joints whose Stribeck velocity is settled (a fitted one): their
    /// candidate uses it instead of the grid.
    pub stribeck_at: Vec<(String, f64)>,
    /// Build only these candidates (kind, target); `None` builds them all.
    pub only: Option<Vec<(EffectKind, String)>>,
    /// Never build these candidates (kind, target; target `*`: at any).
    pub exclude: Vec<(EffectKind, String)>,
    /// Links whose load change is settled (a fitted one): its start (the
    /// data's `t`, s), the seconds it takes up the load over and how,
    /// instead of the best change for the residual.
    pub change_at: Vec<(String, f64, f64, crate::diagnose::change::TakeUp)>,
    /// Joints whose ripple period is settled (a fitted one), instead of
    /// the best period for the residual.
    pub ripple_at: Vec<(String, f64)>,
    /// Warm-up time constants tried, as shares of the record's length: one
    /// candidate per share (the selection takes at most one per joint).
    pub warmup_shares: Vec<f64>,
    /// Warm-ups whose time constant is settled (a fitted one), s, by kind
    /// and joint.
    pub warmup_at: Vec<(EffectKind, String, f64)>,
    /// Hanging loads whose sling is settled (a fitted one), by link,
    /// instead of the best sling for the residual.
    pub sling_at: Vec<(String, super::sling::Sling)>,
    /// Torque channels whose hysteresis width is settled (a fitted one),
    /// instead of the best width for the residual.
    pub hysteresis_at: Vec<(String, f64)>,
    /// Torque channels whose saturation knee is settled (a fitted one).
    pub saturation_at: Vec<(String, f64)>,
    /// Prismatic joints whose slide pads' overlap at q = 0 is settled (a
    /// fitted `pad_friction`'s), m, instead of the best for the residual.
    pub pad_at: Vec<(String, f64)>,
    /// Joints whose presliding distance is settled (a fitted
    /// `coulomb_presliding`'s), rad or m.
    pub presliding_at: Vec<(String, f64)>,
    /// Angle channels whose reading ripple's period is settled (a fitted
    /// one), instead of the best period for the residual.
    pub angle_ripple_at: Vec<(String, f64)>,
    /// Angle channels whose play smoothing is settled (a fitted one).
    pub play_at: Vec<(String, f64)>,
    /// Bending links whose hinge distance is settled (a fitted one), m.
    pub flex_at: Vec<(String, f64)>,
    /// End cushions whose start and width are settled (fitted ones), by
    /// kind and joint.
    pub cushion_at: Vec<(EffectKind, String, f64, f64)>,
}

impl CatalogOptions {
    pub(crate) fn wants(&self, kind: EffectKind, target: &str) -> bool {
        self.only
            .as_ref()
            .is_none_or(|o| o.iter().any(|(k, t)| *k == kind && t == target))
            && !self
                .exclude
                .iter()
                .any(|(k, t)| *k == kind && (t == target || t == "*"))
    }
}

impl Default for CatalogOptions {
    fn default() -> Self {
        CatalogOptions {
            stribeck_velocities: vec![0.01, 0.02, 0.05, 0.1, 0.2],
            stribeck_at: Vec::new(),
            only: None,
            exclude: Vec::new(),
            change_at: Vec::new(),
            ripple_at: Vec::new(),
            warmup_shares: vec![0.05, 0.1, 0.2, 0.4, 0.8, 1.6],
            warmup_at: Vec::new(),
            sling_at: Vec::new(),
            hysteresis_at: Vec::new(),
            saturation_at: Vec::new(),
            pad_at: Vec::new(),
            presliding_at: Vec::new(),
            angle_ripple_at: Vec::new(),
            play_at: Vec::new(),
            flex_at: Vec::new(),
            cushion_at: Vec::new(),
        }
    }
}

/// The machine with joint `index`'s frame twisted by `angle` about its
/// parent's x axis through (a, 0, 0), a = the frame's x: in DH form,
/// α + angle.
pub fn twisted_link(m: &Machine, index: usize, angle: f64) -> Machine {
    let mut t = m.clone();
    let o = &mut t.joints[index].origin;
    *o = super::apply::twist(o, angle);
    t
}

/// The machine with joint `index`'s axis turned by `x` about its joint
/// frame's x, then `y` about its y (normalised; the frame unchanged).
pub fn tilted_axis(m: &Machine, index: usize, x: f64, y: f64) -> Machine {
    let mut t = m.clone();
    let j = &mut t.joints[index];
    j.axis = super::apply::turned_axis(j.axis, x, y);
    t
}

/// The machine with joint `index`'s frame turned by `roll` about its
/// parent's x and `pitch` about its y: R' = Ry(pitch)·Rx(roll)·R (the URDF
/// rpy order), its origin in place.
pub fn mount_tilted(m: &Machine, index: usize, roll: f64, pitch: f64) -> Machine {
    let mut t = m.clone();
    let r = &mut t.joints[index].origin.rotation;
    *r = super::apply::tilt(r, roll, pitch);
    t
}

/// The direction (in the parent frame) a link-geometry effect moves joint
/// `j`'s frame: the parent's x for a length, the joint axis for an offset.
pub fn link_direction(j: &sylva_codegen::Joint, kind: EffectKind) -> [f64; 3] {
    if kind == EffectKind::LinkLength {
        [1.0, 0.0, 0.0]
    } else {
        let r = &j.origin.rotation;
        std::array::from_fn(|i| (0..3).map(|k| r[i][k] * j.axis[k]).sum())
    }
}

/// The machine with joint `index`'s frame moved by `delta` (m) along
/// [`link_direction`].
pub fn moved_link(m: &Machine, index: usize, kind: EffectKind, delta: f64) -> Machine {
    let mut t = m.clone();
    let dir = link_direction(&m.joints[index], kind);
    for (x, d) in t.joints[index].origin.translation.iter_mut().zip(dir) {
        *x += delta * d;
    }
    t
}

/// ∂τ/∂p at every sample by a forward difference of the whole model:
/// `plus` is the machine with the parameter p + h, `nominal` its τ at p.
/// (One evaluation per sample: a central difference took twice the time
/// for a column the re-linearisation refines anyway.)
pub(crate) fn model_derivative(
    layout: &Layout,
    traj: &Trajectory<'_>,
    nominal: &[Vec<f64>],
    plus: Machine,
    h: f64,
) -> Vec<Vec<f64>> {
    let dp = Dynamics::new(plus);
    let at = |k: usize| -> Vec<f64> {
        let a = dp.inverse_dynamics(&traj.q[k], &traj.qd[k], &traj.qdd[k]);
        a.iter()
            .zip(&nominal[k])
            .map(|(x, y)| (x - y) / h)
            .collect()
    };
    // The residual kernel keeps a sample in `stride` (σ/2 apart); a
    // column evaluated every stride/4 samples and interpolated linearly
    // differs from the full one by (π f step dt)²/2 ≲ 0.2 % in that band.
    // These effects are re-linearised around their estimate, so the
    // estimate does not depend on it; the whole model at 500 Hz is the
    // catalog's largest cost.
    let step = (layout.stride / 4).max(1);
    let n = layout.samples;
    if step == 1 || n < 2 {
        return (0..n).into_par_iter().map(at).collect();
    }
    let mut knots: Vec<usize> = (0..n).step_by(step).collect();
    if knots.last() != Some(&(n - 1)) {
        knots.push(n - 1);
    }
    let values: Vec<Vec<f64>> = knots.par_iter().map(|&k| at(k)).collect();
    let mut out = Vec::with_capacity(n);
    for w in 0..knots.len() - 1 {
        let (k0, k1) = (knots[w], knots[w + 1]);
        for k in k0..k1 {
            let s = (k - k0) as f64 / (k1 - k0) as f64;
            out.push(
                values[w]
                    .iter()
                    .zip(&values[w + 1])
                    .map(|(a, b)| a + s * (b - a))
                    .collect(),
            );
        }
    }
    out.push(values[knots.len() - 1].clone());
    out
}

/// The machine with its gravity vector times `factor`.
pub fn scaled_gravity(m: &Machine, factor: f64) -> Machine {
    let mut t = m.clone();
    t.gravity = m.gravity.map(|g| g * factor);
    t
}

/// The machine with gravity rotated by `angle` about world x (axis 0, a
/// terrain roll) or y (axis 1, a terrain pitch), composed with any slope it
/// already has: g' = R(angle)ᵀ g.
pub fn tilted(m: &Machine, axis: usize, angle: f64) -> Machine {
    let mut t = m.clone();
    let (s, c) = angle.sin_cos();
    let g = m.gravity;
    t.gravity = match axis {
        0 => [g[0], c * g[1] + s * g[2], -s * g[1] + c * g[2]],
        _ => [c * g[0] - s * g[2], g[1], s * g[0] + c * g[2]],
    };
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Slide pads under a horizontal prismatic joint holding its section
    /// still, mass m with its centre c out from the near pad: the pads
    /// share the weight (m g in all) while the centre lies between them,
    /// and past the far pad (at L) it tips the section over it, the pads
    /// then carrying m g c/L and m g (c/L − 1) (statics of a beam on two
    /// supports).
    #[test]
    fn slide_pads_carry_a_still_section_as_a_beam_on_two_supports() {
        let (m, g) = (150.0, 9.80665);
        for c in [0.4, 1.3, 2.5] {
            let toml = format!(
                "[machine]\nname = \"slide\"\n\n[[link]]\nname = \"arm\"\njoint = \
                 \"prismatic\"\nrole = \"actuated\"\norigin_xyz = [0.5, 0.0, 1.0]\naxis = \
                 [1.0, 0.0, 0.0]\nmass = {m}\ncom = [{c}, 0.0, 0.0]\ninertia = {{ ixx = 1.0, \
                 iyy = 5.0, izz = 5.0 }}\n"
            );
            let machine = sylva_codegen::parse_machine(&toml, "slide.toml").expect("parses");
            let dynamics = Dynamics::new(machine);
            let (q, z) = (vec![vec![0.3]; 3], vec![vec![0.0]; 3]);
            let traj = Trajectory {
                q: &q,
                qd: &z,
                qdd: &z,
                smooth: &[],
                dt: 0.01,
                t0: 0.0,
            };
            let w = carried_wrenches(&dynamics, &traj);
            let w = w[0].as_ref().expect("prismatic")[1];
            // the weight across the axis, none along it
            let f = w[0];
            assert!((f[2] - m * g).abs() < 1e-9 && f[0].abs() < 1e-9, "{f:?}");
            for l in [0.8, 1.8, 3.0] {
                let want = if c <= l {
                    m * g
                } else {
                    m * g * (2.0 * c / l - 1.0)
                };
                let got = pad_load(&w, l);
                assert!(
                    (got - want).abs() < 1e-9 * want,
                    "c {c}, L {l}: {got} vs {want}"
                );
            }
            assert_eq!(pad_load(&w, 0.0), f64::INFINITY);
        }
    }

    /// A channel read through τ − c·sign(τ)(|τ| − k)³ beyond the knee is
    /// read back exactly on the rising branch, and untouched below it.
    #[test]
    fn a_saturated_reading_is_read_back_to_its_force() {
        let (c, k) = (2e-11, 2.4e5);
        // the curve rises up to |τ| = k + 1/√(3c) ≈ 3.69e5
        for tau in [
            -3.6e5, -3e5, -2.41e5, -1e5, 0.0, 2e5, 2.4e5, 2.6e5, 3.3e5, 3.65e5,
        ] {
            let u = (f64::abs(tau) - k).max(0.0);
            let read = tau - c * f64::signum(tau) * u * u * u;
            let back = unsaturated(read, c, k);
            assert!(
                (back - tau).abs() < 1e-6 * (1.0 + f64::abs(tau)),
                "{tau}: {back}"
            );
            let shape = saturation_shape(&[tau], k)[0];
            assert!((tau - c * shape - read).abs() < 1e-9);
        }
    }

    /// A Prandtl–Ishlinskii loop of uniform density up to R: −1 after a
    /// rise, +1 after a fall of 2R, and after a fall of R from a rise
    /// (1/R)∫₀^R min(R − r, r) dr = R/4 over R/2: ½.
    #[test]
    fn the_hysteresis_shape_follows_its_loop() {
        let r = 100.0;
        // up 5R over 5000 samples, then down 2R over 2000
        let mut tau: Vec<f64> = (0..5000).map(|k| k as f64 * r / 1000.0).collect();
        let top = *tau.last().unwrap();
        tau.extend((1..=2000).map(|k| top - k as f64 * r / 1000.0));
        let s = hysteresis_shape(&tau, r);
        assert!((s[4000] + 1.0).abs() < 1e-9, "{}", s[4000]);
        assert!((s[4999 + 1000] - 0.5).abs() < 0.01, "{}", s[5999]);
        assert!((s[4999 + 1990] - 1.0).abs() < 0.01, "{}", s[6989]);
        // rate-independent: the same loop ten times faster
        let fast: Vec<f64> = tau.iter().step_by(10).copied().collect();
        let sf = hysteresis_shape(&fast, r);
        assert!((sf[400] + 1.0).abs() < 1e-9);
        assert!((sf[600] - 0.5).abs() < 0.03, "{}", sf[600]);
    }
}
