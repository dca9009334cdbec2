//! The learning curve: held-out accuracy (left) and RMSE (right) of the misalignment models
//! against the episodes collected, random against active, x and y; log episode axis.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::curves::{panel, series};
use super::{AXIS_COLORS, DrawResult, FONT, Figure, span};
use crate::curve::{CurvePoint, CurveReport};
use crate::train::Scores;

/// The learning-curve figure.
pub struct LearningCurveFigure<'a> {
    /// The data.
    pub report: &'a CurveReport,
}

/// A value of the scores, and its name.
type Metric = (fn(&Scores) -> f64, &'static str);

impl Figure for LearningCurveFigure<'_> {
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
            "Learning curve ({} controller; held-out: {} settled of {} episodes, seed {})",
            r.controller, r.heldout_rows, r.heldout_episodes, r.heldout_seed
        );
        let body = root.titled(&title, (FONT, 24))?;
        let (left, right) = body.split_horizontally(body.dim_in_pixel().0 / 2);
        let sizes = r.points.iter().map(|q| q.episodes as f64);
        let lo = sizes.clone().fold(f64::INFINITY, f64::min).max(1.0);
        let hi = sizes.fold(1.0_f64, f64::max).max(lo * 2.0);
        let x_range = lo / 1.2..hi * 1.2;
        let accuracy: [Metric; 2] = [(|s| s.accuracy_x, "x"), (|s| s.accuracy_y, "y")];
        let rmse: [Metric; 2] = [(|s| s.rmse_x_mm, "x"), (|s| s.rmse_y_mm, "y")];
        for (area, metrics, label, is_accuracy) in [
            (&left, accuracy, "accuracy of the sign classifiers", true),
            (&right, rmse, "RMSE of the regressors, mm", false),
        ] {
            let values: Vec<f64> = r
                .points
                .iter()
                .filter_map(|q| q.scores)
                .flat_map(|s| metrics.map(|(f, _)| f(&s)))
                .collect();
            let y_range = if is_accuracy {
                let low = values.iter().copied().fold(1.0_f64, f64::min);
                (low - 0.02).max(0.0)..1.005
            } else {
                let s = span(values.iter().copied(), 0.05);
                s.start.max(0.0)..s.end
            };
            let mut chart = panel(
                area,
                x_range.clone(),
                y_range,
                "episodes collected (log)",
                label,
            )?;
            for (collection, color) in [("random", AXIS_COLORS[0]), ("active", AXIS_COLORS[2])] {
                for (axis, (f, axis_name)) in metrics.iter().enumerate() {
                    let pts: Vec<(f64, f64)> = r
                        .points
                        .iter()
                        .filter(|q: &&CurvePoint| q.collection == collection)
                        .filter_map(|q| q.scores.map(|s| (q.episodes as f64, f(&s))))
                        .collect();
                    let label = format!("{collection}, {axis_name}");
                    series(&mut chart, pts, color, axis, label, line_width)?;
                }
            }
            chart
                .configure_series_labels()
                .position(if is_accuracy {
                    SeriesLabelPosition::LowerRight
                } else {
                    SeriesLabelPosition::UpperRight
                })
                .label_font((FONT, 18))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()?;
        }
        Ok(())
    }
}
