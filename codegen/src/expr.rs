//! Hash-consed expression DAG with constant folding and algebraic simplification.
//!
//! Every [`Expr`] is an index into a thread-local arena. Building a node looks
//! it up first, so equal subexpressions are one node (common subexpression
//! elimination happens while the recursion runs). Simplification rules are
//! applied at construction: constants fold, `x·0 = 0`, `x·1 = x`, `x+0 = x`,
//! `−(−x) = x`, negations are pulled outwards, commutative operands are
//! ordered canonically. Node ids grow in creation order, so sorting by id is a
//! topological order.

use crate::scalar::Scalar;
use std::cell::RefCell;
use std::collections::HashMap;

/// A symbolic scalar: a node of the thread-local DAG.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, PartialOrd, Ord)]
pub struct Expr(pub(crate) u32);

/// One DAG node.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Node {
    /// Constant (f64 bits).
    Const(u64),
    /// Input variable (index into the arena's variable table).
    Var(u32),
    /// a + b.
    Add(Expr, Expr),
    /// a − b.
    Sub(Expr, Expr),
    /// a · b.
    Mul(Expr, Expr),
    /// a / b.
    Div(Expr, Expr),
    /// −a.
    Neg(Expr),
    /// sin a.
    Sin(Expr),
    /// cos a.
    Cos(Expr),
    /// e^a.
    Exp(Expr),
    /// tanh a.
    Tanh(Expr),
    /// |a|.
    Abs(Expr),
    /// sign a (1, −1, 0 at 0).
    Sign(Expr),
}

#[derive(Default)]
struct Arena {
    nodes: Vec<Node>,
    lookup: HashMap<Node, Expr>,
    labels: Vec<Option<String>>,
    sections: Vec<u32>,
    section_names: Vec<String>,
    current_section: u32,
    vars: Vec<String>,
}

thread_local! {
    static ARENA: RefCell<Arena> = RefCell::new(Arena::new());
}

impl Arena {
    fn new() -> Self {
        Arena {
            section_names: vec![String::new()],
            ..Default::default()
        }
    }
}

/// Clears the thread-local arena. Generation calls this first so ids, and with
/// them the generated text, depend only on the input model.
pub fn reset() {
    ARENA.with(|a| *a.borrow_mut() = Arena::new());
}

/// A new input variable named `name` (printed verbatim, e.g. `q[3]`).
pub fn var(name: &str) -> Expr {
    let idx = ARENA.with(|a| {
        let mut a = a.borrow_mut();
        a.vars.push(name.to_string());
        (a.vars.len() - 1) as u32
    });
    intern(Node::Var(idx))
}

/// The node behind an expression.
pub fn node(e: Expr) -> Node {
    ARENA.with(|a| a.borrow().nodes[e.0 as usize])
}

/// Name of a variable.
pub fn var_name(i: u32) -> String {
    ARENA.with(|a| a.borrow().vars[i as usize].clone())
}

/// Label attached to a node, if any.
pub fn label_of(e: Expr) -> Option<String> {
    ARENA.with(|a| a.borrow().labels[e.0 as usize].clone())
}

/// Section (block header) in force when the node was created.
pub fn section_of(e: Expr) -> String {
    ARENA.with(|a| {
        let a = a.borrow();
        a.section_names[a.sections[e.0 as usize] as usize].clone()
    })
}

/// Begins a new section: nodes created from now on belong to it.
pub fn begin_section(name: &str) {
    ARENA.with(|a| {
        let mut a = a.borrow_mut();
        let id = match a.section_names.iter().position(|s| s == name) {
            Some(i) => i as u32,
            None => {
                a.section_names.push(name.to_string());
                (a.section_names.len() - 1) as u32
            }
        };
        a.current_section = id;
    });
}

fn intern(n: Node) -> Expr {
    ARENA.with(|a| {
        let mut a = a.borrow_mut();
        if let Some(&e) = a.lookup.get(&n) {
            return e;
        }
        let e = Expr(a.nodes.len() as u32);
        a.nodes.push(n);
        a.labels.push(None);
        let s = a.current_section;
        a.sections.push(s);
        a.lookup.insert(n, e);
        e
    })
}

/// A constant node. `-0.0` is folded to `0.0`.
pub fn constant(x: f64) -> Expr {
    let x = if x == 0.0 { 0.0 } else { x };
    intern(Node::Const(x.to_bits()))
}

fn cval(e: Expr) -> Option<f64> {
    match node(e) {
        Node::Const(b) => Some(f64::from_bits(b)),
        _ => None,
    }
}

fn neg_inner(e: Expr) -> Option<Expr> {
    match node(e) {
        Node::Neg(x) => Some(x),
        _ => None,
    }
}

fn ordered(a: Expr, b: Expr) -> (Expr, Expr) {
    // constants first, then by id
    match (cval(a).is_some(), cval(b).is_some()) {
        (false, true) => (b, a),
        (true, false) => (a, b),
        _ => {
            if a <= b {
                (a, b)
            } else {
                (b, a)
            }
        }
    }
}

fn mk_add(a: Expr, b: Expr) -> Expr {
    match (cval(a), cval(b)) {
        (Some(x), Some(y)) => return constant(x + y),
        (Some(0.0), _) => return b,
        (_, Some(0.0)) => return a,
        _ => {}
    }
    match (neg_inner(a), neg_inner(b)) {
        (Some(x), Some(y)) => return mk_neg(mk_add(x, y)),
        (None, Some(y)) => return mk_sub(a, y),
        (Some(x), None) => return mk_sub(b, x),
        _ => {}
    }
    if let Some(y) = cval(b)
        && y < 0.0
    {
        return mk_sub(a, constant(-y));
    }
    if let Some(x) = cval(a)
        && x < 0.0
    {
        return mk_sub(b, constant(-x));
    }
    if a == b {
        return mk_mul(constant(2.0), a);
    }
    if let Some(e) = add_constants(a, b).or_else(|| add_constants(b, a)) {
        return e;
    }
    // (x − y) + y = x
    if let Node::Sub(x, y) = node(a)
        && y == b
    {
        return x;
    }
    if let Node::Sub(x, y) = node(b)
        && y == a
    {
        return x;
    }
    if let Some(one) = pythagoras(a, b) {
        return one;
    }
    let (a, b) = ordered(a, b);
    intern(Node::Add(a, b))
}

fn mk_sub(a: Expr, b: Expr) -> Expr {
    match (cval(a), cval(b)) {
        (Some(x), Some(y)) => return constant(x - y),
        (Some(0.0), _) => return mk_neg(b),
        (_, Some(0.0)) => return a,
        _ => {}
    }
    if a == b {
        return constant(0.0);
    }
    if let Some(e) = sub_constants(a, b) {
        return e;
    }
    // (x + y) − y = x, (x − y) − x = −y, x − (x + y) = −y, x − (x − y) = y
    match node(a) {
        Node::Add(x, y) if y == b => return x,
        Node::Add(x, y) if x == b => return y,
        Node::Sub(x, y) if x == b => return mk_neg(y),
        _ => {}
    }
    match node(b) {
        Node::Add(x, y) if x == a => return mk_neg(y),
        Node::Add(x, y) if y == a => return mk_neg(x),
        Node::Sub(x, y) if x == a => return y,
        _ => {}
    }
    if let Some(y) = neg_inner(b) {
        return mk_add(a, y);
    }
    if let Some(x) = neg_inner(a) {
        return mk_neg(mk_add(x, b));
    }
    if let Some(y) = cval(b)
        && y < 0.0
    {
        return mk_add(a, constant(-y));
    }
    intern(Node::Sub(a, b))
}

/// k + (k2 + x) = (k + k2) + x, k + (x − k2) = x + (k − k2), k + (k2 − x) = (k + k2) − x,
/// with `k` the constant operand `c`.
fn add_constants(c: Expr, e: Expr) -> Option<Expr> {
    let k = cval(c)?;
    match node(e) {
        Node::Add(p, x) => Some(mk_add(constant(k + cval(p)?), x)),
        Node::Sub(x, p) if cval(x).is_none() => Some(mk_add(x, constant(k - cval(p)?))),
        Node::Sub(p, x) => Some(mk_sub(constant(k + cval(p)?), x)),
        _ => None,
    }
}

/// a − b with the constants of a constant operand and a sum or difference
/// gathered: (k2 + x) − k = (k2 − k) + x, k − (k2 + x) = (k − k2) − x, …
fn sub_constants(a: Expr, b: Expr) -> Option<Expr> {
    if let Some(k) = cval(b) {
        return match node(a) {
            Node::Add(p, x) => Some(mk_add(constant(cval(p)? - k), x)),
            Node::Sub(x, p) if cval(x).is_none() => Some(mk_sub(x, constant(cval(p)? + k))),
            Node::Sub(p, x) => Some(mk_sub(constant(cval(p)? - k), x)),
            _ => None,
        };
    }
    let k = cval(a)?;
    match node(b) {
        Node::Add(p, x) => Some(mk_sub(constant(k - cval(p)?), x)),
        Node::Sub(x, p) if cval(x).is_none() => Some(mk_sub(constant(k + cval(p)?), x)),
        Node::Sub(p, x) => Some(mk_add(constant(k - cval(p)?), x)),
        _ => None,
    }
}

/// sin²x + cos²x = 1 (either order).
fn pythagoras(a: Expr, b: Expr) -> Option<Expr> {
    let square_of = |e: Expr| match node(e) {
        Node::Mul(x, y) if x == y => Some(x),
        _ => None,
    };
    let (x, y) = (square_of(a)?, square_of(b)?);
    match (node(x), node(y)) {
        (Node::Sin(p), Node::Cos(r)) | (Node::Cos(p), Node::Sin(r)) if p == r => {
            Some(constant(1.0))
        }
        _ => None,
    }
}

fn mk_neg(a: Expr) -> Expr {
    if let Some(x) = cval(a) {
        return constant(-x);
    }
    match node(a) {
        Node::Neg(x) => x,
        Node::Sub(x, y) => intern(Node::Sub(y, x)),
        _ => intern(Node::Neg(a)),
    }
}

fn mk_mul(a: Expr, b: Expr) -> Expr {
    match (cval(a), cval(b)) {
        (Some(x), Some(y)) => return constant(x * y),
        (Some(0.0), _) => return constant(0.0),
        (_, Some(0.0)) => return constant(0.0),
        (Some(1.0), _) => return b,
        (_, Some(1.0)) => return a,
        (Some(-1.0), _) => return mk_neg(b),
        (_, Some(-1.0)) => return mk_neg(a),
        _ => {}
    }
    // pull signs out so that a·b and (−a)·b share one product
    if let Some(x) = neg_inner(a) {
        return mk_neg(mk_mul(x, b));
    }
    if let Some(y) = neg_inner(b) {
        return mk_neg(mk_mul(a, y));
    }
    if let Some(x) = cval(a)
        && x < 0.0
    {
        return mk_neg(mk_mul(constant(-x), b));
    }
    if let Some(y) = cval(b)
        && y < 0.0
    {
        return mk_neg(mk_mul(a, constant(-y)));
    }
    // fold c1·(c2·x)
    let (a, b) = ordered(a, b);
    if let Some(x) = cval(a)
        && let Node::Mul(p, r) = node(b)
        && let Some(y) = cval(p)
    {
        return mk_mul(constant(x * y), r);
    }
    intern(Node::Mul(a, b))
}

fn mk_div(a: Expr, b: Expr) -> Expr {
    match (cval(a), cval(b)) {
        (Some(x), Some(y)) => return constant(x / y),
        (Some(0.0), _) => return constant(0.0),
        (_, Some(1.0)) => return a,
        (_, Some(y)) => return mk_mul(a, constant(1.0 / y)),
        _ => {}
    }
    if let Some(x) = neg_inner(a) {
        return mk_neg(mk_div(x, b));
    }
    intern(Node::Div(a, b))
}

fn mk_unary(a: Expr, f: fn(f64) -> f64, n: fn(Expr) -> Node) -> Expr {
    match cval(a) {
        Some(x) => constant(f(x)),
        None => intern(n(a)),
    }
}

impl core::ops::Add for Expr {
    type Output = Expr;
    fn add(self, o: Expr) -> Expr {
        mk_add(self, o)
    }
}
impl core::ops::Sub for Expr {
    type Output = Expr;
    fn sub(self, o: Expr) -> Expr {
        mk_sub(self, o)
    }
}
impl core::ops::Mul for Expr {
    type Output = Expr;
    fn mul(self, o: Expr) -> Expr {
        mk_mul(self, o)
    }
}
impl core::ops::Div for Expr {
    type Output = Expr;
    fn div(self, o: Expr) -> Expr {
        mk_div(self, o)
    }
}
impl core::ops::Neg for Expr {
    type Output = Expr;
    fn neg(self) -> Expr {
        mk_neg(self)
    }
}

impl Scalar for Expr {
    fn from_f64(x: f64) -> Self {
        constant(x)
    }
    fn sin_cos(self) -> (Self, Self) {
        (
            mk_unary(self, f64::sin, Node::Sin),
            mk_unary(self, f64::cos, Node::Cos),
        )
    }
    fn exp(self) -> Self {
        mk_unary(self, f64::exp, Node::Exp)
    }
    fn tanh(self) -> Self {
        mk_unary(self, f64::tanh, Node::Tanh)
    }
    fn abs(self) -> Self {
        match neg_inner(self) {
            Some(x) => x.abs(),
            None => mk_unary(self, f64::abs, Node::Abs),
        }
    }
    fn sign(self) -> Self {
        match neg_inner(self) {
            Some(x) => mk_neg(x.sign()),
            None => mk_unary(self, crate::scalar::sign, Node::Sign),
        }
    }
    fn as_const(self) -> Option<f64> {
        cval(self)
    }
    fn label(self, name: &str) -> Self {
        ARENA.with(|a| {
            let mut a = a.borrow_mut();
            let i = self.0 as usize;
            if !matches!(a.nodes[i], Node::Const(_) | Node::Var(_)) && a.labels[i].is_none() {
                a.labels[i] = Some(name.to_string());
            }
        });
        self
    }
    fn section(name: &str) {
        begin_section(name)
    }
}

/// Evaluates expressions numerically with the given variable values
/// (indexed like [`var`] creation order). Used to test the DAG against f64.
pub fn eval(outputs: &[Expr], vars: &[f64]) -> Vec<f64> {
    let max = outputs
        .iter()
        .map(|e| e.0)
        .max()
        .map_or(0, |m| m as usize + 1);
    let nodes: Vec<Node> = ARENA.with(|a| a.borrow().nodes[..max].to_vec());
    let mut val = vec![0.0; max];
    for (i, n) in nodes.iter().enumerate() {
        let g = |e: &Expr| val[e.0 as usize];
        val[i] = match n {
            Node::Const(b) => f64::from_bits(*b),
            Node::Var(k) => vars[*k as usize],
            Node::Add(a, b) => g(a) + g(b),
            Node::Sub(a, b) => g(a) - g(b),
            Node::Mul(a, b) => g(a) * g(b),
            Node::Div(a, b) => g(a) / g(b),
            Node::Neg(a) => -g(a),
            Node::Sin(a) => g(a).sin(),
            Node::Cos(a) => g(a).cos(),
            Node::Exp(a) => g(a).exp(),
            Node::Tanh(a) => g(a).tanh(),
            Node::Abs(a) => g(a).abs(),
            Node::Sign(a) => crate::scalar::sign(g(a)),
        };
    }
    outputs.iter().map(|e| val[e.0 as usize]).collect()
}

/// Partial derivatives ∂outputs[i]/∂wrt[j] (rows: outputs, columns: `wrt`,
/// which must be variables), by forward-mode differentiation of the DAG:
/// one pass over the reachable nodes per variable, each derivative node
/// built once (memoised) and simplified like any node, so subexpressions
/// that do not depend on a variable fold to 0 and shared terms stay shared
/// with the function itself.
pub fn diff(outputs: &[Expr], wrt: &[Expr]) -> Vec<Vec<Expr>> {
    let nodes = reachable(outputs);
    let zero = constant(0.0);
    let one = constant(1.0);
    let mut cols: Vec<Vec<Expr>> = Vec::with_capacity(wrt.len());
    for &x in wrt {
        debug_assert!(
            matches!(node(x), Node::Var(_)),
            "diff with respect to a non-variable"
        );
        let mut d: HashMap<Expr, Expr> = HashMap::with_capacity(nodes.len());
        for &e in &nodes {
            // operands have smaller ids, so they are done
            let g = |a: Expr| d.get(&a).copied().unwrap_or(zero);
            let de = match node(e) {
                Node::Const(_) => zero,
                Node::Var(_) => {
                    if e == x {
                        one
                    } else {
                        zero
                    }
                }
                Node::Add(a, b) => mk_add(g(a), g(b)),
                Node::Sub(a, b) => mk_sub(g(a), g(b)),
                Node::Mul(a, b) => mk_add(mk_mul(g(a), b), mk_mul(a, g(b))),
                // (a/b)' = (a' − (a/b) b') / b
                Node::Div(a, b) => mk_div(mk_sub(g(a), mk_mul(e, g(b))), b),
                Node::Neg(a) => mk_neg(g(a)),
                Node::Sin(a) => mk_mul(mk_unary(a, f64::cos, Node::Cos), g(a)),
                Node::Cos(a) => mk_neg(mk_mul(mk_unary(a, f64::sin, Node::Sin), g(a))),
                Node::Exp(a) => mk_mul(e, g(a)),
                Node::Tanh(a) => mk_mul(mk_sub(one, mk_mul(e, e)), g(a)),
                // |a|' = sign(a) a' (0 at a = 0, a subgradient)
                Node::Abs(a) => mk_mul(a.sign(), g(a)),
                Node::Sign(_) => zero,
            };
            if de != zero {
                d.insert(e, de);
            }
        }
        cols.push(
            outputs
                .iter()
                .map(|o| d.get(o).copied().unwrap_or(zero))
                .collect(),
        );
    }
    (0..outputs.len())
        .map(|i| cols.iter().map(|c| c[i]).collect())
        .collect()
}

/// Operation counts of the part of the DAG reachable from some outputs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OpCount {
    /// Multiplications.
    pub mul: usize,
    /// Additions and subtractions.
    pub add: usize,
    /// Divisions.
    pub div: usize,
    /// Negations, absolute values and signs (sign-bit operations).
    pub neg: usize,
    /// sin/cos evaluations (a `sin_cos` pair counts once).
    pub trig: usize,
    /// exp and tanh evaluations.
    pub transcendental: usize,
}

/// Operands of a node (none for constants and variables).
pub fn operands(e: Expr) -> Vec<Expr> {
    match node(e) {
        Node::Add(a, b) | Node::Sub(a, b) | Node::Mul(a, b) | Node::Div(a, b) => vec![a, b],
        Node::Neg(a)
        | Node::Sin(a)
        | Node::Cos(a)
        | Node::Exp(a)
        | Node::Tanh(a)
        | Node::Abs(a)
        | Node::Sign(a) => vec![a],
        Node::Const(_) | Node::Var(_) => Vec::new(),
    }
}

/// Every node reachable from `outputs`, sorted by id (a topological order).
pub fn reachable(outputs: &[Expr]) -> Vec<Expr> {
    let mut seen = std::collections::HashSet::new();
    let mut stack: Vec<Expr> = outputs.to_vec();
    while let Some(e) = stack.pop() {
        if !seen.insert(e) {
            continue;
        }
        stack.extend(operands(e));
    }
    let mut v: Vec<Expr> = seen.into_iter().collect();
    v.sort();
    v
}

/// Counts operations over the DAG reachable from `outputs`.
pub fn count_ops(outputs: &[Expr]) -> OpCount {
    let mut c = OpCount::default();
    let mut trig_args = std::collections::HashSet::new();
    for e in reachable(outputs) {
        match node(e) {
            Node::Add(..) | Node::Sub(..) => c.add += 1,
            Node::Mul(..) => c.mul += 1,
            Node::Div(..) => c.div += 1,
            Node::Neg(_) | Node::Abs(_) | Node::Sign(_) => c.neg += 1,
            Node::Sin(a) | Node::Cos(a) => {
                trig_args.insert(a);
            }
            Node::Exp(_) | Node::Tanh(_) => c.transcendental += 1,
            Node::Const(_) | Node::Var(_) => {}
        }
    }
    c.trig = trig_args.len();
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diff_matches_hand_derivatives_and_finite_differences() {
        reset();
        let x = var("x[0]");
        let y = var("x[1]");
        let (sx, cx) = x.sin_cos();
        let (_, cy) = y.sin_cos();
        let one = constant(1.0);
        // f = sin x · y + exp(x y) / (1 + y²) − tanh(x − y) cos y
        let f = sx * y + (x * y).exp() / (one + y * y) - (x - y).tanh() * cy;
        let g = cx * cx + constant(3.0) * x; // no y
        let d = diff(&[f, g], &[x, y]);
        assert_eq!(d[1][1], constant(0.0), "∂g/∂y folds to 0");
        for &(a, b) in &[(0.3, -0.7), (1.2, 0.4), (-2.0, 1.5)] {
            let v = eval(&[d[0][0], d[0][1], d[1][0]], &[a, b]);
            let (t, e) = ((a - b).tanh(), (a * b).exp());
            let sech2 = 1.0 - t * t;
            let fx = a.cos() * b + b * e / (1.0 + b * b) - sech2 * b.cos();
            let fy = a.sin()
                + (a * e * (1.0 + b * b) - 2.0 * b * e) / (1.0 + b * b).powi(2)
                + sech2 * b.cos()
                + t * b.sin();
            let gx = -2.0 * a.cos() * a.sin() + 3.0;
            for (got, want) in v.iter().zip([fx, fy, gx]) {
                assert!(
                    (got - want).abs() < 1e-12 * want.abs().max(1.0),
                    "{got} vs {want}"
                );
            }
            // central differences of the function itself
            let h = 1e-6;
            let fd = |da: f64, db: f64| {
                let p = eval(&[f], &[a + da, b + db])[0];
                let m = eval(&[f], &[a - da, b - db])[0];
                (p - m) / (2.0 * h)
            };
            assert!((fd(h, 0.0) - v[0]).abs() < 1e-6 * v[0].abs().max(1.0));
            assert!((fd(0.0, h) - v[1]).abs() < 1e-6 * v[1].abs().max(1.0));
        }
        reset();
    }
}
