//! `sylva record MODEL SCENARIO.toml --out data.csv`: simulate a scenario and
//! write the recording as a data CSV (docs/data-format.md), with seeded
//! sensor noise.

use super::common::{CliError, CliResult, load_model, print, write_output};
use crate::excite::Rng;
use crate::sim::{Method, Scenario, Trajectory};
use crate::{JointType, Model, Role};
use std::fmt::Write as _;
use std::path::PathBuf;

/// Simulates MODEL under a scenario and writes the recording as a data CSV
/// (t, q.<coord> for every coordinate, tau.<coord> for the actuated ones),
/// optionally with Gaussian sensor noise.
///
/// MODEL is the "truth": a built-in name or a machine TOML that may differ
/// from the model you later validate or diagnose. The torques are the ones
/// the scenario's controller applied at the sample instants.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "NOISE is a comma-separated list (every part optional; no noise without \
    --noise):\n  q=SIGMA      angle noise, rad (suffix deg, mrad or urad for other units)\n  \
    x=SIGMA      prismatic position noise, m (suffix mm or um)\n  tau=SIGMA    torque noise, \
    N m or N; SIGMA% is relative to each joint's RMS torque\n  q_res=STEP   encoder resolution \
    of revolute joints: positions are rounded to multiples of STEP (rad, or deg, mrad, urad)\n  \
    x_res=STEP   the same for prismatic joints (m, or mm, um)\n\nExamples:\n  sylva record \
    feric8 scenarios/paper-table2.toml --out data.csv\n  sylva record truth.toml excite.toml \
    --out data.csv --noise q=2e-5,tau=0.2% --seed 3\n  sylva record feric5 excite.toml --out \
    data.csv --derivatives --rate 500"
)]
pub struct Args {
    /// Built-in model name (generated code) or machine TOML (interpreted).
    model: String,
    /// Scenario TOML (docs/simulation.md).
    scenario: PathBuf,
    /// Output CSV (`-` for stdout); written atomically.
    #[arg(long, short)]
    out: PathBuf,
    /// Sensor noise, e.g. `q=2e-5,tau=0.2%` (see below).
    #[arg(long, value_name = "NOISE")]
    noise: Option<String>,
    /// Seed of the noise (the same seed gives the same file).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Sample rate of the CSV, Hz (default: the scenario's `sample_rate`).
    #[arg(long, value_name = "HZ")]
    rate: Option<f64>,
    /// Also write the exact qd.* and qdd.* columns (noise-free).
    #[arg(long)]
    derivatives: bool,
    /// Variant of the TOML file to simulate.
    #[arg(long)]
    variant: Option<String>,
}

/// Torque noise: absolute (N m or N) or relative to each joint's RMS torque.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TorqueNoise {
    /// Standard deviation in N m (N for prismatic joints).
    Absolute(f64),
    /// Standard deviation as a fraction of the joint's RMS torque.
    Relative(f64),
}

/// Parsed `--noise` (standard deviations and resolutions in SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseSpec {
    /// σ of revolute positions, rad.
    pub q: f64,
    /// σ of prismatic positions, m.
    pub x: f64,
    /// Torque noise.
    pub tau: TorqueNoise,
    /// Encoder resolution of revolute positions, rad (0: none).
    pub q_res: f64,
    /// Encoder resolution of prismatic positions, m (0: none).
    pub x_res: f64,
}

impl Default for NoiseSpec {
    fn default() -> Self {
        NoiseSpec {
            q: 0.0,
            x: 0.0,
            tau: TorqueNoise::Absolute(0.0),
            q_res: 0.0,
            x_res: 0.0,
        }
    }
}

const NOISE_HELP: &str = "write e.g. --noise q=2e-5,tau=0.2% (keys q, x, tau, q_res, x_res; \
    see `sylva record --help`)";

fn value_with_unit(key: &str, text: &str, units: &[(&str, f64)]) -> Result<f64, CliError> {
    let t = text.trim();
    // longest matching suffix first ("mrad" before "rad")
    let mut sorted: Vec<&(&str, f64)> = units.iter().collect();
    sorted.sort_by_key(|(u, _)| std::cmp::Reverse(u.len()));
    let (num, scale) = sorted
        .iter()
        .find_map(|(u, s)| t.strip_suffix(u).map(|n| (n.trim(), *s)))
        .unwrap_or((t, 1.0));
    let v: f64 = num.parse().map_err(|_| {
        let names: Vec<&str> = units.iter().map(|u| u.0).collect();
        CliError::usage(format!(
            "--noise: `{key}={text}` is not a number with an optional unit ({})\n  help: {NOISE_HELP}",
            names.join(", ")
        ))
    })?;
    if !(v.is_finite() && v >= 0.0) {
        return Err(CliError::usage(format!(
            "--noise: `{key}={text}` must be a finite number ≥ 0\n  help: {NOISE_HELP}"
        )));
    }
    Ok(v * scale)
}

/// Parses a `--noise` specification.
pub fn parse_noise(text: &str) -> Result<NoiseSpec, CliError> {
    let deg = std::f64::consts::PI / 180.0;
    let angle = [("rad", 1.0), ("mrad", 1e-3), ("urad", 1e-6), ("deg", deg)];
    let length = [("m", 1.0), ("mm", 1e-3), ("um", 1e-6)];
    let mut spec = NoiseSpec::default();
    let mut seen: Vec<&str> = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let Some((key, value)) = part.split_once('=') else {
            return Err(CliError::usage(format!(
                "--noise: `{part}` is not key=value\n  help: {NOISE_HELP}"
            )));
        };
        let key = key.trim();
        if seen.contains(&key) {
            return Err(CliError::usage(format!(
                "--noise: `{key}` is given twice\n  help: keep one"
            )));
        }
        match key {
            "q" => spec.q = value_with_unit(key, value, &angle)?,
            "x" => spec.x = value_with_unit(key, value, &length)?,
            "q_res" => spec.q_res = value_with_unit(key, value, &angle)?,
            "x_res" => spec.x_res = value_with_unit(key, value, &length)?,
            "tau" => {
                let v = value.trim();
                spec.tau = match v.strip_suffix('%') {
                    Some(p) => TorqueNoise::Relative(value_with_unit(key, p, &[])? / 100.0),
                    None => TorqueNoise::Absolute(value_with_unit(key, v, &[])?),
                };
            }
            other => {
                return Err(CliError::usage(format!(
                    "--noise: unknown key `{other}`\n  help: {NOISE_HELP}"
                )));
            }
        }
        seen.push(match key {
            "q" => "q",
            "x" => "x",
            "q_res" => "q_res",
            "x_res" => "x_res",
            _ => "tau",
        });
    }
    Ok(spec)
}

/// A number as the CSV writes it: shortest round-trip decimal, in
/// exponent form when very small or large.
fn num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// What the CSV holds, for the summary line.
pub struct Recording {
    /// The CSV text.
    pub csv: String,
    /// Rows.
    pub rows: usize,
    /// Coordinates with a `tau` column.
    pub tau_columns: Vec<String>,
    /// σ of the torque noise per `tau` column.
    pub tau_sigma: Vec<f64>,
}

/// Builds the CSV of a simulated trajectory: t, q.* (every coordinate),
/// tau.* (actuated coordinates, and any other one a force acted on),
/// optionally the exact qd.* and qdd.* (q̈ from the model's forward
/// dynamics at the recorded state and torque, which is what the integrator
/// saw). Noise is added to q and tau only.
pub fn render_csv(
    model: &dyn Model,
    tr: &Trajectory,
    noise: &NoiseSpec,
    seed: u64,
    derivatives: bool,
    comments: &[String],
) -> Result<Recording, CliError> {
    let n = tr.names.len();
    let rows = tr.len();
    let tau_cols: Vec<usize> = (0..n)
        .filter(|&c| tr.roles[c] == Role::Actuated || tr.tau[c].iter().any(|v| *v != 0.0))
        .collect();
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let tau_sigma: Vec<f64> = tau_cols
        .iter()
        .map(|&c| match noise.tau {
            TorqueNoise::Absolute(s) => s,
            TorqueNoise::Relative(r) => r * rms(&tr.tau[c]),
        })
        .collect();
    let q_sigma: Vec<(f64, f64)> = (0..n)
        .map(|c| match tr.joints[c] {
            JointType::Revolute => (noise.q, noise.q_res),
            JointType::Prismatic => (noise.x, noise.x_res),
        })
        .collect();
    let qdd = if derivatives {
        let mut out = vec![vec![0.0; n]; rows];
        let (mut q, mut qd, mut tau) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for (k, row) in out.iter_mut().enumerate() {
            for c in 0..n {
                q[c] = tr.q[c][k];
                qd[c] = tr.qd[c][k];
                tau[c] = tr.tau[c][k];
            }
            model
                .forward_dynamics(&q, &qd, &tau, row)
                .map_err(CliError::failure)?;
            if !row.iter().all(|v| v.is_finite()) {
                return Err(CliError::failure(format!(
                    "the accelerations at t = {} s are not finite (singular mass matrix?)",
                    tr.t[k]
                )));
            }
        }
        out
    } else {
        Vec::new()
    };
    let mut csv = String::with_capacity(rows * (n + tau_cols.len() + 1) * 14 + 256);
    for c in comments {
        let _ = writeln!(csv, "# {c}");
    }
    csv.push('t');
    for name in &tr.names {
        let _ = write!(csv, ",q.{name}");
    }
    for &c in &tau_cols {
        let _ = write!(csv, ",tau.{}", tr.names[c]);
    }
    if derivatives {
        for name in &tr.names {
            let _ = write!(csv, ",qd.{name}");
        }
        for name in &tr.names {
            let _ = write!(csv, ",qdd.{name}");
        }
    }
    csv.push('\n');
    let mut rng = Rng::new(seed);
    for k in 0..rows {
        csv.push_str(&num(tr.t[k]));
        for (c, &(sigma, res)) in q_sigma.iter().enumerate() {
            let mut v = tr.q[c][k];
            if sigma > 0.0 {
                v += sigma * rng.normal();
            }
            if res > 0.0 {
                v = (v / res).round() * res;
            }
            csv.push(',');
            csv.push_str(&num(v));
        }
        for (&c, &sigma) in tau_cols.iter().zip(&tau_sigma) {
            let mut v = tr.tau[c][k];
            if sigma > 0.0 {
                v += sigma * rng.normal();
            }
            csv.push(',');
            csv.push_str(&num(v));
        }
        if let Some(row) = qdd.get(k) {
            for qd in &tr.qd {
                csv.push(',');
                csv.push_str(&num(qd[k]));
            }
            for v in row {
                csv.push(',');
                csv.push_str(&num(*v));
            }
        }
        csv.push('\n');
    }
    Ok(Recording {
        csv,
        rows,
        tau_columns: tau_cols.iter().map(|&c| tr.names[c].clone()).collect(),
        tau_sigma,
    })
}

fn describe(noise: &NoiseSpec, text: Option<&str>) -> String {
    match text {
        None => "none".into(),
        Some(t) => {
            let tau = match noise.tau {
                TorqueNoise::Absolute(s) => format!("{s} N m"),
                TorqueNoise::Relative(r) => format!("{} % of RMS", 100.0 * r),
            };
            format!(
                "`{t}` (sigma q = {} rad, x = {} m, tau = {tau}; resolution q {} rad, x {} m)",
                noise.q, noise.x, noise.q_res, noise.x_res
            )
        }
    }
}

/// Runs `sylva record`.
pub fn run(a: Args) -> CliResult {
    let noise = match &a.noise {
        Some(t) => parse_noise(t)?,
        None => NoiseSpec::default(),
    };
    let loaded = load_model(&a.model, a.variant.as_deref())?;
    let model = loaded.model();
    let scenario = Scenario::from_file(&a.scenario)?;
    let mut setup = scenario.resolve(model)?;
    if let Some(rate) = a.rate {
        if !(rate.is_finite() && rate > 0.0) {
            return Err(CliError::usage(format!(
                "--rate must be a positive number of Hz, got {rate}"
            )));
        }
        let samples = setup.duration * rate;
        if samples < 1.0 {
            return Err(CliError::usage(format!(
                "--rate {rate} Hz gives fewer than one sample in the scenario's {} s\n  help: use \
                 --rate ≥ {} Hz",
                setup.duration,
                1.0 / setup.duration
            )));
        }
        if samples > 1e7 {
            return Err(CliError::usage(format!(
                "--rate {rate} Hz would record {samples:.0} samples, more than 1e7\n  help: use \
                 --rate ≤ {} Hz",
                1e7 / setup.duration
            )));
        }
        setup.sample_period = 1.0 / rate;
    }
    if let (Method::Rk4 { step }, Some(s)) =
        (setup.method, super::simulate::stability(model, &setup))
        && step >= s.rk4_limit
    {
        eprintln!(
            "warning: step {step} s is beyond the RK4 stability limit {:.4} s of this model; \
             expect divergence\n  help: use step < {:.4} s in the scenario",
            s.rk4_limit, s.rk4_limit
        );
    }
    let outcome = super::simulate::run_with_progress(&setup, model, "recording")?;
    let comments = vec![
        format!(
            "recorded by `sylva record`: model {} ({}), scenario {}",
            model.name(),
            loaded.evaluator(),
            setup.file
        ),
        format!(
            "{} Hz, noise {}, seed {}",
            1.0 / setup.sample_period,
            describe(&noise, a.noise.as_deref()),
            a.seed
        ),
        "units: s, rad or m, N m or N; tau = generalized force applied by the controller and inputs"
            .to_string(),
    ];
    let rec = render_csv(
        model,
        &outcome.trajectory,
        &noise,
        a.seed,
        a.derivatives,
        &comments,
    )?;
    write_output(&a.out, &rec.csv)?;
    if a.out.as_os_str() == "-" {
        return Ok(());
    }
    let tr = &outcome.trajectory;
    let mut text = format!(
        "recorded {} samples of {} under {} (t = 0 … {} s, {} Hz)\n",
        rec.rows,
        model.name(),
        setup.file,
        setup.duration,
        1.0 / setup.sample_period
    );
    let _ = writeln!(
        text,
        "columns: t, q.* ({}), tau.* ({}){}",
        tr.names.len(),
        rec.tau_columns.join(", "),
        if a.derivatives {
            ", exact qd.* and qdd.*"
        } else {
            ""
        }
    );
    let _ = writeln!(text, "noise: {}", describe(&noise, a.noise.as_deref()));
    if matches!(noise.tau, TorqueNoise::Relative(_)) {
        let parts: Vec<String> = rec
            .tau_columns
            .iter()
            .zip(&rec.tau_sigma)
            .map(|(n, s)| format!("{n} {s:.4}"))
            .collect();
        let _ = writeln!(text, "  torque sigma: {}", parts.join(", "));
    }
    for (c, name) in tr.names.iter().enumerate() {
        if tr.roles[c] != Role::Actuated && rec.tau_columns.contains(name) {
            let _ = writeln!(
                text,
                "note: tau.{name} written: the scenario's inputs act on this {} coordinate",
                tr.roles[c].as_str()
            );
        }
    }
    let _ = writeln!(text, "wrote {}", a.out.display());
    print(&text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok<T>(r: Result<T, CliError>) -> T {
        r.unwrap_or_else(|e| panic!("{:#}", e.error))
    }

    #[test]
    fn noise_spec_units_and_errors() {
        let s = ok(parse_noise("q=2e-5,tau=0.2%"));
        assert_eq!(s.q, 2e-5);
        assert_eq!(s.tau, TorqueNoise::Relative(0.002));
        let s = ok(parse_noise("q=0.01deg, x=0.5mm, tau=12, q_res=1urad"));
        assert!((s.q - 0.01_f64.to_radians()).abs() < 1e-18);
        assert!((s.x - 5e-4).abs() < 1e-18);
        assert_eq!(s.tau, TorqueNoise::Absolute(12.0));
        assert!((s.q_res - 1e-6).abs() < 1e-20);
        assert_eq!(ok(parse_noise("")), NoiseSpec::default());
        for bad in ["q", "q=abc", "q=-1", "w=1", "q=1,q=2", "tau=1deg", "x=1deg"] {
            let e = parse_noise(bad).unwrap_err();
            assert_eq!(e.code, 2, "{bad}");
            assert!(format!("{:#}", e.error).contains("--noise"), "{bad}");
        }
    }

    #[test]
    fn numbers_round_trip() {
        for x in [0.0, 1.0, -0.1, 1e-7, 123456.789, 1e20, -3.3e-310, 0.1 + 0.2] {
            assert_eq!(num(x).parse::<f64>().unwrap(), x, "{x}");
        }
    }
}
