//! Diagnosis on synthetic recordings with hidden effects of known size.

mod diagnose_support;

use diagnose_support::{Record, feric, record};
use sylva::diagnose::{DiagnoseOptions, Report, diagnose, noise_floor};
use sylva_codegen::{Dynamics, Machine};

fn run(truth: &Machine, nominal: &Machine, rec: &Record) -> Report {
    let csv = record(truth, rec);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("data.csv");
    std::fs::write(&path, csv).expect("write");
    let model = sylva::InterpretedModel::from_machine(nominal.clone());
    let data = sylva::data::load_csv(&path, &model, &Default::default()).expect("loads");
    let d = Dynamics::new(nominal.clone());
    let noise = noise_floor(&d, &data);
    let r = diagnose(nominal, &data, &noise, &DiagnoseOptions::default());
    sylva::diagnose::print_table(&r);
    r
}

fn joint_mut<'a>(m: &'a mut Machine, name: &str) -> &'a mut sylva_codegen::Joint {
    m.joints.iter_mut().find(|j| j.name == name).expect("joint")
}

#[test]
fn nominal_data_yields_no_effect() {
    let m = feric();
    let r = run(&m, &m, &Record::default());
    assert!(r.effects.is_empty(), "false positives: {:?}", r.effects.iter().map(|e| (&e.kind, &e.coordinate)).collect::<Vec<_>>());
}

#[test]
fn boom_coulomb_and_viscous_friction_found() {
    let nominal = feric();
    let mut truth = nominal.clone();
    let j = joint_mut(&mut truth, "boom");
    j.effects.coulomb = 3000.0;
    j.effects.viscous = 20000.0;
    let r = run(&truth, &nominal, &Record::default());
    let first = &r.effects[0];
    assert_eq!(first.coordinate.as_deref(), Some("boom"), "{:?}", first);
    let c = r.effects.iter().find(|e| e.kind == "coulomb" && e.coordinate.as_deref() == Some("boom")).expect("coulomb");
    let p = &c.parameters["coulomb"];
    assert!(p.ci95[0] <= 3000.0 && 3000.0 <= p.ci95[1], "{p:?}");
    let v = r.effects.iter().find(|e| e.kind == "viscous" && e.coordinate.as_deref() == Some("boom")).expect("viscous");
    let p = &v.parameters["viscous"];
    assert!(p.ci95[0] <= 20000.0 && 20000.0 <= p.ci95[1], "{p:?}");
}
