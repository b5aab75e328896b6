//! Workspace (Fig. 2): analytic regions of a planar two-link arm, the reach
//! of the stretched FERIC arm against its link lengths, and `--set` errors.

use std::f64::consts::PI;
use std::path::PathBuf;
use sylva::workspace::{Edit, SweepSpec, apply_edits, polygon_area, reachable_region};
use sylva_codegen::Machine;

fn repo(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// A planar arm in the x–z plane: shoulder at the origin, upper arm `l1`,
/// end-point `l2` along the forearm's x axis.
fn planar(l1: f64, lim1: &str, lim2: &str) -> Machine {
    let text = format!(
        r#"
[machine]
name = "planar"
[[link]]
name = "shoulder"
joint = "revolute"
role = "actuated"
alpha_deg = 90.0
mass = 2.0
inertia = {{ ixx = 0.1, iyy = 0.1, izz = 0.1, ixy = 0.0, iyz = 0.0, izx = 0.0 }}
{lim1}
[[link]]
name = "elbow"
joint = "revolute"
role = "actuated"
a = {l1}
mass = 1.0
inertia = {{ ixx = 0.1, iyy = 0.1, izz = 0.1, ixy = 0.0, iyz = 0.0, izx = 0.0 }}
{lim2}
"#
    );
    sylva_codegen::parse_machine(&text, "planar.toml").expect("test model parses")
}

fn spec(l2: f64) -> SweepSpec {
    SweepSpec {
        joints: ["shoulder".into(), "elbow".into()],
        point: Some(("elbow".into(), [l2, 0.0, 0.0])),
        resolution: 300,
        pixels: 600,
        ground: None,
    }
}

#[test]
fn full_turn_two_link_arm_covers_the_annulus() {
    let full = "limits_deg = [-180.0, 180.0]";
    for (l1, l2) in [(1.0, 0.6), (0.7, 1.1)] {
        let r = reachable_region(&planar(l1, full, full), &spec(l2)).unwrap();
        let (outer, inner) = (l1 + l2, f64::abs(l1 - l2));
        let area = PI * (outer * outer - inner * inner);
        assert!(
            (r.area_m2 - area).abs() < 0.005 * area,
            "area {} vs {area}",
            r.area_m2
        );
        // extremes of the annulus, refined to the exact radii
        assert!(
            (r.max_reach.value - outer).abs() < 1e-9,
            "max reach {}",
            r.max_reach.value
        );
        assert!((r.min_reach.value + outer).abs() < 1e-9);
        assert!(
            (r.max_height.value - outer).abs() < 1e-9 && (r.min_height.value + outer).abs() < 1e-9
        );
        // two outlines: the outer circle (counter-clockwise) and the hole (clockwise)
        let mut areas: Vec<f64> = r.outlines.iter().map(|l| polygon_area(l)).collect();
        areas.sort_by(f64::total_cmp);
        assert_eq!(areas.len(), 2, "{areas:?}");
        assert!(
            (areas[1] - PI * outer * outer).abs() < 0.02 * PI * outer * outer,
            "{areas:?}"
        );
        assert!(
            (areas[0] + PI * inner * inner).abs() < 0.05 * PI * inner * inner,
            "{areas:?}"
        );
        // every outline point lies on one of the two circles (within ~a pixel)
        for l in &r.outlines {
            for p in l {
                let rho = p[0].hypot(p[1]);
                let d = (rho - outer).abs().min((rho - inner).abs());
                assert!(d < 2.0 * r.pixel_m, "outline point at radius {rho}");
            }
        }
    }
}

#[test]
fn half_range_elbow_gives_the_annulus_of_the_right_angle() {
    // elbow within +-90 deg: radii sqrt(l1^2 + l2^2) (elbow at 90 deg) to
    // l1 + l2, so the area is pi ((l1 + l2)^2 - l1^2 - l2^2) = 2 pi l1 l2
    let (l1, l2) = (1.0, 0.6);
    let r = reachable_region(
        &planar(
            l1,
            "limits_deg = [-180.0, 180.0]",
            "limits_deg = [-90.0, 90.0]",
        ),
        &spec(l2),
    )
    .unwrap();
    let area = 2.0 * PI * l1 * l2;
    assert!(
        (r.area_m2 - area).abs() < 0.005 * area,
        "area {} vs {area}",
        r.area_m2
    );
}

fn feric_text() -> String {
    std::fs::read_to_string(repo("model/feric.toml")).unwrap()
}

fn feric3_with(edits: &[&str]) -> Machine {
    let edits: Vec<Edit> = edits.iter().map(|e| e.parse().unwrap()).collect();
    let text = apply_edits(&feric_text(), "model/feric.toml", &edits).unwrap();
    sylva_codegen::parse_machine(&text, "model/feric.toml")
        .unwrap()
        .variant("feric3")
        .unwrap()
}

#[test]
fn lengthening_the_stick_adds_exactly_its_length_to_the_stretched_reach() {
    let spec = SweepSpec {
        ground: Some(-1.2),
        resolution: 200,
        pixels: 400,
        ..SweepSpec::default()
    };
    let base = reachable_region(&feric3_with(&[]), &spec).unwrap();
    // stretched horizontal arm (boom -55 deg = horizontal, stick +59 deg = in
    // line) is inside the limits: 0.3 + 5.2 + 5.0 m from the swing axis
    assert!(
        (base.max_reach.value - 10.5).abs() < 1e-9,
        "{}",
        base.max_reach.value
    );
    assert!((base.max_reach.joints[0].to_degrees() + 55.0).abs() < 1e-4);
    assert!((base.max_reach.joints[1].to_degrees() - 59.0).abs() < 1e-4);
    // in MDH, `pin.a` is the stick length (stick axis to Hooke joint)
    let longer = reachable_region(&feric3_with(&["pin.a=5.5"]), &spec).unwrap();
    assert!((longer.max_reach.value - base.max_reach.value - 0.5).abs() < 1e-9);
    assert!(longer.area_m2 > base.area_m2);
    // and `stick.a` the boom length
    let boom = reachable_region(&feric3_with(&["stick.a=5.0"]), &spec).unwrap();
    assert!((boom.max_reach.value - base.max_reach.value + 0.2).abs() < 1e-9);
    // the lowest point: boom and stick straight down is out of range, so it
    // is on a limit; a longer stick reaches lower
    assert!(longer.min_height.value < base.min_height.value);
    // ground-level reach within a pixel of the outline, and lengthened too
    let (g0, g1) = (
        base.reach_at_ground.unwrap(),
        longer.reach_at_ground.unwrap(),
    );
    assert!(
        g0 > 5.0 && g0 < base.max_reach.value && g1 > g0,
        "{g0} {g1}"
    );
    // d of the first link lifts everything by the change
    let high = reachable_region(&feric3_with(&["swing.d=2.4"]), &spec).unwrap();
    assert!((high.max_height.value - base.max_height.value - 0.5).abs() < 1e-9);
    assert!((high.area_m2 - base.area_m2).abs() < 0.01 * base.area_m2);
}

#[test]
fn bad_set_values_give_clear_errors() {
    let e = "stick.b=5".parse::<Edit>().unwrap_err().to_string();
    assert!(
        e.contains("unknown key `b`") && e.contains("LINK.a=VALUE"),
        "{e}"
    );
    let e = "stick.a=five".parse::<Edit>().unwrap_err().to_string();
    assert!(e.contains("`five` is not a number"), "{e}");
    let e = "stick.a".parse::<Edit>().unwrap_err().to_string();
    assert!(e.contains("has no `=`"), "{e}");
    let e = "stick=5".parse::<Edit>().unwrap_err().to_string();
    assert!(e.contains("not LINK.KEY"), "{e}");
    let edit: Edit = "stik.a=5.5".parse().unwrap();
    let e = apply_edits(&feric_text(), "model/feric.toml", &[edit])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no [[link]] named `stik`") && e.contains("stick"),
        "{e}"
    );
}

#[test]
fn sweeping_a_joint_without_limits_says_which_key_to_add() {
    let m = planar(1.0, "", "limits_deg = [-90.0, 90.0]");
    let e = reachable_region(&m, &spec(0.5)).unwrap_err().to_string();
    assert!(
        e.contains("`shoulder` has no limits")
            && e.contains("limits_deg = [lo, hi]")
            && e.contains("\"shoulder\""),
        "{e}"
    );
    let e = reachable_region(
        &m,
        &SweepSpec {
            joints: ["boom".into(), "elbow".into()],
            ..spec(0.5)
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("no joint `boom`") && e.contains("--joints"),
        "{e}"
    );
}

#[test]
fn cli_draws_both_outlines_and_reports_the_figures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ws");
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_sylva"))
            .args(args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap()
    };
    let o = run(&[
        "workspace",
        "feric3",
        "--set",
        "pin.a=5.5",
        "--ground",
        "-1.2",
        "--resolution",
        "150",
        "--pixels",
        "300",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("max reach")
            && text.contains("reach at ground")
            && text.contains("the length of `stick`"),
        "{text}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("workspace.json")).unwrap())
            .unwrap();
    let d = json["change"]["max_reach_m"].as_f64().unwrap();
    assert!((d - 0.5).abs() < 1e-9, "{d}");
    let svg = std::fs::read_to_string(out.join("workspace.svg")).unwrap();
    assert!(svg.contains("edited (pin.a=5.5)") && svg.contains("feric3"));
    // bad --set: usage error, nothing new written
    std::fs::remove_dir_all(&out).unwrap();
    let o = run(&["workspace", "feric3", "--set", "stick.q=5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown key `q`"));
    let o = run(&["workspace", "feric3", "--set", "stik.a=5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no [[link]] named `stik`"));
    assert!(!out.exists());
}
