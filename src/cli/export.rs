//! `sylva export <format>`: the machine in other tools' formats.

use super::common::{CliResult, load_machine, write_output};
use std::path::PathBuf;

/// Export formats (one subcommand each).
#[derive(Debug, clap::Subcommand)]
pub enum Format {
    /// URDF for ROS, Pinocchio, KDL, MuJoCo… (rigid bodies and joints; what
    /// URDF cannot hold is listed in a comment at the top).
    Urdf(UrdfArgs),
}

/// Arguments of `sylva export urdf`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Root link `world`; joint X moves link X_link; locked coordinates are fixed \
    joints. Inertia entries are tensor entries (ixy = -∫xy dm, the negative of the TOML ixy). \
    See docs/cli.md.\n\nExamples:\n  sylva export urdf feric8 -o feric8.urdf\n  \
    sylva export urdf model/feric.toml --variant feric5 -o -"
)]
pub struct UrdfArgs {
    /// Built-in model name or path of a machine TOML.
    model: String,
    /// Output file (`-` for standard output). Written atomically.
    #[arg(short, long, value_name = "FILE")]
    output: PathBuf,
    /// Variant of the TOML file to export.
    #[arg(long)]
    variant: Option<String>,
}

/// Runs the command.
pub fn run(format: Format) -> CliResult {
    match format {
        Format::Urdf(a) => {
            let (machine, source) = load_machine(&a.model, a.variant.as_deref())?;
            write_output(&a.output, &crate::urdf::to_urdf(&machine, &source))
        }
    }
}
