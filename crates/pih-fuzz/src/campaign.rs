//! A campaign: the inputs of one target, each run behind `catch_unwind` with its memory peak
//! measured, and a report of what the target did with them.

use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::alloc;
use crate::mutate::Mutator;
use crate::targets::Target;

/// Most bytes one input may make live at once: a fixed allowance plus what a compressed image of
/// the input's size may legitimately expand into (deflate: at most 1032 bytes per byte).
pub fn memory_bound(input_len: usize) -> usize {
    (32 << 20) + 1100 * input_len
}

/// One input that broke a promise.
#[derive(Debug, Clone)]
pub struct Finding {
    /// Its index in the campaign ([`Mutator::input`] rebuilds it).
    pub index: u64,
    /// What went wrong: the panic's message, or the memory peak against its bound.
    pub what: String,
    /// The input, as run (after the target's fixup).
    pub input: Vec<u8>,
}

/// What a campaign found.
#[derive(Debug, Clone)]
pub struct Report {
    /// The target.
    pub target: Target,
    /// The campaign's seed.
    pub seed: u64,
    /// Inputs run (the seeds included).
    pub inputs: u64,
    /// Inputs the target accepted.
    pub accepted: u64,
    /// Inputs it refused with an error.
    pub refused: u64,
    /// Panics and memory peaks beyond [`memory_bound`].
    pub findings: Vec<Finding>,
    /// Largest peak of live bytes an input caused, above what was live before it (0 when the
    /// counting allocator is not installed).
    pub max_peak_bytes: usize,
    /// Wall time, s.
    pub seconds: f64,
    /// The most frequent refusals (first 60 characters of the message) and their counts.
    pub refusals: Vec<(String, u64)>,
}

/// A folder the target writes its files in, removed when dropped.
#[derive(Debug)]
pub struct Scratch(PathBuf);

impl Scratch {
    /// A fresh folder under the system's temporary directory for `target`.
    pub fn new(target: Target) -> std::io::Result<Self> {
        let dir = std::env::temp_dir().join(format!("pih-fuzz-{}-{target}", std::process::id()));
        std::fs::create_dir_all(&dir)?;
        Ok(Self(dir))
    }

    /// Its path.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The mutator of `target`'s campaign with `seed`.
pub fn mutator(target: Target, seed: u64, scratch: &Scratch) -> Result<Mutator, String> {
    let seeds = target.seeds(scratch.path())?;
    Ok(Mutator::new(
        seeds,
        target.dictionary(),
        target.max_len(),
        seed,
    ))
}

/// Runs inputs `0..inputs` of `target` with `seed`; `tick` is called after each with the number
/// done. Panics are caught and reported (their messages are not printed while it runs).
pub fn run(
    target: Target,
    inputs: u64,
    seed: u64,
    tick: &mut dyn FnMut(u64),
) -> Result<Report, String> {
    run_range(target, 0..inputs, seed, tick)
}

/// [`run`] for the inputs `range` only (to rerun the neighbourhood of a finding).
pub fn run_range(
    target: Target,
    range: std::ops::Range<u64>,
    seed: u64,
    tick: &mut dyn FnMut(u64),
) -> Result<Report, String> {
    let inputs = range.end.saturating_sub(range.start);
    let scratch = Scratch::new(target).map_err(|e| format!("scratch folder: {e}"))?;
    let mutator = mutator(target, seed, &scratch)?;
    let started = Instant::now();
    let mut report = Report {
        target,
        seed,
        inputs,
        accepted: 0,
        refused: 0,
        findings: Vec::new(),
        max_peak_bytes: 0,
        seconds: 0.0,
        refusals: Vec::new(),
    };
    let mut refusals = std::collections::BTreeMap::<String, u64>::new();
    let hook = panic::take_hook();
    panic::set_hook(Box::new(|_| {}));
    for (done, i) in range.enumerate() {
        let mut input = mutator.input(i);
        target.fixup(&mut input);
        let base = alloc::live();
        alloc::reset_peak();
        let outcome = panic::catch_unwind(AssertUnwindSafe(|| target.run(&input, scratch.path())));
        let peak = alloc::peak().saturating_sub(base);
        report.max_peak_bytes = report.max_peak_bytes.max(peak);
        match outcome {
            Ok(Ok(())) => report.accepted += 1,
            Ok(Err(message)) => {
                report.refused += 1;
                let message = message.replace(&scratch.path().display().to_string(), "");
                let key: String = message.chars().take(60).collect();
                *refusals.entry(key).or_default() += 1;
            }
            Err(payload) => report.findings.push(Finding {
                index: i,
                what: format!("panic: {}", panic_message(payload.as_ref())),
                input: input.clone(),
            }),
        }
        if peak > memory_bound(input.len()) {
            report.findings.push(Finding {
                index: i,
                what: format!(
                    "{peak} bytes live at once for a {}-byte input (bound {})",
                    input.len(),
                    memory_bound(input.len())
                ),
                input,
            });
        }
        tick(done as u64 + 1);
    }
    panic::set_hook(hook);
    report.seconds = started.elapsed().as_secs_f64();
    let mut refusals: Vec<(String, u64)> = refusals.into_iter().collect();
    refusals.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    refusals.truncate(8);
    report.refusals = refusals;
    Ok(report)
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(not a string)".into()
    }
}
