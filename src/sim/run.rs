//! Running a simulation and recording its trajectory.

use super::fixed::{WithFixed, with_fixed};
use super::integrate::{Method, Stats, integrate, integrate_rk4_fixed, sample_count};
use super::scenario::Setup;
use super::system::{FixedSystem, MechanicalSystem};
use super::{Controller, SimError};
use crate::{FixedModel, JointType, Model, Role};
use std::time::Instant;

/// Recorded samples, one series per coordinate (SI units).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// Coordinate names, model order.
    pub names: Vec<String>,
    /// Revolute or prismatic, per coordinate.
    pub joints: Vec<JointType>,
    /// Role per coordinate.
    pub roles: Vec<Role>,
    /// Sample times, s.
    pub t: Vec<f64>,
    /// Positions `q[coordinate][sample]` (rad or m).
    pub q: Vec<Vec<f64>>,
    /// Velocities (rad/s or m/s).
    pub qd: Vec<Vec<f64>>,
    /// Generalized forces applied by the controller and inputs (N m or N).
    pub tau: Vec<Vec<f64>>,
}

impl Trajectory {
    fn new(model: &dyn Model, capacity: usize) -> Self {
        let n = model.dof();
        let coords: Vec<_> = (0..n).filter_map(|i| model.coordinate(i)).collect();
        let series = || (0..n).map(|_| Vec::with_capacity(capacity)).collect();
        Trajectory {
            names: coords.iter().map(|c| c.name.to_string()).collect(),
            joints: coords.iter().map(|c| c.joint).collect(),
            roles: coords.iter().map(|c| c.role).collect(),
            t: Vec::with_capacity(capacity),
            q: series(),
            qd: series(),
            tau: series(),
        }
    }

    /// Empty, with room for the samples of a run of `duration` every
    /// `sample_period` (up to 2^20; beyond that the vectors grow).
    pub(crate) fn for_run(model: &dyn Model, duration: f64, sample_period: f64) -> Self {
        let capacity = sample_count(0.0, duration, sample_period).min(1 << 20);
        Trajectory::new(model, capacity)
    }

    pub(crate) fn push(&mut self, t: f64, q: &[f64], qd: &[f64], tau: &[f64]) {
        self.t.push(t);
        for (i, ((q, qd), tau)) in q.iter().zip(qd).zip(tau).enumerate() {
            self.q[i].push(*q);
            self.qd[i].push(*qd);
            self.tau[i].push(*tau);
        }
    }

    /// Index of a coordinate by name.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True without samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

/// A finished run.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Samples.
    pub trajectory: Trajectory,
    /// Integrator statistics.
    pub stats: Stats,
    /// Wall-clock time of the integration (recording included), s.
    pub wall_time_s: f64,
    /// Simulated time, s.
    pub duration: f64,
    /// True if the run took the fixed-size path of a built-in model (RK4
    /// on stack arrays, see [`simulate`]), false for the `dyn Model` path.
    pub fixed_size: bool,
    /// Scenarios that shared its SIMD group in
    /// [`run_batch`](super::run_batch) (padding included): 1 for a run on
    /// its own.
    pub lanes: usize,
}

impl Outcome {
    /// Simulated seconds per wall-clock second.
    pub fn real_time_factor(&self) -> f64 {
        if self.wall_time_s > 0.0 {
            self.duration / self.wall_time_s
        } else {
            f64::INFINITY
        }
    }
}

/// Simulates `model` under `controller` from (q0, q̇0) for `duration`
/// seconds, recording every `sample_period`. `progress` is called with the
/// simulated time at every sample. Samples are preallocated, so the loop
/// allocates nothing beyond what the model does.
///
/// With [`Method::Rk4`] on a built-in (generated) model, the run takes the
/// fixed-size path: [`FixedSystem`] and
/// [`integrate_rk4_fixed`], stack
/// arrays and no dynamic dispatch per step, with results identical bit for
/// bit to [`simulate_generic`]. Everything else (interpreted models, other
/// integrators) runs through [`simulate_generic`].
#[allow(clippy::too_many_arguments)]
pub fn simulate(
    model: &dyn Model,
    controller: &mut dyn Controller,
    method: &Method,
    duration: f64,
    sample_period: f64,
    q0: &[f64],
    qd0: &[f64],
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, SimError> {
    let mut controller = DynController(controller);
    let run = Run {
        method,
        duration,
        sample_period,
        q0,
        qd0,
        progress,
    };
    simulate_with(model, &mut controller, run)
}

/// [`simulate`] through the `dyn Model` path only, for every model and
/// integrator: the reference the fixed-size path is tested against.
#[allow(clippy::too_many_arguments)]
pub fn simulate_generic(
    model: &dyn Model,
    controller: &mut dyn Controller,
    method: &Method,
    duration: f64,
    sample_period: f64,
    q0: &[f64],
    qd0: &[f64],
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, SimError> {
    let run = Run {
        method,
        duration,
        sample_period,
        q0,
        qd0,
        progress,
    };
    run.generic(model, controller)
}

/// `&mut dyn Controller` as a sized controller type.
struct DynController<'c>(&'c mut dyn Controller);

impl Controller for DynController<'_> {
    #[inline]
    fn torque(&mut self, t: f64, q: &[f64], qd: &[f64], tau_out: &mut [f64]) {
        self.0.torque(t, q, qd, tau_out)
    }
}

/// The arguments of a run besides model and controller.
struct Run<'a, 'p> {
    method: &'a Method,
    duration: f64,
    sample_period: f64,
    q0: &'a [f64],
    qd0: &'a [f64],
    progress: &'p mut dyn FnMut(f64),
}

impl Run<'_, '_> {
    /// Checks the initial state and preallocates the samples.
    fn trajectory(&self, model: &dyn Model) -> Result<Trajectory, SimError> {
        let n = model.dof();
        crate::check_len("q0", self.q0.len(), n)?;
        crate::check_len("qd0", self.qd0.len(), n)?;
        Ok(Trajectory::for_run(
            model,
            self.duration,
            self.sample_period,
        ))
    }

    fn generic(
        self,
        model: &dyn Model,
        controller: &mut dyn Controller,
    ) -> Result<Outcome, SimError> {
        let mut traj = self.trajectory(model)?;
        let n = model.dof();
        let progress = self.progress;
        let mut x: Vec<f64> = self.q0.iter().chain(self.qd0).copied().collect();
        let mut tau = vec![0.0; n];
        let start = Instant::now();
        let mut sys = MechanicalSystem::new(model, controller);
        let mut record = |sys: &mut MechanicalSystem<'_>, t: f64, x: &[f64]| {
            sys.torque(t, x, &mut tau);
            traj.push(t, &x[..n], &x[n..], &tau);
            progress(t);
            Ok(())
        };
        let stats = integrate(
            &mut sys,
            self.method,
            0.0,
            self.duration,
            &mut x,
            self.sample_period,
            &mut record,
        )?;
        Ok(Outcome {
            trajectory: traj,
            stats,
            wall_time_s: start.elapsed().as_secs_f64(),
            duration: self.duration,
            fixed_size: false,
            lanes: 1,
        })
    }
}

/// The fixed-size RK4 run of a built-in model under controller `C`.
struct FixedRun<'a, 'p, 'c, C: Controller> {
    run: Run<'a, 'p>,
    step: f64,
    controller: &'c mut C,
}

impl<C: Controller> WithFixed for FixedRun<'_, '_, '_, C> {
    type Output = Result<Outcome, SimError>;

    fn run<M: FixedModel<N> + Model, const N: usize>(self, model: &M) -> Self::Output {
        let FixedRun {
            run,
            step,
            controller,
        } = self;
        let mut traj = run.trajectory(model)?;
        let mut q: [f64; N] = *crate::as_array("q0", run.q0)?;
        let mut qd: [f64; N] = *crate::as_array("qd0", run.qd0)?;
        let progress = run.progress;
        let start = Instant::now();
        let mut sys = FixedSystem::new(model, controller);
        let mut record =
            |sys: &mut FixedSystem<'_, M, C, N>, t: f64, q: &[f64; N], qd: &[f64; N]| {
                let tau = sys.torque(t, q, qd);
                traj.push(t, q, qd, &tau);
                progress(t);
                Ok(())
            };
        let stats = integrate_rk4_fixed(
            &mut sys,
            step,
            0.0,
            run.duration,
            &mut q,
            &mut qd,
            run.sample_period,
            &mut record,
        )?;
        Ok(Outcome {
            trajectory: traj,
            stats,
            wall_time_s: start.elapsed().as_secs_f64(),
            duration: run.duration,
            fixed_size: true,
            lanes: 1,
        })
    }
}

/// [`simulate`] with a controller of static type `C` (inlined in the
/// fixed-size path).
fn simulate_with<C: Controller>(
    model: &dyn Model,
    controller: &mut C,
    run: Run<'_, '_>,
) -> Result<Outcome, SimError> {
    let (run, controller) = match *run.method {
        Method::Rk4 { step } => match with_fixed(
            model,
            FixedRun {
                run,
                step,
                controller,
            },
        ) {
            Ok(outcome) => return outcome,
            Err(back) => (back.run, back.controller),
        },
        _ => (run, controller),
    };
    run.generic(model, controller)
}

impl Setup {
    /// Runs the scenario on `model` (the model it was resolved against),
    /// through [`simulate`]'s fixed-size path where it applies (with the
    /// scenario's controller inlined).
    pub fn run(
        &self,
        model: &dyn Model,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Outcome, SimError> {
        let mut controller = self.controller.clone();
        let run = Run {
            method: &self.method,
            duration: self.duration,
            sample_period: self.sample_period,
            q0: &self.q0,
            qd0: &self.qd0,
            progress,
        };
        simulate_with(model, &mut controller, run)
    }

    /// [`Setup::run`] through the `dyn Model` path only ([`simulate_generic`]).
    pub fn run_generic(
        &self,
        model: &dyn Model,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Outcome, SimError> {
        let mut controller = self.controller.clone();
        simulate_generic(
            model,
            &mut controller,
            &self.method,
            self.duration,
            self.sample_period,
            &self.q0,
            &self.qd0,
            progress,
        )
    }
}
