//! A link that bends: an elastic boom lumped as a hinge part-way along it.
//!
//! A long boom is not rigid: under the weight and the inertial loads of
//! what it carries it bends in the plane of its joint, which turns
//! everything beyond the bend (its own outer part, the stick, the head) a
//! little about the joint's axis. Lumped as a hinge at distance H along the
//! link towards its child joint, of compliance c = 1/K, and quasi-static
//! (the bending mode well above the motion), the hinge turns by
//! δ = −c·τ_H, τ_H the moment the hinge carries about the axis, so the
//! model evaluated at the measured angles (the joint's at its root, the
//! child's relative to the bent tip) is off by ∂τ/∂δ·δ. The column is
//! −∂τ/∂δ·τ_H, linear in c; H is a setting, from a grid of shares of the
//! distance to the child joint. At H = 0 it is `drive_compliance`.

use rayon::prelude::*;
use sylva_codegen::{Dynamics, Machine, Role};

use super::catalog::Context;
use super::regressors::{Candidate, EffectKind, Trajectory, best_setting};

type V3 = [f64; 3];

/// Shares of the distance to the child joint tried for the hinge.
const SHARES: [f64; 4] = [0.2, 0.35, 0.5, 0.7];

/// The link's first child joint's origin (link frame), where the hinge's
/// line runs to.
fn child_origin(m: &Machine, index: usize) -> Option<V3> {
    m.joints
        .iter()
        .find(|j| j.parent == Some(index))
        .map(|j| j.origin.translation)
}

/// The machine with a hinge inserted in link `index` at `hinge` (link
/// frame), about the link's own joint axis: the link's body and its
/// children move beyond it, the part before it massless. The hinge is the
/// joint after `index` (free coordinate after the link's).
pub fn hinged(m: &Machine, index: usize, hinge: V3) -> Machine {
    let mut t = m.clone();
    let link = t.joints[index].clone();
    let mut flex = link.clone();
    flex.name = format!("{}_flex", link.name);
    flex.parent = Some(index);
    flex.origin = sylva_codegen::Transform {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: hinge,
    };
    flex.role = Role::Passive;
    flex.effects = Default::default();
    flex.limits = None;
    flex.locked = None;
    flex.kind = sylva_codegen::JointKind::Revolute;
    flex.body.com = [
        link.body.com[0] - hinge[0],
        link.body.com[1] - hinge[1],
        link.body.com[2] - hinge[2],
    ];
    t.joints[index].body.mass = 0.0;
    t.joints[index].body.com = [0.0; 3];
    t.joints[index].body.inertia = [[0.0; 3]; 3];
    for j in t.joints.iter_mut() {
        match j.parent {
            Some(p) if p == index => {
                j.parent = Some(index + 1);
                let o = &mut j.origin.translation;
                *o = [o[0] - hinge[0], o[1] - hinge[1], o[2] - hinge[2]];
            }
            Some(p) if p > index => j.parent = Some(p + 1),
            _ => {}
        }
    }
    t.joints.insert(index + 1, flex);
    t
}

/// The generalized-force change per unit compliance of a hinge `along`
/// metres from link `index`'s origin towards its child joint, per sample
/// (free coordinates): the hinge's turn δ = −c·τ_H and its rates (τ_H the
/// moment it carries, its rates by differences) through the model's
/// partials in the hinge's coordinate (the machine with the hinge
/// inserted).
pub fn column(
    dynamics: &Dynamics,
    traj: &Trajectory<'_>,
    index: usize,
    along: f64,
    measured: Option<&[f64]>,
) -> Option<Vec<Vec<f64>>> {
    let m = dynamics.machine();
    let p = child_origin(m, index)?;
    let len = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    if len <= 0.0 || traj.q.len() < 3 {
        return None;
    }
    let hinge = p.map(|x| x * along / len);
    let c = dynamics.free().iter().position(|&i| i == index)?;
    let aug = Dynamics::new(hinged(m, index, hinge));
    let with = |x: &[f64], v: f64| {
        let mut y = x.to_vec();
        y.insert(c + 1, v);
        y
    };
    let drop = |mut x: Vec<f64>| -> (f64, Vec<f64>) {
        let h = x.remove(c + 1);
        (h, x)
    };
    // the hinge's moment at δ = 0: the link's measured drive torque less
    // the lever of the force it passes on (the model's), where the drive's
    // torque is measured (it holds the bending's own swing); else the model's
    let carried: Vec<f64> = (0..traj.q.len())
        .into_par_iter()
        .map(|k| {
            let t = aug.inverse_dynamics(
                &with(&traj.q[k], 0.0),
                &with(&traj.qd[k], 0.0),
                &with(&traj.qdd[k], 0.0),
            );
            let root = t[c];
            let hinge = drop(t).0;
            match measured.and_then(|m| m.get(k)) {
                Some(tau) => tau - (root - hinge),
                None => hinge,
            }
        })
        .collect();
    // (smoothed before its rates: a measured torque's noise differenced
    // twice would swamp them)
    let kernel = crate::data::filter::Kernels::gaussian(5.0, 1.0).k0;
    let carried = crate::data::filter::smooth_renormalised(&carried, &kernel, 1);
    let (rate, accel) = crate::data::correct::rates(&carried, traj.dt);
    // the model's partials in the hinge's (δ, δ̇, δ̈), every STEP-th sample
    // and linear between (they follow the smoothed state; the filters
    // downstream are far wider)
    let h = 1e-6;
    let n = traj.q.len();
    let knots: Vec<usize> = (0..n).step_by(STEP).chain(std::iter::once(n - 1)).collect();
    let parts: Vec<[Vec<f64>; 3]> = knots
        .par_iter()
        .map(|&k| {
            std::array::from_fn(|which| {
                let at = |s: f64| {
                    let v = |w: usize| if w == which { s } else { 0.0 };
                    drop(aug.inverse_dynamics(
                        &with(&traj.q[k], v(0)),
                        &with(&traj.qd[k], v(1)),
                        &with(&traj.qdd[k], v(2)),
                    ))
                    .1
                };
                let (a, b) = (at(h), at(-h));
                a.iter().zip(&b).map(|(x, y)| (x - y) / (2.0 * h)).collect()
            })
        })
        .collect();
    Some(
        (0..n)
            .into_par_iter()
            .map(|k| {
                let i = (k / STEP).min(knots.len() - 2);
                let (k0, k1) = (knots[i], knots[i + 1]);
                let w = if k1 > k0 {
                    (k - k0) as f64 / (k1 - k0) as f64
                } else {
                    0.0
                };
                let d = [-carried[k], -rate[k], -accel[k]];
                let mut out = vec![0.0; traj.q[k].len()];
                for (which, dk) in d.iter().enumerate() {
                    let (a, b) = (&parts[i][which], &parts[i + 1][which]);
                    for (o, (x, y)) in out.iter_mut().zip(a.iter().zip(b)) {
                        *o += dk * ((1.0 - w) * x + w * y);
                    }
                }
                out
            })
            .collect(),
    )
}

/// Samples between the points where the hinge's partials are computed.
const STEP: usize = 4;

/// The link-flex candidates: one per actuated or passive revolute link
/// with a child joint at least 0.5 m away, at the hinge position whose
/// column best matches the residual (or the settled one).
pub(crate) fn candidates(cx: &Context) -> Vec<Candidate> {
    let Context {
        dynamics,
        traj,
        layout,
        residual,
        opts,
        ..
    } = *cx;
    let tau = cx.channels.tau;
    let m = dynamics.machine();
    let mut out = Vec::new();
    for (c, &i) in dynamics.free().iter().enumerate() {
        let j = &m.joints[i];
        if !matches!(j.role, Role::Actuated | Role::Passive)
            || j.kind != sylva_codegen::JointKind::Revolute
            || !opts.wants(EffectKind::LinkFlex, &j.name)
        {
            continue;
        }
        let Some(p) = child_origin(m, i) else {
            continue;
        };
        let len = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        if len < 0.5 {
            continue;
        }
        let places: Vec<f64> = match opts.flex_at.iter().find(|x| x.0 == j.name) {
            Some(x) => vec![x.1],
            None => SHARES.iter().map(|s| s * len).collect(),
        };
        let measured = tau.get(c).copied().flatten();
        let Some((along, col)) = best_setting(places, residual, |along| {
            column(dynamics, traj, i, along, measured).map(|per| layout.stack(&per))
        }) else {
            continue;
        };
        out.push(Candidate {
            kind: EffectKind::LinkFlex,
            target: j.name.clone(),
            params: vec!["compliance".into()],
            cols: vec![col],
            setting: Some(("hinge_at".into(), along)),
            coords: vec![c],
            extra: Vec::new(),
            take_up_s: None,
            shape: Vec::new(),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hinge inserted at rest changes nothing of the machine's forces,
    /// and the moment it carries is the link's wrench from its parent moved
    /// to the hinge (the rigid machine's Newton–Euler pass).
    #[test]
    fn a_hinge_at_rest_is_transparent_and_carries_the_moment_at_its_point() {
        let m = sylva_codegen::load_machine(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("model/feric.toml"),
        )
        .expect("feric");
        let d = Dynamics::new(m.clone());
        let boom = m
            .joints
            .iter()
            .position(|j| j.name == "boom")
            .expect("boom");
        let hinge = [1.7, 0.1, 0.0];
        let aug = Dynamics::new(hinged(&m, boom, hinge));
        let c = d.free().iter().position(|&i| i == boom).expect("free");
        let n = d.free().len();
        let q: Vec<f64> = (0..n).map(|i| 0.1 * (i as f64 + 1.0).sin()).collect();
        let qd: Vec<f64> = (0..n).map(|i| 0.2 * (i as f64 + 2.0).cos()).collect();
        let qdd: Vec<f64> = (0..n).map(|i| 0.3 * (i as f64 + 0.5).sin()).collect();
        let ins = |x: &[f64]| {
            let mut y = x.to_vec();
            y.insert(c + 1, 0.0);
            y
        };
        let mut t = aug.inverse_dynamics(&ins(&q), &ins(&qd), &ins(&qdd));
        let at_hinge = t.remove(c + 1);
        let rigid = d.inverse_dynamics(&q, &qd, &qdd);
        for (a, b) in t.iter().zip(&rigid) {
            assert!((a - b).abs() < 1e-6 * (1.0 + b.abs()), "{a} vs {b}");
        }
        let full = |x: &[f64], p: bool| super::super::regressors::expand(&m, x, p);
        let (_, terms) = sylva_codegen::rnea_terms(
            &m,
            &full(&q, true),
            &full(&qd, false),
            &full(&qdd, false),
            m.gravity,
        );
        let (f, nm) = (terms[boom].f, terms[boom].n);
        let e = m.joints[boom].axis;
        let hxf = sylva_codegen::cross(hinge, f);
        let moved: f64 = (0..3).map(|a| (nm[a] - hxf[a]) * e[a]).sum();
        // (the rigid pass has no joint friction or springs on the hinge;
        // the generated forces add none there either)
        assert!(
            (at_hinge - moved).abs() < 1e-6 * (1.0 + moved.abs()),
            "{at_hinge} vs {moved}"
        );
    }
}
