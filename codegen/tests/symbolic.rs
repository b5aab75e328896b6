//! The symbolic DAG evaluates to exactly what the f64 recursion computes, and
//! the simplifier does what it promises.

use sylva_codegen::expr::{self, Expr, Node};
use sylva_codegen::{Dynamics, Scalar, generate, load_machine};

fn feric() -> sylva_codegen::Machine {
    load_machine(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../model/feric.toml"
    )))
    .expect("feric.toml parses")
}

/// Deterministic pseudo-random numbers (no dependency needed).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
    }
}

#[test]
fn symbolic_dag_evaluates_like_f64_recursion() {
    let m = feric();
    let d = Dynamics::new(m);
    let n = d.dof();
    expr::reset();
    let q: Vec<Expr> = (0..n).map(|i| expr::var(&format!("q[{i}]"))).collect();
    let qd: Vec<Expr> = (0..n).map(|i| expr::var(&format!("qd[{i}]"))).collect();
    let qdd: Vec<Expr> = (0..n).map(|i| expr::var(&format!("qdd[{i}]"))).collect();
    let sym = d.inverse_dynamics(&q, &qd, &qdd);
    let msym: Vec<Expr> = d.mass_matrix(&q).into_iter().flatten().collect();
    let mut rng = Lcg(7);
    for _ in 0..50 {
        let vals: Vec<f64> = (0..3 * n).map(|_| rng.next()).collect();
        let (qv, rest) = vals.split_at(n);
        let (qdv, qddv) = rest.split_at(n);
        let num = d.inverse_dynamics(qv, qdv, qddv);
        let ev = expr::eval(&sym, &vals);
        for (a, b) in num.iter().zip(&ev) {
            assert!((a - b).abs() <= 1e-9 * (1.0 + a.abs()), "{a} vs {b}");
        }
        let mnum: Vec<f64> = d.mass_matrix(qv).into_iter().flatten().collect();
        let mev = expr::eval(&msym, &vals);
        for (a, b) in mnum.iter().zip(&mev) {
            assert!((a - b).abs() <= 1e-9 * (1.0 + a.abs()), "{a} vs {b}");
        }
    }
}

#[test]
fn simplifier_folds_identities() {
    expr::reset();
    let x = expr::var("x[0]");
    let zero = Expr::from_f64(0.0);
    let one = Expr::from_f64(1.0);
    assert_eq!(x * zero, zero);
    assert_eq!(x * one, x);
    assert_eq!(x + zero, x);
    assert_eq!(-(-x), x);
    assert_eq!(x - x, zero);
    let y = expr::var("x[1]");
    assert_eq!(x + y, y + x, "commutative operands are canonical");
    assert_eq!(x * y, y * x);
    assert_eq!((-x) * y, -(x * y));
    assert!(matches!(
        expr::node(Expr::from_f64(2.0) * Expr::from_f64(3.0)),
        Node::Const(_)
    ));
    // hash-consing: building the same expression twice gives the same node
    let a = (x * y + x).sin_cos().0;
    let b = (y * x + x).sin_cos().0;
    assert_eq!(a, b);
}

#[test]
fn generation_is_deterministic() {
    let m = feric();
    let cfg = sylva_codegen::Config::default();
    let a = generate(&m, &cfg).expect("generates").code;
    let b = generate(&m, &cfg).expect("generates").code;
    assert_eq!(a, b);
    assert!(a.starts_with("// @generated"));
}
