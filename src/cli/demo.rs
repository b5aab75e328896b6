//! `sylva demo`: the paper's section 6 simulation (Table II, Fig. 9–10) on
//! feric8, compared with what the paper reports.

use super::common::{CliResult, load_model, print};
use super::simulate::{execute, stability};
use crate::Model;
use crate::sim::analysis::Summary;
use crate::sim::{Method, Scenario};
use std::fmt::Write as _;
use std::path::PathBuf;

/// The Table II scenario, embedded so that the binary runs from any folder.
pub const PAPER_TABLE2: &str = include_str!("../../scenarios/paper-table2.toml");

/// Runs the paper's Table II set-point simulation on feric8 with RK4, writes
/// trajectory.csv, Fig. 9 and Fig. 10 (SVG) and summary.json, and prints the
/// comparison with the paper.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Equivalent to `sylva simulate feric8 scenarios/paper-table2.toml --out out/demo` \
    plus the comparison with the paper (and a feric5 run for the rigid-base steady-state error). \
    See docs/simulation.md."
)]
pub struct Args {
    /// Output directory (created if needed).
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// Scenario TOML to run instead of the embedded scenarios/paper-table2.toml.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Model to run it on.
    #[arg(long, default_value = "feric8")]
    model: String,
}

/// Runs `sylva demo`.
pub fn run(args: Args) -> CliResult {
    let loaded = load_model(&args.model, None)?;
    let model = loaded.model();
    let scenario = match &args.scenario {
        Some(p) => Scenario::from_file(p)?,
        None => Scenario::parse(PAPER_TABLE2, "scenarios/paper-table2.toml (embedded)")?,
    };
    let mut setup = scenario.resolve(model)?;
    let mut notes = String::new();
    // keep the step well inside the RK4 stability region (computed, not assumed)
    if let (Method::Rk4 { step }, Some(s)) = (setup.method, stability(model, &setup))
        && step > 0.5 * s.rk4_limit
    {
        let safe = 10f64.powf((0.25 * s.rk4_limit).log10().floor());
        let _ = writeln!(
            notes,
            "note: step {step} s is not well inside the RK4 limit {:.4} s; using {safe} s",
            s.rk4_limit
        );
        setup.method = Method::Rk4 { step: safe };
    }
    let (summary, mut text) = execute(model, &setup, &args.out)?;
    text.insert_str(0, &notes);
    let rigid = rigid_base_error(model, &scenario);
    text.push_str(&comparison(&summary, rigid.as_ref()));
    print(&text)
}

/// E_ss per joint of the same scenario on the rigid-base variant (feric5),
/// when the model is feric8.
fn rigid_base_error(model: &dyn Model, scenario: &Scenario) -> Option<Vec<(String, f64)>> {
    if model.name() != "feric8" {
        return None;
    }
    let rigid = crate::builtin("feric5")?;
    let setup = scenario.resolve(rigid).ok()?;
    let outcome = setup.run(rigid, &mut |_| {}).ok()?;
    let s = crate::sim::summarize(rigid, &setup, &outcome, None);
    Some(
        s.actuated
            .iter()
            .filter_map(|a| {
                a.step_response
                    .as_ref()
                    .map(|r| (a.motion.name.clone(), r.steady_state_error_display))
            })
            .collect(),
    )
}

fn mark(ok: bool) -> &'static str {
    if ok { "[yes]" } else { "[NO] " }
}

/// What the paper reports in section 6, checked on this run.
fn comparison(s: &Summary, rigid: Option<&Vec<(String, f64)>>) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "\ncomparison with the paper (section 6, Table II, Fig. 9-10):"
    );
    let gains: Vec<String> = s
        .gains
        .iter()
        .filter_map(|g| {
            let (kp, kv) = (g.table_ii_kp?, g.table_ii_kv?);
            Some(format!(
                "{} kp {:+.2} %, kv {:+.2} %",
                g.gains.name,
                100.0 * (g.gains.kp / kp - 1.0),
                100.0 * (g.gains.kv / kv - 1.0)
            ))
        })
        .collect();
    if !gains.is_empty() {
        let _ = writeln!(t, "  gains vs Table II: {}", gains.join("; "));
    }
    let rough = s
        .actuated
        .iter()
        .map(|a| a.torque_second_difference)
        .fold(0.0, f64::max);
    let _ = writeln!(
        t,
        "  {} actuator torques are smooth (Fig. 9): max second difference {:.2e} of the peak torque per sample",
        // a jump would show as a second difference of the order of the jump itself
        mark(rough < 0.1),
        rough
    );
    let os: Vec<(String, f64)> = s
        .actuated
        .iter()
        .filter_map(|a| {
            Some((
                a.motion.name.clone(),
                a.step_response.as_ref()?.overshoot_percent?,
            ))
        })
        .collect();
    let list = |v: &[(String, f64)], unit: &str, digits: usize| {
        v.iter()
            .map(|(n, x)| format!("{n} {x:.digits$}{unit}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(
        t,
        "  {} overshoot from dynamic coupling although each loop is critically damped (Fig. 10 a-c): {}",
        mark(os.iter().any(|o| o.1 > 0.01)),
        list(&os, " %", 2)
    );
    // (name, E_ss in deg or mm, E_ss in % of the step)
    let ess: Vec<(String, f64, f64)> = s
        .actuated
        .iter()
        .filter_map(|a| {
            let r = a.step_response.as_ref()?;
            Some((
                a.motion.name.clone(),
                r.steady_state_error_display,
                100.0 * r.steady_state_error / r.step,
            ))
        })
        .collect();
    let nonzero = !ess.is_empty() && ess.iter().all(|e| e.1.abs() > 1e-4);
    let detail: Vec<String> = ess
        .iter()
        .map(|(n, e, p)| format!("{n} {e:.4} ({p:+.1} % of the step)"))
        .collect();
    let _ = writeln!(
        t,
        "  {} non-zero steady-state errors E_ss = q_d - q_ss (Eq. 36), deg: {}",
        mark(nonzero),
        detail.join(", ")
    );
    let large: Vec<&str> = ess
        .iter()
        .filter(|e| e.2.abs() > 5.0)
        .map(|e| e.0.as_str())
        .collect();
    if !large.is_empty() {
        let _ = writeln!(
            t,
            "        not small for {}: the compliant base tilts under the moved arm and \
             G-hat, evaluated for the nominal base, does not compensate the tilt",
            large.join(", ")
        );
    }
    let ess: Vec<(String, f64)> = ess.into_iter().map(|(n, e, _)| (n, e)).collect();
    if let Some(r) = rigid {
        let ratio = r.iter().map(|x| x.1.abs()).fold(0.0, f64::max)
            / ess.iter().map(|x| x.1.abs()).fold(1e-300, f64::max);
        let _ = writeln!(
            t,
            "  {} E_ss is due to base compliance: the rigid-base feric5 gives {} deg ({:.1e} of feric8's)",
            mark(ratio < 0.1),
            list(r, "", 6),
            ratio
        );
    }
    if !s.spring_damper.is_empty() {
        let base: Vec<String> = s
            .spring_damper
            .iter()
            .map(|m| {
                format!(
                    "{} {:.3} {}",
                    m.name, m.peak_deviation_display, m.display_unit
                )
            })
            .collect();
        let moved = s.spring_damper.iter().any(|m| m.peak_deviation > 0.0);
        let _ = writeln!(
            t,
            "  {} base pitch, roll and bounce are small but non-zero (Fig. 10 d-f): {}",
            mark(moved),
            base.join(", ")
        );
    }
    for p in &s.passive {
        let decays = p
            .decay
            .as_ref()
            .is_some_and(|d| d.sigma_per_s > 0.0 && d.last_peak < d.first_peak);
        let detail = match &p.decay {
            Some(d) => format!(
                "sigma = {:.3} 1/s, zeta = {:.3}, {:.2} Hz",
                d.sigma_per_s, d.damping_ratio, d.damped_frequency_hz
            ),
            None => p.decay_note.clone().unwrap_or_default(),
        };
        let _ = writeln!(
            t,
            "  {} Hooke angle {} oscillates and dies out through joint friction (Fig. 10 g-h): {detail}",
            mark(decays),
            p.motion.name
        );
    }
    t
}
