//! Controllers: the set-point PD controller with gravity feed-forward of the
//! paper (Eq. 37–38, Fig. 8) and open-loop torque inputs.

use crate::{DimensionError, Model, Role};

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

/// Set-point PD controller with a constant feed-forward (Eq. 38):
/// τ_i = k_p,i (q_d,i − q_i) − k_v,i q̇_i + τ_ff,i. Coordinates with zero
/// gains and zero feed-forward get no torque.
#[derive(Clone, Debug, PartialEq)]
pub struct PdGravity {
    /// Desired position per coordinate (rad or m).
    pub setpoint: Vec<f64>,
    /// Position gain per coordinate (N m/rad or N/m); 0 where not controlled.
    pub kp: Vec<f64>,
    /// Velocity gain per coordinate (N m s/rad or N s/m).
    pub kv: Vec<f64>,
    /// Constant feed-forward per coordinate (N m or N).
    pub feedforward: Vec<f64>,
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
}

impl Controller for PdGravity {
    fn torque(&mut self, _t: f64, q: &[f64], qd: &[f64], tau_out: &mut [f64]) {
        for (i, tau) in tau_out.iter_mut().enumerate() {
            *tau =
                self.kp[i] * (self.setpoint[i] - q[i]) - self.kv[i] * qd[i] + self.feedforward[i];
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
    fn piecewise_linear_interpolates_and_holds() {
        let s = Signal::piecewise_linear(vec![(1.0, 0.0), (2.0, 10.0), (4.0, -10.0)]);
        assert_eq!(s.value(0.0), 0.0);
        assert_eq!(s.value(1.5), 5.0);
        assert_eq!(s.value(2.0), 10.0);
        assert_eq!(s.value(3.0), 0.0);
        assert_eq!(s.value(9.0), -10.0);
    }
}
