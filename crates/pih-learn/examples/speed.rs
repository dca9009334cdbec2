//! The Rust side of `tools/compare_sklearn.py --speed`: on the training rows of the split the
//! script wrote (standardised, as both sides fit them), times
//!
//! - one evaluation of the log marginal likelihood with its gradient at fixed hyper-parameters,
//!   GPR and GPC (Laplace, mode from zero as scikit-learn's default, and warm-started from the
//!   previous mode as our search does), isotropic and ARD, median of `--evals` calls;
//! - the end-to-end fit (search + final factorisation) of the x-axis GPR and GPC from the default
//!   start (σ_f² = 1, ℓ = 1, σ_n² = 0.1), with 0 and 2 random restarts, isotropic and ARD,
//!   median of `--repeat` fits.
//!
//! Run it with `RAYON_NUM_THREADS=1` for one thread (the script does).
//! `cargo run --release -p pih-learn --example speed -- DIR [--evals N] [--repeat N]` (DIR holds
//! data.csv with the script's `split` column; the result goes to DIR/rust_speed.json).

use std::time::Instant;

use pih_learn::features::{self, FeatureSet};
use pih_learn::gpc::{self, GpcParams};
use pih_learn::gpr::{self, GprParams};
use pih_learn::kernel::{KernelKind, Rbf};
use pih_learn::scaling::Scaling;
use pih_learn::search::SearchParams;
use serde_json::json;

/// Fixed hyper-parameters of the evaluations: the script's `fixed_gpr` and `fixed_gpc`.
const GPR_SV: f64 = 1.5;
const GPR_LS: [f64; 6] = [1.2, 1.5, 3.0, 2.0, 1.0, 4.0];
const GPR_NOISE: f64 = 0.05;
const GPC_SV: f64 = 4.0;
const GPC_LS: [f64; 6] = [1.5, 2.0, 3.0, 2.5, 1.2, 4.0];

/// One evaluation: θ in, log marginal likelihood out, gradient written.
type Eval<'a> = dyn FnMut(&[f64], &mut [f64]) -> Option<f64> + 'a;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .map_or(default, |i| args[i + 1].parse().expect("a count"))
}

fn main() {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).expect("usage: speed DIR"));
    let (evals, repeat) = (arg("--evals", 20), arg("--repeat", 3));
    let text = std::fs::read_to_string(dir.join("data.csv")).expect("read data.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect("column");
    let sel = features::select(&header, &rows, FeatureSet::Full).expect("features");
    let (split, cx) = (col("split"), col("ex_mm"));
    let train: Vec<usize> = (0..rows.len()).filter(|&i| rows[i][split] == 0.0).collect();
    let x = sel.features.select_rows(&train);
    let ex_mm: Vec<f64> = train.iter().map(|&i| rows[i][cx]).collect();
    let labels: Vec<bool> = ex_mm.iter().map(|&e| e > 0.0).collect();
    // As the fits see them: standardised inputs; targets standardised (normalize_y).
    let z = Scaling::Standard
        .fit(&x)
        .expect("scaler")
        .transform(&x)
        .expect("scaled");
    let n = ex_mm.len() as f64;
    let mean = ex_mm.iter().sum::<f64>() / n;
    let std = (ex_mm.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
    let y: Vec<f64> = ex_mm.iter().map(|v| (v - mean) / std).collect();

    let time_evals = |f: &mut Eval, theta: &[f64]| {
        let mut g = vec![0.0; theta.len()];
        let lml = f(theta, &mut g).expect("defined");
        let times: Vec<f64> = (0..evals)
            .map(|_| {
                let t = Instant::now();
                f(theta, &mut g).expect("defined");
                t.elapsed().as_secs_f64()
            })
            .collect();
        (median(times), lml)
    };
    let mut per_eval = serde_json::Map::new();
    for kind in [KernelKind::Isotropic, KernelKind::Ard] {
        let name = if kind == KernelKind::Ard {
            "ard"
        } else {
            "iso"
        };
        let (kr, kc) = match kind {
            KernelKind::Isotropic => (
                Rbf::isotropic(GPR_SV, GPR_LS[0]),
                Rbf::isotropic(GPC_SV, GPC_LS[0]),
            ),
            KernelKind::Ard => (
                Rbf::per_feature(GPR_SV, GPR_LS.to_vec()),
                Rbf::per_feature(GPC_SV, GPC_LS.to_vec()),
            ),
        };
        let mut theta = kr.log_hyper();
        theta.push(GPR_NOISE.ln());
        let mut f = gpr::lml_evaluator(&kr, &z, &y, 1e-10);
        let (gpr_s, gpr_lml) = time_evals(&mut f, &theta);
        let mut f = gpc::lml_evaluator(&kc, &z, &labels, false);
        let (gpc_cold, gpc_lml) = time_evals(&mut f, &kc.log_hyper());
        let mut f = gpc::lml_evaluator(&kc, &z, &labels, true);
        let (gpc_warm, _) = time_evals(&mut f, &kc.log_hyper());
        println!(
            "{name}: GPR {:.1} ms, GPC {:.1} ms (warm-started mode {:.1} ms) per evaluation",
            gpr_s * 1e3,
            gpc_cold * 1e3,
            gpc_warm * 1e3
        );
        per_eval.insert(
            name.into(),
            json!({"gpr_s": gpr_s, "gpc_s": gpc_cold, "gpc_warm_s": gpc_warm,
                "gpr_lml": gpr_lml, "gpc_lml": gpc_lml}),
        );
    }

    let mut fits = Vec::new();
    for kind in [KernelKind::Isotropic, KernelKind::Ard] {
        let name = if kind == KernelKind::Ard {
            "ard"
        } else {
            "iso"
        };
        for restarts in [0usize, 2] {
            let search = SearchParams {
                n_restarts: restarts,
                seed: 0,
                ..SearchParams::default()
            };
            let pr = GprParams {
                kernel: kind.initial(6),
                scaling: Scaling::None,
                search: search.clone(),
                ..GprParams::default()
            }
            .check()
            .expect("params");
            let pc = GpcParams {
                kernel: kind.initial(6),
                scaling: Scaling::None,
                search,
                ..GpcParams::default()
            }
            .check()
            .expect("params");
            let (mut tr, mut tc) = (Vec::new(), Vec::new());
            let (mut er, mut ec, mut lr, mut lc) = (0, 0, 0.0, 0.0);
            for _ in 0..repeat {
                let t = Instant::now();
                let m = pr.fit(&z, &ex_mm).expect("gpr fit");
                tr.push(t.elapsed().as_secs_f64());
                er = m.search().expect("searched").evaluations();
                lr = m.log_marginal_likelihood();
                let t = Instant::now();
                let m = pc.fit(&z, &labels).expect("gpc fit");
                tc.push(t.elapsed().as_secs_f64());
                ec = m.search().expect("searched").evaluations();
                lc = m.log_marginal_likelihood();
            }
            let (tr, tc) = (median(tr), median(tc));
            println!(
                "{name}, {restarts} restarts: GPR fit {tr:.2} s ({er} evaluations), GPC fit {tc:.2} s ({ec})"
            );
            fits.push(json!({
                "kernel": name, "restarts": restarts,
                "gpr_fit_s": tr, "gpr_evaluations": er, "gpr_lml": lr,
                "gpc_fit_s": tc, "gpc_evaluations": ec, "gpc_lml": lc,
            }));
        }
    }
    let out = json!({
        "n_train": train.len(),
        "threads": rayon::current_num_threads(),
        "evals": evals,
        "repeat": repeat,
        "per_evaluation": per_eval,
        "fits": fits,
    });
    let path = dir.join("rust_speed.json");
    std::fs::write(&path, serde_json::to_string_pretty(&out).unwrap()).expect("write");
    println!("wrote {}", path.display());
}
