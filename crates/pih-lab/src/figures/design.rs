//! The figures of a design ([`crate::design`]): every evaluated point's time per insertion
//! against its peak force, with the Pareto front and the force limit; and the chosen point's
//! sensed force magnitude over a few verification attempts.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{DrawResult, FONT, Figure, controller_color, span};
use crate::design::{DesignPoint, DesignReport, Evaluation};

/// Time per insertion (s) against peak force (N), log-log, per controller and search.
pub struct ParetoFigure<'a> {
    /// The design.
    pub report: &'a DesignReport,
}

/// The points not dominated in (peak force, time per insertion), by increasing force.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut sorted: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(f, t)| f.is_finite() && t.is_finite())
        .collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut front: Vec<(f64, f64)> = Vec::new();
    for p in sorted {
        if front.last().is_none_or(|l| p.1 < l.1) {
            front.push(p);
        }
    }
    front
}

fn xy(e: &Evaluation) -> (f64, f64) {
    (
        e.peak_force_n.clamp(0.1, 1e4),
        e.objective().clamp(0.1, 1e5),
    )
}

impl Figure for ParetoFigure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        line_width: u32,
    ) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let r = self.report;
        let all: Vec<&Evaluation> = r
            .searches
            .iter()
            .flat_map(|s| s.grid.iter().chain(&s.bayes))
            .filter(|e| e.peak_force_n.is_finite())
            .collect();
        let xs = span(
            all.iter()
                .map(|e| xy(e).0.ln())
                .chain([r.params.max_force_n.ln()]),
            0.05,
        );
        let ys = span(all.iter().map(|e| xy(e).1.ln()), 0.05);
        let title = format!(
            "Design: time per insertion against peak force (limit {} N)",
            r.params.max_force_n
        );
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 28))
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(90)
            .build_cartesian_2d(
                (xs.start.exp()..xs.end.exp()).log_scale(),
                (ys.start.exp()..ys.end.exp()).log_scale(),
            )?;
        chart
            .configure_mesh()
            .x_desc("peak force over the attempts (N)")
            .y_desc("time per successful insertion (s)")
            .label_style((FONT, 18))
            .axis_desc_style((FONT, 22))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let (y0, y1) = (ys.start.exp(), ys.end.exp());
        let limit = r.params.max_force_n;
        chart
            .draw_series(LineSeries::new(
                [(limit, y0), (limit, y1)],
                RED.stroke_width(line_width + 1),
            ))?
            .label(format!("force limit {limit} N"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 30, y)], RED.stroke_width(3)));
        for s in &r.searches {
            let name = s.space.controller.as_str();
            let color = controller_color(name);
            let grid: Vec<(f64, f64)> = s.grid.iter().map(xy).collect();
            chart
                .draw_series(
                    grid.iter()
                        .map(|&p| Circle::new(p, 4, color.mix(0.6).stroke_width(line_width))),
                )?
                .label(format!("{name}: grid ({})", grid.len()))
                .legend(move |(x, y)| Circle::new((x + 15, y), 5, color.stroke_width(2)));
            let bayes: Vec<(f64, f64)> = s.bayes.iter().map(xy).collect();
            chart
                .draw_series(bayes.iter().map(|&p| Circle::new(p, 4, color.filled())))?
                .label(format!("{name}: Bayesian optimisation ({})", bayes.len()))
                .legend(move |(x, y)| Circle::new((x + 15, y), 5, color.filled()));
            let d = xy(&s.defaults);
            chart
                .draw_series([TriangleMarker::new(d, 10, color.filled())])?
                .label(format!("{name}: the configuration's defaults"))
                .legend(move |(x, y)| TriangleMarker::new((x + 15, y), 6, color.filled()));
        }
        let points: Vec<(f64, f64)> = all.iter().map(|e| xy(e)).collect();
        let front = pareto_front(&points);
        chart
            .draw_series(LineSeries::new(
                front.clone(),
                BLACK.mix(0.7).stroke_width(line_width + 1),
            ))?
            .label(format!("Pareto front ({} points)", front.len()))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 30, y)], BLACK.stroke_width(3)));
        if let Some(v) = &r.verified {
            let p = xy(v);
            chart
                .draw_series([Cross::new(p, 12, BLACK.stroke_width(line_width + 2))])?
                .label("chosen, verified")
                .legend(|(x, y)| Cross::new((x + 15, y), 7, BLACK.stroke_width(3)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 16))
            .draw()?;
        Ok(())
    }
}

/// The chosen point's sensed force magnitude against time from the start of the approach.
pub struct TracesFigure<'a> {
    /// The point.
    pub point: &'a DesignPoint,
    /// `[t_s, |f|_n]` per control cycle, one series per attempt.
    pub traces: &'a [Vec<[f64; 2]>],
    /// The force limit, N.
    pub max_force_n: f64,
}

impl Figure for TracesFigure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        line_width: u32,
    ) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let ts = span(self.traces.iter().flatten().map(|p| p[0]), 0.02);
        let fs = span(
            self.traces
                .iter()
                .flatten()
                .map(|p| p[1])
                .chain([0.0, self.max_force_n]),
            0.05,
        );
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("Chosen design: {}", self.point.describe()),
                (FONT, 24),
            )
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(80)
            .build_cartesian_2d(ts.clone(), fs)?;
        chart
            .configure_mesh()
            .x_desc("time from the start of the approach (s)")
            .y_desc("sensed force magnitude |F| (N)")
            .label_style((FONT, 18))
            .axis_desc_style((FONT, 22))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let limit = self.max_force_n;
        chart
            .draw_series(LineSeries::new(
                [(ts.start, limit), (ts.end, limit)],
                RED.stroke_width(line_width + 1),
            ))?
            .label(format!("force limit {limit} N"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 30, y)], RED.stroke_width(3)));
        let colors = [
            super::AXIS_COLORS[0],
            super::AXIS_COLORS[1],
            super::AXIS_COLORS[2],
            RGBColor(0x94, 0x67, 0xbd),
            RGBColor(0x8c, 0x56, 0x4b),
        ];
        for (i, t) in self.traces.iter().enumerate() {
            let color = colors[i % colors.len()];
            chart
                .draw_series(LineSeries::new(
                    t.iter().filter(|p| p[1].is_finite()).map(|p| (p[0], p[1])),
                    color.stroke_width(line_width),
                ))?
                .label(format!("attempt {}", i + 1))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 30, y)], color.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 16))
            .draw()?;
        Ok(())
    }
}

/// Each controller across approach speeds: time to the first settled force, time to insertion
/// and peak force against the speed (mm/s), one panel each.
pub struct SpeedsFigure<'a> {
    /// The evaluations, controller by controller.
    pub evals: &'a [Evaluation],
    /// The force limit, N.
    pub max_force_n: f64,
}

impl Figure for SpeedsFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1800, 650)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        line_width: u32,
    ) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let body = root.titled(
            "Linear against nonlinear across approach speeds (configured gains)",
            (FONT, 26),
        )?;
        let panels = body.split_evenly((1, 3));
        type Get = fn(&Evaluation) -> Option<f64>;
        let quantities: [(&str, Get); 3] = [
            ("time to the first settled force (s)", |e| {
                e.mean_time_to_convergence_s
            }),
            ("time to insertion (s)", |e| e.mean_time_to_insertion_s),
            ("peak force (N)", |e| {
                e.peak_force_n.is_finite().then_some(e.peak_force_n)
            }),
        ];
        let xs = span(self.evals.iter().map(|e| e.point.speed_m_s * 1e3), 0.05);
        let mut names: Vec<&str> = self
            .evals
            .iter()
            .map(|e| e.point.controller.as_str())
            .collect();
        names.dedup();
        for (area, (label, get)) in panels.iter().zip(quantities) {
            let mut ys: Vec<f64> = self.evals.iter().filter_map(get).collect();
            if label.starts_with("peak") {
                ys.push(self.max_force_n);
            }
            ys.push(0.0);
            let yr = span(ys.into_iter(), 0.05);
            let mut chart = ChartBuilder::on(area)
                .margin(20)
                .x_label_area_size(50)
                .y_label_area_size(70)
                .build_cartesian_2d(xs.clone(), yr)?;
            chart
                .configure_mesh()
                .x_desc("approach speed (mm/s)")
                .y_desc(label)
                .label_style((FONT, 16))
                .axis_desc_style((FONT, 18))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()?;
            if label.starts_with("peak") {
                let l = self.max_force_n;
                chart
                    .draw_series(LineSeries::new(
                        [(xs.start, l), (xs.end, l)],
                        RED.stroke_width(line_width + 1),
                    ))?
                    .label(format!("force limit {l} N"))
                    .legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 30, y)], RED.stroke_width(3))
                    });
            }
            for name in &names {
                let color = controller_color(name);
                let pts: Vec<(f64, f64)> = self
                    .evals
                    .iter()
                    .filter(|e| e.point.controller.as_str() == *name)
                    .filter_map(|e| get(e).map(|y| (e.point.speed_m_s * 1e3, y)))
                    .collect();
                chart
                    .draw_series(LineSeries::new(
                        pts.clone(),
                        color.stroke_width(line_width + 1),
                    ))?
                    .label(name.to_string())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 30, y)], color.stroke_width(3))
                    });
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))?;
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.9))
                .border_style(BLACK)
                .label_font((FONT, 16))
                .draw()?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pareto_front_keeps_the_undominated_points() {
        let p = [
            (5.0, 10.0),
            (3.0, 20.0),
            (4.0, 25.0),
            (8.0, 5.0),
            (9.0, 6.0),
        ];
        assert_eq!(pareto_front(&p), vec![(3.0, 20.0), (5.0, 10.0), (8.0, 5.0)]);
    }
}
