//! Inertial effects: a payload (ten inertial parameters) on a link, and a
//! load taken up during the record (a log gripped), found in time.

use super::Context;
use crate::diagnose::change::{self, TakeUp};
use crate::diagnose::regressors::{
    Candidate, EffectKind, PAYLOAD_PARAMS, body_regressor_into, body_regressors, expand,
    free_positions,
};
use rayon::prelude::*;
use sylva_codegen::{Role, rnea_terms};

/// The payload and load-change candidates of every body with mass.
pub(super) fn candidates(cx: &Context) -> Vec<Candidate> {
    let Context {
        traj,
        layout,
        residual,
        opts,
        ..
    } = *cx;
    let m = cx.machine();
    let free = cx.dynamics.free();
    let n = free.len();
    let joint = |c: usize| cx.joint(c);
    let mut out = Vec::new();
    // payload (ten inertial parameters) on every body with mass
    let zeros = vec![0.0; n];
    let preload_rows: Vec<usize> = (0..n)
        .filter(|&c| {
            matches!(
                joint(c).role,
                Role::SpringDamper {
                    preload_equilibrium: true,
                    ..
                }
            )
        })
        .collect();
    // bodies with mass that some free coordinate moves (the base body is left
    // to the base stiffness effects: its mass error is confounded with preload)
    let bodies: Vec<usize> = (0..m.joints.len())
        .filter(|&b| {
            let j = &m.joints[b];
            j.body.mass > 0.0
                && (opts.wants(EffectKind::Payload, &j.name)
                    || opts.wants(EffectKind::PayloadChange, &j.name))
        })
        .collect();
    let home = body_regressors(m, free, &bodies, &zeros, &zeros, &zeros);
    // every body's ten columns per coordinate over the samples, filled a
    // block of samples at a time (in parallel) and transposed
    let free_pos = free_positions(m, free);
    let per_body = 10 * n;
    let width = bodies.len() * per_body;
    let mut series = vec![vec![0.0; layout.samples]; width];
    const BLOCK: usize = 1024;
    let mut block = vec![0.0; BLOCK * width];
    for k0 in (0..layout.samples).step_by(BLOCK) {
        let k1 = (k0 + BLOCK).min(layout.samples);
        if width == 0 {
            break;
        }
        block[..(k1 - k0) * width]
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(i, out)| {
                let k = k0 + i;
                out.fill(0.0);
                let qa = expand(m, &traj.q[k], true);
                let qda = expand(m, &traj.qd[k], false);
                let qdda = expand(m, &traj.qdd[k], false);
                let (_, terms) = rnea_terms(m, &qa, &qda, &qdda, m.gravity);
                for (bi, &b) in bodies.iter().enumerate() {
                    let o = &mut out[bi * per_body..(bi + 1) * per_body];
                    body_regressor_into(m, &free_pos, &terms, b, o);
                }
            });
        for (i, row) in block.chunks_exact(width).take(k1 - k0).enumerate() {
            for (s, &v) in series.iter_mut().zip(row) {
                s[k0 + i] = v;
            }
        }
    }
    drop(block);
    let payload_cols: Vec<Vec<f64>> = (0..bodies.len() * 10)
        .into_par_iter()
        .map(|bp| {
            let (bi, p) = (bp / 10, bp % 10);
            layout.stack_fn(layout.samples, |k, c| {
                let v = series[bp * n + c][k];
                // the preload follows the mass: home stays an equilibrium
                if preload_rows.contains(&c) {
                    v - home[bi][p][c]
                } else {
                    v
                }
            })
        })
        .collect();
    // the same columns switched on at one time, without the preload's
    // share (a load picked up makes the machine sag: its tyres are the same)
    let rows = layout.rows.len();
    let changes: Vec<Option<Candidate>> = bodies
        .par_iter()
        .enumerate()
        .map(|(bi, &b)| {
            let name = &m.joints[b].name;
            if !opts.wants(EffectKind::PayloadChange, name) {
                return None;
            }
            // the columns of a load taken up from input sample `from` over
            // `over` seconds
            let raw = |from: usize, over: f64, shape: TakeUp, p: usize| {
                layout.stack_fn(layout.samples, |k, c| {
                    let h = change::taken_up_as((k as f64 - from as f64) * traj.dt, over, shape);
                    if h > 0.0 {
                        h * series[(bi * 10 + p) * n + c][k]
                    } else {
                        0.0
                    }
                })
            };
            let (from, over, shape) = match opts.change_at.iter().find(|x| x.0 == *name) {
                Some(&(_, at, over, shape)) => (
                    ((at - traj.t0) / traj.dt).round().max(0.0) as usize,
                    over,
                    shape,
                ),
                None => {
                    let cols: Vec<Vec<f64>> =
                        (0..4).map(|p| raw(0, 0.0, TakeUp::Smooth, p)).collect();
                    // spacing of the output samples, s
                    let spacing = layout.stride.max(1) as f64 * traj.dt;
                    let longest = (MAX_TAKE_UP_S.min(layout.samples as f64 * traj.dt / 5.0)
                        / spacing) as usize;
                    let c = change::best_change(&cols, residual, rows, longest, TakeUp::Smooth)?;
                    if !change::is_change(&cols, residual, rows, c) {
                        return None;
                    }
                    // the scan weights filtered columns, which blurs a
                    // ramp by the filter: refined on exact columns,
                    // filtered only within the kernel's reach of the
                    // ramp (before it they are zero, after it `cols`)
                    let h = layout.kernel.len() / 2;
                    let exact = |from: usize, over: f64, shape: TakeUp| {
                        let end = from + (over / traj.dt).ceil() as usize;
                        // the share taken up at each input sample of the ramp
                        let ramp: Vec<f64> = (from..end)
                            .map(|k| {
                                let t = (k - from) as f64 * traj.dt;
                                change::taken_up_as(t, over, shape)
                            })
                            .collect();
                        let share = |k: usize| match k.checked_sub(from) {
                            None => 0.0,
                            Some(i) => ramp.get(i).copied().unwrap_or(1.0),
                        };
                        let mut changed: Vec<Vec<f64>> =
                            cols.iter().take(4).map(|c| vec![0.0; c.len()]).collect();
                        let mut taps = Vec::with_capacity(layout.kernel.len());
                        for i in 0..layout.out_samples() {
                            let at = layout.input_index(i);
                            if at + h < from {
                                continue;
                            }
                            let out = i * rows..(i + 1) * rows;
                            if at >= end + h {
                                for (ch, co) in changed.iter_mut().zip(&cols) {
                                    ch[out.clone()].copy_from_slice(&co[out.clone()]);
                                }
                                continue;
                            }
                            // kernel × share at each input tap, and the
                            // taps' weight (renormalised at the ends)
                            taps.clear();
                            let mut w = 0.0;
                            for (j, kj) in layout.kernel.iter().enumerate() {
                                if let Some(k) = (at + j).checked_sub(h)
                                    && k < layout.samples
                                {
                                    taps.push((k, kj * share(k)));
                                    w += kj;
                                }
                            }
                            for (p, ch) in changed.iter_mut().enumerate() {
                                let x = &series[(bi * 10 + p) * n..(bi * 10 + p + 1) * n];
                                for (ri, &c) in layout.rows.iter().enumerate() {
                                    let s: f64 = taps.iter().map(|&(k, a)| a * x[c][k]).sum();
                                    ch[i * rows + ri] = layout.weight[ri]
                                        * if w > 0.0 { s / w } else { share(at) * x[c][at] };
                                }
                            }
                        }
                        change::explained_by(&cols, &changed, residual)
                    };
                    let bounds = (
                        layout.input_index(0),
                        layout.input_index(layout.out_samples()),
                    );
                    // a change where the scan puts it, refined on exact
                    // columns when taken up over a while; with what it explains
                    let place = |c: change::Change| {
                        let from = layout.input_index(c.at);
                        if c.len == 0 {
                            // a step: where the scan of output samples puts it
                            let e = exact(from, 0.0, c.shape).unwrap_or(f64::NEG_INFINITY);
                            return (from, 0.0, c.shape, e);
                        }
                        let explained = |f: usize, o: f64| exact(f, o, c.shape);
                        let over = c.len as f64 * spacing;
                        let (f, o, e) =
                            refine_change(explained, from, over, spacing, traj.dt, bounds);
                        (f, o, c.shape, e)
                    };
                    let smooth = place(c);
                    // a load lost or gained at a steady rate (a skip
                    // discharged, a tank filled), scanned on its own and
                    // up to longer; taken when it leaves clearly less
                    // unexplained (a load lifted over a second fits
                    // either shape about as well)
                    let longest = (MAX_STEADY_S.min(layout.samples as f64 * traj.dt / 3.0)
                        / spacing) as usize;
                    let steady =
                        change::best_change(&cols, residual, rows, longest, TakeUp::Steady)
                            .filter(|c| c.len > 0 && change::is_change(&cols, residual, rows, *c))
                            .map(place);
                    let energy: f64 = residual.iter().map(|x| x * x).sum();
                    let (from, over, shape, _) = match steady {
                        Some(st) if energy - st.3 < STEADY_MARGIN * (energy - smooth.3) => st,
                        _ => smooth,
                    };
                    (from, over, shape)
                }
            };
            let cols: Vec<Vec<f64>> = (0..10).map(|p| raw(from, over, shape, p)).collect();
            if cols.iter().all(|c| c.iter().all(|x| x.abs() < 1e-300)) {
                return None;
            }
            Some(Candidate {
                kind: EffectKind::PayloadChange,
                target: name.clone(),
                params: PAYLOAD_PARAMS.iter().map(|s| s.to_string()).collect(),
                cols,
                take_up_s: Some(over),
                shape: if shape == TakeUp::Steady && over > 0.0 {
                    vec![("take_up_steady".into(), 1.0)]
                } else {
                    Vec::new()
                },
                setting: Some(("from_s".into(), traj.t0 + from as f64 * traj.dt)),
                coords: Vec::new(),
                extra: Vec::new(),
            })
        })
        .collect();
    drop(series);
    let mut payload_cols = payload_cols.into_iter();
    for &b in &bodies {
        let cols: Vec<Vec<f64>> = payload_cols.by_ref().take(10).collect();
        if cols.iter().all(|c| c.iter().all(|x| x.abs() < 1e-300)) {
            continue;
        }
        // all ten inertial columns take part in the selection: with only
        // (m, m·c) the payload's own inertia m·|c|² is left in the residual
        // and lands on the neighbouring links
        let extra = Vec::new();
        out.push(Candidate {
            kind: EffectKind::Payload,
            target: m.joints[b].name.clone(),
            params: PAYLOAD_PARAMS.iter().map(|s| s.to_string()).collect(),
            cols,
            setting: None,
            coords: Vec::new(),
            extra,
            take_up_s: None,
            shape: Vec::new(),
        });
    }
    out.extend(changes.into_iter().flatten());
    out
}

/// A load change's start (input sample) and length (s) moved, from
/// `(from, over)` found on a grid of `spacing` seconds, to where `explained`
/// is largest: a pattern search whose steps halve down to a quarter of the
/// grid (the filter is wider than that) or one sample of `dt`, with the
/// start kept in `bounds`; with what it explains there.
fn refine_change(
    explained: impl Fn(usize, f64) -> Option<f64>,
    from: usize,
    over: f64,
    spacing: f64,
    dt: f64,
    bounds: (usize, usize),
) -> (usize, f64, f64) {
    let mut best = (
        from,
        over,
        explained(from, over).unwrap_or(f64::NEG_INFINITY),
    );
    let (mut step_t, mut step_l) = (spacing, 0.2 * over + spacing);
    let finest = dt.max(0.25 * spacing);
    while step_t >= finest || step_l >= finest {
        let di = ((step_t / dt).round() as usize).max(1);
        let (f, o, _) = best;
        let tries = [
            (f + di, o),
            (f.saturating_sub(di), o),
            (f, o + step_l),
            (f, (o - step_l).max(0.0)),
            // longer or shorter about the same middle
            (f.saturating_sub(di), o + 2.0 * di as f64 * dt),
            (f + di, (o - 2.0 * di as f64 * dt).max(0.0)),
        ];
        let mut moved = false;
        for (f, o) in tries {
            if f < bounds.0 || f >= bounds.1 {
                continue;
            }
            if let Some(e) = explained(f, o)
                && e > best.2
            {
                best = (f, o, e);
                moved = true;
            }
        }
        if !moved {
            step_t /= 2.0;
            step_l /= 2.0;
        }
    }
    best
}

/// The longest a load change may take its load up over, s (a log lifted
/// off the ground; a slower change is no longer a load taken up but a drift).
const MAX_TAKE_UP_S: f64 = 5.0;

/// The longest a load may drain or fill at a steady rate over, s.
const MAX_STEADY_S: f64 = 20.0;

/// A steady change is taken over a smooth one when what it leaves
/// unexplained is below this share of what the smooth one leaves.
const STEADY_MARGIN: f64 = 0.9;
