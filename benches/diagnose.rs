//! Diagnosis speed: 60 s of feric8 data at 500 Hz (30 001 samples).
//!
//! The recording is made once: the truth is feric8 with 20 000 N·m·s/rad of
//! viscous friction on the boom, driven through the multi-sine excitation of
//! the diagnosis tests (`tests/diagnose_support`), RK4 at 2 ms, positions
//! with 2·10⁻⁵ rad and torques with 0.2 % noise. It is written as CSV and
//! read back with [`sylva::data::load_csv`], as `sylva diagnose` does.
//!
//! `cargo bench --bench diagnose` times the stages of [`diagnose`]: load
//! (CSV → Dataset, Savitzky–Golay window choice), prepare (consistent
//! filtering), the noise floor (three inverse-dynamics passes), the
//! candidate catalog, and the whole `diagnose()` call, then prints a table
//! of the median and best of a few runs with the load average.
//! `SYLVA_BENCH_SECONDS=10` records a shorter case (for profiling).
//!
//! A file of the same kind from the command line (truth.toml is
//! model/feric.toml with `viscous = 20000.0` added to the boom link):
//!
//! ```text
//! sylva excite feric8 --out excite.toml --duration 60 --rate 500
//! sylva record truth.toml excite.toml --out data.csv --noise q=2e-5,tau=0.2% --rate 500
//! sylva diagnose feric8 data.csv --out out/diagnose
//! ```

#[path = "../tests/diagnose_support/mod.rs"]
mod diagnose_support;

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use diagnose_support::{Record, feric, record};
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::{Duration, Instant};
use sylva::data::Dataset;
use sylva::diagnose::regressors::CatalogOptions;
use sylva::diagnose::{DiagnoseOptions, catalog, diagnose, noise_floor, prepare};
use sylva_codegen::{Dynamics, Machine};

struct Case {
    _dir: tempfile::TempDir,
    path: PathBuf,
    nominal: Machine,
}

/// The recording, made once.
fn case() -> &'static Case {
    static CASE: OnceLock<Case> = OnceLock::new();
    CASE.get_or_init(|| {
        let seconds = std::env::var("SYLVA_BENCH_SECONDS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(60.0);
        let nominal = feric();
        let mut truth = nominal.clone();
        let boom = truth
            .joints
            .iter_mut()
            .find(|j| j.name == "boom")
            .expect("feric has a boom");
        boom.effects.viscous = 20000.0;
        let t0 = Instant::now();
        let csv = record(
            &truth,
            &Record {
                seconds,
                rate: 500.0,
                step: 0.002,
                ..Record::default()
            },
        );
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("feric8-500hz.csv");
        std::fs::write(&path, csv).expect("write the recording");
        eprintln!(
            "recorded {seconds} s of feric8 at 500 Hz in {:.1} s: {}",
            t0.elapsed().as_secs_f64(),
            path.display()
        );
        Case {
            _dir: dir,
            path,
            nominal,
        }
    })
}

fn load(path: &Path, m: &Machine) -> Dataset {
    let model = sylva::InterpretedModel::from_machine(m.clone());
    sylva::data::load_csv(path, &model, &Default::default()).expect("the recording loads")
}

/// What `diagnose` builds before its first selection round: the residual
/// and the full candidate catalog on the prepared data.
fn build_catalog(m: &Machine, data: &Dataset, noise: &[f64]) -> usize {
    let dynamics = Dynamics::new(m.clone());
    catalog(&dynamics, data, noise, &CatalogOptions::default()).len()
}

fn stages(c: &mut Criterion) {
    let case = case();
    let m = &case.nominal;
    let raw = load(&case.path, m);
    let prepared = prepare(m, &raw, Some(&Default::default()));
    let noise = noise_floor(&Dynamics::new(m.clone()), &raw);
    let mut g = c.benchmark_group("diagnose-stages");
    g.sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    g.bench_function("load", |b| b.iter(|| load(black_box(&case.path), m)));
    g.bench_function("prepare", |b| {
        b.iter(|| prepare(m, black_box(&raw), Some(&Default::default())))
    });
    g.bench_function("noise-floor", |b| {
        b.iter(|| noise_floor(&Dynamics::new(m.clone()), black_box(&raw)))
    });
    g.bench_function("catalog", |b| {
        b.iter(|| build_catalog(m, black_box(&prepared), &noise))
    });
    g.finish();
}

fn whole(c: &mut Criterion) {
    let case = case();
    let m = &case.nominal;
    let raw = load(&case.path, m);
    let mut g = c.benchmark_group("diagnose");
    g.sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(15));
    g.bench_function("feric8-60s-500hz", |b| {
        b.iter(|| diagnose(m, black_box(&raw), &DiagnoseOptions::default()))
    });
    g.finish();
}

/// Median and best of `runs` wall times of `f`, s.
fn timed<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, f64) {
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let t0 = Instant::now();
            black_box(f());
            t0.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    (t[t.len() / 2], t[0])
}

/// The stage table (after criterion).
fn table(_: &mut Criterion) {
    let case = case();
    let m = &case.nominal;
    let raw = load(&case.path, m);
    let prepared = prepare(m, &raw, Some(&Default::default()));
    let noise = noise_floor(&Dynamics::new(m.clone()), &raw);
    let runs = 5;
    let rows: Vec<(&str, (f64, f64))> = vec![
        (
            "load (CSV, SG windows)",
            timed(runs, || load(&case.path, m)),
        ),
        (
            "prepare (consistent filtering)",
            timed(runs, || prepare(m, &raw, Some(&Default::default()))),
        ),
        (
            "noise floor",
            timed(runs, || noise_floor(&Dynamics::new(m.clone()), &raw)),
        ),
        (
            "residual + catalog",
            timed(runs, || build_catalog(m, &prepared, &noise)),
        ),
        (
            "diagnose() in all",
            timed(runs, || diagnose(m, &raw, &DiagnoseOptions::default())),
        ),
        (
            "load + diagnose()",
            timed(runs, || {
                diagnose(m, &load(&case.path, m), &DiagnoseOptions::default())
            }),
        ),
    ];
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "\nferic8, {} samples at 500 Hz, {} threads, load average {}",
        raw.len(),
        rayon::current_num_threads(),
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!("{:<32} {:>10} {:>10}", "stage", "median s", "best s");
    for (name, (med, best)) in rows {
        println!("{name:<32} {med:>10.3} {best:>10.3}");
    }
}

criterion_group!(benches, stages, whole, table);
criterion_main!(benches);
