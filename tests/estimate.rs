//! `sylva estimate`: the paper's parameter experiments (section 4) on
//! synthetic data with known truth and seeded noise, the model edits, the
//! input errors and the command line.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use sylva::estimate::apply::{self, Axis, TyreSelection, TyreValue};
use sylva::estimate::drop_test::{self, AccelUnit};
use sylva::estimate::load_deflection::{self, Linearity};
use sylva::estimate::pendulum::{self, PendulumInput};
use sylva::estimate::stats::{cornish_fisher, normal_quantile, student_t_quantile};
use sylva::estimate::{G0, parse_columns};

/// SplitMix64 with Box–Muller normals: small, seeded, reproducible.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    }
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

// ---------------------------------------------------------------------------
// Student-t quantile

#[test]
fn t_quantile_matches_tables() {
    // Published two-sided tables (e.g. Abramowitz & Stegun Table 26.10).
    let table = [
        (0.975, 1.0, 12.706_205),
        (0.975, 2.0, 4.302_653),
        (0.975, 5.0, 2.570_582),
        (0.975, 10.0, 2.228_139),
        (0.975, 30.0, 2.042_272),
        (0.95, 10.0, 1.812_461),
        (0.995, 20.0, 2.845_340),
        (0.999, 3.0, 10.214_532),
    ];
    for (p, dof, want) in table {
        let got = student_t_quantile(p, dof);
        assert!(
            (got - want).abs() < 2e-6,
            "t_({p}, {dof}) = {got}, table {want}"
        );
        // symmetric
        assert!((student_t_quantile(1.0 - p, dof) + want).abs() < 2e-6);
    }
    assert!((normal_quantile(0.975) - 1.959_963_985).abs() < 1e-8);
    assert!((student_t_quantile(0.975, f64::INFINITY) - 1.959_963_985).abs() < 1e-8);
}

#[test]
fn t_quantile_matches_closed_forms() {
    for p in [0.6, 0.9, 0.975, 0.999] {
        // dof = 1 is the Cauchy distribution; dof = 2 has a closed form too.
        let cauchy = (PI * (p - 0.5)).tan();
        assert!((student_t_quantile(p, 1.0) - cauchy).abs() < 1e-8 * cauchy.max(1.0));
        let two = (2.0 * p - 1.0) / (2.0 * p * (1.0 - p)).sqrt();
        assert!((student_t_quantile(p, 2.0) - two).abs() < 1e-9 * two.max(1.0));
    }
    // Above 1e5 dof the Cornish-Fisher series takes over; it must agree with
    // the inverted CDF at the switch.
    let z = normal_quantile(0.975);
    let bisect = student_t_quantile(0.975, 99_999.0);
    assert!(
        (cornish_fisher(z, 99_999.0) - bisect).abs() < 1e-9,
        "{bisect}"
    );
    // and the series at modest dof is already close to the tables
    assert!((cornish_fisher(z, 30.0) - 2.042_272).abs() < 1e-4);
}

// ---------------------------------------------------------------------------
// Pendulum

/// Period of a physical pendulum of COM inertia `ic` (Eq. 20 + parallel axes).
fn period_of(ic: f64, m: f64, l: f64) -> f64 {
    2.0 * PI * ((ic + m * l * l) / (m * G0 * l)).sqrt()
}

#[test]
fn pendulum_exact_data_recovers_inertia() {
    // Boom of Table I: Izz = 929 kg m^2.
    let (m, l, ic) = (1100.0, 2.3, 929.0);
    let t = period_of(ic, m, l);
    let est = pendulum::estimate(&PendulumInput {
        periods: vec![t; 3],
        period_error: 0.001,
        mass: m,
        mass_error: 0.0,
        length: l,
        length_error: 0.0,
        g: G0,
    })
    .unwrap();
    assert!((est.i_com.value - ic).abs() < 1e-9 * ic);
    assert!((est.i_pivot.value - (ic + m * l * l)).abs() < 1e-9 * ic);
    // Only the period error contributes: u(Ic) = 2 I0 / T * u(T).
    let want = 2.0 * (ic + m * l * l) / t * 0.001;
    assert!((est.i_com.std_uncertainty - want).abs() < 1e-9 * want);
    assert!(est.i_com.dof.is_infinite());
    // 95 % with infinite dof: ±1.96 u
    assert!((est.i_com.half_width() - 1.959_964 * want).abs() < 1e-5 * want);
}

#[test]
fn pendulum_interval_coverage_and_monte_carlo_uncertainty() {
    let (m, l_true, ic) = (1100.0, 2.3, 929.0);
    let t_true = period_of(ic, m, l_true);
    let (sigma_t, sigma_l, n) = (0.004, 0.003, 6);
    let trials = 50;
    let mut covered = 0;
    let mut values = Vec::new();
    let mut reported_u = Vec::new();
    for seed in 0..trials {
        let mut rng = Rng(1000 + seed);
        let periods: Vec<f64> = (0..n).map(|_| t_true + sigma_t * rng.normal()).collect();
        let length = l_true + sigma_l * rng.normal();
        let est = pendulum::estimate(&PendulumInput {
            periods,
            period_error: 0.0,
            mass: m,
            mass_error: 0.0,
            length,
            length_error: sigma_l,
            g: G0,
        })
        .unwrap();
        if est.i_com.contains(ic) {
            covered += 1;
        }
        values.push(est.i_com.value);
        reported_u.push(est.i_com.std_uncertainty);
    }
    assert!(
        covered >= 40,
        "95 % interval covered the truth in only {covered} of {trials} trials"
    );
    // The propagated uncertainty must match the scatter of the estimates
    // (Monte Carlo over the same noise model).
    let mean_v = values.iter().sum::<f64>() / trials as f64;
    let sd =
        (values.iter().map(|v| (v - mean_v).powi(2)).sum::<f64>() / (trials - 1) as f64).sqrt();
    // expected u from the noise model: first-order terms
    let i0 = ic + m * l_true * l_true;
    let c_t = 2.0 * i0 / t_true;
    let c_l = i0 / l_true - 2.0 * m * l_true;
    let u_model = ((c_t * sigma_t / (n as f64).sqrt()).powi(2) + (c_l * sigma_l).powi(2)).sqrt();
    let mean_u = reported_u.iter().sum::<f64>() / trials as f64;
    assert!(
        (mean_u / u_model - 1.0).abs() < 0.25,
        "reported u {mean_u} vs model {u_model}"
    );
    assert!(
        (sd / u_model - 1.0).abs() < 0.35,
        "scatter {sd} vs model {u_model}"
    );
}

#[test]
fn pendulum_warns_when_com_inertia_is_not_significant() {
    // A compact body hung far from its COM: Ic is a small difference of large
    // numbers, and timing errors swamp it.
    let (m, l, ic) = (100.0, 1.0, 2.0);
    let t = period_of(ic, m, l);
    let est = pendulum::estimate(&PendulumInput {
        periods: vec![t - 0.01, t + 0.01, t],
        period_error: 0.01,
        mass: m,
        mass_error: 0.0,
        length: l,
        length_error: 0.0,
        g: G0,
    })
    .unwrap();
    assert!(est.i_com.low <= 0.0);
    assert!(
        est.warnings
            .iter()
            .any(|w| w.contains("≤ 0") && w.contains("amplified")),
        "{:?}",
        est.warnings
    );
    assert!(est.period_amplification > 50.0);
}

#[test]
fn pendulum_rejects_bad_inputs() {
    let ok = PendulumInput {
        periods: vec![3.27, 3.28, 3.29],
        period_error: 0.0,
        mass: 1100.0,
        mass_error: 0.0,
        length: 2.3,
        length_error: 0.01,
        g: G0,
    };
    assert!(pendulum::estimate(&ok).is_ok());
    let e = pendulum::estimate(&PendulumInput {
        mass: 0.0,
        ..ok.clone()
    })
    .unwrap_err();
    assert!(e.message.contains("mass must be positive"), "{e}");
    let e = pendulum::estimate(&PendulumInput {
        length: -2.3,
        ..ok.clone()
    })
    .unwrap_err();
    assert!(e.message.contains("length must be positive"), "{e}");
    let e = pendulum::estimate(&PendulumInput {
        periods: vec![2.3, -1.0],
        ..ok.clone()
    })
    .unwrap_err();
    assert!(e.message.contains("#2"), "{e}");
    let e = pendulum::estimate(&PendulumInput {
        periods: vec![2.3],
        ..ok.clone()
    })
    .unwrap_err();
    assert!(e.help.contains("--period-error"), "{e}");
    let e = pendulum::estimate(&PendulumInput {
        length_error: -0.1,
        ..ok.clone()
    })
    .unwrap_err();
    assert!(e.message.contains("length error"), "{e}");
    // Faster than a point mass at l = 2.3 m (T = 2π√(l/g) = 3.04 s): impossible.
    let e = pendulum::estimate(&PendulumInput {
        periods: vec![2.31, 2.29, 2.33],
        ..ok
    })
    .unwrap_err();
    assert!(
        e.message.contains("point mass") && e.message.contains("3.04"),
        "{e}"
    );
}

// ---------------------------------------------------------------------------
// Load-deflection

/// Paper: k = 49.23 kg/mm.
const K_PAPER: f64 = 49.23;

/// Tyre curve 0…45 mm of k = 49.23 kg/mm, stiffening as `tail (d − 30 mm)²`
/// (N/m²) beyond 30 mm, with 150 N of noise.
fn load_curve(seed: u64, tail: f64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Rng(seed);
    let k_n_per_m = K_PAPER * G0 * 1000.0;
    let mut x = Vec::new();
    let mut y = Vec::new();
    for i in 0..=30 {
        let d = i as f64 * 1.5e-3; // 0 … 45 mm
        let mut load = 300.0 + k_n_per_m * d; // preload offset 300 N
        if d > 0.030 {
            load += tail * (d - 0.030).powi(2);
        }
        x.push(d);
        y.push(load + 150.0 * rng.normal()); // ~15 kg scale noise
    }
    (x, y)
}

#[test]
fn load_deflection_recovers_stiffness_with_coverage() {
    let k_true = K_PAPER * G0 * 1000.0;
    let mut covered = 0;
    let mut linear = 0;
    for seed in 0..50 {
        let (x, y) = load_curve(seed, 0.0);
        let est = load_deflection::estimate(&x, &y).unwrap();
        if est.stiffness.contains(k_true) {
            covered += 1;
        }
        if est.linearity == Linearity::Linear {
            linear += 1;
        }
        assert!((est.stiffness_kg_per_mm().value - K_PAPER).abs() < 0.05 * K_PAPER);
    }
    assert!(
        covered >= 40,
        "CI covered the true k in {covered} of 50 data sets"
    );
    assert!(
        linear >= 45,
        "linear data judged linear in only {linear} of 50 data sets"
    );
}

#[test]
fn load_deflection_exact_line_and_units() {
    // Exact data in kg and mm: slope 49.23 kg/mm, interval of zero width.
    let d_mm: Vec<f64> = (0..10).map(|i| i as f64 * 4.0).collect();
    let load_kg: Vec<f64> = d_mm.iter().map(|d| 20.0 + K_PAPER * d).collect();
    let x: Vec<f64> = d_mm.iter().map(|d| d * 1e-3).collect();
    let y: Vec<f64> = load_kg.iter().map(|l| l * G0).collect();
    let est = load_deflection::estimate(&x, &y).unwrap();
    assert!((est.stiffness_kg_per_mm().value - K_PAPER).abs() < 1e-9);
    assert!((est.stiffness.value - K_PAPER * 9806.65).abs() < 1e-6);
    assert_eq!(est.linearity, Linearity::Linear);
    assert!(est.stiffness.std_uncertainty < 1e-6);
}

#[test]
fn load_deflection_flags_nonlinear_tail() {
    let k_true = K_PAPER * G0 * 1000.0;
    for seed in [1, 2, 3] {
        let (x, y) = load_curve(seed, 4e8);
        let est = load_deflection::estimate(&x, &y).unwrap();
        assert_eq!(est.linearity, Linearity::LinearRangeOnly, "seed {seed}");
        assert!(
            est.warnings.iter().any(|w| w.contains("not linear")),
            "{:?}",
            est.warnings
        );
        // the range stops around the start of the tail (30 mm)
        let hi = est.range.deflection.1;
        assert!(hi > 0.025 && hi < 0.036, "linear range ends at {hi} m");
        assert!(est.stiffness.contains(k_true), "{:?}", est.stiffness);
        // the naive fit over everything is biased by the tail
        assert!(!est.full_stiffness.contains(k_true));
    }
}

#[test]
fn load_deflection_gentle_tail_is_cut_off() {
    // 1e7 N/m² reaches 2.25 kN (~15 noise sd) at 45 mm: a gentle kink.
    let k_true = K_PAPER * G0 * 1000.0;
    let (mut flagged, mut covered, mut naive_covered) = (0, 0, 0);
    for seed in 100..130 {
        let (x, y) = load_curve(seed, 1e7);
        let est = load_deflection::estimate(&x, &y).unwrap();
        // The onset of a gentle kink is hidden in the noise for a few points,
        // so some bias remains, but far less than the fit over everything.
        assert!(
            (est.stiffness.value / k_true - 1.0).abs() < 0.025,
            "seed {seed}: {:?}",
            est.stiffness
        );
        assert!(
            (est.full_stiffness.value / k_true - 1.0) > 0.04,
            "seed {seed}: {:?}",
            est.full_stiffness
        );
        if est.linearity != Linearity::Linear {
            flagged += 1;
        }
        if est.stiffness.contains(k_true) {
            covered += 1;
        }
        if est.full_stiffness.contains(k_true) {
            naive_covered += 1;
        }
    }
    assert!(flagged >= 27, "gentle tail flagged in {flagged} of 30");
    assert!(covered >= 20, "k inside the CI in {covered} of 30");
    assert!(
        naive_covered <= 5,
        "the fit over everything should be biased ({naive_covered} of 30 covered)"
    );
}

#[test]
fn load_deflection_rejects_bad_data() {
    let e = load_deflection::estimate(&[0.001, 0.002], &[10.0, 20.0]).unwrap_err();
    assert!(e.message.contains("at least 3"), "{e}");
    let e = load_deflection::estimate(&[0.001; 4], &[10.0, 20.0, 30.0, 40.0]).unwrap_err();
    assert!(e.message.contains("deflections are equal"), "{e}");
    let e = load_deflection::estimate(&[0.001, 0.002, 0.003], &[30.0, 20.0, 10.0]).unwrap_err();
    assert!(e.help.contains("swapped"), "{e}");
}

// ---------------------------------------------------------------------------
// Drop test

struct Oscillator {
    amplitude: f64,
    zeta: f64,
    wn: f64,
}

impl Oscillator {
    /// x(t) = A e^{−ζωt} cos(ω_d t) and its analytic second derivative.
    fn accel(&self, t: f64) -> f64 {
        let s = self.zeta * self.wn;
        let wd = self.wn * (1.0 - self.zeta * self.zeta).sqrt();
        self.amplitude
            * (-s * t).exp()
            * ((s * s - wd * wd) * (wd * t).cos() + 2.0 * s * wd * (wd * t).sin())
    }
}

fn drop_record(
    seed: u64,
    noise_frac: f64,
    bias: f64,
    duration: f64,
) -> (Vec<f64>, Vec<f64>, Oscillator) {
    let osc = Oscillator {
        amplitude: 0.01,
        zeta: 0.035,
        wn: 2.0 * PI * 3.5,
    };
    let peak = osc.amplitude * osc.wn * osc.wn;
    let mut rng = Rng(seed);
    let fs = 1000.0;
    let n = (duration * fs) as usize;
    let t: Vec<f64> = (0..n).map(|i| i as f64 / fs).collect();
    let a: Vec<f64> = t
        .iter()
        .map(|&ti| osc.accel(ti) + bias + noise_frac * peak * rng.normal())
        .collect();
    (t, a, osc)
}

#[test]
fn drop_test_recovers_damping_ratio_and_coefficient() {
    let mass = 1000.0;
    for seed in [11, 12, 13, 14] {
        let (t, a, osc) = drop_record(seed, 0.01, 0.05, 5.0);
        let est = drop_test::estimate(&t, &a, mass).unwrap();
        let z = est.zeta.value;
        assert!(
            est.displacement.pair_zetas.len() >= 10,
            "{}",
            est.displacement.pair_zetas.len()
        );
        assert!(
            (z - osc.zeta).abs() <= est.zeta_spread,
            "seed {seed}: zeta {z} ± {}",
            est.zeta_spread
        );
        assert!(
            (z - osc.zeta).abs() < 0.1 * osc.zeta,
            "seed {seed}: zeta {z}"
        );
        // natural frequency, stiffness and b = 2 zeta sqrt(k m)
        assert!((est.natural_frequency.value / osc.wn - 1.0).abs() < 2e-3);
        let k_true = mass * osc.wn * osc.wn;
        assert!((est.stiffness.value / k_true - 1.0).abs() < 5e-3);
        let b_true = 2.0 * osc.zeta * (k_true * mass).sqrt();
        assert!(
            (est.damping.value / b_true - 1.0).abs() < 0.1,
            "b {} vs {b_true}",
            est.damping.value
        );
        assert!(
            est.damping.contains(b_true),
            "b {:?} vs {b_true}",
            est.damping
        );
        // acceleration cross-check agrees
        let acc = est.acceleration.as_ref().expect("acceleration cross-check");
        assert!(
            (acc.zeta.value - osc.zeta).abs() <= acc.zeta_spread.max(0.003),
            "accel zeta {:?}",
            acc.zeta
        );
    }
}

#[test]
fn drop_test_exact_signal_is_accurate() {
    let (t, a, osc) = drop_record(0, 0.0, 0.0, 5.0);
    let est = drop_test::estimate(&t, &a, 500.0).unwrap();
    assert!((est.zeta.value - osc.zeta).abs() < 2e-4, "{:?}", est.zeta);
    assert!(est.zeta_spread < 1e-3);
    let acc = est.acceleration.unwrap();
    assert!((acc.zeta.value - osc.zeta).abs() < 2e-4, "{:?}", acc.zeta);
}

#[test]
fn drop_test_in_g_from_csv() {
    let (t, a, osc) = drop_record(5, 0.005, 0.02, 5.0);
    let mut text = String::from("t,accel\n");
    for (ti, ai) in t.iter().zip(&a) {
        text.push_str(&format!("{ti},{}\n", ai / G0));
    }
    let cols = parse_columns(&text, "drop.csv", &["t", "accel"]).unwrap();
    let est = drop_test::estimate_columns(&cols, AccelUnit::G, 800.0).unwrap();
    assert!((est.zeta.value - osc.zeta).abs() <= est.zeta_spread);
}

#[test]
fn drop_test_rejects_bad_records() {
    let (t, a, _) = drop_record(3, 0.01, 0.0, 5.0);
    // repeated time, named by line
    let mut text = String::from("t,accel\n");
    for (i, (ti, ai)) in t.iter().zip(&a).enumerate().take(100) {
        let ti = if i == 50 { t[49] } else { *ti };
        text.push_str(&format!("{ti},{ai}\n"));
    }
    let cols = parse_columns(&text, "drop.csv", &["t", "accel"]).unwrap();
    let e = drop_test::estimate_columns(&cols, AccelUnit::MetrePerSecond2, 1000.0).unwrap_err();
    assert!(
        e.message.contains("line 52 (data row 51)") && e.message.contains("repeats"),
        "{e}"
    );
    // going back in time
    let mut t2 = t.clone();
    t2.swap(10, 11);
    let e = drop_test::estimate(&t2, &a, 1000.0).unwrap_err();
    assert!(e.message.contains("goes back"), "{e}");
    // one period only: fewer than 3 peaks
    let (t3, a3, _) = drop_record(3, 0.0, 0.0, 0.5);
    let e = drop_test::estimate(&t3, &a3, 1000.0).unwrap_err();
    assert!(e.message.contains("peak"), "{e}");
    // mass
    let e = drop_test::estimate(&t, &a, -5.0).unwrap_err();
    assert!(e.message.contains("mass must be positive"), "{e}");
}

// ---------------------------------------------------------------------------
// CSV input errors

#[test]
fn csv_errors_name_row_and_column() {
    let e = parse_columns(
        "load,deflection\n10,1\n20,abc\n",
        "ld.csv",
        &["load", "deflection"],
    )
    .unwrap_err();
    assert!(e.message.contains("ld.csv"), "{e}");
    assert!(e.message.contains("line 3 (data row 2)"), "{e}");
    assert!(
        e.message.contains("column `deflection`") && e.message.contains("`abc`"),
        "{e}"
    );

    let e = parse_columns("load,defl\n10,1\n", "ld.csv", &["load", "deflection"]).unwrap_err();
    assert!(
        e.message.contains("no column `deflection`") && e.message.contains("`load`, `defl`"),
        "{e}"
    );

    let e = parse_columns("", "ld.csv", &["load", "deflection"]).unwrap_err();
    assert!(e.message.contains("empty"), "{e}");
    let e = parse_columns("# just a comment\n\n", "ld.csv", &["load", "deflection"]).unwrap_err();
    assert!(e.message.contains("empty"), "{e}");
    let e = parse_columns("load,deflection\n", "ld.csv", &["load", "deflection"]).unwrap_err();
    assert!(e.message.contains("no data rows"), "{e}");
    let e = parse_columns("load,deflection\n10\n", "ld.csv", &["load", "deflection"]).unwrap_err();
    assert!(
        e.message.contains("line 2") && e.message.contains("missing"),
        "{e}"
    );
    let e = parse_columns(
        "load,deflection\n10,inf\n",
        "ld.csv",
        &["load", "deflection"],
    )
    .unwrap_err();
    assert!(e.message.contains("finite"), "{e}");

    // comments, blank lines, case, spaces, extra columns and ';' are fine
    let c = parse_columns(
        "# test 3\n Load ; Deflection ; note\n10;1;a\n\n20;2;b\n",
        "x",
        &["load", "deflection"],
    )
    .unwrap();
    assert_eq!(c.values, vec![vec![10.0, 20.0], vec![1.0, 2.0]]);
    assert_eq!(c.lines, vec![3, 5]);
}

// ---------------------------------------------------------------------------
// Applying to a model

fn temp_model() -> (tempfile::TempDir, PathBuf, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("feric.toml");
    let text = std::fs::read_to_string(repo().join("model/feric.toml")).unwrap();
    std::fs::write(&path, &text).unwrap();
    (dir, path, text)
}

fn joint<'a>(m: &'a sylva_codegen::Machine, name: &str) -> &'a sylva_codegen::Joint {
    m.joints.iter().find(|j| j.name == name).unwrap()
}

#[test]
fn apply_link_inertia_keeps_comments_and_backs_up() {
    let (_dir, path, original) = temp_model();
    let (text, change) = apply::edit_link_inertia(
        &original,
        "feric.toml",
        "boom",
        Axis::Z,
        935.5,
        "= 935.5 kg m^2",
    )
    .unwrap();
    assert_eq!(change.old.as_deref(), Some("929.0"));
    let backup = apply::write_model(&path, &text).unwrap();
    assert_eq!(backup, path.with_file_name("feric.toml.bak"));
    assert_eq!(std::fs::read_to_string(&backup).unwrap(), original);

    let new = std::fs::read_to_string(&path).unwrap();
    for kept in [
        "# [assumed] Boom 5.2 m between pins (see `a` of the stick); the centre of mass",
        "# [paper] Table I.",
        "limits_deg = [-75.0, 25.0]   # [assumed] cylinder stroke",
        "inertia = { ixx = 17.0, iyy = 926.0, izz = 935.5, ixy = 0.36, iyz = -0.09, izx = -0.70 }",
    ] {
        assert!(new.contains(kept), "lost `{kept}`");
    }
    assert!(new.contains("# [estimated] sylva estimate pendulum: izz = 935.5 kg m^2\ninertia = {"));
    // only the boom line changed (plus the comment line)
    assert_eq!(new.lines().count(), original.lines().count() + 1);

    let m = sylva_codegen::parse_machine(&new, "feric.toml").unwrap();
    assert_eq!(joint(&m, "boom").body.inertia[2][2], 935.5);
    assert_eq!(joint(&m, "stick").body.inertia[2][2], 826.0);

    // Applying again: a second backup, and the comment is replaced, not repeated.
    let (text2, _) =
        apply::edit_link_inertia(&new, "feric.toml", "boom", Axis::Z, 931.0, "= 931.0").unwrap();
    let backup2 = apply::write_model(&path, &text2).unwrap();
    assert_eq!(backup2, path.with_file_name("feric.toml.bak.1"));
    let new2 = std::fs::read_to_string(&path).unwrap();
    assert_eq!(new2.matches("sylva estimate pendulum: izz").count(), 1);
    assert_eq!(new2.lines().count(), original.lines().count() + 1);
}

#[test]
fn apply_refuses_unphysical_inertia_and_leaves_file_untouched() {
    let (dir, path, original) = temp_model();
    // Boom: ixx = 17, iyy = 926 → izz may not exceed 943 (triangle inequality).
    let (text, _) =
        apply::edit_link_inertia(&original, "feric.toml", "boom", Axis::Z, 5000.0, "").unwrap();
    let e = apply::write_model(&path, &text).unwrap_err();
    assert!(e.message.contains("left untouched"), "{e}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), original);
    let entries: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        entries.len(),
        1,
        "no backup or temp file may remain: {entries:?}"
    );
}

#[test]
fn apply_errors_name_link_and_tyre() {
    let (_dir, _path, original) = temp_model();
    let e =
        apply::edit_link_inertia(&original, "feric.toml", "bom", Axis::Z, 900.0, "").unwrap_err();
    assert!(
        e.message.contains("no link named `bom`") && e.message.contains("boom"),
        "{e}"
    );
    let sel = TyreSelection::Named(vec!["front".into()]);
    let e = apply::edit_tyres(
        &original,
        "feric.toml",
        &sel,
        TyreValue::Damping {
            ratio: 0.04,
            coefficient: 1.0,
        },
        "",
    )
    .unwrap_err();
    assert!(
        e.message.contains("no tyre `front`") && e.message.contains("front_left"),
        "{e}"
    );
}

#[test]
fn apply_tyre_stiffness_and_damping() {
    let (_dir, path, original) = temp_model();
    let before = sylva_codegen::parse_machine(&original, "feric.toml").unwrap();
    let k = 50.1;
    let (text, changes) = apply::edit_tyres(
        &original,
        "feric.toml",
        &TyreSelection::All,
        TyreValue::Stiffness {
            n_per_m: k * 9806.65,
            kg_per_mm: k,
        },
        "= 50.1 kg/mm",
    )
    .unwrap();
    assert_eq!(changes.len(), 4);
    let (text, changes) = apply::edit_tyres(
        &text,
        "feric.toml",
        &TyreSelection::Named(vec!["front_left".into(), "rear_right".into()]),
        TyreValue::Damping {
            ratio: 0.042,
            coefficient: 1.0,
        },
        "= 0.042",
    )
    .unwrap();
    assert_eq!(changes.len(), 2);
    apply::write_model(&path, &text).unwrap();
    let new = std::fs::read_to_string(&path).unwrap();
    assert!(new.contains(
        "# [paper] four tyres, k = 49.23 kg/mm (load-deflection test), zeta = 0.035 (drop test)."
    ));
    let lines = |l: &str| new.lines().filter(|x| *x == l).count();
    assert_eq!(lines("stiffness_kg_per_mm = 50.1"), 4);
    assert_eq!(lines("damping_ratio = 0.042"), 2);
    assert_eq!(lines("damping_ratio = 0.035"), 2);
    assert_eq!(
        new.matches("# [estimated] sylva estimate drop-test: damping_ratio = 0.042")
            .count(),
        2
    );

    // Independent check through the parser: the bounce spring is the sum of
    // the four tyre springs; tyre damping b = 2 zeta sqrt(k m) scales with
    // zeta sqrt(k).
    let after = sylva_codegen::parse_machine(&new, "feric.toml").unwrap();
    let (k_old, b_old) = match joint(&before, "bounce").role {
        sylva_codegen::Role::SpringDamper {
            stiffness, damping, ..
        } => (stiffness, damping),
        _ => panic!("bounce is a spring"),
    };
    let (k_new, b_new) = match joint(&after, "bounce").role {
        sylva_codegen::Role::SpringDamper {
            stiffness, damping, ..
        } => (stiffness, damping),
        _ => panic!("bounce is a spring"),
    };
    assert!((k_old - 4.0 * 49.23 * 9806.65).abs() < 1e-6 * k_old);
    assert!((k_new - 4.0 * k * 9806.65).abs() < 1e-6 * k_new);
    let root = (k / 49.23_f64).sqrt();
    let want = b_old / 4.0 * root * (2.0 * 0.042 / 0.035 + 2.0);
    assert!((b_new - want).abs() < 1e-6 * want, "{b_new} vs {want}");
}

// ---------------------------------------------------------------------------
// Command line

fn sylva(args: &[&str], dir: &Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_sylva"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

fn write_load_csv(dir: &Path) -> PathBuf {
    let (x, y) = load_curve(7, 0.0);
    let mut text = String::from("deflection,load\n");
    for (d, l) in x.iter().zip(&y) {
        text.push_str(&format!("{},{}\n", d * 1e3, l / G0));
    }
    let p = dir.join("ld.csv");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn cli_load_deflection_prints_and_applies() {
    let (dir, path, original) = temp_model();
    write_load_csv(dir.path());
    let out = sylva(&["estimate", "load-deflection", "ld.csv"], dir.path());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("kg/mm") && stdout.contains("N/m"),
        "{stdout}"
    );
    assert!(stdout.contains("stiffness_kg_per_mm = "), "{stdout}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), original);

    let out = sylva(
        &[
            "estimate",
            "load-deflection",
            "ld.csv",
            "--model",
            "feric.toml",
            "--tyre",
            "front_left",
            "--apply",
        ],
        dir.path(),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.path().join("feric.toml.bak").exists());
    let new = std::fs::read_to_string(&path).unwrap();
    assert_eq!(new.matches("stiffness_kg_per_mm = 49.23\n").count(), 3);
    assert!(sylva_codegen::parse_machine(&new, "feric.toml").is_ok());
}

#[test]
fn cli_bad_input_exits_1_and_writes_nothing() {
    let (dir, path, original) = temp_model();
    std::fs::write(
        dir.path().join("bad.csv"),
        "load,deflection\n10,1\n20,x2\n30,3\n",
    )
    .unwrap();
    let out = sylva(
        &[
            "estimate",
            "load-deflection",
            "bad.csv",
            "--model",
            "feric.toml",
            "--all-tyres",
            "--apply",
        ],
        dir.path(),
    );
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("line 3 (data row 2)") && stderr.contains("column `deflection`"),
        "{stderr}"
    );
    assert_eq!(std::fs::read_to_string(&path).unwrap(), original);
    assert!(!dir.path().join("feric.toml.bak").exists());

    let out = sylva(
        &[
            "estimate", "pendulum", "--period", "2.3,2.31", "--mass", "0", "--length", "2.3",
        ],
        dir.path(),
    );
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("mass must be positive"));

    std::fs::write(dir.path().join("empty.csv"), "").unwrap();
    let out = sylva(
        &["estimate", "drop-test", "empty.csv", "--mass", "1000"],
        dir.path(),
    );
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("empty"));
}

#[test]
fn cli_pendulum_apply() {
    let (dir, path, _original) = temp_model();
    let (m, l, ic) = (1100.0, 2.3, 929.0);
    let t = period_of(ic, m, l);
    let periods = format!("{:.4},{:.4},{:.4}", t - 0.002, t, t + 0.002);
    let out = sylva(
        &[
            "estimate",
            "pendulum",
            "--period",
            &periods,
            "--mass",
            "1100",
            "--length",
            "2.3",
            "--link",
            "boom",
            "--model",
            "feric.toml",
            "--apply",
        ],
        dir.path(),
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("izz"), "{stdout}");
    let new = std::fs::read_to_string(&path).unwrap();
    let machine = sylva_codegen::parse_machine(&new, "feric.toml").unwrap();
    let izz = joint(&machine, "boom").body.inertia[2][2];
    assert!((izz - ic).abs() < 5.0, "izz written as {izz}");
    assert!(new.contains("# [estimated] sylva estimate pendulum: izz"));
}

// ---------------------------------------------------------------------------
// The fixtures used in docs/estimate.md (synthetic, truth in their header)

#[test]
fn fixtures_recover_their_truth() {
    let dir = repo().join("tests/data/estimate");
    // k = 49.23 kg/mm up to 40 mm, stiffening beyond
    let c =
        sylva::estimate::read_columns(&dir.join("load_deflection.csv"), &["load", "deflection"])
            .unwrap();
    let load: Vec<f64> = c.values[0].iter().map(|v| v * G0).collect();
    let defl: Vec<f64> = c.values[1].iter().map(|v| v * 1e-3).collect();
    let est = load_deflection::estimate(&defl, &load).unwrap();
    assert_eq!(est.linearity, Linearity::LinearRangeOnly);
    assert!(
        est.range.deflection.1 <= 0.0445 && est.range.deflection.1 >= 0.036,
        "{:?}",
        est.range
    );
    assert!(
        est.stiffness_kg_per_mm().contains(K_PAPER),
        "{:?}",
        est.stiffness_kg_per_mm()
    );

    // zeta = 0.035, f_n = 3.5 Hz, 1000 kg, in g with the 1 g offset
    let c = sylva::estimate::read_columns(&dir.join("drop_test.csv"), &["t", "accel"]).unwrap();
    let est = drop_test::estimate_columns(&c, AccelUnit::G, 1000.0).unwrap();
    assert!(
        (est.zeta.value - 0.035).abs() <= est.zeta_spread,
        "{:?}",
        est.zeta
    );
    let wn = 2.0 * PI * 3.5;
    assert!((est.stiffness.value / (1000.0 * wn * wn) - 1.0).abs() < 0.005);

    // boom: Ic = 929 kg m^2, m = 1100 kg, l = 2.3 m
    let c = sylva::estimate::read_columns(&dir.join("periods.csv"), &["period"]).unwrap();
    let est = pendulum::estimate(&PendulumInput {
        periods: c.values[0].clone(),
        period_error: 0.0,
        mass: 1100.0,
        mass_error: 0.0,
        length: 2.3,
        length_error: 0.0,
        g: G0,
    })
    .unwrap();
    assert!(est.i_com.contains(929.0), "{:?}", est.i_com);
}

#[test]
fn cli_doc_examples_run() {
    let (dir, _path, _) = temp_model();
    let data = repo().join("tests/data/estimate");
    for f in ["load_deflection.csv", "drop_test.csv", "periods.csv"] {
        std::fs::copy(data.join(f), dir.path().join(f)).unwrap();
    }
    let runs: [&[&str]; 3] = [
        &[
            "estimate",
            "pendulum",
            "--period-csv",
            "periods.csv",
            "--mass",
            "1100",
            "--length",
            "2.3",
        ],
        &[
            "estimate",
            "load-deflection",
            "load_deflection.csv",
            "--model",
            "feric.toml",
            "--all-tyres",
        ],
        &[
            "estimate",
            "drop-test",
            "drop_test.csv",
            "--mass",
            "1000",
            "--accel-unit",
            "g",
        ],
    ];
    for args in runs {
        let out = sylva(args, dir.path());
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    // the preview did not write
    assert!(!dir.path().join("feric.toml.bak").exists());
}
