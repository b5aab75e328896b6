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
    /// `[f64; len]`.
    Vector(Vec<Expr>),
    /// `[[f64; cols]; rows]` (rows of equal length).
    Matrix(Vec<Vec<Expr>>),
    /// A tuple of results.
    Tuple(Vec<Output>),
    /// `[T; len]` of results of one shape.
    Array(Vec<Output>),
}

impl Output {
    fn exprs(&self) -> Vec<Expr> {
        match self {
            Output::Vector(v) => v.clone(),
            Output::Matrix(m) => m.iter().flatten().copied().collect(),
            Output::Tuple(t) | Output::Array(t) => t.iter().flat_map(Output::exprs).collect(),
        }
    }

    /// Return type and value.
    fn tokens(
        &self,
        elem: &TokenStream,
        operand: &dyn Fn(Expr) -> TokenStream,
    ) -> (TokenStream, TokenStream) {
        match self {
            Output::Vector(v) => {
                let n = Literal::usize_unsuffixed(v.len());
                let items = v.iter().map(|&e| operand(e));
                (quote!([#elem; #n]), quote!([#(#items),*]))
            }
            Output::Matrix(m) => {
                let r = Literal::usize_unsuffixed(m.len());
                let c = Literal::usize_unsuffixed(m.first().map_or(0, Vec::len));
                let rows = m.iter().map(|row| {
                    let items = row.iter().map(|&e| operand(e));
                    quote!([#(#items),*])
                });
                (quote!([[#elem; #c]; #r]), quote!([#(#rows),*]))
            }
            Output::Tuple(t) => {
                let (tys, vals): (Vec<_>, Vec<_>) =
                    t.iter().map(|o| o.tokens(elem, operand)).unzip();
                (quote!((#(#tys),*)), quote!((#(#vals),*)))
            }
            Output::Array(t) => {
                let n = Literal::usize_unsuffixed(t.len());
                let (tys, vals): (Vec<_>, Vec<_>) =
                    t.iter().map(|o| o.tokens(elem, operand)).unzip();
                let ty = tys.into_iter().next().unwrap_or_else(|| elem.clone());
                (quote!([#ty; #n]), quote!([#(#vals),*]))
            }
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
    /// Also emit `NAME_lanes`: the function on N states at once (vector
    /// results only).
    pub lanes: bool,
}

/// An f64 literal token (negatives as a unary minus).
pub fn lit(x: f64) -> TokenStream {
    if x.is_nan() {
        return quote!(f64::NAN);
    }
    if x.is_infinite() {
        return if x > 0.0 {
            quote!(f64::INFINITY)
        } else {
            quote!(f64::NEG_INFINITY)
        };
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
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.chars().next().is_some_and(|c| c.is_ascii_digit()) {
        format!("v_{s}")
    } else {
        s
    }
}

/// Names declared per `let` (see the declarations in [`emit_fn`]).
const DECLARATION_GROUP: usize = 64;

/// Section name of the batched trigonometry at the top of a function.
const TRIG_SECTION: &str = "sin and cos of the joint angles";

/// Emits one function body and returns it with its operation counts.
///
/// Besides one `let` per node: the sines and cosines of input variables
/// are computed together by one `sin_cos_n` call at the top, and a product
/// used only by one sum is fused with it into `F::mul_add` (one FMA
/// instruction in the variant for CPUs with FMA, `a * b + c` otherwise).
pub fn emit_fn(spec: &FnSpec<'_>, n: usize, rt: &syn::Path) -> (TokenStream, OpCount) {
    let outs = spec.output.exprs();
    let nodes = expr::reachable(&outs);
    let ops = expr::count_ops(&outs);
    let reach: HashSet<Expr> = nodes.iter().copied().collect();
    // uses of each node inside this function (outputs count as uses)
    let mut uses: HashMap<Expr, usize> = HashMap::new();
    for e in outs
        .iter()
        .copied()
        .chain(nodes.iter().flat_map(|&e| expr::operands(e)))
    {
        *uses.entry(e).or_default() += 1;
    }
    let is_mul = |e: Expr| matches!(expr::node(e), Node::Mul(..));
    let single_mul = |e: Expr| is_mul(e) && uses.get(&e) == Some(&1) && !outs.contains(&e);
    // products fused into the sum that uses them: sum -> (product, product is left operand)
    let mut fused: HashMap<Expr, (Expr, bool)> = HashMap::new();
    let mut inlined: HashSet<Expr> = HashSet::new();
    for &e in &nodes {
        if let Node::Add(a, b) | Node::Sub(a, b) = expr::node(e) {
            let pick = if single_mul(a) && !inlined.contains(&a) {
                Some((a, true))
            } else if single_mul(b) && !inlined.contains(&b) {
                Some((b, false))
            } else {
                None
            };
            if let Some((m, left)) = pick {
                fused.insert(e, (m, left));
                inlined.insert(m);
            }
        }
    }
    let scalar = Body {
        spec,
        n,
        rt,
        nodes: &nodes,
        reach: &reach,
        fused: &fused,
        inlined: &inlined,
    };
    let (stmts, ret_ty, ret, args) = scalar.render(false);
    let fname = format_ident!("{}", spec.name);
    let doc = &spec.doc;
    let generic = format_ident!("{}_with", spec.name);
    let fused = format_ident!("{}_fma", spec.name);
    let call: Vec<proc_macro2::Ident> =
        spec.inputs.iter().map(|a| format_ident!("{}", a)).collect();
    let fused_doc = format!(
        " [`{}`] compiled for x86-64 CPUs with FMA and AVX2.",
        spec.name
    );
    // one body, compiled twice: for the build's target and, on x86-64, for
    // CPUs with FMA (chosen at run time), where every fused product is one
    // instruction
    let generic_doc = format!(
        " [`{}`] with a chosen fused multiply–add: `{}_with::<math::Unfused>` gives the \
         same bits on every CPU of the build's target, `math::Fused` rounds each fused \
         product once.",
        spec.name, spec.name
    );
    let body = quote! {
        #[doc = #generic_doc]
        #[inline(always)]
        #[allow(unused_variables, unused_parens, clippy::all, clippy::pedantic)]
        #[deny(clippy::panic, clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]
        pub fn #generic<F: #rt::math::MulAdd>(#(#args),*) -> #ret_ty {
            #(#stmts)*
            #ret
        }

        #[doc = #fused_doc]
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        fn #fused(#(#args),*) -> #ret_ty {
            #generic::<#rt::math::Fused>(#(#call),*)
        }

        #[doc = #doc]
        #[inline]
        pub fn #fname(#(#args),*) -> #ret_ty {
            #[cfg(target_arch = "x86_64")]
            if #rt::math::fma_detected() {
                // SAFETY: the CPU has AVX2 and FMA (detected at run time)
                return unsafe { #fused(#(#call),*) };
            }
            #generic::<#rt::math::Unfused>(#(#call),*)
        }
    };
    if !spec.lanes {
        return (body, ops);
    }
    let Output::Vector(v) = &spec.output else {
        unreachable!("lane variants are generated for vector results only")
    };
    let (stmts, lane_ret_ty, ret, lane_args) = scalar.render(true);
    let len = Literal::usize_unsuffixed(v.len());
    let nlit = Literal::usize_unsuffixed(n);
    let lanes = format_ident!("{}_lanes", spec.name);
    let lanes_with = format_ident!("{}_lanes_with", spec.name);
    let lanes_fma = format_ident!("{}_lanes_fma", spec.name);
    let pub_args: Vec<TokenStream> = call
        .iter()
        .map(|a| quote!(#a: &[#rt::Lanes<N>; #nlit]))
        .collect();
    let rt_path = quote!(#rt).to_string().replace(' ', "");
    let lanes_doc = format!(
        " [`{name}`] of N states at once, one per lane of [`{rt_path}::Lanes`]: lane i is \
         bit for bit [`{name}`] of lane i's inputs (NaN results are NaN in both, their sign \
         and payload unspecified).",
        name = spec.name,
    );
    let lanes_with_doc = format!(
        " [`{lanes}`] over any [`Real`]({rt_path}::lanes::Real) lane type (`f64` included)."
    );
    let lanes_avx512 = format_ident!("{}_lanes_avx512", spec.name);
    // the same fused body, compiled for two sets of CPU features
    let variant = |name: &proc_macro2::Ident, features: &str, doc: String| {
        let wrap = call
            .iter()
            .map(|a| quote!(let #a = #a.map(#rt::lanes::FusedLanes);));
        quote! {
            #[doc = #doc]
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = #features)]
            fn #name<const N: usize>(#(#pub_args),*) -> [#rt::Lanes<N>; #len] {
                #(#wrap)*
                #lanes_with::<#rt::lanes::FusedLanes<N>>(#(&#call),*).map(|x| x.0)
            }
        }
    };
    let fma_variant = variant(
        &lanes_fma,
        "avx2,fma",
        format!(" [`{lanes}`] compiled for x86-64 CPUs with FMA and AVX2."),
    );
    let avx512_variant = variant(
        &lanes_avx512,
        "avx2,fma,avx512f,avx512vl",
        format!(
            " [`{lanes}`] compiled for x86-64 CPUs with AVX-512 (F, VL), for multiples of 8 \
             lanes (one 512-bit register per value; the same arithmetic as the FMA variant)."
        ),
    );
    let lane_body = quote! {
        #[doc = #lanes_with_doc]
        // in debug builds, inlining it (and its lane operations) into each
        // variant would give frames of megabytes
        #[cfg_attr(not(debug_assertions), inline(always))]
        #[allow(unused_variables, unused_parens, clippy::all, clippy::pedantic)]
        #[deny(clippy::panic, clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]
        pub fn #lanes_with<L: #rt::lanes::Real>(#(#lane_args),*) -> #lane_ret_ty {
            #(#stmts)*
            #ret
        }

        #fma_variant
        #avx512_variant

        #[doc = #lanes_doc]
        #[inline]
        pub fn #lanes<const N: usize>(#(#pub_args),*) -> [#rt::Lanes<N>; #len] {
            #[cfg(target_arch = "x86_64")]
            {
                if N.is_multiple_of(8) && #rt::math::avx512_detected() {
                    // SAFETY: the CPU has AVX-512 F and VL, AVX2 and FMA (detected at run time)
                    return unsafe { #lanes_avx512(#(#call),*) };
                }
                if #rt::math::fma_detected() {
                    // SAFETY: the CPU has AVX2 and FMA (detected at run time)
                    return unsafe { #lanes_fma(#(#call),*) };
                }
            }
            #lanes_with::<#rt::Lanes<N>>(#(#call),*)
        }
    };
    (quote!(#body #lane_body), ops)
}

/// What [`emit_fn`] decided for a function: its nodes, names and fusions,
/// rendered as f64 code or as code over a lane type.
struct Body<'a, 'b> {
    spec: &'a FnSpec<'b>,
    n: usize,
    rt: &'a syn::Path,
    nodes: &'a [Expr],
    reach: &'a HashSet<Expr>,
    fused: &'a HashMap<Expr, (Expr, bool)>,
    inlined: &'a HashSet<Expr>,
}

impl Body<'_, '_> {
    /// Statements, return type, return value and arguments; with `lanes`
    /// over the type parameter `L: Real` (constants splatted, elementary
    /// functions of `L`), else over f64 with `F: MulAdd`.
    fn render(
        &self,
        lanes: bool,
    ) -> (Vec<TokenStream>, TokenStream, TokenStream, Vec<TokenStream>) {
        let rt = self.rt;
        // the lane type's functions, or the runtime's f64 ones
        let (abs, sign) = if lanes {
            (quote!(L::abs), quote!(L::sign))
        } else {
            (quote!(#rt::math::abs), quote!(#rt::math::sign))
        };
        let (fma, trig_n, trig, sin, cos, exp, tanh, elem) = if lanes {
            (
                quote!(L::mul_add),
                quote!(L::sin_cos_n),
                quote!(L::sin_cos),
                quote!(L::sin),
                quote!(L::cos),
                quote!(L::exp),
                quote!(L::tanh),
                quote!(L),
            )
        } else {
            (
                quote!(F::mul_add),
                quote!(#rt::math::sin_cos_n),
                quote!(#rt::math::sin_cos),
                quote!(#rt::math::sin),
                quote!(#rt::math::cos),
                quote!(#rt::math::exp),
                quote!(#rt::math::tanh),
                quote!(f64),
            )
        };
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
        let operand = |e: Expr, names: &HashMap<Expr, TokenStream>| -> TokenStream {
            match expr::node(e) {
                Node::Const(b) if lanes => {
                    let l = lit(f64::from_bits(b));
                    quote!(L::splat(#l))
                }
                Node::Const(b) => lit(f64::from_bits(b)),
                Node::Var(k) => var_tokens(&expr::var_name(k)),
                _ => names.get(&e).cloned().unwrap_or_else(|| {
                    if lanes {
                        quote!(L::splat(f64::NAN))
                    } else {
                        quote!(f64::NAN)
                    }
                }),
            }
        };
        let mut stmts: Vec<TokenStream> = Vec::new();
        // every `let` opens a debug-info scope nested in the previous one, and
        // LLVM recurses once per level: declare the names in groups up front and
        // assign them below (deferred initialisation), so thousands of values
        // nest only a few dozen scopes deep
        let mut declared: Vec<proc_macro2::Ident> = Vec::new();
        let mark = format_ident!("{}", SECTION_MARK);
        // sin and cos of input variables, all in one call
        let mut trig_args: Vec<Expr> = Vec::new();
        let mut trig_of: HashMap<Expr, (Option<Expr>, Option<Expr>)> = HashMap::new();
        for &e in self.nodes {
            let (a, is_sin) = match expr::node(e) {
                Node::Sin(a) => (a, true),
                Node::Cos(a) => (a, false),
                _ => continue,
            };
            if !matches!(expr::node(a), Node::Var(_)) {
                continue;
            }
            let slot = trig_of.entry(a).or_insert_with(|| {
                trig_args.push(a);
                (None, None)
            });
            if is_sin {
                slot.0 = Some(e);
            } else {
                slot.1 = Some(e);
            }
        }
        if !trig_args.is_empty() {
            let mut sins = Vec::new();
            let mut coss = Vec::new();
            for a in &trig_args {
                let (s, c) = trig_of[a];
                for (node, list) in [(s, &mut sins), (c, &mut coss)] {
                    list.push(match node {
                        Some(x) => {
                            let id = format_ident!("{}", fresh(expr::label_of(x), &mut used));
                            names.insert(x, quote!(#id));
                            quote!(#id)
                        }
                        None => quote!(_),
                    });
                }
            }
            let args = trig_args.iter().map(|&a| operand(a, &names));
            stmts.push(quote!(#mark!(#TRIG_SECTION);));
            stmts.push(quote!(let ([#(#sins),*], [#(#coss),*]) = #trig_n([#(#args),*]);));
        }
        let mut last_section = String::new();
        let mut done_cos: HashSet<Expr> = HashSet::new();
        // cos node of each trig argument, for sin_cos pairing
        let mut cos_of: HashMap<Expr, Expr> = HashMap::new();
        for &e in self.nodes {
            if let Node::Cos(a) = expr::node(e) {
                cos_of.insert(a, e);
            }
        }
        for &e in self.nodes {
            let nd = expr::node(e);
            if matches!(nd, Node::Const(_) | Node::Var(_))
                || done_cos.contains(&e)
                || self.inlined.contains(&e)
                || names.contains_key(&e)
            {
                continue;
            }
            let section = expr::section_of(e);
            if section != last_section && !section.is_empty() {
                stmts.push(quote!(#mark!(#section);));
                last_section = section;
            }
            let name = fresh(expr::label_of(e), &mut used);
            let id = format_ident!("{}", name);
            let o = |x: Expr| operand(x, &names);
            let pair_cos = match nd {
                Node::Sin(a) => cos_of.get(&a).copied().filter(|c| self.reach.contains(c)),
                _ => None,
            };
            if let (Node::Sin(a), Some(c)) = (nd, pair_cos) {
                let arg = o(a);
                let cname = fresh(expr::label_of(c), &mut used);
                let cid = format_ident!("{}", cname);
                names.insert(e, quote!(#id));
                names.insert(c, quote!(#cid));
                done_cos.insert(c);
                stmts.push(quote!((#id, #cid) = #trig(#arg);));
                declared.push(id);
                declared.push(cid);
                continue;
            }
            let rhs = if let Some(&(m, left)) = self.fused.get(&e) {
                let Node::Mul(x, y) = expr::node(m) else {
                    unreachable!("fused node is a product")
                };
                let (x, y) = (o(x), o(y));
                let other = match nd {
                    Node::Add(a, b) | Node::Sub(a, b) => o(if left { b } else { a }),
                    _ => unreachable!("fused into a sum"),
                };
                match (nd, left) {
                    // x y + c, c + x y
                    (Node::Add(..), _) => quote!(#fma(#x, #y, #other)),
                    // x y − c
                    (Node::Sub(..), true) => quote!(#fma(#x, #y, -#other)),
                    // c − x y
                    _ => quote!(#fma(-#x, #y, #other)),
                }
            } else {
                match nd {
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
                        quote!(#sin(#a))
                    }
                    Node::Cos(a) => {
                        let a = o(a);
                        quote!(#cos(#a))
                    }
                    Node::Exp(a) => {
                        let a = o(a);
                        quote!(#exp(#a))
                    }
                    Node::Tanh(a) => {
                        let a = o(a);
                        quote!(#tanh(#a))
                    }
                    Node::Abs(a) => {
                        let a = o(a);
                        quote!(#abs(#a))
                    }
                    Node::Sign(a) => {
                        let a = o(a);
                        quote!(#sign(#a))
                    }
                    Node::Const(_) | Node::Var(_) => continue,
                }
            };
            names.insert(e, quote!(#id));
            stmts.push(quote!(#id = #rhs;));
            declared.push(id);
        }
        let nlit = Literal::usize_unsuffixed(self.n);
        let args: Vec<TokenStream> = self
            .spec
            .inputs
            .iter()
            .map(|a| {
                let id = format_ident!("{}", a);
                quote!(#id: &[#elem; #nlit])
            })
            .collect();
        let decls = declared.chunks(DECLARATION_GROUP).map(|g| {
            if g.len() == 1 {
                let a = &g[0];
                quote!(let #a;)
            } else {
                quote!(let (#(#g),*);)
            }
        });
        let stmts: Vec<TokenStream> = decls.chain(stmts).collect();
        let (ret_ty, ret) = self.spec.output.tokens(&elem, &|e| operand(e, &names));
        (stmts, ret_ty, ret, args)
    }
}

/// Pretty-prints a token stream and turns section markers into comments.
pub fn pretty(tokens: TokenStream) -> Result<String, syn::Error> {
    let file: syn::File = syn::parse2(tokens)?;
    let text = prettyplease::unparse(&file);
    let mut out = String::with_capacity(text.len());
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        let t = line.trim_start();
        if t == "let (" {
            // a declaration group (one name per line from prettyplease): reflow
            let indent = &line[..line.len() - t.len()];
            let mut names: Vec<&str> = Vec::new();
            let mut raw: Vec<&str> = vec![line];
            let mut closed = false;
            for l in lines.by_ref() {
                raw.push(l);
                let n = l.trim();
                if n == ");" {
                    closed = true;
                    break;
                }
                let name = n.trim_end_matches(',');
                if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                    break;
                }
                names.push(name);
            }
            if !closed {
                // not a declaration group: copy, then continue after it
                for l in raw {
                    out.push_str(l);
                    out.push('\n');
                }
                continue;
            }
            out.push_str(indent);
            out.push_str("let (\n");
            let mut row = String::new();
            for n in names {
                if !row.is_empty() && indent.len() + 4 + row.len() + n.len() + 2 > 100 {
                    out.push_str(&format!("{indent}    {}\n", row.trim_end()));
                    row.clear();
                }
                row.push_str(n);
                row.push_str(", ");
            }
            if !row.is_empty() {
                out.push_str(&format!("{indent}    {}\n", row.trim_end()));
            }
            out.push_str(indent);
            out.push_str(");\n");
            continue;
        }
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
