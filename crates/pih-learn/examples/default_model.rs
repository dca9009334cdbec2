//! The Rust side of `tools/compare_sklearn.py --grid`: fits `pih train`'s default model (per
//! model the best of isotropic and ARD kernels on standard and quantile-normal features, by
//! 5-fold cross-validation on the training rows, no random restarts) on the split the script
//! wrote, and reports its test accuracy and RMSE.
//!
//! `cargo run --release -p pih-learn --example default_model -- DIR` (DIR holds data.csv with
//! the script's `split` column; the result goes to DIR/rust_default.json).

use std::time::Instant;

use pih_learn::features::{self, FeatureSet};
use pih_learn::selection::{self, SelectionParams};
use pih_learn::{Matrix, MisalignmentParams, metrics};
use serde_json::json;

fn main() {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).expect("usage: default_model DIR"));
    let text = std::fs::read_to_string(dir.join("data.csv")).expect("read data.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect("column");
    let sel = features::select(&header, &rows, FeatureSet::Full).expect("features");
    let (split, cx, cy) = (col("split"), col("ex_mm"), col("ey_mm"));
    let (train, test): (Vec<usize>, Vec<usize>) =
        (0..rows.len()).partition(|&i| rows[i][split] == 0.0);
    let pick = |idx: &[usize], c: usize| idx.iter().map(|&i| rows[i][c] * 1e-3).collect::<Vec<_>>();
    let x_train: Matrix = sel.features.select_rows(&train);
    let x_test = sel.features.select_rows(&test);

    let mut base = MisalignmentParams::default();
    base.classifier.search.n_restarts = 0;
    base.regressor.search.n_restarts = 0;
    base.regressor.search.seed = 1;
    let t = Instant::now();
    let (model, report) = selection::fit_selected(
        &base,
        &SelectionParams::default(),
        &x_train,
        &pick(&train, cx),
        &pick(&train, cy),
    )
    .expect("fit");
    let fit_s = t.elapsed().as_secs_f64();
    let pred = model.predict(&x_test).expect("predict");
    let mut out = serde_json::Map::new();
    for (axis, (name, c)) in [("x", cx), ("y", cy)].into_iter().enumerate() {
        let truth: Vec<f64> = test.iter().map(|&i| rows[i][c]).collect();
        let sign: Vec<bool> = truth.iter().map(|&e| e > 0.0).collect();
        let label: Vec<bool> = pred.iter().map(|p| p.p_positive[axis] > 0.5).collect();
        let mean: Vec<f64> = pred.iter().map(|p| p.mean_m[axis] * 1e3).collect();
        out.insert(
            name.into(),
            json!({
                "accuracy": metrics::accuracy(&label, &sign).unwrap(),
                "rmse_mm": metrics::rmse(&mean, &truth).unwrap(),
            }),
        );
    }
    let chosen: Vec<_> = report
        .models
        .iter()
        .map(|m| json!({"model": m.model, "chosen": m.candidates[m.chosen].candidate}))
        .collect();
    out.insert("chosen".into(), json!(chosen));
    out.insert("fit_s".into(), json!(fit_s));
    out.insert("threads".into(), json!(rayon::current_num_threads()));
    let path = dir.join("rust_default.json");
    std::fs::write(&path, serde_json::to_string_pretty(&out).unwrap()).expect("write");
    println!("wrote {}", path.display());
}
