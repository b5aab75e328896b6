//! `sylva eval`: M, V, G, F and inverse or forward dynamics at one state.

use super::common::{CliError, CliResult, coordinates, load_model, parse_values, print};
use crate::{Coordinate, Model};
use serde::Serialize;

/// Evaluates the equations of motion M q̈ + V + G + F = τ at one state.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "VALUES are comma-separated numbers in coordinate order (`--q 0,0.1,-0.2`) \
    or name=value pairs, unnamed coordinates 0 (`--q boom=0.1,stick=-0.2`); a missing vector is 0. \
    Without --tau, τ is computed from --qdd (inverse dynamics); with --tau, q̈ (forward dynamics). \
    Input and output are SI (rad, m, N·m, N); --deg takes revolute values on the command line in \
    degrees. See docs/cli.md.\n\nExamples:\n  sylva eval feric3 --q boom=10,stick=-20 --deg\n  \
    sylva eval model/feric.toml --variant feric5 --q 0,0.2,0,0,0 --tau 0,1e5,2e4,0,0 --json"
)]
pub struct Args {
    /// Built-in model name (generated code) or path of a machine TOML
    /// (interpreted).
    model: String,
    /// Variant of the TOML file to evaluate.
    #[arg(long)]
    variant: Option<String>,
    /// Positions q (rad or m).
    #[arg(long, allow_hyphen_values = true, value_name = "VALUES")]
    q: Option<String>,
    /// Velocities q̇ (rad/s or m/s).
    #[arg(long, allow_hyphen_values = true, value_name = "VALUES")]
    qd: Option<String>,
    /// Accelerations q̈ (rad/s² or m/s²): compute τ (inverse dynamics).
    #[arg(
        long,
        allow_hyphen_values = true,
        value_name = "VALUES",
        conflicts_with = "tau"
    )]
    qdd: Option<String>,
    /// Generalized forces τ (N·m or N): compute q̈ (forward dynamics).
    #[arg(long, allow_hyphen_values = true, value_name = "VALUES")]
    tau: Option<String>,
    /// Angles, angular rates and accelerations given on the command line for
    /// revolute coordinates are in degrees (deg, deg/s, deg/s²). Output stays SI.
    #[arg(long)]
    deg: bool,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// One coordinate in JSON output.
#[derive(Serialize)]
pub struct JsonCoordinate<'a> {
    name: &'a str,
    joint: &'static str,
    role: &'static str,
}

impl<'a> From<&Coordinate<'a>> for JsonCoordinate<'a> {
    fn from(c: &Coordinate<'a>) -> Self {
        JsonCoordinate {
            name: c.name,
            joint: c.joint.as_str(),
            role: c.role.as_str(),
        }
    }
}

#[derive(Serialize)]
struct Output<'a> {
    model: &'a str,
    evaluator: &'static str,
    computed: &'static str,
    coordinates: Vec<JsonCoordinate<'a>>,
    q: &'a [f64],
    qd: &'a [f64],
    qdd: &'a [f64],
    #[serde(rename = "M")]
    m: Vec<&'a [f64]>,
    #[serde(rename = "V")]
    v: &'a [f64],
    #[serde(rename = "G")]
    g: &'a [f64],
    #[serde(rename = "F")]
    f: &'a [f64],
    tau: &'a [f64],
}

fn dim(e: crate::DimensionError) -> CliError {
    // lengths are checked before the model is called: this is a bug
    CliError::failure(format!("internal error: {e}"))
}

/// Runs the command.
pub fn run(args: Args) -> CliResult {
    let loaded = load_model(&args.model, args.variant.as_deref())?;
    let model = loaded.model();
    let coords = coordinates(model);
    let n = coords.len();
    let vector = |flag: &str, v: &Option<String>, deg: bool| -> Result<Vec<f64>, CliError> {
        match v {
            Some(t) => parse_values(flag, t, &coords, deg),
            None => Ok(vec![0.0; n]),
        }
    };
    let q = vector("--q", &args.q, args.deg)?;
    let qd = vector("--qd", &args.qd, args.deg)?;
    let mut m = vec![0.0; n * n];
    let (mut v, mut g, mut f) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    model.mass_matrix(&q, &mut m).map_err(dim)?;
    model.coriolis(&q, &qd, &mut v).map_err(dim)?;
    model.gravity(&q, &mut g).map_err(dim)?;
    model.joint_forces(&q, &qd, &mut f).map_err(dim)?;
    let (qdd, tau, computed) = if args.tau.is_some() {
        let tau = vector("--tau", &args.tau, false)?;
        let mut qdd = vec![0.0; n];
        model
            .forward_dynamics(&q, &qd, &tau, &mut qdd)
            .map_err(dim)?;
        (qdd, tau, "qdd")
    } else {
        let qdd = vector("--qdd", &args.qdd, args.deg)?;
        let mut tau = vec![0.0; n];
        model
            .inverse_dynamics(&q, &qd, &qdd, &mut tau)
            .map_err(dim)?;
        (qdd, tau, "tau")
    };
    let all = [&m, &v, &g, &f, &qdd, &tau];
    if all.iter().any(|x| x.iter().any(|y| !y.is_finite())) {
        return Err(CliError::failure(format!(
            "the result is not finite at this state (M(q) singular?); q = {q:?}"
        )));
    }
    if args.json {
        let out = Output {
            model: model.name(),
            evaluator: loaded.evaluator(),
            computed,
            coordinates: coords.iter().map(JsonCoordinate::from).collect(),
            q: &q,
            qd: &qd,
            qdd: &qdd,
            m: m.chunks(n.max(1)).collect(),
            v: &v,
            g: &g,
            f: &f,
            tau: &tau,
        };
        return print(&(serde_json::to_string_pretty(&out)? + "\n"));
    }
    print(&table(
        model,
        loaded.evaluator(),
        computed,
        &coords,
        [&q, &qd, &qdd, &v, &g, &f, &tau],
        &m,
    ))
}

fn table(
    model: &dyn Model,
    evaluator: &str,
    computed: &str,
    coords: &[Coordinate<'_>],
    cols: [&[f64]; 7],
    m: &[f64],
) -> String {
    let n = coords.len();
    let mut s = format!(
        "{} ({}), {n} DOF; SI units (rad, m, N·m, N)\n{}\n\n",
        model.name(),
        if evaluator == "generated" {
            "generated code"
        } else {
            "interpreted from TOML"
        },
        if computed == "tau" {
            "inverse dynamics: tau = M qdd + V + G + F"
        } else {
            "forward dynamics: qdd = M⁻¹ (tau - V - G - F)"
        }
    );
    let heads = ["q", "qd", "qdd", "V", "G", "F", "tau"];
    let mut rows: Vec<Vec<String>> = vec![
        ["coordinate", "joint", "role"]
            .iter()
            .chain(&heads)
            .map(|x| x.to_string())
            .collect(),
    ];
    for (i, c) in coords.iter().enumerate() {
        let mut r = vec![
            c.name.to_string(),
            c.joint.as_str().into(),
            c.role.as_str().into(),
        ];
        r.extend(cols.iter().map(|col| num(col[i])));
        rows.push(r);
    }
    s += &align(&rows, 3);
    s += "\nM(q):\n";
    let mut rows: Vec<Vec<String>> = vec![
        std::iter::once(String::new())
            .chain(coords.iter().map(|c| c.name.into()))
            .collect(),
    ];
    for (i, c) in coords.iter().enumerate() {
        let mut r = vec![c.name.to_string()];
        r.extend((0..n).map(|j| num(m[i * n + j])));
        rows.push(r);
    }
    s + &align(&rows, 1)
}

/// Aligns a table: the first `text` columns left, the rest right.
fn align(rows: &[Vec<String>], text: usize) -> String {
    let cols = rows.iter().map(Vec::len).max().unwrap_or(0);
    let mut w = vec![0usize; cols];
    for r in rows {
        for (k, c) in r.iter().enumerate() {
            w[k] = w[k].max(c.chars().count());
        }
    }
    let mut s = String::new();
    for r in rows {
        let cells: Vec<String> = r
            .iter()
            .enumerate()
            .map(|(k, c)| {
                if k < text {
                    format!("{c:<0$}", w[k])
                } else {
                    format!("{c:>0$}", w[k])
                }
            })
            .collect();
        s += cells.join("  ").trim_end();
        s += "\n";
    }
    s
}

/// About 6 significant digits, fixed-point where readable.
fn num(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if (1e-4..1e9).contains(&a) {
        let decimals = (5 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{x:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        format!("{x:.5e}")
    }
}
