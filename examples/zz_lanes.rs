use std::hint::black_box;
use std::time::Instant;
use sylva::Lanes;
use sylva::models::feric8::{forward_dynamics, forward_dynamics_lanes};

fn state(k: usize) -> ([f64; 8], [f64; 8], [f64; 8]) {
    let f = |i: usize, s: f64| ((i * 7 + k * 13) as f64 * 0.37).sin() * s;
    (
        core::array::from_fn(|i| f(i, 0.5)),
        core::array::from_fn(|i| f(i + 3, 0.3)),
        core::array::from_fn(|i| f(i + 5, 1e4)),
    )
}

fn run<const L: usize>() {
    let mut q = [Lanes::<L>::splat(0.0); 8];
    let mut qd = q;
    let mut tau = q;
    for l in 0..L {
        let (a, b, c) = state(l);
        Lanes::set_lane(&mut q, l, &a);
        Lanes::set_lane(&mut qd, l, &b);
        Lanes::set_lane(&mut tau, l, &c);
    }
    let out = forward_dynamics_lanes(&q, &qd, &tau);
    for l in 0..L {
        let s = forward_dynamics(
            &Lanes::lane(&q, l),
            &Lanes::lane(&qd, l),
            &Lanes::lane(&tau, l),
        );
        let got = Lanes::lane(&out, l);
        assert!(
            s.iter().zip(got).all(|(a, b)| a.to_bits() == b.to_bits()),
            "lane {l}: {s:?} {got:?}"
        );
    }
    let n = 200_000;
    let mut best = f64::MAX;
    for _ in 0..5 {
        let t = Instant::now();
        let mut qq = q;
        for _ in 0..n {
            let a = forward_dynamics_lanes(black_box(&qq), &qd, &tau);
            for i in 0..8 {
                qq[i] = qq[i] + Lanes::splat(1e-9) * a[i];
            }
        }
        black_box(qq);
        best = best.min(t.elapsed().as_secs_f64() * 1e9 / n as f64);
    }
    println!(
        "L={L}: {best:.1} ns per call, {:.1} ns per state",
        best / L as f64
    );
}

fn main() {
    let (q, qd, tau) = state(0);
    let n = 200_000;
    let mut best = f64::MAX;
    for _ in 0..5 {
        let t = Instant::now();
        let mut qq = q;
        for _ in 0..n {
            let a = forward_dynamics(black_box(&qq), &qd, &tau);
            for i in 0..8 {
                qq[i] += 1e-9 * a[i];
            }
        }
        black_box(qq);
        best = best.min(t.elapsed().as_secs_f64() * 1e9 / n as f64);
    }
    println!("scalar: {best:.1} ns per call");
    run::<1>();
    run::<2>();
    run::<4>();
    run::<8>();
}
