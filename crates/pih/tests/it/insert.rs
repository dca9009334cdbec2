//! End-to-end tests of `pih insert`: the files it writes and their fields, byte-identical reports
//! for any thread count, and one-line errors with exit code 2 for a missing or damaged model file
//! and bad flags.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

use nalgebra::Vector2;
use pih_control::{ControllerName, SignatureParams, record_signature};
use pih_core::Validate;
use pih_learn::search::SearchParams;
use pih_learn::{Matrix, MisalignmentParams};
use pih_sim::{TestBedConfig, controller, plan_episode, start_episode};

use crate::common::{input_error, json, pih, read, s, scratch, stderr, stdout};

/// A models folder with a model.json fitted on 80 simulated nonlinear-controller signatures.
pub fn models() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let cfg = TestBedConfig::default().check().unwrap();
        let signature = SignatureParams::default().check().unwrap();
        let (mut rows, mut ex, mut ey) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..80 {
            let plan = plan_episode(5, i, Vector2::new(0.003, 0.003));
            let nonlinear = controller(&cfg, ControllerName::Nonlinear);
            let ep = start_episode(&cfg, nonlinear, &plan.scenario, plan.sensor_seed).unwrap();
            let sig = record_signature(ep, &signature, |_| {}).unwrap();
            if sig.converged_at.is_some() && !sig.outcome.inserted {
                rows.push(std::array::from_fn::<f64, 6, _>(|c| sig.wrench[c]));
                ex.push(plan.scenario.misalignment.x);
                ey.push(plan.scenario.misalignment.y);
            }
        }
        let mut p = MisalignmentParams::default();
        p.classifier.search = SearchParams {
            n_restarts: 0,
            ..SearchParams::default()
        };
        p.regressor.search = p.classifier.search.clone();
        let model = p
            .check()
            .unwrap()
            .fit(&Matrix::from_rows(&rows).unwrap(), &ex, &ey)
            .unwrap();
        let dir = scratch(module_path!(), "models");
        fs::write(
            dir.join("model.json"),
            serde_json::to_string(&model).unwrap(),
        )
        .unwrap();
        dir
    })
}

fn insert(out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "insert",
        "--controller",
        "nonlinear",
        "--trials",
        "4",
        "--models",
        s(models()),
        "--out",
        s(out),
        "--estimator",
        "noisy",
    ];
    args.extend_from_slice(extra);
    pih(&args)
}

#[test]
fn writes_the_report_the_run_and_the_paths() {
    let dir = scratch(module_path!(), "files");
    let out = dir.join("run");
    let o = insert(
        &out,
        &["--policy", "regression", "--sigma-mm", "1.5", "--seed", "3"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = stdout(&o);
    assert!(
        stdout.contains("insert nonlinear regression with noisy(sigma=1.5mm)"),
        "{stdout}"
    );
    for f in ["insert.json", "run.json", "paths.png", "paths.svg"] {
        assert!(fs::metadata(out.join(f)).unwrap().len() > 100, "{f}");
    }
    let r = json(&out.join("insert.json"));
    assert_eq!(r["schema_version"], 1);
    assert_eq!(r["controller"], "nonlinear");
    assert_eq!(r["policy"], "regression");
    assert_eq!(r["estimator"], "noisy(sigma=1.5mm)");
    assert_eq!(r["trials"], 4);
    let ci = r["success_ci95"].as_array().unwrap();
    assert!(ci[0].as_f64().unwrap() <= r["success_rate"].as_f64().unwrap());
    let records = r["records"].as_array().unwrap();
    assert_eq!(records.len(), 4);
    for (i, t) in records.iter().enumerate() {
        assert_eq!(t["trial"], i as u64);
        let path = t["path_mm"].as_array().unwrap();
        assert_eq!(path.len(), t["corrections"].as_u64().unwrap() as usize + 1);
        assert_eq!(path[0], t["initial_misalignment_mm"]);
        assert!(t["peak_force_n"].as_f64().unwrap() > 0.0);
    }
    let run = json(&out.join("run.json"));
    assert_eq!(run["config_units"], "SI");
    assert_eq!(run["policy"]["kind"], "regression");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_report_does_not_depend_on_threads() {
    let dir = scratch(module_path!(), "threads");
    let (a, b) = (dir.join("one"), dir.join("two"));
    assert!(insert(&a, &["--threads", "1"]).status.success());
    assert!(insert(&b, &["--threads", "2"]).status.success());
    assert_eq!(read(&a.join("insert.json")), read(&b.join("insert.json")));
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_models_and_flags_are_one_line_errors_with_exit_code_2() {
    let dir = scratch(module_path!(), "errors");
    let missing = dir.join("nothing");
    let err = input_error(&[
        "insert",
        "--controller",
        "linear",
        "--trials",
        "2",
        "--models",
        s(&missing),
        "--out",
        s(&dir.join("o")),
        "--estimator",
        "noisy",
    ]);
    assert!(err.contains("model.json"), "{err}");

    let corrupt = dir.join("corrupt");
    fs::create_dir_all(&corrupt).unwrap();
    fs::write(corrupt.join("model.json"), "{\"schema_version\": 1, \"feat").unwrap();
    let err = input_error(&[
        "insert",
        "--controller",
        "linear",
        "--trials",
        "2",
        "--models",
        s(&corrupt),
        "--out",
        s(&dir.join("o")),
        "--estimator",
        "noisy",
    ]);
    assert!(err.contains(s(&corrupt.join("model.json"))), "{err}");

    let o_dir = dir.join("o");
    for bad in [
        vec!["--sigma-mm", "-1"],
        vec!["--sigma-mm", "nan"],
        vec!["--bias-mm", "1"],
        vec!["--policy", "genetic"],
        vec!["--trials", "0"],
    ] {
        let mut args = vec![
            "insert",
            "--controller",
            "linear",
            "--trials",
            "2",
            "--models",
            s(models()),
            "--out",
            s(&o_dir),
            "--estimator",
            "noisy",
        ];
        if bad[0] == "--trials" {
            args[4] = bad[1];
        } else {
            args.extend_from_slice(&bad);
        }
        input_error(&args);
    }
    // Nothing was written by the refused runs.
    assert!(!dir.join("o").exists());
    let policy = dir.join("policy.toml");
    fs::write(&policy, "[policy]\nunit_step = -1.0\n").unwrap();
    let o = insert(&dir.join("o"), &["--policy-config", s(&policy)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("policy.unit_step"), "{err}");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_camera_estimator_needs_its_model() {
    let dir = scratch(module_path!(), "vision-model");
    let err = input_error(&[
        "insert",
        "--controller",
        "linear",
        "--trials",
        "1",
        "--models",
        s(models()),
        "--out",
        s(&dir.join("o")),
    ]);
    assert!(err.contains("--vision-model"), "{err}");
    let o = pih(&[
        "insert",
        "--controller",
        "linear",
        "--trials",
        "1",
        "--models",
        s(models()),
        "--out",
        s(&dir.join("o")),
        "--vision-model",
        s(&dir.join("none.seg")),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("none.seg"), "{err}");
}
