//! The generated rigid-body dynamics against a second, independent engine:
//! the `dynibo` crate (spatial-vector RNEA and composite-rigid-body mass
//! matrix, loaded from a URDF that this test writes from the resolved
//! machine; locked joints become fixed joints). Compared: M and τ of feric5
//! and feric3 (and feric8 and every test model), with joint forces F and
//! armature removed, since dynibo has no friction, springs or rotor inertia.

#[macro_use]
mod common;
#[allow(dead_code)]
mod test_models {
    include!(concat!(env!("OUT_DIR"), "/sylva_test_models.rs"));
}

use common::*;
use std::fmt::Write as _;
use sylva_codegen::{JointKind, Machine, Mat3};

type M3 = Mat3;

fn mul(a: &M3, b: &M3) -> M3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

/// Rotation by `t` about unit axis `e` (Rodrigues).
fn rot(e: [f64; 3], t: f64) -> M3 {
    let (s, c) = t.sin_cos();
    let [x, y, z] = e;
    let k = [[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]];
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = if i == j { c } else { 0.0 } + (1.0 - c) * e[i] * e[j] + s * k[i][j];
        }
    }
    r
}

/// URDF roll-pitch-yaw of a rotation, R = Rz(y) Ry(p) Rx(r), checked by rebuilding.
fn rpy(r: &M3) -> [f64; 3] {
    let p = (-r[2][0]).clamp(-1.0, 1.0).asin();
    let (roll, yaw) = if r[2][0].abs() < 1.0 - 1e-12 {
        (r[2][1].atan2(r[2][2]), r[1][0].atan2(r[0][0]))
    } else {
        (0.0, (-r[0][1]).atan2(r[1][1]))
    };
    let back = mul(
        &rot([0.0, 0.0, 1.0], yaw),
        &mul(&rot([0.0, 1.0, 0.0], p), &rot([1.0, 0.0, 0.0], roll)),
    );
    for i in 0..3 {
        for j in 0..3 {
            assert!(
                (back[i][j] - r[i][j]).abs() < 1e-12,
                "rpy round trip of {r:?}"
            );
        }
    }
    [roll, p, yaw]
}

fn v3(v: [f64; 3]) -> String {
    format!("{:e} {:e} {:e}", v[0], v[1], v[2])
}

/// A URDF of the machine: world (fixed) → ground (rotated so that dynibo's
/// −z gravity of 9.80665 m/s² becomes the machine's gravity vector) → bodies.
fn urdf(m: &Machine) -> String {
    let g = m.gravity;
    let gn = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    assert!(
        (gn - 9.80665).abs() < 1e-9,
        "dynibo's gravity is fixed at 9.80665 m/s²"
    );
    // ground ← world rotation R with Rᵀ (0, 0, −g) = g_machine: rotate g to −z
    let u = [g[0] / gn, g[1] / gn, g[2] / gn];
    let target = [0.0, 0.0, -1.0];
    let axis = [
        u[1] * target[2] - u[2] * target[1],
        u[2] * target[0] - u[0] * target[2],
        u[0] * target[1] - u[1] * target[0],
    ];
    let s = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let ground = if s < 1e-15 {
        rot([1.0, 0.0, 0.0], 0.0)
    } else {
        let c = u[0] * target[0] + u[1] * target[1] + u[2] * target[2];
        rot(axis.map(|x| x / s), s.atan2(c))
    };
    let mut x = String::from("<?xml version=\"1.0\"?>\n<robot name=\"test\">\n");
    let link = |x: &mut String, name: &str, mass: f64, com: [f64; 3], i: &M3| {
        let _ = writeln!(
            x,
            "  <link name=\"{name}\"><inertial><origin xyz=\"{}\" rpy=\"0 0 0\"/><mass value=\"{mass:e}\"/>\
             <inertia ixx=\"{:e}\" ixy=\"{:e}\" ixz=\"{:e}\" iyy=\"{:e}\" iyz=\"{:e}\" izz=\"{:e}\"/></inertial></link>",
            v3(com),
            i[0][0],
            i[0][1],
            i[0][2],
            i[1][1],
            i[1][2],
            i[2][2]
        );
    };
    let zero = [[0.0; 3]; 3];
    link(&mut x, "world", 0.0, [0.0; 3], &zero);
    link(&mut x, "ground", 0.0, [0.0; 3], &zero);
    let _ = writeln!(
        x,
        "  <joint name=\"slope\" type=\"fixed\"><parent link=\"world\"/><child link=\"ground\"/>\
         <origin xyz=\"0 0 0\" rpy=\"{}\"/></joint>",
        v3(rpy(&ground))
    );
    for j in &m.joints {
        link(
            &mut x,
            &format!("body_{}", j.name),
            j.body.mass,
            j.body.com,
            &j.body.inertia,
        );
        let parent = j.parent.map_or("ground".to_string(), |p| {
            format!("body_{}", m.joints[p].name)
        });
        let (mut r, mut t) = (j.origin.rotation, j.origin.translation);
        let kind = match (j.locked, j.kind) {
            (Some(v), JointKind::Revolute) => {
                r = mul(&r, &rot(j.axis, v));
                "fixed"
            }
            (Some(v), JointKind::Prismatic) => {
                for (k, tk) in t.iter_mut().enumerate() {
                    *tk += (0..3).map(|c| r[k][c] * j.axis[c]).sum::<f64>() * v;
                }
                "fixed"
            }
            (None, JointKind::Revolute) => "continuous",
            (None, JointKind::Prismatic) => "prismatic",
        };
        let _ = writeln!(
            x,
            "  <joint name=\"{}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"body_{}\"/>\
             <origin xyz=\"{}\" rpy=\"{}\"/><axis xyz=\"{}\"/>\
             <limit lower=\"-1000\" upper=\"1000\" effort=\"1e9\" velocity=\"1e9\"/></joint>",
            j.name,
            j.name,
            v3(t),
            v3(rpy(&r)),
            v3(j.axis)
        );
    }
    x + "</robot>\n"
}

fn check(case: &Case, states: usize, seed: u64) {
    let im = case.interpreted();
    let machine = im.dynamics().machine().clone();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(format!("{}.urdf", case.name()));
    std::fs::write(&path, urdf(&machine)).unwrap();
    let mut robot =
        dynibo::Robot::from_urdf(&path).unwrap_or_else(|e| panic!("{}: {e}", case.name()));
    let n = case.dof();
    assert_eq!(robot.generalized_count(), n);
    // dynibo's coordinate order (breadth-first) → ours, by joint name
    let order: Vec<usize> = (0..n)
        .map(|k| {
            let name = robot.joint_name(k).unwrap().to_string();
            case.fixed
                .coordinates
                .iter()
                .position(|c| c.name == name)
                .expect("same joints")
        })
        .collect();
    let to_dyn = |x: &[f64]| order.iter().map(|&i| x[i]).collect::<Vec<f64>>();
    let armature: Vec<f64> = im
        .dynamics()
        .free()
        .iter()
        .map(|&i| machine.joints[i].effects.armature)
        .collect();
    let mut rng = Rng::new(seed);
    let mut mm = vec![0.0; n * n];
    let mut tau = vec![0.0; n];
    for s in 0..states {
        let st = case.random_state(&mut rng);
        let f = case.fixed;
        // ours, rigid part only, in dynibo's order
        let mut m = (f.mass_matrix)(&st.q);
        for k in 0..n {
            m[k][k] -= armature[k];
        }
        // τ net of the friction that grows with it (closed form inverted)
        let id = im
            .dynamics()
            .net_of_load_friction(&st.qd, &(f.inverse_dynamics)(&st.q, &st.qd, &st.qdd));
        let jf = (f.joint_forces)(&st.q, &st.qd);
        let rigid: Vec<f64> = (0..n)
            .map(|k| id[k] - jf[k] - armature[k] * st.qdd[k])
            .collect();
        let (q, qd, qdd) = (to_dyn(&st.q), to_dyn(&st.qd), to_dyn(&st.qdd));
        robot.mass_matrix(&q, &mut mm).unwrap();
        robot
            .inverse_dynamics(&q, &qd, &qdd, &[], &mut tau)
            .unwrap();
        let ours_m: Vec<f64> = (0..n)
            .flat_map(|a| (0..n).map(move |b| (a, b)))
            .map(|(a, b)| m[order[b]][order[a]])
            .collect();
        let what = |x: &str| format!("{} {x} vs dynibo at state {s}", case.name());
        assert_close(&what("M"), &ours_m, &mm, 1e-9, 1e-12);
        assert_close(&what("rigid τ"), &to_dyn(&rigid), &tau, 1e-9, 1e-9);
    }
}

macro_rules! engine_tests {
    ($($name:ident: $seed:expr),* $(,)?) => {$(
        #[test]
        fn $name() {
            let cases = all_cases!();
            let case = cases.iter().find(|c| c.name() == stringify!($name)).expect("case");
            check(case, 200, $seed);
        }
    )*};
}

engine_tests! {
    feric5: 1,
    feric3: 2,
    feric8: 3,
    bouncer: 4,
    hooke: 5,
    pendulum: 6,
    planar2: 7,
    slider: 8,
    spinner: 9,
    spring_arm: 10,
    tree: 11,
}

/// The comparison can fail: a machine with a heavier stick disagrees.
#[test]
fn a_different_machine_disagrees() {
    let cases = all_cases!();
    let case = cases.iter().find(|c| c.name() == "feric5").unwrap();
    let mut machine = case.interpreted().dynamics().machine().clone();
    let stick = machine
        .joints
        .iter()
        .position(|j| j.name == "stick")
        .unwrap();
    machine.joints[stick].body.mass *= 1.01;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("heavy.urdf");
    std::fs::write(&path, urdf(&machine)).unwrap();
    let mut robot = dynibo::Robot::from_urdf(&path).unwrap();
    let q = [0.1, 0.2, -0.3, 0.05, 0.0];
    let mut mm = vec![0.0; 25];
    robot.mass_matrix(&q, &mut mm).unwrap();
    let ours: Vec<f64> = (case.fixed.mass_matrix)(&q).concat();
    assert!(max_diff(&ours, &mm) > 1.0);
}
