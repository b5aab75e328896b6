//! Generated dynamics of small models against closed-form mechanics written
//! by hand from the numbers of their TOML files (tests/models/*.toml).

#[macro_use]
mod common;
#[allow(dead_code)]
mod test_models {
    include!(concat!(env!("OUT_DIR"), "/sylva_test_models.rs"));
}

use common::*;
use nalgebra::{DMatrix, SymmetricEigen};
use std::f64::consts::PI;
use sylva_codegen::{Machine, load_machine};

/// Standard gravity (the default `[gravity]`).
const G: f64 = 9.80665;

fn machine(name: &str) -> Machine {
    load_machine(&repo(&format!("tests/models/{name}.toml"))).expect("test model parses")
}

#[track_caller]
fn close(what: &str, a: f64, b: f64, rel: f64) {
    assert!(
        (a - b).abs() <= rel * a.abs().max(b.abs()) + 1e-12,
        "{what}: {a} vs {b}"
    );
}

/// Checks that the TOML still holds the numbers the formulas were written for.
#[track_caller]
fn body_is(m: &Machine, joint: usize, mass: f64, com: [f64; 3], izz_axis: Option<(usize, f64)>) {
    let b = &m.joints[joint].body;
    assert_eq!(
        b.mass, mass,
        "{}: mass of joint {joint} changed in the TOML",
        m.name
    );
    assert_eq!(
        b.com, com,
        "{}: com of joint {joint} changed in the TOML",
        m.name
    );
    if let Some((k, i)) = izz_axis {
        assert_eq!(
            b.inertia[k][k], i,
            "{}: inertia of joint {joint} changed",
            m.name
        );
    }
}

/// Small-oscillation angular frequencies: √eig(M⁻¹K), with K = ∂(G + F(q, 0))/∂q
/// at q by central differences of the generated functions.
fn natural_frequencies(f: &Fixed, q: &[f64]) -> Vec<f64> {
    let n = f.dof;
    let z = vec![0.0; n];
    let force = |q: &[f64]| -> Vec<f64> {
        let g = (f.gravity)(q);
        let jf = (f.joint_forces)(q, &z);
        g.iter().zip(&jf).map(|(a, b)| a + b).collect()
    };
    let h = 1e-6;
    let mut k = DMatrix::zeros(n, n);
    for j in 0..n {
        let (mut qp, mut qm) = (q.to_vec(), q.to_vec());
        qp[j] += h;
        qm[j] -= h;
        let (fp, fm) = (force(&qp), force(&qm));
        for i in 0..n {
            k[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    let k = (&k + k.transpose()) * 0.5;
    let m = (f.mass_matrix)(q);
    let m = DMatrix::from_fn(n, n, |i, j| m[i][j]);
    let l = m.cholesky().expect("M is positive definite").l();
    let li = l.try_inverse().expect("L invertible");
    let a = &li * k * li.transpose();
    let mut w: Vec<f64> = SymmetricEigen::new(a)
        .eigenvalues
        .iter()
        .map(|&x| x.max(0.0).sqrt())
        .collect();
    w.sort_by(|a, b| a.total_cmp(b));
    w
}

/// Simulates q̈ = FD(q, q̇, 0) with RK4 and returns (t, q_k(t)).
fn simulate(f: &Fixed, q0: &[f64], h: f64, t_end: f64, k: usize) -> (Vec<f64>, Vec<f64>) {
    let tau = vec![0.0; f.dof];
    let fd = |q: &[f64], qd: &[f64]| (f.forward_dynamics)(q, qd, &tau);
    let (mut q, mut qd) = (q0.to_vec(), vec![0.0; f.dof]);
    let steps = (t_end / h).round() as usize;
    let (mut ts, mut xs) = (vec![0.0], vec![q[k]]);
    for s in 1..=steps {
        (q, qd) = rk4_step(&fd, &q, &qd, h);
        ts.push(s as f64 * h);
        xs.push(q[k]);
    }
    (ts, xs)
}

/// Complete elliptic integral of the first kind K(k) by the arithmetic–geometric mean.
fn elliptic_k(k: f64) -> f64 {
    let (mut a, mut b) = (1.0, (1.0 - k * k).sqrt());
    while (a - b).abs() > 1e-15 {
        (a, b) = (0.5 * (a + b), (a * b).sqrt());
    }
    PI / (2.0 * a)
}

// ---------------------------------------------------------------------------

#[test]
fn pendulum_mass_gravity_and_period() {
    use test_models::pendulum as p;
    let (m, l, izz) = (3.0, 0.8, 0.15);
    body_is(&machine("pendulum"), 0, m, [l, 0.0, 0.0], Some((2, izz)));
    let ip = izz + m * l * l;
    let mut rng = Rng::new(1);
    for _ in 0..50 {
        let q = [rng.range(3.0)];
        let qd = [rng.range(2.0)];
        close("M", p::mass_matrix(&q)[0][0], ip, 1e-12);
        close("G", p::gravity(&q)[0], m * G * l * q[0].sin(), 1e-12);
        assert!(
            p::coriolis(&q, &qd)[0].abs() < 1e-12,
            "V of a single revolute joint is 0"
        );
    }
    // large swing: T = 4 √(I_p / (m g l)) K(sin(θ0 / 2))
    let theta0 = 1.0;
    let f = fixed!(crate::test_models::pendulum);
    let (t, x) = simulate(&f, &[theta0], 1e-3, 12.0, 0);
    let period = mean_period(&t, &x);
    let exact = 4.0 * (ip / (m * G * l)).sqrt() * elliptic_k((theta0 / 2.0).sin());
    close("large-amplitude period", period, exact, 1e-5);
    // and it is clearly longer than the small-oscillation period
    assert!(period > 1.05 * 2.0 * PI * (ip / (m * G * l)).sqrt());
    close(
        "ω",
        natural_frequencies(&f, &[0.0])[0],
        (m * G * l / ip).sqrt(),
        1e-6,
    );
}

#[test]
fn planar_two_link_arm_closed_form() {
    use test_models::planar2 as p;
    let (m1, lc1, i1) = (2.0, 0.5, 0.2);
    let (m2, l1, lc2, i2) = (1.0, 1.0, 0.4, 0.1);
    let (b, fc, eps) = (0.5, 1.0, 0.01); // elbow friction, default smoothing
    let mc = machine("planar2");
    body_is(&mc, 0, m1, [lc1, 0.0, 0.0], Some((2, i1)));
    body_is(&mc, 1, m2, [lc2, 0.0, 0.0], Some((2, i2)));
    assert_eq!(mc.joints[1].origin.translation, [l1, 0.0, 0.0]);
    let mut rng = Rng::new(2);
    for _ in 0..200 {
        let q = [rng.range(3.0), rng.range(3.0)];
        let qd = [rng.range(2.0), rng.range(2.0)];
        let (c2, s2) = (q[1].cos(), q[1].sin());
        let h = m2 * l1 * lc2;
        let m11 = i1 + m1 * lc1 * lc1 + i2 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2);
        let m12 = i2 + m2 * (lc2 * lc2 + l1 * lc2 * c2);
        let m22 = i2 + m2 * lc2 * lc2;
        let mm = p::mass_matrix(&q);
        let scale = m11;
        assert_close(
            "M",
            &mm.concat(),
            &[m11, m12, m12, m22],
            1e-12,
            1e-12 * scale,
        );
        let v = [
            -h * s2 * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]),
            h * s2 * qd[0] * qd[0],
        ];
        assert_close("V", &p::coriolis(&q, &qd), &v, 1e-11, 1e-12);
        // the arm moves in a vertical plane; positive angles raise it
        let c1 = q[0].cos();
        let c12 = (q[0] + q[1]).cos();
        let g = [
            (m1 * lc1 + m2 * l1) * G * c1 + m2 * lc2 * G * c12,
            m2 * lc2 * G * c12,
        ];
        assert_close("G", &p::gravity(&q), &g, 1e-12, 1e-12);
        let f = [0.0, b * qd[1] + fc * (qd[1] / eps).tanh()];
        assert_close("F", &p::joint_forces(&q, &qd), &f, 1e-12, 1e-12);
    }
}

#[test]
fn vertical_slider_carries_its_weight() {
    use test_models::slider as p;
    let m = 5.0;
    body_is(&machine("slider"), 0, m, [0.1, -0.2, 0.3], None);
    let mut rng = Rng::new(3);
    for _ in 0..20 {
        let (q, qd) = ([rng.range(2.0)], [rng.range(2.0)]);
        close("M", p::mass_matrix(&q)[0][0], m, 1e-14);
        close("G", p::gravity(&q)[0], m * G, 1e-14);
        assert!(p::coriolis(&q, &qd)[0].abs() < 1e-12);
        // free fall: q̈ = −g; holding force m g: q̈ = 0
        close(
            "free fall",
            p::forward_dynamics(&q, &qd, &[0.0])[0],
            -G,
            1e-14,
        );
        assert!(p::forward_dynamics(&q, &qd, &[m * G])[0].abs() < 1e-12);
    }
}

#[test]
fn radial_slider_on_turntable_feels_centrifugal_force() {
    use test_models::spinner as p;
    let (mt, ct, izz_t) = (2.0, 0.3, 0.06);
    let (m, izz_s) = (1.5, 0.03);
    let mc = machine("spinner");
    body_is(&mc, 0, mt, [ct, 0.0, 0.0], Some((2, izz_t)));
    body_is(&mc, 1, m, [0.0; 3], Some((2, izz_s)));
    let mut rng = Rng::new(4);
    for _ in 0..100 {
        let q = [rng.range(3.0), rng.range(1.0)];
        let qd = [rng.range(3.0), rng.range(1.0)];
        let (r, w, rd) = (q[1], qd[0], qd[1]);
        let m11 = izz_t + mt * ct * ct + izz_s + m * r * r;
        assert_close(
            "M",
            &p::mass_matrix(&q).concat(),
            &[m11, 0.0, 0.0, m],
            1e-12,
            1e-12,
        );
        let v = [2.0 * m * r * rd * w, -m * r * w * w];
        assert_close("V", &p::coriolis(&q, &qd), &v, 1e-12, 1e-12);
        assert_close("G", &p::gravity(&q), &[0.0, 0.0], 0.0, 1e-12);
        // with no radial force the slider accelerates outward at r ω²
        let a = p::forward_dynamics(&q, &[w, 0.0], &[0.0, 0.0]);
        close("r̈", a[1], r * w * w, 1e-12);
        // the force needed to hold the radius is the centripetal m r ω²
        let hold = p::inverse_dynamics(&q, &[w, 0.0], &[0.0, 0.0]);
        close("holding force", -hold[1], m * r * w * w, 1e-12);
    }
}

#[test]
fn base_bounce_pitch_roll_frequencies() {
    use test_models::bouncer as p;
    let (m, ixx, iyy) = (800.0, 300.0, 900.0);
    let (kb, kr, kp) = (2.0e5, 6.0e4, 1.5e5);
    let mc = machine("bouncer");
    // bounce, pitch, roll; the body rides on the last one
    body_is(&mc, 2, m, [0.0; 3], Some((0, ixx)));
    assert_eq!(mc.joints[2].body.inertia[1][1], iyy);
    // the preload (a term of F, on the left of M q̈ + G + F = τ) cancels the
    // weight G = m g at home
    close("preload", p::PRELOAD[0], -m * G, 1e-12);
    assert_close(
        "at rest",
        &p::forward_dynamics(&[0.0; 3], &[0.0; 3], &[0.0; 3]),
        &[0.0; 3],
        0.0,
        1e-12,
    );
    let f = fixed!(crate::test_models::bouncer);
    let mut want = [(kb / m).sqrt(), (kr / ixx).sqrt(), (kp / iyy).sqrt()];
    want.sort_by(|a, b| a.total_cmp(b));
    assert_close(
        "ω from M⁻¹K",
        &natural_frequencies(&f, &[0.0; 3]),
        &want,
        1e-6,
        0.0,
    );
    // free bounce from 1 cm: period 2π √(m / k)
    let (t, x) = simulate(&f, &[0.01, 0.0, 0.0], 1e-4, 2.0, 0);
    close(
        "bounce period",
        mean_period(&t, &x),
        2.0 * PI * (m / kb).sqrt(),
        1e-5,
    );
}

#[test]
fn hooke_pendulum_frequencies_about_each_axis() {
    use test_models::hooke as p;
    let (m, l, ixx, iyy) = (4.0, 0.9, 0.3, 0.5);
    let mc = machine("hooke");
    body_is(&mc, 1, m, [0.0, 0.0, -l], Some((0, ixx)));
    assert_eq!(mc.joints[1].body.inertia[1][1], iyy);
    assert_eq!(mc.joints[0].body.mass, 0.0);
    let wx = (m * G * l / (ixx + m * l * l)).sqrt();
    let wy = (m * G * l / (iyy + m * l * l)).sqrt();
    let f = fixed!(crate::test_models::hooke);
    // hanging straight down is an equilibrium
    assert_close("G at home", &p::gravity(&[0.0; 2]), &[0.0; 2], 0.0, 1e-12);
    let mut want = [wx, wy];
    want.sort_by(|a, b| a.total_cmp(b));
    assert_close(
        "ω from M⁻¹K",
        &natural_frequencies(&f, &[0.0; 2]),
        &want,
        1e-6,
        0.0,
    );
    // small swings about each axis alone, simulated
    for (k, w) in [(0, wx), (1, wy)] {
        let mut q0 = [0.0; 2];
        q0[k] = 1e-3;
        let (t, x) = simulate(&f, &q0, 1e-3, 10.0, k);
        close(
            &format!("period about axis {k}"),
            mean_period(&t, &x),
            2.0 * PI / w,
            1e-5,
        );
    }
}

#[test]
fn planar_arm_kinematics_closed_form() {
    let (l1, lc2) = (1.0, 0.4);
    let im = sylva::InterpretedModel::from_file(repo("tests/models/planar2.toml"), None).unwrap();
    let d = im.dynamics();
    let mut rng = Rng::new(7);
    for _ in 0..50 {
        let q = [rng.range(3.0), rng.range(3.0)];
        let qd = [rng.range(2.0), rng.range(2.0)];
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        // elbow axis and the elbow COM, in the vertical x-z plane
        let elbow = d.body_poses(&q)[1].origin;
        assert_close("elbow", &elbow, &[l1 * c1, 0.0, l1 * s1], 1e-12, 1e-12);
        let p = d.end_point(&q, [lc2, 0.0, 0.0]);
        let want = [l1 * c1 + lc2 * c12, 0.0, l1 * s1 + lc2 * s12];
        assert_close("COM of link 2", &p, &want, 1e-12, 1e-12);
        assert_close(
            "point_position",
            &d.point_position(&q, 1, [lc2, 0.0, 0.0]),
            &p,
            0.0,
            0.0,
        );
        // velocity: ω = −(q̇1 + q̇2) y (axis −y), v_elbow = J q̇
        let tw = d.body_velocities(&q, &qd);
        assert_close(
            "ω",
            &tw[1].angular,
            &[0.0, -(qd[0] + qd[1]), 0.0],
            1e-12,
            1e-12,
        );
        let ve = [-l1 * s1 * qd[0], 0.0, l1 * c1 * qd[0]];
        assert_close("v elbow", &tw[1].linear, &ve, 1e-12, 1e-12);
        // in body axes the angular velocity is along the joint axis z
        let wb = tw[1].in_body(&d.body_poses(&q)[1]).angular;
        assert_close("ω body", &wb, &[0.0, 0.0, qd[0] + qd[1]], 1e-12, 1e-12);
        // potential: heights of the two COMs
        let u = 2.0 * G * 0.5 * s1 + G * (l1 * s1 + lc2 * s12);
        close("U", d.potential_energy(&q), u, 1e-12);
    }
}

#[test]
fn pendulum_on_a_joint_spring_rests_where_spring_and_weight_balance() {
    // τ(q, 0, 0) = m g l sin q + k (q − r), and the small-oscillation
    // frequency about the balance q* is √((m g l cos q* + k) / I_p)
    let (m, l, izz, k, r) = (3.0, 0.8, 0.15, 20.0, 10f64.to_radians());
    let text = std::fs::read_to_string(repo("tests/models/pendulum.toml")).expect("pendulum");
    let text = text.replace(
        "mass = 3.0",
        "spring_stiffness = 20.0\nspring_rest_deg = 10.0\nmass = 3.0",
    );
    let machine = sylva_codegen::parse_machine(&text, "pendulum.toml").expect("parses");
    let d = sylva_codegen::Dynamics::new(machine);
    let mut rng = Rng::new(7);
    for _ in 0..20 {
        let q = rng.range(2.0);
        let tau = d.inverse_dynamics(&[q], &[0.0], &[0.0])[0];
        close("τ", tau, m * G * l * q.sin() + k * (q - r), 1e-12);
    }
    // the balance by bisection on the closed form
    let (mut lo, mut hi) = (0.0, r);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if m * G * l * mid.sin() + k * (mid - r) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let qs = 0.5 * (lo + hi);
    assert!(d.inverse_dynamics(&[qs], &[0.0], &[0.0])[0].abs() < 1e-9);
    let ip = izz + m * l * l;
    let stiff = (d.inverse_dynamics(&[qs + 1e-6], &[0.0], &[0.0])[0]
        - d.inverse_dynamics(&[qs - 1e-6], &[0.0], &[0.0])[0])
        / 2e-6;
    close("stiffness at rest", stiff, m * G * l * qs.cos() + k, 1e-6);
    close(
        "I_p",
        d.inverse_dynamics(&[qs], &[0.0], &[1.0])[0],
        ip,
        1e-12,
    );
}
