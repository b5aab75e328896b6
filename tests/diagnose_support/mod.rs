//! Synthetic recordings for the diagnosis tests: a truth machine (the
//! nominal one plus a hidden effect) driven by a PD controller through a
//! multi-sine excitation, integrated with RK4, sampled with noise.

#![allow(dead_code)]

use sylva_codegen::{Dynamics, Machine, Role};

/// Seeded normal samples (xorshift + Box–Muller), no dependency needed.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E3779B97F4A7C15) | 1)
    }
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    pub fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

pub fn feric() -> Machine {
    sylva_codegen::load_machine(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/model/feric.toml"
    )))
    .expect("feric parses")
}

/// A generalized force from (q, q̇).
pub type Disturbance = fn(&[f64], &[f64]) -> Vec<f64>;

/// Recording settings.
pub struct Record {
    pub seconds: f64,
    pub rate: f64,
    pub step: f64,
    /// σ of angle noise (rad; m for prismatic).
    pub q_noise: f64,
    /// σ of torque noise relative to each actuated joint's torque RMS.
    pub tau_noise_rel: f64,
    pub seed: u64,
    /// Excitation amplitude per actuated joint, rad.
    pub amplitude: f64,
    /// Also write exact qd.* and qdd.* columns (for checking differentiation).
    pub exact_derivatives: bool,
    /// Generalized force the truth feels on top of the recorded torques
    /// (an effect no TOML can hold), from (q, q̇).
    pub disturbance: Option<Disturbance>,
}

impl Default for Record {
    fn default() -> Self {
        Record {
            seconds: 30.0,
            rate: 100.0,
            step: 0.002,
            q_noise: 2e-5,
            tau_noise_rel: 0.002,
            seed: 1,
            amplitude: 0.12,
            exact_derivatives: false,
            disturbance: None,
        }
    }
}

/// Simulates `truth` and returns CSV text with t, q.*, tau.* (actuated).
pub fn record(truth: &Machine, r: &Record) -> String {
    let d = Dynamics::new(truth.clone());
    let n = d.dof();
    let free = d.free().to_vec();
    let names: Vec<String> = free.iter().map(|&i| truth.joints[i].name.clone()).collect();
    let actuated: Vec<bool> = free
        .iter()
        .map(|&i| matches!(truth.joints[i].role, Role::Actuated))
        .collect();
    let zeros = vec![0.0; n];
    let m0 = d.mass_matrix(&zeros);
    // excitation: a few incommensurate sines per actuated joint, starting at rest
    let freqs = [0.05, 0.09, 0.14, 0.21];
    let reference = |c: usize, t: f64| -> (f64, f64) {
        // smoothly faded in over 3 s (C² "smootherstep"), so torques have no kinks
        let x = (t / 3.0).min(1.0);
        let ramp = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
        let dramp = if x < 1.0 {
            30.0 * x * x * (1.0 - x) * (1.0 - x) / 3.0
        } else {
            0.0
        };
        let mut p = 0.0;
        let mut v = 0.0;
        for (k, f) in freqs.iter().enumerate() {
            let w = 2.0 * std::f64::consts::PI * f * (1.0 + 0.13 * c as f64);
            let a = r.amplitude / (k + 1) as f64;
            p += ramp * a * (w * t).sin();
            v += ramp * a * w * (w * t).cos() + dramp * a * (w * t).sin();
        }
        (p, v)
    };
    let torque = |t: f64, q: &[f64], qd: &[f64]| -> Vec<f64> {
        let g = d.gravity(q);
        (0..n)
            .map(|c| {
                if !actuated[c] {
                    return 0.0;
                }
                let (p, v) = reference(c, t);
                let m = m0[c][c];
                let w = 2.0 * std::f64::consts::PI * 1.0;
                m * w * w * (p - q[c]) + 2.0 * m * w * (v - qd[c]) + g[c]
            })
            .collect()
    };
    let mut rng = Rng::new(r.seed);
    let mut q = zeros.clone();
    let mut qd = zeros.clone();
    let mut t = 0.0;
    let h = r.step;
    let every = ((1.0 / r.rate) / h).round().max(1.0) as usize;
    let steps = (r.seconds / h).round() as usize;
    type Row = (f64, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);
    let mut rows: Vec<Row> = Vec::new();
    for s in 0..=steps {
        let tau = torque(t, &q, &qd);
        if s % every == 0 {
            let mut felt = tau.clone();
            if let Some(extra) = r.disturbance {
                for (t, e) in felt.iter_mut().zip(extra(&q, &qd)) {
                    *t += e;
                }
            }
            let qdd = d.forward_dynamics(&q, &qd, &felt);
            rows.push((t, q.clone(), tau.clone(), qd.clone(), qdd));
        }
        // RK4 with the controller evaluated at every stage (continuous-time
        // control: a zero-order hold would make q̈ a saw-tooth between samples)
        let f = |tt: f64, q: &[f64], qd: &[f64]| {
            let mut tau = torque(tt, q, qd);
            if let Some(extra) = r.disturbance {
                for (t, e) in tau.iter_mut().zip(extra(q, qd)) {
                    *t += e;
                }
            }
            d.forward_dynamics(q, qd, &tau)
        };
        let k1v = f(t, &q, &qd);
        let q2: Vec<f64> = (0..n).map(|i| q[i] + 0.5 * h * qd[i]).collect();
        let v2: Vec<f64> = (0..n).map(|i| qd[i] + 0.5 * h * k1v[i]).collect();
        let k2v = f(t + 0.5 * h, &q2, &v2);
        let q3: Vec<f64> = (0..n).map(|i| q[i] + 0.5 * h * v2[i]).collect();
        let v3: Vec<f64> = (0..n).map(|i| qd[i] + 0.5 * h * k2v[i]).collect();
        let k3v = f(t + 0.5 * h, &q3, &v3);
        let q4: Vec<f64> = (0..n).map(|i| q[i] + h * v3[i]).collect();
        let v4: Vec<f64> = (0..n).map(|i| qd[i] + h * k3v[i]).collect();
        let k4v = f(t + h, &q4, &v4);
        for i in 0..n {
            q[i] += h / 6.0 * (qd[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            qd[i] += h / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
        t += h;
    }
    // torque noise relative to each joint's RMS torque
    let tau_rms: Vec<f64> = (0..n)
        .map(|c| (rows.iter().map(|r| r.2[c] * r.2[c]).sum::<f64>() / rows.len() as f64).sqrt())
        .collect();
    let mut csv = String::from("t");
    for nm in &names {
        csv += &format!(",q.{nm}");
    }
    for (c, nm) in names.iter().enumerate() {
        if actuated[c] {
            csv += &format!(",tau.{nm}");
        }
    }
    if r.exact_derivatives {
        for nm in &names {
            csv += &format!(",qd.{nm},qdd.{nm}");
        }
    }
    csv.push('\n');
    for (t, q, tau, qdv, qddv) in &rows {
        csv += &format!("{t:.6}");
        for qc in q.iter() {
            csv += &format!(",{:.9e}", qc + r.q_noise * rng.normal());
        }
        for c in 0..n {
            if actuated[c] {
                csv += &format!(
                    ",{:.9e}",
                    tau[c] + r.tau_noise_rel * tau_rms[c] * rng.normal()
                );
            }
        }
        if r.exact_derivatives {
            for c in 0..n {
                csv += &format!(",{:.9e},{:.9e}", qdv[c], qddv[c]);
            }
        }
        csv.push('\n');
    }
    csv
}
