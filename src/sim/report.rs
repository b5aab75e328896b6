//! Output of a run: `trajectory.csv`, the figures of the paper (Fig. 9 and
//! Fig. 10, SVG) and `summary.json`. Everything is rendered in memory first
//! and then written file by file atomically, so an error leaves no
//! half-written file behind.

use super::analysis::Summary;
use super::run::Trajectory;
use super::scenario::Setup;
use crate::plot::{Chart, Series, render};
use crate::{JointType, Role};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// `trajectory.csv`: `t`, then `q.<name>`, `qd.<name>`, `tau.<name>` for
/// every coordinate, SI units (s, rad, m, rad/s, m/s, N m, N).
pub fn trajectory_csv(tr: &Trajectory) -> String {
    let mut s = String::with_capacity(tr.len() * (1 + 3 * tr.names.len()) * 12);
    s.push('t');
    for prefix in ["q", "qd", "tau"] {
        for name in &tr.names {
            let _ = write!(s, ",{prefix}.{name}");
        }
    }
    s.push('\n');
    for k in 0..tr.len() {
        let _ = write!(s, "{}", tr.t[k]);
        for series in [&tr.q, &tr.qd, &tr.tau] {
            for col in series {
                let _ = write!(s, ",{}", col[k]);
            }
        }
        s.push('\n');
    }
    s
}

struct Panel {
    title: String,
    y_label: String,
    y: Vec<f64>,
}

const PANEL: (u32, u32) = (440, 300);

fn letter(i: usize) -> char {
    (b'a' + (i % 26) as u8) as char
}

/// Puts rendered panels side by side (3 per row) under a title.
fn compose(title: &str, panels: &[String]) -> String {
    let cols = panels.len().clamp(1, 3) as u32;
    let rows = panels.len().div_ceil(3).max(1) as u32;
    let (w, h) = (cols * PANEL.0, rows * PANEL.1 + 40);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n\
         <rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n\
         <text x=\"{}\" y=\"27\" text-anchor=\"middle\" font-family=\"sans-serif\" font-size=\"20\">{}</text>\n",
        w / 2,
        xml_escape(title)
    );
    for (i, p) in panels.iter().enumerate() {
        let (c, r) = (i as u32 % 3, i as u32 / 3);
        let body = p.trim_start();
        let body = match body.strip_prefix("<?xml") {
            Some(rest) => rest.split_once("?>").map(|x| x.1).unwrap_or(rest),
            None => body,
        };
        let _ = writeln!(
            s,
            "<g transform=\"translate({},{})\">{}</g>",
            c * PANEL.0,
            40 + r * PANEL.1,
            body
        );
    }
    s.push_str("</svg>\n");
    s
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn figure(title: &str, t: &[f64], panels: &[Panel]) -> Result<String, String> {
    let mut svgs = Vec::with_capacity(panels.len());
    for p in panels {
        svgs.push(render(&Chart {
            title: &p.title,
            x_label: "time (s)",
            y_label: &p.y_label,
            series: vec![Series {
                label: &p.title,
                x: t,
                y: &p.y,
            }],
            band: None,
            size: PANEL,
        })?);
    }
    Ok(compose(title, &svgs))
}

fn scale(joint: JointType) -> (f64, &'static str) {
    match joint {
        JointType::Revolute => (180.0 / std::f64::consts::PI, "deg"),
        JointType::Prismatic => (1000.0, "mm"),
    }
}

/// Fig. 9 (actuator torques) and Fig. 10 (joint errors, base motion, Hooke
/// angles) as `(file name, SVG)`. Machines without some of these coordinates
/// get what they have: every actuated, spring–damper and passive coordinate.
pub fn figures(
    setup: &Setup,
    tr: &Trajectory,
    model_name: &str,
) -> Result<Vec<(String, String)>, String> {
    let n = tr.names.len();
    let by_role = |r: Role| (0..n).filter(move |&i| tr.roles[i] == r);
    let mut out = Vec::new();

    let torques: Vec<Panel> = by_role(Role::Actuated)
        .enumerate()
        .map(|(k, i)| {
            let (unit, label) = match tr.joints[i] {
                JointType::Revolute => (1e-3, "torque (kN m)"),
                JointType::Prismatic => (1e-3, "force (kN)"),
            };
            Panel {
                title: format!("({}) {} actuator", letter(k), tr.names[i]),
                y_label: label.into(),
                y: tr.tau[i].iter().map(|v| v * unit).collect(),
            }
        })
        .collect();
    if !torques.is_empty() {
        out.push((
            "fig9_torques.svg".to_string(),
            figure(
                &format!("Fig. 9: applied actuator torques ({model_name})"),
                &tr.t,
                &torques,
            )?,
        ));
    }

    let mut panels = Vec::new();
    for i in by_role(Role::Actuated) {
        let (s, unit) = scale(tr.joints[i]);
        let k = panels.len();
        panels.push(match setup.gains.iter().find(|g| g.index == i) {
            Some(g) => Panel {
                title: format!("({}) {} error q_d - q", letter(k), tr.names[i]),
                y_label: format!("error ({unit})"),
                y: tr.q[i]
                    .iter()
                    .zip(&tr.t)
                    .map(|(v, &t)| {
                        let q_d = g.reference.as_ref().map_or(g.setpoint, |f| f.position(t));
                        (q_d - v) * s
                    })
                    .collect(),
            },
            None => Panel {
                title: format!("({}) {}", letter(k), tr.names[i]),
                y_label: format!("{} ({unit})", tr.names[i]),
                y: tr.q[i].iter().map(|v| v * s).collect(),
            },
        });
    }
    // base: revolute first (pitch, roll), then prismatic (bounce), as in the paper
    let mut sd: Vec<usize> = by_role(Role::SpringDamper).collect();
    sd.sort_by_key(|&i| (tr.joints[i] == JointType::Prismatic, i));
    for i in sd.into_iter().chain(by_role(Role::Passive)) {
        let (s, unit) = scale(tr.joints[i]);
        let kind = if tr.roles[i] == Role::Passive {
            "passive"
        } else {
            "base"
        };
        let k = panels.len();
        panels.push(Panel {
            title: format!("({}) {} {}", letter(k), kind, tr.names[i]),
            y_label: format!("{} ({unit})", tr.names[i]),
            y: tr.q[i].iter().map(|v| v * s).collect(),
        });
    }
    if !panels.is_empty() {
        out.push((
            "fig10_response.svg".to_string(),
            figure(
                &format!("Fig. 10: transient response ({model_name})"),
                &tr.t,
                &panels,
            )?,
        ));
    }
    Ok(out)
}

/// Renders every output file of a run: `(file name, content)`.
pub fn render_outputs(
    setup: &Setup,
    tr: &Trajectory,
    summary: &Summary,
) -> Result<Vec<(String, String)>, String> {
    let mut files = vec![("trajectory.csv".to_string(), trajectory_csv(tr))];
    files.extend(figures(setup, tr, &summary.model)?);
    let json = serde_json::to_string_pretty(summary).map_err(|e| e.to_string())?;
    files.push(("summary.json".to_string(), json + "\n"));
    Ok(files)
}

/// Writes rendered files into `dir` (created if needed), each atomically.
/// Returns the paths written.
pub fn write_files(dir: &Path, files: &[(String, String)]) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut written = Vec::with_capacity(files.len());
    for (name, content) in files {
        let path = dir.join(name);
        crate::plot::write_atomic(&path, content.as_bytes())?;
        written.push(path);
    }
    Ok(written)
}
