//! `summary.json`: how one attempt ended, with everything needed to run it again.

use pih_control::{Outcome, STEADY_WINDOW, SafetyEvent};
use pih_sim::TestBedConfig;
use serde::Serialize;

/// Version of this file's layout; bump it when a field changes meaning or goes away.
pub const SCHEMA_VERSION: u32 = 1;

/// The summary of one attempt, as written.
#[derive(Debug, Serialize)]
pub struct Summary<'a> {
    /// Layout version, [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Version of the `pih` program that wrote it.
    pub program_version: &'static str,
    /// `stock`, `linear` or `nonlinear`.
    pub controller: &'static str,
    /// Start misalignment [ex, ey], mm.
    pub misalignment_mm: [f64; 2],
    /// Seed of the random generator.
    pub seed: u64,
    /// Whether the tip went deeper than `trajectory.insertion_depth`.
    pub inserted: bool,
    /// When it did, s from the start of the attempt (tare included); null if it did not.
    pub insertion_time_s: Option<f64>,
    /// Largest magnitude of the compensated sensed force, N.
    pub peak_force_n: f64,
    /// Mean compensated wrench over the last `steady_window_s`, N and N·m.
    pub steady_wrench: [f64; 6],
    /// Names and units of `steady_wrench`'s components.
    pub steady_wrench_components: [&'static str; 6],
    /// Frame of `steady_wrench`.
    pub steady_wrench_frame: &'static str,
    /// Length of the window `steady_wrench` averages over, s.
    pub steady_window_s: f64,
    /// Length of the attempt, s (shorter than configured when the peg went in).
    pub duration_s: f64,
    /// Control cycles run, tare included.
    pub steps: u64,
    /// Cycles whose command was held because their reading was refused.
    pub held_steps: u64,
    /// The safety event that ended the attempt (a retract or a stop); absent if none did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safety: Option<SafetyEvent>,
    /// Safety events of the attempt, held cycles and clamped steps included; absent if none.
    #[serde(skip_serializing_if = "is_zero")]
    pub safety_events: u64,
    /// The real cell the attempt ran on (`melfa://… netft://…`); absent for the simulation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cell: Option<String>,
    /// Units of `config`.
    pub config_units: &'static str,
    /// The full configuration used, defaults filled in.
    pub config: &'a TestBedConfig,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

impl<'a> Summary<'a> {
    /// The summary of `outcome` of the attempt from `misalignment_mm` [ex, ey] (mm), on the
    /// simulated test bed (set `cell` for a real one).
    pub fn new(
        controller: &'static str,
        misalignment_mm: [f64; 2],
        seed: u64,
        outcome: &Outcome,
        config: &'a TestBedConfig,
    ) -> Self {
        let w = &outcome.steady_wrench;
        Self {
            schema_version: SCHEMA_VERSION,
            program_version: env!("CARGO_PKG_VERSION"),
            controller,
            misalignment_mm,
            seed,
            inserted: outcome.inserted,
            insertion_time_s: outcome.insertion_time,
            peak_force_n: outcome.peak_force,
            steady_wrench: [w[0], w[1], w[2], w[3], w[4], w[5]],
            steady_wrench_components: ["fx_n", "fy_n", "fz_n", "mx_nm", "my_nm", "mz_nm"],
            steady_wrench_frame: "sensor S",
            steady_window_s: STEADY_WINDOW,
            duration_s: outcome.duration,
            steps: outcome.steps,
            held_steps: outcome.held_steps,
            safety: outcome.safety,
            safety_events: outcome.safety_events,
            cell: None,
            config_units: "SI",
            config,
        }
    }
}
