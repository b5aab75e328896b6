//! The effect catalog: every candidate's columns along a trajectory.
//!
//! One [`Context`] holds what all families read (the model, the
//! trajectory, the layout, the residual, the shared partials, the
//! options, the channels); each family is one file and one function of
//! it. [`candidates`] runs them in a fixed order, so the selection sees
//! the same list for the same data.

mod base;
mod channel;
mod geometry;
mod joint;
mod payload;
mod reading;
mod world;

use super::regressors::{
    Candidate, Carried, CatalogOptions, EffectKind, Layout, Partials, Trajectory, carried_forces,
    carried_wrenches,
};
use rayon::prelude::*;
use std::sync::OnceLock;
use sylva_codegen::{Dynamics, Joint, Machine, Role};

/// The measured channels, per model coordinate.
#[derive(Clone, Copy)]
pub(crate) struct Channels<'a> {
    /// Coordinate names.
    pub names: &'a [String],
    /// Measured generalized force, where the record has it.
    pub tau: &'a [Option<&'a [f64]>],
    /// The model's generalized force per sample (all coordinates).
    pub tau_model: &'a [Vec<f64>],
    /// Whether the coordinate is actuated.
    pub actuated: &'a [bool],
}

/// What every catalog family reads.
pub(crate) struct Context<'a> {
    /// The nominal model.
    pub dynamics: &'a Dynamics,
    /// The trajectory in model coordinates.
    pub traj: &'a Trajectory<'a>,
    /// The stacked layout of the fit.
    pub layout: &'a Layout,
    /// The stacked residual (weighted, masked).
    pub residual: &'a [f64],
    /// The model's partials per coordinate, shared by the reading effects.
    pub parts: &'a Partials,
    /// Which candidates to build, and their settled settings.
    pub opts: &'a CatalogOptions,
    /// The measured channels.
    pub channels: Channels<'a>,
    nominal: OnceLock<Vec<Vec<f64>>>,
    carried: OnceLock<Vec<Vec<f64>>>,
    wrenches: OnceLock<Vec<Option<Vec<Carried>>>>,
}

impl<'a> Context<'a> {
    /// A context over the given parts; the nominal τ and the carried forces
    /// are computed when a family first asks for them.
    pub(crate) fn new(
        dynamics: &'a Dynamics,
        traj: &'a Trajectory<'a>,
        layout: &'a Layout,
        residual: &'a [f64],
        parts: &'a Partials,
        opts: &'a CatalogOptions,
        channels: Channels<'a>,
    ) -> Context<'a> {
        Context {
            dynamics,
            traj,
            layout,
            residual,
            parts,
            opts,
            channels,
            nominal: OnceLock::new(),
            carried: OnceLock::new(),
            wrenches: OnceLock::new(),
        }
    }

    /// The machine.
    pub(crate) fn machine(&self) -> &'a Machine {
        self.dynamics.machine()
    }

    /// The joint of free coordinate `c`.
    pub(crate) fn joint(&self, c: usize) -> &'a Joint {
        &self.machine().joints[self.dynamics.free()[c]]
    }

    /// The nominal τ at every sample, for the whole-model finite differences.
    pub(crate) fn nominal(&self) -> &[Vec<f64>] {
        self.nominal.get_or_init(|| {
            let (layout, traj, dynamics) = (self.layout, self.traj, self.dynamics);
            (0..layout.samples)
                .into_par_iter()
                .map(|k| dynamics.inverse_dynamics(&traj.q[k], &traj.qd[k], &traj.qdd[k]))
                .collect()
        })
    }

    /// The force each joint carries, per coordinate and sample.
    pub(crate) fn carried(&self) -> &[Vec<f64>] {
        self.carried
            .get_or_init(|| carried_forces(self.dynamics, self.traj))
    }

    /// What each prismatic joint carries across its axis, per sample
    /// ([`carried_wrenches`]), computed once.
    pub(crate) fn wrenches(&self) -> &[Option<Vec<Carried>>] {
        self.wrenches
            .get_or_init(|| carried_wrenches(self.dynamics, self.traj))
    }

    /// The stacked column of a reading error at coordinate `c` whose parts
    /// in (q, q̇, q̈) at sample k are `dir(k)` (`used`: the parts it has):
    /// the model's partials in `c` times them ([`Partials::reading`]).
    pub(crate) fn reading_column(
        &self,
        c: usize,
        used: [bool; 3],
        dir: impl Fn(usize) -> [f64; 3] + Sync,
    ) -> Vec<f64> {
        self.layout
            .stack(&self.parts.reading(self.dynamics, self.traj, c, used, dir))
    }

    /// The coordinates (index and joint) of an actuated or passive joint
    /// with a row in the fit that `kind` is wanted at: where a reading or
    /// link effect can be seen.
    pub(crate) fn links(&self, kind: EffectKind) -> impl Iterator<Item = (usize, &'a Joint)> + '_ {
        (0..self.dynamics.free().len())
            .map(|c| (c, self.joint(c)))
            .filter(move |(c, j)| {
                matches!(j.role, Role::Actuated | Role::Passive)
                    && self.layout.row_of(*c).is_some()
                    && self.opts.wants(kind, &j.name)
            })
    }
}

/// Every wanted candidate of the catalog, family by family.
pub(crate) fn candidates(cx: &Context) -> Vec<Candidate> {
    let mut out = joint::candidates(cx);
    out.extend(joint::coupling_candidates(cx));
    out.extend(base::candidates(cx));
    out.extend(payload::candidates(cx));
    out.extend(super::sling::candidates(cx));
    out.extend(world::candidates(cx));
    out.extend(reading::offset_candidates(cx));
    out.extend(geometry::candidates(cx));
    out.extend(channel::sensor_candidates(cx));
    out.extend(reading::compliance_candidates(cx));
    out.extend(channel::drift_candidates(cx));
    out.extend(reading::angle_gain_candidates(cx));
    out.extend(reading::angle_delay_candidates(cx));
    out.extend(reading::angle_drift_candidates(cx));
    out.extend(super::angle_ripple::candidates(cx));
    out.extend(super::cushion::candidates(cx));
    out.extend(super::flex::candidates(cx));
    out.extend(super::angle_ripple::play_candidates(cx));
    out.extend(reading::time_scale_candidates(cx));
    out.retain(|c| cx.opts.wants(c.kind, &c.target));
    out
}
