//! Output of a valve-sizing run: `timeseries.csv`, a Fig. 7-style SVG per
//! actuator, power and joint plots per case, `summary.json` and the printed
//! report. Everything is rendered in memory first, then written file by
//! file atomically.

use super::hydraulics::{Infeasible, Verdict};
use super::run::CaseResult;
use super::task::{Drive, Setup};
use crate::plot::{Corner, Draw, Series, Styled, StyledChart, render_styled};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const LPM: f64 = 60_000.0;
const MPA: f64 = 1e-6;

/// Supply data in the summary.
#[derive(Clone, Debug, Serialize)]
pub struct SupplySummary {
    /// p_op, Pa.
    pub pressure_pa: f64,
    /// Line-loss fraction λ.
    pub line_loss: f64,
    /// (1 − λ) p_op, the largest valve drop, Pa.
    pub max_valve_drop_pa: f64,
}

/// An actuator's data in the summary.
#[derive(Clone, Debug, Serialize)]
pub struct ActuatorInfo {
    /// Name.
    pub name: String,
    /// Driven joint.
    pub joint: String,
    /// `"motor"` or `"cylinder"`.
    pub kind: &'static str,
    /// Average piston area (cylinder), m².
    pub area_m2: Option<f64>,
    /// Piston-side area (cylinder), m².
    pub piston_area_m2: Option<f64>,
    /// Rod-side area (cylinder), m².
    pub annulus_area_m2: Option<f64>,
    /// Motor displacement D, m³/rad.
    pub displacement_m3_per_rad: Option<f64>,
    /// Gear ratio n.
    pub gear_ratio: Option<f64>,
    /// Valve coefficient c, m³/(s √Pa).
    pub valve_c: f64,
    /// Valve rated flow, L/min (when given that way).
    pub valve_rated_flow_lpm: Option<f64>,
    /// Valve rated drop, bar.
    pub valve_rated_drop_bar: Option<f64>,
}

/// One actuator along one case.
#[derive(Clone, Debug, Serialize)]
pub struct ActuatorCase {
    /// Actuator name.
    pub name: String,
    /// max |Q|, m³/s.
    pub peak_flow_m3s: f64,
    /// max |Q|, L/min.
    pub peak_flow_lpm: f64,
    /// max |Δp|, Pa.
    pub peak_load_pressure_pa: f64,
    /// min Δp_v, Pa.
    pub min_valve_drop_pa: f64,
    /// max |f| (N) or motor |τ/n| (N m).
    pub peak_force: f64,
    /// max power, W.
    pub peak_power_w: f64,
    /// Cylinder length range (m) or joint angle range (rad).
    pub position_range: [f64; 2],
    /// The valve's verdict.
    pub verdict: Verdict,
}

/// One case in the summary.
#[derive(Clone, Debug, Serialize)]
pub struct CaseSummary {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Duration, s.
    pub duration_s: f64,
    /// Step, s.
    pub step_s: f64,
    /// Number of samples.
    pub samples: usize,
    /// Payload mass, kg (0: none).
    pub payload_kg: f64,
    /// Link carrying the payload.
    pub payload_link: Option<String>,
    /// Joint values at each way-point (arm coordinate order), rad or m.
    pub waypoint_joints: Vec<[f64; 3]>,
    /// max Σ P_j (Eq. 35 without losses), W.
    pub peak_power_w: f64,
    /// max p_op Σ |Q|, W.
    pub peak_supply_power_w: f64,
    /// ∫ Σ P_j dt, J.
    pub energy_j: f64,
    /// ∫ p_op Σ |Q| dt, J.
    pub supply_energy_j: f64,
    /// Per actuator.
    pub actuators: Vec<ActuatorCase>,
}

/// A valve over all cases.
#[derive(Clone, Debug, Serialize)]
pub struct Overall {
    /// Actuator name.
    pub actuator: String,
    /// Passes every case.
    pub pass: bool,
    /// The valve coefficient, m³/(s √Pa).
    pub c: f64,
    /// Smallest c passing every case (`None`: some case is infeasible).
    pub c_min: Option<f64>,
    /// c_min as rated flow at the valve's rated drop, L/min.
    pub c_min_rated_flow_lpm: Option<f64>,
    /// The case deciding c_min (or the first infeasible one).
    pub worst_case: String,
    /// Smallest flow margin over all cases, m³/s.
    pub margin_m3s: f64,
    /// c / c_min.
    pub ratio: Option<f64>,
    /// Cases in which Δp_v ≤ 0 somewhere.
    pub infeasible_cases: Vec<String>,
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Task file.
    pub task: String,
    /// Its description.
    pub description: String,
    /// Model name.
    pub model: String,
    /// Coordinates locked at 0 for the 3-joint arm.
    pub locked: Vec<String>,
    /// Terrain roll, degrees.
    pub slope_roll_deg: f64,
    /// Terrain pitch, degrees.
    pub slope_pitch_deg: f64,
    /// Gravity used (base frame), m/s².
    pub gravity: [f64; 3],
    /// End-point link.
    pub end_link: String,
    /// End-point in that link's frame, m.
    pub end_point: [f64; 3],
    /// Inverse kinematics: `closed-form` or `newton`.
    pub ik_method: &'static str,
    /// Supply.
    pub supply: SupplySummary,
    /// Actuators.
    pub actuators: Vec<ActuatorInfo>,
    /// Cases.
    pub cases: Vec<CaseSummary>,
    /// Verdict per valve over all cases.
    pub verdicts: Vec<Overall>,
}

fn integrate(t: &[f64], y: &[f64]) -> f64 {
    t.windows(2)
        .zip(y.windows(2))
        .map(|(t, y)| 0.5 * (y[0] + y[1]) * (t[1] - t[0]))
        .sum()
}

fn max_abs(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0, |m, x| m.max(x.abs()))
}

/// Builds the summary.
pub fn summarize(setup: &Setup, results: &[CaseResult]) -> Summary {
    let m = &setup.machine;
    let actuators = setup
        .actuators
        .iter()
        .map(|a| {
            let (kind, area, pa, aa, d, n) = match a.drive {
                Drive::Motor {
                    displacement,
                    gear_ratio,
                } => (
                    "motor",
                    None,
                    None,
                    None,
                    Some(displacement),
                    Some(gear_ratio),
                ),
                Drive::Cylinder(c) => (
                    "cylinder",
                    Some(c.area()),
                    Some(c.piston_area()),
                    Some(c.annulus_area()),
                    None,
                    None,
                ),
            };
            ActuatorInfo {
                name: a.name.clone(),
                joint: m.joints[a.joint].name.clone(),
                kind,
                area_m2: area,
                piston_area_m2: pa,
                annulus_area_m2: aa,
                displacement_m3_per_rad: d,
                gear_ratio: n,
                valve_c: a.valve.c,
                valve_rated_flow_lpm: a.valve.rated.map(|r| r.0 * LPM),
                valve_rated_drop_bar: a.valve.rated.map(|r| r.1 * 1e-5),
            }
        })
        .collect();
    let cases: Vec<CaseSummary> = setup
        .cases
        .iter()
        .zip(results)
        .map(|(c, r)| CaseSummary {
            name: c.name.clone(),
            description: c.description.clone(),
            duration_s: r.t[r.len() - 1] - r.t[0],
            step_s: c.step,
            samples: r.len(),
            payload_kg: c.payload.map_or(0.0, |p| p.mass),
            payload_link: c.payload.map(|p| m.joints[p.link].name.clone()),
            waypoint_joints: c.waypoint_joints.clone(),
            peak_power_w: max_abs(r.power.iter().copied()),
            peak_supply_power_w: max_abs(r.supply_power.iter().copied()),
            energy_j: integrate(&r.t, &r.power),
            supply_energy_j: integrate(&r.t, &r.supply_power),
            actuators: r
                .actuators
                .iter()
                .map(|s| ActuatorCase {
                    name: s.name.clone(),
                    peak_flow_m3s: max_abs(s.points.iter().map(|p| p.flow)),
                    peak_flow_lpm: max_abs(s.points.iter().map(|p| p.flow)) * LPM,
                    peak_load_pressure_pa: max_abs(s.points.iter().map(|p| p.load_pressure)),
                    min_valve_drop_pa: s
                        .points
                        .iter()
                        .map(|p| p.valve_drop)
                        .fold(f64::INFINITY, f64::min),
                    peak_force: max_abs(s.force.iter().copied()),
                    peak_power_w: max_abs(s.points.iter().map(|p| p.power)),
                    position_range: [
                        s.position.iter().copied().fold(f64::INFINITY, f64::min),
                        s.position.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                    ],
                    verdict: s.verdict,
                })
                .collect(),
        })
        .collect();
    let verdicts = setup
        .actuators
        .iter()
        .enumerate()
        .map(|(k, a)| {
            let per: Vec<(&str, &Verdict)> = results
                .iter()
                .map(|r| (r.name.as_str(), &r.actuators[k].verdict))
                .collect();
            let infeasible: Vec<String> = per
                .iter()
                .filter(|(_, v)| v.infeasible.is_some())
                .map(|(n, _)| n.to_string())
                .collect();
            let (worst, c_min) = if let Some(first) = infeasible.first() {
                (first.clone(), None)
            } else {
                let (n, v) = per
                    .iter()
                    .max_by(|a, b| {
                        a.1.c_min
                            .unwrap_or(0.0)
                            .total_cmp(&b.1.c_min.unwrap_or(0.0))
                    })
                    .expect("at least one case");
                (n.to_string(), v.c_min)
            };
            Overall {
                actuator: a.name.clone(),
                pass: per.iter().all(|(_, v)| v.pass),
                c: a.valve.c,
                c_min,
                c_min_rated_flow_lpm: c_min
                    .and_then(|c| a.valve.rated.map(|r| c * r.1.sqrt() * LPM)),
                worst_case: worst,
                margin_m3s: per
                    .iter()
                    .map(|(_, v)| v.margin)
                    .fold(f64::INFINITY, f64::min),
                ratio: c_min.filter(|&c| c > 0.0).map(|c| a.valve.c / c),
                infeasible_cases: infeasible,
            }
        })
        .collect();
    Summary {
        task: setup.file.clone(),
        description: setup.description.clone(),
        model: m.name.clone(),
        locked: setup.locked.clone(),
        slope_roll_deg: setup.slope.0.to_degrees(),
        slope_pitch_deg: setup.slope.1.to_degrees(),
        gravity: m.gravity,
        end_link: m.joints[setup.end_body].name.clone(),
        end_point: setup.end_point,
        ik_method: setup.arm().method().as_str(),
        supply: SupplySummary {
            pressure_pa: setup.supply.pressure,
            line_loss: setup.supply.line_loss,
            max_valve_drop_pa: setup.supply.valve_drop(0.0),
        },
        actuators,
        cases,
        verdicts,
    }
}

/// `timeseries.csv`: one row per case and sample, SI units.
pub fn timeseries_csv(setup: &Setup, results: &[CaseResult]) -> String {
    let names: Vec<&str> = setup.actuators.iter().map(|a| a.name.as_str()).collect();
    let coords: Vec<String> = setup
        .machine
        .free()
        .iter()
        .map(|&i| setup.machine.joints[i].name.clone())
        .collect();
    let mut s = String::from("case,t,x,y,z,vx,vy,vz,ax,ay,az");
    for p in ["q", "qd", "qdd", "tau"] {
        for c in &coords {
            let _ = write!(s, ",{p}.{c}");
        }
    }
    for (a, n) in setup.actuators.iter().zip(&names) {
        let cols: &[&str] = match a.drive {
            Drive::Motor { .. } => &["motor_angle", "motor_speed", "gear_ratio", "motor_torque"],
            Drive::Cylinder(_) => &["length", "velocity", "moment_arm", "force"],
        };
        for c in cols
            .iter()
            .chain(&["flow", "load_pressure", "valve_drop", "valve_flow", "power"])
        {
            let _ = write!(s, ",{n}.{c}");
        }
    }
    s.push_str(",power_total,supply_power,power_losses\n");
    for r in results {
        for k in 0..r.len() {
            let _ = write!(s, "{},{}", r.name, r.t[k]);
            for v in [r.p[k], r.v[k], r.a[k], r.q[k], r.qd[k], r.qdd[k], r.tau[k]] {
                for x in v {
                    let _ = write!(s, ",{x}");
                }
            }
            for (a, ser) in setup.actuators.iter().zip(&r.actuators) {
                let pos = match a.drive {
                    Drive::Motor { gear_ratio, .. } => ser.position[k] * gear_ratio,
                    Drive::Cylinder(_) => ser.position[k],
                };
                let p = ser.points[k];
                let _ = write!(
                    s,
                    ",{pos},{},{},{},{},{},{},{},{}",
                    ser.rate[k],
                    ser.arm[k],
                    ser.force[k],
                    p.flow,
                    p.load_pressure,
                    p.valve_drop,
                    ser.capacity[k],
                    p.power
                );
            }
            let _ = writeln!(
                s,
                ",{},{},{}",
                r.power[k],
                r.supply_power[k],
                r.supply_power[k] - r.power[k]
            );
        }
    }
    s
}

const SIZE: (u32, u32) = (720, 480);

/// Fig. 7 for actuator `k`: the |Q|–Δp_v path of every case under the valve
/// curve Q_v = c √Δp_v (and the curve of the minimum c, dashed).
pub fn fig7(
    setup: &Setup,
    results: &[CaseResult],
    overall: &Overall,
    k: usize,
) -> Result<String, String> {
    let a = &setup.actuators[k];
    let dp_max = results
        .iter()
        .flat_map(|r| r.actuators[k].points.iter().map(|p| p.valve_drop))
        .fold(setup.supply.valve_drop(0.0), f64::max);
    let curve_x: Vec<f64> = (0..=200).map(|i| dp_max * f64::from(i) / 200.0).collect();
    let curve = |c: f64| -> Vec<f64> { curve_x.iter().map(|&x| c * x.sqrt() * LPM).collect() };
    let valve_y = curve(a.valve.c);
    let min_y = overall.c_min.map(curve);
    let xs: Vec<f64> = curve_x.iter().map(|x| x * MPA).collect();
    let paths: Vec<(Vec<f64>, Vec<f64>)> = results
        .iter()
        .map(|r| {
            let s = &r.actuators[k];
            (
                s.points.iter().map(|p| p.valve_drop * MPA).collect(),
                s.points.iter().map(|p| p.flow.abs() * LPM).collect(),
            )
        })
        .collect();
    let valve_label = format!("valve Q_v = c sqrt(dp_v), c = {:.3e}", a.valve.c);
    let min_label = overall.c_min.map(|c| format!("minimum c = {c:.3e}"));
    let mut series = vec![Styled {
        series: Series {
            label: &valve_label,
            x: &xs,
            y: &valve_y,
        },
        draw: Draw::Area,
        color: 0,
        legend: true,
    }];
    if let (Some(y), Some(l)) = (&min_y, &min_label) {
        series.push(Styled {
            series: Series {
                label: l,
                x: &xs,
                y,
            },
            draw: Draw::Dashed,
            color: 4,
            legend: true,
        });
    }
    for (i, (r, (x, y))) in results.iter().zip(&paths).enumerate() {
        series.push(Styled {
            series: Series {
                label: &r.name,
                x,
                y,
            },
            draw: Draw::Line,
            color: i + 1,
            legend: true,
        });
    }
    let verdict = if overall.pass { "PASS" } else { "FAIL" };
    let title = format!(
        "Fig. 7: {} valve, {verdict} ({})",
        a.name, setup.machine.name
    );
    let y_top = paths
        .iter()
        .flat_map(|(_, y)| y.iter().copied())
        .chain(valve_y.iter().copied())
        .fold(0.0, f64::max)
        * 1.05;
    let x_lo = paths
        .iter()
        .flat_map(|(x, _)| x.iter().copied())
        .fold(0.0, f64::min);
    render_styled(&StyledChart {
        title: &title,
        x_label: "valve pressure drop dp_v (MPa)",
        y_label: "flow |Q| (L/min)",
        series,
        x_range: Some((x_lo - 0.02 * dp_max * MPA, dp_max * MPA * 1.02)),
        y_range: Some((0.0, y_top.max(1e-9))),
        equal_aspect: false,
        legend_at: Corner::UpperLeft,
        size: SIZE,
    })
}

/// Power against time for one case: per actuator, the sum and the supply.
pub fn power_figure(setup: &Setup, r: &CaseResult) -> Result<String, String> {
    let kw: Vec<Vec<f64>> = r
        .actuators
        .iter()
        .map(|s| s.points.iter().map(|p| p.power * 1e-3).collect())
        .collect();
    let total: Vec<f64> = r.power.iter().map(|p| p * 1e-3).collect();
    let supply: Vec<f64> = r.supply_power.iter().map(|p| p * 1e-3).collect();
    let labels: Vec<String> = setup
        .actuators
        .iter()
        .map(|a| format!("P {}", a.name))
        .collect();
    let mut series: Vec<Styled> = kw
        .iter()
        .zip(&labels)
        .enumerate()
        .map(|(i, (y, l))| Styled {
            series: Series {
                label: l,
                x: &r.t,
                y,
            },
            draw: Draw::Line,
            color: i,
            legend: true,
        })
        .collect();
    series.push(Styled {
        series: Series {
            label: "P total (Eq. 35, mechanical)",
            x: &r.t,
            y: &total,
        },
        draw: Draw::Line,
        color: 3,
        legend: true,
    });
    series.push(Styled {
        series: Series {
            label: "supply p_op sum|Q|",
            x: &r.t,
            y: &supply,
        },
        draw: Draw::Dashed,
        color: 4,
        legend: true,
    });
    let title = format!("Power, case {} ({})", r.name, setup.machine.name);
    let top = supply.iter().chain(&total).copied().fold(0.0, f64::max) * 1.05;
    render_styled(&StyledChart {
        title: &title,
        x_label: "time (s)",
        y_label: "power (kW)",
        series,
        x_range: None,
        y_range: Some((0.0, top.max(1e-9))),
        equal_aspect: false,
        legend_at: Corner::UpperRight,
        size: SIZE,
    })
}

/// Joint trajectories of one case (degrees, or mm for prismatic joints).
pub fn joints_figure(setup: &Setup, r: &CaseResult) -> Result<String, String> {
    let m = &setup.machine;
    let free = m.free();
    let ys: Vec<Vec<f64>> = (0..3)
        .map(|c| {
            let s = if m.joints[free[c]].kind == sylva_codegen::JointKind::Revolute {
                180.0 / std::f64::consts::PI
            } else {
                1000.0
            };
            r.q.iter().map(|q| q[c] * s).collect()
        })
        .collect();
    let labels: Vec<String> = free.iter().map(|&i| m.joints[i].name.clone()).collect();
    let series = ys
        .iter()
        .zip(&labels)
        .enumerate()
        .map(|(i, (y, l))| Styled {
            series: Series {
                label: l,
                x: &r.t,
                y,
            },
            draw: Draw::Line,
            color: i,
            legend: true,
        })
        .collect();
    let title = format!(
        "Joint trajectories from inverse kinematics, case {}",
        r.name
    );
    render_styled(&StyledChart {
        title: &title,
        x_label: "time (s)",
        y_label: "joint angle (deg) / offset (mm)",
        series,
        x_range: None,
        y_range: None,
        equal_aspect: false,
        legend_at: Corner::UpperRight,
        size: SIZE,
    })
}

/// Every output file: `(name, content)`.
pub fn render_outputs(
    setup: &Setup,
    results: &[CaseResult],
    summary: &Summary,
) -> Result<Vec<(String, String)>, String> {
    let mut files = vec![("timeseries.csv".to_string(), timeseries_csv(setup, results))];
    for (k, a) in setup.actuators.iter().enumerate() {
        files.push((
            format!("fig7_{}.svg", a.name),
            fig7(setup, results, &summary.verdicts[k], k)?,
        ));
    }
    for r in results {
        files.push((format!("power_{}.svg", r.name), power_figure(setup, r)?));
        files.push((format!("joints_{}.svg", r.name), joints_figure(setup, r)?));
    }
    let json = serde_json::to_string_pretty(summary).map_err(|e| e.to_string())?;
    files.push(("summary.json".to_string(), json + "\n"));
    Ok(files)
}

/// Writes rendered files into `dir` (created if needed), each atomically.
pub fn write_files(dir: &Path, files: &[(String, String)]) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    files
        .iter()
        .map(|(name, content)| {
            let path = dir.join(name);
            crate::plot::write_atomic(&path, content.as_bytes())?;
            Ok(path)
        })
        .collect()
}

fn infeasible_text(i: &Infeasible, available: f64) -> String {
    format!(
        "INFEASIBLE: load pressure {:.2} MPa at t = {:.2} s leaves no valve drop (supply allows {:.2} MPa)",
        i.load_pressure * MPA,
        i.time,
        available * MPA
    )
}

/// The printed report.
pub fn report_text(setup: &Setup, s: &Summary) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "valve sizing: model {}, task {}", s.model, s.task);
    if !s.description.is_empty() {
        let _ = writeln!(t, "  {}", s.description);
    }
    if !s.locked.is_empty() {
        let _ = writeln!(
            t,
            "  locked at 0 for the 3-joint arm: {}",
            s.locked.join(", ")
        );
    }
    let _ = writeln!(
        t,
        "  terrain roll {:.1} deg, pitch {:.1} deg: gravity ({:.3}, {:.3}, {:.3}) m/s^2; end-point: origin + ({}, {}, {}) of link `{}`; IK {}",
        s.slope_roll_deg,
        s.slope_pitch_deg,
        s.gravity[0],
        s.gravity[1],
        s.gravity[2],
        s.end_point[0],
        s.end_point[1],
        s.end_point[2],
        s.end_link,
        s.ik_method
    );
    let _ = writeln!(
        t,
        "  supply p_op = {:.2} MPa, line loss {:.0} %: valve drop at most {:.2} MPa",
        s.supply.pressure_pa * MPA,
        s.supply.line_loss * 100.0,
        s.supply.max_valve_drop_pa * MPA
    );
    for c in &s.cases {
        let _ = writeln!(
            t,
            "case {} ({:.2} s, {} samples, payload {:.0} kg): peak power {:.1} kW (supply {:.1} kW), energy {:.1} kJ (supply {:.1} kJ)",
            c.name,
            c.duration_s,
            c.samples,
            c.payload_kg,
            c.peak_power_w * 1e-3,
            c.peak_supply_power_w * 1e-3,
            c.energy_j * 1e-3,
            c.supply_energy_j * 1e-3
        );
        let _ = writeln!(
            t,
            "  {:<8} {:>10} {:>10} {:>10} {:>10} {:>11} {:>11} {:>7}  verdict",
            "valve", "peak |Q|", "peak |dp|", "min dp_v", "peak P", "c", "c_min", "c/c_min"
        );
        for a in &c.actuators {
            let v = &a.verdict;
            let verdict = match &v.infeasible {
                Some(i) => infeasible_text(i, s.supply.max_valve_drop_pa),
                None if v.pass => format!(
                    "PASS (margin {:.1} L/min at t = {:.2} s)",
                    v.margin * LPM,
                    v.margin_time
                ),
                None => format!(
                    "FAIL (short by {:.1} L/min at t = {:.2} s)",
                    -v.margin * LPM,
                    v.margin_time
                ),
            };
            let _ = writeln!(
                t,
                "  {:<8} {:>6.1} L/m {:>6.2} MPa {:>6.2} MPa {:>7.1} kW {:>11.3e} {:>11} {:>7}  {verdict}",
                a.name,
                a.peak_flow_lpm,
                a.peak_load_pressure_pa * MPA,
                a.min_valve_drop_pa * MPA,
                a.peak_power_w * 1e-3,
                v.c,
                v.c_min.map_or("-".into(), |c| format!("{c:.3e}")),
                v.ratio.map_or("-".into(), |r| format!("{r:.2}")),
            );
        }
    }
    let _ = writeln!(t, "verdict over all cases:");
    for (o, a) in s.verdicts.iter().zip(&setup.actuators) {
        let line = if !o.infeasible_cases.is_empty() {
            format!(
                "INFEASIBLE in case(s) {}: the load pressure reaches the supply; no valve helps (raise p_op or the {} area/displacement)",
                o.infeasible_cases.join(", "),
                o.actuator
            )
        } else {
            let rated = match (o.c_min_rated_flow_lpm, a.valve.rated) {
                (Some(q), Some((_, p))) => format!(" = {q:.1} L/min at {:.0} bar", p * 1e-5),
                _ => String::new(),
            };
            format!(
                "{} with c = {:.3e}; minimum c = {:.3e}{rated} (case {}), c/c_min = {}",
                if o.pass { "PASS" } else { "FAIL" },
                o.c,
                o.c_min.unwrap_or(0.0),
                o.worst_case,
                o.ratio.map_or("-".into(), |r| format!("{r:.2}"))
            )
        };
        let _ = writeln!(t, "  {:<8} {line}", o.actuator);
    }
    t
}
