//! Evaluation of a case: end-point path → inverse kinematics → 3-DOF inverse
//! dynamics (Eq. 19) → actuator forces, flows and pressures (Eq. 24–35).

use super::hydraulics::{
    OperatingPoint, Verdict, cylinder_point, motor_point, valve_flow, verdict,
};
use super::ik::Arm;
use super::task::{Actuator, Case, Cylinder, Drive, Setup};
use super::trajectory::{Path, V3};
use std::fmt;
use sylva_codegen::{Dynamics, JointKind};

/// Length, moment arm dx/dq and rate of a cylinder at arm pose `q`, rate `qd`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CylinderState {
    /// Length x = |p_b − p_a| between the mounting points, m.
    pub length: f64,
    /// dx/dq of the driven joint, m/rad (m/m for a prismatic joint).
    pub arm: f64,
    /// ẋ = dx/dq · q̇, m/s.
    pub rate: f64,
}

/// Cylinder kinematics: `x = |p_b − p_a|` with p_a fixed in the parent link
/// of `joint` and p_b in the link moved by it; `dx/dq = e · (a × (p_b − o))`
/// (revolute, axis a through o) or `e · a` (prismatic), e = (p_b − p_a)/x.
/// `q` and `qd` are the free coordinates of `dynamics`, `coordinate` the one
/// of `joint`.
pub fn cylinder_state(
    dynamics: &Dynamics,
    joint: usize,
    coordinate: usize,
    cyl: &Cylinder,
    q: &[f64],
    qd: &[f64],
) -> CylinderState {
    let m = dynamics.machine();
    let poses = dynamics.body_poses(q);
    let pa = match m.joints[joint].parent {
        Some(p) => poses[p].point(cyl.parent_point),
        None => cyl.parent_point,
    };
    let pose = &poses[joint];
    let pb = pose.point(cyl.link_point);
    let d: V3 = std::array::from_fn(|k| pb[k] - pa[k]);
    let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let ax = m.joints[joint].axis;
    let a: V3 = std::array::from_fn(|i| (0..3).map(|j| pose.rotation[i][j] * ax[j]).sum());
    let dp: V3 = match m.joints[joint].kind {
        JointKind::Revolute => {
            let r: V3 = std::array::from_fn(|k| pb[k] - pose.origin[k]);
            [
                a[1] * r[2] - a[2] * r[1],
                a[2] * r[0] - a[0] * r[2],
                a[0] * r[1] - a[1] * r[0],
            ]
        }
        JointKind::Prismatic => a,
    };
    let arm = (0..3).map(|k| d[k] * dp[k]).sum::<f64>() / length;
    CylinderState {
        length,
        arm,
        rate: arm * qd[coordinate],
    }
}

/// Time series of one actuator along a case.
#[derive(Clone, Debug)]
pub struct ActuatorSeries {
    /// Actuator name.
    pub name: String,
    /// Cylinder length x (m) or, for a motor, the joint angle (rad).
    pub position: Vec<f64>,
    /// ẋ (m/s) or motor shaft speed n q̇ (rad/s).
    pub rate: Vec<f64>,
    /// dx/dq (m/rad) or the gear ratio n.
    pub arm: Vec<f64>,
    /// Cylinder force f (N, > 0 pushes) or motor torque τ / n (N m).
    pub force: Vec<f64>,
    /// Q, Δp, Δp_v, power at every sample.
    pub points: Vec<OperatingPoint>,
    /// Valve capacity Q_v = c √Δp_v at every sample, m³/s.
    pub capacity: Vec<f64>,
    /// The valve's verdict along the case.
    pub verdict: Verdict,
}

/// Everything computed along one case.
#[derive(Clone, Debug)]
pub struct CaseResult {
    /// Case name.
    pub name: String,
    /// Sample times, s.
    pub t: Vec<f64>,
    /// End-point position, velocity, acceleration (base frame).
    pub p: Vec<V3>,
    /// End-point velocity, m/s.
    pub v: Vec<V3>,
    /// End-point acceleration, m/s².
    pub a: Vec<V3>,
    /// Joint positions (arm coordinate order), rad or m.
    pub q: Vec<[f64; 3]>,
    /// Joint rates.
    pub qd: Vec<[f64; 3]>,
    /// Joint accelerations.
    pub qdd: Vec<[f64; 3]>,
    /// Joint torques/forces from inverse dynamics, N m or N.
    pub tau: Vec<[f64; 3]>,
    /// Per actuator (setup order).
    pub actuators: Vec<ActuatorSeries>,
    /// Σ mechanical power (Eq. 35 without losses), W.
    pub power: Vec<f64>,
    /// Power drawn from the constant-pressure supply, p_op Σ |Q|, W.
    pub supply_power: Vec<f64>,
}

impl CaseResult {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

/// A failure part-way along a case (an unreachable or singular point).
#[derive(Clone, Debug, PartialEq)]
pub struct RunError {
    /// Case name.
    pub case: String,
    /// Time, s.
    pub time: f64,
    /// End-point target there, m.
    pub point: V3,
    /// What went wrong.
    pub message: String,
    /// How to fix it.
    pub help: String,
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "case `{}`, t = {:.3} s, end-point ({:.3}, {:.3}, {:.3}) m: {}\n  help: {}",
            self.case,
            self.time,
            self.point[0],
            self.point[1],
            self.point[2],
            self.message,
            self.help
        )
    }
}

impl std::error::Error for RunError {}

/// Per-actuator columns collected along a case.
#[derive(Default)]
struct Columns {
    position: Vec<f64>,
    rate: Vec<f64>,
    arm: Vec<f64>,
    force: Vec<f64>,
    points: Vec<OperatingPoint>,
}

/// Largest difference between the joint values of a sample and their
/// prediction from the previous sample (q + q̇ step) before the path is taken
/// to jump between inverse-kinematics branches, rad or m.
const MAX_JUMP: f64 = 0.25;
/// Smallest singular value of the position Jacobian accepted, m/rad.
const MIN_SINGULAR: f64 = 1e-3;

/// Evaluates one case of a setup. `progress(k, n)` is called per sample.
pub fn run_case(
    setup: &Setup,
    case: &Case,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<CaseResult, RunError> {
    let arm: Arm = setup.arm();
    let dynamics = Dynamics::new(setup.machine_for(case));
    let path = Path::new(&case.waypoints);
    let samples = path.sample(case.step);
    let n = samples.len();
    let fail = |s: &super::trajectory::Sample, message: String, help: &str| RunError {
        case: case.name.clone(),
        time: s.t,
        point: s.p,
        message,
        help: help.into(),
    };
    let mut out = CaseResult {
        name: case.name.clone(),
        t: Vec::with_capacity(n),
        p: Vec::with_capacity(n),
        v: Vec::with_capacity(n),
        a: Vec::with_capacity(n),
        q: Vec::with_capacity(n),
        qd: Vec::with_capacity(n),
        qdd: Vec::with_capacity(n),
        tau: Vec::with_capacity(n),
        actuators: Vec::new(),
        power: Vec::with_capacity(n),
        supply_power: Vec::with_capacity(n),
    };
    let mut series: Vec<Columns> = setup.actuators.iter().map(|_| Columns::default()).collect();
    let mut reference = case.waypoint_joints[0];
    let mut predicted = reference;
    for (k, s) in samples.iter().enumerate() {
        progress(k, n);
        let q = arm.solve(s.p, &reference).map_err(|e| {
            fail(
                s,
                format!("out of reach: {e}"),
                "move the way-points so that the path between them stays within the workspace",
            )
        })?;
        if k > 0 {
            let names = arm.names();
            if let Some(j) = (0..3).find(|&j| (q[j] - predicted[j]).abs() > MAX_JUMP) {
                return Err(fail(
                    s,
                    format!(
                        "the inverse kinematics jumps: `{}` changes by {:.1} deg in one step of {} s (the arm switches configuration)",
                        names[j],
                        (q[j] - reference[j]).to_degrees(),
                        case.step
                    ),
                    "the path passes a singular pose or a joint limit; move the way-points or add one to steer around it",
                ));
            }
        }
        let sv = arm.min_singular_value(&q);
        if sv < MIN_SINGULAR {
            return Err(fail(
                s,
                format!(
                    "the arm is at a singular pose (smallest singular value of the Jacobian {sv:.2e} m/rad, arm stretched or folded)"
                ),
                "keep the path away from the boundary of the workspace",
            ));
        }
        let singular = || {
            fail(
                s,
                "the Jacobian is singular here".into(),
                "keep the path away from the workspace boundary",
            )
        };
        let qd = arm.rates(&q, s.v).ok_or_else(singular)?;
        let qdd = arm.accelerations(&q, &qd, s.a).ok_or_else(singular)?;
        let tau_v = dynamics.inverse_dynamics(&q, &qd, &qdd);
        let tau = [tau_v[0], tau_v[1], tau_v[2]];
        let mut p_sum = 0.0;
        let mut flow_sum = 0.0;
        for (a, ser) in setup.actuators.iter().zip(&mut series) {
            let (pos, rate, arm_v, force, pt) = actuator_point(&dynamics, a, setup, &q, &qd, &tau);
            if let Drive::Cylinder(_) = a.drive
                && arm_v.abs() < 1e-6
            {
                return Err(fail(
                    s,
                    format!(
                        "cylinder `{}` is at a dead point (moment arm {arm_v:.2e} m/rad): its line passes through the joint axis",
                        a.name
                    ),
                    "move its mounting points (parent_point, link_point) so the cylinder line passes beside the joint axis",
                ));
            }
            p_sum += pt.power;
            flow_sum += pt.flow.abs();
            ser.position.push(pos);
            ser.rate.push(rate);
            ser.arm.push(arm_v);
            ser.force.push(force);
            ser.points.push(pt);
        }
        let finite = q
            .iter()
            .chain(&qd)
            .chain(&qdd)
            .chain(&tau)
            .all(|x| x.is_finite());
        if !finite {
            return Err(fail(
                s,
                "a non-finite joint value or torque".into(),
                "check the model and the way-points",
            ));
        }
        out.t.push(s.t);
        out.p.push(s.p);
        out.v.push(s.v);
        out.a.push(s.a);
        out.q.push(q);
        out.qd.push(qd);
        out.qdd.push(qdd);
        out.tau.push(tau);
        out.power.push(p_sum);
        out.supply_power.push(setup.supply.pressure * flow_sum);
        reference = q;
        if let Some(next) = samples.get(k + 1) {
            predicted = std::array::from_fn(|j| q[j] + qd[j] * (next.t - s.t));
        }
    }
    progress(n, n);
    for (
        a,
        Columns {
            position,
            rate,
            arm: arm_v,
            force,
            points,
        },
    ) in setup.actuators.iter().zip(series)
    {
        let path: Vec<(f64, OperatingPoint)> =
            out.t.iter().copied().zip(points.iter().copied()).collect();
        let verdict = verdict(a.valve.c, &path);
        let capacity = points
            .iter()
            .map(|p| valve_flow(a.valve.c, p.valve_drop))
            .collect();
        out.actuators.push(ActuatorSeries {
            name: a.name.clone(),
            position,
            rate,
            arm: arm_v,
            force,
            points,
            capacity,
            verdict,
        });
    }
    Ok(out)
}

/// Position, rate, arm, force and operating point of one actuator.
fn actuator_point(
    dynamics: &Dynamics,
    a: &Actuator,
    setup: &Setup,
    q: &[f64; 3],
    qd: &[f64; 3],
    tau: &[f64; 3],
) -> (f64, f64, f64, f64, OperatingPoint) {
    let c = a.coordinate;
    match a.drive {
        Drive::Motor {
            displacement,
            gear_ratio,
        } => (
            q[c],
            gear_ratio * qd[c],
            gear_ratio,
            tau[c] / gear_ratio,
            motor_point(tau[c], qd[c], displacement, gear_ratio, &setup.supply),
        ),
        Drive::Cylinder(cyl) => {
            let st = cylinder_state(dynamics, a.joint, c, &cyl, q, qd);
            let pt = cylinder_point(tau[c], qd[c], st.arm, cyl.area(), &setup.supply);
            (st.length, st.rate, st.arm, tau[c] / st.arm, pt)
        }
    }
}
