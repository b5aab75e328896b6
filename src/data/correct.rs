//! Corrections of a recording: a gain per torque channel, a delay or a
//! first-order lag of the torque channels against the angles, and the twist
//! of a compliant drive between its encoder and the link (what `sylva
//! diagnose` reports as `tau_gain` / `tau_delay` / `tau_lag` /
//! `drive_compliance`, and `--tau-gain` / `--tau-delay` / `--tau-lag` /
//! `--joint-compliance` undo).

/// The series `x` (spacing `dt`) read `delay` seconds later: y(t) = x(t +
/// delay), linearly interpolated, held at the ends.
pub fn advance(x: &[f64], dt: f64, delay: f64) -> Vec<f64> {
    let n = x.len();
    if n == 0 || delay == 0.0 || dt <= 0.0 {
        return x.to_vec();
    }
    let s = delay / dt;
    (0..n)
        .map(|k| {
            let p = (k as f64 + s).clamp(0.0, (n - 1) as f64);
            let i = (p.floor() as usize).min(n - 1);
            let j = (i + 1).min(n - 1);
            let w = p - i as f64;
            x[i] * (1.0 - w) + x[j] * w
        })
        .collect()
}

/// Undoes a bias drifting in time: x_k − rate · (t_k − t_mid), t_mid the
/// middle of the record (the drift's mean is an offset, not a drift).
pub fn undrift(x: &mut [f64], dt: f64, rate: f64) {
    let mid = (x.len().max(1) - 1) as f64 / 2.0;
    for (k, v) in x.iter_mut().enumerate() {
        *v -= rate * (k as f64 - mid) * dt;
    }
}

/// Undoes cross-talk: a channel that reads its force plus `share` × another
/// channel's (`from`, as read) has that share taken off.
pub fn uncrosstalk(x: &mut [f64], from: &[f64], share: f64) {
    for (v, s) in x.iter_mut().zip(from) {
        *v -= share * s;
    }
}

/// Undoes a torque channel's gain and delay: τ(t) = x(t + delay) / gain.
pub fn undo(x: &[f64], dt: f64, gain: f64, delay: f64) -> Vec<f64> {
    let inv = if gain != 0.0 { 1.0 / gain } else { 1.0 };
    advance(x, dt, delay).into_iter().map(|v| v * inv).collect()
}

/// The link-side position of a compliant drive read at its drive side:
/// q_link = q_drive − compliance · τ (the drive twists by τ/K, K =
/// 1/compliance, quasi-statically: well below the drive's own resonance).
pub fn link_side(q: &[f64], tau: &[f64], compliance: f64) -> Vec<f64> {
    q.iter().zip(tau).map(|(q, t)| q - compliance * t).collect()
}

/// Undoes a first-order lag of time constant `time_constant` s (a sensor
/// filter: T·ẏ + y = x): x = y + T·ẏ, ẏ by central differences of y
/// smoothed over two samples (σ), so the inverse boosts noise near Nyquist
/// by about T/(4·dt) instead of T/dt; in the band the smoothing changes the
/// correction by exp(−(ω·2dt)²/2).
pub fn unlag(y: &[f64], dt: f64, time_constant: f64) -> Vec<f64> {
    if time_constant == 0.0 || y.len() < 3 || dt <= 0.0 {
        return y.to_vec();
    }
    let k = super::filter::Kernels::gaussian(2.0 * dt, dt).k0;
    let smooth = super::filter::smooth_renormalised(y, &k, 1);
    let (rate, _) = rates(&smooth, dt);
    y.iter()
        .zip(rate)
        .map(|(y, r)| y + time_constant * r)
        .collect()
}

/// First and second rates of a series by central differences (one-sided
/// first rate and the neighbour's second rate at the ends).
pub fn rates(x: &[f64], dt: f64) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    if n < 3 || dt <= 0.0 {
        return (vec![0.0; n], vec![0.0; n]);
    }
    let first = (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            (x[b] - x[a]) / ((b - a) as f64 * dt)
        })
        .collect();
    let second = (0..n)
        .map(|k| {
            let k = k.clamp(1, n - 2);
            (x[k + 1] - 2.0 * x[k] + x[k - 1]) / (dt * dt)
        })
        .collect();
    (first, second)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn advancing_a_delayed_ramp_and_sine_gives_them_back() {
        let dt = 0.01;
        let f = |t: f64| 3.0 * t + (2.0 * t).sin();
        let delay = 0.037;
        let late: Vec<f64> = (0..500).map(|k| f(k as f64 * dt - delay)).collect();
        let back = undo(&late, dt, 2.0, delay);
        for (k, v) in back.iter().enumerate().take(490).skip(5) {
            let want = f(k as f64 * dt) / 2.0;
            // linear interpolation: error ≤ dt²/8 · max|f''| / gain
            assert!(
                (v - want).abs() < dt * dt / 8.0 * 4.0 / 2.0 + 1e-12,
                "{k}: {v} vs {want}"
            );
        }
        assert_eq!(advance(&late, dt, 0.0), late);
    }

    #[test]
    fn rates_of_a_cubic_are_its_derivatives() {
        // the central first difference of a cubic is off by dt²·x‴/6, the
        // second difference exact; one-sided first rate at the ends
        let dt = 0.02;
        let t: Vec<f64> = (0..50).map(|k| k as f64 * dt).collect();
        let x: Vec<f64> = t.iter().map(|t| 2.0 * t * t * t - t * t + 3.0).collect();
        let (v, a) = rates(&x, dt);
        for k in 1..49 {
            let tk = t[k];
            let want_v = 6.0 * tk * tk - 2.0 * tk + 2.0 * dt * dt;
            assert!((v[k] - want_v).abs() < 1e-9, "{k}: {} vs {want_v}", v[k]);
            assert!((a[k] - (12.0 * tk - 2.0)).abs() < 1e-8, "{k}");
        }
        assert!((v[0] - (x[1] - x[0]) / dt).abs() < 1e-12);
        assert_eq!(a[0], a[1]);
        assert_eq!(rates(&x[..2], dt).0, vec![0.0; 2]);
    }

    #[test]
    fn unlag_recovers_a_sine_from_its_first_order_lag() {
        // the steady-state response of T·ẏ + y = sin ωt is
        // sin(ωt − φ)/√(1 + (ωT)²), φ = atan ωT
        let (dt, tc, w) = (0.005, 0.016, 2.0 * std::f64::consts::PI * 1.5);
        let phi = (w * tc).atan();
        let gain = 1.0 / (1.0 + (w * tc).powi(2)).sqrt();
        let y: Vec<f64> = (0..800)
            .map(|k| gain * (w * k as f64 * dt - phi).sin())
            .collect();
        let x = unlag(&y, dt, tc);
        // the two-sample smoothing and the central difference leave
        // ~(ω·2dt)²/2 + (ω·dt)²/6 of the correction (ωT·0.23 = 0.035 here)
        for (k, v) in x.iter().enumerate().take(780).skip(20) {
            let want = (w * k as f64 * dt).sin();
            assert!((v - want).abs() < 2.5e-3, "{k}: {v} vs {want}");
        }
        // the uncorrected lag is off by far more
        let off = (0..800)
            .map(|k| (y[k] - (w * k as f64 * dt).sin()).abs())
            .fold(0.0, f64::max);
        assert!(off > 0.1, "{off}");
        assert_eq!(unlag(&y, dt, 0.0), y);
    }

    #[test]
    fn link_side_subtracts_the_twist() {
        let q = [0.1, 0.2, -0.3];
        let tau = [1.0e4, -2.0e4, 0.0];
        let l = link_side(&q, &tau, 1e-6);
        for (k, want) in [0.09, 0.22, -0.3].iter().enumerate() {
            assert!((l[k] - want).abs() < 1e-15, "{k}");
        }
    }
}
