//! The time of a load picked up or dropped during the record.
//!
//! Every other effect of the catalog is constant in time, so a log gripped
//! half way through a record is fitted, badly, by whatever constant effects
//! soak up most of its weight (tyre stiffness, offsets, tilts). The
//! catalog's `payload_change` candidate of a link is its payload columns
//! switched on at one time; [`best_step`] picks that time: the step that,
//! next to the same columns constant, explains most of the residual.

use nalgebra::{DMatrix, DVector};

/// Columns used to place the step: the mass and its first moments.
const COLS: usize = 4;

/// The output sample from which `cols` (the first four stacked payload
/// columns of a link, `rows` rows per sample) switched on, next to the same
/// columns constant, explain most of `y`; searched between a tenth and
/// nine tenths of the record, in hundredths. `None` when the columns are
/// degenerate or the record too short.
pub fn best_step(cols: &[Vec<f64>], y: &[f64], rows: usize) -> Option<usize> {
    if rows == 0 || cols.len() < COLS {
        return None;
    }
    let samples = y.len() / rows;
    if samples < 40 || cols[..COLS].iter().any(|c| c.len() < samples * rows) {
        return None;
    }
    // per-sample products summed from the end: the Gram of the columns and
    // their moments with y over the samples from k on
    let mut tail_g = vec![[[0.0; COLS]; COLS]; samples + 1];
    let mut tail_b = vec![[0.0; COLS]; samples + 1];
    for k in (0..samples).rev() {
        let (mut g, mut b) = (tail_g[k + 1], tail_b[k + 1]);
        for r in 0..rows {
            let e = k * rows + r;
            for i in 0..COLS {
                b[i] += cols[i][e] * y[e];
                for j in 0..COLS {
                    g[i][j] += cols[i][e] * cols[j][e];
                }
            }
        }
        tail_g[k] = g;
        tail_b[k] = b;
    }
    let step = (samples / 100).max(1);
    let mut best: Option<(usize, f64)> = None;
    for at in (samples / 10..=samples - samples / 10).step_by(step) {
        let Some(e) = explained(&tail_g[0], &tail_b[0], &tail_g[at], &tail_b[at]) else {
            continue;
        };
        if best.is_none_or(|b| e > b.1) {
            best = Some((at, e));
        }
    }
    // refined to single samples around the best hundredth
    let (coarse, _) = best?;
    let (lo, hi) = (
        coarse.saturating_sub(step).max(1),
        (coarse + step).min(samples - 1),
    );
    (lo..=hi)
        .filter_map(|at| {
            Some((
                at,
                explained(&tail_g[0], &tail_b[0], &tail_g[at], &tail_b[at])?,
            ))
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(at, _)| at)
}

/// Whether the load of `cols` switched on at output sample `at` explains
/// `y` clearly better (1.5×) than the same load there all along: a load
/// present all along, which a step early in the record could stand for
/// (its sag, without the preload's shift), is no change.
pub fn is_change(cols: &[Vec<f64>], y: &[f64], rows: usize, at: usize) -> bool {
    let samples = y.len() / rows.max(1);
    if cols.len() < COLS || at >= samples {
        return false;
    }
    let fit = |from: usize| -> f64 {
        let mut a = DMatrix::<f64>::zeros(COLS, COLS);
        let mut v = DVector::<f64>::zeros(COLS);
        for e in from * rows..samples * rows {
            for i in 0..COLS {
                v[i] += cols[i][e] * y[e];
                for j in 0..COLS {
                    a[(i, j)] += cols[i][e] * cols[j][e];
                }
            }
        }
        let scale = (0..COLS).map(|i| a[(i, i)]).fold(0.0f64, f64::max);
        if scale <= 0.0 {
            return 0.0;
        }
        for i in 0..COLS {
            a[(i, i)] += 1e-12 * scale;
        }
        a.cholesky().map_or(0.0, |c| c.solve(&v).dot(&v))
    };
    fit(at) >= 1.5 * fit(0)
}

/// Energy of `y` explained by the columns (Gram `g`, moments `b`) and the
/// same columns from a sample on (their Gram `gt` and moments `bt`).
fn explained(
    g: &[[f64; COLS]; COLS],
    b: &[f64; COLS],
    gt: &[[f64; COLS]; COLS],
    bt: &[f64; COLS],
) -> Option<f64> {
    let n = 2 * COLS;
    let mut a = DMatrix::<f64>::zeros(n, n);
    let mut v = DVector::<f64>::zeros(n);
    for i in 0..COLS {
        v[i] = b[i];
        v[COLS + i] = bt[i];
        for j in 0..COLS {
            // [c, c·H] with H the step: the cross terms are the tail's Gram
            a[(i, j)] = g[i][j];
            a[(COLS + i, COLS + j)] = gt[i][j];
            a[(i, COLS + j)] = gt[i][j];
            a[(COLS + i, j)] = gt[i][j];
        }
    }
    let scale = (0..n).map(|i| a[(i, i)]).fold(0.0f64, f64::max);
    if scale <= 0.0 {
        return None;
    }
    for i in 0..n {
        a[(i, i)] += 1e-12 * scale;
    }
    let theta = a.cholesky()?.solve(&v);
    Some(theta.dot(&v))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic noise in [−1, 1].
    fn noise(k: usize) -> f64 {
        let x = (k as f64 * 12.9898).sin() * 43758.5453;
        2.0 * (x - x.floor()) - 1.0
    }

    fn columns(n: usize) -> Vec<Vec<f64>> {
        (0..COLS)
            .map(|i| {
                (0..n)
                    .map(|k| ((k as f64) * 0.013 * (i + 1) as f64 + i as f64).sin() + 0.5)
                    .collect()
            })
            .collect()
    }

    #[test]
    fn the_step_of_a_mass_switched_on_is_found_at_its_sample() {
        let n = 2000;
        let cols = columns(n);
        for at in [300, 1234, 1700] {
            // a constant load, and 30 more from `at` on, noise of unit size
            let y: Vec<f64> = (0..n)
                .map(|k| {
                    20.0 * cols[1][k] + if k >= at { 30.0 * cols[0][k] } else { 0.0 } + noise(k)
                })
                .collect();
            assert_eq!(best_step(&cols, &y, 1), Some(at));
        }
        // a load dropped: the step is negative
        let y: Vec<f64> = (0..n)
            .map(|k| if k < 900 { 30.0 * cols[0][k] } else { 0.0 } + noise(k))
            .collect();
        assert_eq!(best_step(&cols, &y, 1), Some(900));
    }

    #[test]
    fn a_load_there_all_along_is_no_change() {
        let n = 2000;
        let cols = columns(n);
        let step: Vec<f64> = (0..n)
            .map(|k| if k >= 1100 { 30.0 * cols[0][k] } else { 0.0 } + noise(k))
            .collect();
        assert!(is_change(&cols, &step, 1, 1100));
        let constant: Vec<f64> = (0..n).map(|k| 30.0 * cols[0][k] + noise(k)).collect();
        // the best step of a constant load is as early as the search goes
        let at = best_step(&cols, &constant, 1).unwrap();
        assert!(!is_change(&cols, &constant, 1, at), "{at}");
    }

    #[test]
    fn two_rows_per_sample_and_degenerate_input() {
        let n = 1000;
        let cols: Vec<Vec<f64>> = columns(2 * n);
        let y: Vec<f64> = (0..2 * n)
            .map(|e| if e / 2 >= 640 { 10.0 * cols[2][e] } else { 0.0 } + noise(e))
            .collect();
        assert_eq!(best_step(&cols, &y, 2), Some(640));
        let zero = vec![vec![0.0; 2 * n]; COLS];
        assert_eq!(best_step(&zero, &y, 2), None);
        assert_eq!(best_step(&cols[..2], &y, 2), None);
        assert_eq!(best_step(&cols, &y[..20], 2), None);
    }
}
