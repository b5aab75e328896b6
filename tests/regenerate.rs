//! Changing a number in the TOML changes the generated code and the dynamics
//! by exactly the mechanics of that number; generation is deterministic.

#[macro_use]
mod common;

use common::*;
use sylva_codegen::expr::{self, Expr};
use sylva_codegen::{Builder, Config, Dynamics, Machine, generate, load_machine};

const STICK_MASS: &str = "mass = 660.0 ";
const NEW_STICK_MASS: f64 = 720.0;
/// Stick centre of mass in the stick frame (feric.toml), on the x axis.
const STICK_COM: [f64; 3] = [2.15, 0.0, 0.0];

/// (original, changed) copies of model/feric.toml in a temporary folder.
fn machines(dir: &std::path::Path) -> (Machine, Machine, std::path::PathBuf) {
    let text = std::fs::read_to_string(repo("model/feric.toml")).unwrap();
    assert_eq!(
        text.matches(STICK_MASS).count(),
        1,
        "stick mass line changed in feric.toml"
    );
    let changed = text.replace(STICK_MASS, &format!("mass = {NEW_STICK_MASS:.1} "));
    let (a, b) = (
        dir.join("feric.toml"),
        dir.join("changed").join("feric.toml"),
    );
    std::fs::create_dir_all(b.parent().unwrap()).unwrap();
    std::fs::write(&a, text).unwrap();
    std::fs::write(&b, changed).unwrap();
    (load_machine(&a).unwrap(), load_machine(&b).unwrap(), b)
}

fn index(m: &Machine, name: &str) -> usize {
    m.joints.iter().position(|j| j.name == name).expect("joint")
}

#[test]
fn generated_text_changes_and_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let (orig, changed, _) = machines(dir.path());
    let cfg = Config::default();
    let a1 = generate(&orig, &cfg).unwrap().code;
    let a2 = generate(&orig, &cfg).unwrap().code;
    let b = generate(&changed, &cfg).unwrap().code;
    assert_eq!(a1, a2, "same input twice gives the same bytes");
    assert_ne!(a1, b, "a changed stick mass changes the code");
    // the copy is the built-in model: same text as the build script's output
    let built = std::fs::read_to_string(concat!(env!("OUT_DIR"), "/feric8.rs")).unwrap();
    let strip = |s: &str| {
        s.lines()
            .skip_while(|l| l.starts_with("//"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(
        strip(&a1),
        strip(&built),
        "copied TOML generates the built-in code"
    );
}

#[test]
fn builder_rewrites_only_what_changed() {
    let dir = tempfile::tempdir().unwrap();
    let (_, _, changed_path) = machines(dir.path());
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    let run = |p: &std::path::Path| {
        Builder::new()
            .model(p)
            .out_dir(&out)
            .no_rerun_if_changed()
            .generate()
            .unwrap()
    };
    let first = run(&dir.path().join("feric.toml"));
    assert!(
        first.iter().all(|w| w.changed),
        "first run writes every file"
    );
    let names: Vec<&str> = first.iter().map(|w| w.name.as_str()).collect();
    assert_eq!(names, ["feric8", "feric5", "feric3"]);
    let second = run(&dir.path().join("feric.toml"));
    assert!(
        second.iter().all(|w| !w.changed),
        "unchanged input rewrites nothing"
    );
    let bytes = std::fs::read(out.join("feric8.rs")).unwrap();
    assert_eq!(bytes, first[0].generated.code.as_bytes());
    let third = run(&changed_path);
    assert!(
        third.iter().all(|w| w.changed),
        "a new stick mass changes all three models"
    );
}

/// ΔM from a stick-mass change Δm: Δm r⊥² on each arm diagonal (r⊥ the
/// distance of the stick COM from that joint axis), Δm on bounce, nothing on
/// the Hooke joint; computed from the kinematics of the original machine.
#[test]
fn interpreted_mass_matrix_changes_by_parallel_axis_terms() {
    let dir = tempfile::tempdir().unwrap();
    let (orig, changed, _) = machines(dir.path());
    let stick = index(&orig, "stick");
    assert_eq!(orig.joints[stick].body.com, STICK_COM);
    let dm = NEW_STICK_MASS - orig.joints[stick].body.mass;
    let (d0, d1) = (Dynamics::new(orig.clone()), Dynamics::new(changed));
    let case = Case::feric(fixed!(sylva::models::feric8));
    let mut rng = Rng::new(5);
    for _ in 0..50 {
        let q = case.random_state(&mut rng).q;
        let (m0, m1) = (d0.mass_matrix(&q), d1.mass_matrix(&q));
        let poses = d0.body_poses(&q);
        let pc = poses[stick].point(STICK_COM);
        for (k, &i) in d0.free().iter().enumerate() {
            let j = &orig.joints[i];
            let delta = m1[k][k] - m0[k][k];
            let want = match j.name.as_str() {
                "bounce" => dm,
                "pin" | "head" => 0.0,
                _ => {
                    // axis of joint i in the world (a revolute joint's axis
                    // is the same in its joint and body frames)
                    let r = poses[i].rotation;
                    let e = j.axis;
                    let a: Vec<f64> = (0..3)
                        .map(|k| (0..3).map(|c| r[k][c] * e[c]).sum())
                        .collect();
                    let o = poses[i].origin;
                    let p = [pc[0] - o[0], pc[1] - o[1], pc[2] - o[2]];
                    let along = p[0] * a[0] + p[1] * a[1] + p[2] * a[2];
                    dm * (p[0] * p[0] + p[1] * p[1] + p[2] * p[2] - along * along)
                }
            };
            assert!(
                (delta - want).abs() <= 1e-9 * m0[k][k].abs().max(1.0),
                "ΔM_{0},{0} = {delta}, expected {want}",
                j.name
            );
        }
    }
}

/// The symbolic expressions the generator emits for the changed machine
/// evaluate to the changed interpreted model (no compiling needed).
#[test]
fn changed_symbolic_outputs_match_changed_interpreted_model() {
    let dir = tempfile::tempdir().unwrap();
    let (orig, changed, _) = machines(dir.path());
    let d = Dynamics::new(changed);
    let d0 = Dynamics::new(orig);
    let n = d.dof();
    expr::reset();
    let vars = |p: &str| {
        (0..n)
            .map(|i| expr::var(&format!("{p}[{i}]")))
            .collect::<Vec<Expr>>()
    };
    let (q, qd, qdd) = (vars("q"), vars("qd"), vars("qdd"));
    let mut outputs: Vec<Expr> = d.mass_matrix(&q).into_iter().flatten().collect();
    outputs.extend(d.inverse_dynamics(&q, &qd, &qdd));
    let case = Case::feric(fixed!(sylva::models::feric8));
    let mut rng = Rng::new(6);
    for _ in 0..50 {
        let st = case.random_state(&mut rng);
        let vals: Vec<f64> = [st.q.clone(), st.qd.clone(), st.qdd.clone()].concat();
        let ev = expr::eval(&outputs, &vals);
        let mut num: Vec<f64> = d.mass_matrix(&st.q).into_iter().flatten().collect();
        num.extend(d.inverse_dynamics(&st.q, &st.qd, &st.qdd));
        assert_close("changed symbolic vs interpreted", &ev, &num, 1e-10, 1e-9);
        // and it is not the original model
        let mut old: Vec<f64> = d0.mass_matrix(&st.q).into_iter().flatten().collect();
        old.extend(d0.inverse_dynamics(&st.q, &st.qd, &st.qdd));
        assert!(max_diff(&ev, &old) > 1.0);
    }
    expr::reset();
}
