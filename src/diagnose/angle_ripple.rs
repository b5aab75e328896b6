//! Angle channels whose error depends on the angle or the motion: a
//! reading error periodic in the angle ([`candidates`]) and play in the
//! sensor's linkage ([`play_candidates`]).
//!
//! The periodic error: an encoder driven through a pinion or measuring wheel that is
//! eccentric, a resolver's or a magnetic ring's pole error: the channel
//! reads q + e(q), e = a sin(2πq/P) + b cos(2πq/P), one period P per turn
//! of the sensor. The model evaluated at the reading is then off by
//! −(∂τ/∂q_c e + ∂τ/∂q̇_c e′q̇ + ∂τ/∂q̈_c (e′q̈ + e″q̇²)) on every
//! coordinate, linear in (a, b) once P is known. P is searched on the
//! coordinate's own row (the sine and cosine shapes fitted together),
//! from half the recorded stroke down to a fortieth, a quarter of a
//! period over the stroke apart.

use rayon::prelude::*;

use super::catalog::Context;
use super::regressors::{Candidate, EffectKind, Trajectory};

/// The fewest periods the stroke must hold: a longer one is a smooth
/// function of q that a gain or an offset also is.
const MIN_PERIODS: f64 = 2.0;

/// The most periods the stroke may hold: shorter ones the filters blur.
const MAX_PERIODS: f64 = 40.0;

/// The reading error a sin(wq) + b cos(wq), w = 2π/period, and its first
/// and second derivatives in q.
pub fn reading_error(period: f64, a: f64, b: f64, q: f64) -> (f64, f64, f64) {
    let w = std::f64::consts::TAU / period;
    let (s, c) = (w * q).sin_cos();
    (a * s + b * c, w * (a * c - b * s), -w * w * (a * s + b * c))
}

/// The generalized-force change per sample of a reading error of shape
/// `shape` (e, e′, e″ at the reading q): the partials (per kind, per
/// sample) combined.
fn column(
    traj: &Trajectory<'_>,
    parts: &[&[Vec<f64>]; 3],
    c: usize,
    shape: impl Fn(f64) -> (f64, f64, f64),
) -> Vec<Vec<f64>> {
    (0..traj.q.len())
        .map(|k| {
            let (e, e1, e2) = shape(traj.q[k][c]);
            let (qd, qdd) = (traj.qd[k][c], traj.qdd[k][c]);
            let d = [e, e1 * qd, e1 * qdd + e2 * qd * qd];
            (0..parts[0][k].len())
                .map(|r| d[0] * parts[0][k][r] + d[1] * parts[1][k][r] + d[2] * parts[2][k][r])
                .collect()
        })
        .collect()
}

/// Residual energy the two columns explain together (least squares).
fn explained(x: &[f64], y: &[f64], r: &[f64]) -> f64 {
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
    let (xx, yy, xy) = (dot(x, x), dot(y, y), dot(x, y));
    let (xr, yr) = (dot(x, r), dot(y, r));
    let det = xx * yy - xy * xy;
    if det.is_nan() || det <= 1e-300 * (xx * yy).max(1e-300) {
        return 0.0;
    }
    let a = (yy * xr - xy * yr) / det;
    let b = (xx * yr - xy * xr) / det;
    a * xr + b * yr
}

/// The angle-ripple candidates: one per actuated or passive coordinate
/// with a measured position whose stroke holds two periods, at its best
/// period (or the settled one).
pub(crate) fn candidates(cx: &Context) -> Vec<Candidate> {
    let Context {
        dynamics,
        traj,
        layout,
        residual,
        parts,
        opts,
        ..
    } = *cx;
    let mut out = Vec::new();
    for (c, j) in cx.links(EffectKind::AngleRipple) {
        let Some(row) = layout.row_of(c) else {
            continue;
        };
        let (lo, hi) = traj
            .q
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
                (a.min(q[c]), b.max(q[c]))
            });
        let span = hi - lo;
        if span.is_nan() || span <= 0.0 || span.is_infinite() {
            continue;
        }
        let parts: [&[Vec<f64>]; 3] = std::array::from_fn(|w| parts.part(dynamics, traj, c, w));
        // the coordinate's own row of the residual, and of a shape's column
        let nr = layout.rows.len();
        let own: Vec<f64> = residual.iter().skip(row).step_by(nr).copied().collect();
        let own_col = |period: f64, sine: bool| -> Vec<f64> {
            // (the coordinate's own entry of `column` alone)
            let own = |k: usize| {
                let (a, b) = if sine { (1.0, 0.0) } else { (0.0, 1.0) };
                let (e, e1, e2) = reading_error(period, a, b, traj.q[k][c]);
                let (qd, qdd) = (traj.qd[k][c], traj.qdd[k][c]);
                e * parts[0][k][c]
                    + e1 * qd * parts[1][k][c]
                    + (e1 * qdd + e2 * qd * qd) * parts[2][k][c]
            };
            layout.single(c, own).unwrap_or_default()
        };
        let score = |period: f64| -> f64 {
            let (s, co) = (own_col(period, true), own_col(period, false));
            let (s, co): (Vec<f64>, Vec<f64>) = (
                s.iter().skip(row).step_by(nr).copied().collect(),
                co.iter().skip(row).step_by(nr).copied().collect(),
            );
            explained(&s, &co, &own)
        };
        let period = match opts.angle_ripple_at.iter().find(|x| x.0 == j.name) {
            Some(x) => x.1,
            None => {
                // a quarter of a period over the stroke apart: the shapes
                // of neighbouring periods overlap however many the stroke
                // holds
                let longest = span / MIN_PERIODS;
                let grid: Vec<f64> = (0..)
                    .map(|i| MIN_PERIODS + 0.25 * i as f64)
                    .take_while(|&count| count <= MAX_PERIODS)
                    .map(|count| span / count)
                    .collect();
                let scored: Vec<(f64, f64)> = grid.par_iter().map(|&p| (p, score(p))).collect();
                let Some(&(coarse, _)) = scored
                    .iter()
                    .filter(|x| x.1.is_finite())
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                else {
                    continue;
                };
                // refined between the neighbouring grid points
                let count = span / coarse;
                let range = (
                    span / (count + 0.25),
                    (span / (count - 0.25).max(MIN_PERIODS)).min(longest),
                );
                let (p, v) = super::sling::golden(score, range, 24);
                if v > score(coarse) { p } else { coarse }
            }
        };
        let cols: Vec<Vec<f64>> = [true, false]
            .iter()
            .map(|&sine| {
                let per = column(traj, &parts, c, |q| {
                    if sine {
                        reading_error(period, 1.0, 0.0, q)
                    } else {
                        reading_error(period, 0.0, 1.0, q)
                    }
                });
                layout.stack(&per)
            })
            .collect();
        out.push(Candidate {
            kind: EffectKind::AngleRipple,
            target: j.name.clone(),
            params: vec!["reading_sin".into(), "reading_cos".into()],
            cols,
            setting: Some(("reading_period".into(), period)),
            coords: vec![c, c],
            extra: Vec::new(),
            take_up_s: None,
            shape: Vec::new(),
        });
    }
    out
}

/// The play candidates: one per actuated or passive coordinate with a
/// measured position. Play (a worn linkage's clearance 2g between the
/// joint and its angle sensor, the sensor held by its own friction) makes
/// the reading lag by g with the sign of the motion: e = −g·tanh(q̇/ε),
/// its rates by differences; ε (a setting, the smoothing of the
/// reversals) from shares of the RMS velocity, the best for the residual
/// (or the settled one).
pub(crate) fn play_candidates(cx: &Context) -> Vec<Candidate> {
    let Context {
        traj,
        residual,
        opts,
        ..
    } = *cx;
    let mut out = Vec::new();
    let n = traj.q.len();
    if n < 5 {
        return out;
    }
    for (c, j) in cx.links(EffectKind::AnglePlay) {
        let rms = (traj.qd.iter().map(|x| x[c] * x[c]).sum::<f64>() / n as f64).sqrt();
        if rms.is_nan() || rms <= 0.0 {
            continue;
        }
        let smoothings: Vec<f64> = match opts.play_at.iter().find(|x| x.0 == j.name) {
            Some(x) => vec![x.1],
            None => PLAY_SHARES.iter().map(|s| s * rms).collect(),
        };
        let qd: Vec<f64> = traj.qd.iter().map(|x| x[c]).collect();
        let Some((eps, col)) = super::regressors::best_setting(smoothings, residual, |eps| {
            let [s, ds, dds] = play_shape(&qd, eps, traj.dt);
            Some(cx.reading_column(c, [true; 3], |k| [s[k], ds[k], dds[k]]))
        }) else {
            continue;
        };
        out.push(Candidate::single(
            EffectKind::AnglePlay,
            j.name.clone(),
            "play_half",
            col,
            Some(("play_smoothing", eps)),
            c,
        ));
    }
    out
}

/// Smoothings of the reversals tried, as shares of the RMS velocity.
const PLAY_SHARES: [f64; 5] = [0.005, 0.01, 0.02, 0.05, 0.1];

/// The play's reading error per unit g, −tanh(q̇/ε), and its first and
/// second rates (central differences).
pub fn play_shape(qd: &[f64], eps: f64, dt: f64) -> [Vec<f64>; 3] {
    let s: Vec<f64> = qd.iter().map(|v| -(v / eps).tanh()).collect();
    let (ds, dds) = crate::data::correct::rates(&s, dt);
    [s, ds, dds]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The error's derivatives against central differences.
    #[test]
    fn the_reading_error_derivatives_are_its_slope_and_curvature() {
        let (p, a, b) = (0.7, 8e-4, -3e-4);
        let h = 1e-4;
        for q in [-0.9, -0.2, 0.0, 0.33, 1.1] {
            let (e, e1, e2) = reading_error(p, a, b, q);
            let f = |x: f64| reading_error(p, a, b, x).0;
            assert!(
                (e - (a * (std::f64::consts::TAU * q / p).sin()
                    + b * (std::f64::consts::TAU * q / p).cos()))
                .abs()
                    < 1e-15
            );
            assert!((e1 - (f(q + h) - f(q - h)) / (2.0 * h)).abs() < 1e-7);
            assert!((e2 - (f(q + h) - 2.0 * e + f(q - h)) / (h * h)).abs() < 1e-5);
        }
    }
}
