//! `sylva diagnose MODEL DATA.csv`: where the model fails, which catalog
//! effect is missing, the TOML to add; `--apply` writes it.

use super::common::{CliError, CliResult, LoadArgs, ModelSpec, load_machine, write_atomic};
use crate::diagnose::{DiagnoseOptions, Report, diagnose, print_table, write_html};
use crate::plot::{Chart, Series, render};
use std::path::{Path, PathBuf};
use sylva_codegen::{Dynamics, Machine};

/// Find the missing physical effect behind a model–data mismatch.
///
/// Forms the inverse-dynamics residual on every coordinate with a known
/// generalized force, tries every catalog effect (friction, armature,
/// offsets, payloads and mass errors, terrain slope, base stiffness,
/// damping and offset, passive-joint damping, sensor offsets, and the
/// recording's own torque gain and delay), keeps what survives
/// blocked cross-validation and a Newey–West significance test, and reports
/// the rest as unexplained.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Built-in model name or machine TOML path.
    pub model: String,
    /// Recorded data (CSV, see docs/data-format.md).
    pub data: PathBuf,
    /// Variant of the TOML to use.
    #[arg(long)]
    pub variant: Option<String>,
    /// Output folder for report.json, report.html and plots.
    #[arg(long, short, default_value = "out/diagnose")]
    pub out: PathBuf,
    /// Write the accepted effects into the model TOML (a backup is kept).
    #[arg(long)]
    pub apply: bool,
    /// Print report.json to stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// How the recording is read.
    #[command(flatten)]
    pub load: LoadArgs,
}

/// Runs the diagnosis end to end; returns the report and the nominal machine.
pub fn run_diagnosis(
    machine: &Machine,
    data_path: &Path,
    load: &crate::data::LoadOptions,
) -> Result<Report, CliError> {
    let model = crate::InterpretedModel::from_machine(machine.clone());
    let data = crate::data::load_csv(data_path, &model, load).map_err(CliError::failure)?;
    Ok(diagnose(machine, &data, &DiagnoseOptions::default()))
}

/// `sylva diagnose`.
pub fn run(a: Args) -> CliResult {
    let (machine, source) = load_machine(&a.model, a.variant.as_deref())?;
    let toml_path = match ModelSpec::parse(&a.model) {
        ModelSpec::File(p) => Some(p),
        ModelSpec::Builtin(_) => None,
    };
    if a.apply && toml_path.is_none() {
        return Err(CliError::usage(format!(
            "--apply needs the model as a TOML path, not the built-in name `{}`\n  help: copy {source} \
             and pass its path (with --variant if needed)",
            a.model
        )));
    }
    let load = a.load.options()?;
    let mut report = run_diagnosis(&machine, &a.data, &load)?;
    if let Some(p) = &toml_path {
        // where the report came from, for `sylva apply`
        let abs = std::fs::canonicalize(p).unwrap_or_else(|_| p.clone());
        report.model_file = Some(abs.display().to_string());
        report.variant = a.variant.clone();
        report.model_fingerprint = std::fs::read_to_string(p)
            .ok()
            .map(|t| crate::diagnose::model_fingerprint(&t));
    }
    let json = serde_json::to_string_pretty(&report).map_err(CliError::failure)?;
    std::fs::create_dir_all(&a.out)
        .map_err(|e| CliError::failure(format!("cannot create {}: {e}", a.out.display())))?;
    write_atomic(&a.out.join("report.json"), &json)
        .map_err(|e| CliError::failure(format!("cannot write report.json: {e}")))?;
    let plots = residual_plots(&machine, &a.data, &load, &report)?;
    write_atomic(&a.out.join("report.html"), &write_html(&report, &plots))
        .map_err(|e| CliError::failure(format!("cannot write report.html: {e}")))?;
    if a.json {
        println!("{json}");
    } else {
        print_table(&report);
        println!("\nwrote {}/report.json and report.html", a.out.display());
    }
    if a.apply
        && let Some(path) = toml_path
    {
        apply_report(&path, &machine, &report)?;
    }
    Ok(())
}

/// Writes the report's effects into the TOML at `path` (the shared code of
/// `sylva apply`): backup first, the new text checked to parse, then an
/// atomic replace.
pub fn apply_report(path: &Path, machine: &Machine, report: &Report) -> CliResult {
    if report.effects.is_empty() {
        println!("nothing to apply: no effect was accepted");
        return Ok(());
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::failure(format!("cannot read {}: {e}", path.display())))?;
    let all: Vec<usize> = (0..report.effects.len()).collect();
    let edit = crate::diagnose::apply_report_to_text(
        &text,
        &path.display().to_string(),
        machine,
        report,
        &all,
    )
    .map_err(CliError::failure)?;
    for (id, what) in &edit.data_side {
        println!("{id}: {what}");
    }
    if edit.applied.is_empty() && edit.already.is_empty() {
        println!(
            "nothing to write into {}: only effects of the recording",
            path.display()
        );
        return Ok(());
    }
    if edit.applied.is_empty() {
        println!(
            "nothing to apply: {} already applied to {}",
            edit.already.join(", "),
            path.display()
        );
        return Ok(());
    }
    let backup = crate::diagnose::write_with_backup(path, &edit.text).map_err(CliError::failure)?;
    println!(
        "applied {} effect(s) to {} (backup: {}); run `cargo build` to regenerate, then `sylva validate`",
        edit.applied.len(),
        path.display(),
        backup.display()
    );
    Ok(())
}

fn residual_plots(
    machine: &Machine,
    data_path: &Path,
    load: &crate::data::LoadOptions,
    report: &Report,
) -> Result<Vec<(String, String)>, CliError> {
    let model = crate::InterpretedModel::from_machine(machine.clone());
    let data = crate::data::load_csv(data_path, &model, load).map_err(CliError::failure)?;
    let before = crate::diagnose::residuals(&Dynamics::new(machine.clone()), &data);
    let mut fitted = machine.clone();
    for e in &report.effects {
        crate::diagnose::apply_to_machine(&mut fitted, e.estimate());
    }
    let estimates: Vec<_> = report
        .effects
        .iter()
        .map(|e| e.estimate().clone())
        .collect();
    let corrected = crate::diagnose::undo_recording_effects(machine, &data, &estimates);
    let after =
        crate::diagnose::residuals(&Dynamics::new(fitted), corrected.as_ref().unwrap_or(&data));
    let mut plots = Vec::new();
    for (c, s) in report.coordinates.iter().enumerate() {
        if !s.used {
            continue;
        }
        let b: Vec<f64> = before.iter().map(|v| v[c]).collect();
        let a: Vec<f64> = after.iter().map(|v| v[c]).collect();
        let title = format!("residual on {}", s.name);
        let chart = Chart {
            title: &title,
            x_label: "time (s)",
            y_label: "τ measured − τ model (N·m or N)",
            series: vec![
                Series {
                    label: "nominal model",
                    x: &data.t,
                    y: &b,
                },
                Series {
                    label: "with accepted effects",
                    x: &data.t,
                    y: &a,
                },
            ],
            band: Some(2.0 * s.noise_floor),
            size: (900, 300),
        };
        plots.push((title.clone(), render(&chart).map_err(CliError::failure)?));
    }
    Ok(plots)
}
