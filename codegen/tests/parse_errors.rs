//! Parser tests: the FERIC model, hand-checked frames and mass properties,
//! one test per rejected input (checking the reported line and the help), and
//! a never-panics property test.

use std::f64::consts::PI;

use proptest::prelude::*;
use sylva_codegen::{JointKind, Machine, ModelError, Role, load_machine, parse_machine};

const G0: f64 = 9.80665;

fn feric_src() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../model/feric.toml");
    std::fs::read_to_string(path).expect("model/feric.toml exists")
}

fn feric() -> Machine {
    parse_machine(&feric_src(), "feric.toml").unwrap_or_else(|e| panic!("{e}"))
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

fn assert_close(a: f64, b: f64) {
    assert!(close(a, b), "{a} != {b}");
}

fn assert_mat(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) {
    for r in 0..3 {
        for c in 0..3 {
            assert!(close(a[r][c], b[r][c]), "[{r}][{c}]: {a:?} != {b:?}");
        }
    }
}

fn joint<'m>(m: &'m Machine, name: &str) -> &'m sylva_codegen::Joint {
    m.joints
        .iter()
        .find(|j| j.name == name)
        .unwrap_or_else(|| panic!("no joint {name}"))
}

/// 1-based line of the `nth` (0-based) line containing `needle`.
fn line_of_nth(src: &str, needle: &str, nth: usize) -> usize {
    src.lines()
        .enumerate()
        .filter(|(_, l)| l.contains(needle))
        .nth(nth)
        .map(|(i, _)| i + 1)
        .unwrap_or_else(|| panic!("`{needle}` not in test source"))
}

fn line_of(src: &str, needle: &str) -> usize {
    line_of_nth(src, needle, 0)
}

/// Parses `src`, expects an error on the line containing `needle`, whose
/// message contains `msg` and whose help contains `help`.
#[track_caller]
fn expect_err(src: &str, needle: &str, msg: &str, help: &str) -> ModelError {
    expect_err_at(src, line_of(src, needle), msg, help)
}

#[track_caller]
fn expect_err_at(src: &str, line: usize, msg: &str, help: &str) -> ModelError {
    let e = match parse_machine(src, "test.toml") {
        Ok(_) => panic!("expected an error containing `{msg}`, got Ok for:\n{src}"),
        Err(e) => e,
    };
    assert_eq!(e.file, "test.toml");
    assert_eq!(e.line, line, "wrong line for error: {e}\nsource:\n{src}");
    assert!(e.col >= 1);
    assert!(
        e.message.contains(msg),
        "message `{}` lacks `{msg}`",
        e.message
    );
    assert!(e.help.contains(help), "help `{}` lacks `{help}`", e.help);
    assert!(e.help.len() > 10, "help too short: {}", e.help);
    e
}

const HEADER: &str = "[machine]\nname = \"m\"\n";

/// A one-link machine with `extra` lines appended to the link.
fn one_link(extra: &str) -> String {
    format!(
        "{HEADER}\n[[link]]\nname = \"a\"\njoint = \"revolute\"\nrole = \"actuated\"\nmass = 1.0\n{extra}\n"
    )
}

#[test]
fn joint_spring_reaches_the_machine() {
    let m = parse_machine(
        &one_link("spring_stiffness = 4.0e4\nspring_rest_deg = -30.0"),
        "t.toml",
    )
    .expect("parses");
    let fx = &m.joints[0].effects;
    assert_eq!(fx.spring_stiffness, 4.0e4);
    assert!((fx.spring_rest + 30f64.to_radians()).abs() < 1e-15);
    // F(q, 0) = k (q − rest)
    let f = sylva_codegen::Dynamics::new(m).joint_forces(&[0.2], &[0.0]);
    assert!((f[0] - 4.0e4 * (0.2 + 30f64.to_radians())).abs() < 1e-9);
}

#[test]
fn joint_spring_errors_name_the_key_and_the_fix() {
    expect_err(
        &one_link("spring_rest = 0.1"),
        "spring_rest",
        "without `spring_stiffness`",
        "add `spring_stiffness`",
    );
    let prismatic = one_link("spring_stiffness = 10.0\nspring_rest_deg = 5.0")
        .replace("\"revolute\"", "\"prismatic\"");
    expect_err(
        &prismatic,
        "spring_rest_deg",
        "spring_rest_deg",
        "spring_rest",
    );
    let sd = one_link("stiffness = 1.0\ndamping = 1.0\nspring_stiffness = 10.0")
        .replace("\"actuated\"", "\"spring-damper\"");
    expect_err(
        &sd,
        "spring_stiffness",
        "actuated or passive",
        "`stiffness` and `rest`",
    );
    // the spring-damper keys on an actuated joint point to the joint spring
    expect_err(
        &one_link("stiffness = 1.0"),
        "stiffness",
        "only allowed",
        "spring_stiffness",
    );
}

#[test]
fn quadratic_damping_and_cubic_stiffness_reach_the_machine() {
    let src = one_link("quadratic_damping = 7.5");
    let m = parse_machine(&src, "test.toml").expect("parses");
    assert_eq!(m.joints[0].effects.quadratic_damping, 7.5);
    let src = with_base(
        "dofs = [\"bounce\", \"pitch\"]\nstiffness = { bounce = 1.0e5, pitch = 2.0e5 }\n\
         damping = { bounce = 1.0, pitch = 1.0 }\nstiffness_cubic = { pitch = 3.0e7 }",
    );
    let m = parse_machine(&src, "test.toml").expect("parses");
    let cubic = |name: &str| match m.joints.iter().find(|j| j.name == name).map(|j| j.role) {
        Some(Role::SpringDamper {
            stiffness_cubic, ..
        }) => stiffness_cubic,
        other => panic!("{name}: {other:?}"),
    };
    assert_eq!((cubic("bounce"), cubic("pitch")), (0.0, 3.0e7));
    // an entry for a dof the base does not have is an error, not ignored
    let src = with_base(
        "dofs = [\"pitch\"]\nstiffness = { pitch = 2.0e5 }\ndamping = { pitch = 1.0 }\n\
         stiffness_cubic = { roll = 3.0e7 }",
    );
    expect_err(
        &src,
        "stiffness_cubic",
        "not among the base `dofs`",
        "add \"roll\" to `dofs`",
    );
    let src = with_base(
        "dofs = [\"pitch\"]\nstiffness = { pitch = 2.0e5 }\ndamping = { pitch = 1.0 }\n\
         stiffness_cubic = { yaw = 3.0e7 }",
    );
    assert!(parse_machine(&src, "test.toml").is_err());
    let spring = "role = \"spring-damper\"\nstiffness = 10.0\ndamping = 1.0\nstiffness_cubic = 4.0";
    let src = one_link(spring).replace("role = \"actuated\"\n", "");
    let m = parse_machine(&src, "test.toml").expect("parses");
    assert!(matches!(
        m.joints[0].role,
        Role::SpringDamper {
            stiffness_cubic: 4.0,
            ..
        }
    ));
}

/// A machine with a compliant base described by `base` lines and one link.
fn with_base(base: &str) -> String {
    format!(
        "{HEADER}\n[base]\nmass = 1000.0\ninertia = {{ ixx = 1.0, iyy = 1.0, izz = 1.0 }}\n{base}\n\n\
         [[link]]\nname = \"a\"\njoint = \"revolute\"\nrole = \"actuated\"\nmass = 1.0\n"
    )
}

// ---------------------------------------------------------------------------
// The FERIC model

#[test]
fn feric_coordinates() {
    let m = feric();
    assert_eq!(m.name, "feric8");
    let names: Vec<&str> = m.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "bounce", "pitch", "roll", "swing", "boom", "stick", "pin", "head"
        ]
    );
    assert_eq!(m.dof(), 8);
    assert_eq!(m.free(), (0..8).collect::<Vec<_>>());
    // A chain: every joint's parent is the previous one.
    for (i, j) in m.joints.iter().enumerate() {
        assert_eq!(j.parent, i.checked_sub(1), "{}", j.name);
        assert!(j.locked.is_none());
    }
    assert_eq!(m.gravity, [0.0, 0.0, -G0]);
    // Base coordinates.
    let kinds: Vec<JointKind> = m.joints.iter().map(|j| j.kind).collect();
    assert_eq!(kinds[0], JointKind::Prismatic);
    assert!(kinds[1..].iter().all(|&k| k == JointKind::Revolute));
    assert_eq!(m.joints[0].axis, [0.0, 0.0, 1.0]);
    assert_eq!(m.joints[1].axis, [0.0, 1.0, 0.0]);
    assert_eq!(m.joints[2].axis, [1.0, 0.0, 0.0]);
    for j in &m.joints[..3] {
        assert_eq!(j.origin, sylva_codegen::Transform::IDENTITY);
        assert!(matches!(
            j.role,
            Role::SpringDamper { rest, preload_equilibrium: true, .. } if rest == 0.0
        ));
    }
    assert_eq!(m.joints[0].body.mass, 0.0);
    assert_eq!(m.joints[1].body.mass, 0.0);
    assert_eq!(m.joints[2].body.mass, 12000.0, "roll carries the base body");
    // Roles of the arm.
    for n in ["swing", "boom", "stick"] {
        assert_eq!(joint(&m, n).role, Role::Actuated);
    }
    for n in ["pin", "head"] {
        let j = joint(&m, n);
        assert_eq!(j.role, Role::Passive);
        assert!(j.effects.viscous > 0.0);
    }
    // Table I inertias (tensor entries are minus the products).
    let boom = &joint(&m, "boom").body.inertia;
    assert_mat(
        boom,
        &[
            [17.0, -0.36, 0.70],
            [-0.36, 926.0, 0.09],
            [0.70, 0.09, 929.0],
        ],
    );
    let head = &joint(&m, "head").body.inertia;
    assert_mat(
        head,
        &[[0.0, 0.0, 0.0], [0.0, 1265.0, 0.0], [0.0, 0.0, 1265.0]],
    );
}

#[test]
fn feric_hooke_axis_points_down_at_home() {
    let m = feric();
    // Compose origins up to the pin: its x axis must be world -z.
    let mut rot = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for j in &m.joints {
        rot = matmul(&rot, &j.origin.rotation);
        if j.name == "pin" || j.name == "head" {
            let x = [rot[0][0], rot[1][0], rot[2][0]];
            assert!(
                close(x[0], 0.0) && close(x[1], 0.0) && close(x[2], -1.0),
                "{x:?}"
            );
        }
    }
}

fn matmul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

#[test]
fn feric_tyre_stiffness_and_damping() {
    let m = feric();
    let k = 49.23 * 9.80665 * 1000.0; // N/m per tyre
    let (x, y) = (1.8, 1.1);
    let total = m.total_mass();
    let b = 2.0 * 0.035 * (k * total / 4.0).sqrt();
    let expect = [
        ("bounce", 4.0 * k, 4.0 * b),
        ("roll", 4.0 * k * y * y, 4.0 * b * y * y),
        ("pitch", 4.0 * k * x * x, 4.0 * b * x * x),
    ];
    for (name, ks, bs) in expect {
        match joint(&m, name).role {
            Role::SpringDamper {
                stiffness, damping, ..
            } => {
                assert_close(stiffness, ks);
                assert_close(damping, bs);
            }
            r => panic!("{name}: {r:?}"),
        }
    }
    // The numbers quoted in the docs.
    assert!((joint(&m, "bounce").role != Role::Passive) && (1.93e6 - 4.0 * k).abs() < 1e4);
}

#[test]
fn feric_variants() {
    let m = feric();
    let names: Vec<&str> = m.variants.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["feric5", "feric3"]);
    let f5 = &m.variants[0];
    assert_eq!(f5.locks, vec![(0, 0.0), (1, 0.0), (2, 0.0)]);
    let f3 = &m.variants[1];
    assert_eq!(
        f3.locks,
        vec![(0, 0.0), (1, 0.0), (2, 0.0), (6, 0.0), (7, 0.0)]
    );
    let m5 = m.variant("feric5").expect("feric5");
    assert_eq!(m5.dof(), 5);
    assert_eq!(m5.free(), vec![3, 4, 5, 6, 7]);
    let m3 = m.variant("feric3").expect("feric3");
    assert_eq!(m3.dof(), 3);
    let free: Vec<&str> = m3
        .free()
        .iter()
        .map(|&i| m3.joints[i].name.as_str())
        .collect();
    assert_eq!(free, ["swing", "boom", "stick"]);
}

#[test]
fn load_machine_reads_feric_and_reports_missing_files() {
    let path = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../model/feric.toml"));
    let m = load_machine(path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.joints.len(), 8);
    let missing = std::path::Path::new("/nonexistent/dir/nothing.toml");
    let e = load_machine(missing).unwrap_err();
    assert_eq!(e.file, "/nonexistent/dir/nothing.toml");
    assert_eq!((e.line, e.col), (1, 1));
    assert!(e.message.contains("cannot read"), "{e}");
    assert!(
        e.to_string()
            .starts_with("/nonexistent/dir/nothing.toml:1:1: cannot read")
    );
}

// ---------------------------------------------------------------------------
// Frames, gravity, mass properties

#[test]
fn mdh_transform_hand_checked() {
    let src = one_link("a = 0.6\nalpha_deg = 90.0\nd = 1.8\ntheta_deg = 30.0");
    let m = parse_machine(&src, "t").unwrap_or_else(|e| panic!("{e}"));
    let j = &m.joints[0];
    assert_eq!(
        j.parent, None,
        "no base: the first link attaches to the world"
    );
    let (c, s) = ((PI / 6.0).cos(), (PI / 6.0).sin());
    // Rx(90°)·Rz(30°)
    assert_mat(
        &j.origin.rotation,
        &[[c, -s, 0.0], [0.0, 0.0, -1.0], [s, c, 0.0]],
    );
    // (a, 0, 0) + Rx(90°)·(0, 0, d) = (0.6, -1.8, 0)
    let t = j.origin.translation;
    assert!(
        close(t[0], 0.6) && close(t[1], -1.8) && close(t[2], 0.0),
        "{t:?}"
    );
    assert_eq!(j.axis, [0.0, 0.0, 1.0]);
    assert_eq!(j.kind, JointKind::Revolute);
    assert_eq!(j.effects.coulomb_smoothing, 0.01);

    // Radians give the same frame; a prismatic joint also moves along z.
    let src = one_link("a = 0.6\nalpha = 1.5707963267948966\nd = 1.8\ntheta = 0.5235987755982988")
        .replace("\"revolute\"", "\"prismatic\"");
    let m2 = parse_machine(&src, "t").unwrap_or_else(|e| panic!("{e}"));
    assert_mat(&m2.joints[0].origin.rotation, &j.origin.rotation);
    assert_eq!(m2.joints[0].kind, JointKind::Prismatic);
}

#[test]
fn explicit_origin_and_axis() {
    let src = one_link(
        "origin_xyz = [1.0, 2.0, 3.0]\norigin_rpy_deg = [0.0, 0.0, 90.0]\naxis = [0.0, 3.0, 4.0]",
    );
    let m = parse_machine(&src, "t").unwrap_or_else(|e| panic!("{e}"));
    let j = &m.joints[0];
    assert_eq!(j.origin.translation, [1.0, 2.0, 3.0]);
    assert_mat(
        &j.origin.rotation,
        &[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
    );
    assert_close(j.axis[1], 0.6);
    assert_close(j.axis[2], 0.8);
}

#[test]
fn gravity_slope_sign() {
    let src = format!("{}\n[gravity]\nslope_roll_deg = 20.0\n", one_link(""));
    let m = parse_machine(&src, "t").unwrap_or_else(|e| panic!("{e}"));
    let r = 20f64.to_radians();
    let g = m.gravity;
    assert!(
        close(g[0], 0.0) && close(g[1], -G0 * r.sin()) && close(g[2], -G0 * r.cos()),
        "{g:?}"
    );
    let src = format!("{}\n[gravity]\ng = 10.0\nslope_pitch = 0.1\n", one_link(""));
    let g = parse_machine(&src, "t")
        .unwrap_or_else(|e| panic!("{e}"))
        .gravity;
    assert!(
        close(g[0], 10.0 * 0.1f64.sin()) && close(g[1], 0.0) && close(g[2], -10.0 * 0.1f64.cos())
    );
}

#[test]
fn payload_merge_parallel_axis() {
    let src = format!(
        "{}\n[[payload]]\nlink = \"a\"\nmass = 1.0\ncom = [3.0, 3.0, 0.0]\n",
        one_link("mass_placeholder").replace(
            "mass = 1.0\nmass_placeholder",
            "mass = 2\ninertia = { ixx = 1, iyy = 2, izz = 3 }"
        )
    );
    let m = parse_machine(&src, "t").unwrap_or_else(|e| panic!("{e}"));
    let b = &m.joints[0].body;
    // m = 3, c = (2·0 + 1·3)/3 = (1, 1, 0).
    assert_close(b.mass, 3.0);
    assert_eq!(b.com, [1.0, 1.0, 0.0]);
    // Link: r = (-1,-1,0): 2·(2E − rrᵀ) = [[2,-2,0],[-2,2,0],[0,0,4]].
    // Payload: r = (2,2,0): 1·(8E − rrᵀ) = [[4,-4,0],[-4,4,0],[0,0,8]].
    assert_mat(
        &b.inertia,
        &[[7.0, -6.0, 0.0], [-6.0, 8.0, 0.0], [0.0, 0.0, 15.0]],
    );
}

#[test]
fn tree_parents_and_rigid_base() {
    let src = format!(
        "{HEADER}\n[base]\nmass = 100.0\ninertia = {{ ixx = 1, iyy = 1, izz = 1 }}\ndofs = []\n\n\
         [[link]]\nname = \"a\"\njoint = \"revolute\"\nrole = \"actuated\"\nmass = 1\n\n\
         [[link]]\nname = \"b\"\nparent = \"base\"\njoint = \"prismatic\"\nrole = \"spring-damper\"\n\
         mass = 1\nstiffness = 10\ndamping = 1\nrest = 0.1\n\n\
         [[link]]\nname = \"c\"\nparent = \"a\"\njoint = \"revolute\"\nrole = \"passive\"\nmass = 1\n"
    );
    let m = parse_machine(&src, "t").unwrap_or_else(|e| panic!("{e}"));
    let parents: Vec<Option<usize>> = m.joints.iter().map(|j| j.parent).collect();
    assert_eq!(parents, [None, None, Some(0)]);
    assert_eq!(
        m.joints[1].role,
        Role::SpringDamper {
            stiffness: 10.0,
            damping: 1.0,
            rest: 0.1,
            stiffness_cubic: 0.0,
            preload_equilibrium: false
        }
    );
}

#[test]
fn rod_like_inertia_is_accepted() {
    let src = one_link("inertia = { ixx = 0.0, iyy = 3.3, izz = 3.3 }");
    assert!(parse_machine(&src, "t").is_ok());
    let src = one_link("inertia = { ixx = 1e-10, iyy = 1265.0, izz = 1265.0000000001 }");
    assert!(parse_machine(&src, "t").is_ok());
}

#[test]
fn display_format() {
    let src = one_link("mass = 2.0");
    let e = parse_machine(&src, "x.toml").unwrap_err();
    let s = e.to_string();
    let first = format!("x.toml:{}:{}: {}", e.line, e.col, e.message);
    assert_eq!(s, format!("{first}\n  help: {}", e.help));
}

// ---------------------------------------------------------------------------
// Rejected inputs: one test each.

#[test]
fn malformed_toml() {
    let src = one_link("viscous = = 3");
    expect_err(&src, "viscous", "", "TOML syntax");
}

#[test]
fn unclosed_table_header() {
    let src = format!("{}\n[[payload]\nlink = \"a\"\n", one_link(""));
    expect_err(&src, "[[payload]", "", "syntax");
}

#[test]
fn unknown_key() {
    let src = one_link("masss = 2.0");
    let e = expect_err(&src, "masss", "unknown field `masss`", "remove or rename");
    assert!(
        e.message.contains("expected"),
        "keeps the list of keys: {}",
        e.message
    );
}

#[test]
fn unknown_key_in_inline_table() {
    let src = one_link("inertia = { ixx = 1.0, iyy = 1.0, izz = 1.0, iyx = 0.0 }");
    expect_err(&src, "iyx", "unknown field `iyx`", "remove");
}

#[test]
fn missing_required_field() {
    let src = format!("{HEADER}\n[[link]]\nname = \"a\"\nrole = \"actuated\"\nmass = 1.0\n");
    let e = parse_machine(&src, "t").unwrap_err();
    assert!(e.message.contains("missing field `joint`"), "{e}");
    assert!(e.help.contains("add the missing key"), "{e}");
    // Points at the [[link]] table (its header or its first line).
    let header = line_of(&src, "[[link]]");
    assert!(e.line >= header && e.line <= header + 1, "{e}");
}

#[test]
fn wrong_type() {
    let src = one_link("com = \"centre\"");
    expect_err(&src, "com =", "invalid type", "value type");
}

#[test]
fn wrong_enum_value() {
    let src = one_link("").replace("\"actuated\"", "\"driven\"");
    expect_err(&src, "driven", "unknown variant `driven`", "listed values");
}

#[test]
fn wrong_vector_length() {
    let src = one_link("com = [1.0, 2.0]");
    expect_err(&src, "com =", "invalid length 2", "exactly the number");
}

#[test]
fn name_not_identifier() {
    let src = one_link("").replace("name = \"a\"", "name = \"Big Boom\"");
    expect_err(&src, "Big Boom", "not a valid identifier", "big_boom");
    let src = one_link("").replace("name = \"a\"", "name = \"2nd\"");
    expect_err(&src, "2nd", "not a valid identifier", "lowercase");
    let src = one_link("").replace("name = \"m\"", "name = \"\"");
    expect_err(&src, "name = \"\"", "machine name", "lowercase");
}

#[test]
fn name_is_keyword() {
    let src = one_link("").replace("name = \"a\"", "name = \"type\"");
    expect_err(&src, "\"type\"", "Rust keyword", "type_");
}

#[test]
fn name_reserved() {
    let src = one_link("").replace("name = \"a\"", "name = \"world\"");
    expect_err(&src, "\"world\"", "reserved", "rename");
}

#[test]
fn duplicate_link_name() {
    let src = format!(
        "{}\n[[link]]\nname = \"a\"\njoint = \"revolute\"\nrole = \"passive\"\nmass = 1.0\n",
        one_link("")
    );
    let e = expect_err_at(
        &src,
        line_of_nth(&src, "name = \"a\"", 1),
        "duplicate name `a`",
        "rename",
    );
    assert!(
        e.message
            .contains(&format!("line {}", line_of(&src, "name = \"a\""))),
        "{e}"
    );
}

#[test]
fn duplicate_with_base_dof() {
    let src = with_base("dofs = [\"roll\"]\nstiffness = { roll = 1.0 }")
        .replace("name = \"a\"", "name = \"roll\"");
    expect_err(&src, "name = \"roll\"", "duplicate name `roll`", "rename");
}

#[test]
fn duplicate_variant_name() {
    let src = format!(
        "{}\n[[variant]]\nname = \"a\"\nlock = {{ a = 0.0 }}\n",
        one_link("")
    );
    expect_err_at(
        &src,
        line_of_nth(&src, "name = \"a\"", 1),
        "duplicate name `a`",
        "namespace",
    );
    let src = format!("{}\n[[variant]]\nname = \"m\"\n", one_link(""));
    expect_err_at(
        &src,
        line_of_nth(&src, "name = \"m\"", 1),
        "same name as the machine",
        "different",
    );
}

#[test]
fn unknown_parent() {
    let src = one_link("parent = \"bom\"");
    expect_err(&src, "parent", "unknown parent `bom`", "earlier link");
}

#[test]
fn parent_not_earlier() {
    let src = format!(
        "{}\n[[link]]\nname = \"b\"\njoint = \"revolute\"\nrole = \"passive\"\nmass = 1.0\n",
        one_link("parent = \"b\"")
    );
    expect_err(&src, "parent", "not defined before", "parents first");
    let src = one_link("parent = \"a\"");
    expect_err(&src, "parent", "not defined before", "own ancestor");
}

#[test]
fn parent_is_base_dof() {
    let src = with_base("dofs = [\"bounce\"]\nstiffness = { bounce = 1.0 }").replace(
        "role = \"actuated\"",
        "role = \"actuated\"\nparent = \"bounce\"",
    );
    expect_err(&src, "parent", "base dof", "parent = \"base\"");
}

#[test]
fn negative_mass() {
    let src = one_link("").replace("mass = 1.0", "mass = -800.0");
    expect_err(&src, "mass = -800", "must not be negative", ">= 0");
}

#[test]
fn negative_base_mass() {
    let src = with_base("dofs = []").replace("mass = 1000.0", "mass = -1.0");
    expect_err(&src, "mass = -1.0", "must not be negative", "kg");
}

#[test]
fn zero_mass_with_inertia() {
    let src = one_link("inertia = { ixx = 1.0, iyy = 1.0, izz = 1.0 }")
        .replace("mass = 1.0", "mass = 0.0");
    expect_err(&src, "inertia", "mass = 0", "massless");
}

#[test]
fn inertia_triangle_inequality() {
    let src = one_link("inertia = { ixx = 10.0, iyy = 1.0, izz = 1.0 }");
    expect_err(&src, "inertia", "triangle inequality", "I1 <= I2 + I3");
}

#[test]
fn inertia_not_positive_semidefinite() {
    let src = one_link("inertia = { ixx = 1.0, iyy = 1.0, izz = 1.0, ixy = 5.0 }");
    expect_err(&src, "inertia", "not positive semidefinite", "Ixy");
}

#[test]
fn inertia_negative_moment() {
    let src = one_link("inertia = { ixx = -1.0, iyy = 1.0, izz = 1.0 }");
    expect_err(&src, "inertia", "negative", "kg·m²");
}

#[test]
fn inertia_on_its_own_lines() {
    let src = one_link("\n[link.inertia]\nixx = 10.0\niyy = 1.0\nizz = 1.0");
    expect_err(&src, "[link.inertia]", "triangle inequality", "I1");
}

#[test]
fn non_finite_numbers() {
    let src = one_link("").replace("mass = 1.0", "mass = nan");
    expect_err(&src, "nan", "not a finite number", "inf and nan");
    let src = one_link("d = inf");
    expect_err(&src, "inf", "not a finite number", "inf and nan");
    let src = one_link("com = [0.0, -inf, 0.0]");
    expect_err(&src, "-inf", "com[1]", "inf and nan");
}

#[test]
fn both_units_of_a_pair() {
    let src = one_link("alpha = 1.0\nalpha_deg = 57.0");
    expect_err(&src, "alpha_deg", "both `alpha` and `alpha_deg`", "either");
    let src = one_link("limits = [-1.0, 1.0]\nlimits_deg = [-57.0, 57.0]");
    expect_err(&src, "limits_deg", "both", "either");
}

/// Tyres not symmetric about the centre of mass couple bounce, roll and
/// pitch: the joint forces equal those of the vertical tyre springs,
/// Σ k_t dz_t ∂dz_t/∂q with dz = bounce + y·roll − x·pitch, and a tyre's
/// `stiffness_scale` scales its stiffness alone (not its damping) and its
/// `damping_scale` its damping alone.
#[test]
fn asymmetric_tyres_couple_the_base_dofs() {
    let tyres = [
        ("a", 1.6, 1.0, 3.0e5, 2.0e3, 1.0, 1.0),
        ("b", 1.9, -1.2, 2.0e5, 1.0e3, 0.6, 2.5),
        ("c", -1.5, 0.9, 2.5e5, 3.0e3, 1.0, 0.4),
        ("d", -1.1, -1.3, 4.0e5, 1.5e3, 1.3, 1.0),
    ];
    let mut base = String::from("dofs = [\"bounce\", \"roll\", \"pitch\"]\n");
    for (n, x, y, k, b, sc, ds) in tyres {
        base += &format!(
            "\n[[base.tyre]]\nname = \"{n}\"\nposition = [{x}, {y}]\nstiffness = {k}\n\
             damping = {b}\nstiffness_scale = {sc}\ndamping_scale = {ds}\n"
        );
    }
    let src = format!(
        "{HEADER}\n[[link]]\nname = \"a\"\njoint = \"revolute\"\nrole = \"actuated\"\nmass = 1.0\n\n\
         [base]\nmass = 1000.0\ninertia = {{ ixx = 1.0, iyy = 1.0, izz = 1.0 }}\n{base}"
    );
    let m = parse_machine(&src, "test.toml").unwrap_or_else(|e| panic!("{e}\n{src}"));
    assert_eq!(m.couplings.len(), 3, "{:?}", m.couplings);
    assert_eq!(m.tyres.len(), 4);
    let d = sylva_codegen::Dynamics::new(m.clone());
    let names: Vec<String> = d.free().iter().map(|&i| m.joints[i].name.clone()).collect();
    let q = [0.012, -0.02, 0.015, 0.3];
    let qd = [0.1, 0.05, -0.07, 0.0];
    let at = |v: &[f64; 4], n: &str| names.iter().position(|x| x == n).map_or(0.0, |i| v[i]);
    let f0 = d.joint_forces(&[0.0; 4], &[0.0; 4]);
    let f = d.joint_forces(&q, &qd);
    let mut want = [0.0; 3];
    for (_, x, y, k, b, sc, ds) in tyres {
        let lever = [1.0, y, -x];
        let dz = at(&q, "bounce") + y * at(&q, "roll") - x * at(&q, "pitch");
        let vz = at(&qd, "bounce") + y * at(&qd, "roll") - x * at(&qd, "pitch");
        for (w, l) in want.iter_mut().zip(lever) {
            *w += (k * sc * dz + b * ds * vz) * l;
        }
    }
    for (c, n) in ["bounce", "roll", "pitch"].iter().enumerate() {
        let i = names.iter().position(|x| x == n).unwrap();
        let got = f[i] - f0[i];
        assert!(
            (got - want[c]).abs() <= 1e-9 * want[c].abs().max(1.0),
            "{n}: {got} vs {}",
            want[c]
        );
    }
}

#[test]
fn tyre_stiffness_neither_or_both() {
    let tyre = "dofs = [\"bounce\"]\n\n[[base.tyre]]\nposition = [1.0, 1.0]\ndamping_ratio = 0.03";
    let src = with_base(tyre);
    expect_err(&src, "[[base.tyre]]", "no stiffness", "exactly one");
    let src = with_base(&format!(
        "{tyre}\nstiffness = 1e5\nstiffness_kg_per_mm = 10.0"
    ));
    expect_err(&src, "stiffness_kg_per_mm", "both", "either");
    let src = with_base(&format!("{tyre}\nstiffness = 1e5\ndamping_scale = -0.5"));
    expect_err(&src, "damping_scale", "must not be negative", ">= 0");
}

#[test]
fn tyre_damping_neither() {
    let src = with_base(
        "dofs = [\"bounce\"]\n\n[[base.tyre]]\nname = \"fl\"\nposition = [1.0, 1.0]\nstiffness = 1e5",
    );
    expect_err(
        &src,
        "[[base.tyre]]",
        "tyre `fl` has no damping",
        "damping_ratio",
    );
}

#[test]
fn negative_stiffness_and_damping() {
    let src =
        one_link("stiffness = -5.0\ndamping = 1.0").replace("\"actuated\"", "\"spring-damper\"");
    expect_err(&src, "stiffness = -5", "must not be negative", "N·m/rad");
    let src =
        with_base("dofs = [\"pitch\"]\nstiffness = { pitch = 1e6 }\ndamping = { pitch = -2.0 }");
    expect_err(&src, "damping = {", "must not be negative", "N·m·s/rad");
    let src = with_base(
        "dofs = [\"bounce\"]\n\n[[base.tyre]]\nposition = [1.0, 1.0]\nstiffness_kg_per_mm = -1\ndamping = 3.0",
    );
    expect_err(&src, "stiffness_kg_per_mm", "must not be negative", "kg/mm");
}

#[test]
fn spring_damper_keys() {
    let src = one_link("damping = 1.0").replace("\"actuated\"", "\"spring-damper\"");
    expect_err(&src, "[[link]]", "has no `stiffness`", "add `stiffness");
    let src = one_link("stiffness = 5.0");
    expect_err(
        &src,
        "stiffness",
        "only allowed for `role = \"spring-damper\"`",
        "remove",
    );
    let src = one_link("stiffness = 5.0\ndamping = 1.0\nrest_deg = 3.0")
        .replace("\"actuated\"", "\"spring-damper\"")
        .replace("\"revolute\"", "\"prismatic\"");
    expect_err(&src, "rest_deg", "prismatic", "metres");
}

#[test]
fn coulomb_smoothing_not_positive() {
    let src = one_link("coulomb = 10.0\ncoulomb_smoothing = 0.0");
    expect_err(&src, "coulomb_smoothing", "must be positive", "> 0");
    let src = one_link("coulomb_smoothing = -0.1");
    expect_err(&src, "coulomb_smoothing", "must be positive", "rad/s");
}

#[test]
fn stribeck_below_coulomb() {
    let src = one_link("coulomb = 10.0\nstribeck_static = 5.0\nstribeck_velocity = 0.05");
    expect_err(
        &src,
        "stribeck_static",
        "below the Coulomb level",
        "stribeck_static >= coulomb",
    );
    let src = one_link("stribeck_static = 5.0");
    expect_err(
        &src,
        "stribeck_static",
        "without `stribeck_velocity`",
        "both",
    );
    let src = one_link("stribeck_static = 5.0\nstribeck_velocity = 0.0");
    expect_err(&src, "stribeck_velocity", "must be positive", "rad/s");
}

#[test]
fn coulomb_slope_reaches_the_joint_force() {
    let src = one_link(
        "limits = [-0.5, 1.0]\ncoulomb = 10.0\ncoulomb_slope = -8.0\ncoulomb_smoothing = 0.02",
    );
    let m = parse_machine(&src, "test.toml").expect("parses");
    assert_eq!(m.joints[0].effects.coulomb_slope, -8.0);
    // 10 − 8 q stays positive over the limits: no clamp
    assert!(!m.joints[0].coulomb_level_can_vanish());
    let d = sylva_codegen::Dynamics::new(m);
    for (q, qd) in [(0.3, 0.05), (-0.4, -0.01), (0.9, 0.2)] {
        let f = d.joint_forces(&[q], &[qd])[0];
        assert_close(f, (10.0 - 8.0 * q) * (qd / 0.02f64).tanh());
    }
}

#[test]
fn viscous_asymmetry_reaches_the_joint_force_and_stays_within_viscous() {
    let src = one_link("viscous = 10.0\nviscous_asymmetry = -4.0\ncoulomb_smoothing = 0.02");
    let m = parse_machine(&src, "test.toml").expect("parses");
    let d = sylva_codegen::Dynamics::new(m);
    for qd in [0.5, -0.5, 0.01] {
        let f = d.joint_forces(&[0.0], &[qd])[0];
        assert_close(f, 10.0 * qd - 4.0 * qd * (qd / 0.02f64).tanh());
    }
    let src = one_link("viscous = 3.0\nviscous_asymmetry = 4.0");
    expect_err(
        &src,
        "viscous_asymmetry",
        "larger than `viscous`",
        "half their difference",
    );
}

#[test]
fn coulomb_asymmetry_reaches_the_joint_force_and_stays_within_coulomb() {
    let src = one_link("coulomb = 10.0\ncoulomb_asymmetry = -4.0\ncoulomb_smoothing = 0.02");
    let m = parse_machine(&src, "test.toml").expect("parses");
    let d = sylva_codegen::Dynamics::new(m);
    for qd in [0.5, -0.5, 0.01, 0.0] {
        let f = d.joint_forces(&[0.0], &[qd])[0];
        let s = (qd / 0.02f64).tanh();
        assert_close(f, 10.0 * s - 4.0 * s * s);
    }
    // moving fast: 6 one way, 14 the other
    assert_close(d.joint_forces(&[0.0], &[1.0])[0], 6.0);
    assert_close(d.joint_forces(&[0.0], &[-1.0])[0], -14.0);
    expect_err(
        &one_link("coulomb = 3.0\ncoulomb_asymmetry = 4.0"),
        "coulomb_asymmetry",
        "larger than `coulomb`",
        "half their difference",
    );
}

#[test]
fn coulomb_load_solves_tau_equals_u_plus_mu_abs_tau() {
    // a link swinging about a horizontal axis, so that u changes sign
    let body = "alpha_deg = 90.0\ncom = [0.5, 0.0, 0.0]\ncoulomb = 2.0\ncoulomb_smoothing = 0.02";
    let plain = parse_machine(&one_link(body), "t.toml").expect("parses");
    let src = one_link(&format!("{body}\ncoulomb_load = 0.08"));
    let m = parse_machine(&src, "t.toml").expect("parses");
    assert_eq!(m.joints[0].effects.coulomb_load, 0.08);
    let (d0, d) = (
        sylva_codegen::Dynamics::new(plain),
        sylva_codegen::Dynamics::new(m),
    );
    assert!(d.has_load_friction() && !d0.has_load_friction());
    for (q, qd, qdd) in [
        (0.3, 0.05, 2.0),
        (-1.1, -0.4, -3.0),
        (0.9, 0.2, -40.0),
        (0.2, 0.0, 1.0),
    ] {
        let u = d0.inverse_dynamics(&[q], &[qd], &[qdd])[0];
        let tau = d.inverse_dynamics(&[q], &[qd], &[qdd])[0];
        // τ = u + μ tanh(q̇/ε) |τ|, with τ of the sign of u
        assert_close(tau, u + 0.08 * (qd / 0.02f64).tanh() * tau.abs());
        assert!(tau * u >= 0.0, "τ {tau} and u {u} of one sign");
        // forward dynamics takes the friction off τ again
        let a = d.forward_dynamics(&[q], &[qd], &[tau])[0];
        assert_close(a, qdd);
    }
}

/// A gearbox that loses more while back-driven: τ = u + μ|τ| tanh(q̇/ε),
/// μ = coulomb_load while τ q̇ > 0 and coulomb_load_back while τ q̇ < 0
/// (far from τ q̇ = 0, where the two blend over ±10 W).
#[test]
fn coulomb_load_back_applies_while_the_load_drives_the_actuator() {
    // (a 200 kg link: powers far beyond the blend)
    let heavy = |extra: &str| {
        format!(
            "{HEADER}\n[[link]]\nname = \"a\"\njoint = \"revolute\"\nrole = \"actuated\"\n\
             mass = 200.0\nalpha_deg = 90.0\ncom = [0.5, 0.0, 0.0]\ncoulomb_smoothing = 0.02\n{extra}\n"
        )
    };
    let plain = parse_machine(&heavy(""), "t.toml").expect("parses");
    let src = heavy("coulomb_load = 0.07\ncoulomb_load_back = 0.11");
    let m = parse_machine(&src, "t.toml").expect("parses");
    assert_eq!(m.joints[0].effects.coulomb_load_back, Some(0.11));
    let (d0, d) = (
        sylva_codegen::Dynamics::new(plain),
        sylva_codegen::Dynamics::new(m),
    );
    assert!(d.has_load_friction());
    let mut seen = [false; 2];
    for (q, qd, qdd) in [
        (0.3, 0.5, 60.0),
        (-1.1, -0.4, -50.0),
        (0.9, 0.6, -40.0),
        (-0.7, 0.8, -60.0),
        (1.2, -0.9, 50.0),
    ] {
        let u = d0.inverse_dynamics(&[q], &[qd], &[qdd])[0];
        let tau = d.inverse_dynamics(&[q], &[qd], &[qdd])[0];
        let power = tau * qd;
        assert!(power.abs() > 100.0, "{power} W: too near the blend");
        let mu = if power > 0.0 { 0.07 } else { 0.11 };
        seen[usize::from(power > 0.0)] = true;
        assert_close(tau, u + mu * (qd / 0.02f64).tanh() * tau.abs());
        let a = d.forward_dynamics(&[q], &[qd], &[tau])[0];
        assert_close(a, qdd);
    }
    assert_eq!(seen, [true, true], "both ways of the power flow");
    expect_err(
        &one_link("coulomb_load_back = 1.5"),
        "coulomb_load_back",
        "hold the joint whatever the actuator does",
        "0 ≤ coulomb_load_back < 1",
    );
}

#[test]
fn coulomb_load_errors_name_the_key_and_the_fix() {
    expect_err(
        &one_link("coulomb_load = -0.1"),
        "coulomb_load",
        "must not be negative",
        "give a value >= 0",
    );
    expect_err(
        &one_link("coulomb_load = 1.2"),
        "coulomb_load",
        "hold the joint whatever the actuator does",
        "0 ≤ coulomb_load < 1",
    );
    let src = format!(
        "{HEADER}\n[[link]]\nname = \"a\"\njoint = \"revolute\"\nrole = \"passive\"\nmass = 1.0\ncoulomb_load = 0.1\n"
    );
    expect_err(
        &src,
        "coulomb_load",
        "has no actuator",
        "put the friction in `coulomb`",
    );
}

/// Friction cannot push: where coulomb + coulomb_slope·q would turn
/// negative (within the limits, or anywhere on a joint without limits)
/// the level is zero, and the line elsewhere.
#[test]
fn coulomb_slope_level_is_held_at_zero_where_the_line_turns_negative() {
    let tanh = |qd: f64| (qd / 0.02f64).tanh();
    for (extra, fc, s, at) in [
        ("limits = [-0.5, 1.0]\n", 10.0, -12.0, [0.5, 0.9, 1.0, -0.5]),
        ("", 10.0, 2.0, [1.0, -6.0, -5.0, 3.0]),
    ] {
        let src = one_link(&format!(
            "{extra}coulomb = {fc}\ncoulomb_slope = {s}\ncoulomb_smoothing = 0.02"
        ));
        let m = parse_machine(&src, "test.toml").expect("parses");
        assert!(m.joints[0].coulomb_level_can_vanish());
        let d = sylva_codegen::Dynamics::new(m);
        for q in at {
            for qd in [0.05, -0.3] {
                let f = d.joint_forces(&[q], &[qd])[0];
                let level = fc + s * q;
                assert_close(f, if level > 0.0 { level * tanh(qd) } else { 0.0 });
            }
        }
    }
}

#[test]
fn negative_effects() {
    let src = one_link("viscous = -1.0");
    expect_err(&src, "viscous", "must not be negative", "N·m·s/rad");
    let src = one_link("quadratic_damping = -2.0");
    expect_err(
        &src,
        "quadratic_damping",
        "must not be negative",
        "N·m·s²/rad²",
    );
    let src = one_link("quadratic_damping = -2.0").replace("\"revolute\"", "\"prismatic\"");
    expect_err(&src, "quadratic_damping", "must not be negative", "N·s²/m²");
    let src = one_link("armature = -1.0").replace("\"revolute\"", "\"prismatic\"");
    expect_err(&src, "armature", "must not be negative", "kg");
}

#[test]
fn lock_unknown_coordinate() {
    let src = format!(
        "{}\n[[variant]]\nname = \"v\"\nlock = {{ b = 0.0 }}\n",
        one_link("")
    );
    expect_err(&src, "lock =", "unknown coordinate `b`", "a");
}

#[test]
fn lock_deg_of_prismatic() {
    let src = format!(
        "{}\n[[variant]]\nname = \"v\"\nlock_deg = {{ a = 10.0 }}\n",
        one_link("").replace("\"revolute\"", "\"prismatic\"")
    );
    expect_err(&src, "lock_deg", "prismatic", "metres");
}

#[test]
fn lock_outside_limits_and_twice() {
    let src = format!(
        "{}\n[[variant]]\nname = \"v\"\nlock_deg = {{ a = 100.0 }}\n",
        one_link("limits_deg = [-90, 90]")
    );
    expect_err(&src, "lock_deg", "outside its limits", "inside");
    let src = format!(
        "{}\n[[variant]]\nname = \"v\"\nlock = {{ a = 0.0 }}\nlock_deg = {{ a = 0.0 }}\n",
        one_link("")
    );
    expect_err(&src, "lock_deg", "twice", "once");
}

#[test]
fn payload_on_unknown_link() {
    let src = format!(
        "{}\n[[payload]]\nlink = \"hed\"\nmass = 5.0\n",
        one_link("")
    );
    expect_err(&src, "\"hed\"", "unknown link `hed`", "a");
    let src = format!(
        "{}\n[[payload]]\nlink = \"base\"\nmass = 5.0\n",
        one_link("")
    );
    expect_err(&src, "\"base\"", "no [base] table", "[base]");
}

#[test]
fn payload_bad_mass() {
    let src = format!("{}\n[[payload]]\nlink = \"a\"\nmass = -5.0\n", one_link(""));
    expect_err(&src, "mass = -5", "must not be negative", "kg");
}

#[test]
fn base_totals_and_tyres() {
    let src = with_base(
        "dofs = [\"bounce\"]\nstiffness = { bounce = 1e6 }\n\n[[base.tyre]]\nposition = [1.0, 1.0]\nstiffness = 1e5\ndamping = 1.0",
    );
    expect_err(&src, "stiffness = {", "both as totals", "one way only");
}

#[test]
fn base_dofs_without_compliance() {
    let src = with_base("dofs = [\"bounce\", \"pitch\"]");
    expect_err(
        &src,
        "dofs",
        "neither `stiffness` nor `[[base.tyre]]`",
        "[[base.tyre]]",
    );
    let src = with_base("dofs = [\"bounce\", \"pitch\"]\nstiffness = { bounce = 1e6 }");
    expect_err(
        &src,
        "stiffness = {",
        "no entry for dof `pitch`",
        "pitch = <N·m/rad>",
    );
}

#[test]
fn base_dof_unknown() {
    let src = with_base("dofs = [\n  \"bounce\",\n  \"yaw\",\n]\nstiffness = { bounce = 1e6 }");
    expect_err(
        &src,
        "\"yaw\"",
        "unknown base dof `yaw`",
        "\"bounce\", \"roll\", \"pitch\"",
    );
    let src = with_base("dofs = [\"roll\", \"roll\"]\nstiffness = { roll = 1e6 }");
    expect_err(&src, "dofs", "listed twice", "at most once");
}

#[test]
fn limits_not_increasing() {
    let src = one_link("limits_deg = [90.0, -90.0]");
    expect_err(
        &src,
        "limits_deg",
        "not below the upper limit",
        "lower < upper",
    );
    let src = one_link("limits = [1.0, 1.0]").replace("\"revolute\"", "\"prismatic\"");
    expect_err(&src, "limits", "not below", "lower < upper");
    let src = one_link("limits_deg = [0.0, 1.0]").replace("\"revolute\"", "\"prismatic\"");
    expect_err(&src, "limits_deg", "prismatic", "`limits` in metres");
}

#[test]
fn zero_axis() {
    let src = one_link("axis = [0.0, 0.0, 0.0]");
    expect_err(&src, "axis", "is zero", "non-zero direction");
}

#[test]
fn mixed_mdh_and_origin() {
    let src = one_link("a = 1.0\norigin_xyz = [0.0, 0.0, 1.0]");
    expect_err(&src, "origin_xyz", "mixes Denavit", "not both");
}

#[test]
fn empty_machine() {
    let src = HEADER.to_string();
    expect_err(&src, "[machine]", "no coordinates", "[[link]]");
}

#[test]
fn negative_gravity() {
    let src = format!("{}\n[gravity]\ng = -9.81\n", one_link(""));
    expect_err(&src, "g = -9.81", "must not be negative", "m/s²");
}

#[test]
fn errors_after_multibyte_text_count_characters() {
    let src = format!("{HEADER}description = \"Förwarder ± crane\"\n").replace(
        "description = \"Förwarder ± crane\"",
        "description = \"Förwarder ± crane\" x = 1",
    );
    let e = expect_err(&src, "Förwarder", "", "syntax");
    let line = src.lines().nth(e.line - 1).unwrap_or("");
    let col_char: String = line.chars().skip(e.col - 1).take(1).collect();
    assert_eq!(col_char, "x", "{e}");
}

// ---------------------------------------------------------------------------
// Robustness

#[derive(Clone, Debug)]
enum Mutation {
    Delete(usize),
    Insert(usize, char),
    Replace(usize, char),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let ch = prop::sample::select(vec![
        '0', '1', '5', '9', '-', '+', '.', 'e', '=', '"', '\'', '[', ']', '{', '}', ',', '\n', ' ',
        '#', 'x', '_', 'é', 'n', 'i',
    ]);
    prop_oneof![
        any::<usize>().prop_map(Mutation::Delete),
        (any::<usize>(), ch.clone()).prop_map(|(i, c)| Mutation::Insert(i, c)),
        (any::<usize>(), ch).prop_map(|(i, c)| Mutation::Replace(i, c)),
    ]
}

fn apply(src: &str, muts: &[Mutation]) -> String {
    let mut chars: Vec<char> = src.chars().collect();
    for m in muts {
        let n = chars.len().max(1);
        match *m {
            Mutation::Delete(i) if !chars.is_empty() => {
                chars.remove(i % n);
            }
            Mutation::Insert(i, c) => chars.insert(i % (chars.len() + 1), c),
            Mutation::Replace(i, c) if !chars.is_empty() => chars[i % n] = c,
            _ => {}
        }
    }
    chars.into_iter().collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn mutated_feric_never_panics(muts in prop::collection::vec(mutation(), 1..8)) {
        let src = apply(&feric_src(), &muts);
        match parse_machine(&src, "mutated.toml") {
            Ok(m) => prop_assert!(!m.joints.is_empty()),
            Err(e) => {
                prop_assert!(e.line >= 1 && e.col >= 1);
                prop_assert!(e.line <= src.lines().count().max(1) + 1, "{}", e);
                prop_assert!(!e.message.is_empty() && !e.help.is_empty());
            }
        }
    }
}

// ---------------------------------------------------------------------------
// The documentation's examples

fn doc_toml_blocks() -> Vec<String> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/model-format.md");
    let doc = std::fs::read_to_string(path).expect("docs/model-format.md exists");
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for line in doc.lines() {
        match (&mut current, line.trim_start()) {
            (None, "```toml") => current = Some(String::new()),
            (Some(_), "```") => blocks.extend(current.take()),
            (Some(b), _) => {
                b.push_str(line);
                b.push('\n');
            }
            _ => {}
        }
    }
    blocks
}

#[test]
fn docs_complete_example_parses() {
    let blocks = doc_toml_blocks();
    assert!(blocks.len() >= 2, "the doc has its toml examples");
    let m = parse_machine(&blocks[0], "docs").unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = m.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "bounce",
            "pitch",
            "roll",
            "slew",
            "lift",
            "telescope",
            "gripper",
            "cab"
        ]
    );
    assert_eq!(m.joints[7].parent, Some(2), "cab hangs on the base body");
    assert_close(m.joints[6].body.mass, 650.0);
    assert_eq!(m.variant("demo_rigid").map(|v| v.dof()), Some(4));
    assert_eq!(m.variant("demo_stowed").map(|v| v.dof()), Some(5));
    // The base-with-totals snippet, completed with a header and one link.
    let src = format!(
        "{HEADER}\n{}\n[[link]]\nname = \"a\"\njoint = \"revolute\"\nrole = \"actuated\"\nmass = 1\n",
        blocks[1]
    );
    let m = parse_machine(&src, "docs").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        m.joints[0].role,
        Role::SpringDamper {
            stiffness: 1.93e6,
            damping: 1.2e4,
            rest: 0.0,
            stiffness_cubic: 0.0,
            preload_equilibrium: true
        }
    );
}

/// A ripple (cogging) reaches the joint force as A sin(2π q/P + φ), the
/// period and phase in degrees or radians; keys without the amplitude or
/// the period, a period ≤ 0 and degrees on a prismatic joint are errors.
#[test]
fn ripple_reaches_the_joint_force() {
    let src =
        one_link("ripple_amplitude = 30.0\nripple_period_deg = 12.0\nripple_phase_deg = 40.0");
    let m = parse_machine(&src, "test.toml").expect("parses");
    let d = sylva_codegen::Dynamics::new(m);
    let (p, phi) = (12f64.to_radians(), 40f64.to_radians());
    for q in [0.0, 0.1, -0.73, 4.0] {
        let f = d.joint_forces(&[q], &[0.0])[0];
        assert_close(f, 30.0 * (std::f64::consts::TAU * q / p + phi).sin());
    }
    let rad = one_link("ripple_amplitude = 30.0\nripple_period = 0.2");
    let d = sylva_codegen::Dynamics::new(parse_machine(&rad, "t.toml").expect("parses"));
    assert_close(d.joint_forces(&[0.05], &[0.0])[0], 30.0);
    expect_err(
        &one_link("ripple_period = 0.2"),
        "ripple_period",
        "without `ripple_amplitude`",
        "add `ripple_amplitude`",
    );
    expect_err(
        &one_link("ripple_amplitude = 30.0"),
        "ripple_amplitude",
        "without `ripple_period`",
        "ripple_period_deg",
    );
    expect_err(
        &one_link("ripple_amplitude = 30.0\nripple_period = 0.0"),
        "ripple_period",
        "must be positive",
        "> 0",
    );
    let prismatic = one_link("ripple_amplitude = 3.0\nripple_period_deg = 5.0")
        .replace("\"revolute\"", "\"prismatic\"");
    expect_err(
        &prismatic,
        "ripple_period_deg",
        "prismatic",
        "ripple_period",
    );
}

/// Two links on one axis line with a `[[coupling]]`: the joint forces
/// hold the off-diagonal stiffness and damping both ways (F_a = k q_b +
/// b q̇_b, F_b = k q_a + b q̇_a), and the joint potential is k q_a q_b, whose
/// gradient is the coupling's force (checked by central differences).
#[test]
fn a_coupling_spans_two_joints_both_ways_and_is_conservative() {
    let two = |extra: &str| {
        format!(
            "{HEADER}\n[[link]]\nname = \"boom\"\njoint = \"revolute\"\nrole = \"actuated\"\n\
             mass = 1.0\n\n[[link]]\nname = \"stick\"\njoint = \"revolute\"\nrole = \"actuated\"\n\
             a = 1.0\nmass = 1.0\n{extra}\n"
        )
    };
    let plain = sylva_codegen::Dynamics::new(parse_machine(&two(""), "t.toml").expect("parses"));
    let src =
        two("\n[[coupling]]\njoints = [\"boom\", \"stick\"]\nstiffness = 2800.0\ndamping = 350.0");
    let m = parse_machine(&src, "t.toml").expect("parses");
    assert_eq!(m.couplings.len(), 1);
    let d = sylva_codegen::Dynamics::new(m);
    let (q, qd) = ([0.3, -0.7], [0.2, 0.5]);
    let (f0, f) = (plain.joint_forces(&q, &qd), d.joint_forces(&q, &qd));
    assert_close(f[0] - f0[0], 2800.0 * q[1] + 350.0 * qd[1]);
    assert_close(f[1] - f0[1], 2800.0 * q[0] + 350.0 * qd[0]);
    let u = |q: [f64; 2]| d.joint_potential_energy(&q) - plain.joint_potential_energy(&q);
    assert_close(u(q), 2800.0 * q[0] * q[1]);
    let h = 1e-6;
    for i in 0..2 {
        let (mut a, mut b) = (q, q);
        a[i] += h;
        b[i] -= h;
        let grad = (u(a) - u(b)) / (2.0 * h);
        assert!((grad - 2800.0 * q[1 - i]).abs() < 1e-4, "{grad}");
    }
    // errors name the key and the fix
    expect_err(
        &two("\n[[coupling]]\njoints = [\"boom\", \"jib\"]\nstiffness = 1.0"),
        "joints = ",
        "unknown coordinate `jib`",
        "boom, stick",
    );
    expect_err(
        &two("\n[[coupling]]\njoints = [\"boom\", \"boom\"]\nstiffness = 1.0"),
        "joints = ",
        "to itself",
        "spring_stiffness",
    );
    expect_err(
        &two("\n[[coupling]]\njoints = [\"boom\", \"stick\"]"),
        "[[coupling]]",
        "neither `stiffness` nor `damping`",
        "add `stiffness",
    );
}
