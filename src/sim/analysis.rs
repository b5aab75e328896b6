//! Step-response metrics, oscillation decay and the run summary
//! (`summary.json`).

use super::modal::Stability;
use super::run::{Outcome, Trajectory};
use super::scenario::{JointGains, Setup};
use super::{Method, Stats};
use crate::{JointType, Model, Role};
use serde::Serialize;

/// One row of Table II of the reference paper.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TableIIRow {
    /// Joint name.
    pub name: &'static str,
    /// Initial position, deg.
    pub initial_deg: f64,
    /// Desired position, deg.
    pub setpoint_deg: f64,
    /// Damping ratio ζ.
    pub zeta: f64,
    /// Frequency ν, Hz.
    pub frequency_hz: f64,
    /// Position gain k_p.
    pub kp: f64,
    /// Velocity gain k_v.
    pub kv: f64,
}

/// Table II: simulation parameters of the paper.
pub const TABLE_II: [TableIIRow; 3] = [
    TableIIRow {
        name: "swing",
        initial_deg: 0.0,
        setpoint_deg: 10.0,
        zeta: 1.0,
        frequency_hz: 0.15,
        kp: 93_997.0,
        kv: 199_469.0,
    },
    TableIIRow {
        name: "boom",
        initial_deg: 0.0,
        setpoint_deg: -10.0,
        zeta: 1.0,
        frequency_hz: 0.34,
        kp: 564_595.0,
        kv: 528_577.0,
    },
    TableIIRow {
        name: "stick",
        initial_deg: 0.0,
        setpoint_deg: -10.0,
        zeta: 1.0,
        frequency_hz: 0.34,
        kp: 173_207.0,
        kv: 162_158.0,
    },
];

/// The Table II row of a joint, for models of the paper's machine
/// (name starting with `feric`).
pub fn table_ii(model: &str, joint: &str) -> Option<&'static TableIIRow> {
    if !model.starts_with("feric") {
        return None;
    }
    TABLE_II.iter().find(|r| r.name == joint)
}

/// Mean of `y` over the last `fraction` of the time span (at least one
/// sample).
pub fn final_mean(t: &[f64], y: &[f64], fraction: f64) -> f64 {
    let (Some(&t0), Some(&t1)) = (t.first(), t.last()) else {
        return f64::NAN;
    };
    let from = t1 - fraction * (t1 - t0);
    let (s, c) = t
        .iter()
        .zip(y)
        .filter(|(ti, _)| **ti >= from)
        .fold((0.0, 0usize), |(s, c), (_, yi)| (s + yi, c + 1));
    if c == 0 { y[y.len() - 1] } else { s / c as f64 }
}

/// Overshoot beyond `target` in the direction of the step from `initial`,
/// in % of the step; `None` for a zero step.
pub fn overshoot_percent(y: &[f64], initial: f64, target: f64) -> Option<f64> {
    let step = target - initial;
    if step.abs() < 1e-12 {
        return None;
    }
    let dir = step.signum();
    let beyond = y.iter().map(|v| (v - target) * dir).fold(0.0, f64::max);
    Some(100.0 * beyond / step.abs())
}

/// First time after which `y` stays within ±`band` of `final_value`;
/// `None` if the last sample is still outside.
pub fn settling_time(t: &[f64], y: &[f64], final_value: f64, band: f64) -> Option<f64> {
    let last_out = y.iter().rposition(|v| (v - final_value).abs() > band);
    match last_out {
        None => t.first().copied(),
        Some(i) if i + 1 < t.len() => Some(t[i + 1]),
        Some(_) => None,
    }
}

/// An exponential envelope |x| ≈ A e^(−σ t) fitted to the peaks of an
/// oscillation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Decay {
    /// Peaks used in the fit.
    pub peaks: usize,
    /// Decay rate σ = 1/τ, 1/s.
    pub sigma_per_s: f64,
    /// Time constant τ = 1/σ, s.
    pub time_constant_s: f64,
    /// Damped frequency from the peak spacing, Hz.
    pub damped_frequency_hz: f64,
    /// Damping ratio ζ = σ / √(σ² + ω_d²).
    pub damping_ratio: f64,
    /// Time of the first peak used, s.
    pub first_peak_time_s: f64,
    /// |x| at the first peak used.
    pub first_peak: f64,
    /// Time of the last peak used, s.
    pub last_peak_time_s: f64,
    /// |x| at the last peak used.
    pub last_peak: f64,
}

/// Peaks (time, |x|) of the half-cycles of `x` (runs of one sign), the last,
/// unfinished half-cycle left out.
pub fn half_cycle_peaks(t: &[f64], x: &[f64]) -> Vec<(f64, f64)> {
    let mut peaks = Vec::new();
    let mut sign = 0.0;
    let mut best = (0.0, 0.0);
    for (&ti, &xi) in t.iter().zip(x) {
        if xi == 0.0 {
            continue;
        }
        let s = xi.signum();
        if s != sign {
            if sign != 0.0 {
                peaks.push(best);
            }
            sign = s;
            best = (ti, xi.abs());
        } else if xi.abs() > best.1 {
            best = (ti, xi.abs());
        }
    }
    peaks
}

/// Fits the decay of the oscillation of `y` about `center`, from its
/// largest half-cycle peak on. Needs at least three peaks.
pub fn decay_fit(t: &[f64], y: &[f64], center: f64) -> Result<Decay, String> {
    let x: Vec<f64> = y.iter().map(|v| v - center).collect();
    let peaks = half_cycle_peaks(t, &x);
    let start = peaks
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.1.total_cmp(&b.1.1))
        .map(|(i, _)| i)
        .ok_or("no oscillation (the coordinate never crosses its final value)")?;
    let top = peaks[start].1;
    let used: Vec<(f64, f64)> = peaks[start..]
        .iter()
        .copied()
        .take_while(|p| p.1 > 1e-9 * top.max(1e-300))
        .collect();
    if used.len() < 3 {
        return Err(format!(
            "only {} peak(s) after the largest one; a longer run is needed",
            used.len()
        ));
    }
    let m = used.len() as f64;
    let (st, sl) = used
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1.ln()));
    let (mt, ml) = (st / m, sl / m);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for p in &used {
        sxy += (p.0 - mt) * (p.1.ln() - ml);
        sxx += (p.0 - mt) * (p.0 - mt);
    }
    let sigma = -sxy / sxx;
    let (first, last) = (used[0], used[used.len() - 1]);
    let half_period = (last.0 - first.0) / (m - 1.0);
    let wd = std::f64::consts::PI / half_period;
    Ok(Decay {
        peaks: used.len(),
        sigma_per_s: sigma,
        time_constant_s: 1.0 / sigma,
        damped_frequency_hz: wd / (2.0 * std::f64::consts::PI),
        damping_ratio: sigma / (sigma * sigma + wd * wd).sqrt(),
        first_peak_time_s: first.0,
        first_peak: first.1,
        last_peak_time_s: last.0,
        last_peak: last.1,
    })
}

/// max |yₖ₊₁ − 2yₖ + yₖ₋₁| (0 for fewer than 3 samples).
pub fn second_difference(y: &[f64]) -> f64 {
    y.windows(3)
        .map(|w| (w[2] - 2.0 * w[1] + w[0]).abs())
        .fold(0.0, f64::max)
}

/// Range of motion of one coordinate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Motion {
    /// Coordinate name.
    pub name: String,
    /// Role.
    pub role: &'static str,
    /// SI unit of the values: "rad" or "m".
    pub unit: &'static str,
    /// Initial value.
    pub initial: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Largest |q − q(0)|.
    pub peak_deviation: f64,
    /// The same in deg (revolute) or mm (prismatic).
    pub peak_deviation_display: f64,
    /// "deg" or "mm".
    pub display_unit: &'static str,
    /// Mean over the last 10 % of the run.
    pub final_value: f64,
    /// Largest |τ| applied (N m or N).
    pub peak_force: f64,
}

/// Step response of a PD-controlled joint.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepResponse {
    /// Set-point q_d (SI).
    pub setpoint: f64,
    /// Step q_d − q(0) (SI).
    pub step: f64,
    /// Overshoot beyond q_d, % of the step.
    pub overshoot_percent: Option<f64>,
    /// Settling time into ±2 % of the step around the final value, s.
    pub settling_time_s: Option<f64>,
    /// E_ss = q_d − q_ss (Eq. 36), q_ss the mean over the last 10 % (SI).
    pub steady_state_error: f64,
    /// E_ss in deg (revolute) or mm (prismatic).
    pub steady_state_error_display: f64,
}

/// Summary of an actuated coordinate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Actuated {
    /// Range of motion.
    #[serde(flatten)]
    pub motion: Motion,
    /// Step response (PD-controlled joints only).
    pub step_response: Option<StepResponse>,
    /// Smoothness of the applied torque: max |τₖ₊₁ − 2τₖ + τₖ₋₁| over the
    /// samples, divided by max |τ| (0 for a constant or linear torque).
    pub torque_second_difference: f64,
}

/// Summary of a passive coordinate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Passive {
    /// Range of motion.
    #[serde(flatten)]
    pub motion: Motion,
    /// Envelope of the oscillation about the final value.
    pub decay: Option<Decay>,
    /// Why there is no decay fit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decay_note: Option<String>,
}

/// Gains beside Table II.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GainsRow {
    /// Gains used.
    #[serde(flatten)]
    pub gains: JointGains,
    /// k_p of Table II, for the paper's machine.
    pub table_ii_kp: Option<f64>,
    /// k_v of Table II.
    pub table_ii_kv: Option<f64>,
}

/// Everything `summary.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Model name.
    pub model: String,
    /// Scenario file.
    pub scenario: String,
    /// Scenario description.
    pub description: String,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Fixed step (rk4, semi-implicit) or first step (dopri5), s.
    pub step_s: f64,
    /// Output sample period, s.
    pub sample_period_s: f64,
    /// Integrator statistics.
    pub integrator: Stats,
    /// Wall-clock time of the run, s.
    pub wall_time_s: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
    /// Step-size limits at the initial state.
    pub stability: Option<Stability>,
    /// "pd-gravity" or "none".
    pub controller: &'static str,
    /// Where Ĝ was evaluated, per coordinate (SI); empty without feed-forward.
    pub feedforward_pose: Vec<(String, f64)>,
    /// How the passive coordinates of that pose were chosen.
    pub passive_nominal: &'static str,
    /// PD gains with Table II beside them.
    pub gains: Vec<GainsRow>,
    /// Actuated coordinates.
    pub actuated: Vec<Actuated>,
    /// Spring–damper coordinates (base motion).
    pub spring_damper: Vec<Motion>,
    /// Passive coordinates (Hooke joint).
    pub passive: Vec<Passive>,
}

fn display(joint: JointType) -> (&'static str, &'static str, f64) {
    match joint {
        JointType::Revolute => ("rad", "deg", 180.0 / std::f64::consts::PI),
        JointType::Prismatic => ("m", "mm", 1000.0),
    }
}

fn motion(tr: &Trajectory, i: usize) -> Motion {
    let q = &tr.q[i];
    let (unit, display_unit, scale) = display(tr.joints[i]);
    let initial = q.first().copied().unwrap_or(f64::NAN);
    let dev = q.iter().map(|v| (v - initial).abs()).fold(0.0, f64::max);
    Motion {
        name: tr.names[i].clone(),
        role: tr.roles[i].as_str(),
        unit,
        initial,
        min: q.iter().copied().fold(f64::INFINITY, f64::min),
        max: q.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        peak_deviation: dev,
        peak_deviation_display: dev * scale,
        display_unit,
        final_value: final_mean(&tr.t, q, 0.1),
        peak_force: tr.tau[i].iter().map(|v| v.abs()).fold(0.0, f64::max),
    }
}

/// Builds the summary of a finished run.
pub fn summarize(
    model: &dyn Model,
    setup: &Setup,
    outcome: &Outcome,
    stability: Option<Stability>,
) -> Summary {
    let tr = &outcome.trajectory;
    let n = tr.names.len();
    let pd = setup.controller.pd.as_ref();
    let mut actuated = Vec::new();
    let mut spring_damper = Vec::new();
    let mut passive = Vec::new();
    for i in 0..n {
        let m = motion(tr, i);
        match tr.roles[i] {
            Role::Actuated => {
                // a step response only for set-points, not for reference trajectories
                let step_response = setup
                    .gains
                    .iter()
                    .find(|g| g.index == i && g.reference.is_none())
                    .map(|g| {
                        let (_, _, scale) = display(tr.joints[i]);
                        let q = &tr.q[i];
                        let q_ss = m.final_value;
                        let step = g.setpoint - m.initial;
                        StepResponse {
                            setpoint: g.setpoint,
                            step,
                            overshoot_percent: overshoot_percent(q, m.initial, g.setpoint),
                            settling_time_s: settling_time(&tr.t, q, q_ss, 0.02 * step.abs()),
                            steady_state_error: g.setpoint - q_ss,
                            steady_state_error_display: (g.setpoint - q_ss) * scale,
                        }
                    });
                let torque_second_difference =
                    second_difference(&tr.tau[i]) / m.peak_force.max(1e-300);
                actuated.push(Actuated {
                    motion: m,
                    step_response,
                    torque_second_difference,
                });
            }
            Role::SpringDamper => spring_damper.push(m),
            Role::Passive => {
                let (decay, decay_note) = match decay_fit(&tr.t, &tr.q[i], m.final_value) {
                    Ok(d) => (Some(d), None),
                    Err(e) => (None, Some(e)),
                };
                passive.push(Passive {
                    motion: m,
                    decay,
                    decay_note,
                });
            }
        }
    }
    let step_s = match setup.method {
        Method::Rk4 { step } | Method::SemiImplicit { step, .. } => step,
        Method::Dopri5 { initial_step, .. } => initial_step,
    };
    Summary {
        model: model.name().to_string(),
        scenario: setup.file.clone(),
        description: setup.description.clone(),
        duration_s: setup.duration,
        step_s,
        sample_period_s: setup.sample_period,
        integrator: outcome.stats.clone(),
        wall_time_s: outcome.wall_time_s,
        real_time_factor: outcome.real_time_factor(),
        stability,
        controller: if pd.is_some() { "pd-gravity" } else { "none" },
        feedforward_pose: setup
            .q_nominal
            .iter()
            .enumerate()
            .map(|(i, v)| (tr.names[i].clone(), *v))
            .collect(),
        passive_nominal: setup.passive_nominal,
        gains: setup
            .gains
            .iter()
            .map(|g| {
                let row = table_ii(model.name(), &g.name);
                GainsRow {
                    gains: g.clone(),
                    table_ii_kp: row.map(|r| r.kp),
                    table_ii_kv: row.map(|r| r.kv),
                }
            })
            .collect(),
        actuated,
        spring_damper,
        passive,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn second_order_step_overshoot_matches_the_closed_form() {
        // y = 1 − e^(−ζωt)(cos ω_d t + ζ/√(1−ζ²) sin ω_d t): overshoot e^(−πζ/√(1−ζ²))
        let (z, w) = (0.3_f64, 2.0_f64);
        let wd = w * (1.0 - z * z).sqrt();
        let t: Vec<f64> = (0..20001).map(|i| i as f64 * 1e-3).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| {
                1.0 - (-z * w * t).exp()
                    * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin())
            })
            .collect();
        let os = overshoot_percent(&y, 0.0, 1.0).unwrap();
        let exact = 100.0 * (-std::f64::consts::PI * z / (1.0 - z * z).sqrt()).exp();
        assert!((os - exact).abs() < 0.01, "{os} vs {exact}");
        // the 2 % settling time of this envelope is close to 4/(ζω) (textbook estimate)
        let ts = settling_time(&t, &y, 1.0, 0.02).unwrap();
        assert!(ts > 0.5 * 4.0 / (z * w) && ts < 1.2 * 4.0 / (z * w), "{ts}");
    }

    #[test]
    fn decay_fit_recovers_a_damped_sine() {
        let (sigma, wd) = (0.2_f64, 3.0_f64);
        let t: Vec<f64> = (0..30001).map(|i| i as f64 * 1e-3).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| 5.0 + 0.1 * (-sigma * t).exp() * (wd * t).cos())
            .collect();
        let d = decay_fit(&t, &y, 5.0).unwrap();
        assert!((d.sigma_per_s - sigma).abs() < 1e-3, "{d:?}");
        assert!((d.damped_frequency_hz - wd / (2.0 * std::f64::consts::PI)).abs() < 1e-3);
        let zeta = sigma / (sigma * sigma + wd * wd).sqrt();
        assert!((d.damping_ratio - zeta).abs() < 1e-3);
    }
}
