//! `sylva models`: the built-in models.

use super::common::{CliResult, coordinates, print, role_letter};
use crate::{FunctionOps, Model};
use serde::Serialize;

/// Lists the built-in (generated) models.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// The functions whose operation counts the table shows.
const SHOWN: [&str; 3] = ["inverse_dynamics", "mass_matrix", "forward_dynamics"];

#[derive(Serialize)]
struct JsonModel<'a> {
    name: &'a str,
    dof: usize,
    coordinates: Vec<super::eval::JsonCoordinate<'a>>,
    op_counts: Vec<JsonOps>,
}

#[derive(Serialize)]
struct JsonOps {
    function: &'static str,
    mul: u32,
    add: u32,
    div: u32,
    sin_cos: u32,
    exp_tanh: u32,
    total: u32,
}

fn total(o: &FunctionOps) -> u32 {
    o.mul + o.add + o.div + o.trig + o.transcendental
}

fn ops_of(m: &dyn Model, function: &str) -> String {
    m.op_counts()
        .iter()
        .find(|o| o.function == function)
        .map_or_else(|| "-".to_string(), |o| total(o).to_string())
}

/// Runs the command.
pub fn run(args: Args) -> CliResult {
    let all = crate::models::ALL;
    if args.json {
        let list: Vec<JsonModel<'_>> = all
            .iter()
            .map(|m| JsonModel {
                name: m.name(),
                dof: m.dof(),
                coordinates: coordinates(*m)
                    .iter()
                    .map(super::eval::JsonCoordinate::from)
                    .collect(),
                op_counts: m
                    .op_counts()
                    .iter()
                    .map(|o| JsonOps {
                        function: o.function,
                        mul: o.mul,
                        add: o.add,
                        div: o.div,
                        sin_cos: o.trig,
                        exp_tanh: o.transcendental,
                        total: total(o),
                    })
                    .collect(),
            })
            .collect();
        return print(&(serde_json::to_string_pretty(&list)? + "\n"));
    }
    let mut rows = vec![[
        "MODEL".to_string(),
        "DOF".into(),
        "INVERSE_DYNAMICS".into(),
        "MASS_MATRIX".into(),
        "FORWARD_DYNAMICS".into(),
        "COORDINATES".into(),
    ]];
    for m in all {
        let coords: Vec<String> = coordinates(*m)
            .iter()
            .map(|c| format!("{}({})", c.name, role_letter(c.role)))
            .collect();
        rows.push([
            m.name().to_string(),
            m.dof().to_string(),
            ops_of(*m, SHOWN[0]),
            ops_of(*m, SHOWN[1]),
            ops_of(*m, SHOWN[2]),
            coords.join(" "),
        ]);
    }
    let mut width = [0usize; 6];
    for r in &rows {
        for (w, c) in width.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let mut s = String::new();
    for r in &rows {
        // name and coordinates left-aligned, numbers right-aligned
        s += &format!(
            "{:<w0$}  {:>w1$}  {:>w2$}  {:>w3$}  {:>w4$}  {}\n",
            r[0],
            r[1],
            r[2],
            r[3],
            r[4],
            r[5],
            w0 = width[0],
            w1 = width[1],
            w2 = width[2],
            w3 = width[3],
            w4 = width[4]
        );
    }
    s += "\nroles: a = actuated (τ is an input), p = passive (moves under joint friction only), \
          s = spring-damper (tyres, compliant mounts)\n";
    s += "ops: arithmetic operations in the generated function (mul + add + div + sin_cos + \
          exp/tanh, from the expression DAG); `sylva models --json` lists each kind\n";
    print(&s)
}
