//! Reachable workspace of an arm in its vertical plane (Fig. 2 of the
//! reference paper): sweep two joints (boom and stick) over their limits
//! with every other coordinate at 0 (swing 0, base at home) and trace the
//! region the end-point covers. See `docs/workspace.md`.
//!
//! Method: the joint rectangle is cut into `resolution × resolution` cells,
//! each cell's image is approximated by two triangles, and the triangles are
//! rasterised into a bitmap of about `pixels` pixels across (a pixel is in
//! the region when its centre is in some triangle). The area is the pixel
//! count times the pixel area; the outlines are the pixel boundaries traced
//! into closed loops (outer boundaries counter-clockwise, holes clockwise)
//! and smoothed through edge midpoints. Extremes (reach, height) are found on
//! the joint grid and refined by a shrinking local search, so they are
//! exact to ~1e-9 m where the extreme is a smooth maximum (stretched arm) or
//! on a joint limit.

use std::fmt;
use std::str::FromStr;
use sylva_codegen::{Dynamics, JointKind, Machine, Vec3};

/// A workspace error: what is wrong and how to fix it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WorkspaceError {
    /// What is wrong.
    pub message: String,
    /// How to fix it.
    pub help: String,
}

impl WorkspaceError {
    fn new(message: impl Into<String>, help: impl Into<String>) -> Self {
        WorkspaceError {
            message: message.into(),
            help: help.into(),
        }
    }
}

impl fmt::Display for WorkspaceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}\n  help: {}", self.message, self.help)
    }
}

impl std::error::Error for WorkspaceError {}

/// Which Denavit–Hartenberg value an [`Edit`] changes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EditKey {
    /// `a`: distance from the parent's z axis along the parent's x axis, m
    /// (in the modified DH convention: the length of the *parent* link).
    A,
    /// `d`: offset along the link's own z axis, m.
    D,
}

impl EditKey {
    /// The TOML key.
    pub fn key(self) -> &'static str {
        match self {
            EditKey::A => "a",
            EditKey::D => "d",
        }
    }
}

/// A link-length edit `LINK.a=VALUE` or `LINK.d=VALUE` (metres).
#[derive(Clone, Debug, PartialEq)]
pub struct Edit {
    /// `[[link]]` name.
    pub link: String,
    /// The key.
    pub key: EditKey,
    /// New value, m.
    pub value: f64,
}

impl fmt::Display for Edit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}={}", self.link, self.key.key(), self.value)
    }
}

impl FromStr for Edit {
    type Err = WorkspaceError;
    fn from_str(s: &str) -> Result<Self, WorkspaceError> {
        let form = "write --set LINK.a=VALUE or LINK.d=VALUE (metres), e.g. --set pin.a=5.5";
        let (lhs, value) = s
            .split_once('=')
            .ok_or_else(|| WorkspaceError::new(format!("--set `{s}` has no `=`"), form))?;
        let (link, key) = lhs.trim().rsplit_once('.').ok_or_else(|| {
            WorkspaceError::new(format!("--set `{s}`: `{lhs}` is not LINK.KEY"), form)
        })?;
        let key = match key {
            "a" => EditKey::A,
            "d" => EditKey::D,
            other => {
                return Err(WorkspaceError::new(
                    format!(
                        "--set `{s}`: unknown key `{other}`; only the MDH lengths `a` and `d` can be set"
                    ),
                    form,
                ));
            }
        };
        let v: f64 = value.trim().parse().map_err(|_| {
            WorkspaceError::new(
                format!("--set `{s}`: `{}` is not a number", value.trim()),
                form,
            )
        })?;
        if !v.is_finite() {
            return Err(WorkspaceError::new(
                format!("--set `{s}`: the value must be finite"),
                form,
            ));
        }
        if link.is_empty() {
            return Err(WorkspaceError::new(
                format!("--set `{s}` names no link"),
                form,
            ));
        }
        Ok(Edit {
            link: link.to_string(),
            key,
            value: v,
        })
    }
}

/// Applies edits to the `[[link]]` tables of a machine TOML text (in memory,
/// with `toml_edit`); `file` labels errors.
pub fn apply_edits(src: &str, file: &str, edits: &[Edit]) -> Result<String, WorkspaceError> {
    let mut doc: toml_edit::DocumentMut = src.parse().map_err(|e| {
        WorkspaceError::new(
            format!("{file}: not valid TOML: {e}"),
            "fix the model file first",
        )
    })?;
    let links = doc.get_mut("link").and_then(|i| i.as_array_of_tables_mut());
    let Some(links) = links else {
        return Err(WorkspaceError::new(
            format!("{file} has no [[link]] tables"),
            "--set edits [[link]] tables",
        ));
    };
    let names: Vec<String> = links
        .iter()
        .filter_map(|t| t.get("name").and_then(|v| v.as_str()).map(str::to_string))
        .collect();
    for e in edits {
        let Some(t) = links
            .iter_mut()
            .find(|t| t.get("name").and_then(|v| v.as_str()) == Some(e.link.as_str()))
        else {
            return Err(WorkspaceError::new(
                format!("--set {e}: {file} has no [[link]] named `{}`", e.link),
                format!("the links are: {}", names.join(", ")),
            ));
        };
        if t.contains_key("origin") {
            return Err(WorkspaceError::new(
                format!(
                    "--set {e}: link `{}` gives its frame as an explicit `origin`, not by the MDH keys a/d",
                    e.link
                ),
                "edit the origin translation in the TOML file instead",
            ));
        }
        t.insert(e.key.key(), toml_edit::value(e.value));
    }
    Ok(doc.to_string())
}

/// What to sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSpec {
    /// The two joints swept over their limits (e.g. boom, stick).
    pub joints: [String; 2],
    /// End-point link and point in its frame; `None`: the origin of the
    /// child link of the second joint (the Hooke point of FERIC).
    pub point: Option<(String, Vec3)>,
    /// Joint-space cells per joint.
    pub resolution: usize,
    /// Bitmap size across the larger extent, pixels.
    pub pixels: usize,
    /// Height of the ground (base frame z), m, for the reach at ground level.
    pub ground: Option<f64>,
}

impl Default for SweepSpec {
    fn default() -> Self {
        SweepSpec {
            joints: ["boom".into(), "stick".into()],
            point: None,
            resolution: 400,
            pixels: 800,
            ground: None,
        }
    }
}

/// An extreme of the region and the joint values giving it.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Extreme {
    /// The value (m).
    pub value: f64,
    /// Joint values there, in `SweepSpec::joints` order (rad or m).
    pub joints: [f64; 2],
}

/// The reachable region in the arm plane. Coordinates: `reach` horizontal,
/// from the swing axis (or the first swept joint's axis when there is no
/// vertical axis upstream), positive towards the arm at q = 0; `height`
/// along base-frame z.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Region {
    /// Model name.
    pub model: String,
    /// Where reach is measured from (e.g. "axis of `swing`").
    pub reach_from: String,
    /// End-point link.
    pub end_link: String,
    /// End-point in that link's frame, m.
    pub end_point: Vec3,
    /// Swept joints.
    pub joints: [String; 2],
    /// Their limits (rad or m).
    pub limits: [(f64, f64); 2],
    /// Pixel size, m.
    pub pixel_m: f64,
    /// Area, m².
    pub area_m2: f64,
    /// Largest reach.
    pub max_reach: Extreme,
    /// Smallest reach (may be negative: behind the axis).
    pub min_reach: Extreme,
    /// Highest point.
    pub max_height: Extreme,
    /// Lowest point.
    pub min_height: Extreme,
    /// Ground height used, m.
    pub ground: Option<f64>,
    /// Largest reach on the ground line (`None`: no ground given, or the
    /// region does not reach it), m, ± a pixel.
    pub reach_at_ground: Option<f64>,
    /// Closed outlines (reach, height), m: outer boundaries counter-clockwise,
    /// holes clockwise.
    #[serde(skip)]
    pub outlines: Vec<Vec<[f64; 2]>>,
}

type V3 = [f64; 3];

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn unit(a: V3) -> V3 {
    let n = dot(a, a).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}

struct Plane<'a> {
    dynamics: &'a Dynamics,
    coords: [usize; 2],
    body: usize,
    point: Vec3,
    origin: V3,
    h: V3,
    up: V3,
}

impl Plane<'_> {
    fn at(&self, q1: f64, q2: f64) -> [f64; 2] {
        let mut q = vec![0.0; self.dynamics.dof()];
        q[self.coords[0]] = q1;
        q[self.coords[1]] = q2;
        let p = self.dynamics.point_position(&q, self.body, self.point);
        let r = [
            p[0] - self.origin[0],
            p[1] - self.origin[1],
            p[2] - self.origin[2],
        ];
        [dot(r, self.h), dot(p, self.up)]
    }
}

fn moves_with(m: &Machine, a: usize, b: usize) -> bool {
    let mut cur = Some(b);
    while let Some(i) = cur {
        if i == a {
            return true;
        }
        cur = m.joints[i].parent;
    }
    false
}

/// Computes the reachable region of `machine` for `spec`.
pub fn reachable_region(machine: &Machine, spec: &SweepSpec) -> Result<Region, WorkspaceError> {
    let m = machine;
    let names = || {
        m.joints
            .iter()
            .map(|j| j.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let dynamics = Dynamics::new(m.clone());
    let free = dynamics.free().to_vec();
    let mut joint_idx = [0usize; 2];
    let mut coords = [0usize; 2];
    let mut limits = [(0.0, 0.0); 2];
    for k in 0..2 {
        let name = &spec.joints[k];
        let Some(i) = m.joints.iter().position(|j| &j.name == name) else {
            return Err(WorkspaceError::new(
                format!("model `{}` has no joint `{name}`", m.name),
                format!(
                    "name two joints to sweep with --joints A,B; the joints are: {}",
                    names()
                ),
            ));
        };
        let Some(c) = free.iter().position(|&f| f == i) else {
            return Err(WorkspaceError::new(
                format!("joint `{name}` is locked in model `{}`", m.name),
                "use a model (variant) in which it moves",
            ));
        };
        let j = &m.joints[i];
        if j.kind != JointKind::Revolute {
            return Err(WorkspaceError::new(
                format!("joint `{name}` is prismatic; the planar sweep needs two revolute joints"),
                "name two revolute joints with --joints",
            ));
        }
        let Some(lim) = j.limits else {
            return Err(WorkspaceError::new(
                format!("joint `{name}` has no limits, so its sweep range is unknown"),
                format!(
                    "add `limits_deg = [lo, hi]` (or `limits` in rad) to the [[link]] table named \"{name}\" of the model TOML"
                ),
            ));
        };
        joint_idx[k] = i;
        coords[k] = c;
        limits[k] = lim;
    }
    if joint_idx[0] == joint_idx[1] {
        return Err(WorkspaceError::new(
            "the two swept joints are the same",
            "name two different joints",
        ));
    }
    let (body, point) = match &spec.point {
        Some((link, p)) => match m.joints.iter().position(|j| &j.name == link) {
            Some(b) => (b, *p),
            None => {
                return Err(WorkspaceError::new(
                    format!("--point: model `{}` has no link `{link}`", m.name),
                    format!("the links are: {}", names()),
                ));
            }
        },
        None => match m.joints.iter().position(|j| j.parent == Some(joint_idx[1])) {
            Some(b) => (b, [0.0; 3]),
            None => (joint_idx[1], [0.0; 3]),
        },
    };
    if spec.point.is_none() && !m.joints.iter().any(|j| j.parent == Some(joint_idx[1])) {
        return Err(WorkspaceError::new(
            format!(
                "link `{}` has no child link whose origin could be the end-point",
                spec.joints[1]
            ),
            format!(
                "give the end-point with --point {}:x,y,z (a point in that link's frame, m)",
                spec.joints[1]
            ),
        ));
    }
    for (k, &ji) in joint_idx.iter().enumerate() {
        if !moves_with(m, ji, body) {
            return Err(WorkspaceError::new(
                format!(
                    "the end-point (on link `{}`) does not move with joint `{}`",
                    m.joints[body].name, spec.joints[k]
                ),
                "choose a point on a link after both swept joints (--point LINK:x,y,z)",
            ));
        }
    }
    // the plane
    let zeros = vec![0.0; dynamics.dof()];
    let poses = dynamics.body_poses(&zeros);
    let axis = |i: usize| -> V3 {
        let a = m.joints[i].axis;
        unit(std::array::from_fn(|r| dot(poses[i].rotation[r], a)))
    };
    let u = axis(joint_idx[0]);
    if dot(cross(u, axis(joint_idx[1])), cross(u, axis(joint_idx[1]))).sqrt() > 1e-6 {
        return Err(WorkspaceError::new(
            format!(
                "the axes of `{}` and `{}` are not parallel: the end-point does not move in a plane",
                spec.joints[0], spec.joints[1]
            ),
            "sweep two joints with parallel axes (boom and stick of a crane)",
        ));
    }
    let z = [0.0, 0.0, 1.0];
    let upr: V3 = std::array::from_fn(|k| z[k] - dot(z, u) * u[k]);
    if dot(upr, upr).sqrt() < 1e-6 {
        return Err(WorkspaceError::new(
            format!(
                "the axis of `{}` is vertical: the arm moves in a horizontal plane",
                spec.joints[0]
            ),
            "the workspace is drawn in the vertical plane of an arm with horizontal boom and stick axes",
        ));
    }
    let up = unit(upr);
    // reach origin: a vertical axis upstream (swing), else the first swept axis
    let mut origin = poses[joint_idx[0]].origin;
    let mut reach_from = format!("axis of `{}`", spec.joints[0]);
    let mut cur = m.joints[joint_idx[0]].parent;
    while let Some(i) = cur {
        if m.joints[i].kind == JointKind::Revolute {
            let a = axis(i);
            if dot(cross(a, z), cross(a, z)).sqrt() < 1e-6 {
                origin = poses[i].origin;
                reach_from = format!("axis of `{}`", m.joints[i].name);
                break;
            }
        }
        cur = m.joints[i].parent;
    }
    let mut h = unit(cross(up, u));
    let p0 = dynamics.point_position(&zeros, body, point);
    if dot([p0[0] - origin[0], p0[1] - origin[1], p0[2] - origin[2]], h) < 0.0 {
        h = h.map(|x| -x);
    }
    let plane = Plane {
        dynamics: &dynamics,
        coords,
        body,
        point,
        origin,
        h,
        up,
    };

    // sample the joint rectangle
    let n = spec.resolution.max(2);
    let q_of = |k: usize, i: usize| limits[k].0 + (limits[k].1 - limits[k].0) * i as f64 / n as f64;
    let mut pts = vec![[0.0; 2]; (n + 1) * (n + 1)];
    for i in 0..=n {
        for j in 0..=n {
            pts[i * (n + 1) + j] = plane.at(q_of(0, i), q_of(1, j));
        }
    }
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in &pts {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    let pixel = ((x1 - x0).max(y1 - y0) / spec.pixels.max(16) as f64).max(1e-9);
    let ox = x0 - 2.0 * pixel;
    let oy = y0 - 2.0 * pixel;
    let w = ((x1 - x0) / pixel).ceil() as usize + 5;
    let hgt = ((y1 - y0) / pixel).ceil() as usize + 5;
    let mut grid = vec![false; w * hgt];
    let to_px = |p: [f64; 2]| [(p[0] - ox) / pixel, (p[1] - oy) / pixel];
    for i in 0..n {
        for j in 0..n {
            let a = to_px(pts[i * (n + 1) + j]);
            let b = to_px(pts[(i + 1) * (n + 1) + j]);
            let c = to_px(pts[(i + 1) * (n + 1) + j + 1]);
            let d = to_px(pts[i * (n + 1) + j + 1]);
            fill_triangle(&mut grid, w, hgt, a, b, c);
            fill_triangle(&mut grid, w, hgt, a, c, d);
        }
    }
    let count = grid.iter().filter(|&&b| b).count();
    let loops = trace(&grid, w, hgt);
    let outlines: Vec<Vec<[f64; 2]>> = loops
        .iter()
        .map(|l| {
            smooth(l)
                .into_iter()
                .map(|p| [ox + p[0] * pixel, oy + p[1] * pixel])
                .collect()
        })
        .collect();
    let reach_at_ground = spec.ground.and_then(|g| {
        outlines
            .iter()
            .flat_map(|l| {
                (0..l.len()).filter_map(move |k| {
                    let (a, b) = (l[k], l[(k + 1) % l.len()]);
                    if (a[1] - g) * (b[1] - g) <= 0.0 && a[1] != b[1] {
                        Some(a[0] + (g - a[1]) / (b[1] - a[1]) * (b[0] - a[0]))
                    } else {
                        None
                    }
                })
            })
            .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))))
    });
    let extreme = |f: &dyn Fn([f64; 2]) -> f64| -> Extreme {
        let (mut bi, mut bj, mut bv) = (0, 0, f64::NEG_INFINITY);
        for i in 0..=n {
            for j in 0..=n {
                let v = f(pts[i * (n + 1) + j]);
                if v > bv {
                    (bi, bj, bv) = (i, j, v);
                }
            }
        }
        let mut q = [q_of(0, bi), q_of(1, bj)];
        let mut step = [
            (limits[0].1 - limits[0].0) / n as f64,
            (limits[1].1 - limits[1].0) / n as f64,
        ];
        for _ in 0..200 {
            let mut best = (q, bv);
            for a in -2..=2 {
                for b in -2..=2 {
                    let c = [
                        (q[0] + f64::from(a) * step[0] / 2.0).clamp(limits[0].0, limits[0].1),
                        (q[1] + f64::from(b) * step[1] / 2.0).clamp(limits[1].0, limits[1].1),
                    ];
                    let v = f(plane.at(c[0], c[1]));
                    if v > best.1 {
                        best = (c, v);
                    }
                }
            }
            if best.1 > bv {
                (q, bv) = best;
            } else {
                step = [step[0] / 2.0, step[1] / 2.0];
                if step[0] < 1e-12 && step[1] < 1e-12 {
                    break;
                }
            }
        }
        Extreme {
            value: bv,
            joints: q,
        }
    };
    let max_reach = extreme(&|p| p[0]);
    let mut min_reach = extreme(&|p| -p[0]);
    min_reach.value = -min_reach.value;
    let max_height = extreme(&|p| p[1]);
    let mut min_height = extreme(&|p| -p[1]);
    min_height.value = -min_height.value;
    Ok(Region {
        model: m.name.clone(),
        reach_from,
        end_link: m.joints[body].name.clone(),
        end_point: point,
        joints: spec.joints.clone(),
        limits,
        pixel_m: pixel,
        area_m2: count as f64 * pixel * pixel,
        max_reach,
        min_reach,
        max_height,
        min_height,
        ground: spec.ground,
        reach_at_ground,
        outlines,
    })
}

/// Marks the pixels whose centres lie in the triangle (pixel coordinates).
fn fill_triangle(grid: &mut [bool], w: usize, h: usize, a: [f64; 2], b: [f64; 2], c: [f64; 2]) {
    let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    if area.abs() < 1e-12 {
        return;
    }
    let s = area.signum();
    let lo_x = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
    let hi_x = (a[0].max(b[0]).max(c[0]).ceil() as usize).min(w - 1);
    let lo_y = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
    let hi_y = (a[1].max(b[1]).max(c[1]).ceil() as usize).min(h - 1);
    let edge = |p: [f64; 2], q: [f64; 2], x: f64, y: f64| {
        s * ((q[0] - p[0]) * (y - p[1]) - (q[1] - p[1]) * (x - p[0]))
    };
    let eps = -1e-9 * area.abs();
    for yi in lo_y..=hi_y {
        let y = yi as f64 + 0.5;
        for xi in lo_x..=hi_x {
            let x = xi as f64 + 0.5;
            if edge(a, b, x, y) >= eps && edge(b, c, x, y) >= eps && edge(c, a, x, y) >= eps {
                grid[yi * w + xi] = true;
            }
        }
    }
}

/// Traces the boundaries of the filled pixels into closed loops of pixel
/// corners (filled side on the left: outer loops counter-clockwise).
fn trace(grid: &[bool], w: usize, h: usize) -> Vec<Vec<[f64; 2]>> {
    let filled = |x: isize, y: isize| {
        x >= 0
            && y >= 0
            && (x as usize) < w
            && (y as usize) < h
            && grid[y as usize * w + x as usize]
    };
    // directed edges keyed by start corner; direction 0 +x, 1 +y, 2 -x, 3 -y
    use std::collections::HashMap;
    let mut out: HashMap<(isize, isize), Vec<u8>> = HashMap::new();
    for y in 0..h as isize {
        for x in 0..w as isize {
            if !filled(x, y) {
                continue;
            }
            if !filled(x, y - 1) {
                out.entry((x, y)).or_default().push(0);
            }
            if !filled(x + 1, y) {
                out.entry((x + 1, y)).or_default().push(1);
            }
            if !filled(x, y + 1) {
                out.entry((x + 1, y + 1)).or_default().push(2);
            }
            if !filled(x - 1, y) {
                out.entry((x, y + 1)).or_default().push(3);
            }
        }
    }
    let step = |p: (isize, isize), d: u8| match d {
        0 => (p.0 + 1, p.1),
        1 => (p.0, p.1 + 1),
        2 => (p.0 - 1, p.1),
        _ => (p.0, p.1 - 1),
    };
    let mut starts: Vec<(isize, isize)> = out.keys().copied().collect();
    starts.sort_unstable();
    let mut loops = Vec::new();
    for s in starts {
        while let Some(d0) = out.get_mut(&s).and_then(|v| v.pop()) {
            let mut lp = vec![[s.0 as f64, s.1 as f64]];
            let mut p = step(s, d0);
            let mut d = d0;
            while p != s {
                lp.push([p.0 as f64, p.1 as f64]);
                let Some(v) = out.get_mut(&p) else { break };
                // prefer a left turn, then straight, then right
                let pick = [(d + 1) % 4, d, (d + 3) % 4]
                    .into_iter()
                    .find(|c| v.contains(c));
                let Some(nd) = pick else { break };
                v.retain(|&c| c != nd);
                d = nd;
                p = step(p, d);
            }
            if lp.len() >= 4 {
                loops.push(lp);
            }
        }
    }
    loops
}

/// Cuts the pixel staircase: edge midpoints, then collinear points dropped.
fn smooth(lp: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let n = lp.len();
    let mids: Vec<[f64; 2]> = (0..n)
        .map(|k| {
            let (a, b) = (lp[k], lp[(k + 1) % n]);
            [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0]
        })
        .collect();
    let m = mids.len();
    let mut out = Vec::with_capacity(m);
    for k in 0..m {
        let (a, b, c) = (mids[(k + m - 1) % m], mids[k], mids[(k + 1) % m]);
        let cr = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
        if cr.abs() > 1e-12 {
            out.push(b);
        }
    }
    out
}

/// Signed area of a closed polygon (counter-clockwise positive).
pub fn polygon_area(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    0.5 * (0..n)
        .map(|k| p[k][0] * p[(k + 1) % n][1] - p[(k + 1) % n][0] * p[k][1])
        .sum::<f64>()
}

/// An SVG with the outlines of every region (same plane), equal axis
/// scales, and the ground line if given.
pub fn render_svg(
    title: &str,
    regions: &[(&str, &Region)],
    ground: Option<f64>,
) -> Result<String, String> {
    use crate::plot::{Corner, Draw, Series, Styled, StyledChart, render_styled};
    let mut series = Vec::new();
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    let xs: Vec<Vec<Vec<f64>>> = regions
        .iter()
        .map(|(_, r)| {
            r.outlines
                .iter()
                .map(|l| l.iter().map(|p| p[0]).collect())
                .collect()
        })
        .collect();
    let ys: Vec<Vec<Vec<f64>>> = regions
        .iter()
        .map(|(_, r)| {
            r.outlines
                .iter()
                .map(|l| l.iter().map(|p| p[1]).collect())
                .collect()
        })
        .collect();
    for (k, (label, _)) in regions.iter().enumerate() {
        for (i, (x, y)) in xs[k].iter().zip(&ys[k]).enumerate() {
            for (&a, &b) in x.iter().zip(y) {
                x0 = x0.min(a);
                x1 = x1.max(a);
                y0 = y0.min(b);
                y1 = y1.max(b);
            }
            series.push(Styled {
                series: Series { label, x, y },
                draw: Draw::Outline,
                color: k,
                legend: i == 0,
            });
        }
    }
    if !x0.is_finite() {
        return Err("no region to draw".into());
    }
    let pad = 0.05 * (x1 - x0).max(y1 - y0);
    let gx = [x0 - pad, x1 + pad];
    let gy = ground.map(|g| [g, g]);
    if let Some(gy) = &gy {
        series.push(Styled {
            series: Series {
                label: "ground",
                x: &gx,
                y: gy,
            },
            draw: Draw::Dashed,
            color: 2,
            legend: true,
        });
        y0 = y0.min(gy[0]);
    }
    let ax = [0.0, 0.0];
    let ay = [y0 - pad, y1 + pad];
    series.push(Styled {
        series: Series {
            label: "swing axis",
            x: &ax,
            y: &ay,
        },
        draw: Draw::Dashed,
        color: 5,
        legend: false,
    });
    render_styled(&StyledChart {
        title,
        x_label: "reach from the axis (m)",
        y_label: "height, base frame z (m)",
        series,
        x_range: Some((x0.min(0.0) - pad, x1 + pad)),
        y_range: Some((y0 - pad, y1 + pad)),
        equal_aspect: true,
        legend_at: Corner::UpperLeft,
        size: (800, 640),
    })
}
