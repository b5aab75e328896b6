//! `sylva estimate <experiment>`: model parameters from the paper's
//! experiments (section 4), with uncertainties; optionally written into a
//! model TOML. See `docs/estimate.md`.

use std::path::{Path, PathBuf};

use super::common::{CliError, CliResult};
use crate::estimate::apply::{self, Axis, TyreSelection, TyreValue};
use crate::estimate::drop_test::{self, AccelUnit, Decrement};
use crate::estimate::load_deflection::{self, DeflectionUnit, Linearity, LoadUnit};
use crate::estimate::pendulum::{self, PendulumInput};
use crate::estimate::{
    G0, Measured, format_with_uncertainty, read_columns, round_with_uncertainty,
};

/// The experiments (one subcommand each).
#[derive(Debug, clap::Subcommand)]
pub enum Experiment {
    /// Moment of inertia of a link from a pendulum test (Eq. 20–22).
    Pendulum(PendulumArgs),
    /// Tyre stiffness from a load–deflection test (least squares, linear-range check).
    LoadDeflection(LoadDeflectionArgs),
    /// Tyre damping ratio from a drop test (logarithmic decrement, Eq. 23).
    DropTest(DropTestArgs),
}

/// Where to write the result (shared by the experiments).
#[derive(Debug, clap::Args)]
struct Target {
    /// Model TOML to show the change in (and to edit with --apply).
    #[arg(long, value_name = "FILE.toml")]
    model: Option<PathBuf>,
    /// Write the value into --model (backup FILE.toml.bak, comments kept,
    /// atomic replace; refused if the edited model would not load).
    #[arg(long, requires = "model")]
    apply: bool,
}

/// Arguments of `sylva estimate pendulum`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "I0 = m g l T²/(4π²) about the pivot, Ic = I0 − m l² about the COM. Errors are \
    standard (1σ) uncertainties; intervals are 95 %. See docs/estimate.md.\n\nExample:\n  \
    sylva estimate pendulum --period 2.31,2.29,2.33 --mass 1100 --length 2.3 --length-error 0.01 \\\n    \
    --link boom --model model/feric.toml --apply"
)]
pub struct PendulumArgs {
    /// Measured periods of one full oscillation, s (comma-separated).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "T1,T2,…",
        allow_negative_numbers = true
    )]
    period: Vec<f64>,
    /// CSV file with a column `period` (s), added to --period.
    #[arg(long, value_name = "FILE")]
    period_csv: Option<PathBuf>,
    /// Mass of the link, kg.
    #[arg(long, allow_negative_numbers = true)]
    mass: f64,
    /// Distance pivot → centre of mass, m.
    #[arg(long, allow_negative_numbers = true)]
    length: f64,
    /// Standard uncertainty of the length, m.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    length_error: f64,
    /// Systematic standard uncertainty of the period, s (timer; the spread of
    /// the samples is accounted for separately).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    period_error: f64,
    /// Standard uncertainty of the mass, kg.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    mass_error: f64,
    /// Gravitational acceleration, m/s².
    #[arg(long, default_value_t = G0)]
    g: f64,
    /// Axis of swinging in the link frame (the moment written: ixx, iyy or izz).
    #[arg(long, default_value = "z")]
    axis: Axis,
    /// Link (`[[link]] name`) the inertia belongs to.
    #[arg(long, required_if_eq("apply", "true"))]
    link: Option<String>,
    #[command(flatten)]
    target: Target,
}

/// Which tyres receive a value.
#[derive(Debug, clap::Args)]
struct Tyres {
    /// Tyre(s) to write (`name` of `[[base.tyre]]`, or #1, #2… for unnamed ones; comma-separated).
    #[arg(long, value_delimiter = ',', conflicts_with = "all_tyres")]
    tyre: Vec<String>,
    /// Write every `[[base.tyre]]`.
    #[arg(long)]
    all_tyres: bool,
}

impl Tyres {
    fn selection(&self) -> Option<TyreSelection> {
        if self.all_tyres {
            Some(TyreSelection::All)
        } else if self.tyre.is_empty() {
            None
        } else {
            Some(TyreSelection::Named(self.tyre.clone()))
        }
    }
}

/// Arguments of `sylva estimate load-deflection`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "DATA.csv has a header line with the columns `load` and `deflection` (any order, \
    other columns ignored, `#` comments allowed). The slope is fitted with an intercept; curvature is tested \
    and the longest linear range used. See docs/estimate.md.\n\nExample:\n  \
    sylva estimate load-deflection tyre.csv --load-unit kg --deflection-unit mm \\\n    \
    --model model/feric.toml --all-tyres --apply"
)]
pub struct LoadDeflectionArgs {
    /// CSV file with columns `load` and `deflection`.
    data: PathBuf,
    /// Unit of the load column: kg (kilogram-force) or N.
    #[arg(long, default_value = "kg")]
    load_unit: LoadUnit,
    /// Unit of the deflection column: mm or m.
    #[arg(long, default_value = "mm")]
    deflection_unit: DeflectionUnit,
    #[command(flatten)]
    tyres: Tyres,
    #[command(flatten)]
    target: Target,
}

/// Arguments of `sylva estimate drop-test`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "DATA.csv has a header line with the columns `t` (s, strictly increasing) and \
    `accel` (hub acceleration). The record is integrated twice, detrended, and ζ is found from every pair \
    of successive periods (Eq. 23). See docs/estimate.md.\n\nExample:\n  \
    sylva estimate drop-test drop.csv --mass 1000 --accel-unit g --model model/feric.toml --all-tyres --apply"
)]
pub struct DropTestArgs {
    /// CSV file with columns `t` and `accel`.
    data: PathBuf,
    /// Mass carried by the tyre in the test, kg.
    #[arg(long, allow_negative_numbers = true)]
    mass: f64,
    /// Unit of the accel column: m/s2 or g.
    #[arg(long, default_value = "m/s2")]
    accel_unit: AccelUnit,
    #[command(flatten)]
    tyres: Tyres,
    #[command(flatten)]
    target: Target,
}

/// Runs the command.
pub fn run(experiment: Experiment) -> CliResult {
    match experiment {
        Experiment::Pendulum(a) => run_pendulum(a),
        Experiment::LoadDeflection(a) => run_load_deflection(a),
        Experiment::DropTest(a) => run_drop_test(a),
    }
}

fn fmt(m: &Measured, unit: &str) -> String {
    fmt_scaled(m, 1.0, unit)
}

/// `value unit (u …, 95 %: lo..hi)` with sensible digits.
fn fmt_scaled(m: &Measured, k: f64, unit: &str) -> String {
    let (v, u) = (m.value * k, m.std_uncertainty * k);
    let f = |x: f64| format_with_uncertainty(x, u);
    let with_unit = |s: String| {
        if unit.is_empty() {
            s
        } else {
            format!("{s} {unit}")
        }
    };
    if u > 0.0 {
        let dof = if m.dof.is_finite() {
            format!(", {:.0} dof", m.dof)
        } else {
            String::new()
        };
        format!(
            "{} (u {}, 95 %: {}..{}{dof})",
            with_unit(f(v)),
            format_with_uncertainty(u, u),
            f(m.low * k),
            f(m.high * k)
        )
    } else {
        with_unit(f(v))
    }
}

fn warn_all(warnings: &[String]) {
    for w in warnings {
        eprintln!("warning: {w}");
    }
}

/// Prints the comment line written by an edit and the line after it.
fn print_snippet(text: &str, marker: &str) -> bool {
    let lines: Vec<&str> = text.lines().collect();
    if let Some(i) = lines
        .iter()
        .position(|l| l.trim_start().starts_with(marker))
    {
        println!("    {}", lines[i].trim_start());
        if let Some(next) = lines.get(i + 1) {
            println!("    {}", next.trim_start());
        }
        true
    } else {
        false
    }
}

fn read_model(path: &Path) -> Result<String, CliError> {
    std::fs::read_to_string(path).map_err(|e| {
        CliError::failure(format!(
            "cannot read the model `{}`: {e}\n  help: check the --model path",
            path.display()
        ))
    })
}

/// Shows the changes, and writes them with --apply.
fn finish(path: &Path, text: &str, changes: &[apply::Change], apply_now: bool) -> CliResult {
    for c in changes {
        let old = c.old.as_deref().unwrap_or("(not set)");
        println!("  {}: {old} → {}", c.location, c.new);
    }
    if apply_now {
        let backup = apply::write_model(path, text)?;
        println!(
            "wrote {} (backup of the original: {})",
            path.display(),
            backup.display()
        );
    } else {
        // still check, so that the preview does not promise an invalid file
        if let Err(e) = sylva_codegen::parse_machine(text, &path.display().to_string()) {
            eprintln!("warning: with this value the model would not load:\n{e}");
        }
        println!("(preview; add --apply to write {})", path.display());
    }
    Ok(())
}

fn run_pendulum(a: PendulumArgs) -> CliResult {
    let mut periods = a.period.clone();
    let mut source = String::new();
    if let Some(csv) = &a.period_csv {
        let cols = read_columns(csv, &["period"])?;
        source = format!(" ({} from {})", cols.len(), csv.display());
        periods.extend(&cols.values[0]);
    }
    let input = PendulumInput {
        periods,
        period_error: a.period_error,
        mass: a.mass,
        mass_error: a.mass_error,
        length: a.length,
        length_error: a.length_error,
        g: a.g,
    };
    let est = pendulum::estimate(&input)?;
    let key = a.axis.key();
    println!("Pendulum experiment (Eq. 20–22), axis {key}");
    println!(
        "  periods: n = {}{source}, mean T = {}, sd {} s",
        est.samples,
        fmt(&est.period, "s"),
        format_with_uncertainty(est.period_std, est.period.std_uncertainty)
    );
    println!("  m = {} kg, l = {} m, g = {} m/s²", a.mass, a.length, a.g);
    println!(
        "  about the pivot  I0 = m g l T²/(4π²) = {}",
        fmt(&est.i_pivot, "kg·m²")
    );
    println!(
        "  about the COM    Ic = I0 − m l²      = {}",
        fmt(&est.i_com, "kg·m²")
    );
    println!(
        "  1 % error in T gives {:.2} % in Ic",
        est.period_amplification
    );
    if !est.budget.is_empty() {
        println!("  uncertainty budget (contribution to u(Ic)):");
        for b in &est.budget {
            let dof = if b.dof.is_finite() {
                format!("{:.0} dof", b.dof)
            } else {
                "type B".into()
            };
            println!(
                "    {:<44} u = {:<12} → {:.4} kg·m² ({dof})",
                b.source,
                format!("{:.4} {}", b.std_uncertainty, b.unit),
                (b.sensitivity_com * b.std_uncertainty).abs()
            );
        }
    }
    warn_all(&est.warnings);
    let ic = est.i_com;
    let value = round_with_uncertainty(ic.value, ic.std_uncertainty);
    let note = format!(
        "= {} kg m^2 about the COM (95 %: {}..{}; T = {} s, n = {}, l = {} m, m = {} kg)",
        format_with_uncertainty(ic.value, ic.std_uncertainty),
        format_with_uncertainty(ic.low, ic.std_uncertainty),
        format_with_uncertainty(ic.high, ic.std_uncertainty),
        format_with_uncertainty(est.period.value, est.period.std_uncertainty),
        est.samples,
        a.length,
        a.mass
    );
    let marker = format!("{} pendulum: {key}", apply::MARKER);
    let link = a.link.as_deref();
    let edited = match (&a.target.model, link) {
        (Some(path), Some(link)) => {
            let src = read_model(path)?;
            let file = path.display().to_string();
            Some((
                path,
                apply::edit_link_inertia(&src, &file, link, a.axis, value, &note)?,
            ))
        }
        (Some(_), None) => {
            return Err(CliError::usage(
                "--model needs --link NAME: which link was swung?",
            ));
        }
        _ => None,
    };
    println!(
        "TOML{}:",
        link.map_or(String::new(), |l| format!(" for [[link]] {l}"))
    );
    match &edited {
        Some((_, (text, _))) => {
            print_snippet(text, &marker);
        }
        None => {
            println!("    {marker} {note}");
            println!("    inertia = {{ …, {key} = {value}, … }}");
        }
    }
    if let Some((path, (text, change))) = edited {
        if a.target.apply && ic.value <= 0.0 {
            return Err(CliError::failure(format!(
                "not applied: the moment of inertia about the COM came out as {:.4} kg·m² ≤ 0\n  help: check the \
                 length (pivot → COM) and that the periods are full oscillations",
                ic.value
            )));
        }
        finish(path, &text, std::slice::from_ref(&change), a.target.apply)?;
    }
    Ok(())
}

fn tyre_selection(t: &Tyres, target: &Target) -> Result<Option<TyreSelection>, CliError> {
    let sel = t.selection();
    if target.model.is_some() && sel.is_none() {
        return Err(CliError::usage(
            "--model needs the tyres to set: --tyre NAME[,NAME…] or --all-tyres",
        ));
    }
    if target.model.is_none() && sel.is_some() {
        return Err(CliError::usage("--tyre/--all-tyres need --model FILE.toml"));
    }
    Ok(sel)
}

fn run_load_deflection(a: LoadDeflectionArgs) -> CliResult {
    let sel = tyre_selection(&a.tyres, &a.target)?;
    let cols = read_columns(&a.data, &["load", "deflection"])?;
    let load: Vec<f64> = cols.values[0]
        .iter()
        .map(|v| v * a.load_unit.to_newton())
        .collect();
    let defl: Vec<f64> = cols.values[1]
        .iter()
        .map(|v| v * a.deflection_unit.to_metre())
        .collect();
    let est = load_deflection::estimate(&defl, &load)?;
    let kmm = est.stiffness_kg_per_mm();
    println!(
        "Load-deflection experiment: {} points from {} (load in {}, deflection in {})",
        est.points,
        a.data.display(),
        match a.load_unit {
            LoadUnit::Kg => "kg",
            LoadUnit::Newton => "N",
        },
        match a.deflection_unit {
            DeflectionUnit::Mm => "mm",
            DeflectionUnit::M => "m",
        }
    );
    let curv = est
        .full_test
        .map_or(String::new(), |t| load_deflection::describe(&t));
    match est.linearity {
        Linearity::Linear => println!("  linearity: linear over all points{curv}"),
        Linearity::LinearRangeOnly => println!(
            "  linearity: NOT linear over all points{curv}; linear range {:.3}..{:.3} mm ({} points)",
            est.range.deflection.0 * 1e3,
            est.range.deflection.1 * 1e3,
            est.range.points
        ),
        Linearity::NotLinear => println!("  linearity: NOT linear: no linear range found{curv}"),
        Linearity::Untested => println!("  linearity: not tested (too few points)"),
    }
    println!("  stiffness k = {}", fmt(&kmm, "kg/mm"));
    println!("            k = {}", fmt(&est.stiffness, "N/m"));
    println!(
        "  from {} points, R² = {:.6}, residual sd {:.4} kg, intercept {:.3} kg",
        est.range.points,
        est.fit.r_squared,
        est.fit.residual_std / G0,
        est.fit.intercept / G0
    );
    if est.linearity == Linearity::LinearRangeOnly {
        println!(
            "  (average slope of all points: {})",
            fmt_scaled(&est.full_stiffness, 1.0 / (G0 * 1000.0), "kg/mm")
        );
    }
    warn_all(&est.warnings);
    let v_mm = round_with_uncertainty(kmm.value, kmm.std_uncertainty);
    let v_si = round_with_uncertainty(est.stiffness.value, est.stiffness.std_uncertainty);
    let note = format!(
        "= {} kg/mm = {} N/m (95 %: {}..{} kg/mm; {} points, {})",
        format_with_uncertainty(kmm.value, kmm.std_uncertainty),
        format_with_uncertainty(est.stiffness.value, est.stiffness.std_uncertainty),
        format_with_uncertainty(kmm.low, kmm.std_uncertainty),
        format_with_uncertainty(kmm.high, kmm.std_uncertainty),
        est.range.points,
        a.data.display()
    );
    let value = TyreValue::Stiffness {
        n_per_m: v_si,
        kg_per_mm: v_mm,
    };
    let refuse = (est.linearity == Linearity::NotLinear).then_some(
        "not applied: the load-deflection data is not linear, so no single stiffness describes it\n  \
         help: measure over the range of loads of interest only, or check the data",
    );
    tyre_output(&a.target, sel, value, &note, "load-deflection", refuse)?;
    if a.target.model.is_none() {
        println!("TOML for [[base.tyre]]:");
        println!(
            "    {} load-deflection: stiffness_kg_per_mm {note}",
            apply::MARKER
        );
        println!("    stiffness_kg_per_mm = {v_mm}");
        println!("    # or, in N/m: stiffness = {v_si}");
    }
    Ok(())
}

/// Edits the selected tyres of --model (preview or --apply).
fn tyre_output(
    target: &Target,
    sel: Option<TyreSelection>,
    value: TyreValue,
    note: &str,
    experiment: &str,
    refuse: Option<&str>,
) -> CliResult {
    let (Some(path), Some(sel)) = (&target.model, sel) else {
        return Ok(());
    };
    let src = read_model(path)?;
    let (text, changes) = apply::edit_tyres(&src, &path.display().to_string(), &sel, value, note)?;
    println!("TOML for [[base.tyre]]:");
    print_snippet(&text, &format!("{} {experiment}", apply::MARKER));
    if let (true, Some(why)) = (target.apply, refuse) {
        return Err(CliError::failure(why));
    }
    finish(path, &text, &changes, target.apply)
}

fn print_decrement(d: &Decrement, label: &str) {
    let lo = d.pair_zetas.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = d
        .pair_zetas
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    println!(
        "  {label}: {} extrema ({} peaks), {} period pairs: ζ = {} (spread sd {:.5}, range {:.5}..{:.5})",
        d.extrema.len(),
        d.peaks(),
        d.pair_zetas.len(),
        format_with_uncertainty(d.zeta.value, d.zeta.std_uncertainty),
        d.zeta_spread,
        lo,
        hi
    );
}

fn run_drop_test(a: DropTestArgs) -> CliResult {
    let sel = tyre_selection(&a.tyres, &a.target)?;
    let cols = read_columns(&a.data, &["t", "accel"])?;
    let est = drop_test::estimate_columns(&cols, a.accel_unit, a.mass)?;
    println!(
        "Drop test: {} samples from {} (accel in {}), mass {} kg",
        cols.len(),
        a.data.display(),
        match a.accel_unit {
            AccelUnit::G => "g",
            AccelUnit::MetrePerSecond2 => "m/s²",
        },
        a.mass
    );
    print_decrement(
        &est.displacement,
        "displacement (double integral, drift removed)",
    );
    match &est.acceleration {
        Some(acc) => print_decrement(acc, "cross-check, acceleration peaks"),
        None => println!("  cross-check on the acceleration peaks: not available"),
    }
    println!(
        "  damping ratio ζ = {}  (mean of the displacement pairs, u = standard error)",
        fmt(&est.zeta, "")
    );
    let two_pi = 2.0 * std::f64::consts::PI;
    println!(
        "  damped frequency f_d = {}, natural frequency f_n = {} (ω_n = {} rad/s)",
        fmt_scaled(&est.damped_frequency, 1.0 / two_pi, "Hz"),
        fmt_scaled(&est.natural_frequency, 1.0 / two_pi, "Hz"),
        format_with_uncertainty(
            est.natural_frequency.value,
            est.natural_frequency.std_uncertainty
        )
    );
    println!(
        "  stiffness k = m ω_n² = {} = {}",
        fmt(&est.stiffness, "N/m"),
        fmt_scaled(&est.stiffness, 1.0 / (G0 * 1000.0), "kg/mm")
    );
    println!(
        "  damping coefficient b = 2 ζ √(k m) = {}",
        fmt(&est.damping, "N·s/m")
    );
    warn_all(&est.warnings);
    let z = est.zeta;
    let ratio = round_with_uncertainty(z.value, z.std_uncertainty);
    let coefficient = round_with_uncertainty(est.damping.value, est.damping.std_uncertainty);
    let note = format!(
        "= {} (spread sd {:.4} over {} period pairs; b = {} N s/m for m = {} kg; {})",
        format_with_uncertainty(z.value, z.std_uncertainty),
        est.zeta_spread,
        est.displacement.pair_zetas.len(),
        format_with_uncertainty(est.damping.value, est.damping.std_uncertainty),
        a.mass,
        a.data.display()
    );
    tyre_output(
        &a.target,
        sel,
        TyreValue::Damping { ratio, coefficient },
        &note,
        "drop-test",
        None,
    )?;
    if a.target.model.is_none() {
        println!("TOML for [[base.tyre]]:");
        println!("    {} drop-test: damping_ratio {note}", apply::MARKER);
        println!("    damping_ratio = {ratio}");
        println!("    # or, as a coefficient for this mass: damping = {coefficient}");
    }
    Ok(())
}
