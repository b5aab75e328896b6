//! Valve sizing (paper section 5): the hydraulic equations against hand
//! calculations, inverse kinematics round trips, the inverse dynamics along a
//! path against the work–energy balance, the verdict against its own
//! minimum c, and the errors of bad task files.

use std::f64::consts::PI;
use std::path::PathBuf;
use sylva::valve::hydraulics::{Supply, cylinder_point, motor_point, valve_flow, verdict};
use sylva::valve::ik::Arm;
use sylva::valve::run::cylinder_state;
use sylva::valve::task::Drive;
use sylva::valve::trajectory::{Path, Waypoint};
use sylva::valve::{Setup, Task, run};
use sylva_codegen::{Dynamics, Machine};

fn repo(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn feric(variant: &str) -> Machine {
    let m = sylva_codegen::load_machine(&repo("model/feric.toml")).expect("feric.toml parses");
    if variant == "feric8" {
        m
    } else {
        m.variant(variant).expect("variant")
    }
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * (1.0 + b.abs())
}

/// A small task: FERIC cylinders of tasks/feric-slope20.toml, one case.
fn task_text(valve: &str, supply: &str, case: &str) -> String {
    format!(
        r#"
description = "test"
step = 0.01
[terrain]
slope_roll_deg = 20.0
[supply]
{supply}
line_loss = 0.1
[valve]
{valve}
[actuator.swing]
kind = "motor"
displacement_cc = 160.0
gear_ratio = 200.0
[actuator.boom]
kind = "cylinder"
parent_point = [0.45, 0.0, -1.0]
link_point = [1.1, -0.3, 0.0]
bore_mm = 180.0
rod_mm = 100.0
[actuator.stick]
kind = "cylinder"
parent_point = [1.5, 0.6, 0.0]
link_point = [-0.6, 0.0, 0.0]
bore_mm = 160.0
rod_mm = 90.0
{case}
"#
    )
}

const CASE: &str = r#"
[[case]]
name = "lift"
payload = { link = "head", mass = 450.0, com = [1.5, 0.0, 0.0] }
waypoints = [
  { t = 0.0, position = [1.64, 5.91, 0.6] },
  { t = 2.0, position = [1.50, 5.12, 3.0] },
  { t = 3.5, position = [-0.69, 4.83, 3.3] },
]
"#;

fn setup(text: &str) -> Result<Setup, String> {
    let task = Task::parse(text, "test.toml").map_err(|e| e.to_string())?;
    task.resolve(&feric("feric3")).map_err(|e| e.to_string())
}

// ---------------------------------------------------------------------------
// Eq. 24–33 by hand

#[test]
fn cylinder_equations_match_a_hand_calculation() {
    // bore 160 mm, rod 90 mm: A_p = pi 0.16^2/4 = 0.020106193 m^2,
    // A_r = pi (0.16^2 - 0.09^2)/4 = 0.013744468 m^2, average A = 0.016925330 m^2.
    let a = 0.016925330;
    let supply = Supply {
        pressure: 21e6,
        line_loss: 0.1,
    };
    // tau = 60 kN m through a 0.5 m/rad arm at 0.2 rad/s:
    // f = 120 000 N, xdot = 0.1 m/s,
    // Q = A xdot = 1.6925330e-3 m^3/s (Eq. 25), dp = f/A = 7.0899650e6 Pa (Eq. 28),
    // dp_v = 0.9 (21e6 - 7.0899650e6) = 1.2519032e7 Pa (Eq. 31 less 10 %),
    // P = |f xdot| = 12 000 W (Eq. 34).
    let p = cylinder_point(60e3, 0.2, 0.5, a, &supply);
    assert!(close(p.flow, 1.6925330e-3, 1e-7), "Q = {}", p.flow);
    assert!(
        close(p.load_pressure, 7.0899650e6, 1e-7),
        "dp = {}",
        p.load_pressure
    );
    assert!(
        close(p.valve_drop, 1.2519032e7, 1e-7),
        "dp_v = {}",
        p.valve_drop
    );
    assert!(close(p.power, 12_000.0, 1e-12), "P = {}", p.power);
    // Eq. 33 with c = 3e-6: Q_v = 3e-6 sqrt(1.2519032e7) = 1.0614673e-2 m^3/s
    assert!(close(valve_flow(3e-6, p.valve_drop), 1.0614673e-2, 1e-7));
    // pulling (negative torque, retracting): the same magnitudes, Q and dp negative
    let n = cylinder_point(-60e3, -0.2, 0.5, a, &supply);
    assert!(close(n.flow, -1.6925330e-3, 1e-7) && close(n.load_pressure, -7.0899650e6, 1e-7));
    assert!(close(n.valve_drop, 1.2519032e7, 1e-7));
    // c_min = |Q| / sqrt(dp_v) = 4.7835662e-7
    let v = verdict(3e-6, &[(0.0, p)]);
    assert!(v.pass && close(v.c_min.unwrap(), 4.7835662e-7, 1e-7));
    assert!(close(v.margin, 1.0614673e-2 - 1.6925330e-3, 1e-7));
}

#[test]
fn motor_equations_match_a_hand_calculation() {
    // D = 160 cm^3/rev = 160e-6 / (2 pi) = 2.5464791e-5 m^3/rad, n = 200
    let d = 2.5464791e-5;
    let supply = Supply {
        pressure: 21e6,
        line_loss: 0.1,
    };
    // tau = 30 kN m at 0.5 rad/s: Q = D n qdot = 2.5464791e-3 m^3/s (Eq. 26),
    // dp = tau / (n D) = 30e3 / 5.0929582e-3 = 5.8904862e6 Pa (Eq. 29),
    // dp_v = 0.9 (21e6 - 5.8904862e6) = 1.3598562e7 Pa (Eq. 32 less 10 %).
    let p = motor_point(30e3, 0.5, d, 200.0, &supply);
    assert!(close(p.flow, 2.5464791e-3, 1e-7), "Q = {}", p.flow);
    assert!(
        close(p.load_pressure, 5.8904862e6, 1e-7),
        "dp = {}",
        p.load_pressure
    );
    assert!(
        close(p.valve_drop, 1.3598562e7, 1e-7),
        "dp_v = {}",
        p.valve_drop
    );
    assert!(close(p.power, 15_000.0, 1e-12));
    // c_min = 2.5464791e-3 / sqrt(1.3598562e7) = 6.9054759e-7
    let v = verdict(1e-6, &[(0.0, p)]);
    assert!(v.pass && close(v.c_min.unwrap(), 6.9054759e-7, 1e-7));
    let v = verdict(6.9e-7, &[(0.0, p)]);
    assert!(!v.pass && v.margin < 0.0);
}

#[test]
fn load_pressure_at_the_supply_is_infeasible_for_any_valve() {
    let supply = Supply {
        pressure: 10e6,
        line_loss: 0.1,
    };
    let ok = cylinder_point(1e3, 0.1, 0.5, 0.01, &supply);
    // f = 2e5 N on 0.01 m^2: 20 MPa > 10 MPa
    let bad = cylinder_point(1e5, 0.0, 0.5, 0.01, &supply);
    assert!(bad.valve_drop < 0.0);
    let v = verdict(1.0, &[(0.0, ok), (1.5, bad)]);
    assert!(!v.pass && v.c_min.is_none());
    let inf = v.infeasible.expect("infeasible");
    assert_eq!(inf.time, 1.5);
    assert!(close(inf.load_pressure, 20e6, 1e-12));
}

#[test]
fn task_units_are_converted_as_documented() {
    let s = setup(&task_text(
        "rated_flow_lpm = 400.0\nrated_drop_bar = 35.0",
        "pressure_mpa = 21.0",
        CASE,
    ))
    .unwrap();
    // c = (400 / 60000 m^3/s) / sqrt(35e5 Pa) = 3.5634832e-6
    for a in &s.actuators {
        assert!(
            close(a.valve.c, 3.5634832e-6, 1e-7),
            "{}: c = {}",
            a.name,
            a.valve.c
        );
    }
    assert_eq!(s.supply.pressure, 21e6);
    let names: Vec<&str> = s.actuators.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, ["swing", "boom", "stick"]);
    match s.actuators[0].drive {
        Drive::Motor {
            displacement,
            gear_ratio,
        } => {
            assert!(close(displacement, 2.5464791e-5, 1e-7));
            assert_eq!(gear_ratio, 200.0);
        }
        _ => panic!("swing is a motor"),
    }
    match s.actuators[2].drive {
        // 160/90 mm: average area 0.016925330 m^2 (hand calculation above)
        Drive::Cylinder(c) => assert!(close(c.area(), 0.016925330, 1e-7)),
        _ => panic!("stick is a cylinder"),
    }
    // the 3-joint arm: base and Hooke locked, gravity rolled 20 deg
    assert_eq!(s.machine.dof(), 3);
    let g = 9.80665;
    let want = [
        0.0,
        -g * 20f64.to_radians().sin(),
        -g * 20f64.to_radians().cos(),
    ];
    for (got, want) in s.machine.gravity.iter().zip(want) {
        assert!((got - want).abs() < 1e-12, "{:?}", s.machine.gravity);
    }
}

// ---------------------------------------------------------------------------
// Kinematics

#[test]
fn default_end_point_is_the_hooke_point_of_the_paper_geometry() {
    let s = setup(&task_text("c = 3e-6", "pressure_mpa = 21.0", CASE)).unwrap();
    assert_eq!(s.machine.joints[s.end_body].name, "pin");
    let arm = s.arm();
    // by hand from the MDH rows of model/feric.toml at q = 0: swing a = 0.6,
    // d = 1.9; boom a = 0.3 at 55 deg; stick a = 5.2, -59 deg; pin a = 5.0
    let d = |x: f64| x.to_radians();
    let x = 0.6 + 0.3 + 5.2 * d(55.0).cos() + 5.0 * d(-4.0).cos();
    let z = 1.9 + 5.2 * d(55.0).sin() + 5.0 * d(-4.0).sin();
    let p = arm.forward(&[0.0; 3]);
    assert!(
        (p[0] - x).abs() < 1e-12 && p[1].abs() < 1e-12 && (p[2] - z).abs() < 1e-12,
        "{p:?}"
    );
    // swing by 90 deg about the vertical axis at x = 0.6 turns it to +y
    let p = arm.forward(&[d(90.0), 0.0, 0.0]);
    assert!(
        (p[0] - 0.6).abs() < 1e-12 && (p[1] - (x - 0.6)).abs() < 1e-12,
        "{p:?}"
    );
}

struct Lcg(u64);
impl Lcg {
    fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn random_pose(arm: &Arm, r: &mut Lcg) -> [f64; 3] {
    let lim = arm.limits();
    std::array::from_fn(|k| {
        let (lo, hi) = lim[k].unwrap_or((-PI, PI));
        // stay 5 % inside the limits
        lo + (0.05 + 0.9 * r.unit()) * (hi - lo)
    })
}

fn round_trip(arm: &Arm, trials: usize) {
    let mut r = Lcg(7);
    let mut done = 0;
    while done < trials {
        let q = random_pose(arm, &mut r);
        if arm.min_singular_value(&q) < 0.2 {
            continue; // near the stretched/folded arm two branches meet
        }
        let p = arm.forward(&q);
        // a reference near the true pose selects its branch
        let reference = [q[0] + 0.05, q[1] - 0.05, q[2] + 0.05];
        let s = arm
            .solve(p, &reference)
            .unwrap_or_else(|e| panic!("{p:?} from {q:?}: {e}"));
        for k in 0..3 {
            assert!((s[k] - q[k]).abs() < 1e-8, "q {q:?} -> p {p:?} -> {s:?}");
        }
        let back = arm.forward(&s);
        assert!((0..3).all(|k| (back[k] - p[k]).abs() < 1e-9));
        done += 1;
    }
}

#[test]
fn closed_form_ik_round_trips_random_reachable_points() {
    let s = setup(&task_text("c = 3e-6", "pressure_mpa = 21.0", CASE)).unwrap();
    let arm = s.arm();
    assert_eq!(arm.method().as_str(), "closed-form");
    round_trip(&arm, 300);
}

#[test]
fn newton_ik_round_trips_random_reachable_points() {
    let s = setup(&task_text("c = 3e-6", "pressure_mpa = 21.0", CASE)).unwrap();
    let arm = s.arm().newton_only();
    assert_eq!(arm.method().as_str(), "newton");
    round_trip(&arm, 100);
}

#[test]
fn skewed_arm_falls_back_to_newton_and_round_trips() {
    // stick axis tilted 10 deg from the boom axis: no closed form
    let text = std::fs::read_to_string(repo("model/feric.toml")).unwrap();
    let text = text.replacen("a = 5.2\nalpha_deg = 0.0", "a = 5.2\nalpha_deg = 10.0", 1);
    assert!(text.contains("alpha_deg = 10.0"));
    let m = sylva_codegen::parse_machine(&text, "skewed.toml")
        .unwrap()
        .variant("feric3")
        .unwrap();
    let arm = Arm::new(Dynamics::new(m), 6, [0.0; 3]).unwrap();
    assert_eq!(arm.method().as_str(), "newton");
    round_trip(&arm, 60);
}

#[test]
fn jacobian_matches_finite_differences() {
    let s = setup(&task_text("c = 3e-6", "pressure_mpa = 21.0", CASE)).unwrap();
    let arm = s.arm();
    let mut r = Lcg(3);
    for _ in 0..20 {
        let q = random_pose(&arm, &mut r);
        let j = arm.jacobian(&q);
        for c in 0..3 {
            let h = 1e-6;
            let mut qp = q;
            let mut qm = q;
            qp[c] += h;
            qm[c] -= h;
            let (a, b) = (arm.forward(&qp), arm.forward(&qm));
            for row in 0..3 {
                let fd = (a[row] - b[row]) / (2.0 * h);
                assert!(
                    (fd - j[row][c]).abs() < 1e-6,
                    "J[{row}][{c}] = {} vs {fd}",
                    j[row][c]
                );
            }
        }
    }
}

#[test]
fn cylinder_length_and_moment_arm_match_the_plane_geometry() {
    let s = setup(&task_text("c = 3e-6", "pressure_mpa = 21.0", CASE)).unwrap();
    let d = Dynamics::new(s.machine.clone());
    let boom = &s.actuators[1];
    let Drive::Cylinder(cyl) = boom.drive else {
        panic!()
    };
    for qb in [-60.0f64, -20.0, 0.0, 15.0] {
        let q = [0.3, qb.to_radians(), -0.4];
        let st = cylinder_state(&d, boom.joint, 1, &cyl, &q, &[0.0, 1.0, 0.0]);
        // arm plane, origin at the boom foot pin: base mount (0.15, -1.0),
        // rod mount (1.1, -0.3) in boom axes turned by 55 deg + q
        let th = (55.0 + qb).to_radians();
        let b = (
            1.1 * th.cos() + 0.3 * th.sin(),
            1.1 * th.sin() - 0.3 * th.cos(),
        );
        let x = ((b.0 - 0.15).powi(2) + (b.1 + 1.0).powi(2)).sqrt();
        assert!((st.length - x).abs() < 1e-12, "x = {} vs {x}", st.length);
        // dx/dq by a central difference of the hand formula
        let len = |th: f64| {
            let b = (
                1.1 * th.cos() + 0.3 * th.sin(),
                1.1 * th.sin() - 0.3 * th.cos(),
            );
            ((b.0 - 0.15).powi(2) + (b.1 + 1.0).powi(2)).sqrt()
        };
        let fd = (len(th + 1e-6) - len(th - 1e-6)) / 2e-6;
        assert!((st.arm - fd).abs() < 1e-7, "arm = {} vs {fd}", st.arm);
        assert_eq!(st.rate, st.arm);
    }
}

// ---------------------------------------------------------------------------
// Trajectories and the pipeline

#[test]
fn quintic_path_passes_the_way_points_with_continuous_derivatives() {
    let w = |t: f64, p: [f64; 3]| Waypoint {
        t,
        position: p,
        velocity: None,
    };
    let pts = [
        w(0.0, [0.0, 0.0, 0.0]),
        w(1.0, [1.0, 2.0, 0.5]),
        w(2.5, [2.0, 1.0, 0.5]),
        w(4.0, [0.0, 0.0, 1.0]),
    ];
    let path = Path::new(&pts);
    for p in &pts {
        let s = path.at(p.t);
        assert!((0..3).all(|k| (s.p[k] - p.position[k]).abs() < 1e-12));
    }
    // at rest at both ends; y turns at t = 1 (0 -> 2 -> 1): v_y = 0 there;
    // z dwells from t = 1 to 2.5: v_z = 0 at both
    let (a, b) = (path.at(0.0), path.at(4.0));
    assert!(
        a.v.iter()
            .chain(&b.v)
            .chain(&a.a)
            .chain(&b.a)
            .all(|x| x.abs() < 1e-12)
    );
    assert!(
        path.at(1.0).v[1].abs() < 1e-12
            && path.at(1.0).v[2].abs() < 1e-12
            && path.at(2.5).v[2].abs() < 1e-12
    );
    // x is monotone through t = 1: Catmull-Rom slope (2 - 0) / (2.5 - 0)
    assert!((path.at(1.0).v[0] - 0.8).abs() < 1e-12);
    // continuity across way-points and v, a = derivatives of p
    let h = 1e-5;
    for t in [1.0, 2.5] {
        let (l, r) = (path.at(t - 1e-9), path.at(t + 1e-9));
        assert!((0..3).all(|k| (l.v[k] - r.v[k]).abs() < 1e-6 && (l.a[k] - r.a[k]).abs() < 1e-6));
    }
    for i in 1..40 {
        let t = 0.1 * f64::from(i) - 0.013;
        let (m, s, p) = (path.at(t - h), path.at(t), path.at(t + h));
        for k in 0..3 {
            assert!(((p.p[k] - m.p[k]) / (2.0 * h) - s.v[k]).abs() < 1e-7);
            assert!(((p.v[k] - m.v[k]) / (2.0 * h) - s.a[k]).abs() < 1e-6);
        }
    }
    let samples = path.sample(0.3);
    assert_eq!(samples.first().unwrap().t, 0.0);
    assert_eq!(samples.last().unwrap().t, 4.0);
}

#[test]
fn joint_rates_and_accelerations_are_the_derivatives_of_the_joint_path() {
    let s = setup(&task_text("c = 3e-6", "pressure_mpa = 21.0", CASE)).unwrap();
    let r = &run(&s, &mut |_, _| {}).unwrap()[0];
    // central differences of q(t) and qd(t) on the 10 ms grid
    let dt = 0.01;
    let mut worst: f64 = 0.0;
    for k in (1..r.len() - 1).step_by(7) {
        for j in 0..3 {
            let qd = (r.q[k + 1][j] - r.q[k - 1][j]) / (2.0 * dt);
            let qdd = (r.qd[k + 1][j] - r.qd[k - 1][j]) / (2.0 * dt);
            assert!(
                (qd - r.qd[k][j]).abs() < 2e-4,
                "t {} joint {j}: qd {} vs {qd}",
                r.t[k],
                r.qd[k][j]
            );
            worst = worst.max((qdd - r.qdd[k][j]).abs());
        }
    }
    assert!(worst < 5e-3, "qdd differs from d(qd)/dt by {worst}");
}

#[test]
fn inverse_dynamics_along_the_path_satisfies_the_work_energy_balance() {
    // end the case moving: the work of the actuators = T(end) + U(end) - U(start)
    let case = r#"
[[case]]
name = "moving"
payload = { mass = 450.0, com = [1.5, 0.0, 0.0] }
step = 0.002
waypoints = [
  { t = 0.0, position = [1.64, 5.91, 0.6] },
  { t = 2.0, position = [1.50, 5.12, 3.0] },
  { t = 3.0, position = [0.2, 5.0, 3.3], velocity = [-1.0, -0.2, 0.3] },
]
"#;
    let s = setup(&task_text("c = 3e-6", "pressure_mpa = 21.0", case)).unwrap();
    let r = &run(&s, &mut |_, _| {}).unwrap()[0];
    let mut work = 0.0;
    for k in 1..r.len() {
        let p = |i: usize| (0..3).map(|j| r.tau[i][j] * r.qd[i][j]).sum::<f64>();
        work += 0.5 * (p(k) + p(k - 1)) * (r.t[k] - r.t[k - 1]);
    }
    let d = Dynamics::new(s.machine_for(&s.cases[0]));
    let n = r.len() - 1;
    let energy =
        |i: usize| d.kinetic_energy(&r.q[i], &r.qd[i]) + d.gravity_potential_energy(&r.q[i]);
    let change = energy(n) - energy(0);
    let t_end = d.kinetic_energy(&r.q[n], &r.qd[n]);
    assert!(t_end > 300.0, "the case ends moving: T = {t_end} J");
    assert!(
        (work - change).abs() < 2e-5 * change.abs().max(1e4),
        "work {work} J vs energy change {change} J"
    );
    // Eq. 34: the power of each actuator is |tau qdot| = |f xdot|
    for (a, ser) in s.actuators.iter().zip(&r.actuators) {
        for k in (0..r.len()).step_by(50) {
            let c = a.coordinate;
            assert!(close(
                ser.points[k].power,
                (r.tau[k][c] * r.qd[k][c]).abs(),
                1e-9
            ));
            if let Drive::Cylinder(_) = a.drive {
                assert!(close(
                    ser.points[k].power,
                    (ser.force[k] * ser.rate[k]).abs(),
                    1e-9
                ));
            }
        }
    }
}

#[test]
fn static_hold_on_the_slope_matches_the_potential_gradient() {
    // resting at one point: tau = dU/dq with U from gravity rolled by 20 deg
    // (g = (0, -g sin 20, -g cos 20), written out here), f = tau / (dx/dq)
    let case = r#"
[[case]]
name = "hold"
waypoints = [
  { t = 0.0, position = [1.64, 5.91, 0.6] },
  { t = 0.05, position = [1.64, 5.91, 0.6] },
]
"#;
    let s = setup(&task_text("c = 3e-6", "pressure_mpa = 21.0", case)).unwrap();
    let r = &run(&s, &mut |_, _| {}).unwrap()[0];
    let mut m = s.machine_for(&s.cases[0]);
    let g = 9.80665;
    m.gravity = [
        0.0,
        -g * 20f64.to_radians().sin(),
        -g * 20f64.to_radians().cos(),
    ];
    let d = Dynamics::new(m.clone());
    let q = r.q[0];
    let u = |q: &[f64; 3]| {
        let all = d.joint_positions(q);
        let coms = sylva_codegen::com_positions(&m, &all);
        -coms
            .iter()
            .zip(&m.joints)
            .map(|(c, j)| {
                j.body.mass * (c[0] * m.gravity[0] + c[1] * m.gravity[1] + c[2] * m.gravity[2])
            })
            .sum::<f64>()
    };
    for c in 0..3 {
        let h = 1e-6;
        let (mut qp, mut qm) = (q, q);
        qp[c] += h;
        qm[c] -= h;
        let dudq = (u(&qp) - u(&qm)) / (2.0 * h);
        assert!(
            (r.tau[0][c] - dudq).abs() < 1e-4 * dudq.abs().max(1.0),
            "joint {c}: tau {} vs dU/dq {dudq}",
            r.tau[0][c]
        );
    }
    // the slope loads the swing: without it the vertical swing axis carries no torque
    assert!(r.tau[0][0].abs() > 1e3, "swing torque {}", r.tau[0][0]);
    // no motion: no flow, full valve drop minus the load
    for ser in &r.actuators {
        assert!(ser.points[0].flow.abs() < 1e-12);
        assert!(close(
            ser.points[0].valve_drop,
            0.9 * (21e6 - ser.points[0].load_pressure.abs()),
            1e-12
        ));
    }
}

#[test]
fn verdict_flips_when_c_drops_below_the_reported_minimum() {
    let s = setup(&task_text("c = 3e-6", "pressure_mpa = 21.0", CASE)).unwrap();
    let r = run(&s, &mut |_, _| {}).unwrap();
    for (k, a) in s.actuators.iter().enumerate() {
        let c_min = r[0].actuators[k].verdict.c_min.expect("feasible");
        assert!(c_min > 0.0);
        let with = |c: f64| {
            let valve = format!("c = {c:e}");
            let s = setup(&task_text(&valve, "pressure_mpa = 21.0", CASE)).unwrap();
            run(&s, &mut |_, _| {}).unwrap()[0].actuators[k].verdict
        };
        let above = with(c_min * (1.0 + 1e-9));
        let below = with(c_min * (1.0 - 1e-9));
        assert!(above.pass, "{}: c just above c_min must pass", a.name);
        assert!(!below.pass, "{}: c just below c_min must fail", a.name);
        assert!(below.margin < 0.0 && above.margin > -1e-12);
    }
}

#[test]
fn too_low_supply_pressure_is_reported_infeasible() {
    let s = setup(&task_text("c = 3e-6", "pressure_mpa = 5.0", CASE)).unwrap();
    let r = run(&s, &mut |_, _| {}).unwrap();
    let boom = &r[0].actuators[1].verdict;
    assert!(!boom.pass && boom.c_min.is_none() && boom.infeasible.is_some());
}

#[test]
fn shipped_task_passes_with_margins_under_the_valve_curve() {
    let task = Task::from_file(repo("tasks/feric-slope20.toml")).unwrap();
    let s = task.resolve(&feric("feric3")).unwrap();
    assert_eq!(s.cases.len(), 2);
    let r = run(&s, &mut |_, _| {}).unwrap();
    for c in &r {
        for a in &c.actuators {
            assert!(
                a.verdict.pass,
                "case {} valve {}: {:?}",
                c.name, a.name, a.verdict
            );
            // on the path: |Q| <= c sqrt(dp_v) everywhere
            assert!(
                a.points
                    .iter()
                    .zip(&a.capacity)
                    .all(|(p, q)| p.flow.abs() <= *q)
            );
        }
    }
    // the full 8-dof model gives the same (base and Hooke locked at 0)
    let s8 = task.resolve(&feric("feric8")).unwrap();
    assert_eq!(s8.locked, ["bounce", "pitch", "roll", "pin", "head"]);
    let r8 = run(&s8, &mut |_, _| {}).unwrap();
    for (a, b) in r[0].tau.iter().zip(&r8[0].tau) {
        assert!((0..3).all(|j| (a[j] - b[j]).abs() < 1e-6 * (1.0 + a[j].abs())));
    }
}

// ---------------------------------------------------------------------------
// Bad input

fn err(text: &str) -> String {
    match setup(text) {
        Ok(_) => panic!("expected an error"),
        Err(e) => e,
    }
}

#[test]
fn unreachable_way_point_names_the_time_and_the_point() {
    let case = r#"
[[case]]
name = "far"
waypoints = [
  { t = 0.0, position = [1.64, 5.91, 0.6] },
  { t = 2.5, position = [14.0, 0.0, 2.0] },
]
"#;
    let e = err(&task_text("c = 3e-6", "pressure_mpa = 21.0", case));
    assert!(e.contains("test.toml:"), "{e}");
    assert!(
        e.contains("t = 2.5 s")
            && e.contains("(14.000, 0.000, 2.000)")
            && e.contains("out of reach"),
        "{e}"
    );
    assert!(e.contains("stretched arm reaches"), "{e}");
}

#[test]
fn path_leaving_the_workspace_between_way_points_names_the_time_and_the_point() {
    // both ends reachable, the straight line between them passes near the swing axis
    let case = r#"
[[case]]
name = "chord"
waypoints = [
  { t = 0.0, position = [1.50, 5.12, 3.0] },
  { t = 3.0, position = [-3.38, 2.30, 3.2] },
]
"#;
    let s = setup(&task_text("c = 3e-6", "pressure_mpa = 21.0", case)).unwrap();
    let e = run(&s, &mut |_, _| {}).unwrap_err();
    assert!(e.time > 0.0 && e.time < 3.0, "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("case `chord`")
            && msg.contains(&format!("t = {:.3} s", e.time))
            && msg.contains("out of reach"),
        "{msg}"
    );
    assert!(msg.contains(&format!("{:.3}", e.point[0])), "{msg}");
}

#[test]
fn bad_task_input_gives_errors_naming_the_key() {
    let base = |v: &str, s: &str, c: &str| task_text(v, s, c);
    // zero area
    let t =
        base("c = 3e-6", "pressure_mpa = 21.0", CASE).replace("bore_mm = 180.0", "bore_mm = 0.0");
    let e = err(&t);
    assert!(
        e.contains("`actuator.boom.bore_mm` must be a positive number") && e.contains("test.toml:"),
        "{e}"
    );
    // rod >= bore
    let t =
        base("c = 3e-6", "pressure_mpa = 21.0", CASE).replace("rod_mm = 90.0", "rod_mm = 160.0");
    let e = err(&t);
    assert!(
        e.contains("actuator.stick.rod") && e.contains("smaller than the bore"),
        "{e}"
    );
    // times not increasing
    let t = base("c = 3e-6", "pressure_mpa = 21.0", CASE).replace("t = 3.5", "t = 1.5");
    let e = err(&t);
    assert!(
        e.contains("waypoints[3].t") && e.contains("times must increase"),
        "{e}"
    );
    let line = t.lines().position(|l| l.contains("t = 1.5")).unwrap() + 1;
    assert!(e.starts_with(&format!("test.toml:{line}:")), "{e}");
    // unknown link
    let t = base("c = 3e-6", "pressure_mpa = 21.0", CASE) + "[end_point]\nlink = \"hed\"\n";
    let e = err(&t);
    assert!(
        e.contains("`end_point.link`") && e.contains("no link `hed`") && e.contains("head"),
        "{e}"
    );
    // unknown joint
    let t = base("c = 3e-6", "pressure_mpa = 21.0", CASE).replace(
        "[actuator.swing]\nkind",
        "[actuator.swing]\njoint = \"slew\"\nkind",
    );
    let e = err(&t);
    assert!(e.contains("no joint `slew`"), "{e}");
    // unknown key
    let t = base("c = 3e-6", "pressure_mpa = 21.0", CASE)
        .replace("gear_ratio = 200.0", "gear_ration = 200.0");
    let e = err(&t);
    assert!(e.contains("gear_ration") && e.contains("help:"), "{e}");
    // both unit forms
    let t = base("c = 3e-6", "pressure_mpa = 21.0\npressure = 2.1e7", CASE);
    let e = err(&t);
    assert!(
        e.contains("both `supply.pressure` and `supply.pressure_mpa`"),
        "{e}"
    );
    // valve incomplete
    let e = err(&base("rated_flow_lpm = 400.0", "pressure_mpa = 21.0", CASE));
    assert!(e.contains("rated_drop_bar"), "{e}");
    // motor key on a cylinder
    let t = base("c = 3e-6", "pressure_mpa = 21.0", CASE)
        .replace("bore_mm = 180.0", "bore_mm = 180.0\ngear_ratio = 3.0");
    let e = err(&t);
    assert!(
        e.contains("`actuator.boom.gear_ratio` is a motor key"),
        "{e}"
    );
    // a locked joint
    let t = base("c = 3e-6", "pressure_mpa = 21.0", CASE)
        .replace("[actuator.stick]\n", "[actuator.stick]\njoint = \"pin\"\n");
    let e = err(&t);
    assert!(e.contains("joint `pin` is locked"), "{e}");
    // line loss out of range
    let t =
        base("c = 3e-6", "pressure_mpa = 21.0", CASE).replace("line_loss = 0.1", "line_loss = 1.5");
    assert!(err(&t).contains("`supply.line_loss` must be in [0, 1)"));
}

#[test]
fn cli_writes_nothing_when_the_run_fails() {
    let dir = tempfile::tempdir().unwrap();
    let task = dir.path().join("chord.toml");
    let case = r#"
[[case]]
name = "chord"
waypoints = [
  { t = 0.0, position = [1.50, 5.12, 3.0] },
  { t = 3.0, position = [-3.38, 2.30, 3.2] },
]
"#;
    std::fs::write(&task, task_text("c = 3e-6", "pressure_mpa = 21.0", case)).unwrap();
    let out = dir.path().join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_sylva"))
        .args(["valve-size", "feric3"])
        .arg(&task)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("case `chord`") && stderr.contains("out of reach"),
        "{stderr}"
    );
    assert!(!out.exists(), "nothing may be written");

    // and a good run writes every file
    let shipped = repo("tasks/feric-slope20.toml");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_sylva"))
        .args(["valve-size", "feric3"])
        .arg(&shipped)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("PASS"), "{stdout}");
    for f in [
        "timeseries.csv",
        "summary.json",
        "fig7_swing.svg",
        "fig7_boom.svg",
        "fig7_stick.svg",
        "power_average.svg",
        "power_worst.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["verdicts"].as_array().unwrap().len(), 3);
    let svg = std::fs::read_to_string(out.join("fig7_boom.svg")).unwrap();
    assert!(svg.contains("<text") && svg.contains("valve pressure drop"));
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.starts_with("case,t,x,y,z")
            && header.contains("boom.flow")
            && header.contains("swing.motor_speed")
    );
    assert_eq!(csv.lines().count(), 1 + 1401 + 1201);
}
