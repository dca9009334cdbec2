//! The force-bound sweep's figure: each checked attempt's peak against its bound (log-log, the
//! diagonal is the bound itself), and the distribution of peak / bound per controller.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{DrawResult, FONT, Figure, controller_color};
use crate::formats::sweep::{SweepRecord, SweepSummary, Verdict};

/// The sweep's two panels.
pub struct SweepFigure<'a> {
    /// Every attempt.
    pub records: &'a [SweepRecord],
    /// Their counts.
    pub summary: &'a SweepSummary,
}

/// Bins of the ratio histogram over [0, 1.2].
const BINS: usize = 48;
const TOP_RATIO: f64 = 1.2;

impl Figure for SweepFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1600, 750)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        line_width: u32,
    ) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let s = self.summary;
        let title = format!(
            "Force-bound sweep: {} attempts checked, {} violations",
            s.checked, s.violations
        );
        let body = root.titled(&title, (FONT, 28))?;
        let (left, right) = body.split_horizontally(800);
        self.scatter(&left, line_width)?;
        self.histogram(&right, line_width)
    }
}

impl SweepFigure<'_> {
    fn checked(&self) -> impl Iterator<Item = (&SweepRecord, f64, f64)> {
        self.records.iter().filter_map(|r| match r.verdict {
            Verdict::Checked {
                bound_n, peak_n, ..
            } => Some((r, bound_n, peak_n.max(1e-3))),
            _ => None,
        })
    }

    fn scatter<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        line_width: u32,
    ) -> DrawResult<DB> {
        let top = self
            .checked()
            .map(|(_, b, p)| b.max(p))
            .fold(1.0f64, f64::max)
            * 1.5;
        let range = (1e-2..top).log_scale();
        let mut chart = ChartBuilder::on(area)
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(80)
            .build_cartesian_2d(range.clone(), range)?;
        chart
            .configure_mesh()
            .x_desc("bound (N)")
            .y_desc("peak force (N)")
            .label_style((FONT, 18))
            .axis_desc_style((FONT, 22))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        chart
            .draw_series(LineSeries::new(
                [(1e-2, 1e-2), (top, top)],
                BLACK.stroke_width(line_width + 1),
            ))?
            .label("peak = bound")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 30, y)], BLACK.stroke_width(3)));
        for (name, _) in &self.summary.controllers {
            let color = controller_color(name.as_str());
            let points: Vec<(f64, f64)> = self
                .checked()
                .filter(|(r, _, _)| r.controller == *name)
                .map(|(_, b, p)| (b, p))
                .collect();
            chart
                .draw_series(
                    points
                        .iter()
                        .map(|&p| Circle::new(p, 2, color.mix(0.5).filled())),
                )?
                .label(format!("{} ({})", name.as_str(), points.len()))
                .legend(move |(x, y)| Circle::new((x + 15, y), 5, color.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 18))
            .draw()?;
        Ok(())
    }

    fn histogram<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        line_width: u32,
    ) -> DrawResult<DB> {
        let width = TOP_RATIO / BINS as f64;
        let mut counts = Vec::new();
        for (name, _) in &self.summary.controllers {
            let mut bins = vec![0u64; BINS];
            for (r, b, p) in self.checked().filter(|(r, _, _)| r.controller == *name) {
                let _ = r;
                let i = ((p / b) / width).floor().clamp(0.0, (BINS - 1) as f64) as usize;
                bins[i] += 1;
            }
            counts.push((*name, bins));
        }
        let most = counts
            .iter()
            .flat_map(|(_, b)| b.iter())
            .copied()
            .max()
            .unwrap_or(1)
            .max(1);
        let mut chart = ChartBuilder::on(area)
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..TOP_RATIO, 0.0..most as f64 * 1.1)?;
        chart
            .configure_mesh()
            .x_desc("peak / bound")
            .y_desc("attempts")
            .label_style((FONT, 18))
            .axis_desc_style((FONT, 22))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (name, bins) in &counts {
            let color = controller_color(name.as_str());
            let steps: Vec<(f64, f64)> = bins
                .iter()
                .enumerate()
                .flat_map(|(i, &n)| {
                    let x = i as f64 * width;
                    [(x, n as f64), (x + width, n as f64)]
                })
                .collect();
            chart
                .draw_series(LineSeries::new(steps, color.stroke_width(line_width + 1)))?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 30, y)], color.stroke_width(3))
                });
        }
        chart.draw_series(LineSeries::new(
            [(1.0, 0.0), (1.0, most as f64 * 1.1)],
            BLACK.stroke_width(line_width + 1),
        ))?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 18))
            .draw()?;
        Ok(())
    }
}
