//! `index.html` of `pih reproduce`: one self-contained page (no network: styles inline, figures
//! as PNG files beside it, referenced by relative paths) with the paper's tables, ours beside
//! the paper's values, the figures redrawn from our data, the configuration and the version.
//!
//! The page checks itself when it loads: a small inline script counts the figures that decoded
//! and writes the count into `#image-check` (and shows a warning if any failed), which is what
//! the browser test reads.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use pih_learn::features::FeatureSet;
use serde::Deserialize;

use crate::error::LabError;
use crate::results::{InsertionSummary, LearningSummary, Results};

/// The paper's values, for the side-by-side columns.
pub mod paper {
    /// Table I: classification accuracy, [controller][features][axis] (linear, nonlinear; full,
    /// reduced; x, y).
    pub const ACCURACY: [[[f64; 2]; 2]; 2] = [
        [[0.9964, 0.939], [0.9916, 0.949]],
        [[0.9928, 0.92], [0.9916, 0.920]],
    ];
    /// Table II: regression RMSE in mm, same layout.
    pub const RMSE_MM: [[[f64; 2]; 2]; 2] =
        [[[0.59, 0.83], [0.61, 0.67]], [[0.59, 0.92], [0.55, 0.72]]];
    /// Section V-B: time to convergence, s (linear about 25, nonlinear about 9).
    pub const CONVERGED_S: [f64; 2] = [25.0, 9.0];
    /// Section VI-B over 20 trials: success rate and mean corrections (linear, nonlinear).
    pub const INSERTION: [(f64, f64); 2] = [(1.0, 1.2), (0.95, 1.8)];
    /// Section VI-A: the vision estimate is good to about ±3 mm.
    pub const VISION_ERROR_MM: f64 = 3.0;
}

/// A figure on the page.
#[derive(Debug, Clone)]
pub struct FigureRef {
    /// The paper's label, e.g. `fig:mean_analysis_lac`, or ours.
    pub label: String,
    /// PNG path relative to the page.
    pub png: String,
    /// SVG path relative to the page (linked under the figure).
    pub svg: String,
    /// Caption.
    pub caption: String,
}

/// Another reproduction's headline figures (its `results.json`, read back for the fields the
/// page compares), shown in a column beside this one's: the same experiments on another cell.
#[derive(Debug, Clone, Deserialize)]
pub struct Beside {
    /// How the column is headed (the other run's folder).
    #[serde(skip)]
    pub label: String,
    /// Convergence per controller.
    pub convergence: BTreeMap<String, BesideConvergence>,
    /// Tables I and II.
    pub learning: Vec<BesideLearning>,
    /// The insertion runs.
    pub insertion: Vec<BesideInsertion>,
}

/// A controller's convergence in the other run.
#[derive(Debug, Clone, Deserialize)]
pub struct BesideConvergence {
    /// When the force converged, s.
    pub converged_s: Option<f64>,
}

/// A model set's scores in the other run.
#[derive(Debug, Clone, Deserialize)]
pub struct BesideLearning {
    /// Controller of the collection.
    pub controller: String,
    /// Feature set.
    pub features: FeatureSet,
    /// Scores.
    pub scores: BesideScores,
}

/// Accuracy and RMSE (mm).
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct BesideScores {
    /// Accuracy of sign(ex).
    pub accuracy_x: f64,
    /// Accuracy of sign(ey).
    pub accuracy_y: f64,
    /// RMSE of ex, mm.
    pub rmse_x_mm: f64,
    /// RMSE of ey, mm.
    pub rmse_y_mm: f64,
}

/// An insertion run of the other reproduction.
#[derive(Debug, Clone, Deserialize)]
pub struct BesideInsertion {
    /// Controller.
    pub controller: String,
    /// Policy.
    pub policy: String,
    /// Estimator, as reports name it.
    pub estimator: String,
    /// Share inserted.
    pub success_rate: f64,
    /// Mean corrections of the successes.
    pub mean_corrections: Option<f64>,
}

impl Beside {
    /// The `results.json` of the reproduction in `dir`.
    pub fn read(dir: &Path) -> Result<Self, LabError> {
        let path = dir.join("results.json");
        let text = std::fs::read_to_string(&path).map_err(|e| {
            LabError::input(
                &path,
                format!("cannot read: {e} (a `pih reproduce` folder is needed)"),
            )
        })?;
        let mut b: Self = serde_json::from_str(&text).map_err(|e| {
            LabError::input(&path, format!("not a results.json of `pih reproduce`: {e}"))
        })?;
        b.label = dir.file_name().map_or_else(
            || dir.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        Ok(b)
    }

    fn learning(&self, controller: &str, features: FeatureSet) -> Option<BesideScores> {
        self.learning
            .iter()
            .find(|l| l.controller == controller && l.features == features)
            .map(|l| l.scores)
    }

    fn insertion(&self, s: &InsertionSummary) -> Option<&BesideInsertion> {
        self.insertion.iter().find(|b| {
            b.controller == s.controller && b.policy == s.policy && b.estimator == s.estimator
        })
    }
}

/// Everything the page shows.
pub struct Page<'a> {
    /// The headline figures.
    pub results: &'a Results,
    /// Figures per section: `force`, `convergence`, `importance`, `vision`, `insertion`.
    pub figures: &'a [(&'static str, FigureRef)],
    /// The test-bed configuration used, TOML (SI).
    pub config_toml: &'a str,
    /// The command line that made it.
    pub command: &'a str,
    /// Wall time of each stage, s, in the order they finished (stages of two lanes overlap).
    pub timings: &'a [(String, f64)],
    /// Wall time from the start of the run to the page, s.
    pub elapsed_s: f64,
    /// Another run's figures to show beside these (another cell), if any.
    pub beside: Option<&'a Beside>,
}

/// Escapes text for HTML.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".to_string(), |v| format!("{v:.digits$}"))
}

fn pct(v: f64) -> String {
    format!("{:.1} %", 100.0 * v)
}

const STYLE: &str = "body{font-family:DejaVu Sans,Helvetica,Arial,sans-serif;max-width:1100px;\
margin:2em auto;padding:0 1em;color:#222;line-height:1.45}h1{font-size:1.7em}h2{margin-top:2em;\
border-bottom:1px solid #ccc}table{border-collapse:collapse;margin:1em 0}th,td{border:1px solid \
#bbb;padding:.3em .7em;text-align:right}th{background:#f2f2f2}td.l,th.l{text-align:left}\
figure{margin:1.5em 0}figure img{max-width:100%;border:1px solid #ddd}figcaption{font-size:.9em;\
color:#444}pre{background:#f7f7f7;padding:1em;overflow:auto;font-size:.85em}.paper{color:#777}\
.beside{color:#1f5fa0}#image-check.bad{color:#b00;font-weight:bold}.note{font-size:.9em;color:#444}";

const CHECK_SCRIPT: &str = "window.addEventListener('load',function(){var im=document.images,\
ok=0;for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0){ok++;}}var e=\
document.getElementById('image-check');e.setAttribute('data-loaded',ok);e.setAttribute(\
'data-total',im.length);e.textContent=ok+' of '+im.length+' figures loaded';if(ok<im.length)\
{e.className='bad';}});";

/// The page.
pub fn html(page: &Page) -> String {
    let r = page.results;
    let mut h = String::with_capacity(32 * 1024);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>pih reproduce: adaptive compliance controllers</title>\
         <style>{STYLE}</style><script>{CHECK_SCRIPT}</script></head><body>\n\
         <h1>Learning-based peg-in-hole insertion: the paper's experiments on the simulated test bed</h1>\n\
         <p>pih {} · seed {} · {} episodes per collection{} · <span id=\"image-check\">figures not checked</span></p>\n\
         <p class=\"note\">Command: <code>{}</code>. Paper values are in grey beside ours. Every number comes \
         from <code>results.json</code> beside this page; every figure is redrawn from our data.</p>\n",
        escape(r.program_version),
        r.seed,
        r.episodes,
        if r.quick {
            " · <b>--quick</b> (a smoke test: small sets, not the paper's sizes)"
        } else {
            ""
        },
        escape(page.command),
    );
    if let Some(b) = page.beside {
        let _ = writeln!(
            h,
            "<p class=\"note\">In blue beside ours: the same experiments of the run in <code>{}</code> \
             (another cell), from its <code>results.json</code>.</p>",
            escape(&b.label)
        );
    }
    section_force(&mut h, page);
    section_convergence(&mut h, page);
    section_learning(&mut h, page);
    section_vision(&mut h, page);
    section_insertion(&mut h, page);
    let _ = write!(
        h,
        "<h2>Configuration</h2><p>The test bed (SI units; <code>pih config</code> prints the defaults):</p>\
         <pre>{}</pre>",
        escape(page.config_toml)
    );
    h.push_str("<h2>Wall time</h2><table><tr><th class=\"l\">stage</th><th>s</th></tr>");
    for (name, s) in page.timings {
        let _ = write!(
            h,
            "<tr><td class=\"l\">{}</td><td>{s:.1}</td></tr>",
            escape(name)
        );
    }
    let _ = write!(
        h,
        "<tr><th class=\"l\">wall time so far (the vision stage runs beside the force \
         stages)</th><th>{:.1}</th></tr></table>\n</body></html>\n",
        page.elapsed_s
    );
    h
}

fn figures(h: &mut String, page: &Page, section: &str) {
    for (_, f) in page.figures.iter().filter(|(s, _)| *s == section) {
        let _ = writeln!(
            h,
            "<figure><img src=\"{}\" alt=\"{}\" loading=\"eager\"><figcaption>{} \
             <span class=\"paper\">({})</span> · <a href=\"{}\">SVG</a></figcaption></figure>",
            escape(&f.png),
            escape(&f.caption),
            escape(&f.caption),
            escape(&f.label),
            escape(&f.svg),
        );
    }
}

fn section_force(h: &mut String, page: &Page) {
    h.push_str(
        "<h2>Contact force of the three controllers (figure 4)</h2>\
         <table><tr><th class=\"l\">controller</th><th>peak F<sub>z</sub> (N)</th>\
         <th>final F<sub>z</sub> (N)</th><th class=\"l\">peg</th></tr>",
    );
    for f in &page.results.force_comparison {
        let _ = write!(
            h,
            "<tr><td class=\"l\">{}</td><td>{:.1}</td><td>{:.1}</td><td class=\"l\">{}</td></tr>",
            escape(&f.controller),
            f.peak_fz_n,
            f.final_fz_n,
            if f.inserted {
                "inserted"
            } else {
                "on the edge"
            }
        );
    }
    h.push_str(
        "</table><p class=\"note\">The paper: the stock controller's force keeps rising (here \
         until the safety monitor's force limit retracts the peg); both accommodation \
         controllers bound it.</p>",
    );
    figures(h, page, "force");
}

/// The header cell of the other run's column, if there is one.
fn beside_header(page: &Page) -> String {
    page.beside.map_or(String::new(), |b| {
        format!("<th class=\"beside\">{}</th>", escape(&b.label))
    })
}

fn section_convergence(h: &mut String, page: &Page) {
    let _ = write!(
        h,
        "<h2>Convergence of the contact force (section V-B, figures 5-8)</h2>\
         <table><tr><th class=\"l\">controller</th><th>converged at (s)</th>{}<th class=\"paper\">paper (s)</th>\
         <th>mean F<sub>z</sub> there (N)</th><th>η<sub>th</sub> (N)</th><th>episodes</th></tr>",
        beside_header(page)
    );
    for (i, name) in ["linear", "nonlinear"].iter().enumerate() {
        if let Some(c) = page.results.convergence.get(*name) {
            let other = page.beside.map_or(String::new(), |b| {
                let t = b.convergence.get(*name).and_then(|c| c.converged_s);
                format!("<td class=\"beside\">{}</td>", opt(t, 1))
            });
            let _ = write!(
                h,
                "<tr><td class=\"l\">{name}</td><td>{}</td>{other}<td class=\"paper\">≈ {:.0}</td><td>{}</td>\
                 <td>{:.4}</td><td>{}</td></tr>",
                opt(c.converged_s, 1),
                paper::CONVERGED_S[i],
                opt(c.mean_fz_n, 2),
                c.eta_th_n,
                c.episodes
            );
        }
    }
    h.push_str("</table>");
    figures(h, page, "convergence");
}

fn learning_cell(
    rows: &[LearningSummary],
    controller: &str,
    features: FeatureSet,
    pick: impl Fn(&LearningSummary) -> f64,
) -> String {
    rows.iter()
        .find(|r| r.controller == controller && r.features == features)
        .map_or("–".to_string(), |r| format!("{:.4}", pick(r)))
}

fn section_learning(h: &mut String, page: &Page) {
    let rows = &page.results.learning;
    let cols = [
        ("linear", FeatureSet::Full),
        ("linear", FeatureSet::Reduced),
        ("nonlinear", FeatureSet::Full),
        ("nonlinear", FeatureSet::Reduced),
    ];
    let other = beside_header(page);
    let span = if page.beside.is_some() { 6 } else { 4 };
    let header = format!(
        "<tr><th class=\"l\" rowspan=\"2\">axis</th><th colspan=\"{span}\">linear controller</th>\
        <th colspan=\"{span}\">nonlinear controller</th></tr><tr><th>full</th>{other}<th class=\"paper\">paper</th>\
        <th>reduced</th>{other}<th class=\"paper\">paper</th><th>full</th>{other}<th class=\"paper\">paper</th>\
        <th>reduced</th>{other}<th class=\"paper\">paper</th></tr>"
    );
    let table = |h: &mut String,
                 title: &str,
                 paper: &[[[f64; 2]; 2]; 2],
                 pick: &dyn Fn(&LearningSummary, usize) -> f64,
                 pick_other: &dyn Fn(&BesideScores, usize) -> f64| {
        let _ = write!(h, "<h3>{title}</h3><table>{header}");
        for (axis, name) in ["X", "Y"].iter().enumerate() {
            let _ = write!(h, "<tr><td class=\"l\">{name}</td>");
            for (ci, (c, f)) in cols.iter().enumerate() {
                let ours = learning_cell(rows, c, *f, |r| pick(r, axis));
                let p = paper[ci / 2][ci % 2][axis];
                let p = if p.is_nan() {
                    "–".to_string()
                } else {
                    p.to_string()
                };
                let other = page.beside.map_or(String::new(), |b| {
                    let v = b.learning(c, *f).map(|s| pick_other(&s, axis));
                    format!("<td class=\"beside\">{}</td>", opt(v, 4))
                });
                let _ = write!(h, "<td>{ours}</td>{other}<td class=\"paper\">{p}</td>");
            }
            h.push_str("</tr>");
        }
        h.push_str("</table>");
    };
    h.push_str("<h2>Learning the misalignment (section V-C, V-D; Tables I and II)</h2>");
    table(
        h,
        "Table I: accuracy of the GP classifiers of the direction of misalignment (higher is better)",
        &paper::ACCURACY,
        &|r, a| {
            if a == 0 {
                r.scores.accuracy_x
            } else {
                r.scores.accuracy_y
            }
        },
        &|s, a| if a == 0 { s.accuracy_x } else { s.accuracy_y },
    );
    table(
        h,
        "Table II: RMSE of the GP regressors of the misalignment, mm (lower is better)",
        &paper::RMSE_MM,
        &|r, a| {
            if a == 0 {
                r.scores.rmse_x_mm
            } else {
                r.scores.rmse_y_mm
            }
        },
        &|s, a| if a == 0 { s.rmse_x_mm } else { s.rmse_y_mm },
    );
    table(
        h,
        "Beyond the paper: direction accuracy of the regressors (sign of the predicted mean)",
        &[[[f64::NAN; 2]; 2]; 2],
        &|r, a| {
            if a == 0 {
                r.scores.direction_accuracy_x
            } else {
                r.scores.direction_accuracy_y
            }
        },
        &|_, _| f64::NAN,
    );
    if let Some(r) = rows.first() {
        let _ = write!(
            h,
            "<p class=\"note\">Held-out test split, stratified by the signs of ex and ey: {} train, {} test rows \
             ({} episodes that inserted left out: they carry no settled signature).</p>",
            r.n_train, r.n_test, r.rows.excluded_inserted
        );
    }
    h.push_str(
        "<h3>Feature importance (figure 9)</h3><table><tr><th class=\"l\">controller</th>\
        <th class=\"l\">sign(ex): most to least important</th><th class=\"l\">sign(ey)</th></tr>",
    );
    for (c, imp) in &page.results.importance {
        let _ = write!(
            h,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
            escape(c),
            imp.ranking_x.join(" &gt; "),
            imp.ranking_y.join(" &gt; ")
        );
    }
    h.push_str("</table><p class=\"note\">The paper: fx, fy, mx, my important; fz and mz not.</p>");
    figures(h, page, "importance");
}

fn section_vision(h: &mut String, page: &Page) {
    let v = &page.results.vision;
    let _ = write!(
        h,
        "<h2>Vision: hole detection in RGB-D images (section VI-A)</h2>\
         <p>Segmenter trained on {} generated images annotated in labelme's format; each evaluation \
         set has {} held-out images (the hard set has more distractors).</p>\
         <table><tr><th class=\"l\">set</th><th class=\"l\">method</th><th>detection rate</th>\
         <th>false positives / image</th><th>median error (mm)</th><th>95th pct (mm)</th><th>max (mm)</th></tr>",
        v.train_images, v.eval_images
    );
    for (set, methods) in &v.sets {
        for (m, r) in methods {
            let _ = write!(
                h,
                "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{:.3}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                escape(set),
                escape(m),
                pct(r.detection_rate),
                r.false_positives_per_image,
                opt(r.error_median_mm, 2),
                opt(r.error_p95_mm, 2),
                opt(r.error_max_mm, 2)
            );
        }
    }
    let _ = write!(
        h,
        "</table><p class=\"note\">The paper relies on errors within about ±{:.0} mm and found \
         template matching and Hough circles gave false positives.</p>",
        paper::VISION_ERROR_MM
    );
    figures(h, page, "vision");
}

fn insertion_row(h: &mut String, s: &InsertionSummary, beside: Option<&Beside>) {
    let paper = match s.controller.as_str() {
        "linear" if s.policy == "classifier" => Some(paper::INSERTION[0]),
        "nonlinear" if s.policy == "classifier" => Some(paper::INSERTION[1]),
        _ => None,
    };
    let other = beside.map(|b| match b.insertion(s) {
        Some(o) => (pct(o.success_rate), opt(o.mean_corrections, 2)),
        None => ("–".to_string(), "–".to_string()),
    });
    let _ = write!(
        h,
        "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{}</td>\
         <td>{} – {}</td>{}<td class=\"paper\">{}</td><td>{}</td>{}<td class=\"paper\">{}</td><td>{}</td><td>{:.1}</td></tr>",
        escape(&s.controller),
        escape(&s.policy),
        escape(&s.estimator),
        s.trials,
        pct(s.success_rate),
        pct(s.success_ci95[0]),
        pct(s.success_ci95[1]),
        other.as_ref().map_or(String::new(), |o| format!(
            "<td class=\"beside\">{}</td>",
            o.0
        )),
        paper.map_or("–".into(), |p| pct(p.0)),
        opt(s.mean_corrections, 2),
        other.as_ref().map_or(String::new(), |o| format!(
            "<td class=\"beside\">{}</td>",
            o.1
        )),
        paper.map_or("–".into(), |p| format!("{:.1}", p.1)),
        opt(s.mean_time_to_insertion_s, 1),
        s.peak_force_max_n
    );
}

fn section_insertion(h: &mut String, page: &Page) {
    let other = beside_header(page);
    let _ = write!(
        h,
        "<h2>Insertion with the learned policy (section VI-B)</h2>\
         <table><tr><th class=\"l\">controller</th><th class=\"l\">policy</th><th class=\"l\">estimator</th>\
         <th>trials</th><th>success</th><th>95 % interval</th>{other}<th class=\"paper\">paper</th>\
         <th>corrections / success</th>{other}<th class=\"paper\">paper</th><th>time to insert (s)</th>\
         <th>peak force (N)</th></tr>",
    );
    for s in &page.results.insertion {
        insertion_row(h, s, page.beside);
    }
    h.push_str(
        "</table><p class=\"note\">Paper: 20 trials per controller with the classifier policy. \
         The regression policy (moves by the GP regressor's predicted offset) is beyond the paper.</p>",
    );
    figures(h, page, "insertion");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup() {
        assert_eq!(
            escape("a<b & \"c\" 'd'>"),
            "a&lt;b &amp; &quot;c&quot; &#39;d&#39;&gt;"
        );
    }
}
