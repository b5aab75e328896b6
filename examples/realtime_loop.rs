//! A 1 kHz control loop on the generated FERIC model: PD + gravity
//! compensation of swing, boom and stick, with the simulated machine (tyre
//! springs, passive Hooke joint) integrated by RK4 on the same model. Reports
//! the latency percentiles of each step over 10⁶ steps (1000 s of machine
//! time).
//!
//! ```text
//! cargo run --release --example realtime_loop              # as fast as possible
//! taskset -c 1 cargo run --release --example realtime_loop # pinned: steadier tails
//! cargo run --release --example realtime_loop -- --steps 100000 --paced
//! ```
//!
//! `--paced` waits for each 1 ms tick (spinning on the clock) like a real
//! controller, and also reports how late the ticks started. The per-step
//! path allocates nothing and takes no locks: the latency log is allocated
//! before the loop.

use std::hint::black_box;
use std::time::{Duration, Instant};
use sylva::models::feric8::{self, Feric8};
use sylva::{FixedModel, Role};

const N: usize = feric8::DOF;
const DT: f64 = 1e-3;

/// The controller: τ = G(q) + Kp (q_ref − q) − Kd q̇ on actuated
/// coordinates, 0 elsewhere (tyres and the Hooke joint are not driven).
struct Controller {
    kp: [f64; N],
    kd: [f64; N],
}

impl Controller {
    /// Gains for a 1.5 Hz, 0.9-damped response of each actuated joint
    /// alone, from the diagonal of M at the home pose.
    fn new() -> Self {
        let m = feric8::mass_matrix(&[0.0; N]);
        let (w, zeta) = (2.0 * std::f64::consts::PI * 1.5, 0.9);
        let mut c = Controller {
            kp: [0.0; N],
            kd: [0.0; N],
        };
        for (i, coord) in feric8::COORDINATES.iter().enumerate() {
            if coord.role == Role::Actuated {
                c.kp[i] = w * w * m[i][i];
                c.kd[i] = 2.0 * zeta * w * m[i][i];
            }
        }
        c
    }

    #[inline]
    fn torque(&self, q: &[f64; N], qd: &[f64; N], q_ref: &[f64; N]) -> [f64; N] {
        let g = feric8::gravity(q);
        let mut tau = [0.0; N];
        for i in 0..N {
            if self.kp[i] != 0.0 {
                tau[i] = g[i] + self.kp[i] * (q_ref[i] - q[i]) - self.kd[i] * qd[i];
            }
        }
        tau
    }
}

/// One RK4 step of the machine under constant τ.
#[inline]
fn rk4(q: &mut [f64; N], qd: &mut [f64; N], tau: &[f64; N]) {
    let f = |q: &[f64; N], qd: &[f64; N]| Feric8.forward_dynamics(q, qd, tau);
    let add = |a: &[f64; N], b: &[f64; N], h: f64| -> [f64; N] {
        let mut r = *a;
        for i in 0..N {
            r[i] += h * b[i];
        }
        r
    };
    let k1v = *qd;
    let k1a = f(q, qd);
    let (q2, v2) = (add(q, &k1v, DT / 2.0), add(qd, &k1a, DT / 2.0));
    let k2a = f(&q2, &v2);
    let (q3, v3) = (add(q, &v2, DT / 2.0), add(qd, &k2a, DT / 2.0));
    let k3a = f(&q3, &v3);
    let (q4, v4) = (add(q, &v3, DT), add(qd, &k3a, DT));
    let k4a = f(&q4, &v4);
    for i in 0..N {
        q[i] += DT / 6.0 * (k1v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
        qd[i] += DT / 6.0 * (k1a[i] + 2.0 * k2a[i] + 2.0 * k3a[i] + k4a[i]);
    }
}

/// Indices of swing, boom and stick (looked up once, not per step).
fn arm() -> [usize; 3] {
    ["swing", "boom", "stick"].map(|name| {
        feric8::COORDINATES
            .iter()
            .position(|c| c.name == name)
            .expect("feric8 has swing, boom and stick")
    })
}

/// Set point at time t: slow sweeps of swing, boom and stick (a working
/// cycle; steps would make the passive head swing wildly).
#[inline]
fn reference(t: f64, [sw, bo, st]: [usize; 3]) -> [f64; N] {
    let mut r = [0.0; N];
    let w = |hz: f64| (2.0 * std::f64::consts::PI * hz * t).sin();
    r[sw] = 0.6 * w(0.02);
    r[bo] = 0.15 * w(0.05);
    r[st] = -0.2 * w(0.07);
    r
}

/// Percentiles of a latency log (ns), sorted in place.
fn report(name: &str, log: &mut [u32]) {
    log.sort_unstable();
    let at = |p: f64| log[((log.len() as f64 - 1.0) * p).round() as usize];
    println!(
        "{name:<34} p50 {:>7} ns  p99 {:>7} ns  p99.9 {:>7} ns  max {:>8} ns",
        at(0.5),
        at(0.99),
        at(0.999),
        log[log.len() - 1]
    );
}

fn main() {
    let mut steps = 1_000_000usize;
    let mut paced = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--paced" => paced = true,
            "--steps" => match args.next().and_then(|s| s.parse().ok()) {
                Some(n) if n > 0 => steps = n,
                _ => {
                    eprintln!("error: --steps needs a positive whole number, e.g. --steps 100000");
                    std::process::exit(2);
                }
            },
            other => {
                eprintln!("error: unknown argument `{other}`; use --steps N and/or --paced");
                std::process::exit(2);
            }
        }
    }
    let ctl = Controller::new();
    let arm = arm();
    let (mut q, mut qd) = ([0.0; N], [0.0; N]);
    // allocated once, before the loop
    let mut ctl_log = vec![0u32; steps];
    let mut step_log = vec![0u32; steps];
    let mut late_log = vec![0u32; if paced { steps } else { 1 }];
    let ns = |d: Duration| u32::try_from(d.as_nanos()).unwrap_or(u32::MAX);
    // cost of reading the clock twice, measured the same way
    let mut clock_log = vec![0u32; 10_000];
    for c in clock_log.iter_mut() {
        let t0 = Instant::now();
        *c = ns(black_box(Instant::now()) - t0);
    }
    let mut worst_err = 0.0f64;
    let start = Instant::now();
    for k in 0..steps {
        if paced {
            let tick = start + Duration::from_micros(k as u64 * 1000);
            while Instant::now() < tick {
                std::hint::spin_loop();
            }
            late_log[k] = ns(Instant::now().saturating_duration_since(tick));
        }
        let t = k as f64 * DT;
        let q_ref = reference(t, arm);
        let t0 = Instant::now();
        let tau = ctl.torque(black_box(&q), black_box(&qd), &q_ref);
        let t1 = Instant::now();
        rk4(&mut q, &mut qd, &tau);
        let t2 = Instant::now();
        ctl_log[k] = ns(t1 - t0);
        step_log[k] = ns(t2 - t0);
        for i in 0..N {
            if t > 5.0 && ctl.kp[i] != 0.0 {
                worst_err = worst_err.max((q_ref[i] - q[i]).abs());
            }
        }
    }
    let wall = start.elapsed();
    println!(
        "feric8, {steps} steps of {} ms ({:.0} s of machine time) in {:.2} s: {:.0}x real time{}",
        DT * 1e3,
        steps as f64 * DT,
        wall.as_secs_f64(),
        steps as f64 * DT / wall.as_secs_f64(),
        if paced { " (paced at 1 kHz)" } else { "" }
    );
    report("controller (G + PD)", &mut ctl_log);
    report("controller + plant (RK4, 4 x FD)", &mut step_log);
    report("clock read (subtract from above)", &mut clock_log);
    if paced {
        report("tick start lateness", &mut late_log);
    }
    println!(
        "largest tracking error after 5 s: {:.4} rad; final q = {:?}",
        worst_err,
        q.map(|x| (x * 1e4).round() / 1e4)
    );
}
