//! URDF export of a resolved [`Machine`], and the TOML sources of the
//! built-in models (embedded, so the binary works anywhere).
//!
//! Mapping (see also `docs/cli.md`):
//!
//! - The root link is `world`. Joint `X` of the machine becomes URDF joint
//!   `X` (`revolute` or `prismatic`, `<axis>` = the joint axis) and its body
//!   becomes link `X_link`. A locked coordinate becomes a `fixed` joint whose
//!   `<origin>` includes the locked motion.
//! - `<origin xyz rpy>` is the joint's fixed transform parent ← joint frame,
//!   with R = Rz(yaw)·Ry(pitch)·Rx(roll) (the URDF convention).
//! - `<inertial>`: origin = centre of mass, rpy = 0, and `ixx … izz` are the
//!   entries of the inertia tensor about the COM in link axes, exactly as URDF
//!   defines them: `ixy` = I₀₁ = −∫xy dm. The TOML format writes products of
//!   inertia as ∫xy dm, so URDF `ixy` = −(TOML `ixy`).
//! - Massless (virtual) links of the base coordinates get mass 0 and a zero
//!   inertia; Pinocchio and KDL accept such intermediate links.
//! - What URDF cannot hold (gravity, springs, preload, friction details,
//!   armature, offsets) is listed in an XML comment at the top.

use sylva_codegen::{Dynamics, Joint, JointKind, Machine, Mat3, ModelError, Role, Transform, Vec3};

/// The TOML text of a file the built-in models are generated from.
#[derive(Clone, Copy, Debug)]
pub struct BuiltinSource {
    /// Path relative to the crate root, as the build script labels it.
    pub file: &'static str,
    /// The file's contents at compile time.
    pub text: &'static str,
}

/// Every `model/*.toml` file of the crate. Keep in step with `model/`: a test
/// checks that every model of [`crate::models::ALL`] is found here.
pub const BUILTIN_SOURCES: &[BuiltinSource] = &[BuiltinSource {
    file: "model/feric.toml",
    text: include_str!("../model/feric.toml"),
}];

/// The resolved machine of a built-in model (a full model or a variant) and
/// the file it comes from; `Ok(None)` when no built-in has that name.
pub fn builtin_machine(name: &str) -> Result<Option<(Machine, &'static str)>, ModelError> {
    for src in BUILTIN_SOURCES {
        let m = sylva_codegen::parse_machine(src.text, src.file)?;
        if m.name == name {
            return Ok(Some((m, src.file)));
        }
        if let Some(v) = m.variant(name) {
            return Ok(Some((v, src.file)));
        }
    }
    Ok(None)
}

/// Limit written for coordinates without limits in the TOML (rad or m).
pub const DEFAULT_LIMIT: f64 = 1000.0;
/// Placeholder `effort` attribute (N·m or N): the TOML has no actuator limits.
pub const DEFAULT_EFFORT: f64 = 1e9;
/// Placeholder `velocity` attribute (rad/s or m/s).
pub const DEFAULT_VELOCITY: f64 = 1000.0;

/// The URDF link name of joint `name`'s body.
pub fn link_name(joint: &str) -> String {
    format!("{joint}_link")
}

/// URDF text of a machine. `source` names where it came from (used in the
/// header comment only).
pub fn to_urdf(machine: &Machine, source: &str) -> String {
    let mut x = String::from("<?xml version=\"1.0\"?>\n");
    x += &header_comment(machine, source);
    x += &format!("<robot name=\"{}\">\n", attr(&machine.name));
    x += "  <link name=\"world\"/>\n";
    for j in &machine.joints {
        x += &joint_xml(machine, j);
        x += &link_xml(j);
    }
    x += "</robot>\n";
    x
}

fn joint_xml(machine: &Machine, j: &Joint) -> String {
    let parent = match j.parent {
        Some(p) => link_name(&machine.joints[p].name),
        None => "world".to_string(),
    };
    let (ty, origin) = match j.locked {
        Some(v) => ("fixed", with_motion(&j.origin, j, v)),
        None => (kind_str(j.kind), j.origin),
    };
    let what = match j.locked {
        Some(v) => format!("locked at {} {}", num(v), unit(j.kind)),
        None => role_str(&j.role).to_string(),
    };
    let mut s = format!(
        "  <!-- {}: {} {} -->\n",
        comment(&j.name),
        kind_str(j.kind),
        comment(&what)
    );
    s += &format!(
        "  <joint name=\"{}\" type=\"{ty}\">\n    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n",
        attr(&j.name),
        attr(&parent),
        attr(&link_name(&j.name))
    );
    let rpy = rpy_from_matrix(&origin.rotation.map(|r| r.map(snap)));
    s += &format!(
        "    <origin xyz=\"{}\" rpy=\"{}\"/>\n",
        vec3(&origin.translation.map(snap)),
        vec3(&rpy.map(snap))
    );
    if j.locked.is_none() {
        s += &format!("    <axis xyz=\"{}\"/>\n", vec3(&j.axis.map(snap)));
        let (lo, hi) = j.limits.unwrap_or((-DEFAULT_LIMIT, DEFAULT_LIMIT));
        s += &format!(
            "    <limit lower=\"{}\" upper=\"{}\" effort=\"{}\" velocity=\"{}\"/>\n",
            num(lo),
            num(hi),
            num(DEFAULT_EFFORT),
            num(DEFAULT_VELOCITY)
        );
        let fx = &j.effects;
        if fx.viscous != 0.0 || fx.coulomb != 0.0 {
            s += &format!(
                "    <dynamics damping=\"{}\" friction=\"{}\"/>\n",
                num(fx.viscous),
                num(fx.coulomb)
            );
        }
    }
    s + "  </joint>\n"
}

fn link_xml(j: &Joint) -> String {
    let b = &j.body;
    let i = &b.inertia;
    let mut s = format!("  <link name=\"{}\">\n", attr(&link_name(&j.name)));
    if b.mass == 0.0 {
        s += "    <!-- massless virtual link -->\n";
    }
    s += &format!(
        "    <inertial>\n      <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n      <mass value=\"{}\"/>\n",
        vec3(&b.com),
        num(b.mass)
    );
    s += &format!(
        "      <inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/>\n",
        num(i[0][0]),
        num(i[0][1]),
        num(i[0][2]),
        num(i[1][1]),
        num(i[1][2]),
        num(i[2][2])
    );
    s + "    </inertial>\n  </link>\n"
}

fn header_comment(m: &Machine, source: &str) -> String {
    let mut c = Vec::<String>::new();
    c.push(format!(
        "Generated by sylva {} from {source} (model `{}`). Do not edit: change the TOML and run `sylva export urdf` again.",
        env!("CARGO_PKG_VERSION"),
        m.name
    ));
    if !m.description.is_empty() {
        c.push(m.description.replace('\n', " "));
    }
    c.push(String::new());
    let free: Vec<&str> = m
        .joints
        .iter()
        .filter(|j| j.locked.is_none())
        .map(|j| j.name.as_str())
        .collect();
    c.push(format!(
        "Coordinates ({} free, in sylva vector order): {}",
        free.len(),
        free.join(", ")
    ));
    let locked: Vec<String> = m
        .joints
        .iter()
        .filter_map(|j| {
            j.locked
                .map(|v| format!("{} = {} {}", j.name, num(v), unit(j.kind)))
        })
        .collect();
    if !locked.is_empty() {
        c.push(format!(
            "Locked (fixed joints, the lock is included in their origin): {}",
            locked.join(", ")
        ));
    }
    c.push(
        "Frames: link X_link is the frame of joint X after its motion; the root is `world`.".into(),
    );
    c.push(
        "Inertia: about the centre of mass in link axes; ixy, ixz, iyz are tensor entries \
         (ixy = -integral of x y dm), the negatives of the TOML products of inertia."
            .into(),
    );
    c.push(format!(
        "Limits: from the TOML; joints without limits get +/-{} (rad or m). effort = {} and \
         velocity = {} are placeholders: the TOML has no actuator limits.",
        num(DEFAULT_LIMIT),
        num(DEFAULT_EFFORT),
        num(DEFAULT_VELOCITY)
    ));
    c.push(String::new());
    c.push("Not representable in URDF (add these in your simulator):".into());
    c.push(format!(
        "  gravity (world frame, terrain slope included): [{}] m/s^2; URDF has no gravity.",
        m.gravity.map(|g| num(snap(g))).join(", ")
    ));
    let d = Dynamics::new(m.clone());
    let mut springs = Vec::new();
    let mut friction = Vec::new();
    let mut armature = Vec::new();
    let mut offsets = Vec::new();
    let mut joint_springs = Vec::new();
    for (k, &i) in d.free().iter().enumerate() {
        let j = &m.joints[i];
        let (f, v) = units(j.kind);
        if let Role::SpringDamper {
            stiffness,
            damping,
            rest,
            stiffness_cubic,
            ..
        } = j.role
        {
            let (kk, bb, k3) = match j.kind {
                JointKind::Revolute => ("N m/rad", "N m s/rad", "N m/rad^3"),
                JointKind::Prismatic => ("N/m", "N s/m", "N/m^3"),
            };
            let mut s = format!(
                "    {}: k = {} {kk}, b = {} {bb}, rest = {} {}, preload = {} {f}",
                j.name,
                num(stiffness),
                num(damping),
                num(rest),
                unit(j.kind),
                num(d.preload()[k])
            );
            if stiffness_cubic != 0.0 {
                s += &format!(
                    ", cubic k3 = {} {k3} (F += k3 (q - rest)^3)",
                    num(stiffness_cubic)
                );
            }
            springs.push(s);
        }
        let fx = &j.effects;
        if fx.viscous != 0.0
            || fx.viscous_asymmetry != 0.0
            || fx.quadratic_damping != 0.0
            || fx.coulomb != 0.0
            || fx.coulomb_slope != 0.0
            || fx.has_load_friction()
            || fx.stribeck.is_some()
        {
            let mut s = format!("    {}: viscous = {} {f} s/{v}", j.name, num(fx.viscous));
            if fx.viscous_asymmetry != 0.0 {
                s += &format!(
                    ", plus {} {f} s/{v} |qd| (qd tanh(qd/{}): the two directions differ)",
                    num(fx.viscous_asymmetry),
                    num(fx.coulomb_smoothing)
                );
            }
            if fx.quadratic_damping != 0.0 {
                s += &format!(
                    ", quadratic = {} {f} s^2/{v}^2 (qd^2 tanh(qd/{}))",
                    num(fx.quadratic_damping),
                    num(fx.coulomb_smoothing)
                );
            }
            if fx.coulomb != 0.0 || fx.stribeck.is_some() {
                s += &format!(
                    ", coulomb = {} {f} (smooth sign tanh(qd/{}))",
                    num(fx.coulomb),
                    num(fx.coulomb_smoothing)
                );
            }
            if fx.coulomb_asymmetry != 0.0 {
                s += &format!(
                    ", plus {} {f} tanh(qd/{})^2 (the Coulomb levels of the two directions differ)",
                    num(fx.coulomb_asymmetry),
                    num(fx.coulomb_smoothing)
                );
            }
            if fx.coulomb_slope != 0.0 {
                s += &format!(
                    ", coulomb level + {} {f}/{v} times q (changes along the stroke{})",
                    num(fx.coulomb_slope),
                    if j.coulomb_level_can_vanish() {
                        "; held at 0 where negative"
                    } else {
                        ""
                    }
                );
            }
            if fx.has_load_friction() {
                s += &format!(
                    ", coulomb level + {} times |tau| (grows with the drive force; \
                     tau = (u + a |u|) / (1 - a^2), a = {} tanh(qd/{}))",
                    num(fx.coulomb_load),
                    num(fx.coulomb_load),
                    num(fx.coulomb_smoothing)
                );
                if let Some(b) = fx.coulomb_load_back {
                    s += &format!(
                        ", {} times |tau| while back-driven (tau*qd < 0; blended over \
                         +-{} W)",
                        num(b),
                        num(sylva_codegen::LOAD_POWER_SMOOTHING)
                    );
                }
            }
            if let Some(st) = fx.stribeck {
                s += &format!(
                    ", stribeck static = {} {f}, velocity = {} {v}/s",
                    num(st.static_friction),
                    num(st.velocity)
                );
            }
            friction.push(s);
        }
        if fx.armature != 0.0 {
            let u = match j.kind {
                JointKind::Revolute => "kg m^2",
                JointKind::Prismatic => "kg",
            };
            armature.push(format!("    {}: {} {u}", j.name, num(fx.armature)));
        }
        if fx.offset != 0.0 {
            offsets.push(format!("    {}: {} {f}", j.name, num(fx.offset)));
        }
        if fx.spring_stiffness != 0.0 {
            let kk = match j.kind {
                JointKind::Revolute => "N m/rad",
                JointKind::Prismatic => "N/m",
            };
            joint_springs.push(format!(
                "    {}: k = {} {kk}, rest = {} {}",
                j.name,
                num(fx.spring_stiffness),
                num(fx.spring_rest),
                v
            ));
        }
    }
    let ripples: Vec<String> = m
        .joints
        .iter()
        .filter_map(|j| {
            let r = j.effects.ripple?;
            Some(format!(
                "    {}: A = {}, period = {}, phase = {} rad",
                j.name,
                num(r.amplitude),
                num(r.period),
                num(r.phase)
            ))
        })
        .collect();
    let mut section = |title: &str, items: Vec<String>| {
        if items.is_empty() {
            c.push(format!("  {title}: none"));
        } else {
            c.push(format!("  {title}:"));
            c.extend(items);
        }
    };
    section(
        "spring-dampers F = k (q - rest) + b qd + preload (preload makes the home pose an equilibrium)",
        springs,
    );
    section(
        "joint friction (viscous and Coulomb levels are also in <dynamics damping friction>)",
        friction,
    );
    if !m.couplings.is_empty() {
        let items = m
            .couplings
            .iter()
            .map(|cp| {
                format!(
                    "    {}-{}: k = {}, b = {}",
                    cp.a,
                    cp.b,
                    num(cp.stiffness),
                    num(cp.damping)
                )
            })
            .collect();
        section(
            "spring couplings F_a += k (q_b - rest_b) + b qd_b and F_b += k (q_a - rest_a) + b qd_a (tyres not symmetric about the base centre of mass; SI units of the coordinates)",
            items,
        );
    }
    section("armature (reflected rotor inertia added to M_ii)", armature);
    section("constant joint force offsets", offsets);
    if !joint_springs.is_empty() {
        section("joint springs F = k (q - rest)", joint_springs);
    }
    if !ripples.is_empty() {
        section(
            "force ripples F = A sin(2 pi q / period + phase) (cogging; SI units of the coordinates)",
            ripples,
        );
    }
    let mut s = String::from("<!--\n");
    for line in c {
        if line.is_empty() {
            s += "\n";
        } else {
            s += &format!("  {}\n", comment(&line));
        }
    }
    s + "-->\n"
}

fn with_motion(origin: &Transform, j: &Joint, v: f64) -> Transform {
    match j.kind {
        JointKind::Revolute => Transform {
            rotation: mul(&origin.rotation, &axis_rotation(j.axis, v)),
            translation: origin.translation,
        },
        JointKind::Prismatic => {
            let r = &origin.rotation;
            let mut t = origin.translation;
            for (a, row) in t.iter_mut().zip(r) {
                *a += v * (row[0] * j.axis[0] + row[1] * j.axis[1] + row[2] * j.axis[2]);
            }
            Transform {
                rotation: origin.rotation,
                translation: t,
            }
        }
    }
}

/// Rotation by `angle` about the unit `axis` (Rodrigues).
fn axis_rotation(axis: Vec3, angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    let [x, y, z] = axis;
    let k = [[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]];
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (jj, e) in row.iter_mut().enumerate() {
            let id = if i == jj { 1.0 } else { 0.0 };
            *e = c * id + (1.0 - c) * axis[i] * axis[jj] + s * k[i][jj];
        }
    }
    r
}

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, e) in row.iter_mut().enumerate() {
            *e = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

fn transpose(a: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, e) in row.iter_mut().enumerate() {
            *e = a[j][i];
        }
    }
    r
}

fn rot_y(p: f64) -> Mat3 {
    let (s, c) = p.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

fn rot_z(y: f64) -> Mat3 {
    let (s, c) = y.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// URDF roll, pitch, yaw of a rotation matrix: R = Rz(yaw)·Ry(pitch)·Rx(roll).
///
/// Pitch is in [−π/2, π/2]. Robust near gimbal lock (pitch = ±π/2): yaw is
/// taken from the matrix while it is well defined (0 at the lock) and roll is
/// read from the remainder Ry(pitch)ᵀ·Rz(yaw)ᵀ·R, so the three angles always
/// rebuild R to rounding error.
pub fn rpy_from_matrix(r: &Mat3) -> Vec3 {
    let cp = r[0][0].hypot(r[1][0]);
    let pitch = (-r[2][0]).atan2(cp);
    let yaw = if cp > 1e-12 {
        r[1][0].atan2(r[0][0])
    } else {
        0.0
    };
    let rest = mul(&transpose(&rot_y(pitch)), &mul(&transpose(&rot_z(yaw)), r));
    let roll = rest[2][1].atan2(rest[1][1]);
    [roll, pitch, yaw]
}

/// Values within 1e-14 of 0 or ±1 snap to the exact value (as the Newton–Euler
/// recursion does with frame constants), so cos 90° writes as 0.
fn snap(x: f64) -> f64 {
    for t in [0.0, 1.0, -1.0] {
        if (x - t).abs() < 1e-14 {
            return t;
        }
    }
    x
}

/// A number in the shortest form that reads back to the same `f64`.
fn num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if (1e-4..1e15).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn vec3(v: &Vec3) -> String {
    format!("{} {} {}", num(v[0]), num(v[1]), num(v[2]))
}

fn kind_str(k: JointKind) -> &'static str {
    match k {
        JointKind::Revolute => "revolute",
        JointKind::Prismatic => "prismatic",
    }
}

fn role_str(r: &Role) -> &'static str {
    match r {
        Role::Actuated => "actuated",
        Role::Passive => "passive",
        Role::SpringDamper { .. } => "spring-damper",
    }
}

fn unit(k: JointKind) -> &'static str {
    match k {
        JointKind::Revolute => "rad",
        JointKind::Prismatic => "m",
    }
}

/// (force unit, position unit) of a coordinate.
fn units(k: JointKind) -> (&'static str, &'static str) {
    match k {
        JointKind::Revolute => ("N m", "rad"),
        JointKind::Prismatic => ("N", "m"),
    }
}

/// Escapes text for an XML attribute value in double quotes.
fn attr(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => o += "&amp;",
            '<' => o += "&lt;",
            '>' => o += "&gt;",
            '"' => o += "&quot;",
            '\'' => o += "&apos;",
            c if (c as u32) < 0x20 && c != '\t' => o += &format!("&#{};", c as u32),
            c => o.push(c),
        }
    }
    o
}

/// Makes text safe inside an XML comment: no `--`, no trailing `-`, no
/// control characters.
fn comment(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for ch in s.chars() {
        let ch = if ch.is_control() { ' ' } else { ch };
        if ch == '-' && o.ends_with('-') {
            o.push(' ');
        }
        o.push(ch);
    }
    if o.ends_with('-') {
        o.push(' ');
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rot_x(r: f64) -> Mat3 {
        let (s, c) = r.sin_cos();
        [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
    }

    fn rebuild(rpy: Vec3) -> Mat3 {
        mul(&rot_z(rpy[2]), &mul(&rot_y(rpy[1]), &rot_x(rpy[0])))
    }

    fn max_diff(a: &Mat3, b: &Mat3) -> f64 {
        let mut d: f64 = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                d = d.max((a[i][j] - b[i][j]).abs());
            }
        }
        d
    }

    #[test]
    fn rpy_rebuilds_the_matrix_including_gimbal_lock() {
        let h = std::f64::consts::FRAC_PI_2;
        let mut cases = vec![
            [0.0, 0.0, 0.0],
            [0.3, -0.2, 1.1],
            [3.0, 1.2, -2.9],
            [0.4, h, 0.7],
            [0.4, -h, -0.7],
            [1.0, h - 1e-9, 0.5],
            [1.0, -h + 1e-13, -2.5],
        ];
        // a fixed pseudo-random sweep
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _ in 0..200 {
            cases.push([3.1 * rnd(), 1.57 * rnd(), 3.1 * rnd()]);
        }
        for rpy in cases {
            let r = rebuild(rpy);
            let back = rebuild(rpy_from_matrix(&r));
            assert!(
                max_diff(&r, &back) < 1e-12,
                "{rpy:?}: {}",
                max_diff(&r, &back)
            );
        }
    }

    #[test]
    fn mdh_frame_of_the_boom_has_the_expected_rpy() {
        // Rx(90°)·Rz(55°): x2 = (cos55, 0, sin55), z2 = −y. Hand: this is
        // Rz(0)·Ry(−55°)·Rx(90°), i.e. rpy = (90°, −55°, 0).
        let r = mul(&rot_x(90f64.to_radians()), &rot_z(55f64.to_radians()));
        let rpy = rpy_from_matrix(&r);
        let want = [90f64.to_radians(), -55f64.to_radians(), 0.0];
        for k in 0..3 {
            assert!((rpy[k] - want[k]).abs() < 1e-12, "{rpy:?}");
        }
    }

    #[test]
    fn comments_and_attributes_are_escaped() {
        assert_eq!(comment("a--b-"), "a- -b- ");
        assert_eq!(comment("a---"), "a- - - ");
        assert_eq!(attr("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c&apos;");
    }

    #[test]
    fn numbers_read_back_exactly() {
        for x in [0.1, -55.0, 1e-300, 6.02e23, 1.0 / 3.0, 1e-4, 9.80665] {
            assert_eq!(num(x).parse::<f64>().unwrap(), x);
        }
        assert_eq!(num(-0.0), "0");
    }

    #[test]
    fn every_builtin_model_has_an_embedded_source() {
        for m in crate::models::ALL {
            let found = builtin_machine(m.name()).expect("embedded TOML parses");
            let (machine, _) =
                found.unwrap_or_else(|| panic!("{} not in BUILTIN_SOURCES", m.name()));
            assert_eq!(machine.dof(), m.dof());
        }
        assert!(builtin_machine("nope").unwrap().is_none());
    }
}
