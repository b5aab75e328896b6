//! The build-script front end, in the style of prost-build.
//!
//! ```no_run
//! // build.rs of a user crate
//! if let Err(e) = sylva_codegen::Builder::new().model("machine.toml").generate() {
//!     eprintln!("{e}");
//!     std::process::exit(1);
//! }
//! ```
//! and in the crate: `include!(concat!(env!("OUT_DIR"), "/sylva_models.rs"));`,
//! which defines one module per model and variant (`pub mod feric8 { … }`).

use crate::generate::{Config, GenerateError, Generated, generate, type_name};
use crate::machine::Machine;
use crate::parse::{ModelError, load_machine};
use std::path::{Path, PathBuf};

/// Why a build failed.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// The TOML is invalid (file:line:col and what to fix).
    #[error("{0}")]
    Model(#[from] ModelError),
    /// Generation failed (internal error).
    #[error("{0}")]
    Generate(#[from] GenerateError),
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// File or folder.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// No output folder: not run from a build script and none given.
    #[error("no output folder: set OUT_DIR (run from build.rs) or call Builder::out_dir")]
    NoOutDir,
    /// Two models or variants share a name.
    #[error("model name `{name}` is defined twice (in {first} and {second}); rename one")]
    DuplicateName {
        /// The name.
        name: String,
        /// First file.
        first: String,
        /// Second file.
        second: String,
    },
}

/// Generates Rust modules for machine TOML files.
#[derive(Clone, Debug, Default)]
pub struct Builder {
    models: Vec<PathBuf>,
    out_dir: Option<PathBuf>,
    runtime_crate: Option<String>,
    no_rerun: bool,
    index: Option<String>,
}

/// One file written (or left alone because it was already up to date).
#[derive(Clone, Debug)]
pub struct Written {
    /// Model name.
    pub name: String,
    /// Output path.
    pub path: PathBuf,
    /// Whether the content changed.
    pub changed: bool,
    /// The generation result.
    pub generated: Generated,
}

impl Builder {
    /// A builder with no models.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a machine TOML file; the model and all its variants are generated.
    pub fn model(&mut self, path: impl AsRef<Path>) -> &mut Self {
        self.models.push(path.as_ref().to_path_buf());
        self
    }

    /// Adds every `*.toml` file in a folder (sorted by name).
    pub fn models_in(&mut self, dir: impl AsRef<Path>) -> Result<&mut Self, BuildError> {
        let dir = dir.as_ref();
        let rd = std::fs::read_dir(dir).map_err(|source| BuildError::Io {
            path: dir.display().to_string(),
            source,
        })?;
        let mut files: Vec<PathBuf> = rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        self.models.extend(files);
        if !self.no_rerun && std::env::var_os("OUT_DIR").is_some() {
            println!("cargo:rerun-if-changed={}", dir.display());
        }
        Ok(self)
    }

    /// Output folder (default: `$OUT_DIR`).
    pub fn out_dir(&mut self, dir: impl AsRef<Path>) -> &mut Self {
        self.out_dir = Some(dir.as_ref().to_path_buf());
        self
    }

    /// Path of the runtime crate used in generated code (default `sylva`).
    pub fn runtime_crate(&mut self, path: &str) -> &mut Self {
        self.runtime_crate = Some(path.to_string());
        self
    }

    /// File name of the index that defines one module per model
    /// (default `sylva_models.rs`). Use another name to generate a second
    /// set of models in the same build script, e.g. models only tests use.
    pub fn index_name(&mut self, name: &str) -> &mut Self {
        self.index = Some(name.to_string());
        self
    }

    /// Do not print `cargo:rerun-if-changed` lines.
    pub fn no_rerun_if_changed(&mut self) -> &mut Self {
        self.no_rerun = true;
        self
    }

    /// Every machine to generate: each file's full model, then its variants,
    /// with the source label used in headers.
    pub fn machines(&self) -> Result<Vec<(Machine, String)>, BuildError> {
        let mut out: Vec<(Machine, String)> = Vec::new();
        for path in &self.models {
            let m = load_machine(path)?;
            let label = source_label(path);
            out.push((m.clone(), label.clone()));
            for v in &m.variants {
                if let Some(vm) = m.variant(&v.name) {
                    out.push((vm, label.clone()));
                }
            }
        }
        for (i, (a, fa)) in out.iter().enumerate() {
            if let Some((_, fb)) = out[..i].iter().find(|(b, _)| b.name == a.name) {
                return Err(BuildError::DuplicateName {
                    name: a.name.clone(),
                    first: fb.clone(),
                    second: fa.clone(),
                });
            }
        }
        Ok(out)
    }

    /// Generates every model, writes files whose content changed, and the
    /// index `sylva_models.rs`. Returns what was written.
    pub fn generate(&self) -> Result<Vec<Written>, BuildError> {
        let from_env = self.out_dir.is_none();
        let out_dir = match &self.out_dir {
            Some(d) => d.clone(),
            None => std::env::var_os("OUT_DIR")
                .map(PathBuf::from)
                .ok_or(BuildError::NoOutDir)?,
        };
        if !self.no_rerun && std::env::var_os("OUT_DIR").is_some() {
            for p in &self.models {
                println!("cargo:rerun-if-changed={}", p.display());
            }
        }
        let rt = self.runtime_crate.clone().unwrap_or_else(|| "sylva".into());
        let mut written = Vec::new();
        let mut index = String::from(
            "// @generated by sylva-codegen: index of generated models. Do not edit.\n\n",
        );
        let mut all = Vec::new();
        for (m, label) in self.machines()? {
            let cfg = Config {
                source: label,
                runtime_crate: rt.clone(),
            };
            let g = generate(&m, &cfg)?;
            let file = format!("{}.rs", m.name);
            let path = out_dir.join(&file);
            let changed = write_if_changed(&path, &g.code)?;
            let inc = if from_env {
                format!("include!(concat!(env!(\"OUT_DIR\"), \"/{file}\"));")
            } else {
                format!("include!({:?});", path.display().to_string())
            };
            index += &format!(
                "#[doc = {:?}]\npub mod {} {{\n    {inc}\n}}\n",
                format!(
                    " {} ({} DOF), generated from `{}`.",
                    m.description,
                    m.dof(),
                    cfg.source
                ),
                m.name
            );
            all.push(format!("&{}::{}", m.name, type_name(&m.name)));
            written.push(Written {
                name: m.name.clone(),
                path,
                changed,
                generated: g,
            });
        }
        index += &format!(
            "\n/// Every generated model, for look-up by name.\npub static ALL: &[&(dyn {rt}::Model + Sync)] = &[{}];\n",
            all.join(", ")
        );
        let index_name = self.index.as_deref().unwrap_or("sylva_models.rs");
        write_if_changed(&out_dir.join(index_name), &index)?;
        Ok(written)
    }
}

fn source_label(path: &Path) -> String {
    // relative to the crate being built, so headers do not depend on where it lives
    if let Some(root) = std::env::var_os("CARGO_MANIFEST_DIR")
        && let Ok(rel) = path.strip_prefix(Path::new(&root))
    {
        return rel.display().to_string().replace('\\', "/");
    }
    path.display().to_string().replace('\\', "/")
}

/// Writes `content` to `path` atomically (temp file + rename) unless the file
/// already holds exactly that content. Returns whether it wrote.
pub fn write_if_changed(path: &Path, content: &str) -> Result<bool, BuildError> {
    if std::fs::read_to_string(path).is_ok_and(|old| old == content) {
        return Ok(false);
    }
    let io = |source| BuildError::Io {
        path: path.display().to_string(),
        source,
    };
    if let Some(dir) = path.parent()
        && !dir.as_os_str().is_empty()
    {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let tmp = path.with_extension("rs.tmp");
    std::fs::write(&tmp, content).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)?;
    Ok(true)
}
