//! LDLᵀ factorisation of a symmetric positive definite matrix over any
//! [`Scalar`], split into factor and solve so that generated code can
//! start the factorisation (the long dependency chain of forward dynamics)
//! before the right-hand side is known, and reuse it for M⁻¹.
//!
//! The method is that of [`crate::ldlt_solve`]; the sums are arranged for
//! short dependency chains in straight-line code, so the rounding differs
//! in the last bits:
//!
//! - column j is first formed unscaled, s_ij = m_ij − Σ_k l_ik s_jk with
//!   s_jk = l_jk d_k, and then scaled, l_ij = s_ij / d_j: one product per
//!   term instead of two;
//! - the pivot d_j = m_jj − Σ_k l_jk s_jk takes its newest term as
//!   s_j,j−1² / d_j−1, so it waits one multiply–add, not two products,
//!   for the previous reciprocal;
//! - back substitution subtracts the newest unknown last.

#![allow(clippy::needless_range_loop)] // index loops mirror the formulas

use crate::scalar::Scalar;

/// M = L D Lᵀ with unit lower-triangular L.
#[derive(Clone, Debug)]
pub struct Ldlt<S> {
    /// Strictly lower part of L (row-major, n × n; zero elsewhere).
    pub l: Vec<Vec<S>>,
    /// 1 / D.
    pub dinv: Vec<S>,
}

impl<S: Scalar> Ldlt<S> {
    /// Factors a symmetric positive definite matrix (lower triangle read).
    pub fn factor(m: &[Vec<S>]) -> Self {
        let n = m.len();
        let mut l = vec![vec![S::zero(); n]; n];
        // s[i][k] = l[i][k] d[k]: column k before its scaling by 1/d[k]
        let mut s = vec![vec![S::zero(); n]; n];
        let mut dinv = vec![S::zero(); n];
        for j in 0..n {
            let mut dj = m[j][j];
            for k in 0..j {
                dj = if k + 1 == j {
                    dj - s[j][k] * s[j][k] * dinv[k]
                } else {
                    dj - l[j][k] * s[j][k]
                };
            }
            dinv[j] = S::one() / dj;
            for i in (j + 1)..n {
                let mut sij = m[i][j];
                for k in 0..j {
                    sij = sij - l[i][k] * s[j][k];
                }
                s[i][j] = sij;
                l[i][j] = sij * dinv[j];
            }
        }
        Ldlt { l, dinv }
    }

    /// Solves M x = b.
    pub fn solve(&self, b: &[S]) -> Vec<S> {
        let n = b.len();
        let mut y = b.to_vec();
        for i in 0..n {
            for k in 0..i {
                y[i] = y[i] - self.l[i][k] * y[k];
            }
        }
        for i in 0..n {
            y[i] = y[i] * self.dinv[i];
        }
        for i in (0..n).rev() {
            for k in ((i + 1)..n).rev() {
                y[i] = y[i] - self.l[k][i] * y[k];
            }
        }
        y
    }

    /// M⁻¹ (symmetric): the solves of the unit vectors, whose zeros fold away.
    pub fn inverse(&self) -> Vec<Vec<S>> {
        let n = self.dinv.len();
        let mut inv = vec![vec![S::zero(); n]; n];
        for j in 0..n {
            let mut e = vec![S::zero(); n];
            e[j] = S::one();
            let col = self.solve(&e);
            for i in j..n {
                inv[i][j] = col[i];
                inv[j][i] = col[i];
            }
        }
        inv
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factor_solve_and_inverse_of_a_known_matrix() {
        // M = A Aᵀ + I for a fixed A: SPD with a known product check
        let a = [[2.0, -1.0, 0.5], [0.3, 1.5, -0.2], [1.0, 0.0, 3.0]];
        let mut m = vec![vec![0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = (0..3).map(|k| a[i][k] * a[j][k]).sum::<f64>() + f64::from(i == j);
            }
        }
        let f = Ldlt::factor(&m);
        let b = [1.0, -2.0, 0.5];
        let x = f.solve(&b);
        for i in 0..3 {
            let r: f64 = (0..3).map(|k| m[i][k] * x[k]).sum();
            assert!((r - b[i]).abs() < 1e-12);
        }
        let inv = f.inverse();
        for i in 0..3 {
            for j in 0..3 {
                let p: f64 = (0..3).map(|k| m[i][k] * inv[k][j]).sum();
                assert!((p - f64::from(i == j)).abs() < 1e-12, "({i},{j}) {p}");
            }
        }
        // the same method as ldlt_solve, with other rounding
        let y = crate::ldlt_solve(m, b.to_vec());
        for i in 0..3 {
            assert!(
                (x[i] - y[i]).abs() < 1e-14 * y[i].abs().max(1.0),
                "{x:?} {y:?}"
            );
        }
    }
}
