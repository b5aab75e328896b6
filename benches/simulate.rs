//! Simulation speed: feric8 under the Table II PD controller, RK4 at 1 kHz
//! for 1 s of simulated time (1000 steps, 4000 forward-dynamics calls).
//!
//! `cargo bench --bench simulate`. Two paths through the same integrator:
//!
//! - `dyn-model`: [`sylva::sim::MechanicalSystem`] over `&dyn Model` (what
//!   `sylva simulate` uses, for generated and interpreted models alike),
//! - `fixed-model`: [`sylva::sim::FixedSystem`] over `FixedModel<8>` (stack
//!   arrays, no slice checks),
//!
//! and, as the floor, `forward-dynamics-only`: the 4000 generated
//! forward-dynamics calls without integrator or controller.
//!
//! After criterion, the real-time factor (simulated seconds per wall-clock
//! second, from the median of a few timed runs) is printed for each path.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::{Duration, Instant};
use sylva::models::feric8::Feric8;
use sylva::sim::{FixedSystem, MechanicalSystem, Method, OdeSystem, Scenario, SimError, integrate};

const TABLE2: &str = include_str!("../scenarios/paper-table2.toml");

fn setup() -> sylva::sim::Setup {
    let model = sylva::builtin("feric8").expect("feric8 is built in");
    Scenario::parse(TABLE2, "scenarios/paper-table2.toml")
        .and_then(|s| s.resolve(model))
        .unwrap_or_else(|e| panic!("{e}"))
}

/// One simulated second at 1 kHz; only the end state is kept.
fn one_second<S: OdeSystem>(sys: &mut S, x0: &[f64]) -> Result<f64, SimError> {
    let mut x = x0.to_vec();
    let mut ignore = |_: &mut S, _: f64, _: &[f64]| Ok(());
    integrate(
        sys,
        &Method::Rk4 { step: 1e-3 },
        0.0,
        1.0,
        &mut x,
        1.0,
        &mut ignore,
    )?;
    Ok(x[4])
}

fn bench(c: &mut Criterion) {
    let setup = setup();
    let model = sylva::builtin("feric8").expect("feric8 is built in");
    let x0: Vec<f64> = setup.q0.iter().chain(&setup.qd0).copied().collect();
    let mut g = c.benchmark_group("simulate_feric8_rk4_1khz_1s");
    g.sample_size(30).measurement_time(Duration::from_secs(8));
    g.bench_function("dyn-model", |b| {
        let mut ctl = setup.controller.clone();
        let mut sys = MechanicalSystem::new(model, &mut ctl);
        b.iter(|| black_box(one_second(&mut sys, black_box(&x0)).expect("stable")))
    });
    g.bench_function("fixed-model", |b| {
        let mut ctl = setup.controller.clone();
        let mut sys = FixedSystem::<Feric8, 8>::new(&Feric8, &mut ctl);
        b.iter(|| black_box(one_second(&mut sys, black_box(&x0)).expect("stable")))
    });
    // the floor: the 4000 forward-dynamics calls alone, at the initial state
    g.bench_function("forward-dynamics-only", |b| {
        let q: [f64; 8] = setup.q0.clone().try_into().expect("8 coordinates");
        let tau = [0.0, 0.0, 0.0, 1e4, 1.5e5, 6e4, 0.0, 0.0];
        b.iter(|| {
            let mut acc = 0.0;
            for _ in 0..4000 {
                acc +=
                    sylva::models::feric8::forward_dynamics(black_box(&q), black_box(&q), &tau)[4];
            }
            black_box(acc)
        })
    });
    g.finish();

    // real-time factor from the median of timed runs
    let rtf = |run: &mut dyn FnMut()| {
        let mut t: Vec<f64> = (0..21)
            .map(|_| {
                let s = Instant::now();
                run();
                s.elapsed().as_secs_f64()
            })
            .collect();
        t.sort_by(f64::total_cmp);
        1.0 / t[t.len() / 2]
    };
    let mut ctl = setup.controller.clone();
    let mut sys = MechanicalSystem::new(model, &mut ctl);
    let dyn_rtf = rtf(&mut || {
        black_box(one_second(&mut sys, &x0).expect("stable"));
    });
    let mut ctl = setup.controller.clone();
    let mut sys = FixedSystem::<Feric8, 8>::new(&Feric8, &mut ctl);
    let fixed_rtf = rtf(&mut || {
        black_box(one_second(&mut sys, &x0).expect("stable"));
    });
    println!(
        "real-time factor, feric8 RK4 at 1 kHz: dyn-model {dyn_rtf:.0}x, fixed-model {fixed_rtf:.0}x"
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
