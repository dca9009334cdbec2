//! The figures of the experiments, each drawn once as PNG (report, README) and once as SVG
//! (papers), with plotters and an embedded font: [`force`] (the sensed wrench, figure 4),
//! [`convergence`] (figures 5-8), [`importance`] (figure 9), [`paths`] (the corrective paths of
//! insertion trials), [`reliability`] (the calibration of the classifiers' probabilities and of
//! the regressors' intervals), [`creep`] (eq. (2)'s creep against the bounded variant over a long
//! attempt).

pub mod adaptation;
pub mod convergence;
pub mod creep;
mod curves;
pub mod design;
pub mod envelope;
pub mod force;
pub mod importance;
pub mod learning_curve;
pub mod paths;
pub mod reliability;
pub mod shift;
pub mod sweep;

use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

use pih_core::files;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

pub use envelope::Envelope;

use crate::error::LabError;

/// Default pixel size of a figure.
pub const SIZE: (u32, u32) = (1200, 900);
/// The family the embedded DejaVu Sans is registered as.
pub const FONT: &str = "sans-serif";

/// Colours for up to three curves per panel (matplotlib's first three: blue, orange, green),
/// distinguishable by most colour-blind readers.
pub(crate) const AXIS_COLORS: [RGBColor; 3] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x2c, 0xa0, 0x2c),
];

/// Colour of each controller in comparisons; stock in red because its force is the dangerous one,
/// the bounded variant of eq. (2) in purple (matplotlib's fourth).
pub fn controller_color(name: &str) -> RGBColor {
    match name {
        "stock" => RGBColor(0xd6, 0x27, 0x28),
        "linear" => AXIS_COLORS[0],
        "bounded-nonlinear" => RGBColor(0x94, 0x67, 0xbd),
        _ => AXIS_COLORS[2],
    }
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

/// Draws `figure` into `png` and `svg`, each written atomically.
pub fn save_figure(figure: &impl Figure, png: &Path, svg: &Path) -> Result<(), LabError> {
    ensure_font().map_err(|message| LabError::Plot {
        path: png.to_path_buf(),
        message,
    })?;
    let plot_err = |path: &Path, message: String| LabError::Plot {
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
    Ok(files::write_bytes(svg, text.as_bytes())?)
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
