//! Small SVG line charts (plotters, SVG backend, no system fonts) shared by
//! every command that draws: simulation figures, validation, diagnosis.

use plotters::prelude::*;

/// One line of a chart.
#[derive(Clone, Debug)]
pub struct Series<'a> {
    /// Legend label.
    pub label: &'a str,
    /// x values.
    pub x: &'a [f64],
    /// y values.
    pub y: &'a [f64],
}

/// A chart description.
#[derive(Clone, Debug)]
pub struct Chart<'a> {
    /// Title above the plot.
    pub title: &'a str,
    /// x-axis label with unit, e.g. `time (s)`.
    pub x_label: &'a str,
    /// y-axis label with unit.
    pub y_label: &'a str,
    /// Lines.
    pub series: Vec<Series<'a>>,
    /// Optional symmetric band ±value around zero (e.g. a noise floor).
    pub band: Option<f64>,
    /// Pixel size.
    pub size: (u32, u32),
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
];

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    if (hi - lo).abs() < 1e-12 * (1.0 + lo.abs()) {
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        return (lo - d, hi + d);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// Renders a chart to an SVG string.
pub fn render(chart: &Chart<'_>) -> Result<String, String> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, chart.size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (x0, x1) = range(chart.series.iter().flat_map(|s| s.x.iter().copied()));
        let band = chart.band.unwrap_or(0.0);
        let (y0, y1) = range(
            chart
                .series
                .iter()
                .flat_map(|s| s.y.iter().copied())
                .chain([band, -band].into_iter().filter(|_| chart.band.is_some())),
        );
        let mut c = ChartBuilder::on(&root)
            .caption(chart.title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        c.configure_mesh()
            .x_desc(chart.x_label)
            .y_desc(chart.y_label)
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
        if let Some(b) = chart.band {
            let grey = RGBColor(200, 200, 200);
            c.draw_series(std::iter::once(Rectangle::new(
                [(x0, -b), (x1, b)],
                grey.mix(0.4).filled(),
            )))
            .map_err(|e| e.to_string())?
            .label("noise band")
            .legend(move |(x, y)| Rectangle::new([(x, y - 4), (x + 16, y + 4)], grey.filled()));
        }
        for (i, s) in chart.series.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            // thin out very long series: the picture cannot show more points than pixels
            let step = (s.x.len() / (4 * chart.size.0 as usize).max(1)).max(1);
            let pts = s.x.iter().zip(s.y).step_by(step).map(|(&x, &y)| (x, y));
            c.draw_series(LineSeries::new(pts, color.stroke_width(1)))
                .map_err(|e| e.to_string())?
                .label(s.label)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 16, y)], color.stroke_width(2))
                });
        }
        if chart.series.len() > 1 || chart.band.is_some() {
            c.configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// Writes a file atomically: a temporary file next to it, then a rename.
pub fn write_atomic(path: &std::path::Path, content: &[u8]) -> std::io::Result<()> {
    if let Some(dir) = path.parent()
        && !dir.as_os_str().is_empty()
    {
        std::fs::create_dir_all(dir)?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    std::fs::write(&tmp, content)?;
    std::fs::rename(&tmp, path)
}

/// How [`render_styled`] draws one series.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Draw {
    /// A solid line through the points.
    Line,
    /// A dashed line through the points.
    Dashed,
    /// A solid line with the area between it and y = 0 shaded.
    Area,
    /// A closed outline (the last point joins the first).
    Outline,
    /// A dot at every point.
    Points,
}

/// One series of a [`StyledChart`].
#[derive(Clone, Debug)]
pub struct Styled<'a> {
    /// Data; `label` is the legend text.
    pub series: Series<'a>,
    /// How to draw it.
    pub draw: Draw,
    /// Palette index (equal indices share a colour).
    pub color: usize,
    /// Whether the series gets a legend entry (an empty label never does).
    pub legend: bool,
}

/// A chart with a style per series, optional fixed axis ranges and optional
/// equal scales on both axes (for geometry such as workspaces).
#[derive(Clone, Debug)]
pub struct StyledChart<'a> {
    /// Title above the plot.
    pub title: &'a str,
    /// x-axis label with unit.
    pub x_label: &'a str,
    /// y-axis label with unit.
    pub y_label: &'a str,
    /// Series, drawn in order.
    pub series: Vec<Styled<'a>>,
    /// Fixed x range; default: the data with 5 % padding.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; default: the data with 5 % padding.
    pub y_range: Option<(f64, f64)>,
    /// Widen one range so that a metre (unit) is as long on both axes.
    pub equal_aspect: bool,
    /// Corner of the legend box.
    pub legend_at: Corner,
    /// Pixel size.
    pub size: (u32, u32),
}

/// A corner of the plotting area.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Corner {
    /// Top left.
    UpperLeft,
    /// Top right.
    #[default]
    UpperRight,
    /// Bottom left.
    LowerLeft,
    /// Bottom right.
    LowerRight,
}

/// Renders a [`StyledChart`] to an SVG string.
pub fn render_styled(chart: &StyledChart<'_>) -> Result<String, String> {
    let (mut x0, mut x1) = chart
        .x_range
        .unwrap_or_else(|| range(chart.series.iter().flat_map(|s| s.series.x.iter().copied())));
    let (mut y0, mut y1) = chart
        .y_range
        .unwrap_or_else(|| range(chart.series.iter().flat_map(|s| s.series.y.iter().copied())));
    if chart.equal_aspect {
        // measure the plotting area once, then widen the narrower range
        let mut scratch = String::new();
        let (w, h) = {
            let root = SVGBackend::with_string(&mut scratch, chart.size).into_drawing_area();
            let c = styled_builder(&root, chart.title, x0..x1, y0..y1)?;
            c.plotting_area().dim_in_pixel()
        };
        let (w, h) = (f64::from(w.max(1)), f64::from(h.max(1)));
        let (sx, sy) = ((x1 - x0) / w, (y1 - y0) / h);
        if sx > sy {
            let grow = sx * h - (y1 - y0);
            y0 -= grow / 2.0;
            y1 += grow / 2.0;
        } else {
            let grow = sy * w - (x1 - x0);
            x0 -= grow / 2.0;
            x1 += grow / 2.0;
        }
    }
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, chart.size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut c = styled_builder(&root, chart.title, x0..x1, y0..y1)?;
        c.configure_mesh()
            .x_desc(chart.x_label)
            .y_desc(chart.y_label)
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
        let mut legends = 0;
        for s in &chart.series {
            let color = COLORS[s.color % COLORS.len()];
            let step = (s.series.x.len() / (4 * chart.size.0 as usize).max(1)).max(1);
            let mut pts: Vec<(f64, f64)> = s
                .series
                .x
                .iter()
                .zip(s.series.y)
                .step_by(step)
                .map(|(&x, &y)| (x, y))
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            let legend = s.legend && !s.series.label.is_empty();
            let anno = match s.draw {
                Draw::Line => c.draw_series(LineSeries::new(pts, color.stroke_width(2))),
                Draw::Outline => {
                    if let Some(&first) = pts.first() {
                        pts.push(first);
                    }
                    c.draw_series(LineSeries::new(pts, color.stroke_width(2)))
                }
                Draw::Dashed => {
                    c.draw_series(DashedLineSeries::new(pts, 6, 4, color.stroke_width(1)))
                }
                Draw::Area => {
                    let mut poly = pts.clone();
                    if let (Some(&(xa, _)), Some(&(xb, _))) = (pts.first(), pts.last()) {
                        poly.push((xb, 0.0));
                        poly.push((xa, 0.0));
                    }
                    c.draw_series(std::iter::once(Polygon::new(
                        poly,
                        color.mix(0.15).filled(),
                    )))
                    .map_err(|e| e.to_string())?;
                    c.draw_series(LineSeries::new(pts, color.stroke_width(2)))
                }
                Draw::Points => {
                    c.draw_series(pts.into_iter().map(|p| Circle::new(p, 2, color.filled())))
                }
            }
            .map_err(|e| e.to_string())?;
            if legend {
                legends += 1;
                let draw = s.draw;
                anno.label(s.series.label).legend(move |(x, y)| match draw {
                    Draw::Points => {
                        PathElement::new([(x + 8, y), (x + 8, y)], color.stroke_width(5))
                    }
                    _ => PathElement::new([(x, y), (x + 16, y)], color.stroke_width(2)),
                });
            }
        }
        if legends > 0 {
            let at = match chart.legend_at {
                Corner::UpperLeft => SeriesLabelPosition::UpperLeft,
                Corner::UpperRight => SeriesLabelPosition::UpperRight,
                Corner::LowerLeft => SeriesLabelPosition::LowerLeft,
                Corner::LowerRight => SeriesLabelPosition::LowerRight,
            };
            c.configure_series_labels()
                .position(at)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(out)
}

type StyledContext<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn styled_builder<'a, 'b>(
    root: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    title: &str,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
) -> Result<StyledContext<'a, 'b>, String> {
    ChartBuilder::on(root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x, y)
        .map_err(|e| e.to_string())
}
