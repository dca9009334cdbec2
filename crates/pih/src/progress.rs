//! The progress bar of long commands, on stderr. indicatif hides it when stderr is not a
//! terminal, so logs and tests see only the final report.

use std::sync::OnceLock;

use indicatif::{MultiProgress, ProgressBar, ProgressState, ProgressStyle};

/// The bars of one process, drawn together: `pih reproduce` shows its stage bar above the bar of
/// the stage it runs.
fn bars() -> &'static MultiProgress {
    static BARS: OnceLock<MultiProgress> = OnceLock::new();
    BARS.get_or_init(MultiProgress::new)
}

/// Draws `bar` with the process's other bars (below them) and returns it.
pub fn attach(bar: ProgressBar) -> ProgressBar {
    bars().add(bar)
}

/// A bar over `total` episodes of which `done` are finished already (resumed): episodes done,
/// rate and time left.
pub fn episodes(total: u64, done: u64) -> ProgressBar {
    let bar = attach(ProgressBar::new(total));
    let style =
        ProgressStyle::with_template("{pos}/{len} episodes  {rate}  ETA {eta}  [{wide_bar}]")
            .map(|s| {
                s.progress_chars("=> ").with_key(
                    "rate",
                    |st: &ProgressState, w: &mut dyn std::fmt::Write| {
                        let _ = write!(w, "{:.1} episodes/s", st.per_sec());
                    },
                )
            })
            // The template is fixed; should it ever be refused, the default bar still shows progress.
            .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_position(done);
    // The resumed episodes took no time in this run: they must not inflate the rate.
    bar.reset_eta();
    bar
}
