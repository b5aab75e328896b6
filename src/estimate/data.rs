//! Reading numeric columns from CSV files with a header line.

use std::path::Path;

use super::EstimateError;

/// Numeric columns read from a CSV file, in the order they were asked for.
#[derive(Clone, Debug, PartialEq)]
pub struct Columns {
    /// One vector per requested column.
    pub values: Vec<Vec<f64>>,
    /// 1-based file line of each data row (for error messages).
    pub lines: Vec<u64>,
    /// File name used in messages.
    pub source: String,
}

impl Columns {
    /// Number of data rows.
    pub fn len(&self) -> usize {
        self.lines.len()
    }

    /// Whether there are no data rows.
    pub fn is_empty(&self) -> bool {
        self.lines.is_empty()
    }

    /// Describes data row `i` (0-based) as `line L (data row R)`.
    pub fn row_label(&self, i: usize) -> String {
        format!("line {} (data row {})", self.lines[i], i + 1)
    }
}

/// Reads the columns `wanted` (matched case-insensitively, surrounding spaces
/// ignored) from the CSV file at `path`. See [`parse_columns`].
pub fn read_columns(path: &Path, wanted: &[&str]) -> Result<Columns, EstimateError> {
    let source = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| {
        EstimateError::new(
            format!("cannot read `{source}`: {e}"),
            "check the path of the CSV file (relative paths start at the current directory)",
        )
    })?;
    let text = String::from_utf8(bytes).map_err(|_| {
        EstimateError::new(
            format!("`{source}` is not UTF-8 text"),
            "save the CSV file as UTF-8 text",
        )
    })?;
    parse_columns(&text, &source, wanted)
}

/// Parses CSV text with a header line and returns the columns `wanted`.
///
/// The delimiter is `,` (or `;` / tab if the header has no comma). Lines
/// starting with `#` are comments; blank lines are skipped; extra columns are
/// ignored. Every cell of a wanted column must be a finite number. Errors
/// name the file, line, data row and column.
pub fn parse_columns(text: &str, source: &str, wanted: &[&str]) -> Result<Columns, EstimateError> {
    let header_hint = wanted.join(",");
    let first = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'));
    let Some(first) = first else {
        return Err(EstimateError::new(
            format!("`{source}` is empty (no header line and no data)"),
            format!("write a header line `{header_hint}` followed by one row per measurement"),
        ));
    };
    let delimiter = if first.contains(',') {
        b','
    } else if first.contains(';') {
        b';'
    } else if first.contains('\t') {
        b'\t'
    } else {
        b','
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .delimiter(delimiter)
        .comment(Some(b'#'))
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .map_err(|e| {
            EstimateError::new(
                format!("`{source}`: cannot read the header line: {e}"),
                "check the CSV syntax (quotes, delimiters)",
            )
        })?
        .clone();
    let names: Vec<String> = headers.iter().map(|h| h.trim().to_string()).collect();
    let mut index = Vec::with_capacity(wanted.len());
    for w in wanted {
        let hits: Vec<usize> = names
            .iter()
            .enumerate()
            .filter(|(_, n)| n.eq_ignore_ascii_case(w))
            .map(|(i, _)| i)
            .collect();
        match hits.as_slice() {
            [i] => index.push(*i),
            [] => {
                let found = names
                    .iter()
                    .map(|n| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", ");
                return Err(EstimateError::new(
                    format!("`{source}`: no column `{w}` in the header; columns found: {found}"),
                    format!(
                        "the header line must name the columns `{header_hint}` (case-insensitive; units go in the command-line options, not the header)"
                    ),
                ));
            }
            _ => {
                return Err(EstimateError::new(
                    format!(
                        "`{source}`: column `{w}` appears {} times in the header",
                        hits.len()
                    ),
                    "give each column a unique name",
                ));
            }
        }
    }
    let mut values = vec![Vec::new(); wanted.len()];
    let mut lines = Vec::new();
    for (row, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| {
            let line = e
                .position()
                .map_or(String::new(), |p| format!(", line {}", p.line()));
            EstimateError::new(
                format!("`{source}`{line}: {e}"),
                "check the CSV syntax (quotes, delimiters)",
            )
        })?;
        let line = rec
            .position()
            .map_or(row as u64 + 2, |p| record_line(text, p.byte() as usize));
        if rec.iter().all(|c| c.is_empty()) {
            continue;
        }
        let label = format!("line {line} (data row {})", lines.len() + 1);
        for (k, (&i, w)) in index.iter().zip(wanted).enumerate() {
            let Some(cell) = rec.get(i) else {
                return Err(EstimateError::new(
                    format!(
                        "`{source}`, {label}: missing the value of column `{w}` (the row has {} fields, `{w}` is field {})",
                        rec.len(),
                        i + 1
                    ),
                    format!(
                        "give every row a value for each column of the header `{}`",
                        names.join(",")
                    ),
                ));
            };
            let v: f64 = cell.parse().map_err(|_| {
                EstimateError::new(
                    format!("`{source}`, {label}, column `{w}`: `{cell}` is not a number"),
                    "write plain decimal numbers such as 12.5 or 1.25e-3 (no units in the cells, `.` as decimal point)",
                )
            })?;
            if !v.is_finite() {
                return Err(EstimateError::new(
                    format!("`{source}`, {label}, column `{w}`: `{cell}` is not a finite number"),
                    "remove or fix the row",
                ));
            }
            values[k].push(v);
        }
        lines.push(line);
    }
    if lines.is_empty() {
        return Err(EstimateError::new(
            format!("`{source}` has a header line but no data rows"),
            format!(
                "add one row per measurement below the header `{}`",
                names.join(",")
            ),
        ));
    }
    Ok(Columns {
        values,
        lines,
        source: source.to_string(),
    })
}

/// 1-based line of the record whose position is `byte`. The csv crate's
/// position points at skipped blank or comment lines before the record and
/// does not count blank lines, so the line is found here.
fn record_line(text: &str, byte: usize) -> u64 {
    let mut start = byte.min(text.len());
    while start < text.len() {
        let end = text[start..]
            .find('\n')
            .map_or(text.len(), |i| start + i + 1);
        let l = text[start..end].trim();
        if !(l.is_empty() || l.starts_with('#')) {
            break;
        }
        start = end;
    }
    text.as_bytes()[..start]
        .iter()
        .filter(|&&b| b == b'\n')
        .count() as u64
        + 1
}
