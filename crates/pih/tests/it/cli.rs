//! End-to-end tests of the `pih` binary: files written, their formats, and the error contract
//! (one line on stderr, exit code 2 for bad input).

use std::fs;
use std::path::Path;

use pih_sim::TestBedConfig;
use serde_json::Value;

use crate::common::{
    assert_png, assert_svg, input_error, json, ok, pih, s, scratch, stderr, stdout,
};

fn simulate(dir: &Path, controller: &str, misalignment: &str) -> Value {
    let out_dir = dir.to_str().unwrap();
    let out = pih(&[
        "simulate",
        "--controller",
        controller,
        "--misalignment-mm",
        misalignment,
        "--out",
        out_dir,
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let stdout = stdout(&out);
    assert!(
        stdout.contains(controller) && stdout.contains("peak force"),
        "{stdout}"
    );
    for name in ["trace.csv", "summary.json", "force.png", "force.svg"] {
        assert!(dir.join(name).is_file(), "{name} missing");
    }
    json(&dir.join("summary.json"))
}

#[test]
fn simulate_small_misalignment_inserts_and_writes_everything() {
    let dir = scratch(module_path!(), "simulate_small");
    let s = simulate(&dir, "linear", "0.2,0.1");
    assert_eq!(s["schema_version"], 1);
    assert_eq!(s["program_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(s["controller"], "linear");
    assert_eq!(s["misalignment_mm"], serde_json::json!([0.2, 0.1]));
    assert_eq!(s["seed"], 1);
    assert_eq!(s["inserted"], true);
    assert!(s["insertion_time_s"].as_f64().unwrap() > 0.0);
    assert!(s["peak_force_n"].as_f64().is_some());
    assert_eq!(s["steady_wrench"].as_array().unwrap().len(), 6);
    assert_eq!(s["steady_wrench_frame"], "sensor S");
    assert!(s["duration_s"].as_f64().unwrap() > 0.0);
    assert!(s["steps"].as_u64().unwrap() > 0);
    assert!(s["held_steps"].as_u64().is_some());
    assert_eq!(s["config_units"], "SI");
    // The embedded configuration is complete: it is the default again.
    let cfg: TestBedConfig = serde_json::from_value(s["config"].clone()).unwrap();
    assert_eq!(cfg, TestBedConfig::default());

    let trace = fs::read_to_string(dir.join("trace.csv")).unwrap();
    let mut lines = trace.lines();
    assert_eq!(
        lines.next(),
        Some(
            "t_s,ref_x_mm,ref_y_mm,ref_z_mm,cmd_x_mm,cmd_y_mm,cmd_z_mm,x_mm,y_mm,z_mm,\
             rx_mrad,ry_mrad,rz_mrad,fx_n,fy_n,fz_n,mx_nm,my_nm,mz_nm"
        )
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    // One row per control cycle after the tare, up to the end of the attempt.
    let (first_t, last_t) = (rows[0][0], rows[rows.len() - 1][0]);
    let expected = ((last_t - first_t) / cfg.timing.dt).round() as usize + 1;
    assert_eq!(rows.len(), expected);
    assert!((last_t + cfg.timing.dt - s["duration_s"].as_f64().unwrap()).abs() < 1e-6);
    assert!(rows.iter().all(|r| r.len() == 19));
    // Start pose in mm: the misalignment and the start height.
    assert!((rows[0][7] - 0.2).abs() < 0.01 && (rows[0][8] - 0.1).abs() < 0.01);
    assert!((rows[0][9] - cfg.trajectory.start_height * 1e3).abs() < 0.1);
    assert_png(&dir.join("force.png"));
    assert_svg(&dir.join("force.svg"));
    // No temporary files are left behind.
    assert!(
        fs::read_dir(&dir).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with('.'))
    );
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn simulate_large_misalignment_fails_and_presses_down() {
    let dir = scratch(module_path!(), "simulate_large");
    let s = simulate(&dir, "linear", "2,1");
    assert_eq!(s["inserted"], false);
    assert!(s["insertion_time_s"].is_null());
    let fz = s["steady_wrench"][2].as_f64().unwrap();
    assert!(fz > 0.0, "steady fz {fz}");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn compare_writes_three_runs_and_the_comparison_plot() {
    let dir = scratch(module_path!(), "compare");
    let out = pih(&[
        "simulate",
        "--compare",
        "--misalignment-mm=-2,1",
        "--seed",
        "7",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let mut peak = Vec::new();
    for name in ["stock", "linear", "nonlinear"] {
        let sub = dir.join(name);
        for file in ["trace.csv", "summary.json", "force.png", "force.svg"] {
            assert!(sub.join(file).is_file(), "{name}/{file} missing");
        }
        let s = json(&sub.join("summary.json"));
        assert_eq!(s["controller"], name);
        assert_eq!(s["seed"], 7);
        peak.push(s["peak_force_n"].as_f64().unwrap());
        // The stock controller keeps pressing until the safety monitor's force limit retracts
        // it; the accommodation controllers hold the force below the limit.
        let safety = &s["safety"];
        if name == "stock" {
            assert_eq!(safety["fault"], "force_limit", "{safety}");
            assert_eq!(safety["reaction"], "retract", "{safety}");
        } else {
            assert!(safety.is_null(), "{name}: {safety}");
        }
    }
    assert!(
        peak[0] > 40.0 && peak[1] < 40.0 && peak[2] < 40.0,
        "peak forces {peak:?}"
    );
    assert_png(&dir.join("force_compare.png"));
    assert_svg(&dir.join("force_compare.svg"));
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn creep_compares_eq2_with_the_bounded_variant_over_a_long_attempt() {
    let dir = scratch(module_path!(), "creep");
    let out = pih(&[
        "simulate",
        "--creep",
        "--duration-s",
        "40",
        "--misalignment-mm",
        "2,1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(
        text.contains("bounded-nonlinear") && text.contains("at 30 s"),
        "{text}"
    );
    assert_png(&dir.join("creep.png"));
    assert_svg(&dir.join("creep.svg"));
    let r = json(&dir.join("creep.json"));
    let bound = r["bound_n"].as_f64().unwrap();
    assert!(r["bounded"]["peak_mean_n"].as_f64().unwrap() < bound, "{r}");
    assert!(r["bounded_passes_bound_s"].is_null());
    let rows = fs::read_to_string(dir.join("creep.csv")).unwrap();
    assert_eq!(rows.lines().count(), 1 + 41, "{rows}");
    // A single bounded attempt through --controller, with its own duration.
    let one = scratch(module_path!(), "bounded_one");
    let s = simulate(&one, "bounded-nonlinear", "2,1");
    assert_eq!(s["controller"], "bounded-nonlinear");
    let steady = s["steady_wrench"][2].as_f64().unwrap();
    assert!((steady - 5.25).abs() < 0.1, "{steady}");
    let e = input_error(&[
        "simulate",
        "--creep",
        "--duration-s",
        "0",
        "--misalignment-mm",
        "1,1",
        "--out",
        "x",
    ]);
    assert!(e.contains("--duration-s") && e.contains("3600"), "{e}");
    fs::remove_dir_all(&dir).unwrap();
    fs::remove_dir_all(&one).unwrap();
}

#[test]
fn bad_misalignment_is_a_one_line_usage_error() {
    let dir = scratch(module_path!(), "bad_misalignment");
    let out_dir = dir.join("never");
    for bad in ["abc", "1", "1,2,3", "100,0", "nan,0"] {
        let err = input_error(&[
            "simulate",
            "--controller",
            "linear",
            "--misalignment-mm",
            bad,
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        assert!(
            err.contains("--misalignment-mm") && err.contains(bad),
            "{err}"
        );
    }
    assert!(!out_dir.exists(), "nothing is written on bad input");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_controller_and_missing_choice_are_usage_errors() {
    let err = input_error(&[
        "simulate",
        "--controller",
        "pid",
        "--misalignment-mm",
        "1,1",
        "--out",
        "x",
    ]);
    assert!(
        err.contains("--controller") && err.contains("pid") && err.contains("nonlinear"),
        "{err}"
    );
    input_error(&["simulate", "--misalignment-mm", "1,1", "--out", "x"]);
    input_error(&[
        "simulate",
        "--controller",
        "linear",
        "--compare",
        "--misalignment-mm",
        "1,1",
        "--out",
        "x",
    ]);
    input_error(&["bench", "--steps", "0"]);
    input_error(&["frobnicate"]);
}

#[test]
fn config_file_errors_are_usage_errors() {
    let dir = scratch(module_path!(), "config_errors");
    let out_dir = dir.join("out");
    let run = |config: &Path| {
        input_error(&[
            "simulate",
            "--controller",
            "linear",
            "--misalignment-mm",
            "1,1",
            "--config",
            config.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ])
    };
    let missing = dir.join("missing.toml");
    let err = run(&missing);
    assert!(
        err.contains("--config") && err.contains("missing.toml"),
        "{err}"
    );

    let invalid = dir.join("invalid.toml");
    fs::write(&invalid, "[timing]\ndt = -1\n").unwrap();
    let err = run(&invalid);
    assert!(
        err.contains("timing.dt") && err.contains("invalid.toml"),
        "{err}"
    );

    let unparsable = dir.join("unparsable.toml");
    fs::write(&unparsable, "[peg]\nradus = 0.01\n").unwrap();
    assert!(run(&unparsable).contains("radus"));

    let err = input_error(&["bench", "--config", invalid.to_str().unwrap()]);
    assert!(err.contains("timing.dt"), "{err}");
    assert!(!out_dir.exists());
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unwritable_output_is_a_runtime_failure() {
    let dir = scratch(module_path!(), "unwritable");
    let file = dir.join("a-file");
    fs::write(&file, "").unwrap();
    let out = pih(&[
        "simulate",
        "--controller",
        "stock",
        "--misalignment-mm",
        "1,1",
        "--out",
        file.join("sub").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(stderr(&out).lines().count(), 1, "{}", stderr(&out));
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bench_json_is_one_line() {
    let out = pih(&["bench", "--json", "--steps", "2000"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert_eq!(text.lines().count(), 1, "{text}");
    let v: Value = serde_json::from_str(&text).unwrap();
    assert!(v["control_steps_per_s"].as_f64().unwrap() > 0.0);
    assert!(v["physics_substeps_per_control_step"].as_u64().unwrap() >= 1);
    assert_eq!(v["steps_per_run"], 2000);
    let m = v["contact_resolution"].as_f64().unwrap();
    let mm = v["contact_resolution_mm"].as_f64().unwrap();
    assert!((mm - 1e3 * m).abs() < 1e-9);
}

#[test]
fn config_prints_the_default_which_parses_back() {
    let out = pih(&["config"]);
    assert!(out.status.success());
    let text = stdout(&out);
    assert!(text.starts_with('#') && text.lines().next().unwrap().contains("SI"));
    let dir = scratch(module_path!(), "config");
    let path = dir.join("default.toml");
    std::fs::write(&path, &text).unwrap();
    let (cfg, cell) = pih_lab::config::load_both(Some(&path), pih_sim::Preset::Ideal).unwrap();
    assert_eq!(*cfg, TestBedConfig::default());
    assert_eq!(*cell, pih_cell::CellParams::default());
    // The file works as --config, [cell] section and all.
    let out = dir.join("sim");
    ok(&[
        "simulate",
        "--controller",
        "linear",
        "--misalignment-mm",
        "0,0",
        "--config",
        s(&path),
        "--out",
        s(&out),
    ]);
}

#[test]
fn help_and_version_succeed() {
    for args in [
        &["--help"][..],
        &["--version"],
        &["simulate", "--help"],
        &["bench", "-h"],
    ] {
        let out = pih(args);
        assert_eq!(out.status.code(), Some(0), "{args:?}");
        assert!(!out.stdout.is_empty());
    }
    let help = stdout(&pih(&["simulate", "--help"]));
    assert!(help.contains("--misalignment-mm") && help.contains("mm"));
}

#[test]
fn presets_print_parse_back_and_apply_under_a_file() {
    let dir = scratch(module_path!(), "presets");
    for name in ["ideal", "lab", "harsh"] {
        let text = ok(&["config", "--preset", name]);
        assert!(text.lines().next().unwrap().contains(name), "{text}");
        assert!(text.contains("[realism.camera]") && text.contains("hand_eye_rotation_std"));
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, &text).unwrap();
        let preset = pih_sim::Preset::from_name(name).unwrap();
        let (cfg, _) = pih_lab::config::load_both(Some(&path), pih_sim::Preset::Ideal).unwrap();
        assert_eq!(*cfg, preset.config(), "{name}");
    }
    // A file's fields over a preset: the attempt records the preset's sources and the file's
    // speed.
    let file = dir.join("slow.toml");
    std::fs::write(&file, "[trajectory]\nspeed = 0.0015\n").unwrap();
    let out = dir.join("sim");
    ok(&[
        "simulate",
        "--controller",
        "linear",
        "--misalignment-mm",
        "1,1",
        "--preset",
        "lab",
        "--config",
        s(&file),
        "--out",
        s(&out),
    ]);
    let summary = json(&out.join("summary.json"));
    let cfg: TestBedConfig = serde_json::from_value(summary["config"].clone()).unwrap();
    assert_eq!(cfg.trajectory.speed, 0.0015);
    assert_eq!(cfg.realism, pih_sim::Preset::Lab.realism());
    let e = input_error(&["config", "--preset", "lunar"]);
    assert!(e.contains("--preset") && e.contains("lunar"), "{e}");
}

#[test]
fn shift_trains_on_one_cell_and_scores_on_others() {
    let dir = scratch(module_path!(), "shift");
    let text = ok(&[
        "shift",
        "--train",
        "lab",
        "--test",
        "lab,harsh@3",
        "--train-episodes",
        "40",
        "--test-episodes",
        "12",
        "--trials",
        "3",
        "--restarts",
        "0",
        "--out",
        s(&dir),
    ]);
    assert!(text.contains("harsh@3"), "{text}");
    let r = json(&dir.join("shift.json"));
    let rows = r["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[1]["test"], "harsh@3");
    for row in rows {
        assert_eq!(row["trials"], 3);
        let rmse = row["scores"]["rmse_x_mm"].as_f64().unwrap();
        assert!(rmse.is_finite() && rmse > 0.0);
    }
    for f in ["shift.png", "shift.svg", "train/models/model.json"] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    for (flag, value) in [("--test", "lab@x"), ("--train", "nowhere.toml")] {
        let mut args = vec!["shift", "--train", "lab", "--test", "lab", "--out", s(&dir)];
        let i = args.iter().position(|a| *a == flag).unwrap();
        args[i + 1] = value;
        let e = input_error(&args);
        assert!(e.contains(flag) && e.contains(value), "{e}");
    }
}
