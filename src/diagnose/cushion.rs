//! A hydraulic cylinder's end-of-stroke cushion.
//!
//! Near the end of its stroke a cushion spear enters the cylinder's outlet
//! and the oil must leave through a throttle: moving on towards the end the
//! joint meets an orifice resistance C·q̇², growing as the spear enters;
//! moving away a check valve bypasses it. Column, at the upper end:
//! q̇²·S((q − q₀)/w) where q̇ > 0, S the smoothstep u²(3 − 2u) clipped to
//! [0, 1], q₀ where it starts and w how far it takes to close; at the
//! lower end the mirror image (−q̇²·S((q₀ − q)/w) where q̇ < 0). C is
//! linear; q₀ and w come from a grid over the recorded stroke, then golden
//! sections.

use super::regressors::{Candidate, EffectKind, positive_match};

/// The smoothstep of `u` clipped to [0, 1].
fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// The cushion's column shape at one state: the force per unit C (towards
/// the upper end when `upper`), the direction switch smoothed over `eps`.
pub fn shape(upper: bool, start: f64, width: f64, eps: f64, q: f64, qd: f64) -> f64 {
    let (dir, u) = if upper {
        (1.0, (q - start) / width)
    } else {
        (-1.0, (start - q) / width)
    };
    let towards = 0.5 * (1.0 + (dir * qd / eps).tanh());
    dir * qd * qd * towards * smoothstep(u)
}

/// The settings of a cushion as named numbers.
pub fn named(start: f64, width: f64) -> Vec<(String, f64)> {
    vec![
        ("cushion_start".into(), start),
        ("cushion_width".into(), width),
    ]
}

/// The settings back from [`named`].
pub fn from_named(named: &[(String, f64)]) -> Option<(f64, f64)> {
    let get = |k: &str| named.iter().find(|x| x.0 == k).map(|x| x.1);
    Some((get("cushion_start")?, get("cushion_width")?))
}

/// The q̇ below which the direction switch is smoothed: 2 % of the RMS
/// velocity.
pub fn smoothing(qd: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = qd.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    let rms = (s / n.max(1) as f64).sqrt();
    if rms > 0.0 { 0.02 * rms } else { 1e-3 }
}

/// The cushion candidates of every actuated coordinate: one per end, at the
/// start and width whose column best matches the residual (or the settled
/// ones).
pub(crate) fn candidates(cx: &super::catalog::Context) -> Vec<Candidate> {
    let super::catalog::Context {
        dynamics,
        traj,
        layout,
        residual,
        opts,
        ..
    } = *cx;
    let m = dynamics.machine();
    let mut out = Vec::new();
    for (c, &i) in dynamics.free().iter().enumerate() {
        let j = &m.joints[i];
        if !matches!(j.role, sylva_codegen::Role::Actuated) || layout.row_of(c).is_none() {
            continue;
        }
        let mut q: Vec<f64> = traj.q.iter().map(|x| x[c]).collect();
        if q.len() < 16 {
            continue;
        }
        let eps = smoothing(traj.qd.iter().map(|x| x[c]));
        q.sort_by(f64::total_cmp);
        let (lo, hi) = (q[0], q[q.len() - 1]);
        if (hi - lo).is_nan() || hi <= lo {
            continue;
        }
        let quantile = |f: f64| q[((q.len() - 1) as f64 * f) as usize];
        for (kind, upper) in [
            (EffectKind::CushionUpper, true),
            (EffectKind::CushionLower, false),
        ] {
            if !opts.wants(kind, &j.name) {
                continue;
            }
            let col = |start: f64, width: f64| {
                let s = traj.seen(
                    c,
                    (0..layout.samples)
                        .map(|k| shape(upper, start, width, eps, traj.q[k][c], traj.qd[k][c]))
                        .collect(),
                );
                layout.single(c, |k| s[k])
            };
            let eval = |start: f64, width: f64| {
                col(start, width).map_or(0.0, |x| positive_match(&x, residual))
            };
            let settled = opts
                .cushion_at
                .iter()
                .find(|x| x.0 == kind && x.1 == j.name)
                .map(|x| (x.2, x.3));
            let (start, width) = match settled {
                Some(s) => s,
                None => {
                    // starts at quantiles of the stroke towards that end,
                    // widths as shares of what is left of it
                    let mut best: Option<(f64, f64, f64)> = None;
                    for f in [0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95] {
                        let start = quantile(if upper { f } else { 1.0 - f });
                        let left = if upper { hi - start } else { start - lo };
                        if left <= 0.0 {
                            continue;
                        }
                        for share in [0.25, 0.5, 1.0, 2.0, 4.0] {
                            let v = eval(start, share * left);
                            if best.is_none_or(|b| v > b.2) {
                                best = Some((start, share * left, v));
                            }
                        }
                    }
                    let Some((mut s, mut w, mut v)) = best.filter(|b| b.2 > 0.0) else {
                        continue;
                    };
                    // refined in turns: the start over a tenth of the
                    // stroke about it, the width (log) over a factor of 2
                    let span = hi - lo;
                    for _ in 0..2 {
                        let (x, xv) = super::sling::golden(
                            |x| eval(x, w),
                            (s - 0.05 * span, s + 0.05 * span),
                            10,
                        );
                        if xv > v {
                            (s, v) = (x, xv);
                        }
                        let (x, xv) = super::sling::golden(
                            |x| eval(s, x.exp()),
                            (w.ln() - 0.7, w.ln() + 0.7),
                            10,
                        );
                        if xv > v {
                            (w, v) = (x.exp(), xv);
                        }
                    }
                    (s, w)
                }
            };
            let Some(col) = col(start, width) else {
                continue;
            };
            if col.iter().all(|x| *x == 0.0) {
                continue;
            }
            out.push(Candidate {
                kind,
                target: j.name.clone(),
                params: vec!["cushion".into()],
                cols: vec![col],
                setting: None,
                coords: vec![c],
                extra: Vec::new(),
                take_up_s: None,
                shape: named(start, width),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cushion_acts_only_towards_its_end_and_within_its_reach() {
        let (start, width, eps) = (1.2, 0.1, 1e-4);
        // before the start, or moving away: nothing
        assert_eq!(shape(true, start, width, eps, 1.1, 0.3), 0.0);
        assert!(shape(true, start, width, eps, 1.25, -0.3).abs() < 1e-12);
        // half way in, moving towards the end: q̇² S(½) = q̇²/2
        assert!((shape(true, start, width, eps, 1.25, 0.3) - 0.09 * 0.5).abs() < 1e-12);
        // fully in: q̇²; the lower end is the mirror image
        assert!((shape(true, start, width, eps, 1.4, 0.3) - 0.09).abs() < 1e-12);
        assert!((shape(false, -start, width, eps, -1.4, -0.3) + 0.09).abs() < 1e-12);
        assert_eq!(from_named(&named(start, width)), Some((start, width)));
    }
}
