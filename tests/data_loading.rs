//! Measured-data loading: Savitzky–Golay derivatives against analytic ones,
//! noise estimates against the noise that was added, and every data problem
//! of docs/data-format.md handled or reported.

use sylva::InterpretedModel;
use sylva::data::noise::difference_noise;
use sylva::data::sg::{sg_filter, sg_weights};
use sylva::data::{AngleUnits, Dataset, DerivativeSource, LoadOptions, load_csv, load_csv_reader};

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

fn planar2() -> InterpretedModel {
    InterpretedModel::from_file(
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests/models/planar2.toml"),
        None,
    )
    .unwrap()
}

/// Smooth analytic trajectory of both planar2 joints: (q, q̇, q̈).
fn traj(t: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
    let w = |f: f64| 2.0 * std::f64::consts::PI * f;
    let terms = [
        [(0.6, w(0.4), 0.0), (0.3, w(0.9), 0.5)],
        [(0.8, w(0.5), 1.0), (0.2, w(1.3), 0.0)],
    ];
    let mut q = [0.0; 2];
    let mut qd = [0.0; 2];
    let mut qdd = [0.0; 2];
    for j in 0..2 {
        for &(a, om, ph) in &terms[j] {
            q[j] += a * (om * t + ph).sin();
            qd[j] += a * om * (om * t + ph).cos();
            qdd[j] -= a * om * om * (om * t + ph).sin();
        }
    }
    (q, qd, qdd)
}

/// Rows of `t, q.shoulder, q.elbow, tau.shoulder, tau.elbow` as strings.
fn rows(n: usize, dt: f64, sigma_q: f64, seed: u64) -> Vec<Vec<String>> {
    let mut rng = Rng(seed);
    (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            let (q, qd, qdd) = traj(t);
            let tau = sylva_tau(&q, &qd, &qdd);
            vec![
                format!("{t:.6}"),
                format!("{:.9}", q[0] + sigma_q * rng.gauss()),
                format!("{:.9}", q[1] + sigma_q * rng.gauss()),
                format!("{:.9}", tau[0]),
                format!("{:.9}", tau[1]),
            ]
        })
        .collect()
}

fn sylva_tau(q: &[f64; 2], qd: &[f64; 2], qdd: &[f64; 2]) -> [f64; 2] {
    use sylva::Model;
    let mut tau = [0.0; 2];
    planar2().inverse_dynamics(q, qd, qdd, &mut tau).unwrap();
    tau
}

const HEADER: &str = "t,q.shoulder,q.elbow,tau.shoulder,tau.elbow";

fn to_csv(header: &str, rows: &[Vec<String>]) -> String {
    let mut s = String::from(header);
    s.push('\n');
    for r in rows {
        s.push_str(&r.join(","));
        s.push('\n');
    }
    s
}

fn load(text: &str) -> Result<Dataset, sylva::data::DataError> {
    load_csv_reader(
        text.as_bytes(),
        "test.csv",
        &planar2(),
        &LoadOptions::default(),
    )
}

fn notes(d: &Dataset) -> String {
    d.notes.join("\n")
}

// --- Savitzky–Golay --------------------------------------------------------

#[test]
fn quadratic_second_derivative_weights_match_the_closed_form() {
    // For a quadratic (or cubic) fit the centred second-derivative weights are
    // c_j = K (3 j² − m(m+1)), K fixed by Σ c_j j² = 2 (exact for q = t²).
    for m in 2..=25usize {
        let w = sg_weights(2 * m + 1, 2, 2, m);
        let raw: Vec<f64> = (-(m as i64)..=m as i64)
            .map(|j| (3 * j * j) as f64 - (m * (m + 1)) as f64)
            .collect();
        let s: f64 = raw
            .iter()
            .enumerate()
            .map(|(i, r)| r * ((i as f64) - m as f64).powi(2))
            .sum();
        let k = 2.0 / s;
        for (a, r) in w.iter().zip(&raw) {
            assert!(
                (a - k * r).abs() < 1e-12 * (k * r).abs().max(1e-6),
                "m = {m}: {a} vs {}",
                k * r
            );
        }
    }
}

#[test]
fn sg_reproduces_a_cubic_exactly_including_the_ends() {
    let h = 0.01;
    let p = |t: f64| 0.3 - 1.2 * t + 0.7 * t * t - 2.1 * t * t * t;
    let d1 = |t: f64| -1.2 + 1.4 * t - 6.3 * t * t;
    let d2 = |t: f64| 1.4 - 12.6 * t;
    let y: Vec<f64> = (0..200).map(|k| p(k as f64 * h)).collect();
    for order in [3, 4] {
        let v = sg_filter(&y, h, 15, order, 1);
        let a = sg_filter(&y, h, 15, order, 2);
        for k in 0..200 {
            let t = k as f64 * h;
            assert!(
                (v[k] - d1(t)).abs() < 1e-7,
                "order {order} k {k}: {} vs {}",
                v[k],
                d1(t)
            );
            assert!(
                (a[k] - d2(t)).abs() < 1e-5,
                "order {order} k {k}: {} vs {}",
                a[k],
                d2(t)
            );
        }
    }
}

#[test]
fn sg_derivatives_of_a_sine_are_accurate() {
    let h = 0.005;
    let om = 2.0 * std::f64::consts::PI * 0.8;
    let y: Vec<f64> = (0..1000).map(|k| (om * k as f64 * h).sin()).collect();
    let a = sg_filter(&y, h, 31, 4, 2);
    let v = sg_filter(&y, h, 31, 4, 1);
    // Interior: leading bias of an order-4 fit is O((m h ω)⁴) ≈ 1e-4 relative here.
    for k in 15..985 {
        let t = k as f64 * h;
        assert!(
            (a[k] + om * om * (om * t).sin()).abs() < 1e-3 * om * om,
            "k {k}"
        );
        assert!((v[k] - om * (om * t).cos()).abs() < 1e-4 * om, "k {k}");
    }
    // Ends (off-centre fits) are less accurate but still close, not padded.
    for k in (0..15).chain(985..1000) {
        let t = k as f64 * h;
        assert!(
            (a[k] + om * om * (om * t).sin()).abs() < 2e-2 * om * om,
            "edge k {k}: {}",
            a[k]
        );
    }
}

#[test]
fn noise_estimate_recovers_the_added_noise() {
    let mut rng = Rng(7);
    for sigma in [1e-5, 1e-4, 1e-3] {
        let y: Vec<f64> = (0..4000)
            .map(|k| {
                let t = k as f64 * 0.002;
                0.5 * (2.0 * t).sin() + 0.2 * (5.0 * t).cos() + sigma * rng.gauss()
            })
            .collect();
        let est = difference_noise(&y);
        assert!(
            (est / sigma - 1.0).abs() < 0.1,
            "σ {sigma}: estimated {est}"
        );
    }
}

#[test]
fn loaded_derivatives_match_the_analytic_ones_within_the_reported_error() {
    let dt = 0.005;
    let n = 2000;
    let sigma = 2e-4;
    let d = load(&to_csv(HEADER, &rows(n, dt, sigma, 11))).unwrap();
    assert!((d.dt - dt).abs() < 1e-12);
    for (j, ch) in d.channels.iter().enumerate() {
        assert!(ch.measured);
        assert!(
            (ch.q_noise / sigma - 1.0).abs() < 0.15,
            "{}: σ_q {}",
            ch.name,
            ch.q_noise
        );
        let DerivativeSource::SavitzkyGolay { window, order } = ch.qdd_source else {
            panic!()
        };
        assert!(window % 2 == 1 && (2..=4).contains(&order));
        let (mut e1, mut e2, mut cnt) = (0.0, 0.0, 0);
        for k in d.interior() {
            let (_, qd, qdd) = traj(d.t[k]);
            e1 += (ch.qd[k] - qd[j]).powi(2);
            e2 += (ch.qdd[k] - qdd[j]).powi(2);
            cnt += 1;
        }
        let rms1 = (e1 / cnt as f64).sqrt();
        let rms2 = (e2 / cnt as f64).sqrt();
        let reported2 = (ch.qdd_noise.powi(2) + ch.qdd_bias.powi(2)).sqrt();
        let reported1 = (ch.qd_noise.powi(2) + ch.qd_bias.powi(2)).sqrt();
        assert!(
            rms2 / reported2 > 0.6 && rms2 / reported2 < 1.6,
            "{}: q̈ error {rms2} vs reported {reported2} (noise {}, bias {})",
            ch.name,
            ch.qdd_noise,
            ch.qdd_bias
        );
        assert!(
            rms1 / reported1 > 0.5 && rms1 / reported1 < 2.0,
            "{}: q̇ error {rms1} vs {reported1}",
            ch.name
        );
        // The accelerations are usable: error well below the signal (~1–10 rad/s²).
        assert!(rms2 < 0.1, "{}: {rms2}", ch.name);
    }
    assert!(notes(&d).contains("Savitzky–Golay"), "{}", notes(&d));
}

#[test]
fn chosen_window_grows_with_noise() {
    let mut last = 0;
    let mut windows = Vec::new();
    for (i, sigma) in [1e-6, 1e-5, 1e-4, 1e-3].into_iter().enumerate() {
        let d = load(&to_csv(HEADER, &rows(1500, 0.005, sigma, 20 + i as u64))).unwrap();
        let DerivativeSource::SavitzkyGolay { window, .. } = d.channels[1].qdd_source else {
            panic!()
        };
        windows.push(window);
        assert!(window >= last, "windows {windows:?}");
        last = window;
    }
    assert!(windows[3] > 2 * windows[0], "windows {windows:?}");
}

// --- data problems ------------------------------------------------------------

fn base_rows() -> Vec<Vec<String>> {
    rows(400, 0.01, 1e-5, 3)
}

#[test]
fn uneven_time_stamps_are_resampled_and_reported() {
    let mut rng = Rng(5);
    let dt = 0.01;
    let mut r = Vec::new();
    for k in 0..400 {
        let t = k as f64 * dt
            + if k > 0 && k < 399 {
                0.3 * dt * (rng.uniform() - 0.5)
            } else {
                0.0
            };
        let (q, _, _) = traj(t);
        r.push(vec![
            format!("{t:.6}"),
            format!("{:.9}", q[0]),
            format!("{:.9}", q[1]),
            "0".into(),
            "0".into(),
        ]);
    }
    let d = load(&to_csv(HEADER, &r)).unwrap();
    assert!(notes(&d).contains("uneven"), "{}", notes(&d));
    assert!((d.dt - dt).abs() < 0.05 * dt);
    for k in 1..d.len() {
        assert!(((d.t[k] - d.t[k - 1]) - d.dt).abs() < 1e-12);
    }
    // Interpolated positions agree with the trajectory at the new stamps.
    for k in 0..d.len() {
        let (q, _, _) = traj(d.t[k]);
        assert!((d.channels[0].q[k] - q[0]).abs() < 1e-4, "k {k}");
    }
}

#[test]
fn repeated_time_stamps_are_dropped_and_reported() {
    let mut r = base_rows();
    let dup = r[50].clone();
    r.insert(51, dup);
    let d = load(&to_csv(HEADER, &r)).unwrap();
    assert_eq!(d.len(), 400);
    // Row 52 of the file (the header is line 1) is the repeated one.
    assert!(
        notes(&d).contains("repeated time stamp") && notes(&d).contains("line 53"),
        "{}",
        notes(&d)
    );
}

#[test]
fn time_going_backwards_is_an_error_naming_the_line() {
    let mut r = base_rows();
    r.swap(100, 101);
    let e = load(&to_csv(HEADER, &r)).unwrap_err();
    // After the swap, 0-based row 101 is the first whose t is smaller than
    // the previous one: line 103 (the header is line 1).
    assert_eq!(e.line, Some(103), "{e}");
    assert_eq!(e.column.as_deref(), Some("t"));
    assert!(e.to_string().contains("sort"), "{e}");
}

#[test]
fn short_nan_gaps_are_filled_and_long_ones_are_errors() {
    let mut r = base_rows();
    for row in r.iter_mut().skip(200).take(3) {
        row[2] = String::new();
    }
    r[300][2] = "NaN".into();
    let d = load(&to_csv(HEADER, &r)).unwrap();
    assert!(
        notes(&d).contains("`q.elbow`: filled 2 gap(s)"),
        "{}",
        notes(&d)
    );
    assert!(notes(&d).contains("lines 202–204"), "{}", notes(&d));
    for k in [200, 201, 202, 300] {
        let (q, _, _) = traj(d.t[k]);
        assert!(
            (d.channels[1].q[k] - q[1]).abs() < 1e-4,
            "k {k}: {} vs {}",
            d.channels[1].q[k],
            q[1]
        );
    }
    let mut r = base_rows();
    for row in r.iter_mut().skip(200).take(15) {
        row[2] = String::new();
    }
    let e = load(&to_csv(HEADER, &r)).unwrap_err();
    assert_eq!(e.column.as_deref(), Some("q.elbow"));
    assert_eq!(e.line, Some(202));
    assert!(
        e.message.contains("15 missing values") && e.message.contains("202–216"),
        "{e}"
    );
}

#[test]
fn a_degree_column_is_converted_and_reported() {
    let mut r = base_rows();
    for row in r.iter_mut() {
        let v: f64 = row[2].parse().unwrap();
        row[2] = format!("{:.9}", v.to_degrees());
    }
    let d = load(&to_csv(HEADER, &r)).unwrap();
    assert!(
        notes(&d).contains("`q.elbow` looks like degrees"),
        "{}",
        notes(&d)
    );
    for k in 0..d.len() {
        let (q, _, _) = traj(d.t[k]);
        assert!((d.channels[1].q[k] - q[1]).abs() < 1e-4);
    }
    // The shoulder stayed in radians.
    assert!(!notes(&d).contains("`q.shoulder` looks like degrees"));
    // Forcing radians keeps the values.
    let opts = LoadOptions {
        angle_units: AngleUnits::Radians,
        ..Default::default()
    };
    let d = load_csv_reader(to_csv(HEADER, &r).as_bytes(), "x.csv", &planar2(), &opts).unwrap();
    assert!(d.channels[1].q.iter().any(|v| v.abs() > 20.0));
}

/// Regression: a joint that turns more than once in radians (a free
/// passive joint spinning, data from another engine) was taken for degrees
/// by the |q| > 6.5 rule and divided by 57. The torque decides: the model
/// explains it in radians, so the column stays.
#[test]
fn a_joint_turning_more_than_once_in_radians_is_not_taken_for_degrees() {
    let dt = 0.005;
    let mut rng = Rng(11);
    let r: Vec<Vec<String>> = (0..1200)
        .map(|k| {
            let t = k as f64 * dt;
            let (mut q, mut qd, qdd) = traj(t);
            // the elbow winds up: 7.5 rad after 6 s, still smooth
            q[1] += 1.25 * t;
            qd[1] += 1.25;
            let tau = sylva_tau(&q, &qd, &qdd);
            vec![
                format!("{t:.6}"),
                format!("{:.9}", q[0] + 1e-5 * rng.gauss()),
                format!("{:.9}", q[1] + 1e-5 * rng.gauss()),
                format!("{:.9}", tau[0]),
                format!("{:.9}", tau[1]),
            ]
        })
        .collect();
    let d = load(&to_csv(HEADER, &r)).unwrap();
    assert!(
        !notes(&d).contains("`q.elbow` looks like degrees"),
        "{}",
        notes(&d)
    );
    assert!(notes(&d).contains("kept as radians"), "{}", notes(&d));
    assert!(d.channels[1].q.iter().any(|v| *v > 7.0));
    // the same motion written in degrees is still converted
    let r: Vec<Vec<String>> = r
        .into_iter()
        .map(|mut row| {
            let v: f64 = row[2].parse().unwrap();
            row[2] = format!("{:.9}", v.to_degrees());
            row
        })
        .collect();
    let d = load(&to_csv(HEADER, &r)).unwrap();
    assert!(
        notes(&d).contains("`q.elbow` looks like degrees")
            && notes(&d).contains("explains its force in degrees"),
        "{}",
        notes(&d)
    );
    assert!(d.channels[1].q.iter().all(|v| *v < 8.0));
}

#[test]
fn a_velocity_column_in_degrees_is_caught_by_consistency() {
    let dt = 0.01;
    let mut text = String::from("t,q.shoulder,q.elbow,qd.elbow\n");
    for k in 0..400 {
        let t = k as f64 * dt;
        let (q, qd, _) = traj(t);
        text.push_str(&format!(
            "{t:.6},{:.9},{:.9},{:.9}\n",
            q[0],
            q[1],
            qd[1].to_degrees()
        ));
    }
    let d = load(&text).unwrap();
    assert!(
        notes(&d).contains("`qd.elbow` is 57.") && notes(&d).contains("converted"),
        "{}",
        notes(&d)
    );
    assert_eq!(d.channels[1].qd_source, DerivativeSource::Measured);
    let (_, qd, _) = traj(d.t[100]);
    assert!((d.channels[1].qd[100] - qd[1]).abs() < 1e-6);
}

#[test]
fn unknown_columns_are_ignored_and_named() {
    let r = base_rows();
    let mut text =
        String::from("t,q.shoulder,q.elbow,tau.shoulder,tau.elbow,q.wrist,temperature\n");
    for row in &r {
        text.push_str(&format!("{},0.1,21.5\n", row.join(",")));
    }
    let d = load(&text).unwrap();
    let n = notes(&d);
    assert!(
        n.contains("`q.wrist`") && n.contains("`temperature`"),
        "{n}"
    );
    assert!(d.channels.iter().all(|c| c.measured));
}

#[test]
fn a_missing_coordinate_is_marked_unmeasured() {
    let r: Vec<Vec<String>> = base_rows()
        .into_iter()
        .map(|mut row| {
            row.remove(2);
            row
        })
        .collect();
    let d = load(&to_csv("t,q.shoulder,tau.shoulder,tau.elbow", &r)).unwrap();
    assert!(d.channels[0].measured);
    assert!(!d.channels[1].measured);
    assert!(d.channels[1].tau.is_some());
    assert!(
        notes(&d).contains("no position column for `elbow`"),
        "{}",
        notes(&d)
    );
}

#[test]
fn a_non_numeric_cell_is_an_error_naming_line_and_column() {
    let mut r = base_rows();
    r[9][1] = "abc".into();
    let e = load(&to_csv(HEADER, &r)).unwrap_err();
    // Data row 10 (1-based) is line 11: the header is line 1.
    assert_eq!(e.line, Some(11), "{e}");
    assert_eq!(e.column.as_deref(), Some("q.shoulder"));
    assert!(
        e.to_string()
            .contains("test.csv:11: column `q.shoulder`: `abc` is not a finite number"),
        "{e}"
    );
}

#[test]
fn empty_file_header_only_and_missing_time_are_errors() {
    let e = load("").unwrap_err();
    assert!(e.message.contains("empty"), "{e}");
    let e = load(&format!("{HEADER}\n")).unwrap_err();
    assert!(e.message.contains("no data rows"), "{e}");
    let r: Vec<Vec<String>> = base_rows()
        .into_iter()
        .map(|mut row| {
            row.remove(0);
            row
        })
        .collect();
    let e = load(&to_csv("q.shoulder,q.elbow,tau.shoulder,tau.elbow", &r)).unwrap_err();
    assert_eq!(e.line, Some(1));
    assert!(e.message.contains("no time column `t`"), "{e}");
}

#[test]
fn ragged_rows_and_unreadable_files_are_errors() {
    let mut r = base_rows();
    r[4].pop();
    let e = load(&to_csv(HEADER, &r)).unwrap_err();
    assert_eq!(e.line, Some(6));
    assert!(e.message.contains("4 fields but the header has 5"), "{e}");
    let e = load_csv(
        std::path::Path::new("/nonexistent/x.csv"),
        &planar2(),
        &LoadOptions::default(),
    )
    .unwrap_err();
    assert!(
        e.to_string().starts_with("/nonexistent/x.csv: cannot open"),
        "{e}"
    );
}

#[test]
fn load_csv_reads_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("d.csv");
    std::fs::write(&p, to_csv(HEADER, &base_rows())).unwrap();
    let d = load_csv(&p, &planar2(), &LoadOptions::default()).unwrap();
    assert_eq!(d.len(), 400);
    assert_eq!(d.source, p.display().to_string());
}

/// `--joint-compliance`: a position (and its measured rate columns) read at
/// the drive side of a compliant drive is taken back to the link side,
/// q − c·τ, q̇ − c·τ̇, q̈ − c·τ̈ (analytic τ = 300 sin 2t; central differences
/// of τ are within dt²·|τ‴|/6 and dt²·|τ⁗|/12 of its rates: 4·10⁻⁶ once
/// times c).
#[test]
fn drive_side_positions_and_rates_are_taken_to_the_link_side() {
    let (dt, c) = (0.01, 1e-4);
    let mut text = String::from("t,q.shoulder,qd.shoulder,qdd.shoulder,q.elbow,tau.shoulder\n");
    let link = |t: f64| (0.5 * t.sin(), 0.5 * t.cos(), -0.5 * t.sin());
    let tau = |t: f64| {
        (
            300.0 * (2.0 * t).sin(),
            600.0 * (2.0 * t).cos(),
            -1200.0 * (2.0 * t).sin(),
        )
    };
    for k in 0..500 {
        let t = k as f64 * dt;
        let ((q, qd, qdd), (f, fd, fdd)) = (link(t), tau(t));
        text += &format!(
            "{t},{},{},{},{},{f}\n",
            q + c * f,
            qd + c * fd,
            qdd + c * fdd,
            0.1 * t
        );
    }
    let opts = LoadOptions {
        joint_compliance: vec![("shoulder".into(), c)],
        ..LoadOptions::default()
    };
    let d = load_csv_reader(text.as_bytes(), "drive.csv", &planar2(), &opts).expect("loads");
    let ch = d.channel("shoulder").expect("shoulder");
    for k in 5..495 {
        let (q, qd, qdd) = link(d.t[k]);
        assert!((ch.q[k] - q).abs() < 1e-9, "q at {k}: {} vs {q}", ch.q[k]);
        assert!(
            (ch.qd[k] - qd).abs() < 2e-5,
            "q̇ at {k}: {} vs {qd}",
            ch.qd[k]
        );
        assert!(
            (ch.qdd[k] - qdd).abs() < 2e-4,
            "q̈ at {k}: {} vs {qdd}",
            ch.qdd[k]
        );
    }
    assert!(notes(&d).contains("link side of a drive"), "{}", notes(&d));
}

/// `--angle-gain`: a position column (and its measured rate columns) that
/// reads 1.04 × the coordinate is divided by it, exactly; a coordinate the
/// model lacks, or one without a position column, is an error that names
/// the flag and what is there.
#[test]
fn angle_gain_divides_the_position_and_its_rates() {
    let g = 1.04;
    let mut text = String::from("t,q.shoulder,qd.shoulder,qdd.shoulder,q.elbow,tau.shoulder\n");
    let truth = |t: f64| (0.5 * t.sin(), 0.5 * t.cos(), -0.5 * t.sin());
    for k in 0..500 {
        let t = k as f64 * 0.01;
        let (q, qd, qdd) = truth(t);
        text += &format!("{t},{},{},{},{},1.0\n", g * q, g * qd, g * qdd, 0.1 * t);
    }
    let opts = LoadOptions {
        angle_gain: vec![("shoulder".into(), g)],
        ..LoadOptions::default()
    };
    let d = load_csv_reader(text.as_bytes(), "gain.csv", &planar2(), &opts).expect("loads");
    let ch = d.channel("shoulder").expect("shoulder");
    for k in 0..500 {
        let (q, qd, qdd) = truth(d.t[k]);
        assert!((ch.q[k] - q).abs() < 1e-12, "q at {k}: {} vs {q}", ch.q[k]);
        assert!((ch.qd[k] - qd).abs() < 1e-12, "q̇ at {k}");
        assert!((ch.qdd[k] - qdd).abs() < 1e-12, "q̈ at {k}");
    }
    // the other coordinate is untouched
    let elbow = d.channel("elbow").expect("elbow");
    assert!((elbow.q[100] - 0.1 * d.t[100]).abs() < 1e-12);
    let bad = |name: &str| LoadOptions {
        angle_gain: vec![(name.into(), g)],
        ..LoadOptions::default()
    };
    let e = load_csv_reader(text.as_bytes(), "gain.csv", &planar2(), &bad("wrist"))
        .expect_err("unknown coordinate");
    let msg = e.to_string();
    assert!(
        msg.contains("--angle-gain names `wrist`") && msg.contains("shoulder"),
        "{msg}"
    );
    let no_q = text.replace("q.elbow", "tau.elbow");
    let e = load_csv_reader(no_q.as_bytes(), "gain.csv", &planar2(), &bad("elbow"))
        .expect_err("no position column");
    assert!(e.to_string().contains("no `q.elbow` column"), "{e}");
}

/// `--tau-crosstalk`: the share of the other column, as read, is taken
/// off exactly, and only off the column it names; the same channel twice,
/// an unknown coordinate or a missing torque column is an error naming
/// the flag.
#[test]
fn tau_crosstalk_takes_the_other_columns_share_off() {
    let mut text = String::from("t,q.shoulder,q.elbow,tau.shoulder,tau.elbow\n");
    let (a, b) = (|t: f64| 10.0 * t.sin(), |t: f64| 3.0 + t.cos());
    for k in 0..300 {
        let t = k as f64 * 0.01;
        let (ta, tb) = (a(t), b(t));
        text += &format!(
            "{t},{},{},{},{tb}\n",
            0.1 * t.sin(),
            0.2 * t,
            ta + 0.05 * tb
        );
    }
    let with = |to: &str, from: &str| LoadOptions {
        tau_crosstalk: vec![(to.into(), from.into(), 0.05)],
        ..LoadOptions::default()
    };
    let d = load_csv_reader(
        text.as_bytes(),
        "x.csv",
        &planar2(),
        &with("shoulder", "elbow"),
    )
    .expect("loads");
    let (sh, el) = (d.channel("shoulder").unwrap(), d.channel("elbow").unwrap());
    for k in 0..300 {
        let t = d.t[k];
        assert!((sh.tau.as_ref().unwrap()[k] - a(t)).abs() < 1e-9, "at {k}");
        assert!((el.tau.as_ref().unwrap()[k] - b(t)).abs() < 1e-9, "at {k}");
    }
    for (to, from, says) in [
        ("shoulder", "shoulder", "two different channels"),
        ("shoulder", "wrist", "--tau-crosstalk names `wrist`"),
    ] {
        let e = load_csv_reader(text.as_bytes(), "x.csv", &planar2(), &with(to, from))
            .expect_err("bad cross-talk");
        assert!(e.to_string().contains(says), "{e}");
    }
    let no_tau = text.replace("tau.elbow", "qd.elbow");
    let e = load_csv_reader(
        no_tau.as_bytes(),
        "x.csv",
        &planar2(),
        &with("shoulder", "elbow"),
    )
    .expect_err("no torque column");
    assert!(e.to_string().contains("no `tau.elbow` column"), "{e}");
}

/// `--from` / `--to`: only the rows inside the window are kept (the first
/// and last kept time stamps are the window's, the count is exact); a
/// window that is empty, reversed or shorter than the minimum is an error
/// that says so.
#[test]
fn time_window_keeps_the_rows_inside_it() {
    let rows = base_rows();
    let text = to_csv(HEADER, &rows);
    let t: Vec<f64> = rows.iter().map(|r| r[0].parse().expect("t")).collect();
    let (lo, hi) = (t[50] - 1e-9, t[349] + 1e-9);
    let opts = LoadOptions {
        from: Some(lo),
        to: Some(hi),
        ..LoadOptions::default()
    };
    let d = load_csv_reader(text.as_bytes(), "w.csv", &planar2(), &opts).expect("loads");
    assert_eq!(d.len(), 300);
    assert!((d.t[0] - t[50]).abs() < 1e-12 && (d.t[299] - t[349]).abs() < 1e-12);
    assert!(notes(&d).contains("--from/--to"), "{}", notes(&d));
    for (from, to, msg) in [
        (Some(3.0), Some(2.0), "is not before --to"),
        (Some(t[390]), None, "keep 10 sample(s)"),
    ] {
        let opts = LoadOptions {
            from,
            to,
            ..LoadOptions::default()
        };
        let e =
            load_csv_reader(text.as_bytes(), "w.csv", &planar2(), &opts).expect_err("bad window");
        assert!(e.to_string().contains(msg), "{e}");
    }
}

/// `--tau-drift`: rate·(t − t_mid) is subtracted from that torque column,
/// exactly (t_mid the middle of the loaded record), and the others are
/// left alone.
#[test]
fn tau_drift_is_subtracted_about_the_record_middle() {
    let mut text = String::from("t,q.shoulder,q.elbow,tau.shoulder,tau.elbow\n");
    for k in 0..201 {
        let t = k as f64 * 0.01;
        text += &format!(
            "{t},{},{},{},5.0\n",
            0.1 * t,
            0.2 * t,
            3.0 + 40.0 * (t - 1.0)
        );
    }
    let opts = LoadOptions {
        tau_drift: vec![("shoulder".into(), 40.0)],
        ..LoadOptions::default()
    };
    let d = load_csv_reader(text.as_bytes(), "drift.csv", &planar2(), &opts).expect("loads");
    let tau = d
        .channel("shoulder")
        .and_then(|c| c.tau.clone())
        .expect("tau");
    assert!(
        tau.iter().all(|v| (v - 3.0).abs() < 1e-9),
        "{:?}",
        &tau[..3]
    );
    let other = d.channel("elbow").and_then(|c| c.tau.clone()).expect("tau");
    assert!(other.iter().all(|v| (v - 5.0).abs() < 1e-12));
}

#[test]
fn tau_gain_slope_is_divided_out_with_the_gain() {
    // the column reads (1.1 + 0.3 q) τ with τ = 2 + t: loading with the
    // gain and its slope gives τ back
    let mut text = String::from("t,q.shoulder,q.elbow,tau.shoulder,tau.elbow\n");
    for k in 0..201 {
        let t = k as f64 * 0.01;
        let q = 0.5 * (3.0 * t).sin();
        text += &format!("{t},{q},{},{},5.0\n", 0.2 * t, (1.1 + 0.3 * q) * (2.0 + t));
    }
    let opts = LoadOptions {
        tau_gain: vec![("shoulder".into(), 1.1)],
        tau_gain_slope: vec![("shoulder".into(), 0.3)],
        ..LoadOptions::default()
    };
    let d = load_csv_reader(text.as_bytes(), "slope.csv", &planar2(), &opts).expect("loads");
    let tau = d
        .channel("shoulder")
        .and_then(|c| c.tau.clone())
        .expect("tau");
    for (k, v) in tau.iter().enumerate() {
        assert!((v - (2.0 + k as f64 * 0.01)).abs() < 1e-9, "{k}: {v}");
    }
    let other = d.channel("elbow").and_then(|c| c.tau.clone()).expect("tau");
    assert!(other.iter().all(|v| (v - 5.0).abs() < 1e-12));
    // a slope that turns the gain negative names the row and the column
    let opts = LoadOptions {
        tau_gain_slope: vec![("shoulder".into(), -4.0)],
        ..LoadOptions::default()
    };
    let e = load_csv_reader(text.as_bytes(), "slope.csv", &planar2(), &opts).unwrap_err();
    let first = (0..201)
        .position(|k| 1.0 - 4.0 * 0.5 * (3.0 * k as f64 * 0.01).sin() <= 0.0)
        .expect("a row");
    assert_eq!(e.line, Some(first + 2), "{e}");
    assert_eq!(e.column.as_deref(), Some("q.shoulder"), "{e}");
    assert!(e.message.contains("not positive"), "{e}");
}

/// `time_scale`: stamps that run slow against the samples are divided by
/// the factor, so the rates are the machine's (the planar arm's velocity
/// from the analytic trajectory); a factor far from 1 is an error.
#[test]
fn a_time_scale_divides_the_stamps_and_restores_the_rates() {
    // the samples were taken every 1/(100·1.02) s, stamped k/100
    let s = 1.02;
    let rows: Vec<Vec<String>> = rows(400, 0.01 / s, 0.0, 3)
        .into_iter()
        .enumerate()
        .map(|(k, mut r)| {
            r[0] = format!("{:.6}", k as f64 * 0.01);
            r
        })
        .collect();
    let text = to_csv(HEADER, &rows);
    let opts = LoadOptions {
        time_scale: s,
        ..Default::default()
    };
    let d = load_csv_reader(text.as_bytes(), "test.csv", &planar2(), &opts).expect("loads");
    assert!((d.dt - 0.01 / s).abs() < 1e-9, "{}", d.dt);
    let k = 200;
    let (_, qd, _) = traj(d.t[k]);
    assert!((d.channels[0].qd[k] - qd[0]).abs() < 1e-4 * qd[0].abs().max(1.0));
    assert!(
        notes(&d).contains("time stamps divided by 1.02"),
        "{}",
        notes(&d)
    );
    let bad = LoadOptions {
        time_scale: 3.0,
        ..Default::default()
    };
    let e = load_csv_reader(text.as_bytes(), "test.csv", &planar2(), &bad).unwrap_err();
    assert!(e.to_string().contains("time scale 3"), "{e}");
}

/// `--angle-delay` and per-channel `--tau-delay` / `--tau-lag`: a column
/// written late by an exact number of samples is read back on time (the
/// linear analytic signal makes the interpolation exact), only on the
/// channel named, measured rates with it; a first-order lag written by its
/// exact recursion is undone to the smoothing's accuracy; a delay longer
/// than a quarter of the record is an error naming the flag.
#[test]
fn per_channel_delays_and_lags_correct_only_their_own_columns() {
    let (d, tc) = (0.05f64, 0.02f64);
    let late = |t: f64| (t - d).max(0.0);
    let mut text = String::from("t,q.shoulder,qd.shoulder,q.elbow,tau.shoulder,tau.elbow\n");
    // tau.elbow = a slow sine through T·ẏ + y = x, by its exact recursion
    let x = |t: f64| (0.7 * t).sin();
    let (dt, n) = (0.01f64, 600);
    let a = (-dt / tc).exp();
    let mut y = x(0.0);
    let mut lagged = Vec::new();
    for k in 0..n {
        if k > 0 {
            // exact for x linear over the step
            let (x0, x1) = (x((k - 1) as f64 * dt), x(k as f64 * dt));
            let s = (x1 - x0) / dt;
            y = x1 - s * tc + (y - x0 + s * tc) * a;
        }
        lagged.push(y);
    }
    for (k, y) in lagged.iter().enumerate() {
        let t = k as f64 * dt;
        // a measured rate that changes, late like its angle
        let qd = (1.3 * late(t)).cos();
        text += &format!(
            "{t},{},{qd},{},{},{y}\n",
            0.3 * late(t),
            0.1 * t,
            2.0 * late(t)
        );
    }
    let opts = LoadOptions {
        angle_delay: vec![("shoulder".into(), d)],
        tau_delay_channels: vec![("shoulder".into(), d)],
        tau_lag_channels: vec![("elbow".into(), tc)],
        ..LoadOptions::default()
    };
    let data = load_csv_reader(text.as_bytes(), "late.csv", &planar2(), &opts).expect("loads");
    let (sh, el) = (
        data.channel("shoulder").unwrap(),
        data.channel("elbow").unwrap(),
    );
    let mut worst = [0.0f64; 2];
    for (k, raw) in lagged.iter().enumerate().take(n - 20).skip(20) {
        let t = data.t[k];
        assert!((sh.q[k] - 0.3 * t).abs() < 1e-9, "q at {k}: {}", sh.q[k]);
        assert!(
            (sh.tau.as_ref().unwrap()[k] - 2.0 * t).abs() < 1e-9,
            "tau at {k}"
        );
        // (to the interpolation's accuracy)
        assert!(
            (sh.qd[k] - (1.3 * t).cos()).abs() < 2e-4,
            "measured q̇ at {k}"
        );
        // the other position column is untouched
        assert!((el.q[k] - 0.1 * t).abs() < 1e-9, "elbow q at {k}");
        let undone = el.tau.as_ref().unwrap()[k];
        worst[0] = f64::max(worst[0], (undone - x(t)).abs());
        worst[1] = f64::max(worst[1], (raw - x(t)).abs());
    }
    // the lag (T·ω ≈ 1.4 % of the amplitude) is undone to a tenth of it
    assert!(worst[0] < 0.1 * worst[1], "{worst:?}");
    let bad = LoadOptions {
        angle_delay: vec![("shoulder".into(), 2.0)],
        ..LoadOptions::default()
    };
    let e = load_csv_reader(text.as_bytes(), "late.csv", &planar2(), &bad).unwrap_err();
    assert!(e.to_string().contains("--angle-delay shoulder=2"), "{e}");
    let bad = LoadOptions {
        tau_lag_channels: vec![("wrist".into(), tc)],
        ..LoadOptions::default()
    };
    let e = load_csv_reader(text.as_bytes(), "late.csv", &planar2(), &bad).unwrap_err();
    assert!(e.to_string().contains("--tau-lag names `wrist`"), "{e}");
}
