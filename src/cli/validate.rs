//! `sylva validate MODEL DATA.csv`: the model against a recording.

use super::common::{CliError, CliResult, LoadArgs, ModelSpec, load_model, print};
use crate::data::load_csv;
use crate::validate::history::{HistoryEntry, append, default_path};
use crate::validate::{ValidateOptions, validate_with, write_outputs};
use std::path::PathBuf;

/// Compare a model with measurements.
///
/// Per coordinate: the inverse-dynamics residual τ_meas − τ_model(q, q̇, q̈)
/// (passive and spring–damper coordinates have τ_meas = 0), its RMS, the noise
/// floor estimated from the data, the normalised fit, a Ljung–Box whiteness
/// test and the error of a windowed simulation. Prints a table, writes
/// DIR/validation.json and SVG plots, and appends the RMS values to the
/// model's history (see `sylva history`). The data format is in
/// docs/data-format.md.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Built-in model name or machine TOML path.
    pub model: String,
    /// Recorded data (CSV: t, q.<coord>, optional qd./qdd./tau.<coord>).
    pub data: PathBuf,
    /// Variant of the TOML to use.
    #[arg(long)]
    pub variant: Option<String>,
    /// Output folder for validation.json and the plots.
    #[arg(long, short, default_value = "out/validate")]
    pub out: PathBuf,
    /// History file to append to (default: <model>.history.jsonl next to the
    /// TOML, or sylva-history/<model>.jsonl for built-in models).
    #[arg(long)]
    pub history: Option<PathBuf>,
    /// Do not append to the history.
    #[arg(long)]
    pub no_history: bool,
    /// How the recording is read.
    #[command(flatten)]
    pub load: LoadArgs,
    /// Simulation window, s (0: no simulation unless a coordinate is unmeasured).
    #[arg(long, default_value_t = 2.0)]
    pub sim_window: f64,
    /// Print validation.json to stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `sylva validate`.
pub fn run(a: Args) -> CliResult {
    if !(a.sim_window >= 0.0 && a.sim_window.is_finite()) {
        return Err(CliError::usage(format!(
            "--sim-window {}: must be a number of seconds ≥ 0 (0 disables the simulation)",
            a.sim_window
        )));
    }
    let loaded = load_model(&a.model, a.variant.as_deref())?;
    let model = loaded.model();
    let toml_path = match ModelSpec::parse(&a.model) {
        ModelSpec::File(p) => Some(p),
        ModelSpec::Builtin(_) => None,
    };
    let opts = a.load.options()?;
    let spinner = indicatif::ProgressBar::new_spinner();
    spinner.set_message(format!("loading {}", a.data.display()));
    spinner.enable_steady_tick(std::time::Duration::from_millis(120));
    let data = load_csv(&a.data, model, &opts).map_err(CliError::failure);
    let data = match data {
        Ok(d) => d,
        Err(e) => {
            spinner.finish_and_clear();
            return Err(e);
        }
    };
    spinner.set_message(format!(
        "inverse dynamics and simulation over {} samples",
        data.len()
    ));
    let v = validate_with(
        model,
        &data,
        &ValidateOptions {
            sim_window: a.sim_window,
            ..Default::default()
        },
    );
    spinner.set_message("writing plots");
    let written = write_outputs(&v, &a.out).map_err(CliError::failure);
    spinner.finish_and_clear();
    let written = written?;
    if a.json {
        print(&serde_json::to_string_pretty(&v).map_err(CliError::failure)?)?;
        print("\n")?;
    } else {
        let mut text = String::new();
        for n in v.data_notes.iter().chain(&v.notes) {
            text.push_str(&format!("note: {n}\n"));
        }
        text.push_str(&v.table());
        text.push_str(&format!(
            "wrote {} file(s) to {}\n",
            written.len(),
            a.out.display()
        ));
        print(&text)?;
    }
    if !a.no_history {
        let path = a
            .history
            .clone()
            .unwrap_or_else(|| default_path(&v.model, toml_path.as_deref()));
        append(
            &path,
            &HistoryEntry::from_validation(&v, toml_path.as_deref()),
        )
        .map_err(CliError::failure)?;
        if !a.json {
            print(&format!(
                "history: appended to {} (see `sylva history`)\n",
                path.display()
            ))?;
        }
    }
    Ok(())
}
