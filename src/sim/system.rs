//! First-order systems ẋ = f(t, x) and the mechanical one built from a
//! [`Model`] and a [`Controller`].

use super::SimError;
use super::controller::Controller;
use crate::{FixedModel, Model};

/// A first-order system ẋ = f(t, x) that the integrators advance.
pub trait OdeSystem {
    /// Length of the state vector.
    fn dim(&self) -> usize;
    /// Writes f(t, x) into `dx` (both of length [`dim`](Self::dim)).
    fn derivative(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), SimError>;
}

/// Equations of motion M q̈ + V + G + F = τ(t, q, q̇) as a first-order system
/// with state x = [q; q̇]. The torque buffer is allocated once, so
/// [`derivative`](OdeSystem::derivative) allocates nothing beyond what the
/// model itself does (generated models: nothing).
pub struct MechanicalSystem<'a> {
    model: &'a dyn Model,
    controller: &'a mut dyn Controller,
    tau: Vec<f64>,
}

impl<'a> MechanicalSystem<'a> {
    /// Couples a model with a controller.
    pub fn new(model: &'a dyn Model, controller: &'a mut dyn Controller) -> Self {
        let n = model.dof();
        MechanicalSystem {
            model,
            controller,
            tau: vec![0.0; n],
        }
    }

    /// The model.
    pub fn model(&self) -> &'a dyn Model {
        self.model
    }

    /// Number of coordinates (half the state length).
    pub fn dof(&self) -> usize {
        self.tau.len()
    }

    /// The controller's generalized forces at (t, x), written to `tau`.
    pub fn torque(&mut self, t: f64, x: &[f64], tau: &mut [f64]) {
        let n = self.tau.len();
        self.controller.torque(t, &x[..n], &x[n..], tau);
    }
}

impl OdeSystem for MechanicalSystem<'_> {
    fn dim(&self) -> usize {
        2 * self.tau.len()
    }

    fn derivative(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), SimError> {
        let n = self.tau.len();
        let (q, qd) = x.split_at(n);
        self.controller.torque(t, q, qd, &mut self.tau);
        let (dq, dqd) = dx.split_at_mut(n);
        dq.copy_from_slice(qd);
        self.model.forward_dynamics(q, qd, &self.tau, dqd)?;
        Ok(())
    }
}

/// The same system for a generated model used through [`FixedModel`]: stack
/// arrays all the way, no dimension checks in the loop. Used by the
/// benchmarks to measure the dispatch cost of the `dyn Model` path.
pub struct FixedSystem<'a, M: FixedModel<N>, const N: usize> {
    model: &'a M,
    controller: &'a mut dyn Controller,
}

impl<'a, M: FixedModel<N>, const N: usize> FixedSystem<'a, M, N> {
    /// Couples a generated model with a controller.
    pub fn new(model: &'a M, controller: &'a mut dyn Controller) -> Self {
        FixedSystem { model, controller }
    }
}

impl<M: FixedModel<N>, const N: usize> OdeSystem for FixedSystem<'_, M, N> {
    fn dim(&self) -> usize {
        2 * N
    }

    fn derivative(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), SimError> {
        let q: &[f64; N] = crate::as_array("x", &x[..N])?;
        let qd: &[f64; N] = crate::as_array("x", &x[N..])?;
        let mut tau = [0.0; N];
        self.controller.torque(t, q, qd, &mut tau);
        let qdd = self.model.forward_dynamics(q, qd, &tau);
        dx[..N].copy_from_slice(qd);
        dx[N..].copy_from_slice(&qdd);
        Ok(())
    }
}
