//! Linearized modes and the step sizes an explicit integrator tolerates.
//!
//! Around an equilibrium q₀, M(q₀) δq̈ + K δq = 0 with
//! K = ∂(G + F)/∂q (finite differences of gravity plus the joint forces at
//! q̇ = 0), so the natural frequencies are ω² = eig(M⁻¹K). An explicit method
//! is stable only while h λ stays inside its stability region for every
//! eigenvalue λ of the state Jacobian; for RK4 that region reaches
//! h |λ| = 2.785 on the negative real axis and 2√2 = 2.828 on the imaginary
//! axis, hence the bound h < 2.785 / ω_max.

use super::integrate::jacobian_fd;
use super::system::OdeSystem;
use super::{Controller, MechanicalSystem, SimError};
use crate::{DimensionError, Model};
use nalgebra::{Complex, DMatrix};
use serde::Serialize;

/// Where RK4's stability region meets the negative real axis: the real root
/// of x³ − 4x² + 12x − 24 = 0 (|R(−x)| = 1).
pub const RK4_REAL_AXIS_LIMIT: f64 = 2.785_293_563_405_282;

/// Where RK4's stability region meets the imaginary axis: 2√2.
pub const RK4_IMAGINARY_AXIS_LIMIT: f64 = 2.0 * std::f64::consts::SQRT_2;

/// One mode of M⁻¹K.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Mode {
    /// Eigenvalue ω² of M⁻¹K, 1/s² (negative: statically unstable).
    pub omega_squared: f64,
    /// √|ω²|, rad/s.
    pub omega: f64,
    /// ω / 2π, Hz.
    pub frequency_hz: f64,
    /// Coordinate holding the largest share of the mode's potential energy.
    pub dominant: String,
}

/// K = ∂(G + F)/∂q at (q, q̇ = 0) by central differences, plus
/// `extra_diagonal` (for example controller gains) on the diagonal.
pub fn stiffness_matrix(
    model: &dyn Model,
    q: &[f64],
    extra_diagonal: &[f64],
) -> Result<DMatrix<f64>, DimensionError> {
    let n = model.dof();
    crate::check_len("q", q.len(), n)?;
    crate::check_len("extra_diagonal", extra_diagonal.len(), n)?;
    let zero = vec![0.0; n];
    let mut qt = q.to_vec();
    let (mut g, mut f, mut plus, mut minus) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut eval = |qt: &[f64], out: &mut [f64]| -> Result<(), DimensionError> {
        model.gravity(qt, &mut g)?;
        model.joint_forces(qt, &zero, &mut f)?;
        for i in 0..n {
            out[i] = g[i] + f[i];
        }
        Ok(())
    };
    let mut k = DMatrix::zeros(n, n);
    for j in 0..n {
        let h = 1e-6 * q[j].abs().max(1.0);
        qt[j] = q[j] + h;
        eval(&qt, &mut plus)?;
        qt[j] = q[j] - h;
        eval(&qt, &mut minus)?;
        qt[j] = q[j];
        for i in 0..n {
            k[(i, j)] = (plus[i] - minus[i]) / (2.0 * h);
        }
        k[(j, j)] += extra_diagonal[j];
    }
    Ok(k)
}

/// Modes of M(q)⁻¹ K at q, sorted by increasing ω². K is symmetrized; the
/// problem is solved as the symmetric L⁻¹ K L⁻ᵀ with M = L Lᵀ.
pub fn modes(model: &dyn Model, q: &[f64], extra_diagonal: &[f64]) -> Result<Vec<Mode>, String> {
    let n = model.dof();
    let k = stiffness_matrix(model, q, extra_diagonal).map_err(|e| e.to_string())?;
    let mut m = vec![0.0; n * n];
    model.mass_matrix(q, &mut m).map_err(|e| e.to_string())?;
    let m = DMatrix::from_row_slice(n, n, &m);
    let chol = m
        .clone()
        .cholesky()
        .ok_or_else(|| "the mass matrix is not positive definite at this pose".to_string())?;
    let l = chol.l();
    let l_inv = l.clone().try_inverse().ok_or("singular mass matrix")?;
    let ks = (&k + k.transpose()) * 0.5;
    let a = &l_inv * ks * l_inv.transpose();
    let eig = a.symmetric_eigen();
    let mut out: Vec<Mode> = (0..n)
        .map(|c| {
            let w2 = eig.eigenvalues[c];
            // mode shape φ = L⁻ᵀ v; potential-energy share of coordinate i: |φᵢ (K φ)ᵢ|
            let phi = l_inv.transpose() * eig.eigenvectors.column(c);
            let kphi = &k * &phi;
            let dominant = (0..n)
                .max_by(|&a, &b| {
                    (phi[a] * kphi[a])
                        .abs()
                        .total_cmp(&(phi[b] * kphi[b]).abs())
                })
                .unwrap_or(0);
            let omega = w2.abs().sqrt();
            Mode {
                omega_squared: w2,
                omega,
                frequency_hz: omega / (2.0 * std::f64::consts::PI),
                dominant: model
                    .coordinate(dominant)
                    .map(|c| c.name.to_string())
                    .unwrap_or_default(),
            }
        })
        .collect();
    out.sort_by(|a, b| a.omega_squared.total_cmp(&b.omega_squared));
    Ok(out)
}

/// |R(z)| of RK4, R(z) = 1 + z + z²/2 + z³/6 + z⁴/24.
pub fn rk4_amplification(z: Complex<f64>) -> f64 {
    let r = Complex::new(1.0, 0.0) + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0)));
    r.norm()
}

/// Largest h with |R(h λ)| ≤ 1 for every eigenvalue λ with Re λ ≤ 0
/// (eigenvalues with Re λ > 0 grow physically and are skipped, as are
/// λ ≈ 0). Infinite if nothing limits the step.
pub fn rk4_step_limit(eigenvalues: &[Complex<f64>]) -> f64 {
    let mut limit = f64::INFINITY;
    for &lam in eigenvalues {
        let r = lam.norm();
        if r < 1e-9 || lam.re > 1e-9 * r {
            continue;
        }
        // scan |z| up to 3 (the region lies within |z| < 2.9), then bisect
        let n = 3000;
        let mut prev = 0.0;
        let mut found = None;
        for i in 1..=n {
            let s = 3.0 * i as f64 / n as f64;
            if rk4_amplification(lam / r * s) > 1.0 + 1e-12 {
                found = Some((prev, s));
                break;
            }
            prev = s;
        }
        let Some((mut lo, mut hi)) = found else {
            continue;
        };
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if rk4_amplification(lam / r * mid) > 1.0 + 1e-12 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        limit = limit.min(lo / r);
    }
    limit
}

/// Eigenvalues of the state Jacobian ∂f/∂x of a system at (t, x), by
/// forward differences.
pub fn jacobian_eigenvalues<S: OdeSystem + ?Sized>(
    sys: &mut S,
    t: f64,
    x: &[f64],
) -> Result<Vec<Complex<f64>>, SimError> {
    let n = sys.dim();
    let mut f0 = vec![0.0; n];
    sys.derivative(t, x, &mut f0)?;
    let (mut xt, mut ft, mut jac) = (vec![0.0; n], vec![0.0; n], vec![0.0; n * n]);
    jacobian_fd(sys, t, x, &f0, &mut xt, &mut ft, &mut jac)?;
    let j = DMatrix::from_row_slice(n, n, &jac);
    Ok(j.complex_eigenvalues().iter().copied().collect())
}

/// Step-size limits of a scenario's initial state.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stability {
    /// Modes of M⁻¹K at the initial pose, without controller (rad/s).
    pub open_loop_modes: Vec<Mode>,
    /// Highest open-loop natural frequency ω_max, rad/s.
    pub omega_max: f64,
    /// Coordinate dominating that mode.
    pub omega_max_coordinate: String,
    /// RK4 bound 2.785 / ω_max, s.
    pub rk4_bound: f64,
    /// Largest |λ| of the closed-loop state Jacobian (damping and controller
    /// included), 1/s.
    pub jacobian_spectral_radius: f64,
    /// Exact RK4 limit from the closed-loop Jacobian eigenvalues, s.
    pub rk4_limit: f64,
}

/// Computes [`Stability`] for a model driven by `controller` at (q, q̇).
pub fn stability(
    model: &dyn Model,
    controller: &mut dyn Controller,
    t: f64,
    q: &[f64],
    qd: &[f64],
) -> Result<Stability, String> {
    let n = model.dof();
    let modes = modes(model, q, &vec![0.0; n])?;
    let top = modes
        .iter()
        .max_by(|a, b| a.omega.total_cmp(&b.omega))
        .cloned();
    let (omega_max, coord) = top
        .map(|m| (m.omega, m.dominant))
        .unwrap_or((0.0, String::new()));
    let mut sys = MechanicalSystem::new(model, controller);
    let x: Vec<f64> = q.iter().chain(qd).copied().collect();
    let eigs = jacobian_eigenvalues(&mut sys, t, &x).map_err(|e| e.to_string())?;
    let radius = eigs.iter().map(|l| l.norm()).fold(0.0, f64::max);
    Ok(Stability {
        open_loop_modes: modes,
        omega_max,
        omega_max_coordinate: coord,
        rk4_bound: if omega_max > 0.0 {
            RK4_REAL_AXIS_LIMIT / omega_max
        } else {
            f64::INFINITY
        },
        jacobian_spectral_radius: radius,
        rk4_limit: rk4_step_limit(&eigs),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_limits_on_the_axes() {
        // |R(-x)| = 1 ⇔ x³ − 4x² + 12x − 24 = 0
        let x = RK4_REAL_AXIS_LIMIT;
        assert!((x * x * x - 4.0 * x * x + 12.0 * x - 24.0).abs() < 1e-12);
        let real = rk4_step_limit(&[Complex::new(-10.0, 0.0)]);
        assert!((real - x / 10.0).abs() < 1e-9, "{real}");
        let imag = rk4_step_limit(&[Complex::new(0.0, 5.0), Complex::new(0.0, -5.0)]);
        assert!(
            (imag - RK4_IMAGINARY_AXIS_LIMIT / 5.0).abs() < 1e-6,
            "{imag}"
        );
    }
}
