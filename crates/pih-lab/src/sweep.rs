//! The force-bound sweep: randomized attempts across the ranges validation accepts, each one's
//! peak force against the bound the theory predicts for it (`pih_control::bounds`), or against the
//! safety monitor's force limit when the monitor ended it.
//!
//! Each attempt draws, from its own random stream, the robot's stiffness (and a damping ratio),
//! the contact's stiffness, the approach speed, the misalignment, the sensor's noise and the
//! link's delays, and runs one controller (stock, linear, nonlinear in turn) on the test bed.
//! A drawn configuration that validation refuses is counted as refused, with the reason; one that
//! it accepts must keep its bound:
//!
//! - monitor did not act: the peak sensed f_z (the force the theory speaks of, opposing the
//!   approach) ≤ the loop model's peak (the linear controller's fixed point and overshoot, the
//!   nonlinear one's f_sat and creep over the attempt, the stock one's advance) + the body's
//!   impact on the stiffest contact + 7 σ of the sensor's noise + (linear controller) the kick
//!   of the largest command step that noise can cause (`bounds::linear_noise_step`, passed to
//!   the contact by the robot's spring and damper: `bounds::command_step_force`);
//! - monitor retracted or stopped the attempt: the peak |f| ≤ the force limit + the rise over
//!   the cycles the monitor cannot see (`TestBedConfig::blind_rise`: the cycle it acts in, the
//!   link's delays and the robot's lag, each at most K_s·v·dt) + the impact + 7 σ + the kick.
//!
//! A sweep writes its records in chunks (`chunks/NNNNNN.json`, one per [`CHUNK`] attempts,
//! each atomically), so an interrupted sweep resumes where it stopped; `sweep.csv`,
//! `summary.json` and the figures come from all chunks at the end. Results do not depend on the
//! number of threads.

use std::path::{Path, PathBuf};

use pih_control::bounds::{LoopModel, command_step_force, impact_force, linear_noise_step};
use pih_control::{ControllerName, Flow, Reaction};
use pih_core::{Valid, Validate, files};
use pih_sim::{Scenario, TestBedConfig, controller, start_episode};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::error::LabError;
use crate::figures::save_figure;
use crate::figures::sweep::SweepFigure;
pub use crate::formats::sweep::{
    BoundKind, ControllerCounts, Draw, SweepParams, SweepRanges, SweepRecord, SweepSummary,
    Verdict, table,
};
use crate::progress::{Progress, TaskKind};
use crate::threads::thread_pool;

/// Attempts per chunk file.
pub const CHUNK: u64 = 1000;
/// Standard deviations of the sensor's noise a peak may add to a bound.
pub const NOISE_SIGMAS: f64 = 7.0;

/// What a sweep wrote.
#[derive(Debug, Clone)]
pub struct SweepReport {
    /// The summary.
    pub summary: SweepSummary,
    /// Attempts run now (the rest came from chunks of an earlier run).
    pub ran: u64,
    /// The files written.
    pub written: Vec<PathBuf>,
}

const CONTROLLERS: [ControllerName; 3] = [
    ControllerName::Stock,
    ControllerName::Linear,
    ControllerName::Nonlinear,
];

/// Most draws an attempt makes before it gives up on finding one validation accepts.
pub const MAX_DRAWS: usize = 1000;

/// Draws the next parameters and configuration of an attempt from its stream `rng`.
pub fn draw(params: &SweepParams, rng: &mut ChaCha8Rng) -> (Draw, TestBedConfig) {
    let r = &params.ranges;
    let mut log_uniform =
        |[lo, hi]: [f64; 2]| (lo.ln() + rng.random::<f64>() * (hi / lo).ln()).exp();
    let k = log_uniform(r.stiffness);
    let k_f = log_uniform(r.foundation_modulus);
    let v = log_uniform(r.speed);
    let mut uniform = |[lo, hi]: [f64; 2]| lo + rng.random::<f64>() * (hi - lo);
    let zeta = uniform(r.damping_ratio);
    let noise = uniform(r.noise_fz);
    let contact = uniform(r.contact_time);
    let m = r.misalignment;
    let e = [uniform([-m, m]), uniform([-m, m])];
    let sensor_delay = rng.random_range(0..=r.max_delay);
    let command_delay = rng.random_range(0..=r.max_delay);

    let mut cfg = params.config;
    let mass = cfg.body.mass;
    cfg.stiffness.translational = [k; 3];
    cfg.stiffness.translational_damping = [2.0 * zeta * (k * mass).sqrt(); 3];
    cfg.contact.foundation_modulus = k_f;
    // The fastest the contact's resolution and the monitor's step limit allow, at most.
    let dt = cfg.timing.dt;
    let fastest = (0.1 * cfg.contact.resolution / dt).min(0.5 * cfg.safety.max_step / dt);
    let v = v.min(fastest);
    cfg.trajectory.speed = v;
    let base = params.config.sensor.noise_std;
    let scale = if base[2] > 0.0 { noise / base[2] } else { 0.0 };
    cfg.sensor.noise_std = base.map(|s| s * scale);
    cfg.timing.sensor_delay = sensor_delay;
    cfg.timing.command_delay = command_delay;
    let duration = cfg.trajectory.start_height / v + contact;
    cfg.trajectory.duration = duration.min(3600.0);
    let draw = Draw {
        stiffness_n_m: k,
        damping_ratio: zeta,
        foundation_modulus_pa_m: k_f,
        speed_m_s: v,
        misalignment_m: e,
        noise_fz_n: noise,
        sensor_delay,
        command_delay,
        duration_s: cfg.trajectory.duration,
    };
    (draw, cfg)
}

/// Runs attempt `i`: draws from its own stream until validation accepts a configuration (the
/// refused draws are counted by the field validation named), then runs it.
pub fn attempt(params: &SweepParams, i: u64) -> SweepRecord {
    let name = CONTROLLERS[(i % 3) as usize];
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    rng.set_stream(i);
    let mut refused = Vec::new();
    let (draw, cfg) = loop {
        let (draw, cfg) = draw(params, &mut rng);
        match cfg.check() {
            Ok(c) => break (draw, c),
            Err(e) => {
                refused.push(e.field.to_string());
                if refused.len() >= MAX_DRAWS {
                    return SweepRecord {
                        attempt: i,
                        controller: name,
                        draw,
                        refused,
                        verdict: Verdict::Refused {
                            reason: e.to_string(),
                        },
                    };
                }
            }
        }
    };
    let record = |verdict| SweepRecord {
        attempt: i,
        controller: name,
        draw,
        refused: refused.clone(),
        verdict,
    };
    let scenario = Scenario::misaligned(draw.misalignment_m[0], draw.misalignment_m[1]);
    let seed = params.seed ^ i.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let mut peak_fz = 0.0f64;
    let outcome = start_episode(&cfg, controller(&cfg, name), &scenario, seed).and_then(|ep| {
        ep.run(|s| {
            if !s.held() && s.wrench[2].is_finite() {
                peak_fz = peak_fz.max(s.wrench[2]);
            }
            Flow::Continue
        })
    });
    let outcome = match outcome {
        Ok(o) => o,
        Err(e) => {
            return record(Verdict::Failed {
                reason: e.to_string(),
            });
        }
    };
    record(judge(&cfg, name, &draw, peak_fz, &outcome))
}

/// The theory's bound on the peak sensed f_z of one attempt, N, and its parts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TheoryBound {
    /// The loop model's peak (`bounds::LoopModel`), N.
    pub model_n: f64,
    /// The body's impact on the stiffest contact, N.
    pub impact_n: f64,
    /// [`NOISE_SIGMAS`] standard deviations of the sensor's f_z noise, N.
    pub noise_n: f64,
    /// (Linear controller) the kick of the largest command step noise can cause, N.
    pub kick_n: f64,
}

impl TheoryBound {
    /// The bound: the model's peak plus the impact, the noise and the kick, N.
    pub fn total(&self) -> f64 {
        self.model_n + self.impact_n + self.noise_n + self.kick_n
    }
}

/// The bound the theory predicts for an attempt of controller `name` on `cfg` (its robot
/// stiffness on z and approach speed as drawn in `draw`) lasting `cycles` control cycles.
pub fn theory_bound(
    cfg: &TestBedConfig,
    name: ControllerName,
    draw: &Draw,
    cycles: usize,
) -> TheoryBound {
    let dt = cfg.timing.dt;
    let step = draw.speed_m_s * dt;
    let k_s = draw.stiffness_n_m;
    let model = LoopModel {
        stiffness: k_s,
        step,
        delay: cfg.loop_delay(2),
        cycles,
    };
    let model_n = match name {
        ControllerName::Stock => model.stock_peak(),
        ControllerName::Linear => {
            model.linear_peak(&cfg.controllers.linear, cfg.controllers.linear.gain[2])
        }
        ControllerName::Nonlinear => model.nonlinear_peak(&cfg.controllers.nonlinear),
        ControllerName::BoundedNonlinear => {
            model.bounded_nonlinear_peak(&cfg.controllers.bounded_nonlinear)
        }
    };
    let impact_n = impact_force(draw.speed_m_s, cfg.body.mass, cfg.face_contact_stiffness());
    let noise_n = NOISE_SIGMAS * cfg.sensor.noise_std[2];
    // The linear controller turns noise into command steps, which the robot's spring and damper
    // pass to the contact; the nonlinear one's step stays within [0, Δx_r] whatever the force,
    // as does the bounded one's within [-ε/(1-ε) Δx_r, Δx_r], and the stock one does not listen
    // to the sensor.
    let kick_n = match name {
        ControllerName::Linear => {
            let l = &cfg.controllers.linear;
            let step = linear_noise_step(l.gain[2], l.gamma, noise_n);
            command_step_force(step, k_s, cfg.stiffness.translational_damping[2], dt)
        }
        ControllerName::Stock | ControllerName::Nonlinear | ControllerName::BoundedNonlinear => 0.0,
    };
    TheoryBound {
        model_n,
        impact_n,
        noise_n,
        kick_n,
    }
}

/// The bound of an attempt and its peak against it.
fn judge(
    cfg: &Valid<TestBedConfig>,
    name: ControllerName,
    draw: &Draw,
    peak_fz: f64,
    outcome: &pih_control::Outcome,
) -> Verdict {
    let cycles = (cfg.trajectory.duration / cfg.timing.dt).ceil() as usize;
    let TheoryBound {
        model_n,
        impact_n: impact,
        noise_n: noise,
        kick_n: kick,
    } = theory_bound(cfg, name, draw, cycles);
    let ended = outcome
        .safety
        .filter(|e| matches!(e.reaction, Reaction::Retract | Reaction::Stop));
    match ended {
        None => Verdict::Checked {
            bound: BoundKind::Theory,
            bound_n: model_n + impact + noise + kick,
            peak_n: peak_fz,
            model_n,
            safety: None,
        },
        Some(e) => Verdict::Checked {
            bound: BoundKind::Limit,
            bound_n: cfg.safety.max_force + cfg.blind_rise() + impact + noise + kick,
            peak_n: outcome.peak_force,
            model_n,
            safety: Some(e.fault),
        },
    }
}

/// Runs (or continues) the sweep `params` in `out`.
pub fn sweep(
    params: &Valid<SweepParams>,
    out: &Path,
    threads: Option<usize>,
    progress: &dyn Progress,
) -> Result<SweepReport, LabError> {
    let pool = thread_pool(threads)?;
    let chunks = out.join("chunks");
    files::create_dir(&chunks)?;
    open(out, params)?;
    let n_chunks = params.attempts.div_ceil(CHUNK);
    let mut records: Vec<Vec<SweepRecord>> = Vec::with_capacity(n_chunks as usize);
    let mut todo = Vec::new();
    for c in 0..n_chunks {
        match read_chunk(&chunk_path(&chunks, c)) {
            Some(r) if r.len() as u64 == chunk_len(params, c) => records.push(r),
            _ => {
                todo.push(c);
                records.push(Vec::new());
            }
        }
    }
    let done: u64 = records.iter().map(|r| r.len() as u64).sum();
    let task = progress.task(TaskKind::Items("attempts"), Some(params.attempts), done);
    let mut ran = 0;
    for c in todo {
        let start = c * CHUNK;
        let chunk: Vec<SweepRecord> = pool.install(|| {
            (start..start + chunk_len(params, c))
                .into_par_iter()
                .map(|i| {
                    let r = attempt(params, i);
                    task.advance(1);
                    r
                })
                .collect()
        });
        files::write_json(&chunk_path(&chunks, c), &chunk)?;
        ran += chunk.len() as u64;
        records[c as usize] = chunk;
    }
    drop(task);
    let all: Vec<SweepRecord> = records.into_iter().flatten().collect();
    let summary = summarize(params, &all);
    let mut written = vec![out.join("sweep.csv"), out.join("summary.json")];
    files::write_bytes(&written[0], table(&all).as_bytes())?;
    files::write_json(&written[1], &summary)?;
    let (png, svg) = (out.join("sweep.png"), out.join("sweep.svg"));
    save_figure(
        &SweepFigure {
            records: &all,
            summary: &summary,
        },
        &png,
        &svg,
    )?;
    written.extend([png, svg]);
    Ok(SweepReport {
        summary,
        ran,
        written,
    })
}

fn chunk_len(params: &SweepParams, c: u64) -> u64 {
    CHUNK.min(params.attempts - c * CHUNK)
}

fn chunk_path(dir: &Path, c: u64) -> PathBuf {
    dir.join(format!("{c:06}.json"))
}

/// A chunk written by an earlier run, if it reads back whole.
fn read_chunk(path: &Path) -> Option<Vec<SweepRecord>> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// Writes `run.json` in a new folder, or checks that the folder's is this sweep's.
fn open(out: &Path, params: &SweepParams) -> Result<(), LabError> {
    let path = out.join("run.json");
    if path.exists() {
        let text = std::fs::read_to_string(&path).map_err(|e| LabError::Input {
            path: path.clone(),
            message: e.to_string(),
        })?;
        let theirs: Result<SweepParams, _> = serde_json::from_str(&text);
        if theirs.ok().as_ref() != Some(params) {
            return Err(LabError::Input {
                path,
                message: "the folder holds another sweep (other parameters or seed): choose a \
                          new --out, or delete it"
                    .into(),
            });
        }
        return Ok(());
    }
    files::write_json(&path, params)?;
    Ok(())
}

/// The field a refusal names (its text up to " = "), or the text.
fn reason_key(reason: &str) -> String {
    reason.split(" = ").next().unwrap_or(reason).to_string()
}

fn counted(mut keys: Vec<String>) -> Vec<(String, u64)> {
    keys.sort();
    let mut out: Vec<(String, u64)> = Vec::new();
    for k in keys {
        match out.last_mut() {
            Some((last, n)) if *last == k => *n += 1,
            _ => out.push((k, 1)),
        }
    }
    out.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    out
}

/// The counts of a sweep's records.
pub fn summarize(params: &SweepParams, records: &[SweepRecord]) -> SweepSummary {
    let mut controllers = Vec::new();
    for name in CONTROLLERS {
        let mine: Vec<&SweepRecord> = records.iter().filter(|r| r.controller == name).collect();
        let mut c = ControllerCounts {
            attempts: mine.len() as u64,
            ..Default::default()
        };
        let mut ratios = Vec::new();
        for r in &mine {
            c.refused_draws += r.refused.len() as u64;
            match &r.verdict {
                Verdict::Refused { .. } => c.gave_up += 1,
                Verdict::Failed { .. } => c.failed += 1,
                Verdict::Checked { bound, .. } => {
                    match bound {
                        BoundKind::Theory => c.theory += 1,
                        BoundKind::Limit => c.limit += 1,
                    }
                    c.violations += u64::from(r.violation());
                    ratios.extend(r.ratio());
                }
            }
        }
        ratios.sort_by(f64::total_cmp);
        c.max_ratio = ratios.last().copied().unwrap_or(0.0);
        c.median_ratio = ratios.get(ratios.len() / 2).copied().unwrap_or(0.0);
        controllers.push((name, c));
    }
    let refusals = counted(
        records
            .iter()
            .flat_map(|r| r.refused.iter().cloned())
            .collect(),
    );
    let failures = counted(
        records
            .iter()
            .filter_map(|r| match &r.verdict {
                Verdict::Failed { reason } => Some(reason_key(reason)),
                _ => None,
            })
            .collect(),
    );
    SweepSummary {
        params: params.clone(),
        checked: controllers.iter().map(|(_, c)| c.theory + c.limit).sum(),
        violations: controllers.iter().map(|(_, c)| c.violations).sum(),
        controllers,
        refusals,
        failures,
        worst: records
            .iter()
            .filter(|r| r.violation())
            .take(100)
            .cloned()
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(attempts: u64) -> SweepParams {
        SweepParams {
            config: TestBedConfig::default(),
            attempts,
            seed: 3,
            ranges: SweepRanges::default(),
        }
    }

    #[test]
    fn draws_stay_in_their_ranges_and_repeat_by_seed() {
        let p = params(100);
        let stream = |i: u64| {
            let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
            rng.set_stream(i);
            rng
        };
        for i in 0..200 {
            let (d, cfg) = draw(&p, &mut stream(i));
            let r = &p.ranges;
            assert!(d.stiffness_n_m >= r.stiffness[0] && d.stiffness_n_m <= r.stiffness[1]);
            assert!(d.speed_m_s > 0.0 && d.speed_m_s <= r.speed[1]);
            assert!(d.misalignment_m.iter().all(|e| e.abs() <= r.misalignment));
            assert!(d.sensor_delay <= r.max_delay && d.command_delay <= r.max_delay);
            assert_eq!(cfg.stiffness.translational, [d.stiffness_n_m; 3]);
            assert_eq!(draw(&p, &mut stream(i)).0, d);
        }
        assert_ne!(draw(&p, &mut stream(0)).0, draw(&p, &mut stream(1)).0);
        // Redraws of one attempt move along its stream.
        let mut rng = stream(7);
        assert_ne!(draw(&p, &mut rng).0, draw(&p, &mut rng).0);
    }

    #[test]
    fn every_attempt_runs_a_configuration_validation_accepts() {
        let p = params(60);
        for i in 0..60 {
            let r = attempt(&p, i);
            assert!(
                !matches!(r.verdict, Verdict::Refused { .. }),
                "{i}: {:?}",
                r.verdict
            );
            let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
            rng.set_stream(i);
            for _ in 0..r.refused.len() {
                let (_, c) = draw(&p, &mut rng);
                assert!(c.check().is_err());
            }
            let (d, c) = draw(&p, &mut rng);
            assert_eq!(d, r.draw);
            assert!(c.check().is_ok());
        }
    }

    #[test]
    fn a_short_sweep_keeps_every_bound() {
        let p = params(30);
        let records: Vec<SweepRecord> = (0..30).map(|i| attempt(&p, i)).collect();
        let summary = summarize(&p, &records);
        assert_eq!(summary.violations, 0, "{:?}", summary.worst);
        assert!(summary.checked > 0);
    }
}
