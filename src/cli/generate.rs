//! `sylva generate`: the Rust module the build script writes for a model.

use super::common::{CliResult, select_variant, write_output};
use std::path::PathBuf;

/// Generates the Rust module for a machine TOML, byte for byte what
/// `build.rs` / `sylva_codegen::Builder` writes for it.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "The @generated header names the TOML path as given: run it from the crate \
    root with a relative path to reproduce the build's file exactly.\n\nExamples:\n  \
    sylva generate model/feric.toml -o feric8.rs\n  \
    sylva generate model/feric.toml --variant feric3 -o -"
)]
pub struct Args {
    /// Machine TOML file.
    model: PathBuf,
    /// Output file (`-` for standard output). Written atomically.
    #[arg(short, long, value_name = "FILE")]
    output: PathBuf,
    /// Generate this variant of the file instead of the full model.
    #[arg(long)]
    variant: Option<String>,
}

/// Runs the command.
pub fn run(args: Args) -> CliResult {
    let machine = sylva_codegen::load_machine(&args.model)?;
    let machine = select_variant(machine, args.variant.as_deref(), &args.model)?;
    let config = sylva_codegen::Config {
        source: args.model.display().to_string().replace('\\', "/"),
        runtime_crate: "sylva".into(),
    };
    let generated = sylva_codegen::generate(&machine, &config)?;
    write_output(&args.output, &generated.code)
}
