//! Torque channels that saturate: a transducer or converter at the end of
//! its range reads its limit, exactly and for as long as the force stays
//! beyond it.
//!
//! A clipped channel holds many samples at exactly its largest (or
//! smallest) value, in runs, and few at the values just inside. A
//! quantised channel also repeats values, but at a smooth peak it dwells
//! about as long on the levels below the top as on the top itself; a
//! noisy one hardly repeats any. [`clipped`] finds the first kind only.

/// Samples a channel must hold at its limit to count as clipped.
const MIN_SAMPLES: usize = 5;
/// How many times more samples sit at the limit than at any value just
/// inside it (the nearest five distinct values).
const DOMINANCE: usize = 3;

/// A channel's saturated stretches.
#[derive(Clone, Debug, PartialEq)]
pub struct Clipped {
    /// The limit the channel reads there.
    pub limit: f64,
    /// Sample ranges (half-open) reading exactly the limit.
    pub runs: Vec<std::ops::Range<usize>>,
}

impl Clipped {
    /// Samples at the limit.
    pub fn samples(&self) -> usize {
        self.runs.iter().map(|r| r.len()).sum()
    }
}

/// The saturated stretches of `x` at its largest and at its smallest value
/// (none, one or both), each with its limit.
pub fn clipped(x: &[f64]) -> Vec<Clipped> {
    let mut out = Vec::new();
    for top in [true, false] {
        let limit = if top {
            x.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        } else {
            x.iter().copied().fold(f64::INFINITY, f64::min)
        };
        // (a force that reads exactly zero for a while is one-sided — a
        // slack rope, a single-acting cylinder —, not a range's end)
        if !limit.is_finite() || limit == 0.0 {
            continue;
        }
        let at = x.iter().filter(|&&v| v == limit).count();
        // (a channel at one value most of the time is idle, not clipped)
        if at < MIN_SAMPLES || 2 * at > x.len() {
            continue;
        }
        // the most samples any of the nearest distinct values inside holds
        let mut inside: Vec<f64> = x.iter().copied().filter(|&v| v != limit).collect();
        if top {
            inside.sort_by(|a, b| b.total_cmp(a));
        } else {
            inside.sort_by(|a, b| a.total_cmp(b));
        }
        let mut near = 0usize;
        let (mut distinct, mut i) = (0, 0);
        while i < inside.len() && distinct < 5 {
            let v = inside[i];
            let run = inside[i..].iter().take_while(|&&w| w == v).count();
            near = near.max(run);
            distinct += 1;
            i += run;
        }
        if at < DOMINANCE * near.max(1) {
            continue;
        }
        let mut runs = Vec::new();
        let mut k = 0;
        while k < x.len() {
            if x[k] == limit {
                let start = k;
                while k < x.len() && x[k] == limit {
                    k += 1;
                }
                runs.push(start..k);
            } else {
                k += 1;
            }
        }
        // runs, not scattered hits: a limit read once here and there is
        // no saturation
        if runs.iter().any(|r| r.len() >= 3) {
            out.push(Clipped { limit, runs });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wave(n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| {
                let t = k as f64 * 0.01;
                1000.0 * (t).sin() + 300.0 * (2.7 * t).sin() + 3.0 * ((k * 7919) % 13) as f64
            })
            .collect()
    }

    #[test]
    fn a_channel_clipped_at_its_range_is_found_with_its_runs() {
        let clean = wave(4000);
        let x: Vec<f64> = clean.iter().map(|v| v.min(1100.0)).collect();
        let c = clipped(&x);
        assert_eq!(c.len(), 1, "{c:?}");
        assert_eq!(c[0].limit, 1100.0);
        let truth = clean.iter().filter(|&&v| v >= 1100.0).count();
        assert_eq!(c[0].samples(), truth);
        for r in &c[0].runs {
            assert!(x[r.clone()].iter().all(|&v| v == 1100.0));
        }
    }

    #[test]
    fn both_ends_clipped_are_two_limits() {
        let x: Vec<f64> = wave(4000)
            .iter()
            .map(|v| v.clamp(-1000.0, 1100.0))
            .collect();
        let c = clipped(&x);
        let limits: Vec<f64> = c.iter().map(|c| c.limit).collect();
        assert_eq!(limits, vec![1100.0, -1000.0]);
    }

    #[test]
    fn noisy_and_quantised_channels_are_not_clipped() {
        assert!(clipped(&wave(4000)).is_empty());
        // a 12-bit converter: the top level is held about as long as the
        // levels below it at a smooth peak
        let q: Vec<f64> = (0..4000)
            .map(|k| (1300.0 * (k as f64 * 0.004).sin() / 5.0).round() * 5.0)
            .collect();
        assert!(clipped(&q).is_empty(), "{:?}", clipped(&q));
        assert!(clipped(&[]).is_empty());
        assert!(clipped(&[1.0; 3]).is_empty());
        assert!(clipped(&[0.0; 100]).is_empty());
    }
}
