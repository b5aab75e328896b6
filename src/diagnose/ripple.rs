//! The period of a force periodic in a joint's position (cogging).
//!
//! A ripple A sin(2π q/P + φ) is linear in (A cos φ, A sin φ) once the
//! period P is known; [`best_period`] finds P: the period whose sine and
//! cosine of q explain most of a coordinate's residual.

use nalgebra::{Matrix4, Vector4};

/// The fewest periods the recorded stroke must hold: a longer period is a
/// smooth function of q that a spring, an offset or a mass error also is.
const MIN_PERIODS: f64 = 3.0;

/// The period (rad or m) whose sin(2π q/P), cos(2π q/P), a constant and q
/// (a spring or offset beside it) explain most of `y` (one residual row, sampled with the positions `q`):
/// scanned from a third of the stroke (and at most a third of a turn on a
/// revolute joint: a body's weight is periodic over a turn) down to a
/// three-hundredth, 1 % apart, then refined to 0.05 %. `None` when the
/// stroke is too short or the fit degenerate.
pub fn best_period(q: &[f64], y: &[f64], revolute: bool) -> Option<f64> {
    let n = q.len().min(y.len());
    if n < 30 {
        return None;
    }
    let (lo, hi) = q[..n]
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let span = hi - lo;
    if span.is_nan() || span <= 0.0 {
        return None;
    }
    let mut longest = span / MIN_PERIODS;
    if revolute {
        longest = longest.min(std::f64::consts::TAU / 3.0);
    }
    let shortest = span / 300.0;
    let mut best: Option<(f64, f64)> = None;
    let mut p = longest;
    while p >= shortest {
        if let Some(e) = explained(&q[..n], &y[..n], p)
            && best.is_none_or(|b| e > b.1)
        {
            best = Some((p, e));
        }
        p *= 0.99;
    }
    let (coarse, _) = best?;
    let mut p = coarse * 0.99;
    while p <= (coarse * 1.01).min(longest) {
        if let Some(e) = explained(&q[..n], &y[..n], p)
            && best.is_none_or(|b| e > b.1)
        {
            best = Some((p, e));
        }
        p *= 1.0005;
    }
    best.map(|b| b.0)
}

/// The period within 2 % of `p0` where `explained` (the energy a ripple
/// of that period explains) is largest: a golden-section search to
/// 0.01 %. The scan of [`best_period`] weights unfiltered positions
/// against a filtered residual; this refines it on exact columns.
pub fn refine(p0: f64, explained: impl Fn(f64) -> Option<f64>) -> f64 {
    let e = |p: f64| explained(p).unwrap_or(f64::NEG_INFINITY);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (0.98 * p0, 1.02 * p0);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut ec, mut ed) = (e(c), e(d));
    while b - a > 1e-4 * p0 {
        if ec > ed {
            (b, d, ed) = (d, c, ec);
            c = b - g * (b - a);
            ec = e(c);
        } else {
            (a, c, ec) = (c, d, ed);
            d = a + g * (b - a);
            ed = e(d);
        }
    }
    let best = 0.5 * (a + b);
    if e(best) > e(p0) { best } else { p0 }
}

/// Energy of `y` explained by sin(wq), cos(wq), 1 and q, w = 2π/`period`.
fn explained(q: &[f64], y: &[f64], period: f64) -> Option<f64> {
    let w = std::f64::consts::TAU / period;
    let mut a = Matrix4::<f64>::zeros();
    let mut b = Vector4::<f64>::zeros();
    for (&q, &y) in q.iter().zip(y) {
        let (s, c) = crate::math::sin_cos(w * q);
        let x = Vector4::new(s, c, 1.0, q);
        a += x * x.transpose();
        b += x * y;
    }
    Some(a.cholesky()?.solve(&b).dot(&b))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic noise in [−1, 1].
    fn noise(k: usize) -> f64 {
        let x = (k as f64 * 12.9898).sin() * 43758.5453;
        2.0 * (x - x.floor()) - 1.0
    }

    #[test]
    fn the_period_of_a_ripple_is_found_under_noise_and_a_smooth_error() {
        // a joint swinging over about 0.9 rad, a ripple of period 0.2 rad
        // with a spring-like error beside it
        let q: Vec<f64> = (0..4000)
            .map(|k| 0.45 * (k as f64 * 0.0031).sin() - 0.2 + 0.05 * (k as f64 * 0.011).sin())
            .collect();
        let y: Vec<f64> = q
            .iter()
            .enumerate()
            .map(|(k, &q)| {
                2500.0 * (std::f64::consts::TAU * q / 0.2 + 0.7).sin()
                    + 3000.0 * q
                    + 500.0 * noise(k)
            })
            .collect();
        let p = best_period(&q, &y, true).unwrap();
        assert!((p / 0.2 - 1.0).abs() < 0.003, "{p}");
    }

    #[test]
    fn refine_finds_the_peak_within_two_percent() {
        let p = refine(1.0, |p| Some(-(p - 1.013) * (p - 1.013)));
        assert!((p - 1.013).abs() < 2e-4, "{p}");
        // a peak outside the bracket: its edge, never worse than the start
        let p = refine(1.0, |p| Some(-(p - 1.05) * (p - 1.05)));
        assert!((p - 1.02).abs() < 2e-4, "{p}");
        assert_eq!(refine(1.0, |_| None), 1.0);
    }

    #[test]
    fn too_short_a_record_or_no_motion_has_no_period() {
        assert_eq!(best_period(&[0.1; 20], &[1.0; 20], true), None);
        assert_eq!(best_period(&[0.3; 100], &[1.0; 100], true), None);
    }
}
