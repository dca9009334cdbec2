//! `pih design`: a small design on the defaults finds a feasible point whose verified peak
//! force stays below the limit, writes files that parse, a design.toml that `--config` takes,
//! and its Bayesian optimisation needs no more evaluations than the grid; bad input is one line;
//! the files do not depend on the thread count; a killed design resumes to the same files.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{assert_png, assert_svg, input_error, json, ok, ok_env, read, s, scratch};

/// Small model collections, so that every point still trains its own models.
const SMALL_MODELS: [&str; 4] = ["--model-episodes", "12", "--prior-episodes", "80"];

/// Runs a small linear design (a 2³ grid, 6 BO evaluations, 3 attempts per point, 50 to verify)
/// under `max_force` N into `out`, with `extra` flags; returns its standard output.
fn small_linear_design(max_force: &str, extra: &[&str], out: &Path) -> String {
    let mut args = vec![
        "design",
        "--controller",
        "linear",
        "--max-force",
        max_force,
        "--budget",
        "6",
        "--grid",
        "2",
        "--attempts",
        "3",
        "--verify-attempts",
        "50",
    ];
    args.extend(extra);
    args.extend(["--out", s(out)]);
    ok(&args)
}

#[test]
fn a_small_design_is_feasible_verified_and_loads_as_a_config() {
    let dir = scratch(module_path!(), "small");
    let out = dir.join("design");
    let text = small_linear_design("15", &["--predictor", "oracle"], &out);
    assert!(text.contains("chosen"), "{text}");
    let d = json(&out.join("design.json"));
    let v = &d["verified"];
    assert_eq!(v["model"]["predictor"].as_str(), Some("oracle"), "{v}");
    assert_eq!(v["attempts"].as_u64(), Some(50), "{v}");
    assert_eq!(v["feasible"].as_bool(), Some(true), "{v}");
    let peak = v["peak_force_n"].as_f64().unwrap();
    assert!(peak < 15.0, "verified peak {peak} N");
    assert!(v["successes"].as_u64().unwrap() > 0);
    assert_eq!(d["chosen"], v["point"]);
    let search = &d["searches"][0];
    assert_eq!(search["grid"].as_array().unwrap().len(), 8);
    assert_eq!(search["bayes"].as_array().unwrap().len(), 6);
    let grid = search["grid_evaluations"].as_u64().unwrap();
    let bo = search["bayes_evaluations_to_target"].as_u64();
    assert!(
        bo.is_some_and(|b| b <= grid),
        "BO {bo:?} against grid {grid}"
    );
    for e in search["bayes"].as_array().unwrap() {
        for key in [
            "success_rate",
            "peak_force_n",
            "bound_n",
            "mean_duration_s",
            "feasible",
        ] {
            assert!(!e[key].is_null(), "{key} missing in {e}");
        }
    }
    assert_eq!(d["defaults_verified"].as_array().unwrap().len(), 1);
    for f in ["design_pareto", "design_traces"] {
        assert_png(&out.join(format!("{f}.png")));
        assert_svg(&out.join(format!("{f}.svg")));
    }
    // design.toml holds the chosen point and loads through --config.
    let text = String::from_utf8(read(&out.join("design.toml"))).unwrap();
    let table: toml::Table = toml::from_str(&text).unwrap();
    let speed = table["trajectory"]["speed"].as_float().unwrap();
    assert_eq!(Some(speed), v["point"]["speed_m_s"].as_f64());
    let gain = table["controllers"]["linear"]["gain"][2]
        .as_float()
        .unwrap();
    assert_eq!(Some(gain), v["point"]["gain"].as_f64());
    let sim = dir.join("sim");
    let cfg = out.join("design.toml");
    let said = ok(&[
        "simulate",
        "--config",
        s(&cfg),
        "--controller",
        "linear",
        "--misalignment-mm",
        "0,0",
        "--out",
        s(&sim),
    ]);
    assert!(said.contains("inserted"), "{said}");
}

#[test]
fn a_small_design_on_trained_models_is_verified_as_reliable_as_the_defaults() {
    let dir = scratch(module_path!(), "trained");
    let out = dir.join("design");
    let text = small_linear_design(
        "25",
        &["--model-episodes", "20", "--prior-episodes", "120"],
        &out,
    );
    assert!(text.contains("models trained per point"), "{text}");
    assert!(text.contains("chosen"), "{text}");
    let d = json(&out.join("design.json"));
    let v = &d["verified"];
    assert!(v["peak_force_n"].as_f64().unwrap() < 25.0, "{v}");
    // The chosen point's attempts acted on its own models, adapted from its own rows, and it
    // inserts as reliably as the defaults on the same attempts (not significantly less often).
    assert_eq!(v["model"]["predictor"].as_str(), Some("trained"), "{v}");
    assert!(v["model"]["rows"].as_u64().unwrap() > 0, "{v}");
    let defaults = &d["defaults_verified"][0];
    let (a, b) = (
        v["successes"].as_u64().unwrap(),
        defaults["successes"].as_u64().unwrap(),
    );
    assert!(
        pih_lab::design::success::not_worse(a, 50, b, 50),
        "{a} against {b}"
    );
}

#[test]
fn bad_design_input_is_one_line_naming_the_field() {
    let dir = scratch(module_path!(), "bad");
    let out = dir.join("d");
    for (flag, value, field) in [
        ("--max-force", "0", "max_force"),
        ("--max-force", "nan", "max_force"),
        ("--budget", "1", "budget"),
        ("--estimator-error-mm", "9", "estimator_error"),
        ("--max-speed-mm-s", "50", "speed"),
        ("--margin", "2", "margin"),
        ("--model-episodes", "2", "model_episodes"),
        ("--prior-episodes", "5", "prior_episodes"),
    ] {
        let mut args = vec!["design", "--out", s(&out)];
        if flag != "--max-force" {
            args.extend(["--max-force", "15"]);
        }
        args.extend([flag, value]);
        let e = input_error(&args);
        assert!(e.contains(field), "{flag} {value}: {e}");
    }
}

#[test]
fn the_design_does_not_depend_on_the_thread_count() {
    let dir = scratch(module_path!(), "threads");
    let run = |threads: &str| {
        let out = dir.join(format!("t{threads}"));
        ok_env(
            &[
                "design",
                "--controller",
                "nonlinear",
                "--max-force",
                "15",
                "--budget",
                "3",
                "--grid",
                "1",
                "--attempts",
                "2",
                "--verify-attempts",
                "4",
                "--threads",
                threads,
                SMALL_MODELS[0],
                SMALL_MODELS[1],
                SMALL_MODELS[2],
                SMALL_MODELS[3],
                "--out",
                s(&out),
            ],
            &[],
        );
        read(&out.join("design.json"))
    };
    assert!(
        run("1") == run("2"),
        "design.json differs between 1 and 2 threads"
    );
}

#[test]
fn the_speed_comparison_writes_its_table_and_figure() {
    let dir = scratch(module_path!(), "speeds");
    let out = dir.join("speeds");
    let text = ok(&[
        "design",
        "--max-force",
        "15",
        "--speeds-mm-s",
        "1,3",
        "--attempts",
        "2",
        "--predictor",
        "oracle",
        "--out",
        s(&out),
    ]);
    assert!(text.contains("nonlinear"), "{text}");
    assert!(text.contains("the oracle"), "{text}");
    let rows = json(&out.join("speeds.json"));
    assert_eq!(rows.as_array().unwrap().len(), 4);
    let csv = String::from_utf8(read(&out.join("speeds.csv"))).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");
    assert_png(&out.join("speeds.png"));
    assert_svg(&out.join("speeds.svg"));
    let e = input_error(&[
        "design",
        "--max-force",
        "15",
        "--speeds-mm-s",
        "1,x",
        "--out",
        s(&out),
    ]);
    assert!(e.contains("--speeds-mm-s"), "{e}");
}

/// Finished evaluations in a design's journal.
fn journaled(out: &Path) -> usize {
    std::fs::read_dir(out.join("evaluations")).map_or(0, |d| {
        d.filter_map(Result::ok)
            .filter(|e| e.file_name().to_string_lossy().ends_with(".json"))
            .count()
    })
}

#[test]
fn a_killed_design_resumes_to_the_same_files() {
    let dir = scratch(module_path!(), "resume");
    let (whole, killed) = (dir.join("whole"), dir.join("killed"));
    let args = |out: &Path| -> Vec<String> {
        let mut a: Vec<String> = [
            "design",
            "--controller",
            "linear",
            "--max-force",
            "15",
            "--budget",
            "4",
            "--grid",
            "2",
            "--attempts",
            "2",
            "--verify-attempts",
            "6",
        ]
        .iter()
        .chain(SMALL_MODELS.iter())
        .map(|a| a.to_string())
        .collect();
        a.extend(["--out".to_string(), s(out).to_string()]);
        a
    };
    // Killed once it has finished a few of its 13 evaluations (grid, BO, defaults).
    let mut child = Command::new(env!("CARGO_BIN_EXE_pih"))
        .args(args(&killed))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while journaled(&killed) < 3 && started.elapsed() < Duration::from_secs(600) {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    let finished = journaled(&killed);
    assert!(finished >= 3, "{finished} evaluations before the kill");
    assert!(
        !killed.join("design.json").exists(),
        "the design finished before it could be killed"
    );
    for out in [&killed, &whole] {
        let argv = args(out);
        ok(&argv.iter().map(String::as_str).collect::<Vec<_>>());
    }
    assert!(
        read(&killed.join("design.json")) == read(&whole.join("design.json")),
        "the resumed design.json differs from the uninterrupted one"
    );
    assert_eq!(
        read(&killed.join("design.toml")),
        read(&whole.join("design.toml"))
    );
}
