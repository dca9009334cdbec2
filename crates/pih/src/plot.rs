//! The force plots, each drawn once as PNG (report, README) and once as SVG (papers).

use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::envelope::Envelope;
use crate::error::CliError;
use crate::files;

const SIZE: (u32, u32) = (1200, 900);
/// The family the embedded DejaVu Sans is registered as.
pub const FONT: &str = "sans-serif";

/// One curve.
struct Series {
    /// Legend entry.
    label: String,
    /// Line colour.
    color: RGBColor,
    /// (t in s, value) pairs.
    points: Vec<(f64, f64)>,
}

/// Colours for up to three curves per panel (matplotlib's first three: blue, orange, green),
/// distinguishable by most colour-blind readers.
const AXIS_COLORS: [RGBColor; 3] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x2c, 0xa0, 0x2c),
];

/// Colour of each controller in comparisons; stock in red because its force is the dangerous one.
pub fn controller_color(name: &str) -> RGBColor {
    match name {
        "stock" => RGBColor(0xd6, 0x27, 0x28),
        "linear" => AXIS_COLORS[0],
        _ => AXIS_COLORS[2],
    }
}

/// `force.png`/`force.svg`: forces (N) above moments (N·m), both against t (s); `wrench` holds
/// the curves of fx, fy, fz, mx, my, mz.
pub fn force_panels(
    wrench: &[Envelope; 6],
    title: &str,
    png: &Path,
    svg: &Path,
) -> Result<(), CliError> {
    let names = ["fx", "fy", "fz", "mx", "my", "mz"];
    let curve = |i: usize| Series {
        label: names[i].to_string(),
        color: AXIS_COLORS[i % 3],
        points: wrench[i].points(),
    };
    let forces = [curve(0), curve(1), curve(2)];
    let moments = [curve(3), curve(4), curve(5)];
    let panels = [
        Panel {
            y_label: "force (N)",
            series: &forces,
        },
        Panel {
            y_label: "moment (N·m)",
            series: &moments,
        },
    ];
    save(title, &panels, png, svg)
}

/// `force_compare.png`/`.svg`: F_z (N) against t (s), one curve per controller.
pub fn fz_compare(
    runs: &[(&str, &Envelope)],
    title: &str,
    png: &Path,
    svg: &Path,
) -> Result<(), CliError> {
    let series: Vec<Series> = runs
        .iter()
        .map(|(name, fz)| Series {
            label: (*name).to_string(),
            color: controller_color(name),
            points: fz.points(),
        })
        .collect();
    let panels = [Panel {
        y_label: "F_z (N)",
        series: &series,
    }];
    save(title, &panels, png, svg)
}

/// One chart of a figure: its curves share the time axis of the others.
struct Panel<'a> {
    y_label: &'a str,
    series: &'a [Series],
}

/// A figure that can draw itself on any plotters backend: once as PNG, once as SVG.
pub trait Figure {
    /// Pixel size of the figure.
    fn size(&self) -> (u32, u32) {
        SIZE
    }

    /// Draws the figure on `root`, lines `line_width` pixels wide.
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        line_width: u32,
    ) -> DrawResult<DB>;
}

/// The panels of [`force_panels`] and [`fz_compare`] under one title.
struct PanelFigure<'a> {
    title: &'a str,
    panels: &'a [Panel<'a>],
}

impl Figure for PanelFigure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        line_width: u32,
    ) -> DrawResult<DB> {
        draw(root, self.title, self.panels, line_width)
    }
}

fn save(title: &str, panels: &[Panel], png: &Path, svg: &Path) -> Result<(), CliError> {
    save_figure(&PanelFigure { title, panels }, png, svg)
}

/// Draws `figure` into `png` and `svg`, each written atomically.
pub fn save_figure(figure: &impl Figure, png: &Path, svg: &Path) -> Result<(), CliError> {
    ensure_font().map_err(|message| CliError::Plot {
        path: png.to_path_buf(),
        message,
    })?;
    let plot_err = |path: &Path, message: String| CliError::Plot {
        path: path.to_path_buf(),
        message,
    };
    // The PNG encoder picks the format from the extension, which the temporary name keeps.
    files::replace_with(png, |tmp| {
        let root = BitMapBackend::new(tmp, figure.size()).into_drawing_area();
        // One pixel: plotters' raster lines wider than that grow spikes on near-vertical segments,
        // which a chattering force is made of.
        figure
            .draw(&root, 1)
            .and_then(|()| root.present())
            .map_err(|e| plot_err(png, e.to_string()))
    })?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, figure.size()).into_drawing_area();
        figure
            .draw(&root, 2)
            .and_then(|()| root.present())
            .map_err(|e| plot_err(svg, e.to_string()))?;
    }
    files::write_atomic(svg, |out| out.write_all(text.as_bytes()))
}

/// Registers the embedded DejaVu Sans once: without plotters' default features there is no
/// system font lookup, and text would fail to render.
fn ensure_font() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
                .map_err(|_| "the embedded DejaVu Sans font does not load".to_string())
        })
        .clone()
}

/// What drawing on a backend `DB` returns.
pub type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    panels: &[Panel],
    line_width: u32,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let body = root.titled(title, (FONT, 28))?;
    let t = time_range(panels);
    for (area, panel) in body.split_evenly((panels.len(), 1)).iter().zip(panels) {
        draw_panel(area, panel, t.clone(), line_width)?;
    }
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    t: Range<f64>,
    line_width: u32,
) -> DrawResult<DB> {
    let y = value_range(panel.series);
    let mut chart = ChartBuilder::on(area)
        .margin(15)
        .x_label_area_size(55)
        .y_label_area_size(85)
        .build_cartesian_2d(t, y)?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(panel.y_label)
        .label_style((FONT, 18))
        .axis_desc_style((FONT, 22))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for s in panel.series {
        let color = s.color;
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                color.stroke_width(line_width),
            ))?
            .label(s.label.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 30, y)], color.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .legend_area_size(45)
        .label_font((FONT, 20))
        .draw()?;
    Ok(())
}

/// From the attempt's start to the end of the longest curve (they end at different times when a
/// peg goes in).
fn time_range(panels: &[Panel]) -> Range<f64> {
    let ts = panels
        .iter()
        .flat_map(|p| p.series.iter())
        .flat_map(|s| s.points.iter().map(|p| p.0));
    span(ts.chain([0.0]), 0.0)
}

/// The values' span with zero included (the plots are about how far forces get from zero).
fn value_range(series: &[Series]) -> Range<f64> {
    let vs = series.iter().flat_map(|s| s.points.iter().map(|p| p.1));
    span(vs.chain([0.0]), 0.05)
}

/// Smallest range holding every finite value, widened by `pad` of its length; a unit range
/// around the value when there is only one (plotters cannot draw an empty range).
pub fn span(values: impl Iterator<Item = f64>, pad: f64) -> Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let len = hi - lo;
    if len <= f64::EPSILON * hi.abs().max(1.0) {
        return lo - 0.5..hi + 0.5;
    }
    lo - pad * len..hi + pad * len
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn span_handles_degenerate_input() {
        assert_eq!(span([].into_iter(), 0.1), 0.0..1.0);
        assert_eq!(span([2.0, f64::NAN].into_iter(), 0.1), 1.5..2.5);
        let r = span([0.0, 10.0].into_iter(), 0.1);
        assert_eq!(r, -1.0..11.0);
    }
}
