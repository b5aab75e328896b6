//! Generates the dynamics of `machine.toml` into `$OUT_DIR/sylva_models.rs`.
fn main() {
    if let Err(e) = sylva_codegen::Builder::new()
        .model("machine.toml")
        .generate()
    {
        // ModelError displays as `file:line:col: message` plus a `help:` line.
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
