//! Tyre stiffness from a load–deflection experiment (paper §4c, Fig. 5).
//!
//! The stiffness is the least-squares slope of load against deflection (with
//! an intercept, so a preload or an offset of the deflection gauge does not
//! bias it), with a 95 % Student-t interval on `n − 2` degrees of freedom.
//!
//! Linearity ([`linearity_test`]): a quadratic term (gradual curvature) and
//! a hinge term `max(0, x − x_k)` (a kink: linear, then stiffening) are
//! tested against the straight line by F tests, at an overall 1 % level
//! ([`CURVATURE_ALPHA`]). If the whole data set fails, the longest
//! contiguous range of deflections (at least [`MIN_WINDOW`] points) that
//! passes at the 5 % level ([`RANGE_ALPHA`]) is the *linear range*, and the
//! stiffness is taken from it.

use super::stats::{LINEARITY_MIN_POINTS, LineFit, LinearityTest, line_fit, linearity_test};
use super::{EstimateError, G0, Measured};

/// Significance level of the linearity test (quadratic and kink terms).
pub const CURVATURE_ALPHA: f64 = 0.01;
/// Significance level of the linearity test while searching the linear
/// range, once the whole data set is known to be curved (stricter, so that
/// the range stops where the curvature starts).
pub const RANGE_ALPHA: f64 = 0.05;
/// Fewest points of a linear range.
pub const MIN_WINDOW: usize = LINEARITY_MIN_POINTS;
/// R² below which the fit is reported as noisy.
pub const R2_GOOD: f64 = 0.999;

/// Units of the load column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoadUnit {
    /// Kilogram-force (a mass on the scale), × 9.80665 N.
    Kg,
    /// Newton.
    Newton,
}

impl LoadUnit {
    /// Factor to newtons.
    pub fn to_newton(self) -> f64 {
        match self {
            LoadUnit::Kg => G0,
            LoadUnit::Newton => 1.0,
        }
    }
}

impl std::str::FromStr for LoadUnit {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "kg" | "kgf" => Ok(LoadUnit::Kg),
            "N" | "n" => Ok(LoadUnit::Newton),
            other => Err(format!(
                "unknown load unit `{other}`; use `kg` (kilogram-force) or `N`"
            )),
        }
    }
}

/// Units of the deflection column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeflectionUnit {
    /// Millimetre.
    Mm,
    /// Metre.
    M,
}

impl DeflectionUnit {
    /// Factor to metres.
    pub fn to_metre(self) -> f64 {
        match self {
            DeflectionUnit::Mm => 1e-3,
            DeflectionUnit::M => 1.0,
        }
    }
}

impl std::str::FromStr for DeflectionUnit {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "mm" => Ok(DeflectionUnit::Mm),
            "m" => Ok(DeflectionUnit::M),
            other => Err(format!(
                "unknown deflection unit `{other}`; use `mm` or `m`"
            )),
        }
    }
}

/// The range of the data used for the stiffness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearRange {
    /// Number of points in it.
    pub points: usize,
    /// Smallest and largest deflection, m.
    pub deflection: (f64, f64),
    /// Smallest and largest load, N.
    pub load: (f64, f64),
}

/// Verdict of the linearity check.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Linearity {
    /// No significant curvature over the whole data set.
    Linear,
    /// Curved overall; a linear range was found and used.
    LinearRangeOnly,
    /// No linear range of at least [`MIN_WINDOW`] points.
    NotLinear,
    /// Fewer than [`MIN_WINDOW`] points: linearity not tested.
    Untested,
}

/// Result of [`estimate`].
#[derive(Clone, Debug, PartialEq)]
pub struct StiffnessEstimate {
    /// Number of data points.
    pub points: usize,
    /// Stiffness, N/m, from the fit over [`Self::range`] (the whole data if
    /// linear).
    pub stiffness: Measured,
    /// That fit (load in N against deflection in m).
    pub fit: LineFit,
    /// The fit over all points.
    pub full_fit: LineFit,
    /// Stiffness from all points, N/m.
    pub full_stiffness: Measured,
    /// Linearity test over all points (`None` with fewer than
    /// [`MIN_WINDOW`] points).
    pub full_test: Option<LinearityTest>,
    /// Linearity verdict.
    pub linearity: Linearity,
    /// Range the stiffness was fitted on.
    pub range: LinearRange,
    /// Warnings for the user.
    pub warnings: Vec<String>,
}

impl StiffnessEstimate {
    /// The stiffness in kg/mm (kilogram-force per millimetre), as in the paper.
    pub fn stiffness_kg_per_mm(&self) -> Measured {
        self.stiffness.scaled(1.0 / (G0 * 1000.0))
    }
}

fn measured_slope(fit: &LineFit) -> Measured {
    Measured::new(fit.slope, fit.slope_se, (fit.n - 2) as f64)
}

/// Estimates the stiffness from deflections (m) and loads (N) of the same
/// length. Needs at least 3 points with different deflections.
pub fn estimate(deflection: &[f64], load: &[f64]) -> Result<StiffnessEstimate, EstimateError> {
    let n = deflection.len();
    if n != load.len() {
        return Err(EstimateError::new(
            "deflection and load columns differ in length",
            "",
        ));
    }
    if n < 3 {
        return Err(EstimateError::new(
            format!("{n} data point(s): the slope and its confidence interval need at least 3"),
            "measure at least 3 load steps (10 or more to check linearity)",
        ));
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| deflection[a].total_cmp(&deflection[b]));
    let x: Vec<f64> = order.iter().map(|&i| deflection[i]).collect();
    let y: Vec<f64> = order.iter().map(|&i| load[i]).collect();
    let full_fit = line_fit(&x, &y).ok_or_else(|| {
        EstimateError::new(
            "all deflections are equal: the slope is undefined",
            "measure the deflection at several different loads",
        )
    })?;
    if full_fit.slope <= 0.0 {
        return Err(EstimateError::new(
            format!(
                "the fitted stiffness is {:.4} N/m: the load does not increase with the deflection",
                full_fit.slope
            ),
            "check that the columns `load` and `deflection` are not swapped and that deflection is positive in compression",
        ));
    }
    let full_test = linearity_test(&x, &y, CURVATURE_ALPHA);
    let mut warnings = Vec::new();
    let (linearity, window) = if n < MIN_WINDOW {
        warnings.push(format!(
            "only {n} points: linearity not checked (needs at least {MIN_WINDOW})"
        ));
        (Linearity::Untested, (0, n))
    } else if full_test.is_some_and(|c| !c.significant) {
        (Linearity::Linear, (0, n))
    } else {
        match longest_linear_window(&x, &y, RANGE_ALPHA) {
            Some(w) => (Linearity::LinearRangeOnly, w),
            None => (Linearity::NotLinear, (0, n)),
        }
    };
    let (a, b) = window;
    let fit = line_fit(&x[a..b], &y[a..b]).expect("window has distinct deflections");
    let range = LinearRange {
        points: b - a,
        deflection: (x[a], x[b - 1]),
        load: y[a..b]
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            }),
    };
    match linearity {
        Linearity::LinearRangeOnly => {
            warnings.push(format!(
                "the data is not linear over its whole range{}; the stiffness is fitted on the linear range \
                 {:.4}..{:.4} mm ({} of {n} points)",
                full_test.map_or(String::new(), |t| describe(&t)),
                range.deflection.0 * 1e3,
                range.deflection.1 * 1e3,
                range.points
            ));
            if 2 * range.points < n {
                warnings.push("the linear range holds less than half of the points".to_string());
            }
        }
        Linearity::NotLinear => warnings.push(format!(
            "the data is not linear: no range of {MIN_WINDOW} or more successive points is free of significant \
             curvature; the stiffness below is the average slope of all points"
        )),
        _ => {}
    }
    if fit.r_squared < R2_GOOD {
        warnings.push(format!(
            "R² = {:.5} < {R2_GOOD}: the data scatters a lot about the line; the interval accounts for it, but check \
             the measurement",
            fit.r_squared
        ));
    }
    let stiffness = measured_slope(&fit);
    Ok(StiffnessEstimate {
        points: n,
        stiffness,
        fit,
        full_fit,
        full_stiffness: measured_slope(&full_fit),
        full_test,
        linearity,
        range,
        warnings,
    })
}

/// The longest contiguous window (of the data sorted by deflection) without
/// significant curvature, as `(start, end)` indices; among windows of equal
/// length, the one with the smallest residual scatter. For large data sets
/// the window ends are taken on a grid of 120 positions.
fn longest_linear_window(x: &[f64], y: &[f64], alpha: f64) -> Option<(usize, usize)> {
    let n = x.len();
    let grid: Vec<usize> = if n <= 120 {
        (0..=n).collect()
    } else {
        (0..=120).map(|k| k * n / 120).collect()
    };
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    for (i, &a) in grid.iter().enumerate() {
        for &b in &grid[i + 1..] {
            if b - a >= MIN_WINDOW {
                pairs.push((a, b));
            }
        }
    }
    pairs.sort_by(|p, q| (q.1 - q.0).cmp(&(p.1 - p.0)).then(p.0.cmp(&q.0)));
    let mut best: Option<((usize, usize), f64)> = None;
    for (a, b) in pairs {
        if let Some(((ba, bb), _)) = best
            && b - a < bb - ba
        {
            break;
        }
        let Some(test) = linearity_test(&x[a..b], &y[a..b], alpha) else {
            continue;
        };
        if test.significant {
            continue;
        }
        let s = line_fit(&x[a..b], &y[a..b]).map_or(f64::INFINITY, |f| f.residual_std);
        if best.is_none_or(|(_, bs)| s < bs) {
            best = Some(((a, b), s));
        }
    }
    best.map(|(w, _)| w)
}

/// `(curvature F = …, kink at … mm F = …)` for messages.
pub fn describe(t: &LinearityTest) -> String {
    format!(
        " (curvature F = {:.1}, critical {:.1}; kink at {:.3} mm F = {:.1}, critical {:.1})",
        t.curvature_f,
        t.curvature_critical,
        t.kink_at * 1e3,
        t.kink_f,
        t.kink_critical
    )
}
