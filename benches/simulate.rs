//! Simulation speed: feric8 under the Table II PD controller (scenarios/
//! paper-table2.toml), RK4 at h = 1 ms. One iteration is one simulated
//! second (1000 RK4 steps, 4000 forward-dynamics calls), so criterion's
//! time per iteration is the wall time per simulated second and the
//! real-time factor is 1 s divided by it.
//!
//! `cargo bench --bench simulate`:
//!
//! - `sylva-simulate`: [`sylva::sim::Setup::run`], what `sylva simulate`
//!   runs: the fixed-size path of a built-in model (stack arrays, the
//!   controller inlined), samples recorded at the scenario's 100 Hz;
//! - `generic-dyn-model`: [`sylva::sim::Setup::run_generic`], the same run
//!   through `&dyn Model` and slices (the path of interpreted models);
//! - `forward-dynamics-x4000`: the reference, 4000 generated
//!   forward-dynamics calls in a dependent chain (each state from the
//!   previous acceleration: symplectic Euler at h/4 under the same
//!   controller), the cost RK4 cannot avoid. Independent calls with equal
//!   inputs could overlap in the CPU and measure less than a simulation
//!   can get (a call is long, so little); RK4 itself overlaps a little,
//!   since the position of its second stage does not wait for the first
//!   stage's acceleration.
//!
//! - `forward-dynamics-x4000-independent`: the same 4000 states, calls
//!   that wait for nothing (the CPU overlaps them as far as it can): the
//!   least a call costs on one core, so 4000 of them bound what any single
//!   trajectory at RK4 1 kHz can reach;
//!
//! - `batch-8-lanes`: [`sylva::sim::run_batch`] of eight variants of the
//!   scenario (set-points shifted), one SIMD group on one core: eight
//!   simulated seconds per iteration;
//! - `batch-16-all-cores`: sixteen variants, two groups over all cores.
//!
//! For the batches the table gives the wall time per simulated second of
//! all scenarios together (aggregate throughput; one scenario alone runs
//! at the `sylva-simulate` speed).
//!
//! After criterion, a table gives ns per RK4 step, ns per forward-dynamics
//! call and the real-time factor of each, as the median (and the best) of
//! 31 timed runs, with the load average: on a shared machine the best run
//! is the one least disturbed.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::{Duration, Instant};
use sylva::FixedModel;
use sylva::models::feric8::Feric8;
use sylva::sim::{Controller, Scenario, Setup};

const TABLE2: &str = include_str!("../scenarios/paper-table2.toml");

/// The Table II scenario, cut to one simulated second.
fn setup() -> Setup {
    let model = sylva::builtin("feric8").expect("feric8 is built in");
    let mut s = Scenario::parse(TABLE2, "scenarios/paper-table2.toml")
        .and_then(|s| s.resolve(model))
        .unwrap_or_else(|e| panic!("{e}"));
    s.duration = 1.0;
    s
}

/// `n` variants of the scenario: the set-points of the actuated joints
/// shifted by up to ±3°, so that every lane follows its own path.
fn variants(setup: &Setup, n: usize) -> Vec<Setup> {
    (0..n)
        .map(|k| {
            let mut s = setup.clone();
            if let Some(pd) = &mut s.controller.pd {
                for (i, sp) in pd.setpoint.iter_mut().enumerate() {
                    if pd.kp[i] != 0.0 {
                        *sp += 0.05 * ((k * 3 + i) as f64).sin();
                    }
                }
            }
            s
        })
        .collect()
}

/// 4000 dependent forward-dynamics calls over one simulated second.
fn fd_chain(setup: &Setup) -> f64 {
    let mut ctl = setup.controller.clone();
    let mut q: [f64; 8] = setup.q0.clone().try_into().expect("8 coordinates");
    let mut qd: [f64; 8] = setup.qd0.clone().try_into().expect("8 coordinates");
    let h = 0.25e-3;
    for k in 0..4000 {
        let mut tau = [0.0; 8];
        ctl.torque(k as f64 * h, &q, &qd, &mut tau);
        let a = Feric8.forward_dynamics(&q, &qd, &tau);
        for i in 0..8 {
            qd[i] += h * a[i];
            q[i] += h * qd[i];
        }
    }
    q[4]
}

/// The 4000 states of [`fd_chain`] with their torques, for independent calls.
fn chain_states(setup: &Setup) -> Vec<([f64; 8], [f64; 8], [f64; 8])> {
    let mut ctl = setup.controller.clone();
    let mut q: [f64; 8] = setup.q0.clone().try_into().expect("8 coordinates");
    let mut qd: [f64; 8] = setup.qd0.clone().try_into().expect("8 coordinates");
    let h = 0.25e-3;
    (0..4000)
        .map(|k| {
            let mut tau = [0.0; 8];
            ctl.torque(k as f64 * h, &q, &qd, &mut tau);
            let state = (q, qd, tau);
            let a = Feric8.forward_dynamics(&q, &qd, &tau);
            for i in 0..8 {
                qd[i] += h * a[i];
                q[i] += h * qd[i];
            }
            state
        })
        .collect()
}

/// 4000 forward-dynamics calls on those states, none waiting for another:
/// the CPU may overlap them, so this is what a call costs at best on one
/// core, a floor for any single trajectory (RK4 needs four per step).
fn fd_independent(states: &[([f64; 8], [f64; 8], [f64; 8])]) -> f64 {
    let mut sum = 0.0;
    for (q, qd, tau) in states {
        sum += Feric8.forward_dynamics(black_box(q), black_box(qd), black_box(tau))[4];
    }
    sum
}

fn bench(c: &mut Criterion) {
    let setup = setup();
    let model = sylva::builtin("feric8").expect("feric8 is built in");
    let fixed = || setup.run(model, &mut |_| {}).expect("stable");
    let generic = || setup.run_generic(model, &mut |_| {}).expect("stable");
    assert!(fixed().fixed_size && !generic().fixed_size);
    assert_eq!(fixed().stats.accepted_steps, 1000);
    let eight = variants(&setup, 8);
    let sixteen = variants(&setup, 16);
    let states = chain_states(&setup);
    let batch = |s: &[Setup]| {
        let out = sylva::sim::run_batch(model, s, &|_| {});
        assert!(out.iter().all(Result::is_ok));
        out
    };

    let mut g = c.benchmark_group("simulate_feric8_rk4_1khz_per_simulated_second");
    g.sample_size(30).measurement_time(Duration::from_secs(8));
    g.bench_function("sylva-simulate", |b| b.iter(|| black_box(fixed())));
    g.bench_function("generic-dyn-model", |b| b.iter(|| black_box(generic())));
    g.bench_function("forward-dynamics-x4000", |b| {
        b.iter(|| black_box(fd_chain(black_box(&setup))))
    });
    g.bench_function("forward-dynamics-x4000-independent", |b| {
        b.iter(|| black_box(fd_independent(&states)))
    });
    g.bench_function("batch-8-lanes", |b| b.iter(|| black_box(batch(&eight))));
    g.bench_function("batch-16-all-cores", |b| {
        b.iter(|| black_box(batch(&sixteen)))
    });
    g.finish();

    // wall time of one simulated second: (median, best) of 31 runs
    let timed = |run: &mut dyn FnMut()| {
        let mut t: Vec<f64> = (0..31)
            .map(|_| {
                let s = Instant::now();
                run();
                s.elapsed().as_secs_f64()
            })
            .collect();
        t.sort_by(f64::total_cmp);
        (t[t.len() / 2], t[0])
    };
    let rows = [
        ("sylva-simulate", timed(&mut || drop(black_box(fixed())))),
        (
            "generic-dyn-model",
            timed(&mut || drop(black_box(generic()))),
        ),
        (
            "forward-dynamics-x4000",
            timed(&mut || {
                black_box(fd_chain(&setup));
            }),
        ),
        (
            "fd-x4000-independent",
            timed(&mut || {
                black_box(fd_independent(&states));
            }),
        ),
    ];
    let batches = [
        (
            "batch-8-lanes",
            8.0,
            timed(&mut || drop(black_box(batch(&eight)))),
        ),
        (
            "batch-16-all-cores",
            16.0,
            timed(&mut || drop(black_box(batch(&sixteen)))),
        ),
    ];
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let load: Vec<&str> = load.split_whitespace().take(3).collect();
    println!(
        "\nferic8, Table II, RK4 at 1 kHz (1000 steps = 1 simulated second), \
         median (best) of 31 runs; load average {}",
        load.join(" ")
    );
    println!(
        "{:<24} {:>18} {:>18} {:>22}",
        "path", "ns / RK4 step", "ns / FD call", "real-time factor"
    );
    let singles = rows.into_iter().map(|(name, t)| (name, 1.0, t));
    for (name, scenarios, (median, best)) in singles.chain(batches) {
        // per scenario: the batches' wall time is shared by all of them
        let (median, best) = (median / scenarios, best / scenarios);
        println!(
            "{name:<24} {:>10.0} ({:>5.0}) {:>10.0} ({:>5.0}) {:>12.0}x ({:>5.0}x){}",
            median * 1e6,
            best * 1e6,
            median * 1e9 / 4000.0,
            best * 1e9 / 4000.0,
            1.0 / median,
            1.0 / best,
            if scenarios > 1.0 {
                format!("  aggregate of {scenarios} scenarios")
            } else {
                String::new()
            }
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
