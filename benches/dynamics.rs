//! Generated vs interpreted dynamics of the FERIC models.
//!
//! `cargo bench --bench dynamics` (a few minutes on 2 cores). One group per
//! function (M, V, G, τ, forward dynamics); in each, three ways of evaluating
//! it on feric8, feric5 and feric3:
//!
//! - `generated`: the free functions on stack arrays (`models::feric8::inverse_dynamics`),
//! - `generated-dyn`: the same code behind `&dyn Model` with slices,
//! - `interpreted`: `InterpretedModel::from_file("model/feric.toml", …)` through
//!   `Model` (the same Newton–Euler recursion on f64), into preallocated slices.
//!
//! Inputs cycle through 64 random states so that branch predictors and caches
//! do not learn a single input; results go through `black_box` (criterion's
//! `iter` black-boxes the returned arrays of the generated functions).
//!
//! Time is the CPU time of the benchmark thread (Linux
//! `CLOCK_THREAD_CPUTIME_ID`): for this single-threaded code it equals wall
//! time on an idle machine, and it does not count the time the thread waits
//! while other processes run, so numbers stay meaningful on a busy machine.
//! `SYLVA_BENCH_WALL=1 cargo bench --bench dynamics` measures wall time
//! instead (always used off Linux). Medians are in
//! `target/criterion/<group>/<way>/<model>/new/estimates.json`.

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{BenchmarkId, Criterion};
use std::hint::black_box;
use std::time::Duration;
use sylva::models::{feric3, feric5, feric8};
use sylva::{FixedModel, InterpretedModel, Model};

/// Number of distinct input states cycled through.
const STATES: usize = 64;

/// One input state.
struct State<const N: usize> {
    q: [f64; N],
    qd: [f64; N],
    qdd: [f64; N],
    tau: [f64; N],
}

/// SplitMix64 mapped to [-1, 1): reproducible and dependency-free.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Random states in the working range: ±0.5 rad (±0.05 m for prismatic
/// coordinates), ±1 rad/s, ±2 rad/s²; τ = inverse dynamics of the state, so
/// forward dynamics sees realistic forces.
fn states<const N: usize, T: FixedModel<N>>(model: &T, seed: u64) -> Vec<State<N>> {
    let mut rng = Rng(seed);
    (0..STATES)
        .map(|_| {
            let mut q = [0.0; N];
            for (x, c) in q.iter_mut().zip(T::COORDINATES) {
                let range = match c.joint {
                    sylva::JointType::Revolute => 0.5,
                    sylva::JointType::Prismatic => 0.05,
                };
                *x = range * rng.uniform();
            }
            let qd = [(); N].map(|_| rng.uniform());
            let qdd = [(); N].map(|_| 2.0 * rng.uniform());
            let tau = model.inverse_dynamics(&q, &qd, &qdd);
            State { q, qd, qdd, tau }
        })
        .collect()
}

/// Benchmarks one model: the generated functions, the same behind `dyn Model`,
/// and the interpreted model.
fn bench_model<const N: usize, T: FixedModel<N>, M: Measurement>(
    c: &mut Criterion<M>,
    model: T,
    seed: u64,
) {
    let name = T::NAME;
    let st = states(&model, seed);
    let dynamic: &dyn Model = sylva::builtin(name).expect("built-in model");
    let interp = InterpretedModel::from_file("model/feric.toml", Some(name))
        .unwrap_or_else(|e| panic!("model/feric.toml: {e}"));
    assert_eq!(
        interp.dof(),
        N,
        "{name}: interpreted and generated DOF differ"
    );
    let ways: [(&str, &dyn Model); 2] = [("generated-dyn", dynamic), ("interpreted", &interp)];

    // Cycles through the states; `$f` evaluates one.
    macro_rules! cycle {
        ($b:expr, |$s:ident| $f:expr) => {{
            let mut i = 0usize;
            $b.iter(|| {
                let $s = &st[i % STATES];
                i = i.wrapping_add(1);
                $f
            })
        }};
    }

    let mut out = vec![0.0; N * N];
    let mut g = c.benchmark_group("mass_matrix");
    g.bench_function(BenchmarkId::new("generated", name), |b| {
        cycle!(b, |s| model.mass_matrix(black_box(&s.q)))
    });
    for (way, m) in ways {
        g.bench_function(BenchmarkId::new(way, name), |b| {
            cycle!(b, |s| {
                m.mass_matrix(black_box(&s.q), &mut out).expect("dims");
                black_box(&out);
            })
        });
    }
    g.finish();

    let mut out = vec![0.0; N];
    let mut g = c.benchmark_group("coriolis");
    g.bench_function(BenchmarkId::new("generated", name), |b| {
        cycle!(b, |s| model.coriolis(black_box(&s.q), black_box(&s.qd)))
    });
    for (way, m) in ways {
        g.bench_function(BenchmarkId::new(way, name), |b| {
            cycle!(b, |s| {
                m.coriolis(black_box(&s.q), black_box(&s.qd), &mut out)
                    .expect("dims");
                black_box(&out);
            })
        });
    }
    g.finish();

    let mut g = c.benchmark_group("gravity");
    g.bench_function(BenchmarkId::new("generated", name), |b| {
        cycle!(b, |s| model.gravity(black_box(&s.q)))
    });
    for (way, m) in ways {
        g.bench_function(BenchmarkId::new(way, name), |b| {
            cycle!(b, |s| {
                m.gravity(black_box(&s.q), &mut out).expect("dims");
                black_box(&out);
            })
        });
    }
    g.finish();

    let mut g = c.benchmark_group("inverse_dynamics");
    g.bench_function(BenchmarkId::new("generated", name), |b| {
        cycle!(b, |s| model.inverse_dynamics(
            black_box(&s.q),
            black_box(&s.qd),
            black_box(&s.qdd)
        ))
    });
    for (way, m) in ways {
        g.bench_function(BenchmarkId::new(way, name), |b| {
            cycle!(b, |s| {
                m.inverse_dynamics(
                    black_box(&s.q),
                    black_box(&s.qd),
                    black_box(&s.qdd),
                    &mut out,
                )
                .expect("dims");
                black_box(&out);
            })
        });
    }
    g.finish();

    let mut g = c.benchmark_group("forward_dynamics");
    g.bench_function(BenchmarkId::new("generated", name), |b| {
        cycle!(b, |s| model.forward_dynamics(
            black_box(&s.q),
            black_box(&s.qd),
            black_box(&s.tau)
        ))
    });
    for (way, m) in ways {
        g.bench_function(BenchmarkId::new(way, name), |b| {
            cycle!(b, |s| {
                m.forward_dynamics(
                    black_box(&s.q),
                    black_box(&s.qd),
                    black_box(&s.tau),
                    &mut out,
                )
                .expect("dims");
                black_box(&out);
            })
        });
    }
    g.finish();
}

fn dynamics<M: Measurement>(c: &mut Criterion<M>) {
    bench_model(c, feric8::Feric8, 8);
    bench_model(c, feric5::Feric5, 5);
    bench_model(c, feric3::Feric3, 3);
}

/// CPU time consumed by the calling thread, in criterion's duration units.
#[cfg(target_os = "linux")]
struct ThreadCpuTime(WallTime);

#[cfg(target_os = "linux")]
fn thread_cpu_now() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant
    // every Linux kernel since 2.6.12 supports.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

#[cfg(target_os = "linux")]
impl Measurement for ThreadCpuTime {
    type Intermediate = Duration;
    type Value = Duration;
    fn start(&self) -> Duration {
        thread_cpu_now()
    }
    fn end(&self, start: Duration) -> Duration {
        thread_cpu_now().saturating_sub(start)
    }
    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }
    fn zero(&self) -> Duration {
        Duration::ZERO
    }
    fn to_f64(&self, v: &Duration) -> f64 {
        v.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        // same units (ns) as wall time
        self.0.formatter()
    }
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(2))
        .sample_size(30)
}

fn main() {
    let wall = cfg!(not(target_os = "linux")) || std::env::var_os("SYLVA_BENCH_WALL").is_some();
    if wall {
        let mut c = config().configure_from_args();
        dynamics(&mut c);
        c.final_summary();
    } else {
        #[cfg(target_os = "linux")]
        {
            let mut c = config()
                .with_measurement(ThreadCpuTime(WallTime))
                .configure_from_args();
            dynamics(&mut c);
            c.final_summary();
        }
    }
}
