//! Identification trajectories (`sylva excite`, see `docs/simulation.md`).
//!
//! Every actuated joint follows a finite Fourier series (Swevers, Ganseman,
//! Tükel, De Schutter & Van Brussel 1997)
//!
//! q_i(t) = q0_i + Σₖ a_ik/(ω k) sin(ω k t) − b_ik/(ω k) cos(ω k t),
//!
//! periodic with period T = 2π/ω. Two linear constraints per joint,
//! Σₖ a_ik = 0 and Σₖ k b_ik = 0, make q̇ and q̈ vanish at t = 0 and at every
//! multiple of T, and q0_i is chosen so that q_i(0) is the start pose: the
//! trajectory starts and ends at rest there. The coefficients are searched
//! (random starts, then coordinate descent) to minimise the condition number
//! of an identification regressor ([`Regressor`]); every candidate is scaled
//! to fill the joint's allowed band ([`Band`]: the joint limits less a margin,
//! and at most the chosen amplitude from the start pose).

mod rng;

pub use rng::Rng;

use crate::diagnose::regressors::body_regressors;
use crate::sim::controller::Fourier;
use nalgebra::{DMatrix, SymmetricEigen};
use std::fmt::Write as _;
use sylva_codegen::{Dynamics, JointKind, Machine, Role};

/// Default largest excursion from the start pose of a revolute joint, rad (20°).
pub const DEFAULT_AMPLITUDE_RAD: f64 = 20.0 * std::f64::consts::PI / 180.0;
/// Default largest excursion from the start pose of a prismatic joint, m.
pub const DEFAULT_AMPLITUDE_M: f64 = 0.2;
/// Default speed bound of revolute joints, rad/s (20°/s).
pub const DEFAULT_MAX_VELOCITY_RAD: f64 = 20.0 * std::f64::consts::PI / 180.0;
/// Default acceleration bound of revolute joints, rad/s² (20°/s²).
pub const DEFAULT_MAX_ACCELERATION_RAD: f64 = 20.0 * std::f64::consts::PI / 180.0;
/// Default speed bound of prismatic joints, m/s.
pub const DEFAULT_MAX_VELOCITY_M: f64 = 0.2;
/// Default acceleration bound of prismatic joints, m/s².
pub const DEFAULT_MAX_ACCELERATION_M: f64 = 0.2;
/// Share of a joint's limit range kept free at each end.
pub const LIMIT_MARGIN: f64 = 0.05;
/// Every candidate fills this share of its band (the band is checked on a
/// grid of 64 points per period of the highest harmonic; between grid points
/// the excursion can exceed the grid maximum by at most 0.12 %).
const FILL: f64 = 0.99;

/// Settings of [`design`].
#[derive(Clone, Debug)]
pub struct ExciteOptions {
    /// Harmonics K per joint (≥ 2: the rest constraints remove two degrees of
    /// freedom per joint).
    pub harmonics: usize,
    /// Base frequency ω/2π, Hz.
    pub base_hz: f64,
    /// Seed of the random search.
    pub seed: u64,
    /// Largest excursion from the start pose per actuated coordinate name
    /// (rad or m); coordinates not listed get [`DEFAULT_AMPLITUDE_RAD`] or
    /// [`DEFAULT_AMPLITUDE_M`].
    pub amplitude: Vec<(String, f64)>,
    /// Largest |q̇| of revolute joints, rad/s (`None`: no bound).
    pub max_velocity_rad: Option<f64>,
    /// Largest |q̇| of prismatic joints, m/s (`None`: no bound).
    pub max_velocity_m: Option<f64>,
    /// Largest |q̈| of revolute joints, rad/s² (`None`: no bound).
    pub max_acceleration_rad: Option<f64>,
    /// Largest |q̈| of prismatic joints, m/s² (`None`: no bound).
    pub max_acceleration_m: Option<f64>,
    /// Objective evaluations of the search (random starts and descent).
    pub evaluations: usize,
}

impl Default for ExciteOptions {
    fn default() -> Self {
        ExciteOptions {
            harmonics: 5,
            base_hz: 0.05,
            seed: 1,
            amplitude: Vec::new(),
            max_velocity_rad: Some(DEFAULT_MAX_VELOCITY_RAD),
            max_velocity_m: Some(DEFAULT_MAX_VELOCITY_M),
            max_acceleration_rad: Some(DEFAULT_MAX_ACCELERATION_RAD),
            max_acceleration_m: Some(DEFAULT_MAX_ACCELERATION_M),
            evaluations: 1500,
        }
    }
}

/// Where one actuated joint may move.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Band {
    /// Coordinate name.
    pub name: String,
    /// Index among the model's (free) coordinates.
    pub coordinate: usize,
    /// Revolute (rad) or prismatic (m).
    pub revolute: bool,
    /// Start and end pose.
    pub start: f64,
    /// Lowest allowed position.
    pub lo: f64,
    /// Highest allowed position.
    pub hi: f64,
    /// The joint limits of the model, if it has any.
    pub limits: Option<(f64, f64)>,
    /// Largest allowed |q̇|, if bounded.
    pub max_velocity: Option<f64>,
    /// Largest allowed |q̈|, if bounded.
    pub max_acceleration: Option<f64>,
}

/// Allowed bands of the actuated joints: start at home (q = 0) if that is
/// inside the limits less the margin, else at the middle of the limits;
/// band = [start − A, start + A] ∩ [lo + m, hi − m], m = [`LIMIT_MARGIN`] of
/// the limit range.
pub fn bands(machine: &Machine, opts: &ExciteOptions) -> Result<Vec<Band>, String> {
    for (name, a) in &opts.amplitude {
        let ok = machine.free().iter().any(|&i| {
            machine.joints[i].name == *name && matches!(machine.joints[i].role, Role::Actuated)
        });
        if !ok {
            return Err(format!(
                "`{name}` is not an actuated coordinate of model `{}`",
                machine.name
            ));
        }
        if !(a.is_finite() && *a > 0.0) {
            return Err(format!("the amplitude of `{name}` must be > 0, got {a}"));
        }
    }
    let mut out = Vec::new();
    for (c, &i) in machine.free().iter().enumerate() {
        let j = &machine.joints[i];
        if !matches!(j.role, Role::Actuated) {
            continue;
        }
        let revolute = j.kind == JointKind::Revolute;
        let amp = opts
            .amplitude
            .iter()
            .find(|(n, _)| *n == j.name)
            .map(|x| x.1)
            .unwrap_or(if revolute {
                DEFAULT_AMPLITUDE_RAD
            } else {
                DEFAULT_AMPLITUDE_M
            });
        let (lo, hi, start) = match j.limits {
            Some((l, h)) => {
                let m = LIMIT_MARGIN * (h - l);
                let (l, h) = (l + m, h - m);
                let start = if (l..=h).contains(&0.0) {
                    0.0
                } else {
                    0.5 * (l + h)
                };
                (l.max(start - amp), h.min(start + amp), start)
            }
            None => (-amp, amp, 0.0),
        };
        out.push(Band {
            name: j.name.clone(),
            coordinate: c,
            revolute,
            start,
            lo,
            hi,
            limits: j.limits,
            max_velocity: if revolute {
                opts.max_velocity_rad
            } else {
                opts.max_velocity_m
            },
            max_acceleration: if revolute {
                opts.max_acceleration_rad
            } else {
                opts.max_acceleration_m
            },
        });
    }
    if out.is_empty() {
        return Err(format!(
            "model `{}` has no actuated coordinate to excite",
            machine.name
        ));
    }
    Ok(out)
}

/// The identification regressor the design conditions: per actuated joint
/// i the columns of viscous friction q̇_i, Coulomb friction tanh(q̇_i/ε_i),
/// armature q̈_i and a torque offset 1 (on joint i's row only), plus the
/// column of a point mass at the centre of mass of the outermost body
/// (a payload), on every actuated row.
///
/// It is a proxy: the passive and spring–damper coordinates are held at
/// home (locked at q = 0), rows are weighted by 1 / RMS of each joint's
/// torque along the trajectory (torque noise proportional to the torque),
/// and every column is scaled to unit norm, so the condition number
/// measures collinearity, not units.
pub struct Regressor {
    machine: Machine,
    dynamics: Dynamics,
    free: Vec<usize>,
    body: Option<(usize, [f64; 3])>,
    eps: Vec<f64>,
    names: Vec<String>,
}

impl Regressor {
    /// Builds the regressor of a machine (variant applied).
    pub fn new(machine: &Machine) -> Result<Self, String> {
        let mut m = machine.clone();
        let mut actuated = Vec::new();
        for i in machine.free() {
            if matches!(m.joints[i].role, Role::Actuated) {
                actuated.push(m.joints[i].name.clone());
            } else {
                m.joints[i].locked = Some(0.0);
            }
        }
        if actuated.is_empty() {
            return Err(format!(
                "model `{}` has no actuated coordinate",
                machine.name
            ));
        }
        let free = m.free();
        let first = free[0];
        let body = (first..m.joints.len())
            .rev()
            .find(|&b| {
                let j = &m.joints[b];
                j.body.mass > 0.0 && !matches!(j.role, Role::SpringDamper { .. })
            })
            .map(|b| (b, m.joints[b].body.com));
        let eps = free
            .iter()
            .map(|&i| {
                let e = m.joints[i].effects.coulomb_smoothing;
                if e > 0.0 { e } else { 0.01 }
            })
            .collect();
        let mut names = Vec::new();
        for a in &actuated {
            for kind in ["viscous", "coulomb", "armature", "offset"] {
                names.push(format!("{kind}@{a}"));
            }
        }
        if let Some((b, _)) = body {
            names.push(format!("payload@{}", m.joints[b].name));
        }
        Ok(Regressor {
            dynamics: Dynamics::new(m.clone()),
            machine: m,
            free,
            body,
            eps,
            names,
        })
    }

    /// Column names (`viscous@boom`, …, `payload@head`).
    pub fn columns(&self) -> &[String] {
        &self.names
    }

    /// Number of actuated joints (length of the sample vectors).
    pub fn joints(&self) -> usize {
        self.free.len()
    }

    /// Condition number σ_max/σ_min of the scaled regressor over samples
    /// (q, q̇, q̈ of the actuated joints, in model order). Infinite when a
    /// column vanishes or the columns are dependent.
    pub fn condition(&self, samples: &[[Vec<f64>; 3]]) -> f64 {
        let nj = self.free.len();
        let np = self.names.len();
        let ns = samples.len();
        let mut a = DMatrix::<f64>::zeros(ns * nj, np);
        let mut tau_sq = vec![0.0; nj];
        for (s, [q, qd, qdd]) in samples.iter().enumerate() {
            let tau = self.dynamics.inverse_dynamics(q, qd, qdd);
            for i in 0..nj {
                tau_sq[i] += tau[i] * tau[i];
                let r = s * nj + i;
                a[(r, 4 * i)] = qd[i];
                a[(r, 4 * i + 1)] = (qd[i] / self.eps[i]).tanh();
                a[(r, 4 * i + 2)] = qdd[i];
                a[(r, 4 * i + 3)] = 1.0;
            }
            if let Some((b, c)) = self.body {
                // a unit point mass at c: m = 1, m·c = c, inertia about the
                // origin |c|² I − c cᵀ (tensor entries xx, yy, zz, xy, yz, xz)
                let p = [
                    1.0,
                    c[0],
                    c[1],
                    c[2],
                    c[1] * c[1] + c[2] * c[2],
                    c[0] * c[0] + c[2] * c[2],
                    c[0] * c[0] + c[1] * c[1],
                    -c[0] * c[1],
                    -c[1] * c[2],
                    -c[0] * c[2],
                ];
                let reg = body_regressors(&self.machine, &self.free, &[b], q, qd, qdd);
                for i in 0..nj {
                    a[(s * nj + i, 4 * nj)] = (0..10).map(|k| p[k] * reg[0][k][i]).sum();
                }
            }
        }
        for (i, t2) in tau_sq.iter().enumerate() {
            let rms = (t2 / ns.max(1) as f64).sqrt();
            let w = if rms > 0.0 { 1.0 / rms } else { 1.0 };
            for s in 0..ns {
                for c in 0..np {
                    a[(s * nj + i, c)] *= w;
                }
            }
        }
        for mut col in a.column_iter_mut() {
            let n = col.norm();
            if !(n > 0.0 && n.is_finite()) {
                return f64::INFINITY;
            }
            col /= n;
        }
        let g = a.transpose() * &a;
        let e = SymmetricEigen::new(g).eigenvalues;
        let (lo, hi) = e
            .iter()
            .fold((f64::INFINITY, 0.0_f64), |(l, h), &x| (l.min(x), h.max(x)));
        if lo <= hi * 1e-15 || !lo.is_finite() {
            f64::INFINITY
        } else {
            (hi / lo).sqrt()
        }
    }

    /// Condition number along per-joint trajectories `q_i(t) → [q, q̇, q̈]`,
    /// sampled at `times`.
    pub fn condition_along(&self, times: &[f64], joint: &dyn Fn(usize, f64) -> [f64; 3]) -> f64 {
        let nj = self.free.len();
        let samples: Vec<[Vec<f64>; 3]> = times
            .iter()
            .map(|&t| {
                let mut s = [vec![0.0; nj], vec![0.0; nj], vec![0.0; nj]];
                for i in 0..nj {
                    let v = joint(i, t);
                    for (sd, vd) in s.iter_mut().zip(v) {
                        sd[i] = vd;
                    }
                }
                s
            })
            .collect();
        self.condition(&samples)
    }
}

/// One designed joint trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct JointTrajectory {
    /// Where it may move.
    pub band: Band,
    /// The Fourier series.
    pub fourier: Fourier,
    /// `a` and `b` as the decimals written to the scenario (they parse to
    /// exactly `fourier.a` and `fourier.b`).
    pub decimals: (Vec<String>, Vec<String>),
}

/// The result of [`design`].
#[derive(Clone, Debug)]
pub struct Design {
    /// One trajectory per actuated joint, model order.
    pub joints: Vec<JointTrajectory>,
    /// Condition number of the [`Regressor`] along the design.
    pub condition: f64,
    /// The same for a single sine per joint at the base frequency, filling
    /// the same bands (the naive trajectory, for comparison).
    pub baseline_condition: f64,
    /// Regressor columns.
    pub columns: Vec<String>,
    /// Objective evaluations used.
    pub evaluations: usize,
    /// Harmonics per joint.
    pub harmonics: usize,
    /// Base frequency, Hz.
    pub base_hz: f64,
}

/// Times at which the condition number is evaluated: one period, 16
/// samples per harmonic (at least 64).
pub fn design_times(harmonics: usize, base_hz: f64) -> Vec<f64> {
    let n = (16 * harmonics).max(64);
    (0..n).map(|s| s as f64 / (n as f64 * base_hz)).collect()
}

/// Projects raw coefficients onto the rest constraints and scales them to
/// fill the band. `None` when the result does not move.
fn feasible(alpha: &[f64], beta: &[f64], base_hz: f64, band: &Band) -> Option<Fourier> {
    let k = alpha.len();
    let mean = alpha.iter().sum::<f64>() / k as f64;
    let a: Vec<f64> = alpha.iter().map(|x| x - mean).collect();
    let kk: f64 = (1..=k).map(|i| (i * i) as f64).sum();
    let p = beta
        .iter()
        .enumerate()
        .map(|(i, x)| (i + 1) as f64 * x)
        .sum::<f64>()
        / kk;
    let b: Vec<f64> = beta
        .iter()
        .enumerate()
        .map(|(i, x)| x - p * (i + 1) as f64)
        .collect();
    let w = 2.0 * std::f64::consts::PI * base_hz;
    let c0: f64 = b
        .iter()
        .enumerate()
        .map(|(i, x)| x / (w * (i + 1) as f64))
        .sum();
    let unit = Fourier {
        base_hz,
        a,
        b,
        offset: c0,
    };
    let grid = 64 * k;
    let (mut emin, mut emax, mut vmax, mut amax) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    for g in 0..grid {
        let [e, v, acc] = unit.eval(g as f64 / (grid as f64 * base_hz));
        emin = emin.min(e);
        emax = emax.max(e);
        vmax = vmax.max(v.abs());
        amax = amax.max(acc.abs());
    }
    let up = band.hi - band.start;
    let down = band.start - band.lo;
    let mut s = f64::INFINITY;
    if emax > 0.0 {
        s = s.min(up / emax);
    }
    if emin < 0.0 {
        s = s.min(down / -emin);
    }
    if let Some(vm) = band.max_velocity
        && vmax > 0.0
    {
        s = s.min(vm / vmax);
    }
    if let Some(am) = band.max_acceleration
        && amax > 0.0
    {
        s = s.min(am / amax);
    }
    if !(s.is_finite() && s > 0.0) || emax - emin < 1e-300 {
        return None;
    }
    let s = s * FILL;
    Some(Fourier {
        base_hz,
        a: unit.a.iter().map(|x| x * s).collect(),
        b: unit.b.iter().map(|x| x * s).collect(),
        offset: band.start + s * c0,
    })
}

/// A decimal string of `n`·10⁻ᵉ (e ≥ 0), without trailing zeros.
fn decimal(n: i64, e: u32) -> String {
    let digits = n.unsigned_abs().to_string();
    let e = e as usize;
    let padded = if digits.len() <= e {
        format!("{}{digits}", "0".repeat(e + 1 - digits.len()))
    } else {
        digits
    };
    let (int, frac) = padded.split_at(padded.len() - e);
    let frac = frac.trim_end_matches('0');
    let sign = if n < 0 { "-" } else { "" };
    if frac.is_empty() {
        format!("{sign}{int}.0")
    } else {
        format!("{sign}{int}.{frac}")
    }
}

/// Rounds the coefficients to 9 significant digits of the largest one, as
/// decimals whose rest constraints hold exactly (a_1 = −Σ_{k≥2} a_k,
/// b_1 = −Σ_{k≥2} k b_k in integers of the last digit), and recomputes q0.
/// Returns the series (the decimals parsed back) and the decimal strings.
fn rounded(f: &Fourier, start: f64) -> (Fourier, Vec<String>, Vec<String>) {
    let big = f.a.iter().chain(&f.b).fold(0.0_f64, |m, x| m.max(x.abs()));
    let e = if big > 0.0 {
        (8 - big.log10().floor() as i32).clamp(0, 18) as u32
    } else {
        0
    };
    let q = 10f64.powi(-(e as i32));
    let ints = |v: &[f64], weight: &dyn Fn(usize) -> i64| -> Vec<i64> {
        let mut n: Vec<i64> = v.iter().map(|x| (x / q).round() as i64).collect();
        n[0] = -(1..n.len()).map(|k| weight(k) * n[k]).sum::<i64>();
        n
    };
    let na = ints(&f.a, &|_| 1);
    let nb = ints(&f.b, &|k| (k + 1) as i64);
    let sa: Vec<String> = na.iter().map(|&n| decimal(n, e)).collect();
    let sb: Vec<String> = nb.iter().map(|&n| decimal(n, e)).collect();
    let parse = |v: &[String]| -> Vec<f64> { v.iter().map(|s| s.parse().unwrap_or(0.0)).collect() };
    let (a, b) = (parse(&sa), parse(&sb));
    let w = 2.0 * std::f64::consts::PI * f.base_hz;
    let c0: f64 = b
        .iter()
        .enumerate()
        .map(|(i, x)| x / (w * (i + 1) as f64))
        .sum();
    (
        Fourier {
            base_hz: f.base_hz,
            a,
            b,
            offset: start + c0,
        },
        sa,
        sb,
    )
}

/// Designs the trajectory. `progress` gets (evaluations done, budget).
pub fn design(
    machine: &Machine,
    opts: &ExciteOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Design, String> {
    if opts.harmonics < 2 {
        return Err(format!(
            "{} harmonic(s) cannot start and end at rest: the constraints Σ a_k = 0 and \
             Σ k b_k = 0 leave nothing of a single harmonic; use 2 or more",
            opts.harmonics
        ));
    }
    if !(opts.base_hz.is_finite() && opts.base_hz > 0.0) {
        return Err(format!(
            "the base frequency must be > 0, got {}",
            opts.base_hz
        ));
    }
    for v in [
        opts.max_velocity_rad,
        opts.max_velocity_m,
        opts.max_acceleration_rad,
        opts.max_acceleration_m,
    ]
    .into_iter()
    .flatten()
    {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!(
                "velocity and acceleration bounds must be > 0, got {v}"
            ));
        }
    }
    let bands = bands(machine, opts)?;
    let reg = Regressor::new(machine)?;
    let nj = bands.len();
    let k = opts.harmonics;
    let times = design_times(k, opts.base_hz);
    let budget = opts.evaluations.max(1);
    let mut used = 0usize;
    // raw[j] = (alpha, beta)
    type Raw = Vec<(Vec<f64>, Vec<f64>)>;
    let mut evaluate = |raw: &Raw, used: &mut usize| -> (f64, Option<Vec<Fourier>>) {
        *used += 1;
        progress(*used, budget);
        let fs: Option<Vec<Fourier>> = raw
            .iter()
            .zip(&bands)
            .map(|((a, b), band)| feasible(a, b, opts.base_hz, band))
            .collect();
        match fs {
            Some(fs) => {
                let c = reg.condition_along(&times, &|i, t| fs[i].eval(t));
                (c, Some(fs))
            }
            None => (f64::INFINITY, None),
        }
    };
    let mut rng = Rng::new(opts.seed);
    let draw = |rng: &mut Rng| -> Raw {
        (0..nj)
            .map(|_| {
                (
                    (0..k).map(|_| rng.normal()).collect(),
                    (0..k).map(|_| rng.normal()).collect(),
                )
            })
            .collect()
    };
    // random starts: a quarter of the budget, 1..64
    let starts = (budget / 4).clamp(1, 64);
    let mut best_raw = draw(&mut rng);
    let (mut best, _) = evaluate(&best_raw, &mut used);
    for _ in 1..starts {
        let raw = draw(&mut rng);
        let (c, _) = evaluate(&raw, &mut used);
        if c < best {
            best = c;
            best_raw = raw;
        }
    }
    // coordinate descent on the raw coefficients, step halved when a sweep
    // brings nothing
    let mut step = 0.5;
    'search: while step > 1e-3 {
        let mut improved = false;
        for j in 0..nj {
            for which in 0..2 {
                for h in 0..k {
                    for sign in [1.0, -1.0] {
                        if used >= budget {
                            break 'search;
                        }
                        let mut raw = best_raw.clone();
                        let v = if which == 0 {
                            &mut raw[j].0[h]
                        } else {
                            &mut raw[j].1[h]
                        };
                        *v += sign * step;
                        let (c, _) = evaluate(&raw, &mut used);
                        if c < best {
                            best = c;
                            best_raw = raw;
                            improved = true;
                            break;
                        }
                    }
                }
            }
        }
        if !improved {
            step *= 0.5;
        }
    }
    let fs: Vec<Fourier> = best_raw
        .iter()
        .zip(&bands)
        .map(|((a, b), band)| feasible(a, b, opts.base_hz, band))
        .collect::<Option<Vec<_>>>()
        .ok_or("the search found no trajectory that moves every joint")?;
    let joints: Vec<JointTrajectory> = fs
        .iter()
        .zip(bands)
        .map(|(f, band)| {
            let (fourier, sa, sb) = rounded(f, band.start);
            JointTrajectory {
                fourier,
                decimals: (sa, sb),
                band,
            }
        })
        .collect();
    let condition = reg.condition_along(&times, &|i, t| joints[i].fourier.eval(t));
    let baseline_condition = baseline_condition(&reg, &joints, opts.base_hz, &times);
    Ok(Design {
        joints,
        condition,
        baseline_condition,
        columns: reg.columns().to_vec(),
        evaluations: used,
        harmonics: k,
        base_hz: opts.base_hz,
    })
}

/// Condition number of the naive trajectory: q_i = start_i + A_i sin(ωt),
/// the largest A_i that keeps the joint in its band and bounds.
pub fn baseline_condition(
    reg: &Regressor,
    joints: &[JointTrajectory],
    base_hz: f64,
    times: &[f64],
) -> f64 {
    let w = 2.0 * std::f64::consts::PI * base_hz;
    reg.condition_along(times, &|i, t| {
        let b = &joints[i].band;
        let mut amp = (b.hi - b.start).min(b.start - b.lo) * FILL;
        if let Some(v) = b.max_velocity {
            amp = amp.min(v / w);
        }
        if let Some(a) = b.max_acceleration {
            amp = amp.min(a / (w * w));
        }
        let (s, c) = (w * t).sin_cos();
        [b.start + amp * s, amp * w * c, -amp * w * w * s]
    })
}

/// How the scenario file of a design runs.
#[derive(Clone, Debug)]
pub struct ScenarioSettings {
    /// Model name (for the comments).
    pub model: String,
    /// The command line that made it (for the comments).
    pub command: String,
    /// Simulated time: a whole number of periods, s.
    pub duration: f64,
    /// RK4 step, s.
    pub step: f64,
    /// Output sample rate, Hz.
    pub sample_rate: f64,
    /// PD bandwidth ν of Eq. 37, Hz (ζ = 1).
    pub pd_hz: f64,
    /// Initial values of the non-actuated coordinates (name, value, revolute),
    /// e.g. passive joints hanging at rest in the start pose.
    pub initial_other: Vec<(String, f64, bool)>,
}

fn list(v: &[String]) -> String {
    format!("[{}]", v.join(", "))
}

/// The scenario TOML of a design (format: `docs/simulation.md`), with the
/// condition numbers and design settings in its comments.
pub fn scenario_toml(d: &Design, s: &ScenarioSettings) -> String {
    let mut t = String::new();
    let periods = (s.duration * d.base_hz).round();
    let _ = writeln!(
        t,
        "# Identification trajectory for model `{}`, written by\n#   {}\n#",
        s.model, s.command
    );
    let _ = writeln!(
        t,
        "# Finite Fourier series per actuated joint (Swevers et al. 1997), {} harmonics of\n\
         # {} Hz, {} period(s); starts and ends at rest in the start pose.\n#",
        d.harmonics, d.base_hz, periods
    );
    let _ = writeln!(
        t,
        "# condition number: {:.2} (a single sine per joint in the same bands: {:.2})",
        d.condition, d.baseline_condition
    );
    let _ = writeln!(
        t,
        "# regressor: {}\n#   rows weighted by 1/RMS torque, columns scaled to unit norm,\n#   \
         passive and spring-damper coordinates held at home; {} evaluations",
        d.columns.join(", "),
        d.evaluations
    );
    let _ = writeln!(t, "# bands (start, allowed range):");
    for j in &d.joints {
        let b = &j.band;
        let (scale, unit) = if b.revolute {
            (180.0 / std::f64::consts::PI, "deg")
        } else {
            (1.0, "m")
        };
        let limits = b
            .limits
            .map_or("no limits in the model".to_string(), |(l, h)| {
                format!("limits [{:.2}, {:.2}] {unit}", l * scale, h * scale)
            });
        let bound = |v: Option<f64>, u: &str| {
            v.map_or(String::new(), |v| format!(", |{u}| <= {:.3}", v * scale))
        };
        let _ = writeln!(
            t,
            "#   {}: start {:.3} {unit}, range [{:.3}, {:.3}] {unit} ({limits}){}{}",
            b.name,
            b.start * scale,
            b.lo * scale,
            b.hi * scale,
            bound(b.max_velocity, &format!("v {unit}/s")),
            bound(b.max_acceleration, &format!("a {unit}/s2"))
        );
    }
    let _ = writeln!(
        t,
        "# Record data with\n#   sylva record {} THIS_FILE --out data.csv --noise q=2e-5,tau=0.2%\n",
        s.model
    );
    let _ = writeln!(
        t,
        "description = \"identification trajectory: {} harmonics of {} Hz, condition number {:.2}\"\n",
        d.harmonics, d.base_hz, d.condition
    );
    let _ = writeln!(
        t,
        "[simulation]\nduration = {:?}      # s, {} period(s) of 1/base_hz\nstep = {:?}\n\
         integrator = \"rk4\"\nsample_rate = {:?}\n",
        s.duration, periods, s.step, s.sample_rate
    );
    let mut deg = Vec::new();
    let mut si = Vec::new();
    for j in &d.joints {
        if j.band.revolute {
            deg.push(format!("{} = {:?}", j.band.name, j.band.start.to_degrees()));
        } else {
            si.push(format!("{} = {:?}", j.band.name, j.band.start));
        }
    }
    for (name, v, revolute) in &s.initial_other {
        if *revolute {
            deg.push(format!("{name} = {:?}", v.to_degrees()));
        } else {
            si.push(format!("{name} = {v:?}"));
        }
    }
    let _ = writeln!(t, "[initial]");
    if !deg.is_empty() {
        let _ = writeln!(t, "q_deg = {{ {} }}", deg.join(", "));
    }
    if !si.is_empty() {
        let _ = writeln!(t, "q = {{ {} }}", si.join(", "));
    }
    let _ = writeln!(
        t,
        "\n[controller]\nkind = \"pd-gravity\"\n# gravity feed-forward along the reference, passive joints hanging at rest\n\
         feedforward = \"gravity\"\npassive_nominal = \"equilibrium\""
    );
    for j in &d.joints {
        let f = &j.fourier;
        let offset = if j.band.revolute {
            format!("offset_deg = {:?}", f.offset.to_degrees())
        } else {
            format!("offset = {:?}", f.offset)
        };
        let unit = if j.band.revolute { "rad/s" } else { "m/s" };
        let _ = writeln!(
            t,
            "\n[controller.joints.{}]\nzeta = 1.0\nfrequency_hz = {:?}\n# a, b in {unit}\n\
             fourier = {{ base_hz = {:?}, {offset}, a = {}, b = {} }}",
            j.band.name,
            s.pd_hz,
            f.base_hz,
            list(&j.decimals.0),
            list(&j.decimals.1)
        );
    }
    t
}
