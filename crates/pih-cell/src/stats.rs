//! Cycle timing: per cycle, the period (time between two sends to the robot) and our compute
//! time (from the arrival of the robot's reply to the next send), summarised as p50, p99 and
//! max.
//!
//! Durations go into histograms with bins 1 % wide from 1 µs to about 20 s, allocated once, so
//! recording a cycle costs a logarithm and allocates nothing; a percentile is its bin's
//! geometric centre (within 0.5 %), the maximum is exact.

use std::fmt;
use std::time::Instant;

const BINS: usize = 1700;
const FLOOR: f64 = 1e-6;
/// ln(1.01): the width of a bin in log space.
const WIDTH: f64 = 0.009_950_330_853_168_083;

/// A log-binned histogram of durations (s).
#[derive(Debug, Clone)]
pub struct Histogram {
    bins: Box<[u32]>,
    count: u64,
    sum: f64,
    max: f64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            bins: vec![0; BINS].into_boxed_slice(),
            count: 0,
            sum: 0.0,
            max: 0.0,
        }
    }
}

impl Histogram {
    /// Adds a duration `t` (s; below 1 µs it counts as 1 µs).
    pub fn record(&mut self, t: f64) {
        let t = if t.is_finite() { t.max(0.0) } else { 0.0 };
        let i = ((t / FLOOR).max(1.0).ln() / WIDTH) as usize;
        let bin = &mut self.bins[i.min(BINS - 1)];
        *bin = bin.saturating_add(1);
        self.count += 1;
        self.sum += t;
        self.max = self.max.max(t);
    }

    /// The duration below which a fraction `q` of the records lie (s; 0 when empty).
    pub fn quantile(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = (q.clamp(0.0, 1.0) * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += u64::from(n);
            if seen >= rank {
                return (FLOOR * ((i as f64 + 0.5) * WIDTH).exp()).min(self.max);
            }
        }
        self.max
    }

    /// Count, p50, p99, p99.9, max and mean.
    pub fn summary(&self) -> Summary {
        Summary {
            count: self.count,
            p50: self.quantile(0.5),
            p99: self.quantile(0.99),
            p999: self.quantile(0.999),
            max: self.max,
            mean: if self.count == 0 {
                0.0
            } else {
                self.sum / self.count as f64
            },
        }
    }
}

/// A summary of durations, s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    /// How many.
    pub count: u64,
    /// Median, s.
    pub p50: f64,
    /// 99th percentile, s.
    pub p99: f64,
    /// 99.9th percentile, s.
    pub p999: f64,
    /// Largest, s.
    pub max: f64,
    /// Mean, s.
    pub mean: f64,
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "p50 {:.3} ms, p99 {:.3} ms, p99.9 {:.3} ms, max {:.3} ms (n = {})",
            self.p50 * 1e3,
            self.p99 * 1e3,
            self.p999 * 1e3,
            self.max * 1e3,
            self.count
        )
    }
}

/// The timing of a session's cycles.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleStats {
    /// Time between consecutive sends to the robot (the loop's period), s.
    pub period: Summary,
    /// From the arrival of the robot's reply to our next send (our compute time), s.
    pub compute: Summary,
}

impl fmt::Display for CycleStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "period {}; compute {}", self.period, self.compute)
    }
}

/// Records the timing of cycles as they happen; allocation-free after construction.
#[derive(Debug, Clone, Default)]
pub struct CycleTimer {
    period: Histogram,
    compute: Histogram,
    last_send: Option<Instant>,
    last_reply: Option<Instant>,
}

impl CycleTimer {
    /// A packet goes to the robot at `at`.
    pub fn on_send(&mut self, at: Instant) {
        if let Some(prev) = self.last_send {
            self.period.record((at - prev).as_secs_f64());
        }
        if let Some(reply) = self.last_reply.take() {
            self.compute
                .record(at.saturating_duration_since(reply).as_secs_f64());
        }
        self.last_send = Some(at);
    }

    /// The robot's reply arrived at `at`.
    pub fn on_reply(&mut self, at: Instant) {
        self.last_reply = Some(at);
    }

    /// The summaries so far.
    pub fn stats(&self) -> CycleStats {
        CycleStats {
            period: self.period.summary(),
            compute: self.compute.summary(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn percentiles_are_within_a_bin() {
        let mut h = Histogram::default();
        for k in 1..=1000 {
            h.record(k as f64 * 1e-5); // 10 µs to 10 ms, uniform
        }
        let s = h.summary();
        assert_eq!(s.count, 1000);
        assert!((s.p50 / 5.0e-3 - 1.0).abs() < 0.01, "{s}");
        assert!((s.p99 / 9.9e-3 - 1.0).abs() < 0.01, "{s}");
        assert!((s.max - 1e-2).abs() < 1e-15);
        assert!((s.mean - 5.005e-3).abs() < 1e-9);
        assert_eq!(Histogram::default().summary(), Summary::default());
        h.record(f64::NAN);
        h.record(1e9);
        assert_eq!(h.summary().count, 1002);
    }

    #[test]
    fn the_timer_measures_periods_and_compute_times() {
        let mut t = CycleTimer::default();
        let t0 = Instant::now();
        let ms = Duration::from_millis;
        for k in 0..10u64 {
            let send = t0 + ms(4 * k);
            t.on_send(send);
            t.on_reply(send + ms(3));
        }
        let s = t.stats();
        assert_eq!(s.period.count, 9);
        assert!((s.period.p50 - 4e-3).abs() < 4e-5, "{s}");
        assert!((s.compute.max - 1e-3).abs() < 1e-9, "{s}");
        let text = s.to_string();
        assert!(
            text.starts_with("period p50 ") && text.contains("max 4.000 ms (n = 9)"),
            "{s}"
        );
    }
}
