//! Controllers: the PD controller with gravity feed-forward of the paper
//! (Eq. 37–38, Fig. 8) on set-points or on finite-Fourier-series reference
//! trajectories, and open-loop torque inputs.

use super::system::LaneController;
use crate::{DimensionError, Lanes, Model, Role};

/// Computes the generalized force on every coordinate from time and state.
///
/// Integrators call it at every stage of every step (and again at the output
/// samples), so it should be a function of `(t, q, q̇)`; keep any internal
/// state you add consistent with that. `tau_out` has one entry per
/// coordinate; write 0 where nothing acts (passive and spring–damper
/// coordinates normally move under their own joint forces only).
pub trait Controller {
    /// Writes τ(t, q, q̇) into `tau_out`.
    fn torque(&mut self, t: f64, q: &[f64], qd: &[f64], tau_out: &mut [f64]);
}

/// No input at all: every coordinate moves freely.
#[derive(Clone, Copy, Debug, Default)]
pub struct Free;

impl Controller for Free {
    fn torque(&mut self, _t: f64, _q: &[f64], _qd: &[f64], tau_out: &mut [f64]) {
        tau_out.fill(0.0);
    }
}

/// Gains of Eq. 37: k_p = (2πν)² m_ii, k_v = 4πζν m_ii. Returns `(kp, kv)`.
pub fn eq37_gains(m_ii: f64, zeta: f64, frequency_hz: f64) -> (f64, f64) {
    let w = 2.0 * std::f64::consts::PI * frequency_hz;
    (w * w * m_ii, 2.0 * zeta * w * m_ii)
}

/// A finite Fourier series reference (Swevers et al. 1997), periodic with
/// period 1/`base_hz`:
///
/// q(t) = q₀ + Σₖ a_k/(ω k) sin(ω k t) − b_k/(ω k) cos(ω k t), ω = 2π `base_hz`,
///
/// so q̇(t) = Σₖ a_k cos(ω k t) + b_k sin(ω k t): `a` and `b` are velocity
/// amplitudes (rad/s or m/s).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Fourier {
    /// Base frequency, Hz.
    pub base_hz: f64,
    /// Coefficients a_k, k = 1…K (rad/s or m/s).
    pub a: Vec<f64>,
    /// Coefficients b_k, k = 1…K (same length as `a`).
    pub b: Vec<f64>,
    /// Offset q₀ (rad or m).
    pub offset: f64,
}

impl Fourier {
    /// Position, velocity and acceleration at `t` (allocation-free).
    pub fn eval(&self, t: f64) -> [f64; 3] {
        let w = 2.0 * std::f64::consts::PI * self.base_hz;
        let (mut p, mut v, mut acc) = (self.offset, 0.0, 0.0);
        for (k, (a, b)) in self.a.iter().zip(&self.b).enumerate() {
            let wk = w * (k + 1) as f64;
            let (s, c) = (wk * t).sin_cos();
            p += (a * s - b * c) / wk;
            v += a * c + b * s;
            acc += wk * (b * c - a * s);
        }
        [p, v, acc]
    }

    /// Position at `t`.
    pub fn position(&self, t: f64) -> f64 {
        self.eval(t)[0]
    }

    /// Period 1/`base_hz`, s.
    pub fn period(&self) -> f64 {
        1.0 / self.base_hz
    }
}

/// A feed-forward sampled along a time-varying reference: `values[k]` (one
/// entry per coordinate) at t = k·`dt`, interpolated by Catmull–Rom cubics
/// (C¹) and held before 0 and after the last sample.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FeedforwardPath {
    /// Sample interval, s.
    pub dt: f64,
    /// Samples, `values[k][coordinate]`.
    pub values: Vec<Vec<f64>>,
}

impl FeedforwardPath {
    /// True without samples (the constant feed-forward applies).
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Value of coordinate `i` at time `t` (allocation-free).
    pub fn value(&self, t: f64, i: usize) -> f64 {
        let n = self.values.len();
        if n == 0 {
            return 0.0;
        }
        let x = if self.dt > 0.0 { t / self.dt } else { 0.0 };
        if n == 1 || x <= 0.0 || !x.is_finite() {
            return self.values[if x.is_finite() && x > 0.0 { n - 1 } else { 0 }][i];
        }
        if x >= (n - 1) as f64 {
            return self.values[n - 1][i];
        }
        let k = x.floor() as usize; // 0 ≤ k < n − 1
        let u = x - k as f64;
        let at = |j: isize| self.values[j.clamp(0, n as isize - 1) as usize][i];
        let k = k as isize;
        let (p0, p1, p2, p3) = (at(k - 1), at(k), at(k + 1), at(k + 2));
        0.5 * (2.0 * p1
            + (p2 - p0) * u
            + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * u * u
            + (3.0 * (p1 - p2) + p3 - p0) * u * u * u)
    }
}

/// PD controller with feed-forward (Eq. 38):
/// τ_i = k_p,i (q_d,i − q_i) + k_v,i (q̇_d,i − q̇_i) + τ_ff,i, where q_d is a
/// constant set-point (q̇_d = 0) or a [`Fourier`] reference trajectory, and
/// τ_ff is constant or sampled along the reference ([`FeedforwardPath`]).
/// Coordinates with zero gains and zero feed-forward get no torque.
#[derive(Clone, Debug, PartialEq)]
pub struct PdGravity {
    /// Desired position per coordinate (rad or m); for a coordinate with a
    /// reference trajectory, its value at t = 0.
    pub setpoint: Vec<f64>,
    /// Position gain per coordinate (N m/rad or N/m); 0 where not controlled.
    pub kp: Vec<f64>,
    /// Velocity gain per coordinate (N m s/rad or N s/m).
    pub kv: Vec<f64>,
    /// Constant feed-forward per coordinate (N m or N).
    pub feedforward: Vec<f64>,
    /// Reference trajectory per coordinate (`None`: hold the set-point); an
    /// empty vector means set-points everywhere.
    pub reference: Vec<Option<Fourier>>,
    /// Feed-forward along the references; when not empty it replaces
    /// `feedforward`.
    pub feedforward_path: FeedforwardPath,
}

impl PdGravity {
    /// The gravity feed-forward Ĝ of Fig. 8: G evaluated once at `q_nominal`
    /// (the set-point with nominal values of the other coordinates), kept on
    /// the actuated coordinates and 0 elsewhere.
    pub fn gravity_feedforward(
        model: &dyn Model,
        q_nominal: &[f64],
    ) -> Result<Vec<f64>, DimensionError> {
        let mut g = vec![0.0; model.dof()];
        model.gravity(q_nominal, &mut g)?;
        for (i, gi) in g.iter_mut().enumerate() {
            if model.coordinate(i).map(|c| c.role) != Some(Role::Actuated) {
                *gi = 0.0;
            }
        }
        Ok(g)
    }

    /// Desired position and velocity of coordinate `i` at `t`.
    pub fn desired(&self, t: f64, i: usize) -> (f64, f64) {
        match self.reference.get(i) {
            Some(Some(f)) => {
                let [p, v, _] = f.eval(t);
                (p, v)
            }
            _ => (self.setpoint[i], 0.0),
        }
    }
}

impl Controller for PdGravity {
    fn torque(&mut self, t: f64, q: &[f64], qd: &[f64], tau_out: &mut [f64]) {
        for (i, tau) in tau_out.iter_mut().enumerate() {
            let (q_des, v_des) = self.desired(t, i);
            let ff = if self.feedforward_path.is_empty() {
                self.feedforward[i]
            } else {
                self.feedforward_path.value(t, i)
            };
            *tau = self.kp[i] * (q_des - q[i]) + self.kv[i] * (v_des - qd[i]) + ff;
        }
    }
}

/// One sine term of a [`Signal`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sine {
    /// Amplitude (N m or N).
    pub amplitude: f64,
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Phase, rad.
    pub phase: f64,
}

/// A time series: constant + piecewise linear + sines (each part optional).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Signal {
    /// Constant part.
    pub constant: f64,
    /// Breakpoints `(t, value)` with strictly increasing `t`, interpolated
    /// linearly and held at the end values outside; empty for none.
    pub points: Vec<(f64, f64)>,
    /// Sine terms.
    pub sines: Vec<Sine>,
}

impl Signal {
    /// A constant signal.
    pub fn constant(value: f64) -> Self {
        Signal {
            constant: value,
            ..Signal::default()
        }
    }

    /// A piecewise-linear signal through `points`.
    pub fn piecewise_linear(points: Vec<(f64, f64)>) -> Self {
        Signal {
            points,
            ..Signal::default()
        }
    }

    /// Value at time `t` (allocation-free).
    pub fn value(&self, t: f64) -> f64 {
        let mut v = self.constant;
        if let (Some(first), Some(last)) = (self.points.first(), self.points.last()) {
            v += if t <= first.0 {
                first.1
            } else if t >= last.0 {
                last.1
            } else {
                // first index with time > t; 1 ≤ k < len here
                let k = self.points.partition_point(|p| p.0 <= t);
                let (t0, v0) = self.points[k - 1];
                let (t1, v1) = self.points[k];
                v0 + (v1 - v0) * (t - t0) / (t1 - t0)
            };
        }
        for s in &self.sines {
            v += s.amplitude * (2.0 * std::f64::consts::PI * s.frequency_hz * t + s.phase).sin();
        }
        v
    }
}

/// Open-loop inputs: a [`Signal`] per coordinate (or none).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OpenLoop {
    /// Input of each coordinate, in model order.
    pub signals: Vec<Option<Signal>>,
}

impl OpenLoop {
    /// No inputs on `dof` coordinates.
    pub fn none(dof: usize) -> Self {
        OpenLoop {
            signals: vec![None; dof],
        }
    }

    /// Adds the inputs at `t` to `tau`.
    pub fn add_to(&self, t: f64, tau: &mut [f64]) {
        for (tau, s) in tau.iter_mut().zip(&self.signals) {
            if let Some(s) = s {
                *tau += s.value(t);
            }
        }
    }
}

impl Controller for OpenLoop {
    fn torque(&mut self, t: f64, _q: &[f64], _qd: &[f64], tau_out: &mut [f64]) {
        tau_out.fill(0.0);
        self.add_to(t, tau_out);
    }
}

/// What a scenario file describes: an optional PD controller plus open-loop
/// inputs added on top.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioController {
    /// `[controller] kind = "pd-gravity"`, if given.
    pub pd: Option<PdGravity>,
    /// `[inputs]`, added to the controller's output.
    pub inputs: OpenLoop,
}

impl Controller for ScenarioController {
    fn torque(&mut self, t: f64, q: &[f64], qd: &[f64], tau_out: &mut [f64]) {
        match &mut self.pd {
            Some(pd) => pd.torque(t, q, qd, tau_out),
            None => tau_out.fill(0.0),
        }
        self.inputs.add_to(t, tau_out);
    }
}

/// PD controllers with constant set-points and constant feed-forward, one
/// per lane ([`PdGravity`] without reference trajectories, feed-forward
/// path or inputs): τ = k_p (q_d − q) + k_v (0 − q̇) + τ_ff on all lanes at
/// once, each lane bit for bit its `PdGravity`.
#[derive(Clone, Debug, PartialEq)]
pub struct LanePd<const N: usize, const L: usize> {
    setpoint: [Lanes<L>; N],
    kp: [Lanes<L>; N],
    kv: [Lanes<L>; N],
    feedforward: [Lanes<L>; N],
}

impl<const N: usize, const L: usize> LanePd<N, L> {
    /// The lanes of `controllers` (lane l from `controllers[l]`), if each
    /// is a set-point PD as above with `N` coordinates; `None` otherwise.
    pub fn from_scenarios(controllers: &[ScenarioController; L]) -> Option<Self> {
        let mut out = LanePd {
            setpoint: [Lanes::splat(0.0); N],
            kp: [Lanes::splat(0.0); N],
            kv: [Lanes::splat(0.0); N],
            feedforward: [Lanes::splat(0.0); N],
        };
        for (l, c) in controllers.iter().enumerate() {
            let pd = c.pd.as_ref()?;
            let simple = c.inputs.signals.iter().all(Option::is_none)
                && pd.reference.iter().all(Option::is_none)
                && pd.feedforward_path.is_empty();
            let arr = |v: &[f64]| <[f64; N]>::try_from(v).ok();
            if !simple {
                return None;
            }
            Lanes::set_lane(&mut out.setpoint, l, &arr(&pd.setpoint)?);
            Lanes::set_lane(&mut out.kp, l, &arr(&pd.kp)?);
            Lanes::set_lane(&mut out.kv, l, &arr(&pd.kv)?);
            Lanes::set_lane(&mut out.feedforward, l, &arr(&pd.feedforward)?);
        }
        Some(out)
    }
}

impl<const N: usize, const L: usize> LaneController<N, L> for LanePd<N, L> {
    #[inline(always)]
    fn torque(&mut self, _t: f64, q: &[Lanes<L>; N], qd: &[Lanes<L>; N]) -> [Lanes<L>; N] {
        let zero = Lanes::splat(0.0);
        let mut tau = [zero; N];
        for i in 0..N {
            tau[i] = self.kp[i] * (self.setpoint[i] - q[i])
                + self.kv[i] * (zero - qd[i])
                + self.feedforward[i];
        }
        tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_ii_gains_follow_from_eq37() {
        // Table II: kp = 93 997, kv = 199 469 for swing at nu = 0.15 Hz, zeta = 1:
        // both give the same m_ii = 105 820 kg m^2.
        let m = 93_997.0 / (2.0 * std::f64::consts::PI * 0.15_f64).powi(2);
        let (kp, kv) = eq37_gains(m, 1.0, 0.15);
        assert!((kp - 93_997.0).abs() < 1e-6);
        assert!((kv - 199_469.0).abs() / 199_469.0 < 1e-4, "{kv}");
    }

    #[test]
    fn fourier_derivatives_match_finite_differences() {
        let f = Fourier {
            base_hz: 0.13,
            a: vec![0.2, -0.05, 0.11],
            b: vec![-0.07, 0.3, 0.01],
            offset: 0.4,
        };
        let h = 1e-5;
        for t in [0.0, 0.7, 3.1, 7.69] {
            let [p, v, a] = f.eval(t);
            let [pp, vp, _] = f.eval(t + h);
            let [pm, vm, _] = f.eval(t - h);
            assert!((v - (pp - pm) / (2.0 * h)).abs() < 1e-8, "{t}");
            assert!((a - (vp - vm) / (2.0 * h)).abs() < 1e-8, "{t}");
            // periodic
            assert!((p - f.position(t + f.period())).abs() < 1e-12);
        }
    }

    #[test]
    fn feedforward_path_interpolates_cubics_exactly_inside() {
        // Catmull–Rom reproduces quadratics between interior samples
        let g = |t: f64| 1.0 + 2.0 * t - 0.5 * t * t;
        let path = FeedforwardPath {
            dt: 0.25,
            values: (0..9).map(|k| vec![g(k as f64 * 0.25)]).collect(),
        };
        for t in [0.3, 0.9, 1.26, 1.7] {
            assert!((path.value(t, 0) - g(t)).abs() < 1e-12, "{t}");
        }
        assert_eq!(path.value(-1.0, 0), g(0.0));
        assert_eq!(path.value(5.0, 0), g(2.0));
        assert_eq!(path.value(0.5, 0), g(0.5));
    }

    #[test]
    fn piecewise_linear_interpolates_and_holds() {
        let s = Signal::piecewise_linear(vec![(1.0, 0.0), (2.0, 10.0), (4.0, -10.0)]);
        assert_eq!(s.value(0.0), 0.0);
        assert_eq!(s.value(1.5), 5.0);
        assert_eq!(s.value(2.0), 10.0);
        assert_eq!(s.value(3.0), 0.0);
        assert_eq!(s.value(9.0), -10.0);
    }
}
