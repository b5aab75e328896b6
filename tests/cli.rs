//! The `sylva` binary: models, eval, generate, export urdf, and its errors.
#![cfg(feature = "tooling")]

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};
use sylva_codegen::{
    Body, Dynamics, Joint, JointEffects, JointKind, Machine, Mat3, Role, Transform,
};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const G0: f64 = 9.80665;

fn sylva(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sylva"))
        .args(args)
        .current_dir(ROOT)
        .output()
        .expect("run sylva")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs a command that must succeed and returns its stdout.
fn ok(args: &[&str]) -> String {
    let o = sylva(args);
    assert!(o.status.success(), "sylva {args:?} failed: {}", stderr(&o));
    stdout(&o)
}

fn json(args: &[&str]) -> Value {
    let text = ok(args);
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("bad JSON from {args:?}: {e}\n{text}"))
}

/// Runs a command that must fail with `code`, without a panic; returns stderr.
fn fails(args: &[&str], code: i32) -> String {
    let o = sylva(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(code), "sylva {args:?}: stderr {err}");
    assert!(!err.contains("panicked"), "sylva {args:?} panicked: {err}");
    assert!(
        err.contains("error"),
        "sylva {args:?}: no error message: {err}"
    );
    err
}

fn vec_of(v: &Value, key: &str) -> Vec<f64> {
    v[key]
        .as_array()
        .unwrap_or_else(|| panic!("no array `{key}` in {v}"))
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn mat_of(v: &Value) -> Vec<Vec<f64>> {
    v["M"]
        .as_array()
        .expect("M")
        .iter()
        .map(|r| {
            r.as_array()
                .expect("row")
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

fn csv(x: &[f64]) -> String {
    x.iter()
        .map(|v| format!("{v:e}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// `|a − b| ≤ tol · max(1, |a|, |b|)` elementwise.
fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let s = 1f64.max(x.abs()).max(y.abs());
        assert!((x - y).abs() <= tol * s, "{what}[{i}]: {x} vs {y}");
    }
}

/// A fixed pseudo-random sequence in [−1, 1].
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    fn vec(&mut self, n: usize, scale: f64) -> Vec<f64> {
        (0..n).map(|_| scale * self.next()).collect()
    }
}

// ---------------------------------------------------------------------------
// models

#[test]
fn models_lists_the_builtins_with_their_dof() {
    let table = ok(&["models"]);
    let dof = |name: &str| -> usize {
        let line = table
            .lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("{name} missing from\n{table}"));
        line.split_whitespace().nth(1).unwrap().parse().unwrap()
    };
    // the paper's 8-, 5- and 3-dof models
    assert_eq!(dof("feric8"), 8);
    assert_eq!(dof("feric5"), 5);
    assert_eq!(dof("feric3"), 3);
    assert!(table.contains("bounce(s) pitch(s) roll(s) swing(a) boom(a) stick(a) pin(p) head(p)"));
    assert!(table.contains("a = actuated"), "legend missing");

    let v = json(&["models", "--json"]);
    let list = v.as_array().unwrap();
    let f3 = list.iter().find(|m| m["name"] == "feric3").unwrap();
    assert_eq!(f3["dof"], 3);
    let names: Vec<&str> = f3["coordinates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["swing", "boom", "stick"]);
    let inv = f3["op_counts"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["function"] == "inverse_dynamics")
        .unwrap();
    let sum: u64 = ["mul", "add", "div", "sin_cos", "exp_tanh"]
        .iter()
        .map(|k| inv[k].as_u64().unwrap())
        .sum();
    assert_eq!(inv["total"].as_u64().unwrap(), sum);
    assert!(sum > 0);
}

// ---------------------------------------------------------------------------
// eval

/// G of feric3 at q = 0 by hand statics from the numbers of model/feric.toml:
/// base locked level, boom pivot at (0.6 + 0.3, 0, 1.9), boom raised 55°,
/// stick at −4°, the Hooke point 5 m along the stick with pin and head
/// hanging straight below it. Boom and stick axes are −y, so the holding
/// torque is g Σ m (x_com − x_pivot).
fn feric3_gravity_by_hand() -> [f64; 3] {
    let (s55, c55) = 55f64.to_radians().sin_cos();
    let (s4, c4) = (-4f64).to_radians().sin_cos();
    let o2 = [0.9, 1.9]; // (x, z)
    let boom_com = o2[0] + 2.4 * c55 - 0.15 * s55;
    let o3 = [o2[0] + 5.2 * c55, o2[1] + 5.2 * s55];
    let stick_com = o3[0] + 2.15 * c4;
    let o4 = [o3[0] + 5.0 * c4, o3[1] + 5.0 * s4];
    let hanging = 40.0 + 1165.0; // pin and head, COMs straight below o4
    let boom = G0
        * (1150.0 * (boom_com - o2[0]) + 660.0 * (stick_com - o2[0]) + hanging * (o4[0] - o2[0]));
    let stick = G0 * (660.0 * (stick_com - o3[0]) + hanging * (o4[0] - o3[0]));
    [0.0, boom, stick]
}

#[test]
fn eval_feric3_at_home_holds_gravity_as_computed_by_hand() {
    let v = json(&["eval", "feric3", "--json"]);
    assert_eq!(v["model"], "feric3");
    assert_eq!(v["evaluator"], "generated");
    let coords = v["coordinates"].as_array().unwrap();
    assert_eq!(coords[1]["name"], "boom");
    assert_eq!(coords[1]["joint"], "revolute");
    assert_eq!(coords[1]["role"], "actuated");
    let hand = feric3_gravity_by_hand();
    close(&vec_of(&v, "G"), &hand, 1e-9, "G");
    close(&vec_of(&v, "tau"), &hand, 1e-9, "tau");
    close(&vec_of(&v, "V"), &[0.0; 3], 1e-12, "V");
    close(&vec_of(&v, "F"), &[0.0; 3], 1e-12, "F");
    // the interpreted path agrees
    let w = json(&["eval", "model/feric.toml", "--variant", "feric3", "--json"]);
    assert_eq!(w["evaluator"], "interpreted");
    close(&vec_of(&w, "tau"), &hand, 1e-9, "interpreted tau");
}

#[test]
fn eval_tau_is_m_qdd_plus_v_g_f() {
    let mut r = Lcg(7);
    for model in ["feric8", "feric5", "feric3"] {
        let n = json(&["eval", model, "--json"])["q"]
            .as_array()
            .unwrap()
            .len();
        let (q, qd, qdd) = (r.vec(n, 0.5), r.vec(n, 0.8), r.vec(n, 2.0));
        let v = json(&[
            "eval",
            model,
            "--q",
            &csv(&q),
            "--qd",
            &csv(&qd),
            "--qdd",
            &csv(&qdd),
            "--json",
        ]);
        assert_eq!(v["computed"], "tau");
        close(&vec_of(&v, "q"), &q, 1e-15, "q echo");
        close(&vec_of(&v, "qdd"), &qdd, 1e-15, "qdd echo");
        let m = mat_of(&v);
        let (vv, g, f) = (vec_of(&v, "V"), vec_of(&v, "G"), vec_of(&v, "F"));
        let sum: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| m[i][j] * qdd[j]).sum::<f64>() + vv[i] + g[i] + f[i])
            .collect();
        close(&vec_of(&v, "tau"), &sum, 1e-9, model);
        for (i, row) in m.iter().enumerate() {
            for (j, x) in row.iter().enumerate() {
                assert!(
                    (x - m[j][i]).abs() <= 1e-9 * row[i].abs().max(1.0),
                    "M symmetric"
                );
            }
        }
    }
}

#[test]
fn eval_generated_and_interpreted_agree() {
    let mut r = Lcg(99);
    for model in ["feric8", "feric5", "feric3"] {
        let n = json(&["eval", model, "--json"])["q"]
            .as_array()
            .unwrap()
            .len();
        for _ in 0..2 {
            let (q, qd, qdd) = (
                csv(&r.vec(n, 1.0)),
                csv(&r.vec(n, 1.0)),
                csv(&r.vec(n, 3.0)),
            );
            let args = ["--q", &q, "--qd", &qd, "--qdd", &qdd, "--json"];
            let a = json(&[&["eval", model][..], &args].concat());
            let b = json(&[&["eval", "model/feric.toml", "--variant", model][..], &args].concat());
            assert_eq!(a["evaluator"], "generated");
            assert_eq!(b["evaluator"], "interpreted");
            assert_eq!(a["coordinates"], b["coordinates"]);
            for key in ["V", "G", "F", "tau"] {
                close(&vec_of(&a, key), &vec_of(&b, key), 1e-9, key);
            }
            let (ma, mb) = (mat_of(&a), mat_of(&b));
            for i in 0..n {
                close(&ma[i], &mb[i], 1e-9, "M");
            }
        }
    }
}

#[test]
fn eval_forward_dynamics_inverts_inverse_dynamics() {
    let mut r = Lcg(3);
    for model in ["feric8", "feric3"] {
        let n = json(&["eval", model, "--json"])["q"]
            .as_array()
            .unwrap()
            .len();
        let (q, qd, tau) = (
            csv(&r.vec(n, 0.4)),
            csv(&r.vec(n, 0.5)),
            csv(&r.vec(n, 5e4)),
        );
        let fwd = json(&[
            "eval", model, "--q", &q, "--qd", &qd, "--tau", &tau, "--json",
        ]);
        assert_eq!(fwd["computed"], "qdd");
        close(&vec_of(&fwd, "tau"), &r_parse(&tau), 1e-15, "tau echo");
        let qdd = csv(&vec_of(&fwd, "qdd"));
        let inv = json(&[
            "eval", model, "--q", &q, "--qd", &qd, "--qdd", &qdd, "--json",
        ]);
        close(&vec_of(&inv, "tau"), &r_parse(&tau), 1e-8, model);
    }
}

fn r_parse(s: &str) -> Vec<f64> {
    s.split(',').map(|x| x.parse().unwrap()).collect()
}

#[test]
fn eval_named_values_and_degrees() {
    let a = json(&[
        "eval",
        "feric3",
        "--q",
        "boom=10,stick=-5",
        "--deg",
        "--json",
    ]);
    let want = [0.0, 10f64.to_radians(), (-5f64).to_radians()];
    close(&vec_of(&a, "q"), &want, 1e-15, "q in rad");
    let b = json(&["eval", "feric3", "--q", &csv(&want), "--json"]);
    close(&vec_of(&a, "tau"), &vec_of(&b, "tau"), 1e-12, "same state");
    // --deg leaves the prismatic bounce in metres
    let c = json(&[
        "eval",
        "feric8",
        "--q",
        "bounce=0.01,pitch=1",
        "--deg",
        "--json",
    ]);
    let q = vec_of(&c, "q");
    assert_eq!(q[0], 0.01);
    assert!((q[1] - 1f64.to_radians()).abs() < 1e-16);
    // human output is a table with every coordinate
    let t = ok(&["eval", "feric3", "--q", "0,0.2,-0.1"]);
    for name in ["swing", "boom", "stick", "M(q)", "tau"] {
        assert!(t.contains(name), "{name} missing in\n{t}");
    }
}

#[test]
fn eval_rejects_bad_input_with_clear_messages() {
    let e = fails(&["eval", "nosuchmodel"], 2);
    assert!(
        e.contains("nosuchmodel") && e.contains("feric8") && e.contains("feric3"),
        "{e}"
    );
    let e = fails(&["eval", "feric3", "--q", "1,2"], 2);
    assert!(
        e.contains("--q has 2 values") && e.contains("3 coordinates"),
        "{e}"
    );
    let e = fails(&["eval", "feric3", "--q", "bom=1"], 2);
    assert!(
        e.contains("`bom`") && e.contains("swing, boom, stick"),
        "{e}"
    );
    let e = fails(&["eval", "feric3", "--qd", "1,x,2"], 2);
    assert!(
        e.contains("--qd") && e.contains("`x`") && e.contains("boom"),
        "{e}"
    );
    let e = fails(&["eval", "feric3", "--q", "nan,0,0"], 2);
    assert!(e.contains("finite"), "{e}");
    let e = fails(&["eval", "feric3", "--q", "boom=1,boom=2"], 2);
    assert!(e.contains("twice"), "{e}");
    let e = fails(&["eval", "feric3", "--q", "0.1,boom=2,0"], 2);
    assert!(e.contains("mixes"), "{e}");
    fails(&["eval", "feric3", "--qdd", "0,0,0", "--tau", "0,0,0"], 2);
    let e = fails(&["eval", "feric3", "--variant", "feric5"], 2);
    assert!(e.contains("--variant"), "{e}");
    let e = fails(&["eval", "model/feric.toml", "--variant", "feric9"], 2);
    assert!(e.contains("feric9") && e.contains("feric5"), "{e}");
    let e = fails(&["eval", "does/not/exist.toml"], 1);
    assert!(
        e.contains("does/not/exist.toml") && e.contains("cannot read"),
        "{e}"
    );
    fails(&["eval"], 2);
    fails(&["frobnicate"], 2);
}

#[test]
fn toml_errors_name_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.toml");
    std::fs::write(&path, "[machine]\nname = \"x\"\ndescription = \n").unwrap();
    let p = path.to_str().unwrap();
    for args in [
        vec!["eval", p],
        vec!["generate", p, "-o", "-"],
        vec!["export", "urdf", p, "-o", "-"],
    ] {
        let e = fails(&args, 1);
        assert!(e.contains(&format!("{p}:3:")), "{args:?}: {e}");
        assert!(e.contains("help:"), "{e}");
    }
}

// ---------------------------------------------------------------------------
// generate

#[test]
fn generate_is_byte_identical_to_the_build_output() {
    let dir = tempfile::tempdir().unwrap();
    for (variant, file) in [
        (None, "feric8.rs"),
        (Some("feric3"), "feric3.rs"),
        (Some("feric5"), "feric5.rs"),
    ] {
        let built = std::fs::read_to_string(Path::new(env!("OUT_DIR")).join(file)).unwrap();
        let out = dir.path().join(file);
        let mut args = vec!["generate", "model/feric.toml", "-o", out.to_str().unwrap()];
        if let Some(v) = variant {
            args.extend(["--variant", v]);
        }
        ok(&args);
        assert!(
            std::fs::read_to_string(&out).unwrap() == built,
            "{file} differs from the build"
        );
        args[3] = "-";
        assert!(ok(&args) == built, "{file} on stdout differs");
    }
    // atomic write: nothing but the outputs is left behind
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["feric3.rs", "feric5.rs", "feric8.rs"]);
    let e = fails(
        &[
            "generate",
            "model/feric.toml",
            "-o",
            "-",
            "--variant",
            "nope",
        ],
        2,
    );
    assert!(e.contains("nope") && e.contains("feric3"), "{e}");
    let e = fails(
        &[
            "generate",
            "model/feric.toml",
            "-o",
            "/nonexistent-dir/x.rs",
        ],
        1,
    );
    assert!(e.contains("/nonexistent-dir/x.rs"), "{e}");
}

// ---------------------------------------------------------------------------
// export urdf

fn attr_f(n: roxmltree::Node<'_, '_>, key: &str) -> f64 {
    n.attribute(key)
        .unwrap_or_else(|| panic!("<{}> has no {key}", n.tag_name().name()))
        .parse()
        .unwrap()
}

fn triple(n: roxmltree::Node<'_, '_>, key: &str) -> [f64; 3] {
    let v: Vec<f64> = n
        .attribute(key)
        .unwrap()
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    [v[0], v[1], v[2]]
}

fn child<'a, 'i>(n: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    n.children().find(|c| c.has_tag_name(tag))
}

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

/// URDF: R = Rz(yaw) · Ry(pitch) · Rx(roll).
fn rpy_matrix([r, p, y]: [f64; 3]) -> Mat3 {
    let (sr, cr) = r.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (sy, cy) = y.sin_cos();
    let rx = [[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]];
    let ry = [[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]];
    let rz = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]];
    mul(&rz, &mul(&ry, &rx))
}

/// Rebuilds a machine from nothing but the URDF text (URDF conventions:
/// joint origin rpy, inertia tensor entries, inertial origin at the COM);
/// fixed joints become coordinates locked at 0. Returns the machine and the
/// names of the movable joints in document order.
fn machine_from_urdf(text: &str) -> (Machine, Vec<String>) {
    let doc = roxmltree::Document::parse(text).expect("well-formed XML");
    let robot = doc.root_element();
    assert!(robot.has_tag_name("robot"));
    let link_body = |name: &str| -> Body {
        let link = robot
            .children()
            .find(|c| c.has_tag_name("link") && c.attribute("name") == Some(name))
            .unwrap_or_else(|| panic!("no link {name}"));
        let inertial = child(link, "inertial").expect("inertial");
        let origin = child(inertial, "origin").unwrap();
        assert_eq!(triple(origin, "rpy"), [0.0; 3]);
        let i = child(inertial, "inertia").unwrap();
        let e = |k| attr_f(i, k);
        Body {
            mass: attr_f(child(inertial, "mass").unwrap(), "value"),
            com: triple(origin, "xyz"),
            inertia: [
                [e("ixx"), e("ixy"), e("ixz")],
                [e("ixy"), e("iyy"), e("iyz")],
                [e("ixz"), e("iyz"), e("izz")],
            ],
        }
    };
    let mut joints: Vec<Joint> = Vec::new();
    let mut child_links: Vec<String> = Vec::new();
    let mut movable = Vec::new();
    for j in robot.children().filter(|c| c.has_tag_name("joint")) {
        let name = j.attribute("name").unwrap().to_string();
        let parent_link = child(j, "parent").unwrap().attribute("link").unwrap();
        let child_link = child(j, "child")
            .unwrap()
            .attribute("link")
            .unwrap()
            .to_string();
        let parent = if parent_link == "world" {
            None
        } else {
            Some(
                child_links
                    .iter()
                    .position(|l| l == parent_link)
                    .expect("parent joint first"),
            )
        };
        let origin = child(j, "origin").unwrap();
        let ty = j.attribute("type").unwrap();
        let (kind, axis, locked) = match ty {
            "revolute" | "prismatic" => {
                let limit = child(j, "limit").expect("URDF requires <limit>");
                for k in ["lower", "upper", "effort", "velocity"] {
                    assert!(attr_f(limit, k).is_finite());
                }
                movable.push(name.clone());
                let kind = if ty == "revolute" {
                    JointKind::Revolute
                } else {
                    JointKind::Prismatic
                };
                (kind, triple(child(j, "axis").unwrap(), "xyz"), None)
            }
            "fixed" => (JointKind::Revolute, [0.0, 0.0, 1.0], Some(0.0)),
            other => panic!("unexpected joint type {other}"),
        };
        joints.push(Joint {
            name,
            parent,
            origin: Transform {
                rotation: rpy_matrix(triple(origin, "rpy")),
                translation: triple(origin, "xyz"),
            },
            axis,
            kind,
            role: Role::Actuated,
            effects: JointEffects::default(),
            limits: None,
            body: link_body(&child_link),
            locked,
        });
        child_links.push(child_link);
    }
    let m = Machine {
        name: robot.attribute("name").unwrap().into(),
        description: String::new(),
        gravity: [0.0, 0.0, -G0],
        joints,
        variants: Vec::new(),
        couplings: Vec::new(),
        tyres: Vec::new(),
    };
    (m, movable)
}

fn export(model: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("m.urdf");
    ok(&["export", "urdf", model, "-o", out.to_str().unwrap()]);
    std::fs::read_to_string(out).unwrap()
}

/// Total mass from model/feric.toml: base, swing, boom, stick, pin, head.
const FERIC_MASS: f64 = 12000.0 + 600.0 + 1150.0 + 660.0 + 40.0 + 1165.0;

#[test]
fn urdf_rebuilds_the_generated_mass_matrix_and_gravity() {
    let mut r = Lcg(2024);
    // feric3: five fixed joints with locks folded into origins
    let text = export("feric3");
    assert!(text.contains("Generated by sylva") && text.contains("model/feric.toml"));
    let (m3, movable) = machine_from_urdf(&text);
    assert_eq!(m3.joints.len(), 8, "one URDF joint per machine joint");
    assert_eq!(text.matches("<joint ").count(), 8);
    assert_eq!(movable, ["swing", "boom", "stick"]);
    assert!(
        (m3.total_mass() - FERIC_MASS).abs() < 1e-9,
        "{}",
        m3.total_mass()
    );
    let d3 = Dynamics::new(m3);
    for _ in 0..5 {
        let q: [f64; 3] = std::array::from_fn(|_| 1.5 * r.next());
        let want = sylva::models::feric3::mass_matrix(&q);
        let got = d3.mass_matrix(&q);
        for i in 0..3 {
            close(&got[i], &want[i], 1e-9, "feric3 M from URDF");
        }
        close(
            &d3.gravity(&q),
            &sylva::models::feric3::gravity(&q),
            1e-9,
            "feric3 G from URDF",
        );
    }

    // feric8: every joint movable (prismatic bounce, revolute rest)
    let text = export("feric8");
    assert!(
        text.contains("k = ") && text.contains("preload"),
        "spring data in the header"
    );
    assert!(text.contains("-9.80665"), "gravity stated");
    let (m8, movable) = machine_from_urdf(&text);
    assert_eq!(movable.len(), 8);
    assert_eq!(movable[0], "bounce");
    assert!((m8.total_mass() - FERIC_MASS).abs() < 1e-9);
    let d8 = Dynamics::new(m8);
    for _ in 0..5 {
        let q: [f64; 8] = std::array::from_fn(|i| if i == 0 { 0.1 } else { 1.0 } * r.next());
        let want = sylva::models::feric8::mass_matrix(&q);
        let got = d8.mass_matrix(&q);
        for i in 0..8 {
            close(&got[i], &want[i], 1e-9, "feric8 M from URDF");
        }
        close(
            &d8.gravity(&q),
            &sylva::models::feric8::gravity(&q),
            1e-9,
            "feric8 G from URDF",
        );
    }
}

#[test]
fn urdf_from_a_toml_path_and_escaping() {
    // a TOML path with --variant gives the same links and joints as the built-in
    let a = export("feric3");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("v.urdf");
    ok(&[
        "export",
        "urdf",
        "model/feric.toml",
        "--variant",
        "feric3",
        "-o",
        out.to_str().unwrap(),
    ]);
    let b = std::fs::read_to_string(out).unwrap();
    let body = |s: &str| s[s.find("<robot").unwrap()..].to_string();
    assert_eq!(body(&a), body(&b));

    // text that is special in XML and in comments survives
    let toml = dir.path().join("odd.toml");
    std::fs::write(
        &toml,
        "[machine]\nname = \"odd\"\ndescription = \"a -- b <c> & 'd' --\"\n\n[[link]]\n\
         name = \"slide\"\njoint = \"prismatic\"\nrole = \"actuated\"\nmass = 2.0\n",
    )
    .unwrap();
    let text = ok(&["export", "urdf", toml.to_str().unwrap(), "-o", "-"]);
    let doc = roxmltree::Document::parse(&text).expect("well-formed");
    let comment = doc
        .root()
        .children()
        .find(|n| n.is_comment())
        .unwrap()
        .text()
        .unwrap();
    assert!(comment.contains("<c> & 'd'"), "{comment}");
    let (m, movable) = machine_from_urdf(&text);
    assert_eq!(movable, ["slide"]);
    assert_eq!(m.total_mass(), 2.0);
    let e = fails(&["export", "urdf", "feric99", "-o", "-"], 2);
    assert!(e.contains("feric8"), "{e}");
}
