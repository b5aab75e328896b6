//! `sylva valve-size`: size the proportional valves of an arm by inverse
//! dynamics along end-point trajectories (paper section 5, Fig. 7).

use super::common::{CliError, CliResult, load_machine, print};
use crate::valve::{self, Task, report};
use std::fmt::Write as _;
use std::path::PathBuf;

/// Checks valves along end-point trajectories: inverse kinematics, 3-DOF
/// inverse dynamics, flows and pressure drops (Eq. 24–35); writes a Fig. 7
/// plot per valve, power plots, timeseries.csv and summary.json, and prints
/// PASS/FAIL per valve with the margin and the minimum valve coefficient.
#[derive(Debug, clap::Args)]
#[command(after_help = "The task format is documented in docs/valve-sizing.md; \
    tasks/feric-slope20.toml is the paper's 20 deg roll case.\n\nExample:\n  \
    sylva valve-size feric3 tasks/feric-slope20.toml --out out/valves")]
pub struct Args {
    /// Built-in model name or path of a machine TOML. Coordinates other than
    /// the three actuated joints of the task are locked at 0.
    model: String,
    /// Task TOML (trajectories, cylinders, motor, supply, valves).
    task: PathBuf,
    /// Output directory (created if needed).
    #[arg(long, default_value = "out/valve-size")]
    out: PathBuf,
    /// Variant of the TOML file.
    #[arg(long)]
    variant: Option<String>,
}

/// Runs `sylva valve-size`.
pub fn run(args: Args) -> CliResult {
    let (machine, _) = load_machine(&args.model, args.variant.as_deref())?;
    let task = Task::from_file(&args.task)?;
    let setup = task.resolve(&machine)?;
    let total: usize = setup
        .cases
        .iter()
        .map(|c| {
            valve::trajectory::Path::new(&c.waypoints)
                .sample(c.step)
                .len()
        })
        .sum();
    let bar = super::common::progress_bar(
        total as u64,
        "{spinner} inverse dynamics [{bar:40}] {pos}/{len} samples",
    );
    let results = valve::run(&setup, &mut |k, _| bar.set_position(k as u64));
    bar.finish_and_clear();
    let results = results?;
    let summary = report::summarize(&setup, &results);
    let files = report::render_outputs(&setup, &results, &summary).map_err(CliError::failure)?;
    let written = report::write_files(&args.out, &files)
        .map_err(|e| CliError::failure(format!("cannot write into {}: {e}", args.out.display())))?;
    let mut text = report::report_text(&setup, &summary);
    let _ = writeln!(text, "wrote:");
    for p in written {
        let _ = writeln!(text, "  {}", p.display());
    }
    print(&text)
}
