//! Consistent ("parallel") filtering for inverse-dynamics residuals.
//!
//! Differentiating noisy positions forces a low-pass filter on q̇ and q̈. If
//! the measured torque is left unfiltered, the residual
//! τ − τ_model(q, q̇, q̈) holds M·(q̈ − q̈_filtered): a smoothing bias that
//! looks like a missing inertia or friction effect. Here every signal is
//! filtered by the *same* Gaussian kernel g:
//!
//! q_f = g∗q, q̇_f = g′∗q, q̈_f = g″∗q, τ_f = g∗τ.
//!
//! The discrete sums with the analytic kernel derivatives are the exact
//! derivatives of one smooth interpolant, so q̈_f = g∗q̈ and the filtered
//! dynamics hold term by term for everything linear in the state (springs,
//! viscous friction, constant-inertia terms). Only the slow variation of
//! M(q), G(q) and the products in V leave a second-order error. The noise
//! floor is then known exactly from the kernels ([`Kernels`]), with no bias
//! term to guess.

use super::{Channel, Dataset, DerivativeSource};

/// Tap weights of the kernel (centred, length 2·half + 1), in physical units:
/// `k0` smooths, `k1` gives the first derivative (1/s), `k2` the second (1/s²).
#[derive(Clone, Debug)]
pub struct Kernels {
    /// Smoothing weights (sum 1).
    pub k0: Vec<f64>,
    /// First-derivative weights.
    pub k1: Vec<f64>,
    /// Second-derivative weights.
    pub k2: Vec<f64>,
}

/// Half-width of the truncated Gaussian, in standard deviations.
const SPAN: f64 = 8.0;

/// Smallest σ in samples: the discrete moments of a sampled Gaussian match
/// the continuous ones to exp(−2π²σ²/Δt²), 3·10⁻⁹ at one sample.
pub const MIN_SIGMA_SAMPLES: f64 = 1.0;

impl Kernels {
    /// Gaussian kernels of standard deviation `sigma` seconds on a grid of `dt`.
    pub fn gaussian(sigma: f64, dt: f64) -> Kernels {
        let sigma = sigma.max(MIN_SIGMA_SAMPLES * dt);
        let half = (SPAN * sigma / dt).ceil() as isize;
        let taps: Vec<f64> = (-half..=half).map(|j| j as f64 * dt).collect();
        // convolution y_k = Σ_j k[j] x_{k+j−half}: tap j is at lag τ = (half − j)·dt
        let lag = |j: usize| taps[taps.len() - 1 - j];
        let w: Vec<f64> = (0..taps.len())
            .map(|j| (-0.5 * (lag(j) / sigma).powi(2)).exp())
            .collect();
        let norm: f64 = w.iter().sum();
        let k0: Vec<f64> = w.iter().map(|v| v / norm).collect();
        let s2 = sigma * sigma;
        let k1 = (0..taps.len()).map(|j| -lag(j) / s2 * k0[j]).collect();
        let k2 = (0..taps.len())
            .map(|j| (lag(j) * lag(j) / (s2 * s2) - 1.0 / s2) * k0[j])
            .collect();
        Kernels { k0, k1, k2 }
    }

    /// Half-width in samples.
    pub fn half(&self) -> usize {
        self.k0.len() / 2
    }

    /// Root sum of squares of a kernel: the noise gain for white input.
    pub fn gain(k: &[f64]) -> f64 {
        k.iter().map(|v| v * v).sum::<f64>().sqrt()
    }
}

/// Outputs computed together by [`correlate`]: independent sums the CPU
/// and the vectoriser can overlap (one sum alone waits on every addition).
const BLOCK: usize = 16;
/// The same for strided outputs (scalar loads; fewer sums fit in registers).
const STRIDED_BLOCK: usize = 8;

/// `out[o] = init + Σ_j k[j]·x[start + o·stride + j]`, every sum in tap
/// order, so the result is bit for bit that of the plain loop; several
/// outputs at a time. `x` must cover every tap.
pub(crate) fn correlate(
    x: &[f64],
    k: &[f64],
    start: usize,
    stride: usize,
    init: f64,
    out: &mut [f64],
) {
    let stride = stride.max(1);
    let len = k.len();
    let done = if stride == 1 {
        let mut blocks = out.chunks_exact_mut(BLOCK);
        for (b, block) in (&mut blocks).enumerate() {
            let base = start + b * BLOCK;
            let xs = &x[base..base + BLOCK + len - 1];
            let mut acc = [init; BLOCK];
            for (j, &kj) in k.iter().enumerate() {
                for (a, &v) in acc.iter_mut().zip(&xs[j..j + BLOCK]) {
                    *a += kj * v;
                }
            }
            block.copy_from_slice(&acc);
        }
        out.len() / BLOCK * BLOCK
    } else {
        let mut blocks = out.chunks_exact_mut(STRIDED_BLOCK);
        for (b, block) in (&mut blocks).enumerate() {
            let base = start + b * STRIDED_BLOCK * stride;
            let rows: [&[f64]; STRIDED_BLOCK] = std::array::from_fn(|l| {
                let s = base + l * stride;
                &x[s..s + len]
            });
            let mut acc = [init; STRIDED_BLOCK];
            for (j, &kj) in k.iter().enumerate() {
                for (a, r) in acc.iter_mut().zip(&rows) {
                    *a += kj * r[j];
                }
            }
            block.copy_from_slice(&acc);
        }
        out.len() / STRIDED_BLOCK * STRIDED_BLOCK
    };
    for (o, y) in out.iter_mut().enumerate().skip(done) {
        let base = start + o * stride;
        let mut s = init;
        for (&kj, &v) in k.iter().zip(&x[base..base + len]) {
            s += kj * v;
        }
        *y = s;
    }
}

/// Valid-part convolution: output sample i is centred on input i + half.
fn convolve(x: &[f64], k: &[f64]) -> Vec<f64> {
    if x.len() < k.len() {
        return Vec::new();
    }
    let mut out = vec![0.0; x.len() - k.len() + 1];
    // −0.0: what `Iterator::sum` starts from
    correlate(x, k, 0, 1, -0.0, &mut out);
    out
}

/// Centred smoothing by the kernel `k` (odd length, positive weights) at
/// samples 0, `stride`, 2·`stride`, …: y_i = Σ_j k_j x_{i+j−h} / Σ_j k_j,
/// both sums over the taps inside the record, in tap order (the kernel is
/// renormalised at the ends; an input sample is kept where no weight
/// covers it). Interior samples go through `correlate`.
pub fn smooth_renormalised(x: &[f64], k: &[f64], stride: usize) -> Vec<f64> {
    let stride = stride.max(1);
    let n = x.len();
    let h = k.len() / 2;
    let mut out = vec![0.0; n.div_ceil(stride)];
    if k.is_empty() {
        for (o, v) in out.iter_mut().zip(x.iter().step_by(stride)) {
            *o = *v;
        }
        return out;
    }
    // interior: every tap inside, i − h ≥ 0 and i − h + len − 1 ≤ n − 1
    let first = h.div_ceil(stride).min(out.len());
    let last = match (n + h + 1).checked_sub(k.len()) {
        Some(end) => end.div_ceil(stride).clamp(first, out.len()),
        None => first,
    };
    let mut w_all = 0.0;
    for &kj in k {
        w_all += kj;
    }
    if last > first {
        let interior = &mut out[first..last];
        correlate(x, k, first * stride - h, stride, 0.0, interior);
        for (o, i) in interior.iter_mut().zip((first..).map(|o| o * stride)) {
            *o = if w_all > 0.0 { *o / w_all } else { x[i] };
        }
    }
    for o in (0..first).chain(last..out.len()) {
        let i = o * stride;
        let (mut s, mut w) = (0.0, 0.0);
        for (j, kj) in k.iter().enumerate() {
            let p = i as isize + j as isize - h as isize;
            if p >= 0 && (p as usize) < n {
                s += kj * x[p as usize];
                w += kj;
            }
        }
        out[o] = if w > 0.0 { s / w } else { x[i] };
    }
    out
}

/// The dataset with every signal filtered by the Gaussian kernel of `sigma`
/// seconds, trimmed by the kernel's half-width at both ends (those samples
/// have no centred estimate). Positions are smoothed and differentiated;
/// measured velocity or acceleration columns are smoothed, not replaced.
/// Torques are smoothed. `q_noise` and `tau_noise` stay the raw σ (the noise
/// floor propagates them through the kernels); `qd_noise` and `qdd_noise`
/// describe the filtered columns.
pub fn consistent(data: &Dataset, sigma: f64) -> Dataset {
    let kern = Kernels::gaussian(sigma, data.dt);
    let sigma = sigma.max(MIN_SIGMA_SAMPLES * data.dt);
    let half = kern.half();
    let n = data.t.len();
    if n <= 2 * half + 1 {
        return data.clone();
    }
    let g0 = Kernels::gain(&kern.k0);
    let g1 = Kernels::gain(&kern.k1);
    let g2 = Kernels::gain(&kern.k2);
    let source = DerivativeSource::Gaussian { sigma };
    let channels = data
        .channels
        .iter()
        .map(|c| {
            let raw = &c.q;
            let (qd, qd_noise, qd_source) = match c.qd_source {
                DerivativeSource::Measured => (
                    convolve(&c.qd, &kern.k0),
                    c.qd_noise * g0,
                    DerivativeSource::Measured,
                ),
                _ => (convolve(raw, &kern.k1), c.q_noise * g1, source.clone()),
            };
            let (qdd, qdd_noise, qdd_source) = match c.qdd_source {
                DerivativeSource::Measured => (
                    convolve(&c.qdd, &kern.k0),
                    c.qdd_noise * g0,
                    DerivativeSource::Measured,
                ),
                _ => (convolve(raw, &kern.k2), c.q_noise * g2, source.clone()),
            };
            Channel {
                name: c.name.clone(),
                measured: c.measured,
                q: convolve(raw, &kern.k0),
                qd,
                qdd,
                tau: c.tau.as_ref().map(|t| convolve(t, &kern.k0)),
                qd_source,
                qdd_source,
                q_noise: c.q_noise,
                tau_noise: c.tau_noise,
                qd_noise,
                qdd_noise,
                qd_bias: 0.0,
                qdd_bias: 0.0,
            }
        })
        .collect();
    Dataset {
        source: data.source.clone(),
        t: data.t[half..n - half].to_vec(),
        dt: data.dt,
        channels,
        notes: data.notes.clone(),
        edge: 0,
        residual_sigma: 0.0,
        clipped: data.clipped.clone(),
    }
}

/// Whether a dataset is already consistently filtered.
pub fn is_filtered(data: &Dataset) -> bool {
    data.channels.iter().any(|c| {
        matches!(c.qdd_source, DerivativeSource::Gaussian { .. })
            || matches!(c.qd_source, DerivativeSource::Gaussian { .. })
    })
}

/// Narrowest state kernel [`prepare`] picks, in samples. Narrower kernels
/// leave less second-order filtering error in nonlinear terms (∝ σ₀²) but
/// more bias from products of noise (q and q̈ noise are correlated through
/// the kernels, ∝ σ₀⁻³); two samples balanced them on FERIC recordings at
/// 100 Hz (residual RMS of the true model 1.0–1.2× its noise floor, against
/// 1.3–1.4× at 1.5 samples and up to 2× at 3).
pub const STATE_SIGMA_SAMPLES: f64 = 2.0;

/// Settings of [`prepare`].
#[derive(Clone, Debug, PartialEq)]
pub struct FilterOptions {
    /// Force σ₀ (s) of the state kernel.
    pub state_sigma: Option<f64>,
    /// Force σ (s) of the whole residual filter.
    pub total_sigma: Option<f64>,
    /// Velocity (rad/s or m/s) the state's q̇ noise must stay well below:
    /// the Coulomb smoothing velocity of friction models.
    pub velocity_resolution: f64,
    /// Largest σ of the residual filter, s: keeps the machine's lowest modes
    /// (a forwarder's tyre bounce near 2 Hz) in the band.
    pub max_sigma: f64,
}

impl Default for FilterOptions {
    fn default() -> Self {
        FilterOptions {
            state_sigma: None,
            total_sigma: None,
            velocity_resolution: 0.01,
            max_sigma: 0.1,
        }
    }
}

/// Consistent filtering with widths chosen from the data.
///
/// The state kernel σ₀ is the narrowest (≥ [`STATE_SIGMA_SAMPLES`]) that keeps the q̇
/// noise below a fifth of `velocity_resolution`: the model is evaluated on
/// a nearly unfiltered state, so the second-order error of filtering
/// nonlinear terms (∝ σ₀²) stays small. Residuals are then smoothed to the
/// total σ at which, on every coordinate with a torque column, the position
/// noise propagated through q̈ (`inertia[c][j]` ≥ |M_cj| along the record)
/// falls to the torque noise (at least 10⁻⁴ of that torque's RMS), capped
/// at `max_sigma`. Already filtered data is returned as it is.
pub fn prepare(data: &Dataset, inertia: &[Vec<f64>], opts: &FilterOptions) -> Dataset {
    if is_filtered(data) || data.t.len() < 16 {
        return data.clone();
    }
    let dt = data.dt;
    let lo = MIN_SIGMA_SAMPLES * dt;
    let sigma0 = opts.state_sigma.unwrap_or_else(|| {
        let mut s = STATE_SIGMA_SAMPLES * dt;
        let cap = (opts.max_sigma / 2.0).max(lo);
        while s < cap {
            let g1 = Kernels::gain(&Kernels::gaussian(s, dt).k1);
            let worst = data
                .channels
                .iter()
                .filter(|c| c.measured && c.qd_source != DerivativeSource::Measured)
                .map(|c| c.q_noise * g1)
                .fold(0.0, f64::max);
            if worst <= 0.2 * opts.velocity_resolution {
                break;
            }
            s *= 1.1;
        }
        s.min(cap)
    });
    let total = opts
        .total_sigma
        .unwrap_or_else(|| choose_total(data, inertia, sigma0, opts.max_sigma))
        .max(sigma0);
    let mut out = consistent(data, sigma0);
    out.residual_sigma = (total * total - sigma0 * sigma0).max(0.0).sqrt();
    // within 5σ of the ends the residual kernel is truncated and no longer
    // composes with the state kernel into a derivative kernel: raw q̈ noise
    // leaks through there, so statistics leave those samples out
    out.edge = ((5.0 * out.residual_sigma / dt).ceil() as usize).min(out.t.len() / 4);
    out.notes.push(format!(
        "consistent filtering: q, q̇, q̈ and τ through one Gaussian kernel (σ₀ = {:.1} ms) before the model, \
         residuals smoothed on to σ = {:.0} ms in all (−3 dB at {:.2} Hz); {} samples trimmed at each end",
        sigma0 * 1e3,
        total * 1e3,
        (2f64.ln()).sqrt() / (2.0 * std::f64::consts::PI * total),
        (data.t.len() - out.t.len()) / 2
    ));
    out
}

fn choose_total(data: &Dataset, inertia: &[Vec<f64>], sigma0: f64, max_sigma: f64) -> f64 {
    let dt = data.dt;
    let rms = |x: &[f64]| (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt();
    let mut sigma = (sigma0 * 2f64.sqrt()).max(4.0 * dt);
    let max_sigma = max_sigma.max(sigma);
    loop {
        let k = Kernels::gaussian(sigma, dt);
        let (g0, g2) = (Kernels::gain(&k.k0), Kernels::gain(&k.k2));
        let ok = data.channels.iter().enumerate().all(|(c, ch)| {
            let Some(tau) = &ch.tau else { return true };
            if !ch.measured {
                return true;
            }
            let angle: f64 = data
                .channels
                .iter()
                .enumerate()
                .filter(|(_, cj)| cj.measured && cj.qdd_source != DerivativeSource::Measured)
                .map(|(j, cj)| (inertia[c][j] * cj.q_noise * g2).powi(2))
                .sum::<f64>()
                .sqrt();
            angle <= ch.tau_noise.max(1e-4 * rms(tau)) * g0
        });
        if ok || sigma >= max_sigma {
            return sigma.min(max_sigma);
        }
        sigma *= 1.1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plain loop the blocked versions replace.
    fn smooth_reference(x: &[f64], k: &[f64], stride: usize) -> Vec<f64> {
        let h = k.len() / 2;
        let n = x.len();
        (0..n)
            .step_by(stride)
            .map(|i| {
                let (mut s, mut w) = (0.0, 0.0);
                for (j, kj) in k.iter().enumerate() {
                    let p = i as isize + j as isize - h as isize;
                    if p >= 0 && (p as usize) < n {
                        s += kj * x[p as usize];
                        w += kj;
                    }
                }
                if w > 0.0 { s / w } else { x[i] }
            })
            .collect()
    }

    #[test]
    fn blocked_smoothing_and_convolution_match_the_plain_loops_bit_for_bit() {
        let mut seed = 7u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for n in [0, 1, 5, 16, 17, 40, 333, 1000] {
            let x: Vec<f64> = (0..n).map(|_| next()).collect();
            for sigma in [0.5, 1.0, 2.3, 9.0, 60.0] {
                let k = Kernels::gaussian(sigma, 1.0);
                for stride in [1, 2, 3, 7, 25] {
                    let fast = smooth_renormalised(&x, &k.k0, stride);
                    let slow = smooth_reference(&x, &k.k0, stride);
                    assert_eq!(fast.len(), slow.len(), "n {n} σ {sigma} stride {stride}");
                    for (a, b) in fast.iter().zip(&slow) {
                        assert_eq!(a.to_bits(), b.to_bits(), "n {n} σ {sigma} stride {stride}");
                    }
                }
                let plain: Vec<f64> = if n < k.k1.len() {
                    Vec::new()
                } else {
                    (0..=n - k.k1.len())
                        .map(|i| {
                            x[i..i + k.k1.len()]
                                .iter()
                                .zip(&k.k1)
                                .map(|(a, b)| a * b)
                                .sum()
                        })
                        .collect()
                };
                let fast = convolve(&x, &k.k1);
                assert_eq!(fast.len(), plain.len());
                for (a, b) in fast.iter().zip(&plain) {
                    assert_eq!(a.to_bits(), b.to_bits(), "n {n} σ {sigma}");
                }
            }
        }
    }

    #[test]
    fn kernels_differentiate_polynomials_and_sines() {
        let dt = 0.01;
        let k = Kernels::gaussian(0.03, dt);
        let h = k.half();
        let t: Vec<f64> = (0..400).map(|i| i as f64 * dt).collect();
        // a cubic: the Gaussian smooths it by σ² q̈/2, exactly
        let q: Vec<f64> = t
            .iter()
            .map(|&x| 1.0 + 2.0 * x - 3.0 * x * x + x * x * x)
            .collect();
        let q1 = convolve(&q, &k.k1);
        let q2 = convolve(&q, &k.k2);
        for i in [0, 50, 200] {
            let x = t[i + h];
            assert!((q2[i] - (-6.0 + 6.0 * x)).abs() < 1e-9, "{}", q2[i]);
            let s2 = 0.03f64 * 0.03;
            assert!((q1[i] - (2.0 - 6.0 * x + 3.0 * x * x + 3.0 * s2)).abs() < 1e-9);
        }
        // a sine: every derivative attenuated by the same exp(−ω²σ²/2)
        let w = 7.0;
        let q: Vec<f64> = t.iter().map(|&x| (w * x).sin()).collect();
        let a = (-0.5 * (w * 0.03f64).powi(2)).exp();
        let (q0, q2) = (convolve(&q, &k.k0), convolve(&q, &k.k2));
        for i in [10, 100, 300] {
            let x = t[i + h];
            assert!((q0[i] - a * (w * x).sin()).abs() < 1e-9);
            assert!((q2[i] + a * w * w * (w * x).sin()).abs() < 1e-7);
        }
    }
}
