//! `sylva excite MODEL --out scenario.toml`: design an identification
//! trajectory (finite Fourier series per actuated joint) and write it as a
//! scenario for `sylva simulate` and `sylva record`.

use super::common::{CliError, CliResult, load_machine, load_model, print, write_output};
use crate::excite::{Design, ExciteOptions, ScenarioSettings, design, scenario_toml};
use crate::sim::Scenario;
use crate::sim::scenario::passive_equilibrium;
use crate::{Model, Role};
use std::fmt::Write as _;
use std::path::PathBuf;
use sylva_codegen::{JointKind, Machine};

/// Designs an identification trajectory and writes it as a scenario file.
///
/// Every actuated joint follows a finite Fourier series that starts and ends
/// at rest in the start pose (home, or the middle of the limits) and stays
/// inside the joint limits less a 5 % margin and within the amplitude of
/// the start pose. The coefficients are searched to minimise the condition
/// number of the identification regressor (viscous, Coulomb, armature and
/// offset per actuated joint, and a payload mass), which is printed and
/// written into the scenario's comments. The scenario tracks the trajectory
/// with the PD controller and gravity feed-forward.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Defaults: 5 harmonics of 0.05 Hz over 2 periods (40 s); amplitude 20 deg \
    (0.2 m prismatic) from the start pose, never beyond the limits less 5 % of their range; at \
    most 20 deg/s and 20 deg/s2 (0.2 m/s, 0.2 m/s2).\n--duration alone keeps the base frequency \
    near 0.05 Hz with a whole number of periods.\n\n\
    Examples:\n  sylva excite feric5 --out excite.toml\n  sylva excite model/feric.toml \
    --out excite.toml --duration 40 --harmonics 6 --amplitude-deg swing=30,boom=15\n  sylva \
    record feric8 excite.toml --out data.csv --noise q=2e-5,tau=0.2%"
)]
pub struct Args {
    /// Built-in model name or machine TOML.
    model: String,
    /// Scenario TOML to write (atomically; `-` for stdout).
    #[arg(long, short)]
    out: PathBuf,
    /// Variant of the TOML file.
    #[arg(long)]
    variant: Option<String>,
    /// Duration, s: a whole number of periods 1/base-hz (default 2 periods).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Harmonics per joint (≥ 2).
    #[arg(long, value_name = "K", default_value_t = 5)]
    harmonics: usize,
    /// Base frequency, Hz (default 0.05).
    #[arg(long, value_name = "F")]
    base_hz: Option<f64>,
    /// Seed of the random search.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Largest excursion from the start pose of revolute joints, deg: one
    /// value for all, or name=value pairs (default 20).
    #[arg(long, value_name = "DEG")]
    amplitude_deg: Option<String>,
    /// The same for prismatic joints, m (default 0.2).
    #[arg(long, value_name = "M")]
    amplitude_m: Option<String>,
    /// Largest speed of revolute joints, deg/s.
    #[arg(long, value_name = "DEG_S", default_value_t = 20.0)]
    max_velocity_deg: f64,
    /// Largest acceleration of revolute joints, deg/s².
    #[arg(long, value_name = "DEG_S2", default_value_t = 20.0)]
    max_acceleration_deg: f64,
    /// Largest speed of prismatic joints, m/s.
    #[arg(long, value_name = "M_S", default_value_t = 0.2)]
    max_velocity_m: f64,
    /// Largest acceleration of prismatic joints, m/s².
    #[arg(long, value_name = "M_S2", default_value_t = 0.2)]
    max_acceleration_m: f64,
    /// Bandwidth ν of the tracking PD controller (gains by Eq. 37, ζ = 1), Hz.
    #[arg(long, value_name = "HZ", default_value_t = 2.0)]
    pd_hz: f64,
    /// RK4 step of the scenario, s (lowered if not well inside the
    /// stability limit).
    #[arg(long, value_name = "S", default_value_t = 0.002)]
    step: f64,
    /// Sample rate of the scenario's output, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 100.0)]
    rate: f64,
    /// Objective evaluations of the search.
    #[arg(long, value_name = "N", default_value_t = 1500)]
    evaluations: usize,
}

/// Parses `--amplitude-deg` / `--amplitude-m`: one value for every actuated
/// joint of the kind, or name=value pairs. Returns SI values.
fn amplitudes(
    flag: &str,
    text: &str,
    machine: &Machine,
    kind: JointKind,
    scale: f64,
) -> Result<Vec<(String, f64)>, CliError> {
    let joints: Vec<&str> = machine
        .free()
        .iter()
        .map(|&i| &machine.joints[i])
        .filter(|j| matches!(j.role, sylva_codegen::Role::Actuated) && j.kind == kind)
        .map(|j| j.name.as_str())
        .collect();
    let what = if kind == JointKind::Revolute {
        "revolute"
    } else {
        "prismatic"
    };
    let number = |t: &str| -> Result<f64, CliError> {
        match t.trim().parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => Ok(v * scale),
            _ => Err(CliError::usage(format!(
                "{flag}: `{}` is not a positive number\n  help: e.g. {flag} 20 or {flag} {}=20",
                t.trim(),
                joints.first().unwrap_or(&"name")
            ))),
        }
    };
    if !text.contains('=') {
        let v = number(text)?;
        return Ok(joints.iter().map(|n| (n.to_string(), v)).collect());
    }
    let mut out: Vec<(String, f64)> = Vec::new();
    for part in text.split(',') {
        let (name, value) = part.split_once('=').ok_or_else(|| {
            CliError::usage(format!(
                "{flag}: `{part}` is not name=value\n  help: use one number for all joints, or \
                 name=value pairs only"
            ))
        })?;
        let name = name.trim();
        if !joints.contains(&name) {
            return Err(CliError::usage(format!(
                "{flag}: `{name}` is not an actuated {what} coordinate of model `{}`; those are: {}",
                machine.name,
                if joints.is_empty() {
                    "none".to_string()
                } else {
                    joints.join(", ")
                }
            )));
        }
        if out.iter().any(|(n, _)| n == name) {
            return Err(CliError::usage(format!("{flag}: `{name}` is given twice")));
        }
        out.push((name.to_string(), number(value)?));
    }
    Ok(out)
}

/// Duration and base frequency from the flags (a whole number of periods).
fn timing(duration: Option<f64>, base_hz: Option<f64>) -> Result<(f64, f64), CliError> {
    let positive = |flag: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(CliError::usage(format!("{flag} must be > 0, got {v}")))
        }
    };
    match (duration, base_hz) {
        (None, None) => Ok((40.0, 0.05)),
        (None, Some(f)) => {
            let f = positive("--base-hz", f)?;
            Ok((2.0 / f, f))
        }
        (Some(d), None) => {
            let d = positive("--duration", d)?;
            let periods = (d * 0.05).round().max(1.0);
            Ok((d, periods / d))
        }
        (Some(d), Some(f)) => {
            let (d, f) = (positive("--duration", d)?, positive("--base-hz", f)?);
            let periods = d * f;
            if periods < 0.5 || (periods - periods.round()).abs() > 1e-6 * periods.max(1.0) {
                let k = periods.round().max(1.0);
                return Err(CliError::usage(format!(
                    "--duration {d} s is {periods:.4} periods of --base-hz {f} Hz; the trajectory \
                     is at rest only after whole periods\n  help: use --duration {} (or leave out \
                     one of the two flags)",
                    k / f
                )));
            }
            Ok((d, f))
        }
    }
}

fn machine_has_prismatic(model: &dyn Model) -> bool {
    (0..model.dof()).any(|i| {
        model
            .coordinate(i)
            .is_some_and(|c| c.role == Role::Actuated && c.joint == crate::JointType::Prismatic)
    })
}

/// 1, 2 or 5 × 10ⁿ, at most `x`.
fn nice_below(x: f64) -> f64 {
    let p = 10f64.powf(x.log10().floor());
    [5.0, 2.0, 1.0]
        .iter()
        .map(|m| m * p)
        .find(|v| *v <= x)
        .unwrap_or(p)
}

fn settings(
    a: &Args,
    model: &dyn Model,
    d: &Design,
    duration: f64,
    step: f64,
) -> Result<ScenarioSettings, CliError> {
    // non-actuated coordinates: passive joints hanging at rest in the start pose
    let n = model.dof();
    let mut q = vec![0.0; n];
    for j in &d.joints {
        q[j.band.coordinate] = j.band.start;
    }
    passive_equilibrium(model, &mut q).map_err(|e| {
        CliError::failure(format!(
            "cannot find the rest position of the passive joints in the start pose: {e}"
        ))
    })?;
    let mut other = Vec::new();
    for (i, &v) in q.iter().enumerate() {
        let Some(c) = model.coordinate(i) else {
            continue;
        };
        if c.role == Role::Passive && v.abs() > 1e-12 {
            other.push((c.name.to_string(), v, c.joint == crate::JointType::Revolute));
        }
    }
    let mut command = format!(
        "sylva excite {} --harmonics {} --base-hz {} --duration {} --seed {} --pd-hz {}",
        a.model, d.harmonics, d.base_hz, duration, a.seed, a.pd_hz
    );
    if let Some(v) = &a.variant {
        let _ = write!(command, " --variant {v}");
    }
    if let Some(v) = &a.amplitude_deg {
        let _ = write!(command, " --amplitude-deg {v}");
    }
    if let Some(v) = &a.amplitude_m {
        let _ = write!(command, " --amplitude-m {v}");
    }
    let _ = write!(
        command,
        " --max-velocity-deg {} --max-acceleration-deg {}",
        a.max_velocity_deg, a.max_acceleration_deg
    );
    if machine_has_prismatic(model) {
        let _ = write!(
            command,
            " --max-velocity-m {} --max-acceleration-m {}",
            a.max_velocity_m, a.max_acceleration_m
        );
    }
    let _ = write!(command, " --evaluations {}", a.evaluations);
    Ok(ScenarioSettings {
        model: model.name().to_string(),
        command,
        duration,
        step,
        sample_rate: a.rate,
        pd_hz: a.pd_hz,
        initial_other: other,
    })
}

/// Runs `sylva excite`.
pub fn run(a: Args) -> CliResult {
    let (duration, base_hz) = timing(a.duration, a.base_hz)?;
    for (flag, v) in [
        ("--pd-hz", a.pd_hz),
        ("--step", a.step),
        ("--rate", a.rate),
        ("--max-velocity-deg", a.max_velocity_deg),
        ("--max-acceleration-deg", a.max_acceleration_deg),
        ("--max-velocity-m", a.max_velocity_m),
        ("--max-acceleration-m", a.max_acceleration_m),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(CliError::usage(format!("{flag} must be > 0, got {v}")));
        }
    }
    if a.harmonics < 2 {
        return Err(CliError::usage(format!(
            "--harmonics {}: at least 2 are needed to start and end at rest (the constraints \
             Σ a_k = 0 and Σ k b_k = 0 cancel a single harmonic)",
            a.harmonics
        )));
    }
    if a.step > duration {
        return Err(CliError::usage(format!(
            "--step {} s is longer than the duration {duration} s",
            a.step
        )));
    }
    let (machine, _) = load_machine(&a.model, a.variant.as_deref())?;
    let loaded = load_model(&a.model, a.variant.as_deref())?;
    let model = loaded.model();
    let mut amplitude = Vec::new();
    if let Some(t) = &a.amplitude_deg {
        amplitude.extend(amplitudes(
            "--amplitude-deg",
            t,
            &machine,
            JointKind::Revolute,
            std::f64::consts::PI / 180.0,
        )?);
    }
    if let Some(t) = &a.amplitude_m {
        amplitude.extend(amplitudes(
            "--amplitude-m",
            t,
            &machine,
            JointKind::Prismatic,
            1.0,
        )?);
    }
    let opts = ExciteOptions {
        harmonics: a.harmonics,
        base_hz,
        seed: a.seed,
        amplitude,
        max_velocity_rad: Some(a.max_velocity_deg.to_radians()),
        max_velocity_m: Some(a.max_velocity_m),
        max_acceleration_rad: Some(a.max_acceleration_deg.to_radians()),
        max_acceleration_m: Some(a.max_acceleration_m),
        evaluations: a.evaluations,
    };
    let bar = super::common::progress_bar(
        opts.evaluations as u64,
        "{spinner} designing [{bar:40}] {pos}/{len} evaluations",
    );
    let d = design(&machine, &opts, &mut |i, _| bar.set_position(i as u64));
    bar.finish_and_clear();
    let d = d.map_err(CliError::usage)?;

    // the scenario must resolve on the model and be well inside the RK4 limit
    let label = a.out.display().to_string();
    let mut step = a.step;
    let mut text = scenario_toml(&d, &settings(&a, model, &d, duration, step)?);
    let mut lowered = None;
    for _ in 0..2 {
        let setup = Scenario::parse(&text, &label)
            .and_then(|s| s.resolve(model))
            .map_err(|e| {
                CliError::failure(format!(
                    "internal error: the designed scenario does not resolve:\n{e}"
                ))
            })?;
        match super::simulate::stability(model, &setup) {
            Some(s) if step > 0.25 * s.rk4_limit => {
                step = nice_below(0.25 * s.rk4_limit);
                lowered = Some(s.rk4_limit);
                text = scenario_toml(&d, &settings(&a, model, &d, duration, step)?);
            }
            _ => break,
        }
    }
    write_output(&a.out, &text)?;
    if a.out.as_os_str() == "-" {
        return Ok(());
    }
    let mut out = format!(
        "identification trajectory for {}: {} harmonics of {base_hz} Hz, {duration} s ({} \
         period(s)), seed {}\n",
        model.name(),
        d.harmonics,
        (duration * base_hz).round(),
        a.seed
    );
    let _ = writeln!(
        out,
        "  {:<10} {:>10} {:>22} {:>12} {:>12}",
        "joint", "start", "range", "peak vel", "peak acc"
    );
    let period = 1.0 / base_hz;
    for j in &d.joints {
        let (s, u, v, acc) = if j.band.revolute {
            (180.0 / std::f64::consts::PI, "deg", "deg/s", "deg/s2")
        } else {
            (1.0, "m", "m/s", "m/s2")
        };
        let (mut lo, mut hi, mut pv, mut pa) = (f64::INFINITY, f64::NEG_INFINITY, 0.0_f64, 0.0_f64);
        for k in 0..2000 {
            let [p, vel, ac] = j.fourier.eval(k as f64 * period / 2000.0);
            lo = lo.min(p);
            hi = hi.max(p);
            pv = pv.max(vel.abs());
            pa = pa.max(ac.abs());
        }
        let _ = writeln!(
            out,
            "  {:<10} {:>6.2} {u:<3} [{:>7.2}, {:>7.2}] {u:<4} {:>6.2} {v:<5} {:>6.2} {acc}",
            j.band.name,
            j.band.start * s,
            lo * s,
            hi * s,
            pv * s,
            pa * s
        );
    }
    let _ = writeln!(
        out,
        "condition number {:.2} (a single sine per joint: {:.2}); {} evaluations",
        d.condition, d.baseline_condition, d.evaluations
    );
    let _ = writeln!(out, "  regressor columns: {}", d.columns.join(", "));
    if let Some(limit) = lowered {
        let _ = writeln!(
            out,
            "step lowered to {step} s (RK4 stability limit of the closed loop: {limit:.4} s)"
        );
    }
    let _ = writeln!(
        out,
        "wrote {}\nnext: sylva record {} {} --out data.csv --noise q=2e-5,tau=0.2%",
        a.out.display(),
        a.model,
        a.out.display()
    );
    print(&out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok<T>(r: Result<T, CliError>) -> T {
        r.unwrap_or_else(|e| panic!("{:#}", e.error))
    }

    #[test]
    fn timing_whole_periods() {
        assert_eq!(ok(timing(None, None)), (40.0, 0.05));
        assert_eq!(ok(timing(None, Some(0.1))), (20.0, 0.1));
        assert_eq!(ok(timing(Some(30.0), None)), (30.0, 2.0 / 30.0));
        assert_eq!(ok(timing(Some(10.0), None)), (10.0, 0.1));
        assert_eq!(ok(timing(Some(5.0), None)), (5.0, 0.2));
        assert_eq!(ok(timing(Some(30.0), Some(0.1))), (30.0, 0.1));
        assert_eq!(timing(Some(25.0), Some(0.1)).unwrap_err().code, 2);
        assert_eq!(timing(Some(-1.0), None).unwrap_err().code, 2);
    }

    #[test]
    fn nice_steps() {
        for (x, want) in [
            (0.0144, 0.01),
            (0.0025, 0.002),
            (0.006, 0.005),
            (0.03, 0.02),
        ] {
            let got = nice_below(x);
            assert!((got - want).abs() < 1e-15 && got <= x, "{x}: {got}");
        }
    }
}
