//! Effects of the world: the gravity's magnitude and the terrain's slope.

use super::Context;
use crate::diagnose::regressors::{
    Candidate, EffectKind, model_derivative, scaled_gravity, tilted,
};

/// The gravity-scale and terrain-slope candidates.
pub(super) fn candidates(cx: &Context) -> Vec<Candidate> {
    let Context {
        traj, layout, opts, ..
    } = *cx;
    let m = cx.machine();
    let nominal = || cx.nominal();
    let mut out = Vec::new();
    // gravity magnitude: the model is linear in g (the preload follows it),
    // so a central difference is exact
    if opts.wants(EffectKind::GravityScale, "world") && m.gravity.iter().any(|g| *g != 0.0) {
        let h = 1e-3;
        let per = model_derivative(layout, traj, nominal(), scaled_gravity(m, 1.0 + h), h);
        out.push(Candidate {
            kind: EffectKind::GravityScale,
            target: "world".into(),
            params: vec!["gravity_scale".into()],
            cols: vec![layout.stack(&per)],
            setting: None,
            coords: Vec::new(),
            extra: Vec::new(),
            take_up_s: None,
            shape: Vec::new(),
        });
    }
    // terrain slope: finite differences of the whole model in the gravity direction
    if opts.wants(EffectKind::TerrainSlope, "world") {
        let slope_cols: Vec<Vec<f64>> = [0usize, 1]
            .iter()
            .map(|&axis| {
                let h = 1e-4;
                let per = model_derivative(layout, traj, nominal(), tilted(m, axis, h), h);
                layout.stack(&per)
            })
            .collect();
        out.push(Candidate {
            kind: EffectKind::TerrainSlope,
            target: "world".into(),
            params: vec!["slope_roll".into(), "slope_pitch".into()],
            cols: slope_cols,
            setting: None,
            coords: Vec::new(),
            extra: Vec::new(),
            take_up_s: None,
            shape: Vec::new(),
        });
    }
    out
}
