//! `sylva workspace`: the reachable end-point region in the vertical plane of
//! the arm (Fig. 2 of the paper), for the model and for edited link lengths.

use super::common::{CliError, CliResult, ModelSpec, load_machine, print, select_variant};
use crate::workspace::{Edit, Region, SweepSpec, apply_edits, reachable_region, render_svg};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Sweeps two joints (default boom and stick) over their limits with every
/// other coordinate at 0 and draws the region the end-point reaches, with
/// its area and extent; `--set` draws a second region with edited link
/// lengths. Writes workspace.svg and workspace.json.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "In the modified DH convention `a` of a link is the length of its \
    PARENT: in model/feric.toml `stick.a` is the boom length and `pin.a` the stick length.\n\
    See docs/workspace.md.\n\nExample (Fig. 2, longer stick):\n  \
    sylva workspace feric3 --set pin.a=5.5 --ground -1.2 --out out/workspace"
)]
pub struct Args {
    /// Built-in model name or path of a machine TOML.
    model: String,
    /// Output directory (created if needed).
    #[arg(long, default_value = "out/workspace")]
    out: PathBuf,
    /// Variant of the TOML file.
    #[arg(long)]
    variant: Option<String>,
    /// Edit a link length of the second region: LINK.a=VALUE or LINK.d=VALUE
    /// (m, MDH a / d of that [[link]]); repeatable.
    #[arg(long = "set", value_name = "LINK.KEY=VALUE")]
    set: Vec<String>,
    /// The two joints to sweep [default: boom,stick].
    #[arg(long, value_name = "A,B")]
    joints: Option<String>,
    /// End-point LINK or LINK:x,y,z (point in that link's frame, m)
    /// [default: origin of the link after the second joint].
    #[arg(long, value_name = "LINK[:x,y,z]")]
    point: Option<String>,
    /// Ground height in the base frame (z, m), for the reach at ground level
    /// (FERIC: -1.2).
    #[arg(long, allow_negative_numbers = true)]
    ground: Option<f64>,
    /// Joint-space cells per joint.
    #[arg(long, default_value_t = 400)]
    resolution: usize,
    /// Raster size across the larger extent, pixels.
    #[arg(long, default_value_t = 800)]
    pixels: usize,
}

#[derive(Serialize)]
struct Output<'a> {
    model: &'a Region,
    edits: Vec<String>,
    edited: Option<&'a Region>,
    change: Option<Change>,
}

#[derive(Serialize)]
struct Change {
    area_m2: f64,
    max_reach_m: f64,
    min_height_m: f64,
    max_height_m: f64,
    reach_at_ground_m: Option<f64>,
}

fn usage(e: impl std::fmt::Display) -> CliError {
    CliError::usage(e)
}

fn parse_point(s: &str) -> Result<(String, [f64; 3]), CliError> {
    let help = "write --point LINK or --point LINK:x,y,z (metres, in the link's frame)";
    let (link, rest) = match s.split_once(':') {
        Some((l, r)) => (l.trim(), Some(r)),
        None => (s.trim(), None),
    };
    if link.is_empty() {
        return Err(usage(format!(
            "--point `{s}` names no link\n  help: {help}"
        )));
    }
    let p = match rest {
        None => [0.0; 3],
        Some(r) => {
            let v: Vec<f64> = r
                .split(',')
                .map(|t| t.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| {
                    usage(format!(
                        "--point `{s}`: `{r}` is not three numbers\n  help: {help}"
                    ))
                })?;
            if v.len() != 3 || !v.iter().all(|x| x.is_finite()) {
                return Err(usage(format!(
                    "--point `{s}`: give three finite numbers x,y,z\n  help: {help}"
                )));
            }
            [v[0], v[1], v[2]]
        }
    };
    Ok((link.to_string(), p))
}

/// The TOML text behind MODEL, its file label and the variant to select.
fn model_text(
    spec: &str,
    variant: Option<&str>,
) -> Result<(String, String, Option<String>), CliError> {
    match ModelSpec::parse(spec) {
        ModelSpec::File(path) => {
            let text = std::fs::read_to_string(&path)
                .map_err(|e| CliError::failure(format!("cannot read {}: {e}", path.display())))?;
            Ok((
                text,
                path.display().to_string(),
                variant.map(str::to_string),
            ))
        }
        ModelSpec::Builtin(name) => {
            for src in crate::urdf::BUILTIN_SOURCES {
                let m = sylva_codegen::parse_machine(src.text, src.file)?;
                if m.name == name {
                    return Ok((src.text.to_string(), src.file.to_string(), None));
                }
                if m.variant(&name).is_some() {
                    return Ok((src.text.to_string(), src.file.to_string(), Some(name)));
                }
            }
            // load_machine gives the error listing the built-in models
            load_machine(spec, variant)?;
            Err(CliError::usage(format!("unknown model `{name}`")))
        }
    }
}

fn figures(t: &mut String, label: &str, r: &Region) {
    let deg = |x: f64| x.to_degrees();
    let _ = writeln!(t, "{label}:");
    let _ = writeln!(t, "  area              {:9.3} m^2", r.area_m2);
    let _ = writeln!(
        t,
        "  max reach         {:9.3} m   ({} {:.1} deg, {} {:.1} deg)",
        r.max_reach.value,
        r.joints[0],
        deg(r.max_reach.joints[0]),
        r.joints[1],
        deg(r.max_reach.joints[1])
    );
    let _ = writeln!(t, "  min reach         {:9.3} m", r.min_reach.value);
    let _ = writeln!(t, "  max height        {:9.3} m", r.max_height.value);
    let _ = writeln!(t, "  min height        {:9.3} m", r.min_height.value);
    match (r.ground, r.reach_at_ground) {
        (Some(g), Some(x)) => {
            let _ = writeln!(
                t,
                "  reach at ground   {x:9.3} m   (z = {g} m, +- {:.3} m)",
                r.pixel_m
            );
        }
        (Some(g), None) => {
            let _ = writeln!(
                t,
                "  reach at ground       -       (the region does not reach z = {g} m)"
            );
        }
        _ => {}
    }
}

/// Runs `sylva workspace`.
pub fn run(args: Args) -> CliResult {
    let edits: Vec<Edit> = args
        .set
        .iter()
        .map(|s| s.parse::<Edit>().map_err(usage))
        .collect::<Result<_, _>>()?;
    let joints = match &args.joints {
        None => ["boom".to_string(), "stick".to_string()],
        Some(s) => {
            let v: Vec<&str> = s.split(',').map(str::trim).collect();
            if v.len() != 2 || v.iter().any(|x| x.is_empty()) {
                return Err(usage(format!(
                    "--joints `{s}`: give two joint names, e.g. --joints boom,stick"
                )));
            }
            [v[0].to_string(), v[1].to_string()]
        }
    };
    if args.resolution < 10 || args.pixels < 50 {
        return Err(usage("--resolution must be ≥ 10 and --pixels ≥ 50"));
    }
    if let Some(g) = args.ground
        && !g.is_finite()
    {
        return Err(usage("--ground must be a finite height in m"));
    }
    let point = args.point.as_deref().map(parse_point).transpose()?;
    let spec = SweepSpec {
        joints,
        point,
        resolution: args.resolution,
        pixels: args.pixels,
        ground: args.ground,
    };
    let (machine, source) = load_machine(&args.model, args.variant.as_deref())?;
    let region =
        reachable_region(&machine, &spec).map_err(|e| CliError::usage(format!("{source}: {e}")))?;
    let edited = if edits.is_empty() {
        None
    } else {
        let (text, file, variant) = model_text(&args.model, args.variant.as_deref())?;
        let text = apply_edits(&text, &file, &edits).map_err(usage)?;
        let m = sylva_codegen::parse_machine(&text, &file)?;
        let m = select_variant(m, variant.as_deref(), file.as_ref())?;
        Some(
            reachable_region(&m, &spec)
                .map_err(|e| CliError::usage(format!("{file} (edited): {e}")))?,
        )
    };
    let edit_text: Vec<String> = edits.iter().map(|e| e.to_string()).collect();
    let edited_label = format!("edited ({})", edit_text.join(", "));
    let mut regions = vec![(machine.name.as_str(), &region)];
    if let Some(e) = &edited {
        regions.push((edited_label.as_str(), e));
    }
    let title = format!(
        "Reachable workspace of `{}` ({}, {} swept)",
        region.end_link,
        machine.name,
        spec.joints.join(" and ")
    );
    let svg = render_svg(&title, &regions, args.ground).map_err(CliError::failure)?;
    let change = edited.as_ref().map(|e| Change {
        area_m2: e.area_m2 - region.area_m2,
        max_reach_m: e.max_reach.value - region.max_reach.value,
        min_height_m: e.min_height.value - region.min_height.value,
        max_height_m: e.max_height.value - region.max_height.value,
        reach_at_ground_m: e
            .reach_at_ground
            .zip(region.reach_at_ground)
            .map(|(a, b)| a - b),
    });
    let json = serde_json::to_string_pretty(&Output {
        model: &region,
        edits: edit_text.clone(),
        edited: edited.as_ref(),
        change,
    })
    .map_err(|e| CliError::failure(e.to_string()))?;

    let mut t = String::new();
    let _ = writeln!(
        t,
        "workspace of the origin + ({}, {}, {}) of link `{}` in the plane of `{}` and `{}` (reach from the {}; other coordinates at 0; pixel {:.3} m)",
        region.end_point[0],
        region.end_point[1],
        region.end_point[2],
        region.end_link,
        spec.joints[0],
        spec.joints[1],
        region.reach_from,
        region.pixel_m
    );
    figures(&mut t, &format!("model {}", machine.name), &region);
    if let Some(e) = &edited {
        for ed in &edits {
            if ed.key == crate::workspace::EditKey::A
                && let Some(i) = machine.joints.iter().position(|j| j.name == ed.link)
            {
                let parent = machine.joints[i]
                    .parent
                    .map_or("the base".to_string(), |p| {
                        format!("`{}`", machine.joints[p].name)
                    });
                let _ = writeln!(
                    t,
                    "note: `{}.a` is the distance from the {parent} axis to the `{}` axis (MDH: the length of {parent})",
                    ed.link, ed.link
                );
            }
        }
        figures(&mut t, &edited_label, e);
        let _ = writeln!(
            t,
            "change: area {:+.3} m^2, max reach {:+.3} m, max height {:+.3} m, min height {:+.3} m",
            e.area_m2 - region.area_m2,
            e.max_reach.value - region.max_reach.value,
            e.max_height.value - region.max_height.value,
            e.min_height.value - region.min_height.value
        );
    }
    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::failure(format!("cannot create {}: {e}", args.out.display())))?;
    let mut written = Vec::new();
    for (name, content) in [("workspace.svg", svg), ("workspace.json", json + "\n")] {
        let p = args.out.join(name);
        crate::plot::write_atomic(&p, content.as_bytes())
            .map_err(|e| CliError::failure(format!("cannot write {}: {e}", p.display())))?;
        written.push(p);
    }
    let _ = writeln!(t, "wrote:");
    for p in written {
        let _ = writeln!(t, "  {}", p.display());
    }
    print(&t)
}
