//! The files of a force-bound sweep (`pih sweep`, [`crate::sweep`]): each attempt's record (what
//! it drew and how its peak compared with its bound), the summary, and the CSV table of all
//! records.

use pih_control::{ControllerName, Fault};
use pih_core::params::{count_in, ensure};
use pih_core::{InvalidParameter, Validate};
use pih_sim::TestBedConfig;
use serde::{Deserialize, Serialize};

/// What to sweep.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SweepParams {
    /// The test bed every draw starts from (its controllers, safety monitor, geometry).
    pub config: TestBedConfig,
    /// Attempts, 1 to 10^7.
    pub attempts: u64,
    /// Seed of the draws and of the sensors' noise.
    pub seed: u64,
    /// The ranges drawn from.
    pub ranges: SweepRanges,
}

/// The ranges of the draws (log-uniform for stiffnesses and speed, uniform for the rest).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct SweepRanges {
    /// Robot stiffness on x, y, z, N/m (validation accepts 10 to 1e7).
    pub stiffness: [f64; 2],
    /// Damping ratio of the robot's stiffness controller for the body's mass.
    pub damping_ratio: [f64; 2],
    /// Foundation modulus of the contact, Pa/m.
    pub foundation_modulus: [f64; 2],
    /// Approach speed, m/s; the upper end is cut to what validation allows for the resolution.
    pub speed: [f64; 2],
    /// Largest misalignment per axis, m.
    pub misalignment: f64,
    /// Standard deviation of the sensor's f_z noise, N (the other axes scaled alike).
    pub noise_fz: [f64; 2],
    /// Most cycles of each link delay.
    pub max_delay: usize,
    /// Time in contact (after the reference reaches the fixture's top), s.
    pub contact_time: [f64; 2],
}

impl Default for SweepRanges {
    fn default() -> Self {
        Self {
            stiffness: [10.0, 1e6],
            damping_ratio: [0.5, 1.5],
            foundation_modulus: [1e10, 2e12],
            speed: [2e-4, 0.02],
            misalignment: 0.005,
            noise_fz: [0.0, 1.0],
            max_delay: 10,
            contact_time: [2.0, 10.0],
        }
    }
}

impl Validate for SweepParams {
    fn validate(&self) -> Result<(), InvalidParameter> {
        let n = self.attempts;
        ensure(
            (1..=10_000_000).contains(&n),
            "attempts",
            n,
            "1 to 10000000",
        )?;
        let r = &self.ranges;
        for (field, [lo, hi]) in [
            ("ranges.stiffness", r.stiffness),
            ("ranges.damping_ratio", r.damping_ratio),
            ("ranges.foundation_modulus", r.foundation_modulus),
            ("ranges.speed", r.speed),
            ("ranges.noise_fz", r.noise_fz),
            ("ranges.contact_time", r.contact_time),
        ] {
            ensure(
                lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi,
                field,
                format!("[{lo}, {hi}]"),
                "finite, 0 ≤ low ≤ high",
            )?;
        }
        ensure(
            r.stiffness[0] > 0.0 && r.speed[0] > 0.0 && r.foundation_modulus[0] > 0.0,
            "ranges",
            "a zero lower end",
            "stiffness, speed and modulus above 0 (drawn log-uniform)",
        )?;
        let m = r.misalignment;
        ensure(
            m.is_finite() && (0.0..=0.05).contains(&m),
            "ranges.misalignment",
            m,
            "in [0, 0.05] m",
        )?;
        count_in("ranges.max_delay", r.max_delay, 0..=100, "0 to 100 cycles")
    }
}

/// What one attempt drew.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Draw {
    /// Robot stiffness on x, y, z, N/m.
    pub stiffness_n_m: f64,
    /// Damping ratio of the robot's stiffness controller.
    pub damping_ratio: f64,
    /// Foundation modulus of the contact, Pa/m.
    pub foundation_modulus_pa_m: f64,
    /// Approach speed, m/s.
    pub speed_m_s: f64,
    /// Misalignment [ex, ey], m.
    pub misalignment_m: [f64; 2],
    /// Standard deviation of the sensor's f_z noise, N.
    pub noise_fz_n: f64,
    /// Sensor link delay, cycles.
    pub sensor_delay: usize,
    /// Command link delay, cycles.
    pub command_delay: usize,
    /// Length of the attempt after the tare, s.
    pub duration_s: f64,
}

/// Which bound an attempt was held to.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Hash)]
#[serde(rename_all = "snake_case")]
pub enum BoundKind {
    /// The theory's bound on the peak f_z.
    Theory,
    /// The force limit's bound on the peak |f| (the monitor ended the attempt).
    Limit,
}

/// How an attempt went.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Verdict {
    /// Validation refused the draw.
    Refused {
        /// The one-line reason.
        reason: String,
    },
    /// The attempt failed to run (the simulation's own check).
    Failed {
        /// The one-line reason.
        reason: String,
    },
    /// The attempt ran; its peak against its bound.
    Checked {
        /// Which bound.
        bound: BoundKind,
        /// The bound, N.
        bound_n: f64,
        /// The peak compared with it (f_z for the theory, |f| for the limit), N.
        peak_n: f64,
        /// The model's own peak, before the impact and noise allowances, N.
        model_n: f64,
        /// The fault for which the safety monitor ended the attempt, if it did.
        safety: Option<Fault>,
    },
}

/// One attempt of the sweep.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SweepRecord {
    /// Index of the attempt.
    pub attempt: u64,
    /// The controller.
    pub controller: ControllerName,
    /// What it drew (the draw validation accepted).
    pub draw: Draw,
    /// The fields validation named for each draw it refused before that one.
    pub refused: Vec<String>,
    /// How it went.
    pub verdict: Verdict,
}

impl SweepRecord {
    /// Whether the peak exceeded its bound.
    pub fn violation(&self) -> bool {
        // A NaN peak is a violation too: it shows no bound held.
        matches!(self.verdict, Verdict::Checked { bound_n, peak_n, .. }
            if peak_n.partial_cmp(&bound_n) != Some(std::cmp::Ordering::Less)
                && peak_n != bound_n)
    }

    /// peak / bound, for a checked attempt.
    pub fn ratio(&self) -> Option<f64> {
        match self.verdict {
            Verdict::Checked {
                bound_n, peak_n, ..
            } => Some(peak_n / bound_n),
            _ => None,
        }
    }
}

/// The counts of one controller.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct ControllerCounts {
    /// Attempts.
    pub attempts: u64,
    /// Draws validation refused on the way to the attempts' configurations.
    pub refused_draws: u64,
    /// Attempts that found no configuration validation accepts in [`MAX_DRAWS`] draws.
    pub gave_up: u64,
    /// Failed to run.
    pub failed: u64,
    /// Held to the theory's bound.
    pub theory: u64,
    /// Held to the force limit's bound.
    pub limit: u64,
    /// Peaks beyond their bound.
    pub violations: u64,
    /// Largest peak / bound.
    pub max_ratio: f64,
    /// Median peak / bound.
    pub median_ratio: f64,
}

/// What a sweep found.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SweepSummary {
    /// The parameters.
    pub params: SweepParams,
    /// Per controller, in the order stock, linear, nonlinear.
    pub controllers: Vec<(ControllerName, ControllerCounts)>,
    /// Attempts checked in all.
    pub checked: u64,
    /// Violations in all.
    pub violations: u64,
    /// The fields validation named for the draws it refused, and their counts.
    pub refusals: Vec<(String, u64)>,
    /// The reasons runs failed and their counts.
    pub failures: Vec<(String, u64)>,
    /// The attempts that violated their bound (at most 100).
    pub worst: Vec<SweepRecord>,
}

/// The records as CSV, one row per attempt (mm, N, s where a person reads them).
pub fn table(records: &[SweepRecord]) -> String {
    let mut s = String::from(
        "attempt,controller,stiffness_n_m,damping_ratio,foundation_modulus_pa_m,speed_mm_s,ex_mm,\
         ey_mm,noise_fz_n,sensor_delay,command_delay,duration_s,status,bound,bound_n,peak_n,\
         model_n,safety,violation\n",
    );
    for r in records {
        let d = &r.draw;
        let (status, bound, bound_n, peak_n, model_n, safety) = match &r.verdict {
            Verdict::Refused { .. } => ("refused", "", f64::NAN, f64::NAN, f64::NAN, ""),
            Verdict::Failed { .. } => ("failed", "", f64::NAN, f64::NAN, f64::NAN, ""),
            Verdict::Checked {
                bound,
                bound_n,
                peak_n,
                model_n,
                safety,
            } => (
                "checked",
                match bound {
                    BoundKind::Theory => "theory",
                    BoundKind::Limit => "limit",
                },
                *bound_n,
                *peak_n,
                *model_n,
                safety.map_or("", |f| f.as_str()),
            ),
        };
        let num = |v: f64| {
            if v.is_finite() {
                format!("{v:.6}")
            } else {
                String::new()
            }
        };
        s.push_str(&format!(
            "{},{},{:.6e},{:.4},{:.6e},{:.6},{:.4},{:.4},{:.4},{},{},{:.3},{status},{bound},{},{},{},{safety},{}\n",
            r.attempt,
            r.controller.as_str(),
            d.stiffness_n_m,
            d.damping_ratio,
            d.foundation_modulus_pa_m,
            d.speed_m_s * 1e3,
            d.misalignment_m[0] * 1e3,
            d.misalignment_m[1] * 1e3,
            d.noise_fz_n,
            d.sensor_delay,
            d.command_delay,
            d.duration_s,
            num(bound_n),
            num(peak_n),
            num(model_n),
            r.violation(),
        ));
    }
    s
}
