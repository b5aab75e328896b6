//! Expression DAG → straight-line Rust (quote → syn → prettyplease).
//!
//! Every operation node reachable from a function's outputs becomes one
//! `let`, in node-id order (a topological order). Nodes labelled by the
//! recursion keep their physical names (`w_boom_z`, `f_stick_x`), others are
//! numbered `t0, t1, …`. A `// link boom` header opens each block.

use crate::expr::{self, Expr, Node, OpCount};
use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};
use std::collections::{HashMap, HashSet};

/// Marker macro replaced by a line comment after pretty-printing.
const SECTION_MARK: &str = "__sylva_section";

/// Shape of a generated function's result.
pub enum Output {
    /// `[f64; N]`.
    Vector(Vec<Expr>),
    /// `[[f64; N]; N]`.
    Matrix(Vec<Vec<Expr>>),
}

impl Output {
    fn exprs(&self) -> Vec<Expr> {
        match self {
            Output::Vector(v) => v.clone(),
            Output::Matrix(m) => m.iter().flatten().copied().collect(),
        }
    }
}

/// One function to emit.
pub struct FnSpec<'a> {
    /// Function name.
    pub name: &'a str,
    /// Doc comment.
    pub doc: String,
    /// Input array names (each `&[f64; N]`).
    pub inputs: &'a [&'a str],
    /// Result expressions.
    pub output: Output,
}

/// An f64 literal token (negatives as a unary minus).
pub fn lit(x: f64) -> TokenStream {
    if x.is_nan() {
        return quote!(f64::NAN);
    }
    if x.is_infinite() {
        return if x > 0.0 { quote!(f64::INFINITY) } else { quote!(f64::NEG_INFINITY) };
    }
    let l = Literal::f64_unsuffixed(x.abs());
    if x < 0.0 { quote!((-#l)) } else { quote!(#l) }
}

fn var_tokens(name: &str) -> TokenStream {
    // names are "arr[i]"
    match name.split_once('[') {
        Some((arr, rest)) => {
            let idx: usize = rest.trim_end_matches(']').parse().unwrap_or(0);
            let a = format_ident!("{}", arr);
            let i = Literal::usize_unsuffixed(idx);
            quote!(#a[#i])
        }
        None => {
            let a = format_ident!("{}", name);
            quote!(#a)
        }
    }
}

fn sanitize(label: &str) -> String {
    let s: String = label
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' })
        .collect();
    if s.chars().next().is_some_and(|c| c.is_ascii_digit()) { format!("v_{s}") } else { s }
}

/// Emits one function body and returns it with its operation counts.
pub fn emit_fn(spec: &FnSpec<'_>, n: usize) -> (TokenStream, OpCount) {
    let outs = spec.output.exprs();
    let nodes = expr::reachable(&outs);
    let ops = expr::count_ops(&outs);
    let reach: HashSet<Expr> = nodes.iter().copied().collect();
    // name of each emitted node
    let mut names: HashMap<Expr, TokenStream> = HashMap::new();
    let mut used: HashSet<String> = HashSet::new();
    let mut counter = 0usize;
    let mut fresh = |label: Option<String>, used: &mut HashSet<String>| -> String {
        if let Some(l) = label {
            let base = sanitize(&l);
            let mut cand = base.clone();
            let mut k = 1;
            while used.contains(&cand) {
                k += 1;
                cand = format!("{base}_{k}");
            }
            used.insert(cand.clone());
            cand
        } else {
            loop {
                let cand = format!("t{counter}");
                counter += 1;
                if used.insert(cand.clone()) {
                    return cand;
                }
            }
        }
    };
    let mut stmts: Vec<TokenStream> = Vec::new();
    let mut last_section = String::new();
    let mut done_cos: HashSet<Expr> = HashSet::new();
    let operand = |e: Expr, names: &HashMap<Expr, TokenStream>| -> TokenStream {
        match expr::node(e) {
            Node::Const(b) => lit(f64::from_bits(b)),
            Node::Var(k) => var_tokens(&expr::var_name(k)),
            _ => names.get(&e).cloned().unwrap_or_else(|| quote!(f64::NAN)),
        }
    };
    // cos node of each trig argument, for sin_cos pairing
    let mut cos_of: HashMap<Expr, Expr> = HashMap::new();
    for &e in &nodes {
        if let Node::Cos(a) = expr::node(e) {
            cos_of.insert(a, e);
        }
    }
    for &e in &nodes {
        let nd = expr::node(e);
        if matches!(nd, Node::Const(_) | Node::Var(_)) || done_cos.contains(&e) {
            continue;
        }
        let section = expr::section_of(e);
        if section != last_section && !section.is_empty() {
            let mark = format_ident!("{}", SECTION_MARK);
            stmts.push(quote!(#mark!(#section);));
            last_section = section;
        }
        let name = fresh(expr::label_of(e), &mut used);
        let id = format_ident!("{}", name);
        names.insert(e, quote!(#id));
        let o = |x: Expr| operand(x, &names);
        let pair_cos = match nd {
            Node::Sin(a) => cos_of.get(&a).copied().filter(|c| reach.contains(c)),
            _ => None,
        };
        if let (Node::Sin(a), Some(c)) = (nd, pair_cos) {
            let arg = o(a);
            let cname = fresh(expr::label_of(c), &mut used);
            let cid = format_ident!("{}", cname);
            names.insert(c, quote!(#cid));
            done_cos.insert(c);
            stmts.push(quote!(let (#id, #cid) = f64::sin_cos(#arg);));
            continue;
        }
        let rhs = match nd {
            Node::Add(a, b) => {
                let (a, b) = (o(a), o(b));
                quote!(#a + #b)
            }
            Node::Sub(a, b) => {
                let (a, b) = (o(a), o(b));
                quote!(#a - #b)
            }
            Node::Mul(a, b) => {
                let (a, b) = (o(a), o(b));
                quote!(#a * #b)
            }
            Node::Div(a, b) => {
                let (a, b) = (o(a), o(b));
                quote!(#a / #b)
            }
            Node::Neg(a) => {
                let a = o(a);
                quote!(-#a)
            }
            Node::Sin(a) => {
                let a = o(a);
                quote!(f64::sin(#a))
            }
            Node::Cos(a) => {
                let a = o(a);
                quote!(f64::cos(#a))
            }
            Node::Exp(a) => {
                let a = o(a);
                quote!(f64::exp(#a))
            }
            Node::Tanh(a) => {
                let a = o(a);
                quote!(f64::tanh(#a))
            }
            Node::Const(_) | Node::Var(_) => continue,
        };
        stmts.push(quote!(let #id = #rhs;));
    }
    let nlit = Literal::usize_unsuffixed(n);
    let fname = format_ident!("{}", spec.name);
    let doc = &spec.doc;
    let args: Vec<TokenStream> = spec
        .inputs
        .iter()
        .map(|a| {
            let id = format_ident!("{}", a);
            quote!(#id: &[f64; #nlit])
        })
        .collect();
    let (ret_ty, ret) = match &spec.output {
        Output::Vector(v) => {
            let items: Vec<TokenStream> = v.iter().map(|&e| operand(e, &names)).collect();
            (quote!([f64; #nlit]), quote!([#(#items),*]))
        }
        Output::Matrix(m) => {
            let rows: Vec<TokenStream> = m
                .iter()
                .map(|row| {
                    let items: Vec<TokenStream> = row.iter().map(|&e| operand(e, &names)).collect();
                    quote!([#(#items),*])
                })
                .collect();
            (quote!([[f64; #nlit]; #nlit]), quote!([#(#rows),*]))
        }
    };
    let body = quote! {
        #[doc = #doc]
        #[inline]
        #[allow(unused_variables, clippy::all, clippy::pedantic)]
        pub fn #fname(#(#args),*) -> #ret_ty {
            #(#stmts)*
            #ret
        }
    };
    (body, ops)
}

/// Pretty-prints a token stream and turns section markers into comments.
pub fn pretty(tokens: TokenStream) -> Result<String, syn::Error> {
    let file: syn::File = syn::parse2(tokens)?;
    let text = prettyplease::unparse(&file);
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let t = line.trim_start();
        if let Some(rest) = t.strip_prefix(SECTION_MARK) {
            let indent = &line[..line.len() - t.len()];
            let label = rest.trim_start_matches("!(\"").trim_end_matches("\");");
            if !out.ends_with("{\n") {
                out.push('\n');
            }
            out.push_str(indent);
            out.push_str("// ");
            out.push_str(label);
            out.push('\n');
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    Ok(out)
}
