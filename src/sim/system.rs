//! First-order systems ẋ = f(t, x) and the mechanical one built from a
//! [`Model`] and a [`Controller`].

use super::SimError;
use super::controller::Controller;
use super::integrate::{FixedOde, FixedOdeLanes};
use crate::{FixedModel, Lanes, Model};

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

/// The same system for a generated model used through [`FixedModel`]:
/// stack arrays all the way, no dimension checks and no dynamic dispatch in
/// the loop (with a concrete controller type `C`, the controller is inlined
/// too). `sylva::sim::simulate` uses it with [`integrate_rk4_fixed`] for the
/// built-in models; as an [`OdeSystem`] it runs under every integrator.
///
/// [`integrate_rk4_fixed`]: super::integrate::integrate_rk4_fixed
pub struct FixedSystem<'a, M: FixedModel<N>, C: Controller + ?Sized, const N: usize> {
    model: &'a M,
    controller: &'a mut C,
}

impl<'a, M: FixedModel<N>, C: Controller + ?Sized, const N: usize> FixedSystem<'a, M, C, N> {
    /// Couples a generated model with a controller.
    pub fn new(model: &'a M, controller: &'a mut C) -> Self {
        FixedSystem { model, controller }
    }

    /// The controller's generalized forces at (t, q, q̇).
    #[inline]
    pub fn torque(&mut self, t: f64, q: &[f64; N], qd: &[f64; N]) -> [f64; N] {
        let mut tau = [0.0; N];
        self.controller.torque(t, q, qd, &mut tau);
        tau
    }
}

impl<M: FixedModel<N>, C: Controller + ?Sized, const N: usize> FixedOde<N>
    for FixedSystem<'_, M, C, N>
{
    #[inline]
    fn acceleration(&mut self, t: f64, q: &[f64; N], qd: &[f64; N]) -> Result<[f64; N], SimError> {
        let tau = self.torque(t, q, qd);
        Ok(self.model.forward_dynamics(q, qd, &tau))
    }
}

impl<M: FixedModel<N>, C: Controller + ?Sized, const N: usize> OdeSystem
    for FixedSystem<'_, M, C, N>
{
    fn dim(&self) -> usize {
        2 * N
    }

    fn derivative(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), SimError> {
        crate::check_len("x", x.len(), 2 * N)?;
        crate::check_len("dx", dx.len(), 2 * N)?;
        let q: &[f64; N] = crate::as_array("x", &x[..N])?;
        let qd: &[f64; N] = crate::as_array("x", &x[N..])?;
        let qdd = self.acceleration(t, q, qd)?;
        dx[..N].copy_from_slice(qd);
        dx[N..].copy_from_slice(&qdd);
        Ok(())
    }
}

/// [`FixedSystem`] for `L` states at once, one per lane, each under its own
/// controller ([`LaneController`]); the forward dynamics runs once for all
/// lanes ([`FixedModel::forward_dynamics_lanes`]).
pub struct LaneSystem<'a, M: FixedModel<N>, C: LaneController<N, L>, const N: usize, const L: usize>
{
    model: &'a M,
    controllers: &'a mut C,
}

impl<'a, M: FixedModel<N>, C: LaneController<N, L>, const N: usize, const L: usize>
    LaneSystem<'a, M, C, N, L>
{
    /// Couples a generated model with the lanes' controllers.
    pub fn new(model: &'a M, controllers: &'a mut C) -> Self {
        LaneSystem { model, controllers }
    }

    /// Each lane's controller forces at (t, q, q̇) of its lane.
    #[inline(always)]
    pub fn torque(&mut self, t: f64, q: &[Lanes<L>; N], qd: &[Lanes<L>; N]) -> [Lanes<L>; N] {
        self.controllers.torque(t, q, qd)
    }
}

impl<M: FixedModel<N>, C: LaneController<N, L>, const N: usize, const L: usize> FixedOdeLanes<N, L>
    for LaneSystem<'_, M, C, N, L>
{
    #[inline(always)]
    fn acceleration(&mut self, t: f64, q: &[Lanes<L>; N], qd: &[Lanes<L>; N]) -> [Lanes<L>; N] {
        let tau = self.torque(t, q, qd);
        self.model.forward_dynamics_lanes(q, qd, &tau)
    }
}

/// The controllers of `L` lanes: lane l's forces from lane l's state, bit
/// for bit what that lane's [`Controller`] would give.
pub trait LaneController<const N: usize, const L: usize> {
    /// Forces at (t, q, q̇), lane by lane.
    fn torque(&mut self, t: f64, q: &[Lanes<L>; N], qd: &[Lanes<L>; N]) -> [Lanes<L>; N];
}

/// Any controllers, one per lane, called lane by lane.
impl<C: Controller, const N: usize, const L: usize> LaneController<N, L> for [C; L] {
    #[inline(always)]
    fn torque(&mut self, t: f64, q: &[Lanes<L>; N], qd: &[Lanes<L>; N]) -> [Lanes<L>; N] {
        let mut tau = [Lanes::splat(0.0); N];
        for (l, c) in self.iter_mut().enumerate() {
            let mut lane = [0.0; N];
            c.torque(t, &Lanes::lane(q, l), &Lanes::lane(qd, l), &mut lane);
            Lanes::set_lane(&mut tau, l, &lane);
        }
        tau
    }
}
