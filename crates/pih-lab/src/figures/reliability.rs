//! Whether the models' uncertainty means what it says: the reliability diagram of the
//! classifiers (observed frequency of ex > 0 against the predicted probability, per bin, with the
//! diagonal of perfect calibration) and the coverage of the regressors' central intervals
//! against their nominal levels.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use pih_core::InvalidParameter;
use pih_learn::calibration::{Coverage, Reliability};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{AXIS_COLORS, DrawResult, FONT, Figure, save_figure};
use crate::error::LabError;

/// `stem` with `.ext` appended (not replacing an extension: `model.v2` gives `model.v2.png`).
fn with_suffix(stem: &Path, ext: &str) -> PathBuf {
    let mut s = OsString::from(stem.as_os_str());
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Draws `figure` into `<out_stem>.png` and `<out_stem>.svg`; returns the two paths.
fn save_both(figure: &impl Figure, out_stem: &Path) -> Result<Vec<PathBuf>, LabError> {
    let png = with_suffix(out_stem, "png");
    let svg = with_suffix(out_stem, "svg");
    save_figure(figure, &png, &svg)?;
    Ok(vec![png, svg])
}

/// Colour of the `i`-th curve: the three axis colours, then purple, brown and grey, repeated
/// after six (`pih train` draws four series, which must not share a colour).
fn color(i: usize) -> RGBColor {
    const MORE: [RGBColor; 3] = [
        RGBColor(0x94, 0x67, 0xbd),
        RGBColor(0x8c, 0x56, 0x4b),
        RGBColor(0x7f, 0x7f, 0x7f),
    ];
    let i = i % (AXIS_COLORS.len() + MORE.len());
    if i < AXIS_COLORS.len() {
        AXIS_COLORS[i]
    } else {
        MORE[i - AXIS_COLORS.len()]
    }
}

/// The reliability diagram: the calibration curves above, the bin counts below.
struct ReliabilityFigure<'a> {
    curves: &'a [(&'a str, &'a Reliability)],
}

impl Figure for ReliabilityFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 1100)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        line_width: u32,
    ) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let n: usize = self
            .curves
            .first()
            .map_or(0, |(_, r)| r.bins.iter().map(|b| b.count).sum());
        let body = root.titled(
            &format!("Reliability of the classifiers' P(e > 0) ({n} test samples)"),
            (FONT, 26),
        )?;
        let height = body.dim_in_pixel().1;
        let (top, bottom) = body.split_vertically(height * 7 / 10);

        let mut chart = ChartBuilder::on(&top)
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
        chart
            .configure_mesh()
            .x_desc("mean predicted probability in the bin")
            .y_desc("observed frequency of e > 0")
            .label_style((FONT, 18))
            .axis_desc_style((FONT, 22))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let grey = RGBColor(120, 120, 120);
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, 0.0), (1.0, 1.0)],
                10,
                6,
                grey.stroke_width(line_width),
            ))?
            .label("perfectly calibrated")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 30, y)], grey.stroke_width(2))
            });
        let most = self
            .curves
            .iter()
            .flat_map(|(_, r)| r.bins.iter().map(|b| b.count))
            .max()
            .unwrap_or(1)
            .max(1) as f64;
        for (i, (name, r)) in self.curves.iter().enumerate() {
            let c = color(i);
            let points: Vec<(f64, f64)> = r
                .bins
                .iter()
                .map(|b| (b.mean_predicted, b.observed_frequency))
                .collect();
            chart
                .draw_series(LineSeries::new(
                    points.clone(),
                    c.stroke_width(line_width + 1),
                ))?
                .label(format!("{name} (ECE {:.3})", r.ece))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 30, y)], c.stroke_width(3))
                });
            // Marker area grows with the bin's share of the samples: radius 3 to 12 pixels.
            chart.draw_series(r.bins.iter().zip(&points).map(|(b, &p)| {
                let radius = 3.0 + 9.0 * (b.count as f64 / most).sqrt();
                Circle::new(p, radius.round() as i32, c.mix(0.8).filled())
            }))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 20))
            .draw()?;

        let mut counts = ChartBuilder::on(&bottom)
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..1.0, 0.0..most * 1.1)?;
        counts
            .configure_mesh()
            .disable_x_mesh()
            .x_desc("predicted probability (bin)")
            .y_label_formatter(&|v| format!("{v:.0}"))
            .y_desc("samples")
            .label_style((FONT, 18))
            .axis_desc_style((FONT, 22))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let k = self.curves.len().max(1) as f64;
        for (i, (_, r)) in self.curves.iter().enumerate() {
            let c = color(i);
            counts.draw_series(r.bins.iter().map(|b| {
                let w = (b.upper - b.lower) / k;
                let x0 = b.lower + i as f64 * w;
                Rectangle::new([(x0, 0.0), (x0 + w, b.count as f64)], c.mix(0.85).filled())
            }))?;
        }
        Ok(())
    }
}

/// Draws the reliability diagram of the classifiers in `curves` (legend name, its bins) into
/// `<out_stem>.png` and `<out_stem>.svg`: observed frequency against mean predicted probability
/// per bin, marker size growing with the bin's count, the diagonal, each curve's ECE in the
/// legend, and the bin counts as a histogram below. Returns the files written.
pub fn reliability_diagram(
    out_stem: &Path,
    curves: &[(&str, &Reliability)],
) -> Result<Vec<PathBuf>, LabError> {
    if curves.is_empty() {
        return Err(
            InvalidParameter::new("curves", "none", "at least one classifier's bins").into(),
        );
    }
    save_both(&ReliabilityFigure { curves }, out_stem)
}

/// Top of the coverage chart's axis: above 1, so that the legend sits over no bar.
const TOP: f64 = 1.25;

/// Observed against nominal coverage, grouped by level.
struct CoverageFigure<'a> {
    models: &'a [(&'a str, &'a [Coverage])],
}

impl CoverageFigure<'_> {
    /// The levels of the first model (every model is drawn at its own levels).
    fn levels(&self) -> Vec<f64> {
        self.models
            .first()
            .map_or_else(Vec::new, |(_, c)| c.iter().map(|c| c.level).collect())
    }
}

impl Figure for CoverageFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 750)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        line_width: u32,
    ) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let body = root.titled(
            "Coverage of the regressors' central predictive intervals",
            (FONT, 26),
        )?;
        let levels = self.levels();
        let n = levels.len().max(1);
        let names: Vec<String> = levels
            .iter()
            .map(|l| format!("{:.0} % interval", 100.0 * l))
            .collect();
        let mut chart = ChartBuilder::on(&body)
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5..n as f64 - 0.5, 0.0..TOP)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&|v| {
                let i = v.round();
                if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
                    names[i as usize].clone()
                } else {
                    String::new()
                }
            })
            .y_labels(7)
            .y_label_formatter(&|v| {
                if *v <= 1.0 {
                    format!("{v:.1}")
                } else {
                    String::new()
                }
            })
            .y_desc("fraction of held-out truths inside")
            .label_style((FONT, 18))
            .axis_desc_style((FONT, 22))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let group = 0.7;
        let width = group / self.models.len().max(1) as f64;
        let stroke = BLACK.stroke_width(line_width + 1);
        for (m, (name, coverage)) in self.models.iter().enumerate() {
            let c = color(m);
            let centre = |j: usize| j as f64 - group / 2.0 + (m as f64 + 0.5) * width;
            chart
                .draw_series(coverage.iter().enumerate().map(|(j, cov)| {
                    let x = centre(j);
                    Rectangle::new(
                        [(x - width / 2.0, 0.0), (x + width / 2.0, cov.observed)],
                        c.mix(0.85).filled(),
                    )
                }))?
                .label(*name)
                .legend(move |(x, y)| Rectangle::new([(x, y - 8), (x + 24, y + 8)], c.filled()));
            // ±2 binomial standard errors about nominal: where chance alone puts the bar.
            for (j, cov) in coverage.iter().enumerate() {
                let x = centre(j);
                let se = 2.0 * cov.standard_error();
                let (lo, hi, cap) = (cov.nominal - se, (cov.nominal + se).min(1.0), width / 5.0);
                chart.draw_series([
                    PathElement::new(vec![(x, lo), (x, hi)], stroke),
                    PathElement::new(vec![(x - cap, hi), (x + cap, hi)], stroke),
                    PathElement::new(vec![(x - cap, lo), (x + cap, lo)], stroke),
                ])?;
            }
        }
        let red = RGBColor(0xd6, 0x27, 0x28);
        chart
            .draw_series(levels.iter().enumerate().map(|(j, &l)| {
                let (a, b) = (j as f64 - group / 2.0 - 0.05, j as f64 + group / 2.0 + 0.05);
                PathElement::new(vec![(a, l), (b, l)], red.stroke_width(line_width + 1))
            }))?
            .label("nominal (whiskers: ±2 binomial s.e.)")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 30, y)], red.stroke_width(3)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 20))
            .draw()?;
        Ok(())
    }
}

/// Draws the interval coverage of the regressors in `models` (legend name, its coverage at each
/// level, e.g. from `pih_learn::calibration::standard_coverage`) into `<out_stem>.png` and
/// `<out_stem>.svg`: one bar of observed coverage per model and level, the nominal level as a
/// line across each group, whiskers of ±2 binomial standard errors about it. Every model must
/// give the same levels. Returns the files written.
pub fn coverage_chart(
    out_stem: &Path,
    models: &[(&str, &[Coverage])],
) -> Result<Vec<PathBuf>, LabError> {
    let Some((_, first)) = models.first() else {
        return Err(
            InvalidParameter::new("models", "none", "at least one regressor's coverage").into(),
        );
    };
    if first.is_empty() {
        return Err(InvalidParameter::new("models[0]", "no levels", "at least one level").into());
    }
    for (name, c) in models {
        let same = c.len() == first.len() && c.iter().zip(*first).all(|(a, b)| a.level == b.level);
        if !same {
            return Err(InvalidParameter::new(
                "models",
                format!("{name} at other levels than {}", models[0].0),
                "the same levels for every regressor",
            )
            .into());
        }
    }
    save_both(&CoverageFigure { models }, out_stem)
}

#[cfg(test)]
mod tests {
    use pih_learn::calibration::{reliability, standard_coverage};

    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("pih-lab-reliability-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn both_figures_are_written_as_png_and_svg() {
        let p: Vec<f64> = (0..200).map(|i| (i as f64 + 0.5) / 200.0).collect();
        // x: calibrated-ish (true when p beats a fixed pattern); y: over-confident.
        let yx: Vec<bool> = p
            .iter()
            .enumerate()
            .map(|(i, &p)| ((i * 37) % 100) as f64 / 100.0 < p)
            .collect();
        let yy: Vec<bool> = p.iter().map(|&p| p > 0.3).collect();
        let rx = reliability(&p, &yx, 10).unwrap();
        let ry = reliability(&p, &yy, 10).unwrap();
        let stem = scratch("reliability.v1");
        let written =
            reliability_diagram(&stem, &[("x classifier", &rx), ("y classifier", &ry)]).unwrap();
        assert_eq!(
            written,
            [scratch("reliability.v1.png"), scratch("reliability.v1.svg")]
        );
        for f in &written {
            assert!(
                std::fs::metadata(f).unwrap().len() > 1000,
                "{}",
                f.display()
            );
        }
        let svg = std::fs::read_to_string(&written[1]).unwrap();
        assert!(svg.contains("ECE"), "the legend names the ECE");

        let mean = vec![0.0; 100];
        let truth: Vec<f64> = (0..100).map(|i| (i as f64 - 49.5) / 25.0).collect();
        let cx = standard_coverage(&mean, &vec![1.0; 100], &truth).unwrap();
        let cy = standard_coverage(&mean, &vec![0.5; 100], &truth).unwrap();
        let stem = scratch("coverage");
        let written = coverage_chart(&stem, &[("x regressor", &cx), ("y regressor", &cy)]).unwrap();
        assert_eq!(written, [scratch("coverage.png"), scratch("coverage.svg")]);
        for f in &written {
            assert!(
                std::fs::metadata(f).unwrap().len() > 1000,
                "{}",
                f.display()
            );
        }
        // No temporary file is left beside them.
        let left: Vec<_> = std::fs::read_dir(stem.parent().unwrap())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| pih_core::files::is_temp_name(&e.file_name().to_string_lossy()))
            .collect();
        assert!(left.is_empty(), "{left:?}");
    }

    #[test]
    fn nothing_to_draw_is_a_one_line_error() {
        let e = reliability_diagram(&scratch("none"), &[]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "curves = none: must be at least one classifier's bins"
        );
        assert!(coverage_chart(&scratch("none"), &[]).is_err());
        let a = standard_coverage(&[0.0], &[1.0], &[0.0]).unwrap();
        let b = vec![a[0].clone()];
        assert!(coverage_chart(&scratch("none"), &[("x", &a), ("y", &b)]).is_err());
    }
}
