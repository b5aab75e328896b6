//! End to end: record data from a "truth" TOML with a hidden effect
//! (`sylva simulate`), diagnose it against the nominal TOML, `--apply`, and
//! check that `sylva validate` then shows the residual fallen to the noise
//! floor. Runs the real binary, as a user would.

use std::path::Path;
use std::process::Command;

fn sylva(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sylva"))
        .args(args)
        .output()
        .expect("runs");
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(!text.contains("panicked"), "{text}");
    (out.status.success(), text)
}

fn validation_ratio(dir: &Path, coordinate: &str) -> f64 {
    let v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("validation.json")).expect("validation.json"),
    )
    .expect("json");
    let c = v["coordinates"]
        .as_array()
        .expect("coordinates")
        .iter()
        .find(|c| c["name"] == coordinate)
        .expect("coordinate");
    c["rms"].as_f64().expect("rms") / c["noise_floor"].as_f64().expect("floor")
}

#[test]
fn record_diagnose_apply_regenerate_validate_error_falls() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let feric = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml"))
        .expect("feric");
    // the truth has Coulomb and viscous friction on the boom; the nominal none
    let i = feric.find("name = \"boom\"").expect("boom link");
    let j = i + feric[i..].find('\n').expect("line end");
    let truth = format!(
        "{}\ncoulomb = 3000.0\nviscous = 20000.0{}",
        &feric[..j],
        &feric[j..]
    );
    std::fs::write(d.join("truth.toml"), truth).expect("write");
    std::fs::write(d.join("nominal.toml"), &feric).expect("write");
    let s = |p: &str| d.join(p).display().to_string();
    // an identification trajectory for the nominal model, recorded from the truth with noise
    let (ok, text) = sylva(&[
        "excite",
        &s("nominal.toml"),
        "--out",
        &s("excite.toml"),
        "--duration",
        "20",
        "--evaluations",
        "40",
    ]);
    assert!(ok, "{text}");
    let (ok, text) = sylva(&[
        "record",
        &s("truth.toml"),
        &s("excite.toml"),
        "--out",
        &s("data.csv"),
        "--noise",
        "q=2e-5,tau=0.2%",
        // (a 95 % interval misses about one noise seed in twenty by design)
        "--seed",
        "1",
    ]);
    assert!(ok, "{text}");
    let data = s("data.csv");
    // the generated code of the nominal model, before
    let (ok, text) = sylva(&["generate", &s("nominal.toml"), "-o", &s("before.rs")]);
    assert!(ok, "{text}");
    // before: the boom residual is far above its noise floor
    let (ok, text) = sylva(&[
        "validate",
        &s("nominal.toml"),
        &data,
        "--out",
        &s("v0"),
        "--no-history",
        "--sim-window",
        "0",
    ]);
    assert!(ok, "{text}");
    let before = validation_ratio(&d.join("v0"), "boom");
    assert!(before > 10.0, "before: {before}");
    // diagnose names the effects and writes them
    let (ok, text) = sylva(&[
        "diagnose",
        &s("nominal.toml"),
        &data,
        "--out",
        &s("diag"),
        "--apply",
    ]);
    assert!(ok, "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("diag/report.json")).expect("report"))
            .expect("json");
    let effects = report["effects"].as_array().expect("effects");
    assert_eq!(effects[0]["coordinate"], "boom", "{report}");
    for (kind, truth) in [("coulomb", 3000.0), ("viscous", 20000.0)] {
        let e = effects
            .iter()
            .find(|e| e["kind"] == kind && e["coordinate"] == "boom")
            .unwrap_or_else(|| panic!("{kind} not found: {report}"));
        let ci = &e["parameters"][kind]["ci95"];
        assert!(
            ci[0].as_f64().unwrap() <= truth && truth <= ci[1].as_f64().unwrap(),
            "{kind}: {ci}"
        );
    }
    assert!(d.join("nominal.toml.bak").exists(), "backup kept");
    let edited = std::fs::read_to_string(d.join("nominal.toml")).expect("edited");
    assert!(edited.contains("# [paper] Table I."), "comments kept");
    // regenerate: the generated code changes with the edited TOML
    let (ok, text) = sylva(&["generate", &s("nominal.toml"), "-o", &s("after.rs")]);
    assert!(ok, "{text}");
    let (b, a) = (
        std::fs::read_to_string(d.join("before.rs")).expect("before.rs"),
        std::fs::read_to_string(d.join("after.rs")).expect("after.rs"),
    );
    assert_ne!(a, b, "regenerated code must differ");
    // after: the edited model explains the data to its noise floor
    let (ok, text) = sylva(&[
        "validate",
        &s("nominal.toml"),
        &data,
        "--out",
        &s("v1"),
        "--no-history",
        "--sim-window",
        "0",
    ]);
    assert!(ok, "{text}");
    for c in [
        "swing", "boom", "stick", "bounce", "pitch", "roll", "pin", "head",
    ] {
        let after = validation_ratio(&d.join("v1"), c);
        assert!(after <= 1.5, "{c} after: {after} (boom before {before})");
    }
}
