//! Which cell an experiment runs on: the embedded simulation of the test bed, or a real arm and
//! wrist sensor over their real-time protocols ([`pih_cell::RealCell`]), with the addresses a
//! user types for them (`melfa://HOST:PORT`, `netft://HOST:PORT`).
//!
//! On a real cell the experiment's configuration is the test bed's, with two changes made here
//! and nowhere else: the control period is the robot's cycle (`[cell] cycle`: the controllers'
//! gains are per cycle), and the safety monitor's command step is at most the client's own limit
//! (`[cell.limits] max_step_mm`), so that the monitor clamps a step before the client would
//! refuse it.

use std::net::{SocketAddr, ToSocketAddrs};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use nalgebra::Vector3;
use pih_cell::{CellParams, RealCell};
use pih_control::{Cell, CellError, SafetyParams, Vector6};
use pih_core::{InvalidParameter, Valid, Validate};
use pih_sim::TestBedConfig;

use crate::error::LabError;

/// Default port of MELFA real-time external control.
pub const MELFA_PORT: u16 = 10000;
/// Default port of the Net F/T's RDT interface.
pub const NETFT_PORT: u16 = 49152;

/// The cell an experiment runs on.
#[derive(Debug, Clone)]
pub enum CellChoice {
    /// The embedded simulation of the test bed.
    Simulated,
    /// A real arm and sensor.
    Real(Box<RealSetup>),
}

/// A real cell, ready to connect.
#[derive(Debug, Clone)]
pub struct RealSetup {
    /// The cell's parameters (the devices' addresses filled in), checked.
    pub params: Valid<CellParams>,
    /// Set (by a Ctrl-C handler) to end the session at the next cycle, with END to the robot.
    pub stop: Arc<AtomicBool>,
}

impl RealSetup {
    /// `cell` with the robot at `robot` (`melfa://HOST[:PORT]`) and the sensor at `ft`
    /// (`netft://HOST[:PORT]`), checked.
    pub fn new(
        cell: CellParams,
        robot: &str,
        ft: &str,
        stop: Arc<AtomicBool>,
    ) -> Result<Self, LabError> {
        let params = CellParams {
            robot: address("--robot", robot, "melfa", MELFA_PORT)?,
            sensor: address("--ft", ft, "netft", NETFT_PORT)?,
            ..cell
        };
        Ok(Self {
            params: params.check()?,
            stop,
        })
    }

    /// The cell's addresses, as a run's identity names them: `melfa://ROBOT netft://SENSOR`.
    pub fn name(&self) -> String {
        format!(
            "melfa://{} netft://{}",
            self.params.robot, self.params.sensor
        )
    }

    /// Opens the session (the robot's NULL handshake and the sensor's first record).
    pub fn connect(&self) -> Result<RealCell, LabError> {
        Ok(RealCell::connect(&self.params)?.with_stop_flag(self.stop.clone()))
    }

    /// The test bed's configuration for this cell: its control period the robot's cycle,
    /// checked again (stability and the approach depend on the period).
    pub fn config(&self, cfg: &Valid<TestBedConfig>) -> Result<Valid<TestBedConfig>, LabError> {
        let mut c: TestBedConfig = **cfg;
        c.timing.dt = self.params.cycle;
        Ok(c.check()?)
    }

    /// The safety monitor's parameters of `cfg` on this cell: command steps at most the
    /// client's limits.
    pub fn safety(&self, cfg: &Valid<TestBedConfig>) -> Result<Valid<SafetyParams>, LabError> {
        let l = self.params.limits;
        let mut s = cfg.safety_params();
        s.max_step = s.max_step.min(l.max_step_mm * 1e-3);
        s.max_rotation_step = s.max_rotation_step.min(l.max_step_rad);
        Ok(s.check()?)
    }
}

/// The file `pih cell teach` writes beside the configuration, read with it by
/// [`crate::config::load_both`]: `[cell.frames] taught_hole_mm = [x, y, z]`.
pub const TAUGHT_FILE: &str = "taught_hole.toml";

/// Teaches the hole: with the peg jogged into the hole, centred by its walls, its tip `depth`
/// (m) below the hole's top, reads the pose the robot reports for `seconds` (NULL packets only:
/// nothing moves) and returns the hole's top in the robot's base frame, mm (the mean tip
/// position, raised by `depth` along the base's z, W's axis).
pub fn teach(setup: &RealSetup, seconds: f64, depth: f64) -> Result<[f64; 3], LabError> {
    let mut cell = setup.connect()?;
    let hole = Vector3::from(setup.params.frames.taught_hole_mm) * 1e-3;
    let cycles = ((seconds / cell.period()).ceil() as usize).max(1);
    let mut sum = Vector3::zeros();
    for _ in 0..cycles {
        let m = cell.measure().map_err(|e| LabError::Cell(e.into()))?;
        // W is the base frame moved to the configured hole: the base position is W's plus it.
        sum += m.position + hole;
    }
    cell.close();
    let top = sum / cycles as f64 + Vector3::new(0.0, 0.0, depth);
    Ok([top.x * 1e3, top.y * 1e3, top.z * 1e3])
}

/// The contents of [`TAUGHT_FILE`] for the hole's top at `hole_mm` (base frame, mm).
pub fn taught_toml(hole_mm: [f64; 3]) -> String {
    let [x, y, z] = hole_mm;
    format!(
        "# Written by `pih cell teach`: the hole's top in the robot's base frame, mm. Read with\n\
         # the configuration beside it, in place of its [cell.frames] taught_hole_mm.\n\
         [cell.frames]\ntaught_hole_mm = [{x:.4}, {y:.4}, {z:.4}]\n"
    )
}

/// Time the peg is held still at the end of [`reposition`], s: the arm's lag behind its command
/// settles before the next attempt measures where it starts.
pub const SETTLE_TIME: f64 = 0.5;

/// How far above the target the peg crosses, at least, m: the arm lags its command by its
/// damping over stiffness times the speed (0.65 mm at 10 mm/s with the defaults), and the
/// crossing must clear the plate with that lag.
pub const CROSSING_CLEARANCE: f64 = 2e-3;

/// Moves the command of `cell` from `from` (W; the measured pose when None: nothing commanded
/// yet) to put the peg's tip at `target` (W, m; the orientation kept): up first (to
/// [`CROSSING_CLEARANCE`] above the target, or higher if it is already), then across, then down,
/// at `speed` (m/s) and at most `max_step` (m) per cycle, then holds it for [`SETTLE_TIME`].
/// What a real cell does between the episodes of a collection.
pub fn reposition<C: Cell>(
    cell: &mut C,
    from: Option<Vector6>,
    target: Vector3<f64>,
    speed: f64,
    max_step: f64,
) -> Result<(), CellError> {
    let dt = cell.period();
    let step = (speed * dt).min(max_step);
    let mut command: Vector6 = match from {
        Some(c) => c,
        None => cell.measure()?.pose(),
    };
    let here = Vector3::new(command[0], command[1], command[2]);
    let high = here.z.max(target.z + CROSSING_CLEARANCE);
    let waypoints = [
        Vector3::new(here.x, here.y, high),
        Vector3::new(target.x, target.y, high),
        target,
    ];
    for goal in waypoints {
        loop {
            let at = Vector3::new(command[0], command[1], command[2]);
            let to_go = goal - at;
            let d = to_go.norm();
            if d <= 1e-12 {
                break;
            }
            let next = if d <= step {
                goal
            } else {
                at + to_go * (step / d)
            };
            command.fixed_rows_mut::<3>(0).copy_from(&next);
            cell.exchange(&command)?;
        }
    }
    for _ in 0..(SETTLE_TIME / dt).ceil() as usize {
        cell.exchange(&command)?;
    }
    Ok(())
}

/// The socket address in `text`, written `SCHEME://HOST[:PORT]` (the scheme may be left out;
/// the port defaults to `default_port`), for the flag `field`.
pub fn address(
    field: &'static str,
    text: &str,
    scheme: &str,
    default_port: u16,
) -> Result<SocketAddr, InvalidParameter> {
    let bad = |allowed: String| InvalidParameter::new(field, text, allowed);
    let prefix = format!("{scheme}://");
    let rest = text.strip_prefix(&prefix).unwrap_or(text);
    if rest.contains("://") || rest.is_empty() {
        return Err(bad(format!(
            "{prefix}HOST[:PORT], e.g. {prefix}192.168.0.20:{default_port}"
        )));
    }
    let with_port = if rest
        .rsplit_once(':')
        .is_some_and(|(_, p)| p.parse::<u16>().is_ok())
    {
        rest.to_string()
    } else {
        format!("{rest}:{default_port}")
    };
    let found: Vec<SocketAddr> = with_port
        .to_socket_addrs()
        .map_or(Vec::new(), Iterator::collect);
    let ipv4 = found.iter().find(|a| a.is_ipv4());
    ipv4.or(found.first())
        .copied()
        .ok_or_else(|| bad(format!("{prefix}HOST[:PORT] with a host that resolves")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_take_their_scheme_and_default_port() {
        let a = address("--robot", "melfa://127.0.0.1:10001", "melfa", MELFA_PORT).unwrap();
        assert_eq!(a, "127.0.0.1:10001".parse().unwrap());
        let a = address("--robot", "melfa://127.0.0.1", "melfa", MELFA_PORT).unwrap();
        assert_eq!(a.port(), MELFA_PORT);
        let a = address("--ft", "127.0.0.1:5000", "netft", NETFT_PORT).unwrap();
        assert_eq!(a.port(), 5000);
        for bad in [
            "netft://127.0.0.1",
            "melfa://",
            "melfa://127.0.0.1:99999x",
            "",
        ] {
            let e = address("--robot", bad, "melfa", MELFA_PORT)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("--robot") && e.contains("melfa://HOST"),
                "{bad}: {e}"
            );
        }
    }
}
