//! Simulation error: the model replayed over the recording in short windows.
//!
//! Coordinates whose generalized force is known (actuated with a `tau`
//! column, passive and spring–damper ones with 0) are integrated with RK4 from
//! the measured state at the start of each window, driven by the measured
//! forces. Measured coordinates whose force is unknown (actuated, no `tau`
//! column) follow the data (prescribed motion). Coordinates that were not
//! measured are integrated continuously across windows, since there is no
//! measured state to restart them from; they start at rest in the nearest
//! stable static equilibrium (a hanging head hangs). If their force is unknown
//! too they are held at 0. Windows cover the interior of the record
//! (see `Dataset::interior`), where the measured velocities are centred SG
//! estimates.

use crate::data::Dataset;
use crate::model::Model;

/// What the replay produced.
pub(crate) struct Replay {
    /// Simulated positions `[coord][sample]` (the data's values for
    /// prescribed coordinates; NaN where the integration diverged).
    pub q: Vec<Vec<f64>>,
    /// Simulated velocities.
    pub qd: Vec<Vec<f64>>,
    /// Simulated accelerations.
    pub qdd: Vec<Vec<f64>>,
    /// Coordinates that were integrated.
    pub free: Vec<bool>,
    /// Samples that start a window (error 0 by construction).
    pub start: Vec<bool>,
    /// Number of windows.
    pub windows: usize,
    /// Start times of windows where the integration diverged.
    pub diverged: Vec<f64>,
    /// RK4 steps per sample.
    pub substeps: usize,
}

/// Kinematic source of a coordinate that is not integrated.
#[derive(Clone, Copy, PartialEq)]
enum Kin {
    Free,
    Prescribed,
    Held,
}

/// Replays `model` over `data`; `force[c]` is the known generalized force of
/// coordinate c (None when unknown). `window` in samples, `max_step` in s.
pub(crate) fn replay(
    model: &dyn Model,
    data: &Dataset,
    force: &[Option<Vec<f64>>],
    window: usize,
    max_step: f64,
) -> Replay {
    let n = data.len();
    let dof = model.dof();
    let kin: Vec<Kin> = (0..dof)
        .map(|c| match (&force[c], data.channels[c].measured) {
            (Some(_), _) => Kin::Free,
            (None, true) => Kin::Prescribed,
            (None, false) => Kin::Held,
        })
        .collect();
    let free_idx: Vec<usize> = (0..dof).filter(|&c| kin[c] == Kin::Free).collect();
    let nf = free_idx.len();
    let substeps = ((data.dt / max_step).ceil() as usize).max(1);
    let h = data.dt / substeps as f64;
    let mut out = Replay {
        q: vec![vec![f64::NAN; n]; dof],
        qd: vec![vec![f64::NAN; n]; dof],
        qdd: vec![vec![f64::NAN; n]; dof],
        free: kin.iter().map(|k| *k == Kin::Free).collect(),
        start: vec![false; n],
        windows: 0,
        diverged: Vec::new(),
        substeps,
    };
    // Non-integrated coordinates: copy the data (or zeros).
    for (c, &kc) in kin.iter().enumerate() {
        if kc != Kin::Free {
            let ch = &data.channels[c];
            let held = kc == Kin::Held;
            for k in 0..n {
                out.q[c][k] = if held { 0.0 } else { ch.q[k] };
                out.qd[c][k] = if held { 0.0 } else { ch.qd[k] };
                out.qdd[c][k] = if held { 0.0 } else { ch.qdd[k] };
            }
        }
    }
    if nf == 0 || n < 2 {
        return out;
    }

    // Workspace.
    let kinematic = free_idx.len() < dof;
    let mut qf = vec![0.0; dof];
    let mut qdf = vec![0.0; dof];
    let mut qddk = vec![0.0; dof];
    let mut tau = vec![0.0; dof];
    let mut bias = vec![0.0; dof];
    let mut mm = vec![0.0; dof * dof];
    let mut acc_full = vec![0.0; dof];
    let lerp = |v: &[f64], s: f64| -> f64 {
        let k = (s.floor() as usize).min(n - 2);
        let f = s - k as f64;
        v[k] * (1.0 - f) + v[k + 1] * f
    };
    // q̈ of the free coordinates at fractional sample s and state (x, v).
    let mut accel = |s: f64, x: &[f64], v: &[f64], a: &mut [f64]| -> bool {
        for c in 0..dof {
            match kin[c] {
                Kin::Free => {
                    qddk[c] = 0.0;
                    tau[c] = lerp(force[c].as_deref().unwrap_or(&[]), s);
                }
                Kin::Prescribed => {
                    let ch = &data.channels[c];
                    qf[c] = lerp(&ch.q, s);
                    qdf[c] = lerp(&ch.qd, s);
                    qddk[c] = lerp(&ch.qdd, s);
                    tau[c] = 0.0;
                }
                Kin::Held => {
                    qf[c] = 0.0;
                    qdf[c] = 0.0;
                    qddk[c] = 0.0;
                    tau[c] = 0.0;
                }
            }
        }
        for (i, &c) in free_idx.iter().enumerate() {
            qf[c] = x[i];
            qdf[c] = v[i];
        }
        if !kinematic {
            if model
                .forward_dynamics(&qf, &qdf, &tau, &mut acc_full)
                .is_err()
            {
                return false;
            }
            for (i, &c) in free_idx.iter().enumerate() {
                a[i] = acc_full[c];
            }
        } else {
            // M_FF q̈_F = τ_F − [V + G + F + M_FP q̈_P]_F
            if model.inverse_dynamics(&qf, &qdf, &qddk, &mut bias).is_err()
                || model.mass_matrix(&qf, &mut mm).is_err()
            {
                return false;
            }
            let mut mff = vec![0.0; nf * nf];
            let mut rhs = vec![0.0; nf];
            for (i, &ci) in free_idx.iter().enumerate() {
                rhs[i] = tau[ci] - bias[ci];
                for (j, &cj) in free_idx.iter().enumerate() {
                    mff[i * nf + j] = mm[ci * dof + cj];
                }
            }
            if !solve_in_place(&mut mff, &mut rhs, nf) {
                return false;
            }
            a.copy_from_slice(&rhs);
        }
        a.iter().all(|v| v.is_finite())
    };

    let mut x: Vec<f64> = vec![0.0; nf];
    let mut v: Vec<f64> = vec![0.0; nf];
    let (mut k1x, mut k1v, mut k2x, mut k2v, mut k3x, mut k3v, mut k4x, mut k4v) = (
        vec![0.0; nf],
        vec![0.0; nf],
        vec![0.0; nf],
        vec![0.0; nf],
        vec![0.0; nf],
        vec![0.0; nf],
        vec![0.0; nf],
        vec![0.0; nf],
    );
    let mut a0 = vec![0.0; nf];
    let mut xt = vec![0.0; nf];
    let mut vt = vec![0.0; nf];
    let window = window.max(2);
    // Start where the derivatives come from centred fits: the first and last
    // samples' velocities are the least accurate.
    let interior = data.interior();
    let mut k0 = interior.start;
    let last = interior.end.saturating_sub(1).max(k0);
    while k0 < last {
        let k_end = (k0 + window).min(last);
        out.windows += 1;
        out.start[k0] = true;
        if out.windows == 1 || x.iter().any(|z| !z.is_finite()) {
            // Unmeasured free coordinates start at rest in a stable static
            // equilibrium, given the measured coordinates.
            let eq = equilibrium(model, data, &kin, force, k0);
            for (i, &c) in free_idx.iter().enumerate() {
                if !data.channels[c].measured {
                    x[i] = eq[c];
                    v[i] = 0.0;
                }
            }
        }
        for (i, &c) in free_idx.iter().enumerate() {
            let ch = &data.channels[c];
            if ch.measured || !x[i].is_finite() || !v[i].is_finite() {
                x[i] = if ch.measured { ch.q[k0] } else { 0.0 };
                v[i] = if ch.measured { ch.qd[k0] } else { 0.0 };
            }
        }
        let mut ok = true;
        for k in k0..k_end {
            if !accel(k as f64, &x, &v, &mut a0) {
                ok = false;
                break;
            }
            for (i, &c) in free_idx.iter().enumerate() {
                out.q[c][k] = x[i];
                out.qd[c][k] = v[i];
                out.qdd[c][k] = a0[i];
            }
            for sub in 0..substeps {
                let s = k as f64 + sub as f64 / substeps as f64;
                let ds = 1.0 / substeps as f64;
                // k1
                if sub == 0 {
                    k1v.copy_from_slice(&a0);
                } else if !accel(s, &x, &v, &mut k1v) {
                    ok = false;
                    break;
                }
                k1x.copy_from_slice(&v);
                for i in 0..nf {
                    xt[i] = x[i] + 0.5 * h * k1x[i];
                    vt[i] = v[i] + 0.5 * h * k1v[i];
                }
                k2x.copy_from_slice(&vt);
                ok &= accel(s + 0.5 * ds, &xt, &vt, &mut k2v);
                for i in 0..nf {
                    xt[i] = x[i] + 0.5 * h * k2x[i];
                    vt[i] = v[i] + 0.5 * h * k2v[i];
                }
                k3x.copy_from_slice(&vt);
                ok &= accel(s + 0.5 * ds, &xt, &vt, &mut k3v);
                for i in 0..nf {
                    xt[i] = x[i] + h * k3x[i];
                    vt[i] = v[i] + h * k3v[i];
                }
                k4x.copy_from_slice(&vt);
                ok &= accel(s + ds, &xt, &vt, &mut k4v);
                if !ok {
                    break;
                }
                for i in 0..nf {
                    x[i] += h / 6.0 * (k1x[i] + 2.0 * k2x[i] + 2.0 * k3x[i] + k4x[i]);
                    v[i] += h / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
                }
                if x.iter().chain(&v).any(|z| !z.is_finite() || z.abs() > 1e9) {
                    ok = false;
                    break;
                }
            }
            if !ok {
                break;
            }
        }
        if ok {
            // The window's last sample (the next window's start for measured
            // coordinates) keeps this window's state.
            if accel(k_end as f64, &x, &v, &mut a0) {
                for (i, &c) in free_idx.iter().enumerate() {
                    out.q[c][k_end] = x[i];
                    out.qd[c][k_end] = v[i];
                    out.qdd[c][k_end] = a0[i];
                }
            }
        } else {
            out.diverged.push(data.t[k0]);
            for &c in &free_idx {
                for k in k0..=k_end {
                    out.q[c][k] = f64::NAN;
                    out.qd[c][k] = f64::NAN;
                    out.qdd[c][k] = f64::NAN;
                }
            }
            x.iter_mut().for_each(|z| *z = f64::NAN);
        }
        k0 = k_end;
    }
    out
}

/// Static equilibrium of the unmeasured, integrated coordinates at sample
/// `k`: Newton on `τ_model(q, 0, 0) = τ_known` from several starting points
/// (0 and, for up to two such coordinates, quarter turns), keeping solutions
/// whose stiffness matrix is positive definite; the one nearest to 0 wins.
/// Falls back to 0.
fn equilibrium(
    model: &dyn Model,
    data: &Dataset,
    kin: &[Kin],
    force: &[Option<Vec<f64>>],
    k: usize,
) -> Vec<f64> {
    let dof = model.dof();
    let unknown: Vec<usize> = (0..dof)
        .filter(|&c| kin[c] == Kin::Free && !data.channels[c].measured)
        .collect();
    let mut base = vec![0.0; dof];
    for (b, ch) in base.iter_mut().zip(&data.channels) {
        if ch.measured {
            *b = ch.q[k];
        }
    }
    if unknown.is_empty() {
        return base;
    }
    let nu = unknown.len();
    let zeros = vec![0.0; dof];
    let mut tau = vec![0.0; dof];
    let residual = |qu: &[f64], tau: &mut Vec<f64>| -> Option<Vec<f64>> {
        let mut q = base.clone();
        for (i, &c) in unknown.iter().enumerate() {
            q[c] = qu[i];
        }
        model.inverse_dynamics(&q, &zeros, &zeros, tau).ok()?;
        Some(
            unknown
                .iter()
                .map(|&c| tau[c] - force[c].as_ref().map_or(0.0, |f| f[k]))
                .collect(),
        )
    };
    let offsets = [
        0.0,
        std::f64::consts::FRAC_PI_2,
        -std::f64::consts::FRAC_PI_2,
        std::f64::consts::PI,
    ];
    let mut starts: Vec<Vec<f64>> = vec![vec![0.0; nu]];
    if nu <= 2 {
        starts.clear();
        let combos = offsets.len().pow(nu as u32);
        for idx in 0..combos {
            let mut s = Vec::with_capacity(nu);
            let mut r = idx;
            for _ in 0..nu {
                s.push(offsets[r % offsets.len()]);
                r /= offsets.len();
            }
            starts.push(s);
        }
    }
    let mut best: Option<(f64, Vec<f64>)> = None;
    for start in starts {
        let mut qu = start;
        let mut converged = false;
        let mut jac = vec![0.0; nu * nu];
        for _ in 0..40 {
            let Some(r) = residual(&qu, &mut tau) else {
                break;
            };
            let scale = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            // Jacobian by central differences.
            for j in 0..nu {
                let e = 1e-6;
                let mut qp = qu.clone();
                qp[j] += e;
                let mut qm = qu.clone();
                qm[j] -= e;
                let (Some(rp), Some(rm)) = (residual(&qp, &mut tau), residual(&qm, &mut tau))
                else {
                    break;
                };
                for i in 0..nu {
                    jac[i * nu + j] = (rp[i] - rm[i]) / (2.0 * e);
                }
            }
            if scale < 1e-9 {
                converged = true;
                break;
            }
            let mut a = jac.clone();
            let mut dx: Vec<f64> = r.iter().map(|v| -v).collect();
            if !solve_in_place(&mut a, &mut dx, nu) {
                break;
            }
            let step = dx.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let lim = if step > 0.5 { 0.5 / step } else { 1.0 };
            for (q, d) in qu.iter_mut().zip(&dx) {
                *q += lim * d;
            }
        }
        if !converged {
            continue;
        }
        // Stable: symmetric part of the stiffness positive definite.
        let mut a: Vec<f64> = (0..nu * nu)
            .map(|ij| 0.5 * (jac[ij] + jac[(ij % nu) * nu + ij / nu]))
            .collect();
        if !positive_definite(&mut a, nu) {
            continue;
        }
        let norm: f64 = qu.iter().map(|v| v * v).sum();
        if best.as_ref().is_none_or(|(b, _)| norm < *b) {
            best = Some((norm, qu));
        }
    }
    if let Some((_, qu)) = best {
        for (i, &c) in unknown.iter().enumerate() {
            base[c] = qu[i];
        }
    }
    base
}

/// Cholesky test of a symmetric matrix (destroys it).
fn positive_definite(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    true
}

/// Solves `a x = b` (row-major `n × n`) in place by Gaussian elimination with
/// partial pivoting; the solution replaces `b`. False when singular.
pub(crate) fn solve_in_place(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    for col in 0..n {
        let mut piv = col;
        for r in col + 1..n {
            if a[r * n + col].abs() > a[piv * n + col].abs() {
                piv = r;
            }
        }
        if a[piv * n + col].is_nan() || a[piv * n + col] == 0.0 {
            return false;
        }
        if piv != col {
            for c in 0..n {
                a.swap(col * n + c, piv * n + c);
            }
            b.swap(col, piv);
        }
        for r in col + 1..n {
            let f = a[r * n + col] / a[col * n + col];
            if f != 0.0 {
                for c in col..n {
                    a[r * n + c] -= f * a[col * n + c];
                }
                b[r] -= f * b[col];
            }
        }
    }
    for r in (0..n).rev() {
        let mut s = b[r];
        for c in r + 1..n {
            s -= a[r * n + c] * b[c];
        }
        b[r] = s / a[r * n + r];
    }
    true
}
