//! Validation history: one JSON line per `sylva validate` run.
//!
//! The file sits next to the model TOML as `<model>.history.jsonl` (the
//! model's name, so variants of one file keep separate histories), or under
//! `sylva-history/<model>.jsonl` in the current directory for built-in models.

use super::Validation;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One coordinate of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HistoryCoordinate {
    /// Coordinate name.
    pub name: String,
    /// RMS inverse-dynamics residual.
    pub rms: Option<f64>,
    /// Noise floor.
    pub noise_floor: Option<f64>,
    /// Simulation RMS position error.
    pub sim_rms: Option<f64>,
}

/// One validate run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HistoryEntry {
    /// UTC time, RFC 3339.
    pub timestamp: String,
    /// Model name.
    pub model: String,
    /// Model TOML, when the model came from one.
    #[serde(default)]
    pub model_file: Option<String>,
    /// Data file.
    pub data: String,
    /// Per coordinate.
    pub coordinates: Vec<HistoryCoordinate>,
}

impl HistoryEntry {
    /// The entry of a validation run, stamped now.
    pub fn from_validation(v: &Validation, model_file: Option<&Path>) -> Self {
        HistoryEntry {
            timestamp: now_rfc3339(),
            model: v.model.clone(),
            model_file: model_file.map(|p| p.display().to_string()),
            data: v.data.clone(),
            coordinates: v
                .coordinates
                .iter()
                .map(|c| HistoryCoordinate {
                    name: c.name.clone(),
                    rms: c.rms,
                    noise_floor: c.noise_floor,
                    sim_rms: c.sim_rms,
                })
                .collect(),
        }
    }
}

/// Default history file of a model: next to its TOML, or under
/// `sylva-history/` in the current directory for built-in models.
pub fn default_path(model_name: &str, model_file: Option<&Path>) -> PathBuf {
    match model_file {
        Some(f) => f
            .parent()
            .unwrap_or(Path::new(""))
            .join(format!("{model_name}.history.jsonl")),
        None => PathBuf::from("sylva-history").join(format!("{model_name}.jsonl")),
    }
}

/// Appends one entry. The whole file is rewritten atomically (temporary file
/// and rename), so a crash never leaves half a line.
pub fn append(path: &Path, entry: &HistoryEntry) -> Result<(), String> {
    let mut text = match std::fs::read_to_string(path) {
        Ok(s) => s,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(format!("{}: cannot read the history: {e}", path.display())),
    };
    if !text.is_empty() && !text.ends_with('\n') {
        text.push('\n');
    }
    text.push_str(&serde_json::to_string(entry).map_err(|e| e.to_string())?);
    text.push('\n');
    crate::plot::write_atomic(path, text.as_bytes())
        .map_err(|e| format!("{}: cannot write the history: {e}", path.display()))
}

/// Reads a history file; errors name the line.
pub fn read(path: &Path) -> Result<Vec<HistoryEntry>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        format!(
            "{}: cannot read the history ({e}); run `sylva validate` first to create it",
            path.display()
        )
    })?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let e: HistoryEntry = serde_json::from_str(line).map_err(|e| {
            format!(
                "{}:{}: not a history record ({e}); remove or fix that line",
                path.display(),
                i + 1
            )
        })?;
        out.push(e);
    }
    Ok(out)
}

/// Table of RMS per coordinate (rows) over the last runs (columns), with
/// the change from the first to the last run shown.
pub fn table(entries: &[HistoryEntry]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    if entries.is_empty() {
        return "no validation runs recorded yet\n".into();
    }
    const SHOWN: usize = 6;
    let skip = entries.len().saturating_sub(SHOWN);
    let shown = &entries[skip..];
    let _ = writeln!(
        s,
        "{} runs of `{}`",
        entries.len(),
        entries[entries.len() - 1].model
    );
    for (i, e) in shown.iter().enumerate() {
        let _ = writeln!(s, "  #{:<3} {}  {}", skip + i + 1, e.timestamp, e.data);
    }
    let _ = write!(s, "{:<12}", "rms resid");
    for i in 0..shown.len() {
        let _ = write!(s, " {:>10}", format!("#{}", skip + i + 1));
    }
    let _ = writeln!(s, " {:>10} {:>8}", "floor", "change");
    let names = coordinate_names(entries);
    for name in &names {
        let _ = write!(s, "{name:<12}");
        for e in shown {
            let v = e
                .coordinates
                .iter()
                .find(|c| &c.name == name)
                .and_then(|c| c.rms);
            let _ = write!(s, " {:>10}", v.map_or("n/a".into(), super::sig3));
        }
        let series = rms_series(entries, name);
        let first = series.iter().flatten().next();
        let last = series.last().copied().flatten();
        let floor = entries
            .last()
            .and_then(|e| e.coordinates.iter().find(|c| &c.name == name))
            .and_then(|c| c.noise_floor);
        let change = match (first, last) {
            (Some(a), Some(b)) if *a > 0.0 => format!("{:+.0} %", 100.0 * (b / a - 1.0)),
            _ => "n/a".into(),
        };
        let _ = writeln!(
            s,
            " {:>10} {:>8}",
            floor.map_or("n/a".into(), super::sig3),
            change
        );
    }
    s
}

fn coordinate_names(entries: &[HistoryEntry]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for e in entries {
        for c in &e.coordinates {
            if !names.contains(&c.name) {
                names.push(c.name.clone());
            }
        }
    }
    names
}

fn rms_series(entries: &[HistoryEntry], name: &str) -> Vec<Option<f64>> {
    entries
        .iter()
        .map(|e| {
            e.coordinates
                .iter()
                .find(|c| c.name == name)
                .and_then(|c| c.rms)
        })
        .collect()
}

/// Plots RMS / noise floor per coordinate over the runs as an SVG, atomically.
pub fn plot(entries: &[HistoryEntry], path: &Path) -> Result<(), String> {
    let names = coordinate_names(entries);
    let mut xs: Vec<Vec<f64>> = Vec::new();
    let mut ys: Vec<Vec<f64>> = Vec::new();
    let mut labels = Vec::new();
    for name in &names {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for (i, e) in entries.iter().enumerate() {
            if let Some(c) = e.coordinates.iter().find(|c| &c.name == name)
                && let (Some(r), Some(f)) = (c.rms, c.noise_floor)
                && f > 0.0
            {
                x.push((i + 1) as f64);
                y.push(r / f);
            }
        }
        if !x.is_empty() {
            xs.push(x);
            ys.push(y);
            labels.push(name.clone());
        }
    }
    let series = labels
        .iter()
        .zip(xs.iter().zip(&ys))
        .map(|(l, (x, y))| crate::plot::Series { label: l, x, y })
        .collect();
    let title = format!(
        "{}: residual RMS over validation runs",
        entries.last().map_or("", |e| e.model.as_str())
    );
    let chart = crate::plot::Chart {
        title: &title,
        x_label: "run",
        y_label: "rms / noise floor",
        series,
        band: None,
        size: (800, 400),
    };
    let svg = crate::plot::render(&chart)?;
    crate::plot::write_atomic(path, svg.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))
}

/// Current UTC time as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn now_rfc3339() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    rfc3339(secs as i64)
}

/// Formats Unix seconds as RFC 3339 UTC (civil-from-days, H. Hinnant).
pub fn rfc3339(secs: i64) -> String {
    let days = secs.div_euclid(86_400);
    let rem = secs.rem_euclid(86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_known_dates() {
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00Z");
        // 2000-03-01 (after a leap day in a century leap year)
        assert_eq!(rfc3339(951_868_800), "2000-03-01T00:00:00Z");
        assert_eq!(rfc3339(1_700_000_000), "2023-11-14T22:13:20Z");
    }
}
