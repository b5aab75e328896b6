//! `validation.json` and the SVG plots.

use super::Validation;
use crate::plot::{Chart, Series, render, write_atomic};
use std::path::{Path, PathBuf};

/// Writes `DIR/validation.json` and, per coordinate with a residual,
/// `DIR/torque_<name>.svg` (measured vs model) and `DIR/residual_<name>.svg`
/// (residual with the ±2σ noise band); for simulated coordinates also
/// `DIR/sim_<name>.svg`. Every file is written atomically. Returns the paths.
pub fn write_outputs(v: &Validation, dir: &Path) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("{}: cannot create the directory: {e}", dir.display()))?;
    let mut written = Vec::new();
    let json = serde_json::to_string_pretty(v).map_err(|e| e.to_string())?;
    let path = dir.join("validation.json");
    write_atomic(&path, json.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    written.push(path);
    let range = v.interior[0]..v.interior[1];
    let t = &v.t[range.clone()];
    for c in &v.coordinates {
        let unit = "generalized force (N·m or N)";
        if !c.residual.is_empty() {
            let meas = &c.tau_measured[range.clone()];
            let model = &c.tau_model[range.clone()];
            let title = format!("{}: measured vs model generalized force", c.name);
            let chart = Chart {
                title: &title,
                x_label: "time (s)",
                y_label: unit,
                series: vec![
                    Series {
                        label: "measured",
                        x: t,
                        y: meas,
                    },
                    Series {
                        label: "model",
                        x: t,
                        y: model,
                    },
                ],
                band: None,
                size: (900, 360),
            };
            written.push(save(dir, &format!("torque_{}.svg", c.name), &chart)?);
            let res = &c.residual[range.clone()];
            let title = format!(
                "{}: residual τ_meas − τ_model (rms {}, band ±2σ floor)",
                c.name,
                c.rms.map_or("n/a".into(), super::sig3)
            );
            let chart = Chart {
                title: &title,
                x_label: "time (s)",
                y_label: unit,
                series: vec![Series {
                    label: "residual",
                    x: t,
                    y: res,
                }],
                band: c.noise_floor.map(|f| 2.0 * f),
                size: (900, 360),
            };
            written.push(save(dir, &format!("residual_{}.svg", c.name), &chart)?);
        }
        if c.measured && c.sim_rms.is_some() {
            let qs = &c.q_sim[range.clone()];
            let qm = &c.q_measured[range.clone()];
            let title = format!(
                "{}: measured vs simulated position (windows re-initialised from the data)",
                c.name
            );
            let chart = Chart {
                title: &title,
                x_label: "time (s)",
                y_label: "position (rad or m)",
                series: vec![
                    Series {
                        label: "measured",
                        x: t,
                        y: qm,
                    },
                    Series {
                        label: "simulated",
                        x: t,
                        y: qs,
                    },
                ],
                band: None,
                size: (900, 300),
            };
            written.push(save(dir, &format!("sim_{}.svg", c.name), &chart)?);
        }
    }
    Ok(written)
}

fn save(dir: &Path, name: &str, chart: &Chart<'_>) -> Result<PathBuf, String> {
    let svg = render(chart)?;
    let path = dir.join(name);
    write_atomic(&path, svg.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}
