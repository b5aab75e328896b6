//! Valve-sizing task files (see `docs/valve-sizing.md`). [`Task::parse`]
//! checks the TOML against the format; [`Task::resolve`] matches it to a
//! machine: joint and link names, the 3-joint arm (every other coordinate
//! locked at 0), the terrain slope, and that every way-point is reachable.
//! Every error names `file:line:col`, the key and the fix.

use super::hydraulics::Supply;
use super::ik::{Arm, moves_with};
use super::trajectory::Waypoint;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;
use std::path::Path;
use sylva_codegen::{Dynamics, JointKind, Machine, Vec3};
use toml::Spanned;

/// An error in a task file, with the position it refers to. Displayed as
/// `{file}:{line}:{col}: {message}` and `  help: {help}`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TaskError {
    /// File name.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column (characters).
    pub col: usize,
    /// What is wrong.
    pub message: String,
    /// How to fix it.
    pub help: String,
}

impl fmt::Display for TaskError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}\n  help: {}",
            self.file, self.line, self.col, self.message, self.help
        )
    }
}

impl std::error::Error for TaskError {}

type S<T> = Spanned<T>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTask {
    description: Option<String>,
    step: Option<S<f64>>,
    end_point: Option<S<RawEndPoint>>,
    terrain: Option<RawTerrain>,
    supply: S<RawSupply>,
    valve: Option<S<RawValve>>,
    payload: Option<S<RawPayload>>,
    actuator: S<BTreeMap<S<String>, S<RawActuator>>>,
    case: S<Vec<S<RawCase>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEndPoint {
    link: S<String>,
    point: Option<S<[f64; 3]>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTerrain {
    slope_roll: Option<S<f64>>,
    slope_roll_deg: Option<S<f64>>,
    slope_pitch: Option<S<f64>>,
    slope_pitch_deg: Option<S<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSupply {
    pressure: Option<S<f64>>,
    pressure_mpa: Option<S<f64>>,
    line_loss: Option<S<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawValve {
    c: Option<S<f64>>,
    rated_flow_lpm: Option<S<f64>>,
    rated_drop_bar: Option<S<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPayload {
    link: Option<S<String>>,
    mass: S<f64>,
    com: Option<S<[f64; 3]>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawActuator {
    kind: S<String>,
    joint: Option<S<String>>,
    displacement: Option<S<f64>>,
    displacement_cc: Option<S<f64>>,
    gear_ratio: Option<S<f64>>,
    parent_point: Option<S<[f64; 3]>>,
    link_point: Option<S<[f64; 3]>>,
    bore: Option<S<f64>>,
    bore_mm: Option<S<f64>>,
    rod: Option<S<f64>>,
    rod_mm: Option<S<f64>>,
    valve: Option<S<RawValve>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCase {
    name: S<String>,
    description: Option<String>,
    step: Option<S<f64>>,
    payload: Option<S<RawPayload>>,
    waypoints: S<Vec<S<RawWaypoint>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWaypoint {
    t: S<f64>,
    position: S<[f64; 3]>,
    velocity: Option<S<[f64; 3]>>,
}

/// A parsed task file, not yet matched to a machine.
#[derive(Debug)]
pub struct Task {
    file: String,
    src: String,
    raw: RawTask,
}

/// A valve: Q_v = c √Δp_v.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Valve {
    /// Coefficient c, m³/(s √Pa).
    pub c: f64,
    /// Rated flow (m³/s) at rated drop (Pa), when given that way.
    pub rated: Option<(f64, f64)>,
}

/// A hydraulic cylinder between two links.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cylinder {
    /// Mounting point on the parent link of the joint, in its frame, m.
    pub parent_point: Vec3,
    /// Mounting point on the link moved by the joint, in its frame, m.
    pub link_point: Vec3,
    /// Bore (piston) diameter, m.
    pub bore: f64,
    /// Rod diameter, m.
    pub rod: f64,
}

impl Cylinder {
    /// Piston-side area π D² / 4, m².
    pub fn piston_area(&self) -> f64 {
        std::f64::consts::PI * self.bore * self.bore / 4.0
    }
    /// Rod-side (annulus) area π (D² − d²) / 4, m².
    pub fn annulus_area(&self) -> f64 {
        std::f64::consts::PI * (self.bore * self.bore - self.rod * self.rod) / 4.0
    }
    /// The average of the two, the area of Eq. 24–25 and 27–28, m².
    pub fn area(&self) -> f64 {
        0.5 * (self.piston_area() + self.annulus_area())
    }
}

/// What drives an actuated joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drive {
    /// A hydraulic motor through a gear (Eq. 26, 29).
    Motor {
        /// Motor displacement D, m³/rad.
        displacement: f64,
        /// Gear ratio n: motor turns per joint turn.
        gear_ratio: f64,
    },
    /// A cylinder (Eq. 24–25, 27–28).
    Cylinder(Cylinder),
}

/// One actuator of the task.
#[derive(Clone, Debug, PartialEq)]
pub struct Actuator {
    /// Name (the key of `[actuator.NAME]`).
    pub name: String,
    /// Joint index in the machine.
    pub joint: usize,
    /// Coordinate index in the 3-joint arm.
    pub coordinate: usize,
    /// Motor or cylinder.
    pub drive: Drive,
    /// Its valve.
    pub valve: Valve,
}

/// A point mass fixed to a link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Payload {
    /// Joint (link) index.
    pub link: usize,
    /// Mass, kg.
    pub mass: f64,
    /// Position in the link frame, m.
    pub com: Vec3,
}

/// One named trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// Name (used in file names).
    pub name: String,
    /// Free text.
    pub description: String,
    /// Evaluation step, s.
    pub step: f64,
    /// Payload on the arm (`None`: none).
    pub payload: Option<Payload>,
    /// Way-points, times strictly increasing.
    pub waypoints: Vec<Waypoint>,
    /// Joint values at each way-point (continuation from the first).
    pub waypoint_joints: Vec<[f64; 3]>,
}

/// A task matched to a machine: everything a run needs.
#[derive(Clone, Debug)]
pub struct Setup {
    /// File the task came from.
    pub file: String,
    /// `description` of the file.
    pub description: String,
    /// The 3-joint machine (other coordinates locked, gravity sloped, no payload).
    pub machine: Machine,
    /// Coordinates of the model the task locked at 0.
    pub locked: Vec<String>,
    /// Terrain roll and pitch, rad.
    pub slope: (f64, f64),
    /// Link (joint index) and point of the end-point.
    pub end_body: usize,
    /// End-point in the frame of `end_body`, m.
    pub end_point: Vec3,
    /// The supply.
    pub supply: Supply,
    /// Actuators in coordinate order.
    pub actuators: Vec<Actuator>,
    /// Trajectories.
    pub cases: Vec<Case>,
}

impl Setup {
    /// The machine of a case: [`Setup::machine`] with the case's payload merged
    /// into its link.
    pub fn machine_for(&self, case: &Case) -> Machine {
        let mut m = self.machine.clone();
        if let Some(p) = case.payload {
            add_point_mass(&mut m, p);
        }
        m
    }

    /// The inverse-kinematics arm of this task.
    pub fn arm(&self) -> Arm {
        Arm::new(
            Dynamics::new(self.machine.clone()),
            self.end_body,
            self.end_point,
        )
        .expect("checked when the task was resolved")
    }
}

/// Merges a point mass into a link's body (parallel-axis theorem).
pub fn add_point_mass(m: &mut Machine, p: Payload) {
    let b = &mut m.joints[p.link].body;
    let total = b.mass + p.mass;
    if total <= 0.0 {
        return;
    }
    let c: Vec3 = std::array::from_fn(|k| (b.mass * b.com[k] + p.mass * p.com[k]) / total);
    let shift = |mass: f64, at: Vec3| -> [[f64; 3]; 3] {
        let r: Vec3 = std::array::from_fn(|k| at[k] - c[k]);
        let rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
        std::array::from_fn(|i| {
            std::array::from_fn(|j| mass * (if i == j { rr } else { 0.0 } - r[i] * r[j]))
        })
    };
    let (s1, s2) = (shift(b.mass, b.com), shift(p.mass, p.com));
    for i in 0..3 {
        for j in 0..3 {
            b.inertia[i][j] += s1[i][j] + s2[i][j];
        }
    }
    b.mass = total;
    b.com = c;
}

/// Gravity of a machine on a terrain rolled about x and pitched about y
/// (the model format's convention): `g' = (Rx(roll)·Ry(pitch))ᵀ g`.
pub fn sloped_gravity(g: Vec3, roll: f64, pitch: f64) -> Vec3 {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    // Rx·Ry
    let r = [
        [cp, 0.0, sp],
        [sr * sp, cr, -sr * cp],
        [-cr * sp, sr, cr * cp],
    ];
    std::array::from_fn(|j| (0..3).map(|i| r[i][j] * g[i]).sum())
}

struct Ctx<'a> {
    file: &'a str,
    src: &'a str,
}

impl Ctx<'_> {
    fn at(
        &self,
        span: Option<Range<usize>>,
        message: String,
        help: impl Into<String>,
    ) -> TaskError {
        let offset = span.map(|s| s.start).unwrap_or(0).min(self.src.len());
        let before = &self.src[..offset];
        let line = before.matches('\n').count() + 1;
        let col = before
            .rsplit('\n')
            .next()
            .map(|l| l.chars().count())
            .unwrap_or(0)
            + 1;
        TaskError {
            file: self.file.to_string(),
            line,
            col,
            message,
            help: help.into(),
        }
    }
    fn err<T>(&self, s: &Spanned<T>, message: String, help: impl Into<String>) -> TaskError {
        self.at(Some(s.span()), message, help)
    }
    fn positive(&self, v: &S<f64>, key: &str, unit: &str) -> Result<f64, TaskError> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(
                v,
                format!("`{key}` must be a positive number, got {x}"),
                format!("give `{key}` in {unit}, > 0"),
            ))
        }
    }
    fn finite(&self, v: &S<f64>, key: &str) -> Result<f64, TaskError> {
        let x = *v.get_ref();
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(
                v,
                format!("`{key}` must be a finite number, got {x}"),
                "use a finite number",
            ))
        }
    }
    fn vec3(&self, v: &S<[f64; 3]>, key: &str) -> Result<Vec3, TaskError> {
        let x = *v.get_ref();
        if x.iter().all(|c| c.is_finite()) {
            Ok(x)
        } else {
            Err(self.err(
                v,
                format!("`{key}` must hold finite numbers"),
                "write [x, y, z] in m",
            ))
        }
    }
    /// Exactly one of two keys for the same quantity: `a` (SI) or `b` (scaled by `scale`).
    #[allow(clippy::too_many_arguments)]
    fn one_of(
        &self,
        table: &S<impl Sized>,
        prefix: &str,
        a: &Option<S<f64>>,
        a_key: &str,
        b: &Option<S<f64>>,
        b_key: &str,
        scale: f64,
        unit_a: &str,
        unit_b: &str,
    ) -> Result<f64, TaskError> {
        match (a, b) {
            (Some(_), Some(vb)) => Err(self.err(
                vb,
                format!("both `{prefix}{a_key}` and `{prefix}{b_key}` are given"),
                format!("keep one: `{a_key}` in {unit_a} or `{b_key}` in {unit_b}"),
            )),
            (Some(va), None) => self.positive(va, &format!("{prefix}{a_key}"), unit_a),
            (None, Some(vb)) => Ok(self.positive(vb, &format!("{prefix}{b_key}"), unit_b)? * scale),
            (None, None) => Err(self.err(
                table,
                format!("`{prefix}{a_key}` (or `{prefix}{b_key}`) is missing"),
                format!("add `{a_key}` in {unit_a} or `{b_key}` in {unit_b}"),
            )),
        }
    }
}

fn help_for_toml(message: &str) -> String {
    if message.contains("unknown field") {
        "remove or rename this key; the accepted keys are listed above and in docs/valve-sizing.md"
            .into()
    } else if message.contains("missing field") {
        "add the missing key (see docs/valve-sizing.md for its meaning and units)".into()
    } else if message.contains("invalid type") || message.contains("invalid length") {
        "check the value's type against docs/valve-sizing.md (numbers, [x, y, z] arrays, strings in quotes)".into()
    } else {
        "fix the TOML syntax here (see docs/valve-sizing.md for the task format)".into()
    }
}

fn link_names(m: &Machine) -> String {
    m.joints
        .iter()
        .map(|j| j.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

fn fmt3(p: Vec3) -> String {
    format!("({:.3}, {:.3}, {:.3})", p[0], p[1], p[2])
}

impl Task {
    /// Parses task text; `file` labels errors.
    pub fn parse(src: &str, file: &str) -> Result<Self, TaskError> {
        let ctx = Ctx { file, src };
        let raw: RawTask = toml::from_str(src).map_err(|e| {
            let msg = e.message().trim().to_string();
            ctx.at(e.span(), msg.clone(), help_for_toml(&msg))
        })?;
        Ok(Task {
            file: file.to_string(),
            src: src.to_string(),
            raw,
        })
    }

    /// Reads and parses a task file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, TaskError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        match std::fs::read_to_string(path) {
            Ok(src) => Self::parse(&src, &file),
            Err(e) => Err(TaskError {
                file,
                line: 1,
                col: 1,
                message: format!("cannot read the task: {e}"),
                help: "check the path (relative paths start at the current directory)".into(),
            }),
        }
    }

    /// File name the task was parsed from.
    pub fn file(&self) -> &str {
        &self.file
    }

    fn valve(&self, ctx: &Ctx, v: &S<RawValve>, prefix: &str) -> Result<Valve, TaskError> {
        let r = v.get_ref();
        match (&r.c, &r.rated_flow_lpm, &r.rated_drop_bar) {
            (Some(c), None, None) => Ok(Valve {
                c: ctx.positive(c, &format!("{prefix}c"), "m³/(s √Pa)")?,
                rated: None,
            }),
            (None, Some(q), Some(p)) => {
                let q = ctx.positive(q, &format!("{prefix}rated_flow_lpm"), "L/min")? / 60_000.0;
                let p = ctx.positive(p, &format!("{prefix}rated_drop_bar"), "bar")? * 1e5;
                Ok(Valve {
                    c: q / p.sqrt(),
                    rated: Some((q, p)),
                })
            }
            _ => Err(ctx.err(
                v,
                format!(
                    "the valve `{}` needs either `c` or both `rated_flow_lpm` and `rated_drop_bar`",
                    prefix.trim_end_matches('.')
                ),
                "give c in m³/(s √Pa), or the catalogue rating: rated_flow_lpm at rated_drop_bar",
            )),
        }
    }

    fn payload(
        &self,
        ctx: &Ctx,
        m: &Machine,
        v: &S<RawPayload>,
        prefix: &str,
    ) -> Result<Option<Payload>, TaskError> {
        let r = v.get_ref();
        let mass = *r.mass.get_ref();
        if !mass.is_finite() || mass < 0.0 {
            return Err(ctx.err(
                &r.mass,
                format!("`{prefix}mass` must be ≥ 0, got {mass}"),
                "give the payload mass in kg (0: no payload)",
            ));
        }
        let link = match &r.link {
            None => m.joints.len() - 1,
            Some(l) => m
                .joints
                .iter()
                .position(|j| &j.name == l.get_ref())
                .ok_or_else(|| {
                    ctx.err(
                        l,
                        format!(
                            "`{prefix}link`: model `{}` has no link `{}`",
                            m.name,
                            l.get_ref()
                        ),
                        format!("use one of: {}", link_names(m)),
                    )
                })?,
        };
        let com = match &r.com {
            Some(c) => ctx.vec3(c, &format!("{prefix}com"))?,
            None => [0.0; 3],
        };
        Ok((mass > 0.0).then_some(Payload { link, mass, com }))
    }

    /// Matches the task to `machine` (a model as loaded, any variant): finds
    /// the actuated joints and links, locks every other coordinate at 0,
    /// slopes gravity and checks that every way-point is reachable.
    pub fn resolve(&self, machine: &Machine) -> Result<Setup, TaskError> {
        let ctx = Ctx {
            file: &self.file,
            src: &self.src,
        };
        let raw = &self.raw;
        let m = machine;

        // actuators → joints
        let mut found: Vec<(usize, &S<String>, &S<RawActuator>)> = Vec::new();
        for (key, act) in raw.actuator.get_ref() {
            let a = act.get_ref();
            let jname = a.joint.as_ref().unwrap_or(key);
            let Some(i) = m.joints.iter().position(|j| &j.name == jname.get_ref()) else {
                return Err(ctx.err(
                    jname,
                    format!(
                        "`actuator.{}`: model `{}` has no joint `{}`",
                        key.get_ref(),
                        m.name,
                        jname.get_ref()
                    ),
                    format!("set `joint` to one of: {}", link_names(m)),
                ));
            };
            if m.joints[i].locked.is_some() {
                return Err(ctx.err(
                    jname,
                    format!(
                        "`actuator.{}`: joint `{}` is locked in model `{}`",
                        key.get_ref(),
                        jname.get_ref(),
                        m.name
                    ),
                    "use a model in which this joint moves (e.g. feric3 or the full TOML)",
                ));
            }
            if let Some((_, other, _)) = found.iter().find(|(j, _, _)| *j == i) {
                return Err(ctx.err(
                    jname,
                    format!(
                        "joint `{}` is driven by two actuators (`{}` and `{}`)",
                        jname.get_ref(),
                        other.get_ref(),
                        key.get_ref()
                    ),
                    "give every joint one actuator",
                ));
            }
            found.push((i, key, act));
        }
        if found.len() != 3 {
            return Err(ctx.err(
                &raw.actuator,
                format!(
                    "the task has {} actuator(s); the end-point position fixes exactly 3 joints",
                    found.len()
                ),
                "give three [actuator.NAME] tables (e.g. swing, boom, stick)",
            ));
        }
        found.sort_by_key(|(i, _, _)| *i);

        // the 3-joint machine
        let mut arm_machine = m.clone();
        let mut locked = Vec::new();
        for (i, j) in arm_machine.joints.iter_mut().enumerate() {
            if j.locked.is_none() && !found.iter().any(|(k, _, _)| *k == i) {
                j.locked = Some(0.0);
                locked.push(j.name.clone());
            }
        }

        // terrain
        let angle = |a: &Option<S<f64>>,
                     a_key: &str,
                     b: &Option<S<f64>>,
                     b_key: &str|
         -> Result<f64, TaskError> {
            match (a, b) {
                (Some(_), Some(vb)) => Err(ctx.err(
                    vb,
                    format!("both `terrain.{a_key}` and `terrain.{b_key}` are given"),
                    format!("keep one: `{a_key}` in rad or `{b_key}` in degrees"),
                )),
                (Some(va), None) => ctx.finite(va, &format!("terrain.{a_key}")),
                (None, Some(vb)) => Ok(ctx.finite(vb, &format!("terrain.{b_key}"))?.to_radians()),
                (None, None) => Ok(0.0),
            }
        };
        let (roll, pitch) = match &raw.terrain {
            None => (0.0, 0.0),
            Some(t) => (
                angle(
                    &t.slope_roll,
                    "slope_roll",
                    &t.slope_roll_deg,
                    "slope_roll_deg",
                )?,
                angle(
                    &t.slope_pitch,
                    "slope_pitch",
                    &t.slope_pitch_deg,
                    "slope_pitch_deg",
                )?,
            ),
        };
        arm_machine.gravity = sloped_gravity(m.gravity, roll, pitch);

        // supply and default valve
        let s = raw.supply.get_ref();
        let pressure = ctx.one_of(
            &raw.supply,
            "supply.",
            &s.pressure,
            "pressure",
            &s.pressure_mpa,
            "pressure_mpa",
            1e6,
            "Pa",
            "MPa",
        )?;
        let line_loss = match &s.line_loss {
            None => 0.0,
            Some(v) => {
                let x = *v.get_ref();
                if !(x.is_finite() && (0.0..1.0).contains(&x)) {
                    return Err(ctx.err(
                        v,
                        format!("`supply.line_loss` must be in [0, 1), got {x}"),
                        "give the fraction of the valve drop lost in the lines, e.g. 0.1 for 10 %",
                    ));
                }
                x
            }
        };
        let supply = Supply {
            pressure,
            line_loss,
        };
        let default_valve = raw
            .valve
            .as_ref()
            .map(|v| self.valve(&ctx, v, "valve."))
            .transpose()?;

        // actuators
        let mut actuators = Vec::new();
        for (k, (i, key, act)) in found.iter().enumerate() {
            let a = act.get_ref();
            let name = key.get_ref().clone();
            let p = format!("actuator.{name}.");
            let joint = &m.joints[*i];
            let motor_keys = [
                (&a.displacement, "displacement"),
                (&a.displacement_cc, "displacement_cc"),
                (&a.gear_ratio, "gear_ratio"),
            ];
            let cyl_f = [
                (&a.bore, "bore"),
                (&a.bore_mm, "bore_mm"),
                (&a.rod, "rod"),
                (&a.rod_mm, "rod_mm"),
            ];
            let cyl_p = [
                (&a.parent_point, "parent_point"),
                (&a.link_point, "link_point"),
            ];
            let drive = match a.kind.get_ref().as_str() {
                "motor" => {
                    if let Some((v, k)) = cyl_f.iter().find(|(v, _)| v.is_some()) {
                        return Err(ctx.err(
                            v.as_ref().expect("found"),
                            format!("`{p}{k}` is a cylinder key, but kind = \"motor\""),
                            "remove it, or set kind = \"cylinder\"",
                        ));
                    }
                    if let Some((v, k)) = cyl_p.iter().find(|(v, _)| v.is_some()) {
                        return Err(ctx.err(
                            v.as_ref().expect("found"),
                            format!("`{p}{k}` is a cylinder key, but kind = \"motor\""),
                            "remove it, or set kind = \"cylinder\"",
                        ));
                    }
                    if joint.kind != JointKind::Revolute {
                        return Err(ctx.err(
                            &a.kind,
                            format!(
                                "`{p}kind`: a motor drives a revolute joint, `{}` is prismatic",
                                joint.name
                            ),
                            "use kind = \"cylinder\"",
                        ));
                    }
                    let displacement = ctx.one_of(
                        act,
                        &p,
                        &a.displacement,
                        "displacement",
                        &a.displacement_cc,
                        "displacement_cc",
                        1e-6 / (2.0 * std::f64::consts::PI),
                        "m³/rad",
                        "cm³/rev",
                    )?;
                    let gear_ratio = match &a.gear_ratio {
                        Some(v) => ctx.positive(
                            v,
                            &format!("{p}gear_ratio"),
                            "motor turns per joint turn",
                        )?,
                        None => return Err(ctx.err(
                            act,
                            format!("`{p}gear_ratio` is missing"),
                            "add gear_ratio = motor turns per joint turn (1 for a direct drive)",
                        )),
                    };
                    Drive::Motor {
                        displacement,
                        gear_ratio,
                    }
                }
                "cylinder" => {
                    if let Some((v, k)) = motor_keys.iter().find(|(v, _)| v.is_some()) {
                        return Err(ctx.err(
                            v.as_ref().expect("found"),
                            format!("`{p}{k}` is a motor key, but kind = \"cylinder\""),
                            "remove it, or set kind = \"motor\"",
                        ));
                    }
                    let bore = ctx.one_of(
                        act, &p, &a.bore, "bore", &a.bore_mm, "bore_mm", 1e-3, "m", "mm",
                    )?;
                    let rod =
                        ctx.one_of(act, &p, &a.rod, "rod", &a.rod_mm, "rod_mm", 1e-3, "m", "mm")?;
                    if rod >= bore {
                        let v = a.rod.as_ref().or(a.rod_mm.as_ref()).expect("rod given");
                        return Err(ctx.err(v, format!("`{p}rod` ({} mm) must be smaller than the bore ({} mm): the rod-side area would be ≤ 0", rod * 1e3, bore * 1e3), "check the diameters (rod < bore)"));
                    }
                    let point = |v: &Option<S<[f64; 3]>>,
                                 key: &str,
                                 frame: &str|
                     -> Result<Vec3, TaskError> {
                        match v {
                            Some(v) => ctx.vec3(v, &format!("{p}{key}")),
                            None => Err(ctx.err(act, format!("`{p}{key}` is missing"), format!("add {key} = [x, y, z], the mounting point in the frame of {frame}, m"))),
                        }
                    };
                    let parent_frame = match joint.parent {
                        Some(pi) => format!(
                            "link `{}` (the parent of `{}`)",
                            m.joints[pi].name, joint.name
                        ),
                        None => "the world".to_string(),
                    };
                    let parent_point = point(&a.parent_point, "parent_point", &parent_frame)?;
                    let link_point = point(
                        &a.link_point,
                        "link_point",
                        &format!("link `{}`", joint.name),
                    )?;
                    Drive::Cylinder(Cylinder {
                        parent_point,
                        link_point,
                        bore,
                        rod,
                    })
                }
                other => {
                    return Err(ctx.err(
                        &a.kind,
                        format!("`{p}kind`: unknown actuator kind \"{other}\""),
                        "use kind = \"motor\" (swing) or \"cylinder\" (boom, stick)",
                    ));
                }
            };
            let valve = match (&a.valve, default_valve) {
                (Some(v), _) => self.valve(&ctx, v, &format!("{p}valve."))?,
                (None, Some(v)) => v,
                (None, None) => {
                    return Err(ctx.err(
                        act,
                        format!("`{p}valve` is missing and there is no [valve] table"),
                        "add a [valve] table for all actuators, or valve = { ... } here",
                    ));
                }
            };
            actuators.push(Actuator {
                name,
                joint: *i,
                coordinate: k,
                drive,
                valve,
            });
        }

        // end-point
        let last = found[2].0;
        let (end_body, end_point) = match &raw.end_point {
            Some(e) => {
                let r = e.get_ref();
                let Some(b) = m.joints.iter().position(|j| &j.name == r.link.get_ref()) else {
                    return Err(ctx.err(&r.link, format!("`end_point.link`: model `{}` has no link `{}`", m.name, r.link.get_ref()), format!("use one of: {}", link_names(m))));
                };
                let p = match &r.point {
                    Some(p) => ctx.vec3(p, "end_point.point")?,
                    None => [0.0; 3],
                };
                (b, p)
            }
            None => match m.joints.iter().position(|j| j.parent == Some(last)) {
                Some(b) => (b, [0.0; 3]),
                None => return Err(ctx.err(
                    &raw.actuator,
                    format!("no [end_point] given and link `{}` has no child link whose origin could be the end-point", m.joints[last].name),
                    "add [end_point] with link = \"NAME\" and point = [x, y, z] in that link's frame",
                )),
            },
        };
        if let Some(e) = &raw.end_point
            && let Some(k) = (0..3).find(|&k| !moves_with(m, found[k].0, end_body))
        {
            return Err(ctx.err(
                &e.get_ref().link,
                format!(
                    "`end_point.link`: link `{}` does not move with joint `{}`",
                    m.joints[end_body].name, m.joints[found[k].0].name
                ),
                "choose a link at the end of the arm (after the last actuated joint)",
            ));
        }
        let arm =
            Arm::new(Dynamics::new(arm_machine.clone()), end_body, end_point).map_err(|e| {
                ctx.err(
                    &raw.actuator,
                    e,
                    "check the actuated joints and the end-point",
                )
            })?;

        // payloads, cases
        let default_payload = raw
            .payload
            .as_ref()
            .map(|p| self.payload(&ctx, m, p, "payload."))
            .transpose()?
            .flatten();
        let default_step = match &raw.step {
            Some(v) => ctx.positive(v, "step", "s")?,
            None => 0.01,
        };
        if raw.case.get_ref().is_empty() {
            return Err(ctx.err(
                &raw.case,
                "the task has no [[case]]".into(),
                "add at least one [[case]] with name and waypoints",
            ));
        }
        let mut cases: Vec<Case> = Vec::new();
        for (ci, c) in raw.case.get_ref().iter().enumerate() {
            let r = c.get_ref();
            let name = r.name.get_ref();
            if name.is_empty()
                || !name
                    .chars()
                    .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
            {
                return Err(ctx.err(
                    &r.name,
                    format!("case name \"{name}\" is not a plain name"),
                    "use letters, digits, `_` and `-` (it names output files)",
                ));
            }
            if cases.iter().any(|x| &x.name == name) {
                return Err(ctx.err(
                    &r.name,
                    format!("two cases are named \"{name}\""),
                    "give every case its own name",
                ));
            }
            let p = format!("case[{}] ({name}).", ci + 1);
            let step = match &r.step {
                Some(v) => ctx.positive(v, &format!("{p}step"), "s")?,
                None => default_step,
            };
            let payload = match &r.payload {
                Some(pl) => self.payload(&ctx, m, pl, &format!("{p}payload."))?,
                None => default_payload,
            };
            let wps = r.waypoints.get_ref();
            if wps.len() < 2 {
                return Err(ctx.err(
                    &r.waypoints,
                    format!("case `{name}` has {} way-point(s)", wps.len()),
                    "give at least two way-points { t = …, position = [x, y, z] }",
                ));
            }
            let mut waypoints = Vec::new();
            for (wi, w) in wps.iter().enumerate() {
                let wr = w.get_ref();
                let key = format!("{p}waypoints[{}]", wi + 1);
                let t = ctx.finite(&wr.t, &format!("{key}.t"))?;
                if let Some(prev) = waypoints.last().map(|x: &Waypoint| x.t)
                    && t <= prev
                {
                    return Err(ctx.err(
                        &wr.t,
                        format!("`{key}.t` = {t} s is not after the previous way-point (t = {prev} s): times must increase"),
                        "list the way-points in time order with strictly increasing t",
                    ));
                }
                let position = ctx.vec3(&wr.position, &format!("{key}.position"))?;
                let velocity = wr
                    .velocity
                    .as_ref()
                    .map(|v| ctx.vec3(v, &format!("{key}.velocity")))
                    .transpose()?;
                waypoints.push(Waypoint {
                    t,
                    position,
                    velocity,
                });
            }
            if step > waypoints[waypoints.len() - 1].t - waypoints[0].t {
                let v = r
                    .step
                    .as_ref()
                    .or(raw.step.as_ref())
                    .expect("the default step is short");
                return Err(ctx.err(
                    v,
                    format!("`step` ({step} s) is longer than case `{name}`"),
                    "use a step shorter than the case duration",
                ));
            }
            // every way-point reachable, continuing from the home pose
            let mut reference = [0.0; 3];
            let mut joints = Vec::new();
            for (wi, w) in waypoints.iter().enumerate() {
                match arm.solve(w.position, &reference) {
                    Ok(q) => {
                        reference = q;
                        joints.push(q);
                    }
                    Err(e) => {
                        return Err(ctx.err(
                            &wps[wi].get_ref().position,
                            format!("case `{name}`, way-point {} at t = {} s: the end-point {} m is out of reach: {e}", wi + 1, w.t, fmt3(w.position)),
                            "move the way-point within the workspace (`sylva workspace` draws it)",
                        ));
                    }
                }
            }
            cases.push(Case {
                name: name.clone(),
                description: r.description.clone().unwrap_or_default(),
                step,
                payload,
                waypoints,
                waypoint_joints: joints,
            });
        }

        Ok(Setup {
            file: self.file.clone(),
            description: raw.description.clone().unwrap_or_default(),
            machine: arm_machine,
            locked,
            slope: (roll, pitch),
            end_body,
            end_point,
            supply,
            actuators,
            cases,
        })
    }
}
