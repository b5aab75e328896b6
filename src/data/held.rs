//! Angle channels held between the samples of a slower sensor.
//!
//! A sensor on its own node (a CAN encoder at 100 Hz on a 1 kHz logger)
//! delivers a new value every few rows; the logger writes the newest it
//! has, so the column is a staircase of exact repeats. Differentiated as
//! it stands, every step is a velocity impulse. [`held`] finds such a
//! column; [`unhold`] puts each value at the row where it arrived and
//! interpolates between them (Catmull–Rom: continuous slope).
//!
//! A quantised channel (an encoder's or converter's resolution) repeats
//! values too, and so does a joint standing still, but for as long as the
//! motion is slow: a held channel's new values come at the sensor's own,
//! regular rate.

/// Share of rows repeating the row before that marks a held channel.
const MIN_REPEATS: f64 = 0.5;

/// A held channel's new values: the rows where the value changes (the
/// first row included).
#[derive(Clone, Debug, PartialEq)]
pub struct Held {
    /// Rows where a new value arrives, increasing, the first one 0.
    pub changes: Vec<usize>,
}

impl Held {
    /// Rows per value on average.
    pub fn rows_per_value(&self, rows: usize) -> f64 {
        rows as f64 / self.changes.len().max(1) as f64
    }
}

/// Whether the runs between new values are regular: at least 60 % of them
/// within a row (or a tenth) of their median, the median at least two rows.
/// A slower sensor's clock makes them so; a joint standing still for a
/// while, or a quantised channel dwelling on its levels as the motion slows,
/// does not.
fn regular(changes: &[usize], rows: usize) -> bool {
    let mut runs: Vec<usize> = changes
        .windows(2)
        .map(|w| w[1] - w[0])
        .chain(std::iter::once(rows - changes[changes.len() - 1]))
        .collect();
    let mut sorted = runs.clone();
    sorted.sort_unstable();
    let median = sorted[sorted.len() / 2];
    if median < 2 {
        return false;
    }
    let tol = (median / 10).max(1);
    runs.retain(|&r| r.abs_diff(median) <= tol);
    runs.len() as f64 >= 0.6 * sorted.len() as f64
}

/// The held structure of `x`, if it is held: at least half its rows repeat
/// the one before, it moves, and its values arrive at regular intervals.
pub fn held(x: &[f64]) -> Option<Held> {
    if x.len() < 16 || x.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let repeats = x.windows(2).filter(|w| w[0] == w[1]).count();
    if (repeats as f64) < MIN_REPEATS * (x.len() - 1) as f64 {
        return None;
    }
    let changes: Vec<usize> = std::iter::once(0)
        .chain((1..x.len()).filter(|&k| x[k] != x[k - 1]))
        .collect();
    // (an idle channel, or one of a few values, is not a staircase)
    if changes.len() < 8 || !regular(&changes, x.len()) {
        return None;
    }
    Some(Held { changes })
}

/// `x` with each held value placed at the row it arrived in and the rows
/// between interpolated (Catmull–Rom on the rows' times `t`); after the
/// last new value, held.
pub fn unhold(x: &mut [f64], t: &[f64], h: &Held) {
    let c = &h.changes;
    let knots: Vec<(f64, f64)> = c.iter().map(|&k| (t[k], x[k])).collect();
    let slope = |i: usize| -> f64 {
        let (a, b) = (i.saturating_sub(1), (i + 1).min(knots.len() - 1));
        if b == a {
            0.0
        } else {
            (knots[b].1 - knots[a].1) / (knots[b].0 - knots[a].0)
        }
    };
    for i in 0..knots.len().saturating_sub(1) {
        let ((t0, y0), (t1, y1)) = (knots[i], knots[i + 1]);
        let span = t1 - t0;
        let (m0, m1) = (slope(i) * span, slope(i + 1) * span);
        for k in c[i] + 1..c[i + 1] {
            let s = (t[k] - t0) / span;
            let (s2, s3) = (s * s, s * s * s);
            x[k] = (2.0 * s3 - 3.0 * s2 + 1.0) * y0
                + (s3 - 2.0 * s2 + s) * m0
                + (-2.0 * s3 + 3.0 * s2) * y1
                + (s3 - s2) * m1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth angle sampled by a 100 Hz node and written at 1 kHz (each
    /// value arrives in the row it was taken at).
    fn staircase() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..5000).map(|k| k as f64 * 1e-3).collect();
        let q = |t: f64| 0.4 * (1.3 * t).sin() + 0.1 * (3.1 * t).cos();
        let node = |t: f64| ((t * 100.0) + 1e-9).floor() / 100.0;
        let held: Vec<f64> = t.iter().map(|&t| q(node(t))).collect();
        let truth: Vec<f64> = t.iter().map(|&t| q(t)).collect();
        (t, held, truth)
    }

    #[test]
    fn a_held_channel_is_found_and_interpolated_between_its_values() {
        let (t, mut x, truth) = staircase();
        let h = held(&x).expect("held");
        assert!((h.rows_per_value(x.len()) - 10.0).abs() < 0.01);
        unhold(&mut x, &t, &h);
        // the angle between its samples (a cubic's error at 100 Hz on this
        // motion: h⁴ q⁗ ≈ 1e-7), and smooth (its second differences small,
        // where the staircase steps by up to 8e-3)
        let worst = (20..4980)
            .map(|k| (x[k] - truth[k]).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-5, "{worst}");
        let rough = x[100..4900]
            .windows(3)
            .map(|w| (w[0] - 2.0 * w[1] + w[2]).abs())
            .fold(0.0, f64::max);
        assert!(rough < 1e-5, "{rough}");
    }

    /// A held channel whose values are printed with four decimals (on a
    /// lattice) is held all the same.
    #[test]
    fn a_held_channel_printed_on_a_lattice_is_held() {
        let (_, x, _) = staircase();
        let printed: Vec<f64> = x.iter().map(|v| (v * 1e4).round() / 1e4).collect();
        assert!(held(&printed).is_some());
    }

    #[test]
    fn quantised_noisy_and_idle_channels_are_not_held() {
        let (_, _, truth) = staircase();
        // 12 bits over a turn, sampled at 1 kHz: repeats while slow
        let lsb = std::f64::consts::TAU / 4096.0;
        let quantised: Vec<f64> = truth.iter().map(|v| (v / lsb).round() * lsb).collect();
        assert!(held(&quantised).is_none());
        assert!(held(&truth).is_none());
        assert!(held(&vec![0.3; 5000]).is_none());
        // a joint standing still for 70 % of the record, moving in between
        let still: Vec<f64> = (0..5000)
            .map(|k| {
                let t = (k % 1000) as f64 * 1e-3;
                let base = (k / 1000) as f64 * 0.3;
                if t < 0.7 {
                    base
                } else {
                    base + 0.3 * ((t - 0.7) / 0.3).powi(2)
                }
            })
            .collect();
        assert!(held(&still).is_none());
    }
}
