//! Spikes in a torque channel: one or two samples far off both neighbours.
//!
//! Interference (a valve solenoid switching, a radio) or a bit error in a
//! transducer's line adds a large value to a sample or two, then the
//! channel reads on as before. A real force cannot do that between two
//! samples: a step in the force (friction reversing) leaves the channel at
//! its new level, and a sharp peak builds and falls over several samples.
//! [`spikes`] finds samples that stand off both neighbours, the same way,
//! by far more than the channel's sample-to-sample roughness.

/// Widest spike, samples.
const MAX_WIDTH: usize = 2;
/// How many times the channel's robust roughness a spike stands off.
const THRESHOLD: f64 = 12.0;
/// At most this share of the samples may be spikes: a channel with more
/// is rough, not hit.
const MAX_SHARE: f64 = 0.01;

/// One spike: its samples (half-open) and how far the largest stands off
/// the line between its neighbours.
#[derive(Clone, Debug, PartialEq)]
pub struct Spike {
    /// Sample range of the spike.
    pub at: std::ops::Range<usize>,
    /// Signed size of the largest deviation.
    pub size: f64,
}

/// The channel's roughness: 1.4826 × the median absolute second difference
/// (about √6 σ for white noise σ, more where the force curves fast).
fn roughness(x: &[f64]) -> f64 {
    let mut d: Vec<f64> = x
        .windows(3)
        .map(|w| (w[0] - 2.0 * w[1] + w[2]).abs())
        .filter(|v| v.is_finite())
        .collect();
    if d.is_empty() {
        return 0.0;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    1.4826 * *m
}

/// The spikes of `x` (none for a smooth, quantised or rough channel).
pub fn spikes(x: &[f64]) -> Vec<Spike> {
    let scale = roughness(x);
    // (a channel that repeats its values, quantised or idle, has no scale)
    if scale.is_nan() || scale <= 0.0 || x.len() < 8 {
        return Vec::new();
    }
    let limit = THRESHOLD * scale;
    let mut out = Vec::new();
    let mut k = 1;
    while k + 1 < x.len() {
        let mut found = None;
        for w in 1..=MAX_WIDTH {
            if k + w >= x.len() {
                break;
            }
            let (a, b) = (x[k - 1], x[k + w]);
            // the neighbours ordinary: on the line through their own two
            // outer neighbours (a sampled peak rises over them too; a
            // steep ramp does not)
            let line = |near: Option<usize>, far: Option<usize>| match (
                near.and_then(|i| x.get(i)),
                far.and_then(|i| x.get(i)),
            ) {
                (Some(n), Some(f)) => Some(2.0 * n - f),
                (Some(n), None) => Some(*n),
                _ => None,
            };
            let ordinary = |v: f64, at: Option<f64>| at.is_none_or(|o| (v - o).abs() < limit);
            if !ordinary(a, line(k.checked_sub(2), k.checked_sub(3)))
                || !ordinary(b, line(Some(k + w + 1), Some(k + w + 2)))
            {
                continue;
            }
            // each sample off both neighbours the same way, by the limit;
            // the neighbours themselves close (not a step between them)
            let devs: Vec<f64> = (0..w)
                .map(|j| {
                    let v = x[k + j];
                    let (da, db) = (v - a, v - b);
                    if da.signum() == db.signum() && da.abs().min(db.abs()) > limit {
                        da.abs().min(db.abs()) * da.signum()
                    } else {
                        0.0
                    }
                })
                .collect();
            if devs.iter().all(|d| *d != 0.0)
                && devs.iter().all(|d| d.signum() == devs[0].signum())
                && (a - b).abs() < 0.5 * devs.iter().map(|d| d.abs()).fold(0.0, f64::max)
            {
                let size = devs.iter().copied().fold(
                    0.0,
                    |m: f64, d| {
                        if d.abs() > m.abs() { d } else { m }
                    },
                );
                found = Some(Spike { at: k..k + w, size });
                break;
            }
        }
        match found {
            Some(s) => {
                k = s.at.end + 1;
                out.push(s);
            }
            None => k += 1,
        }
    }
    let hit: usize = out.iter().map(|s| s.at.len()).sum();
    if hit as f64 > MAX_SHARE * x.len() as f64 {
        return Vec::new();
    }
    out
}

/// `x` with every spike replaced by the line between its neighbours.
pub fn repair(x: &mut [f64], spikes: &[Spike]) {
    for s in spikes {
        let (a, b) = (x[s.at.start - 1], x[s.at.end]);
        let w = (s.at.len() + 1) as f64;
        for (j, k) in s.at.clone().enumerate() {
            x[k] = a + (b - a) * (j + 1) as f64 / w;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A force of two sines with deterministic noise (uniform ±5), 100 Hz.
    fn force(n: usize) -> Vec<f64> {
        (0..n as u64)
            .map(|k| {
                let t = k as f64 * 0.01;
                let h = (k.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40) as f64 / (1u64 << 24) as f64;
                1000.0 * t.sin() + 300.0 * (2.7 * t).sin() + 10.0 * (h - 0.5)
            })
            .collect()
    }

    #[test]
    fn spikes_of_one_and_two_samples_are_found_and_repaired() {
        let clean = force(4000);
        let mut x = clean.clone();
        x[500] += 400.0;
        x[1700] -= 250.0;
        x[1701] -= 300.0;
        x[3100] += 250.0;
        let s = spikes(&x);
        let at: Vec<_> = s.iter().map(|s| s.at.clone()).collect();
        assert_eq!(at, vec![500..501, 1700..1702, 3100..3101], "{s:?}");
        assert!(s[0].size > 300.0 && s[1].size < -200.0);
        repair(&mut x, &s);
        for k in [500, 1700, 1701, 3100] {
            assert!(
                (x[k] - clean[k]).abs() < 20.0,
                "{k}: {} vs {}",
                x[k],
                clean[k]
            );
        }
    }

    /// On a force changing faster per sample than its roughness (a steep
    /// ramp), a spike stands out all the same.
    #[test]
    fn a_spike_on_a_steep_ramp_is_found() {
        let mut x: Vec<f64> = force(4000)
            .iter()
            .enumerate()
            .map(|(k, v)| v + 200.0 * k as f64)
            .collect();
        x[1000] += 3000.0;
        let s = spikes(&x);
        assert_eq!(s.len(), 1, "{s:?}");
        assert_eq!(s[0].at, 1000..1001);
    }

    #[test]
    fn steps_peaks_noise_and_quantisation_are_not_spikes() {
        // noise alone
        assert!(spikes(&force(4000)).is_empty());
        // friction reversing: a step of 500 at every half period
        let step: Vec<f64> = force(4000)
            .iter()
            .enumerate()
            .map(|(k, v)| v + if (k / 300) % 2 == 0 { 500.0 } else { -500.0 })
            .collect();
        assert!(spikes(&step).is_empty(), "{:?}", spikes(&step));
        // a sharp but sampled peak (an impact over five samples)
        let mut peak = force(4000);
        for (j, a) in [200.0, 600.0, 800.0, 600.0, 200.0].iter().enumerate() {
            peak[2000 + j] += a;
        }
        assert!(spikes(&peak).is_empty(), "{:?}", spikes(&peak));
        // a 12-bit converter on a slow force
        let q: Vec<f64> = (0..4000)
            .map(|k| (1300.0 * (k as f64 * 0.004).sin() / 5.0).round() * 5.0)
            .collect();
        assert!(spikes(&q).is_empty());
    }
}
