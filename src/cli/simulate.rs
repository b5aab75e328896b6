//! `sylva simulate`: run a scenario on a model, write the trajectory, the
//! paper's figures and a summary.

use super::common::{CliError, CliResult, load_model, print};
use crate::Model;
use crate::sim::analysis::{Summary, summarize};
use crate::sim::modal::{self, Stability};
use crate::sim::{Method, Scenario, Setup, report};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Simulates a model under a scenario file (integrator, initial state,
/// controller, inputs) and writes trajectory.csv, the figures of the paper
/// (fig9_torques.svg, fig10_response.svg) and summary.json.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "The scenario format is documented in docs/simulation.md; \
    scenarios/paper-table2.toml is the paper's Table II.\n\nExample:\n  \
    sylva simulate feric8 scenarios/paper-table2.toml --out out/table2"
)]
pub struct Args {
    /// Built-in model name (generated code) or path of a machine TOML
    /// (interpreted).
    model: String,
    /// Scenario TOML.
    scenario: PathBuf,
    /// Output directory (created if needed).
    #[arg(long, default_value = "out/simulate")]
    out: PathBuf,
    /// Variant of the TOML file to simulate.
    #[arg(long)]
    variant: Option<String>,
}

/// Runs `sylva simulate`.
pub fn run(args: Args) -> CliResult {
    let loaded = load_model(&args.model, args.variant.as_deref())?;
    let scenario = Scenario::from_file(&args.scenario)?;
    let setup = scenario.resolve(loaded.model())?;
    let (_, text) = execute(loaded.model(), &setup, &args.out)?;
    print(&text)
}

/// Step-size check of a scenario: the stability report and a line saying
/// whether the step is safe (`None` for dopri5, which adapts).
pub(crate) fn stability(model: &dyn Model, setup: &Setup) -> Option<Stability> {
    let mut c = setup.controller.clone();
    modal::stability(model, &mut c, 0.0, &setup.q0, &setup.qd0).ok()
}

/// Runs a resolved scenario, writes every file into `out` and returns the
/// summary and the printed report.
pub(crate) fn execute(
    model: &dyn Model,
    setup: &Setup,
    out: &Path,
) -> Result<(Summary, String), CliError> {
    let stab = stability(model, setup);
    if let (Method::Rk4 { step }, Some(s)) = (setup.method, &stab)
        && step >= s.rk4_limit
    {
        eprintln!(
            "warning: step {step} s is beyond the RK4 stability limit {:.4} s of this model \
             (omega_max = {:.3} rad/s, {}); expect divergence\n  help: use step < {:.4} s or \
             integrator = \"semi-implicit\"",
            s.rk4_limit, s.omega_max, s.omega_max_coordinate, s.rk4_limit
        );
    }
    let outcome = run_with_progress(setup, model, "simulating")?;
    let summary = summarize(model, setup, &outcome, stab);
    let files =
        report::render_outputs(setup, &outcome.trajectory, &summary).map_err(CliError::failure)?;
    let written = report::write_files(out, &files)
        .map_err(|e| CliError::failure(format!("cannot write into {}: {e}", out.display())))?;
    let mut text = report_text(&summary);
    let steps = outcome.stats.accepted_steps.max(1) as f64;
    let _ = writeln!(
        text,
        "speed: {:.0} ns per step ({})",
        outcome.wall_time_s * 1e9 / steps,
        if outcome.fixed_size {
            "fixed-size path of the generated model"
        } else {
            "dyn Model path"
        }
    );
    let _ = writeln!(text, "wrote:");
    for p in written {
        let _ = writeln!(text, "  {}", p.display());
    }
    Ok((summary, text))
}

fn step_of(s: &Summary) -> String {
    match s.integrator.method {
        "dopri5" => format!(
            "dopri5, {} accepted / {} rejected steps, h {:.2e}..{:.2e} s",
            s.integrator.accepted_steps,
            s.integrator.rejected_steps,
            s.integrator.min_step,
            s.integrator.max_step
        ),
        m => format!(
            "{m}, h = {} s, {} steps",
            s.step_s, s.integrator.accepted_steps
        ),
    }
}

/// The human-readable report of a run.
pub(crate) fn report_text(s: &Summary) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "model {}, scenario {} ({} s simulated)",
        s.model, s.scenario, s.duration_s
    );
    if !s.description.is_empty() {
        let _ = writeln!(t, "  {}", s.description);
    }
    if let Some(st) = &s.stability {
        let _ = writeln!(
            t,
            "stability: omega_max = {:.3} rad/s ({}), RK4 bound 2.785/omega_max = {:.4} s, \
             closed-loop limit {:.4} s",
            st.omega_max, st.omega_max_coordinate, st.rk4_bound, st.rk4_limit
        );
    }
    if !s.gains.is_empty() {
        let _ = writeln!(
            t,
            "gains (Eq. 37 from the model's m_ii at the initial pose) beside Table II:"
        );
        let _ = writeln!(
            t,
            "  {:<8} {:>12} {:>12} {:>12} {:>12} {:>12}",
            "joint", "m_ii", "kp", "kp Table II", "kv", "kv Table II"
        );
        for g in &s.gains {
            let paper = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.0}"));
            let _ = writeln!(
                t,
                "  {:<8} {:>12.1} {:>12.0} {:>12} {:>12.0} {:>12}",
                g.gains.name,
                g.gains.m_ii,
                g.gains.kp,
                paper(g.table_ii_kp),
                g.gains.kv,
                paper(g.table_ii_kv)
            );
        }
    }
    let responses: Vec<_> = s
        .actuated
        .iter()
        .filter_map(|a| a.step_response.as_ref().map(|r| (a, r)))
        .collect();
    if !responses.is_empty() {
        let _ = writeln!(t, "step response:");
        let _ = writeln!(
            t,
            "  {:<8} {:>10} {:>11} {:>10} {:>14} {:>14}",
            "joint", "q_d", "overshoot", "settling", "E_ss = q_d-q_ss", "peak torque"
        );
        for (a, r) in responses {
            let unit = a.motion.display_unit;
            let scale = if unit == "deg" {
                180.0 / std::f64::consts::PI
            } else {
                1000.0
            };
            let _ = writeln!(
                t,
                "  {:<8} {:>6.2} {unit:<3} {:>9} {:>10} {:>10.4} {unit:<3} {:>10.0} {}",
                a.motion.name,
                r.setpoint * scale,
                r.overshoot_percent
                    .map_or("-".into(), |v| format!("{v:.2} %")),
                r.settling_time_s
                    .map_or("not settled".into(), |v| format!("{v:.2} s")),
                r.steady_state_error_display,
                a.motion.peak_force,
                if unit == "deg" { "N m" } else { "N" },
            );
        }
    }
    if !s.spring_damper.is_empty() {
        let parts: Vec<String> = s
            .spring_damper
            .iter()
            .map(|m| {
                format!(
                    "{} {:.4} {}",
                    m.name, m.peak_deviation_display, m.display_unit
                )
            })
            .collect();
        let _ = writeln!(t, "peak base motion: {}", parts.join(", "));
    }
    for p in &s.passive {
        match &p.decay {
            Some(d) => {
                let _ = writeln!(
                    t,
                    "passive {}: peak {:.3} {}, decay sigma = {:.4} 1/s (tau = {:.1} s), zeta = {:.4}, {:.3} Hz, peaks {:.3} -> {:.3} {}",
                    p.motion.name,
                    p.motion.peak_deviation_display,
                    p.motion.display_unit,
                    d.sigma_per_s,
                    d.time_constant_s,
                    d.damping_ratio,
                    d.damped_frequency_hz,
                    d.first_peak
                        * if p.motion.unit == "rad" {
                            180.0 / std::f64::consts::PI
                        } else {
                            1000.0
                        },
                    d.last_peak
                        * if p.motion.unit == "rad" {
                            180.0 / std::f64::consts::PI
                        } else {
                            1000.0
                        },
                    p.motion.display_unit,
                );
            }
            None => {
                let _ = writeln!(
                    t,
                    "passive {}: peak {:.3} {} ({})",
                    p.motion.name,
                    p.motion.peak_deviation_display,
                    p.motion.display_unit,
                    p.decay_note.as_deref().unwrap_or("no decay fit")
                );
            }
        }
    }
    let _ = writeln!(
        t,
        "integrator: {}, {} evaluations; wall time {:.3} s, real-time factor {:.0}x",
        step_of(s),
        s.integrator.derivative_evaluations,
        s.wall_time_s,
        s.real_time_factor
    );
    t
}

/// Runs a scenario with a progress bar on stderr (hidden when stderr is
/// not a terminal); `verb` names the work in the bar.
pub(super) fn run_with_progress(
    setup: &Setup,
    model: &dyn Model,
    verb: &str,
) -> Result<crate::sim::Outcome, CliError> {
    let ms = (setup.duration * 1000.0).round() as u64;
    let bar = super::common::progress_bar(
        ms,
        &format!("{{spinner}} {verb} [{{bar:40}}] {{pos}}/{{len}} ms ({{eta}} left)"),
    );
    let outcome = setup.run(model, &mut |t| bar.set_position((t * 1000.0) as u64));
    bar.finish_and_clear();
    Ok(outcome?)
}
