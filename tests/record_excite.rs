//! `sylva record`, `sylva excite` and `sylva apply`: recorded torques agree
//! with the dynamics, noise has the asked statistics and follows the seed,
//! designed trajectories respect limits, start and end at rest and are
//! better conditioned than a single sine, and reports are applied once.
#![cfg(feature = "tooling")]

use nalgebra::DMatrix;
use std::path::{Path, PathBuf};
use std::process::Command;
use sylva::Model;
use sylva::sim::Scenario;
use sylva::sim::controller::Fourier;
use sylva_codegen::{Dynamics, Machine, Role};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Runs the binary in `dir`; returns (exit code, stdout + stderr).
fn sylva(dir: &Path, args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sylva"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("runs");
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(!text.contains("panicked"), "sylva {args:?}: {text}");
    (out.status.code().unwrap_or(-1), text)
}

fn ok(dir: &Path, args: &[&str]) -> String {
    let (code, text) = sylva(dir, args);
    assert_eq!(code, 0, "sylva {args:?}: {text}");
    text
}

fn feric() -> Machine {
    sylva_codegen::load_machine(&Path::new(ROOT).join("model/feric.toml")).expect("feric")
}

fn feric5() -> Machine {
    feric().variant("feric5").expect("feric5")
}

/// A scenario with Fourier references on swing, boom and stick (at rest at
/// t = 0: Σ a = 0, Σ k b = 0).
const TRACK: &str = r#"
[simulation]
duration = 4.0
step = 0.002
integrator = "rk4"
sample_rate = 100.0

[controller]
kind = "pd-gravity"

[controller.joints.swing]
zeta = 1.0
frequency_hz = 1.0
fourier = { base_hz = 0.25, a = [0.1, -0.1], b = [0.04, -0.02] }

[controller.joints.boom]
zeta = 1.0
frequency_hz = 1.0
fourier = { base_hz = 0.25, offset_deg = 2.0, a = [-0.05, 0.02, 0.03], b = [0.06, 0.0, -0.02] }

[controller.joints.stick]
zeta = 1.0
frequency_hz = 1.0
fourier = { base_hz = 0.25, a = [0.08, -0.08], b = [-0.02, 0.01] }
"#;

/// Columns of a data CSV (comment lines skipped) by header name.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).expect("csv");
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_string)
        .collect();
    let mut cols = vec![Vec::new(); header.len()];
    for l in lines {
        for (c, v) in l.split(',').enumerate() {
            cols[c].push(v.parse::<f64>().expect("number"));
        }
    }
    (header, cols)
}

fn col<'a>(h: &[String], cols: &'a [Vec<f64>], name: &str) -> &'a [f64] {
    let i = h
        .iter()
        .position(|x| x == name)
        .unwrap_or_else(|| panic!("no {name}"));
    &cols[i]
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

#[test]
fn recorded_torques_reproduce_the_dynamics() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("track.toml"), TRACK).unwrap();
    let text = ok(
        d,
        &[
            "record",
            "feric5",
            "track.toml",
            "--out",
            "data.csv",
            "--derivatives",
            "--rate",
            "2000",
        ],
    );
    assert!(text.contains("8001 samples"), "{text}");
    let model = sylva::builtin("feric5").unwrap();
    let n = model.dof();
    // the data loader reads the file back with the exact derivatives
    let data = sylva::data::load_csv(&d.join("data.csv"), model, &Default::default()).unwrap();
    assert_eq!(data.len(), 8001);
    let names: Vec<&str> = (0..n).map(|i| model.coordinate(i).unwrap().name).collect();
    for (i, c) in data.channels.iter().enumerate() {
        assert_eq!(c.qdd_source, sylva::data::DerivativeSource::Measured);
        let actuated = model.coordinate(i).unwrap().role == sylva::Role::Actuated;
        assert_eq!(c.tau.is_some(), actuated, "{}", c.name);
    }
    // inverse dynamics of (q, q̇, q̈) gives the recorded τ (0 on the passive joints)
    let (mut tau, mut m) = (vec![0.0; n], vec![0.0; n * n]);
    let mut err = vec![0.0_f64; n];
    let mut scale = vec![0.0_f64; n];
    for k in 0..data.len() {
        let q: Vec<f64> = data.channels.iter().map(|c| c.q[k]).collect();
        let qd: Vec<f64> = data.channels.iter().map(|c| c.qd[k]).collect();
        let qdd: Vec<f64> = data.channels.iter().map(|c| c.qdd[k]).collect();
        model.inverse_dynamics(&q, &qd, &qdd, &mut tau).unwrap();
        model.mass_matrix(&q, &mut m).unwrap();
        for c in 0..n {
            let measured = data.channels[c].tau.as_ref().map_or(0.0, |t| t[k]);
            err[c] = err[c].max((tau[c] - measured).abs());
            let inertial: f64 = (0..n).map(|j| m[c * n + j] * qdd[j]).sum();
            scale[c] += (measured.abs() + inertial.abs()).powi(2);
        }
    }
    for c in 0..n {
        let s = (scale[c] / data.len() as f64).sqrt();
        assert!(s > 1.0, "{}: nothing moves ({s})", names[c]);
        assert!(
            err[c] <= 1e-6 * s,
            "{}: |ID - tau| = {} vs scale {s}",
            names[c],
            err[c]
        );
    }
    // and the torques are the ones that drove the simulation: q̈ (forward
    // dynamics at the recorded τ) is the derivative of the simulated q̇
    let (h, cols) = read_csv(&d.join("data.csv"));
    let t = col(&h, &cols, "t");
    let dt = t[1] - t[0];
    for name in &names {
        let qd = col(&h, &cols, &format!("qd.{name}"));
        let qdd = col(&h, &cols, &format!("qdd.{name}"));
        let peak = qdd.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
        let worst = (1..qd.len() - 1)
            .map(|k| (qdd[k] - (qd[k + 1] - qd[k - 1]) / (2.0 * dt)).abs())
            .fold(0.0_f64, f64::max);
        assert!(worst <= 2e-3 * peak, "{name}: {worst} vs peak {peak}");
    }
}

#[test]
fn noise_has_the_asked_statistics_and_follows_the_seed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("track.toml"), TRACK).unwrap();
    let rec = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "record",
            "feric5",
            "track.toml",
            "--out",
            out,
            "--rate",
            "400",
        ];
        args.extend_from_slice(extra);
        ok(d, &args);
    };
    rec("clean.csv", &[]);
    let noise = ["--noise", "q=1e-4,tau=1%"];
    rec("a.csv", &[&noise[..], &["--seed", "7"]].concat());
    rec("b.csv", &[&noise[..], &["--seed", "7"]].concat());
    rec("c.csv", &[&noise[..], &["--seed", "8"]].concat());
    let read = |f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(read("a.csv"), read("b.csv"), "same seed, same file");
    assert_ne!(read("a.csv"), read("c.csv"), "another seed, another file");
    let (h, clean) = read_csv(&d.join("clean.csv"));
    let (h2, noisy) = read_csv(&d.join("a.csv"));
    assert_eq!(h, h2);
    let (mut dq, mut dtau_rel) = (Vec::new(), Vec::new());
    for (c, name) in h.iter().enumerate() {
        let diff: Vec<f64> = clean[c].iter().zip(&noisy[c]).map(|(a, b)| b - a).collect();
        if name.starts_with("q.") {
            dq.extend(diff);
        } else if name.starts_with("tau.") {
            let r = rms(&clean[c]);
            dtau_rel.extend(diff.iter().map(|x| x / r));
        } else {
            assert!(diff.iter().all(|x| *x == 0.0), "{name} has noise");
        }
    }
    // 8005 angle samples, 4803 torque samples: σ within 10 % (standard errors ≈ 1 %)
    let mean = dq.iter().sum::<f64>() / dq.len() as f64;
    let sd = rms(&dq);
    assert!(dq.len() > 8000);
    assert!(mean.abs() < 0.05e-4, "mean {mean}");
    assert!((sd / 1e-4 - 1.0).abs() < 0.1, "sigma q {sd}");
    let sd_tau = rms(&dtau_rel);
    assert!((sd_tau / 0.01 - 1.0).abs() < 0.1, "sigma tau/rms {sd_tau}");
    // quantisation: every angle is a multiple of the resolution
    rec("quant.csv", &["--noise", "q_res=0.01deg"]);
    let (h, quant) = read_csv(&d.join("quant.csv"));
    let res = 0.01_f64.to_radians();
    for (c, name) in h.iter().enumerate() {
        if name.starts_with("q.") {
            for (v, x) in quant[c].iter().zip(&clean[c]) {
                assert!(((v / res) - (v / res).round()).abs() < 1e-6, "{name}: {v}");
                assert!((v - x).abs() <= 0.5 * res + 1e-12, "{name}: {v} vs {x}");
            }
        }
    }
    // bad specs are usage errors naming the flag
    let (code, text) = sylva(
        d,
        &[
            "record",
            "feric5",
            "track.toml",
            "--out",
            "x.csv",
            "--noise",
            "q=1,w=2",
        ],
    );
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("unknown key `w`"), "{text}");
    assert!(!d.join("x.csv").exists());
}

/// The Fourier references of a resolved scenario, by coordinate index.
fn references(path: &Path, model: &dyn Model) -> (sylva::sim::Setup, Vec<(usize, Fourier)>) {
    let setup = Scenario::from_file(path).unwrap().resolve(model).unwrap();
    let refs = setup
        .gains
        .iter()
        .map(|g| (g.index, g.reference.clone().expect("a trajectory")))
        .collect();
    (setup, refs)
}

/// Condition number of the regressor `sylva excite` promises, rebuilt
/// independently: per actuated joint [q̇, tanh(q̇/0.01), q̈, 1] on its own
/// row, and the payload column as the derivative of τ with respect to the
/// head's mass (central difference, exact: τ is affine in the mass); rows
/// weighted by 1/RMS τ, unit-norm columns, singular values by SVD.
fn condition(joint: &dyn Fn(usize, f64) -> [f64; 3], period: f64, samples: usize) -> f64 {
    let mut proxy = feric5();
    for j in proxy.joints.iter_mut() {
        if j.locked.is_none() && !matches!(j.role, Role::Actuated) {
            j.locked = Some(0.0);
        }
    }
    let nominal = Dynamics::new(proxy.clone());
    let heavier = |dm: f64| {
        let mut m = proxy.clone();
        m.joints
            .iter_mut()
            .find(|j| j.name == "head")
            .unwrap()
            .body
            .mass += dm;
        Dynamics::new(m)
    };
    let (plus, minus) = (heavier(1.0), heavier(-1.0));
    let nj = 3;
    let mut a = DMatrix::<f64>::zeros(samples * nj, 4 * nj + 1);
    let mut t2 = [0.0; 3];
    for s in 0..samples {
        let t = s as f64 * period / samples as f64;
        let x: Vec<[f64; 3]> = (0..nj).map(|i| joint(i, t)).collect();
        let q: Vec<f64> = x.iter().map(|v| v[0]).collect();
        let qd: Vec<f64> = x.iter().map(|v| v[1]).collect();
        let qdd: Vec<f64> = x.iter().map(|v| v[2]).collect();
        let tau = nominal.inverse_dynamics(&q, &qd, &qdd);
        let tp = plus.inverse_dynamics(&q, &qd, &qdd);
        let tm = minus.inverse_dynamics(&q, &qd, &qdd);
        for i in 0..nj {
            let r = s * nj + i;
            a[(r, 4 * i)] = qd[i];
            a[(r, 4 * i + 1)] = (qd[i] / 0.01).tanh();
            a[(r, 4 * i + 2)] = qdd[i];
            a[(r, 4 * i + 3)] = 1.0;
            a[(r, 4 * nj)] = (tp[i] - tm[i]) / 2.0;
            t2[i] += tau[i] * tau[i];
        }
    }
    for i in 0..nj {
        let w = 1.0 / (t2[i] / samples as f64).sqrt();
        for s in 0..samples {
            for c in 0..a.ncols() {
                a[(s * nj + i, c)] *= w;
            }
        }
    }
    for mut c in a.column_iter_mut() {
        let n = c.norm();
        c /= n;
    }
    let sv = a.svd(false, false).singular_values;
    sv.max() / sv.min()
}

#[test]
fn excite_respects_limits_rests_at_the_ends_and_beats_a_single_sine() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // a large amplitude and no speed bounds: the joint limits must bind
    let text = ok(
        d,
        &[
            "excite",
            "feric5",
            "--out",
            "x.toml",
            "--duration",
            "10",
            "--amplitude-deg",
            "80",
            "--max-velocity-deg",
            "1e4",
            "--max-acceleration-deg",
            "1e4",
            "--evaluations",
            "60",
            "--seed",
            "3",
        ],
    );
    assert!(text.contains("condition number"), "{text}");
    let model = sylva::builtin("feric5").unwrap();
    let (setup, refs) = references(&d.join("x.toml"), model);
    assert_eq!(refs.len(), 3);
    assert_eq!(setup.duration, 10.0);
    let machine = feric5();
    let free = machine.free();
    let period = refs[0].1.period();
    assert!((period - 10.0).abs() < 1e-12);
    for (c, f) in &refs {
        let joint = &machine.joints[free[*c]];
        let (lo, hi) = joint.limits.expect("feric has limits");
        let margin = 0.05 * (hi - lo);
        let (blo, bhi) = (
            (lo + margin).max(-80f64.to_radians()),
            (hi - margin).min(80f64.to_radians()),
        );
        let (mut qmin, mut qmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for k in 0..=20_000 {
            let q = f.position(k as f64 * setup.duration / 20_000.0);
            qmin = qmin.min(q);
            qmax = qmax.max(q);
        }
        assert!(
            qmin >= blo - 1e-9 && qmax <= bhi + 1e-9,
            "{}: [{qmin}, {qmax}] outside [{blo}, {bhi}]",
            joint.name
        );
        // starts at home (inside the limits), fills its band in one direction
        let fill = (qmax / bhi).max(qmin / blo);
        assert!(fill > 0.98 && fill <= 1.0, "{}: fill {fill}", joint.name);
        // at rest at both ends, at the start pose
        for t in [0.0, setup.duration] {
            let [q, v, a] = f.eval(t);
            assert!(
                q.abs() < 1e-9 && v.abs() < 1e-9 && a.abs() < 1e-9,
                "{}: {t}: {q} {v} {a}",
                joint.name
            );
        }
        assert_eq!(setup.q0[*c], 0.0);
    }
    // the condition numbers in the file, recomputed independently
    let file = std::fs::read_to_string(d.join("x.toml")).unwrap();
    let line = file
        .lines()
        .find(|l| l.starts_with("# condition number:"))
        .expect("comment");
    let nums: Vec<f64> = line
        .split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .filter_map(|s| s.parse().ok())
        .collect();
    let (written, written_sine) = (nums[0], nums[1]);
    let samples = 80; // 16 per harmonic
    let designed = condition(&|i, t| refs[i].1.eval(t), period, samples);
    let w = 2.0 * std::f64::consts::PI / period;
    let amp: Vec<f64> = refs
        .iter()
        .map(|(c, _)| {
            let (lo, hi) = machine.joints[free[*c]].limits.unwrap();
            let m = 0.05 * (hi - lo);
            0.99 * (hi - m)
                .min(80f64.to_radians())
                .min(-(lo + m).max(-80f64.to_radians()))
        })
        .collect();
    let sine = condition(
        &|i, t| {
            let (s, c) = (w * t).sin_cos();
            [amp[i] * s, amp[i] * w * c, -amp[i] * w * w * s]
        },
        period,
        samples,
    );
    assert!(
        (designed - written).abs() < 0.006,
        "{designed} vs {written}"
    );
    assert!(
        (sine - written_sine).abs() < 0.006,
        "{sine} vs {written_sine}"
    );
    assert!(
        designed < 0.8 * sine,
        "designed {designed}, single sine {sine}"
    );
}

#[test]
fn excite_scenario_is_tracked_and_recordable() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        d,
        &[
            "excite",
            "feric5",
            "--out",
            "x.toml",
            "--duration",
            "10",
            "--evaluations",
            "40",
        ],
    );
    let model = sylva::builtin("feric5").unwrap();
    let (setup, refs) = references(&d.join("x.toml"), model);
    let out = setup.run(model, &mut |_| {}).unwrap();
    let tr = &out.trajectory;
    for (c, f) in &refs {
        let err: Vec<f64> =
            tr.t.iter()
                .zip(&tr.q[*c])
                .map(|(&t, q)| q - f.position(t))
                .collect();
        let motion: Vec<f64> =
            tr.t.iter()
                .map(|&t| f.position(t) - f.position(0.0))
                .collect();
        let ratio = rms(&err) / rms(&motion);
        assert!(
            ratio < 0.05,
            "{}: tracking error {:.4} of the motion",
            tr.names[*c],
            ratio
        );
    }
    // the CLI runs it too
    let text = ok(d, &["simulate", "feric5", "x.toml", "--out", "sim"]);
    assert!(!text.contains("step response"), "{text}");
    assert!(d.join("sim/fig10_response.svg").exists());
    // bad trajectories are errors with a position
    let bad = std::fs::read_to_string(d.join("x.toml"))
        .unwrap()
        .replacen("a = [", "a = [1.0, ", 1);
    let e = Scenario::parse(&bad, "bad.toml")
        .unwrap()
        .resolve(model)
        .unwrap_err();
    assert!(
        e.message.contains("`a` has 6 coefficients and `b` has 5"),
        "{e}"
    );
    let line = bad.lines().position(|l| l.contains("a = [1.0, ")).unwrap() + 1;
    assert_eq!(e.line, line, "{e}");
}

#[test]
fn fourier_errors_name_the_key_and_the_fix() {
    let model = sylva::builtin("feric5").unwrap();
    // (replacement of boom's fourier line, message, the line and key it points at)
    let cases = [
        (
            "setpoint_deg = 3.0\nfourier = { base_hz = 0.1, a = [0.1, -0.1], b = [0.0, 0.0] }",
            "both a set-point and a `fourier`",
            "setpoint_deg = 3.0",
            "3.0",
        ),
        (
            "fourier = { base_hz = -0.1, a = [0.1, -0.1], b = [0.0, 0.0] }",
            "`base_hz` must be a positive number",
            "base_hz = -0.1",
            "-0.1",
        ),
        (
            "fourier = { base_hz = 0.1, a = [], b = [] }",
            "`a` of `boom` is empty",
            "a = []",
            "[]",
        ),
        (
            "fourier = { base_hz = 0.1, a = [0.1], b = [0.0], phase = 1.0 }",
            "unknown field `phase`",
            "phase = 1.0",
            "phase",
        ),
        (
            "fourier = { base_hz = 0.1, a = [0.1], b = [0.0], offset = 0.1, offset_deg = 2.0 }",
            "both `offset` and `offset_deg`",
            "offset = 0.1",
            "0.1, offset_deg",
        ),
    ];
    for (boom, message, line_of, at) in cases {
        let text = TRACK.replace(
            "fourier = { base_hz = 0.25, offset_deg = 2.0, a = [-0.05, 0.02, 0.03], b = [0.06, 0.0, -0.02] }",
            boom,
        );
        assert!(text.contains(boom));
        let e = Scenario::parse(&text, "s.toml")
            .and_then(|s| s.resolve(model))
            .unwrap_err();
        assert!(e.message.contains(message), "{boom}: {e}");
        assert!(!e.help.is_empty(), "{e}");
        let line = text.lines().position(|l| l.contains(line_of)).unwrap();
        let col = text.lines().nth(line).unwrap().find(at).unwrap();
        assert_eq!(
            (e.file.as_str(), e.line, e.col),
            ("s.toml", line + 1, col + 1),
            "{boom}: {e}"
        );
    }
}

fn report_json(model_file: &Path, fingerprint: &str, coords: &[&str], viscous: f64) -> String {
    let coordinates: Vec<String> = coords
        .iter()
        .map(|c| {
            format!(
                r#"{{"name":"{c}","rms_before":1.0,"rms_after":1.0,"noise_floor":1.0,"used":true}}"#
            )
        })
        .collect();
    format!(
        r#"{{
  "model": "feric8",
  "data": "data.csv",
  "coordinates": [{}],
  "effects": [
    {{"kind": "viscous", "coordinate": "boom",
      "parameters": {{"viscous": {{"value": {viscous}, "ci95": [{}, {}]}}}},
      "explained_fraction": 0.9, "toml": "viscous = {viscous}",
      "model_delta": {{"kind": "viscous", "target": "boom", "names": ["viscous"], "values": [{viscous}], "cov": [[1.0]], "setting": null}}}},
    {{"kind": "coulomb", "coordinate": "stick",
      "parameters": {{"coulomb": {{"value": 1500.0, "ci95": [1400.0, 1600.0]}}}},
      "explained_fraction": 0.05, "toml": "coulomb = 1500",
      "model_delta": {{"kind": "coulomb", "target": "stick", "names": ["coulomb"], "values": [1500.0], "cov": [[1.0]], "setting": ["coulomb_smoothing", 0.02]}}}}
  ],
  "unexplained": [], "rejected": [], "verdict": "2 effect(s) found", "notes": [],
  "model_file": {:?}, "model_fingerprint": "{fingerprint}"
}}"#,
        coordinates.join(","),
        viscous * 0.99,
        viscous * 1.01,
        model_file.display().to_string()
    )
}

fn joint_effects(path: &Path, name: &str) -> sylva_codegen::JointEffects {
    let m = sylva_codegen::load_machine(path).expect("the edited model loads");
    m.joints.iter().find(|j| j.name == name).unwrap().effects
}

#[test]
fn apply_writes_the_effects_once_keeps_comments_and_backs_up() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let original = std::fs::read_to_string(Path::new(ROOT).join("model/feric.toml")).unwrap();
    let model = d.join("feric.toml");
    std::fs::write(&model, &original).unwrap();
    let coords = [
        "bounce", "pitch", "roll", "swing", "boom", "stick", "pin", "head",
    ];
    let fp = sylva::diagnose::model_fingerprint(&original);
    std::fs::write(
        d.join("report.json"),
        report_json(&model, &fp, &coords, 250000.0),
    )
    .unwrap();
    let before = (
        joint_effects(&model, "boom"),
        joint_effects(&model, "stick"),
    );
    assert_eq!(before.0.viscous, 0.0);
    // dry run: a diff, nothing written
    let text = ok(d, &["apply", "report.json", "--dry-run"]);
    assert!(text.contains("+viscous = 250000.0"), "{text}");
    assert_eq!(std::fs::read_to_string(&model).unwrap(), original);
    assert!(!d.join("feric.toml.bak").exists());
    // only the boom first
    let text = ok(d, &["apply", "report.json", "--only", "viscous@boom"]);
    assert!(text.contains("applied 1 effect(s)"), "{text}");
    let edited = std::fs::read_to_string(&model).unwrap();
    assert_eq!(
        std::fs::read_to_string(d.join("feric.toml.bak")).unwrap(),
        original,
        "backup"
    );
    assert!(edited.contains("# [paper] Table I."), "comments kept");
    assert!(
        edited.contains(
            "mass = 1150.0                # [calibrated] calibrated to Table II (see docs)"
        )
    );
    assert_eq!(joint_effects(&model, "boom").viscous, 250000.0);
    assert_eq!(joint_effects(&model, "stick"), before.1, "stick untouched");
    // then the rest: the boom is not applied twice
    let text = ok(d, &["apply", "report.json"]);
    assert!(
        text.contains("already applied, skipped: viscous@boom"),
        "{text}"
    );
    assert!(d.join("feric.toml.bak.1").exists());
    let stick = joint_effects(&model, "stick");
    assert_eq!(stick.coulomb, before.1.coulomb + 1500.0);
    assert_eq!(stick.coulomb_smoothing, 0.02);
    assert_eq!(joint_effects(&model, "boom").viscous, 250000.0);
    // a third run changes nothing and writes no backup
    let now = std::fs::read_to_string(&model).unwrap();
    let text = ok(d, &["apply", "report.json"]);
    assert!(text.contains("nothing to apply"), "{text}");
    assert_eq!(std::fs::read_to_string(&model).unwrap(), now);
    assert!(!d.join("feric.toml.bak.2").exists());
    // a model edited by hand since is refused (unless --force)
    std::fs::write(&model, now.replace("mass = 1150.0 ", "mass = 1160.0 ")).unwrap();
    std::fs::write(
        d.join("report2.json"),
        report_json(&model, &fp, &coords, 1000.0),
    )
    .unwrap();
    let (code, text) = sylva(d, &["apply", "report2.json"]);
    assert_eq!(code, 1, "{text}");
    assert!(
        text.contains("changed since it was diagnosed") && text.contains("--force"),
        "{text}"
    );
    // a model with other coordinates is refused
    let other = d.join("f5.toml");
    std::fs::write(&other, &original).unwrap();
    std::fs::write(
        d.join("report3.json"),
        report_json(&other, &fp, &coords[3..], 1000.0),
    )
    .unwrap();
    let (code, text) = sylva(d, &["apply", "report3.json"]);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("has coordinates bounce, pitch"), "{text}");
    assert_eq!(std::fs::read_to_string(&other).unwrap(), original);
    // a report on the built-in feric5: needs --model, finds the variant in it
    let builtin = report_json(&other, &fp, &coords[3..], 2000.0)
        .replace("\"model\": \"feric8\"", "\"model\": \"feric5\"");
    let builtin: serde_json::Value = serde_json::from_str(&builtin).unwrap();
    let mut builtin = builtin.as_object().unwrap().clone();
    builtin.remove("model_file");
    builtin.remove("model_fingerprint");
    std::fs::write(
        d.join("report4.json"),
        serde_json::Value::Object(builtin).to_string(),
    )
    .unwrap();
    let (code, text) = sylva(d, &["apply", "report4.json"]);
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains("built-in model `feric5`") && text.contains("--model"),
        "{text}"
    );
    let text = ok(d, &["apply", "report4.json", "--model", "f5.toml"]);
    assert!(
        text.contains("no fingerprint") && text.contains("applied 2 effect(s)"),
        "{text}"
    );
    assert_eq!(joint_effects(&other, "boom").viscous, 2000.0);
    // unknown --only, missing or broken reports
    let (code, text) = sylva(d, &["apply", "report.json", "--only", "armature@boom"]);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("viscous@boom, coulomb@stick"), "{text}");
    let (code, text) = sylva(d, &["apply", "missing.json"]);
    assert_eq!(code, 1, "{text}");
    assert!(
        text.contains("cannot read the report missing.json"),
        "{text}"
    );
    std::fs::write(
        d.join("broken.json"),
        "{\n  \"model\": \"feric8\",\n  \"data\": 3\n}",
    )
    .unwrap();
    let (code, text) = sylva(d, &["apply", "broken.json"]);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("broken.json:3:"), "{text}");
}

#[test]
fn record_diagnose_apply_finds_and_writes_the_hidden_effect() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let feric = std::fs::read_to_string(Path::new(ROOT).join("model/feric.toml")).unwrap();
    let i = feric.find("name = \"boom\"").unwrap();
    let j = i + feric[i..].find('\n').unwrap();
    std::fs::write(
        d.join("truth.toml"),
        format!("{}\nviscous = 300000.0{}", &feric[..j], &feric[j..]),
    )
    .unwrap();
    std::fs::write(d.join("nominal.toml"), &feric).unwrap();
    ok(
        d,
        &[
            "excite",
            "feric5",
            "--out",
            "x.toml",
            "--duration",
            "6",
            "--step",
            "0.005",
            "--evaluations",
            "30",
        ],
    );
    ok(
        d,
        &[
            "record",
            "truth.toml",
            "x.toml",
            "--variant",
            "feric5",
            "--out",
            "data.csv",
            "--noise",
            "q=2e-5,tau=0.2%",
        ],
    );
    ok(
        d,
        &[
            "diagnose",
            "nominal.toml",
            "data.csv",
            "--variant",
            "feric5",
            "--out",
            "diag",
        ],
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("diag/report.json")).unwrap())
            .unwrap();
    assert_eq!(report["variant"], "feric5");
    let file = PathBuf::from(report["model_file"].as_str().unwrap());
    assert_eq!(file, std::fs::canonicalize(d.join("nominal.toml")).unwrap());
    let first = &report["effects"][0];
    assert_eq!(
        (first["kind"].as_str(), first["coordinate"].as_str()),
        (Some("viscous"), Some("boom")),
        "{report}"
    );
    let ci = &first["parameters"]["viscous"]["ci95"];
    assert!(
        ci[0].as_f64().unwrap() < 300000.0 && 300000.0 < ci[1].as_f64().unwrap(),
        "{ci}"
    );
    ok(d, &["apply", "diag/report.json", "--only", "viscous@boom"]);
    let v = joint_effects(&d.join("nominal.toml"), "boom").viscous;
    assert!((v / 300000.0 - 1.0).abs() < 0.01, "{v}");
    let text = ok(d, &["apply", "diag/report.json", "--only", "viscous"]);
    assert!(text.contains("nothing to apply"), "{text}");
    assert_eq!(joint_effects(&d.join("nominal.toml"), "boom").viscous, v);
}
