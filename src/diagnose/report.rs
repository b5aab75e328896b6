//! Report building: parameters with intervals, unexplained residuals with
//! where they live, the terminal table and the self-contained HTML page.

use super::apply::{MassChange, mass_change, toml_snippet};
use super::regressors::EffectKind;
use super::{CoordinateSummary, Effect, Estimated, Param, Report, Unexplained};
use crate::data::Dataset;
use std::collections::BTreeMap;
use sylva_codegen::Machine;

const Z95: f64 = 1.959964;

/// Formats with a number of significant digits (the formatter's precision).
pub(crate) struct G(pub f64);

impl std::fmt::Display for G {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let d = f.precision().unwrap_or(4).max(1);
        let x = self.0;
        let s = if x == 0.0 || !x.is_finite() {
            format!("{x}")
        } else {
            let e = x.abs().log10().floor() as i32;
            if !(-3..6).contains(&e) {
                format!("{:.*e}", d - 1, x)
            } else {
                format!("{:.*}", (d as i32 - 1 - e).max(0) as usize, x)
            }
        };
        match f.width() {
            Some(w) if s.chars().count() < w => {
                let fill = " ".repeat(w - s.chars().count());
                if matches!(f.align(), Some(std::fmt::Alignment::Left)) {
                    write!(f, "{s}{fill}")
                } else {
                    write!(f, "{fill}{s}")
                }
            }
            _ => f.write_str(&s),
        }
    }
}

fn param(value: f64, var: f64) -> Param {
    let h = Z95 * var.max(0.0).sqrt();
    Param {
        value,
        ci95: [value - h, value + h],
    }
}

/// Builds the reported effect from an estimate.
pub(super) fn effect(machine: &Machine, e: &Estimated, explained: f64) -> Effect {
    let kind = e.kind.unwrap_or(EffectKind::Offset);
    let v = &e.values;
    let var = |i: usize| e.cov.get(i).and_then(|r| r.get(i)).copied().unwrap_or(0.0);
    let mut parameters = BTreeMap::new();
    let mut settings = BTreeMap::new();
    if let Some((k, s)) = &e.setting {
        settings.insert(k.clone(), *s);
    }
    if let Some(over) = e.take_up_s {
        settings.insert("take_up_s".into(), over);
    }
    for (k, x) in &e.shape {
        settings.insert(k.clone(), *x);
    }
    let (mut coordinate, mut link) = (None, None);
    // inertia about the COM, when fitted (the TOML keys: products of
    // inertia with the opposite sign of the tensor entries); the variances
    // are those of the six fitted entries
    let inertia_params = |parameters: &mut BTreeMap<String, Param>, i: &sylva_codegen::Mat3| {
        for (k, (name, x)) in super::apply::inertia_keys(i).into_iter().enumerate() {
            parameters.insert(name.into(), param(x, var(4 + k)));
        }
    };
    let mut kind_name = kind.as_str().to_string();
    match kind {
        EffectKind::PayloadChange => {
            link = Some(super::apply::body_name(machine, &e.target).to_string());
            // the covariance is over the point mass (m, cx, cy, cz)
            let m = v[0];
            parameters.insert("mass".into(), param(m, var(0)));
            for (a, axis) in ["x", "y", "z"].iter().enumerate() {
                let c = if m.abs() > 1e-12 { v[1 + a] / m } else { 0.0 };
                parameters.insert(format!("com_{axis}"), param(c, var(1 + a)));
            }
        }
        EffectKind::Payload => {
            link = Some(super::apply::body_name(machine, &e.target).to_string());
            let m = v[0];
            // the covariance is over the point-mass parameters (m, cx, cy, cz)
            match mass_change(machine, e) {
                Some(MassChange::Payload(b)) => {
                    parameters.insert("mass".into(), param(m, var(0)));
                    for (a, axis) in ["x", "y", "z"].iter().enumerate() {
                        parameters.insert(format!("com_{axis}"), param(b.com[a], var(1 + a)));
                    }
                    if e.cov.len() == 10 {
                        inertia_params(&mut parameters, &b.inertia);
                    }
                }
                Some(MassChange::Link { mass, com, inertia }) => {
                    kind_name = "link_mass".into();
                    parameters.insert("mass".into(), param(mass, var(0)));
                    for (a, axis) in ["x", "y", "z"].iter().enumerate() {
                        let w = m / mass;
                        parameters.insert(format!("com_{axis}"), param(com[a], w * w * var(1 + a)));
                    }
                    if let Some(i) = inertia {
                        inertia_params(&mut parameters, &i);
                    }
                }
                None => {
                    parameters.insert("mass".into(), param(m, var(0)));
                }
            }
        }
        EffectKind::GravityScale => {
            link = Some("world".into());
            let g0 = super::apply::gravity_magnitude(machine);
            parameters.insert("scale".into(), param(1.0 + v[0], var(0)));
            parameters.insert("g".into(), param(g0 * (1.0 + v[0]), var(0) * g0 * g0));
        }
        EffectKind::TerrainSlope
        | EffectKind::MountTilt
        | EffectKind::LinkTwist
        | EffectKind::AxisTilt => {
            let names: &[&str] = match kind {
                EffectKind::TerrainSlope => &["slope_roll", "slope_pitch"],
                EffectKind::MountTilt => &["tilt_roll", "tilt_pitch"],
                EffectKind::LinkTwist => &["twist"],
                _ => &["axis_x", "axis_y"],
            };
            link = Some(if kind == EffectKind::TerrainSlope {
                "world".into()
            } else {
                e.target.clone()
            });
            for (i, n) in names.iter().enumerate() {
                parameters.insert(n.to_string(), param(v[i], var(i)));
                let d = param(
                    v[i].to_degrees(),
                    var(i) * (180.0 / std::f64::consts::PI).powi(2),
                );
                parameters.insert(format!("{n}_deg"), d);
            }
        }
        EffectKind::BaseStiffness | EffectKind::BaseDamping => {
            link = Some("base".into());
            let stiff = kind == EffectKind::BaseStiffness;
            for (i, n) in e.names.iter().enumerate() {
                let coord = super::apply::spring_coordinate(n);
                let nominal = super::apply::spring_value(machine, coord, stiff);
                parameters.insert(n.clone(), param(nominal + v[i], var(i)));
                if nominal != 0.0 {
                    parameters.insert(
                        format!("scale_{coord}"),
                        param((nominal + v[i]) / nominal, var(i) / (nominal * nominal)),
                    );
                }
            }
        }
        EffectKind::TauGain => {
            coordinate = Some(e.target.clone());
            parameters.insert("gain".into(), param(1.0 + v[0], var(0)));
        }
        EffectKind::TauCrosstalk => {
            let (to, from) = super::regressors::crosstalk_channels(&e.target).unwrap_or_default();
            coordinate = Some(to.to_string());
            parameters.insert(format!("crosstalk_from_{from}"), param(v[0], var(0)));
        }
        EffectKind::TauDelay | EffectKind::AngleDelay => {
            if e.target != "tau" {
                coordinate = Some(e.target.clone());
            }
            for (name, scale) in [("delay", 1.0), ("delay_ms", 1e3)] {
                parameters.insert(name.into(), param(v[0] * scale, var(0) * scale * scale));
            }
        }
        EffectKind::TauLag => {
            if e.target != "tau" {
                coordinate = Some(e.target.clone());
            }
            for (name, scale) in [("time_constant", 1.0), ("time_constant_ms", 1e3)] {
                parameters.insert(name.into(), param(v[0] * scale, var(0) * scale * scale));
            }
        }
        EffectKind::BearingFriction => {
            coordinate = Some(e.target.clone());
            for (name, scale) in [("friction_radius", 1.0), ("friction_radius_mm", 1e3)] {
                parameters.insert(name.into(), param(v[0] * scale, var(0) * scale * scale));
            }
        }
        EffectKind::CoulombPresliding => {
            coordinate = Some(e.target.clone());
            parameters.insert("coulomb_presliding".into(), param(v[0], var(0)));
        }
        EffectKind::PadFriction => {
            coordinate = Some(e.target.clone());
            parameters.insert("pad_friction".into(), param(v[0], var(0)));
        }
        EffectKind::AnglePlay => {
            coordinate = Some(e.target.clone());
            parameters.insert("play_half".into(), param(v[0], var(0)));
            parameters.insert("play".into(), param(2.0 * v[0], 4.0 * var(0)));
        }
        EffectKind::HangingLoad => {
            link = Some(e.target.clone());
            parameters.insert("mass".into(), param(v[0], var(0)));
        }
        EffectKind::TyreLiftoff => {
            link = Some("base".into());
            parameters.insert("unilateral".into(), param(v[0], var(0)));
        }
        EffectKind::AngleDrift => {
            coordinate = Some(e.target.clone());
            parameters.insert("angle_drift".into(), param(v[0], var(0)));
            time_constant(&mut parameters, e);
        }
        EffectKind::TyreSettling => {
            link = Some(e.target.clone());
            for (name, scale) in [("settling", 1.0), ("settling_mm", 1e3)] {
                parameters.insert(name.into(), param(v[0] * scale, var(0) * scale * scale));
            }
            time_constant(&mut parameters, e);
        }
        EffectKind::ViscousWarmup | EffectKind::CoulombWarmup => {
            coordinate = Some(e.target.clone());
            let name = if kind == EffectKind::ViscousWarmup {
                "viscous_decay"
            } else {
                "coulomb_decay"
            };
            parameters.insert(name.into(), param(v[0], var(0)));
            time_constant(&mut parameters, e);
        }
        EffectKind::AngleGain => {
            coordinate = Some(e.target.clone());
            parameters.insert("gain".into(), param(1.0 + v[0], var(0)));
        }
        EffectKind::TimeScale => {
            parameters.insert("time_scale".into(), param(1.0 + v[0], var(0)));
        }
        EffectKind::DriveCompliance | EffectKind::LinkFlex => {
            coordinate = Some(e.target.clone());
            parameters.insert("compliance".into(), param(v[0], var(0)));
            if v[0] > 0.0 {
                // K = 1/c, its variance by the delta method
                parameters.insert("stiffness".into(), param(1.0 / v[0], var(0) / v[0].powi(4)));
            }
        }
        EffectKind::TyreStiffness | EffectKind::TyreDamping => {
            link = Some(e.target.clone());
            let stiffness = kind == EffectKind::TyreStiffness;
            let k = machine
                .tyres
                .iter()
                .find(|t| t.name == e.target)
                .map_or(0.0, |t| if stiffness { t.stiffness } else { t.damping });
            let what = if stiffness { "stiffness" } else { "damping" };
            parameters.insert("scale".into(), param(1.0 + v[0], var(0)));
            parameters.insert(what.into(), param(k * (1.0 + v[0]), k * k * var(0)));
        }
        EffectKind::BaseOffset | EffectKind::BaseCubicStiffness => {
            link = Some("base".into());
            for (i, n) in e.names.iter().enumerate() {
                parameters.insert(n.clone(), param(v[i], var(i)));
            }
        }
        EffectKind::LinkLength | EffectKind::LinkOffset => {
            link = Some(e.target.clone());
            let (key, now) = super::apply::link_geometry(machine, &e.target, kind);
            parameters.insert("change".into(), param(v[0], var(0)));
            parameters.insert(key.into(), param(now + v[0], var(0)));
        }
        EffectKind::JointSpring => {
            coordinate = Some(e.target.clone());
            // the joint's spring with this one added: k = k0 + k', rest =
            // (k0 r0 − c')/k; the rest's variance by the delta method
            let j = machine.joints.iter().find(|j| j.name == e.target);
            let fx = j.map(|j| j.effects).unwrap_or_default();
            let (k, rest) = super::apply::joint_spring_after(&fx, v);
            let cov =
                |a: usize, b: usize| e.cov.get(a).and_then(|r| r.get(b)).copied().unwrap_or(0.0);
            parameters.insert("spring_stiffness".into(), param(k, var(0)));
            parameters.insert("spring_force_at_zero".into(), param(v[1], var(1)));
            if k != 0.0 {
                // ∂rest/∂k' = −rest/k, ∂rest/∂c' = −1/k
                let (dk, dc) = (-rest / k, -1.0 / k);
                let vr = dk * dk * var(0) + dc * dc * var(1) + 2.0 * dk * dc * cov(0, 1);
                parameters.insert("spring_rest".into(), param(rest, vr));
                if j.is_some_and(|j| j.kind == sylva_codegen::JointKind::Revolute) {
                    let deg = 180.0 / std::f64::consts::PI;
                    parameters.insert("spring_rest_deg".into(), param(rest * deg, vr * deg * deg));
                }
            }
        }
        EffectKind::Ripple | EffectKind::AngleRipple => {
            coordinate = Some(e.target.clone());
            let prefix = if kind == EffectKind::Ripple {
                "ripple"
            } else {
                "reading"
            };
            if let Some(r) = super::apply::ripple_of(e) {
                // A = |(a, b)|, φ = atan2(b, a): variances by the delta method
                let (a, b) = (v[0], v[1]);
                let cov = |i: usize, k: usize| {
                    e.cov.get(i).and_then(|r| r.get(k)).copied().unwrap_or(0.0)
                };
                let a2 = (a * a + b * b).max(1e-300);
                let amp = r.amplitude.max(1e-300);
                let va = (a * a * var(0) + b * b * var(1) + 2.0 * a * b * cov(0, 1)) / a2;
                let vp = (b * b * var(0) + a * a * var(1) - 2.0 * a * b * cov(0, 1)) / (a2 * a2);
                let deg = 180.0 / std::f64::consts::PI;
                parameters.insert(format!("{prefix}_amplitude"), param(amp, va));
                parameters.insert(
                    format!("{prefix}_phase_deg"),
                    param(r.phase * deg, vp * deg * deg),
                );
                parameters.insert(format!("{prefix}_period"), param(r.period, 0.0));
            }
        }
        EffectKind::SensorOffset => {
            coordinate = Some(e.target.clone());
            parameters.insert("sensor_offset".into(), param(v[0], var(0)));
            parameters.insert(
                "sensor_offset_deg".into(),
                param(
                    v[0].to_degrees(),
                    var(0) * (180.0 / std::f64::consts::PI).powi(2),
                ),
            );
        }
        _ => {
            coordinate = Some(e.target.clone());
            for (i, n) in e.names.iter().enumerate() {
                parameters.insert(n.clone(), param(v[i], var(i)));
            }
        }
    }
    Effect {
        kind: kind_name,
        coordinate,
        link,
        parameters,
        explained_fraction: explained,
        toml: toml_snippet(machine, e),
        settings,
        raw: e.clone(),
    }
}

/// A settling effect's time constant T with its interval: its T·∂/∂T
/// column's coefficient b moves it by b/Δ, so var T = T²·var(b)/Δ².
fn time_constant(parameters: &mut BTreeMap<String, Param>, e: &Estimated) {
    let (Some((_, t)), Some(&d)) = (&e.setting, e.values.first()) else {
        return;
    };
    let var_b = e.cov.get(1).and_then(|r| r.get(1)).copied().unwrap_or(0.0);
    if d != 0.0 {
        parameters.insert("time_constant".into(), param(*t, t * t * var_b / (d * d)));
    }
}

fn corr(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    if n < 3.0 {
        return 0.0;
    }
    let ma = a.iter().sum::<f64>() / n;
    let mb = b.iter().sum::<f64>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        0.0
    } else {
        sab / (saa * sbb).sqrt()
    }
}

/// Share of the energy of `r` (mean removed) that a least-squares fit on
/// the columns `x` (means removed) explains: R² of the regression.
fn explained_share(r: &[f64], x: &[Vec<f64>]) -> f64 {
    let n = r.len();
    if n < 3 || x.is_empty() || x.iter().any(|c| c.len() != n) {
        return 0.0;
    }
    let centred = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / n as f64;
        v.iter().map(|a| a - m).collect::<Vec<f64>>()
    };
    let y = centred(r);
    let cols: Vec<Vec<f64>> = x.iter().map(|c| centred(c)).collect();
    let k = cols.len();
    let a = nalgebra::DMatrix::from_fn(k, k, |i, j| {
        cols[i]
            .iter()
            .zip(&cols[j])
            .map(|(p, q)| p * q)
            .sum::<f64>()
    });
    let b = nalgebra::DVector::from_fn(k, |i, _| cols[i].iter().zip(&y).map(|(p, q)| p * q).sum());
    let yy: f64 = y.iter().map(|v| v * v).sum();
    if yy <= 0.0 {
        return 0.0;
    }
    // a tiny ridge keeps a degenerate column (a constant) harmless
    let tr = (0..k).map(|i| a[(i, i)]).sum::<f64>().max(1e-300);
    let a = a + nalgebra::DMatrix::identity(k, k) * (1e-12 * tr);
    match a.cholesky() {
        Some(ch) => (ch.solve(&b).dot(&b) / yy).clamp(0.0, 1.0),
        None => 0.0,
    }
}

/// A change during the record: the split of `r` (over the samples
/// `inner`) into a before and an after, each at least a tenth of it, where
/// one side is within `ratio` of the floor and the other at least 3× that
/// (in RMS). A load picked up or dropped, a part that moved, a sensor
/// knocked: no constant effect fits both parts.
fn change_point(
    r: &[f64],
    t: &[f64],
    inner: std::ops::Range<usize>,
    floor: f64,
    ratio: f64,
) -> Option<String> {
    let (a, b) = (inner.start, inner.end.min(r.len()).min(t.len()));
    if b <= a + 20 || floor <= 0.0 {
        return None;
    }
    let mut cum = vec![0.0; b - a + 1];
    for k in a..b {
        cum[k - a + 1] = cum[k - a] + r[k] * r[k];
    }
    let total = cum[b - a];
    let min_len = (b - a) / 10;
    let rms = |sum: f64, len: usize| (sum / len.max(1) as f64).sqrt() / floor;
    // the most likely change of the residual's variance (a Gaussian
    // likelihood ratio: N log σ² − i log σ₁² − (N − i) log σ₂²)
    let len = (b - a) as f64;
    let tiny = 1e-300;
    let mut best: Option<(f64, usize)> = None;
    for i in (min_len..=(b - a - min_len)).step_by(((b - a) / 400).max(1)) {
        let (v1, v2) = (cum[i] / i as f64, (total - cum[i]) / (len - i as f64));
        let stat = len * (total / len).max(tiny).ln()
            - i as f64 * v1.max(tiny).ln()
            - (len - i as f64) * v2.max(tiny).ln();
        if best.is_none_or(|x| stat > x.0) {
            best = Some((stat, i));
        }
    }
    let (_, i) = best?;
    let (before, after) = (rms(cum[i], i), rms(total - cum[i], b - a - i));
    let (lo, hi) = (before.min(after), before.max(after));
    if !(lo <= ratio && hi >= 3.0 * ratio) {
        return None;
    }
    // a change lasts: each half of the high side is high too (a burst in
    // one window is not a change of the machine)
    let (h0, h1) = if after > before { (i, b - a) } else { (0, i) };
    let mid = (h0 + h1) / 2;
    let halves = [
        rms(cum[mid] - cum[h0], mid - h0),
        rms(cum[h1] - cum[mid], h1 - mid),
    ];
    if halves.iter().any(|h| *h < 3.0 * ratio) {
        return None;
    }
    let k = a + i;
    Some(format!(
        "the residual changes at t ≈ {:.2} s: {before:.2}× the noise floor before, {after:.2}× \
         after. Something changed during the record (a load picked up or dropped, a part that \
         moved, a sensor knocked), which no constant effect fits: diagnose the parts apart \
         (`--from`/`--to`)",
        t[k]
    ))
}

/// Shapes of effects the catalog does not fit (or fits only in part),
/// tested on the residual `r` of coordinate `ch`: (share of the residual
/// energy explained, hint). The strongest few go into the report.
fn shape_hints(r: &[f64], ch: &crate::data::Channel) -> Vec<(f64, String)> {
    let n = r.len().min(ch.q.len()).min(ch.qd.len());
    if n < 10 {
        return Vec::new();
    }
    let name = &ch.name;
    let sign: Vec<f64> = ch.qd[..n].iter().map(|v| v.signum()).collect();
    let qm = ch.q[..n].iter().sum::<f64>() / n as f64;
    let dq: Vec<f64> = ch.q[..n].iter().map(|q| q - qm).collect();
    let mut out = Vec::new();
    let mut test = |cols: Vec<Vec<f64>>, hint: String| {
        let share = explained_share(&r[..n], &cols);
        out.push((share, hint));
    };
    test(
        vec![
            sign.clone(),
            sign.iter().zip(&dq).map(|(s, q)| s * q).collect(),
        ],
        format!(
            "friction that changes along the stroke of {name} (a Coulomb level linear in q: \
             sign(q̇)·max(0, a + b·q), `coulomb_slope` in its [[link]]; the catalog fits it only \
             where the line stays ≥ 0 over the recorded stroke)"
        ),
    );
    if let Some(tau) = &ch.tau {
        test(
            vec![
                sign.clone(),
                sign.iter().zip(tau).map(|(s, t)| s * t.abs()).collect(),
            ],
            format!(
                "friction that grows with the load on {name} (sign(q̇)·(a + μ·|τ|), seals pressed \
                 by the cylinder pressure: `coulomb` and `coulomb_load` in its [[link]])"
            ),
        );
    }
    test(
        vec![ch.qd[..n].iter().map(|v| v * v.abs()).collect()],
        format!("velocity-squared damping on {name} (`quadratic_damping` in its [[link]])"),
    );
    test(
        vec![dq.iter().map(|q| q * q * q).collect()],
        format!("a spring on {name} that stiffens or softens with deflection (`stiffness_cubic`)"),
    );
    // periodic in the position: cogging, a bent shaft, a cam
    let span = dq.iter().fold(0.0f64, |m, q| m.max(q.abs())) * 2.0;
    if span > 0.0 {
        let mut best = (0.0, 0.0);
        let mut period = span;
        while period > span / 200.0 {
            let w = std::f64::consts::TAU / period;
            let share = explained_share(
                &r[..n],
                &[
                    ch.q[..n].iter().map(|q| (w * q).sin()).collect(),
                    ch.q[..n].iter().map(|q| (w * q).cos()).collect(),
                ],
            );
            if share > best.0 {
                best = (share, period);
            }
            period *= 0.9;
        }
        if best.1 < span / 2.0 {
            out.push((
                best.0,
                format!(
                    "periodic in q of {name} with a period of {:.4} (cogging, an eccentric or bent \
                     part?; `ripple_amplitude`, `ripple_period` in its [[link]] hold one period)",
                    G(best.1)
                ),
            ));
        }
    }
    out
}

/// A residual that lives in short episodes, ten times its floor or more
/// within them and at the floor between them: something intermittent (a
/// contact, an impact, a stop). With the body
/// whose far end (twice its centre of mass from its joint) is lower in
/// every episode than it is almost anywhere between them.
fn episodes_hint(
    dynamics: &sylva_codegen::Dynamics,
    data: &Dataset,
    r: &[f64],
    floor: f64,
) -> Option<String> {
    let inner = data.interior();
    let n = r.len();
    if floor <= 0.0 || inner.len() < 100 {
        return None;
    }
    // samples beyond 3× the floor, joined across gaps of 0.1 s
    let gap = ((0.1 / data.dt.max(1e-12)).ceil() as usize).max(1);
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for k in inner.clone().filter(|&k| r[k].abs() > 3.0 * floor) {
        match runs.last_mut() {
            Some(last) if k <= last.1 + gap => last.1 = k,
            _ => runs.push((k, k)),
        }
    }
    let mut in_runs = vec![false; n];
    for &(a, b) in &runs {
        in_runs[a..=b].fill(true);
    }
    let in_run = |k: usize| in_runs[k];
    let (mut e_in, mut e_out, mut n_in, mut n_out) = (0.0, 0.0, 0usize, 0usize);
    for k in inner.clone() {
        if in_run(k) {
            e_in += r[k] * r[k];
            n_in += 1;
        } else {
            e_out += r[k] * r[k];
            n_out += 1;
        }
    }
    let share = e_in / (e_in + e_out).max(1e-300);
    let between = (e_out / n_out.max(1) as f64).sqrt() / floor;
    let coverage = n_in as f64 / inner.len() as f64;
    // (large within them: a residual near each reversal is not an episode)
    let within = (e_in / n_in.max(1) as f64).sqrt() / floor;
    if runs.len() < 3 || coverage > 0.3 || share < 0.8 || between > 1.5 || within < 10.0 {
        return None;
    }
    let longest = runs.iter().map(|&(a, b)| b - a + 1).max().unwrap_or(0) as f64 * data.dt;
    let mut hint = format!(
        "the excess comes in {} short episodes ({:.0} % of the record, {:.0} % of the residual; \
         the longest {longest:.2} s), {between:.2}× the noise floor between them: something \
         intermittent (a contact or an impact, a stop reached, a clamp slipping) that no \
         constant effect has",
        runs.len(),
        100.0 * coverage,
        100.0 * share
    );
    // the lowest point in every episode: contact with something there?
    let (q, ..) = crate::diagnose::trajectory(data);
    let m = dynamics.machine();
    let far_end = |k: usize| -> Vec<f64> {
        let poses = dynamics.body_poses(&q[k]);
        poses
            .iter()
            .zip(&m.joints)
            .map(|(p, j)| p.point(std::array::from_fn(|a| 2.0 * j.body.com[a]))[2])
            .collect()
    };
    let heights: Vec<Vec<f64>> = (0..n).map(far_end).collect();
    let mut best: Option<(f64, usize, f64)> = None;
    for (b, j) in m.joints.iter().enumerate() {
        if j.body.mass <= 0.0 || j.body.com.iter().all(|c| *c == 0.0) {
            continue;
        }
        // each episode's lowest height, and how often it is that low between them
        let top = runs
            .iter()
            .map(|&(a, e)| (a..=e).map(|k| heights[k][b]).fold(f64::INFINITY, f64::min))
            .fold(f64::NEG_INFINITY, f64::max);
        let below = inner
            .clone()
            .filter(|&k| !in_run(k) && heights[k][b] <= top)
            .count() as f64
            / n_out.max(1) as f64;
        if below < 0.1 && best.is_none_or(|x| below < x.0) {
            best = Some((below, b, top));
        }
    }
    if let Some((below, b, top)) = best {
        hint.push_str(&format!(
            "; in every episode the far end of {} (twice its centre of mass from its joint) \
             goes below z = {top:.2} m, where it is in {:.0} % of the samples between them: \
             contact with the ground or a load at that height?",
            m.joints[b].name,
            100.0 * below
        ));
    }
    Some(hint)
}

/// Coordinates whose residual stays above the noise band after the fit
/// (`before`: the nominal model's residual).
pub(super) fn unexplained(
    dynamics: &sylva_codegen::Dynamics,
    data: &Dataset,
    after: &[Vec<f64>],
    before: &[Vec<f64>],
    coords: &[CoordinateSummary],
    ratio: f64,
) -> Vec<Unexplained> {
    let n = data.t.len();
    let mut out = Vec::new();
    let conditioning = Conditioning::new(dynamics, data);
    for (c, s) in coords.iter().enumerate() {
        if !s.used || s.noise_floor <= 0.0 || s.rms_after <= ratio * s.noise_floor {
            continue;
        }
        let r: Vec<f64> = after.iter().map(|v| v[c]).collect();
        // window of largest RMS: 5 % of the record, at least 0.5 s
        let w = ((0.5 / data.dt.max(1e-12)).ceil() as usize)
            .max(n / 20)
            .clamp(1, n.max(1));
        let mut acc: f64 = r[..w.min(n)].iter().map(|x| x * x).sum();
        let mut best = (acc, 0usize);
        for k in w..n {
            acc += r[k] * r[k] - r[k - w] * r[k - w];
            if acc > best.0 {
                best = (acc, k + 1 - w);
            }
        }
        let k0 = best.1;
        let k1 = (k0 + w).min(n) - 1;
        let mut hints = Vec::new();
        let ch = &data.channels;
        if let Some(own) = ch.get(c).filter(|x| x.measured) {
            let mut shapes = shape_hints(&r, own);
            shapes.sort_by(|a, b| b.0.total_cmp(&a.0));
            for (share, hint) in shapes.into_iter().take(2) {
                if share >= 0.2 {
                    hints.push(format!("{hint}: explains {:.0} % of it", 100.0 * share));
                }
            }
        }
        // is the excess in the window alone?
        let inner = data.interior();
        let (mut out_acc, mut out_n) = (0.0, 0usize);
        for k in inner.filter(|k| *k < k0 || *k > k1) {
            out_acc += r[k] * r[k];
            out_n += 1;
        }
        let outside = (out_acc / out_n.max(1) as f64).sqrt() / s.noise_floor;
        if out_n > 0 && outside <= ratio {
            hints.push(format!(
                "outside t = {:.2}–{:.2} s the residual is {:.2}× the noise floor: the excess is \
                 in this window",
                data.t[k0], data.t[k1], outside
            ));
        }
        if let Some(h) = change_point(&r, &data.t, data.interior(), s.noise_floor, ratio) {
            // first: the other hints fit one model to both parts
            hints.insert(0, h);
        }
        if let Some(h) = conditioning.hint(k0, k1) {
            hints.push(h);
        }
        // (the nominal residual's when what was fitted explained little of
        // it: it took a share of the episodes and spread the rest between)
        let nominal: Vec<f64> = before.iter().map(|v| v[c]).collect();
        let little = s.rms_after > 0.5 * s.rms_before;
        if let Some(h) = episodes_hint(dynamics, data, &r, s.noise_floor).or_else(|| {
            little
                .then(|| episodes_hint(dynamics, data, &nominal, s.noise_floor))
                .flatten()
        }) {
            hints.push(h);
        }
        for (j, other) in ch.iter().enumerate() {
            if !other.measured {
                continue;
            }
            let sign: Vec<f64> = other.qd.iter().map(|v| v.signum()).collect();
            let absv: Vec<f64> = other.qd.iter().map(|v| v.abs()).collect();
            for (what, x) in [
                (format!("sign of q̇ {}", other.name), &sign),
                (format!("|q̇| of {}", other.name), &absv),
                (format!("q̈ of {}", other.name), &other.qdd),
                (format!("q of {}", other.name), &other.q),
            ] {
                let rho = corr(&r, x);
                if rho.abs() >= 0.3 {
                    hints.push(format!("correlates with {what} (ρ = {rho:+.2})"));
                }
            }
            if j == c {
                // concentrated at velocity reversals? (backlash, stick-slip)
                let vmax = other.qd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let (mut near, mut nn, mut far, mut nf) = (0.0, 0usize, 0.0, 0usize);
                for (x, v) in r.iter().zip(&other.qd) {
                    if v.abs() < 0.1 * vmax {
                        near += x * x;
                        nn += 1;
                    } else {
                        far += x * x;
                        nf += 1;
                    }
                }
                if nn > 10 && nf > 10 {
                    let (rn, rf) = ((near / nn as f64).sqrt(), (far / nf as f64).sqrt());
                    if rn > 2.0 * rf {
                        hints.push(format!(
                            "concentrated near velocity reversals of {} (RMS {:.3} vs {:.3} elsewhere): backlash or stick-slip?",
                            other.name,
                            G(rn),
                            G(rf)
                        ));
                    }
                }
            }
        }
        hints.truncate(6);
        let rms_w = (r[k0..=k1].iter().map(|x| x * x).sum::<f64>() / (k1 + 1 - k0) as f64).sqrt();
        out.push(Unexplained {
            coordinate: s.name.clone(),
            window: [data.t[k0], data.t[k1]],
            rms: rms_w,
            ratio_to_noise: s.rms_after / s.noise_floor,
            hints,
        });
    }
    out
}

/// Conditioning of M(q) along a recording: where it is far worse than
/// usual, the inverse dynamics amplifies the filtering error of the
/// accelerations (axes near alignment, e.g. a Hooke joint near ±90°), and
/// the noise floor, an average, can miss it.
struct Conditioning<'a> {
    dynamics: &'a sylva_codegen::Dynamics,
    data: &'a Dataset,
    median: f64,
}

impl<'a> Conditioning<'a> {
    fn new(dynamics: &'a sylva_codegen::Dynamics, data: &'a Dataset) -> Self {
        let n = data.t.len();
        let step = (n / 200).max(1);
        let mut all: Vec<f64> = (0..n)
            .step_by(step)
            .filter_map(|k| Self::at(dynamics, data, k).map(|x| x.0))
            .collect();
        all.sort_by(f64::total_cmp);
        let median = all.get(all.len() / 2).copied().unwrap_or(f64::NAN);
        Conditioning {
            dynamics,
            data,
            median,
        }
    }

    /// Condition number of M at sample `k` and the coordinate that
    /// dominates its weakest direction.
    fn at(dynamics: &sylva_codegen::Dynamics, data: &Dataset, k: usize) -> Option<(f64, usize)> {
        let q: Vec<f64> = data.channels.iter().map(|c| c.q[k]).collect();
        if q.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let m = dynamics.mass_matrix(&q);
        let dof = m.len();
        let e = nalgebra::DMatrix::from_fn(dof, dof, |i, j| m[i][j]).symmetric_eigen();
        let (lo, hi) = e
            .eigenvalues
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        let i = e.eigenvalues.iamin();
        let weakest = e.eigenvectors.column(i).iamax();
        (lo > 0.0).then_some((hi / lo, weakest))
    }

    /// A hint when M is far worse conditioned in samples `k0..=k1` than
    /// its median over the recording (20× or more).
    fn hint(&self, k0: usize, k1: usize) -> Option<String> {
        let step = ((k1 + 1 - k0) / 50).max(1);
        let (worst, k, weakest) = (k0..=k1)
            .step_by(step)
            .filter_map(|k| Self::at(self.dynamics, self.data, k).map(|(c, w)| (c, k, w)))
            .max_by(|a, b| a.0.total_cmp(&b.0))?;
        let times = worst / self.median;
        (times >= 20.0).then(|| {
            format!(
                "M(q) is nearly singular here (condition number {:.2e} at t = {:.2} s, {:.0}× \
                 its median; weakest along {}): near such a pose (joint axes close to \
                 alignment) the inverse dynamics amplifies the filtering error of q̈, which \
                 the noise floor counts only on average",
                worst,
                self.data.t[k],
                times,
                self.data
                    .channels
                    .get(weakest)
                    .map_or("?", |c| c.name.as_str())
            )
        })
    }
}

/// Prints the ranked table to the terminal.
pub fn print_table(r: &Report) {
    println!("diagnosis of {} against {}", r.model, r.data);
    println!("{}", r.verdict);
    if !r.effects.is_empty() {
        println!(
            "\n rank  {:<20}  {:<11}  {:<52}  explained",
            "effect", "where", "parameters (95 % interval)"
        );
        for (i, e) in r.effects.iter().enumerate() {
            let place = e.coordinate.as_deref().or(e.link.as_deref()).unwrap_or(
                if e.kind == "time_scale" {
                    "clock"
                } else {
                    "all tau"
                },
            );
            let ps: Vec<String> = e
                .parameters
                .iter()
                .filter(|(k, _)| !k.ends_with("_deg") || e.kind == "terrain_slope")
                .filter(|(k, _)| e.kind != "terrain_slope" || k.ends_with("_deg"))
                .map(|(k, p)| {
                    format!(
                        "{k} = {:.4} [{:.4}, {:.4}]",
                        G(p.value),
                        G(p.ci95[0]),
                        G(p.ci95[1])
                    )
                })
                .collect();
            println!(
                " {:>4}  {:<20}  {:<11}  {:<52}  {:>6.1} %",
                i + 1,
                e.kind,
                place,
                ps.join("; "),
                100.0 * e.explained_fraction
            );
        }
    }
    println!("\n coordinate   RMS before     RMS after   noise floor   after/noise");
    for c in &r.coordinates {
        if !c.used {
            println!(" {:<10}   (no known generalized force: not used)", c.name);
            continue;
        }
        println!(
            " {:<10} {:>12.4}  {:>12.4}  {:>12.4}  {:>10.2}",
            c.name,
            G(c.rms_before),
            G(c.rms_after),
            G(c.noise_floor),
            c.rms_after / c.noise_floor.max(1e-300)
        );
    }
    for u in &r.unexplained {
        println!(
            "\n unexplained on {}: {:.2}× the noise floor, largest in t = {:.2}–{:.2} s (RMS {:.4})",
            u.coordinate,
            u.ratio_to_noise,
            u.window[0],
            u.window[1],
            G(u.rms)
        );
        for h in &u.hints {
            println!("   - {h}");
        }
    }
    // what the diagnosis itself noted (the loader's notes are in the JSON)
    let own = r.notes.get(r.loader_notes..).unwrap_or_default();
    if !own.is_empty() {
        println!("\nnotes:");
        for n in own {
            println!(" - {n}");
        }
    }
    if !r.effects.is_empty() {
        println!("\nTOML to add (or run with --apply):");
        for e in &r.effects {
            println!("{}\n", e.toml);
        }
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Writes a self-contained HTML report with inline SVG plots.
pub fn write_html(r: &Report, plots: &[(String, String)]) -> String {
    let mut h = String::from(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>sylva diagnosis</title>\
         <style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}\
         td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}th{background:#eee}\
         td.l{text-align:left}pre{background:#f6f6f6;padding:8px}</style></head><body>",
    );
    h += &format!(
        "<h1>Diagnosis of {}</h1><p>data: {}</p><p><b>{}</b></p>",
        esc(&r.model),
        esc(&r.data),
        esc(&r.verdict)
    );
    h += "<h2>Effects (ranked)</h2><table><tr><th>#</th><th>effect</th><th>where</th><th>parameters (95 % interval)</th><th>explained</th></tr>";
    for (i, e) in r.effects.iter().enumerate() {
        let ps: Vec<String> = e
            .parameters
            .iter()
            .map(|(k, p)| {
                format!(
                    "{k} = {:.5} [{:.5}, {:.5}]",
                    G(p.value),
                    G(p.ci95[0]),
                    G(p.ci95[1])
                )
            })
            .collect();
        h += &format!(
            "<tr><td>{}</td><td class=l>{}</td><td class=l>{}</td><td class=l>{}</td><td>{:.1} %</td></tr>",
            i + 1,
            esc(&e.kind),
            esc(e.coordinate.as_deref().or(e.link.as_deref()).unwrap_or(
                if e.kind == "time_scale" {
                    "clock"
                } else {
                    "all tau"
                }
            )),
            esc(&ps.join("<br>")).replace("&lt;br&gt;", "<br>"),
            100.0 * e.explained_fraction
        );
    }
    h += "</table><h2>Residual per coordinate</h2><table><tr><th>coordinate</th><th>RMS before</th><th>RMS after</th><th>noise floor</th><th>after / noise</th></tr>";
    for c in &r.coordinates {
        h += &format!(
            "<tr><td class=l>{}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td><td>{:.2}</td></tr>",
            esc(&c.name),
            G(c.rms_before),
            G(c.rms_after),
            G(c.noise_floor),
            c.rms_after / c.noise_floor.max(1e-300)
        );
    }
    h += "</table>";
    if !r.unexplained.is_empty() {
        h += "<h2>Unexplained</h2><ul>";
        for u in &r.unexplained {
            h += &format!(
                "<li>{}: {:.2}× noise floor, largest in t = {:.2}–{:.2} s<ul>{}</ul></li>",
                esc(&u.coordinate),
                u.ratio_to_noise,
                u.window[0],
                u.window[1],
                u.hints
                    .iter()
                    .map(|x| format!("<li>{}</li>", esc(x)))
                    .collect::<String>()
            );
        }
        h += "</ul>";
    }
    if !r.rejected.is_empty() {
        h += "<h2>Considered and rejected</h2><ul>";
        for x in &r.rejected {
            h += &format!(
                "<li>{} at {}: {}</li>",
                esc(&x.kind),
                esc(&x.coordinate),
                esc(&x.reason)
            );
        }
        h += "</ul>";
    }
    if !r.effects.is_empty() {
        h += "<h2>TOML to add</h2>";
        for e in &r.effects {
            h += &format!("<pre>{}</pre>", esc(&e.toml));
        }
    }
    h += "<h2>Plots</h2>";
    for (title, svg) in plots {
        h += &format!("<h3>{}</h3>{}", esc(title), svg);
    }
    h += "</body></html>";
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gaussian-looking noise of RMS 1 (a fixed pseudo-random sequence).
    fn noise(n: usize) -> Vec<f64> {
        let mut x = 12345u64;
        (0..n)
            .map(|_| {
                let mut s = 0.0;
                for _ in 0..12 {
                    x = x
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    s += (x >> 11) as f64 / (1u64 << 53) as f64;
                }
                s - 6.0
            })
            .collect()
    }

    /// A residual at the floor that grows 20× at t = 4 s of 10 is named
    /// as a change at 4 s; one whose excess is a single burst, or that is
    /// uniformly high, is not (no change of the machine shows there).
    #[test]
    fn change_point_named_only_for_a_lasting_change() {
        let n = 1000;
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
        let base = noise(n);
        let step: Vec<f64> = base
            .iter()
            .enumerate()
            .map(|(k, x)| if k >= 400 { 20.0 * x } else { *x })
            .collect();
        let h = change_point(&step, &t, 0..n, 1.0, 1.5).expect("a change");
        let at: f64 = h
            .split("t ≈ ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!((at - 4.0).abs() <= 0.1, "{h}");
        // a burst over 5 % of the record at its end
        let burst: Vec<f64> = base
            .iter()
            .enumerate()
            .map(|(k, x)| if k >= 950 { 20.0 * x } else { *x })
            .collect();
        assert_eq!(change_point(&burst, &t, 0..n, 1.0, 1.5), None);
        let high: Vec<f64> = base.iter().map(|x| 20.0 * x).collect();
        assert_eq!(change_point(&high, &t, 0..n, 1.0, 1.5), None);
    }

    /// FERIC's Hooke joint at ±90° (its head swung up to horizontal) makes M
    /// nearly singular (independently: the smallest eigenvalue falls from
    /// ~1300 to ~13 kg·m²): the hint names the window, not the rest.
    #[test]
    fn near_singular_mass_matrix_is_named_only_where_it_is() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml");
        let machine = sylva_codegen::load_machine(std::path::Path::new(path)).expect("feric");
        let model = crate::InterpretedModel::from_machine(machine.clone());
        let mut csv = String::from(
            "t,q.bounce,q.pitch,q.roll,q.swing,q.boom,q.stick,q.pin,q.head,tau.swing,tau.boom,tau.stick\n",
        );
        let dt = 0.01;
        for k in 0..400 {
            let t = k as f64 * dt;
            // the head swings up to 90° at t = 2 s
            let head = std::f64::consts::FRAC_PI_2 * (std::f64::consts::PI * t / 4.0).sin();
            let swing = 0.3 * (0.7 * t).sin();
            csv += &format!("{t},0,0,0,{swing},0,0,0,{head},0,0,0\n");
        }
        let data =
            crate::data::load_csv_reader(csv.as_bytes(), "sweep.csv", &model, &Default::default())
                .expect("loads");
        let dynamics = sylva_codegen::Dynamics::new(machine);
        let c = Conditioning::new(&dynamics, &data);
        let at = |t: f64| {
            data.t
                .iter()
                .position(|x| (*x - t).abs() < 0.5 * dt)
                .expect("sample")
        };
        let near = c
            .hint(at(1.8), at(2.2))
            .expect("a hint at the singular pose");
        assert!(
            near.contains("nearly singular") && near.contains("weakest along pin"),
            "{near}"
        );
        assert_eq!(c.hint(at(0.3), at(0.8)), None);
    }
}
