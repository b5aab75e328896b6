//! Savitzky–Golay differentiation and the choice of its window.
//!
//! A Savitzky–Golay (SG) derivative is the derivative of a least-squares
//! polynomial fitted to a window of samples. Inside the record the window is
//! centred on the sample; within half a window of either end the first (last)
//! full window is used and the polynomial is evaluated off-centre, so the
//! ends get asymmetric fits instead of padding.
//!
//! The window is chosen per column to minimise the estimated mean square error
//! of the derivative: `bias² + variance`, with
//! - variance `σ² Σ cᵢ² / h^{2d}` from the noise σ of the column and the
//!   actual weights `cᵢ` of the centred kernel, and
//! - bias `μ_k h^{k−d} · RMS(y⁽ᵏ⁾)`, where `μ_k = Σ cᵢ iᵏ / k!` is the first
//!   moment of the kernel that does not vanish (k = p + 2 for the second
//!   derivative of an even order-p fit) and `RMS(y⁽ᵏ⁾)` is a pilot estimate
//!   of the signal's k-th derivative ([`derivative_rms`]).

/// Weights of the SG estimate of the `deriv`-th derivative at sample `eval`
/// (0-based, inside the window) of a `window`-sample fit of polynomial order
/// `order`, per unit sample spacing (divide the result by hᵈ).
///
/// Requires `order < window` and `deriv <= order`; otherwise returns zeros.
pub fn sg_weights(window: usize, order: usize, deriv: usize, eval: usize) -> Vec<f64> {
    let mut w = vec![0.0; window];
    if order >= window || deriv > order || eval >= window {
        return w;
    }
    let np = order + 1;
    // Positions relative to the evaluation point, scaled to about [-1, 1]
    // for conditioning.
    let scale = ((window - 1) as f64 / 2.0).max(1.0);
    let x: Vec<f64> = (0..window)
        .map(|i| (i as f64 - eval as f64) / scale)
        .collect();
    // Normal matrix AᵀA, A[i][l] = x_i^l.
    let mut ata = vec![vec![0.0; np]; np];
    for &xi in &x {
        let mut pw = vec![1.0; 2 * np];
        for l in 1..2 * np {
            pw[l] = pw[l - 1] * xi;
        }
        for (r, row) in ata.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v += pw[r + c];
            }
        }
    }
    let mut rhs = vec![0.0; np];
    rhs[deriv] = 1.0;
    let Some(g) = solve(ata, rhs) else { return w };
    // d-th derivative at x = 0 of Σ a_l (x/scale)^l is a_d d! / scale^d.
    let fact: f64 = (1..=deriv).map(|v| v as f64).product();
    let k = fact / scale.powi(deriv as i32);
    for (wi, &xi) in w.iter_mut().zip(&x) {
        let mut p = 1.0;
        let mut s = 0.0;
        for gl in &g {
            s += gl * p;
            p *= xi;
        }
        *wi = k * s;
    }
    w
}

/// Gaussian elimination with partial pivoting; `None` when singular.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-300 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..n {
            let f = a[r][col] / a[col][col];
            if f != 0.0 {
                let pivot = a[col].clone();
                for (x, p) in a[r][col..].iter_mut().zip(&pivot[col..]) {
                    *x -= f * p;
                }
                b[r] -= f * b[col];
            }
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|c| a[r][c] * x[c]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    Some(x)
}

/// The `deriv`-th SG derivative of the uniformly sampled `y` (spacing `h`),
/// with asymmetric fits within half a window of the ends. `window` must be
/// odd and at most `y.len()`; a shorter series returns NaNs.
pub fn sg_filter(y: &[f64], h: f64, window: usize, order: usize, deriv: usize) -> Vec<f64> {
    let n = y.len();
    if window > n || window.is_multiple_of(2) {
        return vec![f64::NAN; n];
    }
    let m = window / 2;
    let scale = h.powi(deriv as i32);
    let centre = sg_weights(window, order, deriv, m);
    let dot = |w: &[f64], start: usize| -> f64 {
        w.iter()
            .zip(&y[start..start + window])
            .map(|(a, b)| a * b)
            .sum::<f64>()
            / scale
    };
    let mut out = vec![0.0; n];
    // centred samples: the same sums, sixteen at a time
    super::filter::correlate(y, &centre, 0, 1, -0.0, &mut out[m..n - m]);
    for o in &mut out[m..n - m] {
        *o /= scale;
    }
    for e in 0..m {
        let w = sg_weights(window, order, deriv, e);
        out[e] = dot(&w, 0);
        let w = sg_weights(window, order, deriv, window - 1 - e);
        out[n - 1 - e] = dot(&w, n - window);
    }
    out
}

/// First non-vanishing moment of a kernel above the orders it reproduces:
/// returns `(k, μ_k)` with `μ_k = Σ cᵢ (i − centre)ᵏ / k!` for the smallest
/// `k > order` with `|μ_k|` not negligible.
pub fn leading_moment(weights: &[f64], order: usize) -> (usize, f64) {
    let m = (weights.len() / 2) as f64;
    let mut fact = (1..=order).map(|v| v as f64).product::<f64>();
    for k in order + 1..order + 4 {
        fact *= k as f64;
        let mu: f64 = weights
            .iter()
            .enumerate()
            .map(|(i, c)| c * (i as f64 - m).powi(k as i32))
            .sum::<f64>()
            / fact;
        // Scale of the moment to tell exact zeros (by symmetry) from values.
        let s: f64 = weights
            .iter()
            .enumerate()
            .map(|(i, c)| (c * (i as f64 - m).powi(k as i32)).abs())
            .sum::<f64>()
            / fact;
        if mu.abs() > 1e-9 * s.max(1e-300) {
            return (k, mu);
        }
    }
    (order + 1, 0.0)
}

/// Pilot estimate of RMS(y⁽ᵏ⁾) over the interior of the record.
///
/// The k-th derivative is estimated with an order-k SG fit; its mean square
/// contains the noise term `σ² Σ cᵢ² / h^{2k}`, which is subtracted. The
/// smallest window at which that noise term is at most 10 % of the mean square
/// is used (so the signal is smoothed as little as possible); when no window
/// gets there, the signal's k-th derivative is below the noise and the
/// (corrected) value at the widest window is returned.
pub fn derivative_rms(y: &[f64], h: f64, sigma: f64, k: usize) -> f64 {
    let n = y.len();
    let m_min = k.div_ceil(2) + 1;
    let m_max = (n / 6).max(m_min);
    let mut last = 0.0;
    for m in half_widths(m_min, m_max) {
        let w = 2 * m + 1;
        if w > n {
            break;
        }
        let c = sg_weights(w, k, k, m);
        let scale = h.powi(k as i32);
        let gain: f64 = c.iter().map(|v| v * v).sum::<f64>() / (scale * scale);
        // Evaluate at up to ~2000 evenly spaced interior samples.
        let count = n - 2 * m;
        let stride = count.div_ceil(2000).max(1);
        // the fits centred at m, m + stride, … < n − m
        let cnt = count.div_ceil(stride);
        if cnt == 0 {
            break;
        }
        let mut fits = vec![0.0; cnt];
        super::filter::correlate(y, &c, 0, stride, -0.0, &mut fits);
        let mut s = 0.0;
        for f in &fits {
            let v = f / scale;
            s += v * v;
        }
        let ms = s / cnt as f64;
        let noise = sigma * sigma * gain;
        last = (ms - noise).max(0.0).sqrt();
        if noise <= 0.1 * ms {
            return last;
        }
    }
    last
}

/// Candidate half-widths: every integer up to 40, then steps of about 6 %.
pub(crate) fn half_widths(m_min: usize, m_max: usize) -> Vec<usize> {
    let mut v = Vec::new();
    let mut m = m_min;
    while m <= m_max {
        v.push(m);
        m = if m < 40 {
            m + 1
        } else {
            ((m as f64) * 1.06).ceil() as usize
        };
    }
    v
}

/// The window chosen for one column.
#[derive(Clone, Debug, PartialEq)]
pub struct WindowChoice {
    /// Window length in samples (odd).
    pub window: usize,
    /// Polynomial order.
    pub order: usize,
    /// Standard deviation of the derivative error due to noise.
    pub noise: f64,
    /// Estimated RMS of the derivative error due to smoothing (bias).
    pub bias: f64,
}

/// Noise and bias of a given SG kernel for the `deriv`-th derivative of a
/// column with noise `sigma`; `rms` returns the pilot RMS(y⁽ᵏ⁾) for a k.
pub fn kernel_error(
    window: usize,
    order: usize,
    deriv: usize,
    h: f64,
    sigma: f64,
    rms: &mut dyn FnMut(usize) -> f64,
) -> (f64, f64) {
    let c = sg_weights(window, order, deriv, window / 2);
    let gain = c.iter().map(|v| v * v).sum::<f64>().sqrt() / h.powi(deriv as i32);
    let (k, mu) = leading_moment(&c, order);
    let bias = if mu == 0.0 {
        0.0
    } else {
        mu.abs() * h.powi(k as i32 - deriv as i32) * rms(k)
    };
    (sigma * gain, bias)
}

/// Chooses the SG window (and order, unless `order` is given) for the
/// `deriv`-th derivative of `y` with noise `sigma`, minimising the estimated
/// `bias² + noise²`. Orders tried: 2 and 4. `max_window` caps the window.
pub fn choose_window(
    y: &[f64],
    h: f64,
    sigma: f64,
    deriv: usize,
    order: Option<usize>,
    max_window: usize,
) -> WindowChoice {
    let mut rms = PilotRms::new(y, h, sigma);
    choose_window_with(y.len(), h, sigma, deriv, order, max_window, &mut |k| {
        rms.get(k)
    })
}

/// [`derivative_rms`] of one column, each k computed once.
pub struct PilotRms<'a> {
    y: &'a [f64],
    h: f64,
    sigma: f64,
    cache: Vec<(usize, f64)>,
}

impl<'a> PilotRms<'a> {
    /// Pilot estimates of the column `y` (spacing `h`, noise `sigma`).
    pub fn new(y: &'a [f64], h: f64, sigma: f64) -> Self {
        PilotRms {
            y,
            h,
            sigma,
            cache: Vec::new(),
        }
    }
    /// RMS(y⁽ᵏ⁾).
    pub fn get(&mut self, k: usize) -> f64 {
        if let Some(&(_, v)) = self.cache.iter().find(|(kk, _)| *kk == k) {
            return v;
        }
        let v = derivative_rms(self.y, self.h, self.sigma, k);
        self.cache.push((k, v));
        v
    }
}

/// [`choose_window`] for a column of `n` samples, with the pilot RMS(y⁽ᵏ⁾)
/// given by `rms` (so several choices on one column share it).
pub fn choose_window_with(
    n: usize,
    h: f64,
    sigma: f64,
    deriv: usize,
    order: Option<usize>,
    max_window: usize,
    rms: &mut dyn FnMut(usize) -> f64,
) -> WindowChoice {
    let orders: Vec<usize> = match order {
        Some(p) => vec![p.max(deriv)],
        None => vec![2.max(deriv), 4],
    };
    let mut best: Option<(f64, WindowChoice)> = None;
    for &p in &orders {
        let m_min = (p + 2).div_ceil(2);
        let m_max = (max_window.min(n / 3).saturating_sub(1) / 2).max(m_min);
        for m in half_widths(m_min, m_max) {
            let w = 2 * m + 1;
            if w > n {
                break;
            }
            let (noise, bias) = kernel_error(w, p, deriv, h, sigma, rms);
            let mse = noise * noise + bias * bias;
            if best.as_ref().is_none_or(|(b, _)| mse < *b) {
                best = Some((
                    mse,
                    WindowChoice {
                        window: w,
                        order: p,
                        noise,
                        bias,
                    },
                ));
            }
        }
    }
    best.map(|(_, c)| c).unwrap_or(WindowChoice {
        window: (2 * (orders[0] + 2).div_ceil(2) + 1).min(n | 1),
        order: orders[0],
        noise: f64::NAN,
        bias: f64::NAN,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn five_point_quadratic_matches_table() {
        // Savitzky & Golay (1964) table: second derivative, 5 points, quadratic:
        // [2, -1, -2, -1, 2] / 7; first derivative: [-2, -1, 0, 1, 2] / 10.
        let w = sg_weights(5, 2, 2, 2);
        let t = [2.0, -1.0, -2.0, -1.0, 2.0];
        for (a, b) in w.iter().zip(t) {
            assert!((a - b / 7.0).abs() < 1e-12, "{w:?}");
        }
        let w = sg_weights(5, 2, 1, 2);
        let t = [-2.0, -1.0, 0.0, 1.0, 2.0];
        for (a, b) in w.iter().zip(t) {
            assert!((a - b / 10.0).abs() < 1e-12, "{w:?}");
        }
    }

    #[test]
    fn quadratic_kernel_leading_moment_is_fourth() {
        let w = sg_weights(11, 2, 2, 5);
        let (k, mu) = leading_moment(&w, 2);
        assert_eq!(k, 4);
        // Exact: applying the kernel to x⁴ gives 2·c₂ of the LS quadratic fit
        // of x⁴ on -5..5; μ₄ = Σ c x⁴ / 24.
        let direct: f64 = w
            .iter()
            .enumerate()
            .map(|(i, c)| c * (i as f64 - 5.0).powi(4))
            .sum();
        assert!((mu - direct / 24.0).abs() < 1e-9);
    }
}
