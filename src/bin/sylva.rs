//! The `sylva` command-line tool; see `docs/cli.md`.
fn main() -> std::process::ExitCode {
    sylva::cli::main()
}
