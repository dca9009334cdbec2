//! Scale-out as `deploy/` ships it: a collection cut into many shards (an array job's tasks) and
//! joined with `pih merge` is the unsharded collection byte for byte, a rerun shard keeps its
//! finished episodes, and the Slurm scripts parse and, under a stand-in `sbatch` that runs each
//! task at once, drive `pih collect --shard` and `pih merge` to that same collection.
//! (`deploy/slurm/ci-test.sh` runs them under a real Slurm; it needs root and the daemons.)

use std::fs;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

use crate::common::{json, ok, read, s, stderr};

/// A fresh folder for one test with a configuration of short attempts (12 s of motion): the
/// collections here are about splitting and joining, not about long attempts.
fn scratch(test: &str) -> PathBuf {
    let dir = crate::common::scratch(module_path!(), test);
    fs::write(dir.join("short.toml"), "[trajectory]\nduration = 12.0\n").unwrap();
    dir
}

/// `pih collect` of `episodes` linear attempts (seed 4) on the short configuration into `out`;
/// its standard output.
fn collect(dir: &Path, out: &Path, episodes: u32, extra: &[&str]) -> String {
    let config = dir.join("short.toml");
    let episodes = episodes.to_string();
    let mut args = vec![
        "collect",
        "--controller",
        "linear",
        "--episodes",
        &episodes,
        "--seed",
        "4",
        "--config",
        s(&config),
        "--out",
        s(out),
        "--threads",
        "1",
    ];
    args.extend_from_slice(extra);
    ok(&args)
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// `meta.json` without what describes the run that wrote it rather than the data: its wall
/// time, its thread count (null for a merge) and how many episodes it found already finished (a
/// merge sums its shards').
fn meta_of_the_data(dir: &Path) -> Value {
    let mut meta = json(&dir.join("meta.json"));
    let m = meta.as_object_mut().unwrap();
    for key in ["wall_time_s", "threads"] {
        assert!(m.remove(key).is_some(), "{key}");
    }
    let counts = m["counts"].as_object_mut().unwrap();
    assert!(counts.remove("resumed").is_some());
    meta
}

/// `merged` holds the files of the unsharded collection `whole`: the same names, `run.json`,
/// `signatures.csv` and every trace byte for byte, and `meta.json` equal but for the run's own
/// wall time, threads and resumed count.
fn assert_same_collection(merged: &Path, whole: &Path, episodes: usize) {
    assert_eq!(names(merged), names(whole));
    assert_eq!(
        names(whole),
        ["episodes", "meta.json", "run.json", "signatures.csv"]
    );
    for file in ["run.json", "signatures.csv"] {
        assert!(
            read(&merged.join(file)) == read(&whole.join(file)),
            "{file} differs"
        );
    }
    let traces = names(&whole.join("episodes"));
    assert_eq!(traces.len(), episodes);
    assert_eq!(names(&merged.join("episodes")), traces);
    for n in &traces {
        let p = Path::new("episodes").join(n);
        assert!(
            read(&merged.join(&p)) == read(&whole.join(&p)),
            "{n} differs"
        );
    }
    assert_eq!(meta_of_the_data(merged), meta_of_the_data(whole));
    assert!(json(&merged.join("meta.json"))["threads"].is_null());
}

/// Collects `episodes` unsharded and in `shards` shards, merges the shards (given in reverse
/// order: the merge sorts them) and checks the merge is the unsharded run. Returns the folder,
/// the shard folders and the unsharded run's.
fn split_and_merge(
    test: &str,
    episodes: u32,
    shards: u32,
    sizes: &[usize],
) -> (PathBuf, Vec<PathBuf>, PathBuf) {
    let dir = scratch(test);
    let whole = dir.join("whole");
    collect(&dir, &whole, episodes, &[]);
    let folders: Vec<PathBuf> = (0..shards)
        .map(|i| {
            let out = dir.join(format!("shard-{i}"));
            collect(&dir, &out, episodes, &["--shard", &format!("{i}/{shards}")]);
            out
        })
        .collect();
    let got: Vec<usize> = folders
        .iter()
        .map(|f| names(&f.join("episodes")).len())
        .collect();
    assert_eq!(got, sizes, "episodes per shard");
    let merged = dir.join("merged");
    let mut args = vec!["merge", "--out", s(&merged)];
    args.extend(folders.iter().rev().map(|f| s(f)));
    ok(&args);
    assert_same_collection(&merged, &whole, episodes as usize);
    (dir, folders, whole)
}

#[test]
fn eight_shards_merge_into_the_unsharded_collection() {
    let (dir, _, _) = split_and_merge("eight", 16, 8, &[2; 8]);
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn thirteen_episodes_in_eight_shards_of_one_and_two_merge_into_the_unsharded_collection() {
    // Shard i holds episodes floor(13 i / 8) .. floor(13 (i + 1) / 8).
    let (dir, shards, whole) = split_and_merge("uneven", 13, 8, &[1, 2, 1, 2, 2, 1, 2, 2]);

    // What a killed array task leaves, rerun with the same flags: the finished episodes are
    // kept, only the missing one runs, and the merge is the same collection. Its meta.json
    // counts the episodes the shards' last runs found finished.
    let shard = &shards[4];
    fs::remove_file(shard.join("episodes/000006.trace")).unwrap();
    fs::remove_file(shard.join("meta.json")).unwrap();
    let stdout = collect(&dir, shard, 13, &["--shard", "4/8"]);
    assert!(stdout.contains("2 (1 resumed, 1 run)"), "{stdout}");
    // A finished shard rerun runs nothing.
    let stdout = collect(&dir, &shards[0], 13, &["--shard", "0/8"]);
    assert!(stdout.contains("1 (1 resumed, 0 run)"), "{stdout}");
    let merged = dir.join("merged-again");
    let mut args = vec!["merge", "--out", s(&merged)];
    args.extend(shards.iter().map(|f| s(f)));
    ok(&args);
    assert_same_collection(&merged, &whole, 13);
    assert_eq!(json(&merged.join("meta.json"))["counts"]["resumed"], 2);
    fs::remove_dir_all(&dir).unwrap();
}

/// The repository's `deploy/slurm` folder.
fn slurm_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/slurm")
}

/// Whether a `bash` runs here; the script tests are skipped (and say so) where none does.
fn have_bash() -> bool {
    let found = Command::new("bash")
        .arg("-c")
        .arg("true")
        .status()
        .is_ok_and(|s| s.success());
    if !found {
        eprintln!("no bash here: the Slurm script tests are skipped");
    }
    found
}

#[test]
fn the_slurm_scripts_parse() {
    let scripts = ["collect.sbatch", "merge.sbatch", "submit.sh", "ci-test.sh"];
    // Every script in the folder is one of these, so a new one is not left out of this check.
    let mut on_disk: Vec<String> = names(&slurm_dir())
        .into_iter()
        .filter(|n| n.ends_with(".sh") || n.ends_with(".sbatch"))
        .collect();
    on_disk.sort();
    let mut listed = scripts.map(String::from).to_vec();
    listed.sort();
    assert_eq!(on_disk, listed);
    if !have_bash() {
        return;
    }
    for name in scripts {
        let path = slurm_dir().join(name);
        let o = Command::new("bash").arg("-n").arg(&path).output().unwrap();
        assert!(o.status.success(), "{name}: {}", stderr(&o));
    }
}

/// A stand-in for `sbatch`: records its arguments, then runs the batch script at once as Slurm
/// would start it (each index of an --array in turn, with SLURM_ARRAY_TASK_ID, and
/// SLURM_CPUS_PER_TASK from --cpus-per-task, output to --output with %a filled in), and prints a
/// job id. Running jobs in the order submitted is what --dependency=afterok asks for when each
/// one succeeds; a failing task fails the submission.
const FAKE_SBATCH: &str = r#"#!/usr/bin/env bash
set -euo pipefail
printf '%s\n' "$*" >>"$FAKE_SBATCH_LOG"
array="" output=/dev/null cpus=""
while [[ $1 == -* ]]; do
    case $1 in
        --array=*) array=${1#--array=} ;;
        --output=*) output=${1#--output=} ;;
        --cpus-per-task=*) cpus=${1#--cpus-per-task=} ;;
    esac
    shift
done
script=$1
shift
if [ -n "$array" ]; then
    array=${array%%\%*}
    for ((i = ${array%-*}; i <= ${array#*-}; i++)); do
        SLURM_ARRAY_TASK_ID=$i SLURM_CPUS_PER_TASK=$cpus bash "$script" "$@" >"${output//%a/$i}" 2>&1
    done
else
    SLURM_CPUS_PER_TASK=$cpus bash "$script" "$@" >"$output" 2>&1
fi
echo "$(wc -l <"$FAKE_SBATCH_LOG");cluster"
"#;

#[test]
fn submit_sh_runs_the_shards_and_the_merge_of_the_unsharded_collection() {
    if !have_bash() {
        return;
    }
    let dir = scratch("submit");
    let bin = dir.join("bin");
    fs::create_dir(&bin).unwrap();
    let sbatch = bin.join("sbatch");
    fs::write(&sbatch, FAKE_SBATCH).unwrap();
    fs::set_permissions(&sbatch, fs::Permissions::from_mode(0o755)).unwrap();
    let log = dir.join("sbatch.log");
    let path = format!("{}:{}", s(&bin), std::env::var("PATH").unwrap_or_default());
    let out = dir.join("base");
    let mut submit = Command::new("bash");
    // submit.sh takes its defaults from PIH_* variables: none of the caller's may leak in.
    for (key, _) in std::env::vars_os() {
        if key.to_string_lossy().starts_with("PIH_") {
            submit.env_remove(key);
        }
    }
    let o = submit
        .arg(slurm_dir().join("submit.sh"))
        .args(["--controller", "linear", "--episodes", "12", "--seed", "4"])
        .args(["--shards", "8", "--cpus", "3", "--parsable", "--out"])
        .arg(&out)
        .arg("--config")
        .arg(dir.join("short.toml"))
        .arg("--pih")
        .arg(env!("CARGO_BIN_EXE_pih"))
        .args(["--", "--partition=test"])
        .env("PATH", path)
        .env("FAKE_SBATCH_LOG", &log)
        // Not what the tasks use: they take the CPUs Slurm gives them (3, from --cpus).
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    // The ids, without sbatch's ";cluster".
    assert_eq!(String::from_utf8_lossy(&o.stdout), "1 2\n");
    let calls = String::from_utf8(read(&log)).unwrap();
    let calls: Vec<&str> = calls.lines().collect();
    assert_eq!(calls.len(), 2, "{calls:?}");
    assert!(
        calls[0].starts_with("--parsable --array=0-7 --cpus-per-task=3")
            && calls[0].contains("--partition=test"),
        "{}",
        calls[0]
    );
    assert!(
        calls[1].contains("--dependency=afterok:1 --kill-on-invalid-dep=yes")
            && calls[1].contains("--partition=test"),
        "{}",
        calls[1]
    );
    for i in 0..8 {
        let shard = out.join(format!("shard-{i}"));
        let meta = json(&shard.join("meta.json"));
        assert_eq!(meta["shard"], serde_json::json!({"index": i, "count": 8}));
        assert_eq!(meta["threads"], 3, "--threads from SLURM_CPUS_PER_TASK");
        assert!(out.join(format!("logs/collect-{i}.out")).is_file());
    }
    let whole = dir.join("whole");
    collect(&dir, &whole, 12, &[]);
    assert_same_collection(&out.join("merged"), &whole, 12);
    fs::remove_dir_all(&dir).unwrap();
}
