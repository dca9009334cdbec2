//! A short campaign of every target: the fuzzing CI runs (the long one is `pih-fuzz`).

use pih_fuzz::alloc::{self, CountingAlloc};
use pih_fuzz::{ALL, campaign};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[test]
fn no_loader_panics_or_takes_unbounded_memory_on_mutated_inputs() {
    alloc::set_ceiling(4 << 30);
    let inputs = std::env::var("PIH_FUZZ_INPUTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1500);
    let mut failures = Vec::new();
    for target in ALL {
        let report = campaign::run(target, inputs, 7, &mut |_| {}).unwrap();
        assert!(alloc::installed());
        // The mutants must reach past the first check: some are accepted, some refused.
        assert!(report.refused > 0, "{target}: nothing refused");
        assert!(
            report.accepted > 0,
            "{target}: nothing accepted beyond the seeds"
        );
        for f in report.findings {
            failures.push(format!("{target} input {}: {}", f.index, f.what));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
