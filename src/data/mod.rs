//! Measured data: loading, cleaning and differentiating recorded trajectories.
//!
//! A [`Dataset`] holds, per model coordinate, positions, velocities,
//! accelerations and (for actuated coordinates, when measured) generalized
//! forces on one uniform, strictly increasing time grid. Storage is
//! column-major: `q[c][k]` is coordinate `c` at sample `k`.
//!
//! [`load_csv`] reads the CSV format of `docs/data-format.md`, repairs what can
//! be repaired (uneven or repeated time stamps, short NaN gaps, degree
//! columns), estimates the noise of every column from the data itself and
//! differentiates positions with Savitzky–Golay filters ([`sg`]) whose window
//! minimises the estimated acceleration error. Everything it did is listed in
//! [`Dataset::notes`].

pub mod clip;
pub mod correct;
pub mod filter;
pub mod held;
pub mod jumps;
mod load;
pub mod noise;
pub mod sg;
pub mod spikes;

pub use load::{load_csv, load_csv_reader};

/// How a derivative column was obtained.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub enum DerivativeSource {
    /// Read from the CSV.
    Measured,
    /// Savitzky–Golay differentiation of the column below it.
    SavitzkyGolay {
        /// Window length in samples (odd).
        window: usize,
        /// Polynomial order.
        order: usize,
    },
    /// Consistent Gaussian filtering ([`filter`]): the signal and the torque
    /// smoothed by one kernel, derivatives from its analytic derivatives.
    Gaussian {
        /// Kernel standard deviation, s.
        sigma: f64,
    },
}

impl DerivativeSource {
    /// Support of the filter in samples (1 when measured).
    pub fn span(&self, dt: f64) -> usize {
        match self {
            DerivativeSource::Measured => 1,
            DerivativeSource::SavitzkyGolay { window, .. } => *window,
            DerivativeSource::Gaussian { sigma } => filter::Kernels::gaussian(*sigma, dt).k0.len(),
        }
    }

    /// Weights (physical units, centred) that give derivative `d` (0, 1, 2)
    /// of a coordinate from its raw position samples; `None` when measured.
    pub fn kernel(&self, d: usize, dt: f64) -> Option<Vec<f64>> {
        match self {
            DerivativeSource::Measured => None,
            DerivativeSource::SavitzkyGolay { window, order } => {
                if d == 0 {
                    return Some(vec![1.0]);
                }
                Some(
                    sg::sg_weights(*window, *order, d, window / 2)
                        .into_iter()
                        .map(|w| w / dt.powi(d as i32))
                        .collect(),
                )
            }
            DerivativeSource::Gaussian { sigma } => {
                let k = filter::Kernels::gaussian(*sigma, dt);
                Some(match d {
                    0 => k.k0,
                    1 => k.k1,
                    _ => k.k2,
                })
            }
        }
    }

    /// Smooths an effect signal the way this source smooths what it
    /// differentiates (same length; edges from renormalised kernels). SG
    /// sources use their order-0 fit, Gaussian ones the kernel.
    pub fn smooth_like(&self, x: &[f64], dt: f64) -> Vec<f64> {
        match self {
            DerivativeSource::Measured => x.to_vec(),
            DerivativeSource::SavitzkyGolay { window, order } if *window <= x.len() => {
                sg::sg_filter(x, dt, *window, *order, 0)
            }
            DerivativeSource::SavitzkyGolay { .. } => x.to_vec(),
            DerivativeSource::Gaussian { sigma } => {
                filter::smooth_renormalised(x, &filter::Kernels::gaussian(*sigma, dt).k0, 1)
            }
        }
    }
}

/// One coordinate's columns.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Channel {
    /// Coordinate name (the model's).
    pub name: String,
    /// Whether the CSV had a position column for it. When false, `q` is
    /// zero-filled and the coordinate cannot be used for inverse dynamics.
    pub measured: bool,
    /// Positions (rad or m).
    pub q: Vec<f64>,
    /// Velocities.
    pub qd: Vec<f64>,
    /// Accelerations.
    pub qdd: Vec<f64>,
    /// Measured generalized force (N·m or N), `None` when not in the file.
    pub tau: Option<Vec<f64>>,
    /// Where `qd` came from.
    pub qd_source: DerivativeSource,
    /// Where `qdd` came from.
    pub qdd_source: DerivativeSource,
    /// Estimated standard deviation of the position noise.
    pub q_noise: f64,
    /// Estimated standard deviation of the torque noise (0 if no torque).
    pub tau_noise: f64,
    /// Standard deviation of the velocity error due to noise: from the
    /// column itself when measured, else σ_q times the SG noise gain.
    pub qd_noise: f64,
    /// Standard deviation of the acceleration error due to noise (as `qd_noise`).
    pub qdd_noise: f64,
    /// Estimated RMS smoothing bias of `qd` (0 when measured).
    pub qd_bias: f64,
    /// Estimated RMS smoothing bias of `qdd` (0 when measured).
    pub qdd_bias: f64,
}

/// A loaded and cleaned recording, aligned with a model's coordinates.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Dataset {
    /// File it came from.
    pub source: String,
    /// Time stamps, s (uniform after cleaning).
    pub t: Vec<f64>,
    /// Sample period, s.
    pub dt: f64,
    /// One channel per model coordinate, in model order.
    pub channels: Vec<Channel>,
    /// What was found and repaired (resampling, NaN gaps, degree columns, unknown columns …).
    pub notes: Vec<String>,
    /// Samples at each end whose SG derivatives come from off-centre fits
    /// (the largest half-window used); statistics should use [`Dataset::interior`].
    pub edge: usize,
    /// σ (s) of the Gaussian that residuals τ − τ_model are smoothed with
    /// after the model is evaluated on this data (0: none). Set by
    /// [`filter::prepare`]; the state itself is filtered at σ₀
    /// ([`DerivativeSource::Gaussian`]), the residual at √(σ₀² + σ²) in all.
    #[serde(default)]
    pub residual_sigma: f64,
    /// Stretches where a measured torque channel does not read the force,
    /// found by the loader: clipped at the end of its range ([`clip`]) or
    /// hit by a spike ([`spikes`], repaired by the line between its
    /// neighbours): (coordinate, first and last time, s). `sylva diagnose`
    /// leaves them out of its fits.
    #[serde(default)]
    pub clipped: Vec<(usize, f64, f64)>,
}

impl Dataset {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Whether time `t` lies within `reach` seconds of a clipped stretch
    /// of coordinate `c`'s torque channel ([`Dataset::clipped`]).
    pub fn clipped_near(&self, c: usize, t: f64, reach: f64) -> bool {
        self.clipped
            .iter()
            .any(|&(mc, a, b)| mc == c && t >= a - reach && t <= b + reach)
    }

    /// Sample range whose derivatives come from centred fits.
    pub fn interior(&self) -> std::ops::Range<usize> {
        let n = self.t.len();
        if n > 2 * self.edge {
            self.edge..n - self.edge
        } else {
            0..n
        }
    }

    /// Smooths a residual series (one coordinate, every sample) with the
    /// residual kernel; unchanged when there is none or it holds non-finite values.
    pub fn smooth_residual(&self, r: &[f64]) -> Vec<f64> {
        if self.residual_sigma <= 0.0 || r.iter().any(|v| !v.is_finite()) {
            return r.to_vec();
        }
        DerivativeSource::Gaussian {
            sigma: self.residual_sigma,
        }
        .smooth_like(r, self.dt)
    }

    /// σ of the whole filter the residual sees (state kernel and residual
    /// kernel together), or `None` without consistent filtering.
    pub fn total_sigma(&self) -> Option<f64> {
        self.channels.iter().find_map(|c| match c.qdd_source {
            DerivativeSource::Gaussian { sigma } => {
                Some((sigma * sigma + self.residual_sigma * self.residual_sigma).sqrt())
            }
            _ => None,
        })
    }

    /// The channel of a coordinate, by name.
    pub fn channel(&self, name: &str) -> Option<&Channel> {
        self.channels.iter().find(|c| c.name == name)
    }
}

/// Units of revolute position columns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum AngleUnits {
    /// Radians, except columns that are evidently degrees: a revolute column
    /// with |q| > 6.5 somewhere but never above 540 (1.5 turns in degrees),
    /// and, where the coordinate's force is known, explained better by the
    /// model when read as degrees.
    #[default]
    Auto,
    /// Always radians: never convert.
    Radians,
    /// Every revolute column (q, qd, qdd) is in degrees.
    Degrees,
}

/// Options of [`load_csv`].
#[derive(Clone, Debug, PartialEq)]
pub struct LoadOptions {
    /// Longest run of missing (NaN or empty) samples in a column that is
    /// filled by interpolation; longer gaps are an error.
    pub max_gap: usize,
    /// Units of revolute position columns.
    pub angle_units: AngleUnits,
    /// Force the SG polynomial order (default: 2 or 4, whichever has the
    /// smaller estimated error).
    pub sg_order: Option<usize>,
    /// Force the SG window (odd, in samples).
    pub sg_window: Option<usize>,
    /// Largest SG window considered, samples.
    pub max_window: usize,
    /// Gain of torque channels by coordinate name: the column reads this
    /// times the generalized force, and is divided by it on loading
    /// (`--tau-gain`, from a `tau_gain` of `sylva diagnose`).
    pub tau_gain: Vec<(String, f64)>,
    /// Change of a torque channel's gain along the stroke by coordinate
    /// name, per rad (per m): the column reads (gain + slope·q) times the
    /// generalized force (a cylinder's lever arm drawn wrong), q the
    /// position column as read, and is divided by it on loading
    /// (`--tau-gain-slope`, from a `tau_gain_slope` of `sylva diagnose`).
    pub tau_gain_slope: Vec<(String, f64)>,
    /// Delay of every torque column against the angles, s: the columns
    /// are read this much later on loading (`--tau-delay`).
    pub tau_delay: f64,
    /// Time constant of a first-order lag of every torque column, s (a
    /// sensor filter): the lag is undone on loading (`--tau-lag`).
    pub tau_lag: f64,
    /// Delays of single torque columns by coordinate name, s, on top of
    /// `tau_delay` (channels logged through different paths): each column
    /// is read this much later (`--tau-delay COORD=SECONDS`).
    pub tau_delay_channels: Vec<(String, f64)>,
    /// First-order lags of single torque columns by coordinate name, s, on
    /// top of `tau_lag` (each channel's own sensor filter): undone on
    /// loading (`--tau-lag COORD=SECONDS`).
    pub tau_lag_channels: Vec<(String, f64)>,
    /// Delays of angle (position) columns by coordinate name, s (a sensor
    /// on a wireless node or its own logger): the column, and its measured
    /// qd/qdd, are read this much later on loading (`--angle-delay`, from
    /// an `angle_delay` of `sylva diagnose`).
    pub angle_delay: Vec<(String, f64)>,
    /// The samples were taken this many times faster than their time
    /// stamps say (a logger's clock or divider off; what `sylva diagnose`
    /// reports as `time_scale`): the stamps are divided by it on loading,
    /// before anything else (`--time-scale`; 1 leaves them).
    pub time_scale: f64,
    /// Drive compliance by coordinate name, rad/(N·m) (m/N for a prismatic
    /// joint): the angle column reads the drive side of a compliant drive,
    /// and the link is `compliance · τ` behind it, so `q −= compliance · τ`
    /// on loading, after the torque corrections (`--joint-compliance`, from
    /// a `drive_compliance` of `sylva diagnose`).
    pub joint_compliance: Vec<(String, f64)>,
    /// Gain of angle (position) columns by coordinate name: the column
    /// reads gain × q, so `q`, and measured `qd`, `qdd`, are divided by it
    /// on loading, before the drive compliance (`--angle-gain`, from an
    /// `angle_gain` of `sylva diagnose`).
    pub angle_gain: Vec<(String, f64)>,
    /// Drift of torque columns by coordinate name, N·m/s (N/s): the column
    /// reads τ + rate·(t − t_mid), t_mid the middle of the (loaded) record,
    /// so rate·(t − t_mid) is subtracted on loading, first of the torque
    /// corrections
    /// (`--tau-drift`, from a `tau_drift` of `sylva diagnose`).
    pub tau_drift: Vec<(String, f64)>,
    /// Cross-talk between torque columns, (to, from, c): the column of
    /// `to` reads τ_to + c·τ_from, so c times the `from` column as read
    /// is subtracted on loading, before every other torque correction
    /// (`--tau-crosstalk`, from a `tau_crosstalk` of `sylva diagnose`).
    pub tau_crosstalk: Vec<(String, String, f64)>,
    /// Only the rows with t ≥ this, s (`--from`).
    pub from: Option<f64>,
    /// Only the rows with t ≤ this, s (`--to`).
    pub to: Option<f64>,
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions {
            max_gap: 10,
            angle_units: AngleUnits::Auto,
            sg_order: None,
            sg_window: None,
            max_window: 401,
            tau_gain: Vec::new(),
            tau_gain_slope: Vec::new(),
            tau_delay: 0.0,
            tau_lag: 0.0,
            tau_delay_channels: Vec::new(),
            tau_lag_channels: Vec::new(),
            angle_delay: Vec::new(),
            time_scale: 1.0,
            joint_compliance: Vec::new(),
            angle_gain: Vec::new(),
            tau_drift: Vec::new(),
            tau_crosstalk: Vec::new(),
            from: None,
            to: None,
        }
    }
}

/// Why a CSV could not be loaded. `line` is the 1-based line in the file
/// (the header is line 1), `column` the header name.
#[derive(Clone, Debug, PartialEq)]
pub struct DataError {
    /// File (or source name).
    pub file: String,
    /// Line in the file, when the problem is on one.
    pub line: Option<usize>,
    /// Column, when the problem is in one.
    pub column: Option<String>,
    /// What is wrong and how to fix it.
    pub message: String,
}

impl std::fmt::Display for DataError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
        }
        if let Some(c) = &self.column {
            write!(f, ": column `{c}`")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for DataError {}
