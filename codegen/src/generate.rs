//! `generate(&Machine, &Config)`: a pure function from a machine to Rust source.

use crate::dynamics::Dynamics;
use crate::emit::{FnSpec, Output, emit_fn, lit, pretty};
use crate::expr::{self, Expr, OpCount};
use crate::ldlt::Ldlt;
use crate::machine::{JointKind, Machine, Role};
use crate::reduce::without_locked_joints;
use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

/// Options of one generation run.
#[derive(Clone, Debug)]
pub struct Config {
    /// What to name as the source in the `@generated` header (e.g. `model/feric.toml`).
    pub source: String,
    /// Path of the runtime crate in generated code (`sylva`).
    pub runtime_crate: String,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            source: "<memory>".into(),
            runtime_crate: "sylva".into(),
        }
    }
}

/// Result of generating one model.
#[derive(Clone, Debug)]
pub struct Generated {
    /// Model name.
    pub name: String,
    /// Rust source text (include it inside a module).
    pub code: String,
    /// Operation counts per function.
    pub ops: Vec<(String, OpCount)>,
}

/// Error from generation (only internal errors: the model is already valid).
#[derive(Debug, thiserror::Error)]
#[error("internal generator error for model `{model}`: {message}")]
pub struct GenerateError {
    /// Model name.
    pub model: String,
    /// What went wrong.
    pub message: String,
}

/// CamelCase type name for a model name (`feric8` → `Feric8`).
pub fn type_name(model: &str) -> String {
    model
        .split('_')
        .filter(|s| !s.is_empty())
        .map(|s| {
            let mut c = s.chars();
            match c.next() {
                Some(f) => f.to_ascii_uppercase().to_string() + c.as_str(),
                None => String::new(),
            }
        })
        .collect()
}

fn vars(prefix: &str, n: usize) -> Vec<Expr> {
    (0..n)
        .map(|i| expr::var(&format!("{prefix}[{i}]")))
        .collect()
}

/// Generates the Rust module for a machine (locks already applied).
pub fn generate(machine: &Machine, config: &Config) -> Result<Generated, GenerateError> {
    expr::reset();
    let dynamics = Dynamics::new(machine.clone());
    // equations of motion from the machine with its locked joints merged
    // away (kinematics of every link from the full machine)
    let fast = Dynamics::new(without_locked_joints(machine));
    let n = dynamics.dof();
    let q = vars("q", n);
    let qd = vars("qd", n);
    let qdd = vars("qdd", n);
    let tau = vars("tau", n);
    // forward dynamics first: node ids are the emission order, and only
    // nodes created first put the factorisation ahead of the bias (which
    // `bias` would otherwise create), so that the two overlap
    let fd = forward_dynamics(&fast, &q, &qd, &tau);
    let mut specs: Vec<FnSpec<'_>> = vec![
        FnSpec {
            name: "mass_matrix",
            doc: " Mass matrix M(q), armature included (symmetric), by the composite-rigid-body algorithm.".into(),
            inputs: &["q"],
            output: Output::Matrix(fast.mass_matrix_crba(&q)),
            lanes: false,
        },
        FnSpec {
            name: "coriolis",
            doc: " Coriolis and centrifugal terms V(q, q̇).".into(),
            inputs: &["q", "qd"],
            output: Output::Vector(fast.coriolis(&q, &qd)),
            lanes: false,
        },
        FnSpec {
            name: "gravity",
            doc: " Gravity terms G(q), from composite first moments.".into(),
            inputs: &["q"],
            output: Output::Vector(fast.gravity_composite(&q)),
            lanes: false,
        },
        FnSpec {
            name: "joint_forces",
            doc: " Joint forces F(q, q̇): springs and dampers (with preload), friction, offsets."
                .into(),
            inputs: &["q", "qd"],
            output: Output::Vector(fast.joint_forces(&q, &qd)),
            lanes: false,
        },
        FnSpec {
            name: "bias",
            doc: " V + G + F, i.e. τ at q̈ = 0.".into(),
            inputs: &["q", "qd"],
            output: Output::Vector(fast.bias(&q, &qd)),
            lanes: false,
        },
        FnSpec {
            name: "inverse_dynamics",
            doc: " Inverse dynamics τ = M q̈ + V + G + F, fused in one recursion.".into(),
            inputs: &["q", "qd", "qdd"],
            output: Output::Vector(fast.inverse_dynamics(&q, &qd, &qdd)),
            lanes: true,
        },
        FnSpec {
            name: "mass_matrix_inverse",
            doc: " M⁻¹(q) (symmetric), from the LDLᵀ factors of the composite-rigid-body M: \
                  ∂q̈/∂τ of forward dynamics."
                .into(),
            inputs: &["q"],
            output: Output::Matrix(mass_matrix_inverse(&fast, &q)),
            lanes: false,
        },
        FnSpec {
            name: "inverse_dynamics_derivatives",
            doc: " (∂τ/∂q, ∂τ/∂q̇) of inverse dynamics, row i = τ_i (∂τ/∂q̈ = M): \
                  symbolic derivatives of the fused τ, joint forces included."
                .into(),
            inputs: &["q", "qd", "qdd"],
            output: {
                let t = fast.inverse_dynamics(&q, &qd, &qdd);
                expr::begin_section("derivatives with respect to q");
                let dq = expr::diff(&t, &q);
                expr::begin_section("derivatives with respect to qd");
                let dqd = expr::diff(&t, &qd);
                Output::Tuple(vec![Output::Matrix(dq), Output::Matrix(dqd)])
            },
            lanes: false,
        },
        FnSpec {
            name: "end_point",
            doc: " World position of the end point: the origin of the last link's frame \
                  (for FERIC the Hooke point).".into(),
            inputs: &["q"],
            output: Output::Vector(end_point(&dynamics, &q).to_vec()),
            lanes: false,
        },
        FnSpec {
            name: "end_point_jacobian",
            doc: " ∂(end point)/∂q: 3 × DOF, world axes (end-point velocity = J q̇).".into(),
            inputs: &["q"],
            output: {
                let p = end_point(&dynamics, &q);
                expr::begin_section("jacobian");
                Output::Matrix(expr::diff(&p, &q))
            },
            lanes: false,
        },
        FnSpec {
            name: "link_frames",
            doc: " World frame of every link (locked ones included, in joint order) as \
                  3 × 4 [R | p]: rotation world ← link and origin.".into(),
            inputs: &["q"],
            output: Output::Array(
                dynamics
                    .body_poses(&q)
                    .iter()
                    .map(|p| {
                        Output::Matrix(
                            (0..3)
                                .map(|i| {
                                    let mut row = p.rotation[i].to_vec();
                                    row.push(p.origin[i]);
                                    row
                                })
                                .collect(),
                        )
                    })
                    .collect(),
            ),
            lanes: false,
        },
        FnSpec {
            name: "forward_dynamics",
            doc: " Forward dynamics q̈ = M⁻¹ (τ − V − G − F), unrolled LDLᵀ on the stack.".into(),
            inputs: &["q", "qd", "tau"],
            output: Output::Vector(fd),
            lanes: true,
        },
    ];
    // friction that grows with the drive force is in τ, not in F
    if fast.has_load_friction() {
        for s in &mut specs {
            s.doc += match s.name {
                "joint_forces" | "bias" => {
                    " Without the friction that grows with the drive force (`coulomb_load`)."
                }
                "inverse_dynamics" | "inverse_dynamics_derivatives" => {
                    " With `coulomb_load`: τ = (u + a|u|)/(1 − a²), u the τ without it, \
                     a = μ tanh(q̇/ε) (so ∂τ/∂q̈ is M scaled per row)."
                }
                "forward_dynamics" => " With `coulomb_load`: τ − a|τ| in place of τ.",
                _ => "",
            };
        }
    }
    let rt: syn::Path = syn::parse_str(&config.runtime_crate).map_err(|e| GenerateError {
        model: machine.name.clone(),
        message: format!("bad runtime crate path `{}`: {e}", config.runtime_crate),
    })?;
    let mut fns = Vec::new();
    let mut ops = Vec::new();
    for s in &specs {
        let (t, c) = emit_fn(s, n, &rt);
        fns.push(t);
        ops.push((s.name.to_string(), c));
    }
    let items = items(machine, &dynamics, &rt, &ops, fns);
    let body = pretty(items).map_err(|e| GenerateError {
        model: machine.name.clone(),
        message: e.to_string(),
    })?;
    let code = header(machine, config, &dynamics, &ops) + &body;
    expr::reset();
    Ok(Generated {
        name: machine.name.clone(),
        code,
        ops,
    })
}

/// q̈ = M⁻¹ (τ − V − G − F) with M from the composite-rigid-body algorithm.
///
/// The LDLᵀ eliminates the coordinates from the last to the first (on
/// the reversed matrix): leaves of the tree before their parents. The tip's
/// composite inertias are ready first, so the pivot chain starts early, and
/// a branched tree has no fill-in (the order of Featherstone's LTDL).
fn forward_dynamics(d: &Dynamics, q: &[Expr], qd: &[Expr], tau: &[Expr]) -> Vec<Expr> {
    // factor first: the factorisation is the long dependency chain, and
    // code emitted in creation order lets it overlap with the bias
    let m = d.mass_matrix_crba(q);
    let n = m.len();
    let reversed: Vec<Vec<Expr>> = (0..n)
        .map(|i| (0..n).map(|j| m[n - 1 - i][n - 1 - j]).collect())
        .collect();
    expr::begin_section("LDLt factorisation");
    let f = Ldlt::factor(&reversed);
    let b = d.bias(q, qd);
    let tau = d.net_of_load_friction(qd, tau);
    expr::begin_section("LDLt solve");
    let rhs: Vec<Expr> = tau.iter().zip(b).rev().map(|(&t, b)| t - b).collect();
    let mut x = f.solve(&rhs);
    x.reverse();
    x
}

/// M⁻¹ from the LDLᵀ factors of the composite-rigid-body mass matrix.
fn mass_matrix_inverse(d: &Dynamics, q: &[Expr]) -> Vec<Vec<Expr>> {
    let m = d.mass_matrix_crba(q);
    expr::begin_section("LDLt factorisation");
    let f = Ldlt::factor(&m);
    expr::begin_section("inverse");
    f.inverse()
}

/// Origin of the last link's frame in the world.
fn end_point(d: &Dynamics, q: &[Expr]) -> [Expr; 3] {
    expr::begin_section("end point");
    d.end_point(q, [0.0; 3])
}

fn header(machine: &Machine, config: &Config, d: &Dynamics, ops: &[(String, OpCount)]) -> String {
    let mut h = format!(
        "// @generated by sylva-codegen {} from {} (model `{}`). Do not edit:\n\
         // change the TOML and rebuild, or run `sylva generate`.\n//\n// {}\n//\n// Coordinates ({} DOF):\n",
        env!("CARGO_PKG_VERSION"),
        config.source,
        machine.name,
        machine.description.replace('\n', " "),
        d.dof()
    );
    for (k, &i) in d.free().iter().enumerate() {
        let j = &machine.joints[i];
        h += &format!(
            "//   {k}: {} ({}, {})\n",
            j.name,
            kind_str(j.kind),
            role_str(&j.role)
        );
    }
    let locked: Vec<String> = machine
        .joints
        .iter()
        .filter_map(|j| j.locked.map(|v| format!("{} = {v}", j.name)))
        .collect();
    if !locked.is_empty() {
        h += &format!("// Locked: {}\n", locked.join(", "));
    }
    h += "//\n// Operations (from the expression DAG):\n";
    for (name, c) in ops {
        h += &format!(
            "//   {name:<28} {:>5} mul {:>5} add {:>3} div {:>3} sin_cos {:>3} exp/tanh\n",
            c.mul, c.add, c.div, c.trig, c.transcendental
        );
    }
    h + "\n"
}

fn kind_str(k: JointKind) -> &'static str {
    match k {
        JointKind::Revolute => "revolute",
        JointKind::Prismatic => "prismatic",
    }
}

fn role_str(r: &Role) -> &'static str {
    match r {
        Role::Actuated => "actuated",
        Role::Passive => "passive",
        Role::SpringDamper { .. } => "spring-damper",
    }
}

fn items(
    machine: &Machine,
    d: &Dynamics,
    rt: &syn::Path,
    ops: &[(String, OpCount)],
    fns: Vec<TokenStream>,
) -> TokenStream {
    let n = d.dof();
    let nl = Literal::usize_unsuffixed(n);
    let nn = Literal::usize_unsuffixed(n * n);
    let ty = format_ident!("{}", type_name(&machine.name));
    let name = &machine.name;
    let desc = format!(" {} ({} DOF).", machine.description.replace('\n', " "), n);
    let coords: Vec<TokenStream> = d
        .free()
        .iter()
        .map(|&i| {
            let j = &machine.joints[i];
            let cname = &j.name;
            let kind = match j.kind {
                JointKind::Revolute => quote!(#rt::JointType::Revolute),
                JointKind::Prismatic => quote!(#rt::JointType::Prismatic),
            };
            let role = match j.role {
                Role::Actuated => quote!(#rt::Role::Actuated),
                Role::Passive => quote!(#rt::Role::Passive),
                Role::SpringDamper { .. } => quote!(#rt::Role::SpringDamper),
            };
            quote!(#rt::Coordinate { name: #cname, joint: #kind, role: #role })
        })
        .collect();
    let nops = Literal::usize_unsuffixed(ops.len());
    let op_items: Vec<TokenStream> = ops
        .iter()
        .map(|(f, c)| {
            let (mu, ad, dv, tr, tx) = (
                Literal::u32_unsuffixed(c.mul as u32),
                Literal::u32_unsuffixed(c.add as u32),
                Literal::u32_unsuffixed(c.div as u32),
                Literal::u32_unsuffixed(c.trig as u32),
                Literal::u32_unsuffixed(c.transcendental as u32),
            );
            quote!(#rt::FunctionOps { function: #f, mul: #mu, add: #ad, div: #dv, trig: #tr, transcendental: #tx })
        })
        .collect();
    let preload: Vec<TokenStream> = d.preload().iter().map(|&p| lit(p)).collect();
    quote! {
        /// Model name.
        pub const NAME: &str = #name;
        /// Number of free coordinates.
        pub const DOF: usize = #nl;
        /// Coordinates in vector order.
        pub const COORDINATES: [#rt::Coordinate<'static>; #nl] = [#(#coords),*];
        /// Operation counts of each function, from the expression DAG.
        pub const OP_COUNTS: [#rt::FunctionOps; #nops] = [#(#op_items),*];
        /// Constant preload in F per coordinate (makes the home pose an equilibrium).
        pub const PRELOAD: [f64; #nl] = [#(#preload),*];

        #(#fns)*

        #[doc = #desc]
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        pub struct #ty;

        impl #rt::FixedModel<#nl> for #ty {
            const NAME: &'static str = NAME;
            const COORDINATES: [#rt::Coordinate<'static>; #nl] = COORDINATES;
            #[inline]
            fn mass_matrix(&self, q: &[f64; #nl]) -> [[f64; #nl]; #nl] { mass_matrix(q) }
            #[inline]
            fn coriolis(&self, q: &[f64; #nl], qd: &[f64; #nl]) -> [f64; #nl] { coriolis(q, qd) }
            #[inline]
            fn gravity(&self, q: &[f64; #nl]) -> [f64; #nl] { gravity(q) }
            #[inline]
            fn joint_forces(&self, q: &[f64; #nl], qd: &[f64; #nl]) -> [f64; #nl] { joint_forces(q, qd) }
            #[inline]
            fn bias(&self, q: &[f64; #nl], qd: &[f64; #nl]) -> [f64; #nl] { bias(q, qd) }
            #[inline]
            fn inverse_dynamics(&self, q: &[f64; #nl], qd: &[f64; #nl], qdd: &[f64; #nl]) -> [f64; #nl] {
                inverse_dynamics(q, qd, qdd)
            }
            #[inline]
            fn forward_dynamics(&self, q: &[f64; #nl], qd: &[f64; #nl], tau: &[f64; #nl]) -> [f64; #nl] {
                forward_dynamics(q, qd, tau)
            }
            #[inline]
            fn inverse_dynamics_lanes<const L: usize>(
                &self,
                q: &[#rt::Lanes<L>; #nl],
                qd: &[#rt::Lanes<L>; #nl],
                qdd: &[#rt::Lanes<L>; #nl],
            ) -> [#rt::Lanes<L>; #nl] {
                inverse_dynamics_lanes(q, qd, qdd)
            }
            #[inline]
            fn forward_dynamics_lanes<const L: usize>(
                &self,
                q: &[#rt::Lanes<L>; #nl],
                qd: &[#rt::Lanes<L>; #nl],
                tau: &[#rt::Lanes<L>; #nl],
            ) -> [#rt::Lanes<L>; #nl] {
                forward_dynamics_lanes(q, qd, tau)
            }
            #[inline]
            fn mass_matrix_inverse(&self, q: &[f64; #nl]) -> [[f64; #nl]; #nl] { mass_matrix_inverse(q) }
            #[inline]
            fn inverse_dynamics_derivatives(
                &self,
                q: &[f64; #nl],
                qd: &[f64; #nl],
                qdd: &[f64; #nl],
            ) -> ([[f64; #nl]; #nl], [[f64; #nl]; #nl]) {
                inverse_dynamics_derivatives(q, qd, qdd)
            }
        }

        impl #rt::Model for #ty {
            fn name(&self) -> &str { NAME }
            fn dof(&self) -> usize { DOF }
            fn coordinate(&self, i: usize) -> Option<#rt::Coordinate<'_>> { COORDINATES.get(i).copied() }
            fn op_counts(&self) -> &[#rt::FunctionOps] { &OP_COUNTS }
            fn mass_matrix(&self, q: &[f64], m: &mut [f64]) -> Result<(), #rt::DimensionError> {
                let q = #rt::as_array::<#nl>("q", q)?;
                #rt::check_len("m", m.len(), #nn)?;
                #rt::write_matrix(&mass_matrix(q), m);
                Ok(())
            }
            fn coriolis(&self, q: &[f64], qd: &[f64], v: &mut [f64]) -> Result<(), #rt::DimensionError> {
                let (q, qd) = (#rt::as_array::<#nl>("q", q)?, #rt::as_array::<#nl>("qd", qd)?);
                #rt::as_array_mut::<#nl>("v", v)?.copy_from_slice(&coriolis(q, qd));
                Ok(())
            }
            fn gravity(&self, q: &[f64], g: &mut [f64]) -> Result<(), #rt::DimensionError> {
                let q = #rt::as_array::<#nl>("q", q)?;
                #rt::as_array_mut::<#nl>("g", g)?.copy_from_slice(&gravity(q));
                Ok(())
            }
            fn joint_forces(&self, q: &[f64], qd: &[f64], f: &mut [f64]) -> Result<(), #rt::DimensionError> {
                let (q, qd) = (#rt::as_array::<#nl>("q", q)?, #rt::as_array::<#nl>("qd", qd)?);
                #rt::as_array_mut::<#nl>("f", f)?.copy_from_slice(&joint_forces(q, qd));
                Ok(())
            }
            fn inverse_dynamics(&self, q: &[f64], qd: &[f64], qdd: &[f64], tau: &mut [f64]) -> Result<(), #rt::DimensionError> {
                let (q, qd) = (#rt::as_array::<#nl>("q", q)?, #rt::as_array::<#nl>("qd", qd)?);
                let qdd = #rt::as_array::<#nl>("qdd", qdd)?;
                #rt::as_array_mut::<#nl>("tau", tau)?.copy_from_slice(&inverse_dynamics(q, qd, qdd));
                Ok(())
            }
            fn forward_dynamics(&self, q: &[f64], qd: &[f64], tau: &[f64], qdd: &mut [f64]) -> Result<(), #rt::DimensionError> {
                let (q, qd) = (#rt::as_array::<#nl>("q", q)?, #rt::as_array::<#nl>("qd", qd)?);
                let tau = #rt::as_array::<#nl>("tau", tau)?;
                #rt::as_array_mut::<#nl>("qdd", qdd)?.copy_from_slice(&forward_dynamics(q, qd, tau));
                Ok(())
            }
        }
    }
}
