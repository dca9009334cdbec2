//! Figures 5-8 of the paper: a per-window statistic of F_z, its mean over episodes with the 95 %
//! confidence band, the whole run on the left and a 15 s zoom on the right, with the time at
//! which criterion (3) held.

use std::ops::Range;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::LabError;
use crate::figures::{self as plot, DrawResult, FONT, Figure};
use crate::formats::convergence::{Report, Window};

/// Which part of the run the right-hand panel shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Zoom {
    /// The last seconds (the linear controller settles late: its captions zoom on the end).
    Last(f64),
    /// The first seconds after the motion starts (the nonlinear one levels off early).
    First(f64),
}

/// Draws `mean_fz.png/.svg` and `std_fz.png/.svg` into `dir`; returns the files written.
pub fn figures(r: &Report, zoom: Zoom, dir: &Path) -> Result<Vec<PathBuf>, LabError> {
    let short = if r.controller == "linear" {
        "lac"
    } else {
        "nlac"
    };
    let full = full_range(r);
    let (zoom_range, zoom_caption) = zoom_range(&full, zoom);
    let window = if (r.window_s - r.window_s.round()).abs() < 0.01 {
        format!("{:.0} s", r.window_s)
    } else {
        format!("{:.3} s", r.window_s)
    };
    let point = |w: &Window, value: f64, ci95: f64| Point {
        t: 0.5 * (w.t_start_s + w.t_end_s),
        value,
        ci95,
        episodes: w.episodes as f64,
    };
    let base = |title: String, y_label, points, legend| BandFigure {
        title,
        y_label,
        points,
        converged_s: r.converged_s,
        full: full.clone(),
        zoom: zoom_range.clone(),
        zoom_caption: zoom_caption.clone(),
        note: note(r),
        color: plot::controller_color(&r.controller),
        legend,
    };
    let mean = base(
        format!(
            "Mean F_z per {window} window, {} controller, mean and 95 % CI over {} episodes \
             (fig:mean_analysis_{short})",
            r.controller, r.episodes
        ),
        "mean F_z in the window (N)",
        r.windows
            .iter()
            .map(|w| point(w, w.mean_fz_n, w.mean_fz_ci95_n))
            .collect(),
        // The force rises and settles: the lower right stays clear.
        SeriesLabelPosition::LowerRight,
    );
    let std = base(
        format!(
            "2σ(F_z) per {window} window, {} controller, mean and 95 % CI over {} episodes \
             (fig:std_analysis_{short})",
            r.controller, r.episodes
        ),
        "2σ(F_z) in the window (N)",
        r.windows
            .iter()
            .map(|w| point(w, w.mean_two_sigma_fz_n, w.mean_two_sigma_fz_ci95_n))
            .collect(),
        // The spread peaks at contact and decays, and the episode count runs along the top: the
        // middle right stays clear.
        SeriesLabelPosition::MiddleRight,
    );
    let mut written = Vec::new();
    for (name, fig) in [("mean_fz", &mean), ("std_fz", &std)] {
        let png = dir.join(format!("{name}.png"));
        let svg = dir.join(format!("{name}.svg"));
        plot::save_figure(fig, &png, &svg)?;
        written.extend([png, svg]);
    }
    Ok(written)
}

/// From the first window's start to the last one's end.
fn full_range(r: &Report) -> Range<f64> {
    match (r.windows.first(), r.windows.last()) {
        (Some(a), Some(b)) => a.t_start_s..b.t_end_s,
        _ => r.t0_s..r.t0_s + 1.0,
    }
}

fn zoom_range(full: &Range<f64>, zoom: Zoom) -> (Range<f64>, String) {
    match zoom {
        Zoom::Last(s) => (
            (full.end - s).max(full.start)..full.end,
            format!("last {s:.0} s"),
        ),
        Zoom::First(s) => (
            full.start..(full.start + s).min(full.end),
            format!("first {s:.0} s after the motion starts"),
        ),
    }
}

/// The lines under the panels: what the band is, and whether the episode count drops.
fn note(r: &Report) -> [String; 2] {
    let n = r.episodes;
    let first = format!(
        "Band: 95 % confidence interval of the mean over episodes (Student's t). \
         Criterion (3): all four changes below η_th = {:.4} N in 2 consecutive windows.",
        r.eta_th
    );
    let min = r.windows.iter().map(|w| w.episodes).min().unwrap_or(n);
    let second = match r.windows.iter().find(|w| w.episodes < n) {
        Some(w) => format!(
            "Grey, right axis: episodes in the window, {n} down to {min} from t = {:.1} s on; an \
             attempt that ended ({}) leaves the later windows.",
            w.t_start_s,
            if r.collection_full {
                "inserted"
            } else {
                "inserted, or stopped at convergence: collected without --full"
            }
        ),
        None => format!("All {n} episodes cover every window."),
    };
    [first, second]
}

/// One window's value in a figure.
#[derive(Debug, Clone, Copy)]
struct Point {
    /// The window's centre, s.
    t: f64,
    value: f64,
    /// Half-width of the 95 % confidence interval.
    ci95: f64,
    /// Episodes that cover the window.
    episodes: f64,
}

/// One figure.
struct BandFigure {
    title: String,
    y_label: &'static str,
    points: Vec<Point>,
    converged_s: Option<f64>,
    full: Range<f64>,
    zoom: Range<f64>,
    zoom_caption: String,
    note: [String; 2],
    color: RGBColor,
    legend: SeriesLabelPosition,
}

impl Figure for BandFigure {
    fn size(&self) -> (u32, u32) {
        (1600, 720)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        line_width: u32,
    ) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let body = root.titled(&self.title, (FONT, 24))?;
        let height = body.dim_in_pixel().1;
        let (charts, footer) = body.split_vertically(height.saturating_sub(56));
        for (k, line) in self.note.iter().enumerate() {
            footer.draw(&Text::new(
                line.as_str(),
                (20, 4 + 24 * k as i32),
                (FONT, 18),
            ))?;
        }
        let panels = charts.split_evenly((1, 2));
        self.panel(&panels[0], "whole run", self.full.clone(), true, line_width)?;
        self.panel(
            &panels[1],
            &self.zoom_caption,
            self.zoom.clone(),
            false,
            line_width,
        )
    }
}

impl BandFigure {
    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        caption: &str,
        t: Range<f64>,
        with_zero: bool,
        line_width: u32,
    ) -> DrawResult<DB> {
        let inside: Vec<Point> = self
            .points
            .iter()
            .copied()
            .filter(|p| p.t >= t.start && p.t <= t.end)
            .collect();
        let values = inside
            .iter()
            .flat_map(|p| [p.value - p.ci95, p.value + p.ci95])
            .chain(with_zero.then_some(0.0));
        let y = plot::span(values, 0.05);
        let most = self.points.iter().map(|p| p.episodes).fold(1.0, f64::max);
        let mut chart = ChartBuilder::on(area)
            .caption(caption, (FONT, 22))
            .margin(15)
            .x_label_area_size(55)
            .y_label_area_size(85)
            .right_y_label_area_size(75)
            .build_cartesian_2d(t.clone(), y.clone())?
            .set_secondary_coord(t.clone(), 0.0..1.05 * most);
        chart
            .configure_mesh()
            .x_desc("t from the attempt's start (s)")
            .y_desc(self.y_label)
            .label_style((FONT, 18))
            .axis_desc_style((FONT, 20))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let grey = RGBColor(150, 150, 150);
        chart
            .configure_secondary_axes()
            .y_desc("episodes in the window")
            .label_style((FONT, 18).into_font().color(&grey))
            .axis_desc_style((FONT, 20).into_font().color(&grey))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()?;
        // Drawn first, thin and grey: the count explains the statistic, it is not one.
        chart
            .draw_secondary_series(LineSeries::new(
                inside.iter().map(|p| (p.t, p.episodes)),
                grey.stroke_width(line_width),
            ))?
            .label("episodes in the window (right axis)")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 30, y)], grey.stroke_width(2))
            });
        let color = self.color;
        if inside.len() > 1 {
            let band: Vec<(f64, f64)> = inside
                .iter()
                .map(|p| (p.t, p.value + p.ci95))
                .chain(inside.iter().rev().map(|p| (p.t, p.value - p.ci95)))
                .collect();
            chart
                .draw_series([Polygon::new(band, color.mix(0.25).filled())])?
                .label("95 % confidence interval")
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 30, y + 6)], color.mix(0.25).filled())
                });
        }
        chart
            .draw_series(LineSeries::new(
                inside.iter().map(|p| (p.t, p.value)),
                color.stroke_width(line_width + 1),
            ))?
            .label("mean over episodes")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 30, y)], color.stroke_width(3))
            });
        // Markers show where the windows are, while there are few enough to tell apart.
        if inside.len() <= 120 {
            chart.draw_series(
                inside
                    .iter()
                    .map(|p| Circle::new((p.t, p.value), 3, color.filled())),
            )?;
        }
        if let Some(tc) = self.converged_s.filter(|tc| t.contains(tc)) {
            let red = RGBColor(0xd6, 0x27, 0x28);
            chart
                .draw_series(DashedLineSeries::new(
                    [(tc, y.start), (tc, y.end)],
                    10,
                    6,
                    red.stroke_width(line_width + 1),
                ))?
                .label(format!("converged, criterion (3): {tc:.2} s"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 30, y)], red.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .position(self.legend.clone())
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .legend_area_size(45)
            .label_font((FONT, 18))
            .draw()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zooms_stay_inside_the_run() {
        let full = 0.5..30.5;
        assert_eq!(zoom_range(&full, Zoom::Last(15.0)).0, 15.5..30.5);
        assert_eq!(zoom_range(&full, Zoom::First(15.0)).0, 0.5..15.5);
        let short = 0.5..10.5;
        assert_eq!(zoom_range(&short, Zoom::Last(15.0)).0, short);
        assert_eq!(zoom_range(&short, Zoom::First(15.0)).0, short);
    }
}
