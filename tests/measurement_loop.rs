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
fn record_diagnose_apply_validate_error_falls() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let feric = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml"))
        .expect("feric");
    // the truth has strong viscous friction on the boom; the nominal has none
    let i = feric.find("name = \"boom\"").expect("boom link");
    let j = i + feric[i..].find('\n').expect("line end");
    let truth = format!("{}\nviscous = 300000.0{}", &feric[..j], &feric[j..]);
    std::fs::write(d.join("truth.toml"), truth).expect("write");
    std::fs::write(d.join("nominal.toml"), &feric).expect("write");
    let s = |p: &str| d.join(p).display().to_string();
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/paper-table2.toml");
    let (ok, text) = sylva(&["simulate", &s("truth.toml"), scenario, "--out", &s("sim")]);
    assert!(ok, "{text}");
    let data = s("sim/trajectory.csv");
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
    // diagnose names the effect and writes it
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
    let first = &report["effects"][0];
    assert_eq!(first["kind"], "viscous", "{report}");
    assert_eq!(first["coordinate"], "boom", "{report}");
    let ci = &first["parameters"]["viscous"]["ci95"];
    assert!(
        ci[0].as_f64().unwrap() <= 300000.0 && 300000.0 <= ci[1].as_f64().unwrap(),
        "{ci}"
    );
    assert!(d.join("nominal.toml.bak").exists(), "backup kept");
    let edited = std::fs::read_to_string(d.join("nominal.toml")).expect("edited");
    assert!(edited.contains("# [paper] Table I."), "comments kept");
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
    let after = validation_ratio(&d.join("v1"), "boom");
    assert!(after <= 1.5, "after: {after} (before {before})");
}
