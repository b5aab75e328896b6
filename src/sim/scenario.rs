//! Scenario files: what to simulate, independent of the model (see
//! `docs/simulation.md`). Parsing happens in two steps: [`Scenario::parse`]
//! checks the TOML against the format, [`Scenario::resolve`] checks the
//! coordinate names against a model and computes gains, initial state and
//! feed-forward. Every error names `file:line:col` and the fix.

use super::controller::{
    FeedforwardPath, Fourier, OpenLoop, PdGravity, ScenarioController, Signal, Sine, eq37_gains,
};
use super::integrate::Method;
use crate::{JointType, Model, Role};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;
use std::path::Path;
use toml::Spanned;

/// An error in a scenario file, with the position it refers to. Displayed
/// as `{file}:{line}:{col}: {message}` and `  help: {help}`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ScenarioError {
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

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}\n  help: {}",
            self.file, self.line, self.col, self.message, self.help
        )
    }
}

impl std::error::Error for ScenarioError {}

type Map<T> = BTreeMap<Spanned<String>, Spanned<T>>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    description: Option<String>,
    simulation: Spanned<RawSimulation>,
    #[serde(default)]
    initial: RawInitial,
    controller: Option<Spanned<RawController>>,
    #[serde(default)]
    inputs: Map<RawInput>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSimulation {
    duration: Spanned<f64>,
    step: Spanned<f64>,
    integrator: Spanned<String>,
    rtol: Option<Spanned<f64>>,
    atol: Option<Spanned<f64>>,
    max_step: Option<Spanned<f64>>,
    jacobian_every: Option<Spanned<i64>>,
    sample_rate: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInitial {
    #[serde(default)]
    q: Map<f64>,
    #[serde(default)]
    q_deg: Map<f64>,
    #[serde(default)]
    qd: Map<f64>,
    #[serde(default)]
    qd_deg: Map<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawController {
    kind: Spanned<String>,
    feedforward: Option<Spanned<String>>,
    passive_nominal: Option<Spanned<String>>,
    #[serde(default)]
    joints: Map<RawJoint>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawJoint {
    setpoint: Option<Spanned<f64>>,
    setpoint_deg: Option<Spanned<f64>>,
    zeta: Option<Spanned<f64>>,
    frequency_hz: Option<Spanned<f64>>,
    kp: Option<Spanned<f64>>,
    kv: Option<Spanned<f64>>,
    fourier: Option<Spanned<RawFourier>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFourier {
    base_hz: Spanned<f64>,
    a: Spanned<Vec<Spanned<f64>>>,
    b: Spanned<Vec<Spanned<f64>>>,
    offset: Option<Spanned<f64>>,
    offset_deg: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInput {
    constant: Option<Spanned<f64>>,
    points: Option<Spanned<Vec<Spanned<[f64; 2]>>>>,
    #[serde(default)]
    sine: Vec<Spanned<RawSine>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSine {
    amplitude: f64,
    frequency_hz: Spanned<f64>,
    #[serde(default)]
    phase_deg: f64,
}

/// A parsed scenario file, not yet matched to a model.
#[derive(Debug)]
pub struct Scenario {
    file: String,
    src: String,
    raw: RawScenario,
}

/// Gains and set-point of one PD-controlled joint.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointGains {
    /// Coordinate name.
    pub name: String,
    /// Coordinate index.
    pub index: usize,
    /// "rad" or "m".
    pub unit: &'static str,
    /// M_ii at the initial configuration (kg m² or kg).
    pub m_ii: f64,
    /// Position gain (N m/rad or N/m).
    pub kp: f64,
    /// Velocity gain (N m s/rad or N s/m).
    pub kv: f64,
    /// ζ, if the gains come from Eq. 37.
    pub zeta: Option<f64>,
    /// ν in Hz, if the gains come from Eq. 37.
    pub frequency_hz: Option<f64>,
    /// Initial position (SI).
    pub initial: f64,
    /// Set-point q_d (SI); for a reference trajectory, its value at t = 0.
    pub setpoint: f64,
    /// Gravity feed-forward Ĝ (N m or N); along a trajectory, at t = 0.
    pub feedforward: f64,
    /// Reference trajectory (`fourier = { … }`), if the joint tracks one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<Fourier>,
}

/// A scenario matched to a model: everything a run needs.
#[derive(Clone, Debug)]
pub struct Setup {
    /// `description` of the file (may be empty).
    pub description: String,
    /// File the scenario came from.
    pub file: String,
    /// Integrator.
    pub method: Method,
    /// Simulated time, s.
    pub duration: f64,
    /// Output sample period, s.
    pub sample_period: f64,
    /// Initial positions (SI), model order.
    pub q0: Vec<f64>,
    /// Initial velocities (SI), model order.
    pub qd0: Vec<f64>,
    /// Controller and inputs.
    pub controller: ScenarioController,
    /// PD gains per controlled joint (empty without a PD controller).
    pub gains: Vec<JointGains>,
    /// Where Ĝ was evaluated (empty without gravity feed-forward).
    pub q_nominal: Vec<f64>,
    /// How the passive coordinates of `q_nominal` were chosen.
    pub passive_nominal: &'static str,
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
    ) -> ScenarioError {
        let offset = span.map(|s| s.start).unwrap_or(0).min(self.src.len());
        let before = &self.src[..offset];
        let line = before.matches('\n').count() + 1;
        let col = before
            .rsplit('\n')
            .next()
            .map(|l| l.chars().count())
            .unwrap_or(0)
            + 1;
        ScenarioError {
            file: self.file.to_string(),
            line,
            col,
            message,
            help: help.into(),
        }
    }

    fn err<T>(&self, s: &Spanned<T>, message: String, help: impl Into<String>) -> ScenarioError {
        self.at(Some(s.span()), message, help)
    }
}

fn positive(ctx: &Ctx, v: &Spanned<f64>, key: &str, unit: &str) -> Result<f64, ScenarioError> {
    let x = *v.get_ref();
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(ctx.err(
            v,
            format!("`{key}` must be a positive number, got {x}"),
            format!("give `{key}` in {unit}, > 0"),
        ))
    }
}

fn non_negative(ctx: &Ctx, v: &Spanned<f64>, key: &str, unit: &str) -> Result<f64, ScenarioError> {
    let x = *v.get_ref();
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(ctx.err(
            v,
            format!("`{key}` must be ≥ 0, got {x}"),
            format!("give `{key}` in {unit}, ≥ 0"),
        ))
    }
}

fn finite(ctx: &Ctx, v: &Spanned<f64>, key: &str) -> Result<f64, ScenarioError> {
    let x = *v.get_ref();
    if x.is_finite() {
        Ok(x)
    } else {
        Err(ctx.err(
            v,
            format!("`{key}` must be a finite number, got {x}"),
            "use a finite number",
        ))
    }
}

fn help_for_toml(message: &str) -> String {
    if message.contains("unknown field") {
        "remove or rename this key; the accepted keys are listed above and in docs/simulation.md"
            .into()
    } else if message.contains("missing field") {
        "add the missing key (see docs/simulation.md for its meaning and units)".into()
    } else if message.contains("invalid type") {
        "check the value's type against docs/simulation.md (numbers, strings in quotes, \
         tables in { })"
            .into()
    } else {
        "fix the TOML syntax here (see docs/simulation.md for the scenario format)".into()
    }
}

/// Names and roles of a model's coordinates, for messages.
fn coordinate_list(model: &dyn Model, filter: &dyn Fn(Role, JointType) -> bool) -> String {
    let names: Vec<String> = (0..model.dof())
        .filter_map(|i| model.coordinate(i))
        .filter(|c| filter(c.role, c.joint))
        .map(|c| format!("{} ({}, {})", c.name, c.joint.as_str(), c.role.as_str()))
        .collect();
    if names.is_empty() {
        let all = coordinate_list(model, &|_, _| true);
        format!(
            "none (the coordinates of model `{}` are {all})",
            model.name()
        )
    } else {
        names.join(", ")
    }
}

impl Scenario {
    /// Parses scenario text; `file` labels errors.
    pub fn parse(src: &str, file: &str) -> Result<Self, ScenarioError> {
        let ctx = Ctx { file, src };
        let raw: RawScenario = toml::from_str(src).map_err(|e| {
            let msg = e.message().trim().to_string();
            ctx.at(e.span(), msg.clone(), help_for_toml(&msg))
        })?;
        Ok(Scenario {
            file: file.to_string(),
            src: src.to_string(),
            raw,
        })
    }

    /// Reads and parses a scenario file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        match std::fs::read_to_string(path) {
            Ok(src) => Self::parse(&src, &file),
            Err(e) => Err(ScenarioError {
                file,
                line: 1,
                col: 1,
                message: format!("cannot read the scenario: {e}"),
                help: "check the path (relative paths start at the current directory)".into(),
            }),
        }
    }

    /// `description` from the file.
    pub fn description(&self) -> &str {
        self.raw.description.as_deref().unwrap_or("")
    }

    /// File name the scenario was parsed from.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// Matches the scenario to `model`: checks every coordinate name,
    /// builds the initial state, computes the gains (Eq. 37, from M_ii at the
    /// initial configuration) and the gravity feed-forward (Fig. 8).
    pub fn resolve(&self, model: &dyn Model) -> Result<Setup, ScenarioError> {
        let ctx = Ctx {
            file: &self.file,
            src: &self.src,
        };
        let n = model.dof();
        let names: Vec<&str> = (0..n)
            .map(|i| model.coordinate(i).map(|c| c.name).unwrap_or(""))
            .collect();
        let coord = |i: usize| model.coordinate(i).expect("index below dof");
        let find =
            |key: &Spanned<String>, table: &str, filter: &dyn Fn(Role, JointType) -> bool| {
                let name = key.get_ref();
                match names.iter().position(|n| n == name) {
                    Some(i) if filter(coord(i).role, coord(i).joint) => Ok(i),
                    Some(i) => {
                        let c = coord(i);
                        Err(ctx.err(
                        key,
                        format!(
                            "`{name}` in {table} is a {} {} coordinate, which is not allowed here",
                            c.joint.as_str(),
                            c.role.as_str()
                        ),
                        format!(
                            "allowed coordinates of model `{}` here: {}",
                            model.name(),
                            coordinate_list(model, filter)
                        ),
                    ))
                    }
                    None => Err(ctx.err(
                        key,
                        format!(
                            "model `{}` has no coordinate `{name}` (in {table})",
                            model.name()
                        ),
                        format!("valid names here: {}", coordinate_list(model, filter)),
                    )),
                }
            };
        let any = |_: Role, _: JointType| true;
        let revolute = |_: Role, j: JointType| j == JointType::Revolute;
        let actuated = |r: Role, _: JointType| r == Role::Actuated;

        // [simulation]
        let sim = self.raw.simulation.get_ref();
        let duration = positive(&ctx, &sim.duration, "duration", "s")?;
        let step = positive(&ctx, &sim.step, "step", "s")?;
        if step > duration {
            return Err(ctx.err(
                &sim.step,
                format!("`step` ({step} s) is longer than `duration` ({duration} s)"),
                "make the step smaller than the duration",
            ));
        }
        let integrator = sim.integrator.get_ref().as_str();
        let only = |v: &Option<Spanned<f64>>, key: &str, method: &str| match v {
            Some(v) if integrator != method => Err(ctx.err(
                v,
                format!("`{key}` is used only by integrator = \"{method}\", not \"{integrator}\""),
                format!("remove `{key}` or set integrator = \"{method}\""),
            )),
            _ => Ok(()),
        };
        only(&sim.rtol, "rtol", "dopri5")?;
        only(&sim.atol, "atol", "dopri5")?;
        only(&sim.max_step, "max_step", "dopri5")?;
        if let Some(j) = &sim.jacobian_every
            && integrator != "semi-implicit"
        {
            return Err(ctx.err(
                j,
                format!("`jacobian_every` is used only by integrator = \"semi-implicit\", not \"{integrator}\""),
                "remove `jacobian_every` or set integrator = \"semi-implicit\"",
            ));
        }
        let method = match integrator {
            "rk4" => Method::Rk4 { step },
            "dopri5" => {
                let rtol = sim
                    .rtol
                    .as_ref()
                    .map(|v| positive(&ctx, v, "rtol", "(relative)"))
                    .transpose()?;
                let atol = sim
                    .atol
                    .as_ref()
                    .map(|v| positive(&ctx, v, "atol", "SI units"))
                    .transpose()?;
                let max_step = sim
                    .max_step
                    .as_ref()
                    .map(|v| positive(&ctx, v, "max_step", "s"))
                    .transpose()?;
                Method::Dopri5 {
                    rtol: rtol.unwrap_or(1e-6),
                    atol: atol.unwrap_or(1e-9),
                    initial_step: step,
                    max_step: max_step.unwrap_or(0.1).max(step),
                }
            }
            "semi-implicit" => {
                let every = match &sim.jacobian_every {
                    None => 1,
                    Some(v) if *v.get_ref() >= 1 && *v.get_ref() <= i64::from(u32::MAX) => {
                        *v.get_ref() as u32
                    }
                    Some(v) => {
                        return Err(ctx.err(
                            v,
                            format!(
                                "`jacobian_every` must be a whole number ≥ 1, got {}",
                                v.get_ref()
                            ),
                            "1 recomputes the Jacobian every step",
                        ));
                    }
                };
                Method::SemiImplicit {
                    step,
                    jacobian_every: every,
                }
            }
            other => {
                return Err(ctx.err(
                    &sim.integrator,
                    format!("unknown integrator \"{other}\""),
                    "use integrator = \"rk4\", \"dopri5\" or \"semi-implicit\"",
                ));
            }
        };
        let sample_period = match &sim.sample_rate {
            Some(v) => 1.0 / positive(&ctx, v, "sample_rate", "Hz")?,
            // 100 Hz, or every step if the step is longer
            None => step.max(0.01),
        };
        if sample_period > duration {
            let v = sim
                .sample_rate
                .as_ref()
                .expect("default period ≤ step ≤ duration");
            return Err(ctx.err(
                v,
                format!("`sample_rate` gives fewer than one sample in {duration} s"),
                format!("use sample_rate ≥ {} Hz", 1.0 / duration),
            ));
        }
        const MAX_SAMPLES: f64 = 1e7;
        if duration / sample_period > MAX_SAMPLES {
            let message = format!(
                "{duration} s at {} Hz would record {:.0} samples, more than {MAX_SAMPLES:e}",
                1.0 / sample_period,
                duration / sample_period
            );
            let help = format!("use sample_rate ≤ {} Hz", MAX_SAMPLES / duration);
            return Err(match &sim.sample_rate {
                Some(v) => ctx.err(v, message, help),
                None => ctx.err(&sim.step, message, help + " (it defaults to 1/step)"),
            });
        }

        // [initial]
        let init = &self.raw.initial;
        let mut q0 = vec![0.0; n];
        let mut qd0 = vec![0.0; n];
        let mut set: Vec<Option<&str>> = vec![None; n];
        let mut set_d: Vec<Option<&str>> = vec![None; n];
        let tables: [(&Map<f64>, &str, bool, bool); 4] = [
            (&init.q, "[initial] q", false, false),
            (&init.q_deg, "[initial] q_deg", true, false),
            (&init.qd, "[initial] qd", false, true),
            (&init.qd_deg, "[initial] qd_deg", true, true),
        ];
        for (map, table, deg, vel) in tables {
            for (key, v) in map {
                let filter: &dyn Fn(Role, JointType) -> bool = if deg { &revolute } else { &any };
                let i = find(key, table, filter)?;
                let x = finite(&ctx, v, key.get_ref())?;
                let (slot, target) = if vel {
                    (&mut set_d, &mut qd0)
                } else {
                    (&mut set, &mut q0)
                };
                if let Some(prev) = slot[i] {
                    return Err(ctx.err(
                        key,
                        format!("`{}` is given twice, in {prev} and {table}", key.get_ref()),
                        "keep one of them",
                    ));
                }
                slot[i] = Some(table);
                target[i] = if deg { x.to_radians() } else { x };
            }
        }

        // [inputs]
        let mut inputs = OpenLoop::none(n);
        for (key, v) in &self.raw.inputs {
            let i = find(key, "[inputs]", &any)?;
            inputs.signals[i] = Some(self.signal(&ctx, key, v)?);
        }

        // [controller]
        let mut gains = Vec::new();
        let mut q_nominal = Vec::new();
        let mut passive_nominal = "home";
        let pd = match &self.raw.controller {
            None => None,
            Some(c) => {
                let cr = c.get_ref();
                match cr.kind.get_ref().as_str() {
                    "none" => {
                        if let Some((key, _)) = cr.joints.iter().next() {
                            return Err(ctx.err(
                                key,
                                "[controller.joints] given with kind = \"none\"".into(),
                                "remove the joints, or set kind = \"pd-gravity\"",
                            ));
                        }
                        if let Some(v) = cr.feedforward.as_ref().or(cr.passive_nominal.as_ref()) {
                            return Err(ctx.err(
                                v,
                                "this key applies only to kind = \"pd-gravity\"".into(),
                                "remove it, or set kind = \"pd-gravity\"",
                            ));
                        }
                        None
                    }
                    "pd-gravity" => {
                        let (pd, g, qn, pn) =
                            self.pd(&ctx, model, c, &q0, duration, &find, &actuated)?;
                        gains = g;
                        q_nominal = qn;
                        passive_nominal = pn;
                        Some(pd)
                    }
                    other => {
                        return Err(ctx.err(
                            &cr.kind,
                            format!("unknown controller kind \"{other}\""),
                            "use kind = \"pd-gravity\" (Eq. 37–38 of the paper) or \"none\" \
                             (open loop, [inputs] only)",
                        ));
                    }
                }
            }
        };

        Ok(Setup {
            description: self.description().to_string(),
            file: self.file.clone(),
            method,
            duration,
            sample_period,
            q0,
            qd0,
            controller: ScenarioController { pd, inputs },
            gains,
            q_nominal,
            passive_nominal,
        })
    }

    fn signal(
        &self,
        ctx: &Ctx,
        key: &Spanned<String>,
        v: &Spanned<RawInput>,
    ) -> Result<Signal, ScenarioError> {
        let r = v.get_ref();
        let name = key.get_ref();
        if r.constant.is_none() && r.points.is_none() && r.sine.is_empty() {
            return Err(ctx.err(
                key,
                format!("[inputs] `{name}` has no `constant`, `points` or `sine`"),
                format!("e.g. {name} = {{ constant = 1000.0 }} (N m or N)"),
            ));
        }
        let mut s = Signal::default();
        if let Some(c) = &r.constant {
            s.constant = finite(ctx, c, "constant")?;
        }
        if let Some(p) = &r.points {
            if p.get_ref().is_empty() {
                return Err(ctx.err(p, "`points` is empty".into(), "give [[t, value], …] pairs"));
            }
            let mut last = f64::NEG_INFINITY;
            for pt in p.get_ref() {
                let [t, val] = *pt.get_ref();
                if !t.is_finite() || !val.is_finite() {
                    return Err(ctx.err(
                        pt,
                        "non-finite value in `points`".into(),
                        "use finite numbers",
                    ));
                }
                if t <= last {
                    return Err(ctx.err(
                        pt,
                        format!("the times of `points` must increase strictly; {t} follows {last}"),
                        "sort the points by time and remove duplicates",
                    ));
                }
                last = t;
                s.points.push((t, val));
            }
        }
        for sine in &r.sine {
            let sr = sine.get_ref();
            let f = non_negative(ctx, &sr.frequency_hz, "frequency_hz", "Hz")?;
            if !sr.amplitude.is_finite() || !sr.phase_deg.is_finite() {
                return Err(ctx.err(
                    sine,
                    "non-finite sine parameter".into(),
                    "use finite numbers",
                ));
            }
            s.sines.push(Sine {
                amplitude: sr.amplitude,
                frequency_hz: f,
                phase: sr.phase_deg.to_radians(),
            });
        }
        Ok(s)
    }

    #[allow(clippy::type_complexity, clippy::too_many_arguments)]
    fn pd(
        &self,
        ctx: &Ctx,
        model: &dyn Model,
        c: &Spanned<RawController>,
        q0: &[f64],
        duration: f64,
        find: &dyn Fn(
            &Spanned<String>,
            &str,
            &dyn Fn(Role, JointType) -> bool,
        ) -> Result<usize, ScenarioError>,
        actuated: &dyn Fn(Role, JointType) -> bool,
    ) -> Result<(PdGravity, Vec<JointGains>, Vec<f64>, &'static str), ScenarioError> {
        let n = model.dof();
        let cr = c.get_ref();
        let mut m = vec![0.0; n * n];
        model
            .mass_matrix(q0, &mut m)
            .map_err(|e| ctx.err(c, format!("internal error: {e}"), "report this"))?;
        let mut pd = PdGravity {
            setpoint: q0.to_vec(),
            kp: vec![0.0; n],
            kv: vec![0.0; n],
            feedforward: vec![0.0; n],
            reference: vec![None; n],
            feedforward_path: FeedforwardPath::default(),
        };
        let mut seen = vec![false; n];
        let mut gains = Vec::new();
        for (key, jv) in &cr.joints {
            let i = find(key, "[controller.joints]", actuated)?;
            seen[i] = true;
            let name = key.get_ref();
            let j = jv.get_ref();
            let c_i = model.coordinate(i).expect("index below dof");
            let revolute = c_i.joint == JointType::Revolute;
            let reference = match &j.fourier {
                Some(f) => {
                    if let Some(v) = j.setpoint.as_ref().or(j.setpoint_deg.as_ref()) {
                        return Err(ctx.err(
                            v,
                            format!("`{name}` has both a set-point and a `fourier` trajectory"),
                            "keep one: a set-point holds a position, `fourier` tracks a trajectory",
                        ));
                    }
                    Some(fourier(ctx, name, f, revolute)?)
                }
                None => None,
            };
            let setpoint = match (&j.setpoint, &j.setpoint_deg) {
                _ if reference.is_some() => reference.as_ref().map_or(0.0, |f| f.position(0.0)),
                (Some(a), Some(_)) => {
                    return Err(ctx.err(
                        a,
                        format!("`{name}` has both `setpoint` and `setpoint_deg`"),
                        "keep one",
                    ));
                }
                (Some(a), None) => finite(ctx, a, "setpoint")?,
                (None, Some(d)) if revolute => finite(ctx, d, "setpoint_deg")?.to_radians(),
                (None, Some(d)) => {
                    return Err(ctx.err(
                        d,
                        format!("`{name}` is prismatic; `setpoint_deg` applies to revolute joints"),
                        "give `setpoint` in m",
                    ));
                }
                (None, None) => {
                    return Err(ctx.err(
                        jv,
                        format!(
                            "[controller.joints.{name}] has no `setpoint`, `setpoint_deg` or \
                             `fourier`"
                        ),
                        "add setpoint_deg = … (revolute), setpoint = … (rad or m), or a \
                         trajectory fourier = { base_hz = …, a = […], b = […] }",
                    ));
                }
            };
            let m_ii = m[i * n + i];
            let (kp, kv, zeta, nu) = match (&j.zeta, &j.frequency_hz, &j.kp, &j.kv) {
                (Some(z), Some(f), None, None) => {
                    let z = non_negative(ctx, z, "zeta", "(dimensionless)")?;
                    let f = positive(ctx, f, "frequency_hz", "Hz")?;
                    let (kp, kv) = eq37_gains(m_ii, z, f);
                    (kp, kv, Some(z), Some(f))
                }
                (None, None, Some(p), Some(v)) => (
                    non_negative(ctx, p, "kp", "N m/rad or N/m")?,
                    non_negative(ctx, v, "kv", "N m s/rad or N s/m")?,
                    None,
                    None,
                ),
                _ => {
                    return Err(ctx.err(
                        jv,
                        format!(
                            "[controller.joints.{name}] needs either `zeta` and `frequency_hz` \
                             (gains by Eq. 37) or `kp` and `kv`, not a mix"
                        ),
                        "e.g. zeta = 1.0, frequency_hz = 0.34",
                    ));
                }
            };
            pd.setpoint[i] = setpoint;
            pd.reference[i] = reference.clone();
            pd.kp[i] = kp;
            pd.kv[i] = kv;
            gains.push(JointGains {
                name: name.clone(),
                index: i,
                unit: if revolute { "rad" } else { "m" },
                m_ii,
                kp,
                kv,
                zeta,
                frequency_hz: nu,
                initial: q0[i],
                setpoint,
                feedforward: 0.0,
                reference,
            });
        }
        let missing: Vec<&str> = (0..n)
            .filter(|&i| !seen[i] && model.coordinate(i).map(|c| c.role) == Some(Role::Actuated))
            .filter_map(|i| model.coordinate(i).map(|c| c.name))
            .collect();
        if !missing.is_empty() {
            return Err(ctx.err(
                c,
                format!("[controller] kind = \"pd-gravity\" has no entry for actuated joint(s): {}", missing.join(", ")),
                format!(
                    "add a table per actuated joint, e.g. [controller.joints.{}] with setpoint_deg, \
                     zeta and frequency_hz",
                    missing[0]
                ),
            ));
        }
        gains.sort_by_key(|g| g.index);

        let feedforward = match &cr.feedforward {
            None => true,
            Some(v) => match v.get_ref().as_str() {
                "gravity" => true,
                "none" => false,
                other => {
                    return Err(ctx.err(
                        v,
                        format!("unknown feedforward \"{other}\""),
                        "use feedforward = \"gravity\" (Ĝ at the set-point, Fig. 8) or \"none\"",
                    ));
                }
            },
        };
        let passive_nominal = match &cr.passive_nominal {
            None => "equilibrium",
            Some(v) => match v.get_ref().as_str() {
                "equilibrium" => "equilibrium",
                "home" => "home",
                other => {
                    return Err(ctx.err(
                        v,
                        format!("unknown passive_nominal \"{other}\""),
                        "use \"equilibrium\" (passive joints hanging at rest at the set-point) or \
                         \"home\" (q = 0)",
                    ));
                }
            },
        };
        let tracking = pd.reference.iter().any(Option::is_some);
        if !tracking {
            pd.reference.clear();
        }
        if !feedforward {
            if let Some(v) = &cr.passive_nominal {
                return Err(ctx.err(
                    v,
                    "`passive_nominal` without gravity feed-forward".into(),
                    "remove it",
                ));
            }
            return Ok((pd, gains, Vec::new(), "home"));
        }
        // Ĝ at q_d: actuated at their set-points, spring–damper coordinates at
        // home (0), passive ones at home or at rest under gravity.
        let mut qn = vec![0.0; n];
        for g in &gains {
            qn[g.index] = g.setpoint;
        }
        if passive_nominal == "equilibrium" {
            passive_equilibrium(model, &mut qn).map_err(|e| {
                let span = cr
                    .passive_nominal
                    .as_ref()
                    .map_or_else(|| c.span(), |v| v.span());
                ctx.at(
                    Some(span),
                    format!(
                        "cannot find the rest position of the passive joints at the set-point: {e}"
                    ),
                    "set passive_nominal = \"home\" in [controller]",
                )
            })?;
        }
        pd.feedforward = PdGravity::gravity_feedforward(model, &qn)
            .map_err(|e| ctx.err(c, format!("internal error: {e}"), "report this"))?;
        for g in &mut gains {
            g.feedforward = pd.feedforward[g.index];
        }
        if tracking {
            // Ĝ along the references: q_nom(t) as above, sampled every ≤ 20 ms
            // (Catmull–Rom between samples), passive joints warm-started
            let steps = (duration / FEEDFORWARD_DT).ceil().max(1.0) as usize;
            let dt = duration / steps as f64;
            let mut q = qn.clone();
            let mut values = Vec::with_capacity(steps + 1);
            for k in 0..=steps {
                let t = k as f64 * dt;
                for g in &gains {
                    q[g.index] = pd.desired(t, g.index).0;
                }
                if passive_nominal == "equilibrium" {
                    passive_equilibrium(model, &mut q).map_err(|e| {
                        ctx.at(
                            Some(c.span()),
                            format!(
                                "cannot find the rest position of the passive joints along the \
                                 reference at t = {t:.3} s: {e}"
                            ),
                            "set passive_nominal = \"home\" in [controller]",
                        )
                    })?;
                }
                values.push(
                    PdGravity::gravity_feedforward(model, &q)
                        .map_err(|e| ctx.err(c, format!("internal error: {e}"), "report this"))?,
                );
            }
            pd.feedforward_path = FeedforwardPath { dt, values };
        }
        Ok((pd, gains, qn, passive_nominal))
    }
}

/// Sample interval (at most) of the gravity feed-forward along a reference.
const FEEDFORWARD_DT: f64 = 0.02;

/// Checks a `fourier = { … }` table and converts it to SI.
fn fourier(
    ctx: &Ctx,
    name: &str,
    f: &Spanned<RawFourier>,
    revolute: bool,
) -> Result<Fourier, ScenarioError> {
    let r = f.get_ref();
    let base_hz = positive(ctx, &r.base_hz, "base_hz", "Hz")?;
    let coefficients = |v: &Spanned<Vec<Spanned<f64>>>, key: &str| {
        if v.get_ref().is_empty() {
            return Err(ctx.err(
                v,
                format!("`{key}` of `{name}` is empty"),
                format!("give one coefficient per harmonic, e.g. {key} = [0.05, -0.02]"),
            ));
        }
        v.get_ref()
            .iter()
            .map(|x| finite(ctx, x, key))
            .collect::<Result<Vec<f64>, _>>()
    };
    let a = coefficients(&r.a, "a")?;
    let b = coefficients(&r.b, "b")?;
    if a.len() != b.len() {
        return Err(ctx.err(
            &r.b,
            format!(
                "`a` has {} coefficients and `b` has {}: they must have one per harmonic each",
                a.len(),
                b.len()
            ),
            "give `a` and `b` the same length (pad with 0.0)",
        ));
    }
    let offset = match (&r.offset, &r.offset_deg) {
        (Some(v), Some(_)) => {
            return Err(ctx.err(
                v,
                format!("the `fourier` of `{name}` has both `offset` and `offset_deg`"),
                "keep one",
            ));
        }
        (Some(v), None) => finite(ctx, v, "offset")?,
        (None, Some(d)) if revolute => finite(ctx, d, "offset_deg")?.to_radians(),
        (None, Some(d)) => {
            return Err(ctx.err(
                d,
                format!("`{name}` is prismatic; `offset_deg` applies to revolute joints"),
                "give `offset` in m",
            ));
        }
        (None, None) => 0.0,
    };
    Ok(Fourier {
        base_hz,
        a,
        b,
        offset,
    })
}

/// Moves the passive coordinates of `q` to where gravity and their joint
/// forces balance at q̇ = 0, keeping every other coordinate fixed (damped
/// Newton from the current values, finite-difference Jacobian).
pub fn passive_equilibrium(model: &dyn Model, q: &mut [f64]) -> Result<(), String> {
    let n = model.dof();
    crate::check_len("q", q.len(), n).map_err(|e| e.to_string())?;
    let p: Vec<usize> = (0..n)
        .filter(|&i| model.coordinate(i).map(|c| c.role) == Some(Role::Passive))
        .collect();
    if p.is_empty() {
        return Ok(());
    }
    let zero = vec![0.0; n];
    let (mut g, mut f) = (vec![0.0; n], vec![0.0; n]);
    let mut resid = |q: &[f64], out: &mut [f64]| -> Result<f64, String> {
        model.gravity(q, &mut g).map_err(|e| e.to_string())?;
        model
            .joint_forces(q, &zero, &mut f)
            .map_err(|e| e.to_string())?;
        for (k, &i) in p.iter().enumerate() {
            out[k] = g[i] + f[i];
        }
        Ok(g.iter().fold(1.0, |a: f64, b| a.max(b.abs())))
    };
    let np = p.len();
    let (mut r, mut rp, mut rm) = (vec![0.0; np], vec![0.0; np], vec![0.0; np]);
    for _ in 0..100 {
        let scale = resid(q, &mut r)?;
        if r.iter().all(|v| v.abs() <= 1e-10 * scale) {
            return Ok(());
        }
        let mut jac = nalgebra::DMatrix::zeros(np, np);
        for (c, &j) in p.iter().enumerate() {
            let h = 1e-7;
            let qj = q[j];
            q[j] = qj + h;
            resid(q, &mut rp)?;
            q[j] = qj - h;
            resid(q, &mut rm)?;
            q[j] = qj;
            for k in 0..np {
                jac[(k, c)] = (rp[k] - rm[k]) / (2.0 * h);
            }
        }
        let rhs = nalgebra::DVector::from_iterator(np, r.iter().map(|v| -v));
        let d = jac
            .lu()
            .solve(&rhs)
            .ok_or("the passive joints feel no gravity stiffness")?;
        let big = d.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
        let damp = if big > 0.2 { 0.2 / big } else { 1.0 };
        for (k, &i) in p.iter().enumerate() {
            q[i] += damp * d[k];
        }
        if !q.iter().all(|v| v.is_finite()) {
            return Err("the Newton iteration diverged".into());
        }
        if big < 1e-13 {
            return Ok(());
        }
    }
    Err("the Newton iteration did not converge in 100 steps".into())
}
