//! Diagnosis on synthetic recordings with hidden effects of known size.

mod diagnose_support;

use diagnose_support::{Record, feric, record};
use sylva::diagnose::{DiagnoseOptions, Report, diagnose};
use sylva_codegen::Machine;

fn run(truth: &Machine, nominal: &Machine, rec: &Record) -> Report {
    let csv = record(truth, rec);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("data.csv");
    std::fs::write(&path, csv).expect("write");
    let model = sylva::InterpretedModel::from_machine(nominal.clone());
    let data = sylva::data::load_csv(&path, &model, &Default::default()).expect("loads");
    let r = diagnose(nominal, &data, &DiagnoseOptions::default());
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
    assert!(
        r.effects.is_empty(),
        "false positives: {:?}",
        r.effects
            .iter()
            .map(|e| (&e.kind, &e.coordinate))
            .collect::<Vec<_>>()
    );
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
    let c = r
        .effects
        .iter()
        .find(|e| e.kind == "coulomb" && e.coordinate.as_deref() == Some("boom"))
        .expect("coulomb");
    let p = &c.parameters["coulomb"];
    assert!(p.ci95[0] <= 3000.0 && 3000.0 <= p.ci95[1], "{p:?}");
    let v = r
        .effects
        .iter()
        .find(|e| e.kind == "viscous" && e.coordinate.as_deref() == Some("boom"))
        .expect("viscous");
    let p = &v.parameters["viscous"];
    assert!(p.ci95[0] <= 20000.0 && 20000.0 <= p.ci95[1], "{p:?}");
}

#[test]
#[ignore]
fn probe_low_noise_friction() {
    let nominal = feric();
    let mut truth = nominal.clone();
    let j = joint_mut(&mut truth, "boom");
    j.effects.coulomb = 3000.0;
    j.effects.viscous = 20000.0;
    println!("eps {}", j.effects.coulomb_smoothing);
    for qn in [2e-6, 2e-5] {
        let r = run(
            &truth,
            &nominal,
            &Record {
                q_noise: qn,
                ..Record::default()
            },
        );
        let _ = r;
    }
}

#[test]
fn payload_on_head_found_with_its_com() {
    let nominal = feric();
    let mut truth = nominal.clone();
    let j = joint_mut(&mut truth, "head");
    // 500 kg point mass 0.4 m along the head axis and 0.3 m to the side
    let (m0, c0) = (j.body.mass, j.body.com);
    let (mp, cp) = (500.0, [c0[0] + 0.4, 0.3, 0.0]);
    let mt = m0 + mp;
    let com: [f64; 3] = std::array::from_fn(|a| (m0 * c0[a] + mp * cp[a]) / mt);
    let mut inertia = j.body.inertia;
    for (body_m, body_c) in [(m0, c0), (mp, cp)] {
        let r: [f64; 3] = std::array::from_fn(|a| body_c[a] - com[a]);
        let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
        for a in 0..3 {
            for b in 0..3 {
                inertia[a][b] += body_m * (if a == b { r2 } else { 0.0 } - r[a] * r[b]);
            }
        }
    }
    j.body = sylva_codegen::Body {
        mass: mt,
        com,
        inertia,
    };
    let r = run(&truth, &nominal, &Record::default());
    let first = &r.effects[0];
    assert_eq!(
        (first.kind.as_str(), first.link.as_deref()),
        ("payload", Some("head")),
        "{first:?}"
    );
    let m = &first.parameters["mass"];
    assert!(m.ci95[0] <= mp && mp <= m.ci95[1], "{m:?}");
    for (axis, truth) in [("x", cp[0]), ("y", cp[1]), ("z", cp[2])] {
        let c = &first.parameters[&format!("com_{axis}")];
        assert!(
            c.ci95[0] <= truth && truth <= c.ci95[1],
            "com_{axis}: {c:?} vs {truth}"
        );
    }
}

#[test]
fn terrain_roll_found() {
    let nominal = feric();
    let mut truth = nominal.clone();
    truth.gravity = sylva::diagnose::regressors::tilted(&nominal, 0, 10f64.to_radians()).gravity;
    let r = run(&truth, &nominal, &Record::default());
    let first = &r.effects[0];
    assert_eq!(first.kind, "terrain_slope", "{first:?}");
    let p = &first.parameters["slope_roll_deg"];
    assert!(p.ci95[0] <= 10.0 && 10.0 <= p.ci95[1], "{p:?}");
}

#[test]
fn base_stiffness_too_high_found() {
    let nominal = feric();
    let mut truth = nominal.clone();
    // the nominal model is 30 % too stiff: the truth has stiffness / 1.3
    for j in truth.joints.iter_mut() {
        if let sylva_codegen::Role::SpringDamper { stiffness, .. } = &mut j.role {
            *stiffness /= 1.3;
        }
    }
    let r = run(&truth, &nominal, &Record::default());
    let first = &r.effects[0];
    assert_eq!(first.kind, "base_stiffness", "{first:?}");
    for c in ["bounce", "pitch", "roll"] {
        let p = &first.parameters[&format!("scale_{c}")];
        let t = 1.0 / 1.3;
        assert!(p.ci95[0] <= t && t <= p.ci95[1], "{c}: {p:?}");
    }
}

#[test]
fn swing_armature_found() {
    let nominal = feric();
    let mut truth = nominal.clone();
    joint_mut(&mut truth, "swing").effects.armature = 5000.0;
    let r = run(&truth, &nominal, &Record::default());
    let first = &r.effects[0];
    assert_eq!(
        (first.kind.as_str(), first.coordinate.as_deref()),
        ("armature", Some("swing")),
        "{first:?}"
    );
    let p = &first.parameters["armature"];
    assert!(p.ci95[0] <= 5000.0 && 5000.0 <= p.ci95[1], "{p:?}");
}

#[test]
fn two_effects_at_once_terrain_roll_and_boom_coulomb() {
    let nominal = feric();
    let mut truth = nominal.clone();
    truth.gravity = sylva::diagnose::regressors::tilted(&nominal, 0, 5f64.to_radians()).gravity;
    joint_mut(&mut truth, "boom").effects.coulomb = 3000.0;
    let r = run(&truth, &nominal, &Record::default());
    let kinds: Vec<(&str, Option<&str>)> = r
        .effects
        .iter()
        .take(2)
        .map(|e| (e.kind.as_str(), e.coordinate.as_deref()))
        .collect();
    assert!(kinds.contains(&("terrain_slope", None)), "{kinds:?}");
    assert!(kinds.contains(&("coulomb", Some("boom"))), "{kinds:?}");
    let slope = r
        .effects
        .iter()
        .find(|e| e.kind == "terrain_slope")
        .unwrap();
    let p = &slope.parameters["slope_roll_deg"];
    assert!(p.ci95[0] <= 5.0 && 5.0 <= p.ci95[1], "{p:?}");
    let c = r.effects.iter().find(|e| e.kind == "coulomb").unwrap();
    let p = &c.parameters["coulomb"];
    assert!(p.ci95[0] <= 3000.0 && 3000.0 <= p.ci95[1], "{p:?}");
    for s in &r.coordinates {
        assert!(
            s.rms_after <= 1.5 * s.noise_floor,
            "{}: {} vs floor {}",
            s.name,
            s.rms_after,
            s.noise_floor
        );
    }
}

/// Cogging: a torque ripple periodic in the stick angle (period 5°), which
/// no catalog effect (nor any TOML key) can represent.
fn stick_cogging(q: &[f64], _qd: &[f64]) -> Vec<f64> {
    let mut f = vec![0.0; q.len()];
    f[5] = 1500.0 * (2.0 * std::f64::consts::PI * q[5] / 5f64.to_radians()).sin();
    f
}

#[test]
fn effect_outside_the_catalog_is_reported_unexplained_at_its_coordinate() {
    let nominal = feric();
    let rec = Record {
        disturbance: Some(stick_cogging),
        ..Record::default()
    };
    let r = run(&nominal, &nominal, &rec);
    assert!(
        r.unexplained.iter().any(|u| u.coordinate == "stick"),
        "{:?}",
        r.unexplained
    );
    // not forced onto the nearest effect: nothing claims a real share
    for e in &r.effects {
        assert!(
            e.explained_fraction < 0.2,
            "{} at {:?} claims {:.0} %",
            e.kind,
            e.coordinate.as_ref().or(e.link.as_ref()),
            100.0 * e.explained_fraction
        );
    }
}
