//! Model against measurements: inverse-dynamics residuals, noise floor,
//! whiteness and simulation error per coordinate (`sylva validate`).
//!
//! For every coordinate whose generalized force is known — measured (`tau`
//! column) or known to be zero (passive and spring–damper coordinates have no
//! actuator) — the residual is `r = τ_meas − τ_model(q, q̇, q̈)`. Its RMS is
//! compared with a noise floor estimated from the data alone: the torque
//! noise, the position noise propagated through the Savitzky–Golay
//! differentiation and the model (using the actual SG weights and the model's
//! sensitivities along the trajectory), and the estimated differentiation
//! bias. A Ljung–Box test checks whether the residual is white; a replay of
//! the model in short windows gives the simulation error (see `replay`).
//!
//! Statistics use the samples of [`Dataset::interior`], where every
//! derivative comes from a centred fit.

pub mod history;
mod output;
mod replay;
pub mod stats;

pub use output::write_outputs;
pub use stats::{LjungBox, chi2_sf, gamma_q, ljung_box};

use crate::data::{Dataset, DerivativeSource};
use crate::model::{Model, Role};
use serde::Serialize;

/// Options of [`validate_with`].
#[derive(Clone, Debug, PartialEq)]
pub struct ValidateOptions {
    /// Length of the simulation windows, s (0 disables the simulation unless
    /// an unmeasured coordinate needs it).
    pub sim_window: f64,
    /// Largest RK4 step, s (the sample period is divided into substeps).
    pub max_step: f64,
    /// Lags of the Ljung–Box test (fewer when the series is short).
    pub lags: usize,
    /// Trajectory samples at which the noise propagation is evaluated.
    pub floor_points: usize,
    /// Consistent filtering of the state and residuals (see
    /// [`crate::data::filter`]); `None` uses the data as loaded
    /// (Savitzky–Golay derivatives, unfiltered torque).
    pub filter: Option<crate::data::filter::FilterOptions>,
}

impl Default for ValidateOptions {
    fn default() -> Self {
        ValidateOptions {
            sim_window: 2.0,
            max_step: 0.002,
            lags: 20,
            floor_points: 400,
            filter: Some(Default::default()),
        }
    }
}

/// Largest |M_ij| of a model along a recording (at up to 20 samples): the
/// scale that turns acceleration noise into force noise.
pub fn inertia_bounds(model: &dyn Model, data: &Dataset) -> Vec<Vec<f64>> {
    let dof = model.dof();
    let n = data.len();
    let mut out = vec![vec![0.0; dof]; dof];
    if n == 0 || data.channels.len() != dof {
        return out;
    }
    let mut mm = vec![0.0; dof * dof];
    for p in 0..20 {
        let k = p * (n - 1) / 19;
        let q: Vec<f64> = data.channels.iter().map(|c| c.q[k]).collect();
        if model.mass_matrix(&q, &mut mm).is_ok() {
            for i in 0..dof {
                for j in 0..dof {
                    out[i][j] = f64::max(out[i][j], mm[i * dof + j].abs());
                }
            }
        }
    }
    out
}

/// The data as validation and diagnosis see it: aligned with the model's
/// coordinates and, unless `filter` is `None`, consistently filtered.
pub fn prepare_data(
    model: &dyn Model,
    data: &Dataset,
    filter: Option<&crate::data::filter::FilterOptions>,
) -> Dataset {
    let names: Vec<String> = (0..model.dof())
        .map(|i| {
            model
                .coordinate(i)
                .map_or(String::new(), |c| c.name.to_string())
        })
        .collect();
    let mut notes = Vec::new();
    let mut d = align(data, &names, &mut notes);
    d.notes.extend(notes);
    match filter {
        Some(f) => {
            let inertia = inertia_bounds(model, &d);
            crate::data::filter::prepare(&d, &inertia, f)
        }
        None => d,
    }
}

/// Noise floor (RMS, force units) of the inverse-dynamics residual of each
/// model coordinate, from the data's own noise figures: torque noise plus
/// position noise propagated through the derivative kernels and the model,
/// plus the differentiation bias: with consistent filtering, the filtering
/// error of nonlinear terms measured by [`filtering_bias`] (`raw` is the
/// aligned data before filtering; without it that part is left out).
/// `data` must be in model order (see [`prepare_data`]).
pub fn residual_noise_floor(
    model: &dyn Model,
    data: &Dataset,
    raw: Option<&Dataset>,
    points: usize,
) -> Vec<f64> {
    let dof = model.dof();
    let state = |c: usize, k: usize| -> (f64, f64, f64) {
        let ch = &data.channels[c];
        (ch.q[k], ch.qd[k], ch.qdd[k])
    };
    let used: Vec<usize> = (0..data.len())
        .filter(|&k| {
            data.channels
                .iter()
                .all(|c| !c.measured || (c.q[k].is_finite() && c.qdd[k].is_finite()))
        })
        .collect();
    let mut parts = noise_floor(model, data, &state, &used, points);
    if let Some(raw) = raw {
        for (p, b) in parts.iter_mut().zip(filtering_bias(model, raw, data)) {
            p.differentiation_bias = b;
        }
    }
    parts
        .iter()
        .take(dof)
        .map(|p| {
            (p.torque_noise.powi(2) + p.angle_noise.powi(2) + p.differentiation_bias.powi(2)).sqrt()
        })
        .collect()
}

/// Generalized force of each model coordinate: measured, zero for
/// unactuated ones, `None` when unknown.
fn known_force(model: &dyn Model, data: &Dataset) -> Vec<Option<Vec<f64>>> {
    (0..model.dof())
        .map(|c| {
            let role = model.coordinate(c).map_or(Role::Actuated, |x| x.role);
            match (&data.channels[c].tau, role) {
                (Some(t), _) => Some(t.clone()),
                (None, Role::Actuated) => None,
                (None, _) => Some(vec![0.0; data.len()]),
            }
        })
        .collect()
}

/// Smoothed inverse-dynamics residual per coordinate (coordinate-major;
/// empty where the force is unknown or a coordinate is not measured).
fn smoothed_residuals(model: &dyn Model, data: &Dataset) -> Vec<Vec<f64>> {
    let dof = model.dof();
    let n = data.len();
    let force = known_force(model, data);
    let mut r = vec![vec![f64::NAN; n]; dof];
    let (mut q, mut qd, mut qdd) = (vec![0.0; dof], vec![0.0; dof], vec![0.0; dof]);
    let mut out = vec![0.0; dof];
    for k in 0..n {
        for c in 0..dof {
            let ch = &data.channels[c];
            (q[c], qd[c], qdd[c]) = (ch.q[k], ch.qd[k], ch.qdd[k]);
        }
        if model.inverse_dynamics(&q, &qd, &qdd, &mut out).is_ok() {
            for c in 0..dof {
                if let Some(f) = &force[c] {
                    r[c][k] = f[k] - out[c];
                }
            }
        }
    }
    use rayon::prelude::*;
    (0..dof)
        .into_par_iter()
        .map(|c| {
            if force[c].is_none() || !data.channels[c].measured {
                Vec::new()
            } else {
                data.smooth_residual(&r[c])
            }
        })
        .collect()
}

/// Filtering error of consistently filtered data, per coordinate (RMS): the
/// residual of the same model on the same recording filtered with a 1.5×
/// wider state kernel (same total band) minus the residual on `filtered`.
/// Linear terms commute with the filter and cancel, and so does the noise
/// the two share; what is left is the second-order error of filtering the
/// model's nonlinear terms and products of noise, whatever the model's own
/// errors are. Zero for data that is not consistently filtered.
pub fn filtering_bias(model: &dyn Model, raw: &Dataset, filtered: &Dataset) -> Vec<f64> {
    let dof = model.dof();
    let (Some(total), Some(s0)) = (
        filtered.total_sigma(),
        filtered.channels.iter().find_map(|c| match c.qdd_source {
            DerivativeSource::Gaussian { sigma } => Some(sigma),
            _ => None,
        }),
    ) else {
        return vec![0.0; dof];
    };
    let inertia = inertia_bounds(model, raw);
    let at = |k: f64| {
        let opts = crate::data::filter::FilterOptions {
            state_sigma: Some(k * s0),
            total_sigma: Some(total.max(k * s0)),
            ..Default::default()
        };
        crate::data::filter::prepare(raw, &inertia, &opts)
    };
    let (wide, wider) = (at(1.5), at(2.25));
    if wider.is_empty() || wide.len() > filtered.len() || wider.len() > wide.len() {
        return vec![0.0; dof];
    }
    let a = smoothed_residuals(model, filtered);
    let b = smoothed_residuals(model, &wide);
    let c3 = smoothed_residuals(model, &wider);
    let (ob, oc) = (
        (filtered.len() - wide.len()) / 2,
        (filtered.len() - wider.len()) / 2,
    );
    // leave out the ends, where the smoothing kernels are truncated
    let edge = crate::data::DerivativeSource::Gaussian { sigma: total }.span(raw.dt) / 2;
    let rms_diff = |x: &[f64], ox: usize, y: &[f64], oy: usize| {
        let (mut acc, mut cnt) = (0.0, 0usize);
        for k in edge..wider.len().saturating_sub(edge) {
            let d = x[k + oc - ox] - y[k + oc - oy];
            if d.is_finite() {
                acc += d * d;
                cnt += 1;
            }
        }
        if cnt > 0 {
            (acc / cnt as f64).sqrt()
        } else {
            0.0
        }
    };
    (0..dof)
        .map(|c| {
            if a[c].is_empty() || b[c].is_empty() || c3[c].is_empty() {
                return 0.0;
            }
            // bias(σ) ≈ A σ^p: the differences of the three residuals give
            // 1.5^p, and bias(σ₀) = |b − a| / (1.5^p − 1). Noise products
            // (bias falling with σ) and mixtures leave 1.5^p near or below
            // 1: then |b − a| / 1.5, a middle value.
            let dab = rms_diff(&b[c], ob, &a[c], 0);
            let dbc = rms_diff(&c3[c], oc, &b[c], ob);
            let rho = if dab > 0.0 { dbc / dab } else { 0.0 };
            if rho > 1.5 {
                dab / (rho.min(4.0) - 1.0)
            } else {
                dab / 1.5
            }
        })
        .collect()
}

/// Parts of the noise floor (each the RMS of its contribution, in the
/// coordinate's force unit).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FloorParts {
    /// Measured torque noise σ_τ.
    pub torque_noise: f64,
    /// Position (and derivative-column) noise propagated through the
    /// differentiation and the model.
    pub angle_noise: f64,
    /// Estimated smoothing bias of the SG derivatives, through the model.
    pub differentiation_bias: f64,
}

/// Where a coordinate's measured generalized force comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ForceSource {
    /// A `tau` column.
    Measured,
    /// Passive or spring–damper coordinate: no actuator, so 0.
    Zero,
    /// Actuated without a `tau` column: no inverse-dynamics residual.
    Unknown,
}

/// Result for one coordinate. `None` fields are "not available" (the reason
/// is in `note`).
#[derive(Clone, Debug, Serialize)]
pub struct CoordinateValidation {
    /// Coordinate name.
    pub name: String,
    /// Role in the model.
    pub role: &'static str,
    /// Whether the data had its position.
    pub measured: bool,
    /// Source of τ_meas.
    pub force: ForceSource,
    /// RMS of the inverse-dynamics residual.
    pub rms: Option<f64>,
    /// Expected RMS of the residual of a perfect model.
    pub noise_floor: Option<f64>,
    /// rms / noise_floor.
    pub ratio: Option<f64>,
    /// Normalised fit, %: 100 (1 − ‖r‖ / ‖τ_meas − mean‖); for zero-force
    /// coordinates the model's inertial term (M q̈)ᵢ replaces τ_meas.
    pub fit_percent: Option<f64>,
    /// Whiteness of the residual (decimated so that noise samples are independent).
    pub ljung_box: Option<LjungBox>,
    /// RMS position error of the windowed simulation.
    pub sim_rms: Option<f64>,
    /// The parts of the noise floor.
    pub floor: Option<FloorParts>,
    /// Why something is not available, or how it was obtained.
    pub note: Option<String>,
    /// Residual per sample (all samples; statistics use the interior).
    #[serde(skip)]
    pub residual: Vec<f64>,
    /// τ_meas per sample (empty when unknown).
    #[serde(skip)]
    pub tau_measured: Vec<f64>,
    /// τ_model per sample (empty when unavailable).
    #[serde(skip)]
    pub tau_model: Vec<f64>,
    /// Simulated position per sample (empty when not simulated).
    #[serde(skip)]
    pub q_sim: Vec<f64>,
    /// Measured position per sample (zeros when not measured).
    #[serde(skip)]
    pub q_measured: Vec<f64>,
}

/// Summary of the windowed simulation.
#[derive(Clone, Debug, Serialize)]
pub struct SimulationInfo {
    /// Window length, s.
    pub window_s: f64,
    /// Number of windows.
    pub windows: usize,
    /// RK4 steps per sample.
    pub substeps: usize,
    /// Coordinates that followed the data (force unknown).
    pub prescribed: Vec<String>,
    /// Start times of windows that diverged.
    pub diverged: Vec<f64>,
}

/// How a channel's derivatives were obtained (for the report).
#[derive(Clone, Debug, Serialize)]
pub struct DerivativeInfo {
    /// Coordinate.
    pub name: String,
    /// Source of q̇.
    pub qd: DerivativeSource,
    /// Source of q̈.
    pub qdd: DerivativeSource,
    /// σ of the position noise.
    pub q_noise: f64,
    /// σ of the torque noise.
    pub tau_noise: f64,
    /// σ of the q̈ error due to noise.
    pub qdd_noise: f64,
    /// Estimated RMS smoothing bias of q̈.
    pub qdd_bias: f64,
}

/// The comparison of a model with a recording.
#[derive(Clone, Debug, Serialize)]
pub struct Validation {
    /// Model name.
    pub model: String,
    /// Data file.
    pub data: String,
    /// Samples in the recording.
    pub samples: usize,
    /// Sample period, s.
    pub dt: f64,
    /// Samples used for statistics: `[start, end)`.
    pub interior: [usize; 2],
    /// Per coordinate, in model order.
    pub coordinates: Vec<CoordinateValidation>,
    /// Derivative choices per channel.
    pub derivatives: Vec<DerivativeInfo>,
    /// The simulation, when run.
    pub simulation: Option<SimulationInfo>,
    /// What the loader found and repaired.
    pub data_notes: Vec<String>,
    /// Notes of the comparison.
    pub notes: Vec<String>,
    /// σ (s) of the Gaussian the residuals went through in all (state and
    /// residual kernels of consistent filtering); `None` without it.
    /// Residual RMS values are of the residual in that band.
    pub filter_sigma: Option<f64>,
    /// Time stamps (s).
    #[serde(skip)]
    pub t: Vec<f64>,
}

/// Compares `model` with `data` using default options.
pub fn validate(model: &dyn Model, data: &Dataset) -> Validation {
    validate_with(model, data, &ValidateOptions::default())
}

/// Compares `model` with `data`.
pub fn validate_with(model: &dyn Model, data: &Dataset, opts: &ValidateOptions) -> Validation {
    let dof = model.dof();
    let mut notes = Vec::new();

    // Align the channels with the model's coordinates by name.
    let names: Vec<String> = (0..dof)
        .map(|i| {
            model
                .coordinate(i)
                .map_or(String::new(), |c| c.name.to_string())
        })
        .collect();
    let mut aligned = align(data, &names, &mut notes);
    let raw_aligned = aligned.clone();
    let unmeasured = aligned.channels.iter().any(|c| !c.measured);
    if unmeasured && opts.filter.is_some() {
        notes.push(
            "a coordinate is not measured: its motion is simulated, unfiltered, so residuals use the data \
             as loaded (no consistent filtering)"
                .into(),
        );
    }
    if let Some(f) = opts.filter.as_ref().filter(|_| !unmeasured) {
        let inertia = inertia_bounds(model, &aligned);
        aligned = crate::data::filter::prepare(&aligned, &inertia, f);
    }
    let data = &aligned;
    let n = data.len();
    let interior = data.interior();
    let roles: Vec<Role> = (0..dof)
        .map(|i| model.coordinate(i).map_or(Role::Actuated, |c| c.role))
        .collect();
    let force: Vec<Option<Vec<f64>>> = (0..dof)
        .map(|c| match (&data.channels[c].tau, roles[c]) {
            (Some(t), _) => Some(t.clone()),
            (None, Role::Actuated) => None,
            (None, _) => Some(vec![0.0; n]),
        })
        .collect();
    let source: Vec<ForceSource> = (0..dof)
        .map(|c| match (&data.channels[c].tau, roles[c]) {
            (Some(_), _) => ForceSource::Measured,
            (None, Role::Actuated) => ForceSource::Unknown,
            (None, _) => ForceSource::Zero,
        })
        .collect();
    let any_missing = data.channels.iter().any(|c| !c.measured);

    // Windowed simulation.
    let run_sim = opts.sim_window > 0.0 || any_missing;
    let window_s = if opts.sim_window > 0.0 {
        opts.sim_window
    } else {
        2.0
    };
    let sim = (run_sim && n >= 2).then(|| {
        let w = ((window_s / data.dt).round() as usize).max(2);
        replay::replay(model, data, &force, w, opts.max_step)
    });
    let simulation = sim.as_ref().map(|s| SimulationInfo {
        window_s,
        windows: s.windows,
        substeps: s.substeps,
        prescribed: (0..dof)
            .filter(|&c| !s.free[c] && data.channels[c].measured)
            .map(|c| names[c].clone())
            .collect(),
        diverged: s.diverged.clone(),
    });
    if let Some(s) = &sim {
        let prescribed: Vec<&str> = (0..dof)
            .filter(|&c| !s.free[c] && data.channels[c].measured)
            .map(|c| names[c].as_str())
            .collect();
        notes.push(format!(
            "simulation: {} window(s) of {window_s} s re-initialised from the data, RK4 with {} step(s) per sample{}",
            s.windows,
            s.substeps,
            if prescribed.is_empty() {
                String::new()
            } else {
                format!("; {} follow the data (no tau column)", prescribed.join(", "))
            }
        ));
        if !s.diverged.is_empty() {
            notes.push(format!(
                "simulation diverged in {} window(s) (first at t = {:.3} s); those windows are left out",
                s.diverged.len(),
                s.diverged[0]
            ));
        }
        let held: Vec<&str> = (0..dof)
            .filter(|&c| !data.channels[c].measured && force[c].is_none())
            .map(|c| names[c].as_str())
            .collect();
        if !held.is_empty() {
            notes.push(format!(
                "{} neither measured nor with a known force: held at 0 in the simulation and inverse dynamics",
                held.join(", ")
            ));
        }
    }
    if any_missing {
        let missing: Vec<&str> = (0..dof)
            .filter(|&c| !data.channels[c].measured)
            .map(|c| names[c].as_str())
            .collect();
        notes.push(format!(
            "{} not measured: inverse dynamics uses their simulated motion, so residuals of the other \
             coordinates include that simulation's error; compare simulation errors",
            missing.join(", ")
        ));
    }

    // State per sample: data, or the simulation for unmeasured coordinates.
    let state = |c: usize, k: usize| -> (f64, f64, f64) {
        let ch = &data.channels[c];
        if ch.measured {
            (ch.q[k], ch.qd[k], ch.qdd[k])
        } else if let Some(s) = &sim {
            (s.q[c][k], s.qd[c][k], s.qdd[c][k])
        } else {
            (0.0, 0.0, 0.0)
        }
    };

    // Inverse dynamics along the trajectory.
    let mut tau_model = vec![vec![f64::NAN; n]; dof];
    let mut inertial = vec![vec![f64::NAN; n]; dof];
    let need_inertial = source.contains(&ForceSource::Zero);
    let (mut q, mut qd, mut qdd) = (vec![0.0; dof], vec![0.0; dof], vec![0.0; dof]);
    let mut out = vec![0.0; dof];
    let mut out0 = vec![0.0; dof];
    let zeros = vec![0.0; dof];
    let mut valid = vec![true; n];
    for k in 0..n {
        for c in 0..dof {
            (q[c], qd[c], qdd[c]) = state(c, k);
        }
        if q.iter().chain(&qd).chain(&qdd).any(|v| !v.is_finite())
            || model.inverse_dynamics(&q, &qd, &qdd, &mut out).is_err()
        {
            valid[k] = false;
            continue;
        }
        if need_inertial && model.inverse_dynamics(&q, &qd, &zeros, &mut out0).is_err() {
            valid[k] = false;
            continue;
        }
        for c in 0..dof {
            tau_model[c][k] = out[c];
            inertial[c][k] = out[c] - out0[c];
        }
    }
    let used: Vec<usize> = interior.clone().filter(|&k| valid[k]).collect();
    // consistent filtering: residuals are compared in the band of the
    // residual kernel, so both sides are smoothed by it
    let force: Vec<Option<Vec<f64>>> = force
        .into_iter()
        .map(|f| f.map(|v| data.smooth_residual(&v)))
        .collect();
    for c in 0..dof {
        tau_model[c] = data.smooth_residual(&tau_model[c]);
        inertial[c] = data.smooth_residual(&inertial[c]);
    }

    let mut floor = noise_floor(model, data, &state, &used, opts.floor_points);
    if crate::data::filter::is_filtered(data) && !crate::data::filter::is_filtered(&raw_aligned) {
        for (p, b) in floor
            .iter_mut()
            .zip(filtering_bias(model, &raw_aligned, data))
        {
            p.differentiation_bias = b;
        }
    }

    // LB stride: samples one kernel apart share no noise.
    // (smoothed noise of σ correlates as exp(−L²/4σ²): 2 % at L = 4σ)
    let stride = match data.total_sigma() {
        Some(sigma) => (4.0 * sigma / data.dt).ceil() as usize,
        None => 1,
    };
    let stride = data
        .channels
        .iter()
        .filter(|c| c.measured)
        .flat_map(|c| [&c.qd_source, &c.qdd_source])
        .filter(|s| !matches!(s, DerivativeSource::Gaussian { .. }))
        .map(|s| s.span(data.dt))
        .fold(stride, usize::max);

    // clipped or spiked torque stretches stay out of the statistics, as far
    // as the filters spread them (4σ of the total Gaussian, or half the
    // widest derivative window)
    let reach = data.total_sigma().map_or(0.0, |s| 4.0 * s)
        + data
            .channels
            .iter()
            .filter(|c| c.measured)
            .flat_map(|c| [&c.qd_source, &c.qdd_source])
            .filter(|s| !matches!(s, DerivativeSource::Gaussian { .. }))
            .map(|s| (s.span(data.dt) / 2) as f64 * data.dt)
            .fold(0.0, f64::max);
    let mut coordinates = Vec::with_capacity(dof);
    for c in 0..dof {
        let ch = &data.channels[c];
        let mut cv = CoordinateValidation {
            name: names[c].clone(),
            role: roles[c].as_str(),
            measured: ch.measured,
            force: source[c],
            rms: None,
            noise_floor: None,
            ratio: None,
            fit_percent: None,
            ljung_box: None,
            sim_rms: None,
            floor: None,
            note: None,
            residual: Vec::new(),
            tau_measured: force[c].clone().unwrap_or_default(),
            tau_model: tau_model[c].clone(),
            q_sim: Vec::new(),
            q_measured: ch.q.clone(),
        };
        if let Some(s) = &sim
            && s.free[c]
        {
            cv.q_sim = s.q[c].clone();
            if ch.measured {
                let (mut acc, mut cnt) = (0.0, 0usize);
                for k in 0..n {
                    let e = s.q[c][k] - ch.q[k];
                    if !s.start[k] && e.is_finite() {
                        acc += e * e;
                        cnt += 1;
                    }
                }
                cv.sim_rms = (cnt > 0).then(|| (acc / cnt as f64).sqrt());
            }
        }
        if !ch.measured {
            cv.note = Some("not measured: no residual; its motion is simulated".into());
        } else if let Some(tm) = &force[c] {
            if used.is_empty() {
                cv.note = Some("no sample with a complete state".into());
            } else {
                let r: Vec<f64> = (0..n).map(|k| tm[k] - tau_model[c][k]).collect();
                let kept: Vec<usize> = used
                    .iter()
                    .copied()
                    .filter(|&k| !data.clipped_near(c, data.t[k], reach))
                    .collect();
                if kept.len() < used.len() {
                    notes.push(format!(
                        "{}: {} samples near clipped or spiked torque readings left out of its \
                         statistics",
                        names[c],
                        used.len() - kept.len()
                    ));
                }
                let used = if kept.is_empty() { &used } else { &kept };
                let ru: Vec<f64> = used.iter().map(|&k| r[k]).collect();
                let rms = rms_of(&ru);
                let reference: Vec<f64> = match source[c] {
                    ForceSource::Measured => used.iter().map(|&k| tm[k]).collect(),
                    _ => used.iter().map(|&k| inertial[c][k]).collect(),
                };
                let spread = std_of(&reference);
                let scale = rms.max(spread).max(1e-300);
                cv.fit_percent = (spread > 1e-9 * scale).then(|| 100.0 * (1.0 - rms / spread));
                let parts = floor[c];
                let fl = (parts.torque_noise.powi(2)
                    + parts.angle_noise.powi(2)
                    + parts.differentiation_bias.powi(2))
                .sqrt();
                cv.rms = Some(rms);
                cv.noise_floor = Some(fl);
                cv.ratio = (fl > 0.0).then(|| rms / fl);
                cv.floor = Some(parts);
                let dec: Vec<f64> = ru.iter().step_by(stride).copied().collect();
                let lags = opts.lags.min(dec.len() / 5);
                cv.ljung_box = ljung_box(&dec, lags).map(|mut lb| {
                    lb.stride = stride;
                    lb
                });
                if source[c] == ForceSource::Zero {
                    cv.note = Some(format!("{}: τ_meas = 0 (no actuator)", roles[c].as_str()));
                }
                cv.residual = r;
            }
        } else {
            cv.note = Some("actuated without a tau column: no inverse-dynamics residual".into());
        }
        coordinates.push(cv);
    }
    let derivatives = data
        .channels
        .iter()
        .filter(|c| c.measured)
        .map(|c| DerivativeInfo {
            name: c.name.clone(),
            qd: c.qd_source.clone(),
            qdd: c.qdd_source.clone(),
            q_noise: c.q_noise,
            tau_noise: c.tau_noise,
            qdd_noise: c.qdd_noise,
            qdd_bias: c.qdd_bias,
        })
        .collect();
    Validation {
        model: model.name().to_string(),
        data: data.source.clone(),
        samples: n,
        dt: data.dt,
        interior: [interior.start, interior.end],
        coordinates,
        derivatives,
        simulation,
        data_notes: data.notes.clone(),
        notes,
        filter_sigma: data.total_sigma(),
        t: data.t.clone(),
    }
}

/// The dataset with one channel per model coordinate, in model order.
fn align(data: &Dataset, names: &[String], notes: &mut Vec<String>) -> Dataset {
    let mut d = data.clone();
    let n = data.len();
    // the clipped stretches follow their channels to model order
    d.clipped = data
        .clipped
        .iter()
        .filter_map(|&(c, a, b)| {
            let name = &data.channels.get(c)?.name;
            Some((names.iter().position(|x| x == name)?, a, b))
        })
        .collect();
    d.channels = names
        .iter()
        .map(|name| {
            data.channel(name).cloned().unwrap_or_else(|| {
                notes.push(format!(
                    "the dataset has no channel `{name}`: treated as not measured"
                ));
                crate::data::Channel {
                    name: name.clone(),
                    measured: false,
                    q: vec![0.0; n],
                    qd: vec![0.0; n],
                    qdd: vec![0.0; n],
                    tau: None,
                    qd_source: DerivativeSource::Measured,
                    qdd_source: DerivativeSource::Measured,
                    q_noise: 0.0,
                    tau_noise: 0.0,
                    qd_noise: 0.0,
                    qdd_noise: 0.0,
                    qd_bias: 0.0,
                    qdd_bias: 0.0,
                }
            })
        })
        .collect();
    d
}

fn rms_of(x: &[f64]) -> f64 {
    if x.is_empty() {
        0.0
    } else {
        (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
    }
}

fn std_of(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let m = x.iter().sum::<f64>() / x.len() as f64;
    (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / x.len() as f64).sqrt()
}

/// Noise floor per coordinate.
///
/// At evenly spaced samples of the trajectory, the sensitivities of τ_model
/// to each channel's q and q̇ are taken as secants over ±1 σ of that
/// channel's noise (exact for linear terms, bounded for saturating friction),
/// and to q̈ from the mass matrix. The residual noise of row c is then a known
/// linear combination of the raw position noise samples of the SG window,
/// whose variance follows from the actual SG weights; measured derivative
/// columns add their own (independent) noise. The bias part is
/// `Σ_j (M_cj b_j)²` with b_j the channel's estimated RMS q̈ bias (plus the q̇
/// bias through the q̇ sensitivity).
fn noise_floor(
    model: &dyn Model,
    data: &Dataset,
    state: &dyn Fn(usize, usize) -> (f64, f64, f64),
    used: &[usize],
    points: usize,
) -> Vec<FloorParts> {
    let dof = model.dof();
    let h = data.dt;
    let mut parts: Vec<FloorParts> = data
        .channels
        .iter()
        .map(|c| FloorParts {
            torque_noise: match (&c.tau, data.total_sigma()) {
                (None, _) => 0.0,
                // raw σ_τ through the whole smoothing kernel
                (Some(_), Some(sigma)) => {
                    c.tau_noise
                        * crate::data::filter::Kernels::gain(
                            &crate::data::filter::Kernels::gaussian(sigma, data.dt).k0,
                        )
                }
                (Some(_), None) => c.tau_noise,
            },
            angle_noise: 0.0,
            differentiation_bias: 0.0,
        })
        .collect();
    if used.is_empty() {
        return parts;
    }
    // Per channel: kernels (physical units) giving q, q̇ and q̈ from the raw
    // position samples (q itself is the raw sample unless filtered).
    struct Kern {
        m: usize,
        d0: Vec<f64>,
        d1: Option<Vec<f64>>,
        d2: Option<Vec<f64>>,
    }
    // with consistent filtering the residual sees the state kernel and the
    // residual kernel together: one Gaussian of the total σ
    let total = data.total_sigma();
    let widen = |s: &DerivativeSource| match (s, total) {
        (DerivativeSource::Gaussian { .. }, Some(sigma)) => DerivativeSource::Gaussian { sigma },
        _ => s.clone(),
    };
    let kern: Vec<Kern> = data
        .channels
        .iter()
        .map(|c| {
            let (qd_src, qdd_src) = (widen(&c.qd_source), widen(&c.qdd_source));
            let d0 = match (&qd_src, &qdd_src) {
                (s @ DerivativeSource::Gaussian { .. }, _)
                | (_, s @ DerivativeSource::Gaussian { .. }) => {
                    s.kernel(0, h).unwrap_or_else(|| vec![1.0])
                }
                _ => vec![1.0],
            };
            let d1 = qd_src.kernel(1, h);
            let d2 = qdd_src.kernel(2, h);
            // the kernels may have different lengths: centre all of them
            let w = [Some(&d0), d1.as_ref(), d2.as_ref()]
                .into_iter()
                .flatten()
                .map(|v: &Vec<f64>| v.len())
                .max()
                .unwrap_or(1);
            Kern {
                m: w / 2,
                d0,
                d1,
                d2,
            }
        })
        .collect();
    let step = used.len().div_ceil(points.max(1)).max(1);
    let samples: Vec<usize> = used.iter().step_by(step).copied().collect();
    let mut var = vec![0.0; dof];
    let mut bias2 = vec![0.0; dof];
    let (mut q, mut qd, mut qdd) = (vec![0.0; dof], vec![0.0; dof], vec![0.0; dof]);
    let mut mm = vec![0.0; dof * dof];
    let (mut tp, mut tm) = (vec![0.0; dof], vec![0.0; dof]);
    let mut count = 0usize;
    for &k in &samples {
        for c in 0..dof {
            (q[c], qd[c], qdd[c]) = state(c, k);
        }
        if model.mass_matrix(&q, &mut mm).is_err() {
            continue;
        }
        count += 1;
        for (j, ch) in data.channels.iter().enumerate() {
            if !ch.measured {
                continue;
            }
            let mut secant = |x: &mut Vec<f64>, s: f64, which: u8| -> Vec<f64> {
                if s <= 0.0 {
                    return vec![0.0; dof];
                }
                let x0 = x[j];
                x[j] = x0 + s;
                let okp = match which {
                    0 => model.inverse_dynamics(x, &qd, &qdd, &mut tp),
                    _ => model.inverse_dynamics(&q, x, &qdd, &mut tp),
                };
                x[j] = x0 - s;
                let okm = match which {
                    0 => model.inverse_dynamics(x, &qd, &qdd, &mut tm),
                    _ => model.inverse_dynamics(&q, x, &qdd, &mut tm),
                };
                x[j] = x0;
                if okp.is_err() || okm.is_err() {
                    return vec![0.0; dof];
                }
                (0..dof).map(|c| (tp[c] - tm[c]) / (2.0 * s)).collect()
            };
            let mut qc = q.clone();
            let a_q = secant(&mut qc, ch.q_noise, 0);
            let mut qdc = qd.clone();
            let a_qd = secant(&mut qdc, ch.qd_noise, 1);
            let kj = &kern[j];
            let sig2 = ch.q_noise * ch.q_noise;
            for c in 0..dof {
                let mcj = mm[c * dof + j];
                // Combined kernel over the window of raw position samples.
                let w = 2 * kj.m + 1;
                let mut s2 = 0.0;
                // tap i of a centred kernel of length l sits at i + m − l/2
                let tap = |k: &Vec<f64>, i: usize| -> f64 {
                    let off = kj.m - k.len() / 2;
                    if i >= off && i - off < k.len() {
                        k[i - off]
                    } else {
                        0.0
                    }
                };
                for i in 0..w {
                    let mut v = a_q[c] * tap(&kj.d0, i);
                    if let Some(d1) = &kj.d1 {
                        v += a_qd[c] * tap(d1, i);
                    }
                    if let Some(d2) = &kj.d2 {
                        v += mcj * tap(d2, i);
                    }
                    s2 += v * v;
                }
                let mut vc = sig2 * s2;
                if kj.d1.is_none() {
                    vc += (a_qd[c] * ch.qd_noise).powi(2);
                }
                if kj.d2.is_none() {
                    vc += (mcj * ch.qdd_noise).powi(2);
                }
                var[c] += vc;
                bias2[c] += (mcj * ch.qdd_bias).powi(2) + (a_qd[c] * ch.qd_bias).powi(2);
            }
        }
    }
    if count > 0 {
        for c in 0..dof {
            parts[c].angle_noise = (var[c] / count as f64).sqrt();
            parts[c].differentiation_bias = (bias2[c] / count as f64).sqrt();
        }
    }
    parts
}

impl Validation {
    /// A one-screen table: coordinate, RMS residual, noise floor, ratio,
    /// fit %, whiteness p, simulation RMS.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} vs {} ({} samples, dt = {:.4} s)",
            self.model, self.data, self.samples, self.dt
        );
        let _ = writeln!(
            s,
            "{:<12} {:>11} {:>11} {:>7} {:>7} {:>8} {:>10}",
            "coordinate", "rms resid", "noise floor", "ratio", "fit %", "white p", "sim rms"
        );
        for c in &self.coordinates {
            let _ = writeln!(
                s,
                "{:<12} {:>11} {:>11} {:>7} {:>7} {:>8} {:>10}",
                c.name,
                opt(c.rms, sig3),
                opt(c.noise_floor, sig3),
                opt(c.ratio, |v| format!("{v:.2}")),
                opt(c.fit_percent, |v| format!("{v:.1}")),
                opt(c.ljung_box.map(|l| l.p), |v| if v < 1e-3 {
                    "<0.001".into()
                } else {
                    format!("{v:.3}")
                }),
                opt(c.sim_rms, sig3),
            );
        }
        let flagged: Vec<&str> = self
            .coordinates
            .iter()
            .filter(|c| {
                let ratio = c.ratio.unwrap_or(0.0);
                ratio > 1.5 || (ratio > 1.0 && c.ljung_box.is_some_and(|l| l.p < 0.01))
            })
            .map(|c| c.name.as_str())
            .collect();
        if flagged.is_empty() {
            let _ = writeln!(
                s,
                "residuals are within the noise floor: no model error visible"
            );
        } else {
            let _ = writeln!(
                s,
                "model error visible at: {} (ratio > 1.5, or above 1 with whiteness rejected at 1 %); \
                 try `sylva diagnose`",
                flagged.join(", ")
            );
        }
        for c in &self.coordinates {
            if let Some(n) = &c.note
                && c.rms.is_none()
            {
                let _ = writeln!(s, "  {}: {n}", c.name);
            }
        }
        s
    }
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map_or_else(|| "n/a".to_string(), f)
}

/// Three significant digits, compact.
pub(crate) fn sig3(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.2e}")
    } else {
        let d = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.d$}")
    }
}
