//! Small statistics toolkit: Student-t and normal quantiles, sample moments,
//! least-squares line and low-order polynomial fits.
//!
//! The quantiles are computed from the regularized incomplete beta / gamma
//! functions (continued fractions, Numerical Recipes style) and inverted by
//! bisection, so they are accurate to ~1e-12 for any real `dof > 0`.

use std::f64::consts::{PI, SQRT_2};

/// `ln Γ(x)` for `x > 0` (Lanczos, g = 7, 9 terms; relative error ~1e-15).
pub fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // reflection: Γ(x) Γ(1 − x) = π / sin(πx)
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, &c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Continued fraction for the incomplete beta function (modified Lentz).
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..100_000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// Regularized incomplete beta function `I_x(a, b)`, `a, b > 0`, `0 ≤ x ≤ 1`.
pub fn inc_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_bt = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    let bt = ln_bt.exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        bt * beta_cf(a, b, x) / a
    } else {
        1.0 - bt * beta_cf(b, a, 1.0 - x) / b
    }
}

/// Regularized upper incomplete gamma `Q(a, x)`, `a > 0`, `x ≥ 0`.
fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let ln_pre = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        // series for P
        let (mut ap, mut sum) = (a, 1.0 / a);
        let mut del = sum;
        for _ in 0..100_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        1.0 - sum * ln_pre.exp()
    } else {
        // continued fraction for Q (modified Lentz)
        const TINY: f64 = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..100_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        ln_pre.exp() * h
    }
}

/// Complementary error function.
pub fn erfc(x: f64) -> f64 {
    if x >= 0.0 {
        gamma_q(0.5, x * x)
    } else {
        2.0 - gamma_q(0.5, x * x)
    }
}

/// Standard normal CDF Φ(x).
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / SQRT_2)
}

/// Student-t CDF with `dof > 0` degrees of freedom (`dof = ∞` gives Φ).
pub fn student_t_cdf(t: f64, dof: f64) -> f64 {
    if dof.is_infinite() {
        return normal_cdf(t);
    }
    let tail = 0.5 * inc_beta(dof / 2.0, 0.5, dof / (dof + t * t));
    if t >= 0.0 { 1.0 - tail } else { tail }
}

/// Inverts a continuous increasing CDF by bracketing and bisection.
fn invert(cdf: impl Fn(f64) -> f64, p: f64) -> f64 {
    // The distributions here are symmetric about 0.
    if p == 0.5 {
        return 0.0;
    }
    let (mut lo, mut hi) = if p > 0.5 { (0.0, 1.0) } else { (-1.0, 0.0) };
    while p > 0.5 && cdf(hi) < p && hi < 1e300 {
        lo = hi;
        hi *= 2.0;
    }
    while p < 0.5 && cdf(lo) > p && lo > -1e300 {
        hi = lo;
        lo *= 2.0;
    }
    for _ in 0..2000 {
        let mid = 0.5 * (lo + hi);
        if mid == lo || mid == hi {
            break;
        }
        if cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Standard normal quantile Φ⁻¹(p), `0 < p < 1`.
pub fn normal_quantile(p: f64) -> f64 {
    assert!(p > 0.0 && p < 1.0, "probability must be in (0, 1), got {p}");
    invert(normal_cdf, p)
}

/// Student-t quantile: the `t` with `P(T ≤ t) = p` for `dof` degrees of
/// freedom (`dof > 0`, not necessarily an integer; `f64::INFINITY` gives the
/// normal quantile). E.g. `student_t_quantile(0.975, 10.0) ≈ 2.228`.
///
/// For `dof > 1e5` the Cornish–Fisher expansion about the normal quantile is
/// used (error < 1e-15 there); otherwise the CDF is inverted by bisection.
///
/// # Panics
/// If `p` is not in (0, 1) or `dof` is not positive — callers validate.
pub fn student_t_quantile(p: f64, dof: f64) -> f64 {
    assert!(p > 0.0 && p < 1.0, "probability must be in (0, 1), got {p}");
    assert!(dof > 0.0, "degrees of freedom must be positive, got {dof}");
    if dof > 1e5 {
        let z = normal_quantile(p);
        if dof.is_infinite() {
            return z;
        }
        return cornish_fisher(z, dof);
    }
    invert(|t| student_t_cdf(t, dof), p)
}

/// Cornish–Fisher expansion of the Student-t quantile (Abramowitz & Stegun
/// 26.7.5), four terms.
pub fn cornish_fisher(z: f64, dof: f64) -> f64 {
    let z2 = z * z;
    let g1 = (z2 + 1.0) * z / 4.0;
    let g2 = ((5.0 * z2 + 16.0) * z2 + 3.0) * z / 96.0;
    let g3 = (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) * z / 384.0;
    let g4 = ((((79.0 * z2 + 776.0) * z2 + 1482.0) * z2 - 1920.0) * z2 - 945.0) * z / 92160.0;
    z + g1 / dof + g2 / dof.powi(2) + g3 / dof.powi(3) + g4 / dof.powi(4)
}

/// Two-sided 95 % coverage factor `t_{0.975, dof}`.
pub fn t95(dof: f64) -> f64 {
    student_t_quantile(0.975, dof)
}

/// Arithmetic mean (NaN for an empty slice).
pub fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Sample standard deviation (n − 1 denominator); 0 for fewer than 2 values.
pub fn sample_std(x: &[f64]) -> f64 {
    if x.len() < 2 {
        return 0.0;
    }
    let m = mean(x);
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

/// Ordinary least-squares line `y = intercept + slope · x`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineFit {
    /// Number of points.
    pub n: usize,
    /// Slope.
    pub slope: f64,
    /// Intercept (value at x = 0).
    pub intercept: f64,
    /// Standard error of the slope (`s / √Sxx`).
    pub slope_se: f64,
    /// Standard error of the intercept.
    pub intercept_se: f64,
    /// Residual standard deviation `s = √(SSE / (n − 2))`.
    pub residual_std: f64,
    /// Sum of squared residuals.
    pub sse: f64,
    /// Coefficient of determination.
    pub r_squared: f64,
}

/// Fits a straight line by least squares (centred sums, so large offsets in
/// `x` or `y` lose no precision). `None` if fewer than 2 points or all `x`
/// are equal.
pub fn line_fit(x: &[f64], y: &[f64]) -> Option<LineFit> {
    let n = x.len();
    if n < 2 || y.len() != n {
        return None;
    }
    let (mx, my) = (mean(x), mean(y));
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (&xi, &yi) in x.iter().zip(y) {
        let (dx, dy) = (xi - mx, yi - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    if sxx <= 0.0 || !sxx.is_finite() {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let sse: f64 = x
        .iter()
        .zip(y)
        .map(|(&xi, &yi)| (yi - intercept - slope * xi).powi(2))
        .sum();
    let s2 = if n > 2 { sse / (n - 2) as f64 } else { 0.0 };
    let r_squared = if syy > 0.0 { 1.0 - sse / syy } else { 1.0 };
    Some(LineFit {
        n,
        slope,
        intercept,
        slope_se: (s2 / sxx).sqrt(),
        intercept_se: (s2 * (1.0 / n as f64 + mx * mx / sxx)).sqrt(),
        residual_std: s2.sqrt(),
        sse,
        r_squared,
    })
}

/// A least-squares polynomial in the scaled variable `u = (x − center) / scale`.
#[derive(Clone, Debug, PartialEq)]
pub struct PolyFit {
    /// Centre of the scaling.
    pub center: f64,
    /// Scale (half the x range).
    pub scale: f64,
    /// Coefficients of `1, u, u², …`.
    pub coef: Vec<f64>,
    /// Sum of squared residuals.
    pub sse: f64,
}

impl PolyFit {
    /// Value of the polynomial at `x`.
    pub fn eval(&self, x: f64) -> f64 {
        let u = (x - self.center) / self.scale;
        self.coef.iter().rev().fold(0.0, |acc, &c| acc * u + c)
    }
}

/// Fits a polynomial of `degree` by least squares in scaled coordinates
/// (normal equations on `u ∈ [−1, 1]`, which are well conditioned for the low
/// degrees used here). `None` if there are not more points than coefficients
/// or the points do not determine the polynomial.
pub fn poly_fit(x: &[f64], y: &[f64], degree: usize) -> Option<PolyFit> {
    let n = x.len();
    let m = degree + 1;
    if n < m || y.len() != n {
        return None;
    }
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    let center = 0.5 * (lo + hi);
    let scale = 0.5 * (hi - lo);
    if scale <= 0.0 || !scale.is_finite() {
        return None;
    }
    let mut ata = nalgebra::DMatrix::<f64>::zeros(m, m);
    let mut aty = nalgebra::DVector::<f64>::zeros(m);
    let mut pows = vec![0.0; m];
    for (&xi, &yi) in x.iter().zip(y) {
        let u = (xi - center) / scale;
        let mut p = 1.0;
        for v in pows.iter_mut() {
            *v = p;
            p *= u;
        }
        for r in 0..m {
            aty[r] += pows[r] * yi;
            for c in 0..m {
                ata[(r, c)] += pows[r] * pows[c];
            }
        }
    }
    let coef = ata.cholesky()?.solve(&aty);
    let mut fit = PolyFit {
        center,
        scale,
        coef: coef.iter().copied().collect(),
        sse: 0.0,
    };
    fit.sse = x
        .iter()
        .zip(y)
        .map(|(&xi, &yi)| (yi - fit.eval(xi)).powi(2))
        .sum();
    Some(fit)
}

/// F statistic for adding the regressor `extra` to a straight-line fit of
/// `(x, y)`: `(SSE_line − SSE_ext) / (SSE_ext / (n − 3))`, with `n − 3`
/// degrees of freedom (the square of the t statistic of its coefficient).
/// `None` if `extra` is (nearly) a linear function of `x` or there are fewer
/// than 4 points. Guards exact data: a gain at rounding level is F = 0, an
/// exact fit with a real gain is F = ∞.
pub fn extra_term_f(x: &[f64], y: &[f64], extra: &[f64]) -> Option<f64> {
    let n = x.len();
    if n < 4 || y.len() != n || extra.len() != n {
        return None;
    }
    // Orthogonalize y and the extra regressor against {1, x}.
    let ly = line_fit(x, y)?;
    let le = line_fit(x, extra)?;
    let ry: Vec<f64> = x
        .iter()
        .zip(y)
        .map(|(&xi, &yi)| yi - ly.intercept - ly.slope * xi)
        .collect();
    let re: Vec<f64> = x
        .iter()
        .zip(extra)
        .map(|(&xi, &ei)| ei - le.intercept - le.slope * xi)
        .collect();
    let ee: f64 = re.iter().map(|v| v * v).sum();
    let ee_total: f64 = {
        let m = mean(extra);
        extra.iter().map(|v| (v - m).powi(2)).sum()
    };
    if ee <= 1e-12 * ee_total || ee == 0.0 {
        return None;
    }
    let ey: f64 = re.iter().zip(&ry).map(|(a, b)| a * b).sum();
    let gain = (ey * ey / ee).min(ly.sse);
    let sse_ext = ly.sse - gain;
    let my = mean(y);
    let sst: f64 = y.iter().map(|v| (v - my).powi(2)).sum();
    Some(if gain <= 1e-14 * sst {
        0.0
    } else if sse_ext <= 1e-28 * sst {
        f64::INFINITY
    } else {
        gain / (sse_ext / (n - 3) as f64)
    })
}

/// Result of testing whether data lie on a straight line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearityTest {
    /// F statistic of a quadratic term (gradual curvature).
    pub curvature_f: f64,
    /// Its critical value (level α/2).
    pub curvature_critical: f64,
    /// Largest F statistic of a hinge term `max(0, x − x_k)` over the knots
    /// `x_k` (a kink: linear, then stiffening or softening).
    pub kink_f: f64,
    /// Its critical value (level α/2, Bonferroni-corrected over the knots).
    pub kink_critical: f64,
    /// Knot of the largest hinge statistic.
    pub kink_at: f64,
    /// Whether either term is significant (the data is not a straight line).
    pub significant: bool,
}

/// Fewest points for [`linearity_test`].
pub const LINEARITY_MIN_POINTS: usize = 6;

/// Tests whether `(x, y)`, sorted by `x`, deviate significantly from a
/// straight line at overall level `alpha`: a quadratic term (level α/2) and
/// a hinge `max(0, x − x_k)` at up to 16 knots (level α/2 shared by the
/// knots, Bonferroni), each by its F (= t²) test. The hinge detects a
/// change of slope near one end, which a quadratic over the whole range
/// dilutes. `None` for fewer than [`LINEARITY_MIN_POINTS`] points or
/// degenerate `x`.
pub fn linearity_test(x: &[f64], y: &[f64], alpha: f64) -> Option<LinearityTest> {
    let n = x.len();
    if n < LINEARITY_MIN_POINTS {
        return None;
    }
    let (lo, hi) = (x[0], x[n - 1]);
    let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
    if half <= 0.0 {
        return None;
    }
    let dof = (n - 3) as f64;
    let crit = |a: f64| student_t_quantile(1.0 - a / 2.0, dof).powi(2);
    let quad: Vec<f64> = x.iter().map(|&v| ((v - mid) / half).powi(2)).collect();
    let curvature_f = extra_term_f(x, y, &quad).unwrap_or(0.0);
    let curvature_critical = crit(alpha / 2.0);
    // Knots at data points with at least two points beyond them on each side.
    let candidates: Vec<usize> = (2..n - 2)
        .filter(|&j| x[j] > x[0] && x[j] < x[n - 1])
        .collect();
    let step = candidates.len().div_ceil(16).max(1);
    let knots: Vec<usize> = candidates.into_iter().step_by(step).collect();
    let (mut kink_f, mut kink_at) = (0.0, f64::NAN);
    for &j in &knots {
        let h: Vec<f64> = x.iter().map(|&v| ((v - x[j]) / half).max(0.0)).collect();
        if let Some(f) = extra_term_f(x, y, &h)
            && f > kink_f
        {
            kink_f = f;
            kink_at = x[j];
        }
    }
    let kink_critical = crit(alpha / 2.0 / knots.len().max(1) as f64);
    Some(LinearityTest {
        curvature_f,
        curvature_critical,
        kink_f,
        kink_critical,
        kink_at,
        significant: curvature_f > curvature_critical || kink_f > kink_critical,
    })
}
