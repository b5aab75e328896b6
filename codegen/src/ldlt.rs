//! LDLᵀ factorisation of a symmetric positive definite matrix over any
//! [`Scalar`], split into factor and solve so that generated code can
//! start the factorisation (the long dependency chain of forward dynamics)
//! before the right-hand side is known, and reuse it for M⁻¹.
//!
//! The arithmetic is that of [`crate::ldlt_solve`], term for term.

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
        let mut d = vec![S::zero(); n];
        let mut dinv = vec![S::zero(); n];
        for j in 0..n {
            let mut dj = m[j][j];
            for k in 0..j {
                dj = dj - l[j][k] * l[j][k] * d[k];
            }
            d[j] = dj;
            dinv[j] = S::one() / dj;
            for i in (j + 1)..n {
                let mut s = m[i][j];
                for k in 0..j {
                    s = s - l[i][k] * l[j][k] * d[k];
                }
                l[i][j] = s * dinv[j];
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
            for k in (i + 1)..n {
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
        assert_eq!(
            x,
            crate::ldlt_solve(m, b.to_vec()),
            "same arithmetic as ldlt_solve"
        );
    }
}
