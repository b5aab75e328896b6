//! Generates the built-in models (every `model/*.toml` and its variants).
fn main() {
    let mut builder = sylva_codegen::Builder::new();
    let result = builder.models_in("model").and_then(|b| b.generate());
    if let Err(e) = result {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
