//! End-to-end tests of `pih collect --active` and `pih learning-curve`: the same files for any
//! thread count and after an interruption, a folder that `pih train` and `pih merge` take as any
//! collection, misalignments that gather where the models are unsure, and one-line errors.

use std::fs;
use std::path::{Path, PathBuf};

use crate::common::{assert_png, assert_svg, input_error, json, ok, read, s};

fn scratch(test: &str) -> PathBuf {
    crate::common::scratch(module_path!(), test)
}

/// `pih collect --active` with the nonlinear controller (its attempts settle soonest) on the
/// default test bed; extra flags after the standard ones.
fn active(out: &Path, episodes: u32, extra: &[&str]) -> String {
    let episodes = episodes.to_string();
    let mut args = vec![
        "collect",
        "--controller",
        "nonlinear",
        "--episodes",
        &episodes,
        "--active",
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    ok(&args)
}

/// The misalignments of a collection's signatures.csv, mm.
fn misalignments(dir: &Path) -> Vec<[f64; 2]> {
    let text = String::from_utf8(read(&dir.join("signatures.csv"))).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            [f[1].parse().unwrap(), f[2].parse().unwrap()]
        })
        .collect()
}

const SMALL: [&str; 6] = ["--batch", "10", "--pool", "300", "--active-restarts", "0"];

#[test]
fn active_collection_is_the_same_for_any_thread_count_and_resumes() {
    let dir = scratch("determinism");
    let (a, b) = (dir.join("t1"), dir.join("t2"));
    let out = active(&a, 40, &[&SMALL[..], &["--threads", "1"]].concat());
    assert!(
        out.contains("active: 4 batches of 10 (4 chosen now"),
        "{out}"
    );
    active(&b, 40, &[&SMALL[..], &["--threads", "2"]].concat());
    for f in ["signatures.csv", "active.json", "run.json"] {
        assert_eq!(read(&a.join(f)), read(&b.join(f)), "{f}");
    }
    let plan = json(&a.join("active.json"));
    let points = plan["points"].as_array().unwrap();
    assert_eq!(points.len(), 40);
    assert!(
        points[..10].iter().all(|p| p["score"].is_null()),
        "batch 0 is random"
    );
    assert!(points[10..].iter().all(|p| p["score"].is_number()));
    assert_eq!(json(&a.join("run.json"))["active"]["batch"], 10);
    // The chosen misalignments are the ones run, and inside the range.
    let e = misalignments(&a);
    for (p, e) in points.iter().zip(&e) {
        // The table rounds to six decimals.
        assert!((p["ex_mm"].as_f64().unwrap() - e[0]).abs() <= 5e-7);
        assert!((p["ey_mm"].as_f64().unwrap() - e[1]).abs() <= 5e-7);
        assert!(e[0].abs() <= 3.0 && e[1].abs() <= 3.0);
    }

    // Interrupted after choosing its third batch and running part of it: the same command
    // finishes it to the same files.
    let csv = read(&a.join("signatures.csv"));
    let full_plan = read(&a.join("active.json"));
    let mut cut = plan.clone();
    cut["points"] = serde_json::Value::Array(points[..30].to_vec());
    fs::write(a.join("active.json"), serde_json::to_vec(&cut).unwrap()).unwrap();
    for i in [3, 25, 26, 31, 39] {
        fs::remove_file(a.join(format!("episodes/{i:06}.trace"))).unwrap();
    }
    fs::remove_file(a.join("signatures.csv")).unwrap();
    fs::remove_file(a.join("meta.json")).unwrap();
    let out = active(&a, 40, &SMALL);
    assert!(out.contains("35 resumed, 5 run"), "{out}");
    assert!(out.contains("(1 chosen now"), "{out}");
    assert_eq!(read(&a.join("signatures.csv")), csv);
    assert_eq!(read(&a.join("active.json")), full_plan);

    // Another choice of misalignments on the same folder is refused.
    let err = input_error(&[
        "collect",
        "--controller",
        "nonlinear",
        "--episodes",
        "40",
        "--out",
        s(&a),
    ]);
    assert!(err.contains("choice of misalignments"), "{err}");

    // `pih merge` and `pih train` take it as any collection.
    let merged = dir.join("merged");
    ok(&["merge", "--out", s(&merged), s(&a)]);
    assert_eq!(read(&merged.join("signatures.csv")), csv);
    assert_eq!(read(&merged.join("active.json")), full_plan);
    let models = dir.join("models");
    let text = ok(&[
        "train",
        "--data",
        s(&merged),
        "--out",
        s(&models),
        "--restarts",
        "0",
    ]);
    assert!(text.contains("accuracy x"), "{text}");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn active_points_gather_near_the_sign_boundaries() {
    let dir = scratch("boundaries");
    let (act, rnd) = (dir.join("active"), dir.join("random"));
    active(&act, 75, &["--batch", "25", "--active-restarts", "0"]);
    ok(&[
        "collect",
        "--controller",
        "nonlinear",
        "--episodes",
        "75",
        "--out",
        s(&rnd),
    ]);
    // Within 0.75 mm of ex = 0 or ey = 0: 44 % of the square, where the sign classifiers err.
    let near = |e: &[[f64; 2]]| {
        e.iter()
            .filter(|e| e[0].abs().min(e[1].abs()) < 0.75)
            .count()
    };
    let (a, r) = (misalignments(&act), misalignments(&rnd));
    assert_eq!(a[..25], r[..25], "the first batch is the random draws");
    let (na, nr) = (near(&a[25..]), near(&r[25..]));
    assert!(na > nr, "active {na} of 50 near a boundary, random {nr}");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn learning_curve_writes_its_table_and_figure() {
    let dir = scratch("curve");
    let out = dir.join("curve");
    let text = ok(&[
        "learning-curve",
        "--controller",
        "nonlinear",
        "--heldout",
        "40",
        "--random-sizes",
        "20,40",
        "--active-sizes",
        "20,40",
        "--batch",
        "10",
        "--pool",
        "300",
        "--active-restarts",
        "0",
        "--restarts",
        "0",
        "--out",
        s(&out),
    ]);
    assert!(text.contains("active") && text.contains("random"), "{text}");
    let c = json(&out.join("curve.json"));
    assert_eq!(c["schema_version"], 1);
    assert_eq!(c["reference_episodes"], 40);
    let points = c["points"].as_array().unwrap();
    assert_eq!(points.len(), 4);
    for p in points {
        for k in ["accuracy_x", "accuracy_y", "rmse_x_mm", "rmse_y_mm"] {
            assert!(p[k].is_number(), "{p}");
        }
    }
    let csv = String::from_utf8(read(&out.join("curve.csv"))).unwrap();
    assert_eq!(csv.lines().count(), 5);
    assert!(csv.starts_with("collection,episodes,rows,accuracy_x,accuracy_y,rmse_x_mm"));
    assert_png(&out.join("learning_curve.png"));
    assert_svg(&out.join("learning_curve.svg"));
    for sub in ["heldout", "random", "active"] {
        assert!(out.join(sub).join("signatures.csv").exists(), "{sub}");
    }
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_active_flags_are_one_line_errors() {
    let dir = scratch("bad_flags");
    let out = dir.join("never");
    let base = [
        "--controller",
        "linear",
        "--episodes",
        "50",
        "--out",
        s(&out),
    ];
    for (extra, needle) in [
        (&["--active", "--shard", "0/2"][..], "--shard"),
        (
            &[
                "--active",
                "--robot",
                "melfa://127.0.0.1",
                "--ft",
                "netft://127.0.0.1",
            ][..],
            "--robot",
        ),
        (&["--batch", "10"][..], "--active"),
        (&["--active", "--batch", "1"][..], "batch"),
        (&["--active", "--pool", "5"][..], "pool"),
        (&["--active", "--active-restarts", "11"][..], "restarts"),
    ] {
        let args: Vec<&str> = ["collect"]
            .iter()
            .chain(&base)
            .chain(extra)
            .copied()
            .collect();
        let err = input_error(&args);
        assert!(err.contains(needle), "{extra:?}: {err}");
    }
    for (extra, needle) in [
        (&["--heldout-seed", "1"][..], "heldout_seed"),
        (&["--active-sizes", "50,25"][..], "active_sizes"),
        (&["--random-sizes", "x"][..], "--random-sizes"),
        (&["--heldout", "3"][..], "heldout"),
    ] {
        let args: Vec<&str> = ["learning-curve", "--out", s(&out)]
            .iter()
            .chain(extra)
            .copied()
            .collect();
        let err = input_error(&args);
        assert!(err.contains(needle), "{extra:?}: {err}");
    }
    assert!(!out.exists(), "nothing is written on bad input");
    fs::remove_dir_all(&dir).unwrap();
}
