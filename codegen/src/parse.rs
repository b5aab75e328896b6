//! TOML machine description → resolved [`Machine`].
//!
//! Parsing happens in two passes over the same text:
//!
//! 1. `toml` + serde deserialize the document into plain "raw" structs
//!    (`#[serde(deny_unknown_fields)]`), which catches syntax errors, unknown
//!    keys, missing keys and wrong types — each with the byte span reported by
//!    the deserializer.
//! 2. The raw structs are resolved into a [`Machine`] (units converted,
//!    frames built, tyres summed, payloads merged, variants resolved). Every
//!    semantic check that fails is reported at the position of the offending
//!    key, found by looking up its key path in a span-preserving
//!    `toml_edit::Document` of the same text.
//!
//! The format itself is documented in `docs/model-format.md`.

mod locate;
mod math;
mod raw;
mod resolve;

use std::path::Path;

use crate::machine::Machine;

/// An error in a machine description, with the position it refers to.
///
/// Displayed as `{file}:{line}:{col}: {message}` followed by a second line
/// `  help: {help}`. `line` and `col` are 1-based (`col` counts characters).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{file}:{line}:{col}: {message}\n  help: {help}")]
pub struct ModelError {
    /// File name as given to [`parse_machine`] / [`load_machine`].
    pub file: String,
    /// 1-based line of the offending key or value.
    pub line: usize,
    /// 1-based column (in characters) of the offending key or value.
    pub col: usize,
    /// What is wrong.
    pub message: String,
    /// How to fix it.
    pub help: String,
}

/// Parses a machine description from TOML text.
///
/// `file` is only used to label errors. Never panics: every problem in `src`
/// is returned as a [`ModelError`] naming its position.
pub fn parse_machine(src: &str, file: &str) -> Result<Machine, ModelError> {
    let ctx = locate::Ctx::new(src, file);
    let raw: raw::RawFile = match toml::from_str(src) {
        Ok(raw) => raw,
        Err(e) => return Err(ctx.toml_error(&e)),
    };
    resolve::resolve(&ctx, &raw)
}

/// Reads and parses a machine description file.
///
/// I/O failures (missing file, not UTF-8, ...) are reported as a
/// [`ModelError`] at line 1, column 1 of that file.
pub fn load_machine(path: &Path) -> Result<Machine, ModelError> {
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(src) => parse_machine(&src, &file),
        Err(e) => {
            let help = match e.kind() {
                std::io::ErrorKind::NotFound => {
                    "check the path; relative paths are resolved from the current directory"
                }
                std::io::ErrorKind::InvalidData => "save the file as UTF-8 text",
                std::io::ErrorKind::PermissionDenied => "check the file permissions",
                _ => "make sure the file exists and is a readable UTF-8 text file",
            };
            Err(ModelError {
                file,
                line: 1,
                col: 1,
                message: format!("cannot read machine description: {e}"),
                help: help.to_string(),
            })
        }
    }
}
