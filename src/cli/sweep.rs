//! `sylva sweep`: one scenario, many values of its keys (gains, set-points,
//! initial state, duration…), all runs at once (`sim::run_batch`: eight RK4
//! runs per SIMD group, groups on all cores); one CSV row of step-response
//! figures per run and two SVG plots.

use super::common::{CliError, CliResult, load_model, print, write_output};
use crate::plot::{Chart, Series, render};
use crate::sim::analysis::summarize;
use crate::sim::{Outcome, Scenario, Setup, SimError, run_batch};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Runs a scenario for every combination of the values given with `--set`
/// and writes sweep.csv (one row per run: the values, then overshoot,
/// settling time, steady-state error and peak torque of every actuated
/// joint, and the peak deviation of the other coordinates), plus
/// sweep_overshoot.svg and sweep_ess.svg.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    sylva sweep feric8 scenarios/paper-table2.toml --set controller.joints.boom.zeta=0.5:1.5:11\n  \
    sylva sweep feric5 scenarios/paper-table2.toml \\\n    \
    --set controller.joints.boom.frequency_hz=0.2,0.34,0.5 \\\n    \
    --set controller.joints.stick.setpoint_deg=-20:0:5 --out out/gains\n\n\
    KEY is a dotted path into the scenario TOML (its tables must exist; the \
    last part may be new). VALUES is a comma-separated list, or START:STOP:COUNT \
    for COUNT evenly spaced values. Several --set give every combination.")]
pub struct Args {
    /// Built-in model name (generated code) or path of a machine TOML
    /// (interpreted, run one by one).
    model: String,
    /// Scenario TOML.
    scenario: PathBuf,
    /// KEY=VALUES: a scenario key and its values (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUES", required = true)]
    set: Vec<String>,
    /// Output directory (created if needed).
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
    /// Variant of the model TOML file.
    #[arg(long)]
    variant: Option<String>,
}

/// Most runs of one sweep.
const MAX_RUNS: usize = 100_000;

/// Runs given to `run_batch` at a time.
const CHUNK: usize = 256;

/// One swept key and its values.
#[derive(Debug, Clone, PartialEq)]
struct Axis {
    key: String,
    values: Vec<f64>,
}

/// Parses `KEY=v1,v2,…` or `KEY=start:stop:count`.
fn parse_axis(text: &str) -> Result<Axis, CliError> {
    let bad = |why: String| {
        CliError::usage(format!(
            "--set {text}: {why}\n  help: write KEY=v1,v2,... or KEY=START:STOP:COUNT, e.g. \
             --set controller.joints.boom.zeta=0.5:1.5:11"
        ))
    };
    let (key, spec) = text
        .split_once('=')
        .ok_or_else(|| bad("no `=` between the key and its values".into()))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(bad(format!("`{key}` is not a dotted key path")));
    }
    let number = |t: &str| -> Result<f64, CliError> {
        match t.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(bad(format!("`{}` is not a finite number", t.trim()))),
        }
    };
    let values = if spec.contains(':') {
        let parts: Vec<&str> = spec.split(':').collect();
        let [start, stop, count] = parts[..] else {
            return Err(bad(format!(
                "`{spec}` has {} parts, a range has three",
                parts.len()
            )));
        };
        let (a, b) = (number(start)?, number(stop)?);
        let n: usize = match count.trim().parse() {
            Ok(n) if (1..=MAX_RUNS).contains(&n) => n,
            _ => {
                return Err(bad(format!(
                    "the count `{}` is not a whole number from 1 to {MAX_RUNS}",
                    count.trim()
                )));
            }
        };
        if n == 1 && a != b {
            return Err(bad(
                "one value between two different ends: give the count ≥ 2".into(),
            ));
        }
        (0..n)
            .map(|i| match i {
                0 => a,
                i if i == n - 1 => b,
                i => a + (b - a) * i as f64 / (n - 1) as f64,
            })
            .collect()
    } else {
        spec.split(',').map(number).collect::<Result<Vec<_>, _>>()?
    };
    Ok(Axis {
        key: key.to_string(),
        values,
    })
}

/// Every combination of the axes' values (the last axis varies fastest).
fn combinations(axes: &[Axis]) -> Vec<Vec<f64>> {
    axes.iter().fold(vec![Vec::new()], |acc, axis| {
        acc.iter()
            .flat_map(|prefix| {
                axis.values.iter().map(move |&v| {
                    let mut p = prefix.clone();
                    p.push(v);
                    p
                })
            })
            .collect()
    })
}

/// The scenario text with `key` set to `value`.
fn with_value(doc: &mut toml_edit::DocumentMut, key: &str, value: f64, file: &Path) -> CliResult {
    let parts: Vec<&str> = key.split('.').collect();
    let (last, parents) = parts.split_last().expect("a key has at least one part");
    let mut table: &mut dyn toml_edit::TableLike = doc.as_table_mut();
    let mut path = String::new();
    for p in parents {
        let keys = table.iter().map(|(k, _)| k.to_string()).collect::<Vec<_>>();
        let here = if path.is_empty() {
            "the top level".to_string()
        } else {
            format!("`{path}`")
        };
        if !path.is_empty() {
            path.push('.');
        }
        path.push_str(p);
        table = table
            .get_mut(p)
            .and_then(toml_edit::Item::as_table_like_mut)
            .ok_or_else(|| {
                CliError::usage(format!(
                    "--set {key}: {} has no table `{path}`; {here} has: {}\n  help: sweep keys \
                     of tables the scenario already has (docs/simulation.md lists them)",
                    file.display(),
                    if keys.is_empty() {
                        "nothing".to_string()
                    } else {
                        keys.join(", ")
                    }
                ))
            })?;
    }
    if let Some(t) = table.get(last).and_then(toml_edit::Item::as_table_like) {
        let keys = t.iter().map(|(k, _)| k.to_string()).collect::<Vec<_>>();
        return Err(CliError::usage(format!(
            "--set {key}: `{key}` is a table in {}, not a value; it has: {}\n  help: sweep one \
             of its keys, e.g. --set {key}.{}=…",
            file.display(),
            keys.join(", "),
            keys.first().map_or("KEY", String::as_str)
        )));
    }
    let v = if value.fract() == 0.0 && value.abs() < 1e15 && is_integer_key(table.get(last)) {
        toml_edit::value(value as i64)
    } else {
        toml_edit::value(value)
    };
    table.insert(last, v);
    Ok(())
}

/// Whether the key's present value is an integer (keep its type).
fn is_integer_key(item: Option<&toml_edit::Item>) -> bool {
    item.and_then(toml_edit::Item::as_value)
        .is_some_and(toml_edit::Value::is_integer)
}

/// Runs `sylva sweep`.
pub fn run(args: Args) -> CliResult {
    let axes = args
        .set
        .iter()
        .map(|s| parse_axis(s))
        .collect::<Result<Vec<_>, _>>()?;
    for (i, a) in axes.iter().enumerate() {
        if axes[..i].iter().any(|b| b.key == a.key) {
            return Err(CliError::usage(format!(
                "--set {} is given twice\n  help: list all its values in one --set",
                a.key
            )));
        }
    }
    let loaded = load_model(&args.model, args.variant.as_deref())?;
    let model = loaded.shared();
    let src = std::fs::read_to_string(&args.scenario)
        .map_err(|e| CliError::failure(format!("cannot read {}: {e}", args.scenario.display())))?;
    let doc: toml_edit::DocumentMut = src.parse().map_err(|e: toml_edit::TomlError| {
        CliError::failure(format!("{}: {e}", args.scenario.display()))
    })?;
    let total = axes
        .iter()
        .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
        .filter(|&n| n <= MAX_RUNS);
    if total.is_none() {
        return Err(CliError::usage(format!(
            "--set: {} combinations are more than {MAX_RUNS} runs\n  help: fewer values per \
             --set, or several sweeps",
            axes.iter()
                .map(|a| a.values.len().to_string())
                .collect::<Vec<_>>()
                .join(" x ")
        )));
    }
    let runs = combinations(&axes);
    // the setups of one chunk at a time: memory stays bounded by the chunk
    // (trajectories are summarised and dropped), not by the sweep
    let setup_of = |values: &[f64]| -> Result<Setup, CliError> {
        let mut d = doc.clone();
        let mut label = String::new();
        for (a, &v) in axes.iter().zip(values) {
            with_value(&mut d, &a.key, v, &args.scenario)?;
            let sep = if label.is_empty() { "" } else { ", " };
            let _ = write!(label, "{sep}{}={v}", a.key);
        }
        let file = format!("{} [{label}]", args.scenario.display());
        Ok(Scenario::parse(&d.to_string(), &file).and_then(|s| s.resolve(model))?)
    };
    // every scenario is checked before anything runs or is written
    for values in &runs {
        setup_of(values)?;
    }
    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::failure(format!("cannot create {}: {e}", args.out.display())))?;
    let bar = super::common::progress_bar(
        runs.len() as u64,
        "{spinner} sweeping [{bar:40}] {pos}/{len} runs ({eta} left)",
    );
    let start = Instant::now();
    let mut table = Table::new(&axes);
    for (c, chunk) in runs.chunks(CHUNK).enumerate() {
        let setups = chunk
            .iter()
            .map(|v| setup_of(v))
            .collect::<Result<Vec<_>, _>>()?;
        let before = c * CHUNK;
        let outcomes = run_batch(model, &setups, &|n| bar.set_position((before + n) as u64));
        for ((values, setup), outcome) in chunk.iter().zip(&setups).zip(&outcomes) {
            table.add(model, values, setup, outcome);
        }
    }
    let wall = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let mut written = Vec::new();
    for (name, content) in table.files()? {
        let path = args.out.join(name);
        write_output(&path, &content)?;
        written.push(path);
    }
    let mut text = table.text();
    let failed = table.rows.iter().filter(|r| r.1 != "ok").count();
    let _ = writeln!(
        text,
        "{} runs ({failed} failed), {:.1} s simulated in {wall:.2} s: {:.0}x real time in \
         aggregate; {} of them in SIMD groups of {}",
        runs.len(),
        table.simulated,
        table.simulated / wall.max(1e-9),
        table.grouped,
        crate::sim::batch::LANES,
    );
    let _ = writeln!(text, "wrote:");
    for p in written {
        let _ = writeln!(text, "  {}", p.display());
    }
    print(&text)
}

/// The figures of every run.
struct Table {
    keys: Vec<String>,
    /// Column names after the keys and `status`.
    columns: Vec<String>,
    /// Per run: values of the keys, status, then the columns (NaN: none).
    rows: Vec<(Vec<f64>, String, Vec<f64>)>,
    /// Actuated joints with their display unit.
    actuated: Vec<(String, &'static str)>,
    /// Runs that shared a SIMD group.
    grouped: usize,
    /// Simulated seconds of the runs that finished.
    simulated: f64,
}

impl Table {
    fn new(axes: &[Axis]) -> Self {
        Table {
            keys: axes.iter().map(|a| a.key.clone()).collect(),
            columns: Vec::new(),
            rows: Vec::new(),
            actuated: Vec::new(),
            grouped: 0,
            simulated: 0.0,
        }
    }

    /// The row of one run.
    fn add(
        &mut self,
        model: &dyn crate::Model,
        values: &[f64],
        setup: &Setup,
        outcome: &Result<Outcome, SimError>,
    ) {
        let (status, cells) = match outcome {
            Ok(o) => {
                self.simulated += o.duration;
                self.grouped += usize::from(o.lanes > 1);
                let s = summarize(model, setup, o, None);
                let mut names = Vec::new();
                let mut cells = Vec::new();
                let unit = |u: &str| {
                    if u == "m" {
                        ("mm", 1e3)
                    } else {
                        ("deg", 180.0 / std::f64::consts::PI)
                    }
                };
                for a in &s.actuated {
                    let (u, k) = unit(a.motion.unit);
                    let j = &a.motion.name;
                    let peak = o.trajectory.index(j).map_or(f64::NAN, |i| {
                        o.trajectory.tau[i]
                            .iter()
                            .fold(0.0f64, |m, v| m.max(v.abs()))
                    });
                    let r = a.step_response.as_ref();
                    names.extend([
                        format!("{j}.overshoot_pct"),
                        format!("{j}.settling_s"),
                        format!("{j}.ess_{u}"),
                        format!("{j}.peak_tau"),
                    ]);
                    cells.extend([
                        r.and_then(|r| r.overshoot_percent).unwrap_or(f64::NAN),
                        r.and_then(|r| r.settling_time_s).unwrap_or(f64::NAN),
                        r.map_or(f64::NAN, |r| r.steady_state_error * k),
                        peak,
                    ]);
                    if self.actuated.len() < s.actuated.len() {
                        self.actuated.push((j.clone(), u));
                    }
                }
                for m in s
                    .spring_damper
                    .iter()
                    .chain(s.passive.iter().map(|p| &p.motion))
                {
                    let (u, k) = unit(m.unit);
                    names.push(format!("{}.peak_dev_{u}", m.name));
                    cells.push(m.peak_deviation * k);
                }
                if self.columns.is_empty() {
                    self.columns = names;
                }
                ("ok".to_string(), cells)
            }
            Err(e) => {
                let first = e.to_string();
                let first = first.lines().next().unwrap_or("failed").replace(',', ";");
                (first, Vec::new())
            }
        };
        self.rows.push((values.to_vec(), status, cells));
    }

    /// sweep.csv and the two plots.
    fn files(&self) -> Result<Vec<(&'static str, String)>, CliError> {
        let mut csv = String::new();
        let header: Vec<&str> = self
            .keys
            .iter()
            .map(String::as_str)
            .chain(["status"])
            .chain(self.columns.iter().map(String::as_str))
            .collect();
        let _ = writeln!(csv, "{}", header.join(","));
        for (values, status, cells) in &self.rows {
            let mut line: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
            line.push(status.clone());
            for i in 0..self.columns.len() {
                line.push(
                    cells
                        .get(i)
                        .filter(|v| v.is_finite())
                        .map_or(String::new(), |v| format!("{v}")),
                );
            }
            let _ = writeln!(csv, "{}", line.join(","));
        }
        let x: Vec<f64> = if self.keys.len() == 1 {
            self.rows.iter().map(|r| r.0[0]).collect()
        } else {
            (0..self.rows.len()).map(|i| i as f64).collect()
        };
        let x_label = if self.keys.len() == 1 {
            self.keys[0].clone()
        } else {
            "run (row of sweep.csv)".to_string()
        };
        let column = |name: &str| -> Vec<f64> {
            let i = self.columns.iter().position(|c| c == name);
            self.rows
                .iter()
                .map(|r| i.and_then(|i| r.2.get(i).copied()).unwrap_or(f64::NAN))
                .collect()
        };
        let chart = |title: &str, y_label: &str, suffix: &dyn Fn(&str, &str) -> String| {
            let ys: Vec<(String, Vec<f64>)> = self
                .actuated
                .iter()
                .map(|(j, u)| (j.clone(), column(&suffix(j, u))))
                .collect();
            render(&Chart {
                title,
                x_label: &x_label,
                y_label,
                series: ys
                    .iter()
                    .map(|(l, y)| Series { label: l, x: &x, y })
                    .collect(),
                band: None,
                size: (900, 500),
            })
            .map_err(CliError::failure)
        };
        let overshoot = chart(
            "Overshoot of each actuated joint",
            "overshoot (% of the step)",
            &|j, _| format!("{j}.overshoot_pct"),
        )?;
        let unit = self.actuated.first().map_or("deg", |a| a.1);
        let ess = chart(
            "Steady-state error E_ss = q_d - q_ss (Eq. 36)",
            &format!("E_ss ({unit})"),
            &|j, u| format!("{j}.ess_{u}"),
        )?;
        Ok(vec![
            ("sweep.csv", csv),
            ("sweep_overshoot.svg", overshoot),
            ("sweep_ess.svg", ess),
        ])
    }

    /// The printed table: keys, status, then per actuated joint overshoot
    /// and E_ss.
    fn text(&self) -> String {
        let mut t = String::new();
        let mut head: Vec<String> = self
            .keys
            .iter()
            .map(|k| k.rsplit('.').next().unwrap_or(k).to_string())
            .collect();
        for (j, u) in &self.actuated {
            head.push(format!("{j} OS%"));
            head.push(format!("{j} Ess {u}"));
        }
        let _ = writeln!(
            t,
            "{}",
            head.iter().map(|h| format!("{h:>14}")).collect::<String>()
        );
        for (values, status, cells) in &self.rows {
            let mut line: String = values.iter().map(|v| format!("{v:>14.6}")).collect();
            if status != "ok" {
                let _ = write!(line, "  {status}");
            } else {
                for k in 0..self.actuated.len() {
                    for c in [4 * k, 4 * k + 2] {
                        let v = cells.get(c).copied().unwrap_or(f64::NAN);
                        let _ = write!(
                            line,
                            "{:>14}",
                            if v.is_finite() {
                                format!("{v:.3}")
                            } else {
                                "-".into()
                            }
                        );
                    }
                }
            }
            let _ = writeln!(t, "{line}");
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_parse_lists_and_ranges_and_reject_the_rest() {
        let a = parse_axis("controller.joints.boom.zeta=0.5:1.5:3").unwrap();
        assert_eq!(a.key, "controller.joints.boom.zeta");
        assert_eq!(a.values, vec![0.5, 1.0, 1.5]);
        assert_eq!(
            parse_axis("a.b=1, 2,-3e-1").unwrap().values,
            vec![1.0, 2.0, -0.3]
        );
        assert_eq!(parse_axis("a=4:4:1").unwrap().values, vec![4.0]);
        // both ends exactly
        let r = parse_axis("a=-2.0:-0.9:2").unwrap().values;
        assert_eq!(r, vec![-2.0, -0.9]);
        let r = parse_axis("a=0.1:0.7:7").unwrap().values;
        assert_eq!((r[0], r[6]), (0.1, 0.7));
        for bad in [
            "a.b",
            "=1",
            "a..b=1",
            "a=1:2",
            "a=1:2:0",
            "a=1:2:x",
            "a=x",
            "a=1:2:1",
            "a=inf",
            "a=0:1:100000000000",
        ] {
            let e = format!("{:#}", parse_axis(bad).unwrap_err().error);
            assert!(e.contains("--set") && e.contains("help:"), "{bad}: {e}");
        }
    }

    #[test]
    fn combinations_are_the_cartesian_product_last_fastest() {
        let ax = |v: &[f64]| Axis {
            key: "k".into(),
            values: v.to_vec(),
        };
        let c = combinations(&[ax(&[1.0, 2.0]), ax(&[10.0, 20.0, 30.0])]);
        assert_eq!(c.len(), 6);
        assert_eq!(c[0], vec![1.0, 10.0]);
        assert_eq!(c[1], vec![1.0, 20.0]);
        assert_eq!(c[5], vec![2.0, 30.0]);
    }

    #[test]
    fn values_go_into_the_named_table_and_keep_integers_integral() {
        let mut d: toml_edit::DocumentMut =
            "# note\n[simulation]\nduration = 2.0\nn = 3\n[controller.joints.boom]\nzeta = 1.0 # why\n"
                .parse()
                .unwrap();
        let f = Path::new("s.toml");
        with_value(&mut d, "controller.joints.boom.zeta", 0.7, f).unwrap();
        with_value(&mut d, "simulation.n", 5.0, f).unwrap();
        with_value(&mut d, "simulation.duration", 3.0, f).unwrap();
        let s = d.to_string();
        assert!(
            s.contains("zeta = 0.7") && s.contains("n = 5\n") && s.contains("duration = 3.0"),
            "{s}"
        );
        assert!(s.contains("# note"), "comments are kept: {s}");
        let e = format!(
            "{:#}",
            with_value(&mut d, "controller.joints.boom", 1.0, f)
                .unwrap_err()
                .error
        );
        assert!(e.contains("is a table") && e.contains("zeta"), "{e}");
        let e = format!(
            "{:#}",
            with_value(&mut d, "controller.joints.nosuch.zeta", 1.0, f)
                .unwrap_err()
                .error
        );
        assert!(
            e.contains("s.toml") && e.contains("controller.joints.nosuch") && e.contains("boom"),
            "{e}"
        );
    }
}
