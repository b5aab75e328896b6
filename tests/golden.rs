//! Golden files of generated code: the whole text the generator writes for
//! a few models (FERIC's 3-DOF variant, spring_arm with every joint effect,
//! the pendulum), pinned in `tests/golden/`. A generator change that alters
//! them fails here with the first line that differs; after reading the diff,
//! rewrite them with `SYLVA_BLESS=1 cargo test --test golden`. A normal run
//! never writes them.

#[macro_use]
mod common;

use common::repo;
use sylva_codegen::{Config, generate, load_machine};

/// (TOML, variant, golden file).
const CASES: &[(&str, Option<&str>, &str)] = &[
    ("model/feric.toml", Some("feric3"), "feric3.rs"),
    ("tests/models/spring_arm.toml", None, "spring_arm.rs"),
    ("tests/models/pendulum.toml", None, "pendulum.rs"),
];

#[test]
fn generated_code_matches_the_golden_files() {
    let bless = std::env::var_os("SYLVA_BLESS").is_some();
    let mut stale = Vec::new();
    for &(toml, variant, file) in CASES {
        let machine = load_machine(&repo(toml)).expect("model parses");
        let machine = match variant {
            Some(v) => machine.variant(v).expect("variant"),
            None => machine,
        };
        let config = Config {
            source: toml.into(),
            ..Config::default()
        };
        let code = generate(&machine, &config).expect("generates").code;
        let path = repo("tests/golden").join(file);
        if bless {
            // atomic: a temporary file next to it, then a rename
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            let tmp = path.with_extension("rs.tmp");
            std::fs::write(&tmp, &code).unwrap();
            std::fs::rename(&tmp, &path).unwrap();
            continue;
        }
        let golden = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            panic!(
                "{}: {e}; write it with SYLVA_BLESS=1 cargo test --test golden",
                path.display()
            )
        });
        if golden != code {
            let line = golden
                .lines()
                .zip(code.lines())
                .position(|(a, b)| a != b)
                .unwrap_or_else(|| golden.lines().count().min(code.lines().count()));
            stale.push(format!(
                "{file}: differs from line {}:\n  golden: {}\n  now:    {}",
                line + 1,
                golden.lines().nth(line).unwrap_or("<end>"),
                code.lines().nth(line).unwrap_or("<end>")
            ));
        }
    }
    assert!(
        stale.is_empty(),
        "generated code changed (rewrite with SYLVA_BLESS=1 cargo test --test golden \
         after reading the diff):\n{}",
        stale.join("\n")
    );
}
