//! The force signature of an attempt: the compensated wrench at quasi-steady state, recorded as
//! the paper does (section V-B): the attempt runs until the online convergence criterion holds on
//! the vertical force, and the signature is the mean wrench over the window in which it held.

use nalgebra::Vector6;
use pih_control::{
    ControlError, ControllerKind, ConvergenceDetector, ConvergenceParams, eta_from_noise,
};
use serde::{Deserialize, Serialize};

use crate::config::TestBedConfig;
use crate::episode::{Episode, Outcome, Sample, Scenario};
use crate::error::SimError;

/// How signatures are recorded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SignatureParams {
    /// Length of a convergence window, s (the paper: 1 s).
    pub window: f64,
    /// Consecutive calm windows that make convergence (the paper: 2).
    pub consecutive: usize,
    /// η_th, N. Absent: from the noise of f_z measured during the tare, by
    /// [`pih_control::eta_from_noise`].
    pub eta: Option<f64>,
    /// End the attempt as soon as the force has converged (the paper's use of the criterion);
    /// otherwise run it to its full duration (for the convergence analysis).
    pub stop_at_convergence: bool,
    /// Mean f_z a window needs for the force to count as settled in contact, N: the criterion
    /// alone would also accept the noise of free space, or of a peg sliding into the hole.
    pub contact_force: f64,
}

impl Default for SignatureParams {
    fn default() -> Self {
        Self {
            window: 1.0,
            consecutive: 2,
            eta: None,
            stop_at_convergence: true,
            contact_force: 1.0,
        }
    }
}

impl SignatureParams {
    /// Checks the window (at least two control cycles, at most 60 s), the count and η_th.
    pub fn validate(&self, dt: f64) -> Result<(), SimError> {
        if !(self.window.is_finite() && self.window >= 2.0 * dt && self.window <= 60.0) {
            return Err(SimError::invalid(
                "signature.window",
                self.window,
                "between two control periods and 60 s",
            ));
        }
        if self.consecutive == 0 || self.consecutive > 100 {
            return Err(SimError::invalid(
                "signature.consecutive",
                self.consecutive,
                "an integer in 1..=100",
            ));
        }
        if !(self.contact_force.is_finite() && self.contact_force >= 0.0) {
            return Err(SimError::invalid(
                "signature.contact_force",
                self.contact_force,
                "a finite number >= 0 (N)",
            ));
        }
        if let Some(eta) = self.eta
            && !(eta.is_finite() && eta > 0.0)
        {
            return Err(SimError::invalid(
                "signature.eta",
                eta,
                "a finite number > 0 (N)",
            ));
        }
        Ok(())
    }

    /// Control cycles per window.
    pub fn window_steps(&self, dt: f64) -> usize {
        ((self.window / dt).round() as usize).max(2)
    }
}

/// What an attempt yields for learning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Signature {
    /// Mean compensated wrench (sensor frame S, N and N·m) over the window in which the force
    /// converged, or over the last complete window if it did not.
    pub wrench: Vector6<f64>,
    /// Time from the start of the attempt to the end of the window in which the criterion held
    /// in contact, s.
    pub converged_at: Option<f64>,
    /// η_th used, N.
    pub eta: f64,
    /// Standard deviation of the raw f_z during the tare, N.
    pub noise_std: f64,
    /// How the attempt ended.
    pub outcome: Outcome,
}

fn control(e: ControlError) -> SimError {
    SimError::Control(e)
}

/// Runs one attempt and records its signature, handing every sample (from the end of the tare)
/// to `on_sample`. The convergence windows start when the reference starts to move.
pub fn record_signature(
    cfg: &TestBedConfig,
    kind: &ControllerKind,
    scenario: &Scenario,
    seed: u64,
    params: &SignatureParams,
    mut on_sample: impl FnMut(&Sample),
) -> Result<Signature, SimError> {
    params.validate(cfg.timing.dt)?;
    let mut ep = Episode::new(cfg, kind, scenario, seed)?;
    let window = params.window_steps(cfg.timing.dt);
    let noise_std = ep.tare_noise()[2];
    let eta = params
        .eta
        .unwrap_or_else(|| eta_from_noise(noise_std, window))
        .max(f64::MIN_POSITIVE);
    let mut detector = ConvergenceDetector::new(ConvergenceParams {
        window,
        eta,
        consecutive: params.consecutive,
        min_mean: params.contact_force,
    })
    .map_err(control)?;
    let mut sum = Vector6::zeros();
    let mut in_window = 0usize;
    let mut last_window = None;
    let mut converged = None;
    while let Some(s) = ep.step() {
        on_sample(&s);
        sum += s.wrench;
        in_window += 1;
        if let Some(w) = detector.push(s.wrench[2]) {
            let mean = sum / in_window as f64;
            (sum, in_window) = (Vector6::zeros(), 0);
            last_window = Some(mean);
            if converged.is_none() && detector.converged().is_some_and(|c| c.index == w.index) {
                converged = Some((mean, s.t + cfg.timing.dt));
                if params.stop_at_convergence {
                    ep.stop();
                }
            }
        }
    }
    let outcome = ep.outcome();
    let partial = if in_window > 0 {
        sum / in_window as f64
    } else {
        Vector6::zeros()
    };
    let (wrench, converged_at) = match converged {
        Some((w, t)) => (w, Some(t)),
        None => (last_window.unwrap_or(partial), None),
    };
    Ok(Signature {
        wrench,
        converged_at,
        eta,
        noise_std,
        outcome,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_controllers_converge_and_the_signature_is_the_settled_wrench() {
        let cfg = TestBedConfig::default();
        for name in ["linear", "nonlinear"] {
            let kind = cfg.controllers.kind(name).unwrap();
            let mut n = 0;
            let s = record_signature(
                &cfg,
                &kind,
                &Scenario::misaligned(0.002, -0.001),
                4,
                &SignatureParams::default(),
                |_| n += 1,
            )
            .unwrap();
            let t = s
                .converged_at
                .unwrap_or_else(|| panic!("{name} did not converge"));
            assert!(!s.outcome.inserted);
            // It stopped at convergence: the samples handed out end there.
            assert!(
                (s.outcome.duration - t).abs() < 0.01,
                "{name}: {} vs {t}",
                s.outcome.duration
            );
            assert!(s.wrench[2] > 3.0, "{name}: {}", s.wrench);
            assert!(
                s.noise_std > 0.5 * cfg.sensor.noise_std[2]
                    && s.noise_std < 1.5 * cfg.sensor.noise_std[2],
                "{name}: tare noise {}",
                s.noise_std
            );
            assert!(n > 1000);
        }
    }

    #[test]
    fn an_inserted_peg_ends_the_attempt_early() {
        let cfg = TestBedConfig::default();
        let kind = cfg.controllers.kind("linear").unwrap();
        let p = SignatureParams {
            stop_at_convergence: false,
            ..Default::default()
        };
        let s = record_signature(
            &cfg,
            &kind,
            &Scenario::misaligned(0.0002, 0.0001),
            4,
            &p,
            |_| {},
        )
        .unwrap();
        assert!(s.outcome.inserted && s.outcome.duration < 10.0);
    }

    #[test]
    fn bad_parameters_name_the_field() {
        let cfg = TestBedConfig::default();
        let kind = cfg.controllers.kind("linear").unwrap();
        for (p, field) in [
            (
                SignatureParams {
                    window: 0.001,
                    ..Default::default()
                },
                "signature.window",
            ),
            (
                SignatureParams {
                    consecutive: 0,
                    ..Default::default()
                },
                "signature.consecutive",
            ),
            (
                SignatureParams {
                    eta: Some(-1.0),
                    ..Default::default()
                },
                "signature.eta",
            ),
        ] {
            let err = record_signature(&cfg, &kind, &Scenario::misaligned(0.0, 0.0), 1, &p, |_| {})
                .unwrap_err();
            assert!(err.to_string().contains(field), "{err}");
        }
    }
}
