//! Command-line interface (`sylva …`). See `docs/cli.md`.
//!
//! Adding a command is a 2-line edit here: write `src/cli/<name>.rs` with a
//! `pub struct Args` (`#[derive(clap::Args)]`, its doc comment is the help
//! text) and `pub fn run(args: Args) -> CliResult`; then add one `mod <name>;`
//! line below and one variant + one dispatch arm in [`Cli`]. Return
//! [`CliError::usage`] for bad flags/values (exit code 2); `?` on any other
//! error is a failure (exit code 1). Shared helpers (MODEL argument, value
//! lists, atomic output) are in `common`.

mod common;
// One line per command:
mod apply;
mod demo;
mod diagnose;
mod estimate;
mod eval;
mod excite;
mod export;
mod generate;
mod history;
mod models;
mod record;
mod simulate;
mod sweep;
mod validate;
mod valve_size;
mod workspace;

pub use common::{CliError, CliResult};

use clap::Parser;
use std::io::Write;
use std::process::ExitCode;

/// sylva: generated dynamics for articulated machines described in TOML.
///
/// Equations of motion M(q) q̈ + V(q, q̇) + G(q) + F(q, q̇) = τ; SI units
/// throughout (rad, m, N·m, N).
#[derive(Debug, Parser)]
#[command(name = "sylva", version)]
pub enum Cli {
    // One variant per command:
    /// List the built-in models: coordinates, roles, operation counts.
    Models(models::Args),
    /// Evaluate M, V, G, F and inverse or forward dynamics at one state.
    Eval(eval::Args),
    /// Find the physical effect missing from a model, from recorded data.
    Diagnose(diagnose::Args),
    /// Write the effects of a diagnose report into the model TOML (backup kept).
    Apply(apply::Args),
    /// Write the generated Rust module of a machine TOML (what build.rs writes).
    Generate(generate::Args),
    /// Export a model to another format (URDF).
    #[command(subcommand)]
    Export(export::Format),
    /// Estimate parameters from the paper's experiments (pendulum, load-deflection, drop test).
    #[command(subcommand)]
    Estimate(estimate::Experiment),
    /// Compare a model with measurements: residuals, noise floor, whiteness, simulation error.
    Validate(validate::Args),
    /// Size the valves along end-point trajectories (inverse dynamics, Eq. 24–35, Fig. 7).
    ValveSize(valve_size::Args),
    /// Reachable workspace in the vertical plane of the arm (Fig. 2), with edited link lengths.
    Workspace(workspace::Args),
    /// Residual RMS per coordinate over the runs of `sylva validate`.
    History(history::Args),
    /// Simulate a model under a scenario file: trajectory CSV, Fig. 9/10 SVGs, summary.
    Simulate(simulate::Args),
    /// Run a scenario for many values of its keys at once (SIMD groups, all cores): CSV + plots.
    Sweep(sweep::Args),
    /// Simulate a scenario and write the recording as a data CSV, with sensor noise.
    Record(record::Args),
    /// Design an identification trajectory (Fourier series) and write it as a scenario.
    Excite(excite::Args),
    /// Run the paper's Table II simulation on feric8 and compare with the paper.
    Demo(demo::Args),
}

impl Cli {
    /// Runs the parsed command.
    pub fn run(self) -> CliResult {
        match self {
            // One arm per command:
            Cli::Models(a) => models::run(a),
            Cli::Eval(a) => eval::run(a),
            Cli::Diagnose(a) => diagnose::run(a),
            Cli::Apply(a) => apply::run(a),
            Cli::Generate(a) => generate::run(a),
            Cli::Export(a) => export::run(a),
            Cli::Estimate(a) => estimate::run(a),
            Cli::Validate(a) => validate::run(a),
            Cli::ValveSize(a) => valve_size::run(a),
            Cli::Workspace(a) => workspace::run(a),
            Cli::History(a) => history::run(a),
            Cli::Simulate(a) => simulate::run(a),
            Cli::Sweep(a) => sweep::run(a),
            Cli::Record(a) => record::run(a),
            Cli::Excite(a) => excite::run(a),
            Cli::Demo(a) => demo::run(a),
        }
    }
}

/// Entry point of the `sylva` binary: exit code 0 on success, 2 for usage
/// errors, 1 for failures.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // help and --version print to stdout and exit 0
            let _ = e.print();
            return ExitCode::from(e.exit_code().clamp(0, 255) as u8);
        }
    };
    match cli.run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {:#}", e.error);
            ExitCode::from(e.code)
        }
    }
}
