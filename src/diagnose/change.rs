//! The time of a load picked up or dropped during the record.
//!
//! Every other effect of the catalog is constant in time, so a log gripped
//! half way through a record is fitted, badly, by whatever constant effects
//! soak up most of its weight (tyre stiffness, offsets, tilts). The
//! catalog's `payload_change` candidate of a link is its payload columns
//! switched on at one time, taken up over a while (a log lifted off the
//! ground takes its weight gradually, a skip discharged loses it at a
//! steady rate); [`best_change`] picks the start, the length and the
//! shape: the change that, next to the same columns constant, explains
//! most of the residual.

use nalgebra::{DMatrix, DVector};

/// Columns used to place the change: the mass and its first moments.
const COLS: usize = 4;

/// How a load changing over a while is taken up.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TakeUp {
    /// A raised cosine, slow at both ends: a log lifted off the ground.
    #[default]
    Smooth,
    /// A constant rate: a tank drained, a skip of concrete discharged.
    Steady,
}

impl TakeUp {
    /// How a report says it: "taken up" smoothly or "at a steady rate".
    pub fn taken(self) -> &'static str {
        match self {
            TakeUp::Smooth => "taken up",
            TakeUp::Steady => "at a steady rate",
        }
    }

    /// The shape named by a change's settings (`take_up_steady` = 1 for
    /// [`TakeUp::Steady`]; without it, smooth).
    pub fn of(shape: &[(String, f64)]) -> TakeUp {
        if shape.iter().any(|(k, v)| k == "take_up_steady" && *v > 0.5) {
            TakeUp::Steady
        } else {
            TakeUp::Smooth
        }
    }
}

/// Share of a load taken up `x` after it started, over `over` (the same
/// unit), in the shape `shape`; a step when `over` is 0.
pub fn taken_up_as(x: f64, over: f64, shape: TakeUp) -> f64 {
    if x < 0.0 {
        0.0
    } else if x >= over {
        1.0
    } else {
        match shape {
            TakeUp::Smooth => 0.5 - 0.5 * (std::f64::consts::PI * x / over).cos(),
            TakeUp::Steady => x / over,
        }
    }
}

/// A load change on the output samples: it starts at sample `at` and is
/// taken up over `len` samples (0: a step) in the shape `shape`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Change {
    /// First output sample of the change.
    pub at: usize,
    /// Samples over which it is taken up.
    pub len: usize,
    /// How it is taken up.
    pub shape: TakeUp,
}

impl Change {
    /// Share of the load at output sample `k`.
    pub fn share(&self, k: usize) -> f64 {
        taken_up_as(k as f64 - self.at as f64, self.len as f64, self.shape)
    }
}

/// The change of `cols` (the first four stacked payload columns of a link,
/// `rows` rows per sample) that, next to the same columns constant,
/// explains most of `y`: its start searched between a tenth and nine
/// tenths of the record in hundredths, its length (up to `max_len`
/// samples, taken up as `shape`) on a grid 1.5× apart, then both refined
/// to single samples.
/// `None` when the columns are degenerate or the record too short.
pub fn best_change(
    cols: &[Vec<f64>],
    y: &[f64],
    rows: usize,
    max_len: usize,
    shape: TakeUp,
) -> Option<Change> {
    if rows == 0 || cols.len() < COLS {
        return None;
    }
    let samples = y.len() / rows;
    if samples < 40 || cols[..COLS].iter().any(|c| c.len() < samples * rows) {
        return None;
    }
    let (first, last) = (samples / 10, samples - samples / 10);
    let max_len = max_len.min((last - first) / 2);
    let mut s = Search {
        sums: Sums::new(cols, y, rows, samples),
        best: None,
    };
    let mut lens = vec![0];
    let mut l = 2.0f64;
    while (l as usize) <= max_len {
        lens.push(l as usize);
        l *= 1.5;
    }
    lens.dedup();
    let step = (samples / 100).max(1);
    for &len in &lens {
        for at in (first..=last.saturating_sub(len)).step_by(step) {
            s.consider(Change { at, len, shape });
        }
    }
    s.refine_start(step);
    let c = s.best?.0;
    if c.len > 0 {
        // the length between its grid neighbours (or none), the middle
        // held to within the coarse step
        let mid = (2 * c.at + c.len) / 2;
        let (lo, hi) = (c.len * 2 / 3, (c.len * 3).div_ceil(2).min(max_len));
        for len in std::iter::once(0).chain(lo..=hi) {
            let centre = mid.saturating_sub(len / 2);
            for at in centre.saturating_sub(step)..=centre + step {
                s.consider(Change { at, len, ..c });
            }
        }
    }
    s.best.map(|b| b.0)
}

/// The best change so far of a search.
struct Search {
    sums: Sums,
    best: Option<(Change, f64)>,
}

impl Search {
    fn consider(&mut self, c: Change) {
        if c.at < 1 || c.at + c.len >= self.sums.samples {
            return;
        }
        if let Some(e) = self.sums.explained(c)
            && self.best.is_none_or(|b| e > b.1)
        {
            self.best = Some((c, e));
        }
    }

    /// The best change's start moved by up to `by` samples.
    fn refine_start(&mut self, by: usize) {
        let Some((c, _)) = self.best else { return };
        for at in c.at.saturating_sub(by)..=c.at + by {
            self.consider(Change { at, ..c });
        }
    }
}

/// Per-sample products of the columns with themselves and with `y`, and
/// their sums from each sample to the end.
struct Sums {
    samples: usize,
    g: Vec<[[f64; COLS]; COLS]>,
    b: Vec<[f64; COLS]>,
    tail_g: Vec<[[f64; COLS]; COLS]>,
    tail_b: Vec<[f64; COLS]>,
}

impl Sums {
    fn new(cols: &[Vec<f64>], y: &[f64], rows: usize, samples: usize) -> Sums {
        let mut g = vec![[[0.0; COLS]; COLS]; samples];
        let mut b = vec![[0.0; COLS]; samples];
        for k in 0..samples {
            for r in 0..rows {
                let e = k * rows + r;
                for i in 0..COLS {
                    b[k][i] += cols[i][e] * y[e];
                    for j in 0..COLS {
                        g[k][i][j] += cols[i][e] * cols[j][e];
                    }
                }
            }
        }
        let mut tail_g = vec![[[0.0; COLS]; COLS]; samples + 1];
        let mut tail_b = vec![[0.0; COLS]; samples + 1];
        for k in (0..samples).rev() {
            tail_g[k] = tail_g[k + 1];
            tail_b[k] = tail_b[k + 1];
            for i in 0..COLS {
                tail_b[k][i] += b[k][i];
                for j in 0..COLS {
                    tail_g[k][i][j] += g[k][i][j];
                }
            }
        }
        Sums {
            samples,
            g,
            b,
            tail_g,
            tail_b,
        }
    }

    /// Energy of `y` explained by the columns and the same columns
    /// weighted by the share `h` of change `c`: the normal equations of
    /// [c, c·h] from the sums.
    fn explained(&self, c: Change) -> Option<f64> {
        let end = c.at + c.len;
        let (mut g1, mut g2, mut b1) = (self.tail_g[end], self.tail_g[end], self.tail_b[end]);
        for k in c.at..end {
            let h = c.share(k);
            for i in 0..COLS {
                b1[i] += h * self.b[k][i];
                for j in 0..COLS {
                    g1[i][j] += h * self.g[k][i][j];
                    g2[i][j] += h * h * self.g[k][i][j];
                }
            }
        }
        let (g0, b0) = (&self.tail_g[0], &self.tail_b[0]);
        let n = 2 * COLS;
        let mut a = DMatrix::<f64>::zeros(n, n);
        let mut v = DVector::<f64>::zeros(n);
        for i in 0..COLS {
            v[i] = b0[i];
            v[COLS + i] = b1[i];
            for j in 0..COLS {
                a[(i, j)] = g0[i][j];
                a[(COLS + i, COLS + j)] = g2[i][j];
                a[(i, COLS + j)] = g1[i][j];
                a[(COLS + i, j)] = g1[i][j];
            }
        }
        solve_energy(a, v)
    }
}

/// vᵀ A⁻¹ v for a Gram `a` (a tiny ridge keeps it definite); `None` when
/// it is zero or not definite.
fn solve_energy(mut a: DMatrix<f64>, v: DVector<f64>) -> Option<f64> {
    let n = a.nrows();
    let scale = (0..n).map(|i| a[(i, i)]).fold(0.0f64, f64::max);
    if scale <= 0.0 {
        return None;
    }
    for i in 0..n {
        a[(i, i)] += 1e-12 * scale;
    }
    Some(a.cholesky()?.solve(&v).dot(&v))
}

/// Energy of `y` explained by the columns `base` and `changed` together
/// (a load there all along and one that changes, each its first four
/// columns); `None` when degenerate.
pub fn explained_by(base: &[Vec<f64>], changed: &[Vec<f64>], y: &[f64]) -> Option<f64> {
    let all: Vec<&[f64]> = base.iter().chain(changed).map(|c| c.as_slice()).collect();
    explained(&all, y)
}

/// Energy of `y` explained by the columns `all` (least squares, a tiny
/// ridge); `None` when degenerate.
pub fn explained(all: &[&[f64]], y: &[f64]) -> Option<f64> {
    let n = all.len();
    let mut a = DMatrix::<f64>::zeros(n, n);
    let mut v = DVector::<f64>::zeros(n);
    for i in 0..n {
        v[i] = all[i].iter().zip(y).map(|(c, y)| c * y).sum();
        for j in 0..=i {
            let g: f64 = all[i].iter().zip(all[j]).map(|(a, b)| a * b).sum();
            a[(i, j)] = g;
            a[(j, i)] = g;
        }
    }
    solve_energy(a, v)
}

/// Whether the load of `cols` changing as `c` explains `y` clearly better
/// (1.5×) than the same load there all along: a load present all along,
/// which a change early in the record could stand for (its sag, without
/// the preload's shift), is no change.
pub fn is_change(cols: &[Vec<f64>], y: &[f64], rows: usize, c: Change) -> bool {
    let samples = y.len() / rows.max(1);
    if cols.len() < COLS || c.at >= samples {
        return false;
    }
    let fit = |share: &dyn Fn(usize) -> f64| -> f64 {
        let mut a = DMatrix::<f64>::zeros(COLS, COLS);
        let mut v = DVector::<f64>::zeros(COLS);
        for k in 0..samples {
            let h = share(k);
            if h == 0.0 {
                continue;
            }
            for e in k * rows..(k + 1) * rows {
                for i in 0..COLS {
                    v[i] += h * cols[i][e] * y[e];
                    for j in 0..COLS {
                        a[(i, j)] += h * h * cols[i][e] * cols[j][e];
                    }
                }
            }
        }
        solve_energy(a, v).unwrap_or(0.0)
    };
    fit(&|k| c.share(k)) >= 1.5 * fit(&|_| 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn taken_up(x: f64, over: f64) -> f64 {
        taken_up_as(x, over, TakeUp::Smooth)
    }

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

    fn at(at: usize) -> Option<Change> {
        Some(Change {
            at,
            len: 0,
            shape: TakeUp::Smooth,
        })
    }

    #[test]
    fn the_step_of_a_mass_switched_on_is_found_at_its_sample() {
        let n = 2000;
        let cols = columns(n);
        for s in [300, 1234, 1700] {
            // a constant load, and 30 more from `s` on, noise of unit size
            let y: Vec<f64> = (0..n)
                .map(|k| {
                    20.0 * cols[1][k] + if k >= s { 30.0 * cols[0][k] } else { 0.0 } + noise(k)
                })
                .collect();
            assert_eq!(best_change(&cols, &y, 1, 0, TakeUp::Smooth), at(s));
            // allowed to take it up over a while, it still takes it at once
            let c = best_change(&cols, &y, 1, 300, TakeUp::Smooth).unwrap();
            assert!(c.len <= 2 && c.at.abs_diff(s) <= 1, "{c:?}");
        }
        // a load dropped: the step is negative
        let y: Vec<f64> = (0..n)
            .map(|k| if k < 900 { 30.0 * cols[0][k] } else { 0.0 } + noise(k))
            .collect();
        assert_eq!(best_change(&cols, &y, 1, 0, TakeUp::Smooth), at(900));
    }

    #[test]
    fn a_load_taken_up_over_a_while_is_found_with_its_length() {
        let n = 3000;
        let cols = columns(n);
        for (s, len) in [(1300, 150), (1900, 37)] {
            let h = |k: usize| taken_up(k as f64 - s as f64, len as f64);
            let y: Vec<f64> = (0..n)
                .map(|k| 30.0 * (cols[0][k] + 0.5 * cols[2][k]) * h(k) + noise(k))
                .collect();
            let c = best_change(&cols, &y, 1, 400, TakeUp::Smooth).unwrap();
            assert!(c.at.abs_diff(s) <= 2, "{c:?}");
            assert!((c.len as f64 / len as f64 - 1.0).abs() < 0.05, "{c:?}");
            assert_eq!(c.shape, TakeUp::Smooth);
            assert!(is_change(&cols, &y, 1, c));
            // a step in the middle of it explains less
            let step = Change {
                at: s + len / 2,
                len: 0,
                shape: TakeUp::Smooth,
            };
            assert!(
                Sums::new(&cols, &y, 1, n).explained(step)
                    < Sums::new(&cols, &y, 1, n).explained(c)
            );
        }
    }

    #[test]
    fn a_load_lost_at_a_steady_rate_is_found_as_one() {
        let n = 3000;
        let cols = columns(n);
        for (s, len) in [(900, 400), (1700, 120)] {
            let y: Vec<f64> = (0..n)
                .map(|k| {
                    let h = taken_up_as(k as f64 - s as f64, len as f64, TakeUp::Steady);
                    -25.0 * (cols[0][k] + 0.5 * cols[2][k]) * h + noise(k)
                })
                .collect();
            let c = best_change(&cols, &y, 1, 500, TakeUp::Steady).unwrap();
            assert!(c.at.abs_diff(s) <= 3, "{c:?}");
            assert!((c.len as f64 / len as f64 - 1.0).abs() < 0.04, "{c:?}");
            assert!(is_change(&cols, &y, 1, c));
            // the best smooth change explains less
            let smooth = best_change(&cols, &y, 1, 500, TakeUp::Smooth).unwrap();
            let sums = Sums::new(&cols, &y, 1, n);
            assert!(sums.explained(smooth) < sums.explained(c), "{smooth:?}");
        }
    }

    #[test]
    fn the_steady_share_is_linear_and_the_smooth_one_is_not() {
        for x in [0.3, 1.0, 1.7] {
            assert!((taken_up_as(x, 2.0, TakeUp::Steady) - x / 2.0).abs() < 1e-15);
        }
        assert_eq!(taken_up_as(2.5, 2.0, TakeUp::Steady), 1.0);
        assert_eq!(taken_up_as(-0.5, 2.0, TakeUp::Steady), 0.0);
        assert_eq!(taken_up_as(0.0, 0.0, TakeUp::Steady), 1.0);
        assert!((taken_up(0.5, 2.0) - 0.25).abs() > 0.05);
    }

    #[test]
    fn the_share_rises_smoothly_from_zero_to_one() {
        assert_eq!(taken_up(-0.1, 2.0), 0.0);
        assert_eq!(taken_up(0.0, 2.0), 0.0);
        assert!((taken_up(1.0, 2.0) - 0.5).abs() < 1e-15);
        assert_eq!(taken_up(2.0, 2.0), 1.0);
        // a step: all of it at once
        assert_eq!(taken_up(0.0, 0.0), 1.0);
        assert_eq!(taken_up(-1e-9, 0.0), 0.0);
        // smooth at the ends: the slope at both is zero
        let d = 1e-4;
        assert!(taken_up(d, 2.0) < 1e-7 && 1.0 - taken_up(2.0 - d, 2.0) < 1e-7);
    }

    #[test]
    fn a_load_there_all_along_is_no_change() {
        let n = 2000;
        let cols = columns(n);
        let step: Vec<f64> = (0..n)
            .map(|k| if k >= 1100 { 30.0 * cols[0][k] } else { 0.0 } + noise(k))
            .collect();
        let at_once = Change {
            at: 1100,
            len: 0,
            shape: TakeUp::Smooth,
        };
        assert!(is_change(&cols, &step, 1, at_once));
        let constant: Vec<f64> = (0..n).map(|k| 30.0 * cols[0][k] + noise(k)).collect();
        // the best change of a constant load is as early as the search goes
        let c = best_change(&cols, &constant, 1, 200, TakeUp::Smooth).unwrap();
        assert!(!is_change(&cols, &constant, 1, c), "{c:?}");
    }

    #[test]
    fn two_rows_per_sample_and_degenerate_input() {
        let n = 1000;
        let cols: Vec<Vec<f64>> = columns(2 * n);
        let y: Vec<f64> = (0..2 * n)
            .map(|e| if e / 2 >= 640 { 10.0 * cols[2][e] } else { 0.0 } + noise(e))
            .collect();
        assert_eq!(best_change(&cols, &y, 2, 0, TakeUp::Smooth), at(640));
        let zero = vec![vec![0.0; 2 * n]; COLS];
        assert_eq!(best_change(&zero, &y, 2, 50, TakeUp::Smooth), None);
        assert_eq!(best_change(&cols[..2], &y, 2, 50, TakeUp::Smooth), None);
        assert_eq!(best_change(&cols, &y[..20], 2, 50, TakeUp::Smooth), None);
    }
}
