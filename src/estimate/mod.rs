//! Parameter experiments of the reference paper (section 4): estimate model
//! parameters from measurements, with uncertainties, and write them into a
//! model TOML.
//!
//! * [`pendulum`]: moment of inertia of a link swung as a physical pendulum
//!   (Eq. 20–22).
//! * [`load_deflection`]: tyre stiffness from a load–deflection test (Fig. 5),
//!   with a linear-range check.
//! * [`drop_test`]: tyre damping ratio from a drop test by the logarithmic
//!   decrement (Eq. 23, Fig. 6).
//! * [`apply`]: format-preserving edits of a model TOML (backup, parse check,
//!   atomic replace).
//!
//! Every estimate carries a standard uncertainty and a 95 % interval
//! ([`Measured`]). The method and the uncertainty model are documented in
//! `docs/estimate.md`.

pub mod apply;
mod data;
pub mod drop_test;
pub mod load_deflection;
pub mod pendulum;
pub mod stats;

pub use data::{Columns, parse_columns, read_columns};

/// Standard gravity, m/s² (also the kgf → N factor).
pub const G0: f64 = 9.80665;

/// An estimation error: bad input data or options, or a model file that
/// cannot be edited. Displayed as the message and, on a second line, how to
/// fix it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EstimateError {
    /// What is wrong (names the file, row and column where applicable).
    pub message: String,
    /// How to fix it.
    pub help: String,
}

impl EstimateError {
    /// A new error.
    pub fn new(message: impl Into<String>, help: impl Into<String>) -> Self {
        Self {
            message: message.into(),
            help: help.into(),
        }
    }
}

impl std::fmt::Display for EstimateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.message)?;
        if !self.help.is_empty() {
            write!(f, "\n  help: {}", self.help)?;
        }
        Ok(())
    }
}

impl std::error::Error for EstimateError {}

/// A measured quantity: best estimate, combined standard uncertainty, its
/// effective degrees of freedom and the 95 % interval
/// `value ± t_{0.975, dof} · std_uncertainty`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measured {
    /// Best estimate.
    pub value: f64,
    /// Standard (1σ) uncertainty.
    pub std_uncertainty: f64,
    /// Effective degrees of freedom (`f64::INFINITY` when only type-B
    /// uncertainties contribute).
    pub dof: f64,
    /// Lower end of the 95 % interval.
    pub low: f64,
    /// Upper end of the 95 % interval.
    pub high: f64,
}

impl Measured {
    /// A measured value with its 95 % interval from the Student-t quantile.
    pub fn new(value: f64, std_uncertainty: f64, dof: f64) -> Self {
        let half = if std_uncertainty > 0.0 {
            stats::t95(dof) * std_uncertainty
        } else {
            0.0
        };
        Self {
            value,
            std_uncertainty,
            dof,
            low: value - half,
            high: value + half,
        }
    }

    /// Whether `x` is inside the 95 % interval.
    pub fn contains(&self, x: f64) -> bool {
        self.low <= x && x <= self.high
    }

    /// Half-width of the 95 % interval.
    pub fn half_width(&self) -> f64 {
        0.5 * (self.high - self.low)
    }

    /// The same quantity scaled by a positive constant (unit conversion).
    pub fn scaled(&self, k: f64) -> Self {
        Self::new(self.value * k, self.std_uncertainty * k, self.dof)
    }
}

/// Formats `value` with as many decimals as make sense for an uncertainty
/// `u` (two significant digits of `u`; six significant digits if `u` is 0).
pub fn format_with_uncertainty(value: f64, u: f64) -> String {
    let reference = if u > 0.0 && u.is_finite() {
        u / 10.0
    } else {
        value.abs() * 1e-6
    };
    let decimals = if reference > 0.0 {
        (-reference.log10().floor()).clamp(0.0, 12.0) as usize
    } else {
        3
    };
    format!("{value:.decimals$}")
}

/// [`format_with_uncertainty`] parsed back into a number (the value written
/// into a model file).
pub fn round_with_uncertainty(value: f64, u: f64) -> f64 {
    format_with_uncertainty(value, u).parse().unwrap_or(value)
}

/// Checks that a physical input is finite and positive.
pub(crate) fn positive(
    name: &str,
    value: f64,
    unit: &str,
    help: &str,
) -> Result<f64, EstimateError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(EstimateError::new(
            format!("{name} must be positive, got {value} {unit}")
                .trim_end()
                .to_string(),
            help,
        ))
    }
}

/// Checks that an uncertainty input is finite and not negative.
pub(crate) fn non_negative(name: &str, value: f64, unit: &str) -> Result<f64, EstimateError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(EstimateError::new(
            format!("{name} must be ≥ 0, got {value} {unit}")
                .trim_end()
                .to_string(),
            format!("give {name} as a standard (1σ) uncertainty in {unit}, or leave it out for 0"),
        ))
    }
}
