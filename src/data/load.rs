//! CSV loading and cleaning (format: `docs/data-format.md`).

use super::noise::difference_noise;
use super::sg::{PilotRms, choose_window_with, kernel_error, sg_filter};
use super::{AngleUnits, Channel, DataError, Dataset, DerivativeSource, LoadOptions};
use crate::model::{JointType, Model};
use rayon::prelude::*;
use std::io::Read;
use std::path::Path;

/// Fewest samples accepted after cleaning.
const MIN_SAMPLES: usize = 20;
/// Largest |q| of a radian column that is not suspected to be degrees.
const DEGREE_THRESHOLD: f64 = 6.5;
/// Largest |q| of a column that is accepted as degrees (1.5 turns).
const DEGREE_MAX: f64 = 540.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Q,
    Qd,
    Qdd,
    Tau,
}

/// One used column of the file.
struct Column {
    index: usize,
    header: String,
    kind: Kind,
    coord: usize,
    values: Vec<f64>,
}

/// Loads a recording from a CSV file, aligned with `model`'s coordinates.
pub fn load_csv(path: &Path, model: &dyn Model, opts: &LoadOptions) -> Result<Dataset, DataError> {
    let source = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| DataError {
        file: source.clone(),
        line: None,
        column: None,
        message: format!("cannot open the data file: {e}"),
    })?;
    load_csv_reader(std::io::BufReader::new(file), &source, model, opts)
}

/// As [`load_csv`], from any reader; `source` names it in errors and notes.
pub fn load_csv_reader<R: Read>(
    reader: R,
    source: &str,
    model: &dyn Model,
    opts: &LoadOptions,
) -> Result<Dataset, DataError> {
    let err = |line: Option<usize>, column: Option<&str>, message: String| DataError {
        file: source.to_string(),
        line,
        column: column.map(str::to_string),
        message,
    };
    // the coordinate a loader flag names, or an error naming the flag
    let coordinate_of = |flag: &str, name: &str, names: &[String]| {
        names.iter().position(|n| n == name).ok_or_else(|| {
            err(
                None,
                None,
                format!(
                    "{flag} names `{name}`, which is not a coordinate of the model ({})",
                    names.join(", ")
                ),
            )
        })
    };
    let mut notes = Vec::new();
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(reader);
    let headers = rdr
        .headers()
        .map_err(|e| err(Some(1), None, format!("cannot read the header line: {e}")))?
        .clone();
    if headers.is_empty() || (headers.len() == 1 && headers[0].is_empty()) {
        return Err(err(
            None,
            None,
            "the file is empty; expected a header line such as `t,q.boom,tau.boom` and one row per sample"
                .into(),
        ));
    }
    let header_line = headers.position().map_or(1, |p| p.line() as usize);

    // Map the header onto the model.
    let dof = model.dof();
    let names: Vec<String> = (0..dof)
        .map(|i| {
            model
                .coordinate(i)
                .map_or(String::new(), |c| c.name.to_string())
        })
        .collect();
    let mut t_col = None;
    let mut cols: Vec<Column> = Vec::new();
    let mut unknown = Vec::new();
    for (i, h) in headers.iter().enumerate() {
        if h == "t" {
            if t_col.is_some() {
                return Err(err(
                    Some(header_line),
                    Some(h),
                    "the time column appears twice".into(),
                ));
            }
            t_col = Some(i);
            continue;
        }
        let parsed = h.split_once('.').and_then(|(pre, name)| {
            let kind = match pre {
                "q" => Kind::Q,
                "qd" => Kind::Qd,
                "qdd" => Kind::Qdd,
                "tau" => Kind::Tau,
                _ => return None,
            };
            names.iter().position(|n| n == name).map(|c| (kind, c))
        });
        match parsed {
            Some((kind, coord)) => {
                if cols.iter().any(|c| c.kind == kind && c.coord == coord) {
                    return Err(err(
                        Some(header_line),
                        Some(h),
                        "this column appears twice; remove one".into(),
                    ));
                }
                cols.push(Column {
                    index: i,
                    header: h.to_string(),
                    kind,
                    coord,
                    values: Vec::new(),
                });
            }
            None => unknown.push((i, h.to_string())),
        }
    }
    let Some(t_col) = t_col else {
        return Err(err(
            Some(header_line),
            None,
            format!(
                "no time column `t` (seconds) in the header `{}`; name the time column `t`",
                headers.iter().collect::<Vec<_>>().join(",")
            ),
        ));
    };
    if !unknown.is_empty() {
        notes.push(format!(
            "ignored {} column(s) the model `{}` does not have: {} (known: t and q./qd./qdd./tau. + {})",
            unknown.len(),
            model.name(),
            unknown.iter().map(|(_, h)| format!("`{h}`")).collect::<Vec<_>>().join(", "),
            names.join(", ")
        ));
    }
    if !cols.iter().any(|c| c.kind == Kind::Q) {
        return Err(err(
            Some(header_line),
            None,
            format!(
                "no position column of the model `{}`; expected q.<name> with names {}",
                model.name(),
                names.join(", ")
            ),
        ));
    }

    // Read the rows.
    let mut t = Vec::new();
    let mut lines = Vec::new();
    let mut no_time = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(|p| p.line() as usize);
            err(line, None, format!("cannot read this row: {e}"))
        })?;
        let line = rec.position().map_or(0, |p| p.line() as usize);
        if rec.len() == 1 && rec[0].is_empty() {
            continue;
        }
        if rec.len() != headers.len() {
            return Err(err(
                Some(line),
                None,
                format!(
                    "the row has {} fields but the header has {}",
                    rec.len(),
                    headers.len()
                ),
            ));
        }
        let tv = parse_cell(&rec[t_col])
            .ok_or_else(|| err(Some(line), Some("t"), not_a_number(&rec[t_col])))?;
        if tv.is_nan() {
            no_time.push(line);
            continue;
        }
        for c in cols.iter_mut() {
            let i = c.index;
            let v = parse_cell(&rec[i])
                .ok_or_else(|| err(Some(line), Some(&c.header), not_a_number(&rec[i])))?;
            c.values.push(v);
        }
        t.push(tv);
        lines.push(line);
    }
    if !no_time.is_empty() {
        notes.push(format!(
            "dropped {} row(s) without a time stamp ({})",
            no_time.len(),
            list_lines(&no_time)
        ));
    }
    if t.is_empty() {
        return Err(err(
            None,
            None,
            "the file has a header but no data rows".into(),
        ));
    }
    if opts.time_scale != 1.0 {
        let s = opts.time_scale;
        if !(s.is_finite() && s > 0.5 && s < 2.0) {
            return Err(err(
                None,
                Some("t"),
                format!(
                    "time scale {s}: expected a factor near 1 (the clock's rate over the stamps', between 0.5 and 2)"
                ),
            ));
        }
        t.iter_mut().for_each(|v| *v /= s);
        notes.push(format!(
            "time stamps divided by {s} (the samples were taken {s}× faster than stamped)"
        ));
    }

    // Time stamps: order, duplicates.
    for k in 1..t.len() {
        if t[k] < t[k - 1] {
            return Err(err(
                Some(lines[k]),
                Some("t"),
                format!(
                    "time goes backwards (t = {} after t = {} on line {}); sort the rows by t",
                    t[k],
                    t[k - 1],
                    lines[k - 1]
                ),
            ));
        }
    }
    let diffs: Vec<f64> = t
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .collect();
    if diffs.is_empty() {
        return Err(err(None, Some("t"), "all time stamps are equal".into()));
    }
    let dt_med = super::noise::median(&diffs);
    let mut keep = vec![true; t.len()];
    let mut dups = Vec::new();
    let mut last = t[0];
    for k in 1..t.len() {
        if t[k] - last <= 1e-6 * dt_med {
            keep[k] = false;
            dups.push(lines[k]);
        } else {
            last = t[k];
        }
    }
    if !dups.is_empty() {
        notes.push(format!(
            "dropped {} row(s) with a repeated time stamp, keeping the first ({})",
            dups.len(),
            list_lines(&dups)
        ));
        let filt = |v: &Vec<f64>| {
            v.iter()
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(x, _)| *x)
                .collect::<Vec<_>>()
        };
        t = filt(&t);
        for c in cols.iter_mut() {
            c.values = filt(&c.values);
        }
        lines = lines
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(x, _)| *x)
            .collect();
    }

    // Columns with no values at all are treated as absent.
    cols.retain(|c| {
        let empty = c.values.iter().all(|v| v.is_nan());
        if empty {
            notes.push(format!(
                "column `{}` has no values; treated as absent",
                c.header
            ));
        }
        !empty
    });

    // NaN gaps: trim short runs at the ends, fill short interior runs.
    let n0 = t.len();
    let (mut lead, mut trail) = (0usize, 0usize);
    for c in &cols {
        let l = c.values.iter().take_while(|v| v.is_nan()).count();
        let r = c.values.iter().rev().take_while(|v| v.is_nan()).count();
        for (run, first, last) in [
            (l, 0, l.saturating_sub(1)),
            (r, n0 - r, n0.saturating_sub(1)),
        ] {
            if run > opts.max_gap {
                return Err(gap_error(
                    source,
                    &c.header,
                    &lines,
                    first,
                    last,
                    opts.max_gap,
                ));
            }
        }
        lead = lead.max(l);
        trail = trail.max(r);
    }
    if lead + trail > 0 {
        if lead + trail >= n0 {
            return Err(err(None, None, "no row has all columns filled".into()));
        }
        notes.push(format!(
            "trimmed {lead} row(s) at the start and {trail} at the end where some columns were empty"
        ));
        let range = lead..n0 - trail;
        t = t[range.clone()].to_vec();
        lines = lines[range.clone()].to_vec();
        for c in cols.iter_mut() {
            c.values = c.values[range.clone()].to_vec();
        }
    }
    for c in cols.iter_mut() {
        let mut k = 0;
        let mut filled = Vec::new();
        while k < c.values.len() {
            if !c.values[k].is_nan() {
                k += 1;
                continue;
            }
            let a = k;
            while k < c.values.len() && c.values[k].is_nan() {
                k += 1;
            }
            let b = k - 1;
            if b - a + 1 > opts.max_gap {
                return Err(gap_error(source, &c.header, &lines, a, b, opts.max_gap));
            }
            fill_gap(&t, &mut c.values, a, b);
            filled.push((lines[a], lines[b]));
        }
        if !filled.is_empty() {
            let list: Vec<String> = filled
                .iter()
                .take(5)
                .map(|(a, b)| {
                    if a == b {
                        format!("line {a}")
                    } else {
                        format!("lines {a}–{b}")
                    }
                })
                .collect();
            notes.push(format!(
                "`{}`: filled {} gap(s) of missing values by interpolation ({}{})",
                c.header,
                filled.len(),
                list.join(", "),
                if filled.len() > 5 { ", …" } else { "" }
            ));
        }
    }

    // Time window (`--from` / `--to`): the rows with t inside it.
    if opts.from.is_some() || opts.to.is_some() {
        let lo = opts.from.unwrap_or(f64::NEG_INFINITY);
        let hi = opts.to.unwrap_or(f64::INFINITY);
        if lo.is_nan() || hi.is_nan() || lo >= hi {
            return Err(err(
                None,
                None,
                format!("--from {lo} s is not before --to {hi} s: give a window of the record"),
            ));
        }
        let keep: Vec<bool> = t.iter().map(|x| *x >= lo && *x <= hi).collect();
        let kept = keep.iter().filter(|k| **k).count();
        if kept < MIN_SAMPLES {
            let (first, last) = (
                t.first().copied().unwrap_or(0.0),
                t.last().copied().unwrap_or(0.0),
            );
            return Err(err(
                None,
                None,
                format!(
                    "--from/--to keep {kept} sample(s) of the record ({first} to {last} s); at \
                     least {MIN_SAMPLES} are needed"
                ),
            ));
        }
        let pick = |v: &mut Vec<f64>| {
            let mut k = keep.iter();
            v.retain(|_| *k.next().unwrap_or(&false));
        };
        pick(&mut t);
        let mut k = keep.iter();
        lines.retain(|_| *k.next().unwrap_or(&false));
        for c in cols.iter_mut() {
            pick(&mut c.values);
        }
        notes.push(format!(
            "rows with t in [{lo}, {hi}] s kept (--from/--to): {kept} of {}",
            keep.len()
        ));
    }

    // Clipped torque channels, on the values as read: resampling and the
    // torque corrections below would break the exact repeats at the limit.
    let mut clipped = clipped_stretches(&t, &cols, &mut notes);
    clipped.extend(spiked_samples(&t, &mut cols, &mut notes));
    let mut held_noise = unhold_angles(&t, &mut cols, &mut notes);
    unjump_angles(&t, &mut cols, &mut notes);

    // Uniform time grid.
    let n1 = t.len();
    if n1 < 2 {
        return Err(err(
            None,
            None,
            format!("only {n1} usable sample(s); at least {MIN_SAMPLES} are needed"),
        ));
    }
    let diffs: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let dt_med = super::noise::median(&diffs);
    for (k, d) in diffs.iter().enumerate() {
        if *d > (opts.max_gap as f64 + 1.5) * dt_med {
            return Err(err(
                Some(lines[k + 1]),
                Some("t"),
                format!(
                    "time jumps by {:.6} s (about {:.0} samples of {:.6} s) after line {}; longer than the \
                     {}-sample gaps that are filled: split the file at the gap",
                    d,
                    d / dt_med - 1.0,
                    dt_med,
                    lines[k],
                    opts.max_gap
                ),
            ));
        }
    }
    let dt_mean = (t[n1 - 1] - t[0]) / (n1 - 1) as f64;
    let missing = diffs.iter().filter(|d| **d > 1.5 * dt_med).count();
    let dev = t
        .iter()
        .enumerate()
        .map(|(k, tk)| (tk - (t[0] + k as f64 * dt_mean)).abs())
        .fold(0.0, f64::max);
    let jitter = diffs.iter().map(|d| (d - dt_med).abs()).fold(0.0, f64::max);
    let (t_uniform, dt) = if missing == 0 && dev <= 0.02 * dt_mean {
        if dev > 1e-6 * dt_mean {
            notes.push(format!(
                "time stamps regular within rounding (largest deviation {:.3} % of dt); used the regular grid dt = {}",
                100.0 * dev / dt_mean,
                fmt_dt(dt_mean)
            ));
        }
        (
            (0..n1)
                .map(|k| t[0] + k as f64 * dt_mean)
                .collect::<Vec<_>>(),
            dt_mean,
        )
    } else {
        let dt = dt_med;
        let steps = ((t[n1 - 1] - t[0]) / dt + 1e-9).floor() as usize;
        let grid: Vec<f64> = (0..=steps).map(|k| t[0] + k as f64 * dt).collect();
        for c in cols.iter_mut() {
            c.values = resample(&t, &c.values, &grid);
        }
        notes.push(format!(
            "time stamps uneven (largest jitter {:.3} ms = {:.0} % of dt, {} missing sample(s)): \
             resampled {} rows to {} samples on a uniform grid dt = {} by cubic interpolation",
            jitter * 1e3,
            100.0 * jitter / dt,
            missing,
            n1,
            grid.len(),
            fmt_dt(dt)
        ));
        (grid, dt)
    };
    let n = t_uniform.len();
    notes.insert(
        0,
        format!(
            "{n} samples at {:.1} Hz (dt = {:.6} s), {:.3} s",
            1.0 / dt,
            dt,
            dt * (n.max(1) - 1) as f64
        ),
    );
    if n < MIN_SAMPLES {
        return Err(err(
            None,
            None,
            format!("only {n} usable samples; at least {MIN_SAMPLES} are needed"),
        ));
    }

    // Degree columns.
    for c in 0..dof {
        let Some(coord) = model.coordinate(c) else {
            continue;
        };
        if coord.joint != JointType::Revolute {
            continue;
        }
        let Some(qi) = cols.iter().position(|x| x.coord == c && x.kind == Kind::Q) else {
            continue;
        };
        let max_abs = cols[qi].values.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let convert = match opts.angle_units {
            AngleUnits::Radians => false,
            AngleUnits::Degrees => true,
            AngleUnits::Auto => {
                if max_abs > DEGREE_THRESHOLD && max_abs <= DEGREE_MAX {
                    // a joint may turn more than once (a free passive joint):
                    // where the force on the coordinate is known, the units
                    // are those under which the model explains it
                    match units_by_dynamics(model, &cols, c, dt) {
                        Some((rad, deg)) if rad <= deg => {
                            notes.push(format!(
                                "`q.{}` reaches {:.1}, more than a turn in radians, but the model explains \
                                 its force in radians (inverse-dynamics residual RMS {rad:.3e} as radians, {deg:.3e} as \
                                 degrees): kept as radians; force the units with --angles rad|deg",
                                coord.name,
                                max_abs,
                            ));
                            false
                        }
                        decided => {
                            let why = match decided {
                                Some((rad, deg)) => format!(
                                    "the model explains its force in degrees: inverse-dynamics residual RMS \
                                     {deg:.3e} as degrees, {rad:.3e} as radians"
                                ),
                                None => {
                                    format!("more than {DEGREE_THRESHOLD} rad for a revolute joint")
                                }
                            };
                            notes.push(format!(
                                "`q.{}` looks like degrees (|q| reaches {:.1}; {why}): converted to radians; \
                                 force the units with --angles rad|deg if this is wrong",
                                coord.name, max_abs
                            ));
                            true
                        }
                    }
                } else {
                    if max_abs > DEGREE_MAX {
                        notes.push(format!(
                            "`q.{}` reaches {:.1} rad (several turns); kept as radians",
                            coord.name, max_abs
                        ));
                    }
                    false
                }
            }
        };
        if convert {
            for h in held_noise.iter_mut().filter(|h| h.0 == c) {
                h.1 = h.1.to_radians();
            }
            for x in cols.iter_mut().filter(|x| x.coord == c) {
                let by_option = opts.angle_units == AngleUnits::Degrees;
                if x.kind == Kind::Q || (by_option && x.kind != Kind::Tau) {
                    x.values.iter_mut().for_each(|v| *v = v.to_radians());
                }
            }
        }
    }

    // Torque-channel corrections (gain, delay) asked for by the caller.
    // the torque column of the coordinate a flag names, or an error naming
    // the flag
    let tau_column = |cols: &[Column], c: usize, flag: &str, name: &str| {
        cols.iter()
            .position(|x| x.coord == c && x.kind == Kind::Tau)
            .ok_or_else(|| {
                err(
                    None,
                    None,
                    format!("{flag} {name}=…: the file has no `tau.{name}` column"),
                )
            })
    };
    // cross-talk first: the other column as read
    let crosstalk: Vec<(usize, Vec<f64>, f64)> = opts
        .tau_crosstalk
        .iter()
        .map(|(to, from, c)| {
            let flag = "--tau-crosstalk";
            let ct = coordinate_of(flag, to, &names)?;
            let cf = coordinate_of(flag, from, &names)?;
            if ct == cf || !c.is_finite() {
                return Err(err(
                    None,
                    None,
                    format!(
                        "{flag} {to}:{from}={c}: expected two different channels and a finite \
                         share, e.g. boom:stick=0.04"
                    ),
                ));
            }
            let i = tau_column(&cols, ct, flag, to)?;
            let source = cols[tau_column(&cols, cf, flag, from)?].values.clone();
            notes.push(format!("`tau.{to}` less {c} × `tau.{from}` (cross-talk)"));
            Ok((i, source, *c))
        })
        .collect::<Result<_, _>>()?;
    for (i, source, c) in crosstalk {
        super::correct::uncrosstalk(&mut cols[i].values, &source, c);
    }
    for (name, rate) in &opts.tau_drift {
        let c = coordinate_of("--tau-drift", name, &names)?;
        let i = tau_column(&cols, c, "--tau-drift", name)?;
        let col = &mut cols[i];
        super::correct::undrift(&mut col.values, dt, *rate);
        notes.push(format!(
            "`tau.{name}` less its drift of {rate} per second about the record's middle"
        ));
    }
    for (name, gain) in &opts.tau_gain {
        let c = coordinate_of("--tau-gain", name, &names)?;
        if !(gain.is_finite() && *gain > 0.0) {
            return Err(err(
                None,
                None,
                format!("--tau-gain {name}={gain}: the gain must be a positive number"),
            ));
        }
        if opts.tau_gain_slope.iter().any(|(n, _)| n == name) {
            continue; // divided below, by gain + slope·q
        }
        let i = tau_column(&cols, c, "--tau-gain", name)?;
        let col = &mut cols[i];
        col.values.iter_mut().for_each(|v| *v /= gain);
        notes.push(format!("`tau.{name}` divided by its gain {gain}"));
    }
    for (name, slope) in &opts.tau_gain_slope {
        let c = coordinate_of("--tau-gain-slope", name, &names)?;
        let gain = opts
            .tau_gain
            .iter()
            .find(|(n, _)| n == name)
            .map_or(1.0, |g| g.1);
        let i = tau_column(&cols, c, "--tau-gain-slope", name)?;
        let Some(qi) = cols.iter().position(|x| x.coord == c && x.kind == Kind::Q) else {
            return Err(err(
                None,
                None,
                format!(
                    "--tau-gain-slope {name}=…: the file has no `q.{name}` column to take the position from"
                ),
            ));
        };
        let q = cols[qi].values.clone();
        if let Some(k) = q.iter().position(|&q| {
            let g = gain + slope * q;
            g <= 0.0 || g.is_nan()
        }) {
            return Err(err(
                // the file's line, unless the rows were resampled
                (lines.len() == q.len()).then(|| lines[k]),
                Some(&format!("q.{name}")),
                format!(
                    "--tau-gain-slope {name}={slope}: the gain {gain} + {slope}·q is not positive at \
                     q = {}; a gain changing this much along the stroke is not a sensor's: check the slope",
                    q[k]
                ),
            ));
        }
        let col = &mut cols[i];
        for (v, q) in col.values.iter_mut().zip(&q) {
            *v /= gain + slope * q;
        }
        notes.push(format!(
            "`tau.{name}` divided by its gain {gain} + {slope}·q.{name} (a gain that changes along the stroke)"
        ));
    }
    if opts.tau_delay != 0.0 {
        if !opts.tau_delay.is_finite() || opts.tau_delay.abs() > 0.25 * dt * n as f64 {
            return Err(err(
                None,
                None,
                format!(
                    "--tau-delay {} s: must be finite and shorter than a quarter of the recording",
                    opts.tau_delay
                ),
            ));
        }
        for col in cols.iter_mut().filter(|x| x.kind == Kind::Tau) {
            col.values = super::correct::advance(&col.values, dt, opts.tau_delay);
        }
        notes.push(format!(
            "torque columns read {} ms later (their delay against the angles)",
            opts.tau_delay * 1e3
        ));
    }
    if opts.tau_lag != 0.0 {
        if !(opts.tau_lag.is_finite() && opts.tau_lag > 0.0 && opts.tau_lag < 0.25 * dt * n as f64)
        {
            return Err(err(
                None,
                None,
                format!(
                    "--tau-lag {} s: must be a positive time constant shorter than a quarter of \
                     the recording",
                    opts.tau_lag
                ),
            ));
        }
        for col in cols.iter_mut().filter(|x| x.kind == Kind::Tau) {
            col.values = super::correct::unlag(&col.values, dt, opts.tau_lag);
        }
        notes.push(format!(
            "torque columns corrected for a first-order lag of {} ms (τ + T·dτ/dt)",
            opts.tau_lag * 1e3
        ));
    }
    // one channel's own timing, on top of the shared delay and lag
    let longest = 0.25 * dt * n as f64;
    for (name, delay) in &opts.tau_delay_channels {
        let c = coordinate_of("--tau-delay", name, &names)?;
        if !(delay.is_finite() && delay.abs() < longest) {
            return Err(err(
                None,
                None,
                format!(
                    "--tau-delay {name}={delay} s: must be finite and shorter than a quarter of \
                     the recording"
                ),
            ));
        }
        let i = tau_column(&cols, c, "--tau-delay", name)?;
        cols[i].values = super::correct::advance(&cols[i].values, dt, *delay);
        notes.push(format!(
            "`tau.{name}` read {} ms later (its own delay against the angles)",
            delay * 1e3
        ));
    }
    for (name, lag) in opts.tau_lag_channels.iter().filter(|x| x.1 != 0.0) {
        let c = coordinate_of("--tau-lag", name, &names)?;
        if !(lag.is_finite() && *lag > 0.0 && *lag < longest) {
            return Err(err(
                None,
                None,
                format!(
                    "--tau-lag {name}={lag} s: must be a positive time constant shorter than a \
                     quarter of the recording"
                ),
            ));
        }
        let i = tau_column(&cols, c, "--tau-lag", name)?;
        cols[i].values = super::correct::unlag(&cols[i].values, dt, *lag);
        notes.push(format!(
            "`tau.{name}` corrected for its own first-order lag of {} ms",
            lag * 1e3
        ));
    }
    for (name, delay) in &opts.angle_delay {
        let c = coordinate_of("--angle-delay", name, &names)?;
        if !(delay.is_finite() && delay.abs() < longest) {
            return Err(err(
                None,
                None,
                format!(
                    "--angle-delay {name}={delay} s: must be finite and shorter than a quarter \
                     of the recording"
                ),
            ));
        }
        let mut found = false;
        for col in cols
            .iter_mut()
            .filter(|x| x.coord == c && matches!(x.kind, Kind::Q | Kind::Qd | Kind::Qdd))
        {
            col.values = super::correct::advance(&col.values, dt, *delay);
            found = true;
        }
        if !found {
            return Err(err(
                None,
                None,
                format!("--angle-delay {name}=…: the file has no `q.{name}` column to correct"),
            ));
        }
        notes.push(format!(
            "`q.{name}` read {} ms later (its delay against the torques; measured qd/qdd too)",
            delay * 1e3
        ));
    }
    for (name, gain) in &opts.angle_gain {
        let c = coordinate_of("--angle-gain", name, &names)?;
        if !(gain.is_finite() && *gain > 0.0) {
            return Err(err(
                None,
                None,
                format!("--angle-gain {name}={gain}: the gain must be a positive number"),
            ));
        }
        let mut found = false;
        for col in cols
            .iter_mut()
            .filter(|x| x.coord == c && matches!(x.kind, Kind::Q | Kind::Qd | Kind::Qdd))
        {
            col.values.iter_mut().for_each(|v| *v /= gain);
            found = true;
        }
        for h in held_noise.iter_mut().filter(|h| h.0 == c) {
            h.1 /= gain;
        }
        if !found {
            return Err(err(
                None,
                None,
                format!("--angle-gain {name}=…: the file has no `q.{name}` column to correct"),
            ));
        }
        notes.push(format!(
            "`q.{name}` read as {gain}× the coordinate: divided by it (and measured qd/qdd)"
        ));
    }
    for (name, compliance) in &opts.joint_compliance {
        let c = coordinate_of("--joint-compliance", name, &names)?;
        if !(compliance.is_finite() && *compliance >= 0.0) {
            return Err(err(
                None,
                None,
                format!(
                    "--joint-compliance {name}={compliance}: the compliance must be a number ≥ 0 \
                     (rad per N·m, m per N for a prismatic joint)"
                ),
            ));
        }
        let column =
            |cols: &[Column], kind: Kind| cols.iter().position(|x| x.coord == c && x.kind == kind);
        let (Some(qi), Some(ti)) = (column(&cols, Kind::Q), column(&cols, Kind::Tau)) else {
            return Err(err(
                None,
                None,
                format!(
                    "--joint-compliance {name}=…: the file needs both `q.{name}` and `tau.{name}` \
                     (the link angle is the drive angle less compliance × torque)"
                ),
            ));
        };
        if *compliance == 0.0 {
            continue;
        }
        let tau = cols[ti].values.clone();
        let (rate, accel) = super::correct::rates(&tau, dt);
        cols[qi].values = super::correct::link_side(&cols[qi].values, &tau, *compliance);
        // measured rate columns, if any, are of the drive side too
        for (kind, d) in [(Kind::Qd, &rate), (Kind::Qdd, &accel)] {
            if let Some(i) = column(&cols, kind) {
                cols[i].values = super::correct::link_side(&cols[i].values, d, *compliance);
            }
        }
        notes.push(format!(
            "`q.{name}` read as the link side of a drive of compliance {compliance:e} \
             (stiffness {:.4e}): q − compliance · tau.{name} (and its rates for measured \
             qd/qdd columns)",
            1.0 / compliance
        ));
    }

    // Channels: noise, derivatives (each channel on its own, in parallel).
    let inputs: Vec<ChannelInput> = names
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let mut take = |kind: Kind| -> Option<Vec<f64>> {
                cols.iter()
                    .position(|x| x.coord == c && x.kind == kind)
                    .map(|i| cols.swap_remove(i).values)
            };
            ChannelInput {
                name: name.clone(),
                q: take(Kind::Q),
                qd: take(Kind::Qd),
                qdd: take(Kind::Qdd),
                tau: take(Kind::Tau),
                role: model.coordinate(c).map(|x| x.role),
                joint: model.coordinate(c).map(|x| x.joint),
                q_noise: held_noise.iter().find(|x| x.0 == c).map(|x| x.1),
            }
        })
        .collect();
    let done: Vec<(Channel, Vec<String>, Option<usize>)> = inputs
        .into_par_iter()
        .map(|input| channel(input, n, dt, opts))
        .collect();
    let mut channels = Vec::with_capacity(dof);
    let mut edge = 0usize;
    let mut missing_coords = Vec::new();
    for (ch, ch_notes, ch_edge) in done {
        notes.extend(ch_notes);
        if !ch.measured {
            missing_coords.push(ch.name.clone());
        }
        if let Some(e) = ch_edge {
            edge = edge.max(e);
        }
        channels.push(ch);
    }
    if !missing_coords.is_empty() {
        notes.push(format!(
            "no position column for {}: not measured (zero-filled); inverse dynamics cannot use them, \
             validation simulates them instead",
            missing_coords.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", ")
        ));
    }
    Ok(Dataset {
        residual_sigma: 0.0,
        clipped,
        source: source.to_string(),
        t: t_uniform,
        dt,
        channels,
        notes,
        edge,
    })
}

/// The clipped stretches of the torque columns (see [`super::clip`]), each
/// noted: (coordinate, first and last time, s).
fn clipped_stretches(
    t: &[f64],
    cols: &[Column],
    notes: &mut Vec<String>,
) -> Vec<(usize, f64, f64)> {
    let mut out = Vec::new();
    for col in cols.iter().filter(|c| matches!(c.kind, Kind::Tau)) {
        let (c, tau) = (col.coord, &col.values);
        let name = col.header.strip_prefix("tau.").unwrap_or(&col.header);
        for cl in super::clip::clipped(tau) {
            for r in &cl.runs {
                out.push((c, t[r.start], t[r.end - 1]));
            }
            notes.push(format!(
                "`tau.{}` reads exactly {} on {} samples in {} runs ({:.1} % of the record): \
                 the channel is clipped at the end of its range (a saturated transducer or \
                 converter); `sylva diagnose` leaves those stretches out of its fit on {}",
                name,
                cl.limit,
                cl.samples(),
                cl.runs.len(),
                100.0 * cl.samples() as f64 / tau.len().max(1) as f64,
                name
            ));
        }
    }
    out
}

/// Angle columns held between the samples of a slower sensor (see
/// [`super::held`]): each value put at the row it arrived in, the rows
/// between interpolated, and noted. Returns each one's noise as white
/// noise on every row would put it into the band below the sensor's rate:
/// its values' own noise times √(rows per value).
fn unhold_angles(t: &[f64], cols: &mut [Column], notes: &mut Vec<String>) -> Vec<(usize, f64)> {
    let mut out = Vec::new();
    for col in cols.iter_mut().filter(|c| matches!(c.kind, Kind::Q)) {
        let Some(h) = super::held::held(&col.values) else {
            continue;
        };
        let values: Vec<f64> = h.changes.iter().map(|&k| col.values[k]).collect();
        out.push((
            col.coord,
            difference_noise(&values) * h.rows_per_value(col.values.len()).sqrt(),
        ));
        super::held::unhold(&mut col.values, t, &h);
        let rows = h.rows_per_value(col.values.len());
        let span = t.last().copied().unwrap_or(0.0) - t.first().copied().unwrap_or(0.0);
        notes.push(format!(
            "`{}` repeats its value for {rows:.1} rows on average ({} values in {} rows, about \
             {:.1} Hz): a slower sensor held between its samples; each value is put at the row \
             where it arrived and the rows between are interpolated (Catmull–Rom); the latency \
             to that row remains (`sylva diagnose` names it an `angle_delay`)",
            col.header,
            h.changes.len(),
            col.values.len(),
            h.changes.len() as f64 / span.max(f64::MIN_POSITIVE),
        ));
    }
    out
}

/// The jumps of the angle columns (see [`super::jumps`]): taken out of the
/// samples after each, and noted.
fn unjump_angles(t: &[f64], cols: &mut [Column], notes: &mut Vec<String>) {
    for col in cols.iter_mut().filter(|c| matches!(c.kind, Kind::Q)) {
        let found = super::jumps::jumps(t, &col.values);
        if found.is_empty() {
            continue;
        }
        super::jumps::repair(&mut col.values, &found);
        let list: Vec<String> = found
            .iter()
            .take(6)
            .map(|j| format!("{:+.4e} at {:.3} s", j.size, t[j.at]))
            .collect();
        let total: f64 = found.iter().map(|j| j.size).sum();
        notes.push(format!(
            "`{}` jumps {} time(s) between two samples, the motion going on as before ({}{}): \
             an encoder miscounting or a sensor slipping on its shaft, not the joint; each \
             step is taken out of the samples after it, so the reading keeps its zero from the \
             record's start (the steps add up to {:+.4e}; if the start was the wrong part, \
             that is a sensor offset)",
            col.header,
            found.len(),
            list.join(", "),
            if found.len() > 6 { ", …" } else { "" },
            total,
        ));
    }
}

/// The spikes of the torque columns (see [`super::spikes`]), repaired and
/// noted: (coordinate, first and last time, s) of each.
fn spiked_samples(
    t: &[f64],
    cols: &mut [Column],
    notes: &mut Vec<String>,
) -> Vec<(usize, f64, f64)> {
    let mut out = Vec::new();
    for col in cols.iter_mut().filter(|c| matches!(c.kind, Kind::Tau)) {
        let found = super::spikes::spikes(&col.values);
        if found.is_empty() {
            continue;
        }
        super::spikes::repair(&mut col.values, &found);
        let name = col.header.strip_prefix("tau.").unwrap_or(&col.header);
        let largest = found.iter().map(|s| s.size.abs()).fold(0.0, f64::max);
        let times: Vec<String> = found
            .iter()
            .take(5)
            .map(|s| format!("{:.3}", t[s.at.start]))
            .collect();
        notes.push(format!(
            "`tau.{name}` has {} spike(s) of one or two samples off both neighbours (up to {:.4} \
             off them; at t = {}{} s): interference or bit errors in the channel, not a force; \
             each is replaced by the line between its neighbours and `sylva diagnose` leaves \
             it out of its fit",
            found.len(),
            largest,
            times.join(", "),
            if found.len() > 5 { ", …" } else { "" },
        ));
        for s in &found {
            out.push((col.coord, t[s.at.start], t[s.at.end - 1]));
        }
    }
    out
}

/// Inverse-dynamics residual RMS of coordinate `c` with its angle column
/// read as radians and as degrees (other columns as they are), or `None`
/// when its generalized force is not known (an actuated coordinate without
/// a `tau` column). Derivatives by Savitzky–Golay (order 3, ~0.05 s), at up
/// to 400 samples away from the ends.
fn units_by_dynamics(model: &dyn Model, cols: &[Column], c: usize, dt: f64) -> Option<(f64, f64)> {
    let dof = model.dof();
    let role = model.coordinate(c)?.role;
    let tau = cols.iter().find(|x| x.coord == c && x.kind == Kind::Tau);
    if tau.is_none() && role == crate::model::Role::Actuated {
        return None;
    }
    let n = cols.first()?.values.len();
    let window = (((0.05 / dt) as usize) | 1).max(7);
    if n < 3 * window {
        return None;
    }
    let fits = |values: &[f64]| {
        (
            sg_filter(values, dt, window, 3, 0),
            sg_filter(values, dt, window, 3, 1),
            sg_filter(values, dt, window, 3, 2),
        )
    };
    let mut q = vec![vec![0.0; n]; dof];
    let mut qd = vec![vec![0.0; n]; dof];
    let mut qdd = vec![vec![0.0; n]; dof];
    if !cols.iter().any(|x| x.kind == Kind::Q && x.coord == c) {
        return None;
    }
    for x in cols.iter().filter(|x| x.kind == Kind::Q && x.coord < dof) {
        (q[x.coord], qd[x.coord], qdd[x.coord]) = fits(&x.values);
    }
    let points: Vec<usize> = {
        let (lo, hi) = (window, n - window);
        let step = ((hi - lo) / 400).max(1);
        (lo..hi).step_by(step).collect()
    };
    let mut rms = [0.0; 2];
    for (u, scale) in [1.0, core::f64::consts::PI / 180.0].into_iter().enumerate() {
        let (mut sum, mut count) = (0.0, 0usize);
        let mut tq = vec![0.0; dof];
        let (mut sq, mut sqd, mut sqdd) = (vec![0.0; dof], vec![0.0; dof], vec![0.0; dof]);
        for &k in &points {
            for i in 0..dof {
                let s = if i == c { scale } else { 1.0 };
                (sq[i], sqd[i], sqdd[i]) = (q[i][k] * s, qd[i][k] * s, qdd[i][k] * s);
            }
            if model.inverse_dynamics(&sq, &sqd, &sqdd, &mut tq).is_err() {
                return None;
            }
            let r = tau.map_or(0.0, |t| t.values[k]) - tq[c];
            if r.is_finite() {
                sum += r * r;
                count += 1;
            }
        }
        if count == 0 {
            return None;
        }
        rms[u] = (sum / count as f64).sqrt();
    }
    Some((rms[0], rms[1]))
}

/// One channel's columns as read, before noise and derivatives.
struct ChannelInput {
    name: String,
    q: Option<Vec<f64>>,
    qd: Option<Vec<f64>>,
    qdd: Option<Vec<f64>>,
    tau: Option<Vec<f64>>,
    role: Option<crate::model::Role>,
    joint: Option<JointType>,
    /// The angle's noise when known otherwise (a held channel's).
    q_noise: Option<f64>,
}

/// Noise and derivatives of one channel: the channel, its notes, and the
/// half-window of its SG fits (`None` when it uses none).
fn channel(
    input: ChannelInput,
    n: usize,
    dt: f64,
    opts: &LoadOptions,
) -> (Channel, Vec<String>, Option<usize>) {
    let ChannelInput {
        name,
        q,
        qd,
        qdd,
        tau,
        role,
        joint,
        q_noise,
    } = input;
    let name = &name;
    let mut notes = Vec::new();
    let tau_noise = tau.as_deref().map_or(0.0, difference_noise);
    if tau.is_some() && role != Some(crate::model::Role::Actuated) {
        notes.push(format!(
            "`tau.{name}`: a measured force on a {} coordinate is used as an external force",
            role.map_or("", |r| r.as_str())
        ));
    }
    let Some(q) = q else {
        let ch = Channel {
            name: name.clone(),
            measured: false,
            q: vec![0.0; n],
            qd: vec![0.0; n],
            qdd: vec![0.0; n],
            tau,
            qd_source: DerivativeSource::Measured,
            qdd_source: DerivativeSource::Measured,
            q_noise: 0.0,
            tau_noise,
            qd_noise: 0.0,
            qdd_noise: 0.0,
            qd_bias: 0.0,
            qdd_bias: 0.0,
        };
        return (ch, notes, None);
    };
    let sigma = q_noise.unwrap_or_else(|| difference_noise(&q));
    let unit = match joint {
        Some(JointType::Prismatic) => "m",
        _ => "rad",
    };
    // one pilot estimate per derivative order, shared by the choices below
    let mut pilot = PilotRms::new(&q, dt, sigma);
    let mut choice =
        choose_window_with(n, dt, sigma, 2, opts.sg_order, opts.max_window, &mut |k| {
            pilot.get(k)
        });
    if let Some(w) = opts.sg_window {
        let w = (w | 1).min(if n % 2 == 1 { n } else { n - 1 });
        let order = opts
            .sg_order
            .unwrap_or(choice.order)
            .min(w.saturating_sub(1));
        choice.window = w;
        choice.order = order;
    }
    let (window, order) = (choice.window, choice.order);
    // q̇ gets its own window: the q̈-optimal one smooths velocities more
    // than they need, which biases velocity-dependent effects (friction)
    let (window1, order1) = match opts.sg_window {
        Some(_) => (window, order),
        None => {
            let c1 =
                choose_window_with(n, dt, sigma, 1, opts.sg_order, opts.max_window, &mut |k| {
                    pilot.get(k)
                });
            (c1.window, c1.order)
        }
    };
    let mut pilot = |k: usize| pilot.get(k);
    let (n1s, b1) = kernel_error(window1, order1, 1, dt, sigma, &mut pilot);
    let (n2s, b2) = kernel_error(window, order, 2, dt, sigma, &mut pilot);
    let sg_qd = sg_filter(&q, dt, window1, order1, 1);
    let sg_qdd = sg_filter(&q, dt, window, order, 2);
    let src = DerivativeSource::SavitzkyGolay { window, order };
    let src1 = DerivativeSource::SavitzkyGolay {
        window: window1,
        order: order1,
    };
    let mut check = |col: Vec<f64>, reference: &[f64], what: &str| -> Vec<f64> {
        match consistency(&col, reference) {
            Some(s) if (s.to_radians() - 1.0).abs() < 0.15 => {
                notes.push(format!(
                    "`{what}.{name}` is {s:.1} times the derivative of `q.{name}`: read as degrees and converted"
                ));
                col.iter().map(|v| v.to_radians()).collect()
            }
            Some(s) if (s - 1.0).abs() > 0.25 => {
                notes.push(format!(
                    "`{what}.{name}` is {s:.3} times the derivative of `q.{name}`; check its units and sign (kept as is)"
                ));
                col
            }
            _ => col,
        }
    };
    let (qd, qd_source, qd_noise, qd_bias) = match qd {
        Some(v) => {
            let v = check(v, &sg_qd, "qd");
            let s = difference_noise(&v);
            (v, DerivativeSource::Measured, s, 0.0)
        }
        None => (sg_qd, src1, n1s, b1),
    };
    let (qdd, qdd_source, qdd_noise, qdd_bias) = match qdd {
        Some(v) => {
            let v = check(v, &sg_qdd, "qdd");
            let s = difference_noise(&v);
            (v, DerivativeSource::Measured, s, 0.0)
        }
        None => (sg_qdd, src.clone(), n2s, b2),
    };
    let uses_sg =
        qd_source != DerivativeSource::Measured || qdd_source != DerivativeSource::Measured;
    let edge = uses_sg.then_some(window / 2);
    if uses_sg {
        let what = match (&qd_source, &qdd_source) {
            (DerivativeSource::Measured, _) => "q̈",
            (_, DerivativeSource::Measured) => "q̇",
            _ => "q̇, q̈",
        };
        notes.push(format!(
            "`q.{name}`: noise σ ≈ {sigma:.3e} {unit}; {what} by Savitzky–Golay order {order}, window {window} \
             ({:.0} ms), chosen for the least estimated q̈ error (noise {n2s:.3e}, bias {b2:.3e} {unit}/s²)",
            window as f64 * dt * 1e3
        ));
    }
    let ch = Channel {
        name: name.clone(),
        measured: true,
        q,
        qd,
        qdd,
        tau,
        qd_source,
        qdd_source,
        q_noise: sigma,
        tau_noise,
        qd_noise,
        qdd_noise,
        qd_bias,
        qdd_bias,
    };
    (ch, notes, edge)
}

/// Parses a cell: empty, `nan`, `na`, `null` are missing (NaN); `None` when
/// not a finite number.
fn parse_cell(s: &str) -> Option<f64> {
    if s.is_empty()
        || ["nan", "na", "null", "-nan"]
            .iter()
            .any(|m| s.eq_ignore_ascii_case(m))
    {
        return Some(f64::NAN);
    }
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

fn not_a_number(s: &str) -> String {
    format!(
        "`{s}` is not a finite number; write a decimal number, or leave the cell empty for a missing value"
    )
}

fn gap_error(
    source: &str,
    column: &str,
    lines: &[usize],
    a: usize,
    b: usize,
    max: usize,
) -> DataError {
    DataError {
        file: source.to_string(),
        line: Some(lines[a]),
        column: Some(column.to_string()),
        message: format!(
            "{} missing values in a row (lines {}–{}); at most {max} are filled by interpolation: \
             fill or remove the gap, or split the file there",
            b - a + 1,
            lines[a],
            lines[b]
        ),
    }
}

fn list_lines(lines: &[usize]) -> String {
    let mut s: Vec<String> = lines.iter().take(8).map(|l| l.to_string()).collect();
    if lines.len() > 8 {
        s.push("…".into());
    }
    format!(
        "line{} {}",
        if lines.len() == 1 { "" } else { "s" },
        s.join(", ")
    )
}

fn fmt_dt(dt: f64) -> String {
    format!("{:.6} s ({:.1} Hz)", dt, 1.0 / dt)
}

/// Fills `v[a..=b]` (all NaN) by Lagrange interpolation in `t` through up to
/// two valid samples on each side.
fn fill_gap(t: &[f64], v: &mut [f64], a: usize, b: usize) {
    let mut idx = Vec::new();
    for k in (a.saturating_sub(2)..a).rev().take(2) {
        if v[k].is_finite() {
            idx.push(k);
        }
    }
    let right = (b + 3).min(v.len());
    for (k, val) in v.iter().enumerate().take(right).skip(b + 1) {
        if val.is_finite() {
            idx.push(k);
        }
    }
    for k in a..=b {
        v[k] = lagrange(t, v, &idx, t[k]);
    }
}

fn lagrange(t: &[f64], v: &[f64], idx: &[usize], x: f64) -> f64 {
    let mut s = 0.0;
    for &i in idx {
        let mut l = 1.0;
        for &j in idx {
            if i != j {
                l *= (x - t[j]) / (t[i] - t[j]);
            }
        }
        s += l * v[i];
    }
    s
}

/// Cubic (4-point Lagrange) interpolation of `(t, v)` onto `grid`.
fn resample(t: &[f64], v: &[f64], grid: &[f64]) -> Vec<f64> {
    let n = t.len();
    let mut i = 0usize;
    grid.iter()
        .map(|&x| {
            while i + 2 < n && t[i + 1] <= x {
                i += 1;
            }
            let lo = i.saturating_sub(1).min(n.saturating_sub(4));
            let idx: Vec<usize> = (lo..(lo + 4).min(n)).collect();
            lagrange(t, v, &idx, x)
        })
        .collect()
}

/// Ratio of a derivative column to a reference derivative (least squares
/// slope), when the two are clearly correlated.
fn consistency(col: &[f64], reference: &[f64]) -> Option<f64> {
    let sxy: f64 = col.iter().zip(reference).map(|(a, b)| a * b).sum();
    let sxx: f64 = reference.iter().map(|b| b * b).sum();
    let syy: f64 = col.iter().map(|a| a * a).sum();
    if sxx <= 0.0 || syy <= 0.0 {
        return None;
    }
    let corr = sxy / (sxx * syy).sqrt();
    (corr > 0.8).then_some(sxy / sxx)
}
