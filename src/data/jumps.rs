//! Jumps in an angle channel: the reading steps by some amount between two
//! samples and reads on from there.
//!
//! An encoder that miscounts (counts lost or added at a noisy edge), a
//! sensor slipping on its shaft: the joint itself cannot move like that,
//! since its change per sample follows its rate, which changes smoothly.
//! [`jumps`] finds the samples whose change stands off the mean of the two
//! neighbouring changes by far more than the channel's roughness, in the
//! pattern of a step (the neighbours off by half of it the other way),
//! not of a spike (a sample off and back) nor of a kink (a rate that
//! changes at once, an impact). [`repair`] takes each step out of the rest
//! of the record, so the reading keeps the zero it had at the start.

/// How many times the channel's robust roughness a jump stands off.
const THRESHOLD: f64 = 10.0;
/// At most this share of the samples may be jumps: a channel with more is
/// rough, not miscounting.
const MAX_SHARE: f64 = 0.01;

/// One jump: the first sample read after it, and its signed size.
#[derive(Clone, Debug, PartialEq)]
pub struct Jump {
    /// The first sample after the step.
    pub at: usize,
    /// The step, in the column's units.
    pub size: f64,
}

/// Δₖ less what the neighbouring rates predict for it, (tₖ − tₖ₋₁)·(vₖ₋₁ +
/// vₖ₊₁)/2 (Δₖ = xₖ − xₖ₋₁, vₖ = Δₖ/(tₖ − tₖ₋₁)): on a regular grid
/// Δₖ − (Δₖ₋₁ + Δₖ₊₁)/2, zero for a quadratic in time; a row missing from
/// the record (a longer step in t) predicts a longer Δ. NaN where a sample
/// is missing and at the ends.
fn innovations(t: &[f64], x: &[f64]) -> Vec<f64> {
    let n = x.len().min(t.len());
    let mut j = vec![f64::NAN; x.len()];
    let d = |i: usize| x[i] - x[i - 1];
    let h = |i: usize| t[i] - t[i - 1];
    for (k, jk) in j.iter_mut().enumerate().take(n.saturating_sub(1)).skip(2) {
        let v = 0.5 * (d(k - 1) / h(k - 1) + d(k + 1) / h(k + 1));
        *jk = d(k) - h(k) * v;
    }
    j
}

/// The jumps of `x` sampled at times `t` (none for a smooth, quantised or
/// rough channel).
pub fn jumps(t: &[f64], x: &[f64]) -> Vec<Jump> {
    if x.len() < 16 || t.len() != x.len() {
        return Vec::new();
    }
    let j = innovations(t, x);
    let mut abs: Vec<f64> = j
        .iter()
        .filter(|v| v.is_finite())
        .map(|v| v.abs())
        .collect();
    if abs.is_empty() {
        return Vec::new();
    }
    let mid = abs.len() / 2;
    let (_, m, _) = abs.select_nth_unstable_by(mid, f64::total_cmp);
    let scale = 1.4826 * *m;
    // (a channel that repeats its values, quantised or idle, has no scale)
    if scale.is_nan() || scale <= 0.0 {
        return Vec::new();
    }
    let limit = THRESHOLD * scale;
    let small = |v: f64| v.is_finite() && v.abs() < 0.5 * limit;
    let mut out = Vec::new();
    let mut k = 3;
    while k + 2 < x.len() {
        if j[k].is_nan() || j[k].abs() <= limit {
            k += 1;
            continue;
        }
        // a step of a gives (−a/2, a, −a/2); a spike (−a/2, 3a/2, −3a/2,
        // a/2), a kink in the rate (−a, a): the step's a by least squares
        let a = (j[k] - 0.5 * (j[k - 1] + j[k + 1])) / 1.5;
        let step = small(j[k - 1] + 0.5 * a)
            && small(j[k] - a)
            && small(j[k + 1] + 0.5 * a)
            && small(j[k - 2])
            && small(j[k + 2]);
        if step {
            out.push(Jump { at: k, size: a });
            k += 3;
        } else {
            k += 1;
        }
    }
    if out.len() as f64 > MAX_SHARE * x.len() as f64 {
        return Vec::new();
    }
    out
}

/// `x` with every jump taken out of the samples after it.
pub fn repair(x: &mut [f64], jumps: &[Jump]) {
    let mut shift = 0.0;
    let mut next = jumps.iter().peekable();
    for (k, v) in x.iter_mut().enumerate() {
        while let Some(j) = next.next_if(|j| j.at <= k) {
            shift += j.size;
        }
        *v -= shift;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An angle of two sines with deterministic white noise (uniform
    /// ±5·10⁻⁵, σ ≈ 2.9·10⁻⁵; splitmix64), 100 Hz.
    fn angle(n: usize) -> Vec<f64> {
        (0..n as u64)
            .map(|k| {
                let t = k as f64 * 0.01;
                let mut z = k.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
                z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
                let h = ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64;
                0.4 * (0.7 * t).sin() + 0.1 * (2.3 * t).sin() + 1e-4 * (h - 0.5)
            })
            .collect()
    }

    /// Time stamps at 100 Hz.
    fn grid(n: usize) -> Vec<f64> {
        (0..n).map(|k| k as f64 * 0.01).collect()
    }

    #[test]
    fn steps_in_the_reading_are_found_and_taken_out() {
        let clean = angle(4000);
        let mut x = clean.clone();
        for (at, size) in [(700, 0.0037), (1900, -0.0016), (3300, 0.0009)] {
            for v in &mut x[at..] {
                *v += size;
            }
        }
        let found = jumps(&grid(x.len()), &x);
        let at: Vec<usize> = found.iter().map(|j| j.at).collect();
        assert_eq!(at, vec![700, 1900, 3300], "{found:?}");
        for (j, size) in found.iter().zip([0.0037, -0.0016, 0.0009]) {
            assert!((j.size - size).abs() < 1e-4, "{j:?}");
        }
        repair(&mut x, &found);
        let worst = x
            .iter()
            .zip(&clean)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 2e-4, "{worst}");
    }

    #[test]
    fn noise_spikes_kinks_and_quantisation_are_not_jumps() {
        assert!(jumps(&grid(4000), &angle(4000)).is_empty());
        // one sample off and back
        let mut spike = angle(4000);
        spike[1200] += 0.004;
        assert!(
            jumps(&grid(4000), &spike).is_empty(),
            "{:?}",
            jumps(&grid(4000), &spike)
        );
        // the rate changing at once (an impact): 0.3 rad/s added from 2000
        let kink: Vec<f64> = angle(4000)
            .iter()
            .enumerate()
            .map(|(k, v)| v + 0.3 * 0.01 * (k.saturating_sub(2000)) as f64)
            .collect();
        assert!(
            jumps(&grid(4000), &kink).is_empty(),
            "{:?}",
            jumps(&grid(4000), &kink)
        );
        // rows missing from the record: a longer time step, no jump
        let (t, x): (Vec<f64>, Vec<f64>) = grid(4000)
            .into_iter()
            .zip(angle(4000))
            .enumerate()
            .filter(|(k, _)| k % 97 != 13)
            .map(|(_, p)| p)
            .unzip();
        assert!(jumps(&t, &x).is_empty(), "{:?}", jumps(&t, &x));
        // a 14-bit encoder on a slow motion
        let q: Vec<f64> = angle(4000)
            .iter()
            .map(|v| (v / 3.8e-4).round() * 3.8e-4)
            .collect();
        assert!(
            jumps(&grid(4000), &q).is_empty(),
            "{:?}",
            jumps(&grid(4000), &q)
        );
    }
}
