//! `sylva apply REPORT.json`: write the accepted effects of a diagnosis into
//! the model TOML (toml_edit: comments and layout kept; backup kept).

use super::common::{CliError, CliResult, print, select_variant};
use crate::diagnose::{
    Report, applied_records, apply_report_to_text, effect_id, model_fingerprint,
    report_fingerprint, write_with_backup,
};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Writes the effects a `sylva diagnose` report accepted into the model TOML.
///
/// The model is the TOML the report names (`model_file`, with its variant),
/// or --model. It must give the same model (name and coordinates) and must
/// not have changed since the diagnosis, except by applying this report:
/// the effects are changes to the model that was diagnosed. A backup
/// (FILE.bak, FILE.bak.1, …) is written first, comments and layout are kept,
/// and a `# sylva-applied report=…` line records what was applied, so
/// applying the same report again changes nothing.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  sylva diagnose model.toml data.csv --out out/diag\n  \
    sylva apply out/diag/report.json --dry-run\n  sylva apply out/diag/report.json --only \
    viscous@boom,coulomb@boom\n  sylva apply out/diag/report.json --model copy-of-model.toml"
)]
pub struct Args {
    /// report.json written by `sylva diagnose`.
    report: PathBuf,
    /// Model TOML to edit (default: the file the report was made from).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Apply only these effects: KIND@TARGET (e.g. viscous@boom) or KIND
    /// (every effect of that kind), comma-separated.
    #[arg(long, value_name = "KIND@TARGET,...")]
    only: Option<String>,
    /// Show what would change (a diff) and write nothing.
    #[arg(long)]
    dry_run: bool,
    /// Apply even if the model changed since the diagnosis.
    #[arg(long)]
    force: bool,
}

/// Reads and parses a report.json.
pub fn read_report(path: &Path) -> Result<Report, CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        CliError::failure(format!(
            "cannot read the report {}: {e}\n  help: `sylva diagnose MODEL DATA.csv --out DIR` \
             writes DIR/report.json",
            path.display()
        ))
    })?;
    serde_json::from_str(&text).map_err(|e| {
        let mut msg = e.to_string();
        if let Some(i) = msg.rfind(" at line ") {
            msg.truncate(i);
        }
        CliError::failure(format!(
            "{}:{}:{}: not a report of `sylva diagnose`: {msg}\n  help: give the report.json \
             that `sylva diagnose` wrote (run it again if the file was edited or truncated)",
            path.display(),
            e.line(),
            e.column()
        ))
    })
}

/// Indices of the effects selected by `--only`.
fn select(report: &Report, only: Option<&str>) -> Result<Vec<usize>, CliError> {
    let all: Vec<usize> = (0..report.effects.len()).collect();
    let Some(only) = only else {
        return Ok(all);
    };
    let ids: Vec<String> = report.effects.iter().map(effect_id).collect();
    let mut out = Vec::new();
    for f in only.split(',').map(str::trim).filter(|f| !f.is_empty()) {
        let (kind, target) = match f.split_once('@') {
            Some((k, t)) => (k.trim(), Some(t.trim())),
            None => (f, None),
        };
        let hits: Vec<usize> = all
            .iter()
            .copied()
            .filter(|&i| {
                let e = &report.effects[i];
                e.kind == kind && target.is_none_or(|t| e.estimate().target == t)
            })
            .collect();
        if hits.is_empty() {
            return Err(CliError::usage(format!(
                "--only {f}: the report has no such effect; it has: {}\n  help: write KIND@TARGET \
                 as listed, or KIND for every effect of a kind",
                if ids.is_empty() {
                    "none".to_string()
                } else {
                    ids.join(", ")
                }
            )));
        }
        for i in hits {
            if !out.contains(&i) {
                out.push(i);
            }
        }
    }
    out.sort_unstable();
    Ok(out)
}

/// Changed lines between two texts (longest common subsequence), as
/// `-`/`+` lines under `@@ line N @@` headers.
pub fn line_diff(old: &str, new: &str) -> String {
    let a: Vec<&str> = old.lines().collect();
    let b: Vec<&str> = new.lines().collect();
    // trim the common prefix and suffix, then LCS on the middle
    let pre = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let suf = a[pre..]
        .iter()
        .rev()
        .zip(b[pre..].iter().rev())
        .take_while(|(x, y)| x == y)
        .count();
    let (am, bm) = (&a[pre..a.len() - suf], &b[pre..b.len() - suf]);
    let (n, m) = (am.len(), bm.len());
    let mut l = vec![0u32; (n + 1) * (m + 1)];
    for i in (0..n).rev() {
        for j in (0..m).rev() {
            l[i * (m + 1) + j] = if am[i] == bm[j] {
                l[(i + 1) * (m + 1) + j + 1] + 1
            } else {
                l[(i + 1) * (m + 1) + j].max(l[i * (m + 1) + j + 1])
            };
        }
    }
    let mut out = String::new();
    let (mut i, mut j) = (0, 0);
    let mut in_hunk = false;
    while i < n || j < m {
        if i < n && j < m && am[i] == bm[j] {
            i += 1;
            j += 1;
            in_hunk = false;
            continue;
        }
        if !in_hunk {
            let _ = writeln!(out, "@@ line {} @@", pre + i + 1);
            in_hunk = true;
        }
        if i < n && (j == m || l[(i + 1) * (m + 1) + j] >= l[i * (m + 1) + j + 1]) {
            let _ = writeln!(out, "-{}", am[i]);
            i += 1;
        } else {
            let _ = writeln!(out, "+{}", bm[j]);
            j += 1;
        }
    }
    out
}

/// Runs `sylva apply`.
pub fn run(a: Args) -> CliResult {
    let report = read_report(&a.report)?;
    let path = match (&a.model, &report.model_file) {
        (Some(p), _) => p.clone(),
        (None, Some(p)) => PathBuf::from(p),
        (None, None) => {
            return Err(CliError::usage(format!(
                "{} was made against the built-in model `{}`, which cannot be edited\n  help: \
                 copy its TOML (e.g. model/feric.toml) and pass the copy with --model",
                a.report.display(),
                report.model
            )));
        }
    };
    let text = std::fs::read_to_string(&path).map_err(|e| {
        CliError::failure(format!(
            "cannot read the model {}: {e}\n  help: {}",
            path.display(),
            if a.model.is_some() {
                "check the --model path".to_string()
            } else {
                format!(
                    "{} names this file as the diagnosed model; if it moved, pass it with --model",
                    a.report.display()
                )
            }
        ))
    })?;
    let file = path.display().to_string();
    let full = sylva_codegen::parse_machine(&text, &file)?;
    // a report on a built-in variant (feric5) names the variant as its model
    let variant = match &report.variant {
        None if full.name != report.model
            && full.variants.iter().any(|v| v.name == report.model) =>
        {
            Some(report.model.as_str())
        }
        v => v.as_deref(),
    };
    let machine = select_variant(full, variant, &path)?;
    // the same model: name and coordinates
    if machine.name != report.model {
        return Err(CliError::failure(format!(
            "{file} gives model `{}`{}, but the report {} is for model `{}`\n  help: pass the \
             TOML the report was made from with --model (and check the variant)",
            machine.name,
            report
                .variant
                .as_ref()
                .map_or(String::new(), |v| format!(" (variant {v})")),
            a.report.display(),
            report.model
        )));
    }
    let coords: Vec<&str> = machine
        .free()
        .iter()
        .map(|&i| machine.joints[i].name.as_str())
        .collect();
    let reported: Vec<&str> = report.coordinates.iter().map(|c| c.name.as_str()).collect();
    if coords != reported {
        return Err(CliError::failure(format!(
            "{file} has coordinates {}, the report {} has {}\n  help: the report belongs to \
             another model; pass the right one with --model",
            coords.join(", "),
            a.report.display(),
            reported.join(", ")
        )));
    }
    if report.effects.is_empty() {
        return print(&format!(
            "nothing to apply: the report accepted no effect ({})\n",
            report.verdict
        ));
    }
    let selected = select(&report, a.only.as_deref())?;
    // unchanged since the diagnosis, or changed only by applying this report
    let fp = report_fingerprint(&report);
    let current = model_fingerprint(&text);
    let mine = applied_records(&text)
        .into_iter()
        .filter(|r| r.report == fp)
        .collect::<Vec<_>>();
    let mut notes = Vec::new();
    match &report.model_fingerprint {
        Some(diagnosed) => {
            let ours = mine.last().is_some_and(|r| r.after == current);
            if *diagnosed != current && !ours {
                let msg = format!(
                    "{file} changed since it was diagnosed{}; the report's effects are changes \
                     to the model as it was then",
                    if mine.is_empty() {
                        String::new()
                    } else {
                        " (and since this report was applied to it)".to_string()
                    }
                );
                if !a.force {
                    return Err(CliError::failure(format!(
                        "{msg}\n  help: run `sylva diagnose` again on the current model, or pass \
                         --force to apply anyway"
                    )));
                }
                notes.push(format!("warning: {msg} (--force)"));
            }
        }
        None => notes.push(
            "note: the report has no fingerprint of the diagnosed model (a built-in model or an \
             older report): only its name and coordinates were checked"
                .to_string(),
        ),
    }
    let edit = apply_report_to_text(&text, &file, &machine, &report, &selected)
        .map_err(CliError::failure)?;
    let mut out = String::new();
    for n in &notes {
        let _ = writeln!(out, "{n}");
    }
    for (id, what) in &edit.data_side {
        let _ = writeln!(out, "{id}: {what}");
    }
    if edit.applied.is_empty() && edit.already.is_empty() {
        let _ = writeln!(
            out,
            "nothing to write into {file}: only effects of the recording"
        );
        return print(&out);
    }
    if edit.applied.is_empty() {
        let line = mine.first().map_or(0, |r| r.line);
        let _ = writeln!(
            out,
            "nothing to apply: {} already applied to {file} by this report (line {line}: {} …)",
            edit.already.join(", "),
            crate::diagnose::APPLIED_PREFIX
        );
        return print(&out);
    }
    if !edit.already.is_empty() {
        let _ = writeln!(out, "already applied, skipped: {}", edit.already.join(", "));
    }
    for id in &edit.applied {
        if let Some(e) = report.effects.iter().find(|e| effect_id(e) == *id) {
            let params: Vec<String> = e
                .parameters
                .iter()
                .map(|(k, p)| {
                    format!(
                        "{k} = {:.6} (95 % [{:.6}, {:.6}])",
                        p.value, p.ci95[0], p.ci95[1]
                    )
                })
                .collect();
            let _ = writeln!(out, "  {id}: {}", params.join(", "));
        }
    }
    if a.dry_run {
        let _ = writeln!(
            out,
            "dry run: {} effect(s) would be written to {file}:\n{}",
            edit.applied.len(),
            line_diff(&text, &edit.text)
        );
        return print(&out);
    }
    let backup = write_with_backup(&path, &edit.text).map_err(CliError::failure)?;
    let _ = writeln!(
        out,
        "applied {} effect(s) to {file} (backup: {}); run `cargo build` to regenerate, then \
         `sylva validate`",
        edit.applied.len(),
        backup.display()
    );
    print(&out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diff_shows_changed_and_added_lines() {
        let old = "a\nb = 1\nc\nd\n";
        let new = "a\nb = 2\nc\nd\ne\n";
        let d = line_diff(old, new);
        assert_eq!(d, "@@ line 2 @@\n-b = 1\n+b = 2\n@@ line 5 @@\n+e\n");
        assert_eq!(line_diff(old, old), "");
    }
}
