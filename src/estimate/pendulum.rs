//! Moment of inertia from a pendulum experiment (paper Eq. 20–22).
//!
//! A link of mass `m`, hung from a pivot at distance `l` from its centre of
//! mass, swings with small amplitude and period `T`:
//!
//! ```text
//! I₀ = m g l T² / (4π²)        about the pivot   (Eq. 21)
//! I_c = I₀ − m l²              about the COM     (Eq. 22)
//! ```
//!
//! Uncertainty: first-order propagation (GUM) of the standard error of the
//! mean period (type A, `n − 1` degrees of freedom), a systematic period
//! error, and the length and mass errors (type B, infinite degrees of
//! freedom); the 95 % interval uses the Student-t factor for the
//! Welch–Satterthwaite effective degrees of freedom.

use std::f64::consts::PI;

use super::stats::{mean, sample_std};
use super::{EstimateError, Measured, non_negative, positive};

/// Measurements of one pendulum experiment (SI units).
#[derive(Clone, Debug, PartialEq)]
pub struct PendulumInput {
    /// Measured periods of oscillation, s (one or more samples).
    pub periods: Vec<f64>,
    /// Systematic standard uncertainty of the period, s (timer calibration,
    /// reaction time); not reduced by averaging. 0 if unknown.
    pub period_error: f64,
    /// Mass of the link, kg.
    pub mass: f64,
    /// Standard uncertainty of the mass, kg.
    pub mass_error: f64,
    /// Distance pivot → centre of mass, m.
    pub length: f64,
    /// Standard uncertainty of the length, m.
    pub length_error: f64,
    /// Gravitational acceleration, m/s².
    pub g: f64,
}

/// One contribution to the uncertainty budget.
#[derive(Clone, Debug, PartialEq)]
pub struct Contribution {
    /// What it is (e.g. `period spread (SEM)`).
    pub source: &'static str,
    /// Standard uncertainty of the input, in [`Self::unit`].
    pub std_uncertainty: f64,
    /// Unit of the input (`s`, `m`, `kg`).
    pub unit: &'static str,
    /// Degrees of freedom of that uncertainty.
    pub dof: f64,
    /// ∂I₀/∂input.
    pub sensitivity_pivot: f64,
    /// ∂I_c/∂input.
    pub sensitivity_com: f64,
}

/// Result of [`estimate`].
#[derive(Clone, Debug, PartialEq)]
pub struct PendulumEstimate {
    /// Number of period samples.
    pub samples: usize,
    /// Mean period with its combined standard uncertainty, s.
    pub period: Measured,
    /// Sample standard deviation of the periods, s (0 for one sample).
    pub period_std: f64,
    /// Moment of inertia about the pivot axis, kg·m² (Eq. 21).
    pub i_pivot: Measured,
    /// Moment of inertia about the parallel axis through the COM, kg·m² (Eq. 22).
    pub i_com: Measured,
    /// Uncertainty budget.
    pub budget: Vec<Contribution>,
    /// Relative error of `I_c` caused by a relative error of `T`:
    /// `(∂I_c/∂T)(T/I_c) = 2 I₀ / I_c` (the paper's "errors in T are amplified").
    pub period_amplification: f64,
    /// Warnings for the user (e.g. `I_c` not significantly positive).
    pub warnings: Vec<String>,
}

/// Estimates `I₀` and `I_c` with uncertainties from pendulum measurements.
pub fn estimate(input: &PendulumInput) -> Result<PendulumEstimate, EstimateError> {
    if input.periods.is_empty() {
        return Err(EstimateError::new(
            "no period measurements",
            "give the measured periods with `--period 2.31,2.29,2.33` and/or `--period-csv FILE`",
        ));
    }
    for (i, &t) in input.periods.iter().enumerate() {
        if !(t.is_finite() && t > 0.0) {
            return Err(EstimateError::new(
                format!(
                    "period sample #{} is {t} s; periods must be positive",
                    i + 1
                ),
                "give the time of one full oscillation in seconds",
            ));
        }
    }
    let m = positive(
        "the mass",
        input.mass,
        "kg",
        "give the mass of the swung link in kg (`--mass`)",
    )?;
    let l = positive(
        "the length",
        input.length,
        "m",
        "give the distance from the pivot to the centre of mass in m (`--length`)",
    )?;
    let g = positive(
        "gravity",
        input.g,
        "m/s²",
        "give the local gravitational acceleration in m/s²",
    )?;
    let u_tb = non_negative("the period error", input.period_error, "s")?;
    let u_l = non_negative("the length error", input.length_error, "m")?;
    let u_m = non_negative("the mass error", input.mass_error, "kg")?;

    let n = input.periods.len();
    let t = mean(&input.periods);
    // rounding of identical samples is no spread
    let s = sample_std(&input.periods);
    let s = if s <= 1e-12 * t { 0.0 } else { s };
    let sem = if n > 1 { s / (n as f64).sqrt() } else { 0.0 };
    if n == 1 && u_tb == 0.0 {
        return Err(EstimateError::new(
            "a single period sample gives no estimate of its uncertainty",
            "measure several periods (`--period 2.31,2.29,2.33`) or give the timing uncertainty with `--period-error`",
        ));
    }

    let c = m * g / (4.0 * PI * PI);
    let i0 = c * l * t * t;
    let ic = i0 - m * l * l;
    // Partial derivatives, written out.
    let di0_dt = 2.0 * c * l * t; // = 2 I₀ / T
    let di0_dl = c * t * t; // = I₀ / l
    let di0_dm = g * l * t * t / (4.0 * PI * PI); // = I₀ / m
    let dic_dt = di0_dt;
    let dic_dl = di0_dl - 2.0 * m * l;
    let dic_dm = di0_dm - l * l;

    let mut budget = Vec::new();
    if sem > 0.0 {
        budget.push(Contribution {
            source: "period spread (standard error of the mean)",
            std_uncertainty: sem,
            unit: "s",
            dof: (n - 1) as f64,
            sensitivity_pivot: di0_dt,
            sensitivity_com: dic_dt,
        });
    }
    let type_b = [
        ("period error (systematic)", u_tb, "s", di0_dt, dic_dt),
        ("length error", u_l, "m", di0_dl, dic_dl),
        ("mass error", u_m, "kg", di0_dm, dic_dm),
    ];
    for (source, u, unit, sp, sc) in type_b {
        if u > 0.0 {
            budget.push(Contribution {
                source,
                std_uncertainty: u,
                unit,
                dof: f64::INFINITY,
                sensitivity_pivot: sp,
                sensitivity_com: sc,
            });
        }
    }

    let combine = |value: f64, sens: &dyn Fn(&Contribution) -> f64| -> Measured {
        let u2: f64 = budget
            .iter()
            .map(|b| (sens(b) * b.std_uncertainty).powi(2))
            .sum();
        let denom: f64 = budget
            .iter()
            .filter(|b| b.dof.is_finite())
            .map(|b| (sens(b) * b.std_uncertainty).powi(4) / b.dof)
            .sum();
        let dof = if denom > 0.0 {
            u2 * u2 / denom
        } else {
            f64::INFINITY
        };
        Measured::new(value, u2.sqrt(), dof.max(1.0))
    };
    let period = {
        let u2 = sem * sem + u_tb * u_tb;
        let dof = if n > 1 && sem > 0.0 {
            u2 * u2 / (sem.powi(4) / (n - 1) as f64)
        } else {
            f64::INFINITY
        };
        Measured::new(t, u2.sqrt(), dof.max(1.0))
    };
    let i_pivot = combine(i0, &|b| b.sensitivity_pivot);
    let i_com = combine(ic, &|b| b.sensitivity_com);

    if i_com.high <= 0.0 {
        let t_min = 2.0 * PI * (l / g).sqrt();
        return Err(EstimateError::new(
            format!(
                "I about the COM comes out as {ic:.4} kg·m² (95 % interval up to {:.4}), which is impossible: \
                 m l² = {:.4} exceeds I₀ = m g l T²/(4π²) = {i0:.4}; a pendulum with l = {l} m cannot swing faster \
                 than a point mass, T = 2π√(l/g) = {t_min:.4} s, but the mean period is {t:.4} s",
                i_com.high,
                m * l * l
            ),
            "check that --length is the distance from the pivot to the centre of mass and that the periods are \
             full oscillations (there and back), in seconds",
        ));
    }
    let mut warnings = Vec::new();
    if n > 1 && s == 0.0 && u_tb == 0.0 {
        warnings.push(
            "all period samples are identical, so their spread gives zero uncertainty; \
             give the timing resolution with --period-error"
                .to_string(),
        );
    }
    if ic <= 0.0 {
        warnings.push(format!(
            "I about the COM is {ic:.4} kg·m² ≤ 0 (impossible), though its 95 % interval reaches {:.4}: the body \
             is nearly a point mass at this length and errors in T are amplified; measure more periods or swing \
             the link closer to its centre of mass",
            i_com.high
        ));
    } else if i_com.low <= 0.0 {
        warnings.push(format!(
            "the 95 % interval of I about the COM reaches {:.4} kg·m² ≤ 0: errors in T and l are amplified by the \
             parallel-axis subtraction (1 % in T gives {:.1} % in I_c); measure more periods or swing the link \
             closer to its centre of mass",
            i_com.low,
            2.0 * i0 / ic
        ));
    }
    Ok(PendulumEstimate {
        samples: n,
        period,
        period_std: s,
        i_pivot,
        i_com,
        budget,
        period_amplification: 2.0 * i0 / ic,
        warnings,
    })
}
