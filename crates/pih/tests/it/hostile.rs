//! Hostile but fair input, by class: each case gets a one-line error naming what is wrong and
//! what is allowed (exit code 2), or is handled correctly; and under a memory limit the worst
//! cases still end in such an error, never in a panic or an allocation abort.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use serde_json::Value;

use crate::common::{input_error, json, ok, read, s, scratch};

/// A model trained on the small collection of the learn tests.
fn model() -> &'static Path {
    static MODEL: OnceLock<PathBuf> = OnceLock::new();
    MODEL.get_or_init(|| {
        let dir = scratch(module_path!(), "model");
        let data = crate::learn::collection();
        ok(&[
            "train",
            "--data",
            s(data),
            "--out",
            s(&dir),
            "--restarts",
            "0",
        ]);
        dir.join("model.json")
    })
}

/// Writes `value` as JSON to `path`.
fn write_json(path: &Path, value: &Value) {
    fs::write(path, serde_json::to_vec(value).unwrap()).unwrap();
}

/// The model with `edit` applied, written to `dir/name`.
fn edited_model(dir: &Path, name: &str, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let mut m: Value = json(model());
    edit(&mut m);
    let path = dir.join(name);
    write_json(&path, &m);
    path
}

fn predict(model: &Path) -> String {
    input_error(&[
        "predict",
        "--model",
        s(model),
        "--wrench",
        "0.5,-0.3,8,0.01,0.02,0",
    ])
}

/// A change to a model file.
type Edit = Box<dyn FnOnce(&mut Value)>;

#[test]
fn model_files_that_cannot_predict_are_refused_on_load() {
    let dir = scratch(module_path!(), "models");
    let cases: Vec<(&str, Edit)> = vec![
        (
            "no_rows",
            Box::new(|m| {
                let r = &mut m["regressor_x"];
                r["x_train_scaled"]["n_rows"] = 0.into();
                r["x_train_scaled"]["data"] = Value::Array(vec![]);
                r["alpha"] = Value::Array(vec![]);
            }),
        ),
        (
            "zero_scale",
            Box::new(|m| m["classifier_x"]["scaler"]["scale"][0] = 0.0.into()),
        ),
        (
            "negative_scale",
            Box::new(|m| m["regressor_y"]["scaler"]["scale"][2] = (-1.0).into()),
        ),
        (
            "zero_y_std",
            Box::new(|m| m["regressor_x"]["y_std"] = 0.0.into()),
        ),
        (
            "huge_alpha",
            Box::new(|m| m["regressor_x"]["alpha"][0] = 1e308.into()),
        ),
        (
            "huge_input",
            Box::new(|m| m["regressor_y"]["x_train_scaled"]["data"][3] = 1e300.into()),
        ),
    ];
    for (name, edit) in cases {
        let path = edited_model(&dir, &format!("{name}.json"), edit);
        let err = predict(&path);
        assert!(err.contains(&format!("{name}.json")), "{name}: {err}");
    }
    // The model as trained predicts.
    ok(&[
        "predict",
        "--model",
        s(model()),
        "--wrench",
        "0.5,-0.3,8,0.01,0.02,0",
    ]);
}

/// A copy of the learn tests' collection with its signature table replaced by `table`.
fn collection_with(dir: &Path, table: &str) -> PathBuf {
    let src = crate::learn::collection();
    let out = dir.join("c");
    fs::create_dir_all(&out).unwrap();
    for f in ["run.json", "meta.json"] {
        fs::copy(src.join(f), out.join(f)).unwrap();
    }
    fs::write(out.join("signatures.csv"), table).unwrap();
    out
}

#[test]
fn train_refuses_a_table_it_could_not_read_back_a_model_of() {
    let dir = scratch(module_path!(), "train_huge");
    let table = fs::read_to_string(crate::learn::collection().join("signatures.csv")).unwrap();
    let mut lines: Vec<String> = table.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[5].split(',').map(String::from).collect();
    f[3] = "1e300".into();
    lines[5] = f.join(",");
    let data = collection_with(&dir, &(lines.join("\n") + "\n"));
    let err = input_error(&["train", "--data", s(&data), "--out", s(&dir.join("m"))]);
    assert!(err.contains("1e300") && err.contains("fx_n"), "{err}");
    assert!(!dir.join("m/model.json").exists());
}

#[test]
fn a_large_table_is_subsampled_seeded_and_said_so() {
    let dir = scratch(module_path!(), "train_many");
    let table = fs::read_to_string(crate::learn::collection().join("signatures.csv")).unwrap();
    let mut lines = table.lines();
    let header = lines.next().unwrap();
    let rows: Vec<&str> = lines.collect();
    let mut big = format!("{header}\n");
    for copy in 0..5 {
        for (i, r) in rows.iter().enumerate() {
            let (_, rest) = r.split_once(',').unwrap();
            big.push_str(&format!("{},{rest}\n", copy * rows.len() + i));
        }
    }
    let data = collection_with(&dir, &big);
    let out = |name: &str| {
        ok(&[
            "train",
            "--data",
            s(&data),
            "--out",
            s(&dir.join(name)),
            "--restarts",
            "0",
            "--max-rows",
            "60",
        ])
    };
    let text = out("a");
    assert!(text.contains("subsampled 60 of the"), "{text}");
    let m = json(&dir.join("a/metrics.json"));
    assert_eq!(m["subsample"]["to"], 60, "{}", m["subsample"]);
    out("b");
    assert_eq!(
        read(&dir.join("a/model.json")),
        read(&dir.join("b/model.json"))
    );
}

fn config(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    fs::write(&path, text).unwrap();
    path
}

#[test]
fn physically_impossible_configs_are_refused_naming_the_field() {
    let dir = scratch(module_path!(), "configs");
    let out = dir.join("out");
    for (name, text, field) in [
        (
            "unstable",
            "[controllers.linear]\ngain = [0, 0, 1e-3, 0, 0, 0]\n",
            "controllers.linear.gain[2]",
        ),
        (
            "through",
            "[trajectory]\nspeed = 0.04\n",
            "trajectory.speed",
        ),
        // Found by pih-fuzz: a lag of 9362 cycles made the stability check take minutes and
        // gigabytes (its companion matrix grows with the delay).
        (
            "sluggish",
            "[stiffness]\ntranslational_damping = [130.0, 130.0, 65536]\n",
            "stiffness.translational_damping[2]",
        ),
        (
            "stiff",
            "[contact]\nfoundation_modulus = 1e17\n",
            "contact.foundation_modulus",
        ),
        (
            "noisy",
            "[sensor]\nnoise_std = [0.05, 0.05, 100, 0, 0, 0]\n",
            "sensor.noise_std[2]",
        ),
        (
            "no_tare",
            "[trajectory]\ntare_time = 0.0\n",
            "trajectory.tare_time",
        ),
        ("long_peg", "[peg]\nlength = 1000.0\n", "peg.length"),
        (
            "fine",
            "[contact]\nresolution = 0.00003\n",
            "contact.resolution",
        ),
        (
            "fast_impact",
            "[contact]\nfoundation_modulus = 1e13\n",
            "trajectory.speed",
        ),
    ] {
        let c = config(&dir, &format!("{name}.toml"), text);
        let err = input_error(&[
            "simulate",
            "--controller",
            "linear",
            "--misalignment-mm",
            "2,0",
            "--config",
            s(&c),
            "--out",
            s(&out),
        ]);
        assert!(err.contains(field), "{name}: {err}");
        assert!(!out.exists(), "{name}: nothing is written");
    }
}

#[test]
fn a_noise_free_sensor_still_converges_on_the_eta_floor() {
    let dir = scratch(module_path!(), "noise_free");
    let c = config(
        &dir,
        "quiet.toml",
        "[sensor]\nnoise_std = [0, 0, 0, 0, 0, 0]\n",
    );
    let out = dir.join("c");
    ok(&[
        "collect",
        "--controller",
        "nonlinear",
        "--episodes",
        "4",
        "--range-mm",
        "3,3",
        "--config",
        s(&c),
        "--out",
        s(&out),
    ]);
    let table = fs::read_to_string(out.join("signatures.csv")).unwrap();
    let converged = table
        .lines()
        .skip(1)
        .filter(|l| l.contains(",false,true,"))
        .count();
    assert!(converged > 0, "{table}");
}

#[test]
fn a_plate_the_peg_would_pass_into_is_refused_before_any_attempt() {
    let dir = scratch(module_path!(), "tunnel");
    // A plate as soft as foam: the controller would press the peg into it, off the hole, and
    // (deciding from depth alone) count it inserted. The simulation's own check of a tip in the
    // material is pih-sim's unit test `a_state_no_physics_allows_is_a_fault_of_the_simulation`.
    let c = config(&dir, "soft.toml", "[contact]\nfoundation_modulus = 1e4\n");
    let out = dir.join("c");
    let err = input_error(&[
        "collect",
        "--controller",
        "linear",
        "--episodes",
        "2",
        "--range-mm",
        "8,8",
        "--config",
        s(&c),
        "--out",
        s(&out),
    ]);
    assert!(
        err.contains("contact.foundation_modulus") && err.contains("sinks"),
        "{err}"
    );
    assert!(!out.exists());
}

/// The PNG CRC-32 (ISO-HDLC) of `bytes`.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// A small PNG whose header claims `width` × `height` RGB pixels.
fn lying_png(width: u32, height: u32) -> Vec<u8> {
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8], data: &[u8]| {
        png.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        png.extend_from_slice(&body);
        png.extend_from_slice(&crc32(&body).to_be_bytes());
    };
    let mut ihdr = width.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01]);
    chunk(b"IEND", &[]);
    png
}

/// One generated frame: its colour, depth and camera files.
fn frame(dir: &Path) -> [PathBuf; 3] {
    let data = dir.join("frame");
    ok(&[
        "vision",
        "generate",
        "--images",
        "1",
        "--seed",
        "2",
        "--out",
        s(&data),
    ]);
    [
        data.join("000000.png"),
        data.join("000000_depth.png"),
        data.join("000000_camera.json"),
    ]
}

/// The command line of `vision detect` on the three files.
fn detect_args<'a>(c: &'a str, d: &'a str, cam: &'a str) -> Vec<&'a str> {
    vec![
        "vision", "detect", "--color", c, "--depth", d, "--camera", cam, "--method", "hough",
    ]
}

#[test]
fn image_sizes_are_checked_before_anything_is_allocated() {
    let dir = scratch(module_path!(), "png");
    let [_, depth, camera] = frame(&dir);
    let big = dir.join("big.png");
    fs::write(&big, lying_png(60_000, 60_000)).unwrap();
    assert!(fs::metadata(&big).unwrap().len() < 100);
    let err = input_error(&detect_args(s(&big), s(&depth), s(&camera)));
    assert!(err.contains("60000") && err.contains("big.png"), "{err}");
    // Within the side limit, but more pixels than its few bytes could inflate to.
    fs::write(&big, lying_png(8000, 8000)).unwrap();
    let err = input_error(&detect_args(s(&big), s(&depth), s(&camera)));
    assert!(
        err.contains("8000×8000") && err.contains("deflate"),
        "{err}"
    );
}

#[test]
fn mixed_or_unusable_data_is_refused_naming_the_file() {
    let dir = scratch(module_path!(), "mixed");
    // A data set generated into a folder holding another one.
    let set = dir.join("set");
    ok(&[
        "vision",
        "generate",
        "--images",
        "2",
        "--seed",
        "1",
        "--out",
        s(&set),
    ]);
    let before = read(&set.join("000000.png"));
    let err = input_error(&[
        "vision",
        "generate",
        "--images",
        "3",
        "--seed",
        "9",
        "--out",
        s(&set),
    ]);
    assert!(err.contains("another") || err.contains("holds"), "{err}");
    assert_eq!(read(&set.join("000000.png")), before, "nothing overwritten");
    // A labelme hole that cannot be used: a rectangle, then a polygon of two points.
    let ann = set.join("000001.json");
    let mut a: Value = json(&ann);
    a["shapes"][0]["shape_type"] = "rectangle".into();
    write_json(&ann, &a);
    let err = input_error(&[
        "vision",
        "train",
        "--data",
        s(&set),
        "--out",
        s(&dir.join("m.seg")),
    ]);
    assert!(
        err.contains("000001.json") && err.contains("rectangle"),
        "{err}"
    );
    a["shapes"][0]["shape_type"] = "polygon".into();
    a["shapes"][0]["points"] = serde_json::json!([[1.0, 2.0], [3.0, 4.0]]);
    write_json(&ann, &a);
    let err = input_error(&[
        "vision",
        "train",
        "--data",
        s(&set),
        "--out",
        s(&dir.join("m.seg")),
    ]);
    assert!(
        err.contains("000001.json") && err.contains("2 points"),
        "{err}"
    );
}

/// FNV-1a, 64 bits: the trace's checksum.
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

#[test]
fn traces_of_another_run_or_with_nan_rows_are_not_taken() {
    let dir = scratch(module_path!(), "traces");
    let collect = |out: &Path, range: &str| {
        ok(&[
            "collect",
            "--controller",
            "nonlinear",
            "--episodes",
            "3",
            "--seed",
            "4",
            "--full",
            "--range-mm",
            range,
            "--out",
            s(out),
        ])
    };
    let (a, b) = (dir.join("a"), dir.join("b"));
    collect(&a, "3,3");
    collect(&b, "2,2");
    let b_signatures = read(&b.join("signatures.csv"));
    // A trace of run a (same seed, same index) copied into run b is run again on resume.
    let trace = |d: &Path| d.join("episodes/000001.trace");
    fs::copy(trace(&a), trace(&b)).unwrap();
    let text = collect(&b, "2,2");
    assert!(text.contains("1 damaged trace files run again"), "{text}");
    assert_eq!(read(&b.join("signatures.csv")), b_signatures);
    // A trace whose rows hold NaN (checksum intact) stops the convergence analysis, named.
    let mut bytes = read(&trace(&b));
    let n = bytes.len();
    let header_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let first_row = 16 + header_len + 8;
    bytes[first_row + 8..first_row + 12].copy_from_slice(&f32::NAN.to_le_bytes());
    let sum = fnv1a64(&bytes[..n - 8]);
    bytes[n - 8..].copy_from_slice(&sum.to_le_bytes());
    fs::write(trace(&b), &bytes).unwrap();
    let err = input_error(&[
        "convergence",
        "--data",
        s(&b),
        "--out",
        s(&dir.join("conv")),
    ]);
    assert!(
        err.contains("000001.trace") || err.contains("episode 1"),
        "{err}"
    );
}

/// Runs `pih` with `args` under a 2 GiB address-space limit; returns the exit code and stderr.
fn pih_limited(args: &[&str]) -> (Option<i32>, String) {
    let o = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 2097152 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_pih"))
        .args(args)
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .expect("sh runs");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn the_worst_inputs_end_in_one_line_errors_under_a_memory_limit() {
    let dir = scratch(module_path!(), "memory");
    let [_, depth, camera] = frame(&dir);
    let big = dir.join("big.png");
    fs::write(&big, lying_png(60_000, 60_000)).unwrap();
    let long = config(&dir, "long.toml", "[peg]\nlength = 1000.0\n");
    let huge_model = edited_model(&dir, "rows.json", |m| {
        m["regressor_x"]["x_train_scaled"]["n_rows"] = 1_000_000_000u64.into();
    });
    let out = dir.join("out");
    let cases: Vec<Vec<&str>> = vec![
        detect_args(s(&big), s(&depth), s(&camera)),
        vec![
            "simulate",
            "--compare",
            "--misalignment-mm",
            "2,0",
            "--config",
            s(&long),
            "--out",
            s(&out),
        ],
        vec![
            "predict",
            "--model",
            s(&huge_model),
            "--wrench",
            "0,0,5,0,0,0",
        ],
        vec![
            "collect",
            "--controller",
            "linear",
            "--episodes",
            "1000000000",
            "--out",
            s(&out),
        ],
    ];
    for args in cases {
        let (code, err) = pih_limited(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(
            !err.contains("panicked") && !err.contains("memory allocation"),
            "{err}"
        );
    }
    // The limit is real: the same binary with it prints its help.
    let (code, _) = pih_limited(&["--help"]);
    assert_eq!(code, Some(0));
}
