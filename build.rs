//! Generates the built-in models (every `model/*.toml` and its variants) and,
//! into a separate index used only by the tests, the small analytic models
//! under `tests/models/`.
fn main() {
    let builtin = sylva_codegen::Builder::new()
        .models_in("model")
        .and_then(|b| b.generate());
    let tests = sylva_codegen::Builder::new()
        .index_name("sylva_test_models.rs")
        .models_in("tests/models")
        .and_then(|b| b.generate());
    for result in [builtin.map(drop), tests.map(drop)] {
        if let Err(e) = result {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
