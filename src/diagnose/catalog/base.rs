//! The compliant base: stiffness, cubic stiffness, damping and offset of
//! its spring–dampers, one tyre's stiffness or damping, a tyre's ground
//! settling, and tyres that can only push.

use super::Context;
use crate::diagnose::regressors::{
    Candidate, EffectKind, best_match, liftoff_force, only_best, settling_shape, warmup_times,
};
use sylva_codegen::Role;

/// The base candidates (none on a machine without spring–damper
/// coordinates).
pub(super) fn candidates(cx: &Context) -> Vec<Candidate> {
    let Context {
        traj,
        layout,
        residual,
        opts,
        ..
    } = *cx;
    let m = cx.machine();
    let n = cx.dynamics.free().len();
    let joint = |c: usize| cx.joint(c);
    let mut out = Vec::new();
    // stiffness and damping: one group over all spring–damper coordinates
    let springs: Vec<usize> = (0..n)
        .filter(|&c| {
            matches!(joint(c).role, Role::SpringDamper { .. }) && layout.row_of(c).is_some()
        })
        .collect();
    if !springs.is_empty() {
        let mut kc = Vec::new();
        let mut k3c = Vec::new();
        let mut bc = Vec::new();
        let mut oc = Vec::new();
        for &c in &springs {
            let rest = joint(c).role.rest();
            kc.extend(layout.single(c, |k| traj.q[k][c] - rest));
            k3c.extend(layout.single(c, |k| (traj.q[k][c] - rest).powi(3)));
            bc.extend(layout.single(c, |k| traj.qd[k][c]));
            oc.extend(layout.single(c, |_| 1.0));
        }
        let names = |p: &str| {
            springs
                .iter()
                .map(|&c| format!("{p}_{}", joint(c).name))
                .collect()
        };
        out.push(Candidate {
            kind: EffectKind::BaseStiffness,
            target: "base".into(),
            params: names("stiffness"),
            cols: kc,
            setting: None,
            coords: springs.clone(),
            extra: Vec::new(),
            take_up_s: None,
            shape: Vec::new(),
        });
        // one tyre's stiffness: Δk (∂z/∂q)(∂z/∂q)ᵀ q, as a share of its k;
        // its damping: Δb (∂z/∂q)(∂z/∂q)ᵀ q̇, as a share of its b
        for t in &m.tyres {
            let lever: Vec<(usize, f64)> = t
                .lever()
                .iter()
                .filter_map(|(name, l)| {
                    springs
                        .iter()
                        .find(|&&c| joint(c).name == *name)
                        .map(|&c| (c, *l))
                })
                .collect();
            if lever.is_empty() {
                continue;
            }
            let rest = |c: usize| joint(c).role.rest();
            let kinds = [
                (EffectKind::TyreStiffness, "stiffness_scale", t.stiffness),
                (EffectKind::TyreDamping, "damping_scale", t.damping),
            ];
            for (kind, param, nominal) in kinds {
                if nominal <= 0.0 {
                    continue;
                }
                let stiffness = kind == EffectKind::TyreStiffness;
                let per: Vec<Vec<f64>> = (0..layout.samples)
                    .map(|k| {
                        let z: f64 = lever
                            .iter()
                            .map(|&(c, l)| {
                                l * if stiffness {
                                    traj.q[k][c] - rest(c)
                                } else {
                                    traj.qd[k][c]
                                }
                            })
                            .sum();
                        let mut v = vec![0.0; n];
                        for &(c, l) in &lever {
                            v[c] = nominal * z * l;
                        }
                        v
                    })
                    .collect();
                out.push(Candidate {
                    kind,
                    target: t.name.clone(),
                    params: vec![param.into()],
                    cols: vec![layout.stack(&per)],
                    setting: None,
                    coords: lever.iter().map(|x| x.0).collect(),
                    extra: Vec::new(),
                    take_up_s: None,
                    shape: Vec::new(),
                });
            }
            // the ground under it settling by S (1 − e^(−t/T)) from the
            // record's start: the tyre's force less k·S·(1 − e^(−t/T)),
            // which the model's spring term (+k z ∂z/∂q) misses by
            // +k·∂z/∂q·S·(1 − e^(−t/T)) (not centred: a base offset beside
            // it is the machine's own)
            let kind = EffectKind::TyreSettling;
            if t.stiffness <= 0.0 || !opts.wants(kind, &t.name) {
                continue;
            }
            let mut columns = Vec::new();
            for tc in warmup_times(opts, kind, &t.name, layout.samples, traj.dt) {
                let shapes = settling_shape(layout.samples, traj.dt, tc);
                let [a, b] = shapes.map(|w| {
                    let per: Vec<Vec<f64>> = (0..layout.samples)
                        .map(|k| {
                            let mut v = vec![0.0; n];
                            for &(c, l) in &lever {
                                v[c] = t.stiffness * l * w[k];
                            }
                            v
                        })
                        .collect();
                    layout.stack(&per)
                });
                columns.push((best_match(&a, residual), tc, a, b));
            }
            for (_, tc, a, b) in only_best(opts, columns, |x| x.0) {
                out.push(Candidate {
                    kind,
                    target: t.name.clone(),
                    params: vec!["settling".into(), "time_constant_shift".into()],
                    cols: vec![a, b],
                    setting: Some(("time_constant".into(), tc)),
                    coords: lever.iter().map(|x| x.0).collect(),
                    extra: Vec::new(),
                    take_up_s: None,
                    shape: Vec::new(),
                });
            }
        }
        if let Some(c) = liftoff_candidate(cx, &springs) {
            out.push(c);
        }
        out.push(Candidate {
            kind: EffectKind::BaseCubicStiffness,
            target: "base".into(),
            params: names("stiffness_cubic"),
            cols: k3c,
            setting: None,
            coords: springs.clone(),
            extra: Vec::new(),
            take_up_s: None,
            shape: Vec::new(),
        });
        out.push(Candidate {
            kind: EffectKind::BaseDamping,
            target: "base".into(),
            params: names("damping"),
            cols: bc,
            setting: None,
            coords: springs.clone(),
            extra: Vec::new(),
            take_up_s: None,
            shape: Vec::new(),
        });
        out.push(Candidate {
            kind: EffectKind::BaseOffset,
            target: "base".into(),
            params: names("offset"),
            cols: oc,
            setting: None,
            coords: springs.clone(),
            extra: Vec::new(),
            take_up_s: None,
            shape: Vec::new(),
        });
    }
    out
}

/// The lift-off candidate, when some tyre's linear force turns negative.
fn liftoff_candidate(cx: &Context, springs: &[usize]) -> Option<Candidate> {
    let Context {
        dynamics,
        traj,
        layout,
        opts,
        ..
    } = *cx;
    if !opts.wants(EffectKind::TyreLiftoff, "tyres") {
        return None;
    }
    let per = liftoff_force(dynamics, traj.q, traj.qd)?;
    if per.iter().all(|v| v.iter().all(|x| *x == 0.0)) {
        return None;
    }
    Some(Candidate {
        kind: EffectKind::TyreLiftoff,
        target: "tyres".into(),
        params: vec!["unilateral".into()],
        cols: vec![layout.stack(&per)],
        setting: None,
        coords: springs.to_vec(),
        extra: Vec::new(),
        take_up_s: None,
        shape: Vec::new(),
    })
}
