//! `sylva history MODEL`: residual RMS per coordinate over validate runs.

use super::common::{CliError, CliResult, ModelSpec, load_model, print};
use crate::validate::history::{default_path, plot, read, table};
use std::path::PathBuf;

/// Show how the validation error evolved over the runs of `sylva validate`.
///
/// Prints the RMS residual per coordinate for the last runs with the change
/// since the first, and writes DIR/history.svg (RMS / noise floor per run).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Built-in model name or machine TOML path.
    pub model: String,
    /// Variant of the TOML.
    #[arg(long)]
    pub variant: Option<String>,
    /// History file (default: <model>.history.jsonl next to the TOML, or
    /// sylva-history/<model>.jsonl for built-in models).
    #[arg(long)]
    pub history: Option<PathBuf>,
    /// Output folder for history.svg.
    #[arg(long, short, default_value = "out/history")]
    pub out: PathBuf,
}

/// `sylva history`.
pub fn run(a: Args) -> CliResult {
    let path = match &a.history {
        Some(p) => p.clone(),
        None => {
            let loaded = load_model(&a.model, a.variant.as_deref())?;
            let name = loaded.model().name().to_string();
            let file = match ModelSpec::parse(&a.model) {
                ModelSpec::File(p) => Some(p),
                ModelSpec::Builtin(_) => None,
            };
            default_path(&name, file.as_deref())
        }
    };
    let entries = read(&path).map_err(CliError::failure)?;
    let mut text = table(&entries);
    if !entries.is_empty() {
        let svg = a.out.join("history.svg");
        plot(&entries, &svg).map_err(CliError::failure)?;
        text.push_str(&format!("wrote {}\n", svg.display()));
    }
    print(&text)
}
