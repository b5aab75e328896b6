//! See where the model fails and find the missing physical effect.
//!
//! 1. The inverse-dynamics residual r = τ_measured − τ_model(q, q̇, q̈) is
//!    formed on every coordinate whose generalized force is known: actuated
//!    ones with a torque column, and passive and spring–damper ones, whose
//!    generalized force is known to be zero.
//! 2. Each catalog effect ([`regressors`], built by the families of
//!    `catalog/`, see [`catalog()`]) predicts Δτ = X θ; columns are
//!    weighted by the coordinate's noise floor so all coordinates share one
//!    least-squares problem with unit noise.
//! 3. Forward stepwise selection over effect groups, scored by blocked
//!    cross-validation (contiguous time blocks, so correlated residuals do
//!    not fake predictive power), keeps an effect only if it improves the
//!    held-out error, is significant under a Newey–West covariance and is
//!    physically plausible. Nonlinear effects (terrain slope, sensor offset)
//!    are refined by re-linearising around the updated model.
//! 4. What remains above the noise band is reported as unexplained, with
//!    where and when it lives.

pub mod regressors;
pub mod select;

mod angle_ripple;
mod apply;
mod catalog;
mod change;
mod cushion;
mod flex;
mod report;
mod ripple;
pub mod sling;

#[cfg(test)]
mod tests {
    use super::{EffectKind, Estimated};
    use crate::data::{Channel, Dataset, DerivativeSource};

    fn estimated(kind: EffectKind, target: &str, value: f64) -> Estimated {
        Estimated {
            kind: Some(kind),
            target: target.into(),
            names: vec!["x".into()],
            values: vec![value],
            cov: vec![vec![0.0]],
            ..Default::default()
        }
    }

    #[test]
    fn gain_slope_that_turns_non_positive_is_noted() {
        // gain 1 − 0.5 − 0.4·q: zero at q = 1.25, so q = 1.5 and 2 are skipped
        let q = vec![0.0, 1.0, 1.5, 2.0];
        let channel = Channel {
            name: "boom".into(),
            measured: true,
            q: q.clone(),
            qd: vec![0.0; 4],
            qdd: vec![0.0; 4],
            tau: Some(vec![1.0; 4]),
            qd_source: DerivativeSource::Measured,
            qdd_source: DerivativeSource::Measured,
            q_noise: 0.0,
            tau_noise: 0.0,
            qd_noise: 0.0,
            qdd_noise: 0.0,
            qd_bias: 0.0,
            qdd_bias: 0.0,
        };
        let data = Dataset {
            source: "x.csv".into(),
            t: vec![0.0, 0.1, 0.2, 0.3],
            dt: 0.1,
            channels: vec![channel],
            notes: Vec::new(),
            edge: 0,
            residual_sigma: 0.0,
            clipped: Vec::new(),
        };
        let list = [
            estimated(EffectKind::TauGain, "boom", -0.5),
            estimated(EffectKind::TauGainSlope, "boom", -0.4),
        ];
        let notes = super::gain_slope_skips(&data, &list);
        assert_eq!(notes.len(), 1, "{notes:?}");
        assert!(
            notes[0].contains("boom") && notes[0].contains("2 of 4"),
            "{}",
            notes[0]
        );
        let machine = crate::urdf::builtin_machine("feric5").unwrap().unwrap().0;
        let undone = super::undo_recording_effects(&machine, &data, &list).unwrap();
        // the skipped samples keep their torque (then the constant gain is undone)
        let t = undone.channels[0].tau.as_ref().unwrap();
        assert!((t[3] - t[2]).abs() < 1e-12);
        // a slope that stays positive is not noted
        let ok = [estimated(EffectKind::TauGainSlope, "boom", 0.1)];
        assert!(super::gain_slope_skips(&data, &ok).is_empty());
    }

    #[test]
    fn student_t_quantiles_match_tables() {
        // published two-sided 95 % critical values
        for (nu, t) in [
            (3.0, 3.182),
            (5.0, 2.571),
            (10.0, 2.228),
            (30.0, 2.042),
            (1e9, 1.960),
        ] {
            let got = super::student_t_975(nu);
            assert!((got - t).abs() / t < 0.01, "ν = {nu}: {got} vs {t}");
        }
    }
}

pub use apply::{
    APPLIED_PREFIX, AppliedRecord, ReportEdit, applied_records, apply_report_to_text,
    apply_to_machine, apply_to_toml, backup_path, effect_id, model_fingerprint, report_fingerprint,
    toml_snippet, write_with_backup,
};
pub use regressors::{Candidate, EffectKind};
pub use report::{print_table, write_html};

use crate::data::Dataset;
use nalgebra::DMatrix;
use regressors::{CatalogOptions, Layout, Trajectory};
use select::{grams, hac_covariance};
use sylva_codegen::{Dynamics, Machine, Role};

/// Knobs of the selection (defaults are what the tests and docs use).
#[derive(Clone, Debug)]
pub struct DiagnoseOptions {
    /// Contiguous time blocks for cross-validation.
    pub folds: usize,
    /// Minimum relative drop of the cross-validated error to accept an effect.
    pub min_gain: f64,
    /// Minimum |estimate| / standard error (Newey–West) of the largest parameter.
    pub min_z: f64,
    /// Most effects accepted.
    pub max_effects: usize,
    /// Re-linearisation passes for nonlinear effects.
    pub refine_passes: usize,
    /// Least share of the residual energy above the noise floor that an
    /// effect must remove (cross-validated) to be accepted.
    pub min_excess_share: f64,
    /// A coordinate whose residual RMS stays above this multiple of its
    /// noise floor after the fit is reported as unexplained.
    pub unexplained_ratio: f64,
    /// Consistent filtering of state and residuals ([`crate::data::filter`]);
    /// `None` fits the data as loaded.
    pub filter: Option<crate::data::filter::FilterOptions>,
    /// Run the selection again weighted by the noise floor of the model
    /// with the effects found, when that floor is more than 1.2× the
    /// nominal one somewhere.
    pub reweight: bool,
}

impl Default for DiagnoseOptions {
    fn default() -> Self {
        DiagnoseOptions {
            folds: 5,
            min_gain: 0.003,
            min_z: 5.0,
            max_effects: 6,
            refine_passes: 2,
            min_excess_share: 0.02,
            unexplained_ratio: 1.5,
            filter: Some(Default::default()),
            reweight: true,
        }
    }
}

/// One estimated parameter.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Param {
    /// Estimate (SI).
    pub value: f64,
    /// 95 % interval.
    pub ci95: [f64; 2],
}

/// An accepted effect.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Effect {
    /// Kind (`coulomb`, `payload`, …).
    pub kind: String,
    /// Coordinate the effect acts at, if it is joint-local.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coordinate: Option<String>,
    /// Link, for payloads and mass errors.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link: Option<String>,
    /// Parameters by name.
    pub parameters: std::collections::BTreeMap<String, Param>,
    /// Share of the nominal residual energy (weighted) this effect explains.
    pub explained_fraction: f64,
    /// TOML to add to the model.
    pub toml: String,
    /// Fixed settings used (Stribeck velocity, Coulomb smoothing …).
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub settings: std::collections::BTreeMap<String, f64>,
    /// The change to the nominal model in model units (what `--apply` and
    /// `sylva apply` write).
    #[serde(rename = "model_delta")]
    pub(crate) raw: Estimated,
}

impl Effect {
    /// The estimate behind this effect (deltas to the nominal model).
    pub fn estimate(&self) -> &Estimated {
        &self.raw
    }
}

/// The raw estimate of one effect in model units (deltas to the nominal model).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Estimated {
    /// Kind.
    pub kind: Option<EffectKind>,
    /// Coordinate or link name.
    pub target: String,
    /// Parameter names.
    pub names: Vec<String>,
    /// Deltas.
    pub values: Vec<f64>,
    /// Covariance of the deltas.
    pub cov: Vec<Vec<f64>>,
    /// Setting (Stribeck velocity …).
    pub setting: Option<(String, f64)>,
    /// Seconds a `payload_change` takes its load up over (0: at once).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub take_up_s: Option<f64>,
    /// Further settings that shaped the columns (a hanging load's sling
    /// length, damping ratio and point), by name.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub shape: Vec<(String, f64)>,
}

impl Estimated {
    /// Whether the 95 % interval of parameter `i` includes no change.
    pub fn includes_zero(&self, i: usize) -> bool {
        let var = self
            .cov
            .get(i)
            .and_then(|r| r.get(i))
            .copied()
            .unwrap_or(0.0);
        self.values
            .get(i)
            .is_none_or(|v| v.abs() < 1.959964 * var.max(0.0).sqrt())
    }
}

/// Per-coordinate residual summary.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct CoordinateSummary {
    /// Coordinate name.
    pub name: String,
    /// RMS residual with the nominal model (N·m or N).
    pub rms_before: f64,
    /// RMS residual with the accepted effects.
    pub rms_after: f64,
    /// Noise floor (RMS) estimated from the data.
    pub noise_floor: f64,
    /// Whether this coordinate gave rows (known generalized force).
    pub used: bool,
}

/// A residual nothing in the catalog explains.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Unexplained {
    /// Coordinate.
    pub coordinate: String,
    /// Time window [start, end] s where it is largest.
    pub window: [f64; 2],
    /// RMS of the remaining residual in that window.
    pub rms: f64,
    /// RMS over the whole record, and its ratio to the noise floor.
    pub ratio_to_noise: f64,
    /// Where it correlates: velocity sign, |q̇|, q̈, configuration.
    pub hints: Vec<String>,
}

/// A candidate considered and not accepted.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Rejected {
    /// Kind.
    pub kind: String,
    /// Coordinate or link.
    pub coordinate: String,
    /// Why.
    pub reason: String,
}

/// The whole diagnosis.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Report {
    /// Model name.
    pub model: String,
    /// Data file.
    pub data: String,
    /// Per coordinate.
    pub coordinates: Vec<CoordinateSummary>,
    /// Accepted effects, ranked (first = largest improvement).
    pub effects: Vec<Effect>,
    /// Residuals left unexplained.
    pub unexplained: Vec<Unexplained>,
    /// Candidates not accepted (the strongest few, with reasons).
    pub rejected: Vec<Rejected>,
    /// One-line verdict.
    pub verdict: String,
    /// Notes (data repairs, coordinates without rows …): the loader's
    /// first, then the diagnosis's own.
    pub notes: Vec<String>,
    /// How many of `notes` are the loader's (the rest are the diagnosis's:
    /// what a finding means, how often, which reading is the other one).
    #[serde(default)]
    pub loader_notes: usize,
    /// Model TOML that was diagnosed (absolute path); `None` for a built-in model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_file: Option<String>,
    /// Variant of `model_file` given to `diagnose` (`None`: the whole machine).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
    /// [`model_fingerprint`] of that TOML as diagnosed (`sylva apply` checks it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_fingerprint: Option<String>,
}

struct Problem {
    layout: Layout,
    y: Vec<f64>,
    cands: Vec<Candidate>,
    resid_raw: Vec<Vec<f64>>,
    /// Each joint's body in the model the problem is linearised around.
    bodies: Vec<(String, sylva_codegen::Body)>,
    /// The recorded stroke of each coordinate.
    strokes: Strokes,
    /// How far the machine reaches from its base ([`machine_size`]): no
    /// payload's centre of mass lies farther from its link.
    reach: f64,
}

/// The stroke (lowest, highest position) each coordinate covers in a
/// record, by name.
type Strokes = Vec<(String, f64, f64)>;

fn strokes(data: &Dataset) -> Strokes {
    data.channels
        .iter()
        .filter(|c| c.measured && !c.q.is_empty())
        .map(|c| {
            let lo = c.q.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = c.q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (c.name.clone(), lo, hi)
        })
        .collect()
}

fn stroke_of(strokes: &Strokes, name: &str) -> Option<(f64, f64)> {
    strokes
        .iter()
        .find(|s| s.0 == name)
        .map(|&(_, lo, hi)| (lo, hi))
}

/// Per-sample vectors (sample-major) of one quantity.
pub type Samples = Vec<Vec<f64>>;

/// Positions, velocities and accelerations of a dataset, per sample.
pub fn trajectory(data: &Dataset) -> (Samples, Samples, Samples) {
    let n = data.t.len();
    let col = |f: &dyn Fn(&crate::data::Channel) -> &Vec<f64>| -> Vec<Vec<f64>> {
        (0..n)
            .map(|k| data.channels.iter().map(|c| f(c)[k]).collect())
            .collect()
    };
    (col(&|c| &c.q), col(&|c| &c.qd), col(&|c| &c.qdd))
}

/// Inverse-dynamics residual per sample, full coordinate vectors.
pub fn residuals(dynamics: &Dynamics, data: &Dataset) -> Vec<Vec<f64>> {
    use rayon::prelude::*;
    let (q, qd, qdd) = trajectory(data);
    (0..data.t.len())
        .into_par_iter()
        .map(|k| {
            let tau = dynamics.inverse_dynamics(&q[k], &qd[k], &qdd[k]);
            data.channels
                .iter()
                .zip(tau)
                .map(|(c, t)| c.tau.as_ref().map_or(0.0, |m| m[k]) - t)
                .collect()
        })
        .collect()
}

/// Coordinates whose generalized force is known (model order).
pub fn usable_rows(dynamics: &Dynamics, data: &Dataset) -> Vec<usize> {
    let m = dynamics.machine();
    dynamics
        .free()
        .iter()
        .enumerate()
        .filter(|&(c, &i)| {
            let ch = &data.channels[c];
            ch.measured && (ch.tau.is_some() || !matches!(m.joints[i].role, Role::Actuated))
        })
        .map(|(c, _)| c)
        .collect()
}

/// Every catalog candidate on prepared data (see [`prepare`]) with
/// coordinate noise floors `noise` (see [`noise_floor`]): what the first
/// selection round of [`diagnose`] starts from.
pub fn catalog(
    dynamics: &Dynamics,
    data: &Dataset,
    noise: &[f64],
    opts: &CatalogOptions,
) -> Vec<Candidate> {
    build(dynamics, data, noise, opts).cands
}

fn build(dynamics: &Dynamics, data: &Dataset, noise: &[f64], opts: &CatalogOptions) -> Problem {
    let rows = usable_rows(dynamics, data);
    let weight: Vec<f64> = rows.iter().map(|&c| 1.0 / noise[c].max(1e-12)).collect();
    let mut layout = Layout::plain(rows, weight, data.t.len());
    if data.residual_sigma > 0.0 {
        layout.kernel = crate::data::filter::Kernels::gaussian(data.residual_sigma, data.dt).k0;
    }
    if let Some(sigma) = data.total_sigma() {
        // the smoothed residual is band-limited: samples σ/2 apart carry it all
        layout.stride = ((sigma / (2.0 * data.dt)).floor() as usize).max(1);
    }
    layout.skip = data.edge;
    let resid_raw = residuals(dynamics, data);
    let y = layout.stack(&resid_raw);
    let (q, qd, qdd) = trajectory(data);
    let smooth: Vec<crate::data::DerivativeSource> =
        data.channels.iter().map(|c| c.qdd_source.clone()).collect();
    let traj = Trajectory {
        q: &q,
        qd: &qd,
        qdd: &qdd,
        smooth: &smooth,
        dt: data.dt,
        t0: data.t.first().copied().unwrap_or(0.0),
    };
    // clipped stretches out of the residual before any search sees it,
    // and out of every column once all are built
    let masked = masked_entries(&layout, &traj, data);
    let mut y = y;
    for &e in &masked {
        y[e] = 0.0;
    }
    let m = dynamics.machine();
    let names: Vec<String> = data.channels.iter().map(|c| c.name.clone()).collect();
    let tau: Vec<Option<&[f64]>> = data.channels.iter().map(|c| c.tau.as_deref()).collect();
    let tau_model: Vec<Vec<f64>> = resid_raw
        .iter()
        .enumerate()
        .map(|(k, r)| {
            r.iter()
                .zip(&tau)
                .map(|(r, t)| t.map_or(0.0, |t| t[k]) - r)
                .collect()
        })
        .collect();
    let actuated: Vec<bool> = dynamics
        .free()
        .iter()
        .map(|&i| matches!(m.joints[i].role, Role::Actuated))
        .collect();
    let parts = regressors::Partials::new(dynamics.free().len());
    let channels = catalog::Channels {
        names: &names,
        tau: &tau,
        tau_model: &tau_model,
        actuated: &actuated,
    };
    let cx = catalog::Context::new(dynamics, &traj, &layout, &y, &parts, opts, channels);
    let mut cands = catalog::candidates(&cx);
    for c in &mut cands {
        for col in c.cols.iter_mut().chain(c.extra.iter_mut()) {
            for &e in &masked {
                if let Some(v) = col.get_mut(e) {
                    *v = 0.0;
                }
            }
        }
    }
    Problem {
        strokes: strokes(data),
        reach: machine_size(dynamics.machine()),
        layout,
        y,
        cands,
        resid_raw,
        bodies: dynamics
            .machine()
            .joints
            .iter()
            .map(|j| (j.name.clone(), j.body.clone()))
            .collect(),
    }
}

/// The stacked entries (output sample × row) that the clipped stretches of
/// `data` reach: those of the coordinate's row at each output sample whose
/// filters reach into a stretch (the residual kernel's half-width plus four
/// state-kernel σ). They are zeroed in the residual and in every column, so
/// the fit leaves them out.
fn masked_entries(layout: &Layout, traj: &Trajectory<'_>, data: &Dataset) -> Vec<usize> {
    if data.clipped.is_empty() {
        return Vec::new();
    }
    let reach = (layout.kernel.len() / 2) as f64 * traj.dt + 4.0 * state_sigma(data).unwrap_or(0.0);
    let rows = layout.rows.len();
    let mut hit = Vec::new();
    for i in 0..layout.out_samples() {
        let t = traj.t0 + layout.input_index(i) as f64 * traj.dt;
        for (ri, &c) in layout.rows.iter().enumerate() {
            if data.clipped_near(c, t, reach) {
                hit.push(i * rows + ri);
            }
        }
    }
    hit
}

/// Indices of the candidates of the effects `keys` (kind and target), in
/// that order; `None` unless every one is there.
fn matching(cands: &[Candidate], keys: &[(EffectKind, String)]) -> Option<Vec<usize>> {
    keys.iter()
        .map(|(k, t)| cands.iter().position(|x| x.kind == *k && &x.target == t))
        .collect()
}

/// Catalog options that rebuild just the effects `keys` of `estimates`,
/// each Stribeck bump at the velocity, each ripple at the period and each
/// load change at the time it was estimated with.
fn refit_options(
    copts: &CatalogOptions,
    keys: &[(EffectKind, String)],
    estimates: &[Estimated],
) -> CatalogOptions {
    // the fitted setting of each estimate of `kind`, replacing the given one
    let settled = |given: &[(String, f64)], kind: EffectKind| {
        let mut out = given.to_vec();
        for e in estimates.iter().filter(|e| e.kind == Some(kind)) {
            if let Some((_, v)) = e.setting {
                out.retain(|x| x.0 != e.target);
                out.push((e.target.clone(), v));
            }
        }
        out
    };
    let stribeck_at = settled(&copts.stribeck_at, EffectKind::Stribeck);
    let ripple_at = settled(&copts.ripple_at, EffectKind::Ripple);
    let hysteresis_at = settled(&copts.hysteresis_at, EffectKind::TauHysteresis);
    let saturation_at = settled(&copts.saturation_at, EffectKind::TauSaturation);
    let pad_at = settled(&copts.pad_at, EffectKind::PadFriction);
    let presliding_at = settled(&copts.presliding_at, EffectKind::CoulombPresliding);
    let angle_ripple_at = settled(&copts.angle_ripple_at, EffectKind::AngleRipple);
    let play_at = settled(&copts.play_at, EffectKind::AnglePlay);
    let flex_at = settled(&copts.flex_at, EffectKind::LinkFlex);
    let mut cushion_at = copts.cushion_at.clone();
    for e in estimates.iter() {
        if let (Some(kind @ (EffectKind::CushionUpper | EffectKind::CushionLower)), Some((s, w))) =
            (e.kind, cushion::from_named(&e.shape))
        {
            cushion_at.retain(|x| !(x.0 == kind && x.1 == e.target));
            cushion_at.push((kind, e.target.clone(), s, w));
        }
    }
    let mut warmup_at = copts.warmup_at.clone();
    for e in estimates
        .iter()
        .filter(|e| e.kind.is_some_and(EffectKind::settles))
    {
        if let (Some(kind), Some((_, t))) = (e.kind, &e.setting) {
            warmup_at.retain(|x| !(x.0 == kind && x.1 == e.target));
            warmup_at.push((kind, e.target.clone(), *t));
        }
    }
    let mut change_at = copts.change_at.clone();
    for e in estimates
        .iter()
        .filter(|e| e.kind == Some(EffectKind::PayloadChange))
    {
        if let Some((_, at)) = e.setting {
            change_at.retain(|x| x.0 != e.target);
            let shape = change::TakeUp::of(&e.shape);
            change_at.push((e.target.clone(), at, e.take_up_s.unwrap_or(0.0), shape));
        }
    }
    let mut sling_at = copts.sling_at.clone();
    for e in estimates
        .iter()
        .filter(|e| e.kind == Some(EffectKind::HangingLoad))
    {
        if let Some(s) = sling::Sling::from_named(&e.shape) {
            sling_at.retain(|x| x.0 != e.target);
            sling_at.push((e.target.clone(), s));
        }
    }
    CatalogOptions {
        only: Some(keys.to_vec()),
        stribeck_at,
        change_at,
        ripple_at,
        warmup_at,
        sling_at,
        hysteresis_at,
        saturation_at,
        pad_at,
        presliding_at,
        angle_ripple_at,
        play_at,
        flex_at,
        cushion_at,
        ..copts.clone()
    }
}

/// `coef` times a per-sample generalized force (free coordinates) taken off
/// the dataset's forces: a passive or spring coordinate's (zero unless
/// measured) gets a column; a drive without a torque column is left alone
/// (nothing is known to correct).
fn take_off(out: &mut Dataset, dynamics: &Dynamics, coef: f64, per: &[Vec<f64>]) {
    let n = out.t.len();
    let free = dynamics.free();
    for (c, ch) in out.channels.iter_mut().enumerate() {
        let actuated = matches!(dynamics.machine().joints[free[c]].role, Role::Actuated);
        if per.iter().all(|v| v[c] == 0.0) || (actuated && ch.tau.is_none()) {
            continue;
        }
        let t = ch.tau.get_or_insert_with(|| vec![0.0; n]);
        for (k, t) in t.iter_mut().enumerate() {
            *t -= coef * per[k][c];
        }
    }
}

/// `force(channel, k)` taken off the torque of channel `c` at every sample
/// (a zero column made for one without).
fn take_off_channel(
    out: &mut Dataset,
    c: usize,
    force: impl Fn(&crate::data::Channel, usize) -> f64,
) {
    let n = out.t.len();
    let ch = &mut out.channels[c];
    let f: Vec<f64> = (0..n).map(|k| force(ch, k)).collect();
    let t = ch.tau.get_or_insert_with(|| vec![0.0; n]);
    for (t, f) in t.iter_mut().zip(f) {
        *t -= f;
    }
}

/// The machine with the found effects that change the model (not those of
/// the recording) built in.
fn with_model_effects(machine: &Machine, list: &[Estimated]) -> Machine {
    let mut with = machine.clone();
    for x in list
        .iter()
        .filter(|x| !x.kind.is_some_and(EffectKind::is_sensor))
    {
        apply_to_machine(&mut with, x);
    }
    with
}

/// `f` of the dataset's trajectory (sample-major, as the catalog reads it).
fn with_trajectory<R>(out: &Dataset, dt: f64, f: impl FnOnce(&Trajectory<'_>) -> R) -> R {
    let (q, qd, qdd) = trajectory(out);
    let smooth: Vec<crate::data::DerivativeSource> =
        out.channels.iter().map(|c| c.qdd_source.clone()).collect();
    f(&Trajectory {
        q: &q,
        qd: &qd,
        qdd: &qdd,
        smooth: &smooth,
        dt,
        t0: out.t.first().copied().unwrap_or(0.0),
    })
}

fn flat_cols(cands: &[Candidate]) -> (Vec<&[f64]>, Vec<Vec<usize>>) {
    let mut cols = Vec::new();
    let mut groups = Vec::new();
    for c in cands {
        let mut g = Vec::new();
        for col in &c.cols {
            g.push(cols.len());
            cols.push(col.as_slice());
        }
        groups.push(g);
    }
    (cols, groups)
}

/// The sum of the machine's joint-frame distances plus 2 m: farther than
/// any of its points reaches from its base.
fn machine_size(machine: &Machine) -> f64 {
    machine
        .joints
        .iter()
        .map(|j| {
            j.origin
                .translation
                .iter()
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt()
        })
        .sum::<f64>()
        + 2.0
}

fn plausible(
    kind: EffectKind,
    values: &[f64],
    machine: &Machine,
    target: &str,
    stroke: Option<(f64, f64)>,
) -> Result<(), String> {
    let neg = |what: &str| {
        Err(format!(
            "estimated {what} is negative, which is not physical"
        ))
    };
    match kind {
        EffectKind::Viscous | EffectKind::PassiveDamping if values[0] < 0.0 => {
            neg("viscous friction")
        }
        EffectKind::Coulomb if values[0] < 0.0 => neg("Coulomb friction"),
        EffectKind::QuadraticDamping if values[0] < 0.0 => neg("quadratic damping"),
        EffectKind::TyreStiffness if values[0] <= -1.0 => {
            Err("the tyre would have no stiffness left".into())
        }
        EffectKind::TyreDamping if values[0] <= -1.0 => {
            Err("the tyre would have no damping left".into())
        }
        EffectKind::Armature if values[0] < 0.0 => neg("armature"),
        EffectKind::MountTilt | EffectKind::LinkTwist | EffectKind::AxisTilt
            if values.iter().any(|a| a.abs() > 20f64.to_radians()) =>
        {
            Err("a frame or axis turned more than 20 degrees is not a manufacturing error".into())
        }
        EffectKind::LinkLength | EffectKind::LinkOffset
            if values[0].abs() > 0.1 * machine_size(machine) =>
        {
            Err(format!(
                "the link would move {:.2} m, more than a tenth of the machine's size ({:.1} m)",
                values[0],
                machine_size(machine)
            ))
        }
        EffectKind::Payload | EffectKind::PayloadChange => {
            let j = machine.joints.iter().find(|j| j.name == target);
            let m0 = j.map_or(0.0, |j| j.body.mass);
            // a COM farther from the link than the whole machine is long is not a payload
            let size = machine_size(machine);
            let m = values[0];
            let c = (values[1] * values[1] + values[2] * values[2] + values[3] * values[3]).sqrt()
                / m.abs().max(1e-300);
            // (a load dropped during the record may be more than the link)
            if kind == EffectKind::Payload && m0 + m <= 0.0 {
                Err("the link would have no mass left".into())
            } else if c > size {
                Err(format!(
                    "its centre of mass would be {c:.1} m from the link frame, farther than the machine reaches ({size:.1} m)"
                ))
            } else {
                Ok(())
            }
        }
        EffectKind::TauGainSlope if values[0].abs() > 1.0 => Err(format!(
            "a torque gain changing by {:.2} per unit of the position is not a sensor's",
            values[0]
        )),
        EffectKind::TauGain if values[0].abs() > 0.5 => Err(format!(
            "a torque-channel gain of {:.3} is not a calibration error",
            1.0 + values[0]
        )),
        EffectKind::TimeScale if values[0].abs() > 0.1 => Err(format!(
            "a clock {:.3}× its time stamps is not a logger's rate error",
            1.0 + values[0]
        )),
        EffectKind::AngleGain if values[0].abs() > 0.3 => Err(format!(
            "an angle-channel gain of {:.3} is not a calibration error",
            1.0 + values[0]
        )),
        EffectKind::DriveCompliance if values[0] <= 0.0 => {
            Err("a drive compliance must be positive (the link lags its drive)".into())
        }
        EffectKind::BearingFriction if !(0.0..0.5).contains(&values[0]) => Err(format!(
            "a bearing friction of {:.3} m × the force carried (μ × the pin's radius) is not a \
             bearing's",
            values[0]
        )),
        EffectKind::CoulombPresliding if values[0] <= 0.0 => neg("a presliding friction level"),
        EffectKind::PadFriction if !(0.0..1.0).contains(&values[0]) => Err(format!(
            "a slide-pad friction coefficient of {:.3} is not a pad's",
            values[0]
        )),
        EffectKind::HangingLoad if values[0] <= 0.0 => neg("a hanging load's mass"),
        EffectKind::LinkFlex if values[0] <= 0.0 => {
            Err("a link's bending compliance must be positive (it gives under load)".into())
        }
        EffectKind::CushionUpper | EffectKind::CushionLower if values[0] <= 0.0 => {
            neg("an end cushion's orifice resistance")
        }
        EffectKind::AngleRipple if values[0].hypot(values[1]) > 0.02 => Err(format!(
            "an angle reading off by {:.3} periodically is not a sensor's error",
            values[0].hypot(values[1])
        )),
        EffectKind::AnglePlay if !(0.0..0.05).contains(&values[0]) => Err(format!(
            "a sensor's play of {:.4} is not a linkage's clearance (the reading lags the \
             motion: positive, and small)",
            2.0 * values[0]
        )),
        EffectKind::AngleDrift if values[0].abs() > 0.1 => Err(format!(
            "an angle sensor's zero drifting by {:.3} is not a warm-up",
            values[0]
        )),
        EffectKind::TauSaturation if values[0] <= 0.0 => {
            Err("a channel saturating reads less than the force beyond its knee, not more".into())
        }
        EffectKind::TauHysteresis if values[0] <= 0.0 => {
            Err("a transducer's hysteresis reads low while the force rises, not high".into())
        }
        EffectKind::HangingLoad
            if values[0] > machine.joints.iter().map(|j| j.body.mass).sum::<f64>() =>
        {
            Err(format!(
                "a hanging load of {:.0} kg outweighs the machine",
                values[0]
            ))
        }
        EffectKind::TyreLiftoff if !(0.5..=1.5).contains(&values[0]) => Err(format!(
            "a tyre either leaves the ground or does not: a share of {:.2} of its pull is neither",
            values[0]
        )),
        EffectKind::TauDelay | EffectKind::AngleDelay if values[0].abs() > 0.2 => Err(format!(
            "a delay of {:.0} ms is not a logging lag",
            values[0] * 1e3
        )),
        // values: the asymmetry, then the level fitted with it
        EffectKind::ViscousAsymmetry | EffectKind::CoulombAsymmetry => {
            let viscous = kind == EffectKind::ViscousAsymmetry;
            let (l0, a0) =
                machine
                    .joints
                    .iter()
                    .find(|j| j.name == target)
                    .map_or((0.0, 0.0), |j| {
                        let fx = &j.effects;
                        if viscous {
                            (fx.viscous, fx.viscous_asymmetry)
                        } else {
                            (fx.coulomb, fx.coulomb_asymmetry)
                        }
                    });
            let (a, l) = (a0 + values[0], l0 + values.get(1).copied().unwrap_or(0.0));
            let what = if viscous {
                "viscous coefficient"
            } else {
                "Coulomb level"
            };
            if a.abs() > l {
                Err(format!(
                    "the {what} one way, {l:.4} − |{a:.4}|, would be negative"
                ))
            } else {
                Ok(())
            }
        }
        // values: the slope, then the Coulomb level fitted with it (if any)
        // the model holds the level at zero where the line turns negative,
        // so the line must be the level over the recorded stroke (where the
        // column, linear in the slope, was taken)
        EffectKind::CoulombSlope => {
            let Some(j) = machine.joints.iter().find(|j| j.name == target) else {
                return Ok(());
            };
            let Some((lo, hi)) = stroke else {
                return Ok(());
            };
            let fc = j.effects.coulomb + values.get(1).copied().unwrap_or(0.0);
            let s = j.effects.coulomb_slope + values[0];
            match [lo, hi].into_iter().find(|q| fc + s * q < 0.0) {
                Some(q) => Err(format!(
                    "the Coulomb level {fc:.4} + {s:.4}·q would be negative at q = {q:.4}, \
                     within the recorded stroke [{lo:.4}, {hi:.4}]"
                )),
                None => Ok(()),
            }
        }
        EffectKind::Stribeck if values[0] < 0.0 => {
            Err("the break-away level would be below the Coulomb level".into())
        }
        EffectKind::CoulombLoadFlow => {
            let fx = machine
                .joints
                .iter()
                .find(|j| j.name == target)
                .map(|j| j.effects)
                .unwrap_or_default();
            // (values[1]: the companion `coulomb_load` fitted with it)
            let f = fx.coulomb_load + values.get(1).copied().unwrap_or(0.0);
            let b = fx.coulomb_load_back.unwrap_or(fx.coulomb_load)
                + values.get(1).copied().unwrap_or(0.0)
                + values[0];
            if f < 0.0 || b < 0.0 {
                neg("friction growing with the drive force (one way the power flows)")
            } else if f.max(b) > 0.5 {
                Err(format!(
                    "friction of {:.2} × the drive force is not a seal or gear loss",
                    f.max(b)
                ))
            } else {
                Ok(())
            }
        }
        EffectKind::CoulombLoad => {
            let mu0 = machine
                .joints
                .iter()
                .find(|j| j.name == target)
                .map_or(0.0, |j| j.effects.coulomb_load);
            let mu = mu0 + values[0];
            let fc = machine
                .joints
                .iter()
                .find(|j| j.name == target)
                .map_or(0.0, |j| j.effects.coulomb)
                + values.get(1).copied().unwrap_or(0.0);
            if mu < 0.0 {
                neg("friction growing with the drive force")
            } else if fc < 0.0 {
                neg("Coulomb level under no load (fitted with the load's share)")
            } else if mu > 0.5 {
                Err(format!(
                    "friction of {mu:.2} × the drive force is not a seal or gear loss"
                ))
            } else {
                Ok(())
            }
        }
        _ => Ok(()),
    }
}

/// The effects an effect of `kind` is judged with at its joint (a level
/// that must stay ≥ 0 with it, or a level alone would be mistaken for it):
/// the Coulomb level for its slope and for the part that grows with the
/// load, the viscous coefficient for its asymmetry.
fn companions(kind: EffectKind) -> &'static [EffectKind] {
    match kind {
        EffectKind::CoulombSlope | EffectKind::CoulombLoad | EffectKind::CoulombAsymmetry => {
            &[EffectKind::Coulomb]
        }
        EffectKind::ViscousAsymmetry => &[EffectKind::Viscous, EffectKind::PassiveDamping],
        EffectKind::CoulombLoadFlow => &[EffectKind::CoulombLoad],
        _ => &[],
    }
}

/// Whether taking `a` rules out `b`: the same effect at the same place (at
/// another setting), or an offset and a Coulomb level that differs by
/// direction at one joint (the same force while it moves: the data seldom
/// tells both apart, and a pair of them fits a wrong smoothing), or a
/// Coulomb level with and without presliding.
fn excludes(a: &Candidate, b: &Candidate) -> bool {
    // (a Coulomb level with presliding is the level: with a plain one
    // beside it the pair fits a wrong smoothing)
    let pairs = [
        [EffectKind::Offset, EffectKind::CoulombAsymmetry],
        [EffectKind::Coulomb, EffectKind::CoulombPresliding],
    ];
    a.target == b.target
        && (a.kind == b.kind
            || pairs
                .iter()
                .any(|pair| pair.contains(&a.kind) && pair.contains(&b.kind) && a.kind != b.kind))
}

/// Whether every estimate of a refit is physically plausible (a slope or
/// an asymmetry judged with its companion refitted with it).
fn all_plausible(machine: &Machine, strokes: &Strokes, estimates: &[Estimated]) -> bool {
    estimates.iter().all(|e| {
        let Some(kind) = e.kind else { return true };
        let mut values = e.values.clone();
        values.extend(
            estimates
                .iter()
                .filter(|x| x.kind.is_some_and(|k| companions(kind).contains(&k)))
                .filter(|x| x.target == e.target)
                .map(|x| x.values[0]),
        );
        plausible(
            kind,
            &values,
            machine,
            &e.target,
            stroke_of(strokes, &e.target),
        )
        .is_ok()
    })
}

/// Selection rounds on `data` with rows weighted by `noise`: the accepted
/// estimates with their gains, ranked, and the rejected candidates.
/// A nonlinear effect (terrain slope, sensor offset) found in a round is
/// refined and built into the model the next round is linearised around,
/// so its linearisation error cannot pose as other effects.
fn rounds(
    machine: &Machine,
    data: &Dataset,
    noise: &[f64],
    opts: &DiagnoseOptions,
    copts: &CatalogOptions,
    built: Option<Problem>,
) -> (Vec<(Estimated, f64)>, Vec<Rejected>) {
    let prob = built.unwrap_or_else(|| build(&Dynamics::new(machine.clone()), data, noise, copts));
    let bandwidth = bandwidth_of(data, &prob.layout);
    let total0 = prob.y.iter().map(|v| v * v).sum::<f64>().max(1e-300);
    // Rounds: a nonlinear effect (terrain slope, sensor offset) found in a
    // round is refined and built into the model the next round is
    // linearised around, so its linearisation error cannot pose as other
    // effects.
    let mut base = machine.clone();
    let mut carried: Vec<(Estimated, f64)> = Vec::new();
    let mut rejected: Vec<Rejected> = Vec::new();
    let mut round_prob = prob;
    let mut last: Vec<(Estimated, f64)>;
    let mut round = 0;
    loop {
        let sel = select(&round_prob, &base, opts, bandwidth);
        rejected.extend(sel.rejected.iter().cloned());
        let rows = round_prob.layout.rows.len();
        let (cols, groups) = flat_cols(&round_prob.cands);
        let keys: Vec<(EffectKind, String)> = sel
            .selected
            .iter()
            .map(|&s| (round_prob.cands[s].kind, round_prob.cands[s].target.clone()))
            .collect();
        let first = estimate(&round_prob, &groups, &sel.selected, &cols, rows, bandwidth);
        let est = refine(&base, data, noise, &keys, first, opts, bandwidth);
        let scale = round_prob.y.iter().map(|v| v * v).sum::<f64>() / total0;
        last = est
            .into_iter()
            .zip(sel.gains.iter().map(|g| g * scale))
            .collect();
        round += 1;
        // the strongest nonlinear effect only: others found with it may be
        // its linearisation error, and are looked for again
        let Some(top) = last.iter().position(|(e, _)| is_nonlinear(e)) else {
            break;
        };
        if round >= 4 {
            break;
        }
        let (e, gain) = last.swap_remove(top);
        apply_to_machine(&mut base, &e);
        merge_estimate(&mut carried, e, gain);
        let dyn_base = Dynamics::new(base.clone());
        round_prob = build(&dyn_base, data, noise, copts);
        rejected.clear();
    }
    for (e, gain) in last {
        merge_estimate(&mut carried, e, gain);
    }
    // ranked by the share they explain
    carried.sort_by(|a, b| b.1.total_cmp(&a.1));
    (carried, rejected)
}

/// Terrain slope, sensor offsets, link geometry: effects the model is
/// re-linearised around (built into it) rather than fitted linearly.
fn is_nonlinear(e: &Estimated) -> bool {
    e.kind.is_some_and(EffectKind::is_nonlinear)
}

/// The machine with the nonlinear effects among `estimates` built in, and
/// the keys of the others (what a linear refit around it fits).
fn linear_part(machine: &Machine, estimates: &[Estimated]) -> (Machine, Vec<(EffectKind, String)>) {
    let mut base = machine.clone();
    for e in estimates.iter().filter(|e| is_nonlinear(e)) {
        apply_to_machine(&mut base, e);
    }
    let keys = estimates
        .iter()
        .filter(|e| !is_nonlinear(e))
        .filter_map(|e| e.kind.map(|k| (k, e.target.clone())))
        .collect();
    (base, keys)
}

/// The effects `keys` fitted together around `dynamics` with the catalog
/// options `only`: the weighted residual sum of squares, the problem and
/// the selected candidates; `None` when a key has no candidate.
fn linear_fit(
    dynamics: &Dynamics,
    data: &Dataset,
    noise: &[f64],
    keys: &[(EffectKind, String)],
    only: &CatalogOptions,
) -> Option<(f64, Problem, Vec<usize>)> {
    let p = build(dynamics, data, noise, only);
    let (cols, groups) = flat_cols(&p.cands);
    let sel = matching(&p.cands, keys)?;
    let idx: Vec<usize> = sel.iter().flat_map(|&s| groups[s].clone()).collect();
    let g = grams(
        &idx.iter().map(|&i| cols[i]).collect::<Vec<_>>(),
        &p.y,
        p.layout.rows.len(),
        1,
    );
    let (_, rss) = g.fit(&(0..idx.len()).collect::<Vec<_>>());
    Some((rss, p, sel))
}

/// The estimates of `fit` (a solved [`linear_fit`]).
fn linear_estimates(data: &Dataset, fit: &(f64, Problem, Vec<usize>)) -> Vec<Estimated> {
    let (_, p, sel) = fit;
    let (cols, groups) = flat_cols(&p.cands);
    estimate(
        p,
        &groups,
        sel,
        &cols,
        p.layout.rows.len(),
        bandwidth_of(data, &p.layout),
    )
}

/// `estimates` with the linear ones replaced by their refit.
fn with_refit(estimates: &[Estimated], refit: &[Estimated]) -> Vec<Estimated> {
    estimates
        .iter()
        .map(|e| {
            if is_nonlinear(e) {
                return e.clone();
            }
            refit
                .iter()
                .find(|x| x.kind == e.kind && x.target == e.target)
                .cloned()
                .unwrap_or_else(|| e.clone())
        })
        .collect()
}

/// The smoothing ε of Coulomb friction found at joints that had none is
/// estimated with it: the joints' ε and 0.3, 0.1 and 0.03 of it are tried,
/// every linear effect refitted jointly for each (nonlinear ones kept, built
/// into the model), and the best weighted fit wins. Returns the machine
/// with the chosen ε (the same dynamics: those joints have no Coulomb
/// friction yet), the refitted estimates and a note, when it is not the
/// joints' own.
fn refine_smoothing(
    machine: &Machine,
    data: &Dataset,
    noise: &[f64],
    estimates: &[Estimated],
    copts: &CatalogOptions,
) -> Option<(Machine, Vec<Estimated>, String)> {
    let fresh = |name: &str| {
        machine
            .joints
            .iter()
            .any(|j| j.name == name && j.effects.coulomb == 0.0)
    };
    // (a Stribeck bump is a Coulomb level too: the selection may take it alone)
    let coulombs: Vec<String> = estimates
        .iter()
        .filter(|e| {
            matches!(
                e.kind,
                Some(
                    EffectKind::Coulomb
                        | EffectKind::Stribeck
                        | EffectKind::CoulombSlope
                        | EffectKind::CoulombLoad
                        | EffectKind::CoulombLoadFlow
                        | EffectKind::BearingFriction
                        | EffectKind::PadFriction
                )
            )
        })
        .filter(|e| fresh(&e.target))
        .map(|e| e.target.clone())
        .collect();
    if coulombs.is_empty() {
        return None;
    }
    let (base, keys) = linear_part(machine, estimates);
    let only = refit_options(copts, &keys, estimates);
    let scaled = |m: &Machine, factor: f64| {
        let mut m = m.clone();
        for j in m.joints.iter_mut().filter(|j| coulombs.contains(&j.name)) {
            j.effects.coulomb_smoothing = regressors::friction_smoothing(j) * factor;
        }
        m
    };
    // a Stribeck bump at such a joint is confounded with the smoothing
    // (a smooth sign leaves a bump at low speed): its velocity is searched
    // with it, 1.5x apart (refine_stribeck refines it at the ε chosen)
    let stribeck = estimates
        .iter()
        .find(|e| e.kind == Some(EffectKind::Stribeck) && coulombs.contains(&e.target))
        .map(|e| e.target.clone());
    let velocities: Vec<Option<f64>> = match stribeck {
        Some(_) => std::iter::successors(Some(0.005), |v| Some(v * 1.5))
            .take_while(|&v| v <= 0.4)
            .map(Some)
            .collect(),
        None => vec![None],
    };
    let strokes = strokes(data);
    let mut best: Option<(f64, f64, Vec<Estimated>)> = None;
    for factor in [1.0, 0.3, 0.1, 0.03] {
        let dynamics = Dynamics::new(scaled(&base, factor));
        for vs in &velocities {
            let mut only = only.clone();
            if let (Some(t), Some(vs)) = (&stribeck, vs) {
                only.stribeck_at.retain(|x| &x.0 != t);
                only.stribeck_at.push((t.clone(), *vs));
            }
            let Some(fit) = linear_fit(&dynamics, data, noise, &keys, &only) else {
                continue;
            };
            if best.as_ref().is_none_or(|b| fit.0 < b.0 * (1.0 - 1e-4)) {
                // a bump below the Coulomb level (a negative excess) is not
                // a Stribeck effect: such a combination is not a candidate
                let refit = linear_estimates(data, &fit);
                if all_plausible(&base, &strokes, &refit) {
                    best = Some((fit.0, factor, refit));
                }
            }
        }
    }
    let (_, factor, refit) = best?;
    if factor == 1.0 {
        return None;
    }
    let out = with_refit(estimates, &refit);
    let m = scaled(machine, factor);
    let eps: Vec<String> = m
        .joints
        .iter()
        .filter(|j| coulombs.contains(&j.name))
        .map(|j| format!("{} {} rad/s", j.name, j.effects.coulomb_smoothing))
        .collect();
    let with_stribeck = refit
        .iter()
        .filter(|e| e.kind == Some(EffectKind::Stribeck) && stribeck.as_ref() == Some(&e.target))
        .filter_map(|e| e.setting.as_ref())
        .map(|s| format!(", with the Stribeck velocity ({:.3})", s.1))
        .next()
        .unwrap_or_default();
    let note = format!(
        "Coulomb smoothing estimated with the friction{with_stribeck}: {} ({}× the model's; the \
         measured friction switches more sharply)",
        eps.join(", "),
        factor
    );
    Some((m, out, note))
}

/// A Coulomb level among `estimates` tried with presliding instead (its
/// sign following the travel since the last reversal over δ, δ from
/// 0.1 mm or mrad on a grid 2^½ apart), every linear effect refitted for
/// each: the first level whose best δ leaves under [`PRESLIDING_GAIN`] of
/// the weighted residual is replaced. The new estimates and a note.
fn refine_presliding(
    machine: &Machine,
    data: &Dataset,
    noise: &[f64],
    estimates: &[Estimated],
) -> Option<(Vec<Estimated>, String)> {
    let (base, keys) = linear_part(machine, estimates);
    let dynamics = Dynamics::new(base);
    let strokes = strokes(data);
    let fit_with = |keys: &[(EffectKind, String)], at: Option<(&str, f64)>| {
        let mut only = refit_options(&CatalogOptions::default(), keys, estimates);
        if let Some((t, d)) = at {
            only.presliding_at.retain(|x| x.0 != t);
            only.presliding_at.push((t.to_string(), d));
        }
        linear_fit(&dynamics, data, noise, keys, &only)
    };
    let (rss0, ..) = fit_with(&keys, None)?;
    for e in estimates
        .iter()
        .filter(|e| e.kind == Some(EffectKind::Coulomb))
    {
        let swapped: Vec<(EffectKind, String)> = keys
            .iter()
            .map(|k| {
                if k.0 == EffectKind::Coulomb && k.1 == e.target {
                    (EffectKind::CoulombPresliding, e.target.clone())
                } else {
                    k.clone()
                }
            })
            .collect();
        // (rss, δ, the refit there) of the best plausible δ
        let mut best: Option<(f64, f64, Vec<Estimated>)> = None;
        for d in regressors::presliding_grid() {
            if let Some(f) = fit_with(&swapped, Some((&e.target, d)))
                && best.as_ref().is_none_or(|b| f.0 < b.0)
            {
                let refit = linear_estimates(data, &f);
                if all_plausible(machine, &strokes, &refit) {
                    best = Some((f.0, d, refit));
                }
            }
        }
        let Some((rss, d, refit)) = best else {
            continue;
        };
        if rss >= PRESLIDING_GAIN * rss0 {
            continue;
        }
        let mut out: Vec<Estimated> = estimates
            .iter()
            .filter(|x| !(x.kind == Some(EffectKind::Coulomb) && x.target == e.target))
            .cloned()
            .collect();
        out = with_refit(&out, &refit);
        out.extend(
            refit
                .into_iter()
                .filter(|x| x.kind == Some(EffectKind::CoulombPresliding)),
        );
        let note = format!(
            "{}'s Coulomb friction switches over {:.3} m or rad of travel after each reversal \
             (presliding), not with the sign of its speed: weighted residual {:.3} of the plain \
             level's",
            e.target,
            d,
            rss / rss0
        );
        return Some((out, note));
    }
    None
}

/// A Coulomb level is replaced by one with presliding when that leaves
/// less than this share of the weighted residual.
const PRESLIDING_GAIN: f64 = 0.7;

/// With one Stribeck effect among `estimates`: its velocity chosen from a
/// grid about 1.2x apart (0.005-0.4 m/s or rad/s), all linear effects
/// refitted for each, the least residual wins. The new estimates (the
/// Stribeck one with that velocity as its setting) and a note; `None` when
/// there is no Stribeck effect or the selection's velocity stays best.
fn refine_stribeck(
    machine: &Machine,
    data: &Dataset,
    noise: &[f64],
    estimates: &[Estimated],
) -> Option<(Vec<Estimated>, String)> {
    let st = estimates
        .iter()
        .filter(|e| e.kind == Some(EffectKind::Stribeck))
        .collect::<Vec<_>>();
    let [st] = st.as_slice() else { return None };
    let current = st.setting.as_ref().map(|s| s.1)?;
    let (base, keys) = linear_part(machine, estimates);
    let dynamics = Dynamics::new(base);
    let fit = |vs: f64| {
        let mut only = refit_options(&CatalogOptions::default(), &keys, estimates);
        only.stribeck_at.retain(|x| x.0 != st.target);
        only.stribeck_at.push((st.target.clone(), vs));
        linear_fit(&dynamics, data, noise, &keys, &only)
    };
    let (rss0, ..) = fit(current)?;
    let strokes = strokes(data);
    let mut best: Option<(f64, f64)> = None;
    let mut vs = 0.005;
    while vs <= 0.4 {
        if let Some(f) = fit(vs)
            && best.is_none_or(|b| f.0 < b.0)
            && all_plausible(machine, &strokes, &linear_estimates(data, &f))
        {
            best = Some((f.0, vs));
        }
        vs *= 1.2;
    }
    let (rss, vs) = best?;
    if rss >= rss0 * (1.0 - 1e-3) {
        return None;
    }
    let out = with_refit(estimates, &linear_estimates(data, &fit(vs)?));
    let note = format!(
        "Stribeck velocity of {} estimated with the friction: {vs:.3} (the selection's grid \
         gave {current}; weighted residual {:.4} of it)",
        st.target,
        rss / rss0
    );
    Some((out, note))
}

/// The report when positions are missing: the nominal residuals as they
/// are, no effect, and a verdict that says why and what to do.
fn not_diagnosed(
    machine: &Machine,
    nominal: &Dynamics,
    data: &Dataset,
    noise: &[f64],
    notes: Vec<String>,
    unmeasured: &[String],
) -> Report {
    let before = smoothed(data, residuals(nominal, data));
    let rows = usable_rows(nominal, data);
    let inner = data.interior();
    let coordinates = data
        .channels
        .iter()
        .enumerate()
        .map(|(c, ch)| {
            let r = &before[inner.clone()];
            let rms = (r.iter().map(|v| v[c] * v[c]).sum::<f64>() / r.len().max(1) as f64).sqrt();
            CoordinateSummary {
                name: ch.name.clone(),
                rms_before: rms,
                rms_after: rms,
                noise_floor: noise[c],
                used: rows.contains(&c),
            }
        })
        .collect();
    let list = unmeasured.join(", ");
    Report {
        model: machine.name.clone(),
        data: data.source.clone(),
        coordinates,
        effects: Vec::new(),
        unexplained: Vec::new(),
        rejected: Vec::new(),
        verdict: format!(
            "not diagnosed: the recording has no positions for {list}; the inverse dynamics of \
             every coordinate depends on them, so no effect can be fitted. Record them, lock them \
             in a variant of the model if they do not move (`--variant`), or compare by \
             simulation (`sylva validate`)"
        ),
        loader_notes: data.notes.len(),
        notes,
        model_file: None,
        variant: None,
        model_fingerprint: None,
    }
}

/// Runs the diagnosis. `machine` is the nominal model (variant applied),
/// `data` a recording loaded for it. Unless `opts.filter` is `None`, the data
/// is consistently filtered first; the noise floor per coordinate is then
/// estimated from it ([`noise_floor`]).
pub fn diagnose(machine: &Machine, data: &Dataset, opts: &DiagnoseOptions) -> Report {
    let mut dropped = Vec::new();
    let first = diagnose_with(
        machine,
        data,
        opts,
        &CatalogOptions::default(),
        &mut dropped,
    );
    // An effect the selection took for much of the residual whose final fit
    // then establishes nothing (a payload's ten inertial columns fit an
    // inertia no point mass has) leaves that residual unexplained, though
    // another candidate would have taken it, and the estimates it was
    // fitted with carry its share: the selection is run once more without
    // it (a payload on no link: the next link's would fit the same
    // inertia), and that fit kept unless its residual is clearly larger.
    let retry: Vec<(EffectKind, String)> = dropped
        .iter()
        .filter(|d| d.2 >= RETRY_SHARE)
        .map(|d| match d.0 {
            EffectKind::Payload => (d.0, "*".to_string()),
            _ => (d.0, d.1.clone()),
        })
        .collect();
    if retry.is_empty() {
        return first;
    }
    let copts = CatalogOptions {
        exclude: retry.clone(),
        ..CatalogOptions::default()
    };
    let mut second = diagnose_with(machine, data, opts, &copts, &mut Vec::new());
    let score = |r: &Report| -> f64 {
        r.coordinates
            .iter()
            .filter(|c| c.used && c.noise_floor > 0.0)
            .map(|c| (c.rms_after / c.noise_floor).powi(2))
            .sum()
    };
    if score(&second) > 1.05 * score(&first) {
        return first;
    }
    let names: Vec<String> = retry
        .iter()
        .map(|(k, t)| match t.as_str() {
            "*" => format!("any {}", k.as_str()),
            _ => format!("{} at {t}", k.as_str()),
        })
        .collect();
    second.notes.push(format!(
        "selection run again without {}: taken for much of the residual, its final fit \
         established nothing",
        names.join(", ")
    ));
    second
}

/// The least selection share of a dropped effect for which the selection is
/// run again without it.
const RETRY_SHARE: f64 = 0.1;

/// [`diagnose`] with the catalog's options; `dropped` receives every effect
/// taken in the selection and dropped at the end as not established, with
/// the share it had.
fn diagnose_with(
    machine: &Machine,
    data: &Dataset,
    opts: &DiagnoseOptions,
    copts: &CatalogOptions,
    dropped: &mut Vec<(EffectKind, String, f64)>,
) -> Report {
    let copts = copts.clone();
    let nominal = Dynamics::new(machine.clone());
    let prepared = prepare(machine, data, opts.filter.as_ref());
    let raw_data = data;
    let data = &prepared;
    let noise_v = floor_of(machine, raw_data, data);
    let noise = noise_v.as_slice();
    let n = nominal.dof();
    let mut notes = data.notes.clone();
    // Without a coordinate's positions the inverse dynamics of every other
    // one is wrong too (it moves them through M and V): nothing can be
    // fitted honestly, and a fit would make up effects.
    let unmeasured: Vec<String> = data
        .channels
        .iter()
        .filter(|c| !c.measured)
        .map(|c| c.name.clone())
        .collect();
    if !unmeasured.is_empty() {
        return not_diagnosed(machine, &nominal, data, noise, notes, &unmeasured);
    }
    let prob = build(&nominal, data, noise, &copts);
    let prob_rows = prob.layout.rows.len();
    let resid_nominal = prob.resid_raw.clone();
    let used_rows = prob.layout.rows.clone();
    if prob.layout.rows.len() < n {
        let missing: Vec<String> = (0..n)
            .filter(|c| !prob.layout.rows.contains(c))
            .map(|c| data.channels[c].name.clone())
            .collect();
        notes.push(format!(
            "no inverse-dynamics residual for {} (no torque column or position not measured)",
            missing.join(", ")
        ));
    }
    let (mut carried, mut rejected) = rounds(machine, data, noise, opts, &copts, Some(prob));
    // The selection is weighted by the nominal model's floor, whose
    // filtering-bias part lacks the missing effect's (a heavy payload on a
    // spinning Hooke joint): when the floor of the model with the effects
    // found is clearly higher, the selection is run again weighted by it,
    // so that it stops where that model would.
    let mut noise_v = noise_v;
    // (estimates, floor of the model with them): reused below when the
    // estimates are still these
    let mut floor_cache: Option<(Vec<Vec<f64>>, Vec<f64>)> = None;
    if opts.reweight && !carried.is_empty() {
        // in the final order (ranked), so that the cache matches
        carried.sort_by(|a, b| b.1.total_cmp(&a.1));
        let mut m = machine.clone();
        for (e, _) in &carried {
            apply_to_machine(&mut m, e);
        }
        let list: Vec<Estimated> = carried.iter().map(|x| x.0.clone()).collect();
        let (d, r) = (
            undo_recording_effects(machine, data, &list),
            undo_recording_effects(machine, raw_data, &list),
        );
        let fitted_floor = floor_of(
            &m,
            r.as_ref().unwrap_or(raw_data),
            d.as_ref().unwrap_or(data),
        );
        if fitted_floor.iter().zip(&noise_v).any(|(a, b)| *a > 1.2 * b) {
            let w: Vec<f64> = fitted_floor
                .iter()
                .zip(&noise_v)
                .map(|(a, b)| a.max(*b))
                .collect();
            notes.push(format!(
                "selection re-run weighted by the noise floor of the model with the effects found \
                 (up to {:.2}× the nominal model's)",
                fitted_floor
                    .iter()
                    .zip(&noise_v)
                    .map(|(a, b)| a / b.max(1e-300))
                    .fold(0.0, f64::max)
            ));
            (carried, rejected) = rounds(machine, data, &w, opts, &copts, None);
            noise_v = w;
        } else {
            floor_cache = Some((
                list.iter().map(|e| e.values.clone()).collect(),
                fitted_floor,
            ));
        }
    }
    let noise = noise_v.as_slice();
    // ranked by the share they explain
    carried.sort_by(|a, b| b.1.total_cmp(&a.1));
    let gains: Vec<f64> = carried.iter().map(|x| x.1).collect();
    let mut estimates: Vec<Estimated> = carried.into_iter().map(|x| x.0).collect();
    // a Coulomb friction at a joint that had none: its smoothing is
    // estimated too (another engine's friction may switch like a hard sign)
    let with_eps;
    let machine: &Machine = match refine_smoothing(machine, data, noise, &estimates, &copts) {
        Some((m, e, note)) => {
            estimates = e;
            notes.push(note);
            with_eps = m;
            &with_eps
        }
        None => machine,
    };
    // a Stribeck bump: its velocity from a fine grid, every linear effect
    // refitted for each (the selection's pick, by correlation with the whole
    // residual, is a rough one)
    if let Some((e, note)) = refine_stribeck(machine, data, noise, &estimates) {
        estimates = e;
        notes.push(note);
    }
    // a Coulomb level whose switch lags its reversals by a travel
    while let Some((e, note)) = refine_presliding(machine, data, noise, &estimates) {
        estimates = e;
        notes.push(note);
    }
    // (those refits leave a settling effect's T·∂/∂T share: into its T)
    fold_time_constants(&mut estimates, data);
    let nominal = Dynamics::new(machine.clone());
    let keys: Vec<(EffectKind, String)> = estimates
        .iter()
        .filter_map(|e| e.kind.map(|k| (k, e.target.clone())))
        .collect();
    let rows = prob_rows;
    // systematic part of the intervals: the same fit on the data filtered
    // differently. What changes is the filtering error of nonlinear terms
    // and of noise products and what the band weights, model error that
    // the statistical interval does not see.
    if let (Some(f), Some(total), Some(s0)) =
        (opts.filter.as_ref(), data.total_sigma(), state_sigma(data))
        && !estimates.is_empty()
    {
        // a 1.5× wider state kernel (filtering error of nonlinear terms) and
        // a 0.7× narrower band (what the band weights differently)
        for (state, band) in [(1.5 * s0, total), (s0, (0.7 * total).max(1.5 * s0))] {
            let mut f2 = f.clone();
            f2.state_sigma = Some(state);
            f2.total_sigma = Some(band);
            let data2 = prepare(machine, raw_data, Some(&f2));
            let noise2 = floor_of(machine, raw_data, &data2);
            let only = refit_options(&copts, &keys, &estimates);
            let p2 = build(&nominal, &data2, &noise2, &only);
            let (c2, g2) = flat_cols(&p2.cands);
            if let Some(sel2) = matching(&p2.cands, &keys) {
                let b2 = bandwidth_of(&data2, &p2.layout);
                let e2 = estimate(&p2, &g2, &sel2, &c2, rows, b2);
                let e2 = refine(machine, &data2, &noise2, &keys, e2, opts, b2);
                for (e, o) in estimates.iter_mut().zip(&e2) {
                    add_systematic(e, o);
                }
            }
        }
    }
    // residual after all effects, recomputed on the updated model
    let fit_with = |list: &[Estimated]| {
        let mut m = machine.clone();
        for e in list {
            apply_to_machine(&mut m, e);
        }
        m
    };
    let fitted = fit_with(&estimates);
    let inner = data.interior();
    // samples whose smoothed residual reaches into a masked stretch
    let reach = 4.0 * (data.residual_sigma + state_sigma(data).unwrap_or(0.0));
    let masked = |c: usize, k: usize| {
        data.t
            .get(k)
            .is_some_and(|&t| data.clipped_near(c, t, reach))
    };
    let rms = |r: &[Vec<f64>], c: usize| {
        let (sum, count) = r
            .iter()
            .enumerate()
            .skip(inner.start)
            .take(inner.len())
            .filter(|&(k, _)| !masked(c, k))
            .fold((0.0, 0usize), |(s, n), (_, v)| (s + v[c] * v[c], n + 1));
        (sum / count.max(1) as f64).sqrt()
    };
    // per-coordinate RMS of the residual with `list` (the data corrected
    // for its recording effects, the model for the others)
    let rms_with = |list: &[Estimated]| -> Vec<f64> {
        let d = undo_recording_effects(machine, data, list);
        let d = d.as_ref().unwrap_or(data);
        let r = smoothed(d, residuals(&Dynamics::new(fit_with(list)), d));
        (0..n).map(|c| rms(&r, c)).collect()
    };
    // A timing error of the torque channels is fitted to first order (−T·τ̇,
    // exact for a first-order sensor lag, first order of a delay); the
    // correction that leaves a clearly smaller residual names it (by 10 %:
    // the two differ only at second order, T²τ̈/2, and a true 9 ms delay
    // left 1 % less with the lag's smoothed correction)
    // (each delay on its own: every channel's, and single channels')
    let delays: Vec<usize> = (0..estimates.len())
        .filter(|&i| {
            estimates[i].kind == Some(EffectKind::TauDelay) && estimates[i].values[0] > 0.0
        })
        .collect();
    for i in delays {
        let energy = |list: &[Estimated]| -> f64 {
            let r = rms_with(list);
            used_rows
                .iter()
                .map(|&c| (r[c] / noise[c].max(1e-300)).powi(2))
                .sum()
        };
        let which = if estimates[i].target == "tau" {
            "the torque channels'".to_string()
        } else {
            format!("`tau.{}`'s", estimates[i].target)
        };
        let flag = if estimates[i].target == "tau" {
            String::new()
        } else {
            format!("{}=", estimates[i].target)
        };
        let mut as_lag = estimates.clone();
        as_lag[i].kind = Some(EffectKind::TauLag);
        let (e_delay, e_lag) = (energy(&estimates), energy(&as_lag));
        if e_lag < 0.9 * e_delay {
            notes.push(format!(
                "{which} timing error of {:.2} ms fits a first-order lag better than \
                 a delay (weighted residual energy {:.3} against {:.3})",
                estimates[i].values[0] * 1e3,
                e_lag,
                e_delay
            ));
            estimates = as_lag;
            floor_cache = None;
        } else if e_delay > 0.9 * e_lag {
            notes.push(format!(
                "{which} timing error of {:.2} ms fits a delay and a first-order lag \
                 (sensor filter) about equally (weighted residual energy {:.3} against {:.3}): \
                 the data cannot tell them apart; `--tau-lag {flag}{}` is the other reading",
                estimates[i].values[0] * 1e3,
                e_delay,
                e_lag,
                (estimates[i].values[0] * 1e5).round() / 1e5,
            ));
        }
    }
    if estimates
        .iter()
        .any(|e| e.kind == Some(EffectKind::TyreLiftoff))
    {
        // how often each tyre is off the ground, with the effects found
        let with = with_model_effects(machine, &estimates);
        let (q, qd, _) = trajectory(data);
        if let Some(f) = regressors::tyre_forces(&Dynamics::new(with), &q, &qd) {
            let n = f.len().max(1) as f64;
            let off: Vec<String> = machine
                .tyres
                .iter()
                .enumerate()
                .map(|(i, t)| {
                    let share = f.iter().filter(|x| x[i] < 0.0).count() as f64 / n;
                    format!("{} {:.1} %", t.name, 100.0 * share)
                })
                .collect();
            notes.push(format!(
                "the tyres can only push: where a linear tyre would pull, it has left the \
                 ground (share of the samples off the ground: {}); the generated model's tyres \
                 are linear and pull the machine down there",
                off.join(", ")
            ));
        }
    }
    for e in estimates
        .iter()
        .filter(|e| e.kind == Some(EffectKind::AngleDrift))
    {
        let Some((_, tc)) = &e.setting else { continue };
        let length = data.t.len().saturating_sub(1) as f64 * data.dt;
        notes.push(format!(
            "the zero of `q.{}` drifts from the record's start by {:.3e} (time constant {:.1} \
             s; {:.3e} at the record's end): a sensor warming up after power-on; record once \
             it has settled, or zero it warm",
            e.target,
            e.values[0],
            tc,
            e.values[0] * (1.0 - (-length / tc).exp())
        ));
    }
    for e in estimates
        .iter()
        .filter(|e| e.kind == Some(EffectKind::TyreSettling))
    {
        let Some((_, tc)) = &e.setting else { continue };
        notes.push(format!(
            "the ground under tyre {} settles during the record by {:.2} mm (time constant \
             {:.1} s, from the record's start; soft soil, or the tyre losing pressure): its force \
             falls by its stiffness times that; a record on firm ground gives the machine's own \
             base",
            e.target,
            e.values[0] * 1e3,
            tc
        ));
    }
    // a warm-up: the friction level at the record's start and end, and
    // where it settles (the model holds the record's mean)
    for e in estimates.iter().filter(|e| {
        matches!(
            e.kind,
            Some(EffectKind::ViscousWarmup | EffectKind::CoulombWarmup)
        )
    }) {
        let (Some((_, tc)), Some(j)) = (
            &e.setting,
            machine.joints.iter().find(|j| j.name == e.target),
        ) else {
            continue;
        };
        let viscous = e.kind == Some(EffectKind::ViscousWarmup);
        let (level_kind, nominal) = if viscous {
            (EffectKind::Viscous, j.effects.viscous)
        } else {
            (EffectKind::Coulomb, j.effects.coulomb)
        };
        let level = nominal
            + estimates
                .iter()
                .filter(|x| x.kind == Some(level_kind) && x.target == e.target)
                .map(|x| x.values[0])
                .sum::<f64>();
        let n = data.t.len();
        let mean = (0..n)
            .map(|k| (-(k as f64) * data.dt / tc).exp())
            .sum::<f64>()
            / n.max(1) as f64;
        let at = |t: f64| level + e.values[0] * ((-t / tc).exp() - mean);
        let length = n.saturating_sub(1) as f64 * data.dt;
        let (first, last) = (
            data.t.first().copied().unwrap_or(0.0),
            data.t.last().copied().unwrap_or(0.0),
        );
        notes.push(format!(
            "{}'s {} friction changes during the record (warming up, time constant {:.1} s): \
             {:.4} at its start (t = {:.1} s), {:.4} at its end (t = {:.1} s), settling at \
             {:.4}; the model's level is the record's mean, {:.4}",
            e.target,
            if viscous { "viscous" } else { "Coulomb" },
            tc,
            report::G(at(0.0)),
            first,
            report::G(at(length)),
            last,
            report::G(level - e.values[0] * mean),
            report::G(level)
        ));
    }
    // an offset at a joint that never rests is also a Coulomb level that
    // differs by direction: name the other reading
    for e in estimates
        .iter()
        .filter(|e| e.kind == Some(EffectKind::Offset))
    {
        let Some(c) = data.channels.iter().position(|ch| ch.name == e.target) else {
            continue;
        };
        if regressors::never_rests(&data.channels[c].qd) {
            notes.push(format!(
                "{} moves all the time: its offset of {:.4} is also friction whose Coulomb \
                 level differs by direction (`coulomb_asymmetry` = {:.4}, the level ± it one \
                 way and the other); the two differ only where the joint rests, so a \
                 recording with pauses tells them apart",
                e.target, e.values[0], e.values[0]
            ));
        }
    }
    // The floor's filtering-bias part depends on the model it is measured
    // with; the fitted model's is the better estimate of what a right model
    // leaves (a heavy payload makes the head's nonlinear terms larger). The
    // larger of the two is reported.
    let cached = floor_cache.and_then(|(values, floor)| {
        let now: Vec<Vec<f64>> = estimates.iter().map(|e| e.values.clone()).collect();
        (values == now).then_some(floor)
    });
    let mut noise_fit: Vec<f64> = if estimates.is_empty() {
        noise.to_vec()
    } else {
        cached
            .unwrap_or_else(|| {
                let (d, r) = (
                    undo_recording_effects(machine, data, &estimates),
                    undo_recording_effects(machine, raw_data, &estimates),
                );
                floor_of(
                    &fitted,
                    r.as_ref().unwrap_or(raw_data),
                    d.as_ref().unwrap_or(data),
                )
            })
            .iter()
            .zip(noise)
            .map(|(a, b)| a.max(*b))
            .collect()
    };
    // an effect that explains little and without which the residual is at
    // that floor everywhere is dropped (selection weighted by the nominal
    // floor can let a small one in to absorb the bias difference)
    let mut gains = gains;
    let mut k = 0;
    let kept = estimates.len();
    while k < estimates.len() {
        // (a large share at selection can fall to nothing in the final fit:
        // a viscous pair taken first for what a Coulomb level and an offset
        // taken after it explain better)
        let small = gains[k] < 0.02;
        if !small && !unresolved(&estimates[k]) {
            k += 1;
            continue;
        }
        let mut without = estimates.clone();
        without.remove(k);
        let r_without = rms_with(&without);
        // a small effect not established: its interval (with the
        // filtering's systematic part) includes no change for every
        // parameter, and the residual hardly needs it (nowhere 5 % higher
        // without it). (Not by its share alone: a 12 ms torque lag next to
        // a soft tyre explained 0.4 % and left 10x the floor when dropped.)
        if unresolved(&estimates[k]) {
            let r_all = rms_with(&estimates);
            if used_rows.iter().all(|&c| r_without[c] <= 1.05 * r_all[c]) {
                let e = estimates.remove(k);
                let g = gains.remove(k);
                hand_on_share(&estimates, &mut gains, &e.target, g);
                if let Some(kind) = e.kind {
                    dropped.push((kind, e.target.clone(), g));
                }
                rejected.push(Rejected {
                    kind: e.kind.map_or("effect", |k| k.as_str()).into(),
                    coordinate: e.target.clone(),
                    reason: "its 95 % interval includes no change once the filtering's \
                             systematic part is added, and the residual hardly changes \
                             without it: not established by this data"
                        .into(),
                });
                continue;
            }
        }
        if !small || estimates.len() == 1 {
            k += 1;
            continue;
        }
        let ok = used_rows
            .iter()
            .all(|&c| r_without[c] <= opts.unexplained_ratio * noise_fit[c]);
        if ok {
            let e = estimates.remove(k);
            let g = gains.remove(k);
            rejected.push(Rejected {
                kind: e.kind.map_or("effect", |k| k.as_str()).into(),
                coordinate: e.target.clone(),
                reason: format!(
                    "explains only {:.1} % and the residual is within {}× the noise floor without it",
                    100.0 * g,
                    opts.unexplained_ratio
                ),
            });
        } else {
            k += 1;
        }
    }
    // ranked again: a dropped effect's share went to others
    let mut ranked: Vec<(Estimated, f64)> = estimates.into_iter().zip(gains).collect();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
    let (estimates, gains): (Vec<Estimated>, Vec<f64>) = ranked.into_iter().unzip();
    let fitted = fit_with(&estimates);
    notes.extend(gain_slope_skips(data, &estimates));
    let (data_fit, raw_fit) = (
        undo_recording_effects(machine, data, &estimates),
        undo_recording_effects(machine, raw_data, &estimates),
    );
    let (data_fit, raw_fit) = (
        data_fit.as_ref().unwrap_or(data),
        raw_fit.as_ref().unwrap_or(raw_data),
    );
    // (the floor of the same model was measured above unless one was dropped)
    if !estimates.is_empty() && estimates.len() != kept {
        noise_fit = floor_of(&fitted, raw_fit, data_fit)
            .iter()
            .zip(noise)
            .map(|(a, b)| a.max(*b))
            .collect();
    }
    let noise = noise_fit.as_slice();
    let after = smoothed(data_fit, residuals(&Dynamics::new(fitted), data_fit));
    let before = smoothed(data, resid_nominal);
    let coordinates: Vec<CoordinateSummary> = (0..n)
        .map(|c| CoordinateSummary {
            name: data.channels[c].name.clone(),
            rms_before: rms(&before, c),
            rms_after: rms(&after, c),
            noise_floor: noise[c],
            used: used_rows.contains(&c),
        })
        .collect();
    // a Stribeck bump's TOML adds to the Coulomb level found with it
    let mut with_coulomb = machine.clone();
    for e in estimates
        .iter()
        .filter(|e| e.kind == Some(EffectKind::Coulomb))
    {
        apply_to_machine(&mut with_coulomb, e);
    }
    let effects: Vec<Effect> = estimates
        .iter()
        .zip(&gains)
        .map(|(e, &gain)| {
            let m = if e.kind == Some(EffectKind::Stribeck) {
                &with_coulomb
            } else {
                machine
            };
            report::effect(m, e, gain)
        })
        .collect();
    // the ends (truncated residual kernel) are not evidence of anything
    let after_inner: Vec<Vec<f64>> = after
        .iter()
        .enumerate()
        .map(|(k, v)| {
            if inner.contains(&k) {
                v.clone()
            } else {
                vec![0.0; v.len()]
            }
        })
        .collect();
    let unexplained = report::unexplained(
        &nominal,
        data,
        &after_inner,
        &before,
        &coordinates,
        opts.unexplained_ratio,
    );
    // the best few candidates never tried to the end are listed for context
    let verdict_of = match (effects.is_empty(), unexplained.is_empty()) {
        (true, true) => {
            "no missing effect found: the model explains the data to its noise floor".to_string()
        }
        (true, false) => format!(
            "no catalog effect explains the residual; unexplained on {}",
            unexplained
                .iter()
                .map(|u| u.coordinate.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ),
        (false, true) => format!(
            "{} effect(s) found; the residual falls to the noise floor",
            effects.len()
        ),
        (false, false) => format!(
            "{} effect(s) found; still unexplained on {}",
            effects.len(),
            unexplained
                .iter()
                .map(|u| u.coordinate.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    // a load picked up or dropped during the record
    let changed = estimates
        .iter()
        .find(|e| e.kind == Some(EffectKind::PayloadChange))
        .and_then(|e| {
            let shape = change::TakeUp::of(&e.shape);
            Some((e.setting.as_ref()?.1, e.take_up_s.unwrap_or(0.0), shape))
        });
    let verdict = match changed {
        Some((at, over, shape)) => format!(
            "the machine changed during the record (a load at t ≈ {at:.2} s{}: diagnose the \
             parts apart); {verdict_of}",
            if over > 0.0 {
                format!(", {} over {over:.2} s", shape.taken())
            } else {
                String::new()
            }
        ),
        None => verdict_of,
    };
    Report {
        model: machine.name.clone(),
        data: data.source.clone(),
        coordinates,
        effects,
        unexplained,
        rejected,
        verdict,
        notes,
        loader_notes: data.notes.len(),
        model_file: None,
        variant: None,
        model_fingerprint: None,
    }
}

/// Takes a reading error off an angle channel: `error(k, [q, q̇, q̈])` is
/// its (q, q̇, q̈) parts at sample k, from the channel's values there before
/// any is taken off; the rate parts only where the channel's rates are
/// derived from its positions (a measured rate column comes from its own
/// sensor).
fn take_off_reading(ch: &mut crate::data::Channel, error: impl Fn(usize, [f64; 3]) -> [f64; 3]) {
    let derived_qd = ch.qd_source != crate::data::DerivativeSource::Measured;
    let derived_qdd = ch.qdd_source != crate::data::DerivativeSource::Measured;
    for k in 0..ch.q.len() {
        let [d, d1, d2] = error(k, [ch.q[k], ch.qd[k], ch.qdd[k]]);
        ch.q[k] -= d;
        if derived_qd {
            ch.qd[k] -= d1;
        }
        if derived_qdd {
            ch.qdd[k] -= d2;
        }
    }
}

/// Takes a load picked up during the record (`e`, a `payload_change`) off
/// the measured torques of `data` from its time on, in the share it has
/// taken up.
fn take_off_load(machine: &Machine, data: &mut Dataset, e: &Estimated) {
    let from = e.setting.as_ref().map_or(0.0, |s| s.1);
    // (half a sample early: the catalog's step sample has t = from)
    let Some(first) = data.t.iter().position(|&t| t >= from - 0.5 * data.dt) else {
        return;
    };
    let nominal = Dynamics::new(machine.clone());
    let mut loaded = machine.clone();
    apply_to_machine(
        &mut loaded,
        &Estimated {
            kind: Some(EffectKind::Payload),
            ..e.clone()
        },
    );
    let loaded = Dynamics::new(loaded);
    // the preload of the loaded model is shifted to hold the load at home;
    // the real machine's tyres are the same, so the shift is taken out
    let shift: Vec<f64> = loaded
        .preload()
        .iter()
        .zip(nominal.preload())
        .map(|(a, b)| a - b)
        .collect();
    let (q, qd, qdd) = trajectory(data);
    let n = data.t.len();
    for (c, ch) in data.channels.iter_mut().enumerate() {
        // a passive coordinate's force is zero: the load's is taken off it
        // as off a measured one (an actuated one without a column stays so)
        let passive = !matches!(machine.joints[nominal.free()[c]].role, Role::Actuated);
        if ch.tau.is_none() && passive {
            ch.tau = Some(vec![0.0; n]);
        }
    }
    // the share taken up so far (from the catalog's start sample on)
    let (over, shape) = (e.take_up_s.unwrap_or(0.0), change::TakeUp::of(&e.shape));
    let start = data.t[first];
    for k in first..n {
        let h = change::taken_up_as(data.t[k] - start, over, shape);
        let t1 = loaded.inverse_dynamics(&q[k], &qd[k], &qdd[k]);
        let t0 = nominal.inverse_dynamics(&q[k], &qd[k], &qdd[k]);
        for (c, ch) in data.channels.iter_mut().enumerate() {
            if let Some(t) = &mut ch.tau {
                t[k] -= h * (t1[c] - t0[c] - shift[c]);
            }
        }
    }
}

/// A note for each channel where an estimated stroke-dependent gain
/// (gain + slope·q) is not positive on some samples: those samples keep
/// their recorded torque when the effect is undone.
fn gain_slope_skips(data: &Dataset, list: &[Estimated]) -> Vec<String> {
    let sum = |kind: EffectKind, name: &str| -> f64 {
        list.iter()
            .filter(|e| e.kind == Some(kind) && e.target == name)
            .map(|e| e.values[0])
            .sum()
    };
    data.channels
        .iter()
        .filter_map(|ch| {
            let slope = sum(EffectKind::TauGainSlope, &ch.name);
            if slope == 0.0 || ch.tau.is_none() {
                return None;
            }
            let gain = 1.0 + sum(EffectKind::TauGain, &ch.name);
            let bad = ch.q.iter().filter(|&&q| gain + slope * q <= 0.0).count();
            (bad > 0).then(|| {
                format!(
                    "the torque gain of {} estimated as {gain:.4} + {slope:.4}·q is not positive on {bad} of {} samples; those keep their recorded torque in the corrected residual",
                    ch.name,
                    ch.q.len()
                )
            })
        })
        .collect()
}

/// `data` with the torque-channel effects among `list` undone (what loading
/// with `--tau-gain` / `--tau-delay` gives), and a load picked up during
/// the record taken off the torques from its time on (its generalized
/// force in `machine`, without the preload it would shift: the machine
/// sags under it); `None` when there are none.
pub fn undo_recording_effects(
    machine: &Machine,
    data: &Dataset,
    list: &[Estimated],
) -> Option<Dataset> {
    let sensor: Vec<&Estimated> = list
        .iter()
        .filter(|e| e.kind.is_some_and(EffectKind::is_sensor))
        .collect();
    if sensor.is_empty() {
        return None;
    }
    // the sum of the effects of `kind` (at channel `name`, if given)
    let of_kind = |kind: EffectKind, name: Option<&str>| -> f64 {
        sensor
            .iter()
            .filter(|e| e.kind == Some(kind) && name.is_none_or(|n| e.target == n))
            .map(|e| e.values[0])
            .sum()
    };
    // a channel's timing: the shared one and its own
    let timing =
        |kind: EffectKind, name: &str| of_kind(kind, Some("tau")) + of_kind(kind, Some(name));
    let mut out = data.clone();
    // the clock first, as the loader does (`--time-scale`): every other
    // correction is in the machine's seconds
    let clock = 1.0 + of_kind(EffectKind::TimeScale, None);
    if clock != 1.0 {
        // every span in samples stays, each second is 1/clock of a stamped
        // one; derived rates are the machine's times the clock's factor
        // (measured rate columns already are the machine's)
        out.t.iter_mut().for_each(|t| *t /= clock);
        out.dt /= clock;
        out.residual_sigma /= clock;
        for c in &mut out.clipped {
            (c.1, c.2) = (c.1 / clock, c.2 / clock);
        }
        for ch in &mut out.channels {
            use crate::data::DerivativeSource;
            if !matches!(ch.qd_source, DerivativeSource::Measured) {
                ch.qd.iter_mut().for_each(|v| *v *= clock);
                ch.qd_noise *= clock;
                ch.qd_bias *= clock;
            }
            if !matches!(ch.qdd_source, DerivativeSource::Measured) {
                ch.qdd.iter_mut().for_each(|v| *v *= clock * clock);
                ch.qdd_noise *= clock * clock;
                ch.qdd_bias *= clock * clock;
            }
            for s in [&mut ch.qd_source, &mut ch.qdd_source] {
                if let DerivativeSource::Gaussian { sigma } = s {
                    *sigma /= clock;
                }
            }
        }
    }
    let dt = out.dt;
    for e in sensor
        .iter()
        .filter(|e| e.kind == Some(EffectKind::PayloadChange))
    {
        take_off_load(machine, &mut out, e);
    }
    // cross-talk first, from the other channel as recorded (what loading
    // with --tau-crosstalk does)
    for e in sensor
        .iter()
        .filter(|e| e.kind == Some(EffectKind::TauCrosstalk))
    {
        let Some((to, from)) = regressors::crosstalk_channels(&e.target) else {
            continue;
        };
        let source = data.channels.iter().find(|c| c.name == from);
        let target = out.channels.iter_mut().find(|c| c.name == to);
        if let (Some(Some(src)), Some(Some(t))) = (
            source.map(|c| c.tau.as_ref()),
            target.map(|c| c.tau.as_mut()),
        ) {
            crate::data::correct::uncrosstalk(t, src, e.values[0]);
        }
    }
    // the model with the effects found, built once for the corrections
    // that need it (bearing friction, bending, a sling, lift-off)
    let fitted = std::cell::OnceCell::new();
    let fitted = || fitted.get_or_init(|| Dynamics::new(with_model_effects(machine, list)));
    // bearing friction growing with the load: its force taken off (the
    // model with the effects found carries the load)
    let bearings: Vec<&&Estimated> = sensor
        .iter()
        .filter(|e| e.kind == Some(EffectKind::BearingFriction))
        .collect();
    if !bearings.is_empty() {
        let dynamics = fitted();
        let carried = with_trajectory(&out, dt, |traj| regressors::carried_forces(dynamics, traj));
        for e in bearings {
            let Some(c) = out.channels.iter().position(|ch| ch.name == e.target) else {
                continue;
            };
            let eps =
                regressors::friction_smoothing(&dynamics.machine().joints[dynamics.free()[c]]);
            take_off_channel(&mut out, c, |ch, k| {
                e.values[0] * carried[c][k] * (ch.qd[k] / eps).tanh()
            });
        }
    }
    // slide-pad friction growing with what the pads carry: its force
    // taken off (the model with the effects found carries the load)
    let pads: Vec<&&Estimated> = sensor
        .iter()
        .filter(|e| e.kind == Some(EffectKind::PadFriction))
        .collect();
    if !pads.is_empty() {
        let dynamics = fitted();
        let wrenches = with_trajectory(&out, dt, |traj| {
            regressors::carried_wrenches(dynamics, traj)
        });
        for e in pads {
            let Some(c) = out.channels.iter().position(|ch| ch.name == e.target) else {
                continue;
            };
            let (Some(Some(w)), Some((_, l0))) = (wrenches.get(c), &e.setting) else {
                continue;
            };
            let eps =
                regressors::friction_smoothing(&dynamics.machine().joints[dynamics.free()[c]]);
            take_off_channel(&mut out, c, |ch, k| {
                let load = regressors::pad_load(&w[k], l0 - ch.q[k]);
                if load.is_finite() {
                    e.values[0] * load * (ch.qd[k] / eps).tanh()
                } else {
                    0.0
                }
            });
        }
    }
    // friction with presliding: its level times the Dahl state taken off
    for e in sensor
        .iter()
        .filter(|e| e.kind == Some(EffectKind::CoulombPresliding))
    {
        let (Some(c), Some((_, d))) = (
            out.channels.iter().position(|ch| ch.name == e.target),
            &e.setting,
        ) else {
            continue;
        };
        let z = regressors::presliding_state(&out.channels[c].q, *d);
        take_off_channel(&mut out, c, |_, k| e.values[0] * z[k]);
    }
    // an end cushion's orifice force taken off the drive's
    for e in sensor.iter().filter(|e| {
        matches!(
            e.kind,
            Some(EffectKind::CushionUpper | EffectKind::CushionLower)
        )
    }) {
        let (Some((start, width)), Some(ch)) = (
            cushion::from_named(&e.shape),
            out.channels.iter_mut().find(|c| c.name == e.target),
        ) else {
            continue;
        };
        let upper = e.kind == Some(EffectKind::CushionUpper);
        let eps = cushion::smoothing(ch.qd.iter().copied());
        let (q, qd) = (ch.q.clone(), ch.qd.clone());
        if let Some(t) = &mut ch.tau {
            for (k, t) in t.iter_mut().enumerate() {
                *t -= e.values[0] * cushion::shape(upper, start, width, eps, q[k], qd[k]);
            }
        }
    }
    // a link's bending: its quasi-static share taken off (the model with
    // the effects found carries the loads)
    let flexes: Vec<&&Estimated> = sensor
        .iter()
        .filter(|e| e.kind == Some(EffectKind::LinkFlex))
        .collect();
    if !flexes.is_empty() {
        let dynamics = fitted();
        let free = dynamics.free().to_vec();
        for e in flexes {
            let (Some((_, along)), Some(index)) = (
                e.setting.as_ref(),
                dynamics
                    .machine()
                    .joints
                    .iter()
                    .position(|j| j.name == e.target),
            ) else {
                continue;
            };
            let c = free.iter().position(|&i| i == index);
            let measured = c.and_then(|c| out.channels[c].tau.clone());
            let Some(per) = with_trajectory(&out, dt, |traj| {
                flex::column(dynamics, traj, index, *along, measured.as_deref())
            }) else {
                continue;
            };
            take_off(&mut out, dynamics, e.values[0], &per);
        }
    }
    // a load swinging on a sling: its pull beyond the rigid load's taken
    // off (the model with the effects found moves the hanging point)
    let slings: Vec<&&Estimated> = sensor
        .iter()
        .filter(|e| e.kind == Some(EffectKind::HangingLoad))
        .collect();
    if !slings.is_empty() {
        let dynamics = fitted();
        for e in slings {
            let (Some(s), Some(b)) = (
                sling::Sling::from_named(&e.shape),
                dynamics
                    .machine()
                    .joints
                    .iter()
                    .position(|j| j.name == e.target),
            ) else {
                continue;
            };
            let motion =
                with_trajectory(&out, dt, |traj| sling::link_motions(dynamics, traj, &[b]));
            let pull = motion[0].column(&s, dt);
            take_off(&mut out, dynamics, e.values[0], &pull);
        }
    }
    // tyres that can only push: what the linear ones pulled, taken off
    for e in sensor
        .iter()
        .filter(|e| e.kind == Some(EffectKind::TyreLiftoff))
    {
        // (the model with the effects found: a base offset moves the shares)
        let dynamics = fitted();
        let (q, qd, _) = trajectory(&out);
        let Some(pull) = regressors::liftoff_force(dynamics, &q, &qd) else {
            continue;
        };
        take_off(&mut out, dynamics, e.values[0], &pull);
    }
    // the ground under a tyre settling: its force's change taken off the
    // base coordinates' (zero) generalized forces
    for e in sensor
        .iter()
        .filter(|e| e.kind == Some(EffectKind::TyreSettling))
    {
        let (Some((_, tc)), Some(tyre)) = (
            &e.setting,
            machine.tyres.iter().find(|t| t.name == e.target),
        ) else {
            continue;
        };
        let n = out.t.len();
        let [w, dw] = regressors::settling_shape(n, dt, *tc);
        let shift = e.values.get(1).copied().unwrap_or(0.0);
        for (name, l) in tyre.lever() {
            let Some(ch) = out.channels.iter_mut().find(|c| c.name == name) else {
                continue;
            };
            let t = ch.tau.get_or_insert_with(|| vec![0.0; n]);
            for (k, t) in t.iter_mut().enumerate() {
                *t -= tyre.stiffness * l * (e.values[0] * w[k] + shift * dw[k]);
            }
        }
    }
    // friction warming up: its change about the mean level off the torque
    for e in sensor.iter().filter(|e| {
        matches!(
            e.kind,
            Some(EffectKind::ViscousWarmup | EffectKind::CoulombWarmup)
        )
    }) {
        let Some((_, tc)) = e.setting else { continue };
        // the smoothing the joint's Coulomb level was fitted with, else the model's
        let fitted = list.iter().find_map(|x| match &x.setting {
            Some((k, v)) if x.target == e.target && k == "coulomb_smoothing" => Some(*v),
            _ => None,
        });
        let eps = fitted.unwrap_or_else(|| {
            machine
                .joints
                .iter()
                .find(|j| j.name == e.target)
                .map_or(0.01, regressors::friction_smoothing)
        });
        let Some(ch) = out.channels.iter_mut().find(|c| c.name == e.target) else {
            continue;
        };
        let [w, dw] = regressors::warmup_shape(ch.qd.len(), dt, tc);
        let viscous = e.kind == Some(EffectKind::ViscousWarmup);
        let shift = e.values.get(1).copied().unwrap_or(0.0);
        if let Some(t) = &mut ch.tau {
            for (k, (t, qd)) in t.iter_mut().zip(&ch.qd).enumerate() {
                let base = if viscous { *qd } else { (qd / eps).tanh() };
                *t -= (e.values[0] * w[k] + shift * dw[k]) * base;
            }
        }
    }
    for ch in &mut out.channels {
        let at = |kind| of_kind(kind, Some(&ch.name));
        let gain = 1.0 + at(EffectKind::TauGain);
        let slope = at(EffectKind::TauGainSlope);
        let drift = at(EffectKind::TauDrift);
        let compliance = at(EffectKind::DriveCompliance);
        let angle_gain = 1.0 + at(EffectKind::AngleGain);
        let angle_delay = at(EffectKind::AngleDelay);
        let delay = timing(EffectKind::TauDelay, &ch.name);
        if let Some(t) = &mut ch.tau {
            if drift != 0.0 {
                crate::data::correct::undrift(t, dt, drift);
            }
            if slope != 0.0 {
                // (gain + slope·q)·τ: the part along the stroke here, the
                // constant gain with the delay below
                for (v, q) in t.iter_mut().zip(&ch.q) {
                    let g = gain + slope * q;
                    if g > 0.0 {
                        *v *= gain / g;
                    }
                }
            }
            *t = crate::data::correct::undo(t, dt, gain, delay);
            // the shared lag, then the channel's own, as the loader does
            for lag in [
                of_kind(EffectKind::TauLag, Some("tau")),
                of_kind(EffectKind::TauLag, Some(&ch.name)),
            ] {
                if lag != 0.0 {
                    *t = crate::data::correct::unlag(t, dt, lag);
                }
            }
            // the converter's saturation, then the transducer's hysteresis,
            // each on the force it read
            if let Some(e) = sensor
                .iter()
                .find(|e| e.kind == Some(EffectKind::TauSaturation) && e.target == ch.name)
                && let Some((_, knee)) = e.setting
            {
                for v in t.iter_mut() {
                    *v = regressors::unsaturated(*v, e.values[0], knee);
                }
            }
            if let Some(e) = sensor
                .iter()
                .find(|e| e.kind == Some(EffectKind::TauHysteresis) && e.target == ch.name)
                && let Some((_, w)) = e.setting
            {
                let shape = regressors::hysteresis_shape(t, w);
                for (v, s) in t.iter_mut().zip(shape) {
                    *v -= e.values[0] * s;
                }
            }
        }
        if angle_delay != 0.0 {
            for x in [&mut ch.q, &mut ch.qd, &mut ch.qdd] {
                *x = crate::data::correct::advance(x, dt, angle_delay);
            }
        }
        if angle_gain != 1.0 {
            for x in [&mut ch.q, &mut ch.qd, &mut ch.qdd] {
                x.iter_mut().for_each(|v| *v /= angle_gain);
            }
        }
        // the reading's zero drifting from the record's start
        if let Some(e) = sensor
            .iter()
            .find(|e| e.kind == Some(EffectKind::AngleDrift) && e.target == ch.name)
            && let Some((_, tc)) = e.setting
        {
            let n = ch.q.len();
            let [w, dw] = regressors::settling_shape(n, dt, tc);
            let shift = e.values.get(1).copied().unwrap_or(0.0);
            let drift: Vec<f64> = (0..n).map(|k| e.values[0] * w[k] + shift * dw[k]).collect();
            let (rate, accel) = crate::data::correct::rates(&drift, dt);
            take_off_reading(ch, |k, _| [drift[k], rate[k], accel[k]]);
        }
        // play in the sensor's linkage: the reading g·s behind, s the
        // shape of the fit, from the measured rate
        if let Some(e) = sensor
            .iter()
            .find(|e| e.kind == Some(EffectKind::AnglePlay) && e.target == ch.name)
            && let Some((_, eps)) = e.setting
        {
            let [s, ds, dds] = angle_ripple::play_shape(&ch.qd, eps, dt);
            let g = e.values[0];
            take_off_reading(ch, |k, _| [g * s[k], g * ds[k], g * dds[k]]);
        }
        // a reading error periodic in the reading: q − e, q̇ − e′q̇,
        // q̈ − e′q̈ − e″q̇² (first order in e)
        if let Some(e) = sensor
            .iter()
            .find(|e| e.kind == Some(EffectKind::AngleRipple) && e.target == ch.name)
            && let Some((_, period)) = e.setting
        {
            take_off_reading(ch, |_, [q, qd, qdd]| {
                let (d, d1, d2) = angle_ripple::reading_error(period, e.values[0], e.values[1], q);
                [d, d1 * qd, d1 * qdd + d2 * qd * qd]
            });
        }
        if let (Some(t), true) = (&ch.tau, compliance != 0.0) {
            // the link side: q, q̇, q̈ less compliance times τ and its rates
            let (rate, accel) = crate::data::correct::rates(t, dt);
            for (x, d) in [(&mut ch.q, t), (&mut ch.qd, &rate), (&mut ch.qdd, &accel)] {
                *x = crate::data::correct::link_side(x, d, compliance);
            }
        }
    }
    Some(out)
}

/// Outcome of one forward-stepwise pass.
struct Selection {
    selected: Vec<usize>,
    rejected: Vec<Rejected>,
    /// Drop of the cross-validated error per selected effect, as a share of
    /// the problem's total.
    gains: Vec<f64>,
}

/// Forward stepwise selection over the candidate groups of `prob`.
fn select(
    prob: &Problem,
    machine: &Machine,
    opts: &DiagnoseOptions,
    bandwidth: usize,
) -> Selection {
    let rows = prob.layout.rows.len();
    let (cols, groups) = flat_cols(&prob.cands);
    let g = grams(&cols, &prob.y, rows, opts.folds);
    let total0 = g.total();
    let mut selected: Vec<usize> = Vec::new();
    let mut banned: Vec<bool> = vec![false; prob.cands.len()];
    let mut rejected: Vec<Rejected> = Vec::new();
    let mut cv_cur = g.cv(&[]);
    let mut gains: Vec<f64> = Vec::new();
    let samples = prob.layout.out_samples().max(1);
    // A Stribeck bump at a joint without Coulomb friction is looked at only
    // once its Coulomb level is taken: a broad bump alone passes for a
    // Coulomb level and would take its place
    let waits_for_coulomb = |ci: usize, selected: &[usize]| {
        let c = &prob.cands[ci];
        c.kind == EffectKind::Stribeck
            && machine.joints.iter().any(|j| {
                j.name == c.target && j.effects.coulomb == 0.0 && j.effects.stribeck.is_none()
            })
            && !selected.iter().any(|&s| {
                prob.cands[s].kind == EffectKind::Coulomb && prob.cands[s].target == c.target
            })
    };
    // A back-driven excess of load friction is looked at only with its
    // joint's `coulomb_load` once that was rejected with a Coulomb level
    // (the asymmetry by power flow pulls the level negative). Beside a
    // `coulomb_load` taken, or before it, the excess fits what a sharper
    // friction's smoothing leaves at the reversals instead, and shifts μ.
    let waits_for_load = |ci: usize, selected: &[usize], banned: &[bool]| {
        let c = &prob.cands[ci];
        c.kind == EffectKind::CoulombLoadFlow
            && prob.cands.iter().enumerate().any(|(j, x)| {
                x.kind == EffectKind::CoulombLoad
                    && x.target == c.target
                    && (selected.contains(&j) || !banned[j])
            })
    };
    // the companion candidate (a Coulomb level for its slope, a viscous
    // coefficient for its asymmetry) of the same target, when none is taken
    let companion_of = |ci: usize, selected: &[usize]| -> Option<usize> {
        let c = &prob.cands[ci];
        let wants = companions(c.kind);
        if wants.is_empty()
            || selected
                .iter()
                .any(|&s| wants.contains(&prob.cands[s].kind) && prob.cands[s].target == c.target)
        {
            return None;
        }
        prob.cands
            .iter()
            .position(|x| wants.contains(&x.kind) && x.target == c.target)
    };
    while selected.len() < opts.max_effects {
        // rows are weighted by their noise floor: mean square 1 is noise.
        // Stop when every coordinate is within the unexplained ratio; what
        // an effect must remove is a share of the excess over the noise.
        let idx_cur = columns_of(&groups, &selected, &[]);
        let (theta_cur, _) = g.fit(&idx_cur);
        let sel_cols: Vec<&[f64]> = idx_cur.iter().map(|&i| cols[i]).collect();
        let r_cur = residual_after(&prob.y, &sel_cols, theta_cur.as_slice());
        let ms: Vec<f64> = (0..rows)
            .map(|ri| {
                (0..samples)
                    .map(|k| r_cur.get(k * rows + ri).map_or(0.0, |v| v * v))
                    .sum::<f64>()
                    / samples as f64
            })
            .collect();
        let limit = opts.unexplained_ratio * opts.unexplained_ratio;
        if ms.iter().all(|&m| m <= limit) {
            break;
        }
        let excess: f64 = ms.iter().map(|m| (m - 1.0).max(0.0)).sum::<f64>() * samples as f64;
        let mut best: Option<(usize, f64, Option<usize>)> = None;
        for (ci, &ban) in banned.iter().enumerate() {
            if ban
                || selected.contains(&ci)
                || waits_for_coulomb(ci, &selected)
                || waits_for_load(ci, &selected, &banned)
            {
                continue;
            }
            // a slope or an asymmetry whose companion is not taken yet is
            // tried with it: alone it stands for a level it cannot be
            // (an asymmetric viscous friction otherwise passes for
            // velocity-squared damping)
            // (a load friction banned with a Coulomb level it would have
            // to take negative may still come with its back-driven excess)
            let comp = companion_of(ci, &selected)
                .filter(|&cj| !banned[cj] || prob.cands[ci].kind == EffectKind::CoulombLoadFlow);
            let news: Vec<usize> = comp.into_iter().chain([ci]).collect();
            let cv = g.cv(&columns_of(&groups, &selected, &news));
            // a singular candidate (a payload where nothing moves it) has no error
            if cv.is_finite() && best.is_none_or(|b| cv < b.1) {
                best = Some((ci, cv, comp));
            }
        }
        let Some((ci, cv, comp)) = best else { break };
        let gain = (cv_cur - cv) / cv_cur.max(1e-300);
        let cand = &prob.cands[ci];
        if cv_cur - cv < opts.min_excess_share * excess {
            rejected.push(Rejected {
                kind: cand.kind.as_str().into(),
                coordinate: cand.target.clone(),
                reason: format!(
                    "best remaining candidate removes only {:.1} % of the residual above the noise floor (needs {:.0} %)",
                    100.0 * (cv_cur - cv).max(0.0) / excess.max(1e-300),
                    100.0 * opts.min_excess_share
                ),
            });
            break;
        }
        if gain < opts.min_gain {
            if gain > 0.0 {
                rejected.push(Rejected {
                    kind: cand.kind.as_str().into(),
                    coordinate: cand.target.clone(),
                    reason: format!(
                        "best remaining candidate improves the cross-validated error by only {:.2} % (needs {:.2} %)",
                        100.0 * gain,
                        100.0 * opts.min_gain
                    ),
                });
            }
            break;
        }
        // significance and plausibility of the candidate within the current set
        let judge = |news: &[usize]| {
            judge_new(
                prob, &g, &cols, &groups, &selected, news, machine, opts, bandwidth,
            )
        };
        let mut verdict = match comp {
            Some(cj) => judge(&[cj, ci])
                .into_iter()
                .find(|v| v.is_err())
                .unwrap_or(Ok(())),
            None => judge(&[ci]).remove(0),
        };
        // Two large effects at once mask each other: the residual of either
        // alone holds the other's, and its HAC standard error with it (a
        // boom twist with swing orifice losses on 8 s: z = 4.7 and 4.8, so
        // nothing was found). A candidate that fails only on significance
        // is taken with the partner that fits best with it when both are
        // significant together.
        let mut partner = None;
        if comp.is_none() && matches!(&verdict, Err(Judged::Weak(_))) {
            let idx = columns_of(&groups, &selected, &[ci]);
            let pick = (0..groups.len())
                .filter(|&cj| {
                    let x = &prob.cands[cj];
                    let same = x.kind == cand.kind && x.target == cand.target;
                    !(same
                        || banned[cj]
                        || selected.contains(&cj)
                        || waits_for_coulomb(cj, &selected))
                })
                .map(|cj| {
                    let both: Vec<usize> = idx.iter().copied().chain(groups[cj].clone()).collect();
                    (cj, g.cv(&both))
                })
                .filter(|(_, cv)| cv.is_finite())
                .min_by(|a, b| a.1.total_cmp(&b.1));
            // each of the two must explain a share alone and add one to the
            // other: two collinear columns with large opposite values are
            // significant together and explain nothing
            let alone = |cj: usize| g.cv(&columns_of(&groups, &selected, &[cj]));
            let share = opts.min_excess_share * excess;
            // and the partner must be masked too: one that passes alone is
            // taken on its own in a later round
            if let Some((cj, cv2)) = pick
                && cv - cv2 >= share
                && cv_cur - alone(cj) >= share
                && matches!(judge(&[cj])[0], Err(Judged::Weak(_)))
                && judge(&[ci, cj]).iter().all(|v| v.is_ok())
            {
                verdict = Ok(());
                partner = Some((cj, cv2));
            }
        }
        let verdict = verdict.map_err(|j| match j {
            Judged::Weak(r) | Judged::Implausible(r) => r,
        });
        // the same effect at another setting (a Stribeck velocity of the
        // grid) is an alternative to this one, not another effect
        match verdict {
            Ok(()) => {
                if let Some(cj) = comp {
                    // the companion first, with what it explains alone
                    let cv_c = g.cv(&columns_of(&groups, &selected, &[cj])).min(cv_cur);
                    selected.push(cj);
                    gains.push((cv_cur - cv_c) / total0.max(1e-300));
                    cv_cur = cv_c;
                    let other = &prob.cands[cj];
                    for (b, x) in banned.iter_mut().zip(&prob.cands) {
                        *b |= excludes(x, other);
                    }
                }
                selected.push(ci);
                gains.push((cv_cur - cv).max(0.0) / total0.max(1e-300));
                cv_cur = cv;
                for (b, x) in banned.iter_mut().zip(&prob.cands) {
                    *b |= excludes(x, cand);
                }
                if let Some((cj, cv2)) = partner {
                    selected.push(cj);
                    gains.push((cv_cur - cv2).max(0.0) / total0.max(1e-300));
                    cv_cur = cv_cur.min(cv2);
                    let other = &prob.cands[cj];
                    for (b, x) in banned.iter_mut().zip(&prob.cands) {
                        *b |= excludes(x, other);
                    }
                }
                // a slope or asymmetry judged without this companion may
                // pass with it
                let waits = |kind: &str, target: &str| {
                    target == cand.target
                        && [
                            EffectKind::CoulombSlope,
                            EffectKind::CoulombLoad,
                            EffectKind::CoulombLoadFlow,
                            EffectKind::CoulombAsymmetry,
                            EffectKind::ViscousAsymmetry,
                        ]
                        .iter()
                        .any(|k| k.as_str() == kind && companions(*k).contains(&cand.kind))
                };
                for (b, x) in banned.iter_mut().zip(&prob.cands) {
                    *b &= !waits(x.kind.as_str(), &x.target);
                }
                rejected.retain(|r| !waits(&r.kind, &r.coordinate));
            }
            Err(reason) => {
                banned[ci] = true;
                if !rejected
                    .iter()
                    .any(|r| r.kind == cand.kind.as_str() && r.coordinate == cand.target)
                {
                    rejected.push(Rejected {
                        kind: cand.kind.as_str().into(),
                        coordinate: cand.target.clone(),
                        reason,
                    });
                }
            }
        }
    }
    Selection {
        selected,
        rejected,
        gains,
    }
}

/// The flat column indices of the candidates `selected` and then `news`.
fn columns_of(groups: &[Vec<usize>], selected: &[usize], news: &[usize]) -> Vec<usize> {
    selected
        .iter()
        .chain(news)
        .flat_map(|&s| groups[s].iter().copied())
        .collect()
}

/// Why a candidate was not taken.
enum Judged {
    /// Its largest parameter is within `min_z` standard errors of zero.
    Weak(String),
    /// Significant, but not physical.
    Implausible(String),
}

/// The verdict on each of the candidates `news` fitted together with the
/// `selected` ones: its largest parameter (a payload's mass) at least
/// `min_z` HAC standard errors from zero, and its values plausible (a
/// slope or an asymmetry judged with its companion fitted with it).
#[allow(clippy::too_many_arguments)]
fn judge_new(
    prob: &Problem,
    g: &select::Grams,
    cols: &[&[f64]],
    groups: &[Vec<usize>],
    selected: &[usize],
    news: &[usize],
    machine: &Machine,
    opts: &DiagnoseOptions,
    bandwidth: usize,
) -> Vec<Result<(), Judged>> {
    let rows = prob.layout.rows.len();
    let set: Vec<usize> = selected.iter().chain(news).copied().collect();
    let idx = columns_of(groups, selected, news);
    let (theta, _) = g.fit(&idx);
    let sel_cols: Vec<&[f64]> = idx.iter().map(|&i| cols[i]).collect();
    let resid = residual_after(&prob.y, &sel_cols, theta.as_slice());
    let cov = hac_covariance(&sel_cols, &resid, rows, bandwidth);
    // where each candidate's parameters sit in theta
    let mut offset = Vec::with_capacity(set.len());
    let mut at = 0;
    for &s in &set {
        offset.push(at);
        at += groups[s].len();
    }
    news.iter()
        .enumerate()
        .map(|(n, &ci)| {
            let cand = &prob.cands[ci];
            let off = offset[selected.len() + n];
            let len = groups[ci].len();
            // a payload must have a significant mass: first moments alone
            // are what small gravity and smoothing errors look like
            let tested = if cand.kind.judged_on_first() {
                off..off + 1
            } else {
                off..off + len
            };
            let z = tested
                .map(|i| theta[i].abs() / cov[(i, i)].max(1e-300).sqrt())
                .fold(0.0f64, f64::max);
            if z < opts.min_z {
                return Err(Judged::Weak(format!(
                    "not significant (|estimate|/s.e. = {z:.1} < {})",
                    opts.min_z
                )));
            }
            let mut vals: Vec<f64> = (off..off + len).map(|i| theta[i]).collect();
            for (k, &s) in set.iter().enumerate() {
                let x = &prob.cands[s];
                if s != ci && companions(cand.kind).contains(&x.kind) && x.target == cand.target {
                    vals.push(theta[offset[k]]);
                }
            }
            plausible(
                cand.kind,
                &vals,
                machine,
                &cand.target,
                stroke_of(&prob.strokes, &cand.target),
            )
            .map_err(Judged::Implausible)
        })
        .collect()
}

/// Adds an estimate to the list, or its values to the one of the same
/// effect already there (a nonlinear effect refitted around its own estimate).
fn merge_estimate(list: &mut Vec<(Estimated, f64)>, e: Estimated, gain: f64) {
    match list
        .iter_mut()
        .find(|(x, _)| x.kind == e.kind && x.target == e.target)
    {
        Some((x, g)) => {
            for (v, d) in x.values.iter_mut().zip(&e.values) {
                *v += d;
            }
            x.cov = e.cov;
            *g += gain;
        }
        None => list.push((e, gain)),
    }
}

/// Bandwidth of the Newey–West kernel, in stacked samples: long enough to
/// cover the smoothing of the residual and slow model errors.
fn bandwidth_of(data: &Dataset, layout: &Layout) -> usize {
    let span = match data.total_sigma() {
        Some(sigma) => (4.0 * sigma / data.dt).ceil() as usize,
        None => data
            .channels
            .iter()
            .map(|c| c.qdd_source.span(data.dt).max(c.qd_source.span(data.dt)))
            .max()
            .unwrap_or(1),
    };
    let n = layout.out_samples() as f64;
    (2 * span.div_ceil(layout.stride.max(1))).max(n.powf(1.0 / 3.0).ceil() as usize * 4)
}

/// Residual series smoothed by the data's residual kernel (per coordinate).
fn smoothed(data: &Dataset, r: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
    if data.residual_sigma <= 0.0 || r.is_empty() {
        return r;
    }
    let n = r[0].len();
    let cols: Vec<Vec<f64>> = (0..n)
        .map(|c| data.smooth_residual(&r.iter().map(|v| v[c]).collect::<Vec<_>>()))
        .collect();
    (0..r.len())
        .map(|k| (0..n).map(|c| cols[c][k]).collect())
        .collect()
}

/// The data as the diagnosis fits it (aligned, consistently filtered unless
/// `filter` is `None`).
pub fn prepare(
    machine: &Machine,
    data: &Dataset,
    filter: Option<&crate::data::filter::FilterOptions>,
) -> Dataset {
    let model = crate::InterpretedModel::from_machine(machine.clone());
    crate::validate::prepare_data(&model, data, filter)
}

fn floor_of(machine: &Machine, raw: &Dataset, data: &Dataset) -> Vec<f64> {
    let model = crate::InterpretedModel::from_machine(machine.clone());
    let aligned = crate::validate::prepare_data(&model, raw, None);
    let raw = (!crate::data::filter::is_filtered(&aligned)).then_some(&aligned);
    crate::validate::residual_noise_floor(&model, data, raw, 200)
}

/// σ₀ of the state kernel of consistently filtered data.
fn state_sigma(data: &Dataset) -> Option<f64> {
    data.channels.iter().find_map(|c| match c.qdd_source {
        crate::data::DerivativeSource::Gaussian { sigma } => Some(sigma),
        _ => None,
    })
}

/// Re-linearises nonlinear effects (terrain slope, sensor offsets) around
/// the model with the current estimates and refits the same effects.
fn refine(
    machine: &Machine,
    data: &Dataset,
    noise: &[f64],
    keys: &[(EffectKind, String)],
    mut estimates: Vec<Estimated>,
    opts: &DiagnoseOptions,
    bandwidth: usize,
) -> Vec<Estimated> {
    // a recording effect is fitted against the nominal model's τ and
    // rates: next to a model effect its column misses their cross term
    // (a boom gain of 0.988 with a 577 kg head payload came out 0.9835
    // [0.9833, 0.9837], the boom 15× its floor)
    let warmup = |k: &EffectKind| k.settles();
    let nonlinear = keys.iter().any(|(k, _)| {
        k.is_nonlinear() || matches!(k, EffectKind::AngleGain | EffectKind::TimeScale) || warmup(k)
    });
    let mixed = keys.iter().any(|(k, _)| k.is_sensor()) && keys.iter().any(|(k, _)| !k.is_sensor());
    if !nonlinear && !mixed {
        return estimates;
    }
    // a warm-up's time constant by Gauss–Newton: its shift column's share
    // moves it, a pass more while it moves by more than 1 %
    let mut pass = 0;
    let mut moving = false;
    while pass < opts.refine_passes || (moving && pass < opts.refine_passes + 4) {
        pass += 1;
        let copts = refit_options(&CatalogOptions::default(), keys, &estimates);
        let mut m2 = machine.clone();
        for e in &estimates {
            apply_to_machine(&mut m2, e);
        }
        let d2 = Dynamics::new(m2);
        // the recording's own effects (gain, delay, lag, compliance) are
        // undone in the data, as the model effects are applied to the model:
        // else each pass would add their whole value again
        let undone = undo_recording_effects(machine, data, &estimates);
        let p2 = build(&d2, undone.as_ref().unwrap_or(data), noise, &copts);
        let rows = p2.layout.rows.len();
        let (c2, g2) = flat_cols(&p2.cands);
        let Some(sel2) = matching(&p2.cands, keys) else {
            break;
        };
        let delta = estimate(&p2, &g2, &sel2, &c2, rows, bandwidth);
        for (e, d) in estimates.iter_mut().zip(delta) {
            for (v, dv) in e.values.iter_mut().zip(&d.values) {
                *v += dv;
            }
            // a payload's covariance is over its point mass (m, c): the
            // correction's (m ≈ 0) says nothing about the payload's c
            if !e.kind.is_some_and(EffectKind::is_mass) {
                e.cov = d.cov;
            }
        }
        moving = fold_time_constants(&mut estimates, data) > 0.01;
    }
    estimates
}

/// The share of each settling effect's T·∂/∂T column folded into its time
/// constant, Δ·w(T) + b·T ∂w/∂T ≈ Δ·w(T (1 + b/Δ)), a Gauss–Newton step
/// (at most ×2 or ×0.5, T kept within 3× the record's length); the
/// largest relative step taken.
fn fold_time_constants(estimates: &mut [Estimated], data: &Dataset) -> f64 {
    let longest = 3.0 * data.t.len() as f64 * data.dt;
    let mut largest = 0.0f64;
    for e in estimates
        .iter_mut()
        .filter(|e| e.kind.is_some_and(EffectKind::settles))
    {
        let (Some((_, t)), [a, b, ..]) = (&mut e.setting, e.values.as_mut_slice()) else {
            continue;
        };
        if *a != 0.0 {
            let r = (*b / *a).clamp(-0.5, 1.0);
            let new = (*t * (1.0 + r)).min(longest);
            largest = largest.max((new / *t - 1.0).abs());
            *t = new;
            *b = 0.0;
        }
    }
    largest
}

/// The share `g` of an effect dropped from the final fit handed on to the
/// remaining ones on the same `target` (that took its place), in
/// proportion to theirs; to all of them when none is on that target.
fn hand_on_share(estimates: &[Estimated], gains: &mut [f64], target: &str, g: f64) {
    let same: Vec<usize> = (0..estimates.len())
        .filter(|&i| estimates[i].target == target)
        .collect();
    let to: Vec<usize> = if same.is_empty() {
        (0..estimates.len()).collect()
    } else {
        same
    };
    let sum: f64 = to.iter().map(|&i| gains[i].max(0.0)).sum();
    for &i in &to {
        gains[i] += if sum > 0.0 {
            g * gains[i].max(0.0) / sum
        } else {
            g / to.len() as f64
        };
    }
}

/// Whether every parameter's 95 % interval includes no change (for a
/// payload: its mass; the first moments follow it).
fn unresolved(e: &Estimated) -> bool {
    let count = if e.kind.is_some_and(EffectKind::judged_on_first) {
        1
    } else {
        e.values.len()
    };
    (0..count.min(e.values.len())).all(|i| e.includes_zero(i))
}

/// Adds (other − e)² to the variances of `e`'s reported parameters. A
/// payload's covariance is over (m, cx, cy, cz) while its values are δπ, so
/// its difference is taken in that basis.
fn add_systematic(e: &mut Estimated, other: &Estimated) {
    let basis = |x: &Estimated| -> Vec<f64> {
        if x.kind.is_some_and(EffectKind::is_mass) && x.values.len() >= 4 {
            let m = x.values[0];
            let inv = if m.abs() > 1e-12 { 1.0 / m } else { 0.0 };
            vec![m, x.values[1] * inv, x.values[2] * inv, x.values[3] * inv]
        } else {
            x.values.clone()
        }
    };
    let (a, b) = (basis(e), basis(other));
    for (i, row) in e.cov.iter_mut().enumerate() {
        if let (Some(x), Some(y), Some(v)) = (a.get(i), b.get(i), row.get_mut(i)) {
            *v += (x - y) * (x - y);
        }
    }
}

fn residual_after(y: &[f64], cols: &[&[f64]], theta: &[f64]) -> Vec<f64> {
    let mut r = y.to_vec();
    for (c, &t) in cols.iter().zip(theta) {
        for (ri, x) in r.iter_mut().zip(c.iter()) {
            *ri -= x * t;
        }
    }
    r
}

fn estimate(
    prob: &Problem,
    groups: &[Vec<usize>],
    selected: &[usize],
    cols: &[&[f64]],
    rows: usize,
    bandwidth: usize,
) -> Vec<Estimated> {
    let idx: Vec<usize> = selected.iter().flat_map(|&s| groups[s].clone()).collect();
    if idx.is_empty() {
        return Vec::new();
    }
    let is_payload = |s: usize| prob.cands[s].kind.is_mass();
    // linear effects and the payloads' linearised screening columns together
    let g = grams(
        &idx.iter().map(|&i| cols[i]).collect::<Vec<_>>(),
        &prob.y,
        rows,
        1,
    );
    let all: Vec<usize> = (0..idx.len()).collect();
    let (theta, _) = g.fit(&all);
    let mut theta: Vec<f64> = theta.as_slice().to_vec();
    // payloads: a point mass (m, c) fitted by Gauss–Newton on all ten
    // inertial columns, alternating with the linear effects
    let mut payload: std::collections::BTreeMap<usize, (Vec<f64>, Vec<f64>)> = Default::default();
    let lin: Vec<usize> = selected
        .iter()
        .copied()
        .filter(|&s| !is_payload(s))
        .collect();
    let lin_idx: Vec<usize> = lin.iter().flat_map(|&s| groups[s].clone()).collect();
    let offsets: Vec<usize> = selected
        .iter()
        .scan(0, |o, &s| {
            let v = *o;
            *o += groups[s].len();
            Some(v)
        })
        .collect();
    if selected.iter().any(|&s| is_payload(s)) {
        for _round in 0..3 {
            for (si, &s) in selected.iter().enumerate() {
                if !is_payload(s) {
                    continue;
                }
                // residual with everything else removed
                let mut y = prob.y.clone();
                for (sj, &o) in selected.iter().enumerate() {
                    if sj == si {
                        continue;
                    }
                    subtract(
                        &mut y,
                        &prob.cands[o],
                        &groups[o],
                        cols,
                        &theta[offsets[sj]..offsets[sj] + groups[o].len()],
                        payload.get(&o),
                    );
                }
                let c = &prob.cands[s];
                let start = &theta[offsets[si]..offsets[si] + 4];
                // the linear effects are projected out of the payload's
                // problem (variable projection): its point mass is fitted
                // with them at their best for every trial mass, not at
                // values the first joint fit compromised
                let lin_cols: Vec<&[f64]> = lin_idx.iter().map(|&i| cols[i]).collect();
                let body = prob
                    .bodies
                    .iter()
                    .find(|(n, _)| *n == c.target)
                    .map(|b| &b.1);
                let fit = point_mass_fit(c, &y, start, &lin_cols, body, prob.reach);
                payload.insert(s, fit);
            }
            if lin_idx.is_empty() {
                break;
            }
            let mut y = prob.y.clone();
            for &s in selected.iter().filter(|&&s| is_payload(s)) {
                subtract(
                    &mut y,
                    &prob.cands[s],
                    &groups[s],
                    cols,
                    &[],
                    payload.get(&s),
                );
            }
            let g = grams(
                &lin_idx.iter().map(|&i| cols[i]).collect::<Vec<_>>(),
                &y,
                rows,
                1,
            );
            let (th, _) = g.fit(&(0..lin_idx.len()).collect::<Vec<_>>());
            let mut k = 0;
            for (si, &s) in selected.iter().enumerate() {
                if is_payload(s) {
                    continue;
                }
                for j in 0..groups[s].len() {
                    theta[offsets[si] + j] = th[k];
                    k += 1;
                }
            }
        }
    }
    // covariance: every effect's (linearised) columns and the final residual
    type Payloads = std::collections::BTreeMap<usize, (Vec<f64>, Vec<f64>)>;
    let residual = |payload: &Payloads| {
        let mut resid = prob.y.clone();
        for (si, &s) in selected.iter().enumerate() {
            subtract(
                &mut resid,
                &prob.cands[s],
                &groups[s],
                cols,
                &theta[offsets[si]..offsets[si] + groups[s].len()],
                payload.get(&s),
            );
        }
        resid
    };
    let covariance = |payload: &Payloads| {
        let mut jcols: Vec<Vec<f64>> = Vec::new();
        for &s in selected {
            let c = &prob.cands[s];
            if let Some((_, theta_mc)) = payload.get(&s) {
                jcols.extend(point_mass_jacobian(c, theta_mc));
            } else {
                jcols.extend(groups[s].iter().map(|&i| cols[i].to_vec()));
            }
        }
        let resid = residual(payload);
        let jrefs: Vec<&[f64]> = jcols.iter().map(|c| c.as_slice()).collect();
        let cov: DMatrix<f64> = hac_covariance(&jrefs, &resid, rows, bandwidth);
        // a HAC covariance from n samples correlated over `bandwidth` is as
        // good as ~n/bandwidth independent ones: the ±1.96σ interval becomes a
        // Student-t one with that many degrees of freedom
        let samples = resid.len().checked_div(rows).unwrap_or(0);
        let dof = (samples as f64 / bandwidth.max(1) as f64 - jrefs.len() as f64).max(2.0);
        let t = student_t_975(dof) / 1.959964;
        cov * (t * t)
    };
    let width = |s: usize, payload: &Payloads| match payload.get(&s) {
        Some((_, th)) => th.len(),
        None => groups[s].len(),
    };
    let mut cov = covariance(&payload);
    // a payload's own inertia stays only when it is significant: one
    // principal-axis entry at 5 standard errors, or the six together at
    // the same level (Wald); otherwise a point mass
    let mut dropped = false;
    let mut off = 0;
    for &s in selected {
        let k = width(s, &payload);
        let keep = match payload.get(&s) {
            Some((_, th)) if th.len() == 10 => {
                let z = (4..7)
                    .map(|i| th[i].abs() / cov[(off + i, off + i)].max(1e-300).sqrt())
                    .fold(0.0f64, f64::max);
                let c6 = cov.view((off + 4, off + 4), (6, 6)).into_owned();
                let d6 = nalgebra::DVector::from_row_slice(&th[4..10]);
                let wald = d6.dot(&(select::pinv(&c6) * &d6));
                // and when it matters: 2 % less residual energy than the
                // point mass (a filtering bias of a few kg·m² is significant
                // on a long record, and would turn a point payload into a
                // link change)
                let energy = |p: &Payloads| residual(p).iter().map(|v| v * v).sum::<f64>();
                let mut point = payload.clone();
                if let Some((ppi, pth)) = point.get_mut(&s) {
                    pth.truncate(4);
                    *ppi = point_mass_pi(pth).to_vec();
                }
                let (with, without) = (energy(&payload), energy(&point));
                // 40.9: the χ² (6 dof) quantile of a two-sided 5σ test
                (z >= 5.0 || wald >= 40.9) && without - with >= 0.02 * without
            }
            _ => true,
        };
        if !keep && let Some((pi, th)) = payload.get_mut(&s) {
            th.truncate(4);
            *pi = point_mass_pi(th).to_vec();
            dropped = true;
        }
        off += k;
    }
    if dropped {
        cov = covariance(&payload);
    }
    let mut out = Vec::new();
    let mut off = 0;
    for (si, &s) in selected.iter().enumerate() {
        let c = &prob.cands[s];
        let k = groups[s].len();
        // payload covariance is over the point-mass parameters (m, cx, cy,
        // cz) and, when fitted, its six inertia entries about its COM
        let kc = width(s, &payload);
        let (names, values) = match payload.get(&s) {
            Some((pi, _)) => (c.params.clone(), pi.clone()),
            None => (
                c.params.clone(),
                theta[offsets[si]..offsets[si] + k].to_vec(),
            ),
        };
        out.push(Estimated {
            kind: Some(c.kind),
            target: c.target.clone(),
            names,
            values,
            cov: (off..off + kc)
                .map(|i| (off..off + kc).map(|j| cov[(i, j)]).collect())
                .collect(),
            setting: c.setting.clone(),
            take_up_s: c.take_up_s,
            shape: c.shape.clone(),
        });
        off += kc;
    }
    out
}

/// 97.5 % quantile of Student's t with `nu` degrees of freedom (Cornish–Fisher
/// expansion about the normal quantile; 0.3 % accurate at ν = 3).
fn student_t_975(nu: f64) -> f64 {
    let z: f64 = 1.959964;
    let (z3, z5, z7) = (z.powi(3), z.powi(5), z.powi(7));
    z + (z3 + z) / (4.0 * nu)
        + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * nu * nu)
        + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * nu.powi(3))
}

/// Removes an effect's prediction from `y`: linear columns times `theta`,
/// or, for a fitted payload, its ten inertial columns times δπ.
fn subtract(
    y: &mut [f64],
    c: &Candidate,
    group: &[usize],
    cols: &[&[f64]],
    theta: &[f64],
    payload: Option<&(Vec<f64>, Vec<f64>)>,
) {
    if let Some((pi, _)) = payload {
        for (k, col) in c.cols.iter().chain(&c.extra).enumerate() {
            for (v, x) in y.iter_mut().zip(col) {
                *v -= x * pi[k];
            }
        }
        return;
    }
    for (&i, &t) in group.iter().zip(theta) {
        for (v, x) in y.iter_mut().zip(cols[i]) {
            *v -= x * t;
        }
    }
}

/// δπ of a point mass m at c (link frame): mass, first moments, inertia about
/// the link origin as tensor entries (xx, yy, zz, xy, yz, xz).
fn point_mass_pi(th: &[f64]) -> [f64; 10] {
    let (m, x, y, z) = (th[0], th[1], th[2], th[3]);
    [
        m,
        m * x,
        m * y,
        m * z,
        m * (y * y + z * z),
        m * (x * x + z * z),
        m * (x * x + y * y),
        -m * x * y,
        -m * y * z,
        -m * x * z,
    ]
}

/// ∂δπ/∂(m, cx, cy, cz), 10 × 4.
fn point_mass_dpi(th: &[f64]) -> [[f64; 4]; 10] {
    let (m, x, y, z) = (th[0], th[1], th[2], th[3]);
    [
        [1.0, 0.0, 0.0, 0.0],
        [x, m, 0.0, 0.0],
        [y, 0.0, m, 0.0],
        [z, 0.0, 0.0, m],
        [y * y + z * z, 0.0, 2.0 * m * y, 2.0 * m * z],
        [x * x + z * z, 2.0 * m * x, 0.0, 2.0 * m * z],
        [x * x + y * y, 2.0 * m * x, 2.0 * m * y, 0.0],
        [-x * y, -m * y, -m * x, 0.0],
        [-y * z, 0.0, -m * z, -m * y],
        [-x * z, -m * z, 0.0, -m * x],
    ]
}

/// Columns of the payload's parameters: ∂(prediction)/∂(m, c) of the point
/// mass and, when its own inertia was fitted (`th` holds six more values),
/// the six inertia columns.
fn point_mass_jacobian(c: &Candidate, th: &[f64]) -> Vec<Vec<f64>> {
    let mut out = point_mass_columns(c, th);
    if th.len() == 10 {
        // the six inertia columns of the ten inertial ones
        out.extend(c.cols.iter().chain(&c.extra).skip(4).take(6).cloned());
    }
    out
}

fn point_mass_columns(c: &Candidate, th: &[f64]) -> Vec<Vec<f64>> {
    let d = point_mass_dpi(th);
    let all: Vec<&Vec<f64>> = c.cols.iter().chain(&c.extra).collect();
    (0..4)
        .map(|j| {
            let mut col = vec![0.0; all[0].len()];
            for (k, y) in all.iter().enumerate() {
                if d[k][j] != 0.0 {
                    for (o, v) in col.iter_mut().zip(y.iter()) {
                        *o += d[k][j] * v;
                    }
                }
            }
            col
        })
        .collect()
}

/// Levenberg–Marquardt fit of a point mass to `y` through the ten inertial
/// columns. `start` is the linear (m, m·c) estimate. Returns (δπ, (m, c)).
fn point_mass_fit(
    c: &Candidate,
    y: &[f64],
    start: &[f64],
    project: &[&[f64]],
    link: Option<&sylva_codegen::Body>,
    reach: f64,
) -> (Vec<f64>, Vec<f64>) {
    let all: Vec<&[f64]> = c
        .cols
        .iter()
        .chain(&c.extra)
        .map(|v| v.as_slice())
        .chain(project.iter().copied())
        .collect();
    let nt = all.len();
    let mut gf = DMatrix::<f64>::zeros(nt, nt);
    let mut bf = nalgebra::DVector::<f64>::zeros(nt);
    for a in 0..nt {
        bf[a] = all[a].iter().zip(y).map(|(x, v)| x * v).sum();
        for k in a..nt {
            let v: f64 = all[a].iter().zip(all[k].iter()).map(|(x, z)| x * z).sum();
            gf[(a, k)] = v;
            gf[(k, a)] = v;
        }
    }
    // reduced normal equations of the ten inertial parameters with the
    // projected columns eliminated (Schur complement)
    let (mut g, mut b) = (
        gf.view((0, 0), (10, 10)).into_owned(),
        bf.rows(0, 10).into_owned(),
    );
    if nt > 10 {
        let gll = gf.view((10, 10), (nt - 10, nt - 10)).into_owned();
        let glp = gf.view((10, 0), (nt - 10, 10)).into_owned();
        let inv = select::pinv(&gll);
        g -= glp.transpose() * &inv * &glp;
        b -= glp.transpose() * &inv * bf.rows(10, nt - 10);
    }
    let cost = |th: &[f64]| {
        let pi = nalgebra::DVector::from_row_slice(&point_mass_pi(th));
        -2.0 * pi.dot(&b) + (pi.transpose() * &g * &pi)[(0, 0)]
    };
    // start from the unconstrained ten-parameter fit (exact for any rigid
    // payload) and from the linearised screening estimate. The first moments
    // m·c are the best-determined part; the mass alone can be confounded
    // with the inertia columns (a spinning Hooke joint), and the cost has
    // local minima in m: start at several masses with m·c kept.
    let free10 = select::solve(&g, &b);
    let mut starts = Vec::new();
    for (m, h) in [
        (free10[0], [free10[1], free10[2], free10[3]]),
        (start[0], [start[1], start[2], start[3]]),
    ] {
        if !(m.abs() > 1e-9 && m.is_finite()) {
            continue;
        }
        for scale in [1.0, 0.5, 1.5, 2.0, 3.0, 5.0] {
            let ms = m * scale;
            starts.push(vec![ms, h[0] / ms, h[1] / ms, h[2] / ms]);
        }
    }
    if starts.is_empty() {
        starts.push(vec![start[0], 0.0, 0.0, 0.0]);
    }
    let mut best: Option<(f64, Vec<f64>)> = None;
    for s0 in starts {
        let (fc, th) = levenberg_marquardt(&cost, &g, &b, s0);
        // a point mass farther from its link than the machine reaches is
        // no payload (a vanishing mass far out stands for an inertia)
        if (th[1] * th[1] + th[2] * th[2] + th[3] * th[3]).sqrt() > reach {
            continue;
        }
        if best.as_ref().is_none_or(|(f, _)| fc < *f) {
            best = Some((fc, th));
        }
    }
    let (_, mut th) = best.unwrap_or((f64::INFINITY, vec![0.0; 4]));
    let mut pi = point_mass_pi(&th).to_vec();
    // the payload's own rotational inertia (a log bundle, a grapple: not a
    // point), or a change of the link's own inertia: with m and c fixed the
    // six tensor entries about the COM are linear; kept when they make a
    // physical body, alone or merged into the link (tested for
    // significance with the covariance, see `estimate`)
    if th[0] != 0.0 {
        let p0 = nalgebra::DVector::from_row_slice(&pi);
        let r = &b - &g * &p0;
        let g6 = g.view((4, 4), (6, 6)).into_owned();
        let d = select::solve(&g6, &r.rows(4, 6).into_owned());
        let mut body = sylva_codegen::Body {
            mass: th[0],
            com: [th[1], th[2], th[3]],
            inertia: apply::tensor(d.as_slice()),
        };
        // neither a body of its own nor one with the link: the nearest
        // physical inertia of an added body (a poorly seen moment estimated
        // slightly negative is zero)
        if body.mass > 0.0 && !apply::physical(link, &body) {
            body.inertia = physical_inertia(&body.inertia);
        }
        let d = apply::entries(&body.inertia);
        if d.iter().all(|x| x.is_finite()) && apply::physical(link, &body) {
            for k in 0..6 {
                pi[4 + k] += d[k];
                th.push(d[k]);
            }
        }
        // the ten parameters free (the exact optimum of this linear
        // problem): better when the point mass had to move its COM to stand
        // in for an inertia, and taken when it is a physical body (alone or
        // with the link) that fits better, with its centre of mass within
        // the machine's reach (a tiny mass far away is an inertia in
        // disguise: 0.04 kg at 230 m stood for a rotational inertia)
        let m = free10[0];
        let c = [free10[1] / m, free10[2] / m, free10[3] / m];
        let near = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt() <= reach;
        if th.len() == 10 && m.abs() > 1e-9 && near && free10.iter().all(|x| x.is_finite()) {
            let point = point_mass_pi(&[m, c[0], c[1], c[2]]);
            let d: Vec<f64> = (0..6).map(|k| free10[4 + k] - point[4 + k]).collect();
            let body = sylva_codegen::Body {
                mass: m,
                com: c,
                inertia: apply::tensor(&d),
            };
            let cost_of = |p: &[f64]| {
                let p = nalgebra::DVector::from_row_slice(p);
                -2.0 * p.dot(&b) + (p.transpose() * &g * &p)[(0, 0)]
            };
            if apply::physical(link, &body) && cost_of(free10.as_slice()) < cost_of(&pi) {
                pi = free10.as_slice().to_vec();
                th = vec![m, c[0], c[1], c[2]];
                th.extend(d);
            }
        }
    }
    (pi, th)
}

/// The inertia tensor nearest to `i` (principal axes kept) with moments
/// that make a rigid body: none negative, none larger than the other two
/// together.
fn physical_inertia(i: &sylva_codegen::Mat3) -> sylva_codegen::Mat3 {
    let m = nalgebra::Matrix3::from_fn(|r, c| i[r][c]);
    let e = nalgebra::SymmetricEigen::new(m);
    let mut l: Vec<f64> = e.eigenvalues.iter().map(|x| x.max(0.0)).collect();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| l[a].total_cmp(&l[b]));
    let (a, b, c) = (order[0], order[1], order[2]);
    if l[c] > l[a] + l[b] {
        // split the excess: the largest down, the two others up
        let excess = (l[c] - l[a] - l[b]) / 3.0;
        l[c] -= excess;
        l[a] += excess;
        l[b] += excess;
    }
    let v = e.eigenvectors;
    let out = v
        * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(l[0], l[1], l[2]))
        * v.transpose();
    std::array::from_fn(|r| std::array::from_fn(|c| out[(r, c)]))
}

/// Levenberg–Marquardt on the point mass (m, c) from `th`: returns the
/// final cost and parameters.
fn levenberg_marquardt(
    cost: &dyn Fn(&[f64]) -> f64,
    g: &DMatrix<f64>,
    b: &nalgebra::DVector<f64>,
    mut th: Vec<f64>,
) -> (f64, Vec<f64>) {
    let mut lambda = 1e-3;
    let mut f = cost(&th);
    for _ in 0..60 {
        let d = point_mass_dpi(&th);
        let jd = DMatrix::from_fn(10, 4, |i, j| d[i][j]);
        let pi = nalgebra::DVector::from_row_slice(&point_mass_pi(&th));
        let grad = jd.transpose() * (b - g * &pi);
        let h = jd.transpose() * g * &jd;
        let mut improved = false;
        for _ in 0..10 {
            let mut hd = h.clone();
            for i in 0..4 {
                hd[(i, i)] += lambda * h[(i, i)].max(1e-12);
            }
            let step = select::solve(&hd, &grad);
            let cand: Vec<f64> = (0..4).map(|i| th[i] + step[i]).collect();
            let fc = cost(&cand);
            if fc < f {
                th = cand;
                f = fc;
                lambda = (lambda * 0.3).max(1e-9);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (f, th)
}

/// Noise floor (RMS) of the inverse-dynamics residual per coordinate as
/// [`diagnose`] sees it with default options: the data consistently
/// filtered, the torque noise and the position noise propagated through the
/// kernels and the model (see [`crate::validate::residual_noise_floor`]).
pub fn noise_floor(dynamics: &Dynamics, data: &Dataset) -> Vec<f64> {
    let machine = dynamics.machine();
    let prepared = prepare(machine, data, Some(&Default::default()));
    floor_of(machine, data, &prepared)
}
