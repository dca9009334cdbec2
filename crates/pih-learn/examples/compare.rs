//! The Rust side of `tools/compare_sklearn.py`: reads the synthetic signatures the script wrote
//! (`data.csv`) and its settings (`config.json`), fits the same models as scikit-learn on the same
//! split, and writes what it predicted, the hyper-parameters it found and how long it took as JSON.
//!
//! `cargo run --release -p pih-learn --example compare -- DIR` (DIR holds data.csv and
//! config.json; the result goes to DIR/rust.json).

use std::time::Instant;

use pih_learn::features::{self, FeatureSet};
use pih_learn::forest::ForestParams;
use pih_learn::gpc::{GpcModel, GpcParams};
use pih_learn::gpr::{GprModel, GprParams};
use pih_learn::kernel::{Interval, Rbf, RbfBounds};
use pih_learn::scaling::Scaling;
use pih_learn::search::SearchParams;
use pih_learn::{Matrix, metrics};
use serde::Deserialize;
use serde_json::{Value, json};

#[derive(Deserialize)]
struct Fixed {
    signal_variance: f64,
    length_scales: Vec<f64>,
    #[serde(default)]
    noise_variance: f64,
}

#[derive(Deserialize)]
struct Config {
    fixed_gpr: Fixed,
    fixed_gpc: Fixed,
    n_restarts: usize,
    seed: u64,
    signal_variance_bounds: [f64; 2],
    length_scale_bounds: [f64; 2],
    noise_bounds: [f64; 2],
    forest_trees: usize,
    /// Kernel of the optimised fits: "iso" (one length scale) or "ard" (one per feature); the
    /// search starts from σ_f² = 1, ℓ = 1 and σ_n² = 0.1, as the script's scikit-learn models.
    optimised_kernel: String,
    /// Restart points of the optimised fits per model ("gpc", "gpr"), log-hyper-parameters: when
    /// given, they replace our own random draws, so both sides run L-BFGS from the same points.
    #[serde(default)]
    starts: std::collections::BTreeMap<String, Vec<Vec<f64>>>,
    /// Number of timed repetitions of the optimised fits.
    #[serde(default)]
    repeat: usize,
    /// Optimised θ found by scikit-learn, per model name, to evaluate our likelihood there.
    #[serde(default)]
    sklearn_theta: std::collections::BTreeMap<String, Vec<f64>>,
}

struct Data {
    x_train: Matrix,
    x_test: Matrix,
    /// Per axis (x, y): training and test misalignments, mm.
    e_train: [Vec<f64>; 2],
    e_test: [Vec<f64>; 2],
}

fn read_data(path: &std::path::Path) -> Data {
    let text = std::fs::read_to_string(path).expect("read data.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .filter(|l| !l.is_empty())
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f64>().expect("number"))
                .collect()
        })
        .collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect("column");
    let sel = features::select(&header, &rows, FeatureSet::Full).expect("features");
    assert_eq!(sel.dropped, 0);
    let split = col("split");
    let (mut train, mut test) = (Vec::new(), Vec::new());
    for (i, r) in rows.iter().enumerate() {
        if r[split] == 1.0 {
            test.push(i)
        } else {
            train.push(i)
        }
    }
    let pick = |idx: &[usize], c: usize| idx.iter().map(|&i| rows[i][c]).collect::<Vec<f64>>();
    let (cx, cy) = (col("ex_mm"), col("ey_mm"));
    Data {
        x_train: sel.features.select_rows(&train),
        x_test: sel.features.select_rows(&test),
        e_train: [pick(&train, cx), pick(&train, cy)],
        e_test: [pick(&test, cx), pick(&test, cy)],
    }
}

fn kernel(f: &Fixed) -> Rbf {
    if f.length_scales.len() == 1 {
        Rbf::isotropic(f.signal_variance, f.length_scales[0])
    } else {
        Rbf::per_feature(f.signal_variance, f.length_scales.clone())
    }
}

fn search(cfg: &Config, optimise: bool, model: &str) -> SearchParams {
    match cfg.starts.get(model) {
        Some(starts) => SearchParams {
            optimise,
            n_restarts: 0,
            starts: starts.clone(),
            seed: cfg.seed,
            ..Default::default()
        },
        None => SearchParams {
            optimise,
            n_restarts: cfg.n_restarts,
            seed: cfg.seed,
            ..Default::default()
        },
    }
}

fn bounds(cfg: &Config) -> RbfBounds {
    RbfBounds {
        signal_variance: Interval::new(
            cfg.signal_variance_bounds[0],
            cfg.signal_variance_bounds[1],
        ),
        length_scale: Interval::new(cfg.length_scale_bounds[0], cfg.length_scale_bounds[1]),
    }
}

/// The kernel a fit starts from: the fixed one, or the search's start.
fn start(cfg: &Config, fixed: &Fixed, optimise: bool) -> (Rbf, f64) {
    if !optimise {
        return (kernel(fixed), fixed.noise_variance);
    }
    let k = match cfg.optimised_kernel.as_str() {
        "iso" => Rbf::isotropic(1.0, 1.0),
        "ard" => Rbf::per_feature(1.0, vec![1.0; features::FULL.len()]),
        other => panic!("optimised_kernel {other:?}: iso or ard"),
    };
    (k, 0.1)
}

fn gpr_params(cfg: &Config, optimise: bool, scaling: Scaling) -> GprParams {
    let (kernel, noise_variance) = start(cfg, &cfg.fixed_gpr, optimise);
    GprParams {
        kernel,
        noise_variance,
        kernel_bounds: bounds(cfg),
        noise_bounds: Interval::new(cfg.noise_bounds[0], cfg.noise_bounds[1]),
        normalize_y: true,
        jitter: 1e-10,
        scaling,
        search: search(cfg, optimise, "gpr"),
    }
}

fn gpc_params(cfg: &Config, optimise: bool, scaling: Scaling) -> GpcParams {
    GpcParams {
        kernel: start(cfg, &cfg.fixed_gpc, optimise).0,
        kernel_bounds: bounds(cfg),
        scaling,
        search: search(cfg, optimise, "gpc"),
        ..Default::default()
    }
}

fn theta_gpr(m: &GprModel) -> Vec<f64> {
    let mut t = m.kernel().log_hyper();
    t.push(m.noise_variance().ln());
    t
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    if s.len() % 2 == 1 {
        s[m]
    } else {
        0.5 * (s[m - 1] + s[m])
    }
}

fn secs(t: Instant) -> f64 {
    t.elapsed().as_secs_f64()
}

/// Log marginal likelihood of our implementation at a given θ (a fit without search).
fn gpc_lml_at(cfg: &Config, d: &Data, labels: &[bool], theta: &[f64]) -> f64 {
    let mut p = gpc_params(cfg, true, Scaling::Standard);
    p.search.optimise = false;
    p.kernel = p.kernel.with_log_hyper(theta);
    p.check()
        .unwrap()
        .fit(&d.x_train, labels)
        .unwrap()
        .log_marginal_likelihood()
}

fn gpr_lml_at(cfg: &Config, d: &Data, y: &[f64], theta: &[f64]) -> f64 {
    let mut p = gpr_params(cfg, true, Scaling::Standard);
    p.search.optimise = false;
    let np = p.kernel.n_hyper();
    p.kernel = p.kernel.with_log_hyper(&theta[..np]);
    p.noise_variance = theta[np].exp();
    p.check()
        .unwrap()
        .fit(&d.x_train, y)
        .unwrap()
        .log_marginal_likelihood()
}

fn main() {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).expect("usage: compare DIR"));
    let cfg: Config = serde_json::from_str(
        &std::fs::read_to_string(dir.join("config.json")).expect("config.json"),
    )
    .expect("config");
    let d = read_data(&dir.join("data.csv"));
    let labels_train: [Vec<bool>; 2] =
        [0, 1].map(|a| d.e_train[a].iter().map(|&e| e > 0.0).collect());
    let labels_test: [Vec<bool>; 2] =
        [0, 1].map(|a| d.e_test[a].iter().map(|&e| e > 0.0).collect());
    let mut out = serde_json::Map::new();
    out.insert("threads".into(), json!(rayon::current_num_threads()));
    out.insert("optimised_kernel".into(), json!(cfg.optimised_kernel));

    // Fixed hyper-parameters, x axis: predictions to compare entry by entry.
    let gpr = gpr_params(&cfg, false, Scaling::Standard)
        .check()
        .unwrap()
        .fit(&d.x_train, &d.e_train[0])
        .unwrap();
    let pr = gpr.predict(&d.x_test).unwrap();
    let gpc = gpc_params(&cfg, false, Scaling::Standard)
        .check()
        .unwrap()
        .fit(&d.x_train, &labels_train[0])
        .unwrap();
    let lat = gpc.predict_latent(&d.x_test).unwrap();
    out.insert(
        "fixed".into(),
        json!({
            "gpr_mean": pr.mean, "gpr_variance": pr.variance, "gpr_lml": gpr.log_marginal_likelihood(),
            "gpc_latent_mean": lat.mean, "gpc_latent_variance": lat.variance,
            "gpc_proba": gpc.predict_proba(&d.x_test).unwrap(), "gpc_lml": gpc.log_marginal_likelihood(),
            "gpc_newton_steps": gpc.newton_steps(),
        }),
    );

    // Optimised hyper-parameters, both axes, timed as the training command would run them.
    let axes = ["x", "y"];
    let mut optimised = serde_json::Map::new();
    // Each repetition refits from scratch (the fits are deterministic, so only the times vary);
    // per-model times are kept per repetition and reported as medians.
    let mut totals = Vec::new();
    let mut times: std::collections::BTreeMap<String, Vec<f64>> = Default::default();
    for _ in 0..cfg.repeat.max(1) {
        let mut total = 0.0;
        for (a, name) in axes.iter().enumerate() {
            let t = Instant::now();
            let c: GpcModel = gpc_params(&cfg, true, Scaling::Standard)
                .check()
                .unwrap()
                .fit(&d.x_train, &labels_train[a])
                .unwrap();
            let t_fit_c = secs(t);
            let t = Instant::now();
            let proba = c.predict_proba(&d.x_test).unwrap();
            let pred = c.predict(&d.x_test).unwrap();
            let t_pred_c = secs(t);
            let t = Instant::now();
            let r: GprModel = gpr_params(&cfg, true, Scaling::Standard)
                .check()
                .unwrap()
                .fit(&d.x_train, &d.e_train[a])
                .unwrap();
            let t_fit_r = secs(t);
            let t = Instant::now();
            let rp = r.predict(&d.x_test).unwrap();
            let t_pred_r = secs(t);
            total += t_fit_c + t_pred_c + t_fit_r + t_pred_r;
            for (key, v) in [
                ("gpc_fit", t_fit_c),
                ("gpc_predict", t_pred_c),
                ("gpr_fit", t_fit_r),
                ("gpr_predict", t_pred_r),
            ] {
                times.entry(format!("{name}_{key}")).or_default().push(v);
            }
            let sk_c = cfg.sklearn_theta.get(&format!("gpc_{name}"));
            let sk_r = cfg.sklearn_theta.get(&format!("gpr_{name}"));
            let cs = c.search().unwrap();
            let rs = r.search().unwrap();
            optimised.insert(
            (*name).into(),
            json!({
                "gpc": {
                    "theta": c.kernel().log_hyper(), "lml": c.log_marginal_likelihood(),
                    "accuracy": metrics::accuracy(&pred, &labels_test[a]).unwrap(),
                    "proba": proba, "evaluations": cs.evaluations(),
                    "runs": cs.runs.iter().map(|r| json!({"lml": r.log_marginal_likelihood,
                        "iterations": r.iterations, "evaluations": r.evaluations,
                        "termination": r.termination})).collect::<Vec<Value>>(),

                    "lml_at_sklearn_theta": sk_c.map(|t| gpc_lml_at(&cfg, &d, &labels_train[a], t)),
                },
                "gpr": {
                    "theta": theta_gpr(&r), "lml": r.log_marginal_likelihood(),
                    "rmse_mm": metrics::rmse(&rp.mean, &d.e_test[a]).unwrap(),
                    "mean": rp.mean,
                    "direction_accuracy": metrics::direction_accuracy(&rp.mean, &d.e_test[a]).unwrap(),
                    "evaluations": rs.evaluations(),
                    "runs": rs.runs.iter().map(|r| json!({"lml": r.log_marginal_likelihood,
                        "iterations": r.iterations, "evaluations": r.evaluations,
                        "termination": r.termination})).collect::<Vec<Value>>(),

                    "lml_at_sklearn_theta": sk_r.map(|t| gpr_lml_at(&cfg, &d, &d.e_train[a], t)),
                },
            }),
        );
        }
        totals.push(total);
    }
    for name in axes {
        let o = optimised.get_mut(name).unwrap();
        for model in ["gpc", "gpr"] {
            let m = o.get_mut(model).unwrap().as_object_mut().unwrap();
            m.insert(
                "fit_s".into(),
                json!(median(&times[&format!("{name}_{model}_fit")])),
            );
            m.insert(
                "predict_s".into(),
                json!(median(&times[&format!("{name}_{model}_predict")])),
            );
        }
    }
    out.insert("optimised".into(), Value::Object(optimised));
    out.insert("total_fit_predict_s".into(), json!(median(&totals)));
    out.insert("total_fit_predict_s_per_repeat".into(), json!(totals));

    // Robust scaling on the same split (not timed), to see which scaling serves better.
    let mut robust = serde_json::Map::new();
    for (a, name) in axes.iter().enumerate() {
        let c = gpc_params(&cfg, true, Scaling::Robust)
            .check()
            .unwrap()
            .fit(&d.x_train, &labels_train[a])
            .unwrap();
        let r = gpr_params(&cfg, true, Scaling::Robust)
            .check()
            .unwrap()
            .fit(&d.x_train, &d.e_train[a])
            .unwrap();
        robust.insert(
            (*name).into(),
            json!({
                "accuracy": metrics::accuracy(&c.predict(&d.x_test).unwrap(), &labels_test[a]).unwrap(),
                "rmse_mm": metrics::rmse(&r.predict_mean(&d.x_test).unwrap(), &d.e_test[a]).unwrap(),
            }),
        );
    }
    out.insert("robust_scaling".into(), Value::Object(robust));

    // Forest importances per axis.
    let mut forest = serde_json::Map::new();
    for (a, name) in axes.iter().enumerate() {
        let t = Instant::now();
        let f = ForestParams {
            n_trees: cfg.forest_trees,
            seed: cfg.seed,
            ..Default::default()
        }
        .check()
        .unwrap()
        .fit(&d.x_train, &labels_train[a])
        .unwrap();
        let fit_s = secs(t);
        let acc = metrics::accuracy(&f.predict(&d.x_test).unwrap(), &labels_test[a]).unwrap();
        forest.insert(
            (*name).into(),
            json!({"mean": f.importances().mean, "std": f.importances().std, "accuracy": acc, "fit_s": fit_s}),
        );
    }
    out.insert("forest".into(), Value::Object(forest));

    let path = dir.join("rust.json");
    std::fs::write(
        &path,
        serde_json::to_string_pretty(&Value::Object(out)).unwrap(),
    )
    .expect("write rust.json");
    eprintln!("wrote {}", path.display());
}
