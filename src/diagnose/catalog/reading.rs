//! Errors of the angle readings: a sensor offset, a gain, a delay, a
//! drive read at its motor side (compliance), a logger's clock. Each is a
//! combination of the model's partials in the reading's coordinate.

use super::Context;
use crate::diagnose::regressors::{
    Candidate, EffectKind, best_match, only_best, settling_shape, state_derivative, warmup_times,
};
use rayon::prelude::*;
use sylva_codegen::{JointKind, Role};

/// Angle-drift candidates, one per actuated or passive coordinate with a
/// measured position: the reading's zero moves by δ(1 − e^(−t/T)) from the
/// record's start, so the model is off by −∂τ/∂q_c · δ(1 − e^(−t/T)) (the
/// rates' share, δ/T at most, left out), with T·∂/∂T of it as a second
/// column; T from the warm-up grid, the best for the residual (or the
/// settled one).
pub(super) fn angle_drift_candidates(cx: &Context) -> Vec<Candidate> {
    let Context {
        traj,
        layout,
        residual,
        opts,
        ..
    } = *cx;
    let mut out = Vec::new();
    if layout.samples < 8 {
        return out;
    }
    for (c, j) in cx.links(EffectKind::AngleDrift) {
        let mut columns = Vec::new();
        for t in warmup_times(
            opts,
            EffectKind::AngleDrift,
            &j.name,
            layout.samples,
            traj.dt,
        ) {
            let [w, dw] = settling_shape(layout.samples, traj.dt, t);
            let [a, b] =
                [&w, &dw].map(|s| cx.reading_column(c, [true, false, false], |k| [s[k], 0.0, 0.0]));
            columns.push((best_match(&a, residual), t, a, b));
        }
        for (_, t, a, b) in only_best(opts, columns, |x| x.0) {
            out.push(Candidate {
                kind: EffectKind::AngleDrift,
                target: j.name.clone(),
                params: vec!["angle_drift".into(), "time_constant_shift".into()],
                cols: vec![a, b],
                setting: Some(("time_constant".into(), t)),
                coords: vec![c, c],
                extra: Vec::new(),
                take_up_s: None,
                shape: Vec::new(),
            });
        }
    }
    out
}

/// Sensor-offset candidates of revolute link coordinates: Δτ = −∂τ/∂q_c · δ.
pub(super) fn offset_candidates(cx: &Context) -> Vec<Candidate> {
    let Context { dynamics, opts, .. } = *cx;
    let mut out = Vec::new();
    for c in 0..dynamics.free().len() {
        let j = cx.joint(c);
        if matches!(j.role, Role::SpringDamper { .. })
            || j.kind != JointKind::Revolute
            || !opts.wants(EffectKind::SensorOffset, &j.name)
        {
            continue;
        }
        out.push(Candidate::single(
            EffectKind::SensorOffset,
            j.name.clone(),
            "sensor_offset",
            cx.reading_column(c, [true, false, false], |_| [1.0, 0.0, 0.0]),
            None,
            c,
        ));
    }
    out
}

/// Angle-gain candidates, one per actuated or passive joint with measured
/// positions: the channel reads (1 + γ) q, so the model evaluated at the
/// measured state is off by Δτ = −γ (∂τ/∂q_c q + ∂τ/∂q̇_c q̇ + ∂τ/∂q̈_c q̈)
/// (first order; the data are divided by 1 + γ when it is undone).
pub(super) fn angle_gain_candidates(cx: &Context) -> Vec<Candidate> {
    let Context { traj, layout, .. } = *cx;
    let n = layout.samples;
    let mut out = Vec::new();
    for (c, j) in cx.links(EffectKind::AngleGain) {
        let rms = (traj.q.iter().map(|q| q[c] * q[c]).sum::<f64>() / n.max(1) as f64).sqrt();
        if !(rms > 0.0 && rms.is_finite()) {
            continue;
        }
        let col = cx.reading_column(c, [true; 3], |k| {
            [traj.q[k][c], traj.qd[k][c], traj.qdd[k][c]]
        });
        out.push(Candidate::single(
            EffectKind::AngleGain,
            j.name.clone(),
            "gain",
            col,
            None,
            c,
        ));
    }
    out
}

/// Angle-delay candidates, one per actuated or passive joint with a
/// measured position: the channel reads the coordinate `delay` s late, so
/// the model sees its state at t − delay and is off by Δτ = delay ·
/// (∂τ/∂q_c q̇_c + ∂τ/∂q̇_c q̈_c + ∂τ/∂q̈_c q⃛_c) on every coordinate (first
/// order; the jerk by central differences of q̈).
pub(super) fn angle_delay_candidates(cx: &Context) -> Vec<Candidate> {
    let Context { traj, layout, .. } = *cx;
    let n = layout.samples;
    let mut out = Vec::new();
    if n < 3 {
        return out;
    }
    for (c, j) in cx.links(EffectKind::AngleDelay) {
        let qdd: Vec<f64> = traj.qdd.iter().map(|x| x[c]).collect();
        let (jerk, _) = crate::data::correct::rates(&qdd, traj.dt);
        let rms = (traj.qd.iter().map(|x| x[c] * x[c]).sum::<f64>() / n as f64).sqrt();
        if !(rms > 0.0 && rms.is_finite()) {
            continue;
        }
        // a reading −delay·(q̇, q̈, q⃛) off
        let col = cx.reading_column(c, [true; 3], |k| {
            [-traj.qd[k][c], -traj.qdd[k][c], -jerk[k]]
        });
        out.push(Candidate::single(
            EffectKind::AngleDelay,
            j.name.clone(),
            "delay",
            col,
            None,
            c,
        ));
    }
    out
}

/// The clock candidate: the samples were taken 1 + γ times faster than
/// stamped, so the file's rates are the machine's over 1 + γ and the model
/// evaluated at them is off by Δτ = γ (∂τ/∂q̇ · q̇ + 2 ∂τ/∂q̈ · q̈), over all
/// coordinates at once (one directional derivative of the whole model, by
/// central differences).
pub(super) fn time_scale_candidates(cx: &Context) -> Vec<Candidate> {
    let Context {
        dynamics,
        traj,
        layout,
        opts,
        ..
    } = *cx;
    if !opts.wants(EffectKind::TimeScale, "clock") || layout.samples < 3 {
        return Vec::new();
    }
    let h = 1e-6;
    let per: Vec<Vec<f64>> = (0..layout.samples)
        .into_par_iter()
        .map(|k| {
            // measured rate columns are the machine's already
            let derived = |c: usize| {
                !matches!(
                    traj.smooth.get(c),
                    Some(crate::data::DerivativeSource::Measured)
                )
            };
            state_derivative(dynamics, traj, k, h, |s, _, qd, qdd| {
                for c in (0..qd.len()).filter(|&c| derived(c)) {
                    qd[c] *= 1.0 + s;
                    qdd[c] *= 1.0 + 2.0 * s;
                }
            })
        })
        .collect();
    let col = layout.stack(&per);
    if col.iter().all(|v| *v == 0.0) {
        return Vec::new();
    }
    vec![Candidate {
        kind: EffectKind::TimeScale,
        target: "clock".into(),
        params: vec!["time_scale".into()],
        cols: vec![col],
        setting: None,
        coords: Vec::new(),
        extra: Vec::new(),
        take_up_s: None,
        shape: Vec::new(),
    }]
}

/// Drive-compliance candidates, one per actuated joint with a measured
/// torque: the measured angle is the drive side and the link is
/// δ = compliance · τ behind it, so the model evaluated at the measured
/// state is off by Δτ = −compliance · (∂τ/∂q_c τ + ∂τ/∂q̇_c τ̇ + ∂τ/∂q̈_c τ̈)
/// on every coordinate (one directional derivative of the whole model, by
/// central differences). τ is the measured channel (filtered with the
/// state), its rates by central differences.
pub(super) fn compliance_candidates(cx: &Context) -> Vec<Candidate> {
    let Context {
        dynamics,
        traj,
        layout,
        opts,
        ..
    } = *cx;
    let tau = cx.channels.tau;
    let m = dynamics.machine();
    let free = dynamics.free();
    let n = layout.samples;
    let mut out = Vec::new();
    if n < 3 {
        return out;
    }
    for (c, &i) in free.iter().enumerate() {
        let j = &m.joints[i];
        let Some(t) = tau.get(c).copied().flatten() else {
            continue;
        };
        if !matches!(j.role, Role::Actuated)
            || layout.row_of(c).is_none()
            || !opts.wants(EffectKind::DriveCompliance, &j.name)
        {
            continue;
        }
        let rms = (t.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
        if !(rms > 0.0 && rms.is_finite()) {
            continue;
        }
        let (rate, accel) = crate::data::correct::rates(t, traj.dt);
        let col = cx.reading_column(c, [true; 3], |k| [t[k], rate[k], accel[k]]);
        out.push(Candidate::single(
            EffectKind::DriveCompliance,
            j.name.clone(),
            "compliance",
            col,
            None,
            c,
        ));
    }
    out
}
