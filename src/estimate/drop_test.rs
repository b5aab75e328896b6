//! Tyre damping from a drop test (paper §4d, Eq. 23, Fig. 6).
//!
//! The hub acceleration `a(t)` is integrated twice (trapezoid rule) to the
//! hub displacement; the quadratic drift that a constant accelerometer bias,
//! the initial velocity and the static offset create is removed by a
//! least-squares quadratic fit. The extrema of the oscillation are located
//! (hysteresis, then a parabola fitted over ±1/12 of the period around each
//! one) and each extremum's amplitude is measured from the mean of its two
//! neighbours, `A_k = |e_k − (e_{k−1} + e_{k+1})/2|`, which cancels any
//! remaining offset and linear drift exactly. For a damped oscillation the
//! amplitudes one period apart satisfy Eq. 23,
//! `ln(A_k / A_{k+2}) = 2πζ/√(1 − ζ²)`, so every successive pair gives
//! `ζ = δ / √(4π² + δ²)`; the estimate is their mean, the spread their
//! standard deviation. The acceleration of a damped harmonic oscillation
//! decays with the same envelope, so the same analysis of the acceleration
//! peaks is a cross-check.
//!
//! The half period is the slope of the extremum times against their index;
//! `ω_n = ω_d / √(1 − ζ²)`, `k = m ω_n²` and `b = 2 ζ √(k m) = 2 ζ m ω_n`.

use std::f64::consts::PI;

use super::stats::{LineFit, line_fit, mean, poly_fit, sample_std};
use super::{Columns, EstimateError, G0, Measured, positive};

/// Units of the acceleration column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AccelUnit {
    /// m/s².
    MetrePerSecond2,
    /// Multiples of standard gravity (9.80665 m/s²).
    G,
}

impl AccelUnit {
    /// Factor to m/s².
    pub fn to_si(self) -> f64 {
        match self {
            AccelUnit::MetrePerSecond2 => 1.0,
            AccelUnit::G => G0,
        }
    }
}

impl std::str::FromStr for AccelUnit {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "m/s2" | "m/s^2" | "m/s²" | "mps2" | "si" => Ok(AccelUnit::MetrePerSecond2),
            "g" => Ok(AccelUnit::G),
            other => Err(format!(
                "unknown acceleration unit `{other}`; use `m/s2` or `g`"
            )),
        }
    }
}

/// An extremum of the oscillation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Extremum {
    /// Time, s (refined by the parabola fit).
    pub time: f64,
    /// Signal value at the extremum.
    pub value: f64,
    /// Maximum (`true`) or minimum.
    pub is_max: bool,
}

/// Logarithmic-decrement analysis of one signal.
#[derive(Clone, Debug, PartialEq)]
pub struct Decrement {
    /// The extrema used, alternating maxima and minima.
    pub extrema: Vec<Extremum>,
    /// Amplitude of each interior extremum (`extrema[1..n-1]`), from the
    /// mean of its neighbours.
    pub amplitudes: Vec<f64>,
    /// ζ of every pair of amplitudes one period apart.
    pub pair_zetas: Vec<f64>,
    /// Mean ζ with its standard error (`std / √pairs`, `pairs − 1` dof).
    pub zeta: Measured,
    /// Standard deviation of the pair values (the spread); 0 for one pair.
    pub zeta_spread: f64,
    /// Fit of extremum time against index (slope = half the damped period).
    pub half_period: LineFit,
}

impl Decrement {
    /// Number of maxima among the extrema.
    pub fn peaks(&self) -> usize {
        self.extrema.iter().filter(|e| e.is_max).count()
    }

    /// Damped angular frequency ω_d = π / (half period), rad/s.
    pub fn damped_frequency(&self) -> Measured {
        let h = self.half_period.slope;
        let w = PI / h;
        Measured::new(
            w,
            w * self.half_period.slope_se / h,
            (self.half_period.n.max(3) - 2) as f64,
        )
    }
}

/// Result of [`estimate`].
#[derive(Clone, Debug, PartialEq)]
pub struct DropTestEstimate {
    /// Analysis of the displacement (the paper's method; the primary result).
    pub displacement: Decrement,
    /// Cross-check on the acceleration peaks, if enough were found.
    pub acceleration: Option<Decrement>,
    /// Damping ratio (from the displacement).
    pub zeta: Measured,
    /// Spread (standard deviation) of ζ over the pairs.
    pub zeta_spread: f64,
    /// Damped angular frequency, rad/s.
    pub damped_frequency: Measured,
    /// Undamped natural angular frequency ω_n, rad/s.
    pub natural_frequency: Measured,
    /// Stiffness `k = m ω_n²`, N/m.
    pub stiffness: Measured,
    /// Damping coefficient `b = 2 ζ √(k m)`, N·s/m.
    pub damping: Measured,
    /// Mass on the hub, kg.
    pub mass: f64,
    /// Warnings for the user.
    pub warnings: Vec<String>,
}

/// Cumulative trapezoid integral of `y(t)`, starting at 0.
pub fn cumulative_trapezoid(t: &[f64], y: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(t.len());
    let mut acc = 0.0;
    for i in 0..t.len() {
        if i > 0 {
            acc += 0.5 * (y[i] + y[i - 1]) * (t[i] - t[i - 1]);
        }
        out.push(acc);
    }
    out
}

/// Hub displacement from acceleration: double trapezoid integration, then a
/// least-squares quadratic (bias, initial velocity, offset) removed.
pub fn displacement(t: &[f64], accel: &[f64]) -> Vec<f64> {
    let v = cumulative_trapezoid(t, accel);
    let x = cumulative_trapezoid(t, &v);
    match poly_fit(t, &x, 2) {
        Some(p) => t.iter().zip(&x).map(|(&ti, &xi)| xi - p.eval(ti)).collect(),
        None => x,
    }
}

/// Candidate extrema by hysteresis: a maximum is confirmed once the signal
/// has fallen `delta` below it, a minimum once it has risen `delta` above it.
fn hysteresis_extrema(s: &[f64], delta: f64) -> Vec<(usize, bool)> {
    let mut out = Vec::new();
    let (mut imax, mut imin) = (0, 0);
    let mut looking_for_max: Option<bool> = None;
    for i in 0..s.len() {
        if s[i] > s[imax] {
            imax = i;
        }
        if s[i] < s[imin] {
            imin = i;
        }
        let found_max = s[imax] - s[i] > delta;
        let found_min = s[i] - s[imin] > delta;
        match looking_for_max {
            None if found_max && imax < i => {
                out.push((imax, true));
                looking_for_max = Some(false);
                imin = i;
            }
            None if found_min && imin < i => {
                out.push((imin, false));
                looking_for_max = Some(true);
                imax = i;
            }
            Some(true) if found_max => {
                out.push((imax, true));
                looking_for_max = Some(false);
                imin = i;
            }
            Some(false) if found_min => {
                out.push((imin, false));
                looking_for_max = Some(true);
                imax = i;
            }
            _ => {}
        }
    }
    out
}

/// Centred moving average over `w` samples (shrinking at the ends).
fn moving_average(s: &[f64], w: usize) -> Vec<f64> {
    let h = w / 2;
    let n = s.len();
    let mut prefix = vec![0.0; n + 1];
    for i in 0..n {
        prefix[i + 1] = prefix[i] + s[i];
    }
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(h), (i + h + 1).min(n));
            (prefix[b] - prefix[a]) / (b - a) as f64
        })
        .collect()
}

/// White-noise level of a densely sampled signal from its second
/// differences (robust: median absolute value).
fn noise_std(s: &[f64]) -> f64 {
    if s.len() < 3 {
        return 0.0;
    }
    let mut d: Vec<f64> = s
        .windows(3)
        .map(|w| (w[2] - 2.0 * w[1] + w[0]).abs())
        .collect();
    d.sort_by(f64::total_cmp);
    d[d.len() / 2] / (0.6745 * 6f64.sqrt())
}

/// Refines candidate extrema with a parabola over `t_i ± hw`; drops those
/// whose window leaves the record.
fn refine(t: &[f64], s: &[f64], cands: &[(usize, bool)], hw: f64) -> Vec<Extremum> {
    let (t0, t1) = (t[0], t[t.len() - 1]);
    let mut out = Vec::new();
    for &(i, is_max) in cands {
        let ti = t[i];
        if ti - hw < t0 || ti + hw > t1 {
            continue;
        }
        let a = t.partition_point(|&v| v < ti - hw);
        let b = t.partition_point(|&v| v <= ti + hw);
        let (a, b) = if b - a >= 3 {
            (a, b)
        } else {
            (i.saturating_sub(1), (i + 2).min(t.len()))
        };
        let mut e = Extremum {
            time: ti,
            value: s[i],
            is_max,
        };
        if let Some(p) = poly_fit(&t[a..b], &s[a..b], 2) {
            let (c1, c2) = (p.coef[1], p.coef[2]);
            let right_sign = if is_max { c2 < 0.0 } else { c2 > 0.0 };
            if right_sign {
                let u = -c1 / (2.0 * c2);
                if u.abs() <= 1.0 {
                    let tv = p.center + u * p.scale;
                    e = Extremum {
                        time: tv,
                        value: p.eval(tv),
                        is_max,
                    };
                }
            }
        }
        out.push(e);
    }
    out
}

/// Logarithmic decrement of a sequence of alternating extrema.
fn decrement(extrema: Vec<Extremum>, what: &str) -> Result<Decrement, EstimateError> {
    let peaks = extrema.iter().filter(|e| e.is_max).count();
    if peaks < 3 || extrema.len() < 5 {
        return Err(EstimateError::new(
            format!(
                "the {what} shows only {peaks} peak(s) ({} extrema) clear of the record ends; the logarithmic \
                 decrement needs at least 3 peaks",
                extrema.len()
            ),
            "record a longer part of the oscillation (several periods after the release) at a higher sampling rate; \
             check that the column `accel` holds the hub acceleration",
        ));
    }
    let amplitudes: Vec<f64> = extrema
        .windows(3)
        .map(|w| (w[1].value - 0.5 * (w[0].value + w[2].value)).abs())
        .collect();
    let mut pair_zetas = Vec::new();
    for k in 0..amplitudes.len().saturating_sub(2) {
        let (a1, a2) = (amplitudes[k], amplitudes[k + 2]);
        if a1 > 0.0 && a2 > 0.0 {
            let d = (a1 / a2).ln();
            pair_zetas.push(d / (4.0 * PI * PI + d * d).sqrt());
        }
    }
    if pair_zetas.is_empty() {
        return Err(EstimateError::new(
            format!("the {what} has no usable pair of amplitudes"),
            "",
        ));
    }
    let m = pair_zetas.len();
    let spread = sample_std(&pair_zetas);
    let zeta = Measured::new(
        mean(&pair_zetas),
        spread / (m as f64).sqrt(),
        (m.max(2) - 1) as f64,
    );
    let idx: Vec<f64> = (0..extrema.len()).map(|k| k as f64).collect();
    let times: Vec<f64> = extrema.iter().map(|e| e.time).collect();
    let half_period = line_fit(&idx, &times).expect("at least 5 extrema");
    Ok(Decrement {
        extrema,
        amplitudes,
        pair_zetas,
        zeta,
        zeta_spread: spread,
        half_period,
    })
}

/// Checks that the times increase strictly; `label(i)` names sample `i`.
fn check_times(t: &[f64], label: &dyn Fn(usize) -> String) -> Result<(), EstimateError> {
    for i in 1..t.len() {
        if t[i] <= t[i - 1] {
            let what = if t[i] == t[i - 1] {
                "repeats"
            } else {
                "goes back from"
            };
            return Err(EstimateError::new(
                format!(
                    "{}: time t = {} {what} the previous row's t = {}",
                    label(i),
                    t[i],
                    t[i - 1]
                ),
                "the column `t` must increase strictly; sort the rows by time and remove duplicate samples",
            ));
        }
    }
    Ok(())
}

/// Drop-test analysis of CSV columns `t` (s) and `accel` (in `unit`).
pub fn estimate_columns(
    cols: &Columns,
    unit: AccelUnit,
    mass: f64,
) -> Result<DropTestEstimate, EstimateError> {
    let t = &cols.values[0];
    check_times(t, &|i| format!("`{}`, {}", cols.source, cols.row_label(i)))?;
    let a: Vec<f64> = cols.values[1].iter().map(|v| v * unit.to_si()).collect();
    estimate(t, &a, mass)
}

/// Drop-test analysis of hub acceleration `accel` (m/s²) sampled at times
/// `t` (s, strictly increasing) with `mass` (kg) on the hub.
pub fn estimate(t: &[f64], accel: &[f64], mass: f64) -> Result<DropTestEstimate, EstimateError> {
    let mass = positive(
        "the mass",
        mass,
        "kg",
        "give the mass carried by the tyre in the drop test in kg (`--mass`)",
    )?;
    if t.len() != accel.len() {
        return Err(EstimateError::new(
            "time and acceleration columns differ in length",
            "",
        ));
    }
    check_times(t, &|i| format!("sample #{}", i + 1))?;
    if t.len() < 20 {
        return Err(EstimateError::new(
            format!("{} samples are too few for a drop test", t.len()),
            "record the acceleration at a rate of at least 20 samples per oscillation period, over several periods",
        ));
    }
    let mut warnings = Vec::new();
    let x = displacement(t, accel);
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    let rough = hysteresis_extrema(&x, 0.05 * (hi - lo));
    if rough.len() < 3 {
        return Err(EstimateError::new(
            format!(
                "no oscillation found in the displacement (only {} extrema)",
                rough.len()
            ),
            "check that the column `accel` holds the hub acceleration of an underdamped oscillation",
        ));
    }
    let mut gaps: Vec<f64> = rough.windows(2).map(|w| t[w[1].0] - t[w[0].0]).collect();
    gaps.sort_by(f64::total_cmp);
    let period = 2.0 * gaps[gaps.len() / 2];
    let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    if period < 20.0 * dt {
        warnings.push(format!(
            "only {:.0} samples per period: sample faster (≥ 20 per period) for reliable peaks",
            period / dt
        ));
    }
    let hw = period / 12.0;
    let disp = decrement(refine(t, &x, &rough, hw), "displacement")?;

    // Cross-check on the acceleration peaks: smooth over ±hw against noise,
    // hysteresis well above the noise, parabola refinement on the raw data.
    let w = ((2.0 * hw / dt).round() as usize).max(1) | 1;
    let sm = moving_average(accel, w);
    let (alo, ahi) = sm
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    let sigma = noise_std(accel) / (w as f64).sqrt();
    let delta_a = (0.05 * (ahi - alo)).max(8.0 * sigma);
    let acc_cands = hysteresis_extrema(&sm, delta_a);
    let acceleration = match decrement(refine(t, accel, &acc_cands, hw), "acceleration") {
        Ok(d) => Some(d),
        Err(e) => {
            warnings.push(format!(
                "no cross-check on the acceleration peaks: {}",
                e.message
            ));
            None
        }
    };

    let zeta = disp.zeta;
    let z = zeta.value;
    if !(z > 0.0 && z < 1.0) {
        return Err(EstimateError::new(
            format!(
                "the damping ratio came out as {z:.4}, outside (0, 1): the oscillation does not decay"
            ),
            "check the record: it should start at the release and show a decaying oscillation",
        ));
    }
    if let Some(acc) = &acceleration {
        let diff = (acc.zeta.value - z).abs();
        let tol = 3.0 * (acc.zeta.std_uncertainty.powi(2) + zeta.std_uncertainty.powi(2)).sqrt();
        if diff > tol.max(0.1 * z) {
            warnings.push(format!(
                "the acceleration peaks give ζ = {:.4}, the displacement {z:.4}: they disagree by more than their \
                 uncertainty (noise, drift or a non-linear tyre)",
                acc.zeta.value
            ));
        }
    }
    if disp.pair_zetas.len() < 2 {
        warnings.push("only one pair of periods: no spread of ζ available".to_string());
    }
    let wd = disp.damped_frequency();
    let root = (1.0 - z * z).sqrt();
    let wn_v = wd.value / root;
    // ∂ω_n/∂ζ = ω_n ζ / (1 − ζ²)
    let u_wn = ((wd.std_uncertainty / root).powi(2)
        + (wn_v * z / (1.0 - z * z) * zeta.std_uncertainty).powi(2))
    .sqrt();
    let dof_wn = wd.dof.min(zeta.dof);
    let wn = Measured::new(wn_v, u_wn, dof_wn);
    let k = mass * wn_v * wn_v;
    let stiffness = Measured::new(k, 2.0 * k * u_wn / wn_v, dof_wn);
    let b = 2.0 * z * mass * wn_v;
    let u_b = b * ((zeta.std_uncertainty / z).powi(2) + (u_wn / wn_v).powi(2)).sqrt();
    let damping = Measured::new(b, u_b, dof_wn);
    Ok(DropTestEstimate {
        zeta_spread: disp.zeta_spread,
        displacement: disp,
        acceleration,
        zeta,
        damped_frequency: wd,
        natural_frequency: wn,
        stiffness,
        damping,
        mass,
        warnings,
    })
}
