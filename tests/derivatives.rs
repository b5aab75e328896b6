//! The generated derivatives, M⁻¹ and kinematics of every model against
//! independent truths on seeded random states:
//!
//! - ∂τ/∂q, ∂τ/∂q̇ (symbolic derivatives of the generated τ) against dual
//!   numbers pushed through the interpreted Newton–Euler recursion, and
//!   against central differences of the generated τ;
//! - M⁻¹ (LDLᵀ of the composite-rigid-body M) times the Newton–Euler M is I;
//! - the end point against the interpreted forward kinematics, its Jacobian
//!   against dual numbers and against the end-point velocity of the
//!   interpreted velocity propagation (v = J q̇);
//! - every link frame against the interpreted body poses;
//! - the `FixedModel` defaults (finite differences, stack LDLᵀ) against the
//!   generated overrides.
#![allow(clippy::needless_range_loop)] // index loops mirror the formulas

#[macro_use]
mod common;
#[allow(dead_code)]
mod test_models {
    include!(concat!(env!("OUT_DIR"), "/sylva_test_models.rs"));
}

use common::*;
use core::ops::{Add, Div, Mul, Neg, Sub};
use num_dual::{Dual64, DualNum};
use sylva::FixedModel;
use sylva_codegen::{Dynamics, Scalar};

/// A dual number as a codegen scalar (newtype: both traits are foreign).
#[derive(Clone, Copy, Debug)]
struct D(Dual64);

impl Add for D {
    type Output = D;
    fn add(self, o: D) -> D {
        D(self.0 + o.0)
    }
}
impl Sub for D {
    type Output = D;
    fn sub(self, o: D) -> D {
        D(self.0 - o.0)
    }
}
impl Mul for D {
    type Output = D;
    fn mul(self, o: D) -> D {
        D(self.0 * o.0)
    }
}
impl Div for D {
    type Output = D;
    fn div(self, o: D) -> D {
        D(self.0 / o.0)
    }
}
impl Neg for D {
    type Output = D;
    fn neg(self) -> D {
        D(-self.0)
    }
}
impl Scalar for D {
    fn from_f64(x: f64) -> Self {
        D(Dual64::from_re(x))
    }
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.0.sin_cos();
        (D(s), D(c))
    }
    fn exp(self) -> Self {
        D(self.0.exp())
    }
    fn tanh(self) -> Self {
        D(self.0.tanh())
    }
    fn abs(self) -> Self {
        // d|x| = sign(x) dx
        let s = sylva_codegen::sign(self.0.re);
        D(Dual64::new(self.0.re.abs(), s * self.0.eps))
    }
    fn sign(self) -> Self {
        D(Dual64::from_re(sylva_codegen::sign(self.0.re)))
    }
    fn as_const(self) -> Option<f64> {
        None
    }
}

/// Constants, except component `j` which gets derivative 1.
fn seed(x: &[f64], j: Option<usize>) -> Vec<D> {
    x.iter()
        .enumerate()
        .map(|(k, &v)| D(Dual64::new(v, if Some(k) == j { 1.0 } else { 0.0 })))
        .collect()
}

type Mat = Vec<Vec<f64>>;
/// (∂τ/∂q, ∂τ/∂q̇) on slices.
type Derivatives = fn(&[f64], &[f64], &[f64]) -> (Mat, Mat);

/// The new generated functions of one model, on slices.
struct Gen {
    case: Case,
    derivatives: Derivatives,
    mass_matrix_inverse: fn(&[f64]) -> Mat,
    end_point: fn(&[f64]) -> [f64; 3],
    end_point_jacobian: fn(&[f64]) -> Mat,
    link_frames: fn(&[f64]) -> Vec<[[f64; 4]; 3]>,
}

macro_rules! gen_case {
    ($make:ident, $($m:ident)::+) => {{
        use $($m)::+ as g;
        let rows = |m: &[[f64; g::DOF]]| m.iter().map(|r| r.to_vec()).collect::<Mat>();
        let _ = rows;
        Gen {
            case: Case::$make(fixed!($($m)::+)),
            derivatives: |q, qd, qdd| {
                let (a, b) = g::inverse_dynamics_derivatives(arr(q), arr(qd), arr(qdd));
                (a.iter().map(|r| r.to_vec()).collect(), b.iter().map(|r| r.to_vec()).collect())
            },
            mass_matrix_inverse: |q| g::mass_matrix_inverse(arr(q)).iter().map(|r| r.to_vec()).collect(),
            end_point: |q| g::end_point(arr(q)),
            end_point_jacobian: |q| g::end_point_jacobian(arr(q)).iter().map(|r| r.to_vec()).collect(),
            link_frames: |q| g::link_frames(arr(q)).to_vec(),
        }
    }};
}

fn all() -> Vec<Gen> {
    let cases = vec![
        gen_case!(feric, sylva::models::feric8),
        gen_case!(feric, sylva::models::feric5),
        gen_case!(feric, sylva::models::feric3),
        gen_case!(test_model, crate::test_models::bouncer),
        gen_case!(test_model, crate::test_models::feric_undamped),
        gen_case!(test_model, crate::test_models::hooke),
        gen_case!(test_model, crate::test_models::pendulum),
        gen_case!(test_model, crate::test_models::planar2),
        gen_case!(test_model, crate::test_models::slider),
        gen_case!(test_model, crate::test_models::spinner),
        gen_case!(test_model, crate::test_models::spring_arm),
        gen_case!(test_model, crate::test_models::tree),
    ];
    for m in crate::test_models::ALL.iter().chain(sylva::models::ALL) {
        assert!(
            cases.iter().any(|c| c.case.name() == m.name()),
            "model `{}` is generated but missing from tests/derivatives.rs",
            m.name()
        );
    }
    cases
}

/// Largest |entry| of a matrix (at least 1).
fn scale(m: &Mat) -> f64 {
    m.iter().flatten().fold(1.0f64, |a, x| a.max(x.abs()))
}

fn assert_mat_close(what: &str, got: &Mat, want: &Mat, rel: f64) {
    let tol = rel * scale(want);
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(g.len(), w.len(), "{what}: row {i} length");
        for (j, (a, b)) in g.iter().zip(w).enumerate() {
            assert!(
                (a - b).abs() <= tol,
                "{what}[{i}][{j}]: {a} vs {b} (tolerance {tol:e})"
            );
        }
    }
}

/// ∂τ/∂q (wrt = 0) or ∂τ/∂q̇ (wrt = 1) by dual numbers through the interpreted recursion.
fn dual_jacobian(d: &Dynamics, q: &[f64], qd: &[f64], qdd: &[f64], wrt: usize) -> Mat {
    let n = q.len();
    let mut m = vec![vec![0.0; n]; n];
    for j in 0..n {
        let (dq, dqd) = if wrt == 0 {
            (seed(q, Some(j)), seed(qd, None))
        } else {
            (seed(q, None), seed(qd, Some(j)))
        };
        let tau = d.inverse_dynamics(&dq, &dqd, &seed(qdd, None));
        for i in 0..n {
            m[i][j] = tau[i].0.eps;
        }
    }
    m
}

#[test]
fn inverse_dynamics_derivatives_match_dual_numbers_and_finite_differences() {
    for g in all() {
        let im = g.case.interpreted();
        let d = im.dynamics();
        let mut rng = Rng::new(0xd1ff);
        for s in 0..25 {
            let st = g.case.random_state(&mut rng);
            let (q, qd, qdd) = (&st.q, &st.qd, &st.qdd);
            let (dq, dqd) = (g.derivatives)(q, qd, qdd);
            let at = |w: &str| format!("{} {w} at state {s} {st:?}", g.case.name());
            assert_mat_close(
                &at("dtau/dq vs dual"),
                &dq,
                &dual_jacobian(d, q, qd, qdd, 0),
                1e-9,
            );
            assert_mat_close(
                &at("dtau/dqd vs dual"),
                &dqd,
                &dual_jacobian(d, q, qd, qdd, 1),
                1e-9,
            );
            // central differences of the generated τ
            let n = q.len();
            for (wrt, exact) in [(0, &dq), (1, &dqd)] {
                let mut fd = vec![vec![0.0; n]; n];
                for j in 0..n {
                    let base = if wrt == 0 { q } else { qd };
                    let h = 1e-6 * (1.0 + base[j].abs());
                    let (mut p, mut m) = (base.clone(), base.clone());
                    p[j] += h;
                    m[j] -= h;
                    let (tp, tm) = if wrt == 0 {
                        (
                            (g.case.fixed.inverse_dynamics)(&p, qd, qdd),
                            (g.case.fixed.inverse_dynamics)(&m, qd, qdd),
                        )
                    } else {
                        (
                            (g.case.fixed.inverse_dynamics)(q, &p, qdd),
                            (g.case.fixed.inverse_dynamics)(q, &m, qdd),
                        )
                    };
                    for i in 0..n {
                        fd[i][j] = (tp[i] - tm[i]) / (p[j] - m[j]);
                    }
                }
                assert_mat_close(
                    &at(&format!("d tau/d x{wrt} vs finite differences")),
                    exact,
                    &fd,
                    1e-6,
                );
            }
        }
    }
}

#[test]
fn mass_matrix_inverse_inverts_the_newton_euler_mass_matrix() {
    for g in all() {
        let im = g.case.interpreted();
        let d = im.dynamics();
        let mut rng = Rng::new(0x1a7);
        for s in 0..100 {
            let st = g.case.random_state(&mut rng);
            let inv = (g.mass_matrix_inverse)(&st.q);
            let m = d.mass_matrix(&st.q);
            let n = m.len();
            let prod: Mat = (0..n)
                .map(|i| {
                    (0..n)
                        .map(|j| (0..n).map(|k| inv[i][k] * m[k][j]).sum())
                        .collect()
                })
                .collect();
            let eye: Mat = (0..n)
                .map(|i| (0..n).map(|j| f64::from(i == j)).collect())
                .collect();
            assert_mat_close(
                &format!("{} M^-1 M at state {s}", g.case.name()),
                &prod,
                &eye,
                1e-8,
            );
            for i in 0..n {
                for j in 0..n {
                    assert_eq!(inv[i][j], inv[j][i], "{} M^-1 symmetric", g.case.name());
                }
            }
        }
    }
}

#[test]
fn end_point_jacobian_and_link_frames_match_the_interpreted_kinematics() {
    for g in all() {
        let im = g.case.interpreted();
        let d = im.dynamics();
        let mut rng = Rng::new(0xe9d);
        for s in 0..50 {
            let st = g.case.random_state(&mut rng);
            let (q, qd) = (&st.q, &st.qd);
            let at = |w: &str| format!("{} {w} at state {s} {st:?}", g.case.name());
            let p = (g.end_point)(q);
            let want = d.end_point(q, [0.0; 3]);
            for k in 0..3 {
                assert!(
                    (p[k] - want[k]).abs() < 1e-12 * (1.0 + want[k].abs()),
                    "{}",
                    at("end point")
                );
            }
            let jac = (g.end_point_jacobian)(q);
            let n = q.len();
            let mut dual = vec![vec![0.0; n]; 3];
            for j in 0..n {
                let pj = d.end_point(&seed(q, Some(j)), [0.0; 3]);
                for k in 0..3 {
                    dual[k][j] = pj[k].0.eps;
                }
            }
            assert_mat_close(&at("end-point Jacobian vs dual"), &jac, &dual, 1e-12);
            // v = J q̇ against the propagated velocity of the last body's origin
            let v = d.body_velocities(q, qd).last().unwrap().linear;
            for k in 0..3 {
                let jv: f64 = (0..n).map(|j| jac[k][j] * qd[j]).sum();
                assert!(
                    (jv - v[k]).abs() < 1e-11 * (1.0 + v[k].abs()),
                    "{}: {jv} vs {}",
                    at("J qd"),
                    v[k]
                );
            }
            let frames = (g.link_frames)(q);
            let poses = d.body_poses(q);
            assert_eq!(frames.len(), poses.len(), "{}", at("number of link frames"));
            for (b, (f, p)) in frames.iter().zip(&poses).enumerate() {
                for r in 0..3 {
                    for c in 0..3 {
                        assert!(
                            (f[r][c] - p.rotation[r][c]).abs() < 1e-12,
                            "{} R[{r}][{c}]",
                            at(&format!("link {b}"))
                        );
                    }
                    assert!(
                        (f[r][3] - p.origin[r]).abs() < 1e-12 * (1.0 + p.origin[r].abs()),
                        "{} p[{r}]",
                        at(&format!("link {b}"))
                    );
                }
            }
        }
    }
}

#[test]
fn fixed_model_defaults_agree_with_the_generated_overrides() {
    use sylva::models::feric8::Feric8;
    let case = Case::feric(fixed!(sylva::models::feric8));
    let mut rng = Rng::new(0xdef);
    for _ in 0..20 {
        let st = case.random_state(&mut rng);
        let (q, qd, qdd) = (arr::<8>(&st.q), arr::<8>(&st.qd), arr::<8>(&st.qdd));
        let rows = |m: [[f64; 8]; 8]| m.iter().map(|r| r.to_vec()).collect::<Mat>();
        let (a, b) = Defaults.inverse_dynamics_derivatives(q, qd, qdd);
        let (x, y) = Feric8.inverse_dynamics_derivatives(q, qd, qdd);
        assert_mat_close("default dtau/dq", &rows(a), &rows(x), 1e-6);
        assert_mat_close("default dtau/dqd", &rows(b), &rows(y), 1e-6);
        assert_mat_close(
            "default M^-1",
            &rows(Defaults.mass_matrix_inverse(q)),
            &rows(Feric8.mass_matrix_inverse(q)),
            1e-9,
        );
    }
}
