//! Noise estimation from the data itself.
//!
//! For white noise ε of standard deviation σ on a smooth signal, the k-th
//! difference Δᵏy is dominated by Δᵏε, a Gaussian of variance σ²·C(2k, k),
//! while the signal contributes only hᵏ y⁽ᵏ⁾. The estimate is
//! `σ̂_k = MAD(Δᵏy) / (0.6745 √C(2k, k))` (median absolute deviation, robust
//! to the occasional step or spike), and the smallest of `σ̂_2 … σ̂_6` is
//! taken: low orders carry signal, high orders only noise.

/// Robust estimate of the standard deviation of white noise on `y`.
/// Returns 0 for fewer than 8 samples or noise-free data.
pub fn difference_noise(y: &[f64]) -> f64 {
    if y.len() < 8 {
        return 0.0;
    }
    let mut d: Vec<f64> = y.to_vec();
    let mut best = f64::INFINITY;
    for k in 1..=6usize {
        d = d.windows(2).map(|w| w[1] - w[0]).collect();
        if d.len() < 4 {
            break;
        }
        if k < 2 {
            continue;
        }
        let c = binomial(2 * k, k);
        let mut s = mad(&d);
        if s == 0.0 {
            // Quantised or piecewise-constant data: fall back to the RMS.
            s = 0.6745 * (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt();
        }
        best = best.min(s / (0.6745 * c.sqrt()));
    }
    if best.is_finite() { best } else { 0.0 }
}

/// Median absolute deviation about the median.
pub fn mad(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let med = median(x);
    let dev: Vec<f64> = x.iter().map(|v| (v - med).abs()).collect();
    median(&dev)
}

/// Median (NaNs sort last).
pub fn median(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    let mut v = x.to_vec();
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    let m = *m;
    if x.len() % 2 == 1 {
        m
    } else {
        let lower = v[..mid].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        0.5 * (m + lower)
    }
}

fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binomials() {
        assert_eq!(binomial(4, 2), 6.0);
        assert_eq!(binomial(12, 6), 924.0);
    }

    #[test]
    fn median_even_odd() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
    }
}
