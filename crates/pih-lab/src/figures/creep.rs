//! `creep.png`/`creep.svg`: F_z (N, 1 s means) against t (s) over a long attempt of eq. (2) and
//! of its bounded variant, with eq. (2)'s predicted creep, f_sat, f_stop and the bounded
//! variant's stated bound.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{DrawResult, FONT, Figure, controller_color, span};

/// The curves and levels of the figure; forces in N, times in s from the start of the attempt.
pub struct CreepFigure<'a> {
    /// Title above the chart.
    pub title: String,
    /// Eq. (2)'s window means, (t, F_z).
    pub nonlinear: &'a [(f64, f64)],
    /// The bounded variant's window means, (t, F_z).
    pub bounded: &'a [(f64, f64)],
    /// Eq. (2)'s predicted force, (t, F_z).
    pub predicted: &'a [(f64, f64)],
    /// Eq. (2)'s f_sat.
    pub f_sat: f64,
    /// The bounded variant's f_stop.
    pub f_stop: f64,
    /// The bounded variant's stated bound.
    pub bound: f64,
}

/// Dark red for the bound: the level nothing may pass.
const BOUND_COLOR: RGBColor = RGBColor(0xd6, 0x27, 0x28);
/// Grey for reference levels and the prediction.
const GREY: RGBColor = RGBColor(0x55, 0x55, 0x55);

impl Figure for CreepFigure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        line_width: u32,
    ) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let body = root.titled(&self.title, (FONT, 26))?;
        let all = || {
            self.nonlinear
                .iter()
                .chain(self.bounded)
                .chain(self.predicted)
        };
        let t = span(all().map(|p| p.0).chain([0.0]), 0.0);
        // From just below f_sat to just above the highest curve or the bound: the creep is a few
        // tenths of a newton, which a range from zero would flatten.
        let top = all()
            .map(|p| p.1)
            .chain([self.bound])
            .filter(|v| v.is_finite())
            .fold(f64::NEG_INFINITY, f64::max);
        let y = span([self.f_sat - 1.0, top].into_iter(), 0.08);
        let (t0, t1) = (t.start, t.end);
        let mut chart = ChartBuilder::on(&body)
            .margin(15)
            .x_label_area_size(55)
            .y_label_area_size(85)
            .build_cartesian_2d(t, y)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc("F_z, 1 s mean (N)")
            .label_style((FONT, 18))
            .axis_desc_style((FONT, 22))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let level =
            |value: f64, style: ShapeStyle| LineSeries::new([(t0, value), (t1, value)], style);
        chart
            .draw_series(level(self.bound, BOUND_COLOR.stroke_width(line_width + 1)))?
            .label(format!("bounded variant's bound, {:.2} N", self.bound))
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 30, y)], BOUND_COLOR.stroke_width(3))
            });
        let dashed = |points: Vec<(f64, f64)>, color: RGBColor| {
            DashedLineSeries::new(points, 8, 6, color.stroke_width(line_width))
        };
        chart
            .draw_series(dashed(
                vec![(t0, self.f_stop), (t1, self.f_stop)],
                BOUND_COLOR,
            ))?
            .label(format!("f_stop, {:.2} N", self.f_stop))
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 30, y)], BOUND_COLOR.stroke_width(1))
            });
        chart
            .draw_series(dashed(vec![(t0, self.f_sat), (t1, self.f_sat)], GREY))?
            .label(format!("f_sat, {:.2} N", self.f_sat))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 30, y)], GREY.stroke_width(1)));
        chart
            .draw_series(dashed(self.predicted.to_vec(), BLACK))?
            .label("eq. (2) predicted: f_sat + ln(1 + K_a K_s v t)/K_a")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 30, y)], BLACK.stroke_width(2)));
        for (name, points) in [
            ("nonlinear, eq. (2)", self.nonlinear),
            ("bounded-nonlinear", self.bounded),
        ] {
            let color = controller_color(name.split(',').next().unwrap_or(name));
            chart
                .draw_series(LineSeries::new(
                    points.iter().copied(),
                    color.stroke_width(line_width + 1),
                ))?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 30, y)], color.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .legend_area_size(45)
            .label_font((FONT, 20))
            .draw()?;
        Ok(())
    }
}
