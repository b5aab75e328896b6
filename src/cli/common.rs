//! Helpers shared by the commands: errors with exit codes, the MODEL
//! argument (built-in name or TOML path), number lists, output.

use crate::{InterpretedModel, Model, Role};
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};
use sylva_codegen::Machine;

/// A command failure and the exit code it maps to.
#[derive(Debug)]
pub struct CliError {
    /// 2 for usage errors (bad flags or values), 1 for failures.
    pub code: u8,
    /// What went wrong (printed as `error: {message:#}`).
    pub error: anyhow::Error,
}

/// What every command returns.
pub type CliResult = Result<(), CliError>;

impl CliError {
    /// A usage error (exit code 2): a flag or value the user must change.
    pub fn usage(message: impl fmt::Display) -> Self {
        CliError {
            code: 2,
            error: anyhow::anyhow!("{message}"),
        }
    }
    /// A failure (exit code 1).
    pub fn failure(message: impl fmt::Display) -> Self {
        CliError {
            code: 1,
            error: anyhow::anyhow!("{message}"),
        }
    }
}

/// Any error converts to a failure (exit code 1), so `?` works on
/// `anyhow`, `io` and model errors.
impl<E: Into<anyhow::Error>> From<E> for CliError {
    fn from(e: E) -> Self {
        CliError {
            code: 1,
            error: e.into(),
        }
    }
}

/// The MODEL argument: a built-in name or a TOML file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ModelSpec {
    /// A built-in (generated) model, e.g. `feric3`.
    Builtin(String),
    /// A TOML file (interpreted).
    File(PathBuf),
}

impl ModelSpec {
    /// A path is anything ending in `.toml` or naming an existing file;
    /// everything else is a built-in name.
    pub fn parse(s: &str) -> Self {
        let p = Path::new(s);
        if s.ends_with(".toml") || p.is_file() {
            ModelSpec::File(p.to_path_buf())
        } else {
            ModelSpec::Builtin(s.to_string())
        }
    }
}

/// Names of the built-in models.
pub fn builtin_names() -> Vec<&'static str> {
    crate::models::ALL.iter().map(|m| m.name()).collect()
}

fn unknown_builtin(name: &str) -> CliError {
    CliError::usage(format!(
        "unknown model `{name}`; the built-in models are: {}\n  help: give one of these names, \
         or the path of a machine TOML file (ending in .toml)",
        builtin_names().join(", ")
    ))
}

fn builtin_variant_error(name: &str, variant: &str) -> CliError {
    CliError::usage(format!(
        "--variant {variant} was given with the built-in model `{name}`\n  help: every variant of a \
         built-in file is a built-in model of its own ({}): name it directly, or give the TOML \
         path together with --variant",
        builtin_names().join(", ")
    ))
}

/// A model ready for evaluation: generated code or the interpreter.
pub enum LoadedModel {
    /// A built-in model (generated code).
    Generated(&'static (dyn Model + Sync)),
    /// A TOML file evaluated by the interpreter.
    Interpreted(Box<InterpretedModel>),
}

impl LoadedModel {
    /// The model.
    pub fn model(&self) -> &dyn Model {
        self.shared()
    }
    /// The model, shareable across threads.
    pub fn shared(&self) -> &(dyn Model + Sync) {
        match self {
            LoadedModel::Generated(m) => *m,
            LoadedModel::Interpreted(m) => m.as_ref(),
        }
    }
    /// `"generated"` or `"interpreted"`.
    pub fn evaluator(&self) -> &'static str {
        match self {
            LoadedModel::Generated(_) => "generated",
            LoadedModel::Interpreted(_) => "interpreted",
        }
    }
}

/// Resolves MODEL (and `--variant`) to an evaluable model.
pub fn load_model(spec: &str, variant: Option<&str>) -> Result<LoadedModel, CliError> {
    match ModelSpec::parse(spec) {
        ModelSpec::Builtin(name) => {
            let m = crate::builtin(&name).ok_or_else(|| unknown_builtin(&name))?;
            match variant {
                Some(v) if v != name => Err(builtin_variant_error(&name, v)),
                _ => Ok(LoadedModel::Generated(m)),
            }
        }
        ModelSpec::File(path) => {
            // load first so that TOML errors come before variant errors
            let machine = sylva_codegen::load_machine(&path)?;
            let machine = select_variant(machine, variant, &path)?;
            Ok(LoadedModel::Interpreted(Box::new(
                InterpretedModel::from_machine(machine),
            )))
        }
    }
}

/// Resolves MODEL (and `--variant`) to a machine and a label of its source
/// (`model/feric.toml` for built-ins, the path as given for files).
pub fn load_machine(spec: &str, variant: Option<&str>) -> Result<(Machine, String), CliError> {
    match ModelSpec::parse(spec) {
        ModelSpec::Builtin(name) => {
            let (m, file) =
                crate::urdf::builtin_machine(&name)?.ok_or_else(|| unknown_builtin(&name))?;
            match variant {
                Some(v) if v != name => Err(builtin_variant_error(&name, v)),
                _ => Ok((m, file.to_string())),
            }
        }
        ModelSpec::File(path) => {
            let m = sylva_codegen::load_machine(&path)?;
            let m = select_variant(m, variant, &path)?;
            Ok((m, path.display().to_string().replace('\\', "/")))
        }
    }
}

/// The full machine (no variant, or the machine's own name) or a variant of it.
pub fn select_variant(m: Machine, variant: Option<&str>, path: &Path) -> Result<Machine, CliError> {
    match variant {
        None => Ok(m),
        Some(v) if v == m.name => Ok(m),
        Some(v) => m.variant(v).ok_or_else(|| {
            let mut names = vec![m.name.clone()];
            names.extend(m.variants.iter().map(|x| x.name.clone()));
            CliError::usage(format!(
                "{} has no variant `{v}`; available: {}",
                path.display(),
                names.join(", ")
            ))
        }),
    }
}

/// Name, revolute?, role of every coordinate of a model.
pub fn coordinates(m: &dyn Model) -> Vec<crate::Coordinate<'_>> {
    (0..m.dof()).filter_map(|i| m.coordinate(i)).collect()
}

/// One-letter role code used in tables: a, p, s.
pub fn role_letter(r: Role) -> char {
    match r {
        Role::Actuated => 'a',
        Role::Passive => 'p',
        Role::SpringDamper => 's',
    }
}

/// Parses a per-coordinate value list given to `flag` (e.g. `--q`):
/// either `n` comma-separated numbers, or `name=value` pairs (unnamed
/// coordinates are 0). With `deg`, values of revolute coordinates are taken
/// in degrees (deg, deg/s, deg/s²) and converted to radians.
pub fn parse_values(
    flag: &str,
    text: &str,
    coords: &[crate::Coordinate<'_>],
    deg: bool,
) -> Result<Vec<f64>, CliError> {
    let n = coords.len();
    let names = || coords.iter().map(|c| c.name).collect::<Vec<_>>().join(", ");
    let number = |tok: &str, what: &str| -> Result<f64, CliError> {
        let t = tok.trim();
        let v: f64 = t.parse().map_err(|_| {
            CliError::usage(format!(
                "{flag}: `{t}` ({what}) is not a number\n  help: write plain decimal numbers such \
                 as 0.25, -1e-3"
            ))
        })?;
        if !v.is_finite() {
            return Err(CliError::usage(format!(
                "{flag}: `{t}` ({what}) is not a finite number"
            )));
        }
        Ok(v)
    };
    let tokens: Vec<&str> = text.split(',').map(str::trim).collect();
    let named = tokens.iter().filter(|t| t.contains('=')).count();
    let mut out = vec![0.0; n];
    if named == 0 {
        if tokens.len() != n {
            return Err(CliError::usage(format!(
                "{flag} has {} value{}, the model has {n} coordinates ({})\n  help: give {n} \
                 comma-separated values in this order, or name=value pairs",
                tokens.len(),
                if tokens.len() == 1 { "" } else { "s" },
                names()
            )));
        }
        for (i, t) in tokens.iter().enumerate() {
            out[i] = number(t, &format!("value {} for `{}`", i + 1, coords[i].name))?;
        }
    } else if named == tokens.len() {
        let mut seen = vec![false; n];
        for t in &tokens {
            let (name, value) = t.split_once('=').unwrap_or((t, ""));
            let name = name.trim();
            let i = coords.iter().position(|c| c.name == name).ok_or_else(|| {
                CliError::usage(format!(
                    "{flag}: unknown coordinate `{name}`; the coordinates are: {}",
                    names()
                ))
            })?;
            if seen[i] {
                return Err(CliError::usage(format!(
                    "{flag}: coordinate `{name}` is given twice"
                )));
            }
            seen[i] = true;
            out[i] = number(value, &format!("value for `{name}`"))?;
        }
    } else {
        return Err(CliError::usage(format!(
            "{flag} mixes plain values and name=value pairs in `{text}`\n  help: use one form, \
             e.g. `{flag} 0.1,0,0` or `{flag} {}=0.1`",
            coords.first().map_or("name", |c| c.name)
        )));
    }
    if deg {
        for (v, c) in out.iter_mut().zip(coords) {
            if c.joint == crate::JointType::Revolute {
                *v = v.to_radians();
            }
        }
    }
    Ok(out)
}

/// Prints to stdout. A closed pipe (`sylva models | head`) ends the output
/// quietly; other write errors are failures.
pub fn print(text: &str) -> CliResult {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(CliError::failure(format!(
            "cannot write to standard output: {e}"
        ))),
    }
}

/// Writes `content` to `path` atomically (temp file in the same folder +
/// rename), or to stdout when `path` is `-`.
pub fn write_output(path: &Path, content: &str) -> CliResult {
    if path.as_os_str() == "-" {
        return print(content);
    }
    write_atomic(path, content)
        .map_err(|e| CliError::failure(format!("cannot write {}: {e}", path.display())))
}

/// Writes a file atomically: a reader sees the old or the new content, never
/// a partial file.
pub fn write_atomic(path: &Path, content: &str) -> std::io::Result<()> {
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(std::io::ErrorKind::InvalidInput, "the path names no file")
    })?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let tmp = dir.join(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(content.as_bytes())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// How recordings are read: shared by `validate` and `diagnose`.
#[derive(Debug, Clone, clap::Args)]
pub struct LoadArgs {
    /// Units of revolute position columns: auto (degrees detected), rad, deg.
    #[arg(long, default_value = "auto", value_parser = ["auto", "rad", "deg"])]
    pub angles: String,
    /// Longest gap of missing samples filled by interpolation.
    #[arg(long, default_value_t = 10)]
    pub max_gap: usize,
    /// Gains of torque columns to divide out, `COORD=GAIN,…` (a column that
    /// reads 1.05× the generalized force: `boom=1.05`; what `sylva diagnose`
    /// reports as `tau_gain`).
    #[arg(long, value_name = "COORD=GAIN,...")]
    pub tau_gain: Option<String>,
    /// Delay of the torque columns against the angles, s: they are read
    /// this much later (`tau_delay` of `sylva diagnose`). A number for
    /// every column, or `COORD=SECONDS,…` for single columns (logged
    /// through their own paths); repeat the flag to give both.
    #[arg(
        long,
        allow_hyphen_values = true,
        value_name = "SECONDS|COORD=SECONDS,..."
    )]
    pub tau_delay: Vec<String>,
    /// Time constant of a first-order lag of the torque columns, s (a
    /// sensor filter; `tau_lag` of `sylva diagnose`): undone on loading. A
    /// number for every column, or `COORD=SECONDS,…` for single columns;
    /// repeat the flag to give both.
    #[arg(long, value_name = "SECONDS|COORD=SECONDS,...")]
    pub tau_lag: Vec<String>,
    /// Delay of angle (position) columns against the torques, `COORD=SECONDS,…`:
    /// the column (and its measured qd/qdd) is read this much later (a
    /// sensor on its own node; `angle_delay` of `sylva diagnose`).
    #[arg(long, value_name = "COORD=SECONDS,...", allow_hyphen_values = true)]
    pub angle_delay: Option<String>,
    /// The samples were taken this many times faster than their time
    /// stamps say (a logger's clock off; `time_scale` of `sylva
    /// diagnose`): the stamps are divided by it, before `--from`/`--to`.
    #[arg(long, default_value_t = 1.0, value_name = "FACTOR")]
    pub time_scale: f64,
    /// Compliance of drives whose angle column reads the drive side,
    /// `COORD=RAD_PER_NM,…`: the link angle is taken as q − compliance · τ
    /// (what `sylva diagnose` reports as `drive_compliance`).
    #[arg(long, value_name = "COORD=COMPLIANCE,...")]
    pub joint_compliance: Option<String>,
    /// Gain of angle (position) columns, `COORD=GAIN,…`: the column reads
    /// gain × q and is divided by it (what `sylva diagnose` reports as
    /// `angle_gain`).
    #[arg(long, value_name = "COORD=GAIN,...")]
    pub angle_gain: Option<String>,
    /// Change of torque-column gains along the stroke, `COORD=SLOPE,…` per
    /// rad (per m): the column reads (gain + slope·q) × the generalized
    /// force, gain from `--tau-gain` (else 1), and is divided by it (what
    /// `sylva diagnose` reports as `tau_gain_slope`).
    #[arg(long, value_name = "COORD=SLOPE,...", allow_hyphen_values = true)]
    pub tau_gain_slope: Option<String>,
    /// Drift of torque columns, `COORD=RATE,…` per second: the column
    /// reads τ + rate·(t − t_mid), t_mid the record's middle, and the drift
    /// is subtracted (what `sylva
    /// diagnose` reports as `tau_drift`).
    #[arg(long, value_name = "COORD=RATE,...", allow_hyphen_values = true)]
    pub tau_drift: Option<String>,
    /// Cross-talk between torque columns, `TO:FROM=SHARE,…`: the column of
    /// TO reads its force plus SHARE × FROM's, and SHARE × the FROM column
    /// is subtracted (what `sylva diagnose` reports as `tau_crosstalk`).
    #[arg(long, value_name = "TO:FROM=SHARE,...", allow_hyphen_values = true)]
    pub tau_crosstalk: Option<String>,
    /// Use only the rows from this time on, s (a part of the record: the
    /// machine changed during it).
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub from: Option<f64>,
    /// Use only the rows up to this time, s.
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub to: Option<f64>,
}

/// A flag's `NAME=NUMBER,…` list, each number passing `ok`; the error
/// names the flag, the item and what was `expected`.
fn named_values(
    flag: &str,
    list: Option<&str>,
    expected: &str,
    ok: impl Fn(f64) -> bool,
) -> Result<Vec<(String, f64)>, CliError> {
    let mut out = Vec::new();
    for item in list.into_iter().flat_map(|s| s.split(',')) {
        let item = item.trim();
        if item.is_empty() {
            continue;
        }
        let parsed = item
            .split_once('=')
            .and_then(|(k, v)| Some((k.trim(), v.trim().parse::<f64>().ok()?)));
        match parsed {
            Some((k, v)) if !k.is_empty() && v.is_finite() && ok(v) => out.push((k.to_string(), v)),
            _ => {
                return Err(CliError::usage(format!(
                    "{flag} `{item}`: expected {expected}"
                )));
            }
        }
    }
    Ok(out)
}

/// A timing flag given as a number (every torque column; several add up)
/// or as `COORD=SECONDS,…` (single columns), each value passing `ok`.
fn timing(
    flag: &str,
    given: &[String],
    expected: &str,
    ok: impl Fn(f64) -> bool + Copy,
) -> Result<(f64, Vec<(String, f64)>), CliError> {
    let (mut all, mut channels) = (0.0, Vec::new());
    for g in given {
        if g.contains('=') {
            channels.extend(named_values(flag, Some(g), expected, ok)?);
            continue;
        }
        match g.trim().parse::<f64>() {
            Ok(v) if v.is_finite() && ok(v) => all += v,
            _ => {
                return Err(CliError::usage(format!(
                    "{flag} `{g}`: expected {expected}"
                )));
            }
        }
    }
    Ok((all, channels))
}

impl LoadArgs {
    /// The loader options these flags ask for.
    pub fn options(&self) -> Result<crate::data::LoadOptions, CliError> {
        use crate::data::{AngleUnits, LoadOptions};
        let tau_gain = named_values(
            "--tau-gain",
            self.tau_gain.as_deref(),
            "COORD=GAIN with a positive number, e.g. boom=1.05",
            |v| v > 0.0,
        )?;
        let tau_gain_slope = named_values(
            "--tau-gain-slope",
            self.tau_gain_slope.as_deref(),
            "COORD=SLOPE with a number per rad (per m), e.g. boom=0.12",
            |_| true,
        )?;
        let joint_compliance = named_values(
            "--joint-compliance",
            self.joint_compliance.as_deref(),
            "COORD=COMPLIANCE with a number ≥ 0 in rad per N·m, e.g. swing=3.7e-8",
            |v| v >= 0.0,
        )?;
        let tau_drift = named_values(
            "--tau-drift",
            self.tau_drift.as_deref(),
            "COORD=RATE with a number per second, e.g. boom=-185",
            |_| true,
        )?;
        let angle_gain = named_values(
            "--angle-gain",
            self.angle_gain.as_deref(),
            "COORD=GAIN with a positive number, e.g. boom=1.02",
            |v| v > 0.0,
        )?;
        let tau_crosstalk = named_values(
            "--tau-crosstalk",
            self.tau_crosstalk.as_deref(),
            "TO:FROM=SHARE with two channel names and a number, e.g. boom:stick=0.04",
            |_| true,
        )?
        .into_iter()
        .map(|(pair, c)| match pair.split_once(':') {
            Some((to, from)) if !to.trim().is_empty() && !from.trim().is_empty() => {
                Ok((to.trim().to_string(), from.trim().to_string(), c))
            }
            _ => Err(CliError::usage(format!(
                "--tau-crosstalk `{pair}={c}`: expected TO:FROM=SHARE, e.g. boom:stick=0.04"
            ))),
        })
        .collect::<Result<Vec<_>, _>>()?;
        let (tau_delay, tau_delay_channels) = timing(
            "--tau-delay",
            &self.tau_delay,
            "a number of seconds, or COORD=SECONDS, e.g. 0.004 or boom=0.01",
            |_| true,
        )?;
        let (tau_lag, tau_lag_channels) = timing(
            "--tau-lag",
            &self.tau_lag,
            "a time constant in seconds ≥ 0, or COORD=SECONDS, e.g. 0.004 or boom=0.01",
            |v| v >= 0.0,
        )?;
        let angle_delay = named_values(
            "--angle-delay",
            self.angle_delay.as_deref(),
            "COORD=SECONDS with a number of seconds, e.g. head=0.008",
            |_| true,
        )?;
        if !(self.time_scale.is_finite() && self.time_scale > 0.5 && self.time_scale < 2.0) {
            return Err(CliError::usage(
                "--time-scale: expected the clock's rate over the stamps', a factor between 0.5 and 2",
            ));
        }
        Ok(LoadOptions {
            max_gap: self.max_gap,
            angle_units: match self.angles.as_str() {
                "rad" => AngleUnits::Radians,
                "deg" => AngleUnits::Degrees,
                _ => AngleUnits::Auto,
            },
            tau_gain,
            tau_gain_slope,
            tau_delay,
            tau_lag,
            tau_delay_channels,
            tau_lag_channels,
            angle_delay,
            time_scale: self.time_scale,
            joint_compliance,
            angle_gain,
            tau_drift,
            tau_crosstalk,
            from: self.from,
            to: self.to,
            ..LoadOptions::default()
        })
    }
}

/// A progress bar on stderr when it is a terminal (hidden otherwise, so
/// that logs and pipes stay clean): `len` steps, `template` in indicatif's
/// syntax, e.g. `"{spinner} sweeping [{bar:40}] {pos}/{len} runs"`.
pub fn progress_bar(len: u64, template: &str) -> indicatif::ProgressBar {
    use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
    use std::io::IsTerminal;
    let bar = if std::io::stderr().is_terminal() {
        ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(template)
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}
