//! `pih importance`: which wrench components tell the direction of misalignment (paper V-D,
//! figure 9). One random forest per axis classifies the sign of ex (and of ey) from the settled
//! signatures; each feature's importance is its mean decrease in Gini impurity, averaged over
//! the trees with its standard deviation as the error bar.

use std::path::{Path, PathBuf};

use pih_learn::features::FeatureSet;
use pih_learn::forest::{ForestParams, Importances};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;

use crate::cli::ImportanceArgs;
use crate::error::CliError;
use crate::files;
use crate::plot::{self, DrawResult, FONT, Figure};
use crate::signatures::{self, RowCounts};

/// Layout version of `importance.json`.
pub const SCHEMA_VERSION: u32 = 1;

/// One feature's importance for both axes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeatureImportance {
    /// Column name, e.g. `fx_n`.
    pub feature: &'static str,
    /// Mean over the trees of the sign(ex) forest (the per-tree importances sum to 1).
    pub x_mean: f64,
    /// Their standard deviation over the trees.
    pub x_std: f64,
    /// The same for the sign(ey) forest.
    pub y_mean: f64,
    /// Its standard deviation.
    pub y_std: f64,
}

/// `importance.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Layout version, [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Version of the program that wrote it.
    pub program_version: &'static str,
    /// The signature table.
    pub data: String,
    /// Rows used and left out.
    pub rows: RowCounts,
    /// The forests' parameters (both axes).
    pub forest: ForestParams,
    /// Per feature, in the feature set's order.
    pub features: Vec<FeatureImportance>,
    /// Feature names from the most to the least important, for ex and for ey.
    pub ranking_x: Vec<&'static str>,
    /// The same for ey.
    pub ranking_y: Vec<&'static str>,
}

/// Fits the forests on the collection in `data` and returns the report.
pub fn importances(
    data: &Path,
    set: FeatureSet,
    trees: usize,
    seed: u64,
) -> Result<Report, CliError> {
    let d = signatures::read_training(data, set)?;
    let forest = ForestParams {
        n_trees: trees,
        seed,
        ..ForestParams::default()
    };
    let err =
        |e: pih_learn::LearnError| CliError::input(&d.path, format!("cannot fit the forest: {e}"));
    let valid = forest.check().map_err(err)?;
    let sign = |v: &[f64]| v.iter().map(|&e| e > 0.0).collect::<Vec<_>>();
    let (fx, fy) = rayon::join(
        || valid.fit(&d.features, &sign(&d.ex_m)),
        || valid.fit(&d.features, &sign(&d.ey_m)),
    );
    let (ix, iy): (Importances, Importances) = (
        fx.map_err(err)?.importances().clone(),
        fy.map_err(err)?.importances().clone(),
    );
    let names = set.columns();
    let features = names
        .iter()
        .enumerate()
        .map(|(j, &feature)| FeatureImportance {
            feature,
            x_mean: ix.mean[j],
            x_std: ix.std[j],
            y_mean: iy.mean[j],
            y_std: iy.std[j],
        })
        .collect();
    Ok(Report {
        schema_version: SCHEMA_VERSION,
        program_version: env!("CARGO_PKG_VERSION"),
        data: d.path.display().to_string(),
        rows: d.counts,
        forest,
        features,
        ranking_x: ranking(names, &ix.mean),
        ranking_y: ranking(names, &iy.mean),
    })
}

fn ranking(names: &[&'static str], mean: &[f64]) -> Vec<&'static str> {
    let mut order: Vec<usize> = (0..names.len()).collect();
    order.sort_by(|&a, &b| mean[b].total_cmp(&mean[a]).then(a.cmp(&b)));
    order.into_iter().map(|j| names[j]).collect()
}

/// Writes importance.json and the figure into `out`; returns the files written.
pub fn write(out: &Path, report: &Report, title: &str) -> Result<Vec<PathBuf>, CliError> {
    files::create_dir(out)?;
    let json = out.join("importance.json");
    files::write_json(&json, report)?;
    let png = out.join("importance.png");
    let svg = out.join("importance.svg");
    plot::save_figure(
        &ImportanceFigure {
            report,
            title: title.to_string(),
        },
        &png,
        &svg,
    )?;
    Ok(vec![json, png, svg])
}

/// Runs `pih importance`.
pub fn run(args: &ImportanceArgs) -> Result<String, CliError> {
    let report = importances(
        &args.data,
        args.features.set(),
        args.trees as usize,
        args.seed,
    )?;
    let written = write(
        &args.out,
        &report,
        "Feature importance (fig:feature_analysis)",
    )?;
    let mut text = String::new();
    for f in &report.features {
        text.push_str(&format!(
            "{:6} x {:.3} ± {:.3}   y {:.3} ± {:.3}\n",
            f.feature, f.x_mean, f.x_std, f.y_mean, f.y_std
        ));
    }
    for p in written {
        text.push_str(&format!("wrote {}\n", p.display()));
    }
    Ok(text)
}

/// Figure 9: bars of the mean importance per feature, x and y side by side, with ±1 std.
pub struct ImportanceFigure<'a> {
    /// The data.
    pub report: &'a Report,
    /// The title line.
    pub title: String,
}

const X_COLOR: RGBColor = RGBColor(0x1f, 0x77, 0xb4);
const Y_COLOR: RGBColor = RGBColor(0xff, 0x7f, 0x0e);

impl Figure for ImportanceFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1200, 800)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        line_width: u32,
    ) -> DrawResult<DB> {
        draw_bars(root, self, line_width)
    }
}

fn draw_bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &ImportanceFigure,
    line_width: u32,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let body = root.titled(&fig.title, (FONT, 28))?;
    let features = &fig.report.features;
    let n = features.len();
    let top = features
        .iter()
        .map(|f| (f.x_mean + f.x_std).max(f.y_mean + f.y_std))
        .fold(0.0_f64, f64::max)
        .max(0.05)
        * 1.15;
    let mut chart = ChartBuilder::on(&body)
        .margin(20)
        .x_label_area_size(60)
        .margin_bottom(45)
        .y_label_area_size(90)
        .build_cartesian_2d(-0.5..n as f64 - 0.5, 0.0..top)?;
    let names: Vec<String> = features
        .iter()
        .map(|f| f.feature.split('_').next().unwrap_or(f.feature).to_string())
        .collect();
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
        .x_desc("feature of the settled wrench (sensor frame)")
        .y_desc("mean decrease in impurity")
        .label_style((FONT, 20))
        .axis_desc_style((FONT, 22))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let width = 0.36;
    for (axis, color, label) in [
        (0, X_COLOR, "sign(ex) forest"),
        (1, Y_COLOR, "sign(ey) forest"),
    ] {
        let offset = if axis == 0 { -width / 2.0 } else { width / 2.0 };
        let bar = |i: usize, f: &FeatureImportance| {
            let (m, _) = if axis == 0 {
                (f.x_mean, f.x_std)
            } else {
                (f.y_mean, f.y_std)
            };
            let c = i as f64 + offset;
            Rectangle::new(
                [(c - width / 2.0, 0.0), (c + width / 2.0, m)],
                color.mix(0.85).filled(),
            )
        };
        chart
            .draw_series(features.iter().enumerate().map(|(i, f)| bar(i, f)))?
            .label(label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 8), (x + 24, y + 8)], color.filled()));
        // Error bars as plain lines: plotters' ErrorBar marks the mean with a circle, which
        // the bar already shows.
        let stroke = BLACK.stroke_width(line_width + 1);
        for (i, f) in features.iter().enumerate() {
            let (m, s) = if axis == 0 {
                (f.x_mean, f.x_std)
            } else {
                (f.y_mean, f.y_std)
            };
            let c = i as f64 + offset;
            let (lo, hi, cap) = ((m - s).max(0.0), m + s, width / 5.0);
            chart.draw_series([
                PathElement::new(vec![(c, lo), (c, hi)], stroke),
                PathElement::new(vec![(c - cap, hi), (c + cap, hi)], stroke),
                PathElement::new(vec![(c - cap, lo), (c + cap, lo)], stroke),
            ])?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font((FONT, 20))
        .draw()?;
    let note = format!(
        "{} trees per forest, bootstrap, √d features per split; error bars: ±1 standard deviation over the trees; {} episodes",
        fig.report.forest.n_trees, fig.report.rows.used
    );
    root.draw(&Text::new(
        note,
        (20, fig.size().1 as i32 - 30),
        (FONT, 18).into_font().color(&RGBColor(90, 90, 90)),
    ))?;
    Ok(())
}
