//! End-point paths through timed way-points: one quintic polynomial per
//! segment and axis, matching position, velocity and acceleration at both
//! ends, so position, velocity and acceleration are continuous.
//!
//! Velocities at the way-points: as given, else 0 at the first and the last
//! way-point and, at an interior way-point, per axis the slope between its
//! neighbours `(p[i+1] − p[i−1]) / (t[i+1] − t[i−1])` (Catmull–Rom), or 0
//! where that axis turns or dwells there (so the path does not overshoot a
//! way-point that is an extreme of an axis). Accelerations at the way-points
//! are 0.

/// A 3-vector.
pub type V3 = [f64; 3];

/// One way-point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Waypoint {
    /// Time, s.
    pub t: f64,
    /// Position, m.
    pub position: V3,
    /// Velocity, m/s; `None` for the default rule (module documentation).
    pub velocity: Option<V3>,
}

/// A smooth path through way-points.
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    t: Vec<f64>,
    /// Per segment and axis: coefficients c0..c5 in τ = t − t_i.
    coef: Vec<[[f64; 6]; 3]>,
}

/// Position, velocity and acceleration at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Position, m.
    pub p: V3,
    /// Velocity, m/s.
    pub v: V3,
    /// Acceleration, m/s².
    pub a: V3,
}

/// Quintic on [0, h] with p, v, a given at both ends.
fn quintic(p0: f64, v0: f64, a0: f64, p1: f64, v1: f64, a1: f64, h: f64) -> [f64; 6] {
    let (h2, h3) = (h * h, h * h * h);
    let d = p1 - p0 - v0 * h - 0.5 * a0 * h2;
    let dv = v1 - v0 - a0 * h;
    let da = a1 - a0;
    let c3 = (10.0 * d - 4.0 * dv * h + 0.5 * da * h2) / h3;
    let c4 = (-15.0 * d + 7.0 * dv * h - da * h2) / (h3 * h);
    let c5 = (6.0 * d - 3.0 * dv * h + 0.5 * da * h2) / (h3 * h2);
    [p0, v0, 0.5 * a0, c3, c4, c5]
}

impl Path {
    /// A path through `points`, which must have at least two entries with
    /// strictly increasing times (checked by the task parser; here it
    /// panics).
    ///
    /// # Panics
    /// With fewer than two way-points or times that do not increase.
    pub fn new(points: &[Waypoint]) -> Path {
        assert!(points.len() >= 2, "a path needs two way-points");
        assert!(
            points.windows(2).all(|w| w[1].t > w[0].t),
            "way-point times must increase"
        );
        let n = points.len();
        let vel: Vec<V3> = (0..n)
            .map(|i| {
                if let Some(v) = points[i].velocity {
                    return v;
                }
                if i == 0 || i == n - 1 {
                    return [0.0; 3];
                }
                let (a, b, c) = (&points[i - 1], &points[i], &points[i + 1]);
                std::array::from_fn(|k| {
                    let (d0, d1) = (b.position[k] - a.position[k], c.position[k] - b.position[k]);
                    if d0 * d1 <= 0.0 {
                        0.0
                    } else {
                        (c.position[k] - a.position[k]) / (c.t - a.t)
                    }
                })
            })
            .collect();
        let coef = (0..n - 1)
            .map(|i| {
                let h = points[i + 1].t - points[i].t;
                std::array::from_fn(|k| {
                    quintic(
                        points[i].position[k],
                        vel[i][k],
                        0.0,
                        points[i + 1].position[k],
                        vel[i + 1][k],
                        0.0,
                        h,
                    )
                })
            })
            .collect();
        Path {
            t: points.iter().map(|p| p.t).collect(),
            coef,
        }
    }

    /// Start time, s.
    pub fn start(&self) -> f64 {
        self.t[0]
    }

    /// End time, s.
    pub fn end(&self) -> f64 {
        self.t[self.t.len() - 1]
    }

    /// Position, velocity and acceleration at `t` (clamped to the path's time span).
    pub fn at(&self, t: f64) -> Sample {
        let t = t.clamp(self.start(), self.end());
        let i = self
            .t
            .partition_point(|&ti| ti <= t)
            .clamp(1, self.t.len() - 1)
            - 1;
        let s = t - self.t[i];
        let mut out = Sample {
            t,
            p: [0.0; 3],
            v: [0.0; 3],
            a: [0.0; 3],
        };
        for k in 0..3 {
            let c = &self.coef[i][k];
            out.p[k] = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))));
            out.v[k] =
                c[1] + s * (2.0 * c[2] + s * (3.0 * c[3] + s * (4.0 * c[4] + s * 5.0 * c[5])));
            out.a[k] = 2.0 * c[2] + s * (6.0 * c[3] + s * (12.0 * c[4] + s * 20.0 * c[5]));
        }
        out
    }

    /// Samples every `step` seconds from the start, ending exactly at the end.
    pub fn sample(&self, step: f64) -> Vec<Sample> {
        let span = self.end() - self.start();
        let n = (span / step - 1e-9).ceil().max(1.0) as usize;
        (0..=n)
            .map(|k| {
                self.at(if k == n {
                    self.end()
                } else {
                    self.start() + k as f64 * step
                })
            })
            .collect()
    }
}
