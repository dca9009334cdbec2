//! End-to-end tests of `pih train`, `pih importance` and `pih predict` on a small simulated
//! collection: the files and their fields, the models' sense of direction, determinism, and
//! one-line errors with exit code 2 for bad input and foreign model files.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::common::{assert_png, assert_svg, input_error, json, ok, s, scratch};

/// One small nonlinear collection (it converges within the short attempts), shared by the tests.
pub(crate) fn collection() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = scratch(module_path!(), "collection");
        let config = dir.join("short.toml");
        fs::write(&config, "[trajectory]\nduration = 16.0\n").unwrap();
        let out = dir.join("c");
        ok(&[
            "collect",
            "--controller",
            "nonlinear",
            "--episodes",
            "120",
            "--config",
            s(&config),
            "--out",
            s(&out),
        ]);
        out
    })
}

fn train(out: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "train",
        "--data",
        s(collection()),
        "--out",
        s(out),
        "--restarts",
        "0",
    ];
    args.extend_from_slice(extra);
    ok(&args)
}

#[test]
fn train_writes_the_model_and_metrics_and_is_deterministic() {
    let dir = scratch(module_path!(), "train");
    let text = train(&dir.join("a"), &[]);
    assert!(text.contains("accuracy x"), "{text}");
    let m = json(&dir.join("a/metrics.json"));
    assert_eq!(m["schema_version"], 3);
    // The default chooses per model among 2 kernels x 2 scalings by cross-validation, and
    // says what every candidate scored.
    assert_eq!(m["kernel"], "auto");
    assert!(m["scaling"].is_null());
    let models = m["selection"]["models"].as_array().unwrap();
    assert_eq!(models.len(), 4);
    for (sel, hyper) in models.iter().zip(m["hyper_parameters"].as_array().unwrap()) {
        let cands = sel["candidates"].as_array().unwrap();
        assert_eq!(cands.len(), 4);
        let chosen = &cands[sel["chosen"].as_u64().unwrap() as usize];
        let best = cands
            .iter()
            .filter_map(|c| c["cv_score"].as_f64())
            .fold(f64::INFINITY, f64::min);
        assert!(chosen["cv_score"].as_f64().unwrap() <= best / 0.99, "{sel}");
        assert_eq!(chosen["candidate"]["scaling"], hyper["scaling"], "{sel}");
    }
    assert_eq!(m["controller"], "nonlinear");
    assert_eq!(m["features"], "full");
    assert_eq!(m["split"]["kind"], "holdout");
    let rows = &m["rows"];
    let used = rows["used"].as_u64().unwrap();
    let inserted = rows["excluded_inserted"].as_u64().unwrap();
    assert_eq!(rows["rows"], 120);
    assert!(inserted > 0 && used > 80, "{rows}");
    assert_eq!(
        used,
        m["split"]["n_train"].as_u64().unwrap() + m["split"]["n_test"].as_u64().unwrap()
    );
    for k in [
        "accuracy_x",
        "accuracy_y",
        "direction_accuracy_x",
        "direction_accuracy_y",
    ] {
        assert!(m[k].as_f64().unwrap() > 0.85, "{k}: {m}");
    }
    for k in ["rmse_x_mm", "rmse_y_mm"] {
        // The misalignment is uniform in ±3 mm (std 1.7 mm): the regressors must do far better.
        assert!(m[k].as_f64().unwrap() < 0.8, "{k}: {m}");
    }
    let model = json(&dir.join("a/model.json"));
    assert_eq!(model["schema_version"], 1);
    assert_eq!(model["feature_names"][2], "fz_n");

    // Same data and seed: the same bytes.
    train(&dir.join("b"), &[]);
    assert_eq!(
        fs::read(dir.join("a/model.json")).unwrap(),
        fs::read(dir.join("b/model.json")).unwrap()
    );

    // Reduced features and k-fold cross-validation.
    train(&dir.join("r"), &["--features", "reduced", "--folds", "3"]);
    let r = json(&dir.join("r/metrics.json"));
    assert_eq!(r["split"]["kind"], "k_fold");
    assert_eq!(r["feature_names"].as_array().unwrap().len(), 4);
    assert!(r["scores_std"]["accuracy_x"].as_f64().unwrap() >= 0.0);

    // A fixed kernel and scaling: ARD on quantile-normal features, saved and read back.
    train(
        &dir.join("q"),
        &["--kernel", "ard", "--scaling", "quantile"],
    );
    let q = json(&dir.join("q/metrics.json"));
    assert_eq!(q["kernel"], "ard");
    assert_eq!(q["scaling"], "quantile");
    assert!(q.get("selection").is_none());
    for h in q["hyper_parameters"].as_array().unwrap() {
        assert_eq!(h["scaling"], "quantile");
        assert_eq!(
            h["kernel"]["length_scale"]["per_feature"]
                .as_array()
                .unwrap()
                .len(),
            6
        );
    }
    let qm = json(&dir.join("q/model.json"));
    assert!(
        qm["regressor_x"]["scaler"]["quantiles"]
            .as_array()
            .unwrap()
            .len()
            == 6,
        "{qm}"
    );
    let text = ok(&[
        "predict",
        "--model",
        s(&dir.join("q/model.json")),
        "--wrench",
        "-1,0,-20,0,0.1,0",
        "--json",
    ]);
    let p: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(p["ex_mm"].as_f64().unwrap().is_finite(), "{p}");
}

#[test]
fn predict_points_toward_the_hole() {
    let dir = scratch(module_path!(), "predict");
    train(&dir.join("m"), &[]);
    let model = dir.join("m/model.json");
    // A settled signature from the collection with the peg well on +x and -y of the hole.
    let table = fs::read_to_string(collection().join("signatures.csv")).unwrap();
    let row = table
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .find(|f| {
            let (ex, ey): (f64, f64) = (f[1].parse().unwrap(), f[2].parse().unwrap());
            f[10] == "false" && ex > 1.5 && ey < -1.5
        })
        .expect("a row with ex > 1.5 mm and ey < -1.5 mm");
    let wrench = row[3..9].join(",");
    let out = ok(&[
        "predict",
        "--model",
        s(&model),
        "--wrench",
        &wrench,
        "--json",
    ]);
    let p: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(p["p_ex_positive"].as_f64().unwrap() > 0.5, "{p}");
    assert!(p["p_ey_positive"].as_f64().unwrap() < 0.5, "{p}");
    assert_eq!(p["correct_x"], "-");
    assert_eq!(p["correct_y"], "+");
    assert!(
        p["ex_mm"].as_f64().unwrap() > 0.5 && p["ey_mm"].as_f64().unwrap() < -0.5,
        "{p}"
    );
    let text = ok(&["predict", "--model", s(&model), "--wrench", &wrench]);
    assert!(
        text.contains("move -x") && text.contains("move +y"),
        "{text}"
    );

    // Bad wrench, missing file, another schema version, a mangled feature list.
    let e = input_error(&["predict", "--model", s(&model), "--wrench", "1,2,3"]);
    assert!(
        e.contains("--wrench") && e.contains("six finite numbers"),
        "{e}"
    );
    let e = input_error(&[
        "predict",
        "--model",
        "/nonexistent/model.json",
        "--wrench",
        &wrench,
    ]);
    assert!(e.contains("cannot read the model file"), "{e}");
    let text = fs::read_to_string(&model).unwrap();
    let old = dir.join("old.json");
    fs::write(
        &old,
        text.replacen("\"schema_version\": 1", "\"schema_version\": 7", 1),
    )
    .unwrap();
    let e = input_error(&["predict", "--model", s(&old), "--wrench", &wrench]);
    assert!(e.contains("schema_version"), "{e}");
    let short = dir.join("short.json");
    fs::write(&short, text.replacen("\"mz_nm\"", "\"fz_n\"", 1)).unwrap();
    let e = input_error(&["predict", "--model", s(&short), "--wrench", &wrench]);
    assert!(e.contains("feature_names"), "{e}");
}

#[test]
fn importance_ranks_the_lateral_wrench_first() {
    let dir = scratch(module_path!(), "importance");
    let out = dir.join("i");
    ok(&[
        "importance",
        "--data",
        s(collection()),
        "--out",
        s(&out),
        "--trees",
        "50",
    ]);
    let r = json(&out.join("importance.json"));
    let top = |axis: &str| -> Vec<String> {
        r[format!("ranking_{axis}")].as_array().unwrap()[..2]
            .iter()
            .map(|v| v.as_str().unwrap().to_string())
            .collect()
    };
    // The sign of ex shows in fx and my; that of ey in fy and mx (the moment of a lateral push
    // at the tip, about the sensor above it).
    let mut x = top("x");
    x.sort();
    assert_eq!(x, ["fx_n", "my_nm"], "{r}");
    let mut y = top("y");
    y.sort();
    assert_eq!(y, ["fy_n", "mx_nm"], "{r}");
    let sum: f64 = r["features"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["x_mean"].as_f64().unwrap())
        .sum();
    assert!((sum - 1.0).abs() < 1e-9, "{sum}");
    assert_png(&out.join("importance.png"));
    assert_svg(&out.join("importance.svg"));

    let e = input_error(&["importance", "--data", s(&dir), "--out", s(&out)]);
    assert!(
        e.contains("signatures.csv") && e.contains("cannot read"),
        "{e}"
    );
}

#[test]
fn bad_train_flags_are_one_line_usage_errors() {
    let dir = scratch(module_path!(), "flags");
    let c = s(collection());
    let o = s(&dir);
    let e = input_error(&["train", "--data", c, "--out", o, "--test-fraction", "1.5"]);
    assert!(e.contains("--test-fraction") && e.contains("(0, 1)"), "{e}");
    let e = input_error(&["train", "--data", c, "--out", o, "--folds", "1"]);
    assert!(e.contains("--folds"), "{e}");
    let e = input_error(&["train", "--data", c, "--out", o, "--features", "half"]);
    assert!(e.contains("full") && e.contains("reduced"), "{e}");
}

#[test]
fn train_adapts_from_a_prior_model_and_the_adaptation_curve_runs() {
    let dir = scratch(module_path!(), "prior");
    train(&dir.join("p"), &[]);
    let prior = dir.join("p/model.json");
    // Another cell: more friction, an arm softer along y.
    let other = dir.join("other.toml");
    fs::write(
        &other,
        "[trajectory]\nduration = 16.0\n[contact]\nfriction = 0.3\n\
         [realism.robot]\nstiffness_ratio = [1.0, 0.8, 1.0]\n",
    )
    .unwrap();
    let target = dir.join("target");
    ok(&[
        "collect",
        "--controller",
        "nonlinear",
        "--episodes",
        "40",
        "--config",
        s(&other),
        "--out",
        s(&target),
    ]);
    let adapted = dir.join("a");
    let text = ok(&[
        "train",
        "--data",
        s(&target),
        "--prior-model",
        s(&prior),
        "--kernel",
        "isotropic",
        "--restarts",
        "0",
        "--out",
        s(&adapted),
    ]);
    assert!(
        text.contains("adapted from") && text.contains("the prior alone"),
        "{text}"
    );
    let m = json(&adapted.join("metrics.json"));
    assert_eq!(m["prior"]["model"], s(&prior));
    assert!(m["prior"]["n_train"].as_u64().unwrap() > 50, "{m}");
    assert!(
        m["prior"]["scores"]["rmse_x_mm"]
            .as_f64()
            .unwrap()
            .is_finite()
    );
    // The adapted file carries its prior, whole, and is version 2; the prior's file stays 1.
    let model = json(&adapted.join("model.json"));
    assert_eq!(model["schema_version"], 2);
    assert_eq!(model["prior"], json(&prior));
    assert_eq!(json(&prior)["schema_version"], 1);
    // Its models take the six wrench features and the prior's two predictions.
    assert_eq!(
        model["regressor_x"]["x_train_scaled"]["n_cols"].as_u64(),
        Some(8)
    );
    let p: serde_json::Value = serde_json::from_str(&ok(&[
        "predict",
        "--model",
        s(&adapted.join("model.json")),
        "--wrench",
        "-1,0,-20,0,0.1,0",
        "--json",
    ]))
    .unwrap();
    assert!(p["ex_mm"].as_f64().unwrap().is_finite(), "{p}");

    // A prior of another feature set, and a missing one: one-line input errors.
    train(
        &dir.join("r"),
        &["--features", "reduced", "--kernel", "isotropic"],
    );
    let e = input_error(&[
        "train",
        "--data",
        s(&target),
        "--prior-model",
        s(&dir.join("r/model.json")),
        "--out",
        s(&dir.join("x")),
    ]);
    assert!(e.contains("feature set") && e.contains("--features"), "{e}");
    let e = input_error(&[
        "train",
        "--data",
        s(&target),
        "--prior-model",
        "/nonexistent/model.json",
        "--out",
        s(&dir.join("x")),
    ]);
    assert!(e.contains("cannot read the model file"), "{e}");

    // The adaptation curve, small: two cells given as configuration files.
    let source = dir.join("short.toml");
    fs::write(&source, "[trajectory]\nduration = 16.0\n").unwrap();
    let curve = dir.join("curve");
    let text = ok(&[
        "adaptation-curve",
        "--source",
        s(&source),
        "--target",
        s(&other),
        "--controller",
        "nonlinear",
        "--source-episodes",
        "40",
        "--target-episodes",
        "24",
        "--heldout",
        "12",
        "--sizes",
        "12,24",
        "--repeats",
        "1",
        "--out",
        s(&curve),
    ]);
    assert!(
        text.contains("prior alone") && text.contains("24 episodes, adapted"),
        "{text}"
    );
    let r = json(&curve.join("adaptation.json"));
    assert_eq!(r["source"], "short");
    assert_eq!(r["target"], "other");
    assert_eq!(r["points"].as_array().unwrap().len(), 2);
    assert!(r["reference"]["rmse_x_mm"].as_f64().unwrap().is_finite());
    assert_eq!(json(&curve.join("prior/model.json"))["schema_version"], 1);
    assert!(
        fs::read_to_string(curve.join("adaptation.csv"))
            .unwrap()
            .starts_with("model,episodes")
    );
    assert_png(&curve.join("adaptation.png"));
    assert_svg(&curve.join("adaptation.svg"));
    let e = input_error(&[
        "adaptation-curve",
        "--sizes",
        "50,25",
        "--out",
        s(&dir.join("y")),
    ]);
    assert!(e.contains("sizes") && e.contains("increasing"), "{e}");
}
