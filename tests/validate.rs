//! `sylva validate`: residuals, noise floor, whiteness and simulation error on
//! synthetic recordings with a known truth (analytic trajectories of a fully
//! actuated arm, RK4 simulations of an arm with a passive joint), with and
//! without a missing effect; chi-square against table values; history.

use sylva::data::{DerivativeSource, LoadOptions, load_csv_reader};
use sylva::validate::{
    ForceSource, ValidateOptions, Validation, chi2_sf, gamma_q, ljung_box, validate, validate_with,
};
use sylva::{InterpretedModel, Model};

/// splitmix64 + Box–Muller: a seeded Gaussian source for test noise.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        ((self.next() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

const PLANAR2: &str = include_str!("models/planar2.toml");

fn model_from(text: &str) -> InterpretedModel {
    let m = sylva_codegen::parse_machine(text, "test.toml").unwrap();
    InterpretedModel::from_machine(m)
}

/// Mass matrix of planar2 by hand: a planar 2R arm in a vertical plane,
/// l1 = 1, link COMs at 0.5 and 0.4 m, masses 2 and 1 kg, Izz 0.2 and 0.1.
fn planar2_mass(q: &[f64; 2]) -> [[f64; 2]; 2] {
    let c = q[1].cos();
    let m22 = 0.1 + 1.0 * 0.4 * 0.4;
    let m12 = m22 + 1.0 * 1.0 * 0.4 * c;
    let m11 = 0.2 + 2.0 * 0.5 * 0.5 + m22 + 1.0 * (1.0 + 2.0 * 0.4 * c);
    [[m11, m12], [m12, m22]]
}

/// Smooth analytic trajectory of both planar2 joints: (q, q̇, q̈).
fn traj(t: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
    let w = |f: f64| 2.0 * std::f64::consts::PI * f;
    let terms = [
        [(0.6, w(0.4), 0.0), (0.3, w(0.9), 0.5)],
        [(0.8, w(0.5), 1.0), (0.2, w(1.3), 0.0)],
    ];
    let (mut q, mut qd, mut qdd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    for j in 0..2 {
        for &(a, om, ph) in &terms[j] {
            q[j] += a * (om * t + ph).sin();
            qd[j] += a * om * (om * t + ph).cos();
            qdd[j] -= a * om * om * (om * t + ph).sin();
        }
    }
    (q, qd, qdd)
}

/// CSV of the analytic trajectory with τ from `truth`'s inverse dynamics,
/// plus Gaussian noise on q and τ. `columns` selects what is written.
fn actuated_csv(
    truth: &dyn Model,
    n: usize,
    dt: f64,
    sq: f64,
    st: f64,
    seed: u64,
    columns: &[&str],
) -> String {
    let mut rng = Rng(seed);
    let mut s = format!("t,{}\n", columns.join(","));
    let mut tau = [0.0; 2];
    for k in 0..n {
        let t = k as f64 * dt;
        let (q, qd, qdd) = traj(t);
        truth.inverse_dynamics(&q, &qd, &qdd, &mut tau).unwrap();
        let vals = [
            ("q.shoulder", q[0] + sq * rng.gauss()),
            ("q.elbow", q[1] + sq * rng.gauss()),
            ("tau.shoulder", tau[0] + st * rng.gauss()),
            ("tau.elbow", tau[1] + st * rng.gauss()),
        ];
        s.push_str(&format!("{t:.6}"));
        for c in columns {
            let v = vals.iter().find(|(n, _)| n == c).unwrap().1;
            s.push_str(&format!(",{v:.10}"));
        }
        s.push('\n');
    }
    s
}

const ALL: [&str; 4] = ["q.shoulder", "q.elbow", "tau.shoulder", "tau.elbow"];

fn run(model: &dyn Model, csv: &str, opts: &LoadOptions) -> Validation {
    let d = load_csv_reader(csv.as_bytes(), "synthetic.csv", model, opts).unwrap();
    validate(model, &d)
}

fn coord<'a>(v: &'a Validation, name: &str) -> &'a sylva::validate::CoordinateValidation {
    v.coordinates.iter().find(|c| c.name == name).unwrap()
}

// --- statistics ---------------------------------------------------------------

#[test]
fn chi_square_survival_matches_table_values() {
    // Upper-tail critical values (e.g. NIST/SEMATECH e-Handbook, table 1.3.6.7.4).
    let table = [
        (1.0, 3.841, 0.05),
        (1.0, 6.635, 0.01),
        (5.0, 11.070, 0.05),
        (10.0, 18.307, 0.05),
        (10.0, 23.209, 0.01),
        (20.0, 31.410, 0.05),
        (20.0, 37.566, 0.01),
        (20.0, 12.443, 0.90),
        (30.0, 43.773, 0.05),
        (100.0, 124.342, 0.05),
    ];
    for (dof, x, p) in table {
        let got = chi2_sf(x, dof);
        assert!(
            (got - p).abs() < 2e-4 * p.max(0.05) / 0.05,
            "χ²({dof}) > {x}: {got} vs {p}"
        );
    }
    // Closed forms: 2 dof is exponential; Q(1, x) = e^{-x}.
    for x in [0.1, 1.0, 5.0, 40.0] {
        assert!((chi2_sf(x, 2.0) - (-x / 2.0f64).exp()).abs() < 1e-13);
        assert!((gamma_q(1.0, x) - (-x).exp()).abs() < 1e-13);
    }
    assert_eq!(chi2_sf(0.0, 20.0), 1.0);
}

#[test]
fn ljung_box_accepts_white_noise_and_rejects_ar1() {
    let mut rng = Rng(99);
    let white: Vec<f64> = (0..500).map(|_| rng.gauss()).collect();
    let lb = ljung_box(&white, 20).unwrap();
    assert!(lb.p > 0.05, "{lb:?}");
    let mut x = 0.0;
    let ar: Vec<f64> = (0..500)
        .map(|_| {
            x = 0.5 * x + rng.gauss();
            x
        })
        .collect();
    let lb = ljung_box(&ar, 20).unwrap();
    assert!(lb.p < 1e-6, "{lb:?}");
    // Under H0 about 5 % of seeds reject at 5 %.
    let mut rejected = 0;
    for s in 0..200 {
        let mut r = Rng(1000 + s);
        let w: Vec<f64> = (0..300).map(|_| r.gauss()).collect();
        if ljung_box(&w, 20).unwrap().p < 0.05 {
            rejected += 1;
        }
    }
    assert!((3..=20).contains(&rejected), "{rejected} of 200 rejected");
}

// --- fully actuated arm -------------------------------------------------------------

#[test]
fn truth_model_residual_is_at_the_noise_floor_and_white() {
    let truth = model_from(PLANAR2);
    for seed in [1, 2] {
        let v = run(
            &truth,
            &actuated_csv(&truth, 2000, 0.005, 2e-4, 0.05, seed, &ALL),
            &LoadOptions::default(),
        );
        for c in &v.coordinates {
            let ratio = c.ratio.unwrap();
            // the floor's filtering-bias part is conservative where heavy
            // angle noise passes through Coulomb friction (seen: 0.58)
            assert!(
                (0.5..=1.5).contains(&ratio),
                "seed {seed} {}: ratio {ratio}\n{}",
                c.name,
                v.table()
            );
            let lb = c.ljung_box.unwrap();
            assert!(lb.p > 0.01, "seed {seed} {}: {lb:?}\n{}", c.name, v.table());
            assert!(c.fit_percent.unwrap() > 95.0, "{}", v.table());
            assert_eq!(c.force, ForceSource::Measured);
            assert!(c.sim_rms.is_some());
        }
    }
}

#[test]
fn noise_floor_matches_an_independent_propagation() {
    // Without Coulomb friction the noise reaching the residual is the torque
    // noise plus M·(q̈ noise), with the q̈ noise of a quadratic SG fit
    // σ_q √(Σ c_j²)/h², c_j = K (3j² − m(m+1)) (closed form), the true σ's
    // and the mass matrix worked out by hand.
    let text = PLANAR2.replace("coulomb = 1.0", "");
    let truth = model_from(&text);
    let (sq, st, dt) = (3e-4, 0.04, 0.005);
    let opts = LoadOptions {
        sg_order: Some(2),
        ..Default::default()
    };
    let csv = actuated_csv(&truth, 2000, dt, sq, st, 5, &ALL);
    let d = load_csv_reader(csv.as_bytes(), "x.csv", &truth, &opts).unwrap();
    // the Savitzky–Golay path: residuals of the data as loaded
    let v = validate_with(
        &truth,
        &d,
        &ValidateOptions {
            filter: None,
            ..Default::default()
        },
    );
    let mut expected = [0.0; 2];
    let mut count = 0;
    for k in d.interior().step_by(10) {
        let q = [d.channels[0].q[k], d.channels[1].q[k]];
        let m = planar2_mass(&q);
        let mut mm = [0.0; 4];
        truth.mass_matrix(&q, &mut mm).unwrap();
        assert!(
            (mm[0] - m[0][0]).abs() + (mm[1] - m[0][1]).abs() + (mm[3] - m[1][1]).abs() < 1e-9,
            "{mm:?} {m:?}"
        );
        for (c, e) in expected.iter_mut().enumerate() {
            let mut s = st * st;
            for (j, ch) in d.channels.iter().enumerate() {
                let DerivativeSource::SavitzkyGolay { window, order: 2 } = ch.qdd_source else {
                    panic!("{:?}", ch.qdd_source)
                };
                let mm = (window / 2) as i64;
                let raw: Vec<f64> = (-mm..=mm)
                    .map(|i| (3 * i * i - mm * (mm + 1)) as f64)
                    .collect();
                let kk = 2.0
                    / raw
                        .iter()
                        .zip(-mm..=mm)
                        .map(|(r, i)| r * (i * i) as f64)
                        .sum::<f64>();
                let gain2: f64 = raw.iter().map(|r| (kk * r).powi(2)).sum();
                s += (m[c][j] * sq).powi(2) * gain2 / dt.powi(4);
            }
            *e += s;
        }
        count += 1;
    }
    for (c, e) in expected.iter().enumerate() {
        let want = (e / count as f64).sqrt();
        let cv = &v.coordinates[c];
        let f = cv.floor.unwrap();
        let noise = (f.torque_noise.powi(2) + f.angle_noise.powi(2)).sqrt();
        assert!(
            noise / want > 0.8 && noise / want < 1.25,
            "{}: floor noise {noise} vs independent {want}",
            cv.name
        );
        let floor = cv.noise_floor.unwrap();
        assert!(
            floor / want > 0.67 && floor / want < 1.5,
            "{}: floor {floor} vs {want}",
            cv.name
        );
    }
}

#[test]
fn missing_viscous_friction_shows_on_the_elbow_only() {
    let truth = model_from(PLANAR2);
    assert!(PLANAR2.contains("viscous = 0.5"));
    let nominal = model_from(&PLANAR2.replace("viscous = 0.5", ""));
    let v = run(
        &nominal,
        &actuated_csv(&truth, 2000, 0.005, 2e-4, 0.05, 3, &ALL),
        &LoadOptions::default(),
    );
    let elbow = coord(&v, "elbow");
    let shoulder = coord(&v, "shoulder");
    assert!(elbow.ratio.unwrap() > 5.0, "{}", v.table());
    // (the whiteness test runs on the filtered residual decimated to
    // independent samples: ~120 here, so less power than raw samples)
    assert!(elbow.ljung_box.unwrap().p < 1e-3, "{}", v.table());
    assert!(shoulder.ratio.unwrap() <= 1.5, "{}", v.table());
    assert!(
        v.table().contains("model error visible at: elbow"),
        "{}",
        v.table()
    );
    // The missing torque is 0.5 q̇: its RMS matches the residual RMS, both
    // in the band of the residual filter (a Gaussian of known σ).
    let qd_rms = {
        let missing: Vec<f64> = v.t.iter().map(|&t| 0.5 * traj(t).1[1]).collect();
        let seen = match v.filter_sigma {
            Some(sigma) => DerivativeSource::Gaussian { sigma }.smooth_like(&missing, v.dt),
            None => missing,
        };
        let s: f64 = (v.interior[0]..v.interior[1])
            .map(|k| seen[k].powi(2))
            .sum();
        (s / (v.interior[1] - v.interior[0]) as f64).sqrt()
    };
    let r = elbow.rms.unwrap();
    assert!(
        (r / qd_rms - 1.0).abs() < 0.1,
        "residual {r} vs missing torque {qd_rms}"
    );
}

#[test]
fn actuated_coordinate_without_torque_has_no_residual_but_others_do() {
    let truth = model_from(PLANAR2);
    let csv = actuated_csv(
        &truth,
        1200,
        0.005,
        2e-4,
        0.05,
        4,
        &["q.shoulder", "q.elbow", "tau.elbow"],
    );
    let v = run(&truth, &csv, &LoadOptions::default());
    let s = coord(&v, "shoulder");
    assert_eq!(s.force, ForceSource::Unknown);
    assert!(
        s.rms.is_none()
            && s.note
                .as_deref()
                .unwrap()
                .contains("no inverse-dynamics residual")
    );
    let e = coord(&v, "elbow");
    assert!(e.ratio.unwrap() <= 1.5, "{}", v.table());
    // In the simulation the shoulder follows the data.
    assert_eq!(
        v.simulation.as_ref().unwrap().prescribed,
        vec!["shoulder".to_string()]
    );
    assert!(e.sim_rms.is_some() && s.sim_rms.is_none());
    assert!(
        v.table()
            .contains("shoulder: actuated without a tau column"),
        "{}",
        v.table()
    );
}

// --- arm with a passive elbow (double pendulum driven at the shoulder) --------------

fn passive_toml(elbow_damping: f64) -> String {
    format!(
        r#"[machine]
name = "pendulum2"
description = "arm with a passive elbow"

[[link]]
name = "shoulder"
joint = "revolute"
role = "actuated"
alpha_deg = 90.0
mass = 2.0
com = [0.5, 0.0, 0.0]
inertia = {{ ixx = 0.01, iyy = 0.2, izz = 0.2 }}

[[link]]
name = "elbow"
joint = "revolute"
role = "passive"
a = 1.0
mass = 1.0
com = [0.4, 0.0, 0.0]
inertia = {{ ixx = 0.01, iyy = 0.1, izz = 0.1 }}
viscous = {elbow_damping}
"#
    )
}

/// Simulates `truth` (RK4, 1 ms) with a PD-driven shoulder and records every
/// 5 ms with noise σ = (position, torque); returns the CSV with the listed
/// columns. The elbow starts at `elbow0`, the shoulder reference has
/// amplitude `amp`.
fn passive_csv(
    truth: &dyn Model,
    seconds: f64,
    (elbow0, amp): (f64, f64),
    (sq, st): (f64, f64),
    seed: u64,
    columns: &[&str],
) -> String {
    let h = 1e-3;
    let every = 5;
    let steps = (seconds / h) as usize;
    let mut q = [0.0, elbow0];
    let mut qd = [0.0, 0.0];
    let mut rng = Rng(seed);
    let mut s = format!("t,{}\n", columns.join(","));
    let control = |t: f64, q: &[f64; 2], qd: &[f64; 2]| -> [f64; 2] {
        let r = amp
            * ((2.0 * std::f64::consts::PI * 0.3 * t).sin()
                + 0.4 * (2.0 * std::f64::consts::PI * 0.7 * t).sin());
        let mut g = [0.0; 2];
        truth.gravity(q, &mut g).unwrap();
        [g[0] + 60.0 * (r - q[0]) - 12.0 * qd[0], 0.0]
    };
    let f = |t: f64, q: &[f64; 2], qd: &[f64; 2]| -> [f64; 2] {
        let tau = control(t, q, qd);
        let mut a = [0.0; 2];
        truth.forward_dynamics(q, qd, &tau, &mut a).unwrap();
        a
    };
    for k in 0..=steps {
        let t = k as f64 * h;
        if k % every == 0 {
            let tau = control(t, &q, &qd);
            let vals = [
                ("q.shoulder", q[0] + sq * rng.gauss()),
                ("q.elbow", q[1] + sq * rng.gauss()),
                ("tau.shoulder", tau[0] + st * rng.gauss()),
            ];
            s.push_str(&format!("{t:.6}"));
            for c in columns {
                s.push_str(&format!(
                    ",{:.10}",
                    vals.iter().find(|(n, _)| n == c).unwrap().1
                ));
            }
            s.push('\n');
        }
        // RK4
        let add = |a: &[f64; 2], b: &[f64; 2], s: f64| [a[0] + s * b[0], a[1] + s * b[1]];
        let a1 = f(t, &q, &qd);
        let (q2, v2) = (add(&q, &qd, h / 2.0), add(&qd, &a1, h / 2.0));
        let a2 = f(t + h / 2.0, &q2, &v2);
        let (q3, v3) = (add(&q, &v2, h / 2.0), add(&qd, &a2, h / 2.0));
        let a3 = f(t + h / 2.0, &q3, &v3);
        let (q4, v4) = (add(&q, &v3, h), add(&qd, &a3, h));
        let a4 = f(t + h, &q4, &v4);
        for j in 0..2 {
            q[j] += h / 6.0 * (qd[j] + 2.0 * v2[j] + 2.0 * v3[j] + v4[j]);
            qd[j] += h / 6.0 * (a1[j] + 2.0 * a2[j] + 2.0 * a3[j] + a4[j]);
        }
    }
    s
}

#[test]
fn passive_joint_residual_uses_zero_force_and_reveals_missing_damping() {
    let truth = model_from(&passive_toml(0.3));
    let csv = passive_csv(
        &truth,
        8.0,
        (0.3, 0.5),
        (2e-4, 0.05),
        8,
        &["q.shoulder", "q.elbow", "tau.shoulder"],
    );
    let v = run(&truth, &csv, &LoadOptions::default());
    let e = coord(&v, "elbow");
    assert_eq!(e.force, ForceSource::Zero);
    assert!((0.67..=1.5).contains(&e.ratio.unwrap()), "{}", v.table());
    assert!(e.ljung_box.unwrap().p > 0.01, "{}", v.table());
    assert!(e.fit_percent.unwrap() > 90.0, "{}", v.table());
    let truth_sim = e.sim_rms.unwrap();

    let nominal = model_from(&passive_toml(0.0));
    let v = run(&nominal, &csv, &LoadOptions::default());
    let e = coord(&v, "elbow");
    assert!(e.ratio.unwrap() > 5.0, "{}", v.table());
    // the floor's filtering-bias part is estimated with the (wrong) nominal
    // model here, so the shoulder may sit a little above 1.5
    assert!(coord(&v, "shoulder").ratio.unwrap() <= 2.0, "{}", v.table());
    // Missing damping also shows in the simulation of the passive joint.
    assert!(
        e.sim_rms.unwrap() > 3.0 * truth_sim,
        "sim {} vs truth {truth_sim}",
        e.sim_rms.unwrap()
    );
}

#[test]
fn an_unmeasured_passive_joint_is_simulated() {
    let truth = model_from(&passive_toml(0.3));
    // The elbow hangs at −π/2 when the shoulder is at 0 (link 1 horizontal);
    // the truth starts 0.2 rad off it and the shoulder moves gently.
    let hanging = -std::f64::consts::FRAC_PI_2;
    let csv = passive_csv(
        &truth,
        8.0,
        (hanging + 0.2, 0.2),
        (2e-4, 0.05),
        9,
        &["q.shoulder", "tau.shoulder"],
    );
    let v = run(&truth, &csv, &LoadOptions::default());
    let e = coord(&v, "elbow");
    assert!(!e.measured && e.rms.is_none());
    assert!(
        v.notes.iter().any(|n| n.contains("elbow not measured")),
        "{:?}",
        v.notes
    );
    let s = coord(&v, "shoulder");
    assert!(s.sim_rms.is_some());
    // The simulation starts the elbow at rest, hanging; with damping it
    // converges to the truth, so the shoulder residual in the second half is
    // near its floor.
    let half: Vec<f64> = (v.samples / 2..v.interior[1])
        .map(|k| s.residual[k])
        .collect();
    let rms = (half.iter().map(|r| r * r).sum::<f64>() / half.len() as f64).sqrt();
    assert!(
        rms < 3.0 * s.noise_floor.unwrap(),
        "late rms {rms} vs floor {:?}\n{}",
        s.noise_floor,
        v.table()
    );
}

// --- outputs and history ------------------------------------------------------------

#[test]
fn outputs_are_written() {
    let truth = model_from(PLANAR2);
    let v = run(
        &truth,
        &actuated_csv(&truth, 600, 0.005, 2e-4, 0.05, 6, &ALL),
        &LoadOptions::default(),
    );
    let dir = tempfile::tempdir().unwrap();
    let files = sylva::validate::write_outputs(&v, dir.path()).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("validation.json")).unwrap())
            .unwrap();
    let c = &json["coordinates"][1];
    assert_eq!(c["name"], "elbow");
    for key in ["rms", "noise_floor", "fit_percent", "sim_rms"] {
        assert!(c[key].as_f64().is_some(), "{key}: {c}");
    }
    assert!(c["ljung_box"]["q"].as_f64().is_some() && c["ljung_box"]["p"].as_f64().is_some());
    assert!(
        json["derivatives"][0]["qdd"]["Gaussian"]["sigma"]
            .as_f64()
            .is_some(),
        "{}",
        json["derivatives"]
    );
    assert!(json["data_notes"].as_array().is_some());
    for name in [
        "torque_elbow.svg",
        "residual_elbow.svg",
        "torque_shoulder.svg",
        "sim_elbow.svg",
    ] {
        let p = dir.path().join(name);
        assert!(files.contains(&p), "{name}");
        let svg = std::fs::read_to_string(&p).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("<text") && svg.contains("time (s)"),
            "{name}"
        );
    }
    // No temporary files left behind.
    assert!(
        std::fs::read_dir(dir.path()).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .ends_with(".tmp"))
    );
}

#[test]
fn cli_validate_appends_history_and_history_prints_the_fall() {
    let dir = tempfile::tempdir().unwrap();
    let truth_path = dir.path().join("truth.toml");
    let model_path = dir.path().join("arm.toml");
    std::fs::write(&truth_path, PLANAR2).unwrap();
    // Iteration 1: nominal without elbow viscous friction; iteration 2: with it.
    std::fs::write(&model_path, PLANAR2.replace("viscous = 0.5", "")).unwrap();
    let truth = model_from(PLANAR2);
    let data = dir.path().join("data.csv");
    std::fs::write(
        &data,
        actuated_csv(&truth, 1000, 0.005, 2e-4, 0.05, 12, &ALL),
    )
    .unwrap();
    let exe = env!("CARGO_BIN_EXE_sylva");
    let out = dir.path().join("out");
    let validate = || {
        let o = std::process::Command::new(exe)
            .args([
                "validate",
                model_path.to_str().unwrap(),
                data.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let first = validate();
    assert!(first.contains("model error visible at: elbow"), "{first}");
    assert!(
        first.contains("coordinate") && first.contains("noise floor"),
        "{first}"
    );
    std::fs::write(&model_path, PLANAR2).unwrap();
    let second = validate();
    assert!(second.contains("no model error visible"), "{second}");
    let hist = dir.path().join("planar2.history.jsonl");
    let text = std::fs::read_to_string(&hist).unwrap();
    assert_eq!(text.lines().count(), 2);
    let o = std::process::Command::new(exe)
        .args([
            "history",
            model_path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8(o.stdout).unwrap();
    assert!(table.contains("2 runs of `planar2`"), "{table}");
    let elbow = table.lines().find(|l| l.starts_with("elbow")).unwrap();
    // The elbow RMS fell by far more than half.
    let change: f64 = elbow
        .split_whitespace()
        .rev()
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!(change < -70.0, "{table}");
    assert!(out.join("history.svg").exists());
    assert!(out.join("validation.json").exists());
}

#[test]
fn cli_validate_reports_bad_data_with_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("bad.csv");
    std::fs::write(&data, "t,q.shoulder,q.elbow\n0,0,0\n0.01,x,0\n").unwrap();
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/models/planar2.toml");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_sylva"))
        .args([
            "validate",
            model,
            data.to_str().unwrap(),
            "--no-history",
            "--out",
        ])
        .arg(dir.path().join("o"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.csv:3: column `q.shoulder`: `x` is not a finite number"),
        "{err}"
    );
}

/// `--tau-gain`, `--tau-delay`, `--tau-lag`, `--angle-delay`, `--joint-compliance`, `--angle-gain`, `--tau-drift` and `--from`/`--to` (validate and
/// diagnose): a malformed
/// flag is a usage error naming the item and the form; a coordinate the
/// model does not have, or one without a torque column, names the file
/// and what exists.
#[test]
fn cli_tau_corrections_reject_bad_flags_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("d.csv");
    let mut csv = String::from("t,q.shoulder,q.elbow,tau.shoulder\n");
    for k in 0..200 {
        let t = k as f64 * 0.01;
        csv += &format!("{t},{},{},{}\n", (0.5 * t).sin(), 0.1 * t, 3.0 * t.cos());
    }
    std::fs::write(&data, csv).unwrap();
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/models/planar2.toml");
    let run = |cmd: &str, extra: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_sylva"))
            .args([cmd, model, data.to_str().unwrap(), "--out"])
            .arg(dir.path().join("o"))
            .args(if cmd == "validate" {
                &["--no-history"][..]
            } else {
                &[][..]
            })
            .args(extra)
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    for cmd in ["validate", "diagnose"] {
        let (code, err) = run(cmd, &["--tau-gain", "shoulder"]);
        assert_eq!(code, Some(2), "{err}");
        assert!(
            err.contains("--tau-gain `shoulder`: expected COORD=GAIN"),
            "{err}"
        );
        let (code, err) = run(cmd, &["--tau-gain", "shoulder=-1"]);
        assert_eq!(code, Some(2), "{err}");
        let (code, err) = run(cmd, &["--tau-gain", "wrist=1.1"]);
        assert_eq!(code, Some(1), "{err}");
        assert!(
            err.contains("d.csv") && err.contains("`wrist`, which is not a coordinate"),
            "{err}"
        );
        let (code, err) = run(cmd, &["--tau-gain", "elbow=1.1"]);
        assert_eq!(code, Some(1), "{err}");
        assert!(err.contains("no `tau.elbow` column"), "{err}");
        let (code, err) = run(cmd, &["--tau-delay", "1.0"]);
        assert_eq!(code, Some(1), "{err}");
        assert!(
            err.contains("shorter than a quarter of the recording"),
            "{err}"
        );
        let (code, err) = run(cmd, &["--tau-lag=-0.01"]);
        assert_eq!(code, Some(2), "{err}");
        assert!(
            err.contains("--tau-lag `-0.01`: expected a time constant"),
            "{err}"
        );
        let (code, err) = run(cmd, &["--tau-delay", "shoulder=soon"]);
        assert_eq!(code, Some(2), "{err}");
        assert!(
            err.contains(
                "--tau-delay `shoulder=soon`: expected a number of seconds, or COORD=SECONDS"
            ),
            "{err}"
        );
        let (code, err) = run(cmd, &["--tau-delay", "elbow=0.01"]);
        assert_eq!(code, Some(1), "{err}");
        assert!(err.contains("no `tau.elbow` column"), "{err}");
        let (code, err) = run(cmd, &["--tau-lag", "shoulder=1.0"]);
        assert_eq!(code, Some(1), "{err}");
        assert!(
            err.contains("--tau-lag shoulder=1 s: must be a positive"),
            "{err}"
        );
        let (code, err) = run(cmd, &["--angle-delay", "elbow"]);
        assert_eq!(code, Some(2), "{err}");
        assert!(
            err.contains("--angle-delay `elbow`: expected COORD=SECONDS"),
            "{err}"
        );
        let (code, err) = run(cmd, &["--angle-delay", "wrist=0.01"]);
        assert_eq!(code, Some(1), "{err}");
        assert!(err.contains("--angle-delay names `wrist`"), "{err}");
        // a delay for every channel and one channel's own, together
        let (code, err) = run(
            cmd,
            &[
                "--tau-delay",
                "0.002",
                "--tau-delay",
                "shoulder=0.01",
                "--angle-delay",
                "elbow=0.01",
            ],
        );
        assert!(matches!(code, Some(0 | 3)), "{code:?} {err}");
        assert!(!err.contains("error"), "{err}");
        let (code, err) = run(cmd, &["--tau-lag", "1.0"]);
        assert_eq!(code, Some(1), "{err}");
        assert!(
            err.contains("--tau-lag 1 s: must be a positive time constant shorter"),
            "{err}"
        );
        let (code, err) = run(cmd, &["--joint-compliance", "shoulder=-1e-8"]);
        assert_eq!(code, Some(2), "{err}");
        assert!(
            err.contains("--joint-compliance `shoulder=-1e-8`: expected COORD=COMPLIANCE"),
            "{err}"
        );
        let (code, err) = run(cmd, &["--joint-compliance", "wrist=1e-8"]);
        assert_eq!(code, Some(1), "{err}");
        assert!(err.contains("`wrist`, which is not a coordinate"), "{err}");
        let (code, err) = run(cmd, &["--joint-compliance", "elbow=1e-8"]);
        assert_eq!(code, Some(1), "{err}");
        assert!(
            err.contains("needs both `q.elbow` and `tau.elbow`"),
            "{err}"
        );
        let (code, err) = run(cmd, &["--angle-gain", "shoulder=0"]);
        assert_eq!(code, Some(2), "{err}");
        assert!(
            err.contains("--angle-gain `shoulder=0`: expected COORD=GAIN with a positive"),
            "{err}"
        );
        let (code, err) = run(cmd, &["--angle-gain", "wrist=1.02"]);
        assert_eq!(code, Some(1), "{err}");
        assert!(err.contains("--angle-gain names `wrist`"), "{err}");
        let (code, err) = run(cmd, &["--tau-drift", "shoulder"]);
        assert_eq!(code, Some(2), "{err}");
        assert!(
            err.contains("--tau-drift `shoulder`: expected COORD=RATE"),
            "{err}"
        );
        let (code, err) = run(cmd, &["--tau-drift", "elbow=3"]);
        assert_eq!(code, Some(1), "{err}");
        assert!(err.contains("the file has no `tau.elbow` column"), "{err}");
        let (code, err) = run(cmd, &["--from", "5", "--to", "1"]);
        assert_eq!(code, Some(1), "{err}");
        assert!(err.contains("--from 5 s is not before --to 1 s"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// Regression: `sylva validate` counted the stretches where a torque
/// channel is clipped (a saturated transducer) in its statistics, which
/// `sylva diagnose` already left out; the boom of this record (Pinocchio,
/// ninth blind round, case 5: the boom channel clipped at +330 kN·m, no
/// other effect on the boom) then looked far off a model that is right.
#[test]
fn clipped_torque_stretches_are_left_out_of_the_statistics() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/independent/feric5_boom_channel_clipped_stick_asymmetric_viscous.csv");
    let model = sylva::builtin("feric5").expect("feric5 is built in");
    let raw = sylva::data::load_csv(&path, model, &LoadOptions::default()).expect("loads");
    assert_eq!(raw.clipped.len(), 2, "{:?}", raw.clipped);
    let v = validate(model, &raw);
    let boom = coord(&v, "boom");
    let ratio = boom.ratio.expect("boom has a ratio");
    assert!(ratio < 1.5, "boom at {ratio}× its floor");
    // the clipped samples do hold a large residual: all samples together
    // are far above the statistics' RMS
    let all =
        (boom.residual.iter().map(|r| r * r).sum::<f64>() / boom.residual.len() as f64).sqrt();
    assert!(all > 3.0 * boom.rms.unwrap(), "{all} vs {:?}", boom.rms);
    assert!(
        v.notes
            .iter()
            .any(|n| n.starts_with("boom:") && n.contains("clipped or spiked")),
        "{:?}",
        v.notes
    );
}
