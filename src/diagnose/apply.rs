//! Turning an estimated effect into model changes: in memory (to recompute
//! residuals) and in the TOML (toml_edit, comments and layout kept).

use super::Estimated;
use super::regressors::{EffectKind, scaled_gravity, tilted};
use sylva_codegen::{Body, JointKind, Machine, Mat3, Role, Stribeck};
use toml_edit::{DocumentMut, Item, Table, value};

/// How a payload estimate is written: a rigid body added to the link
/// (positive mass), or a correction of the link's own mass and COM.
#[derive(Clone, Debug, PartialEq)]
pub enum MassChange {
    /// Add `[[payload]]` with this body (link frame).
    Payload(Body),
    /// Replace the link's mass and COM (and its inertia about the COM,
    /// when the estimate holds one).
    Link {
        /// New mass.
        mass: f64,
        /// New COM.
        com: [f64; 3],
        /// New inertia about the new COM (link axes), if fitted.
        inertia: Option<Mat3>,
    },
}

fn point_inertia(m: f64, r: [f64; 3]) -> Mat3 {
    let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let mut out = [[0.0; 3]; 3];
    for (a, row) in out.iter_mut().enumerate() {
        for (b, x) in row.iter_mut().enumerate() {
            *x = m * (if a == b { r2 } else { 0.0 } - r[a] * r[b]);
        }
    }
    out
}

/// The inertia tensor of six entries in the order of the inertial
/// parameters (xx, yy, zz, xy, yz, xz).
pub(crate) fn tensor(e: &[f64]) -> Mat3 {
    [[e[0], e[3], e[5]], [e[3], e[1], e[4]], [e[5], e[4], e[2]]]
}

/// The six entries of an inertia tensor, in the order of [`tensor`].
pub(crate) fn entries(i: &Mat3) -> [f64; 6] {
    [i[0][0], i[1][1], i[2][2], i[0][1], i[1][2], i[0][2]]
}

/// Whether `body` (a mass change in a link's frame) is physical: a body of
/// its own (positive mass, consistent inertia about its COM), or one that
/// the link's own body `link` absorbs into a consistent one.
pub(crate) fn physical(link: Option<&Body>, body: &Body) -> bool {
    (body.mass > 0.0 && consistent(&body.inertia))
        || link.is_some_and(|l| l.mass + body.mass > 0.0 && consistent(&merge(l, body).inertia))
}

/// Inertia tensor is physically consistent (PSD with the triangle inequality).
pub(crate) fn consistent(i: &Mat3) -> bool {
    let tr = i[0][0] + i[1][1] + i[2][2];
    let s: Mat3 = std::array::from_fn(|a| {
        std::array::from_fn(|b| if a == b { tr / 2.0 } else { 0.0 } - i[a][b])
    });
    let tol = 1e-9 * tr.abs().max(1e-12);
    let m1 = s[0][0];
    let m2 = s[0][0] * s[1][1] - s[0][1] * s[1][0];
    let det = s[0][0] * (s[1][1] * s[2][2] - s[1][2] * s[2][1])
        - s[0][1] * (s[1][0] * s[2][2] - s[1][2] * s[2][0])
        + s[0][2] * (s[1][0] * s[2][1] - s[1][1] * s[2][0]);
    m1 >= -tol && m2 >= -tol * tr && det >= -tol * tr * tr && s[1][1] >= -tol && s[2][2] >= -tol
}

/// The mass change a ten-parameter payload estimate stands for: a body
/// added to the link when it is one (positive mass, physical inertia about
/// its COM), else a change of the link's own mass, COM and (when the
/// estimate holds it: six inertia variances) inertia.
pub fn mass_change(machine: &Machine, e: &Estimated) -> Option<MassChange> {
    let j = machine.joints.iter().find(|j| j.name == e.target)?;
    let v = &e.values;
    let dm = v[0];
    if dm == 0.0 || v.len() < 10 {
        return None;
    }
    let com = [v[1] / dm, v[2] / dm, v[3] / dm];
    // inertia change about the link origin → about the estimate's own COM
    let io = tensor(&v[4..10]);
    let p = point_inertia(dm, com);
    let ic: Mat3 = std::array::from_fn(|a| std::array::from_fn(|b| io[a][b] - p[a][b]));
    let fitted = e.cov.len() == 10;
    if dm > 0.0 && (consistent(&ic) || !fitted) {
        let inertia = if consistent(&ic) { ic } else { [[0.0; 3]; 3] };
        return Some(MassChange::Payload(Body {
            mass: dm,
            com,
            inertia,
        }));
    }
    let merged = merge(
        &j.body,
        &Body {
            mass: dm,
            com,
            inertia: if fitted { ic } else { [[0.0; 3]; 3] },
        },
    );
    if merged.mass <= 0.0 {
        return None;
    }
    Some(MassChange::Link {
        mass: merged.mass,
        com: merged.com,
        inertia: (fitted && consistent(&merged.inertia)).then_some(merged.inertia),
    })
}

/// Whether joint `name` is the base coordinate that carries the `[base]`
/// body (the last of the chain bounce → pitch → roll the parser builds):
/// its payload is a `[[payload]]` on `"base"`, its body the `[base]` table.
pub fn is_base_body(machine: &Machine, name: &str) -> bool {
    let leading = machine
        .joints
        .iter()
        .enumerate()
        .take_while(|(i, j)| {
            ["bounce", "pitch", "roll"].contains(&j.name.as_str())
                && j.parent == i.checked_sub(1)
                && j.origin == sylva_codegen::Transform::IDENTITY
                && matches!(j.role, Role::SpringDamper { .. })
        })
        .count();
    leading > 0 && machine.joints[leading - 1].name == name
}

/// |g| of a machine, m/s² (the TOML's `[gravity] g`).
pub(super) fn gravity_magnitude(machine: &Machine) -> f64 {
    machine.gravity.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The TOML name of the body of joint `name`: `"base"` for the base body.
pub fn body_name<'a>(machine: &Machine, name: &'a str) -> &'a str {
    if is_base_body(machine, name) {
        "base"
    } else {
        name
    }
}

/// Two rigid bodies as one (a body of negative mass removes mass).
pub(crate) fn merge(a: &Body, b: &Body) -> Body {
    let mass = a.mass + b.mass;
    let com: [f64; 3] = std::array::from_fn(|k| (a.mass * a.com[k] + b.mass * b.com[k]) / mass);
    let ra: [f64; 3] = std::array::from_fn(|k| a.com[k] - com[k]);
    let rb: [f64; 3] = std::array::from_fn(|k| b.com[k] - com[k]);
    let (pa, pb) = (point_inertia(a.mass, ra), point_inertia(b.mass, rb));
    let inertia = std::array::from_fn(|r| {
        std::array::from_fn(|c| a.inertia[r][c] + pa[r][c] + b.inertia[r][c] + pb[r][c])
    });
    Body { mass, com, inertia }
}

fn rot_axis(axis: [f64; 3], angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    let [x, y, z] = axis;
    let t = 1.0 - c;
    [
        [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
        [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
        [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
    ]
}

/// Ry(pitch)·Rx(roll)·r: a rotation turned about the fixed x, then y axes.
pub(crate) fn tilt(r: &Mat3, roll: f64, pitch: f64) -> Mat3 {
    let turn = matmul(
        &rot_axis([0.0, 1.0, 0.0], pitch),
        &rot_axis([1.0, 0.0, 0.0], roll),
    );
    matmul(&turn, r)
}

/// An origin twisted by `angle` about the parent's x axis through
/// (a, 0, 0), a its x: exactly α + angle for a DH origin (whose
/// translation is (a, 0, 0) + Rx(α)·(0, 0, d)).
pub(crate) fn twist(o: &sylva_codegen::Transform, angle: f64) -> sylva_codegen::Transform {
    let rx = rot_axis([1.0, 0.0, 0.0], angle);
    let a = o.translation[0];
    let rest = [0.0, o.translation[1], o.translation[2]];
    let turned: [f64; 3] = std::array::from_fn(|i| (0..3).map(|k| rx[i][k] * rest[k]).sum());
    sylva_codegen::Transform {
        rotation: matmul(&rx, &o.rotation),
        translation: [a + turned[0], turned[1], turned[2]],
    }
}

/// `axis` turned by `x` about the joint frame's x, then `y` about its y.
pub(crate) fn turned_axis(axis: [f64; 3], x: f64, y: f64) -> [f64; 3] {
    let r = tilt(&sylva_codegen::IDENTITY, x, y);
    let v: [f64; 3] = std::array::from_fn(|i| (0..3).map(|k| r[i][k] * axis[k]).sum());
    let n = v.iter().map(|c| c * c).sum::<f64>().sqrt();
    v.map(|c| c / n)
}

/// The joint spring (k, rest) after adding k' q + c' (`v` = [k', c']) to
/// k (q − rest): k + k', rest (k r − c') / (k + k'); (0, 0) if they cancel.
pub(crate) fn joint_spring_after(fx: &sylva_codegen::JointEffects, v: &[f64]) -> (f64, f64) {
    let k = fx.spring_stiffness + v[0];
    if k == 0.0 {
        return (0.0, 0.0);
    }
    (k, (fx.spring_stiffness * fx.spring_rest - v[1]) / k)
}

/// Roll, pitch, yaw of r = Rz(yaw)·Ry(pitch)·Rx(roll) (the TOML's `origin_rpy`).
fn rpy(r: &Mat3) -> [f64; 3] {
    [
        r[2][1].atan2(r[2][2]),
        (-r[2][0]).clamp(-1.0, 1.0).asin(),
        r[1][0].atan2(r[0][0]),
    ]
}

fn matmul(a: &Mat3, b: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// The deltas an effect writes: for the per-coordinate groups (base
/// stiffness, damping, cubic stiffness, offset) a member whose 95 %
/// interval holds zero is left out, so that noise is not written into the
/// model as a change (the report still shows every member's estimate).
fn applied_values(e: &Estimated) -> Vec<f64> {
    let group = matches!(
        e.kind,
        Some(
            EffectKind::BaseStiffness
                | EffectKind::BaseDamping
                | EffectKind::BaseCubicStiffness
                | EffectKind::BaseOffset
        )
    );
    e.values
        .iter()
        .enumerate()
        .map(|(i, &v)| if group && e.includes_zero(i) { 0.0 } else { v })
        .collect()
}

/// The ripple of an estimate a sin(wq) + b cos(wq) at its period:
/// A sin(wq + φ) with A = |(a, b)|, φ = atan2(b, a).
pub(crate) fn ripple_of(e: &Estimated) -> Option<sylva_codegen::Ripple> {
    let period = e.setting.as_ref()?.1;
    let (a, b) = (*e.values.first()?, *e.values.get(1)?);
    Some(sylva_codegen::Ripple {
        amplitude: a.hypot(b),
        period,
        phase: b.atan2(a),
    })
}

/// Applies an estimated effect to a machine in memory, exactly as the TOML
/// written by [`apply_to_toml`] will resolve.
pub fn apply_to_machine(m: &mut Machine, e: &Estimated) {
    let Some(kind) = e.kind else { return };
    // a load picked up during the record is undone on the data
    if kind == EffectKind::PayloadChange {
        return;
    }
    let v = &applied_values(e);
    if kind == EffectKind::TerrainSlope {
        let g = tilted(&tilted(m, 0, v[0]), 1, v[1]).gravity;
        m.gravity = g;
        return;
    }
    if kind == EffectKind::GravityScale {
        m.gravity = scaled_gravity(m, 1.0 + v[0]).gravity;
        return;
    }
    if kind == EffectKind::Payload {
        let change = mass_change(m, e);
        if let Some(j) = m.joints.iter_mut().find(|j| j.name == e.target) {
            match change {
                Some(MassChange::Payload(b)) => j.body = merge(&j.body, &b),
                Some(MassChange::Link { mass, com, inertia }) => {
                    j.body.mass = mass;
                    j.body.com = com;
                    if let Some(i) = inertia {
                        j.body.inertia = i;
                    }
                }
                None => {}
            }
        }
        return;
    }
    if kind == EffectKind::JointCoupling {
        if let Some((a, b)) = coupled(&e.target) {
            add_coupling(m, a, b, v[0], v.get(1).copied().unwrap_or(0.0));
        }
        return;
    }
    if kind == EffectKind::BaseOffset {
        for (name, dv) in e.names.iter().zip(v).filter(|(_, d)| **d != 0.0) {
            let coord = spring_coordinate(name);
            if let Some(j) = m.joints.iter_mut().find(|j| j.name == coord) {
                j.effects.offset += dv;
            }
        }
        return;
    }
    if matches!(kind, EffectKind::TyreStiffness | EffectKind::TyreDamping) {
        change_tyre(m, &e.target, v[0], kind == EffectKind::TyreStiffness);
        return;
    }
    if matches!(
        kind,
        EffectKind::BaseStiffness | EffectKind::BaseDamping | EffectKind::BaseCubicStiffness
    ) {
        for (name, dv) in e.names.iter().zip(v).filter(|(_, d)| **d != 0.0) {
            let coord = spring_coordinate(name);
            if let Some(j) = m.joints.iter_mut().find(|j| j.name == coord)
                && let Role::SpringDamper {
                    stiffness,
                    damping,
                    stiffness_cubic,
                    ..
                } = &mut j.role
            {
                match kind {
                    EffectKind::BaseStiffness => *stiffness += dv,
                    EffectKind::BaseDamping => *damping += dv,
                    _ => *stiffness_cubic += dv,
                }
            }
        }
        return;
    }
    let Some(j) = m.joints.iter_mut().find(|j| j.name == e.target) else {
        return;
    };
    let fx = &mut j.effects;
    match kind {
        EffectKind::Viscous | EffectKind::PassiveDamping => fx.viscous += v[0],
        EffectKind::QuadraticDamping => fx.quadratic_damping += v[0],
        EffectKind::Coulomb => {
            // a joint without Coulomb friction takes the smoothing the fit
            // used (the TOML edit does the same)
            if fx.coulomb == 0.0 || fx.coulomb_smoothing <= 0.0 {
                fx.coulomb_smoothing = e.setting.as_ref().map_or(0.01, |s| s.1);
            }
            fx.coulomb += v[0];
            // the Stribeck bump Fs − Fc is its own estimate: it stays
            if let Some(st) = &mut fx.stribeck {
                st.static_friction += v[0];
            }
        }
        EffectKind::ViscousAsymmetry => fx.viscous_asymmetry += v[0],
        EffectKind::CoulombAsymmetry => fx.coulomb_asymmetry += v[0],
        EffectKind::CoulombLoad => {
            if fx.coulomb == 0.0 && fx.coulomb_slope == 0.0 && fx.coulomb_load == 0.0 {
                fx.coulomb_smoothing = e.setting.as_ref().map_or(0.01, |s| s.1);
            }
            fx.coulomb_load += v[0];
            // (a back-driven μ moves with it: `coulomb_load_flow` is its excess)
            if let Some(b) = &mut fx.coulomb_load_back {
                *b += v[0];
            }
        }
        EffectKind::CoulombLoadFlow => {
            if fx.coulomb == 0.0 && fx.coulomb_slope == 0.0 && !fx.has_load_friction() {
                fx.coulomb_smoothing = e.setting.as_ref().map_or(0.01, |s| s.1);
            }
            let back = fx.coulomb_load_back.unwrap_or(fx.coulomb_load);
            fx.coulomb_load_back = Some(back + v[0]);
        }
        EffectKind::CoulombSlope => {
            if fx.coulomb == 0.0 && fx.coulomb_slope == 0.0 {
                fx.coulomb_smoothing = e.setting.as_ref().map_or(0.01, |s| s.1);
            }
            fx.coulomb_slope += v[0];
        }
        EffectKind::Stribeck => {
            let vs = e.setting.as_ref().map_or(0.05, |s| s.1);
            let base = fx.stribeck.map_or(fx.coulomb, |s| s.static_friction);
            fx.stribeck = Some(Stribeck {
                static_friction: base + v[0],
                velocity: vs,
            });
        }
        EffectKind::Armature => fx.armature += v[0],
        EffectKind::Offset => fx.offset += v[0],
        EffectKind::JointSpring => {
            let (k, rest) = joint_spring_after(fx, v);
            if k == 0.0 {
                // springs that cancel leave their constant force
                fx.offset += -fx.spring_stiffness * fx.spring_rest + v[1];
            }
            (fx.spring_stiffness, fx.spring_rest) = (k, rest);
        }
        EffectKind::Ripple => fx.ripple = ripple_of(e),
        // q_measured = q_true + δ: the joint frame turns back by δ
        EffectKind::SensorOffset if j.kind == JointKind::Revolute => {
            j.origin.rotation = matmul(&j.origin.rotation, &rot_axis(j.axis, -v[0]));
        }
        EffectKind::MountTilt => j.origin.rotation = tilt(&j.origin.rotation, v[0], v[1]),
        EffectKind::LinkTwist => j.origin = twist(&j.origin, v[0]),
        EffectKind::AxisTilt => j.axis = turned_axis(j.axis, v[0], v[1]),
        EffectKind::LinkLength | EffectKind::LinkOffset => {
            let dir = super::regressors::link_direction(j, kind);
            for (x, d) in j.origin.translation.iter_mut().zip(dir) {
                *x += v[0] * d;
            }
        }
        _ => {}
    }
}

/// Scales tyre `name`'s stiffness (or damping) by 1 + `share` in a resolved
/// machine: its Δk (∂z/∂q)(∂z/∂q)ᵀ goes to the base stiffness (times the
/// base's own per-dof scale, as the TOML resolves) and to the couplings.
fn change_tyre(m: &mut Machine, name: &str, share: f64, stiffness: bool) {
    let Some(t) = m.tyres.iter().position(|t| t.name == name) else {
        return;
    };
    let of = |t: &sylva_codegen::TyreSpring| if stiffness { t.stiffness } else { t.damping };
    let dk = share * of(&m.tyres[t]);
    let lever = m.tyres[t].lever();
    // the base's per-dof `stiffness_scale`: resolved diagonal over Σ k l²
    let scale = |m: &Machine, dof: &str, l: usize| {
        let sum: f64 = m.tyres.iter().map(|t| of(t) * t.lever()[l].1.powi(2)).sum();
        if sum > 0.0 {
            spring_value(m, dof, stiffness) / sum
        } else {
            1.0
        }
    };
    let scales: Vec<f64> = (0..3).map(|l| scale(m, lever[l].0, l)).collect();
    for (l, &(dof, a)) in lever.iter().enumerate() {
        if let Some(j) = m.joints.iter_mut().find(|j| j.name == dof)
            && let Role::SpringDamper {
                stiffness: k,
                damping: b,
                ..
            } = &mut j.role
        {
            *(if stiffness { k } else { b }) += scales[l] * dk * a * a;
        }
    }
    let present = |m: &Machine, d: &str| {
        m.joints
            .iter()
            .any(|j| j.name == d && matches!(j.role, Role::SpringDamper { .. }))
    };
    for (i, &(a, la)) in lever.iter().enumerate() {
        for &(b, lb) in &lever[i + 1..] {
            if !(present(m, a) && present(m, b)) || la * lb == 0.0 {
                continue;
            }
            let c = match m.couplings.iter().position(|c| c.a == a && c.b == b) {
                Some(c) => c,
                None => {
                    m.couplings.push(sylva_codegen::SpringCoupling {
                        a: a.into(),
                        b: b.into(),
                        stiffness: 0.0,
                        damping: 0.0,
                    });
                    m.couplings.len() - 1
                }
            };
            let c = &mut m.couplings[c];
            *(if stiffness {
                &mut c.stiffness
            } else {
                &mut c.damping
            }) += dk * la * lb;
        }
    }
    let t = &mut m.tyres[t];
    *(if stiffness {
        &mut t.stiffness
    } else {
        &mut t.damping
    }) += dk;
}

/// The DH key a link-geometry effect changes and its current value (the
/// joint frame's position along [`link_direction`]).
///
/// [`link_direction`]: super::regressors::link_direction
pub(crate) fn link_geometry(
    machine: &Machine,
    link: &str,
    kind: EffectKind,
) -> (&'static str, f64) {
    let key = if kind == EffectKind::LinkLength {
        "a"
    } else {
        "d"
    };
    let now = machine
        .joints
        .iter()
        .find(|j| j.name == link)
        .map_or(0.0, |j| {
            let dir = super::regressors::link_direction(j, kind);
            (0..3).map(|i| j.origin.translation[i] * dir[i]).sum()
        });
    (key, now)
}

/// Writes link `name`'s origin in `machine` as an explicit origin
/// (`origin_xyz`, `origin_rpy_deg`), its Denavit–Hartenberg keys removed.
fn write_origin(t: &mut Table, machine: &Machine, name: &str) -> Result<(), ApplyError> {
    let j = machine
        .joints
        .iter()
        .find(|j| j.name == name)
        .ok_or_else(|| ApplyError(format!("no link `{name}`")))?;
    for key in DH_KEYS.iter().chain(&["origin_rpy"]) {
        t.remove(key);
    }
    set_vec(t, "origin_xyz", j.origin.translation);
    set_vec(
        t,
        "origin_rpy_deg",
        rpy(&j.origin.rotation).map(f64::to_degrees),
    );
    if j.axis != [0.0, 0.0, 1.0] || t.contains_key("axis") {
        set_vec(t, "axis", j.axis);
    }
    Ok(())
}

/// The keys of a link's Denavit–Hartenberg origin.
const DH_KEYS: [&str; 6] = ["a", "alpha", "alpha_deg", "d", "theta", "theta_deg"];

/// The `[[base.tyre]]` key a tyre effect scales.
fn tyre_key(kind: EffectKind) -> &'static str {
    if kind == EffectKind::TyreStiffness {
        "stiffness_scale"
    } else {
        "damping_scale"
    }
}

/// The stiffness (or damping) of a spring–damper coordinate, 0 for others.
pub(crate) fn spring_value(machine: &Machine, coord: &str, stiffness: bool) -> f64 {
    machine
        .joints
        .iter()
        .find(|j| j.name == coord)
        .and_then(|j| match j.role {
            Role::SpringDamper {
                stiffness: k,
                damping: b,
                ..
            } => Some(if stiffness { k } else { b }),
            _ => None,
        })
        .unwrap_or(0.0)
}

/// `coord = value` of each applied (non-zero) member of a group effect.
fn coordinate_values(e: &Estimated, v: &[f64]) -> Vec<String> {
    e.names
        .iter()
        .zip(v)
        .filter(|(_, d)| **d != 0.0)
        .map(|(n, d)| format!("{} = {}", spring_coordinate(n), fmt(*d)))
        .collect()
}

/// The coordinate of a per-coordinate parameter name (`stiffness_pitch`,
/// `stiffness_cubic_pitch` → `pitch`).
pub(crate) fn spring_coordinate(name: &str) -> &str {
    ["stiffness_cubic_", "stiffness_", "damping_", "offset_"]
        .iter()
        .find_map(|p| name.strip_prefix(p))
        .unwrap_or("")
}

fn fmt(x: f64) -> f64 {
    // 6 significant digits: enough for the intervals, readable in TOML
    if x == 0.0 || !x.is_finite() {
        return 0.0;
    }
    let d = 6 - x.abs().log10().ceil() as i32;
    let p = 10f64.powi(d.clamp(-10, 15));
    (x * p).round() / p
}

/// Why a TOML could not be edited.
#[derive(Debug)]
pub struct ApplyError(pub String);

impl std::fmt::Display for ApplyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ApplyError {}

fn link_table<'a>(doc: &'a mut DocumentMut, name: &str) -> Result<&'a mut Table, ApplyError> {
    let arr = doc
        .get_mut("link")
        .and_then(|i| i.as_array_of_tables_mut())
        .ok_or_else(|| ApplyError("the model has no [[link]] tables".into()))?;
    arr.iter_mut()
        .find(|t| t.get("name").and_then(|n| n.as_str()) == Some(name))
        .ok_or_else(|| ApplyError(format!("no [[link]] named `{name}` in the model")))
}

/// A TOML number, float or integer.
fn number(i: &Item) -> Option<f64> {
    i.as_float().or_else(|| i.as_integer().map(|x| x as f64))
}

fn add_to(t: &mut Table, key: &str, delta: f64) {
    let old = t.get(key).and_then(number).unwrap_or(0.0);
    t[key] = value(fmt(old + delta));
}

/// An inertia tensor by its TOML keys (xx, yy, zz, xy, yz, xz order):
/// products of inertia with the opposite sign of the tensor entries.
pub(crate) fn inertia_keys(i: &Mat3) -> [(&'static str, f64); 6] {
    [
        ("ixx", i[0][0]),
        ("iyy", i[1][1]),
        ("izz", i[2][2]),
        ("ixy", -i[0][1]),
        ("iyz", -i[1][2]),
        ("izx", -i[0][2]),
    ]
}

/// An inertia tensor as the TOML table (`ixy` = −I_xy, the products of
/// inertia with the opposite sign of the tensor entries).
fn inertia_table(i: &Mat3) -> toml_edit::InlineTable {
    let mut it = toml_edit::InlineTable::new();
    for (k, x) in inertia_keys(i) {
        it.insert(k, fmt(x).into());
    }
    it
}

fn set_vec(t: &mut Table, key: &str, v: [f64; 3]) {
    let mut a = toml_edit::Array::new();
    for x in v {
        a.push(fmt(x));
    }
    t[key] = value(a);
}

/// Writes the effects into a model TOML text; returns the new text.
/// Every effect becomes keys the parser understands (see docs/model-format.md).
pub fn apply_to_toml(
    text: &str,
    machine: &Machine,
    effects: &[Estimated],
) -> Result<String, ApplyError> {
    let mut doc: DocumentMut = text
        .parse()
        .map_err(|e| ApplyError(format!("the model TOML does not parse: {e}")))?;
    // the machine with the effects so far: an explicit origin is written
    // from it, so that a tilt and a sensor offset of one link compose
    let mut current = machine.clone();
    for e in effects {
        let Some(kind) = e.kind else { continue };
        let v = &applied_values(e);
        apply_to_machine(&mut current, e);
        match kind {
            // properties of the recording: corrected when it is loaded
            EffectKind::TauGain
            | EffectKind::TauGainSlope
            | EffectKind::TauCrosstalk
            | EffectKind::TauDelay
            | EffectKind::TauLag
            | EffectKind::DriveCompliance
            | EffectKind::TauDrift
            | EffectKind::AngleGain
            | EffectKind::AngleDelay
            | EffectKind::TimeScale
            | EffectKind::PayloadChange
            | EffectKind::ViscousWarmup
            | EffectKind::CoulombWarmup
            | EffectKind::TyreSettling
            | EffectKind::TyreLiftoff
            | EffectKind::BearingFriction
            | EffectKind::PadFriction
            | EffectKind::CoulombPresliding
            | EffectKind::HangingLoad
            | EffectKind::TauHysteresis
            | EffectKind::TauSaturation
            | EffectKind::AngleDrift
            | EffectKind::AngleRipple
            | EffectKind::AnglePlay
            | EffectKind::LinkFlex
            | EffectKind::CushionUpper
            | EffectKind::CushionLower => {}
            EffectKind::Viscous | EffectKind::PassiveDamping => {
                add_to(link_table(&mut doc, &e.target)?, "viscous", v[0])
            }
            EffectKind::TyreStiffness | EffectKind::TyreDamping => {
                let arr = doc
                    .get_mut("base")
                    .and_then(|b| b.get_mut("tyre"))
                    .and_then(|i| i.as_array_of_tables_mut())
                    .ok_or_else(|| ApplyError("the model has no [[base.tyre]] tables".into()))?;
                let index = machine.tyres.iter().position(|t| t.name == e.target);
                let t = arr
                    .iter_mut()
                    .enumerate()
                    .find(|(i, t)| {
                        t.get("name").and_then(|n| n.as_str()) == Some(e.target.as_str())
                            || (t.get("name").is_none() && Some(*i) == index)
                    })
                    .map(|x| x.1)
                    .ok_or_else(|| ApplyError(format!("no [[base.tyre]] `{}`", e.target)))?;
                let key = tyre_key(kind);
                let old = t.get(key).and_then(number).unwrap_or(1.0);
                t[key] = value(fmt(old * (1.0 + v[0])));
            }
            EffectKind::QuadraticDamping => {
                add_to(link_table(&mut doc, &e.target)?, "quadratic_damping", v[0])
            }
            EffectKind::BaseCubicStiffness => {
                for (name, dv) in e.names.iter().zip(v).filter(|(_, d)| **d != 0.0) {
                    let coord = spring_coordinate(name).to_string();
                    // a spring-damper [[link]] has its own key; base dofs share a table
                    if let Ok(t) = link_table(&mut doc, &coord) {
                        add_to(t, "stiffness_cubic", *dv);
                        continue;
                    }
                    let base = doc
                        .get_mut("base")
                        .and_then(|i| i.as_table_mut())
                        .ok_or_else(|| ApplyError("the model has no [base] table".into()))?;
                    let entry = base
                        .entry("stiffness_cubic")
                        .or_insert(value(toml_edit::InlineTable::new()));
                    let tbl = entry.as_table_like_mut().ok_or_else(|| {
                        ApplyError("`base.stiffness_cubic` is not a table".into())
                    })?;
                    let old = tbl.get(&coord).and_then(number).unwrap_or(0.0);
                    tbl.insert(&coord, value(fmt(old + dv)));
                }
            }
            EffectKind::Coulomb => {
                let t = link_table(&mut doc, &e.target)?;
                let had = t.get("coulomb").and_then(number).unwrap_or(0.0);
                add_to(t, "coulomb", v[0]);
                // the Stribeck bump Fs − Fc is its own estimate: it stays
                if t.contains_key("stribeck_static") {
                    add_to(t, "stribeck_static", v[0]);
                }
                if (had == 0.0 || t.get("coulomb_smoothing").is_none())
                    && let Some((_, eps)) = &e.setting
                {
                    t["coulomb_smoothing"] = value(fmt(*eps));
                }
            }
            EffectKind::ViscousAsymmetry | EffectKind::CoulombAsymmetry => {
                add_to(link_table(&mut doc, &e.target)?, kind.as_str(), v[0])
            }
            EffectKind::CoulombSlope | EffectKind::CoulombLoad => {
                let t = link_table(&mut doc, &e.target)?;
                let had = ["coulomb", "coulomb_slope", "coulomb_load"]
                    .iter()
                    .any(|k| t.get(k).and_then(number).unwrap_or(0.0) != 0.0);
                add_to(t, kind.as_str(), v[0]);
                // (a back-driven μ moves with the driving one)
                if kind == EffectKind::CoulombLoad && t.get("coulomb_load_back").is_some() {
                    add_to(t, "coulomb_load_back", v[0]);
                }
                if (!had || t.get("coulomb_smoothing").is_none())
                    && let Some((_, eps)) = &e.setting
                {
                    t["coulomb_smoothing"] = value(fmt(*eps));
                }
            }
            EffectKind::CoulombLoadFlow => {
                let t = link_table(&mut doc, &e.target)?;
                let had = [
                    "coulomb",
                    "coulomb_slope",
                    "coulomb_load",
                    "coulomb_load_back",
                ]
                .iter()
                .any(|k| t.get(k).and_then(number).unwrap_or(0.0) != 0.0);
                // the back-driven μ: the driving one's (its companion
                // already added, when found) plus the excess
                let load = t.get("coulomb_load").and_then(number).unwrap_or(0.0);
                let back = t.get("coulomb_load_back").and_then(number).unwrap_or(load);
                t["coulomb_load_back"] = value(fmt(back + v[0]));
                if (!had || t.get("coulomb_smoothing").is_none())
                    && let Some((_, eps)) = &e.setting
                {
                    t["coulomb_smoothing"] = value(fmt(*eps));
                }
            }
            EffectKind::Stribeck => {
                let t = link_table(&mut doc, &e.target)?;
                let coulomb = t.get("coulomb").and_then(number).unwrap_or(0.0);
                let old = t.get("stribeck_static").and_then(number).unwrap_or(coulomb);
                t["stribeck_static"] = value(fmt(old + v[0]));
                t["stribeck_velocity"] = value(fmt(e.setting.as_ref().map_or(0.05, |s| s.1)));
            }
            EffectKind::Armature => add_to(link_table(&mut doc, &e.target)?, "armature", v[0]),
            // DH cannot turn a frame about y nor tilt an axis: the link
            // gets the explicit origin of its turned frame (and its axis)
            EffectKind::MountTilt | EffectKind::AxisTilt => {
                write_origin(link_table(&mut doc, &e.target)?, &current, &e.target)?
            }
            EffectKind::LinkTwist => {
                let t = link_table(&mut doc, &e.target)?;
                if t.contains_key("alpha") {
                    add_to(t, "alpha", v[0]);
                } else if ["origin_xyz", "origin_rpy", "origin_rpy_deg", "axis"]
                    .iter()
                    .any(|k| t.contains_key(k))
                {
                    write_origin(t, &current, &e.target)?;
                } else {
                    add_to(t, "alpha_deg", v[0].to_degrees());
                }
            }
            EffectKind::LinkLength | EffectKind::LinkOffset => {
                let t = link_table(&mut doc, &e.target)?;
                let explicit = ["origin_xyz", "origin_rpy", "origin_rpy_deg"]
                    .iter()
                    .any(|k| t.contains_key(k));
                if explicit {
                    let j = current.joints.iter().find(|j| j.name == e.target);
                    let xyz = j.map(|j| j.origin.translation);
                    set_vec(
                        t,
                        "origin_xyz",
                        xyz.ok_or_else(|| ApplyError(format!("no link `{}`", e.target)))?,
                    );
                } else {
                    add_to(
                        t,
                        if kind == EffectKind::LinkLength {
                            "a"
                        } else {
                            "d"
                        },
                        v[0],
                    );
                }
            }
            EffectKind::Offset => add_to(link_table(&mut doc, &e.target)?, "offset", v[0]),
            EffectKind::JointCoupling => {
                let (a, b) = coupled(&e.target)
                    .ok_or_else(|| ApplyError(format!("`{}` names no two joints", e.target)))?;
                coupling_table(&mut doc, a, b, v[0], v.get(1).copied().unwrap_or(0.0));
            }
            // `current` has it built in: write its joint spring (or, when
            // the springs cancel, the constant force they leave)
            EffectKind::JointSpring => {
                let j = current
                    .joints
                    .iter()
                    .find(|j| j.name == e.target)
                    .ok_or_else(|| ApplyError(format!("no link `{}`", e.target)))?;
                let (fx, revolute) = (j.effects, j.kind == JointKind::Revolute);
                let t = link_table(&mut doc, &e.target)?;
                if fx.spring_stiffness == 0.0 {
                    t["offset"] = value(fmt(fx.offset));
                    for key in ["spring_stiffness", "spring_rest", "spring_rest_deg"] {
                        t.remove(key);
                    }
                } else {
                    t["spring_stiffness"] = value(fmt(fx.spring_stiffness));
                    if revolute && !t.contains_key("spring_rest") {
                        t["spring_rest_deg"] = value(fmt(fx.spring_rest.to_degrees()));
                    } else {
                        t.remove("spring_rest_deg");
                        t["spring_rest"] = value(fmt(fx.spring_rest));
                    }
                }
            }
            EffectKind::Ripple => {
                let Some(r) = ripple_of(e) else { continue };
                let revolute = current
                    .joints
                    .iter()
                    .find(|j| j.name == e.target)
                    .is_some_and(|j| j.kind == JointKind::Revolute);
                let t = link_table(&mut doc, &e.target)?;
                for key in [
                    "ripple_period",
                    "ripple_period_deg",
                    "ripple_phase",
                    "ripple_phase_deg",
                ] {
                    t.remove(key);
                }
                t["ripple_amplitude"] = value(fmt(r.amplitude));
                if revolute {
                    t["ripple_period_deg"] = value(fmt(r.period.to_degrees()));
                } else {
                    t["ripple_period"] = value(fmt(r.period));
                }
                t["ripple_phase_deg"] = value(fmt(r.phase.to_degrees()));
            }
            EffectKind::SensorOffset => {
                let t = link_table(&mut doc, &e.target)?;
                if t.contains_key("theta") {
                    add_to(t, "theta", -v[0]);
                } else if ["origin_xyz", "origin_rpy", "origin_rpy_deg"]
                    .iter()
                    .any(|k| t.contains_key(k))
                {
                    write_origin(t, &current, &e.target)?;
                } else {
                    add_to(t, "theta_deg", -v[0].to_degrees());
                }
            }
            EffectKind::Payload => match mass_change(machine, e) {
                Some(MassChange::Payload(b)) => {
                    let mut t = Table::new();
                    let on_base = is_base_body(machine, &e.target) && doc.contains_key("base");
                    t["link"] = value(if on_base { "base" } else { e.target.as_str() });
                    t["mass"] = value(fmt(b.mass));
                    set_vec(&mut t, "com", b.com);
                    if b.inertia.iter().flatten().any(|x| *x != 0.0) {
                        t["inertia"] = value(inertia_table(&b.inertia));
                    }
                    push_table(&mut doc, "payload", t);
                }
                Some(MassChange::Link { mass, com, inertia }) => {
                    let t = if is_base_body(machine, &e.target) && doc.contains_key("base") {
                        doc.get_mut("base")
                            .and_then(|i| i.as_table_mut())
                            .ok_or_else(|| ApplyError("the model has no [base] table".into()))?
                    } else {
                        link_table(&mut doc, &e.target)?
                    };
                    t["mass"] = value(fmt(mass));
                    set_vec(t, "com", com);
                    if let Some(i) = inertia {
                        t["inertia"] = value(inertia_table(&i));
                    }
                }
                None => {}
            },
            EffectKind::GravityScale => {
                let g0 = gravity_magnitude(machine);
                let g = doc.entry("gravity").or_insert(Item::Table(Table::new()));
                let t = g
                    .as_table_mut()
                    .ok_or_else(|| ApplyError("`gravity` is not a table".into()))?;
                t["g"] = value(fmt(g0 * (1.0 + v[0])));
            }
            EffectKind::TerrainSlope => {
                let g = doc.entry("gravity").or_insert(Item::Table(Table::new()));
                let t = g
                    .as_table_mut()
                    .ok_or_else(|| ApplyError("`gravity` is not a table".into()))?;
                for (k, dv) in [("slope_roll", v[0]), ("slope_pitch", v[1])] {
                    if t.contains_key(k) {
                        add_to(t, k, dv);
                    } else {
                        add_to(t, &format!("{k}_deg"), dv.to_degrees());
                    }
                }
            }
            EffectKind::BaseOffset => {
                let base = doc
                    .get_mut("base")
                    .and_then(|i| i.as_table_mut())
                    .ok_or_else(|| ApplyError("the model has no [base] table".into()))?;
                let entry = base
                    .entry("offset")
                    .or_insert(value(toml_edit::InlineTable::new()));
                let tbl = entry
                    .as_table_like_mut()
                    .ok_or_else(|| ApplyError("`base.offset` is not a table".into()))?;
                for (name, dv) in e.names.iter().zip(v).filter(|(_, d)| **d != 0.0) {
                    let coord = spring_coordinate(name).to_string();
                    let old = tbl.get(&coord).and_then(number).unwrap_or(0.0);
                    tbl.insert(&coord, value(fmt(old + dv)));
                }
            }
            EffectKind::BaseStiffness | EffectKind::BaseDamping => {
                let (key, scale_key) = if kind == EffectKind::BaseStiffness {
                    ("stiffness", "stiffness_scale")
                } else {
                    ("damping", "damping_scale")
                };
                let base = doc
                    .get_mut("base")
                    .and_then(|i| i.as_table_mut())
                    .ok_or_else(|| ApplyError("the model has no [base] table".into()))?;
                let totals = base
                    .get(key)
                    .is_some_and(|i| i.is_inline_table() || i.is_table());
                for (name, dv) in e.names.iter().zip(v).filter(|(_, d)| **d != 0.0) {
                    let coord = spring_coordinate(name).to_string();
                    let current = spring_value(machine, &coord, kind == EffectKind::BaseStiffness);
                    if totals {
                        let tbl = base.get_mut(key).and_then(|i| i.as_table_like_mut());
                        if let Some(tbl) = tbl {
                            let old = tbl.get(&coord).and_then(number).unwrap_or(current);
                            tbl.insert(&coord, value(fmt(old + dv)));
                        }
                    } else {
                        // tyre-derived: a multiplicative correction per coordinate
                        let entry = base
                            .entry(scale_key)
                            .or_insert(value(toml_edit::InlineTable::new()));
                        if let Some(tbl) = entry.as_table_like_mut() {
                            let old = tbl.get(&coord).and_then(number).unwrap_or(1.0);
                            let nominal = if old != 0.0 { current / old } else { current };
                            let new = if nominal != 0.0 {
                                (current + dv) / nominal
                            } else {
                                old
                            };
                            tbl.insert(&coord, value(fmt(new)));
                        }
                    }
                }
            }
        }
    }
    Ok(doc.to_string())
}

/// The TOML lines an effect adds (for the report and the terminal).
pub fn toml_snippet(machine: &Machine, e: &Estimated) -> String {
    let Some(kind) = e.kind else {
        return String::new();
    };
    let v = &applied_values(e);
    let link = |body: &str| format!("[[link]]  # name = \"{}\"\n{body}", e.target);
    match kind {
        EffectKind::PayloadChange => {
            let from = e.setting.as_ref().map_or(0.0, |s| s.1);
            let dm = v[0];
            let c = |a: usize| if dm.abs() > 1e-12 { v[1 + a] / dm } else { 0.0 };
            let load = format!(
                "[[payload]]  link = \"{}\", mass = {}, com = [{}, {}, {}]",
                body_name(machine, &e.target),
                fmt(dm.abs()),
                fmt(c(0)),
                fmt(c(1)),
                fmt(c(2))
            );
            let over = e.take_up_s.unwrap_or(0.0);
            let shape = super::change::TakeUp::of(&e.shape);
            format!(
                "# not a model change: the machine {} a load at t = {} s{} ({load}); no one \
                 model fits the record: diagnose the parts apart (--to {}, --from {}), the \
                 loaded part with the payload in its model",
                if v[0] >= 0.0 { "picked up" } else { "dropped" },
                fmt(from),
                if over > 0.0 {
                    let rate = match shape {
                        super::change::TakeUp::Smooth => "",
                        super::change::TakeUp::Steady => " at a steady rate",
                    };
                    format!("{rate} over {} s", fmt(over))
                } else {
                    String::new()
                },
                fmt((from - 1.0).max(0.0)),
                fmt(from + over + 1.0)
            )
        }
        EffectKind::TauGain => format!(
            "# not a model change: `tau.{}` reads {}x the generalized force (torque sensor, \
             area or lever arm); fix the conversion, or load with --tau-gain {}={}",
            e.target,
            fmt(1.0 + v[0]),
            e.target,
            fmt(1.0 + v[0])
        ),
        EffectKind::TauGainSlope => format!(
            "# not a model change: `tau.{t}`'s gain changes by {s} per unit of q.{t} along the \
             stroke (a cylinder's lever arm converted wrongly); fix the conversion, or load with \
             --tau-gain-slope {t}={s} (with the --tau-gain of the same channel, if any)",
            t = e.target,
            s = fmt(v[0])
        ),
        EffectKind::TauCrosstalk => {
            let (to, from) = super::regressors::crosstalk_channels(&e.target).unwrap_or_default();
            format!(
                "# not a model change: `tau.{to}` reads {c} × the force of {from} as well \
                 (cross-talk: a calibration matrix with an off-diagonal term); fix the \
                 calibration, or load with --tau-crosstalk {to}:{from}={c}",
                c = fmt(v[0])
            )
        }
        EffectKind::TauDelay if e.target != "tau" => format!(
            "# not a model change: `tau.{t}` lags the angles by {ms} ms (on top of any delay of \
             every channel; its own logging path); align the logger, or load with \
             --tau-delay {t}={s}",
            t = e.target,
            ms = fmt(v[0] * 1e3),
            s = fmt(v[0])
        ),
        EffectKind::TauDelay => format!(
            "# not a model change: the torque columns lag the angles by {} ms; align the \
             logger, or load with --tau-delay {}",
            fmt(v[0] * 1e3),
            fmt(v[0])
        ),
        EffectKind::TauLag if e.target != "tau" => format!(
            "# not a model change: `tau.{t}` is read through a first-order lag of {ms} ms (its \
             own sensor filter); remove the filter, or load with --tau-lag {t}={s}",
            t = e.target,
            ms = fmt(v[0] * 1e3),
            s = fmt(v[0])
        ),
        EffectKind::TauLag => format!(
            "# not a model change: the torque columns are read through a first-order lag of \
             {} ms (a sensor filter); remove the filter, or load with --tau-lag {}",
            fmt(v[0] * 1e3),
            fmt(v[0])
        ),
        EffectKind::ViscousWarmup | EffectKind::CoulombWarmup => format!(
            "# not a model change: {t}'s {what} friction changed during the record (warming \
             up: {d} × (e^(−t/{tc} s) less its mean), the model's level being the record's \
             mean); the notes give its level at the start and end; for the warm machine, \
             diagnose the record's end (--from)",
            t = e.target,
            what = if kind == EffectKind::ViscousWarmup {
                "viscous"
            } else {
                "Coulomb"
            },
            d = fmt(v[0]),
            tc = fmt(e.setting.as_ref().map_or(0.0, |s| s.1)),
        ),
        EffectKind::BearingFriction => format!(
            "# not a model change sylva can write: {t}'s bearing friction grows with the force \
             the joint carries, a Coulomb level of {r} m × |f| (μ × the pin's radius; {mm} mm); \
             the model's friction cannot depend on that force (`coulomb_load` scales with the \
             drive's force instead)",
            t = e.target,
            r = fmt(v[0]),
            mm = fmt(v[0] * 1e3)
        ),
        EffectKind::CoulombPresliding => format!(
            "# not a model change sylva can write: {t}'s friction of {c} has presliding \
             memory: after each reversal it changes sign over {d} {unit} of travel, not with \
             the sign of the speed (a bristle or seal deflection; LuGre, Dahl); the model's \
             friction has no state (`coulomb` with a `coulomb_smoothing` of about {d} {unit} \
             × the reversals' rate of acceleration, in {unit}/s, is the nearest static \
             approximation)",
            t = e.target,
            c = fmt(v[0]),
            d = fmt(e.setting.as_ref().map_or(0.0, |s| s.1)),
            unit = if machine
                .joints
                .iter()
                .any(|j| j.name == e.target && j.kind == JointKind::Prismatic)
            {
                "m"
            } else {
                "rad"
            },
        ),
        EffectKind::PadFriction => format!(
            "# not a model change sylva can write: {t}'s slide pads rub with a friction of {mu} \
             × what they carry (the force across the axis and the bending moment over the \
             pads' overlap, {l0} m at q = 0); the model's friction cannot depend on that load \
             (`coulomb` is its mean, `coulomb_slope` its change along the stroke)",
            t = e.target,
            mu = fmt(v[0]),
            l0 = fmt(e.setting.as_ref().map_or(0.0, |s| s.1)),
        ),
        EffectKind::HangingLoad => {
            let sling = super::sling::Sling::from_named(&e.shape);
            let (l, z, p) = sling.map_or((0.0, 0.0, [0.0; 3]), |s| {
                (s.length, s.damping_ratio, s.point)
            });
            format!(
                "# not a model change sylva can write: {m} kg hang from {t} at [{px}, {py}, {pz}] \
                 (its joint frame) on a sling of {l} m (swing damping ratio {z}), where the \
                 model holds a load rigidly; two passive revolute links at that point (axes \
                 across each other, the second carrying the mass {l} m below) would model the \
                 swing, but their angles are not in the record; lighten the rigid payload by \
                 the hanging mass if the model holds it too",
                m = fmt(v[0]),
                t = e.target,
                px = fmt(p[0]),
                py = fmt(p[1]),
                pz = fmt(p[2]),
                l = fmt(l),
                z = fmt(z),
            )
        }
        EffectKind::TyreLiftoff => format!(
            "# not a model change sylva can write: the tyres leave the ground (unilateral \
             contact, {u} of the pull the linear tyres would have): the generated model's \
             tyres are linear springs, so it pulls the machine down there; the notes say \
             how often; keep the machine on its tyres (smaller swings on a slope) or read \
             the model's base motion with care where they lift",
            u = fmt(v[0])
        ),
        EffectKind::TyreSettling => format!(
            "# not a model change: the ground under tyre {t} settled during the record by {mm} \
             mm (time constant {tc} s): its force fell by its stiffness times that",
            t = e.target,
            mm = fmt(v[0] * 1e3),
            tc = fmt(e.setting.as_ref().map_or(0.0, |s| s.1)),
        ),
        EffectKind::AngleDelay => format!(
            "# not a model change: `q.{t}` lags the torques by {ms} ms (a sensor on its own \
             node or logger); align its time stamps, or load with --angle-delay {t}={s}",
            t = e.target,
            ms = fmt(v[0] * 1e3),
            s = fmt(v[0])
        ),
        EffectKind::LinkFlex => format!(
            "# not a model change sylva can write: {t} bends, as a hinge {h} m along it of \
             stiffness {k} N·m/rad (compliance {c} rad/(N·m)) turning what it carries; the \
             generated model's links are rigid: split the link at the hinge with a passive \
             joint and a `spring_stiffness` there if its angle is measured, else read the \
             model's loads beyond it with care",
            t = e.target,
            h = fmt(e.setting.as_ref().map_or(0.0, |s| s.1)),
            k = fmt(if v[0] > 0.0 { 1.0 / v[0] } else { 0.0 }),
            c = fmt(v[0]),
        ),
        EffectKind::AnglePlay => format!(
            "# not a model change: `q.{t}` lags the joint by {g} with the sign of the motion: \
             a clearance of {p} between the joint and its sensor (worn pins, a loose coupling; \
             the reading stands still at each reversal until it is taken up); renew the \
             linkage or mount the sensor on the joint",
            t = e.target,
            g = fmt(v[0]),
            p = fmt(2.0 * v[0]),
        ),
        EffectKind::CushionUpper | EffectKind::CushionLower => {
            let (start, width) = super::cushion::from_named(&e.shape).unwrap_or((0.0, 0.0));
            let upper = kind == EffectKind::CushionUpper;
            format!(
                "# not a model change sylva can write: {t} meets an end-of-stroke cushion \
                 {dir} {s}: an orifice force {c} × q̇² moving {way}, growing over {w} as the \
                 spear enters, none moving away (the cylinder's cushion throttle); the model's \
                 friction cannot depend on the position: keep the drive off that end, or expect \
                 the model to need less force than the machine there",
                t = e.target,
                dir = if upper { "above" } else { "below" },
                s = fmt(start),
                c = fmt(v[0]),
                way = if upper { "up" } else { "down" },
                w = fmt(width),
            )
        }
        EffectKind::AngleRipple => {
            let r = ripple_of(e);
            let unit = match machine.joints.iter().find(|j| j.name == e.target) {
                Some(j) if j.kind == sylva_codegen::JointKind::Prismatic => "m",
                _ => "rad",
            };
            format!(
                "# not a model change: `q.{t}` reads off by {a} {unit} (plus and minus) with a \
                 period of {p} in the angle (phase {ph}°: an eccentric encoder pinion or \
                 measuring wheel, a resolver's pole error); correct the sensor's reading by \
                 that ripple",
                t = e.target,
                a = fmt(r.map_or(0.0, |r| r.amplitude)),
                p = fmt(r.map_or(0.0, |r| r.period)),
                ph = fmt(r.map_or(0.0, |r| r.phase.to_degrees())),
            )
        }
        EffectKind::TauHysteresis => format!(
            "# not a model change: `tau.{t}` reads {a} low while the force rises and {a} high \
             while it falls, once it has moved {w} (a transducer's hysteresis: a pressure \
             sensor's, a load pin's); calibrate the channel on rising and falling forces, or \
             read the model's {t} force to within that",
            t = e.target,
            a = fmt(v[0]),
            w = fmt(e.setting.as_ref().map_or(0.0, |s| s.1)),
        ),
        EffectKind::AngleDrift => format!(
            "# not a model change: the zero of `q.{t}` drifts by {d}·(1 − e^(−t/{tc} s)) from \
             the record's start (a sensor warming up after power-on); record once it has \
             settled, or zero it warm",
            t = e.target,
            d = fmt(v[0]),
            tc = fmt(e.setting.as_ref().map_or(0.0, |s| s.1)),
        ),
        EffectKind::TauSaturation => format!(
            "# not a model change: `tau.{t}` saturates beyond |τ| = {k}: it reads \
             τ − {c}·(|τ| − {k})³ there (an amplifier or converter near full scale); \
             rescale the channel or take a transducer with more range",
            t = e.target,
            c = fmt(v[0]),
            k = fmt(e.setting.as_ref().map_or(0.0, |s| s.1)),
        ),
        EffectKind::TauDrift => format!(
            "# not a model change: `tau.{t}` drifts by {r} per second about the record's middle \
             (a sensor's bias warming up; a constant bias is an offset); re-zero the sensor \
             during the record, or load with --tau-drift {t}={r}",
            t = e.target,
            r = fmt(v[0])
        ),
        EffectKind::AngleGain => format!(
            "# not a model change: `q.{t}` reads {g}× the joint coordinate (the sensor's scale: \
             calibration or gear ratio); fix the conversion, or load with --angle-gain {t}={g}",
            t = e.target,
            g = fmt(1.0 + v[0])
        ),
        EffectKind::TimeScale => format!(
            "# not a model change: the samples were taken {s}× faster than their time stamps \
             say (the logger's clock or divider); fix the time base, or load with \
             --time-scale {s}",
            s = fmt(1.0 + v[0])
        ),
        EffectKind::DriveCompliance => {
            let unit = match machine
                .joints
                .iter()
                .find(|j| j.name == e.target)
                .map(|j| j.kind)
            {
                Some(JointKind::Prismatic) => "N/m",
                _ => "N·m/rad",
            };
            format!(
                "# not a model change: `q.{t}` reads the drive side of a compliant drive \
                 (stiffness {k:.4e} {unit}): the link is tau.{t} / stiffness behind it; \
                 measure the link side, or load with --joint-compliance {t}={c:.6e}",
                t = e.target,
                k = 1.0 / v[0],
                c = v[0]
            )
        }
        EffectKind::Viscous | EffectKind::PassiveDamping => {
            link(&format!("viscous = {}  # added", fmt(v[0])))
        }
        EffectKind::TyreStiffness | EffectKind::TyreDamping => format!(
            "[[base.tyre]]  # name = \"{}\"\n{} = {}  # times any present",
            e.target,
            tyre_key(kind),
            fmt(1.0 + v[0])
        ),
        EffectKind::QuadraticDamping => {
            link(&format!("quadratic_damping = {}  # added", fmt(v[0])))
        }
        EffectKind::BaseCubicStiffness => {
            let parts = coordinate_values(e, v);
            format!(
                "[base]\nstiffness_cubic = {{ {} }}  # added to any present; a spring-damper \
                 [[link]] takes `stiffness_cubic` in its own table",
                parts.join(", ")
            )
        }
        EffectKind::Coulomb => link(&format!(
            "coulomb = {}  # added\ncoulomb_smoothing = {}",
            fmt(v[0]),
            fmt(e.setting.as_ref().map_or(0.01, |s| s.1))
        )),
        EffectKind::ViscousAsymmetry => link(&format!(
            "viscous_asymmetry = {}  # added: viscous ± this one way and the other, \
             (b₊ − b₋)/2",
            fmt(v[0])
        )),
        EffectKind::CoulombSlope => link(&format!(
            "coulomb_slope = {}  # added: the Coulomb level is max(0, coulomb + coulomb_slope·q)",
            fmt(v[0])
        )),
        EffectKind::CoulombAsymmetry => link(&format!(
            "coulomb_asymmetry = {}  # added: the Coulomb level is coulomb ± this one way and \
             the other, (F₊ − F₋)/2",
            fmt(v[0])
        )),
        EffectKind::CoulombLoad => link(&format!(
            "coulomb_load = {}  # added: the Coulomb level is coulomb + coulomb_load·|τ|",
            fmt(v[0])
        )),
        EffectKind::CoulombLoadFlow => link(&format!(
            "coulomb_load_back = coulomb_load + {}  # added: the load's share of the \
             friction while the drive is back-driven (τ·q̇ < 0; coulomb_load while it drives)",
            fmt(v[0])
        )),
        EffectKind::Stribeck => {
            let fx = machine
                .joints
                .iter()
                .find(|j| j.name == e.target)
                .map(|j| j.effects)
                .unwrap_or_default();
            let base = fx.stribeck.map_or(fx.coulomb, |s| s.static_friction);
            link(&format!(
                "stribeck_static = {}  # {} + the bump {}\nstribeck_velocity = {}",
                fmt(base + v[0]),
                if fx.stribeck.is_some() {
                    format!("stribeck_static {}", fmt(base))
                } else {
                    format!("coulomb {}", fmt(base))
                },
                fmt(v[0]),
                fmt(e.setting.as_ref().map_or(0.05, |s| s.1))
            ))
        }
        EffectKind::Armature => link(&format!("armature = {}  # added", fmt(v[0]))),
        EffectKind::LinkTwist => {
            // a DH frame's rotation is Rx(α)·Rz(θ): its z column is (0, −sin α, cos α)
            let r = machine
                .joints
                .iter()
                .find(|j| j.name == e.target)
                .map(|j| j.origin.rotation);
            match r {
                Some(r) if r[0][2].abs() < 1e-12 => {
                    let alpha = (-r[1][2]).atan2(r[2][2]).to_degrees();
                    link(&format!(
                        "alpha_deg = {}  # was {}: twisted {} deg about the parent's x",
                        fmt(alpha + v[0].to_degrees()),
                        fmt(alpha),
                        fmt(v[0].to_degrees())
                    ))
                }
                _ => link(&format!(
                    "# twisted {} deg about the parent's x: turn the explicit origin (--apply does)",
                    fmt(v[0].to_degrees())
                )),
            }
        }
        EffectKind::AxisTilt => {
            let mut turned = machine.clone();
            apply_to_machine(&mut turned, e);
            let j = turned.joints.iter().find(|j| j.name == e.target);
            let (xyz, r, axis) = j.map_or(([0.0; 3], [0.0; 3], [0.0, 0.0, 1.0]), |j| {
                (j.origin.translation, rpy(&j.origin.rotation), j.axis)
            });
            let list = |v: [f64; 3]| v.map(|x| format!("{:?}", fmt(x))).join(", ");
            link(&format!(
                "# axis tilted {} deg about the joint frame's x, {} deg about its y; DH cannot\n\
                 # tilt an axis, so replace a/alpha/d/theta by the explicit origin:\n\
                 origin_xyz = [{}]\norigin_rpy_deg = [{}]\naxis = [{}]",
                fmt(v[0].to_degrees()),
                fmt(v[1].to_degrees()),
                list(xyz),
                list(r.map(f64::to_degrees)),
                list(axis)
            ))
        }
        EffectKind::MountTilt => {
            let mut turned = machine.clone();
            apply_to_machine(&mut turned, e);
            let j = turned.joints.iter().find(|j| j.name == e.target);
            let (xyz, r) = j.map_or(([0.0; 3], [0.0; 3]), |j| {
                (j.origin.translation, rpy(&j.origin.rotation))
            });
            let list = |v: [f64; 3]| v.map(|x| format!("{:?}", fmt(x))).join(", ");
            link(&format!(
                "# mounted tilted: roll {} deg, pitch {} deg on its base; DH cannot turn a frame\n\
                 # about y, so replace a/alpha/d/theta by the explicit origin:\n\
                 origin_xyz = [{}]\norigin_rpy_deg = [{}]",
                fmt(v[0].to_degrees()),
                fmt(v[1].to_degrees()),
                list(xyz),
                list(r.map(f64::to_degrees))
            ))
        }
        EffectKind::LinkLength | EffectKind::LinkOffset => {
            let (key, now) = link_geometry(machine, &e.target, kind);
            link(&format!(
                "{key} = {}  # was {}: the joint frame {} m along {}",
                fmt(now + v[0]),
                fmt(now),
                fmt(v[0]),
                if kind == EffectKind::LinkLength {
                    "the parent's x"
                } else {
                    "the joint axis"
                }
            ))
        }
        EffectKind::Offset => link(&format!("offset = {}  # added", fmt(v[0]))),
        EffectKind::JointCoupling => {
            let (a, b) = coupled(&e.target).unwrap_or((&e.target, ""));
            let damping = match v.get(1) {
                Some(d) if *d != 0.0 => format!("\ndamping = {}", fmt(*d)),
                _ => String::new(),
            };
            format!(
                "[[coupling]]  # added: F_{a} += k q_{b}, F_{b} += k q_{a}\n\
                 joints = [\"{a}\", \"{b}\"]\nstiffness = {}{damping}",
                fmt(v[0])
            )
        }
        EffectKind::JointSpring => {
            let j = machine.joints.iter().find(|j| j.name == e.target);
            let fx = j.map(|j| j.effects).unwrap_or_default();
            let (k, rest) = joint_spring_after(&fx, v);
            let rest = if j.is_some_and(|j| j.kind == JointKind::Revolute) {
                format!("spring_rest_deg = {}", fmt(rest.to_degrees()))
            } else {
                format!("spring_rest = {}", fmt(rest))
            };
            link(&format!(
                "spring_stiffness = {}  # a spring on the joint, F += k (q - rest)\n{rest}",
                fmt(k)
            ))
        }
        EffectKind::Ripple => {
            let Some(r) = ripple_of(e) else {
                return String::new();
            };
            let revolute = machine
                .joints
                .iter()
                .find(|j| j.name == e.target)
                .is_some_and(|j| j.kind == JointKind::Revolute);
            let period = if revolute {
                format!("ripple_period_deg = {}", fmt(r.period.to_degrees()))
            } else {
                format!("ripple_period = {}", fmt(r.period))
            };
            link(&format!(
                "ripple_amplitude = {}  # F += A sin(2 pi q / period + phase): cogging, an \
                 eccentric or bent part\n{period}\nripple_phase_deg = {}",
                fmt(r.amplitude),
                fmt(r.phase.to_degrees())
            ))
        }
        EffectKind::SensorOffset => link(&format!(
            "theta_deg = <theta_deg> - {}  # sensor reads high by this much",
            fmt(v[0].to_degrees())
        )),
        EffectKind::GravityScale => {
            let g0 = gravity_magnitude(machine);
            format!(
                "[gravity]\ng = {}  # {}× the model's {}: a wrong site value, or every weight \
                 off alike (a load cell's scale)",
                fmt(g0 * (1.0 + v[0])),
                fmt(1.0 + v[0]),
                fmt(g0)
            )
        }
        EffectKind::TerrainSlope => format!(
            "[gravity]\nslope_roll_deg = {}\nslope_pitch_deg = {}",
            fmt(v[0].to_degrees()),
            fmt(v[1].to_degrees())
        ),
        EffectKind::Payload => match mass_change(machine, e) {
            Some(MassChange::Payload(b)) => format!(
                "[[payload]]\nlink = \"{}\"\nmass = {}\ncom = [{}, {}, {}]{}",
                body_name(machine, &e.target),
                fmt(b.mass),
                fmt(b.com[0]),
                fmt(b.com[1]),
                fmt(b.com[2]),
                if b.inertia.iter().flatten().any(|x| *x != 0.0) {
                    format!("\ninertia = {}", inertia_table(&b.inertia))
                } else {
                    String::new()
                }
            ),
            Some(MassChange::Link { mass, com, inertia }) => {
                let body = format!(
                    "mass = {}\ncom = [{}, {}, {}]{}",
                    fmt(mass),
                    fmt(com[0]),
                    fmt(com[1]),
                    fmt(com[2]),
                    inertia.map_or(String::new(), |i| format!(
                        "\ninertia = {}",
                        inertia_table(&i)
                    ))
                );
                if is_base_body(machine, &e.target) {
                    format!("[base]\n{body}")
                } else {
                    link(&body)
                }
            }
            None => String::new(),
        },
        EffectKind::BaseOffset => {
            let parts = coordinate_values(e, v);
            format!(
                "[base]\noffset = {{ {} }}  # constant force: home is not an equilibrium",
                parts.join(", ")
            )
        }
        EffectKind::BaseStiffness | EffectKind::BaseDamping => {
            let (what, key) = if kind == EffectKind::BaseStiffness {
                ("stiffness", "stiffness_scale")
            } else {
                ("damping", "damping_scale")
            };
            let parts: Vec<String> = e
                .names
                .iter()
                .zip(v)
                .filter(|(_, d)| **d != 0.0)
                .map(|(n, d)| {
                    let coord = spring_coordinate(n);
                    let current = spring_value(machine, coord, kind == EffectKind::BaseStiffness);
                    let scale = if current != 0.0 {
                        (current + d) / current
                    } else {
                        1.0
                    };
                    format!("{coord} = {}", fmt(scale))
                })
                .collect();
            format!(
                "[base]\n{key} = {{ {} }}  # {what} times this (multiply into any present)",
                parts.join(", ")
            )
        }
    }
}

/// Start of the line that records an applied report in a model TOML
/// (`diagnose --apply` and `sylva apply` append one per run).
pub const APPLIED_PREFIX: &str = "# sylva-applied";

fn fnv1a(bytes: &[u8], mut h: u64) -> u64 {
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

const FNV_OFFSET: u64 = 0xCBF2_9CE4_8422_2325;

/// Fingerprint (FNV-1a, 16 hex digits) of a model TOML text, ignoring the
/// applied-report lines and line endings.
pub fn model_fingerprint(text: &str) -> String {
    let mut h = FNV_OFFSET;
    for line in text.lines() {
        if line.trim_start().starts_with(APPLIED_PREFIX) {
            continue;
        }
        h = fnv1a(line.as_bytes(), h);
        h = fnv1a(b"\n", h);
    }
    format!("{h:016x}")
}

/// Fingerprint of a report's effects: model, data and every model delta
/// (values to 11 significant digits, so a JSON round trip keeps it).
pub fn report_fingerprint(report: &super::Report) -> String {
    let mut s = format!("{}\n{}\n", report.model, report.data);
    for e in &report.effects {
        let r = e.estimate();
        s.push_str(&format!("{}@{}:{}", e.kind, r.target, r.names.join("/")));
        for v in &r.values {
            s.push_str(&format!(" {v:.10e}"));
        }
        if let Some((k, v)) = &r.setting {
            s.push_str(&format!(" {k}={v:.10e}"));
        }
        s.push('\n');
    }
    format!("{:016x}", fnv1a(s.as_bytes(), FNV_OFFSET))
}

/// `kind@target` of an effect (`viscous@boom`, `payload@head`,
/// `terrain_slope@world`, `base_stiffness@base`).
pub fn effect_id(e: &super::Effect) -> String {
    format!("{}@{}", e.kind, e.estimate().target)
}

/// One applied-report line of a model TOML.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AppliedRecord {
    /// 1-based line in the file.
    pub line: usize,
    /// [`report_fingerprint`] of the report.
    pub report: String,
    /// [`model_fingerprint`] of the model right after this apply.
    pub after: String,
    /// [`effect_id`]s applied.
    pub effects: Vec<String>,
}

/// The applied-report lines of a model TOML, in file order.
pub fn applied_records(text: &str) -> Vec<AppliedRecord> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let Some(rest) = line.trim_start().strip_prefix(APPLIED_PREFIX) else {
            continue;
        };
        let mut rec = AppliedRecord {
            line: i + 1,
            report: String::new(),
            after: String::new(),
            effects: Vec::new(),
        };
        for tok in rest.split_whitespace() {
            if let Some(v) = tok.strip_prefix("report=") {
                rec.report = v.to_string();
            } else if let Some(v) = tok.strip_prefix("after=") {
                rec.after = v.to_string();
            } else if let Some(v) = tok.strip_prefix("effects=") {
                rec.effects = v.split(',').map(str::to_string).collect();
            } else if tok.starts_with("data=") {
                break;
            }
        }
        if !rec.report.is_empty() {
            out.push(rec);
        }
    }
    out
}

/// A model text with a report's effects written in.
#[derive(Clone, Debug)]
pub struct ReportEdit {
    /// The new text (equal to the old one when nothing was left to apply).
    pub text: String,
    /// Effects written now ([`effect_id`]s).
    pub applied: Vec<String>,
    /// Selected effects skipped because an earlier run applied them.
    pub already: Vec<String>,
    /// Selected effects of the recording itself (torque gain, delay): not
    /// written into the model; each with what to do instead.
    pub data_side: Vec<(String, String)>,
}

/// Writes the selected effects (indices into `report.effects`) of a report
/// into a model TOML text with [`apply_to_toml`], skipping those an earlier
/// run of the same report applied (per the applied-report lines), appends
/// an applied-report line and checks that the result still parses.
/// `machine` is the model the report was made against (variant applied).
pub fn apply_report_to_text(
    text: &str,
    file: &str,
    machine: &Machine,
    report: &super::Report,
    selected: &[usize],
) -> Result<ReportEdit, ApplyError> {
    let fp = report_fingerprint(report);
    let done: Vec<String> = applied_records(text)
        .into_iter()
        .filter(|r| r.report == fp)
        .flat_map(|r| r.effects)
        .collect();
    let (mut todo, mut already, mut data_side) = (Vec::new(), Vec::new(), Vec::new());
    for &i in selected {
        let Some(e) = report.effects.get(i) else {
            continue;
        };
        let id = effect_id(e);
        if e.estimate().kind.is_some_and(EffectKind::is_sensor) {
            data_side.push((id, e.toml.trim_start_matches("# ").to_string()));
        } else if done.contains(&id) {
            already.push(id);
        } else {
            todo.push((id, e.estimate().clone()));
        }
    }
    if todo.is_empty() {
        return Ok(ReportEdit {
            text: text.to_string(),
            applied: Vec::new(),
            already,
            data_side,
        });
    }
    let estimates: Vec<Estimated> = todo.iter().map(|t| t.1.clone()).collect();
    let mut new = apply_to_toml(text, machine, &estimates)?;
    let after = model_fingerprint(&new);
    if !new.ends_with('\n') {
        new.push('\n');
    }
    let applied: Vec<String> = todo.into_iter().map(|t| t.0).collect();
    new.push_str(&format!(
        "{APPLIED_PREFIX} report={fp} after={after} effects={} data={}\n",
        applied.join(","),
        report.data.replace(['\n', '\r'], " ")
    ));
    // the edited file must still be a valid model before anything is replaced
    sylva_codegen::parse_machine(&new, file).map_err(|e| {
        ApplyError(format!(
            "the edited model would not parse, nothing written:\n{e}"
        ))
    })?;
    Ok(ReportEdit {
        text: new,
        applied,
        already,
        data_side,
    })
}

/// `FILE.bak`, or `FILE.bak.N` when earlier backups exist.
pub fn backup_path(path: &std::path::Path) -> std::path::PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(".bak");
    let first = std::path::PathBuf::from(&p);
    if !first.exists() {
        return first;
    }
    (1..)
        .map(|n| {
            let mut q = p.clone();
            q.push(format!(".{n}"));
            std::path::PathBuf::from(q)
        })
        .find(|q| !q.exists())
        .unwrap_or(first)
}

/// Copies `path` to its [`backup_path`], then replaces it atomically by
/// `text`. Returns the backup's path; on error the file is untouched.
pub fn write_with_backup(
    path: &std::path::Path,
    text: &str,
) -> Result<std::path::PathBuf, ApplyError> {
    let backup = backup_path(path);
    std::fs::copy(path, &backup)
        .map_err(|e| ApplyError(format!("cannot back up {}: {e}", path.display())))?;
    crate::estimate::apply::write_atomic(path, text).map_err(|e| ApplyError(e.to_string()))?;
    Ok(backup)
}

/// The two joints of a coupling's target `a+b`.
pub(crate) fn coupled(target: &str) -> Option<(&str, &str)> {
    target
        .split_once('+')
        .filter(|(a, b)| !a.is_empty() && !b.is_empty())
}

/// Adds stiffness `k` and damping `d` to the coupling of joints `a` and
/// `b` (in either order), or a new one.
fn add_coupling(m: &mut Machine, a: &str, b: &str, k: f64, d: f64) {
    let same =
        |cp: &sylva_codegen::SpringCoupling| (cp.a == a && cp.b == b) || (cp.a == b && cp.b == a);
    match m.couplings.iter_mut().find(|cp| same(cp)) {
        Some(cp) => {
            cp.stiffness += k;
            cp.damping += d;
        }
        None => m.couplings.push(sylva_codegen::SpringCoupling {
            a: a.into(),
            b: b.into(),
            stiffness: k,
            damping: d,
        }),
    }
}

/// The `[[coupling]]` table of joints `a` and `b` (either order) with `k`
/// and `d` added, or a new one after the others.
fn coupling_table(doc: &mut toml_edit::DocumentMut, a: &str, b: &str, k: f64, d: f64) {
    let joins = |t: &Table| {
        let names: Vec<&str> = t
            .get("joints")
            .and_then(|j| j.as_array())
            .map(|arr| arr.iter().filter_map(|x| x.as_str()).collect())
            .unwrap_or_default();
        names == [a, b] || names == [b, a]
    };
    if let Some(arr) = doc
        .get_mut("coupling")
        .and_then(|i| i.as_array_of_tables_mut())
        && let Some(t) = arr.iter_mut().find(|t| joins(t))
    {
        add_to(t, "stiffness", k);
        if d != 0.0 {
            add_to(t, "damping", d);
        }
        return;
    }
    let mut t = Table::new();
    let mut joints = toml_edit::Array::new();
    joints.push(a);
    joints.push(b);
    t["joints"] = value(joints);
    t["stiffness"] = value(fmt(k));
    if d != 0.0 {
        t["damping"] = value(fmt(d));
    }
    push_table(doc, "coupling", t);
}

/// Table `t` appended to the array of tables `key` (made when there is
/// none), marked as added by the diagnosis.
fn push_table(doc: &mut toml_edit::DocumentMut, key: &str, mut t: Table) {
    t.decor_mut()
        .set_prefix("\n# added by `sylva diagnose --apply`\n");
    match doc.get_mut(key).and_then(|i| i.as_array_of_tables_mut()) {
        Some(arr) => arr.push(t),
        None => {
            let mut arr = toml_edit::ArrayOfTables::new();
            arr.push(t);
            doc[key] = Item::ArrayOfTables(arr);
        }
    }
}
