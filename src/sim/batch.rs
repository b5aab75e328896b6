//! Many scenarios of one model at once: [`run_batch`] runs built-in models
//! under RK4 [`LANES`] scenarios per SIMD group
//! ([`integrate_rk4_lanes`]) and the groups on all cores, with results
//! bit for bit those of [`Setup::run`] one by one.

use super::fixed::{WithFixed, with_fixed};
use super::integrate::Stats;
use super::integrate::{Method, integrate_rk4_lanes};
use super::run::{Outcome, Trajectory};
use super::scenario::Setup;
use super::system::{LaneController, LaneSystem};
use super::{LanePd, ScenarioController, SimError};
use crate::{FixedModel, Lanes, Model};
use rayon::prelude::*;
use std::sync::Mutex;
use std::time::Instant;

/// Scenarios per SIMD group: eight f64 fill an AVX-512 register (on CPUs
/// without it, two AVX2 registers, about as fast per scenario as four
/// lanes). feric8's forward dynamics measured 45 ns per scenario with eight
/// lanes (AVX-512), 64 with four (AVX2), 177 alone (`cargo bench --bench
/// generated -- feric8`).
pub const LANES: usize = 8;

/// Runs every setup on `model`, the way [`Setup::run`] runs one, and returns
/// the outcomes in the order of `setups`: trajectories, statistics and
/// errors are bit for bit those of `setup.run(model, …)`; only the wall time
/// differs (a lane reports the wall time of its whole group).
///
/// On a built-in model, RK4 setups with equal step, duration and sample
/// period (and the model's number of coordinates) run [`LANES`] at a time,
/// one per SIMD lane; everything else runs one by one. Groups and single
/// runs are spread over the cores (rayon). `done` is called with the number
/// of setups finished so far (increasing), from any thread.
pub fn run_batch(
    model: &(dyn Model + Sync),
    setups: &[Setup],
    done: &(dyn Fn(usize) + Sync),
) -> Vec<Result<Outcome, SimError>> {
    let jobs = plan(model, setups);
    // counted and reported under one lock, so that the count never goes back
    let finished = Mutex::new(0usize);
    let results: Vec<Vec<(usize, Result<Outcome, SimError>)>> = jobs
        .par_iter()
        .map(|job| {
            let out = match job {
                Job::Single(i) => vec![(*i, setups[*i].run(model, &mut |_| {}))],
                Job::Lanes(ix) => run_group(model, setups, ix),
            };
            if let Ok(mut n) = finished.lock() {
                *n += out.len();
                done(*n);
            }
            out
        })
        .collect();
    let mut slots: Vec<Option<Result<Outcome, SimError>>> = setups.iter().map(|_| None).collect();
    for (i, r) in results.into_iter().flatten() {
        slots[i] = Some(r);
    }
    slots
        .into_iter()
        .map(|r| {
            r.unwrap_or_else(|| {
                Err(SimError::InvalidArgument {
                    message: "setup not run".into(),
                })
            })
        })
        .collect()
}

/// A unit of work: one setup alone, or up to [`LANES`] in one group.
enum Job {
    Single(usize),
    Lanes(Vec<usize>),
}

/// Groups the setups that can share lanes (same RK4 step, duration and
/// sample period; built-in model; matching lengths), in their order.
fn plan(model: &dyn Model, setups: &[Setup]) -> Vec<Job> {
    let fixed = with_fixed(model, Probe).is_ok();
    let mut groups: Vec<((u64, u64, u64), Vec<usize>)> = Vec::new();
    let mut jobs = Vec::new();
    for (i, s) in setups.iter().enumerate() {
        let lanes_ok = fixed && s.q0.len() == model.dof() && s.qd0.len() == model.dof();
        match s.method {
            Method::Rk4 { step } if lanes_ok => {
                let key = (
                    step.to_bits(),
                    s.duration.to_bits(),
                    s.sample_period.to_bits(),
                );
                match groups
                    .iter_mut()
                    .find(|(k, g)| *k == key && g.len() < LANES)
                {
                    Some((_, g)) => g.push(i),
                    None => groups.push((key, vec![i])),
                }
            }
            _ => jobs.push(Job::Single(i)),
        }
    }
    jobs.extend(groups.into_iter().map(|(_, g)| {
        if g.len() == 1 {
            Job::Single(g[0])
        } else {
            Job::Lanes(g)
        }
    }));
    jobs
}

/// Whether a model is built in (see [`with_fixed`]).
struct Probe;

impl WithFixed for Probe {
    type Output = ();
    fn run<M: FixedModel<N> + Model, const N: usize>(self, _: &M) {}
}

/// Runs up to [`LANES`] compatible setups in one group (padded with copies
/// of the last, whose results are dropped).
fn run_group(
    model: &dyn Model,
    setups: &[Setup],
    ix: &[usize],
) -> Vec<(usize, Result<Outcome, SimError>)> {
    let group: Vec<&Setup> = ix.iter().map(|&i| &setups[i]).collect();
    match with_fixed(model, Group { setups: &group }) {
        Ok(Ok(outcomes)) => ix.iter().copied().zip(outcomes).collect(),
        // an error common to the group (arguments): each setup alone
        Ok(Err(_)) | Err(_) => ix
            .iter()
            .map(|&i| (i, setups[i].run(model, &mut |_| {})))
            .collect(),
    }
}

/// One SIMD group of setups.
struct Group<'s> {
    setups: &'s [&'s Setup],
}

impl WithFixed for Group<'_> {
    type Output = Result<Vec<Result<Outcome, SimError>>, SimError>;

    fn run<M: FixedModel<N> + Model, const N: usize>(self, model: &M) -> Self::Output {
        let s = self.setups;
        let Some(&first) = s.first() else {
            return Ok(Vec::new());
        };
        let Method::Rk4 { step } = first.method else {
            return Err(SimError::InvalidArgument {
                message: "a lane group needs RK4".into(),
            });
        };
        let pick = |l: usize| s[l.min(s.len() - 1)];
        let mut q = [Lanes::<LANES>::splat(0.0); N];
        let mut qd = q;
        for l in 0..LANES {
            Lanes::set_lane(&mut q, l, crate::as_array("q0", &pick(l).q0)?);
            Lanes::set_lane(&mut qd, l, crate::as_array("qd0", &pick(l).qd0)?);
        }
        let controllers: [ScenarioController; LANES] =
            core::array::from_fn(|l| pick(l).controller.clone());
        let start = Instant::now();
        let (stats, diverged, trajectories) = match LanePd::<N, LANES>::from_scenarios(&controllers)
        {
            Some(mut pd) => lanes_run(model, &mut pd, s, step, q, qd),
            None => {
                let mut each = controllers;
                lanes_run(model, &mut each, s, step, q, qd)
            }
        }?;
        let wall = start.elapsed().as_secs_f64();
        Ok(trajectories
            .into_iter()
            .zip(diverged)
            .map(|(trajectory, diverged)| match diverged {
                Some(e) => Err(e),
                None => Ok(Outcome {
                    trajectory,
                    stats: stats.clone(),
                    wall_time_s: wall,
                    duration: first.duration,
                    fixed_size: true,
                    lanes: LANES,
                }),
            })
            .collect())
    }
}

/// What a lane group's integration returns: statistics, where each lane
/// diverged, and the trajectories of the group's setups.
type LanesResult = Result<(Stats, [Option<SimError>; LANES], Vec<Trajectory>), SimError>;

/// Integrates one lane group under controllers `C`, recording the lanes of
/// `setups` (the others are padding). On x86-64 CPUs with AVX2 and FMA the
/// whole loop runs in code compiled for them (the lanes' arithmetic stays
/// in vector registers between the forward-dynamics calls).
fn lanes_run<M: FixedModel<N> + Model, C: LaneController<N, LANES>, const N: usize>(
    model: &M,
    controllers: &mut C,
    setups: &[&Setup],
    step: f64,
    q: [Lanes<LANES>; N],
    qd: [Lanes<LANES>; N],
) -> LanesResult {
    #[cfg(target_arch = "x86_64")]
    if crate::math::fma_detected() {
        // SAFETY: the CPU has AVX2 and FMA (detected at run time)
        return unsafe { lanes_run_avx2(model, controllers, setups, step, q, qd) };
    }
    lanes_loop(model, controllers, setups, step, q, qd)
}

/// [`lanes_loop`] compiled for x86-64 CPUs with AVX2 and FMA (with
/// AVX-512 enabled too, the loop measured slower; the forward dynamics
/// picks its AVX-512 variant by itself).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn lanes_run_avx2<M: FixedModel<N> + Model, C: LaneController<N, LANES>, const N: usize>(
    model: &M,
    controllers: &mut C,
    setups: &[&Setup],
    step: f64,
    q: [Lanes<LANES>; N],
    qd: [Lanes<LANES>; N],
) -> LanesResult {
    lanes_loop(model, controllers, setups, step, q, qd)
}

#[inline(always)]
fn lanes_loop<M: FixedModel<N> + Model, C: LaneController<N, LANES>, const N: usize>(
    model: &M,
    controllers: &mut C,
    setups: &[&Setup],
    step: f64,
    mut q: [Lanes<LANES>; N],
    mut qd: [Lanes<LANES>; N],
) -> LanesResult {
    let first = setups[0];
    let mut trajectories: Vec<Trajectory> = setups
        .iter()
        .map(|x| Trajectory::for_run(model, x.duration, x.sample_period))
        .collect();
    let mut sys = LaneSystem::new(model, controllers);
    let mut record = |sys: &mut LaneSystem<'_, M, C, N, LANES>,
                      t: f64,
                      q: &[Lanes<LANES>; N],
                      qd: &[Lanes<LANES>; N],
                      live: &[bool; LANES]| {
        let tau = sys.torque(t, q, qd);
        for (l, traj) in trajectories.iter_mut().enumerate() {
            if live[l] {
                let lane = |x: &[Lanes<LANES>; N]| Lanes::lane(x, l);
                traj.push(t, &lane(q), &lane(qd), &lane(&tau));
            }
        }
        Ok(())
    };
    let (stats, diverged) = integrate_rk4_lanes(
        &mut sys,
        step,
        0.0,
        first.duration,
        &mut q,
        &mut qd,
        first.sample_period,
        &mut record,
    )?;
    Ok((stats, diverged, trajectories))
}
