//! The crane masses of model/feric.toml are calibrated to the reference
//! paper's Table II: its controller gains are k_p = (2πν)² m_ii and
//! k_v = 4πζν m_ii (Eq. 37a, b) with m_ii the diagonal of the mass matrix at
//! the initial pose q = 0. The generated mass matrix must reproduce those
//! m_ii within 5 %.

use sylva::models::{feric3, feric5, feric8};

/// Table II of the paper: swing, boom, stick.
const NU_HZ: [f64; 3] = [0.15, 0.34, 0.34];
const ZETA: [f64; 3] = [1.0, 1.0, 1.0];
const KP: [f64; 3] = [93997.0, 564595.0, 173207.0];
const KV: [f64; 3] = [199469.0, 528577.0, 162158.0];
const NAMES: [&str; 3] = ["swing", "boom", "stick"];

fn index(coords: &[sylva::Coordinate<'static>], name: &str) -> usize {
    coords
        .iter()
        .position(|c| c.name == name)
        .expect("coordinate")
}

fn diagonal_feric8() -> [f64; 3] {
    let m = feric8::mass_matrix(&[0.0; 8]);
    NAMES.map(|n| {
        let i = index(&feric8::COORDINATES, n);
        m[i][i]
    })
}

#[test]
fn mass_matrix_diagonal_matches_table_ii_gains() {
    let m = diagonal_feric8();
    for k in 0..3 {
        let w = 2.0 * std::f64::consts::PI * NU_HZ[k];
        let target = KP[k] / (w * w); // Eq. 37a
        let err = m[k] / target - 1.0;
        assert!(
            err.abs() <= 0.05,
            "M_{0},{0} = {1:.0} kg·m², Table II implies {target:.0} ({2:+.1} %)",
            NAMES[k],
            m[k],
            100.0 * err
        );
    }
}

#[test]
fn velocity_gains_are_consistent_with_the_model() {
    let m = diagonal_feric8();
    for k in 0..3 {
        let kv = 4.0 * std::f64::consts::PI * ZETA[k] * NU_HZ[k] * m[k]; // Eq. 37b
        let err = kv / KV[k] - 1.0;
        assert!(
            err.abs() <= 0.05,
            "{}: k_v = {kv:.0} vs Table II {} ({:+.1} %)",
            NAMES[k],
            KV[k],
            100.0 * err
        );
    }
}

/// Locking the base or the Hooke joint does not change a diagonal element
/// at the same pose, so all three models share the calibration.
#[test]
fn reduced_models_share_the_calibrated_diagonal() {
    let m8 = diagonal_feric8();
    let m5 = feric5::mass_matrix(&[0.0; 5]);
    let m3 = feric3::mass_matrix(&[0.0; 3]);
    for k in 0..3 {
        let (i5, i3) = (
            index(&feric5::COORDINATES, NAMES[k]),
            index(&feric3::COORDINATES, NAMES[k]),
        );
        assert!((m5[i5][i5] - m8[k]).abs() <= 1e-9 * m8[k]);
        assert!((m3[i3][i3] - m8[k]).abs() <= 1e-9 * m8[k]);
    }
}
