fn main() {
    let path = std::env::args().nth(1).expect("path");
    let m = sylva_codegen::load_machine(std::path::Path::new(&path)).unwrap_or_else(|e| panic!("{e}"));
    let g = sylva_codegen::generate(&m, &sylva_codegen::Config::default()).unwrap();
    print!("{}", g.code);
}
