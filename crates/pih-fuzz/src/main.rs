//! `pih-fuzz`: runs fuzz campaigns of the toolkit's loaders and writes what breaks a promise.
//!
//! ```text
//! pih-fuzz --inputs 1000000 --seed 1 --out fuzz-findings
//! pih-fuzz --target model --inputs 100000
//! ```

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use pih_fuzz::alloc::{self, CountingAlloc};
use pih_fuzz::{ALL, Target, campaign};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// Fuzzes the toolkit's parsers and loaders.
#[derive(Parser)]
#[command(version)]
struct Args {
    /// Targets to fuzz (all by default); repeat or separate with commas.
    #[arg(long, value_delimiter = ',')]
    target: Vec<Target>,
    /// Inputs per target, the seeds included.
    #[arg(long, default_value_t = 100_000)]
    inputs: u64,
    /// Index of the first input (to rerun the neighbourhood of a finding).
    #[arg(long, default_value_t = 0)]
    first: u64,
    /// An input that runs longer than this is a finding: its index is printed and the run ends
    /// (exit code 3), s.
    #[arg(long, default_value_t = 10.0)]
    timeout_s: f64,
    /// Write input I of each target (as run, after its fixup) to --out instead of running.
    #[arg(long, value_name = "I")]
    save_input: Option<u64>,
    /// Seed of the mutations.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder the inputs that broke a promise are written to (`TARGET-INDEX.bin`).
    #[arg(long, default_value = "fuzz-findings")]
    out: PathBuf,
    /// Live bytes above which an allocation fails (the process then aborts: that input is a
    /// finding), MiB: 64 to 1048576 (below 64 the harness itself cannot run).
    #[arg(long, default_value_t = 2048, value_parser = clap::value_parser!(u64).range(64..=1 << 20))]
    ceiling_mib: u64,
}

fn main() -> ExitCode {
    let args = Args::parse();
    if !(args.timeout_s.is_finite() && (0.1..=86_400.0).contains(&args.timeout_s)) {
        eprintln!(
            "error: --timeout-s = {}: must be seconds in [0.1, 86400]",
            args.timeout_s
        );
        return ExitCode::from(2);
    }
    // clap bounds it to 2^20 MiB, so the bytes fit.
    alloc::set_ceiling(usize::try_from(args.ceiling_mib << 20).unwrap_or(usize::MAX));
    let targets = if args.target.is_empty() {
        ALL.to_vec()
    } else {
        args.target.clone()
    };
    if let Some(i) = args.save_input {
        return save_inputs(&targets, i, &args);
    }
    let mut broken = 0;
    for target in targets {
        let bar = ProgressBar::new(args.inputs).with_style(
            ProgressStyle::with_template("{prefix:>13} [{bar:30}] {pos}/{len} {per_sec} eta {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_prefix(target.to_string());
        let range = args.first..args.first.saturating_add(args.inputs);
        let watch = watchdog(target, args.first, args.timeout_s);
        let report = campaign::run_range(target, range, args.seed, &mut |n| {
            watch.store(n, Ordering::Relaxed);
            if n % 256 == 0 {
                bar.set_position(n);
            }
        });
        watch.store(u64::MAX, Ordering::Relaxed);
        bar.finish_and_clear();
        let report = match report {
            Ok(r) => r,
            Err(e) => {
                eprintln!("error: {target}: {e}");
                return ExitCode::from(2);
            }
        };
        println!(
            "{:<13} {:>9} inputs in {:>7.1} s: {:>9} accepted, {:>9} refused, {} findings, peak {:.1} MiB",
            target.to_string(),
            report.inputs,
            report.seconds,
            report.accepted,
            report.refused,
            report.findings.len(),
            report.max_peak_bytes as f64 / f64::from(1 << 20),
        );
        for (message, count) in &report.refusals {
            println!("{:>15} {count:>9} × {message}", "");
        }
        for f in &report.findings {
            broken += 1;
            let path = args.out.join(format!("{target}-{}.bin", f.index));
            let saved =
                std::fs::create_dir_all(&args.out).and_then(|()| std::fs::write(&path, &f.input));
            match saved {
                Ok(()) => println!("  input {} ({}): {}", f.index, path.display(), f.what),
                Err(e) => println!("  input {} (not saved: {e}): {}", f.index, f.what),
            }
        }
    }
    if broken > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

/// A thread that ends the process when the count in the returned cell stops moving for
/// `timeout_s` (u64::MAX: the campaign is over).
fn watchdog(target: Target, first: u64, timeout_s: f64) -> Arc<AtomicU64> {
    let done = Arc::new(AtomicU64::new(0));
    let seen = done.clone();
    std::thread::spawn(move || {
        let mut last = (0, Instant::now());
        loop {
            std::thread::sleep(Duration::from_millis(100));
            let n = seen.load(Ordering::Relaxed);
            if n == u64::MAX {
                return;
            }
            if n != last.0 {
                last = (n, Instant::now());
            } else if last.1.elapsed().as_secs_f64() > timeout_s {
                let i = first + n;
                eprintln!(
                    "finding: {target} input {i} ran for more than {timeout_s} s (rerun it alone \
                     with --target {target} --save-input {i})"
                );
                std::process::exit(3);
            }
        }
    });
    done
}

fn save_inputs(targets: &[Target], i: u64, args: &Args) -> ExitCode {
    for &target in targets {
        let saved = campaign::Scratch::new(target)
            .map_err(|e| e.to_string())
            .and_then(|scratch| campaign::mutator(target, args.seed, &scratch))
            .and_then(|m| {
                let mut input = m.input(i);
                target.fixup(&mut input);
                let path = args.out.join(format!("{target}-{i}.bin"));
                std::fs::create_dir_all(&args.out)
                    .and_then(|()| std::fs::write(&path, &input))
                    .map_err(|e| e.to_string())?;
                Ok(path)
            });
        match saved {
            Ok(path) => println!("wrote {}", path.display()),
            Err(e) => {
                eprintln!("error: {target}: {e}");
                return ExitCode::from(2);
            }
        }
    }
    ExitCode::SUCCESS
}
