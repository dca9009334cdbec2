//! The adaptation curve: held-out accuracy (left) and RMSE (right) of models of the target
//! cell against the target episodes they learned from, from scratch and adapted from the prior,
//! x and y; the prior alone and the reference (every target episode) as horizontal lines.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::curves::{panel, series, shade};
use super::{AXIS_COLORS, DrawResult, FONT, Figure, span};
use crate::adapt::{AdaptPoint, AdaptReport};
use crate::train::Scores;

/// The adaptation-curve figure.
pub struct AdaptationFigure<'a> {
    /// The data.
    pub report: &'a AdaptReport,
}

/// A value of the scores, and its name.
type Metric = (fn(&Scores) -> f64, &'static str);
/// Which model of a point.
type Pick = fn(&AdaptPoint) -> Option<Scores>;

impl Figure for AdaptationFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1400, 650)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        line_width: u32,
    ) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let r = self.report;
        let title = format!(
            "Adapting a model of {} to {} ({} controller; held-out: {} signatures of {})",
            r.source, r.target, r.controller, r.heldout_rows, r.target
        );
        let body = root.titled(&title, (FONT, 24))?;
        let (left, right) = body.split_horizontally(body.dim_in_pixel().0 / 2);
        let sizes = r.points.iter().map(|q| q.episodes as f64);
        let lo = sizes.clone().fold(f64::INFINITY, f64::min).max(1.0);
        let hi = sizes.fold(1.0_f64, f64::max).max(lo * 2.0);
        let x_range = lo / 1.2..hi * 1.2;
        let accuracy: [Metric; 2] = [(|s| s.accuracy_x, "x"), (|s| s.accuracy_y, "y")];
        let rmse: [Metric; 2] = [(|s| s.rmse_x_mm, "x"), (|s| s.rmse_y_mm, "y")];
        let models: [(Pick, &str, RGBColor); 2] = [
            (|q| q.scratch, "from scratch", AXIS_COLORS[0]),
            (|q| q.adapted, "adapted", AXIS_COLORS[2]),
        ];
        for (area, metrics, label, is_accuracy) in [
            (&left, accuracy, "accuracy of the sign classifiers", true),
            (&right, rmse, "RMSE of the regressors, mm", false),
        ] {
            let values: Vec<f64> = r
                .points
                .iter()
                .flat_map(|q| [q.scratch, q.adapted])
                .flatten()
                .chain([r.prior, r.reference])
                .flat_map(|s| metrics.map(|(f, _)| f(&s)))
                .collect();
            let y_range = if is_accuracy {
                let low = values.iter().copied().fold(1.0_f64, f64::min);
                (low - 0.02).max(0.0)..1.005
            } else {
                let s = span(values.iter().copied(), 0.05);
                0.0..s.end
            };
            let mut chart = panel(
                area,
                x_range.clone(),
                y_range,
                "target episodes (log)",
                label,
            )?;
            for (axis, (f, axis_name)) in metrics.iter().enumerate() {
                for (pick, name, color) in models {
                    let pts: Vec<(f64, f64)> = r
                        .points
                        .iter()
                        .filter_map(|q| pick(q).map(|s| (q.episodes as f64, f(&s))))
                        .collect();
                    let label = format!("{name}, {axis_name}");
                    series(&mut chart, pts, color, axis, label, line_width)?;
                }
                for (scores, name, color) in [
                    (
                        r.reference,
                        format!("{} target episodes", r.reference_episodes),
                        BLACK,
                    ),
                    (r.prior, "prior alone".to_string(), AXIS_COLORS[1]),
                ] {
                    let v = f(&scores);
                    let stroke = shade(color, axis).stroke_width(line_width);
                    chart
                        .draw_series(DashedLineSeries::new(
                            [(lo / 1.2, v), (hi * 1.2, v)],
                            8,
                            6,
                            stroke,
                        ))?
                        .label(format!("{name}, {axis_name}"))
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], stroke));
                }
            }
            chart
                .configure_series_labels()
                .position(if is_accuracy {
                    SeriesLabelPosition::LowerRight
                } else {
                    SeriesLabelPosition::UpperRight
                })
                .label_font((FONT, 16))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()?;
        }
        Ok(())
    }
}
