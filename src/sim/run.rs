//! Running a simulation and recording its trajectory.

use super::integrate::{Method, Stats, integrate, sample_count};
use super::scenario::Setup;
use super::system::MechanicalSystem;
use super::{Controller, SimError};
use crate::{JointType, Model, Role};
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
    let n = model.dof();
    crate::check_len("q0", q0.len(), n)?;
    crate::check_len("qd0", qd0.len(), n)?;
    // preallocate the samples (up to 2^20; beyond that the vectors grow)
    let capacity = sample_count(0.0, duration, sample_period).min(1 << 20);
    let mut traj = Trajectory::new(model, capacity);
    let mut x: Vec<f64> = q0.iter().chain(qd0).copied().collect();
    let mut tau = vec![0.0; n];
    let start = Instant::now();
    let mut sys = MechanicalSystem::new(model, controller);
    let stats = {
        let mut record = |sys: &mut MechanicalSystem<'_>, t: f64, x: &[f64]| {
            sys.torque(t, x, &mut tau);
            traj.t.push(t);
            for i in 0..n {
                traj.q[i].push(x[i]);
                traj.qd[i].push(x[n + i]);
                traj.tau[i].push(tau[i]);
            }
            progress(t);
            Ok(())
        };
        integrate(
            &mut sys,
            method,
            0.0,
            duration,
            &mut x,
            sample_period,
            &mut record,
        )?
    };
    Ok(Outcome {
        trajectory: traj,
        stats,
        wall_time_s: start.elapsed().as_secs_f64(),
        duration,
    })
}

impl Setup {
    /// Runs the scenario on `model` (the model it was resolved against).
    pub fn run(
        &self,
        model: &dyn Model,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Outcome, SimError> {
        let mut controller = self.controller.clone();
        simulate(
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
