//! Second pass: raw structs → validated, resolved [`Machine`].

use super::ModelError;
use super::locate::{Ctx, Seg, join, kp};
use super::math;
use super::raw::{
    RawBase, RawCoupling, RawFile, RawGravity, RawInertia, RawKind, RawLink, RawPayload, RawRole,
    RawTyre, RawVariant,
};
use crate::machine::{
    Body, Joint, JointEffects, JointKind, Machine, Mat3, Ripple, Role, SpringCoupling, Stribeck,
    Transform, TyreSpring, Variant, Vec3,
};

type R<T> = Result<T, ModelError>;

/// Standard gravity, m/s², also used to convert kg/mm tyre stiffness.
const G0: f64 = 9.80665;
/// Default regularisation velocity of the smooth Coulomb sign, rad/s or m/s.
const DEFAULT_COULOMB_SMOOTHING: f64 = 0.01;
/// Names with a meaning of their own in `parent = ...` / `link = ...`.
const RESERVED: [&str; 2] = ["world", "base"];
/// Strict, reserved and edition-2024 keywords of Rust.
const KEYWORDS: [&str; 52] = [
    "as", "break", "const", "continue", "crate", "else", "enum", "extern", "false", "fn", "for",
    "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return",
    "self", "static", "struct", "super", "trait", "true", "type", "unsafe", "use", "where",
    "while", "async", "await", "dyn", "abstract", "become", "box", "do", "final", "macro",
    "override", "priv", "typeof", "unsized", "virtual", "yield", "try", "gen", "union",
];

/// The three possible base coordinates, in chain order world → bounce →
/// pitch → roll (so that wR0 = Ry(pitch)·Rx(roll), Eq. 2 of the paper).
const BASE_DOFS: [BaseDof; 3] = [BaseDof::Bounce, BaseDof::Pitch, BaseDof::Roll];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum BaseDof {
    Bounce,
    Pitch,
    Roll,
}

impl BaseDof {
    fn name(self) -> &'static str {
        match self {
            BaseDof::Bounce => "bounce",
            BaseDof::Pitch => "pitch",
            BaseDof::Roll => "roll",
        }
    }

    fn parse(s: &str) -> Option<BaseDof> {
        BASE_DOFS.iter().copied().find(|d| d.name() == s)
    }

    fn kind(self) -> JointKind {
        match self {
            BaseDof::Bounce => JointKind::Prismatic,
            BaseDof::Pitch | BaseDof::Roll => JointKind::Revolute,
        }
    }

    fn axis(self) -> Vec3 {
        match self {
            BaseDof::Bounce => [0.0, 0.0, 1.0],
            BaseDof::Pitch => [0.0, 1.0, 0.0],
            BaseDof::Roll => [1.0, 0.0, 0.0],
        }
    }

    fn units(self) -> (&'static str, &'static str) {
        match self {
            BaseDof::Bounce => ("N/m", "N·s/m"),
            BaseDof::Pitch | BaseDof::Roll => ("N·m/rad", "N·m·s/rad"),
        }
    }
}

// ---------------------------------------------------------------------------
// Scalar helpers

/// Human name of the last key of a path, e.g. `mass` or `com[1]`.
fn key_name(p: &[Seg<'_>]) -> String {
    let mut out = String::new();
    for seg in p.iter().rev() {
        match *seg {
            Seg::Index(i) => out = format!("[{i}]{out}"),
            Seg::Key(k) => {
                out = format!("{k}{out}");
                break;
            }
        }
    }
    out
}

fn finite(ctx: &Ctx<'_>, p: &[Seg<'_>], v: f64) -> R<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ctx.err(
            p,
            format!("`{}` = {v} is not a finite number", key_name(p)),
            "use an ordinary decimal number; inf and nan are not allowed",
        ))
    }
}

fn non_negative(ctx: &Ctx<'_>, p: &[Seg<'_>], v: f64, unit: &str) -> R<f64> {
    let v = finite(ctx, p, v)?;
    if v < 0.0 {
        return Err(ctx.err(
            p,
            format!("`{}` must not be negative, got {v} {unit}", key_name(p)),
            format!("give a value >= 0 (in {unit}) for `{}`", key_name(p)),
        ));
    }
    Ok(v)
}

fn positive(ctx: &Ctx<'_>, p: &[Seg<'_>], v: f64, unit: &str) -> R<f64> {
    let v = finite(ctx, p, v)?;
    if v <= 0.0 {
        return Err(ctx.err(
            p,
            format!("`{}` must be positive, got {v} {unit}", key_name(p)),
            format!("give a value > 0 (in {unit}) for `{}`", key_name(p)),
        ));
    }
    Ok(v)
}

fn vec3(ctx: &Ctx<'_>, p: &[Seg<'_>], v: &[f64; 3]) -> R<Vec3> {
    let mut out = [0.0; 3];
    for (k, (o, x)) in out.iter_mut().zip(v).enumerate() {
        *o = finite(ctx, &join(p, k), *x)?;
    }
    Ok(out)
}

/// An optional quantity given either in SI (`si_key`) or in degrees
/// (`deg_key`), at most one of them. Returns the SI value (rad).
fn angle_pair(
    ctx: &Ctx<'_>,
    table: &[Seg<'_>],
    si_key: &str,
    si: Option<f64>,
    deg_key: &str,
    deg: Option<f64>,
) -> R<Option<f64>> {
    match (si, deg) {
        (Some(_), Some(_)) => Err(both_error(ctx, table, si_key, deg_key)),
        (Some(v), None) => Ok(Some(finite(ctx, &join(table, si_key), v)?)),
        (None, Some(v)) => Ok(Some(finite(ctx, &join(table, deg_key), v)?.to_radians())),
        (None, None) => Ok(None),
    }
}

fn both_error(ctx: &Ctx<'_>, table: &[Seg<'_>], si_key: &str, deg_key: &str) -> ModelError {
    ctx.err(
        &join(table, deg_key),
        format!("both `{si_key}` and `{deg_key}` are given"),
        format!("give the value once: either `{si_key}` (SI units) or `{deg_key}` (degrees)"),
    )
}

fn deg_not_prismatic(ctx: &Ctx<'_>, p: &[Seg<'_>], si_key: &str, what: &str) -> ModelError {
    ctx.err(
        p,
        format!("`{}` is given for {what}, which is prismatic", key_name(p)),
        format!("degrees only make sense for revolute coordinates; use `{si_key}` in metres"),
    )
}

// ---------------------------------------------------------------------------
// Names

fn check_ident(ctx: &Ctx<'_>, p: &[Seg<'_>], name: &str, what: &str) -> R<()> {
    let mut chars = name.chars();
    let first_ok = chars
        .next()
        .is_some_and(|c| c.is_ascii_lowercase() || c == '_');
    let rest_ok = name
        .chars()
        .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    let has_letter = name.chars().any(|c| c.is_ascii_lowercase());
    if !(first_ok && rest_ok && has_letter) {
        let suggestion: String = name
            .chars()
            .map(|c| c.to_ascii_lowercase())
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        let suggestion = match suggestion.chars().next() {
            Some(c) if c.is_ascii_lowercase() => suggestion,
            _ => format!("j_{suggestion}"),
        };
        return Err(ctx.err(
            p,
            format!("{what} `{name}` is not a valid identifier"),
            format!(
                "names become Rust identifiers: use lowercase ASCII letters, digits and `_`, \
                 starting with a letter, e.g. `{suggestion}`"
            ),
        ));
    }
    if KEYWORDS.contains(&name) {
        return Err(ctx.err(
            p,
            format!("{what} `{name}` is a Rust keyword"),
            format!("names become Rust identifiers; pick another name, e.g. `{name}_`"),
        ));
    }
    Ok(())
}

/// Every name that must be unique: coordinates (base dofs and links) and
/// variants.
struct Names<'a> {
    defs: Vec<(String, Vec<Seg<'a>>)>,
}

impl<'a> Names<'a> {
    fn add(&mut self, ctx: &Ctx<'_>, name: &str, p: &[Seg<'a>]) -> R<()> {
        if let Some((_, first)) = self.defs.iter().find(|(n, _)| n == name) {
            let (line, _) = ctx.position(first);
            return Err(ctx.err(
                p,
                format!("duplicate name `{name}` (already used on line {line})"),
                "coordinates (links and base dofs) and variants share one namespace; \
                 rename one of them",
            ));
        }
        self.defs.push((name.to_string(), p.to_vec()));
        Ok(())
    }
}

// ---------------------------------------------------------------------------
// Mass properties

fn inertia(ctx: &Ctx<'_>, p: &[Seg<'_>], raw: &RawInertia) -> R<Mat3> {
    let f = |k: &str, v: f64| finite(ctx, &join(p, k), v);
    let i = math::inertia_tensor(
        f("ixx", raw.ixx)?,
        f("iyy", raw.iyy)?,
        f("izz", raw.izz)?,
        f("ixy", raw.ixy)?,
        f("iyz", raw.iyz)?,
        f("izx", raw.izx)?,
    );
    if let Some(problem) = math::inertia_problem(&i) {
        return Err(ctx.err(
            p,
            problem,
            "a real body has principal moments I1, I2, I3 >= 0 with I1 <= I2 + I3 (and \
             permutations); check the units (kg·m², about the COM) and the product sign \
             convention Ixy = ∫ x y dm (see docs/model-format.md)",
        ));
    }
    Ok(i)
}

fn body(
    ctx: &Ctx<'_>,
    table: &[Seg<'_>],
    mass: f64,
    com: Option<&[f64; 3]>,
    raw_inertia: Option<&RawInertia>,
) -> R<Body> {
    let mass = non_negative(ctx, &join(table, "mass"), mass, "kg")?;
    let com = match com {
        Some(c) => vec3(ctx, &join(table, "com"), c)?,
        None => [0.0; 3],
    };
    let inertia = match raw_inertia {
        Some(raw) => inertia(ctx, &join(table, "inertia"), raw)?,
        None => [[0.0; 3]; 3],
    };
    if mass == 0.0 && inertia.iter().flatten().any(|&x| x != 0.0) {
        return Err(ctx.err(
            &join(table, "inertia"),
            "a body with `mass = 0` has a non-zero inertia",
            "give the real mass, or set all inertia entries to 0 for a massless body",
        ));
    }
    Ok(Body { mass, com, inertia })
}

// ---------------------------------------------------------------------------
// Gravity

fn gravity(ctx: &Ctx<'_>, raw: Option<&RawGravity>) -> R<Vec3> {
    let Some(g) = raw else {
        return Ok([0.0, 0.0, -G0]);
    };
    let t = kp!["gravity"];
    let mag = match g.g {
        Some(v) => non_negative(ctx, &join(&t, "g"), v, "m/s²")?,
        None => G0,
    };
    let roll = angle_pair(
        ctx,
        &t,
        "slope_roll",
        g.slope_roll,
        "slope_roll_deg",
        g.slope_roll_deg,
    )?
    .unwrap_or(0.0);
    let pitch = angle_pair(
        ctx,
        &t,
        "slope_pitch",
        g.slope_pitch,
        "slope_pitch_deg",
        g.slope_pitch_deg,
    )?
    .unwrap_or(0.0);
    // Terrain-fixed world frame w, true-horizontal frame h: hRw = Rx(roll)·Ry(pitch).
    let h_r_w = math::mul(&math::rot_x(roll), &math::rot_y(pitch));
    Ok(math::mul_vec(&math::transpose(&h_r_w), &[0.0, 0.0, -mag]))
}

// ---------------------------------------------------------------------------
// Base

/// Validated tyre data (damping resolved once the total mass is known).
struct Tyre {
    name: String,
    x: f64,
    y: f64,
    k: f64,
    /// Factor on `k` (the damping stays that of `k`).
    scale: f64,
    damping: TyreDamping,
    /// Factor on the resolved damping.
    damping_scale: f64,
}

enum TyreDamping {
    /// b given directly, N·s/m.
    Coefficient(f64),
    /// ζ and the supported mass (None: share of the total machine mass).
    Ratio(f64, Option<f64>),
}

enum Compliance {
    None,
    Totals([(f64, f64); 3]),
    Tyres(Vec<Tyre>),
}

fn base_dofs(ctx: &Ctx<'_>, base: &RawBase) -> R<Vec<BaseDof>> {
    let mut listed: Vec<BaseDof> = Vec::new();
    for (i, name) in base.dofs.iter().enumerate() {
        let p = kp!["base", "dofs", i];
        let Some(d) = BaseDof::parse(name) else {
            return Err(ctx.err(
                &p,
                format!("unknown base dof `{name}`"),
                "base dofs are a subset of \"bounce\", \"roll\", \"pitch\"; \
                 use `dofs = []` for a rigid base",
            ));
        };
        if listed.contains(&d) {
            return Err(ctx.err(
                &p,
                format!("base dof `{name}` is listed twice"),
                "list each base dof at most once",
            ));
        }
        listed.push(d);
    }
    Ok(BASE_DOFS
        .iter()
        .copied()
        .filter(|d| listed.contains(d))
        .collect())
}

fn tyre(ctx: &Ctx<'_>, i: usize, t: &RawTyre) -> R<Tyre> {
    let p = kp!["base", "tyre", i];
    let what = t
        .name
        .as_deref()
        .map_or_else(|| format!("tyre #{}", i + 1), |n| format!("tyre `{n}`"));
    let x = finite(ctx, &kp!["base", "tyre", i, "position", 0], t.position[0])?;
    let y = finite(ctx, &kp!["base", "tyre", i, "position", 1], t.position[1])?;
    let k = match (t.stiffness, t.stiffness_kg_per_mm) {
        (Some(_), Some(_)) => {
            return Err(both_error(ctx, &p, "stiffness", "stiffness_kg_per_mm"));
        }
        (Some(k), None) => non_negative(ctx, &join(&p, "stiffness"), k, "N/m")?,
        (None, Some(k)) => {
            non_negative(ctx, &join(&p, "stiffness_kg_per_mm"), k, "kg/mm")? * G0 * 1000.0
        }
        (None, None) => {
            return Err(ctx.err(
                &p,
                format!("{what} has no stiffness"),
                "add `stiffness = <N/m>` or `stiffness_kg_per_mm = <kg/mm>` (exactly one)",
            ));
        }
    };
    let supported = match t.supported_mass {
        Some(m) => Some(positive(ctx, &join(&p, "supported_mass"), m, "kg")?),
        None => None,
    };
    let damping = match (t.damping, t.damping_ratio) {
        (Some(_), Some(_)) => return Err(both_error(ctx, &p, "damping", "damping_ratio")),
        (Some(b), None) => {
            if t.supported_mass.is_some() {
                return Err(ctx.err(
                    &join(&p, "supported_mass"),
                    "`supported_mass` is only used with `damping_ratio`",
                    "remove `supported_mass`, or give `damping_ratio` instead of `damping`",
                ));
            }
            TyreDamping::Coefficient(non_negative(ctx, &join(&p, "damping"), b, "N·s/m")?)
        }
        (None, Some(z)) => TyreDamping::Ratio(
            non_negative(ctx, &join(&p, "damping_ratio"), z, "")?,
            supported,
        ),
        (None, None) => {
            return Err(ctx.err(
                &p,
                format!("{what} has no damping"),
                "add `damping = <N·s/m>` or `damping_ratio = <zeta>` (exactly one)",
            ));
        }
    };
    let factor = |key: &str, v: Option<f64>| match v {
        Some(s) => non_negative(ctx, &join(&p, key), s, "(a factor)"),
        None => Ok(1.0),
    };
    let scale = factor("stiffness_scale", t.stiffness_scale)?;
    let damping_scale = factor("damping_scale", t.damping_scale)?;
    let name = t.name.clone().unwrap_or_else(|| format!("tyre #{}", i + 1));
    Ok(Tyre {
        name,
        x,
        y,
        k,
        scale,
        damping,
        damping_scale,
    })
}

fn compliance(ctx: &Ctx<'_>, base: &RawBase, dofs: &[BaseDof]) -> R<Compliance> {
    let totals = base.stiffness.is_some() || base.damping.is_some();
    if totals && !base.tyre.is_empty() {
        let key = if base.stiffness.is_some() {
            "stiffness"
        } else {
            "damping"
        };
        return Err(ctx.err(
            &kp!["base", key],
            "base compliance is given both as totals (`stiffness`/`damping`) and as \
             `[[base.tyre]]`",
            "describe the base compliance one way only: remove the totals or the tyres",
        ));
    }
    if !base.tyre.is_empty() {
        let tyres = base
            .tyre
            .iter()
            .enumerate()
            .map(|(i, t)| tyre(ctx, i, t))
            .collect::<R<Vec<_>>>()?;
        return Ok(Compliance::Tyres(tyres));
    }
    if dofs.is_empty() {
        if let Some(sd) = &base.stiffness {
            // Validate the numbers even though a rigid base ignores them.
            for v in [sd.bounce, sd.roll, sd.pitch].into_iter().flatten() {
                finite(ctx, &kp!["base", "stiffness"], v)?;
            }
        }
        return Ok(Compliance::None);
    }
    let Some(stiffness) = &base.stiffness else {
        return Err(ctx.err(
            &kp!["base", "dofs"],
            "the base has compliant dofs but neither `stiffness` nor `[[base.tyre]]`",
            "add totals `stiffness = { bounce = ..., roll = ..., pitch = ... }` (and `damping`), \
             or a list of `[[base.tyre]]`; use `dofs = []` for a rigid base",
        ));
    };
    let get = |sd: &super::raw::RawBaseSd, d: BaseDof| match d {
        BaseDof::Bounce => sd.bounce,
        BaseDof::Pitch => sd.pitch,
        BaseDof::Roll => sd.roll,
    };
    let mut out = [(0.0, 0.0); 3];
    for (slot, d) in out.iter_mut().zip(BASE_DOFS) {
        let (ku, bu) = d.units();
        let k = match get(stiffness, d) {
            Some(k) => non_negative(ctx, &kp!["base", "stiffness", d.name()], k, ku)?,
            None if dofs.contains(&d) => {
                return Err(ctx.err(
                    &kp!["base", "stiffness"],
                    format!("base `stiffness` has no entry for dof `{}`", d.name()),
                    format!("add `{} = <{ku}>` to `stiffness`", d.name()),
                ));
            }
            None => 0.0,
        };
        let b = match base.damping.as_ref().and_then(|b| get(b, d)) {
            Some(b) => non_negative(ctx, &kp!["base", "damping", d.name()], b, bu)?,
            None => 0.0,
        };
        *slot = (k, b);
    }
    Ok(Compliance::Totals(out))
}

/// (stiffness, damping) of each base dof, in [`BASE_DOFS`] order.
/// The tyres with their damping resolved (`damping_ratio` needs the mass
/// each carries).
fn tyre_springs(compliance: &Compliance, total_mass: f64) -> Vec<TyreSpring> {
    let Compliance::Tyres(tyres) = compliance else {
        return Vec::new();
    };
    let share = total_mass / tyres.len().max(1) as f64;
    tyres
        .iter()
        .map(|t| TyreSpring {
            name: t.name.clone(),
            position: [t.x, t.y],
            stiffness: t.k * t.scale,
            damping: t.damping_scale
                * match t.damping {
                    TyreDamping::Coefficient(b) => b,
                    TyreDamping::Ratio(z, m) => 2.0 * z * (t.k * m.unwrap_or(share)).sqrt(),
                },
        })
        .collect()
}

fn base_sd(compliance: &Compliance, tyres: &[TyreSpring]) -> [(f64, f64); 3] {
    match compliance {
        Compliance::None => [(0.0, 0.0); 3],
        Compliance::Totals(t) => *t,
        Compliance::Tyres(_) => {
            let mut kb = [(0.0, 0.0); 3];
            for t in tyres {
                // bounce: Σk; pitch (about y): Σk x²; roll (about x): Σk y².
                let [x, y] = t.position;
                let lever = [1.0, x * x, y * y];
                for (slot, l) in kb.iter_mut().zip(lever) {
                    slot.0 += t.stiffness * l;
                    slot.1 += t.damping * l;
                }
            }
            kb
        }
    }
}

/// Off-diagonal terms of the tyres' stiffness and damping between the base
/// dofs present: Σ k ∂z/∂q_a ∂z/∂q_b (zero for a layout symmetric about
/// the centre of mass, which then has none).
fn tyre_couplings(tyres: &[TyreSpring], dofs: &[BaseDof]) -> Vec<SpringCoupling> {
    let present = |n: &str| dofs.iter().any(|d| d.name() == n);
    let mut out = Vec::new();
    for (a, b) in [("bounce", "roll"), ("bounce", "pitch"), ("roll", "pitch")] {
        if !(present(a) && present(b)) {
            continue;
        }
        let lever =
            |t: &TyreSpring, n: &str| t.lever().iter().find(|(m, _)| *m == n).map_or(0.0, |x| x.1);
        let (mut k, mut c, mut scale) = (0.0, 0.0, 0.0f64);
        for t in tyres {
            let (la, lb) = (lever(t, a), lever(t, b));
            k += t.stiffness * la * lb;
            c += t.damping * la * lb;
            scale = scale.max(t.stiffness * (la * la + lb * lb));
        }
        // rounding of a symmetric layout is no coupling
        if k.abs() > 1e-12 * scale || c.abs() > 1e-12 * scale {
            out.push(SpringCoupling {
                a: a.into(),
                b: b.into(),
                stiffness: k,
                damping: c,
            });
        }
    }
    out
}

// ---------------------------------------------------------------------------
// Links

struct LinkScope<'n> {
    /// (link name, joint index) of every link, in file order.
    links: &'n [(&'n str, usize)],
    /// Names of the base dofs that exist.
    base_dofs: &'n [&'static str],
    /// Joint index of the base body, `None` if the base is fixed or absent.
    base_body: Option<usize>,
}

fn parent(ctx: &Ctx<'_>, i: usize, l: &RawLink, scope: &LinkScope<'_>) -> R<Option<usize>> {
    let Some(name) = &l.parent else {
        return Ok(match i.checked_sub(1).and_then(|j| scope.links.get(j)) {
            Some(&(_, j)) => Some(j),
            None => scope.base_body,
        });
    };
    let p = kp!["link", i, "parent"];
    match name.as_str() {
        "world" => return Ok(None),
        "base" => return Ok(scope.base_body),
        _ => {}
    }
    if let Some(pos) = scope.links.iter().position(|(n, _)| n == name) {
        if pos < i {
            return Ok(scope.links.get(pos).map(|&(_, j)| j));
        }
        return Err(ctx.err(
            &p,
            format!(
                "parent `{name}` of link `{}` is not defined before it",
                l.name
            ),
            "links are listed parents first: move the parent's [[link]] above this one \
             (a link cannot be its own ancestor)",
        ));
    }
    if scope.base_dofs.contains(&name.as_str()) {
        return Err(ctx.err(
            &p,
            format!("parent `{name}` is a base dof, not a link"),
            "to attach a link to the base body use `parent = \"base\"`",
        ));
    }
    let earlier: Vec<&str> = scope.links.iter().take(i).map(|(n, _)| *n).collect();
    Err(ctx.err(
        &p,
        format!("unknown parent `{name}` of link `{}`", l.name),
        format!(
            "use the name of an earlier link ({}), \"base\" or \"world\"",
            if earlier.is_empty() {
                "none yet".to_string()
            } else {
                earlier.join(", ")
            }
        ),
    ))
}

fn geometry(ctx: &Ctx<'_>, t: &[Seg<'_>], l: &RawLink) -> R<(Transform, Vec3)> {
    let mdh = [
        ("a", l.a.is_some()),
        ("alpha", l.alpha.is_some()),
        ("alpha_deg", l.alpha_deg.is_some()),
        ("d", l.d.is_some()),
        ("theta", l.theta.is_some()),
        ("theta_deg", l.theta_deg.is_some()),
    ];
    let explicit = [
        ("origin_xyz", l.origin_xyz.is_some()),
        ("origin_rpy", l.origin_rpy.is_some()),
        ("origin_rpy_deg", l.origin_rpy_deg.is_some()),
        ("axis", l.axis.is_some()),
    ];
    let first_mdh = mdh.iter().find(|(_, s)| *s).map(|(k, _)| *k);
    let first_explicit = explicit.iter().find(|(_, s)| *s).map(|(k, _)| *k);
    if let (Some(m), Some(e)) = (first_mdh, first_explicit) {
        return Err(ctx.err(
            &join(t, e),
            format!(
                "link `{}` mixes Denavit–Hartenberg `{m}` with explicit `{e}`",
                l.name
            ),
            "describe the joint frame either with a/alpha/d/theta (modified DH) or with \
             origin_xyz/origin_rpy/axis, not both",
        ));
    }
    if first_explicit.is_some() {
        let xyz = match &l.origin_xyz {
            Some(v) => vec3(ctx, &join(t, "origin_xyz"), v)?,
            None => [0.0; 3],
        };
        let rpy = match (&l.origin_rpy, &l.origin_rpy_deg) {
            (Some(_), Some(_)) => return Err(both_error(ctx, t, "origin_rpy", "origin_rpy_deg")),
            (Some(v), None) => vec3(ctx, &join(t, "origin_rpy"), v)?,
            (None, Some(v)) => vec3(ctx, &join(t, "origin_rpy_deg"), v)?.map(f64::to_radians),
            (None, None) => [0.0; 3],
        };
        let [r, p, y] = rpy;
        let rotation = math::mul(
            &math::rot_z(y),
            &math::mul(&math::rot_y(p), &math::rot_x(r)),
        );
        let axis = match &l.axis {
            Some(v) => {
                let ap = join(t, "axis");
                let a = vec3(ctx, &ap, v)?;
                let n = math::norm(&a);
                if !(n > 1e-12 && n.is_finite()) {
                    return Err(ctx.err(
                        &ap,
                        format!("joint axis of link `{}` is zero", l.name),
                        "give a non-zero direction in the joint frame, e.g. `axis = [0, 0, 1]`; \
                         it is normalised",
                    ));
                }
                a.map(|x| x / n)
            }
            None => [0.0, 0.0, 1.0],
        };
        return Ok((
            Transform {
                rotation,
                translation: xyz,
            },
            axis,
        ));
    }
    let a = match l.a {
        Some(v) => finite(ctx, &join(t, "a"), v)?,
        None => 0.0,
    };
    let d = match l.d {
        Some(v) => finite(ctx, &join(t, "d"), v)?,
        None => 0.0,
    };
    let alpha = angle_pair(ctx, t, "alpha", l.alpha, "alpha_deg", l.alpha_deg)?.unwrap_or(0.0);
    let theta = angle_pair(ctx, t, "theta", l.theta, "theta_deg", l.theta_deg)?.unwrap_or(0.0);
    let (sa, ca) = alpha.sin_cos();
    let rotation = math::mul(&math::rot_x(alpha), &math::rot_z(theta));
    let translation = [a, -sa * d, ca * d];
    Ok((
        Transform {
            rotation,
            translation,
        },
        [0.0, 0.0, 1.0],
    ))
}

fn limits(ctx: &Ctx<'_>, t: &[Seg<'_>], l: &RawLink, what: &str) -> R<Option<(f64, f64)>> {
    let (key, lim) = match (&l.limits, &l.limits_deg) {
        (Some(_), Some(_)) => return Err(both_error(ctx, t, "limits", "limits_deg")),
        (Some(v), None) => ("limits", *v),
        (None, Some(v)) => {
            if l.joint == RawKind::Prismatic {
                return Err(deg_not_prismatic(
                    ctx,
                    &join(t, "limits_deg"),
                    "limits",
                    what,
                ));
            }
            ("limits_deg", *v)
        }
        (None, None) => return Ok(None),
    };
    let p = join(t, key);
    let lo = finite(ctx, &join(&p, 0), lim[0])?;
    let hi = finite(ctx, &join(&p, 1), lim[1])?;
    if lo >= hi {
        return Err(ctx.err(
            &p,
            format!("`{key}` = [{lo}, {hi}]: the lower limit is not below the upper limit"),
            format!("write `{key} = [lower, upper]` with lower < upper"),
        ));
    }
    let scale = if key == "limits_deg" {
        1f64.to_radians()
    } else {
        1.0
    };
    Ok(Some((lo * scale, hi * scale)))
}

fn role(ctx: &Ctx<'_>, t: &[Seg<'_>], l: &RawLink, what: &str) -> R<Role> {
    let sd_keys = [
        ("stiffness", l.stiffness.is_some()),
        ("damping", l.damping.is_some()),
        ("rest", l.rest.is_some()),
        ("rest_deg", l.rest_deg.is_some()),
        ("preload_equilibrium", l.preload_equilibrium.is_some()),
    ];
    if l.role != RawRole::SpringDamper {
        if let Some((k, _)) = sd_keys.iter().find(|(_, s)| *s) {
            return Err(ctx.err(
                &join(t, *k),
                format!("`{k}` is only allowed for `role = \"spring-damper\"`"),
                "remove it, or set `role = \"spring-damper\"`; joint friction goes in \
                 `viscous`/`coulomb`, a spring on this joint in `spring_stiffness` and \
                 `spring_rest`",
            ));
        }
        return Ok(match l.role {
            RawRole::Passive => Role::Passive,
            _ => Role::Actuated,
        });
    }
    let (ku, bu) = match l.joint {
        RawKind::Revolute => ("N·m/rad", "N·m·s/rad"),
        RawKind::Prismatic => ("N/m", "N·s/m"),
    };
    let require = |key: &str, v: Option<f64>, unit: &str| match v {
        Some(v) => non_negative(ctx, &join(t, key), v, unit),
        None => Err(ctx.err(
            t,
            format!("spring-damper {what} has no `{key}`"),
            format!("add `{key} = <{unit}>` to this [[link]]"),
        )),
    };
    let stiffness = require("stiffness", l.stiffness, ku)?;
    let damping = require("damping", l.damping, bu)?;
    if l.joint == RawKind::Prismatic && l.rest_deg.is_some() {
        return Err(deg_not_prismatic(ctx, &join(t, "rest_deg"), "rest", what));
    }
    let rest = angle_pair(ctx, t, "rest", l.rest, "rest_deg", l.rest_deg)?.unwrap_or(0.0);
    let stiffness_cubic = match l.stiffness_cubic {
        Some(v) => finite(ctx, &join(t, "stiffness_cubic"), v)?,
        None => 0.0,
    };
    Ok(Role::SpringDamper {
        stiffness,
        damping,
        rest,
        stiffness_cubic,
        preload_equilibrium: l.preload_equilibrium.unwrap_or(false),
    })
}

fn effects(ctx: &Ctx<'_>, t: &[Seg<'_>], l: &RawLink) -> R<JointEffects> {
    let (fu, vu, bu, iu) = match l.joint {
        RawKind::Revolute => ("N·m", "rad/s", "N·m·s/rad", "kg·m²"),
        RawKind::Prismatic => ("N", "m/s", "N·s/m", "kg"),
    };
    let opt_nonneg = |key: &str, v: Option<f64>, unit: &str| match v {
        Some(v) => non_negative(ctx, &join(t, key), v, unit),
        None => Ok(0.0),
    };
    let viscous = opt_nonneg("viscous", l.viscous, bu)?;
    // half the difference of a level moving up and down, within the level
    let asymmetry = |key: &str, v: Option<f64>, of: &str, level: f64, unit: &str, what: &str| {
        let Some(v) = v else { return Ok(0.0) };
        let p = join(t, key);
        let v = finite(ctx, &p, v)?;
        if v.abs() > level {
            return Err(ctx.err(
                &p,
                format!(
                    "`{key}` = {v} {unit} is larger than `{of}` = {level} {unit}: the {what} one \
                     way, {of} − |{key}|, would be negative"
                ),
                format!(
                    "give `{of}` the mean of the two and `{key}` half their difference \
                     (|{key}| ≤ {of}, {unit})"
                ),
            ));
        }
        Ok(v)
    };
    let viscous_asymmetry = asymmetry(
        "viscous_asymmetry",
        l.viscous_asymmetry,
        "viscous",
        viscous,
        bu,
        "viscous coefficient",
    )?;
    let qu = match l.joint {
        RawKind::Revolute => "N·m·s²/rad²",
        RawKind::Prismatic => "N·s²/m²",
    };
    let quadratic_damping = opt_nonneg("quadratic_damping", l.quadratic_damping, qu)?;
    let coulomb = opt_nonneg("coulomb", l.coulomb, fu)?;
    let coulomb_asymmetry = asymmetry(
        "coulomb_asymmetry",
        l.coulomb_asymmetry,
        "coulomb",
        coulomb,
        fu,
        "Coulomb level",
    )?;
    let coulomb_smoothing = match l.coulomb_smoothing {
        Some(v) => positive(ctx, &join(t, "coulomb_smoothing"), v, vu)?,
        None => DEFAULT_COULOMB_SMOOTHING,
    };
    let coulomb_slope = match l.coulomb_slope {
        Some(v) => finite(ctx, &join(t, "coulomb_slope"), v)?,
        None => 0.0,
    };
    let share = |name: &str, v: f64| -> R<f64> {
        let key = join(t, name);
        let v = non_negative(ctx, &key, v, "(dimensionless)")?;
        if v >= 1.0 {
            return Err(ctx.err(
                &key,
                format!(
                    "`{name}` = {v}: friction of {v} × the drive force would \
                     hold the joint whatever the actuator does"
                ),
                format!(
                    "give the share of the drive force that the seals or gears lose to \
                     friction, 0 ≤ {name} < 1 (typically 0.005–0.1)"
                ),
            ));
        }
        Ok(v)
    };
    let coulomb_load_back = match l.coulomb_load_back {
        Some(v) => Some(share("coulomb_load_back", v)?),
        None => None,
    };
    let coulomb_load = match l.coulomb_load {
        Some(v) => share("coulomb_load", v)?,
        None => 0.0,
    };
    let stribeck = match (l.stribeck_static, l.stribeck_velocity) {
        (None, None) => None,
        (Some(_), None) | (None, Some(_)) => {
            let (given, missing) = if l.stribeck_static.is_some() {
                ("stribeck_static", "stribeck_velocity")
            } else {
                ("stribeck_velocity", "stribeck_static")
            };
            return Err(ctx.err(
                &join(t, given),
                format!("`{given}` is given without `{missing}`"),
                format!(
                    "the Stribeck term needs both `stribeck_static` ({fu}) and \
                         `stribeck_velocity` ({vu}); add `{missing}` or remove `{given}`"
                ),
            ));
        }
        (Some(fs), Some(vs)) => {
            let fs = non_negative(ctx, &join(t, "stribeck_static"), fs, fu)?;
            if fs < coulomb {
                return Err(ctx.err(
                    &join(t, "stribeck_static"),
                    format!(
                        "`stribeck_static` = {fs} {fu} is below the Coulomb level `coulomb` = \
                         {coulomb} {fu}"
                    ),
                    "the break-away friction must be at least the sliding friction: \
                     set stribeck_static >= coulomb",
                ));
            }
            let vs = positive(ctx, &join(t, "stribeck_velocity"), vs, vu)?;
            Some(Stribeck {
                static_friction: fs,
                velocity: vs,
            })
        }
    };
    let armature = opt_nonneg("armature", l.armature, iu)?;
    let offset = match l.offset {
        Some(v) => finite(ctx, &join(t, "offset"), v)?,
        None => 0.0,
    };
    let (spring_stiffness, spring_rest) = joint_spring(ctx, t, l)?;
    let ripple = ripple(ctx, t, l)?;
    Ok(JointEffects {
        viscous,
        viscous_asymmetry,
        quadratic_damping,
        coulomb,
        coulomb_asymmetry,
        coulomb_smoothing,
        coulomb_slope,
        coulomb_load,
        coulomb_load_back,
        stribeck,
        armature,
        offset,
        spring_stiffness,
        spring_rest,
        ripple,
    })
}

/// `ripple_amplitude` with `ripple_period` (`_deg`) and `ripple_phase`
/// (`_deg`): a force periodic in the joint position.
fn ripple(ctx: &Ctx<'_>, t: &[Seg<'_>], l: &RawLink) -> R<Option<Ripple>> {
    let given = [
        ("ripple_amplitude", l.ripple_amplitude.is_some()),
        ("ripple_period", l.ripple_period.is_some()),
        ("ripple_period_deg", l.ripple_period_deg.is_some()),
        ("ripple_phase", l.ripple_phase.is_some()),
        ("ripple_phase_deg", l.ripple_phase_deg.is_some()),
    ];
    let Some((first, _)) = given.iter().find(|(_, g)| *g) else {
        return Ok(None);
    };
    let (fu, pu) = match l.joint {
        RawKind::Revolute => ("N·m", "rad"),
        RawKind::Prismatic => ("N", "m"),
    };
    let Some(a) = l.ripple_amplitude else {
        return Err(ctx.err(
            &join(t, *first),
            format!("`{first}` is given without `ripple_amplitude`"),
            format!("add `ripple_amplitude` ({fu}) and `ripple_period`, or remove `{first}`"),
        ));
    };
    let amplitude = finite(ctx, &join(t, "ripple_amplitude"), a)?;
    let what = format!("link `{}`", l.name);
    if l.joint == RawKind::Prismatic && l.ripple_period_deg.is_some() {
        return Err(deg_not_prismatic(
            ctx,
            &join(t, "ripple_period_deg"),
            "ripple_period",
            &what,
        ));
    }
    let Some(period) = angle_pair(
        ctx,
        t,
        "ripple_period",
        l.ripple_period,
        "ripple_period_deg",
        l.ripple_period_deg,
    )?
    else {
        return Err(ctx.err(
            &join(t, "ripple_amplitude"),
            "`ripple_amplitude` is given without `ripple_period`",
            format!("add `ripple_period` ({pu}, or `ripple_period_deg`): the distance over which the force repeats"),
        ));
    };
    let key = if l.ripple_period.is_some() {
        "ripple_period"
    } else {
        "ripple_period_deg"
    };
    let period = positive(ctx, &join(t, key), period, pu)?;
    let phase = angle_pair(
        ctx,
        t,
        "ripple_phase",
        l.ripple_phase,
        "ripple_phase_deg",
        l.ripple_phase_deg,
    )?
    .unwrap_or(0.0);
    Ok(Some(Ripple {
        amplitude,
        period,
        phase,
    }))
}

/// `spring_stiffness` and `spring_rest`/`spring_rest_deg` of a joint that
/// is not a spring–damper coordinate (which has `stiffness` and `rest`).
fn joint_spring(ctx: &Ctx<'_>, t: &[Seg<'_>], l: &RawLink) -> R<(f64, f64)> {
    let given = [
        ("spring_stiffness", l.spring_stiffness.is_some()),
        ("spring_rest", l.spring_rest.is_some()),
        ("spring_rest_deg", l.spring_rest_deg.is_some()),
    ];
    let Some((first, _)) = given.iter().find(|(_, g)| *g) else {
        return Ok((0.0, 0.0));
    };
    if l.role == RawRole::SpringDamper {
        return Err(ctx.err(
            &join(t, *first),
            format!("`{first}` is for a joint spring of an actuated or passive joint"),
            "a spring-damper coordinate's spring is `stiffness` and `rest`: use those",
        ));
    }
    let Some(k) = l.spring_stiffness else {
        return Err(ctx.err(
            &join(t, *first),
            format!("`{first}` is given without `spring_stiffness`"),
            "add `spring_stiffness` (N·m/rad or N/m), or remove the rest position",
        ));
    };
    let k = finite(ctx, &join(t, "spring_stiffness"), k)?;
    if l.joint == RawKind::Prismatic && l.spring_rest_deg.is_some() {
        let what = format!("link `{}`", l.name);
        return Err(deg_not_prismatic(
            ctx,
            &join(t, "spring_rest_deg"),
            "spring_rest",
            &what,
        ));
    }
    let rest = angle_pair(
        ctx,
        t,
        "spring_rest",
        l.spring_rest,
        "spring_rest_deg",
        l.spring_rest_deg,
    )?
    .unwrap_or(0.0);
    Ok((k, rest))
}

fn link(ctx: &Ctx<'_>, i: usize, l: &RawLink, scope: &LinkScope<'_>) -> R<Joint> {
    let t = kp!["link", i];
    let what = format!("link `{}`", l.name);
    let parent = parent(ctx, i, l, scope)?;
    let (origin, axis) = geometry(ctx, &t, l)?;
    let kind = match l.joint {
        RawKind::Revolute => JointKind::Revolute,
        RawKind::Prismatic => JointKind::Prismatic,
    };
    let body = body(ctx, &t, l.mass, l.com.as_ref(), l.inertia.as_ref())?;
    let limits = limits(ctx, &t, l, &what)?;
    let role = role(ctx, &t, l, &what)?;
    let effects = effects(ctx, &t, l)?;
    if effects.has_load_friction() && role != Role::Actuated {
        let key = if effects.coulomb_load != 0.0 {
            "coulomb_load"
        } else {
            "coulomb_load_back"
        };
        return Err(ctx.err(
            &join(&t, key),
            format!(
                "`coulomb_load` on {what}, which has no actuator: friction that grows with the \
                 drive force needs a drive force (τ is zero on a passive or spring-damper joint)"
            ),
            "remove `coulomb_load`, or put the friction in `coulomb` (a constant level)",
        ));
    }
    Ok(Joint {
        name: l.name.clone(),
        parent,
        origin,
        axis,
        kind,
        role,
        effects,
        limits,
        body,
        locked: None,
    })
}

// ---------------------------------------------------------------------------
// Payloads and variants

/// A `[[coupling]]`: a stiffness (and damping) between two coordinates,
/// F_a += k q_b + b q̇_b and F_b += k q_a + b q̇_a (a hose bundle or a
/// linkage spanning two joints: the off-diagonal of their stiffness).
fn coupling(ctx: &Ctx<'_>, i: usize, c: &RawCoupling, joints: &[Joint]) -> R<SpringCoupling> {
    let t = kp!["coupling", i];
    for name in &c.joints {
        if !joints.iter().any(|j| &j.name == name) {
            let names: Vec<&str> = joints.iter().map(|j| j.name.as_str()).collect();
            return Err(ctx.err(
                &join(&t, "joints"),
                format!("coupling #{} names unknown coordinate `{name}`", i + 1),
                format!(
                    "use two of the machine's coordinates ({})",
                    names.join(", ")
                ),
            ));
        }
    }
    if c.joints[0] == c.joints[1] {
        return Err(ctx.err(
            &join(&t, "joints"),
            format!("coupling #{} joins `{}` to itself", i + 1, c.joints[0]),
            "a spring on one joint is its [[link]]'s `spring_stiffness`; name two coordinates",
        ));
    }
    let stiffness = finite(ctx, &join(&t, "stiffness"), c.stiffness.unwrap_or(0.0))?;
    let damping = finite(ctx, &join(&t, "damping"), c.damping.unwrap_or(0.0))?;
    if c.stiffness.is_none() && c.damping.is_none() {
        return Err(ctx.err(
            &t,
            format!("coupling #{} has neither `stiffness` nor `damping`", i + 1),
            "add `stiffness = …` (N·m/rad, N/m) and/or `damping = …`, or remove the table",
        ));
    }
    Ok(SpringCoupling {
        a: c.joints[0].clone(),
        b: c.joints[1].clone(),
        stiffness,
        damping,
    })
}

fn payload(
    ctx: &Ctx<'_>,
    i: usize,
    p: &RawPayload,
    joints: &mut [Joint],
    links: &[(&str, usize)],
    base: Option<Option<usize>>,
) -> R<()> {
    let t = kp!["payload", i];
    let what = p.name.as_deref().map_or_else(
        || format!("payload #{}", i + 1),
        |n| format!("payload `{n}`"),
    );
    let target = if p.link == "base" {
        match base {
            Some(idx) => idx,
            None => {
                return Err(ctx.err(
                    &join(&t, "link"),
                    format!("{what} is fixed to `base`, but the file has no [base] table"),
                    "add a [base] table, or fix the payload's link to a [[link]] name",
                ));
            }
        }
    } else if let Some(&(_, j)) = links.iter().find(|(n, _)| *n == p.link) {
        Some(j)
    } else {
        let names: Vec<&str> = links.iter().map(|(n, _)| *n).collect();
        return Err(ctx.err(
            &join(&t, "link"),
            format!("{what} is fixed to unknown link `{}`", p.link),
            format!(
                "use the name of a [[link]] ({}) or \"base\"",
                if names.is_empty() {
                    "none defined".to_string()
                } else {
                    names.join(", ")
                }
            ),
        ));
    };
    let b = body(ctx, &t, p.mass, p.com.as_ref(), p.inertia.as_ref())?;
    // A payload on a rigid (or absent) base moves nothing: it is ignored.
    let Some(j) = target.and_then(|j| joints.get_mut(j)) else {
        return Ok(());
    };
    let merged = math::merge(&j.body, &b);
    if !math::body_is_finite(&merged) {
        return Err(ctx.err(
            &t,
            format!("merging {what} overflows the mass properties"),
            "use realistic magnitudes (kg, m, kg·m²)",
        ));
    }
    j.body = merged;
    Ok(())
}

fn variant(ctx: &Ctx<'_>, i: usize, v: &RawVariant, joints: &[Joint]) -> R<Variant> {
    let mut locks: Vec<(usize, f64)> = Vec::new();
    for (table, map) in [("lock", &v.lock), ("lock_deg", &v.lock_deg)] {
        for (name, &value) in map {
            let p = kp!["variant", i, table, name.as_str()];
            let Some(j) = joints.iter().position(|j| &j.name == name) else {
                let names: Vec<&str> = joints.iter().map(|j| j.name.as_str()).collect();
                return Err(ctx.err(
                    &p,
                    format!("variant `{}` locks unknown coordinate `{name}`", v.name),
                    format!("lock one of the coordinates: {}", names.join(", ")),
                ));
            };
            let joint = joints.get(j);
            let value = finite(ctx, &p, value)?;
            let value = if table == "lock_deg" {
                if joint.is_some_and(|jt| jt.kind == JointKind::Prismatic) {
                    return Err(ctx.err(
                        &p,
                        format!("`lock_deg` locks `{name}`, which is prismatic"),
                        format!(
                            "lock prismatic coordinates in metres: `lock = {{ {name} = ... }}`"
                        ),
                    ));
                }
                value.to_radians()
            } else {
                value
            };
            if locks.iter().any(|&(k, _)| k == j) {
                return Err(ctx.err(
                    &p,
                    format!("variant `{}` locks `{name}` twice", v.name),
                    "give each locked coordinate once, in `lock` (SI) or `lock_deg` (degrees)",
                ));
            }
            if let Some((lo, hi)) = joint.and_then(|jt| jt.limits)
                && (value < lo || value > hi)
            {
                return Err(ctx.err(
                    &p,
                    format!("locked value of `{name}` is outside its limits [{lo}, {hi}]"),
                    "lock the coordinate at a value inside its `limits`",
                ));
            }
            locks.push((j, value));
        }
    }
    locks.sort_by_key(|&(j, _)| j);
    Ok(Variant {
        name: v.name.clone(),
        description: v.description.clone(),
        locks,
    })
}

// ---------------------------------------------------------------------------

pub(crate) fn resolve(ctx: &Ctx<'_>, raw: &RawFile) -> R<Machine> {
    check_ident(
        ctx,
        &kp!["machine", "name"],
        &raw.machine.name,
        "machine name",
    )?;
    let gravity = gravity(ctx, raw.gravity.as_ref())?;

    let mut names = Names { defs: Vec::new() };

    // Base: dofs, body, compliance data.
    let (dofs, base_body, compliance) = match &raw.base {
        Some(base) => {
            let dofs = base_dofs(ctx, base)?;
            let body = body(
                ctx,
                &kp!["base"],
                base.mass,
                base.com.as_ref(),
                Some(&base.inertia),
            )?;
            let compliance = compliance(ctx, base, &dofs)?;
            (dofs, Some(body), compliance)
        }
        None => (Vec::new(), None, Compliance::None),
    };
    if let Some(base) = &raw.base {
        for d in &dofs {
            let k = base.dofs.iter().position(|n| n == d.name()).unwrap_or(0);
            names.add(ctx, d.name(), &kp!["base", "dofs", k])?;
        }
    }
    let n_base = dofs.len();
    let base_idx = n_base.checked_sub(1);

    // Link names.
    let mut links: Vec<(&str, usize)> = Vec::new();
    for (i, l) in raw.link.iter().enumerate() {
        let p = kp!["link", i, "name"];
        check_ident(ctx, &p, &l.name, "link name")?;
        if RESERVED.contains(&l.name.as_str()) {
            return Err(ctx.err(
                &p,
                format!("link name `{}` is reserved", l.name),
                "\"world\" and \"base\" are the implicit roots of the tree; rename the link",
            ));
        }
        names.add(ctx, &l.name, &p)?;
        links.push((l.name.as_str(), n_base + i));
    }

    // Joints: base first (chain bounce → pitch → roll), then links.
    let mut joints: Vec<Joint> = Vec::with_capacity(n_base + raw.link.len());
    for (k, d) in dofs.iter().enumerate() {
        let is_last = k + 1 == n_base;
        joints.push(Joint {
            name: d.name().to_string(),
            parent: k.checked_sub(1),
            origin: Transform::IDENTITY,
            axis: d.axis(),
            kind: d.kind(),
            role: Role::Passive, // replaced below once the total mass is known
            effects: JointEffects {
                coulomb_smoothing: DEFAULT_COULOMB_SMOOTHING,
                ..JointEffects::default()
            },
            limits: None,
            body: match (&base_body, is_last) {
                (Some(b), true) => b.clone(),
                _ => Body::MASSLESS,
            },
            locked: None,
        });
    }
    let base_dof_names: Vec<&'static str> = dofs.iter().map(|d| d.name()).collect();
    let scope = LinkScope {
        links: &links,
        base_dofs: &base_dof_names,
        base_body: base_idx,
    };
    for (i, l) in raw.link.iter().enumerate() {
        joints.push(link(ctx, i, l, &scope)?);
    }

    // Payloads.
    let base_info = raw.base.as_ref().map(|_| base_idx);
    for (i, p) in raw.payload.iter().enumerate() {
        payload(ctx, i, p, &mut joints, &links, base_info)?;
    }

    // Base spring–dampers (tyre damping needs the total machine mass,
    // including a rigid base that is not a body of the tree).
    let rigid_base_mass = if n_base == 0 {
        base_body.as_ref().map_or(0.0, |b| b.mass)
    } else {
        0.0
    };
    let total_mass = joints.iter().map(|j| j.body.mass).sum::<f64>() + rigid_base_mass;
    let tyres = tyre_springs(&compliance, total_mass);
    let mut couplings = tyre_couplings(&tyres, &dofs);
    for (i, c) in raw.coupling.iter().enumerate() {
        couplings.push(coupling(ctx, i, c, &joints)?);
    }
    let mut sd = base_sd(&compliance, &tyres);
    if let Some(raw_base) = &raw.base {
        for (key, scale, slot) in [
            ("stiffness_scale", &raw_base.stiffness_scale, 0usize),
            ("damping_scale", &raw_base.damping_scale, 1usize),
        ] {
            let Some(sc) = scale else { continue };
            for (pos, d) in BASE_DOFS.iter().enumerate() {
                let v = match d {
                    BaseDof::Bounce => sc.bounce,
                    BaseDof::Pitch => sc.pitch,
                    BaseDof::Roll => sc.roll,
                };
                if let Some(v) = v {
                    let v = non_negative(ctx, &kp!["base", key, d.name()], v, "(a factor)")?;
                    if slot == 0 {
                        sd[pos].0 *= v;
                    } else {
                        sd[pos].1 *= v;
                    }
                }
            }
        }
    }
    // a per-dof table of [base]: the value of each dof present (0 if none)
    let per_dof = |key: &str, table: Option<&super::raw::RawBaseSd>| -> R<Vec<f64>> {
        dofs.iter()
            .map(|d| {
                let v = table.and_then(|o| match d {
                    BaseDof::Bounce => o.bounce,
                    BaseDof::Pitch => o.pitch,
                    BaseDof::Roll => o.roll,
                });
                v.map_or(Ok(0.0), |v| finite(ctx, &kp!["base", key, d.name()], v))
            })
            .collect()
    };
    let offsets = per_dof("offset", raw.base.as_ref().and_then(|b| b.offset.as_ref()))?;
    if let Some(o) = raw.base.as_ref().and_then(|b| b.stiffness_cubic.as_ref()) {
        for (d, v) in [
            (BaseDof::Bounce, o.bounce),
            (BaseDof::Pitch, o.pitch),
            (BaseDof::Roll, o.roll),
        ] {
            if v.is_some() && !dofs.contains(&d) {
                return Err(ctx.err(
                    &kp!["base", "stiffness_cubic", d.name()],
                    format!(
                        "base `stiffness_cubic` has an entry for `{}`, which is not among the base `dofs`",
                        d.name()
                    ),
                    format!("remove it, or add \"{}\" to `dofs`", d.name()),
                ));
            }
        }
    }
    let cubics = per_dof(
        "stiffness_cubic",
        raw.base.as_ref().and_then(|b| b.stiffness_cubic.as_ref()),
    )?;
    for (((joint, d), offset), cubic) in joints.iter_mut().zip(&dofs).zip(offsets).zip(cubics) {
        joint.effects.offset += offset;
        let pos = BASE_DOFS.iter().position(|b| b == d).unwrap_or(0);
        let (stiffness, damping) = sd.get(pos).copied().unwrap_or((0.0, 0.0));
        if !(stiffness.is_finite() && damping.is_finite()) {
            return Err(ctx.err(
                &kp!["base"],
                format!("base `{}` stiffness or damping overflows", d.name()),
                "use realistic magnitudes (N/m, N·m/rad, m)",
            ));
        }
        joint.role = Role::SpringDamper {
            stiffness,
            damping,
            rest: 0.0,
            stiffness_cubic: cubic,
            preload_equilibrium: true,
        };
    }

    if joints.is_empty() {
        return Err(ctx.err(
            &kp!["machine"],
            "the machine has no coordinates",
            "add at least one [[link]], or base `dofs`",
        ));
    }

    // Variants.
    let mut variants = Vec::with_capacity(raw.variant.len());
    for (i, v) in raw.variant.iter().enumerate() {
        let p = kp!["variant", i, "name"];
        check_ident(ctx, &p, &v.name, "variant name")?;
        if v.name == raw.machine.name {
            return Err(ctx.err(
                &p,
                format!("variant `{}` has the same name as the machine", v.name),
                "a variant is a machine of its own; give it a different name",
            ));
        }
        names.add(ctx, &v.name, &p)?;
        variants.push(variant(ctx, i, v, &joints)?);
    }

    Ok(Machine {
        name: raw.machine.name.clone(),
        description: raw.machine.description.clone(),
        gravity,
        joints,
        variants,
        couplings,
        tyres,
    })
}
