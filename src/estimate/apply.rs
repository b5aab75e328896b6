//! Writing estimated values into a model TOML.
//!
//! Edits are format-preserving (`toml_edit`): comments, layout and the
//! formatting of the other values are kept; the changed key gets a comment
//! line `# [estimated] sylva estimate …` above it (replacing an earlier one
//! from the same experiment). [`write_model`] checks that the edited text
//! still parses as a machine, writes a backup `FILE.bak` (or `FILE.bak.N`)
//! and replaces the file atomically (temporary file + rename).

use std::io::Write;
use std::path::{Path, PathBuf};

use toml_edit::{Decor, DocumentMut, Item, Table, Value};

use super::EstimateError;

/// Comment marker of lines written by `sylva estimate`.
pub const MARKER: &str = "# [estimated] sylva estimate";

/// An axis of a link frame, naming a principal moment (`ixx`, `iyy`, `izz`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    /// x axis (`ixx`).
    X,
    /// y axis (`iyy`).
    Y,
    /// z axis (`izz`).
    Z,
}

impl Axis {
    /// The inertia-table key of this axis.
    pub fn key(self) -> &'static str {
        match self {
            Axis::X => "ixx",
            Axis::Y => "iyy",
            Axis::Z => "izz",
        }
    }

    /// Index 0, 1, 2.
    pub fn index(self) -> usize {
        self as usize
    }
}

impl std::str::FromStr for Axis {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "x" | "X" => Ok(Axis::X),
            "y" | "Y" => Ok(Axis::Y),
            "z" | "Z" => Ok(Axis::Z),
            other => Err(format!(
                "unknown axis `{other}`; use x, y or z (axes of the link frame)"
            )),
        }
    }
}

/// Which tyres to edit.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TyreSelection {
    /// Tyres by `name` (or `#N`, 1-based position, for unnamed tyres).
    Named(Vec<String>),
    /// Every `[[base.tyre]]`.
    All,
}

/// A tyre property to write.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TyreValue {
    /// Stiffness; written as `stiffness` (N/m) if the tyre uses that key,
    /// else as `stiffness_kg_per_mm`.
    Stiffness {
        /// N/m.
        n_per_m: f64,
        /// kg/mm (kilogram-force per millimetre).
        kg_per_mm: f64,
    },
    /// Damping; written as `damping` (N·s/m) if the tyre uses that key, else
    /// as `damping_ratio`.
    Damping {
        /// Damping ratio ζ.
        ratio: f64,
        /// Coefficient b, N·s/m.
        coefficient: f64,
    },
}

/// One value changed by an edit (for the report).
#[derive(Clone, Debug, PartialEq)]
pub struct Change {
    /// Where, e.g. `[[link]] boom: inertia.izz` or `[[base.tyre]] front_left: damping_ratio`.
    pub location: String,
    /// Previous value (as written in the file), if any.
    pub old: Option<String>,
    /// New value.
    pub new: f64,
}

fn parse_doc(src: &str, file: &str) -> Result<DocumentMut, EstimateError> {
    src.parse::<DocumentMut>().map_err(|e| {
        EstimateError::new(
            format!("`{file}` is not valid TOML: {e}"),
            "fix the model file first (`sylva check` shows the position)",
        )
    })
}

/// Replaces a number keeping its surrounding whitespace and comments.
fn set_number(v: &mut Value, x: f64) -> String {
    let old = v.to_string().trim().to_string();
    let decor = v.decor().clone();
    *v = Value::from(x);
    *v.decor_mut() = decor;
    old
}

/// Adds the comment `line` above a key (its prefix), removing an earlier
/// line starting with `replace` and keeping the indentation.
fn add_comment(decor: &mut Decor, replace: &str, line: &str) {
    let prefix = decor
        .prefix()
        .and_then(|p| p.as_str())
        .unwrap_or("")
        .to_string();
    let (head, indent) = match prefix.rfind('\n') {
        Some(i) => (&prefix[..=i], &prefix[i + 1..]),
        None => ("", prefix.as_str()),
    };
    let kept: String = head
        .split_inclusive('\n')
        .filter(|l| !l.trim_start().starts_with(replace))
        .collect();
    decor.set_prefix(format!("{kept}{indent}{line}\n{indent}"));
}

fn comment_line(note: &str, key: &str, experiment: &str) -> (String, String) {
    let replace = format!("{MARKER} {experiment}: {key}");
    let line = format!("{replace} {note}");
    (replace, line)
}

/// Sets one principal moment of a link's inertia. `note` is appended to the
/// comment line (e.g. `= 929.3 kg m^2, 95 % 900..960, from T = 2.31 s`).
pub fn edit_link_inertia(
    src: &str,
    file: &str,
    link: &str,
    axis: Axis,
    value: f64,
    note: &str,
) -> Result<(String, Change), EstimateError> {
    let mut doc = parse_doc(src, file)?;
    let links = doc
        .get_mut("link")
        .and_then(Item::as_array_of_tables_mut)
        .ok_or_else(|| {
            EstimateError::new(
                format!("`{file}` has no `[[link]]` tables"),
                "check the --model file",
            )
        })?;
    let names: Vec<String> = links
        .iter()
        .map(|t| {
            t.get("name")
                .and_then(Item::as_str)
                .unwrap_or("?")
                .to_string()
        })
        .collect();
    let Some(table) = links
        .iter_mut()
        .find(|t| t.get("name").and_then(Item::as_str) == Some(link))
    else {
        return Err(EstimateError::new(
            format!(
                "`{file}` has no link named `{link}`; links: {}",
                names.join(", ")
            ),
            "give one of these names with --link",
        ));
    };
    let key = axis.key();
    let (replace, line) = comment_line(note, key, "pendulum");
    let location = format!("[[link]] {link}: inertia.{key}");
    let missing = || {
        EstimateError::new(
            format!("link `{link}` in `{file}` has no `inertia` table"),
            "the pendulum gives one moment only: add `inertia = { ixx = …, iyy = …, izz = … }` to the link \
             (e.g. from a solid model), then apply the measured moment",
        )
    };
    let old = match table.get_mut("inertia") {
        Some(Item::Value(Value::InlineTable(it))) => {
            let old = match it.get_mut(key) {
                Some(v) => Some(set_number(v, value)),
                None => {
                    it.insert(key, Value::from(value));
                    None
                }
            };
            if let Some(mut k) = table.key_mut("inertia") {
                add_comment(k.leaf_decor_mut(), &replace, &line);
            }
            old
        }
        Some(Item::Table(t)) => {
            let old = match t.get_mut(key).and_then(Item::as_value_mut) {
                Some(v) => Some(set_number(v, value)),
                None => {
                    t.insert(key, toml_edit::value(value));
                    None
                }
            };
            if let Some(mut k) = t.key_mut(key) {
                add_comment(k.leaf_decor_mut(), &replace, &line);
            }
            old
        }
        Some(_) => {
            return Err(EstimateError::new(
                format!("link `{link}` in `{file}`: `inertia` is not a table"),
                "write the inertia as `inertia = { ixx = …, iyy = …, izz = … }`",
            ));
        }
        None => return Err(missing()),
    };
    Ok((
        doc.to_string(),
        Change {
            location,
            old,
            new: value,
        },
    ))
}

fn tyre_label(t: &Table, i: usize) -> String {
    t.get("name")
        .and_then(Item::as_str)
        .map_or_else(|| format!("#{}", i + 1), str::to_string)
}

/// Sets a stiffness or damping value of the selected `[[base.tyre]]` entries.
pub fn edit_tyres(
    src: &str,
    file: &str,
    selection: &TyreSelection,
    value: TyreValue,
    note: &str,
) -> Result<(String, Vec<Change>), EstimateError> {
    let mut doc = parse_doc(src, file)?;
    let tyres = doc
        .get_mut("base")
        .and_then(Item::as_table_mut)
        .and_then(|b| b.get_mut("tyre"))
        .and_then(Item::as_array_of_tables_mut)
        .ok_or_else(|| {
            EstimateError::new(
                format!("`{file}` has no `[[base.tyre]]` entries"),
                "tyre values can only be applied to a model that describes its base compliance by tyres",
            )
        })?;
    let labels: Vec<String> = tyres
        .iter()
        .enumerate()
        .map(|(i, t)| tyre_label(t, i))
        .collect();
    let chosen: Vec<usize> = match selection {
        TyreSelection::All => (0..labels.len()).collect(),
        TyreSelection::Named(names) => {
            let mut out = Vec::new();
            for n in names {
                let pos = labels.iter().position(|l| l == n).or_else(|| {
                    n.strip_prefix('#')
                        .and_then(|d| d.parse::<usize>().ok())
                        .filter(|&k| k >= 1 && k <= labels.len())
                        .map(|k| k - 1)
                });
                match pos {
                    Some(p) if !out.contains(&p) => out.push(p),
                    Some(_) => {}
                    None => {
                        return Err(EstimateError::new(
                            format!("`{file}` has no tyre `{n}`; tyres: {}", labels.join(", ")),
                            "give one of these names with --tyre (unnamed tyres as #1, #2, …), or use --all-tyres",
                        ));
                    }
                }
            }
            out
        }
    };
    let mut changes = Vec::new();
    for (i, t) in tyres.iter_mut().enumerate() {
        if !chosen.contains(&i) {
            continue;
        }
        let (key, x, experiment) = match value {
            TyreValue::Stiffness { n_per_m, kg_per_mm } => {
                if t.contains_key("stiffness") {
                    ("stiffness", n_per_m, "load-deflection")
                } else {
                    ("stiffness_kg_per_mm", kg_per_mm, "load-deflection")
                }
            }
            TyreValue::Damping { ratio, coefficient } => {
                if t.contains_key("damping") {
                    ("damping", coefficient, "drop-test")
                } else {
                    ("damping_ratio", ratio, "drop-test")
                }
            }
        };
        let (replace, line) = comment_line(note, key, experiment);
        let old = match t.get_mut(key).and_then(Item::as_value_mut) {
            Some(v) => Some(set_number(v, x)),
            None => {
                t.insert(key, toml_edit::value(x));
                None
            }
        };
        if let Some(mut k) = t.key_mut(key) {
            add_comment(k.leaf_decor_mut(), &replace, &line);
        }
        changes.push(Change {
            location: format!("[[base.tyre]] {}: {key}", labels[i]),
            old,
            new: x,
        });
    }
    Ok((doc.to_string(), changes))
}

/// The first free backup name: `FILE.bak`, else `FILE.bak.1`, `FILE.bak.2`, …
pub fn backup_path(path: &Path) -> PathBuf {
    let base = path.as_os_str().to_owned();
    let mut candidate = base.clone();
    candidate.push(".bak");
    let mut n = 1;
    while Path::new(&candidate).exists() {
        candidate = base.clone();
        candidate.push(format!(".bak.{n}"));
        n += 1;
    }
    PathBuf::from(candidate)
}

/// Writes `text` to `path` atomically: a temporary file in the same
/// directory, flushed to disk, then renamed over `path`.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), EstimateError> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map_or_else(|| "model".into(), |n| n.to_string_lossy().into_owned());
    let tmp = dir.join(format!(".{name}.tmp.{}", std::process::id()));
    let io = |e: std::io::Error, what: &str| {
        let _ = std::fs::remove_file(&tmp);
        EstimateError::new(
            format!("cannot {what} `{}`: {e}", path.display()),
            "check that the directory exists and is writable",
        )
    };
    let mut f = std::fs::File::create(&tmp).map_err(|e| io(e, "write next to"))?;
    f.write_all(text.as_bytes())
        .map_err(|e| io(e, "write next to"))?;
    f.sync_all().map_err(|e| io(e, "write next to"))?;
    drop(f);
    if let Ok(meta) = std::fs::metadata(path) {
        let _ = std::fs::set_permissions(&tmp, meta.permissions());
    }
    std::fs::rename(&tmp, path).map_err(|e| io(e, "replace"))
}

/// Replaces the model file `path` by `new_text` after checking that it still
/// parses as a machine, keeping a backup of the original. Returns the backup
/// path. On any error the original is untouched.
pub fn write_model(path: &Path, new_text: &str) -> Result<PathBuf, EstimateError> {
    let file = path.display().to_string();
    if let Err(e) = sylva_codegen::parse_machine(new_text, &file) {
        return Err(EstimateError::new(
            format!("the edited model would not load, so `{file}` was left untouched:\n{e}"),
            "the estimated value conflicts with the rest of the model (for a moment of inertia: each moment must \
             not exceed the sum of the other two); check the measurement, or edit the model by hand",
        ));
    }
    let original = std::fs::read(path).map_err(|e| {
        EstimateError::new(
            format!("cannot read `{file}`: {e}"),
            "check the --model path",
        )
    })?;
    let backup = backup_path(path);
    let original = String::from_utf8(original).map_err(|_| {
        EstimateError::new(
            format!("`{file}` is not UTF-8 text"),
            "save the model as UTF-8",
        )
    })?;
    write_atomic(&backup, &original)?;
    write_atomic(path, new_text)?;
    Ok(backup)
}
