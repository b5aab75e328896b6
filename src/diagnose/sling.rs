//! A load hanging on a sling that the model holds rigidly.
//!
//! A crane's hook load, a grapple on chains: the mass hangs at distance L
//! below a point P of a link and swings, while the model (and a fitted
//! payload) holds it at P. The mass's acceleration is P's plus L·ü, u the
//! unit vector from P to the mass, so the real load pulls on P with
//! m·(g − a_P − L·ü) where the rigid one pulls with m·(g − a_P): the
//! difference asks the joints for J_Pᵀ·(m·L·ü). The swing u(t) is not
//! measured; it is simulated from the measured motion of P (a spherical
//! pendulum driven by P's acceleration, damped against the link's
//! rotation, starting at rest along the effective gravity), for a sling
//! length L and damping ratio ζ searched on a grid, P refined by the
//! moments of the fit. The column is linear in the mass.

use rayon::prelude::*;
use sylva_codegen::{Dynamics, Machine, add, cross, dot, mul_mm, mul_mtv, mul_mv, scale};

use super::regressors::{Layout, Trajectory, expand, free_positions, positive_match, wrench_tau};

type V3 = [f64; 3];

/// Where and how a load hangs: the settings that shape its column.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sling {
    /// Sling length L, m (from the hanging point to the load's centre).
    pub length: f64,
    /// Damping ratio ζ of the swing (against the link it hangs from).
    pub damping_ratio: f64,
    /// The hanging point P in the link's joint frame, m.
    pub point: V3,
}

impl Sling {
    /// The settings as named numbers, for the report and a refit.
    pub fn named(&self) -> Vec<(String, f64)> {
        vec![
            ("sling_length".into(), self.length),
            ("damping_ratio".into(), self.damping_ratio),
            ("point_x".into(), self.point[0]),
            ("point_y".into(), self.point[1]),
            ("point_z".into(), self.point[2]),
        ]
    }

    /// The settings back from [`Sling::named`].
    pub fn from_named(named: &[(String, f64)]) -> Option<Sling> {
        let get = |k: &str| named.iter().find(|x| x.0 == k).map(|x| x.1);
        Some(Sling {
            length: get("sling_length")?,
            damping_ratio: get("damping_ratio")?,
            point: [get("point_x")?, get("point_y")?, get("point_z")?],
        })
    }
}

/// One link's motion over the record: per sample its rotation world ←
/// link, angular velocity and acceleration and the origin's acceleration
/// minus gravity (link frame), and the generalized forces of a unit force
/// (three) and a unit moment (three) at its origin along its axes.
pub struct LinkMotion {
    rot: Vec<[V3; 3]>,
    w: Vec<V3>,
    wd: Vec<V3>,
    vd: Vec<V3>,
    /// Sample-major, `6 × n` per sample: force x, y, z, then moment x, y, z.
    unit: Vec<f64>,
    n: usize,
    gravity: f64,
    /// Unit vector along gravity (world frame).
    down: V3,
}

/// The motion of every link in `bodies` over the record (the order kept).
pub fn link_motions(
    dynamics: &Dynamics,
    traj: &Trajectory<'_>,
    bodies: &[usize],
) -> Vec<LinkMotion> {
    let m = dynamics.machine();
    let free = dynamics.free().to_vec();
    let n = free.len();
    let free_pos = free_positions(m, &free);
    let samples = traj.q.len();
    let per: Vec<Vec<(LinkState, Vec<f64>)>> = (0..samples)
        .into_par_iter()
        .map(|k| {
            let qa = expand(m, &traj.q[k], true);
            let qda = expand(m, &traj.qd[k], false);
            let qdda = expand(m, &traj.qdd[k], false);
            let (_, terms) = sylva_codegen::rnea_terms(m, &qa, &qda, &qdda, m.gravity);
            let world = world_rotations(m, &terms);
            bodies
                .iter()
                .map(|&b| {
                    let t = &terms[b];
                    let mut unit = vec![0.0; 6 * n];
                    for a in 0..6 {
                        let mut e = [0.0; 3];
                        e[a % 3] = 1.0;
                        let (f, mo) = if a < 3 { (e, [0.0; 3]) } else { ([0.0; 3], e) };
                        wrench_tau(
                            m,
                            &free_pos,
                            &terms,
                            b,
                            f,
                            mo,
                            &mut unit[a * n..(a + 1) * n],
                        );
                    }
                    ((world[b], t.w, t.wd, t.vd), unit)
                })
                .collect()
        })
        .collect();
    let gravity = dot(m.gravity, m.gravity).sqrt();
    (0..bodies.len())
        .map(|bi| LinkMotion {
            rot: per.iter().map(|s| s[bi].0.0).collect(),
            w: per.iter().map(|s| s[bi].0.1).collect(),
            wd: per.iter().map(|s| s[bi].0.2).collect(),
            vd: per.iter().map(|s| s[bi].0.3).collect(),
            unit: per.iter().flat_map(|s| s[bi].1.iter().copied()).collect(),
            n,
            gravity: if gravity > 0.0 { gravity } else { 9.80665 },
            down: if gravity > 0.0 {
                scale(m.gravity, 1.0 / gravity)
            } else {
                [0.0, 0.0, -1.0]
            },
        })
        .collect()
}

type LinkState = ([V3; 3], V3, V3, V3);

/// Rotation world ← link of every link.
fn world_rotations(m: &Machine, terms: &[sylva_codegen::BodyTerms<f64>]) -> Vec<[V3; 3]> {
    let mut out: Vec<[V3; 3]> = Vec::with_capacity(terms.len());
    for (i, j) in m.joints.iter().enumerate() {
        let r = match j.parent {
            Some(p) => mul_mm(&out[p], &terms[i].rot),
            None => terms[i].rot,
        };
        out.push(r);
    }
    out
}

impl LinkMotion {
    /// Samples of the record.
    pub fn samples(&self) -> usize {
        self.w.len()
    }

    /// The effective gravity g − a_P at point `p` (world frame) and the
    /// link's angular velocity (world frame), at sample k.
    fn drive(&self, k: usize, p: V3) -> (V3, V3) {
        let (w, wd) = (self.w[k], self.wd[k]);
        let vd_p = add(self.vd[k], add(cross(wd, p), cross(w, cross(w, p))));
        let r = &self.rot[k];
        (scale(mul_mv(r, vd_p), -1.0), mul_mv(r, w))
    }

    /// L·ü per sample in the link's frame: the swing's pull on P per unit
    /// mass beyond the rigid load's.
    pub fn swing(&self, sling: &Sling, dt: f64) -> Vec<V3> {
        let samples = self.samples();
        let l = sling.length.max(1e-3);
        let gamma = 2.0 * sling.damping_ratio * (self.gravity / l).sqrt();
        let acc = |u: V3, v: V3, (g, w): (V3, V3)| -> V3 {
            let along = dot(g, u);
            let tangential = add(g, scale(u, -along));
            let rel = add(v, scale(cross(w, u), -1.0));
            add(
                add(scale(tangential, 1.0 / l), scale(u, -dot(v, v))),
                scale(rel, -gamma),
            )
        };
        let mix = |a: (V3, V3), b: (V3, V3)| (scale(add(a.0, b.0), 0.5), scale(add(a.1, b.1), 0.5));
        let mut out = Vec::with_capacity(samples);
        if samples == 0 {
            return out;
        }
        // at rest along gravity when the record starts (a machine standing
        // still before it; the swing of one already moving is not known)
        let mut u = self.down;
        let mut here = self.drive(0, sling.point);
        let mut v = cross(here.1, u);
        for k in 0..samples {
            let a = acc(u, v, here);
            out.push(scale(mul_mtv(&self.rot[k], a), l));
            if k + 1 == samples {
                break;
            }
            let next = self.drive(k + 1, sling.point);
            let mid = mix(here, next);
            // RK4 over one sample, the drive linear in between
            let (u1, v1) = (u, v);
            let (k1u, k1v) = (v1, a);
            let (u2, v2) = (add(u, scale(k1u, dt / 2.0)), add(v, scale(k1v, dt / 2.0)));
            let (k2u, k2v) = (v2, acc(u2, v2, mid));
            let (u3, v3) = (add(u, scale(k2u, dt / 2.0)), add(v, scale(k2v, dt / 2.0)));
            let (k3u, k3v) = (v3, acc(u3, v3, mid));
            let (u4, v4) = (add(u, scale(k3u, dt)), add(v, scale(k3v, dt)));
            let (k4u, k4v) = (v4, acc(u4, v4, next));
            let step = |x: V3, a: V3, b: V3, c: V3, d: V3| {
                add(x, scale(add(add(a, scale(add(b, c), 2.0)), d), dt / 6.0))
            };
            u = step(u1, k1u, k2u, k3u, k4u);
            v = step(v1, k1v, k2v, k3v, k4v);
            // back on the sphere, the velocity tangent to it
            let norm = dot(u, u).sqrt();
            u = scale(u, 1.0 / norm);
            v = add(v, scale(u, -dot(v, u)));
            here = next;
        }
        out
    }

    /// The generalized forces (free coordinates, per sample) that hold a
    /// force `f[k]` (link frame) at point `p`; with `moment_about`, instead
    /// the moment of `f` about the origin along that axis alone (the
    /// derivative in p's coordinate of that axis).
    pub fn hold(&self, f: &[V3], p: V3, moment_about: Option<usize>) -> Vec<Vec<f64>> {
        let n = self.n;
        f.iter()
            .enumerate()
            .map(|(k, &fk)| {
                let unit = &self.unit[k * 6 * n..(k + 1) * 6 * n];
                let (force, moment) = match moment_about {
                    None => (fk, cross(p, fk)),
                    Some(a) => {
                        let mut e = [0.0; 3];
                        e[a] = 1.0;
                        ([0.0; 3], cross(e, fk))
                    }
                };
                (0..n)
                    .map(|c| {
                        (0..3)
                            .map(|a| force[a] * unit[a * n + c] + moment[a] * unit[(3 + a) * n + c])
                            .sum()
                    })
                    .collect()
            })
            .collect()
    }

    /// The generalized forces per unit mass of a load on `sling` (free
    /// coordinates, per sample).
    pub fn column(&self, sling: &Sling, dt: f64) -> Vec<Vec<f64>> {
        self.hold(&self.swing(sling, dt), sling.point, None)
    }
}

/// Sling lengths tried, m: a swing period from about 0.8 s to 7 s (each
/// 1.6× the one before; the refinement's golden section spans that).
const LENGTHS: [f64; 10] = [0.15, 0.24, 0.39, 0.63, 1.0, 1.6, 2.6, 4.2, 6.8, 11.0];

/// Damping ratios tried.
const DAMPING: [f64; 2] = [0.03, 0.15];

/// The grid's sling on `motion` whose column best matches `residual`, at
/// the point `start`, with its score (the residual energy it explains).
pub fn coarse_sling(
    motion: &LinkMotion,
    layout: &Layout,
    dt: f64,
    residual: &[f64],
    start: V3,
) -> Option<(Sling, f64)> {
    let eval = |s: &Sling| positive_match(&layout.stack(&motion.column(s, dt)), residual);
    let grid: Vec<(Sling, f64)> = LENGTHS
        .iter()
        .flat_map(|&length| {
            DAMPING.iter().map(move |&damping_ratio| Sling {
                length,
                damping_ratio,
                point: start,
            })
        })
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|s| {
            let v = eval(&s);
            (s, v)
        })
        .collect();
    let mut best: Option<(Sling, f64)> = None;
    for (s, v) in grid {
        if best.as_ref().is_none_or(|b| v > b.1) {
            best = Some((s, v));
        }
    }
    best.filter(|b| b.1 > 0.0)
}

/// [`coarse_sling`]'s sling refined: the point, the length and the damping
/// ratio in turns (golden sections; the point along the line from the
/// link's origin through `start`, its centre of mass, else by the moments
/// of a fit).
pub fn refine_sling(
    motion: &LinkMotion,
    layout: &Layout,
    dt: f64,
    residual: &[f64],
    (s, v): (Sling, f64),
    start: V3,
    reach: f64,
) -> (Sling, f64) {
    let eval = |s: &Sling| positive_match(&layout.stack(&motion.column(s, dt)), residual);
    let (mut s, mut v) = (s, v);
    for _ in 0..2 {
        // the point: along the line from the link's origin through its
        // centre of mass (a hook at a boom's tip, a grapple under a
        // stick's end), else by the moments of a fit
        let along = dot(start, start).sqrt();
        let moved = if along > 1e-6 {
            let dir = scale(start, 1.0 / along);
            let at = |x: f64| Sling {
                point: scale(dir, x),
                ..s
            };
            let (x, _) = golden(|x| eval(&at(x)), (0.0, (3.0 * along).min(reach)), 11);
            Some(at(x).point)
        } else {
            refit_point(motion, layout, dt, residual, &s, reach)
        };
        if let Some(p) = moved {
            let moved = Sling { point: p, ..s };
            let mv = eval(&moved);
            if mv > v {
                (s, v) = (moved, mv);
            }
        }
        // the length (log scale) and the damping ratio
        let (ls, lv) = golden(
            |x| {
                eval(&Sling {
                    length: x.exp(),
                    ..s
                })
            },
            (s.length.ln() - 0.5, s.length.ln() + 0.5),
            12,
        );
        if lv > v {
            (s, v) = (
                Sling {
                    length: ls.exp(),
                    ..s
                },
                lv,
            );
        }
        let (zs, zv) = golden(
            |x| {
                eval(&Sling {
                    damping_ratio: x,
                    ..s
                })
            },
            (
                (s.damping_ratio * 0.3).max(0.0),
                (s.damping_ratio * 2.5).clamp(0.05, 1.5),
            ),
            10,
        );
        if zv > v {
            (s, v) = (
                Sling {
                    damping_ratio: zs,
                    ..s
                },
                zv,
            );
        }
    }
    (s, v)
}

/// The maximum of `f` on `range` by golden sections (`steps` of them): the
/// argument and the value.
pub(crate) fn golden(f: impl Fn(f64) -> f64, range: (f64, f64), steps: usize) -> (f64, f64) {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = range;
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..steps {
        if fc > fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(d);
        }
    }
    if fc > fd { (c, fc) } else { (d, fd) }
}

/// The hanging point the moments of a least-squares fit give: the column
/// at `s` and its three derivatives in the point (the swing held fixed),
/// fitted to `residual`; `None` unless the mass is positive and the point
/// within `reach` of the link's origin.
fn refit_point(
    motion: &LinkMotion,
    layout: &Layout,
    dt: f64,
    residual: &[f64],
    s: &Sling,
    reach: f64,
) -> Option<V3> {
    let f = motion.swing(s, dt);
    let mut cols = vec![layout.stack(&motion.hold(&f, s.point, None))];
    for a in 0..3 {
        cols.push(layout.stack(&motion.hold(&f, s.point, Some(a))));
    }
    let k = cols.len();
    let a = nalgebra::DMatrix::from_fn(k, k, |i, j| dot_slices(&cols[i], &cols[j]));
    let b = nalgebra::DVector::from_fn(k, |i, _| dot_slices(&cols[i], residual));
    let x = a.clone().cholesky()?.solve(&b);
    if x[0].is_nan() || x[0] <= 0.0 {
        return None;
    }
    let p = [
        s.point[0] + x[1] / x[0],
        s.point[1] + x[2] / x[0],
        s.point[2] + x[3] / x[0],
    ];
    (dot(p, p).sqrt() <= reach && p.iter().all(|v| v.is_finite())).then_some(p)
}

fn dot_slices(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The hanging-load candidates: one per link with mass that an actuated or
/// passive joint moves (its best sling from the link's centre of mass, or
/// the settled one).
pub(crate) fn candidates(cx: &super::catalog::Context) -> Vec<super::regressors::Candidate> {
    use super::regressors::{Candidate, EffectKind};
    let super::catalog::Context {
        dynamics,
        traj,
        layout,
        residual,
        opts,
        ..
    } = *cx;
    let m = dynamics.machine();
    let bodies: Vec<usize> = (0..m.joints.len())
        .filter(|&b| {
            let j = &m.joints[b];
            j.body.mass > 0.0
                && matches!(
                    j.role,
                    sylva_codegen::Role::Actuated | sylva_codegen::Role::Passive
                )
                && opts.wants(EffectKind::HangingLoad, &j.name)
        })
        .collect();
    if bodies.is_empty() || layout.is_empty() || traj.q.len() < 8 {
        return Vec::new();
    }
    let reach = 2.0
        + m.joints
            .iter()
            .map(|j| dot(j.origin.translation, j.origin.translation).sqrt())
            .sum::<f64>();
    let motions = link_motions(dynamics, traj, &bodies);
    // the grid at every link, then refined where it explains at least 1 %
    // of the residual's energy and half the best link's share
    let energy: f64 = residual.iter().map(|x| x * x).sum();
    let coarse: Vec<Option<(Sling, f64)>> = bodies
        .iter()
        .zip(&motions)
        .map(|(&b, motion)| {
            let name = &m.joints[b].name;
            match opts.sling_at.iter().find(|x| &x.0 == name) {
                Some(x) => Some((x.1, f64::INFINITY)),
                None => coarse_sling(motion, layout, traj.dt, residual, m.joints[b].body.com),
            }
        })
        .collect();
    let top = coarse
        .iter()
        .flatten()
        .map(|x| x.1)
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    bodies
        .iter()
        .zip(&motions)
        .zip(coarse)
        .filter_map(|((&b, motion), coarse)| {
            let name = &m.joints[b].name;
            let (sling, v) = coarse?;
            let sling = if v.is_infinite() {
                sling
            } else {
                if v < 0.01 * energy || v < top / 2.0 {
                    return None;
                }
                let com = m.joints[b].body.com;
                refine_sling(motion, layout, traj.dt, residual, (sling, v), com, reach).0
            };
            let col = layout.stack(&motion.column(&sling, traj.dt));
            if col.iter().all(|x| *x == 0.0) {
                return None;
            }
            Some(Candidate {
                kind: EffectKind::HangingLoad,
                target: name.clone(),
                params: vec!["mass".into()],
                cols: vec![col],
                setting: None,
                coords: Vec::new(),
                extra: Vec::new(),
                take_up_s: None,
                shape: sling.named(),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::DerivativeSource;

    /// A cart on a horizontal rail (prismatic x), gravity along −z.
    fn cart() -> Dynamics {
        let toml = r#"
[machine]
name = "cart"
[[link]]
name = "cart"
joint = "prismatic"
role = "actuated"
axis = [1.0, 0.0, 0.0]
mass = 100.0
"#;
        Dynamics::new(sylva_codegen::parse_machine(toml, "cart.toml").expect("cart"))
    }

    /// The cart's motion accelerated at `a` from rest, over `samples` of `dt`.
    fn accelerated_cart(a: f64, samples: usize, dt: f64) -> LinkMotion {
        let dynamics = cart();
        let q: Vec<Vec<f64>> = (0..samples)
            .map(|k| vec![0.5 * a * (k as f64 * dt).powi(2)])
            .collect();
        let qd: Vec<Vec<f64>> = (0..samples).map(|k| vec![a * k as f64 * dt]).collect();
        let qdd = vec![vec![a]; samples];
        let smooth = vec![DerivativeSource::Measured];
        let traj = Trajectory {
            q: &q,
            qd: &qd,
            qdd: &qdd,
            smooth: &smooth,
            dt,
            t0: 0.0,
        };
        link_motions(&dynamics, &traj, &[0]).remove(0)
    }

    /// The cart accelerated at a constant `a` from rest: a pendulum starting
    /// at rest below it swings about the angle atan(a/g) with amplitude
    /// that angle, θ(t) = θe (1 − cos ωt), ω² = √(g² + a²)/L, so the
    /// horizontal L·ü is −L θe ω² cos ωt (small angles; the load lags, so
    /// at first the drive pushes the cart alone), and the rail's column is
    /// that: the drive force per kg the swing asks for beyond the rigid
    /// load's.
    #[test]
    fn a_pendulum_behind_an_accelerated_cart_swings_as_the_small_angle_solution() {
        let (a, l, dt) = (0.05, 1.5, 1e-3);
        let samples = 6000;
        let motion = accelerated_cart(a, samples, dt);
        let sling = Sling {
            length: l,
            damping_ratio: 0.0,
            point: [0.0; 3],
        };
        let g = 9.80665_f64;
        let theta = (a / g).atan();
        let w = ((g * g + a * a).sqrt() / l).sqrt();
        let swing = motion.swing(&sling, dt);
        let col = motion.column(&sling, dt);
        let peak = l * theta * w * w;
        for k in (0..samples).step_by(97) {
            let t = k as f64 * dt;
            let want = -peak * (w * t).cos();
            assert!(
                (swing[k][0] - want).abs() < 0.01 * peak,
                "t = {t}: {} vs {want}",
                swing[k][0]
            );
            // the rail carries the pull along x of the swing
            assert!((col[k][0] - swing[k][0]).abs() < 1e-12);
        }
        // the settings survive their names
        assert_eq!(Sling::from_named(&sling.named()), Some(sling));
    }

    /// A damped swing decays as e^(−ζ ω t).
    #[test]
    fn a_damped_swing_decays_at_its_damping_ratio() {
        let (a, l, dt, zeta) = (0.05, 1.0, 1e-3, 0.05);
        let samples = 20000;
        let motion = accelerated_cart(a, samples, dt);
        let swing = motion.swing(
            &Sling {
                length: l,
                damping_ratio: zeta,
                point: [0.0; 3],
            },
            dt,
        );
        let g = 9.80665_f64;
        let w = ((g * g + a * a).sqrt() / l).sqrt();
        // the envelope over one period near t1 and near t2
        let env = |t: f64| {
            let k0 = (t / dt) as usize;
            let period = (2.0 * std::f64::consts::PI / w / dt) as usize;
            swing[k0..k0 + period]
                .iter()
                .map(|s| s[0].abs())
                .fold(0.0, f64::max)
        };
        let (t1, t2) = (2.0, 14.0);
        let ratio = env(t2) / env(t1);
        let want = (-zeta * w * (t2 - t1)).exp();
        assert!((ratio / want - 1.0).abs() < 0.05, "{ratio} vs {want}");
    }
}
