//! The hydraulic equations of the paper's section 5 (Eq. 24–35), one state
//! at a time, and the verdict of a valve along a path.
//!
//! Sign conventions: a cylinder force `f > 0` pushes (extends the
//! cylinder), `ẋ > 0` extends it; a swing torque and rate are those of the
//! joint. The load pressure `Δp` carries the sign of the force; the valve
//! sees `Δp_v = (1 − λ)(p_op − |Δp|)` (Eq. 30–32 with the line-loss factor λ),
//! i.e. the paper's conservative assumption that the load always opposes
//! the supply.

use serde::Serialize;

/// The constant-pressure supply.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Supply {
    /// Operating pressure p_op of the pumps, Pa.
    pub pressure: f64,
    /// Fraction λ of the valve pressure drop lost in the lines (0.1 = 10 %).
    pub line_loss: f64,
}

impl Supply {
    /// Pressure drop left for the valve, Eq. 30–32 reduced by the line loss:
    /// `Δp_v = (1 − λ)(p_op − |Δp|)`, Pa (negative when the load pressure
    /// exceeds the supply).
    pub fn valve_drop(&self, load_pressure: f64) -> f64 {
        (1.0 - self.line_loss) * (self.pressure - load_pressure.abs())
    }
}

/// Flow through a valve with coefficient `c` at drop `Δp_v`, Eq. 33:
/// `Q_v = c √Δp_v` (m³/s; 0 for `Δp_v ≤ 0`).
pub fn valve_flow(c: f64, valve_drop: f64) -> f64 {
    c * valve_drop.max(0.0).sqrt()
}

/// One actuator at one instant.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OperatingPoint {
    /// Flow through the valve Q, m³/s (Eq. 24–26), signed.
    pub flow: f64,
    /// Load pressure Δp across the actuator, Pa (Eq. 27–29), signed.
    pub load_pressure: f64,
    /// Pressure drop available at the valve Δp_v, Pa (Eq. 30–32).
    pub valve_drop: f64,
    /// Mechanical power |τ q̇| = |f ẋ|, W (Eq. 34).
    pub power: f64,
}

/// A cylinder of average piston area `area` (m²) driving a joint with
/// torque `tau` (N m) at rate `qd` (rad/s) through the moment arm
/// `arm = dx/dq` (m/rad): force f = τ / arm, ẋ = arm · q̇,
/// Q = A ẋ (Eq. 24–25), Δp = f / A (Eq. 27–28).
pub fn cylinder_point(tau: f64, qd: f64, arm: f64, area: f64, supply: &Supply) -> OperatingPoint {
    let force = tau / arm;
    let xd = arm * qd;
    let load_pressure = force / area;
    OperatingPoint {
        flow: area * xd,
        load_pressure,
        valve_drop: supply.valve_drop(load_pressure),
        power: (force * xd).abs(),
    }
}

/// A motor of displacement `d` (m³/rad) driving a joint through a gear of
/// ratio `n` (motor turns per joint turn) with joint torque `tau` at joint
/// rate `qd`: Q = D n q̇ (Eq. 26), Δp = τ / (n D) (Eq. 29).
pub fn motor_point(tau: f64, qd: f64, d: f64, n: f64, supply: &Supply) -> OperatingPoint {
    let load_pressure = tau / (n * d);
    OperatingPoint {
        flow: d * n * qd,
        load_pressure,
        valve_drop: supply.valve_drop(load_pressure),
        power: (tau * qd).abs(),
    }
}

/// Why no valve can drive the actuator: the load pressure reaches the supply.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Infeasible {
    /// First time at which Δp_v ≤ 0, s.
    pub time: f64,
    /// |Δp| there, Pa.
    pub load_pressure: f64,
    /// The most negative Δp_v along the path, Pa.
    pub worst_valve_drop: f64,
    /// Time of the most negative Δp_v, s.
    pub worst_time: f64,
}

/// Whether a valve of coefficient `c` supplies the demand along a path.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Verdict {
    /// The path lies on or under the valve curve Q_v = c √Δp_v everywhere.
    pub pass: bool,
    /// The valve coefficient checked, m³/(s √Pa).
    pub c: f64,
    /// Smallest c that passes: max over the path of |Q| / √Δp_v; `None` when
    /// infeasible.
    pub c_min: Option<f64>,
    /// min over the path of c √Δp_v − |Q|, m³/s (negative: short of flow).
    pub margin: f64,
    /// Time of that minimum, s.
    pub margin_time: f64,
    /// c / c_min (≥ 1 passes); `None` when infeasible or when no flow is asked.
    pub ratio: Option<f64>,
    /// Time at which |Q| / √Δp_v is largest (where c_min is decided), s.
    pub critical_time: f64,
    /// Set when Δp_v ≤ 0 somewhere: no valve helps, the supply pressure
    /// (or the actuator area / displacement) is too small.
    pub infeasible: Option<Infeasible>,
}

/// The verdict of a valve of coefficient `c` for the path `(time, point)`.
///
/// # Panics
/// If `path` is empty.
pub fn verdict(c: f64, path: &[(f64, OperatingPoint)]) -> Verdict {
    assert!(!path.is_empty(), "a verdict needs at least one state");
    let mut margin = f64::INFINITY;
    let mut margin_time = path[0].0;
    let mut need = 0.0_f64;
    let mut critical_time = path[0].0;
    let mut infeasible: Option<Infeasible> = None;
    for &(t, p) in path {
        let m = valve_flow(c, p.valve_drop) - p.flow.abs();
        if m < margin {
            margin = m;
            margin_time = t;
        }
        if p.valve_drop <= 0.0 {
            match &mut infeasible {
                None => {
                    infeasible = Some(Infeasible {
                        time: t,
                        load_pressure: p.load_pressure.abs(),
                        worst_valve_drop: p.valve_drop,
                        worst_time: t,
                    })
                }
                Some(inf) if p.valve_drop < inf.worst_valve_drop => {
                    inf.worst_valve_drop = p.valve_drop;
                    inf.worst_time = t;
                }
                Some(_) => {}
            }
        } else {
            let r = p.flow.abs() / p.valve_drop.sqrt();
            if r > need {
                need = r;
                critical_time = t;
            }
        }
    }
    let c_min = if infeasible.is_some() {
        None
    } else {
        Some(need)
    };
    Verdict {
        pass: infeasible.is_none() && c >= need,
        c,
        c_min,
        margin,
        margin_time,
        ratio: c_min.filter(|&m| m > 0.0).map(|m| c / m),
        critical_time,
        infeasible,
    }
}
