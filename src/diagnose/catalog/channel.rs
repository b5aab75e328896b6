//! Errors of the torque channels themselves: a gain, a gain along the
//! stroke, cross-talk, hysteresis, a delay, a drift.

use super::{Channels, Context};
use crate::diagnose::regressors::{
    Candidate, EffectKind, best_match, crosstalk_target, hysteresis_shape, only_best,
    saturation_shape,
};

/// Candidates of the torque channels themselves: a gain per measured
/// actuated channel (Δτ = (gain − 1)·τ_model) and one delay shared by all
/// of them (Δτ = −delay·dτ/dt, from the measured torque), and a gain
/// changing along the stroke (Δτ = slope·q·τ_model). `tau_model` is the
/// model's generalized force per sample; `tau` the measured channels, `q`
/// the positions per sample.
pub(super) fn sensor_candidates(cx: &Context) -> Vec<Candidate> {
    let Context {
        layout,
        residual,
        opts,
        ..
    } = *cx;
    let Channels {
        names,
        tau,
        tau_model,
        actuated,
    } = cx.channels;
    let (q, dt) = (cx.traj.q, cx.traj.dt);
    let mut out = Vec::new();
    let measured: Vec<usize> = (0..names.len())
        .filter(|&c| actuated[c] && tau[c].is_some() && layout.row_of(c).is_some())
        .collect();
    for &c in &measured {
        // (each on its own: a refit may want the slope without the gain)
        if opts.wants(EffectKind::TauGain, &names[c])
            && let Some(col) = layout.single(c, |k| tau_model[k][c])
        {
            out.push(Candidate::single(
                EffectKind::TauGain,
                names[c].clone(),
                "gain_excess",
                col,
                None,
                c,
            ));
        }
        if opts.wants(EffectKind::TauGainSlope, &names[c])
            && let Some(col) = layout.single(c, |k| q[k][c] * tau_model[k][c])
        {
            out.push(Candidate::single(
                EffectKind::TauGainSlope,
                names[c].clone(),
                "gain_slope",
                col,
                None,
                c,
            ));
        }
        // a share of another channel's force read as well (cross-talk)
        for &from in measured.iter().filter(|&&f| f != c) {
            let target = crosstalk_target(&names[c], &names[from]);
            if opts.wants(EffectKind::TauCrosstalk, &target)
                && let Some(col) = layout.single(c, |k| tau_model[k][from])
            {
                out.push(Candidate::single(
                    EffectKind::TauCrosstalk,
                    target,
                    "crosstalk",
                    col,
                    None,
                    c,
                ));
            }
        }
    }

    // hysteresis of the channel: a loop's width from a grid of shares of
    // the channel's spread, or the settled one
    for &c in &measured {
        let Some(t) = tau[c] else { continue };
        if !opts.wants(EffectKind::TauHysteresis, &names[c]) {
            continue;
        }
        let widths = match opts.hysteresis_at.iter().find(|x| x.0 == names[c]) {
            Some(x) => vec![x.1],
            None => {
                let n = t.len().max(1) as f64;
                let mean = t.iter().sum::<f64>() / n;
                let std = (t.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
                HYSTERESIS_SHARES
                    .iter()
                    .map(|s| s * std)
                    .filter(|w| *w > 0.0)
                    .collect()
            }
        };
        let mut columns = Vec::new();
        for w in widths {
            let shape = hysteresis_shape(t, w);
            if let Some(col) = layout.single(c, |k| shape[k]) {
                columns.push((best_match(&col, residual), w, col));
            }
        }
        for (_, w, col) in only_best(opts, columns, |x| x.0) {
            out.push(Candidate::single(
                EffectKind::TauHysteresis,
                names[c].clone(),
                "hysteresis",
                col,
                Some(("hysteresis_width", w)),
                c,
            ));
        }
    }

    // saturation towards the end of the channel's range: the knee from
    // shares of the largest |τ| it read, or the settled one
    for &c in &measured {
        let Some(t) = tau[c] else { continue };
        if !opts.wants(EffectKind::TauSaturation, &names[c]) {
            continue;
        }
        // the knee is looked for below 0.95× the second-highest peak of five
        // parts of the record: beyond it, the column lives in two of them at
        // least (the selection's blocked cross-validation cannot predict an
        // effect that lives in one part only)
        let mut peaks: Vec<f64> = t
            .chunks(t.len().div_ceil(5).max(1))
            .map(|p| p.iter().fold(0.0, |m: f64, v| m.max(v.abs())))
            .collect();
        peaks.sort_by(|a, b| b.total_cmp(a));
        let peak = 0.95 * peaks.get(1).copied().unwrap_or(0.0);
        if !(peak > 0.0 && peak.is_finite()) {
            continue;
        }
        // reads less than the force: −c·shape, c > 0
        let column = |k: f64| {
            let shape = saturation_shape(t, k);
            layout.single(c, |i| -shape[i])
        };
        let knee = match opts.saturation_at.iter().find(|x| x.0 == names[c]) {
            Some(x) => x.1,
            None => {
                let matched = |k: f64| column(k).map_or(0.0, |col| best_match(&col, residual));
                let grid = SATURATION_KNEES.map(|s| s * peak);
                let Some((k, v)) = grid
                    .iter()
                    .map(|&k| (k, matched(k)))
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                else {
                    continue;
                };
                // between the grid's neighbours
                let (x, xv) = crate::diagnose::sling::golden(
                    matched,
                    ((k - 0.05 * peak).max(0.0), (k + 0.05 * peak).min(peak)),
                    12,
                );
                if xv > v { x } else { k }
            }
        };
        if let Some(col) = column(knee) {
            out.push(Candidate::single(
                EffectKind::TauSaturation,
                names[c].clone(),
                "saturation",
                col,
                Some(("saturation_knee", knee)),
                c,
            ));
        }
    }

    let any_delay = opts.wants(EffectKind::TauDelay, "tau")
        || measured
            .iter()
            .any(|&c| opts.wants(EffectKind::TauDelay, &names[c]));
    if !measured.is_empty() && any_delay && layout.samples > 2 {
        let n = layout.samples;
        let rates: Vec<Option<Vec<f64>>> = (0..names.len())
            .map(|c| match (measured.contains(&c), tau[c]) {
                (true, Some(t)) => Some(crate::data::correct::rates(t, dt).0),
                _ => None,
            })
            .collect();
        let rate: Vec<Vec<f64>> = (0..n)
            .map(|k| {
                rates
                    .iter()
                    .map(|r| r.as_ref().map_or(0.0, |r| -r[k]))
                    .collect()
            })
            .collect();
        // one channel's own delay too, where channels could differ
        for &c in measured.iter().filter(|_| measured.len() > 1) {
            if opts.wants(EffectKind::TauDelay, &names[c])
                && let Some(col) = layout.single(c, |k| rate[k][c])
            {
                out.push(Candidate::single(
                    EffectKind::TauDelay,
                    names[c].clone(),
                    "delay",
                    col,
                    None,
                    c,
                ));
            }
        }
        if !opts.wants(EffectKind::TauDelay, "tau") {
            return out;
        }
        out.push(Candidate {
            kind: EffectKind::TauDelay,
            target: "tau".into(),
            params: vec!["delay".into()],
            cols: vec![layout.stack(&rate)],
            setting: None,
            coords: measured,
            extra: Vec::new(),
            take_up_s: None,
            shape: Vec::new(),
        });
    }
    out
}

/// Saturation knees tried, as shares of 0.95× the second-highest |τ| of five
/// parts of the record.
const SATURATION_KNEES: [f64; 7] = [0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95];

/// Hysteresis widths tried, as shares of the channel's standard deviation.
const HYSTERESIS_SHARES: [f64; 4] = [0.003, 0.01, 0.03, 0.1];

/// Torque-drift candidates, one per measured actuated torque: t − t_mid on
/// that channel (the mean of a drift is an offset), through the filter the
/// torque went through (a truncated kernel bends a ramp at the ends).
pub(super) fn drift_candidates(cx: &Context) -> Vec<Candidate> {
    let Context {
        traj, layout, opts, ..
    } = *cx;
    let Channels {
        names,
        tau,
        actuated,
        ..
    } = cx.channels;
    let mut out = Vec::new();
    let mid = (layout.samples.max(1) - 1) as f64 / 2.0;
    for c in 0..names.len() {
        let wanted = actuated[c]
            && tau[c].is_some()
            && layout.row_of(c).is_some()
            && opts.wants(EffectKind::TauDrift, &names[c]);
        if !wanted {
            continue;
        }
        let ramp = traj.seen(
            c,
            (0..layout.samples)
                .map(|k| (k as f64 - mid) * traj.dt)
                .collect(),
        );
        if let Some(col) = layout.single(c, |k| ramp[k]) {
            out.push(Candidate::single(
                EffectKind::TauDrift,
                names[c].clone(),
                "drift",
                col,
                None,
                c,
            ));
        }
    }
    out
}
