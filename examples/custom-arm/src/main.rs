//! Embedding your own machine: `build.rs` turns `machine.toml` into Rust at
//! build time and this crate includes it. The program holds the loader crane
//! at a target pose with a gravity-compensated PD controller, integrating the
//! generated forward dynamics with semi-implicit Euler.

use sylva::FixedModel;

/// The generated model(s): one module per machine and variant in the TOML.
#[allow(dead_code)]
mod models {
    include!(concat!(env!("OUT_DIR"), "/sylva_models.rs"));
}

use models::loader3::{self, Loader3};

/// Time step, s.
const DT: f64 = 1e-3;
/// Simulated steps (1 s).
const STEPS: usize = 1000;

/// PD gains (kp, kd) per coordinate for a critically damped response at
/// `freq_hz`, scaled by the diagonal of M at `q`.
fn gains(q: &[f64; 3], freq_hz: f64) -> ([f64; 3], [f64; 3]) {
    let m = loader3::mass_matrix(q);
    let w = 2.0 * std::f64::consts::PI * freq_hz;
    let kp = [0, 1, 2].map(|i| w * w * m[i][i]);
    let kd = [0, 1, 2].map(|i| 2.0 * w * m[i][i]);
    (kp, kd)
}

/// Runs the hold from `q0` (at rest) towards `target` and returns the final state.
fn hold(q0: [f64; 3], target: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let (kp, kd) = gains(&target, 2.0);
    let (mut q, mut qd) = (q0, [0.0; 3]);
    for _ in 0..STEPS {
        // τ = G(q) + Kp (q* − q) − Kd q̇; friction is left for the feedback to fight.
        let g = Loader3.gravity(&q);
        let tau = [0, 1, 2].map(|i| g[i] + kp[i] * (target[i] - q[i]) - kd[i] * qd[i]);
        let qdd = Loader3.forward_dynamics(&q, &qd, &tau);
        for i in 0..3 {
            qd[i] += DT * qdd[i];
            q[i] += DT * qd[i];
        }
    }
    (q, qd)
}

fn main() {
    let start = [0.0, 0.1, 0.2];
    let target = [0.8, 0.6, 1.8];
    let (q, qd) = hold(start, target);
    println!(
        "{} ({} DOF): PD hold for {STEPS} steps of {DT} s",
        loader3::NAME,
        loader3::DOF
    );
    for (i, c) in loader3::COORDINATES.iter().enumerate() {
        let unit = match c.joint {
            sylva::JointType::Revolute => "rad",
            sylva::JointType::Prismatic => "m",
        };
        println!(
            "  {:<10} target {:>6.3} {unit:<3}  final {:>9.6}  error {:>10.3e}  rate {:>10.3e}",
            c.name,
            target[i],
            q[i],
            target[i] - q[i],
            qd[i]
        );
    }
    let worst = (0..3).map(|i| (target[i] - q[i]).abs()).fold(0.0, f64::max);
    println!("final error (max over coordinates): {worst:.3e}");
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = 9.80665;
    // Masses and lever arms from machine.toml.
    const M_BOOM: f64 = 350.0;
    const M_INNER: f64 = 150.0;
    const M_LOAD: f64 = 250.0;
    const BOOM_COM: f64 = 1.4;
    const INNER_ROOT: f64 = 1.2;
    const INNER_COM: f64 = 1.3;
    const LOAD_COM: f64 = 2.7;

    fn poses() -> Vec<[f64; 3]> {
        let mut v = Vec::new();
        for slew in [-2.0, 0.0, 0.7] {
            for luff in [-0.15, 0.0, 0.4, 1.2] {
                for ext in [0.0, 1.1, 2.5] {
                    v.push([slew, luff, ext]);
                }
            }
        }
        v
    }

    #[test]
    fn telescope_gravity_is_m_g_sin_luff() {
        // The telescope axis makes the angle `luff` with the horizontal, so
        // holding the inner section and the load takes (m_inner + m_load) g sin(luff).
        for q in poses() {
            let g = loader3::gravity(&q);
            let hand = (M_INNER + M_LOAD) * G * q[1].sin();
            assert!(
                (g[2] - hand).abs() < 1e-9 * (1.0 + hand.abs()),
                "q = {q:?}: {} vs {hand}",
                g[2]
            );
        }
    }

    #[test]
    fn luff_gravity_is_the_sum_of_moments() {
        // Every centre of mass lies on the boom axis: G_luff = g cos(luff) Σ m x.
        for q in poses() {
            let ext = q[2];
            let moment = M_BOOM * BOOM_COM
                + M_INNER * (INNER_ROOT + ext + INNER_COM)
                + M_LOAD * (INNER_ROOT + ext + LOAD_COM);
            let hand = G * q[1].cos() * moment;
            let g = loader3::gravity(&q);
            assert!(
                (g[1] - hand).abs() < 1e-9 * hand.abs(),
                "q = {q:?}: {} vs {hand}",
                g[1]
            );
            // the slewing axis is vertical: gravity does no work on it
            assert!(g[0].abs() < 1e-9, "G_slew = {} at {q:?}", g[0]);
        }
    }

    #[test]
    fn telescope_inertia_is_the_sliding_mass() {
        // A prismatic joint's own diagonal entry is the mass it moves.
        for q in poses() {
            let m = loader3::mass_matrix(&q);
            assert!(
                (m[2][2] - (M_INNER + M_LOAD)).abs() < 1e-9,
                "M_tt = {} at {q:?}",
                m[2][2]
            );
        }
    }

    #[test]
    fn telescope_friction_is_viscous_plus_smooth_coulomb() {
        for v in [-0.3, -0.004, 0.0, 0.02, 0.5] {
            let f = loader3::joint_forces(&[0.0, 0.3, 1.0], &[0.0, 0.0, v]);
            // viscous 1500 N s/m, Coulomb 400 N smoothed with the default 0.01 m/s
            let hand = 1500.0 * v + 400.0 * (v / 0.01).tanh();
            assert!((f[2] - hand).abs() < 1e-9, "v = {v}: {} vs {hand}", f[2]);
        }
    }

    #[test]
    fn hold_settles_inside_the_friction_band() {
        // Coulomb friction Fc against a spring kp can hold the joint anywhere
        // within |e| <= Fc / kp of the target (the smooth friction used here
        // can only do better); the 2 Hz transient itself is gone after 1 s.
        let target = [0.8, 0.6, 1.8];
        let (kp, _) = gains(&target, 2.0);
        let coulomb = [150.0, 0.0, 400.0];
        let (q, qd) = hold([0.0, 0.1, 0.2], target);
        for i in 0..3 {
            let band = coulomb[i] / kp[i] + 1e-3 * (target[i] - [0.0, 0.1, 0.2][i]).abs();
            let e = (target[i] - q[i]).abs();
            assert!(
                e <= band,
                "coordinate {i}: error {e} outside the band {band}"
            );
            assert!(
                qd[i].abs() < 0.05,
                "coordinate {i} still moving at {}",
                qd[i]
            );
        }
    }
}
