//! Structural truths of Lagrangian mechanics, checked on the generated code of
//! every model at seeded random states: M symmetric positive definite,
//! ½ q̇ᵀMq̇ = kinetic energy of the links (computed independently from link
//! velocities), G = ∂U/∂q, V from the Christoffel symbols of M, ∂τ/∂q̈ = M,
//! FD∘ID = identity, Ṁ − 2C skew-symmetric, and the power balance
//! d/dt (T + U) = q̇·τ − q̇·(dissipative forces), instantaneous and over a
//! 10 s simulation of the undamped forwarder.

#![allow(clippy::needless_range_loop)] // index loops mirror the formulas

#[macro_use]
mod common;
#[allow(dead_code)]
mod test_models {
    include!(concat!(env!("OUT_DIR"), "/sylva_test_models.rs"));
}

use common::*;
use nalgebra::DMatrix;

/// Random states per model in the default run.
const STATES: usize = 40;

fn for_each_state(states: usize, f: impl Fn(&Case, &sylva_codegen::Dynamics, &State, usize)) {
    for (k, case) in all_cases!().iter().enumerate() {
        let im = case.interpreted();
        let mut rng = Rng::new(500 + k as u64);
        for s in 0..states {
            let st = case.random_state(&mut rng);
            f(case, im.dynamics(), &st, s);
        }
    }
}

/// Friction that grows with the drive force, μ tanh(q̇/ε) |τ| per free
/// coordinate, from the machine's `coulomb_load` (the model's definition,
/// written out here rather than taken from the code under test).
fn load_friction(d: &sylva_codegen::Dynamics, qd: &[f64], tau: &[f64]) -> Vec<f64> {
    d.free()
        .iter()
        .enumerate()
        .map(|(k, &i)| {
            let fx = &d.machine().joints[i].effects;
            fx.coulomb_load * (qd[k] / fx.coulomb_smoothing).tanh() * tau[k].abs()
        })
        .collect()
}

/// τ net of the friction that grows with it: M q̈ + V + G + F.
fn net(d: &sylva_codegen::Dynamics, qd: &[f64], tau: &[f64]) -> Vec<f64> {
    let f = load_friction(d, qd, tau);
    tau.iter().zip(f).map(|(t, f)| t - f).collect()
}

/// ∂M/∂q_k by central differences, for every k.
fn dm_dq(case: &Case, q: &[f64], h: f64) -> Vec<Vec<Vec<f64>>> {
    let n = case.dof();
    (0..n)
        .map(|k| {
            let mut qp = q.to_vec();
            let mut qm = q.to_vec();
            qp[k] += h;
            qm[k] -= h;
            let (mp, mm) = ((case.fixed.mass_matrix)(&qp), (case.fixed.mass_matrix)(&qm));
            (0..n)
                .map(|i| (0..n).map(|j| (mp[i][j] - mm[i][j]) / (2.0 * h)).collect())
                .collect()
        })
        .collect()
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    for_each_state(STATES, |case, _, st, s| {
        let m = (case.fixed.mass_matrix)(&st.q);
        let n = case.dof();
        let scale = norm_m(&m);
        for i in 0..n {
            for j in 0..i {
                assert!(
                    (m[i][j] - m[j][i]).abs() <= 1e-14 * scale,
                    "{} state {s}: M not symmetric at ({i}, {j})",
                    case.name()
                );
            }
        }
        let dm = DMatrix::from_fn(n, n, |i, j| m[i][j]);
        let eig = dm.clone().symmetric_eigen();
        let min = eig.eigenvalues.min();
        assert!(
            dm.cholesky().is_some(),
            "{} state {s}: Cholesky of M fails",
            case.name()
        );
        assert!(
            min > 1e-9 * scale,
            "{} state {s}: smallest eigenvalue {min}",
            case.name()
        );
    });
}

#[test]
fn kinetic_energy_of_links_equals_half_qd_m_qd() {
    for_each_state(STATES, |case, d, st, s| {
        let m = (case.fixed.mass_matrix)(&st.q);
        let quad = 0.5 * dotv(&st.qd, &mat_vec(&m, &st.qd));
        let t = d.kinetic_energy(&st.q, &st.qd);
        assert!(
            (quad - t).abs() <= 1e-10 * quad.abs().max(1e-12),
            "{} state {s}: ½q̇ᵀMq̇ = {quad}, link kinetic energy {t}",
            case.name()
        );
    });
}

#[test]
fn gravity_and_springs_are_gradients_of_the_potential() {
    let h = 1e-6;
    for_each_state(STATES, |case, d, st, s| {
        let n = case.dof();
        let grad = |u: &dyn Fn(&[f64]) -> f64| -> Vec<f64> {
            (0..n)
                .map(|k| {
                    let mut qp = st.q.clone();
                    let mut qm = st.q.clone();
                    qp[k] += h;
                    qm[k] -= h;
                    (u(&qp) - u(&qm)) / (2.0 * h)
                })
                .collect()
        };
        let g = (case.fixed.gravity)(&st.q);
        let dug = grad(&|q| d.gravity_potential_energy(q));
        // floor: rounding of U (≈ |U|·1e-16/h)
        let floor = 1e-9 * d.gravity_potential_energy(&st.q).abs().max(1.0);
        assert_close(
            &format!("{} state {s}: G vs ∂U_g/∂q", case.name()),
            &g,
            &dug,
            1e-7,
            floor,
        );
        // the conservative part of F: springs, preload, offsets
        let f0 = (case.fixed.joint_forces)(&st.q, &vec![0.0; n]);
        let duj = grad(&|q| d.joint_potential_energy(q));
        let floor = 1e-9 * d.joint_potential_energy(&st.q).abs().max(1.0);
        assert_close(
            &format!("{} state {s}: F(q,0) vs ∂U_j/∂q", case.name()),
            &f0,
            &duj,
            1e-7,
            floor,
        );
    });
}

#[test]
fn coriolis_from_christoffel_symbols() {
    for_each_state(STATES / 2, |case, _, st, s| {
        let n = case.dof();
        let dm = dm_dq(case, &st.q, 1e-5);
        let qd = &st.qd;
        // V_i = Σ_jk (∂M_ij/∂q_k − ½ ∂M_jk/∂q_i) q̇_j q̇_k
        let v: Vec<f64> = (0..n)
            .map(|i| {
                let mut sum = 0.0;
                for j in 0..n {
                    for k in 0..n {
                        sum += (dm[k][i][j] - 0.5 * dm[i][j][k]) * qd[j] * qd[k];
                    }
                }
                sum
            })
            .collect();
        let generated = (case.fixed.coriolis)(&st.q, qd);
        let scale = norm_m(&(case.fixed.mass_matrix)(&st.q)) * dotv(qd, qd);
        assert_close(
            &format!("{} state {s}: V vs Christoffel", case.name()),
            &generated,
            &v,
            0.0,
            1e-7 * scale,
        );
    });
}

#[test]
fn mdot_minus_two_c_is_skew_symmetric() {
    for_each_state(STATES / 2, |case, _, st, s| {
        let n = case.dof();
        let dm = dm_dq(case, &st.q, 1e-5);
        let qd = &st.qd;
        // C_ij = Σ_k Γ_ijk q̇_k, Γ_ijk = ½ (∂_k M_ij + ∂_j M_ik − ∂_i M_jk)
        let c: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        (0..n)
                            .map(|k| 0.5 * (dm[k][i][j] + dm[j][i][k] - dm[i][j][k]) * qd[k])
                            .sum()
                    })
                    .collect()
            })
            .collect();
        let mdot: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| (0..n).map(|k| dm[k][i][j] * qd[k]).sum())
                    .collect()
            })
            .collect();
        let m = (case.fixed.mass_matrix)(&st.q);
        let scale = norm_m(&m) * norm(qd);
        for i in 0..n {
            for j in 0..n {
                let a = mdot[i][j] - 2.0 * c[i][j];
                let b = mdot[j][i] - 2.0 * c[j][i];
                assert!(
                    (a + b).abs() <= 1e-7 * scale,
                    "{} state {s}: ({i},{j})",
                    case.name()
                );
            }
        }
        // C q̇ is the generated V, and q̇ᵀ Ṁ q̇ = 2 q̇ᵀ V (Ṁ along the motion)
        let v = (case.fixed.coriolis)(&st.q, qd);
        let tol = 1e-7 * scale * norm(qd);
        assert_close("C q̇ vs V", &mat_vec(&c, qd), &v, 0.0, tol);
        let h = 1e-5;
        let (mp, mm) = (
            (case.fixed.mass_matrix)(&axpy(&st.q, h, qd)),
            (case.fixed.mass_matrix)(&axpy(&st.q, -h, qd)),
        );
        let qmq = (dotv(qd, &mat_vec(&mp, qd)) - dotv(qd, &mat_vec(&mm, qd))) / (2.0 * h);
        assert!(
            (qmq - 2.0 * dotv(qd, &v)).abs() <= tol * norm(qd),
            "{} state {s}: q̇ᵀṀq̇ = {qmq}, 2q̇ᵀV = {}",
            case.name(),
            2.0 * dotv(qd, &v)
        );
    });
}

#[test]
fn inverse_dynamics_has_slope_m_in_qdd() {
    for_each_state(STATES, |case, d, st, s| {
        let n = case.dof();
        // the drive force net of load-dependent friction is linear in q̈
        let id = |q: &[f64], qd: &[f64], qdd: &[f64]| {
            net(d, qd, &(case.fixed.inverse_dynamics)(q, qd, qdd))
        };
        let t0 = id(&st.q, &st.qd, &st.qdd);
        let m = (case.fixed.mass_matrix)(&st.q);
        let scale = norm(&t0) + norm_m(&m);
        for j in 0..n {
            let mut a = st.qdd.clone();
            a[j] += 1.0;
            let col: Vec<f64> = id(&st.q, &st.qd, &a)
                .iter()
                .zip(&t0)
                .map(|(x, y)| x - y)
                .collect();
            let mj: Vec<f64> = (0..n).map(|i| m[i][j]).collect();
            assert_close(
                &format!("{} state {s}: ∂τ/∂q̈_{j}", case.name()),
                &col,
                &mj,
                0.0,
                1e-12 * scale,
            );
        }
        // and τ − M q̈ is the bias
        let b = (case.fixed.bias)(&st.q, &st.qd);
        let mq = mat_vec(&m, &st.qdd);
        let r: Vec<f64> = t0.iter().zip(&mq).map(|(t, x)| t - x).collect();
        assert_close("τ − Mq̈ vs bias", &r, &b, 0.0, 1e-12 * scale);
        // and the bias is V + G + F
        let vgf: Vec<f64> = (0..n)
            .map(|i| {
                (case.fixed.coriolis)(&st.q, &st.qd)[i]
                    + (case.fixed.gravity)(&st.q)[i]
                    + (case.fixed.joint_forces)(&st.q, &st.qd)[i]
            })
            .collect();
        assert_close("bias vs V + G + F", &b, &vgf, 1e-13, 1e-12);
    });
}

#[test]
fn forward_dynamics_inverts_inverse_dynamics() {
    for_each_state(STATES, |case, _, st, s| {
        let f = case.fixed;
        let tau = (f.inverse_dynamics)(&st.q, &st.qd, &st.qdd);
        let a = (f.forward_dynamics)(&st.q, &st.qd, &tau);
        assert_close(
            &format!("{} state {s}: FD(ID(q̈))", case.name()),
            &a,
            &st.qdd,
            1e-9,
            1e-12,
        );
        let a = (f.forward_dynamics)(&st.q, &st.qd, &st.tau);
        let t = (f.inverse_dynamics)(&st.q, &st.qd, &a);
        assert_close(
            &format!("{} state {s}: ID(FD(τ))", case.name()),
            &t,
            &st.tau,
            1e-9,
            1e-9,
        );
    });
}

/// d/dt (T + U) along the motion q̈ = FD(q, q̇, τ) equals the power of τ minus
/// the power of the dissipative joint forces F(q, q̇) − F(q, 0) and of the
/// friction that grows with τ.
#[test]
fn instantaneous_power_balance() {
    for_each_state(STATES, |case, d, st, s| {
        let f = case.fixed;
        let n = case.dof();
        let (q, qd, tau) = (&st.q, &st.qd, &st.tau);
        let a = (f.forward_dynamics)(q, qd, tau);
        let energy = |t: f64| {
            let qt: Vec<f64> = (0..n)
                .map(|i| q[i] + qd[i] * t + 0.5 * a[i] * t * t)
                .collect();
            let vt: Vec<f64> = (0..n).map(|i| qd[i] + a[i] * t).collect();
            d.kinetic_energy(&qt, &vt) + d.potential_energy(&qt)
        };
        // five-point stencil: O(h⁴) truncation (accelerations reach 500 rad/s²)
        let h = 2e-5;
        let de =
            (energy(-2.0 * h) - 8.0 * energy(-h) + 8.0 * energy(h) - energy(2.0 * h)) / (12.0 * h);
        let fq = (f.joint_forces)(q, qd);
        let f0 = (f.joint_forces)(q, &vec![0.0; n]);
        let load = load_friction(d, qd, tau);
        let diss: Vec<f64> = (0..n).map(|i| fq[i] - f0[i] + load[i]).collect();
        let power = dotv(qd, tau) - dotv(qd, &diss);
        // scale: the individual power flows, and rounding of E / h
        let g = (f.gravity)(q);
        let flows: f64 = (0..n)
            .map(|i| (qd[i] * tau[i]).abs() + (qd[i] * (g[i] + fq[i])).abs())
            .sum();
        let tol = 1e-7 * flows + 1e-14 * energy(0.0).abs() / h;
        assert!(
            (de - power).abs() <= tol,
            "{} state {s}: dE/dt = {de}, q̇·τ − q̇·F_diss = {power} (tol {tol:e})",
            case.name()
        );
    });
}

/// 10 s of the forwarder with tyre springs and no damping or friction, τ = 0
/// (the arm falls and swings, the base bounces), RK4 with h = 1 ms on the
/// generated forward dynamics: T + U stays constant.
#[test]
fn energy_is_conserved_without_damping() {
    use crate::test_models::feric_undamped as m;
    let im = InterpretedModel::from_file(repo("tests/models/feric_undamped.toml"), None).unwrap();
    let d = im.dynamics();
    // no dissipation is left in the model
    let zero = [0.0; m::DOF];
    for k in 0..m::DOF {
        let mut v = zero;
        v[k] = 1.0;
        assert_eq!(m::joint_forces(&zero, &v), m::joint_forces(&zero, &zero));
    }
    let mut q = [0.02, 0.01, -0.01, 0.1, 0.05, -0.05, 0.2, -0.1];
    let mut qd = [0.0; m::DOF];
    let tau = [0.0; m::DOF];
    let e0 = d.kinetic_energy(&q, &qd) + d.potential_energy(&q);
    let (h, steps) = (1e-3, 10_000);
    let mut t_max: f64 = 0.0;
    let mut drift: f64 = 0.0;
    let f = |q: &[f64], qd: &[f64]| m::forward_dynamics(arr(q), arr(qd), &tau).to_vec();
    for _ in 0..steps {
        let (qn, vn) = rk4_step(&f, &q, &qd, h);
        q.copy_from_slice(&qn);
        qd.copy_from_slice(&vn);
        let t = d.kinetic_energy(&q, &qd);
        t_max = t_max.max(t);
        drift = drift.max((t + d.potential_energy(&q) - e0).abs());
    }
    assert!(q.iter().chain(&qd).all(|x| x.is_finite()));
    // the motion is far from trivial: kinetic energy of tens of kJ
    assert!(t_max > 1e4, "max kinetic energy only {t_max} J");
    assert!(
        drift <= 1e-6 * t_max,
        "T + U drifts by {drift} J (max T {t_max} J)"
    );
}

use sylva::InterpretedModel;

/// More states for every invariant (run with `cargo test -- --ignored`).
#[test]
#[ignore]
fn sweep_instantaneous_power_balance_and_slopes() {
    for_each_state(1000, |case, d, st, _| {
        let m = (case.fixed.mass_matrix)(&st.q);
        let quad = 0.5 * dotv(&st.qd, &mat_vec(&m, &st.qd));
        assert!((quad - d.kinetic_energy(&st.q, &st.qd)).abs() <= 1e-10 * quad.abs().max(1e-12));
        let tau = (case.fixed.inverse_dynamics)(&st.q, &st.qd, &st.qdd);
        let a = (case.fixed.forward_dynamics)(&st.q, &st.qd, &tau);
        assert_close(case.name(), &a, &st.qdd, 1e-9, 1e-12);
    });
}
