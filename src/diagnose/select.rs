//! Honest selection: forward stepwise over effect groups scored by blocked
//! cross-validation, parameter intervals from a heteroscedasticity- and
//! autocorrelation-consistent (Newey–West) covariance.
//!
//! All fits work on Gram matrices accumulated once per time block, so trying
//! a candidate costs a small dense solve, not a pass over the data.

use nalgebra::{DMatrix, DVector};

/// Gram matrices of all columns and the target, per contiguous time block.
pub struct Grams {
    /// `XᵀX` per block.
    pub xx: Vec<DMatrix<f64>>,
    /// `Xᵀy` per block.
    pub xy: Vec<DVector<f64>>,
    /// `yᵀy` per block.
    pub yy: Vec<f64>,
}

/// Accumulates Gram matrices over `folds` contiguous blocks of samples.
/// `cols[p]` and `y` are stacked sample-major with `rows` entries per sample.
pub fn grams(cols: &[&[f64]], y: &[f64], rows: usize, folds: usize) -> Grams {
    let p = cols.len();
    let samples = y.len().checked_div(rows).unwrap_or(0);
    let folds = folds.max(1);
    let mut xx = vec![DMatrix::zeros(p, p); folds];
    let mut xy = vec![DVector::zeros(p); folds];
    let mut yy = vec![0.0; folds];
    let block = samples.div_ceil(folds).max(1);
    // sparse-aware: most columns are non-zero on one coordinate only
    let nz: Vec<Vec<usize>> = cols
        .iter()
        .map(|c| {
            (0..rows)
                .filter(|&r| (0..samples).any(|k| c[k * rows + r] != 0.0))
                .collect()
        })
        .collect();
    for f in 0..folds {
        let (k0, k1) = (f * block, ((f + 1) * block).min(samples));
        if k0 >= k1 {
            continue;
        }
        let r0 = k0 * rows;
        let r1 = k1 * rows;
        yy[f] = y[r0..r1].iter().map(|v| v * v).sum();
        for a in 0..p {
            xy[f][a] = dot_rows(cols[a], y, rows, k0, k1, &nz[a]);
            for b in a..p {
                let shared: Vec<usize> = nz[a]
                    .iter()
                    .copied()
                    .filter(|r| nz[b].contains(r))
                    .collect();
                let v = dot_rows(cols[a], cols[b], rows, k0, k1, &shared);
                xx[f][(a, b)] = v;
                xx[f][(b, a)] = v;
            }
        }
    }
    Grams { xx, xy, yy }
}

fn dot_rows(a: &[f64], b: &[f64], rows: usize, k0: usize, k1: usize, which: &[usize]) -> f64 {
    if which.len() == rows {
        return a[k0 * rows..k1 * rows]
            .iter()
            .zip(&b[k0 * rows..k1 * rows])
            .map(|(x, y)| x * y)
            .sum();
    }
    let mut s = 0.0;
    for k in k0..k1 {
        for &r in which {
            s += a[k * rows + r] * b[k * rows + r];
        }
    }
    s
}

impl Grams {
    fn sub(&self, m: &DMatrix<f64>, idx: &[usize]) -> DMatrix<f64> {
        DMatrix::from_fn(idx.len(), idx.len(), |i, j| m[(idx[i], idx[j])])
    }
    fn subv(&self, v: &DVector<f64>, idx: &[usize]) -> DVector<f64> {
        DVector::from_fn(idx.len(), |i, _| v[idx[i]])
    }

    /// Total `yᵀy`.
    pub fn total(&self) -> f64 {
        self.yy.iter().sum()
    }

    /// Least-squares fit on all blocks: (θ, residual sum of squares).
    pub fn fit(&self, idx: &[usize]) -> (DVector<f64>, f64) {
        let mut a = DMatrix::zeros(idx.len(), idx.len());
        let mut b = DVector::zeros(idx.len());
        for f in 0..self.xx.len() {
            a += self.sub(&self.xx[f], idx);
            b += self.subv(&self.xy[f], idx);
        }
        let theta = solve(&a, &b);
        let rss = self.total() - 2.0 * theta.dot(&b) + (theta.transpose() * &a * &theta)[(0, 0)];
        (theta, rss.max(0.0))
    }

    /// Blocked cross-validation error of a column set: each block predicted
    /// by the fit on the others.
    pub fn cv(&self, idx: &[usize]) -> f64 {
        if idx.is_empty() {
            return self.total();
        }
        let folds = self.xx.len();
        let mut a_all = DMatrix::zeros(idx.len(), idx.len());
        let mut b_all = DVector::zeros(idx.len());
        let subs: Vec<(DMatrix<f64>, DVector<f64>)> = (0..folds)
            .map(|f| (self.sub(&self.xx[f], idx), self.subv(&self.xy[f], idx)))
            .collect();
        for (a, b) in &subs {
            a_all += a;
            b_all += b;
        }
        let mut err = 0.0;
        for (f, (af, bf)) in subs.iter().enumerate() {
            if folds == 1 {
                let th = solve(af, bf);
                err += self.yy[f] - 2.0 * th.dot(bf) + (th.transpose() * af * &th)[(0, 0)];
                continue;
            }
            let th = solve(&(&a_all - af), &(&b_all - bf));
            err += self.yy[f] - 2.0 * th.dot(bf) + (th.transpose() * af * &th)[(0, 0)];
        }
        err
    }
}

/// Solves a small symmetric system robustly (pseudo-inverse for
/// unidentifiable directions, e.g. an inertia about a rod's own axis).
pub fn solve(a: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    if a.nrows() == 0 {
        return DVector::zeros(0);
    }
    pinv(a) * b
}

/// Pseudo-inverse of a symmetric positive semidefinite matrix.
pub fn pinv(a: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    // scale to unit diagonal so the tolerance is relative per parameter
    let d: Vec<f64> = (0..n).map(|i| a[(i, i)].abs().sqrt().max(1e-300)).collect();
    let s = DMatrix::from_fn(n, n, |i, j| a[(i, j)] / (d[i] * d[j]));
    let eig = s.symmetric_eigen();
    let max = eig.eigenvalues.iter().fold(0.0f64, |m, &v| m.max(v));
    let tol = max * 1e-10;
    let mut inv = DMatrix::zeros(n, n);
    for (k, &l) in eig.eigenvalues.iter().enumerate() {
        if l > tol {
            let v = eig.eigenvectors.column(k);
            inv += (v * v.transpose()) / l;
        }
    }
    DMatrix::from_fn(n, n, |i, j| inv[(i, j)] / (d[i] * d[j]))
}

/// Newey–West covariance of least-squares parameters. `cols` and `resid`
/// are stacked sample-major with `rows` per sample; scores are summed over
/// the rows of a sample, and lags up to `bandwidth` samples are weighted by
/// the Bartlett kernel.
pub fn hac_covariance(
    cols: &[&[f64]],
    resid: &[f64],
    rows: usize,
    bandwidth: usize,
) -> DMatrix<f64> {
    let p = cols.len();
    let samples = resid.len().checked_div(rows).unwrap_or(0);
    let mut xtx: DMatrix<f64> = DMatrix::zeros(p, p);
    let mut scores: Vec<DVector<f64>> = vec![DVector::zeros(p); samples];
    for (k, score) in scores.iter_mut().enumerate() {
        for r in 0..rows {
            let i = k * rows + r;
            for a in 0..p {
                let xa = cols[a][i];
                if xa == 0.0 {
                    continue;
                }
                score[a] += xa * resid[i];
                for b in 0..p {
                    xtx[(a, b)] += xa * cols[b][i];
                }
            }
        }
    }
    let mut meat: DMatrix<f64> = DMatrix::zeros(p, p);
    for s in &scores {
        meat += s * s.transpose();
    }
    for lag in 1..=bandwidth.min(samples.saturating_sub(1)) {
        let w = 1.0 - lag as f64 / (bandwidth as f64 + 1.0);
        let mut g: DMatrix<f64> = DMatrix::zeros(p, p);
        for k in lag..samples {
            g += &scores[k] * scores[k - lag].transpose();
        }
        meat += (&g + g.transpose()) * w;
    }
    let bread = pinv(&xtx);
    &bread * meat * &bread
}
