//! `pih design`: a small design on the defaults finds a feasible point whose verified peak
//! force stays below the limit, writes files that parse, a design.toml that `--config` takes,
//! and its Bayesian optimisation needs no more evaluations than the grid; bad input is one line;
//! the files do not depend on the thread count.

use crate::common::{assert_png, assert_svg, input_error, json, ok, ok_env, read, s, scratch};

#[test]
fn a_small_design_is_feasible_verified_and_loads_as_a_config() {
    let dir = scratch(module_path!(), "small");
    let out = dir.join("design");
    let text = ok(&[
        "design",
        "--controller",
        "linear",
        "--max-force",
        "15",
        "--budget",
        "6",
        "--grid",
        "2",
        "--attempts",
        "3",
        "--verify-attempts",
        "50",
        "--out",
        s(&out),
    ]);
    assert!(text.contains("chosen"), "{text}");
    let d = json(&out.join("design.json"));
    let v = &d["verified"];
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
        "--out",
        s(&out),
    ]);
    assert!(text.contains("nonlinear"), "{text}");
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
