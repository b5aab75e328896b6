//! Shared helpers of the integration tests: seeded random states, model
//! cases (generated functions next to the TOML they came from), norms and
//! tolerant comparisons, a fixed-step RK4 integrator.
#![allow(dead_code, unused_macros)]

use std::path::PathBuf;
use sylva::{InterpretedModel, Role};

/// Absolute path of a file of the repository.
pub fn repo(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Deterministic pseudo-random numbers (64-bit LCG, high bits).
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        let mut r = Rng(seed ^ 0x9E37_79B9_7F4A_7C15);
        r.next_u64();
        r
    }
    fn next_u64(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0
    }
    /// Uniform in [-1, 1).
    pub fn unit(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
    }
    /// Uniform in [-a, a).
    pub fn range(&mut self, a: f64) -> f64 {
        a * self.unit()
    }
    /// n values uniform in [-a, a).
    pub fn vec(&mut self, n: usize, a: f64) -> Vec<f64> {
        (0..n).map(|_| self.range(a)).collect()
    }
}

/// f(q, q̇) or f(q, q̇, x) on slices.
pub type Fn2 = fn(&[f64], &[f64]) -> Vec<f64>;
pub type Fn3 = fn(&[f64], &[f64], &[f64]) -> Vec<f64>;
/// An acceleration field q̈ = f(q, q̇).
pub type Field<'a> = &'a dyn Fn(&[f64], &[f64]) -> Vec<f64>;

/// The generated free functions of one model, on slices.
#[derive(Clone, Copy)]
pub struct Fixed {
    pub name: &'static str,
    pub dof: usize,
    pub coordinates: &'static [sylva::Coordinate<'static>],
    pub preload: &'static [f64],
    pub mass_matrix: fn(&[f64]) -> Vec<Vec<f64>>,
    pub coriolis: Fn2,
    pub gravity: fn(&[f64]) -> Vec<f64>,
    pub joint_forces: Fn2,
    pub bias: Fn2,
    pub inverse_dynamics: Fn3,
    pub forward_dynamics: Fn3,
}

/// A slice as a fixed-size array reference (the length is the test's business).
pub fn arr<const N: usize>(s: &[f64]) -> &[f64; N] {
    s.try_into().expect("slice length equals the model DOF")
}

/// `Fixed` for a generated module, e.g. `fixed!(sylva::models::feric8)`.
macro_rules! fixed {
    ($($m:ident)::+) => {{
        use $($m)::+ as g;
        use $crate::common::arr;
        $crate::common::Fixed {
            name: g::NAME,
            dof: g::DOF,
            coordinates: &g::COORDINATES,
            preload: &g::PRELOAD,
            mass_matrix: |q| g::mass_matrix(arr(q)).iter().map(|r| r.to_vec()).collect(),
            coriolis: |q, qd| g::coriolis(arr(q), arr(qd)).to_vec(),
            gravity: |q| g::gravity(arr(q)).to_vec(),
            joint_forces: |q, qd| g::joint_forces(arr(q), arr(qd)).to_vec(),
            bias: |q, qd| g::bias(arr(q), arr(qd)).to_vec(),
            inverse_dynamics: |q, qd, qdd| g::inverse_dynamics(arr(q), arr(qd), arr(qdd)).to_vec(),
            forward_dynamics: |q, qd, t| g::forward_dynamics(arr(q), arr(qd), arr(t)).to_vec(),
        }
    }};
}

/// One model under test: its generated functions and the TOML (+ variant)
/// they were generated from.
#[derive(Clone)]
pub struct Case {
    pub fixed: Fixed,
    pub toml: PathBuf,
    pub variant: Option<&'static str>,
    /// Scale of random generalized forces.
    pub tau_scale: f64,
}

impl Case {
    /// A built-in model (from `model/feric.toml`).
    pub fn feric(fixed: Fixed) -> Case {
        Case {
            fixed,
            toml: repo("model/feric.toml"),
            variant: Some(fixed.name),
            tau_scale: 1e5,
        }
    }
    /// A test model `tests/models/<name>.toml`.
    pub fn test_model(fixed: Fixed) -> Case {
        let tau_scale = if fixed.name.starts_with("feric") {
            1e5
        } else {
            10.0
        };
        Case {
            fixed,
            toml: repo(&format!("tests/models/{}.toml", fixed.name)),
            variant: None,
            tau_scale,
        }
    }
    /// The same model, interpreted from its TOML.
    pub fn interpreted(&self) -> InterpretedModel {
        InterpretedModel::from_file(&self.toml, self.variant)
            .unwrap_or_else(|e| panic!("{}: {e}", self.toml.display()))
    }
    pub fn name(&self) -> &'static str {
        self.fixed.name
    }
    pub fn dof(&self) -> usize {
        self.fixed.dof
    }
    /// A random state: base coordinates ±0.05 m/rad, others ±1, rates ±1,
    /// accelerations ±2, forces ±`tau_scale`.
    pub fn random_state(&self, rng: &mut Rng) -> State {
        let q = self
            .fixed
            .coordinates
            .iter()
            .map(|c| {
                if is_base(c) {
                    rng.range(0.05)
                } else {
                    rng.range(1.0)
                }
            })
            .collect();
        let n = self.dof();
        State {
            q,
            qd: rng.vec(n, 1.0),
            qdd: rng.vec(n, 2.0),
            tau: rng.vec(n, self.tau_scale),
        }
    }
}

/// A base (tyre-spring) coordinate.
pub fn is_base(c: &sylva::Coordinate<'_>) -> bool {
    c.role == Role::SpringDamper && matches!(c.name, "bounce" | "pitch" | "roll")
}

/// Every built-in and test model, generated. Also checks that the list is
/// complete, so a new `tests/models/*.toml` is not silently left untested.
macro_rules! all_cases {
    () => {{
        use $crate::common::Case;
        let cases = vec![
            Case::feric(fixed!(sylva::models::feric8)),
            Case::feric(fixed!(sylva::models::feric5)),
            Case::feric(fixed!(sylva::models::feric3)),
            Case::test_model(fixed!(crate::test_models::bouncer)),
            Case::test_model(fixed!(crate::test_models::feric_undamped)),
            Case::test_model(fixed!(crate::test_models::hooke)),
            Case::test_model(fixed!(crate::test_models::pendulum)),
            Case::test_model(fixed!(crate::test_models::planar2)),
            Case::test_model(fixed!(crate::test_models::slider)),
            Case::test_model(fixed!(crate::test_models::spinner)),
            Case::test_model(fixed!(crate::test_models::spring_arm)),
            Case::test_model(fixed!(crate::test_models::tree)),
        ];
        for m in crate::test_models::ALL.iter().chain(sylva::models::ALL) {
            assert!(
                cases.iter().any(|c| c.name() == m.name()),
                "model `{}` is generated but missing from all_cases! in tests/common/mod.rs",
                m.name()
            );
        }
        cases
    }};
}

/// A state of a model.
#[derive(Clone, Debug)]
pub struct State {
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    pub tau: Vec<f64>,
}

/// Euclidean norm.
pub fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Frobenius norm.
pub fn norm_m(m: &[Vec<f64>]) -> f64 {
    m.iter().map(|r| norm(r).powi(2)).sum::<f64>().sqrt()
}

/// Largest absolute difference.
pub fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "lengths differ");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Asserts |a − b|∞ ≤ rel · max(|a|, |b|) + abs.
#[track_caller]
pub fn assert_close(what: &str, a: &[f64], b: &[f64], rel: f64, abs: f64) {
    let d = max_diff(a, b);
    let scale = norm(a).max(norm(b));
    assert!(
        d <= rel * scale + abs,
        "{what}: differ by {d:e} (scale {scale:e})\n  {a:?}\n  {b:?}"
    );
}

/// Matrix version of [`assert_close`] (Frobenius norm as the scale).
#[track_caller]
pub fn assert_close_m(what: &str, a: &[Vec<f64>], b: &[Vec<f64>], rel: f64, abs: f64) {
    let fa: Vec<f64> = a.iter().flatten().copied().collect();
    let fb: Vec<f64> = b.iter().flatten().copied().collect();
    assert_close(what, &fa, &fb, rel, abs);
}

/// a + s b.
pub fn axpy(a: &[f64], s: f64, b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + s * y).collect()
}

/// Dot product.
pub fn dotv(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// M v.
pub fn mat_vec(m: &[Vec<f64>], v: &[f64]) -> Vec<f64> {
    m.iter().map(|r| dotv(r, v)).collect()
}

/// One classical RK4 step of q̈ = f(q, q̇).
pub fn rk4_step(f: Field<'_>, q: &[f64], qd: &[f64], h: f64) -> (Vec<f64>, Vec<f64>) {
    let a1 = f(q, qd);
    let (q2, v2) = (axpy(q, 0.5 * h, qd), axpy(qd, 0.5 * h, &a1));
    let a2 = f(&q2, &v2);
    let (q3, v3) = (axpy(q, 0.5 * h, &v2), axpy(qd, 0.5 * h, &a2));
    let a3 = f(&q3, &v3);
    let (q4, v4) = (axpy(q, h, &v3), axpy(qd, h, &a3));
    let a4 = f(&q4, &v4);
    let n = q.len();
    let mut qn = q.to_vec();
    let mut vn = qd.to_vec();
    for i in 0..n {
        qn[i] += h / 6.0 * (qd[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
        vn[i] += h / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
    }
    (qn, vn)
}

/// Times (linearly interpolated) at which a sampled signal crosses zero upward.
pub fn upward_crossings(t: &[f64], x: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    for k in 1..x.len() {
        if x[k - 1] < 0.0 && x[k] >= 0.0 {
            let s = x[k - 1] / (x[k - 1] - x[k]);
            out.push(t[k - 1] + s * (t[k] - t[k - 1]));
        }
    }
    out
}

/// Mean period from upward zero crossings (needs at least two).
#[track_caller]
pub fn mean_period(t: &[f64], x: &[f64]) -> f64 {
    let c = upward_crossings(t, x);
    assert!(c.len() >= 2, "fewer than two upward zero crossings: {c:?}");
    (c[c.len() - 1] - c[0]) / (c.len() - 1) as f64
}

/// Feric8 through the required `FixedModel` methods only, so the defaults run.
pub struct Defaults;

impl sylva::FixedModel<8> for Defaults {
    const NAME: &'static str = "feric8-defaults";
    const COORDINATES: [sylva::Coordinate<'static>; 8] = sylva::models::feric8::COORDINATES;
    fn mass_matrix(&self, q: &[f64; 8]) -> [[f64; 8]; 8] {
        sylva::models::feric8::mass_matrix(q)
    }
    fn coriolis(&self, q: &[f64; 8], qd: &[f64; 8]) -> [f64; 8] {
        sylva::models::feric8::coriolis(q, qd)
    }
    fn gravity(&self, q: &[f64; 8]) -> [f64; 8] {
        sylva::models::feric8::gravity(q)
    }
    fn joint_forces(&self, q: &[f64; 8], qd: &[f64; 8]) -> [f64; 8] {
        sylva::models::feric8::joint_forces(q, qd)
    }
    fn bias(&self, q: &[f64; 8], qd: &[f64; 8]) -> [f64; 8] {
        sylva::models::feric8::bias(q, qd)
    }
    fn inverse_dynamics(&self, q: &[f64; 8], qd: &[f64; 8], qdd: &[f64; 8]) -> [f64; 8] {
        sylva::models::feric8::inverse_dynamics(q, qd, qdd)
    }
    fn forward_dynamics(&self, q: &[f64; 8], qd: &[f64; 8], tau: &[f64; 8]) -> [f64; 8] {
        sylva::models::feric8::forward_dynamics(q, qd, tau)
    }
}
