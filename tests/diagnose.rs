//! Diagnosis on synthetic recordings with hidden effects of known size.

mod diagnose_support;

use diagnose_support::{Record, feric, record};
use sylva::diagnose::{DiagnoseOptions, Report, diagnose};
use sylva_codegen::Machine;

fn run(truth: &Machine, nominal: &Machine, rec: &Record) -> Report {
    diagnose_csv(nominal, &record(truth, rec), &Default::default())
}

/// Loads a recording for `nominal` and diagnoses it (the table printed).
fn diagnose_file(
    nominal: &Machine,
    path: &std::path::Path,
    load: &sylva::data::LoadOptions,
    opts: &DiagnoseOptions,
) -> Report {
    let model = sylva::InterpretedModel::from_machine(nominal.clone());
    let data = sylva::data::load_csv(path, &model, load).expect("loads");
    let r = diagnose(nominal, &data, opts);
    sylva::diagnose::print_table(&r);
    r
}

/// [`diagnose_file`] of a recording in tests/data/independent against the
/// nominal FERIC, with default options.
fn diagnose_independent(file: &str) -> Report {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/independent")
        .join(file);
    diagnose_file(&feric(), &path, &Default::default(), &Default::default())
}

/// [`diagnose_file`] of a recording in tests/data/independent against the
/// nominal feric5, loaded with `load`.
fn diagnose_feric5(file: &str, load: &sylva::data::LoadOptions) -> Report {
    let nominal = feric().variant("feric5").expect("feric5");
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/independent")
        .join(file);
    diagnose_file(&nominal, &path, load, &Default::default())
}

/// [`diagnose_file`] of CSV text, with default diagnosis options.
fn diagnose_csv(nominal: &Machine, csv: &str, load: &sylva::data::LoadOptions) -> Report {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("data.csv");
    std::fs::write(&path, csv).expect("write");
    diagnose_file(nominal, &path, load, &DiagnoseOptions::default())
}

/// The nominal machine with boom friction: Coulomb 3000 N·m (smoothing
/// `eps`, or the model's) and viscous 20 000 N·m·s/rad.
fn with_boom_friction(nominal: &Machine, eps: Option<f64>) -> Machine {
    let mut truth = nominal.clone();
    let j = joint_mut(&mut truth, "boom");
    j.effects.coulomb = 3000.0;
    j.effects.viscous = 20000.0;
    if let Some(e) = eps {
        j.effects.coulomb_smoothing = e;
    }
    truth
}

/// The effect `kind` at coordinate (or link) `coord`, whose `param`
/// interval must hold `truth`.
fn effect_covering<'a>(
    r: &'a Report,
    kind: &str,
    coord: &str,
    param: &str,
    truth: f64,
) -> &'a sylva::diagnose::Effect {
    let e = r
        .effects
        .iter()
        .find(|e| e.kind == kind && [&e.coordinate, &e.link].contains(&&Some(coord.into())))
        .unwrap_or_else(|| panic!("no {kind} at {coord}: {:?}", r.effects));
    let p = &e.parameters[param];
    assert!(
        p.ci95[0] <= truth && truth <= p.ci95[1],
        "{kind} {param}: {p:?} vs {truth}"
    );
    e
}

/// Every coordinate within 1.5× its noise floor after the effects.
fn assert_at_floor(r: &Report) {
    for c in &r.coordinates {
        assert!(c.rms_after <= 1.5 * c.noise_floor, "{c:?}");
    }
}

/// The first effect is `kind` at link `link`, its `param`'s 95 % interval
/// holds `truth`.
fn assert_first(r: &Report, kind: &str, link: &str, param: &str, truth: f64) {
    let first = &r.effects[0];
    assert_eq!(
        (first.kind.as_str(), first.link.as_deref()),
        (kind, Some(link)),
        "{first:?}"
    );
    let p = &first.parameters[param];
    assert!(p.ci95[0] <= truth && truth <= p.ci95[1], "{param} {p:?}");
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
    let truth = with_boom_friction(&nominal, None);
    let r = run(&truth, &nominal, &Record::default());
    let first = &r.effects[0];
    assert_eq!(first.coordinate.as_deref(), Some("boom"), "{:?}", first);
    effect_covering(&r, "coulomb", "boom", "coulomb", 3000.0);
    effect_covering(&r, "viscous", "boom", "viscous", 20000.0);
}

#[test]
#[ignore]
fn probe_low_noise_friction() {
    let nominal = feric();
    let truth = with_boom_friction(&nominal, None);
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

/// The nominal machine with a 500 kg point mass on the head, 0.4 m along
/// its axis and 0.3 m to the side: (truth, mass, COM in the head frame).
/// Merges a rigid body (mass `mp` at `cp`, inertia `own` about its COM,
/// link frame) into a link's body.
fn add_body(j: &mut sylva_codegen::Joint, mp: f64, cp: [f64; 3], own: sylva_codegen::Mat3) {
    let (m0, c0) = (j.body.mass, j.body.com);
    let mt = m0 + mp;
    let com: [f64; 3] = std::array::from_fn(|a| (m0 * c0[a] + mp * cp[a]) / mt);
    let mut inertia = j.body.inertia;
    for a in 0..3 {
        for b in 0..3 {
            inertia[a][b] += own[a][b];
        }
    }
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
}

fn with_head_payload(nominal: &Machine) -> (Machine, f64, [f64; 3]) {
    let mut truth = nominal.clone();
    let j = joint_mut(&mut truth, "head");
    let (mp, cp) = (500.0, [j.body.com[0] + 0.4, 0.3, 0.0]);
    add_body(j, mp, cp, [[0.0; 3]; 3]);
    (truth, mp, cp)
}

fn assert_head_payload(first: &sylva::diagnose::Effect, mp: f64, cp: [f64; 3]) {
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
fn log_bundle_on_head_found_with_its_own_inertia() {
    // a 600 kg bundle of logs 4 m long, held across the head: a rigid body
    // with a large inertia of its own (m L²/12 = 800 kg·m² about its COM),
    // not a point
    let nominal = feric();
    let mut truth = nominal.clone();
    let (mp, cp) = (600.0, [0.0, 0.0, -0.6]);
    let il = mp * 16.0 / 12.0;
    let own = [[30.0, 0.0, 0.0], [0.0, il, 0.0], [0.0, 0.0, il]];
    add_body(joint_mut(&mut truth, "head"), mp, cp, own);
    let r = run(&truth, &nominal, &Record::default());
    let first = &r.effects[0];
    // an added body, or the head's own body with the bundle (when only the
    // two together make a physical inertia): the mass either way
    let m0 = joint_mut(&mut nominal.clone(), "head").body.mass;
    let added = match (first.kind.as_str(), first.link.as_deref()) {
        ("payload", Some("head")) => 0.0,
        ("link_mass", Some("head")) => m0,
        other => panic!("{other:?}: {first:?}"),
    };
    let m = &first.parameters["mass"];
    assert!(
        m.ci95[0] <= added + mp && added + mp <= m.ci95[1],
        "{m:?} vs {}",
        added + mp
    );
    // a body, not a point: its COM and its own inertia (the two large
    // moments within 5 %), and nothing left above the noise floor
    if added == 0.0 {
        for (axis, truth) in [("x", cp[0]), ("y", cp[1]), ("z", cp[2])] {
            let c = &first.parameters[&format!("com_{axis}")];
            assert!(
                (c.value - truth).abs() < 0.02,
                "com_{axis}: {c:?} vs {truth}"
            );
        }
        for key in ["iyy", "izz"] {
            let p = &first.parameters[key];
            assert!((p.value / il - 1.0).abs() < 0.05, "{key}: {p:?} vs {il}");
        }
    }
    assert!(first.toml.contains("inertia = {"), "{}", first.toml);
    assert_at_floor(&r);
}

#[test]
fn payload_on_head_found_with_its_com() {
    let nominal = feric();
    let (truth, mp, cp) = with_head_payload(&nominal);
    let r = run(&truth, &nominal, &Record::default());
    assert_head_payload(&r.effects[0], mp, cp);
}

/// Regression (data from another engine): a payload added to a machine
/// whose tyre preload stays that of the nominal machine makes the base
/// sag; the model's payload keeps home an equilibrium, so the constant
/// part of the base residual was left over and dragged the payload fit to
/// 331 kg and four spurious effects. The truth here holds the nominal
/// preload (a base offset cancels the preload's change); the diagnosis must
/// find the payload and that offset.
#[test]
fn payload_with_the_nominal_preload_found_with_a_base_offset() {
    let nominal = feric();
    let (mut truth, mp, cp) = with_head_payload(&nominal);
    let expected = hold_nominal_preload(&mut truth, &nominal);
    let r = run(&truth, &nominal, &Record::default());
    let payload = r
        .effects
        .iter()
        .find(|e| e.kind == "payload")
        .expect("payload found");
    assert_head_payload(payload, mp, cp);
    assert_base_offset_and_nothing_else(&r, &expected);
}

/// The same for a 10° terrain roll: the machine leans on its tyres.
#[test]
fn terrain_roll_with_the_nominal_preload_found_with_a_base_offset() {
    let nominal = feric();
    let mut truth = nominal.clone();
    truth.gravity = sylva::diagnose::regressors::tilted(&nominal, 0, 10f64.to_radians()).gravity;
    let expected = hold_nominal_preload(&mut truth, &nominal);
    let r = run(&truth, &nominal, &Record::default());
    let slope = r
        .effects
        .iter()
        .find(|e| e.kind == "terrain_slope")
        .expect("slope found");
    let p = &slope.parameters["slope_roll_deg"];
    assert!(p.ci95[0] <= 10.0 && 10.0 <= p.ci95[1], "{p:?}");
    assert_base_offset_and_nothing_else(&r, &expected);
}

/// Gives `truth` the nominal machine's preload on every spring–damper
/// coordinate (the tyres do not know about the change), as a base offset
/// cancelling the change of its own equilibrium preload; returns the
/// offsets (coordinate, N or N·m).
fn hold_nominal_preload(truth: &mut Machine, nominal: &Machine) -> Vec<(String, f64)> {
    let d_nom = sylva_codegen::Dynamics::new(nominal.clone());
    let d_truth = sylva_codegen::Dynamics::new(truth.clone());
    let free = d_truth.free().to_vec();
    let mut expected = Vec::new();
    for (c, &i) in free.iter().enumerate() {
        if matches!(
            truth.joints[i].role,
            sylva_codegen::Role::SpringDamper { .. }
        ) {
            let shift = d_nom.preload()[c] - d_truth.preload()[c];
            truth.joints[i].effects.offset += shift;
            expected.push((truth.joints[i].name.clone(), shift));
        }
    }
    assert!(
        expected.iter().any(|(_, s)| s.abs() > 1000.0),
        "{expected:?}"
    );
    expected
}

fn assert_base_offset_and_nothing_else(r: &Report, expected: &[(String, f64)]) {
    let offset = r
        .effects
        .iter()
        .find(|e| e.kind == "base_offset")
        .expect("base offset found");
    for (name, shift) in expected {
        let p = &offset.parameters[&format!("offset_{name}")];
        assert!(
            p.ci95[0] <= *shift && *shift <= p.ci95[1],
            "offset_{name}: {p:?} vs {shift}"
        );
    }
    assert_eq!(r.effects.len(), 2, "only the effect and the offset");
    assert_at_floor(r);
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
fn boom_quadratic_damping_found() {
    // hydraulic orifice losses: F = c q̇ |q̇|, outside what viscous or
    // Coulomb friction can take
    let nominal = feric();
    let mut truth = nominal.clone();
    joint_mut(&mut truth, "boom").effects.quadratic_damping = 4e5;
    let r = run(&truth, &nominal, &Record::default());
    let first = &r.effects[0];
    assert_eq!(
        (first.kind.as_str(), first.coordinate.as_deref()),
        ("quadratic_damping", Some("boom")),
        "{first:?}"
    );
    effect_covering(&r, "quadratic_damping", "boom", "quadratic_damping", 4e5);
    assert_at_floor(&r);
}

/// Largest |q| of a column of a recording.
fn column_peak(csv: &str, column: &str) -> f64 {
    let mut lines = csv.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let i = header.iter().position(|h| *h == column).expect("column");
    lines
        .filter_map(|l| l.split(',').nth(i)?.trim().parse::<f64>().ok())
        .fold(0.0, |m, v| m.max(v.abs()))
}

#[test]
fn progressive_tyre_stiffness_found() {
    // tyres that stiffen with deflection: k₃ q³ adds 40 % to the pitch
    // spring force at the largest pitch of the nominal motion
    let nominal = feric();
    let rec = Record::default();
    let peak = column_peak(&record(&nominal, &rec), "q.pitch");
    let mut truth = nominal.clone();
    let mut k3 = 0.0;
    if let sylva_codegen::Role::SpringDamper {
        stiffness,
        stiffness_cubic,
        ..
    } = &mut joint_mut(&mut truth, "pitch").role
    {
        k3 = 0.4 * *stiffness / (peak * peak);
        *stiffness_cubic = k3;
    }
    assert!(k3 > 0.0);
    let r = run(&truth, &nominal, &rec);
    let first = &r.effects[0];
    assert_eq!(first.kind, "base_cubic_stiffness", "{first:?}");
    let p = &first.parameters["stiffness_cubic_pitch"];
    assert!(p.ci95[0] <= k3 && k3 <= p.ci95[1], "{p:?} vs {k3}");
    assert_at_floor(&r);
}

/// feric.toml with one tyre's `stiffness_scale` (or another `key`) set (the
/// text, and the machine it resolves to).
fn feric_with_tyre_scale(tyre: &str, scale: f64) -> (String, Machine) {
    feric_with_tyre_key(tyre, "stiffness_scale", scale)
}

fn feric_with_tyre_key(tyre: &str, key: &str, scale: f64) -> (String, Machine) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml");
    let text = std::fs::read_to_string(path).expect("feric.toml");
    let needle = format!("name = \"{tyre}\"\n");
    assert!(text.contains(&needle), "no tyre {tyre}");
    let text = text.replacen(&needle, &format!("{needle}{key} = {scale}\n"), 1);
    let m = sylva_codegen::parse_machine(&text, "feric.toml").expect("parses");
    (text, m)
}

#[test]
fn soft_tyre_found_with_its_scale() {
    // one tyre 30 % softer (low pressure): the base springs are no longer
    // symmetric about the centre of mass and couple bounce, roll and pitch,
    // which no per-coordinate stiffness change can represent
    let nominal = feric();
    let (_, truth) = feric_with_tyre_scale("rear_left", 0.7);
    assert_eq!(truth.couplings.len(), 3, "{:?}", truth.couplings);
    let r = run(&truth, &nominal, &Record::default());
    assert_first(&r, "tyre_stiffness", "rear_left", "scale", 0.7);
    assert_at_floor(&r);
}

#[test]
fn one_tyre_damping_found_with_its_scale() {
    // one tyre's damper 2.3 times the others' (another make, or the
    // paper's drop test on a different tyre): the damping couples the
    // velocities of bounce, roll and pitch; a base-damping change on the
    // diagonal cannot take that (it left 32x the floor)
    let nominal = feric();
    let (text, truth) = feric_with_tyre_key("rear_left", "damping_scale", 2.3);
    assert_eq!(truth.couplings.len(), 3, "{:?}", truth.couplings);
    let r = run(&truth, &nominal, &Record::default());
    assert_first(&r, "tyre_damping", "rear_left", "scale", 2.3);
    assert_at_floor(&r);
    assert!(text.contains("damping_scale = 2.3"));
}

/// The TOML `--apply` writes for a tyre's stiffness (or damping) resolves
/// to the machine the diagnosis refits with in memory: the same joint
/// forces at a deflected, moving base, couplings included, over a scale
/// already present.
#[test]
fn applied_tyre_stiffness_resolves_to_the_fitted_machine() {
    use sylva::diagnose::{EffectKind, Estimated, apply_to_machine, apply_to_toml};
    for (kind, key) in [
        (EffectKind::TyreStiffness, "stiffness_scale"),
        (EffectKind::TyreDamping, "damping_scale"),
    ] {
        let (text, nominal) = feric_with_tyre_key("front_left", key, 0.9);
        let e = Estimated {
            kind: Some(kind),
            target: "front_left".into(),
            names: vec![key.into()],
            values: vec![-0.25],
            cov: vec![vec![0.0]],
            setting: None,
            take_up_s: None,
            shape: Vec::new(),
        };
        let edited = apply_to_toml(&text, &nominal, std::slice::from_ref(&e)).expect("applies");
        assert!(edited.contains(&format!("{key} = 0.675")), "{edited}");
        let from_toml =
            sylva_codegen::parse_machine(&edited, "m.toml").expect("edited TOML parses");
        let mut fitted = nominal.clone();
        apply_to_machine(&mut fitted, &e);
        let q = [0.03, -0.02, 0.015, 0.0, 0.0, 0.0, 0.0, 0.0];
        let qd = [0.2, 0.1, -0.15, 0.0, 0.0, 0.0, 0.0, 0.0];
        let a = sylva_codegen::Dynamics::new(from_toml).joint_forces(&q, &qd);
        let b = sylva_codegen::Dynamics::new(fitted).joint_forces(&q, &qd);
        let c = sylva_codegen::Dynamics::new(nominal).joint_forces(&q, &qd);
        for i in 0..3 {
            assert!(
                (a[i] - b[i]).abs() <= 1e-9 * a[i].abs().max(1.0),
                "{key} {i}: {} vs {}",
                a[i],
                b[i]
            );
            assert!(
                (a[i] - c[i]).abs() > 1.0,
                "{key} {i}: the change is visible"
            );
        }
    }
}

/// feric.toml with one line replaced (the text, and the machine it resolves to).
fn feric_edited(line: &str, with: &str) -> (String, Machine) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml");
    let text = std::fs::read_to_string(path).expect("feric.toml");
    let needle = format!("\n{line}\n");
    assert_eq!(text.matches(&needle).count(), 1, "{line}");
    let text = text.replacen(&needle, &format!("\n{with}\n"), 1);
    let m = sylva_codegen::parse_machine(&text, "feric.toml").expect("parses");
    (text, m)
}

#[test]
fn stick_longer_than_drawn_found_as_its_length() {
    // the stick 5.15 m between pins, not 5.0 (the pin's DH `a`): every
    // link beyond moves, which payloads, gravity and stiffness changes
    // took in part (six effects, 7x the floor left)
    let (_, truth) = feric_edited("a = 5.0", "a = 5.15");
    let r = run(&truth, &feric(), &Record::default());
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    assert_first(&r, "link_length", "pin", "a", 5.15);
    assert_at_floor(&r);
}

#[test]
fn taller_crane_pillar_found_as_its_offset() {
    // the boom foot 2.0 m above the base centre of mass, not 1.9 (the
    // swing link's DH `d`): seen through the base's roll and pitch
    let (_, truth) = feric_edited("d = 1.9", "d = 2.0");
    let r = run(&truth, &feric(), &Record::default());
    assert_first(&r, "link_offset", "swing", "d", 2.0);
    assert_at_floor(&r);
}

#[test]
fn boom_twisted_on_its_foot_found_as_its_link_twist() {
    // the boom foot pin 2 deg off square to the swing axis (DH alpha 92,
    // not 90): the boom plane leans, seen in the swing and base torques
    let (_, truth) = feric_edited("a = 0.3\nalpha_deg = 90.0", "a = 0.3\nalpha_deg = 92.0");
    let r = run(&truth, &feric(), &Record::default());
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    assert_first(&r, "link_twist", "boom", "twist_deg", 2.0);
    assert!(
        r.effects[0].toml.contains("alpha_deg = 92"),
        "{}",
        r.effects[0].toml
    );
    assert_at_floor(&r);
}

#[test]
fn stick_pin_axis_tilted_found_as_its_axis_tilt() {
    // the stick's pin bored askew: its axis (0.03, -0.045, 1) normalised
    // in the joint frame. A turn x about the frame's x then y about its y
    // takes z to (cos x sin y, -sin x, cos x cos y).
    let nominal = feric();
    let mut truth = nominal.clone();
    let n = (0.03f64 * 0.03 + 0.045 * 0.045 + 1.0).sqrt();
    let axis = [0.03 / n, -0.045 / n, 1.0 / n];
    joint_mut(&mut truth, "stick").axis = axis;
    let r = run(&truth, &nominal, &Record::default());
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    assert_first(
        &r,
        "axis_tilt",
        "stick",
        "axis_x_deg",
        (-axis[1]).asin().to_degrees(),
    );
    assert_first(
        &r,
        "axis_tilt",
        "stick",
        "axis_y_deg",
        axis[0].atan2(axis[2]).to_degrees(),
    );
    assert!(
        r.effects[0].toml.contains("axis = ["),
        "{}",
        r.effects[0].toml
    );
    assert_at_floor(&r);
}

/// Sixth blind round, case 7 (Pinocchio, feric8): the stick's joint axis
/// tilted 2.7 deg about its frame's x and 1.85 about its y, and the swing
/// torque reading 2500 N·m low; the command is the file's first line.
/// Before `axis_tilt` this came out as payloads and stiffness changes.
#[test]
fn stick_axis_tilted_by_another_engine_found_with_the_offset() {
    let r = diagnose_independent("feric8_stick_axis_tilted_swing_offset.csv");
    assert_first(&r, "axis_tilt", "stick", "axis_x_deg", 2.7);
    assert_first(&r, "axis_tilt", "stick", "axis_y_deg", 1.85);
    effect_covering(&r, "offset", "swing", "offset", -2500.0);
    assert_eq!(r.effects.len(), 2, "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Regression (sixth blind round, case 3, its first 8 s; Pinocchio,
/// feric5): a boom twisted 1.98 deg on its foot with swing orifice losses
/// of 12 260 N·m·s²/rad². Either alone leaves the other in the residual
/// and in its HAC standard error (z = 4.7 and 4.8): nothing was found.
/// Two candidates that each fail only on significance are now taken
/// together when both are significant jointly.
#[test]
fn twist_and_quadratic_damping_masking_each_other_found_together() {
    let r = diagnose_feric5(
        "feric5_boom_twisted_swing_quadratic.csv",
        &Default::default(),
    );
    effect_covering(&r, "link_twist", "boom", "twist_deg", 1.98);
    let quad = effect_covering(
        &r,
        "quadratic_damping",
        "swing",
        "quadratic_damping",
        12260.0,
    );
    assert!(quad.toml.contains("quadratic_damping"), "{}", quad.toml);
    assert_eq!(r.effects.len(), 2, "{:?}", r.effects);
    assert_at_floor(&r);
}

#[test]
fn boom_balance_spring_found_as_a_joint_spring() {
    // a gas spring holding the boom up: 60 kN·m/rad relaxed at -0.3 rad
    let nominal = feric();
    let mut truth = nominal.clone();
    let fx = &mut joint_mut(&mut truth, "boom").effects;
    (fx.spring_stiffness, fx.spring_rest) = (6.0e4, -0.3);
    let r = run(&truth, &nominal, &Record::default());
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    let e = effect_covering(&r, "joint_spring", "boom", "spring_stiffness", 6.0e4);
    effect_covering(&r, "joint_spring", "boom", "spring_rest", -0.3);
    assert!(e.toml.contains("spring_rest_deg = -17.1"), "{}", e.toml);
    assert_at_floor(&r);
}

/// A boom balance spring and a hose's stiffness on the spinning head,
/// recorded by another engine (Pinocchio; the commands are the files'
/// first lines): 60 000 N·m/rad about -0.3 rad and 800 N·m/rad about 0.
/// There was no catalog entry (nor a TOML key) for a spring on an actuated
/// or passive joint; a balance spring of the sixth blind round had been
/// taken as gravity and stiffness changes elsewhere.
#[test]
fn joint_springs_of_another_engine_found_at_the_floor() {
    for (file, joint, k, rest) in [
        ("feric8_boom_balance_spring.csv", "boom", 6.0e4, -0.3),
        ("feric8_head_hose_spring.csv", "head", 800.0, 0.0),
    ] {
        let r = diagnose_independent(file);
        assert_eq!(r.effects.len(), 1, "{file}: {:?}", r.effects);
        effect_covering(&r, "joint_spring", joint, "spring_stiffness", k);
        effect_covering(&r, "joint_spring", joint, "spring_rest", rest);
        assert_at_floor(&r);
    }
}

/// The joint spring `--apply` writes resolves to the machine the diagnosis
/// refits with: a new spring on the boom (its rest in degrees), and one
/// added to the spring already on spring_arm's slide (k + k', rest
/// (k r − c')/(k + k')); the same τ at a random state.
#[test]
fn applied_joint_spring_resolves_to_the_fitted_machine() {
    use sylva::diagnose::{EffectKind, Estimated, apply_to_machine, apply_to_toml};
    let read = |rel: &str| {
        std::fs::read_to_string(format!("{}/{rel}", env!("CARGO_MANIFEST_DIR"))).expect("reads")
    };
    for (text, link, values, want) in [
        (
            read("model/feric.toml"),
            "boom",
            [5.0e4, 1.5e4],
            "spring_rest_deg = -17.1887",
        ),
        // 3 (q − 0.05) + 2 q − 0.35 = 5 (q − 0.1)
        (
            read("tests/models/spring_arm.toml"),
            "extend",
            [2.0, -0.35],
            "spring_rest = 0.1",
        ),
    ] {
        let nominal = sylva_codegen::parse_machine(&text, "m.toml").expect("parses");
        let e = Estimated {
            kind: Some(EffectKind::JointSpring),
            target: link.into(),
            names: vec!["spring_stiffness".into(), "spring_force_at_zero".into()],
            values: values.to_vec(),
            cov: vec![vec![0.0; 2]; 2],
            setting: None,
            take_up_s: None,
            shape: Vec::new(),
        };
        let edited = apply_to_toml(&text, &nominal, std::slice::from_ref(&e)).expect("applies");
        assert!(edited.contains(want), "{link}: {edited}");
        let from_toml = sylva_codegen::parse_machine(&edited, "m.toml").expect("edited parses");
        let mut fitted = nominal.clone();
        apply_to_machine(&mut fitted, &e);
        let free = sylva_codegen::Dynamics::new(nominal.clone())
            .free()
            .to_vec();
        let n = free.len();
        let k = free
            .iter()
            .position(|&i| nominal.joints[i].name == link)
            .expect("free");
        let q: Vec<f64> = (0..n).map(|i| 0.3 - 0.17 * i as f64).collect();
        let qd: Vec<f64> = (0..n).map(|i| 0.2 + 0.05 * i as f64).collect();
        let f = |m: Machine| sylva_codegen::Dynamics::new(m).joint_forces(&q, &qd);
        let (a, b, c) = (f(from_toml), f(fitted), f(nominal));
        // the added force is k' q + c' on that coordinate alone
        for i in 0..n {
            let added = if i == k {
                values[0] * q[i] + values[1]
            } else {
                0.0
            };
            assert!(
                (a[i] - c[i] - added).abs() <= 1e-5 * a[i].abs().max(1.0),
                "{link} {i}"
            );
            assert!(
                (a[i] - b[i]).abs() <= 1e-5 * a[i].abs().max(1.0),
                "{link} {i}"
            );
        }
    }
}

/// The TOML `--apply` writes for a link's geometry resolves to the machine
/// the diagnosis refits with: the DH `a`, `d` or `alpha` changed by the
/// estimate, or an explicit origin moved along the parent's x or the joint
/// axis (here turned by its `origin_rpy_deg`) or turned about the parent's
/// x, or the joint axis tilted; the same τ at a random state.
#[test]
fn applied_link_geometry_resolves_to_the_fitted_machine() {
    use sylva::diagnose::{EffectKind, Estimated, apply_to_machine, apply_to_toml};
    let feric_text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml"))
            .expect("feric.toml");
    let tree_text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/models/tree.toml"
    ))
    .expect("tree.toml");
    // (TOML, link, effect, its values, a line the edit writes)
    let hooke_text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/models/hooke.toml"
    ))
    .expect("hooke.toml");
    let cases: [(&String, &str, EffectKind, &[f64], &str); 8] = [
        (
            &feric_text,
            "pin",
            EffectKind::LinkLength,
            &[0.12],
            "a = 5.12",
        ),
        (
            &feric_text,
            "swing",
            EffectKind::LinkOffset,
            &[0.12],
            "d = 2.02",
        ),
        (
            &tree_text,
            "right_tip",
            EffectKind::LinkLength,
            &[0.12],
            "origin_xyz = [0.72, 0.0,",
        ),
        (
            &tree_text,
            "right_tip",
            EffectKind::LinkOffset,
            &[0.12],
            "origin_xyz = [0.72, 0.0,",
        ),
        // 0.05 rad = 2.86479 deg on the boom's DH alpha of 90 deg
        (
            &feric_text,
            "boom",
            EffectKind::LinkTwist,
            &[0.05],
            "alpha_deg = 92.8648",
        ),
        // (a twist of right_tip turns it about its own slide)
        (
            &hooke_text,
            "tilt_y",
            EffectKind::LinkTwist,
            &[0.05],
            "origin_rpy_deg",
        ),
        (
            &feric_text,
            "stick",
            EffectKind::AxisTilt,
            &[0.04, -0.03],
            "axis = [",
        ),
        (
            &tree_text,
            "right_tip",
            EffectKind::AxisTilt,
            &[0.04, -0.03],
            "axis = [",
        ),
    ];
    for (text, link, kind, values, want) in cases {
        let nominal = sylva_codegen::parse_machine(text, "m.toml").expect("parses");
        let e = Estimated {
            kind: Some(kind),
            target: link.into(),
            names: vec!["change".into(); values.len()],
            values: values.to_vec(),
            cov: vec![vec![0.0; values.len()]; values.len()],
            setting: None,
            take_up_s: None,
            shape: Vec::new(),
        };
        let edited = apply_to_toml(text, &nominal, std::slice::from_ref(&e)).expect("applies");
        assert!(edited.contains(want), "{kind:?} {link}: {edited}");
        let from_toml =
            sylva_codegen::parse_machine(&edited, "m.toml").expect("edited TOML parses");
        let mut fitted = nominal.clone();
        apply_to_machine(&mut fitted, &e);
        let n = sylva_codegen::Dynamics::new(nominal.clone()).free().len();
        let q: Vec<f64> = (0..n).map(|i| 0.3 - 0.17 * i as f64).collect();
        let qd: Vec<f64> = (0..n).map(|i| 0.2 + 0.05 * i as f64).collect();
        let qdd: Vec<f64> = (0..n).map(|i| -0.4 + 0.11 * i as f64).collect();
        let a = sylva_codegen::Dynamics::new(from_toml).inverse_dynamics(&q, &qd, &qdd);
        let b = sylva_codegen::Dynamics::new(fitted).inverse_dynamics(&q, &qd, &qdd);
        let c = sylva_codegen::Dynamics::new(nominal).inverse_dynamics(&q, &qd, &qdd);
        for i in 0..n {
            // a turned origin or axis is written to 6 significant digits
            assert!(
                (a[i] - b[i]).abs() <= 1e-5 * a[i].abs().max(1.0),
                "{kind:?} {link} {i}: {} vs {}",
                a[i],
                b[i]
            );
        }
        assert!(
            a.iter().zip(&c).any(|(x, y)| (x - y).abs() > 1e-3),
            "{kind:?} {link}: the change is visible"
        );
    }
}

/// The crane pillar mounted tilted on the chassis (a bent mounting plate),
/// and the swing angle sensor 1.03 deg off, recorded by another engine
/// (Pinocchio: the swing joint's placement turned by rpy(-3.62, 2.45, 0)
/// deg; the command is the file's first line). Before `mount_tilt` this
/// came out as a terrain slope, two tyre and the base stiffness changes
/// and two sensor offsets, 5x the floor left.
#[test]
fn crane_pillar_tilted_on_the_chassis_found_by_another_engine() {
    let r = diagnose_independent("feric8_mount_tilted_swing_offset.csv");
    assert_first(&r, "mount_tilt", "swing", "tilt_roll_deg", -3.62);
    assert_first(&r, "mount_tilt", "swing", "tilt_pitch_deg", 2.45);
    let first = &r.effects[0];
    let offset = r
        .effects
        .iter()
        .find(|e| e.kind == "sensor_offset")
        .unwrap_or_else(|| panic!("{:?}", r.effects));
    let p = &offset.parameters["sensor_offset"];
    assert!(p.ci95[0] <= 0.0179 && 0.0179 <= p.ci95[1], "{p:?}");
    assert!(first.toml.contains("origin_rpy_deg"), "{}", first.toml);
    assert_at_floor(&r);
}

/// A mount tilt and a sensor offset of one DH link, applied to the TOML
/// together, resolve to the machine the diagnosis refits with: the link
/// gets the explicit origin of its turned frame (DH cannot turn it about
/// y), its DH keys gone; the same τ at a random state, in either order.
#[test]
fn applied_mount_tilt_and_sensor_offset_compose() {
    use sylva::diagnose::{EffectKind, Estimated, apply_to_machine, apply_to_toml};
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml"))
        .expect("feric.toml");
    let nominal = feric();
    let one = |kind, values: Vec<f64>| Estimated {
        kind: Some(kind),
        target: "swing".into(),
        names: vec!["x".into(); values.len()],
        cov: vec![vec![0.0; values.len()]; values.len()],
        values,
        setting: None,
        take_up_s: None,
        shape: Vec::new(),
    };
    let tilt = one(EffectKind::MountTilt, vec![-0.06, 0.04]);
    let offset = one(EffectKind::SensorOffset, vec![0.02]);
    for effects in [[tilt.clone(), offset.clone()], [offset, tilt]] {
        let edited = apply_to_toml(&text, &nominal, &effects).expect("applies");
        let swing = &edited[edited.find("name = \"swing\"").unwrap()..];
        let swing = &swing[..swing.find("[[link]]").unwrap()];
        assert!(swing.contains("origin_rpy_deg"), "{swing}");
        assert!(
            !swing.contains("alpha_deg") && !swing.contains("theta_deg"),
            "{swing}"
        );
        let from_toml =
            sylva_codegen::parse_machine(&edited, "m.toml").expect("edited TOML parses");
        let mut fitted = nominal.clone();
        for e in &effects {
            apply_to_machine(&mut fitted, e);
        }
        let q = [0.01, -0.02, 0.015, 0.4, -0.3, 0.2, 0.1, -0.05];
        let qd = [0.1, 0.05, -0.07, 0.3, 0.2, -0.1, 0.4, 0.2];
        let qdd = [0.5, -0.2, 0.3, -0.4, 0.6, 0.1, -0.3, 0.2];
        let a = sylva_codegen::Dynamics::new(from_toml).inverse_dynamics(&q, &qd, &qdd);
        let b = sylva_codegen::Dynamics::new(fitted).inverse_dynamics(&q, &qd, &qdd);
        let c = sylva_codegen::Dynamics::new(nominal.clone()).inverse_dynamics(&q, &qd, &qdd);
        for i in 0..8 {
            // the explicit origin is written to 6 significant digits
            assert!(
                (a[i] - b[i]).abs() <= 1e-5 * a[i].abs().max(1.0),
                "{i}: {} vs {}",
                a[i],
                b[i]
            );
        }
        assert!(
            a.iter().zip(&c).any(|(x, y)| (x - y).abs() > 1.0),
            "the change is visible"
        );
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

/// Cogging: a torque ripple periodic in the stick angle (period 5°).
fn stick_cogging(q: &[f64], _qd: &[f64]) -> Vec<f64> {
    let mut f = vec![0.0; q.len()];
    f[5] = 1500.0 * (2.0 * std::f64::consts::PI * q[5] / 5f64.to_radians()).sin();
    f
}

/// Regression (eighth blind round, a slewing drive's cogging): a ripple
/// periodic in the angle had no catalog entry, only a hint naming its
/// period (31× the floor left). It is found with its amplitude, period and
/// phase, and the model with it (`ripple_*` keys) explains the same data.
#[test]
fn cogging_is_found_as_a_ripple_with_its_period_and_phase() {
    let nominal = feric();
    let rec = Record {
        disturbance: Some(stick_cogging),
        ..Record::default()
    };
    let r = run(&nominal, &nominal, &rec);
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    let e = effect_covering(&r, "ripple", "stick", "ripple_amplitude", 1500.0);
    let period = e.settings["ripple_period"];
    assert!((period / 5f64.to_radians() - 1.0).abs() < 1e-3, "{period}");
    // the truth feels τ + 1500 sin(…): the joint force is its opposite
    let phase = e.parameters["ripple_phase_deg"].value;
    assert!((phase.abs() - 180.0).abs() < 2.0, "{phase}");
    assert_at_floor(&r);
    let mut with = nominal.clone();
    sylva::diagnose::apply_to_machine(&mut with, e.estimate());
    let again = run(&nominal, &with, &rec);
    assert!(again.effects.is_empty(), "{:?}", again.effects);
}

/// A force on the stick from the boom's velocity (a shared hydraulic
/// line), which no catalog effect holds.
fn boom_flow_on_stick(_q: &[f64], qd: &[f64]) -> Vec<f64> {
    let mut f = vec![0.0; qd.len()];
    f[5] = 40000.0 * qd[4];
    f
}

#[test]
fn effect_outside_the_catalog_is_reported_unexplained_at_its_coordinate() {
    let nominal = feric();
    let rec = Record {
        disturbance: Some(boom_flow_on_stick),
        ..Record::default()
    };
    let r = run(&nominal, &nominal, &rec);
    let stick = r
        .unexplained
        .iter()
        .find(|u| u.coordinate == "stick")
        .unwrap_or_else(|| panic!("{:?} {:?}", r.unexplained, r.effects));
    assert!(stick.ratio_to_noise > 1.5, "{stick:?}");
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

/// Boom friction whose Coulomb level falls along the stroke: 3 kN·m at
/// q = 0, 1.5 kN·m less per 0.1 rad, none past q = 0.2 rad, which the
/// record passes (it reaches 0.219 rad): the line is not the level over
/// the whole stroke, so the linear column is not the model's.
fn boom_stroke_friction(q: &[f64], qd: &[f64]) -> Vec<f64> {
    let mut f = vec![0.0; q.len()];
    // the truth feels τ − F: friction opposes the motion
    f[4] = -(3000.0 - 15000.0 * q[4]).max(0.0) * (qd[4] / 1e-3).tanh();
    f
}

#[test]
fn position_dependent_friction_is_named_in_the_hints() {
    let nominal = feric();
    let rec = Record {
        disturbance: Some(boom_stroke_friction),
        ..Record::default()
    };
    let r = run(&nominal, &nominal, &rec);
    // the slope is rejected for its sign within the stroke, and says so
    let slope = r
        .rejected
        .iter()
        .find(|x| x.kind == "coulomb_slope" && x.coordinate == "boom")
        .unwrap_or_else(|| panic!("{:?}", r.rejected));
    assert!(
        slope.reason.contains("within the recorded stroke"),
        "{}",
        slope.reason
    );
    // nor is a negative level under no load taken with load-dependent
    // friction instead (it was: −1345 and 0.031|τ|)
    for e in r.effects.iter().filter(|e| e.kind == "coulomb") {
        assert!(e.parameters["coulomb"].value >= 0.0, "{e:?}");
    }
    let boom = r
        .unexplained
        .iter()
        .find(|u| u.coordinate == "boom")
        .unwrap_or_else(|| panic!("{:?}", r.unexplained));
    assert!(
        boom.hints
            .first()
            .is_some_and(|h| h.contains("changes along the stroke of boom")),
        "{:?}",
        boom.hints
    );
}

/// Regression (eighth blind round: a stick at max(0, 2000 + 5000 q)): a
/// Coulomb level linear over the recorded stroke whose line turns negative
/// before a limit was rejected "negative at the limit", 2.6× the floor
/// left. The TOML now holds the level at zero there, so the slope is found.
/// Here 3000 − 10000 q N·m: zero at 0.3 rad, beyond the record's 0.22, and
/// negative at the boom's upper limit (0.436 rad).
#[test]
fn stroke_friction_vanishing_before_a_limit_is_found_with_its_slope() {
    fn friction(q: &[f64], qd: &[f64]) -> Vec<f64> {
        let mut f = vec![0.0; q.len()];
        f[4] = -(3000.0 - 10000.0 * q[4]).max(0.0) * (qd[4] / 1e-3).tanh();
        f
    }
    let nominal = feric();
    let rec = Record {
        disturbance: Some(friction),
        ..Record::default()
    };
    let r = run(&nominal, &nominal, &rec);
    effect_covering(&r, "coulomb", "boom", "coulomb", 3000.0);
    effect_covering(&r, "coulomb_slope", "boom", "coulomb_slope", -10000.0);
    assert_at_floor(&r);
    // the TOML holds it, and the model with it clamps the level at zero
    let mut m = nominal.clone();
    for e in &r.effects {
        sylva::diagnose::apply_to_machine(&mut m, e.estimate());
    }
    let j = m.joints.iter().find(|j| j.name == "boom").unwrap();
    assert!(j.coulomb_level_can_vanish());
}

/// The nominal machine whose boom Coulomb level falls along the stroke
/// (`coulomb_slope`), positive over the boom's limits: 3000 − 4000 q N·m.
fn with_boom_coulomb_slope(nominal: &Machine) -> Machine {
    let mut truth = nominal.clone();
    let j = joint_mut(&mut truth, "boom");
    j.effects.coulomb = 3000.0;
    j.effects.coulomb_slope = -4000.0;
    j.effects.coulomb_smoothing = 1e-3;
    truth
}

#[test]
fn stroke_dependent_friction_found_with_its_slope() {
    let nominal = feric();
    let truth = with_boom_coulomb_slope(&nominal);
    let r = run(&truth, &nominal, &Record::default());
    effect_covering(&r, "coulomb", "boom", "coulomb", 3000.0);
    effect_covering(&r, "coulomb_slope", "boom", "coulomb_slope", -4000.0);
    assert_at_floor(&r);
}

/// Boom friction that grows with its drive force (seals pressed by the
/// cylinder pressure), 1500 N·m + 2 % of |τ|, on sylva's own recording:
/// found with its Coulomb level; the TOML `--apply` writes holds it
/// (`coulomb_load`), and the diagnosis of the same data against the edited
/// model finds nothing left.
#[test]
fn load_dependent_friction_found_applied_and_gone() {
    use sylva::diagnose::apply_to_toml;
    let nominal = feric();
    let mut truth = nominal.clone();
    let j = joint_mut(&mut truth, "boom");
    j.effects.coulomb = 1500.0;
    j.effects.coulomb_load = 0.02;
    j.effects.coulomb_smoothing = 1e-3;
    let csv = record(&truth, &Record::default());
    let r = diagnose_csv(&nominal, &csv, &Default::default());
    effect_covering(&r, "coulomb", "boom", "coulomb", 1500.0);
    effect_covering(&r, "coulomb_load", "boom", "coulomb_load", 0.02);
    assert_eq!(r.effects.len(), 2, "{:?}", r.effects);
    assert_at_floor(&r);
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml");
    let text = std::fs::read_to_string(path).expect("feric.toml");
    let found: Vec<_> = r.effects.iter().map(|e| e.estimate().clone()).collect();
    let edited = apply_to_toml(&text, &nominal, &found).expect("applies");
    assert!(edited.contains("coulomb_load = 0.0"), "{edited}");
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("m.toml");
    std::fs::write(&p, &edited).expect("write");
    let fitted = sylva_codegen::load_machine(&p).expect("edited TOML parses");
    let again = diagnose_csv(&fitted, &csv, &Default::default());
    assert!(again.effects.is_empty(), "{:?}", again.effects);
    assert_at_floor(&again);
}

/// A Stribeck bump on a joint without friction in the model: the
/// selection must take the Coulomb level and the bump together (a broad
/// bump alone looks like a Coulomb level, and the smooth sign's error near
/// reversals like a narrow bump), with the smoothing and the velocity
/// estimated jointly.
#[test]
fn stribeck_bump_on_a_joint_without_friction_found_with_its_coulomb_level() {
    let nominal = feric();
    let mut truth = nominal.clone();
    let j = joint_mut(&mut truth, "boom");
    j.effects.coulomb = 2500.0;
    j.effects.coulomb_smoothing = 1e-3;
    j.effects.stribeck = Some(sylva_codegen::Stribeck {
        static_friction: 4200.0,
        velocity: 0.04,
    });
    let rec = Record {
        rate: 200.0,
        step: 0.001,
        ..Record::default()
    };
    let r = run(&truth, &nominal, &rec);
    effect_covering(&r, "coulomb", "boom", "coulomb", 2500.0);
    // the bump's level is biased a few % by filtering its sharp shape
    // (its interval, ±3 %, does not cover that): within 10 %
    let st = r
        .effects
        .iter()
        .find(|e| e.kind == "stribeck" && e.coordinate.as_deref() == Some("boom"))
        .unwrap_or_else(|| panic!("{:?}", r.effects));
    let excess = st.parameters["stribeck_excess"].value;
    assert!(
        (excess / 1700.0 - 1.0).abs() < 0.1,
        "Stribeck excess {excess}"
    );
    let vs = st.settings["stribeck_velocity"];
    assert!((vs / 0.04 - 1.0).abs() < 0.25, "Stribeck velocity {vs}");
    assert_at_floor(&r);
}

/// The TOML `diagnose --apply` writes for a base offset resolves to the
/// machine the diagnosis refits with (in memory), and both add exactly the
/// offset to the generalized force at home (bounce N, pitch N·m).
#[test]
fn applied_base_offset_resolves_to_the_fitted_machine() {
    use sylva::diagnose::{EffectKind, Estimated, apply_to_machine, apply_to_toml};
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml");
    let text = std::fs::read_to_string(path).expect("feric.toml");
    let nominal = feric();
    let e = Estimated {
        kind: Some(EffectKind::BaseOffset),
        target: "base".into(),
        names: vec!["offset_bounce".into(), "offset_pitch".into()],
        values: vec![4903.0, -43496.0],
        cov: vec![vec![0.0; 2]; 2],
        setting: None,
        take_up_s: None,
        shape: Vec::new(),
    };
    let edited = apply_to_toml(&text, &nominal, std::slice::from_ref(&e)).expect("applies");
    assert!(edited.contains("offset = {"), "{edited}");
    // applying twice adds up (an offset refitted on top of the first)
    let twice = apply_to_toml(&edited, &nominal, std::slice::from_ref(&e)).expect("applies");
    let dir = tempfile::tempdir().expect("tempdir");
    let mut fitted = nominal.clone();
    apply_to_machine(&mut fitted, &e);
    for (toml, times) in [(&edited, 1.0), (&twice, 2.0)] {
        let p = dir.path().join("m.toml");
        std::fs::write(&p, toml).expect("write");
        let from_toml = sylva_codegen::load_machine(&p).expect("edited TOML parses");
        let d = sylva_codegen::Dynamics::new(from_toml);
        let d0 = sylva_codegen::Dynamics::new(nominal.clone());
        let z = vec![0.0; d.dof()];
        let f: Vec<f64> = d.joint_forces(&z, &z);
        let f0: Vec<f64> = d0.joint_forces(&z, &z);
        let want = [times * 4903.0, times * -43496.0, 0.0];
        for (c, w) in want.iter().enumerate() {
            assert!(
                (f[c] - f0[c] - w).abs() < 1e-6,
                "coordinate {c}: {} vs {w}",
                f[c] - f0[c]
            );
        }
        if times == 1.0 {
            let df: Vec<f64> = sylva_codegen::Dynamics::new(fitted.clone()).joint_forces(&z, &z);
            for c in 0..d.dof() {
                assert!((df[c] - f[c]).abs() < 1e-6, "in memory vs TOML at {c}");
            }
        }
    }
}

/// The TOML `--apply` writes for quadratic damping and cubic base
/// stiffness resolves to the machine the diagnosis refits with, and the
/// joint forces change by c q̇|q̇| and k₃ q³ (checked at a state with
/// deflected springs and a fast boom).
#[test]
fn applied_quadratic_damping_and_cubic_stiffness_resolve_to_the_fitted_machine() {
    use sylva::diagnose::{EffectKind, Estimated, apply_to_machine, apply_to_toml};
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml");
    let text = std::fs::read_to_string(path).expect("feric.toml");
    let nominal = feric();
    let quad = Estimated {
        kind: Some(EffectKind::QuadraticDamping),
        target: "boom".into(),
        names: vec!["quadratic_damping".into()],
        values: vec![2.5e5],
        cov: vec![vec![0.0]],
        setting: None,
        take_up_s: None,
        shape: Vec::new(),
    };
    let cubic = Estimated {
        kind: Some(EffectKind::BaseCubicStiffness),
        target: "base".into(),
        names: vec![
            "stiffness_cubic_bounce".into(),
            "stiffness_cubic_pitch".into(),
        ],
        values: vec![4.0e9, 6.0e8],
        cov: vec![vec![0.0; 2]; 2],
        setting: None,
        take_up_s: None,
        shape: Vec::new(),
    };
    let effects = [quad.clone(), cubic.clone()];
    let edited = apply_to_toml(&text, &nominal, &effects).expect("applies");
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("m.toml");
    std::fs::write(&p, &edited).expect("write");
    let from_toml = sylva_codegen::load_machine(&p).expect("edited TOML parses");
    let mut fitted = nominal.clone();
    apply_to_machine(&mut fitted, &quad);
    apply_to_machine(&mut fitted, &cubic);
    let names: Vec<&str> = nominal.joints.iter().map(|j| j.name.as_str()).collect();
    let at = |n: &str| names.iter().position(|x| *x == n).expect("coordinate");
    let mut q = vec![0.0; names.len()];
    let mut qd = vec![0.0; names.len()];
    q[at("bounce")] = 0.02;
    q[at("pitch")] = -0.01;
    qd[at("boom")] = -0.3;
    let f0 = sylva_codegen::Dynamics::new(nominal.clone()).joint_forces(&q, &qd);
    for m in [from_toml, fitted] {
        let f = sylva_codegen::Dynamics::new(m).joint_forces(&q, &qd);
        let want = |n: &str| match n {
            "bounce" => 4.0e9 * 0.02f64.powi(3),
            "pitch" => 6.0e8 * (-0.01f64).powi(3),
            "boom" => 2.5e5 * -0.3 * 0.3,
            _ => 0.0,
        };
        for (c, n) in names.iter().enumerate() {
            let w = want(n);
            assert!(
                (f[c] - f0[c] - w).abs() <= 1e-6 * w.abs().max(1.0),
                "{n}: {} vs {w}",
                f[c] - f0[c]
            );
        }
    }
}

/// Friction found with `--apply`, in either order: a Coulomb level, its
/// change along the stroke and a Stribeck bump at the boom (no friction in
/// the model), and a Coulomb level at spring_arm's wrist, which has a
/// Stribeck term already (the bump Fs − Fc must stay what it was). The TOML
/// and the in-memory machine both add exactly
/// (ΔFc + Δs q + ΔFs exp(−(q̇/vs)²)) tanh(q̇/ε) to the joint force.
#[test]
fn applied_friction_adds_the_estimated_terms_in_either_order() {
    use sylva::diagnose::{EffectKind, Estimated, apply_to_machine, apply_to_toml};
    let est = |kind, target: &str, name: &str, v: f64, setting: Option<(&str, f64)>| Estimated {
        kind: Some(kind),
        target: target.into(),
        names: vec![name.into()],
        values: vec![v],
        cov: vec![vec![0.0]],
        setting: setting.map(|(k, x)| (k.to_string(), x)),
        take_up_s: None,
        shape: Vec::new(),
    };
    let eps = ("coulomb_smoothing", 2e-3);
    let boom = [
        est(EffectKind::Coulomb, "boom", "coulomb", 2500.0, Some(eps)),
        est(
            EffectKind::CoulombSlope,
            "boom",
            "coulomb_slope",
            -3000.0,
            Some(eps),
        ),
        est(
            EffectKind::Stribeck,
            "boom",
            "stribeck_excess",
            1700.0,
            Some(("stribeck_velocity", 0.04)),
        ),
    ];
    let wrist = [
        est(EffectKind::Coulomb, "wrist", "coulomb", 0.1, None),
        est(EffectKind::Viscous, "wrist", "viscous", 0.05, None),
        est(
            EffectKind::ViscousAsymmetry,
            "wrist",
            "viscous_asymmetry",
            0.08,
            None,
        ),
        est(
            EffectKind::CoulombAsymmetry,
            "wrist",
            "coulomb_asymmetry",
            0.05,
            None,
        ),
    ];
    let dir = tempfile::tempdir().expect("tempdir");
    for (file, effects, coord, q0, want) in [
        (
            "/model/feric.toml",
            &boom[..],
            "boom",
            0.2,
            (|q: f64, qd: f64| {
                let s = (qd / 2e-3).tanh();
                (2500.0 - 3000.0 * q + 1700.0 * (-(qd / 0.04f64).powi(2)).exp()) * s
            }) as fn(f64, f64) -> f64,
        ),
        (
            "/tests/models/spring_arm.toml",
            &wrist[..],
            "wrist",
            0.3,
            (|_q: f64, qd: f64| {
                let s = (qd / 0.01f64).tanh();
                0.1 * s + 0.05 * qd + 0.08 * qd * s + 0.05 * s * s
            }) as fn(f64, f64) -> f64,
        ),
    ] {
        let path = format!("{}{file}", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).expect("model");
        let nominal = sylva_codegen::load_machine(std::path::Path::new(&path)).expect("parses");
        let mut orders = vec![effects.to_vec()];
        orders.push(effects.iter().rev().cloned().collect());
        for order in orders {
            let edited = apply_to_toml(&text, &nominal, &order).expect("applies");
            let p = dir.path().join("m.toml");
            std::fs::write(&p, &edited).expect("write");
            let from_toml = sylva_codegen::load_machine(&p).expect("edited TOML parses");
            let mut fitted = nominal.clone();
            for e in &order {
                apply_to_machine(&mut fitted, e);
            }
            let d0 = sylva_codegen::Dynamics::new(nominal.clone());
            let c = d0
                .free()
                .iter()
                .position(|&i| nominal.joints[i].name == coord)
                .expect("coordinate");
            for qd in [0.01, -0.03, 0.2] {
                let mut q = vec![0.0; d0.dof()];
                let mut v = vec![0.0; d0.dof()];
                q[c] = q0;
                v[c] = qd;
                let f0 = d0.joint_forces(&q, &v)[c];
                for m in [&from_toml, &fitted] {
                    let f = sylva_codegen::Dynamics::new(m.clone()).joint_forces(&q, &v)[c];
                    let w = want(q0, qd);
                    assert!(
                        (f - f0 - w).abs() <= 1e-6 * w.abs().max(1e-3),
                        "{coord} at q̇ = {qd}: {} vs {w}",
                        f - f0
                    );
                }
            }
        }
    }
}

/// CSV text with its columns edited by `f(header, columns)`.
fn edit_columns(csv: &str, f: impl Fn(&[String], &mut [Vec<f64>])) -> String {
    let mut lines = csv.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows: Vec<Vec<f64>> = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let mut cols: Vec<Vec<f64>> = (0..header.len())
        .map(|c| rows.iter().map(|r| r[c]).collect())
        .collect();
    f(&header, &mut cols);
    let mut out = header.join(",") + "\n";
    for k in 0..rows.len() {
        let row: Vec<String> = cols.iter().map(|c| format!("{:.9e}", c[k])).collect();
        out += &(row.join(",") + "\n");
    }
    out
}

/// CSV text whose `q.JOINT` reads the drive side of a compliant drive:
/// q + compliance · τ (the link lags it by the twist).
fn read_at_the_drive(csv: &str, joint: &str, compliance: f64) -> String {
    edit_columns(csv, |header, cols| {
        let at = |name: String| header.iter().position(|h| *h == name).expect("column");
        let (q, tau) = (at(format!("q.{joint}")), at(format!("tau.{joint}")));
        for k in 0..cols[q].len() {
            cols[q][k] += compliance * cols[tau][k];
        }
    })
}

/// CSV text with the torque columns changed by `f(column name, t, value
/// at each row's t)`: the recording's own sensor effects.
fn edit_tau(csv: &str, f: impl Fn(&str, &[f64], &[f64]) -> Vec<f64>) -> String {
    edit_columns(csv, |header, cols| {
        let t = cols[0].clone();
        for (c, h) in header.iter().enumerate() {
            if h.starts_with("tau.") {
                cols[c] = f(h, &t, &cols[c]);
            }
        }
    })
}

/// The recording's own effect: `csv` gives exactly one effect, `kind` at
/// `coordinate`, with `truth` inside the interval of `param`, and its
/// snippet names the loader flag `flag`; loading with `load(estimate)`
/// leaves nothing to find. Returns the first report.
#[allow(clippy::too_many_arguments)]
fn assert_found_and_undone_by_loading(
    m: &Machine,
    csv: &str,
    kind: &str,
    coordinate: Option<&str>,
    param: &str,
    truth: f64,
    flag: &str,
    load: impl Fn(f64) -> sylva::data::LoadOptions,
) -> Report {
    let r = diagnose_csv(m, csv, &Default::default());
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    let e = &r.effects[0];
    assert_eq!(
        (e.kind.as_str(), e.coordinate.as_deref()),
        (kind, coordinate),
        "{:?}",
        r.notes
    );
    let p = &e.parameters[param];
    assert!(p.ci95[0] <= truth && truth <= p.ci95[1], "{p:?}");
    assert!(e.toml.contains(flag), "{}", e.toml);
    let again = diagnose_csv(m, csv, &load(p.value));
    assert!(again.effects.is_empty(), "{:?}", again.effects);
    r
}

/// An angle channel reading 3 % high (a sensor's scale: calibration or
/// gear ratio) is found as such, not as an armature, a payload or friction;
/// loading with the reported gain leaves nothing to find.
#[test]
fn angle_channel_gain_found_and_undone_by_loading_with_it() {
    let m = feric();
    let csv = record(&m, &Record::default());
    let csv = edit_columns(&csv, |h, cols| {
        let c = h.iter().position(|x| x == "q.boom").expect("q.boom");
        cols[c].iter_mut().for_each(|v| *v *= 1.03);
    });
    let load = |g| sylva::data::LoadOptions {
        angle_gain: vec![("boom".into(), g)],
        ..Default::default()
    };
    assert_found_and_undone_by_loading(
        &m,
        &csv,
        "angle_gain",
        Some("boom"),
        "gain",
        1.03,
        "--angle-gain boom=",
        load,
    );
}

/// A torque column whose bias drifts by 60 N·m/s (a pressure transducer
/// warming up; zero at the record's middle) is found as that drift, not as
/// friction or a payload; loading with the reported rate leaves nothing to
/// find.
#[test]
fn torque_drift_found_and_undone_by_loading_with_it() {
    let m = feric();
    let csv = record(&m, &Record::default());
    let csv = edit_columns(&csv, |h, cols| {
        let c = h.iter().position(|x| x == "tau.boom").expect("tau.boom");
        let n = cols[0].len();
        let mid = 0.5 * (cols[0][0] + cols[0][n - 1]);
        let t = cols[0].clone();
        for (v, t) in cols[c].iter_mut().zip(t) {
            *v += 60.0 * (t - mid);
        }
    });
    let r = diagnose_csv(&m, &csv, &Default::default());
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    let e = &r.effects[0];
    assert_eq!(
        (e.kind.as_str(), e.coordinate.as_deref()),
        ("tau_drift", Some("boom"))
    );
    // a ramp is the slowest signal there is: slow model error (the
    // filtering bias) leans on it by ~2 %, more than its interval says
    let rate = e.parameters["drift"].value;
    assert!((rate / 60.0 - 1.0).abs() < 0.05, "{rate}");
    assert!(e.toml.contains("--tau-drift boom="), "{}", e.toml);
    let load = sylva::data::LoadOptions {
        tau_drift: vec![("boom".into(), rate)],
        ..Default::default()
    };
    let again = diagnose_csv(&m, &csv, &load);
    assert!(again.effects.is_empty(), "{:?}", again.effects);
}

/// A torque column reading 4 % high (a calibration error, not physics) is
/// found as such at its coordinate, not spread over offset and armature;
/// loading with the reported gain leaves nothing to find.
#[test]
fn torque_channel_gain_found_and_undone_by_loading_with_it() {
    let m = feric();
    let csv = record(&m, &Record::default());
    let csv = edit_tau(&csv, |h, _, v| {
        let g = if h == "tau.boom" { 1.04 } else { 1.0 };
        v.iter().map(|x| g * x).collect()
    });
    let load = |g| sylva::data::LoadOptions {
        tau_gain: vec![("boom".into(), g)],
        ..Default::default()
    };
    let (kind, at) = ("tau_gain", Some("boom"));
    assert_found_and_undone_by_loading(&m, &csv, kind, at, "gain", 1.04, "--tau-gain boom=", load);
}

/// The boom's torque column reads 4 % of the stick's force as well (a
/// calibration matrix with an off-diagonal term; eighth blind round, where
/// it came out as a boom gain of 1.021 and a joint spring, 1.39× the
/// floor): found as cross-talk from the stick, at the boom; loading with
/// it leaves nothing to find.
#[test]
fn torque_crosstalk_found_and_undone_by_loading_with_it() {
    let m = feric();
    let csv = record(&m, &Record::default());
    let csv = edit_columns(&csv, |h, cols| {
        let at = |name: &str| h.iter().position(|x| x == name).expect(name);
        let stick = cols[at("tau.stick")].clone();
        for (v, s) in cols[at("tau.boom")].iter_mut().zip(stick) {
            *v += 0.04 * s;
        }
    });
    let load = |c| sylva::data::LoadOptions {
        tau_crosstalk: vec![("boom".into(), "stick".into(), c)],
        ..Default::default()
    };
    let (kind, at) = ("tau_crosstalk", Some("boom"));
    assert_found_and_undone_by_loading(
        &m,
        &csv,
        kind,
        at,
        "crosstalk_from_stick",
        0.04,
        "--tau-crosstalk boom:stick=",
        load,
    );
}

/// Torque columns logged 8 ms late: one delay shared by the channels, found
/// with the truth inside its interval; loading with it leaves nothing.
#[test]
fn torque_delay_found_and_undone_by_loading_with_it() {
    let m = feric();
    let csv = record(&m, &Record::default());
    let delay = 0.008;
    let csv = edit_tau(&csv, |_, t, v| {
        // v(t − delay) by linear interpolation between the rows
        let dt = t[1] - t[0];
        (0..v.len())
            .map(|k| {
                let p = ((t[k] - delay - t[0]) / dt).max(0.0);
                let i = (p.floor() as usize).min(v.len() - 2);
                let w = p - i as f64;
                v[i] * (1.0 - w) + v[i + 1] * w
            })
            .collect()
    });
    let load = |d| sylva::data::LoadOptions {
        tau_delay: d,
        ..Default::default()
    };
    // a delay, not the lag of the same first-order regressor
    let r = assert_found_and_undone_by_loading(
        &m,
        &csv,
        "tau_delay",
        None,
        "delay",
        delay,
        "--tau-delay",
        load,
    );
    assert_at_floor(&r);
}

/// A slew drive whose encoder sits on the motor side of a compliant drive
/// (stiffness K): the recorded swing angle leads the link by τ/K. Found as
/// a drive compliance with 1/K inside its interval and nothing else (before
/// the catalog had it: spurious payloads, gains and slopes); loading with
/// the reported compliance leaves nothing to find.
#[test]
fn drive_compliance_found_and_undone_by_loading_with_it() {
    let m = feric();
    let csv = record(&m, &Record::default());
    let compliance = 1.0 / 2.0e7;
    let csv = read_at_the_drive(&csv, "swing", compliance);
    let load = |c| sylva::data::LoadOptions {
        joint_compliance: vec![("swing".into(), c)],
        ..Default::default()
    };
    let (kind, at, flag) = (
        "drive_compliance",
        Some("swing"),
        "--joint-compliance swing=",
    );
    let r = assert_found_and_undone_by_loading(
        &m,
        &csv,
        kind,
        at,
        "compliance",
        compliance,
        flag,
        load,
    );
    assert_at_floor(&r);
}

/// Torque sensors read through a first-order filter (T = 20 ms, the exact
/// response to the recorded torque held linear between samples): found as
/// a lag, not a delay (the two differ at second order), with T inside its
/// interval; loading with it leaves nothing.
#[test]
fn torque_sensor_lag_found_as_a_lag_and_undone_by_loading_with_it() {
    let m = feric();
    let csv = record(&m, &Record::default());
    let tc = 0.02;
    let csv = edit_tau(&csv, |_, t, x| first_order_lag(t, x, tc));
    let load = |t| sylva::data::LoadOptions {
        tau_lag: t,
        ..Default::default()
    };
    let r = assert_found_and_undone_by_loading(
        &m,
        &csv,
        "tau_lag",
        None,
        "time_constant",
        tc,
        "--tau-lag",
        load,
    );
    assert_at_floor(&r);
}

/// Regression (another engine's data: Pinocchio, `benches/independent/
/// record.py --effect payload:head:500:1.6,0.3,0 --trajectory-seed 22
/// --seed 2`, decimated to 100 Hz; the tyre preload stays nominal and the
/// Hooke joint swings through more than a turn): the selection was
/// weighted by the nominal model's noise floor, whose filtering-bias part
/// lacks the heavy payload's; the excess took a spurious payload on the
/// pin, which pulled the head's to 360 kg and left every coordinate 6-40x
/// its floor. The selection is now re-run weighted by the floor of the
/// model with the effects found.
#[test]
fn heavy_payload_on_a_spinning_hooke_joint_found_alone() {
    let nominal = feric();
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/independent/feric8_head_payload_hooke_spinning.csv"
    );
    let go = |reweight: bool| {
        let opts = DiagnoseOptions {
            reweight,
            ..Default::default()
        };
        diagnose_file(&nominal, path.as_ref(), &Default::default(), &opts)
    };
    let r = go(true);
    let payloads: Vec<_> = r.effects.iter().filter(|e| e.kind == "payload").collect();
    assert_eq!(payloads.len(), 1, "{:?}", r.effects);
    assert_head_payload(payloads[0], 500.0, [1.6, 0.3, 0.0]);
    assert_at_floor(&r);
    // Without the re-weighting this recording showed the bug until the
    // link-geometry candidates (session 8) came: with them in the catalog
    // the unweighted selection no longer takes the pin payload here, so it
    // is no witness of the fix any more; both runs must now be right.
    let old = go(false);
    let payloads: Vec<_> = old.effects.iter().filter(|e| e.kind == "payload").collect();
    assert_eq!(payloads.len(), 1, "{:?}", old.effects);
    assert_head_payload(payloads[0], 500.0, [1.6, 0.3, 0.0]);
}

/// Regression (another engine's data: nearly hard-sign friction): with the
/// model's Coulomb smoothing (0.01 rad/s) against a truth of 0.001 the fit
/// traded Coulomb for viscous friction and the viscous interval missed
/// the truth (19 365 [18 733, 19 997] for 20 000). The smoothing of a new
/// Coulomb friction is now estimated with it; the TOML gets it.
#[test]
fn sharp_coulomb_friction_found_with_its_smoothing() {
    let nominal = feric();
    let truth = with_boom_friction(&nominal, Some(0.001));
    let r = run(&truth, &nominal, &Record::default());
    let c = effect_covering(&r, "coulomb", "boom", "coulomb", 3000.0);
    assert_eq!(c.settings.get("coulomb_smoothing"), Some(&0.001), "{c:?}");
    assert!(c.toml.contains("coulomb_smoothing = 0.001"), "{}", c.toml);
    effect_covering(&r, "viscous", "boom", "viscous", 20000.0);
    assert_at_floor(&r);
}

/// Regression: without the Hooke-joint angles (a machine that does not
/// measure them) the zero-filled positions made every residual wrong and
/// the fit claimed a 29 rad sensor offset on the pin, a torque gain of 1.9
/// and a base stiffness change for plain boom friction. No effect may be
/// claimed; the verdict names the missing coordinates and the ways out.
#[test]
fn missing_positions_give_no_effect_and_say_why() {
    let nominal = feric();
    let truth = with_boom_friction(&nominal, None);
    let csv = record(&truth, &Record::default());
    // drop the q.pin and q.head columns
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| header[i] != "q.pin" && header[i] != "q.head")
        .collect();
    let mut cut = keep
        .iter()
        .map(|&i| header[i])
        .collect::<Vec<_>>()
        .join(",")
        + "\n";
    for l in lines {
        let v: Vec<&str> = l.split(',').collect();
        cut += &(keep.iter().map(|&i| v[i]).collect::<Vec<_>>().join(",") + "\n");
    }
    let r = diagnose_csv(&nominal, &cut, &Default::default());
    assert!(r.effects.is_empty(), "{:?}", r.effects);
    assert!(
        r.verdict.contains("no positions for pin, head") && r.verdict.contains("--variant"),
        "{}",
        r.verdict
    );
}

/// Regression: `--apply` read an existing `[base]` per-coordinate entry as a
/// float only, so an integer the user wrote (`offset = { pitch = 5 }`) was
/// taken as 0 and replaced by the fitted delta alone. The edited model must
/// hold the user's 5 N·m plus the delta (checked on the joint forces).
#[test]
fn apply_adds_to_an_integer_base_entry_the_user_wrote() {
    use sylva::diagnose::{EffectKind, Estimated, apply_to_toml};
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml");
    let text = std::fs::read_to_string(path).expect("feric.toml").replacen(
        "[base]\n",
        "[base]\noffset = { pitch = 5 }\n",
        1,
    );
    let nominal = feric();
    let e = Estimated {
        kind: Some(EffectKind::BaseOffset),
        target: "base".into(),
        names: vec!["offset_pitch".into()],
        values: vec![-1000.0],
        cov: vec![vec![0.0]],
        setting: None,
        take_up_s: None,
        shape: Vec::new(),
    };
    let edited = apply_to_toml(&text, &nominal, std::slice::from_ref(&e)).expect("applies");
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("m.toml");
    std::fs::write(&p, &edited).expect("write");
    let d = sylva_codegen::Dynamics::new(sylva_codegen::load_machine(&p).expect("parses"));
    let pitch = nominal
        .joints
        .iter()
        .position(|j| j.name == "pitch")
        .expect("pitch");
    let d0 = sylva_codegen::Dynamics::new(nominal);
    let z = vec![0.0; d.dof()];
    let df = d.joint_forces(&z, &z)[pitch] - d0.joint_forces(&z, &z)[pitch];
    assert!(
        (df - (5.0 - 1000.0)).abs() < 1e-6,
        "pitch offset {df}\n{edited}"
    );
}

/// Another engine's compliant slew drive (Pinocchio, `benches/independent/
/// record.py --effect flex:swing:4.0e7:2.0e4:180 --effect viscous:boom:15000
/// --duration 12 --rate 200 --noise-q 2e-5 --noise-tau 0.003 --seed 41
/// --trajectory-seed 17`): the motor drives a 180 kg·m² drive inertia that
/// meets the swing through a spring of 4·10⁷ N·m/rad and a damper, and the
/// angle channel reads the motor side, so the drive's dynamics is in the
/// data, not only the quasi-static twist the catalog assumes. Before the
/// catalog had the effect, a blind recording like this one gave five
/// spurious effects and residuals 2–15× the floor. Now: the compliance
/// within 5 % (the drive inertia the model lacks biases it by ~3 %), the
/// boom friction inside its interval, nothing else, every coordinate
/// within the stopping ratio.
#[test]
fn compliant_slew_drive_of_another_engine_found() {
    let r = diagnose_independent("feric8_swing_drive_compliance.csv");
    let kinds: Vec<(&str, Option<&str>)> = r
        .effects
        .iter()
        .map(|e| (e.kind.as_str(), e.coordinate.as_deref()))
        .collect();
    assert_eq!(
        kinds,
        [
            ("drive_compliance", Some("swing")),
            ("viscous", Some("boom"))
        ],
        "{:?}",
        r.effects
    );
    let k = r.effects[0].parameters["stiffness"].value;
    assert!((k / 4.0e7 - 1.0).abs() < 0.05, "stiffness {k}");
    let b = &r.effects[1].parameters["viscous"];
    assert!(b.ci95[0] <= 15000.0 && 15000.0 <= b.ci95[1], "{b:?}");
    assert!(
        r.coordinates
            .iter()
            .all(|c| !c.used || c.rms_after <= 1.5 * c.noise_floor),
        "{:?}",
        r.coordinates
    );
}

/// Regression: the same compliant slew drive at 100 Hz (every other row),
/// where the Hooke joint's fast swings leave the head near the stopping
/// ratio, also took a small boom payload, a base stiffness scale and a boom
/// torque gain, each explaining under 2 % with intervals that include no
/// change. Such small effects are now rejected (not needed by the residual,
/// or not established by the data).
#[test]
fn small_effects_not_established_by_the_data_are_rejected() {
    let nominal = feric();
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/independent/feric8_swing_drive_compliance.csv"
    );
    let text = std::fs::read_to_string(path).expect("recording");
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let mut csv = lines.next().expect("header").to_string() + "\n";
    for l in lines.step_by(2) {
        csv += l;
        csv.push('\n');
    }
    let r = diagnose_csv(&nominal, &csv, &Default::default());
    let kinds: Vec<(&str, Option<&str>)> = r
        .effects
        .iter()
        .map(|e| (e.kind.as_str(), e.coordinate.as_deref()))
        .collect();
    assert_eq!(
        kinds,
        [
            ("drive_compliance", Some("swing")),
            ("viscous", Some("boom"))
        ],
        "{:?}",
        r.effects
    );
    let k = &r.effects[0].parameters["stiffness"];
    assert!(k.ci95[0] <= 4.0e7 && 4.0e7 <= k.ci95[1], "{k:?}");
    // the data still holds the small boom payload to reject (else regenerate it)
    assert!(
        r.rejected.iter().any(|x| x.kind == "payload"
            && x.coordinate == "boom"
            && x.reason.contains("explains")
            || x.reason.contains("not established")),
        "{:?}",
        r.rejected
    );
}

/// Regression (third blind round; Pinocchio, `benches/independent/record.py
/// --rate 120 --duration 35 --noise-q 6e-05 --noise-tau 0.006 --seed 29
/// --trajectory-seed 41 --effect tyre:1.8:-1.1:0.7 --effect
/// lowpass_tau:0.012 --effect offset_q:stick:0.018`, its first 20 s): the
/// 12 ms torque-sensor lag explained under 1 % of a residual the soft tyre
/// dominated, and with a systematic interval that included no change it was
/// dropped as not established, leaving the actuated joints 10-13x their
/// floor. A small effect is dropped that way only when the residual hardly
/// changes without it. Its interval was that wide because the refinement of
/// the sensor offset re-estimated the delay on data not corrected for it.
#[test]
fn small_but_needed_torque_lag_next_to_a_soft_tyre_is_kept() {
    let r = diagnose_independent("feric8_soft_tyre_tau_lag_stick_offset.csv");
    let timing = r
        .effects
        .iter()
        .find(|e| e.kind == "tau_lag" || e.kind == "tau_delay")
        .unwrap_or_else(|| panic!("{:?}\n{:?}", r.effects, r.rejected));
    let p = timing
        .parameters
        .get("time_constant")
        .or_else(|| timing.parameters.get("delay"))
        .expect("a timing parameter");
    // its interval: refining the sensor offset had added the whole delay
    // again on every pass in the systematic fits ([-57, 82] ms)
    assert!(p.ci95[0] <= 0.012 && 0.012 <= p.ci95[1], "{p:?}");
    assert!(p.ci95[1] - p.ci95[0] < 0.2 * p.value, "{p:?}");
    let tyre = r
        .effects
        .iter()
        .find(|e| e.kind == "tyre_stiffness")
        .unwrap_or_else(|| panic!("{:?}", r.effects));
    assert_eq!(tyre.link.as_deref(), Some("front_right"));
    let offset = r
        .effects
        .iter()
        .find(|e| e.kind == "sensor_offset")
        .unwrap_or_else(|| panic!("{:?}", r.effects));
    let p = &offset.parameters["sensor_offset"];
    assert!(p.ci95[0] <= 0.018 && 0.018 <= p.ci95[1], "{p:?}");
    assert_at_floor(&r);
}

/// The response of a first-order lag of time constant `tc` to `x` held
/// linear between the samples `t` (exact), starting settled at x[0].
fn first_order_lag(t: &[f64], x: &[f64], tc: f64) -> Vec<f64> {
    let h = t[1] - t[0];
    let decay = (-h / tc).exp();
    let mut y = vec![x[0]; x.len()];
    for k in 0..x.len() - 1 {
        let s = (x[k + 1] - x[k]) / h;
        y[k + 1] = x[k + 1] - tc * s + (y[k] - x[k] + tc * s) * decay;
    }
    y
}

/// Not only FERIC's slew drive: the prismatic drive of a three-joint arm on
/// a slope (a passive wrist with Coulomb and Stribeck friction hangs from
/// it), its position read at a compliant drive's far side (m/N).
/// A link length error on another machine (spring_arm: a spring–damper
/// hinge, a passive wrist with every friction term, a prismatic drive; on
/// a slope): the wrist 1.26 m out instead of 1.2 (its DH `a`).
#[test]
fn link_length_found_on_another_machine() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/models/spring_arm.toml");
    let text = std::fs::read_to_string(path).expect("spring_arm.toml");
    assert_eq!(text.matches("\na = 1.2\n").count(), 1);
    let truth =
        sylva_codegen::parse_machine(&text.replace("\na = 1.2\n", "\na = 1.26\n"), "t.toml")
            .expect("parses");
    let nominal = sylva_codegen::parse_machine(&text, "m.toml").expect("parses");
    let rec = Record {
        amplitude: 0.2,
        ..Default::default()
    };
    let r = diagnose_csv(&nominal, &record(&truth, &rec), &Default::default());
    assert_first(&r, "link_length", "wrist", "a", 1.26);
    assert_at_floor(&r);
}

#[test]
fn prismatic_drive_compliance_found_on_another_machine() {
    let m = sylva_codegen::load_machine(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/models/spring_arm.toml"
    )))
    .expect("spring_arm parses");
    let rec = Record {
        amplitude: 0.2,
        ..Default::default()
    };
    let csv = record(&m, &rec);
    let compliance = 2.0e-3;
    let csv = read_at_the_drive(&csv, "extend", compliance);
    let r = diagnose_csv(&m, &csv, &Default::default());
    let e = r
        .effects
        .iter()
        .find(|e| e.kind == "drive_compliance")
        .unwrap_or_else(|| panic!("{:?}", r.effects));
    assert_eq!(e.coordinate.as_deref(), Some("extend"));
    let c = &e.parameters["compliance"];
    assert!(c.ci95[0] <= compliance && compliance <= c.ci95[1], "{c:?}");
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    assert!(e.toml.contains("N/m"), "{}", e.toml);
    assert_at_floor(&r);
}

/// Regression (fourth blind round): a load on the chassis. The base body
/// was not a payload candidate ("confounded with preload"), so 1500 kg at
/// (−1.5, 0.3, 0.5) m left bounce, pitch, roll and swing 2–8× their floor
/// behind a base offset and a 671 kg "payload" on the swing link. Pinocchio,
/// `benches/independent/record.py --rate 100 --duration 25 --noise-q 4.3e-05
/// --noise-tau 0.0013 --seed 973 --trajectory-seed 768 --effect
/// payload:roll:1500:-1.5,0.3,0.5` (the tyre preload of the nominal
/// machine: the base offset takes its change). The TOML names the body
/// `base`.
#[test]
fn chassis_payload_of_another_engine_found_on_the_base_body() {
    let r = diagnose_independent("feric8_chassis_payload.csv");
    let p = r
        .effects
        .iter()
        .find(|e| e.kind == "payload")
        .unwrap_or_else(|| panic!("{:?}", r.effects));
    assert_eq!(p.link.as_deref(), Some("base"), "{p:?}");
    let mass = p.parameters["mass"].value;
    assert!((mass / 1500.0 - 1.0).abs() < 0.05, "mass {mass}");
    for (axis, truth) in [("x", -1.5), ("y", 0.3)] {
        let c = p.parameters[&format!("com_{axis}")].value;
        assert!((c - truth).abs() < 0.1, "com_{axis} {c}");
    }
    assert!(p.toml.contains("link = \"base\""), "{}", p.toml);
    assert_at_floor(&r);
}

/// The model's gravity 2 % off (a wrong `g`, or every weight off alike),
/// recorded by another engine (Pinocchio, `record.py --duration 20
/// --effect gravity:0.98 --trajectory-seed 11`, its first 10 s; the tyre
/// preload of the nominal machine, which the base offset takes). Without
/// `gravity_scale` five spurious effects left every coordinate above its
/// floor.
#[test]
fn gravity_magnitude_of_another_engine_found() {
    let r = diagnose_independent("feric8_gravity_0.98.csv");
    let g = r
        .effects
        .iter()
        .find(|e| e.kind == "gravity_scale")
        .unwrap_or_else(|| panic!("{:?}", r.effects));
    let s = &g.parameters["scale"];
    assert!(s.ci95[0] <= 0.98 && 0.98 <= s.ci95[1], "{s:?}");
    assert!(g.toml.contains("g = 9.61"), "{}", g.toml);
    assert!(r.effects.len() <= 2, "{:?}", r.effects);
    assert_at_floor(&r);
}

/// A gravity scale found on sylva's own recording resolves through the TOML
/// `--apply` writes (`[gravity] g`) to the machine the refit used, which
/// has the truth's gravity.
#[test]
fn gravity_scale_found_and_applied() {
    use sylva::diagnose::{apply_to_machine, apply_to_toml};
    let nominal = feric();
    let mut truth = nominal.clone();
    truth.gravity = truth.gravity.map(|g| g * 1.015);
    let r = run(&truth, &nominal, &Record::default());
    let g = r
        .effects
        .iter()
        .find(|e| e.kind == "gravity_scale")
        .unwrap_or_else(|| panic!("{:?}", r.effects));
    let s = &g.parameters["scale"];
    assert!(s.ci95[0] <= 1.015 && 1.015 <= s.ci95[1], "{s:?}");
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    assert_at_floor(&r);
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml");
    let text = std::fs::read_to_string(path).expect("feric.toml");
    let edited =
        apply_to_toml(&text, &nominal, std::slice::from_ref(g.estimate())).expect("applies");
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("m.toml");
    std::fs::write(&p, &edited).expect("write");
    let from_toml = sylva_codegen::load_machine(&p).expect("edited TOML parses");
    let mut fitted = nominal.clone();
    apply_to_machine(&mut fitted, g.estimate());
    let want = nominal.gravity[2] * s.value;
    for m in [&from_toml, &fitted] {
        assert!(
            (m.gravity[2] - want).abs() < 1e-4,
            "{:?} vs {want}",
            m.gravity
        );
    }
}

/// Regression (fifth blind round): a 707.8 kg log picked up by the head
/// halfway through the record (Pinocchio; see the file's first line). No
/// constant effect fits both parts, and the report said only "no catalog
/// effect explains the residual", 130–700× the floor everywhere. It must
/// name the change, its time and the load (`payload_change`); the part
/// after it, loaded with `--from`, gives the payload.
#[test]
fn load_picked_up_during_the_record_is_named_and_found_after_it() {
    let r = diagnose_independent("feric8_head_payload_picked_up.csv");
    assert!(
        r.verdict.contains("changed during the record"),
        "{}",
        r.verdict
    );
    let change = r
        .effects
        .iter()
        .find(|e| e.kind == "payload_change" && e.link.as_deref() == Some("head"))
        .unwrap_or_else(|| panic!("{:?}", r.effects));
    // picked up over 0.59 s from t = 8.64 s (a raised cosine): found with
    // its length, which leaves the whole record at its floor (a step left
    // 2.5-3.8x on six coordinates, in the window of the pick-up)
    let (at, over) = (change.settings["from_s"], change.settings["take_up_s"]);
    assert!((8.5..8.75).contains(&at), "{change:?}");
    assert!((0.45..0.85).contains(&over), "{change:?}");
    assert_at_floor(&r);
    let mass = change.parameters["mass"].value;
    assert!((mass / 707.8 - 1.0).abs() < 0.02, "mass {mass}");
    assert!(
        (change.parameters["com_x"].value - 1.28).abs() < 0.05,
        "{change:?}"
    );
    // a recording effect: nothing for the model's TOML
    assert!(
        change.toml.starts_with("# not a model change"),
        "{}",
        change.toml
    );
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/independent/feric8_head_payload_picked_up.csv");
    let load = sylva::data::LoadOptions {
        from: Some(9.5),
        ..Default::default()
    };
    let after = diagnose_file(&feric(), &path, &load, &Default::default());
    let p = after
        .effects
        .iter()
        .find(|e| e.kind == "payload" && e.link.as_deref() == Some("head"))
        .unwrap_or_else(|| panic!("{:?}", after.effects));
    let mass = p.parameters["mass"].value;
    assert!((mass / 707.8 - 1.0).abs() < 0.02, "mass {mass}");
    assert!((p.parameters["com_x"].value - 1.28).abs() < 0.05, "{p:?}");
    assert_at_floor(&after);
}

/// Viscous friction of `[one way, the other]` on `coord` found as its mean
/// and half-difference, and a torque delay whose interval holds `delay`.
fn assert_viscous_by_direction_and_delay(r: &Report, coord: &str, by: [f64; 2], delay: f64) {
    effect_covering(r, "viscous", coord, "viscous", 0.5 * (by[0] + by[1]));
    effect_covering(
        r,
        "viscous_asymmetry",
        coord,
        "viscous_asymmetry",
        0.5 * (by[0] - by[1]),
    );
    let d = r
        .effects
        .iter()
        .find(|e| e.kind == "tau_delay")
        .map(|e| &e.parameters["delay"])
        .unwrap_or_else(|| panic!("{:?}", r.effects));
    assert!(d.ci95[0] <= delay && delay <= d.ci95[1], "{d:?}");
}

/// Regression (fifth blind round): swing viscous friction of 32070 N·m·s/rad
/// one way and 7178 the other (a circuit throttled more one way), with a
/// 14.6 ms torque delay (Pinocchio; the file's first line). Before
/// `viscous_asymmetry` the mean and the delay were found with a spurious
/// swing offset, the swing 10× its floor.
#[test]
fn direction_dependent_viscous_friction_of_another_engine_found() {
    let r = diagnose_independent("feric8_swing_asymmetric_viscous_tau_delay.csv");
    assert_viscous_by_direction_and_delay(&r, "swing", [32070.0, 7178.0], 0.0146);
    assert_eq!(r.effects.len(), 3, "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Regression (fourth blind round): a torque-channel gain next to a model
/// effect. The gain's column is the nominal model's τ; with a 577 kg head
/// payload it missed their cross term (0.012 of the payload's boom torque)
/// and came out 0.9835 [0.9833, 0.9837] for 0.9878, the boom 15× its
/// floor. Recording and model effects found together are now refined like
/// nonlinear ones. Pinocchio (feric5), `record.py --rate 500 --duration 12
/// --noise-q 3.2e-05 --noise-tau 0.0019 --seed 480 --trajectory-seed 778
/// --effect scale_tau:boom:0.9878 --effect payload:head:577.3:0.9,0.1,0
/// --effect viscous:boom:15841.7`, its first 8 s.
#[test]
fn torque_gain_next_to_a_payload_estimated_around_it() {
    let r = diagnose_feric5(
        "feric5_boom_gain_head_payload_viscous.csv",
        &Default::default(),
    );
    effect_covering(&r, "tau_gain", "boom", "gain", 0.9878);
    effect_covering(&r, "viscous", "boom", "viscous", 15841.7);
    let p = r
        .effects
        .iter()
        .find(|e| e.kind == "payload")
        .unwrap_or_else(|| panic!("{:?}", r.effects));
    let mass = &p.parameters["mass"];
    assert!((mass.value / 577.3 - 1.0).abs() < 0.01, "{mass:?}");
    // the refinement keeps the point mass's covariance (a correction's own,
    // of a mass change near 0, gave the COM intervals of ±40 m)
    let cx = &p.parameters["com_x"];
    assert!(cx.ci95[1] - cx.ci95[0] < 0.05, "{cx:?}");
    assert_at_floor(&r);
}

/// A boom torque channel whose gain changes along the stroke, 1 + 0.12 q
/// (a cylinder's lever arm converted wrongly), with stick viscous friction
/// of 20 000, recorded by another engine (Pinocchio, feric5; the command
/// is the file's first line). A constant `tau_gain` had taken its mean,
/// 0.973, and left the boom 14× its floor; the sixth blind round's boom gain
/// 1 + 0.142 q was taken as a head mass.
#[test]
fn torque_gain_changing_along_the_stroke_found_by_another_engine() {
    let r = diagnose_feric5(
        "feric5_boom_gain_slope_stick_viscous.csv",
        &Default::default(),
    );
    let e = effect_covering(&r, "tau_gain_slope", "boom", "gain_slope", 0.12);
    assert!(e.toml.contains("--tau-gain-slope boom=0.1"), "{}", e.toml);
    effect_covering(&r, "viscous", "stick", "viscous", 20000.0);
    assert_eq!(r.effects.len(), 2, "{:?}", r.effects);
    assert_at_floor(&r);
    // loaded with the flag the report gives, only the friction is left
    let load = sylva::data::LoadOptions {
        tau_gain_slope: vec![("boom".into(), e.parameters["gain_slope"].value)],
        ..Default::default()
    };
    let r = diagnose_feric5("feric5_boom_gain_slope_stick_viscous.csv", &load);
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    effect_covering(&r, "viscous", "stick", "viscous", 20000.0);
    assert_at_floor(&r);
}

/// Sixth blind round, case 2, recreated (its recording is lost): a pin
/// link 0.115 m short (the URDF's pin joint at x = 4.885, not 5) and the
/// boom torque read with a gain 1 + 0.142 q, feric5 on another engine.
/// The blind case had been taken as a head mass change, 3.3× the floor
/// left; with `tau_gain_slope` the length and the gain come out together.
#[test]
fn short_pin_link_next_to_a_stroke_dependent_gain() {
    let r = diagnose_feric5("feric5_pin_short_boom_gain_slope.csv", &Default::default());
    effect_covering(&r, "link_length", "pin", "a", 4.885);
    effect_covering(&r, "tau_gain_slope", "boom", "gain_slope", 0.142);
    assert_eq!(r.effects.len(), 2, "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Sixth blind round, case 5, recreated (its recording is lost): a boom
/// balance spring (45 000 N·m/rad about -0.25 rad), swing Coulomb friction
/// of 3000 and the torque sensors read through a 12 ms first-order
/// low-pass, at 100 Hz on another engine. The blind case had no catalog
/// entry for the spring (taken as other effects). At 100 Hz a 12 ms lag
/// and a 12 ms delay differ by (ωT)²/2 ≈ 10⁻³ in the band: either is a
/// right reading, with the note that says the data cannot tell them apart.
#[test]
fn balance_spring_next_to_friction_and_a_sensor_lowpass() {
    let r = diagnose_independent("feric8_boom_balance_spring_swing_coulomb_tau_lowpass.csv");
    effect_covering(&r, "joint_spring", "boom", "spring_stiffness", 45000.0);
    effect_covering(&r, "joint_spring", "boom", "spring_rest", -0.25);
    effect_covering(&r, "coulomb", "swing", "coulomb", 3000.0);
    let timing = r
        .effects
        .iter()
        .find(|e| e.kind == "tau_delay" || e.kind == "tau_lag")
        .unwrap_or_else(|| panic!("{:?}", r.effects));
    let t = timing
        .parameters
        .values()
        .next()
        .expect("a parameter")
        .value;
    assert!((t / 0.012 - 1.0).abs() < 0.05, "{timing:?}");
    if timing.kind == "tau_delay" {
        assert!(
            r.notes.iter().any(|n| n.contains("cannot tell them apart")),
            "{:?}",
            r.notes
        );
    }
    assert_eq!(r.effects.len(), 3, "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Another engine's Stribeck friction (third blind round; Pinocchio,
/// `benches/independent/record.py --rate 250 --duration 25 --noise-q 3e-05
/// --noise-tau 0.004 --seed 11 --trajectory-seed 23 --effect
/// stribeck:boom:2500:4200:0.04 --effect payload:head:450:1.2,0,0.1 --effect
/// delay_tau:0.009`, its first 14 s): the Stribeck velocity is estimated
/// with the friction, every linear effect refitted on a grid 1.2x apart;
/// the selection's grid (0.02, 0.05, 0.1, 0.2, picked by correlation with
/// the whole residual) gave 0.02 and a break-away excess of 7400 N·m.
#[test]
fn stribeck_velocity_of_another_engine_estimated_with_the_friction() {
    let r = diagnose_independent("feric8_boom_stribeck_head_payload_tau_delay.csv");
    let find = |kind: &str| {
        r.effects
            .iter()
            .find(|e| e.kind == kind)
            .unwrap_or_else(|| panic!("no {kind}: {:?}", r.effects))
    };
    let vs = find("stribeck").settings["stribeck_velocity"];
    assert!((0.025..=0.06).contains(&vs), "{vs}");
    let fc = find("coulomb").parameters["coulomb"].value;
    assert!((fc / 2500.0 - 1.0).abs() < 0.05, "{fc}");
    let mass = find("payload").parameters["mass"].value;
    assert!((mass / 450.0 - 1.0).abs() < 0.01, "{mass}");
    let d = &find("tau_delay").parameters["delay"];
    assert!(d.ci95[0] <= 0.009 && 0.009 <= d.ci95[1], "{d:?}");
    assert_at_floor(&r);
}

/// Regression (seventh blind round, case 7): stick viscous friction of
/// 20 000 N·m·s/rad one way and 7 000 the other, the boom's Coulomb level
/// growing with its load, all angle channels 4 ms late (Pinocchio; the
/// file's first line). Taken alone the asymmetry implied a negative
/// coefficient one way and was rejected, so velocity-squared damping, a
/// stick offset and a stick Coulomb level stood in for it (the stick 13×
/// its floor); now a slope or an asymmetry is tried with its companion.
/// The boom's friction, 900 N·m + 1.5 % of |τ|, had no catalog entry (the
/// boom stayed 12× its floor, named by a hint): now `coulomb_load`.
#[test]
fn direction_dependent_viscous_friction_is_not_taken_for_quadratic_damping() {
    let r = diagnose_independent("feric8_stick_asymmetric_viscous_boom_load_friction_q_delay.csv");
    // angles read 4 ms late: the torques lead them by 4 ms
    assert_viscous_by_direction_and_delay(&r, "stick", [20000.0, 7000.0], -0.004);
    assert!(
        !r.effects
            .iter()
            .any(|e| e.coordinate.as_deref() == Some("stick")
                && ["quadratic_damping", "coulomb", "offset"].contains(&e.kind.as_str())),
        "{:?}",
        r.effects
    );
    effect_covering(&r, "coulomb", "boom", "coulomb", 900.0);
    effect_covering(&r, "coulomb_load", "boom", "coulomb_load", 0.015);
    assert_eq!(r.effects.len(), 5, "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Regression (seventh blind round, case 1): boom Coulomb friction of
/// 4500 N·m one way and 1500 the other, with a stick torque channel whose
/// gain changes by 5 %/rad along the stroke. Tried with its companion, a
/// viscous pair took the boom first and fell to nothing once the Coulomb
/// level and the offset were in; an effect whose interval includes no
/// change and without which the residual hardly moves is now dropped
/// whatever its share at selection, its share handed to the effects on
/// the same coordinate.
///
/// Since session 11 the catalog has `coulomb_asymmetry` (4500 up and 1500
/// down is 3000·sign(q̇) + 1500·|sign(q̇)|): it and an offset at one joint
/// exclude each other (taken together, −1029 and 2498 stood in for a wrong
/// smoothing), and the smoothing is estimated with a stick gain slope in
/// the fit (the refit had no gain-slope column without a gain, so the
/// estimation gave up and left the boom 2× its floor).
#[test]
fn direction_dependent_coulomb_friction_is_a_level_and_an_asymmetry() {
    let r = diagnose_independent("feric8_boom_asymmetric_coulomb_stick_gain_slope.csv");
    effect_covering(&r, "coulomb", "boom", "coulomb", 3000.0);
    effect_covering(&r, "coulomb_asymmetry", "boom", "coulomb_asymmetry", 1500.0);
    effect_covering(&r, "tau_gain_slope", "stick", "gain_slope", 0.05);
    assert!(
        !r.effects.iter().any(|e| e.kind.starts_with("viscous")),
        "{:?}",
        r.effects
    );
    assert_eq!(r.effects.len(), 3, "{:?}", r.effects);
    assert_at_floor(&r);
    let explained: f64 = r.effects.iter().map(|e| e.explained_fraction).sum();
    assert!(explained <= 1.0 + 1e-9, "{explained}");
}

/// Regression (seventh blind round, case 5): a 450 kg log gripped by the
/// head at t = 17 s (over 0.8 s), one tyre 25 % soft and swing Coulomb
/// friction of 2500 N·m, at 100 Hz with the round's highest noise
/// (Pinocchio; the file's first line). With constant effects only, seven
/// were fitted (tyre 0.79, base stiffness, a pillar tilt, offsets, a link
/// offset, a drift), 20× the floor everywhere, and nothing named the load.
#[test]
fn load_picked_up_next_to_a_soft_tyre_and_friction_is_found_as_a_change() {
    let r = diagnose_independent("feric8_head_load_picked_up_soft_tyre_swing_coulomb.csv");
    assert!(
        r.verdict.contains("changed during the record"),
        "{}",
        r.verdict
    );
    effect_covering(&r, "tyre_stiffness", "rear_left", "scale", 0.75);
    effect_covering(&r, "payload_change", "head", "mass", 450.0);
    let change = effect_covering(&r, "payload_change", "head", "com_x", 1.2);
    // gripped over 17-17.8 s: the middle of the change
    let (at, over) = (change.settings["from_s"], change.settings["take_up_s"]);
    assert!((17.2..17.6).contains(&(at + 0.5 * over)), "{change:?}");
    assert!((0.4..1.2).contains(&over), "{change:?}");
    effect_covering(&r, "coulomb", "swing", "coulomb", 2500.0);
    assert_eq!(r.effects.len(), 3, "{:?}", r.effects);
}

/// Regression (eighth blind round, case 7, Pinocchio, trimmed to 20 s): the
/// boom channel reads τ_boom + 0.04 τ_stick next to swing Coulomb friction
/// of 1800 N·m. It came out as a boom torque gain of 1.021 and a spurious
/// boom spring, 1.39× the floor; it is cross-talk from the stick.
#[test]
fn crosstalk_between_torque_channels_found_by_another_engine() {
    let nominal = feric().variant("feric3").expect("feric3");
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/independent/feric3_boom_crosstalk_from_stick_swing_coulomb.csv");
    let r = diagnose_file(&nominal, &path, &Default::default(), &Default::default());
    effect_covering(&r, "tau_crosstalk", "boom", "crosstalk_from_stick", 0.04);
    effect_covering(&r, "coulomb", "swing", "coulomb", 1800.0);
    assert_eq!(r.effects.len(), 2, "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Regression (eighth blind round, case 8, Pinocchio, trimmed to 14 s):
/// stick Coulomb friction max(0, 2000 + 5000 q) over a stroke where it stays
/// positive. The slope was rejected as negative at the stick's −90° limit
/// (Coulomb 2184 and a spurious pin payload, 2.6× the floor); the TOML now
/// holds the level at zero where the line turns negative.
#[test]
fn stroke_dependent_friction_negative_at_a_limit_found_by_another_engine() {
    let r = diagnose_independent("feric8_stick_coulomb_along_the_stroke.csv");
    effect_covering(&r, "coulomb", "stick", "coulomb", 2000.0);
    effect_covering(&r, "coulomb_slope", "stick", "coulomb_slope", 5000.0);
    assert_eq!(r.effects.len(), 2, "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Regression (eighth blind round, case 5, Pinocchio, trimmed to 10 s): a
/// swing drive's cogging, 2500 sin(2π q/0.2 + 0.7) N·m. There was no
/// catalog entry, only the hint "periodic in q of swing with a period of
/// 0.2096", 31× the floor left; it is a ripple with that period and phase.
#[test]
fn cogging_of_another_engine_found_as_a_ripple() {
    let r = diagnose_feric5("feric5_swing_cogging.csv", &Default::default());
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    let e = effect_covering(&r, "ripple", "swing", "ripple_amplitude", 2500.0);
    assert!(
        (e.settings["ripple_period"] / 0.2 - 1.0).abs() < 2e-3,
        "{e:?}"
    );
    let phase = e.parameters["ripple_phase_deg"].value;
    assert!((phase - 0.7f64.to_degrees()).abs() < 2.0, "{phase}");
    assert_at_floor(&r);
}

/// The TOML that `apply_to_toml` writes for a ripple resolves to the
/// machine the diagnosis applies in memory (keys in degrees on a revolute
/// joint), and the force is the fitted a sin(wq) + b cos(wq).
#[test]
fn applied_ripple_resolves_to_the_fitted_machine() {
    use sylva::diagnose::{EffectKind, Estimated, apply_to_machine, apply_to_toml};
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml");
    let text = std::fs::read_to_string(path).expect("feric.toml");
    let nominal = sylva_codegen::parse_machine(&text, "feric.toml").expect("parses");
    let (a, b, p) = (-700.0, 1200.0, 0.21);
    let e = Estimated {
        kind: Some(EffectKind::Ripple),
        target: "swing".into(),
        names: vec!["ripple_sin".into(), "ripple_cos".into()],
        values: vec![a, b],
        cov: vec![vec![0.0; 2]; 2],
        setting: Some(("ripple_period".into(), p)),
        take_up_s: None,
        shape: Vec::new(),
    };
    let edited = apply_to_toml(&text, &nominal, std::slice::from_ref(&e)).expect("applies");
    assert!(edited.contains("ripple_period_deg = "), "{edited}");
    let from_toml = sylva_codegen::parse_machine(&edited, "m.toml").expect("edited TOML parses");
    let mut fitted = nominal.clone();
    apply_to_machine(&mut fitted, &e);
    let at = nominal
        .joints
        .iter()
        .position(|j| j.name == "swing")
        .unwrap();
    let d0 = sylva_codegen::Dynamics::new(nominal);
    for q_swing in [0.0, 0.13, -0.41] {
        let mut q = vec![0.0; d0.dof()];
        let c = d0.free().iter().position(|&i| i == at).unwrap();
        q[c] = q_swing;
        let zero = vec![0.0; q.len()];
        let f = |m: &Machine| sylva_codegen::Dynamics::new(m.clone()).joint_forces(&q, &zero)[c];
        let w = std::f64::consts::TAU / p;
        let truth =
            d0.joint_forces(&q, &zero)[c] + a * (w * q_swing).sin() + b * (w * q_swing).cos();
        // the TOML holds six significant digits
        assert!(
            (f(&from_toml) - truth).abs() < 0.02,
            "{} vs {truth}",
            f(&from_toml)
        );
        assert!(
            (f(&fitted) - truth).abs() < 1e-9,
            "{} vs {truth}",
            f(&fitted)
        );
    }
}

/// Regression (ninth blind round, case 5, Pinocchio, trimmed to 10 s): the
/// boom torque channel clipped at +330 kN·m (a saturated transducer, two
/// stretches), stick viscous friction 16000 one way and 6000 the other.
/// The clipped stretches were residual no effect could take (boom 16.6×
/// the floor); they are now found and left out of the fit.
#[test]
fn a_clipped_torque_channel_is_left_out_of_the_fit() {
    let r = diagnose_feric5(
        "feric5_boom_channel_clipped_stick_asymmetric_viscous.csv",
        &Default::default(),
    );
    effect_covering(&r, "viscous", "stick", "viscous", 11000.0);
    effect_covering(
        &r,
        "viscous_asymmetry",
        "stick",
        "viscous_asymmetry",
        5000.0,
    );
    assert_eq!(r.effects.len(), 2, "{:?}", r.effects);
    assert_at_floor(&r);
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("`tau.boom` reads exactly 330000") && n.contains("clipped")),
        "{:?}",
        r.notes
    );
    // found on the values as read, whatever torque correction follows
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/independent/feric5_boom_channel_clipped_stick_asymmetric_viscous.csv");
    let model = sylva::InterpretedModel::from_machine(feric().variant("feric5").expect("feric5"));
    let load = sylva::data::LoadOptions {
        tau_delay: 0.002,
        tau_drift: vec![("boom".into(), 10.0)],
        ..Default::default()
    };
    let d = sylva::data::load_csv(&path, &model, &load).expect("loads");
    assert_eq!(d.clipped.len(), 2, "{:?}", d.clipped);
}

/// Regression (ninth blind round, case 3, Pinocchio): the logger's clock
/// 1.0101× its stamps (every q̈ 2 % low) beside swing Coulomb friction. The
/// inertia-like residual was taken as a 0.04 kg "payload" 230 m from the
/// head's frame (an inertia in disguise); a point mass farther out than
/// the machine reaches is no payload, and the clock is `time_scale`.
#[test]
fn a_fast_logger_clock_is_found_and_no_payload_lies_beyond_the_machine() {
    let nominal = feric().variant("feric3").expect("feric3");
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/independent/feric3_logger_clock_fast_swing_coulomb.csv");
    let r = diagnose_file(&nominal, &path, &Default::default(), &Default::default());
    for e in r.effects.iter().filter(|e| e.kind.starts_with("payload")) {
        let c = |k: &str| e.parameters.get(k).map_or(0.0, |p| p.value);
        let far = (c("com_x").powi(2) + c("com_y").powi(2) + c("com_z").powi(2)).sqrt();
        assert!(far < 20.0, "{e:?}");
    }
    let fc = r
        .effects
        .iter()
        .find(|e| e.kind == "coulomb" && e.coordinate.as_deref() == Some("swing"))
        .unwrap_or_else(|| panic!("no swing Coulomb: {:?}", r.effects));
    assert!(
        (fc.parameters["coulomb"].value / 1800.0 - 1.0).abs() < 0.05,
        "{fc:?}"
    );
    let e = r
        .effects
        .iter()
        .find(|e| e.kind == "time_scale")
        .unwrap_or_else(|| panic!("no clock: {:?}", r.effects));
    let s = &e.parameters["time_scale"];
    assert!((s.value / 1.0101 - 1.0).abs() < 5e-4, "{e:?}");
    assert_eq!(r.effects.len(), 2, "{:?}", r.effects);
    assert_at_floor(&r);
    // loading with the correction leaves the friction alone
    let load = sylva::data::LoadOptions {
        time_scale: s.value,
        ..Default::default()
    };
    let r = diagnose_file(&nominal, &path, &load, &Default::default());
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    effect_covering(&r, "coulomb", "swing", "coulomb", 1800.0);
    assert_at_floor(&r);
}

/// Regression (ninth blind round, case 4): the boom's torque channel read
/// through a 10 ms first-order lag, the stick's through 4 ms, the swing's
/// on time, beside boom Coulomb friction of 2500 N·m (Pinocchio). One
/// delay shared by every channel made the swing worse and left the boom
/// and stick above their floors; each channel now has its own timing
/// candidate, and loading with the reported flags leaves the friction
/// alone.
#[test]
fn torque_channels_lagging_by_different_times_are_timed_one_by_one() {
    let file = "feric8_boom_and_stick_torque_lags_differ_boom_coulomb.csv";
    let r = diagnose_independent(file);
    effect_covering(&r, "coulomb", "boom", "coulomb", 2500.0);
    let timing = |coord: &str| {
        r.effects
            .iter()
            .find(|e| {
                ["tau_lag", "tau_delay"].contains(&e.kind.as_str())
                    && e.coordinate.as_deref() == Some(coord)
            })
            .unwrap_or_else(|| panic!("no timing of {coord}: {:?}", r.effects))
    };
    let value = |e: &sylva::diagnose::Effect| {
        e.parameters
            .get("time_constant")
            .or_else(|| e.parameters.get("delay"))
            .map(|p| p.value)
            .unwrap_or(f64::NAN)
    };
    let (boom, stick) = (timing("boom"), timing("stick"));
    // a 10 ms lag is told from a delay (it differs at second order)
    assert_eq!(boom.kind, "tau_lag", "{boom:?}");
    assert!((value(boom) / 0.010 - 1.0).abs() < 0.03, "{boom:?}");
    assert!((value(stick) / 0.004 - 1.0).abs() < 0.05, "{stick:?}");
    assert!(
        !r.effects.iter().any(|e| e.kind.starts_with("tau_")
            && (e.coordinate.is_none() || e.coordinate.as_deref() == Some("swing"))),
        "no shared or swing timing: {:?}",
        r.effects
    );
    assert_eq!(r.effects.len(), 3, "{:?}", r.effects);
    assert_at_floor(&r);
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/independent")
        .join(file);
    let load = sylva::data::LoadOptions {
        tau_lag_channels: vec![("boom".into(), 0.010), ("stick".into(), 0.004)],
        ..Default::default()
    };
    let r = diagnose_file(&feric(), &path, &load, &Default::default());
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    effect_covering(&r, "coulomb", "boom", "coulomb", 2500.0);
    assert_at_floor(&r);
}

/// Regression (ninth blind round, case 8): the Hooke joint's angles (pin,
/// head) from a wireless node, 8 ms late, quantised to 12 bits and with
/// packets lost (Pinocchio). Nothing was found and the joint stayed 1.7–2.8×
/// its floor; each angle channel now has its own delay candidate.
#[test]
fn late_angle_channels_are_found_one_by_one() {
    let file = "feric5_late_quantised_hooke_angles_with_gaps.csv";
    let r = diagnose_feric5(file, &Default::default());
    for coord in ["pin", "head"] {
        effect_covering(&r, "angle_delay", coord, "delay", 0.008);
    }
    assert_eq!(r.effects.len(), 2, "{:?}", r.effects);
    assert_at_floor(&r);
    let load = sylva::data::LoadOptions {
        angle_delay: vec![("pin".into(), 0.008), ("head".into(), 0.008)],
        ..Default::default()
    };
    let r = diagnose_feric5(file, &load);
    assert!(r.effects.is_empty(), "{:?}", r.effects);
}

/// Regression (ninth blind round, case 2): friction warming up during the
/// record, boom viscous 3000 + 12000·e^(−t/12 s) and stick Coulomb 700 +
/// 1800·e^(−t/15 s) (Pinocchio, feric5). Only their means were found
/// (7–25× the floor early in the record); the catalog now has the change
/// of a level in time, its time constant refined by Gauss–Newton, and a
/// note gives the level at the record's start and end.
#[test]
fn friction_warming_up_during_the_record_is_found_with_its_time_constant() {
    let r = diagnose_feric5(
        "feric5_boom_viscous_and_stick_coulomb_warming_up.csv",
        &Default::default(),
    );
    let find = |kind: &str, coord: &str| {
        r.effects
            .iter()
            .find(|e| e.kind == kind && e.coordinate.as_deref() == Some(coord))
            .unwrap_or_else(|| panic!("no {kind} at {coord}: {:?}", r.effects))
    };
    let near = |x: f64, truth: f64, tol: f64| (x / truth - 1.0).abs() < tol;
    let boom = find("viscous_warmup", "boom");
    let stick = find("coulomb_warmup", "stick");
    let (b, tb) = (
        boom.parameters["viscous_decay"].value,
        boom.settings["time_constant"],
    );
    let (c, tc) = (
        stick.parameters["coulomb_decay"].value,
        stick.settings["time_constant"],
    );
    assert!(near(b, 12000.0, 0.05) && near(tb, 12.0, 0.1), "{boom:?}");
    assert!(near(c, 1800.0, 0.05) && near(tc, 15.0, 0.1), "{stick:?}");
    // the levels the model holds are the record's means (truth: 7410, 1478)
    let level = |kind: &str, coord: &str, p: &str| find(kind, coord).parameters[p].value;
    assert!(near(level("viscous", "boom", "viscous"), 7410.0, 0.03));
    assert!(near(level("coulomb", "stick", "coulomb"), 1478.0, 0.03));
    assert_eq!(r.effects.len(), 4, "{:?}", r.effects);
    // the stick's Coulomb switches at 0.001 rad/s, sharper than the
    // smoothing found (0.003): a little is left at its reversals
    for c in &r.coordinates {
        let limit = if c.name == "stick" { 1.7 } else { 1.5 };
        assert!(c.rms_after <= limit * c.noise_floor, "{c:?}");
    }
    assert!(
        r.notes
            .iter()
            .any(|n| n.starts_with("stick's Coulomb friction changes during the record")),
        "{:?}",
        r.notes
    );
}

/// Regression (ninth blind round, case 6): the ground under the rear-right
/// tyre gives way by 5 mm·(1 − e^(−t/15 s)) during the record, beside
/// Hooke-joint bearing friction of 0.006 m × the force the joint carries
/// (Pinocchio). A constant base offset stood in for the settling and
/// Coulomb levels for the friction, 2–21× the floor; the catalog now has a
/// tyre's settling in time and bearing friction.
#[test]
fn a_tyre_sinking_into_soft_ground_is_found_as_its_settling() {
    let r = diagnose_independent("feric8_rear_right_ground_settling_hooke_bearing_friction.csv");
    let e = effect_covering(&r, "tyre_settling", "rear_right", "settling", 0.005);
    assert!(
        (e.settings["time_constant"] / 15.0 - 1.0).abs() < 0.05,
        "{e:?}"
    );
    for joint in ["pin", "head"] {
        effect_covering(&r, "bearing_friction", joint, "friction_radius", 0.006);
    }
    assert_eq!(r.effects.len(), 3, "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Regression (ninth blind round, case 1): tyres that can only push, the
/// rear ones leaving the ground in 7.6 % of the samples, on a 3° side slope
/// with the nominal tyre preload (Pinocchio). The slope was found but
/// 38–182× the floor was left on the base; the catalog now has the pull
/// of linear tyres where they should have left the ground, whose share
/// must come out as 1.
#[test]
fn tyres_leaving_the_ground_are_found_as_unilateral() {
    let r = diagnose_independent("feric8_rear_tyres_lift_off_on_a_side_slope.csv");
    let e = effect_covering(&r, "tyre_liftoff", "base", "unilateral", 1.0);
    assert!(e.parameters["unilateral"].ci95[1] - e.parameters["unilateral"].ci95[0] < 0.1);
    let slope = r
        .effects
        .iter()
        .find(|e| e.kind == "terrain_slope")
        .unwrap_or_else(|| panic!("no slope: {:?}", r.effects));
    let roll = &slope.parameters["slope_roll_deg"];
    assert!(roll.ci95[0] <= 3.0 && 3.0 <= roll.ci95[1], "{slope:?}");
    assert!(
        slope.parameters["slope_pitch_deg"].value.abs() < 0.01,
        "{slope:?}"
    );
    assert!(
        !r.effects
            .iter()
            .any(|e| e.kind.starts_with("tyre_stiff") || e.kind == "base_stiffness"),
        "{:?}",
        r.effects
    );
    assert_at_floor(&r);
    let note = r
        .notes
        .iter()
        .find(|n| n.starts_with("the tyres can only push"))
        .unwrap_or_else(|| panic!("{:?}", r.notes));
    assert!(
        note.contains("rear_left") && note.contains("front_left 0.0 %"),
        "{note}"
    );
}

/// The tyres' static shares carry the machine at home: Σ ∂z/∂q·F over the
/// tyres equals the gravity term G(0) on bounce, roll and pitch (the
/// model's equilibrium there), every share pushes, and a bounce of
/// −1 cm adds k·1 cm to each.
#[test]
fn tyre_shares_carry_the_machine_at_home() {
    let m = feric();
    let d = sylva_codegen::Dynamics::new(m.clone());
    let n = d.dof();
    let mut q = vec![vec![0.0; n]];
    let qd = vec![vec![0.0; n]];
    let f = sylva::diagnose::regressors::tyre_forces(&d, &q, &qd).expect("feric8 has tyres");
    let g = d.gravity(&vec![0.0; n]);
    let coord = |name: &str| {
        d.free()
            .iter()
            .position(|&i| m.joints[i].name == name)
            .unwrap()
    };
    for name in ["bounce", "roll", "pitch"] {
        let c = coord(name);
        let carried: f64 = m
            .tyres
            .iter()
            .zip(&f[0])
            .map(|(t, fi)| t.lever().iter().find(|x| x.0 == name).unwrap().1 * fi)
            .sum();
        assert!(
            (carried - g[c]).abs() < 1e-6 * g[coord("bounce")].abs(),
            "{name}: {carried} vs {}",
            g[c]
        );
    }
    assert!(f[0].iter().all(|&x| x > 0.0), "{:?}", f[0]);
    q[0][coord("bounce")] = -0.01;
    let down = sylva::diagnose::regressors::tyre_forces(&d, &q, &qd).unwrap();
    for ((t, a), b) in m.tyres.iter().zip(&f[0]).zip(&down[0]) {
        assert!(
            (b - a - 0.01 * t.stiffness).abs() < 1e-6 * t.stiffness,
            "{}",
            t.name
        );
    }
}

/// Regression (ninth blind round, case 7): the loader crane's 250 kg hook
/// load hangs on a 0.6 m sling from the telescope's tip, 2.7 m out, where
/// the model holds it rigidly (Pinocchio: two unmeasured Cardan joints
/// damped by 70 N·m·s/rad, the load with 0.05 m²·M of its own inertia). A
/// spurious slew drive compliance was found and 7–64× the floor left; now
/// the swing is simulated from the measured motion. The load's own inertia
/// makes it the simple pendulum of length L + I/(M L) = 0.683 m, of mass
/// M·L/0.683 = 220 kg, damping ratio C/(2 M L² ω) = 0.096.
#[test]
fn a_hook_load_swinging_on_a_sling_is_found_as_hanging() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let nominal = sylva_codegen::load_machine(&dir.join("examples/custom-arm/machine.toml"))
        .expect("custom arm");
    let path = dir.join("tests/data/independent/loader3_hook_load_swinging_on_a_sling.csv");
    let r = diagnose_file(&nominal, &path, &Default::default(), &Default::default());
    let e = &r.effects[0];
    assert_eq!(
        (e.kind.as_str(), e.link.as_deref()),
        ("hanging_load", Some("telescope")),
        "{:?}",
        r.effects
    );
    let mass = e.parameters["mass"].value;
    assert!((200.0..240.0).contains(&mass), "{mass}");
    let length = e.settings["sling_length"];
    assert!((length / 0.683 - 1.0).abs() < 0.03, "{length}");
    let zeta = e.settings["damping_ratio"];
    assert!((0.07..0.12).contains(&zeta), "{zeta}");
    let x = e.settings["point_x"];
    assert!((x - 2.7).abs() < 0.15, "{x}");
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Regression (tenth blind round, case 6, Pinocchio, 15 s at 1 kHz):
/// interference spikes of one or two samples (±15–30 kN·m) in the boom's
/// torque channel, the stick's angle from a 99.3 Hz node held between its
/// samples (2 ms late). The spikes were residual no effect could take (the
/// boom 2.4× its floor); the loader now finds them, on exactly the samples
/// the recorder hit (the same record made without them differs there and
/// nowhere else), and the diagnosis leaves them out. The held angle was
/// read as its mean age, an `angle_delay` of 2 + 10.07/2 ≈ 7 ms, pin and
/// head 1.2–3× their floors; the loader now puts each value at the row it
/// arrived in and interpolates between, leaving the latency to that row:
/// 2 ms and half a row on average.
#[test]
fn torque_spikes_are_found_on_the_samples_hit_and_a_held_angle_interpolated() {
    let file = "feric5_boom_torque_spikes_stick_angle_held.csv";
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/independent")
        .join(file);
    let model = sylva::InterpretedModel::from_machine(feric().variant("feric5").expect("feric5"));
    let d = sylva::data::load_csv(&path, &model, &Default::default()).expect("loads");
    // the recorder's spike samples (ms)
    let hit = [
        255, 256, 268, 2197, 2339, 2540, 2541, 2760, 2761, 3617, 3618, 4424, 4425, 4473, 5448,
        5449, 5548, 5549, 6289, 6290, 7683, 7684, 8003, 8004, 8323, 8324, 8479, 8480, 9735, 13120,
    ];
    let boom = 1;
    let mut found: Vec<i64> = Vec::new();
    for &(c, a, b) in &d.clipped {
        assert_eq!(c, boom, "{:?}", d.clipped);
        let (a, b) = ((a * 1e3).round() as i64, (b * 1e3).round() as i64);
        found.extend(a..=b);
    }
    assert_eq!(found, hit.to_vec());
    // spikes: runs of consecutive hit samples
    let runs = 1 + hit.windows(2).filter(|w| w[1] != w[0] + 1).count();
    let r = diagnose_feric5(file, &Default::default());
    let note = format!("`tau.boom` has {runs} spike(s)");
    assert!(r.notes.iter().any(|n| n.contains(&note)), "{:?}", r.notes);
    effect_covering(&r, "angle_delay", "stick", "delay_ms", 2.5);
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("`q.stick` repeats its value") && n.contains("1490 values")),
        "{:?}",
        r.notes
    );
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Regression (tenth blind round, case 2, Pinocchio, 20 s at 400 Hz): the
/// stick's torque channel through a transducer's hysteresis (a
/// Prandtl–Ishlinskii loop reading 600 N·m low while the force rises and
/// 600 high while it falls), beside boom viscous friction 9000. The
/// hysteresis was taken for a 4.9 ms delay of the stick's channel, 13.9×
/// the floor left; the catalog now has the loop.
#[test]
fn a_torque_transducer_hysteresis_is_found_as_its_loop() {
    let r = diagnose_feric5(
        "feric5_stick_transducer_hysteresis_boom_viscous.csv",
        &Default::default(),
    );
    effect_covering(&r, "tau_hysteresis", "stick", "hysteresis", 600.0);
    effect_covering(&r, "viscous", "boom", "viscous", 9000.0);
    assert_eq!(r.effects.len(), 2, "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Regression (tenth blind round, case 3, Pinocchio, 45 s at 100 Hz): the
/// swing's encoder reads q + 0.0008 sin(9q + 1.1) (an eccentric measuring
/// pinion of ratio 9: a period of 2π/9 = 0.6981 rad of slew). It was taken
/// for a torque ripple of the wrong period, 19.6× the floor left; the
/// catalog now has a reading error periodic in the angle.
#[test]
fn an_eccentric_encoder_is_found_as_a_reading_periodic_in_the_angle() {
    let nominal = feric().variant("feric3").expect("feric3");
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/independent/feric3_swing_encoder_eccentric.csv");
    let r = diagnose_file(&nominal, &path, &Default::default(), &Default::default());
    effect_covering(&r, "angle_ripple", "swing", "reading_amplitude", 8e-4);
    let e = effect_covering(
        &r,
        "angle_ripple",
        "swing",
        "reading_phase_deg",
        1.1f64.to_degrees(),
    );
    let period = e.parameters["reading_period"].value;
    assert!(
        (period / (std::f64::consts::TAU / 9.0) - 1.0).abs() < 0.002,
        "{period}"
    );
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Regression (tenth blind round, case 4, Pinocchio, 25 s at 150 Hz): the
/// loader crane's luff cylinder meets an end-of-stroke cushion from 1.20
/// rad up, 5·10⁵ S((q − 1.2)/0.09) q̇² moving up (S the smoothstep), none
/// moving down; the luff reaches 1.25 rad at most. Nothing in the catalog
/// took it (42× the floor). Within the recorded stroke the cushion's
/// strength and width trade off (it never closes), so the force at the
/// top of the stroke is what the record fixes: 5·10⁵ S(0.05/0.09).
#[test]
fn a_cylinder_end_cushion_is_found_where_the_stroke_meets_it() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let nominal = sylva_codegen::load_machine(&dir.join("examples/custom-arm/machine.toml"))
        .expect("custom arm");
    let path = dir.join("tests/data/independent/loader3_luff_end_cushion.csv");
    let r = diagnose_file(&nominal, &path, &Default::default(), &Default::default());
    assert_eq!(r.effects.len(), 1, "{:?}", r.effects);
    let e = &r.effects[0];
    assert_eq!(
        (e.kind.as_str(), e.coordinate.as_deref()),
        ("end_cushion_upper", Some("luff"))
    );
    let smoothstep = |u: f64| {
        let u = u.clamp(0.0, 1.0);
        u * u * (3.0 - 2.0 * u)
    };
    let (start, width) = (e.settings["cushion_start"], e.settings["cushion_width"]);
    assert!((start - 1.2).abs() < 0.03, "{start}");
    let at_top = e.parameters["cushion"].value * smoothstep((1.25 - start) / width);
    let truth = 5e5 * smoothstep(0.05 / 0.09);
    assert!((at_top / truth - 1.0).abs() < 0.1, "{at_top} vs {truth}");
    assert_at_floor(&r);
}

/// Regression (tenth blind round, case 5, Pinocchio, 40 s at 200 Hz): the
/// boom's angle sensor through a linkage with 0.002 rad of play (the
/// reading stands still at each reversal until the clearance is taken up,
/// then lags by 0.001 with the sign of the motion), beside a front-left
/// tyre 1.3× as stiff. The tyre was found and the play left, the boom 23×
/// its floor; the catalog now has the play. Its reversals are only
/// approximated (a smoothed switch), so the residual stays above the floor.
#[test]
fn play_in_an_angle_sensor_linkage_is_found_with_its_clearance() {
    let path = "feric8_boom_sensor_play_front_left_tyre_stiff.csv";
    let r = diagnose_independent(path);
    effect_covering(&r, "angle_play", "boom", "play", 0.002);
    let tyre = r
        .effects
        .iter()
        .find(|e| e.kind == "tyre_stiffness")
        .unwrap_or_else(|| panic!("{:?}", r.effects));
    assert!(
        (tyre.parameters["scale"].value - 1.3).abs() < 0.01,
        "{tyre:?}"
    );
    let boom = r
        .coordinates
        .iter()
        .find(|c| c.name == "boom")
        .expect("boom");
    assert!(boom.rms_after < 0.4 * boom.rms_before, "{boom:?}");
}

/// Regression (tenth blind round, case 1, Pinocchio, 30 s at 250 Hz): the
/// boom bends, an unmeasured hinge 1.733 m out of 3·10⁷ N·m/rad (its mode
/// near 2.5–3 Hz), the boom's angle read at its root and the stick's
/// against the bent tip. It was read as boom and stick drive compliances
/// with spurious link masses (seven effects); the catalog now has a hinge
/// part-way along a link, quasi-static with its first rates, so the
/// stiffness comes out within 40 % and the residual within 2× the floor.
#[test]
fn an_elastic_boom_is_found_as_a_link_that_bends() {
    let r = diagnose_independent("feric8_elastic_boom.csv");
    let e = &r.effects[0];
    assert_eq!(
        (e.kind.as_str(), e.coordinate.as_deref()),
        ("link_flex", Some("boom")),
        "{:?}",
        r.effects
    );
    let k = e.parameters["stiffness"].value;
    assert!((k / 3e7 - 1.0).abs() < 0.4, "{k}");
    assert!(
        r.effects
            .iter()
            .all(|e| e.kind != "drive_compliance" && e.kind != "link_mass"),
        "{:?}",
        r.effects
    );
    for c in &r.coordinates {
        assert!(c.rms_after <= 2.0 * c.noise_floor, "{c:?}");
    }
}

/// Regression (eleventh blind round, case 3, Pinocchio, 50 s at 100 Hz):
/// feric3's boom angle sensor warming up after power-on, its zero moving
/// by 0.006 (1 − e^(−t/15 s)) rad, beside a swing drive's reflected inertia
/// of 7000 kg·m². A payload's ten columns took the swing inertia first and
/// were then dropped as not established (no point mass has that inertia),
/// which left the swing 72× its floor; the selection is now run again
/// without it, and the drift has its own kind (it was a constant offset).
#[test]
fn a_sensor_warming_up_and_a_drive_inertia_are_found() {
    let nominal = feric().variant("feric3").expect("feric3");
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/independent/feric3_boom_sensor_warming_up_swing_armature.csv");
    let r = diagnose_file(&nominal, &path, &Default::default(), &Default::default());
    effect_covering(&r, "armature", "swing", "armature", 7000.0);
    let drift = effect_covering(&r, "angle_drift", "boom", "angle_drift", 0.006);
    let tc = drift.parameters["time_constant"].value;
    assert!((tc / 15.0 - 1.0).abs() < 0.2, "{tc}");
    assert_eq!(r.effects.len(), 2, "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Regression (eleventh blind round, case 7, Pinocchio, 45 s at 100 Hz):
/// feric8's swing encoder losing bursts of counts ten times (the reading
/// 14.6 mrad behind at the end, each loss within one sample) beside boom
/// damping 60 000 q̇|q̇|. The jumps made the swing and roll 11–12× their
/// floor from the first one on, taken for a swing sensor offset; the loader
/// now takes each step out of the samples after it.
#[test]
fn an_encoder_losing_counts_is_repaired_and_the_boom_damping_found() {
    let r = diagnose_independent("feric8_swing_encoder_losing_counts_boom_quadratic_damping.csv");
    let note = r
        .notes
        .iter()
        .find(|n| n.starts_with("`q.swing` jumps"))
        .unwrap_or_else(|| panic!("{:?}", r.notes));
    let count: usize = note
        .split_whitespace()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    // the ten losses, less those within the noise (0.03 and 0.7 mrad)
    assert!((8..=10).contains(&count), "{note}");
    effect_covering(
        &r,
        "quadratic_damping",
        "boom",
        "quadratic_damping",
        60000.0,
    );
    assert!(
        !r.effects.iter().any(|e| e.kind == "sensor_offset"),
        "{:?}",
        r.effects
    );
    for c in &r.coordinates {
        assert!(c.rms_after <= 2.0 * c.noise_floor, "{c:?}");
    }
}

/// Regression (eleventh blind round, case 8, Pinocchio, 15 s at 1 kHz):
/// feric5's boom torque channel saturating softly beyond 260 kN·m (260 +
/// 70 tanh((τ − 260)/70) kN·m), reached once at the record's start, beside
/// a stick channel bias of −900 N·m. The boom was left 34× its floor; the
/// saturation is now in the catalog. Its knee is placed below what the
/// record reaches twice (cross-validation by time blocks cannot credit an
/// effect that lives in one), so the boom stays somewhat above its floor.
#[test]
fn a_torque_channel_saturating_softly_is_found() {
    let r = diagnose_feric5(
        "feric5_boom_channel_saturating_stick_channel_bias.csv",
        &Default::default(),
    );
    effect_covering(&r, "offset", "stick", "offset", -900.0);
    let sat = r
        .effects
        .iter()
        .find(|e| e.kind == "tau_saturation" && e.coordinate.as_deref() == Some("boom"))
        .unwrap_or_else(|| panic!("{:?}", r.effects));
    assert!(sat.parameters["saturation"].value > 0.0, "{sat:?}");
    let knee = sat.settings["saturation_knee"];
    assert!((200e3..280e3).contains(&knee), "{knee}");
    let boom = r
        .coordinates
        .iter()
        .find(|c| c.name == "boom")
        .expect("boom");
    assert!(boom.rms_after < 0.15 * boom.rms_before, "{boom:?}");
    assert!(boom.rms_after < 4.0 * boom.noise_floor, "{boom:?}");
}

/// Regression (eleventh blind round, case 2, Pinocchio, 25 s at 500 Hz):
/// feric5's slewing gearbox losing 7 % of |τ| while it drives and 11.1 %
/// while the crane drives it (efficiencies 0.93 and 0.90), beside stick
/// Coulomb 1500. `coulomb_load` with its Coulomb level took the level
/// negative (the asymmetry by power flow pulls it) and was rejected; the
/// swing was left 96× its floor. The back-driven excess now comes with
/// `coulomb_load` as its companion. (The fitted model's floor is far above
/// the nominal's here: the load friction switches hard at every reversal.)
#[test]
fn gear_losses_that_differ_by_power_flow_are_found() {
    let r = diagnose_feric5(
        "feric5_swing_gear_losses_by_power_flow_stick_coulomb.csv",
        &Default::default(),
    );
    effect_covering(&r, "coulomb", "stick", "coulomb", 1500.0);
    let load = effect_covering(&r, "coulomb_load", "swing", "coulomb_load", 0.07);
    let excess = effect_covering(
        &r,
        "coulomb_load_flow",
        "swing",
        "coulomb_load_back_excess",
        0.111 - 0.07,
    );
    let back =
        load.parameters["coulomb_load"].value + excess.parameters["coulomb_load_back_excess"].value;
    assert!(back > load.parameters["coulomb_load"].value, "{back}");
    let swing = r
        .coordinates
        .iter()
        .find(|c| c.name == "swing")
        .expect("swing");
    assert!(swing.rms_after < 0.3 * swing.rms_before, "{swing:?}");
}

/// Regression (eleventh blind round, case 6, Pinocchio, 20 s at 400 Hz): a
/// telehandler written for the round (compliant base, luffing telescopic
/// boom, fork carriage with its load: examples/telehandler) recorded with
/// nothing hidden, only noise. Nothing may be reported.
#[test]
fn nothing_is_invented_on_a_telehandler_with_nothing_hidden() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let nominal = sylva_codegen::load_machine(&dir.join("examples/telehandler/machine.toml"))
        .expect("telehandler");
    let path = dir.join("tests/data/independent/telehandler_nothing_hidden.csv");
    let r = diagnose_file(&nominal, &path, &Default::default(), &Default::default());
    assert!(r.effects.is_empty(), "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Regression (eleventh blind round, case 5, Pinocchio, 40 s at 150 Hz):
/// the telehandler's skip of concrete (830 kg on the forks) discharges
/// 560 kg at a constant rate from 14 s to 26 s; the luff has 1800 N m
/// more Coulomb friction. The change was found with the one shape the
/// catalog had, a raised cosine (over 16.5 s from 11.8 s), which left
/// every coordinate 6–16× its floor: it is a change at a steady rate.
#[test]
fn a_load_discharged_at_a_steady_rate_is_found_as_one() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let nominal = sylva_codegen::load_machine(&dir.join("examples/telehandler/machine.toml"))
        .expect("telehandler");
    let path =
        dir.join("tests/data/independent/telehandler_skip_discharged_steadily_luff_coulomb.csv");
    let r = diagnose_file(&nominal, &path, &Default::default(), &Default::default());
    let e = r
        .effects
        .iter()
        .find(|e| e.kind == "payload_change")
        .unwrap_or_else(|| panic!("no payload_change: {:?}", r.effects));
    assert_eq!(e.link.as_deref(), Some("tilt"));
    let p = |name: &str| e.parameters[name].value;
    assert!((p("mass") + 560.0).abs() < 10.0, "{e:?}");
    for (name, truth) in [("com_x", 1.05), ("com_y", -0.3), ("com_z", 0.0)] {
        assert!((p(name) - truth).abs() < 0.02, "{name}: {e:?}");
    }
    assert_eq!(e.settings.get("take_up_steady"), Some(&1.0), "{e:?}");
    assert!((e.settings["from_s"] - 14.0).abs() < 0.3, "{e:?}");
    assert!((e.settings["take_up_s"] - 12.0).abs() < 0.5, "{e:?}");
    let luff = r
        .effects
        .iter()
        .find(|e| e.kind == "coulomb" && e.coordinate.as_deref() == Some("luff"))
        .expect("luff coulomb");
    assert!(
        (luff.parameters["coulomb"].value / 1800.0 - 1.0).abs() < 0.05,
        "{luff:?}"
    );
    for c in &r.coordinates {
        let bound = if c.name == "tilt" { 5.0 } else { 1.5 };
        assert!(c.rms_after <= bound * c.noise_floor, "{c:?}");
    }
}

/// Regression (eleventh blind round, case 4, Pinocchio, 30 s at 250 Hz):
/// the loader's telescope slides on two pads, one at the inner section's
/// root and one at the outer section's mouth 1.8 m out at q = 0, with
/// friction 0.05 × the pad forces that carry its bending moment and
/// transverse force. A Coulomb level (577 N) left the telescope 61× its
/// noise floor.
#[test]
fn slide_pad_friction_of_a_telescope_is_found_with_the_pads_overlap() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let nominal = sylva_codegen::load_machine(&dir.join("examples/custom-arm/machine.toml"))
        .expect("loader3");
    let path = dir.join("tests/data/independent/loader3_telescope_slide_pad_friction.csv");
    let r = diagnose_file(&nominal, &path, &Default::default(), &Default::default());
    let e = r
        .effects
        .iter()
        .find(|e| e.kind == "pad_friction")
        .unwrap_or_else(|| panic!("no pad_friction: {:?}", r.effects));
    assert_eq!(e.coordinate.as_deref(), Some("telescope"));
    let mu = e.parameters["pad_friction"].value;
    assert!((mu / 0.05 - 1.0).abs() < 0.1, "{e:?}");
    assert!((e.settings["pad_overlap"] - 1.8).abs() < 0.15, "{e:?}");
    assert!(e.toml.contains("not a model change"), "{}", e.toml);
    let telescope = r
        .coordinates
        .iter()
        .find(|c| c.name == "telescope")
        .expect("telescope");
    assert!(
        telescope.rms_after < 6.0 * telescope.noise_floor,
        "{telescope:?}"
    );
    assert!(
        telescope.rms_after < 0.03 * telescope.rms_before,
        "{telescope:?}"
    );
}

/// Regression (twelfth blind round, case 3, Pinocchio, the first 8 s of
/// 15 s at 1000 Hz): a knuckle-boom crane written for the round (compliant
/// support in pitch and roll, slew, boom, jib, a prismatic extension with
/// a hook load: examples/knuckle-crane) with nothing hidden. Nothing may
/// be reported.
#[test]
fn nothing_is_invented_on_a_knuckle_crane_with_nothing_hidden() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let nominal = sylva_codegen::load_machine(&dir.join("examples/knuckle-crane/machine.toml"))
        .expect("knuckle crane");
    let path = dir.join("tests/data/independent/knuckle4_nothing_hidden.csv");
    let r = diagnose_file(&nominal, &path, &Default::default(), &Default::default());
    assert!(r.effects.is_empty(), "{:?}", r.effects);
    assert_at_floor(&r);
}

/// Regression (twelfth blind round, case 4, Pinocchio, 20 s at 500 Hz):
/// swing Stribeck friction (Coulomb 1800, static 3200 N m at 0.04 rad/s)
/// and the stick's torque channel reading 1.2 % of the boom's.
#[test]
fn stribeck_friction_and_a_channel_reading_its_neighbour_are_told_apart() {
    let r = diagnose_feric5(
        "feric5_swing_stribeck_stick_crosstalk_from_boom.csv",
        &Default::default(),
    );
    effect_covering(&r, "tau_crosstalk", "stick", "crosstalk_from_boom", 0.012);
    let coulomb = effect_covering(&r, "coulomb", "swing", "coulomb", 1800.0);
    let bump = r
        .effects
        .iter()
        .find(|e| e.kind == "stribeck" && e.coordinate.as_deref() == Some("swing"))
        .unwrap_or_else(|| panic!("no swing stribeck: {:?}", r.effects));
    let stat = coulomb.parameters["coulomb"].value + bump.parameters["stribeck_excess"].value;
    assert!((stat / 3200.0 - 1.0).abs() < 0.1, "static {stat}");
    assert_at_floor(&r);
}

/// Regression (twelfth blind round, case 8, Pinocchio, 40 s at 150 Hz):
/// the ground under the front-right tyre settles 30 (1 − e^(−t/12 s)) mm;
/// the stick's viscous friction is 14 000 one way and 6 000 the other.
#[test]
fn a_tyre_settling_beside_direction_dependent_viscous_friction_is_found() {
    let r = diagnose_independent("feric8_front_right_ground_settling_stick_asymmetric_viscous.csv");
    let e = r
        .effects
        .iter()
        .find(|e| e.kind == "tyre_settling")
        .unwrap_or_else(|| panic!("no tyre_settling: {:?}", r.effects));
    assert!(
        e.link.as_deref() == Some("front_right") || e.coordinate.as_deref() == Some("front_right"),
        "{e:?}"
    );
    assert!(
        (e.parameters["settling"].value / 0.03 - 1.0).abs() < 0.03,
        "{e:?}"
    );
    assert!(
        (e.parameters["time_constant"].value / 12.0 - 1.0).abs() < 0.05,
        "{e:?}"
    );
    let v = |kind: &str, param: &str| {
        r.effects
            .iter()
            .find(|e| e.kind == kind && e.coordinate.as_deref() == Some("stick"))
            .unwrap_or_else(|| panic!("no stick {kind}: {:?}", r.effects))
            .parameters[param]
            .value
    };
    assert!((v("viscous", "viscous") / 10000.0 - 1.0).abs() < 0.05);
    assert!((v("viscous_asymmetry", "viscous_asymmetry") / 4000.0 - 1.0).abs() < 0.05);
    assert_at_floor(&r);
}

/// Regression (twelfth blind round, case 1, Pinocchio, 30 s at 250 Hz): a
/// hose bundle over boom and stick, energy ½·4000·(q_boom + 0.7 q_stick −
/// 0.15)²: joint springs 4000 and 1960 and the coupling 2800 between them.
/// Without a coupling in the catalog a stick spring and cross-talk between
/// the two channels stood in for it, both 3.7× their floor.
#[test]
fn a_hose_bundle_over_two_joints_is_found_as_springs_and_their_coupling() {
    let r = diagnose_independent("feric8_hose_bundle_over_boom_and_stick.csv");
    let c = r
        .effects
        .iter()
        .find(|e| e.kind == "joint_coupling")
        .unwrap_or_else(|| panic!("no joint_coupling: {:?}", r.effects));
    assert_eq!(c.coordinate.as_deref(), Some("boom+stick"));
    let k = c.parameters["coupling_stiffness"].value;
    assert!((k / 2800.0 - 1.0).abs() < 0.1, "{c:?}");
    for (joint, truth) in [("boom", 4000.0), ("stick", 1960.0)] {
        let s = r
            .effects
            .iter()
            .find(|e| e.kind == "joint_spring" && e.coordinate.as_deref() == Some(joint))
            .unwrap_or_else(|| panic!("no {joint} spring: {:?}", r.effects));
        let k = s.parameters["spring_stiffness"].value;
        assert!((k / truth - 1.0).abs() < 0.1, "{joint}: {s:?}");
    }
    for co in &r.coordinates {
        assert!(co.rms_after <= 1.6 * co.noise_floor, "{co:?}");
    }
}

/// The TOML `--apply` writes for a coupling of two joints resolves to the
/// machine the diagnosis refits with (a second one adds to the first), and
/// its forces are F_a = k q_b + b q̇_b, F_b = k q_a + b q̇_a.
#[test]
fn an_applied_coupling_resolves_to_the_fitted_machine() {
    use sylva::diagnose::{EffectKind, Estimated, apply_to_machine, apply_to_toml};
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml");
    let text = std::fs::read_to_string(path).expect("feric.toml");
    let coupling = |k: f64, b: f64| Estimated {
        kind: Some(EffectKind::JointCoupling),
        target: "boom+stick".into(),
        names: vec!["coupling_stiffness".into(), "coupling_damping".into()],
        values: vec![k, b],
        cov: vec![vec![0.0; 2]; 2],
        setting: None,
        take_up_s: None,
        shape: Vec::new(),
    };
    let found = [coupling(2000.0, 300.0), coupling(800.0, 50.0)];
    let edited = apply_to_toml(&text, &feric(), &found).expect("applies");
    assert_eq!(edited.matches("[[coupling]]").count(), 1, "{edited}");
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("m.toml");
    std::fs::write(&p, &edited).expect("write");
    let from_toml = sylva_codegen::load_machine(&p).expect("edited TOML parses");
    let mut fitted = feric();
    for e in &found {
        apply_to_machine(&mut fitted, e);
    }
    assert_eq!(from_toml.couplings, fitted.couplings);
    let plain = sylva_codegen::Dynamics::new(feric());
    let d = sylva_codegen::Dynamics::new(from_toml);
    let n = d.free().len();
    let (boom, stick) = (
        d.free()
            .iter()
            .position(|&i| d.machine().joints[i].name == "boom")
            .expect("boom"),
        d.free()
            .iter()
            .position(|&i| d.machine().joints[i].name == "stick")
            .expect("stick"),
    );
    let q: Vec<f64> = (0..n).map(|i| 0.1 * i as f64 - 0.2).collect();
    let qd: Vec<f64> = (0..n).map(|i| 0.05 * i as f64 + 0.1).collect();
    let (f0, f) = (plain.joint_forces(&q, &qd), d.joint_forces(&q, &qd));
    let close = |a: f64, b: f64| assert!((a - b).abs() < 1e-9 * b.abs().max(1.0), "{a} vs {b}");
    close(f[boom] - f0[boom], 2800.0 * q[stick] + 350.0 * qd[stick]);
    close(f[stick] - f0[stick], 2800.0 * q[boom] + 350.0 * qd[boom]);
}

/// Regression (twelfth blind round, case 7, Pinocchio, 25 s at 400 Hz):
/// the knuckle crane's slewing friction has presliding memory (LuGre:
/// Coulomb 1500, static 2300 N m, bristles giving ≈ 1 mrad), and the
/// extension's force channel reads 220 N low. A plain Coulomb level (1517)
/// left the slew 14.7× its floor near every reversal.
#[test]
fn slewing_friction_with_presliding_memory_is_found_with_its_travel() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let nominal = sylva_codegen::load_machine(&dir.join("examples/knuckle-crane/machine.toml"))
        .expect("knuckle crane");
    let path =
        dir.join("tests/data/independent/knuckle4_slew_presliding_friction_extension_bias.csv");
    let r = diagnose_file(&nominal, &path, &Default::default(), &Default::default());
    effect_covering(&r, "offset", "extension", "offset", -220.0);
    let e = r
        .effects
        .iter()
        .find(|e| e.kind == "coulomb_presliding")
        .unwrap_or_else(|| panic!("no coulomb_presliding: {:?}", r.effects));
    assert_eq!(e.coordinate.as_deref(), Some("slew"));
    let level = e.parameters["coulomb_presliding"].value;
    assert!((level / 1500.0 - 1.0).abs() < 0.05, "{e:?}");
    let travel = e.settings["presliding"];
    assert!((4e-4..2.5e-3).contains(&travel), "{e:?}");
    assert!(
        !r.effects.iter().any(|e| e.kind == "coulomb"),
        "{:?}",
        r.effects
    );
    let slew = r
        .coordinates
        .iter()
        .find(|c| c.name == "slew")
        .expect("slew");
    assert!(slew.rms_after < 2.5 * slew.noise_floor, "{slew:?}");
}

/// Regression (twelfth blind round, case 5, Pinocchio, 45 s at 100 Hz):
/// the grapple touches down on a log pile ten times (compliant contact
/// with friction, up to 40 kN), which no catalog effect holds. Every
/// coordinate says so: ten short episodes at the floor between them, with
/// the stick low in each.
#[test]
fn a_tool_touching_down_now_and_then_is_named_as_episodes() {
    let nominal = feric().variant("feric3").expect("feric3");
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/independent/feric3_grapple_touching_down_on_a_log_pile.csv");
    let r = diagnose_file(&nominal, &path, &Default::default(), &Default::default());
    for coord in ["swing", "boom", "stick"] {
        let u = r
            .unexplained
            .iter()
            .find(|u| u.coordinate == coord)
            .unwrap_or_else(|| panic!("{coord}: {:?}", r.unexplained));
        let hint = u
            .hints
            .iter()
            .find(|h| h.contains("short episodes"))
            .unwrap_or_else(|| panic!("{coord}: {:?}", u.hints));
        assert!(
            hint.starts_with("the excess comes in 10 short episodes"),
            "{hint}"
        );
        assert!(hint.contains("the far end of stick"), "{hint}");
    }
}

/// The TOML `--apply` writes for load friction found by power flow
/// (`coulomb_load` 0.06, then its back-driven excess 0.03) resolves to the
/// machine the diagnosis refits with, and both give τ = u + μ|τ|·s with μ
/// 0.06 driving and 0.09 back-driven (u the rigid τ, s = tanh(q̇/ε)).
#[test]
fn applied_load_friction_by_power_flow_resolves_to_the_fitted_machine() {
    use sylva::diagnose::{EffectKind, Estimated, apply_to_machine, apply_to_toml};
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml");
    let text = std::fs::read_to_string(path).expect("feric.toml");
    let nominal = feric().variant("feric5").expect("feric5");
    let one = |kind, name: &str, v: f64| Estimated {
        kind: Some(kind),
        target: "swing".into(),
        names: vec![name.into()],
        values: vec![v],
        cov: vec![vec![0.0]],
        setting: Some(("coulomb_smoothing".into(), 0.005)),
        take_up_s: None,
        shape: Vec::new(),
    };
    let found = [
        one(EffectKind::CoulombLoad, "coulomb_load", 0.06),
        one(
            EffectKind::CoulombLoadFlow,
            "coulomb_load_back_excess",
            0.03,
        ),
    ];
    let edited = apply_to_toml(&text, &feric(), &found).expect("applies");
    assert!(edited.contains("coulomb_load_back = 0.09"), "{edited}");
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("m.toml");
    std::fs::write(&p, &edited).expect("write");
    let from_toml = sylva_codegen::load_machine(&p)
        .expect("edited TOML parses")
        .variant("feric5")
        .expect("feric5");
    let mut fitted = nominal.clone();
    for e in &found {
        apply_to_machine(&mut fitted, e);
    }
    let (d0, dt, dm) = (
        sylva_codegen::Dynamics::new(nominal.clone()),
        sylva_codegen::Dynamics::new(from_toml),
        sylva_codegen::Dynamics::new(fitted),
    );
    let n = d0.dof();
    let mut seen = [false; 2];
    for (qd0, qdd0) in [(0.4, 3.0), (0.4, -3.0), (-0.5, 2.5), (-0.5, -2.5)] {
        let (q, mut qd, mut qdd) = (vec![0.1; n], vec![0.0; n], vec![0.0; n]);
        qd[0] = qd0;
        qdd[0] = qdd0;
        let u = d0.inverse_dynamics(&q, &qd, &qdd)[0];
        let (a, b) = (
            dt.inverse_dynamics(&q, &qd, &qdd)[0],
            dm.inverse_dynamics(&q, &qd, &qdd)[0],
        );
        assert!(
            (a - b).abs() < 1e-9 * a.abs().max(1.0),
            "TOML {a} vs memory {b}"
        );
        assert!((a * qd0).abs() > 100.0, "too near the blend");
        let mu = if a * qd0 > 0.0 { 0.06 } else { 0.09 };
        seen[usize::from(a * qd0 > 0.0)] = true;
        let want = u + mu * (qd0 / 0.005f64).tanh() * a.abs();
        assert!((a - want).abs() < 1e-6 * a.abs(), "{a} vs {want}");
    }
    assert_eq!(seen, [true, true]);
}
