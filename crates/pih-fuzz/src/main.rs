//! `pih-fuzz`: runs fuzz campaigns of the toolkit's loaders and writes what breaks a promise.
//!
//! ```text
//! pih-fuzz --inputs 1000000 --seed 1 --out fuzz-findings
//! pih-fuzz --target model --inputs 100000
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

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
    /// Seed of the mutations.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder the inputs that broke a promise are written to (`TARGET-INDEX.bin`).
    #[arg(long, default_value = "fuzz-findings")]
    out: PathBuf,
    /// Live bytes above which an allocation fails (the process then aborts: that input is a
    /// finding), MiB.
    #[arg(long, default_value_t = 2048)]
    ceiling_mib: usize,
}

fn main() -> ExitCode {
    let args = Args::parse();
    alloc::set_ceiling(args.ceiling_mib << 20);
    let targets = if args.target.is_empty() {
        ALL.to_vec()
    } else {
        args.target.clone()
    };
    let mut broken = 0;
    for target in targets {
        let bar = ProgressBar::new(args.inputs).with_style(
            ProgressStyle::with_template("{prefix:>13} [{bar:30}] {pos}/{len} {per_sec} eta {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_prefix(target.to_string());
        let report = campaign::run(target, args.inputs, args.seed, &mut |n| {
            if n % 256 == 0 {
                bar.set_position(n);
            }
        });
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
