//! Link geometry: a joint frame moved along the parent's x or along its
//! axis, a link's twist, an axis tilted, a link mounted tilted on the base.

use super::Context;
use crate::diagnose::regressors::{
    Candidate, EffectKind, Layout, Trajectory, model_derivative, mount_tilted, moved_link,
    tilted_axis, twisted_link,
};
use sylva_codegen::{JointKind, Machine, Role};

/// The geometry candidates of every link (a frame change the columns of
/// which move no row by a thousandth of its noise is left out).
pub(super) fn candidates(cx: &Context) -> Vec<Candidate> {
    let Context {
        traj, layout, opts, ..
    } = *cx;
    let m = cx.machine();
    let free = cx.dynamics.free();
    let nominal = || cx.nominal();
    let mut out = Vec::new();
    // link geometry: the joint frame moved along the parent's x (DH `a`)
    // or along the joint axis (DH `d`; on a prismatic joint that is its
    // sensor offset), central differences of the whole model
    for (c, &index) in free.iter().enumerate() {
        let j = &m.joints[index];
        if matches!(j.role, Role::SpringDamper { .. }) {
            continue;
        }
        for kind in [EffectKind::LinkLength, EffectKind::LinkOffset] {
            if (kind == EffectKind::LinkOffset && j.kind == JointKind::Prismatic)
                || !opts.wants(kind, &j.name)
            {
                continue;
            }
            let h = 1e-4;
            let per = model_derivative(layout, traj, nominal(), moved_link(m, index, kind, h), h);
            let col = layout.stack(&per);
            // a centimetre that moves no row by a thousandth of its noise
            // (a frame moved along a vertical axis on a fixed base) is no
            // candidate: its column is rounding
            if col.iter().all(|x| (x * 0.01).abs() < 1e-3) {
                continue;
            }
            let param = if kind == EffectKind::LinkLength {
                "a"
            } else {
                "d"
            };
            out.push(Candidate::single(kind, j.name.clone(), param, col, None, c));
        }
    }
    // a link's twist and its axis direction, every link
    for (c, &index) in free.iter().enumerate() {
        let j = &m.joints[index];
        if matches!(j.role, Role::SpringDamper { .. }) {
            continue;
        }
        let h = 1e-4;
        // a hundredth of a radian that moves no row by a thousandth of its
        // noise is no candidate
        let visible = |col: &[f64]| col.iter().any(|x| (x * 0.01).abs() >= 1e-3);
        if opts.wants(EffectKind::LinkTwist, &j.name) {
            let per = model_derivative(layout, traj, nominal(), twisted_link(m, index, h), h);
            let col = layout.stack(&per);
            if visible(&col) {
                out.push(Candidate::single(
                    EffectKind::LinkTwist,
                    j.name.clone(),
                    "twist",
                    col,
                    None,
                    c,
                ));
            }
        }
        if opts.wants(EffectKind::AxisTilt, &j.name) {
            let cols = turned_cols(layout, traj, nominal(), h, |x, y| {
                tilted_axis(m, index, x, y)
            });
            if cols.iter().any(|c| visible(c)) {
                out.push(Candidate {
                    kind: EffectKind::AxisTilt,
                    target: j.name.clone(),
                    params: vec!["axis_x".into(), "axis_y".into()],
                    cols,
                    setting: None,
                    coords: vec![c],
                    extra: Vec::new(),
                    take_up_s: None,
                    shape: Vec::new(),
                });
            }
        }
    }
    // a link standing on a compliant base body, mounted tilted (on a fixed
    // base the same tilt is a terrain slope)
    for &index in free {
        let j = &m.joints[index];
        let on_base = j
            .parent
            .is_some_and(|p| crate::diagnose::apply::is_base_body(m, &m.joints[p].name));
        if !on_base || !opts.wants(EffectKind::MountTilt, &j.name) {
            continue;
        }
        let h = 1e-4;
        let cols = turned_cols(layout, traj, nominal(), h, |r, p| {
            mount_tilted(m, index, r, p)
        });
        out.push(Candidate {
            kind: EffectKind::MountTilt,
            target: j.name.clone(),
            params: vec!["tilt_roll".into(), "tilt_pitch".into()],
            cols,
            setting: None,
            coords: Vec::new(),
            extra: Vec::new(),
            take_up_s: None,
            shape: Vec::new(),
        });
    }
    out
}

/// The two stacked columns of a two-angle turn (an axis or a mount tilted
/// about x, then about y): central differences of the whole model turned
/// by `h` in each angle alone.
fn turned_cols(
    layout: &Layout,
    traj: &Trajectory<'_>,
    nominal: &[Vec<f64>],
    h: f64,
    turned: impl Fn(f64, f64) -> Machine,
) -> Vec<Vec<f64>> {
    [[h, 0.0], [0.0, h]]
        .iter()
        .map(|&[x, y]| layout.stack(&model_derivative(layout, traj, nominal, turned(x, y), h)))
        .collect()
}
