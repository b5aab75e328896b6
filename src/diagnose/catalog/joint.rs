//! Joint-local effects: friction in its forms, a spring, a ripple in the
//! angle, armature and a torque offset, at each actuated or passive joint.

use super::Context;
use crate::diagnose::regressors::{
    Candidate, EffectKind, PRESLIDING_MIN, best_match, best_setting, friction_smoothing,
    never_rests, only_best, pad_load, positive_match, presliding_grid, presliding_state,
    warmup_shape, warmup_times,
};
use sylva_codegen::{JointKind, Role};

/// The joint-local candidates of every actuated or passive coordinate.
pub(super) fn candidates(cx: &Context) -> Vec<Candidate> {
    let Context {
        traj,
        layout,
        residual,
        opts,
        ..
    } = *cx;
    let n = cx.dynamics.free().len();
    let mut out = Vec::new();
    let joint = |c: usize| cx.joint(c);
    let nominal = || cx.nominal();
    for c in 0..n {
        let j = joint(c);
        if layout.row_of(c).is_none() {
            continue;
        }
        let name = j.name.clone();
        let qd = |k: usize| traj.qd[k][c];
        match j.role {
            Role::Actuated | Role::Passive => {
                let passive = matches!(j.role, Role::Passive);
                let signal =
                    |f: &dyn Fn(usize) -> f64| traj.seen(c, (0..layout.samples).map(f).collect());
                // consistent filtering already gives g∗q̇ for the viscous term;
                // only switching effects need the kernel applied to them
                let vis = match traj.smooth.get(c) {
                    Some(crate::data::DerivativeSource::Gaussian { .. }) => {
                        (0..layout.samples).map(qd).collect()
                    }
                    _ => signal(&qd),
                };
                if let Some(col) = layout.single(c, |k| vis[k]) {
                    out.push(Candidate {
                        kind: if passive {
                            EffectKind::PassiveDamping
                        } else {
                            EffectKind::Viscous
                        },
                        target: name.clone(),
                        params: vec!["viscous".into()],
                        cols: vec![col],
                        setting: None,
                        coords: vec![c],
                        extra: Vec::new(),
                        take_up_s: None,
                        shape: Vec::new(),
                    });
                }
                let eps = friction_smoothing(j);
                // q̇|q̇| with the joint's smooth sign, as the model computes it
                let quad = signal(&|k| qd(k) * qd(k) * (qd(k) / eps).tanh());
                if let Some(col) = layout.single(c, |k| quad[k]) {
                    out.push(Candidate::single(
                        EffectKind::QuadraticDamping,
                        name.clone(),
                        "quadratic_damping",
                        col,
                        None,
                        c,
                    ));
                }
                let coul = signal(&|k| (qd(k) / eps).tanh());
                if let Some(col) = layout.single(c, |k| coul[k]) {
                    out.push(Candidate::single(
                        EffectKind::Coulomb,
                        name.clone(),
                        "coulomb",
                        col,
                        Some(("coulomb_smoothing", eps)),
                        c,
                    ));
                }
                // Coulomb levels that differ by direction: c |sign| (while
                // the joint always moves, an offset: left to it, and named)
                // (only where wanted: a refit of other effects skips the test)
                if opts.wants(EffectKind::CoulombAsymmetry, &name)
                    && !never_rests(&traj.qd.iter().map(|v| v[c]).collect::<Vec<f64>>())
                {
                    let asym_c = signal(&|k| (qd(k) / eps).tanh().powi(2));
                    if let Some(col) = layout.single(c, |k| asym_c[k]) {
                        out.push(Candidate::single(
                            EffectKind::CoulombAsymmetry,
                            name.clone(),
                            "coulomb_asymmetry",
                            col,
                            Some(("coulomb_smoothing", eps)),
                            c,
                        ));
                    }
                }
                // viscous friction that differs by direction: a |q̇|
                let asym = signal(&|k| qd(k) * (qd(k) / eps).tanh());
                if let Some(col) = layout.single(c, |k| asym[k]) {
                    out.push(Candidate::single(
                        EffectKind::ViscousAsymmetry,
                        name.clone(),
                        "viscous_asymmetry",
                        col,
                        Some(("coulomb_smoothing", eps)),
                        c,
                    ));
                }
                // a Coulomb level linear in the position (seal load along
                // the stroke)
                let slope = signal(&|k| traj.q[k][c] * (qd(k) / eps).tanh());
                if let Some(col) = layout.single(c, |k| slope[k]) {
                    out.push(Candidate::single(
                        EffectKind::CoulombSlope,
                        name.clone(),
                        "coulomb_slope",
                        col,
                        Some(("coulomb_smoothing", eps)),
                        c,
                    ));
                }
                // a Coulomb level that grows with the drive force: ∂τ/∂μ of
                // τ = u / (1 − μ s sign u) is |τ| s / (1 − μ s sign τ)
                // (only where wanted: the nominal τ is a pass over every sample)
                if !passive && opts.wants(EffectKind::CoulombLoad, &name) {
                    let mu = j.effects.coulomb_load;
                    let tau = nominal();
                    let load = signal(&|k| {
                        let (s, t) = ((qd(k) / eps).tanh(), tau[k][c]);
                        t.abs() * s / (1.0 - mu * s * t.signum())
                    });
                    if let Some(col) = layout.single(c, |k| load[k]) {
                        out.push(Candidate::single(
                            EffectKind::CoulombLoad,
                            name.clone(),
                            "coulomb_load",
                            col,
                            Some(("coulomb_smoothing", eps)),
                            c,
                        ));
                    }
                }
                // the same larger by Δ while back-driven: ∂τ/∂Δ of τ =
                // u/(1 − a sign u), a the model's share (its blend over
                // τ q̇ as the model's), the back-driven weight 1 − w
                if !passive && opts.wants(EffectKind::CoulombLoadFlow, &name) {
                    let (mu, back) = (j.effects.coulomb_load, j.effects.coulomb_load_back);
                    let tau = nominal();
                    let col = signal(&|k| {
                        let (s, t) = ((qd(k) / eps).tanh(), tau[k][c]);
                        let half_w = (t * qd(k) / sylva_codegen::LOAD_POWER_SMOOTHING).tanh();
                        let w = 0.5 + 0.5 * half_w;
                        let a = s * back.map_or(mu, |b| b + (mu - b) * w);
                        t.abs() * s * (1.0 - w) / (1.0 - a * t.signum())
                    });
                    if let Some(col) = layout.single(c, |k| col[k]) {
                        out.push(Candidate::single(
                            EffectKind::CoulombLoadFlow,
                            name.clone(),
                            "coulomb_load_back_excess",
                            col,
                            Some(("coulomb_smoothing", eps)),
                            c,
                        ));
                    }
                }
                // Stribeck: a settled velocity, else one candidate per velocity
                // of the grid (the selection's cross-validation picks, with
                // whatever else it has taken), else (a refit of given
                // effects) the velocity whose column best matches the residual
                let settled = opts
                    .stribeck_at
                    .iter()
                    .find(|(t, _)| *t == name)
                    .map(|s| vec![s.1]);
                let velocities = settled.unwrap_or_else(|| opts.stribeck_velocities.clone());
                let mut columns: Vec<(f64, f64, Vec<f64>)> = Vec::new();
                for &vs in &velocities {
                    let st = signal(&|k| {
                        let r = qd(k) / vs;
                        (-(r * r)).exp() * (qd(k) / eps).tanh()
                    });
                    let Some(col) = layout.single(c, |k| st[k]) else {
                        continue;
                    };
                    columns.push((best_match(&col, residual), vs, col));
                }
                for (_, vs, col) in only_best(opts, columns, |x| x.0) {
                    out.push(Candidate::single(
                        EffectKind::Stribeck,
                        name.clone(),
                        "stribeck_excess",
                        col,
                        Some(("stribeck_velocity", vs)),
                        c,
                    ));
                }
                // bearing friction growing with the force the joint carries
                // (at a passive joint: at a driven one the load hardly
                // changes, and a Coulomb level or `coulomb_load` is the same)
                if passive
                    && opts.wants(EffectKind::BearingFriction, &name)
                    && let Some(f) = cx.carried().get(c)
                {
                    let col = signal(&|k| f[k] * (qd(k) / eps).tanh());
                    if let Some(col) = layout.single(c, |k| col[k]) {
                        out.push(Candidate::single(
                            EffectKind::BearingFriction,
                            name.clone(),
                            "friction_radius",
                            col,
                            Some(("coulomb_smoothing", eps)),
                            c,
                        ));
                    }
                }
                // slide pads of a prismatic joint (a telescope's inner
                // section in its outer one): friction μ × what the pads
                // carry, the force across the axis and the bending moment
                // over the overlap L₀ − q, L₀ searched (or settled)
                if j.kind == JointKind::Prismatic
                    && opts.wants(EffectKind::PadFriction, &name)
                    && let Some(Some(w)) = cx.wrenches().get(c)
                {
                    let reach = (0..layout.samples)
                        .map(|k| traj.q[k][c])
                        .fold(f64::NEG_INFINITY, f64::max);
                    let col_at = |l0: f64| {
                        if l0 <= reach + PAD_MIN_OVERLAP {
                            return None;
                        }
                        let col =
                            signal(&|k| pad_load(&w[k], l0 - traj.q[k][c]) * (qd(k) / eps).tanh());
                        layout.single(c, |k| col[k])
                    };
                    let settled = opts.pad_at.iter().find(|x| x.0 == name).map(|x| x.1);
                    let found = match settled {
                        Some(l0) => col_at(l0).map(|col| (l0, col)),
                        None => best_pad_overlap(reach, residual, col_at),
                    };
                    if let Some((l0, col)) = found {
                        out.push(Candidate::single(
                            EffectKind::PadFriction,
                            name.clone(),
                            "pad_friction",
                            col,
                            Some(("pad_overlap", l0)),
                            c,
                        ));
                    }
                }
                // friction with presliding: its sign follows the travel
                // since the last reversal over δ (Dahl), not the speed
                // (only in a refit: `refine_presliding` tries it in place
                // of a Coulomb level the selection took)
                if opts.only.is_some() && opts.wants(EffectKind::CoulombPresliding, &name) {
                    let q: Vec<f64> = (0..layout.samples).map(|k| traj.q[k][c]).collect();
                    let col_at = |d: f64| {
                        let z = presliding_state(&q, d);
                        let col = signal(&|k| z[k]);
                        layout.single(c, |k| col[k])
                    };
                    let settled = opts.presliding_at.iter().find(|x| x.0 == name).map(|x| x.1);
                    let found = match settled {
                        Some(d) => col_at(d).map(|col| (d, col)),
                        None => best_log_setting(presliding_grid(), residual, col_at),
                    };
                    // (a distance below the grid is a sharp sign: a
                    // Coulomb level's; a level must come out positive)
                    let found = found.filter(|(d, col)| {
                        (settled.is_some() || *d >= PRESLIDING_MIN)
                            && positive_match(col, residual) > 0.0
                    });
                    if let Some((d, col)) = found {
                        out.push(Candidate::single(
                            EffectKind::CoulombPresliding,
                            name.clone(),
                            "coulomb_presliding",
                            col,
                            Some(("presliding", d)),
                            c,
                        ));
                    }
                }
                // friction warming up during the record: the viscous and
                // Coulomb signals times a decay in time, its mean removed
                // (the level itself is the plain candidate)
                if !passive {
                    for (kind, base, param) in [
                        (EffectKind::ViscousWarmup, &vis, "viscous_decay"),
                        (EffectKind::CoulombWarmup, &coul, "coulomb_decay"),
                    ] {
                        if !opts.wants(kind, &name) {
                            continue;
                        }
                        let mut columns = Vec::new();
                        for t in warmup_times(opts, kind, &name, layout.samples, traj.dt) {
                            let [w, dw] = warmup_shape(layout.samples, traj.dt, t);
                            let (Some(col), Some(dcol)) = (
                                layout.single(c, |k| w[k] * base[k]),
                                layout.single(c, |k| dw[k] * base[k]),
                            ) else {
                                continue;
                            };
                            columns.push((best_match(&col, residual), t, col, dcol));
                        }
                        // the change and its time constant's first order:
                        // a grid value off the true one is fitted through it
                        for (_, t, col, dcol) in only_best(opts, columns, |x| x.0) {
                            out.push(Candidate {
                                kind,
                                target: name.clone(),
                                params: vec![param.into(), "time_constant_shift".into()],
                                cols: vec![col, dcol],
                                setting: Some(("time_constant".into(), t)),
                                coords: vec![c, c],
                                extra: Vec::new(),
                                take_up_s: None,
                                shape: Vec::new(),
                            });
                        }
                    }
                }
                // a spring on the joint: k q + c (the state is filtered
                // consistently, so q itself stands for g∗q)
                if let (Some(kq), Some(one)) = (
                    layout.single(c, |k| traj.q[k][c]),
                    layout.single(c, |_| 1.0),
                ) {
                    out.push(Candidate {
                        kind: EffectKind::JointSpring,
                        target: name.clone(),
                        params: vec!["spring_stiffness".into(), "spring_force_at_zero".into()],
                        cols: vec![kq, one],
                        setting: None,
                        coords: vec![c, c],
                        extra: Vec::new(),
                        take_up_s: None,
                        shape: Vec::new(),
                    });
                }
                // a force periodic in q (cogging), at a joint without one
                if j.effects.ripple.is_none() && opts.wants(EffectKind::Ripple, &name) {
                    let settled = opts.ripple_at.iter().find(|x| x.0 == name).map(|x| x.1);
                    let period = settled.or_else(|| {
                        let (ri, rows) = (layout.row_of(c)?, layout.rows.len());
                        let outs = layout.out_samples();
                        let q: Vec<f64> = (0..outs)
                            .map(|i| traj.q[layout.input_index(i)][c])
                            .collect();
                        let y: Vec<f64> = (0..outs).map(|i| residual[i * rows + ri]).collect();
                        let revolute = j.kind == JointKind::Revolute;
                        crate::diagnose::ripple::best_period(&q, &y, revolute)
                    });
                    let columns = |p: f64| {
                        let w = std::f64::consts::TAU / p;
                        let (sin, cos): (Vec<f64>, Vec<f64>) = (0..layout.samples)
                            .map(|k| crate::math::sin_cos(w * traj.q[k][c]))
                            .unzip();
                        let (sin, cos) = (traj.seen(c, sin), traj.seen(c, cos));
                        Some((layout.single(c, |k| sin[k])?, layout.single(c, |k| cos[k])?))
                    };
                    let period = match (settled, period) {
                        (None, Some(p)) => Some(crate::diagnose::ripple::refine(p, |p| {
                            let (a, b) = columns(p)?;
                            crate::diagnose::change::explained(&[&a, &b], residual)
                        })),
                        (_, p) => p,
                    };
                    if let Some(p) = period
                        && let Some((a, b)) = columns(p)
                    {
                        out.push(Candidate {
                            kind: EffectKind::Ripple,
                            target: name.clone(),
                            params: vec!["ripple_sin".into(), "ripple_cos".into()],
                            cols: vec![a, b],
                            setting: Some(("ripple_period".into(), p)),
                            coords: vec![c, c],
                            extra: Vec::new(),
                            take_up_s: None,
                            shape: Vec::new(),
                        });
                    }
                }
                if !passive {
                    if let Some(col) = layout.single(c, |k| traj.qdd[k][c]) {
                        out.push(Candidate::single(
                            EffectKind::Armature,
                            name.clone(),
                            "armature",
                            col,
                            None,
                            c,
                        ));
                    }
                    if let Some(col) = layout.single(c, |_| 1.0) {
                        out.push(Candidate::single(
                            EffectKind::Offset,
                            name.clone(),
                            "offset",
                            col,
                            None,
                            c,
                        ));
                    }
                }
            }
            Role::SpringDamper { .. } => {}
        }
    }
    out
}

/// A coupling between each pair of actuated or passive coordinates with a
/// row: its stiffness column, q_b on a's row and q_a on b's (the state
/// filtered consistently, as for a joint spring). Not its damping: a
/// symmetric q̇ column takes most of a one-way force from a neighbour's
/// rate (a shared hydraulic line), whose other half drowns in the larger
/// joint's noise.
pub(super) fn coupling_candidates(cx: &Context) -> Vec<Candidate> {
    let (traj, layout) = (cx.traj, cx.layout);
    let coords: Vec<usize> = (0..cx.dynamics.free().len())
        .filter(|&c| {
            matches!(cx.joint(c).role, Role::Actuated | Role::Passive) && layout.row_of(c).is_some()
        })
        .collect();
    let mut out = Vec::new();
    for (i, &a) in coords.iter().enumerate() {
        for &b in &coords[i + 1..] {
            let target = format!("{}+{}", cx.joint(a).name, cx.joint(b).name);
            if !cx.opts.wants(EffectKind::JointCoupling, &target) {
                continue;
            }
            let col = |x: &[Vec<f64>]| {
                layout.stack_fn(layout.samples, |k, c| {
                    if c == a {
                        x[k][b]
                    } else if c == b {
                        x[k][a]
                    } else {
                        0.0
                    }
                })
            };
            out.push(Candidate {
                kind: EffectKind::JointCoupling,
                target,
                params: vec!["coupling_stiffness".into()],
                cols: vec![col(traj.q)],
                setting: None,
                coords: vec![a, b],
                extra: Vec::new(),
                take_up_s: None,
                shape: Vec::new(),
            });
        }
    }
    out
}

/// The least overlap of slide pads over the record, m: a joint extended to
/// within this of the far pad would have left it.
const PAD_MIN_OVERLAP: f64 = 0.1;

/// The pads' overlap at q = 0 whose column best matches the residual:
/// `reach` (the farthest q) plus 0.1 to 12.8 m on a grid 2^½ apart, then
/// refined between the best one's neighbours ([`best_log_setting`]).
fn best_pad_overlap(
    reach: f64,
    residual: &[f64],
    col_at: impl Fn(f64) -> Option<Vec<f64>>,
) -> Option<(f64, Vec<f64>)> {
    let grid = (0..=14).map(|i| PAD_MIN_OVERLAP * 2f64.powf(0.5 * i as f64 + 0.01));
    let (x, col) = best_log_setting(grid, residual, |x| col_at(reach + x))?;
    Some((reach + x, col))
}

/// Of the positive settings `grid` (2^½ apart), the one whose column best
/// matches the residual, refined between its neighbours by golden sections
/// on its logarithm.
fn best_log_setting(
    grid: impl IntoIterator<Item = f64>,
    residual: &[f64],
    col_at: impl Fn(f64) -> Option<Vec<f64>>,
) -> Option<(f64, Vec<f64>)> {
    let (l0, _) = best_setting(grid, residual, &col_at)?;
    let score = |x: f64| col_at(x).map_or(0.0, |c| best_match(&c, residual));
    let (mut a, mut b) = (l0.ln() - 0.35, l0.ln() + 0.35);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let at = |u: f64| u.exp();
    let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
    let (mut f1, mut f2) = (score(at(x1)), score(at(x2)));
    for _ in 0..12 {
        if f1 >= f2 {
            b = x2;
            (x2, f2) = (x1, f1);
            x1 = b - g * (b - a);
            f1 = score(at(x1));
        } else {
            a = x1;
            (x1, f1) = (x2, f2);
            x2 = a + g * (b - a);
            f2 = score(at(x2));
        }
    }
    let refined = at(0.5 * (a + b));
    let l0 = if score(refined) >= score(l0) {
        refined
    } else {
        l0
    };
    col_at(l0).map(|c| (l0, c))
}
