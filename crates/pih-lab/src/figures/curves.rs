//! What the learning and adaptation curves share: a panel of scores against episodes on a log
//! axis, and one score's series on it (x in full colour with circles, y lighter with triangles).

use std::ops::Range;

use plotters::coord::Shift;
use plotters::coord::combinators::LogCoord;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::FONT;

/// A panel's chart: episodes (log) across, a score up.
pub(crate) type CurveChart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<LogCoord<f64>, RangedCoordf64>>;

/// A panel on `area` with episodes from `episodes.start` to `episodes.end` (log axis) and the
/// score's range `y`, its mesh drawn.
pub(crate) fn panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    episodes: Range<f64>,
    y: Range<f64>,
    x_desc: &str,
    y_desc: &str,
) -> Result<CurveChart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = ChartBuilder::on(area)
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(episodes.log_scale(), y)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(6)
        .max_light_lines(1)
        .x_label_formatter(&|v: &f64| format!("{v:.0}"))
        .label_style((FONT, 18))
        .axis_desc_style((FONT, 20))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    Ok(chart)
}

/// The shade of `color` for `axis`: full for x (0), lighter for y.
pub(crate) fn shade(color: RGBColor, axis: usize) -> RGBAColor {
    if axis == 0 {
        color.to_rgba()
    } else {
        color.mix(0.55)
    }
}

/// One score's series (episodes, score) of axis `axis` (0: x, 1: y) in `color`, with its
/// markers and its legend entry `label`.
pub(crate) fn series<DB: DrawingBackend>(
    chart: &mut CurveChart<'_, DB>,
    pts: Vec<(f64, f64)>,
    color: RGBColor,
    axis: usize,
    label: String,
    line_width: u32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let c = shade(color, axis);
    let stroke = c.stroke_width(line_width + 1);
    chart
        .draw_series(LineSeries::new(pts.clone(), stroke))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], stroke));
    if axis == 0 {
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 5, c.filled())))?;
    } else {
        chart.draw_series(pts.iter().map(|&p| TriangleMarker::new(p, 6, c.filled())))?;
    }
    Ok(())
}
