//! Every generated function of every built-in model, called directly on
//! stack arrays (no trait objects, no slices).
//!
//! `cargo bench --bench generated` (about a minute per model on 2 cores);
//! `benches/compare/run.sh` runs it pinned to one core next to Pinocchio.
//! Filter with criterion's usual argument, e.g.
//! `cargo bench --bench generated -- generated_feric8/`.
//!
//! `generated_<model>_lanes` times `forward_dynamics_lanes` and
//! `inverse_dynamics_lanes` on 4 and 8
//! states per call (criterion also prints states per second).
//!
//! Inputs cycle through 1024 states drawn like the Pinocchio benchmark's
//! (uniform in [−1, 1] for q, q̇, q̈; τ = inverse dynamics of the state), so
//! branch predictors and caches do not learn a single input. Medians are in
//! `target/criterion/generated_<model>/<function>/new/estimates.json`.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;
use sylva::models::{feric3, feric5, feric8};

/// Number of distinct input states (a power of two).
const STATES: usize = 1024;

/// SplitMix64 mapped to [−1, 1): reproducible and dependency-free.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 * 2.0 - 1.0
    }
}

/// One input state.
struct State<const N: usize> {
    q: [f64; N],
    qd: [f64; N],
    qdd: [f64; N],
    tau: [f64; N],
}

/// Benchmarks every generated function of one model module.
macro_rules! bench_module {
    ($c:expr, $m:ident, $seed:expr) => {{
        const N: usize = $m::DOF;
        let mut rng = Rng($seed);
        let st: Vec<State<N>> = (0..STATES)
            .map(|_| {
                let q = [(); N].map(|_| rng.uniform());
                let qd = [(); N].map(|_| rng.uniform());
                let qdd = [(); N].map(|_| rng.uniform());
                let tau = $m::inverse_dynamics(&q, &qd, &qdd);
                State { q, qd, qdd, tau }
            })
            .collect();
        let mut g = $c.benchmark_group(concat!("generated_", stringify!($m)));
        // Cycles through the states; `$f` evaluates one.
        macro_rules! run {
            ($name:expr, |$s:ident| $f:expr) => {
                g.bench_function($name, |b| {
                    let mut i = 0usize;
                    b.iter(|| {
                        let $s = &st[i & (STATES - 1)];
                        i = i.wrapping_add(1);
                        $f
                    })
                });
            };
        }
        run!("inverse_dynamics", |s| $m::inverse_dynamics(
            black_box(&s.q),
            black_box(&s.qd),
            black_box(&s.qdd)
        ));
        run!("mass_matrix", |s| $m::mass_matrix(black_box(&s.q)));
        run!("gravity", |s| $m::gravity(black_box(&s.q)));
        run!("coriolis", |s| $m::coriolis(
            black_box(&s.q),
            black_box(&s.qd)
        ));
        run!("joint_forces", |s| $m::joint_forces(
            black_box(&s.q),
            black_box(&s.qd)
        ));
        run!("bias", |s| $m::bias(black_box(&s.q), black_box(&s.qd)));
        run!("forward_dynamics", |s| $m::forward_dynamics(
            black_box(&s.q),
            black_box(&s.qd),
            black_box(&s.tau)
        ));
        run!("mass_matrix_inverse", |s| $m::mass_matrix_inverse(
            black_box(&s.q)
        ));
        run!("inverse_dynamics_derivatives", |s| {
            $m::inverse_dynamics_derivatives(black_box(&s.q), black_box(&s.qd), black_box(&s.qdd))
        });
        run!("end_point", |s| $m::end_point(black_box(&s.q)));
        run!("end_point_jacobian", |s| $m::end_point_jacobian(black_box(
            &s.q
        )));
        run!("link_frames", |s| $m::link_frames(black_box(&s.q)));
        g.finish();
        // several states per call, one per SIMD lane: criterion reports
        // the time per call and the states per second
        let mut g = $c.benchmark_group(concat!("generated_", stringify!($m), "_lanes"));
        macro_rules! lanes {
            ($l:expr) => {{
                let wide: Vec<[[sylva::Lanes<$l>; N]; 3]> = (0..STATES / $l)
                    .map(|k| {
                        let mut x = [[sylva::Lanes::<$l>::splat(0.0); N]; 3];
                        for l in 0..$l {
                            let s = &st[k * $l + l];
                            for (x, v) in x.iter_mut().zip([&s.q, &s.qd, &s.tau]) {
                                sylva::Lanes::set_lane(x, l, v);
                            }
                        }
                        x
                    })
                    .collect();
                g.throughput(criterion::Throughput::Elements($l));
                g.bench_function(concat!("forward_dynamics_lanes_x", $l), |b| {
                    let mut i = 0usize;
                    b.iter(|| {
                        let [q, qd, tau] = &wide[i % wide.len()];
                        i = i.wrapping_add(1);
                        $m::forward_dynamics_lanes(black_box(q), black_box(qd), black_box(tau))
                    })
                });
                // the third input as q̈ (any values do)
                g.bench_function(concat!("inverse_dynamics_lanes_x", $l), |b| {
                    let mut i = 0usize;
                    b.iter(|| {
                        let [q, qd, qdd] = &wide[i % wide.len()];
                        i = i.wrapping_add(1);
                        $m::inverse_dynamics_lanes(black_box(q), black_box(qd), black_box(qdd))
                    })
                });
            }};
        }
        lanes!(4);
        lanes!(8);
        g.finish();
    }};
}

fn generated(c: &mut Criterion) {
    bench_module!(c, feric8, 8);
    bench_module!(c, feric5, 5);
    bench_module!(c, feric3, 3);
}

/// The floor set by trigonometry: seven `sin_cos` (feric8 has seven revolute joints).
fn trig(c: &mut Criterion) {
    let mut rng = Rng(7);
    let xs: Vec<[f64; 7]> = (0..STATES)
        .map(|_| [(); 7].map(|_| rng.uniform()))
        .collect();
    let mut g = c.benchmark_group("trig");
    g.bench_function("std_sin_cos_x7", |b| {
        let mut i = 0usize;
        b.iter(|| {
            let x = black_box(&xs[i & (STATES - 1)]);
            i = i.wrapping_add(1);
            x.map(f64::sin_cos)
        })
    });
    g.bench_function("sylva_sin_cos_x7", |b| {
        let mut i = 0usize;
        b.iter(|| {
            let x = black_box(&xs[i & (STATES - 1)]);
            i = i.wrapping_add(1);
            x.map(sylva::math::sin_cos)
        })
    });
    g.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(40)
}

criterion_group! {
    name = benches;
    config = config();
    targets = generated, trig
}
criterion_main!(benches);
