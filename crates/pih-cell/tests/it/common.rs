//! What the loopback tests share: a short attempt at a 1 ms cycle, the emulator on a thread,
//! a cell configured to match it, and a lock so that real-time runs do not share the CPUs.

#![allow(dead_code)]

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;

use pih_cell::rotation::Mounting;
use pih_cell::{CellParams, Emulator, EmulatorParams, EmulatorReport, FrameParams, SensorMapping};
use pih_core::{Valid, Validate};
use pih_sim::TestBedConfig;

/// The deadline, in cycles, of the tests that are not about deadlines: long enough that a
/// machine busy with other work does not end a session (0.5 s at 1 ms).
pub const PATIENT: u32 = 500;

/// One real-time run at a time.
pub fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// The default test bed at a cycle of `dt` (s), with a short attempt: 0.1 s tare, the tip
/// 0.5 mm above the fixture, 5 mm/s (about the fastest approach whose impact on the default
/// plate validation allows under the 40 N limit), and a linear gain on z high enough to settle in about
/// a second (loop gain K_a·K_s = 8e-3 per cycle against the robot's 2000 N/m).
pub fn testbed(dt: f64) -> TestBedConfig {
    let mut cfg = TestBedConfig::default();
    cfg.timing.dt = dt;
    cfg.trajectory.start_height = 0.0005;
    cfg.trajectory.tare_time = 0.1;
    cfg.trajectory.speed = 0.005;
    cfg.controllers.linear.gain[2] = 4e-6;
    cfg
}

/// Frames and a sensor map that are not the identity, so that every conversion is exercised.
pub fn frames() -> FrameParams {
    FrameParams {
        taught_hole_mm: [350.0, -120.0, 80.0],
        ..FrameParams::default()
    }
}

/// A sensor turned 0.5 rad about its z and reporting the load on itself along two axes.
pub fn sensor_mapping() -> SensorMapping {
    SensorMapping {
        mounting: Mounting::Rpy([0.0, 0.0, 0.5]),
        signs: [1.0, -1.0, -1.0, 1.0, -1.0, -1.0],
        ..SensorMapping::default()
    }
}

/// The emulator's parameters for `testbed` on loopback ports chosen by the system.
pub fn emulator_params(testbed: TestBedConfig, seed: u64) -> EmulatorParams {
    EmulatorParams {
        robot: "127.0.0.1:0".parse().unwrap(),
        sensor: "127.0.0.1:0".parse().unwrap(),
        testbed,
        misalignment_mm: [2.0, 0.0],
        seed,
        frames: frames(),
        sensor_mapping: sensor_mapping(),
        idle_timeout: 1.0,
        ..EmulatorParams::default()
    }
}

/// An emulator running on its own thread.
pub struct Running {
    pub robot: SocketAddr,
    pub sensor: SocketAddr,
    pub stop: Arc<AtomicBool>,
    handle: JoinHandle<EmulatorReport>,
}

impl Running {
    /// Waits for the run to end (END, or the idle time) and returns its report.
    pub fn join(self) -> EmulatorReport {
        self.handle.join().expect("the emulator thread")
    }

    /// Stops the run and returns its report.
    pub fn stop(self) -> EmulatorReport {
        self.stop.store(true, Ordering::Relaxed);
        self.join()
    }
}

/// Binds and starts the emulator of `params`.
pub fn emulate(params: &EmulatorParams) -> Running {
    let emulator = Emulator::bind(&params.check().unwrap()).unwrap();
    let (robot, sensor) = (emulator.robot_addr(), emulator.sensor_addr());
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let handle = std::thread::spawn(move || emulator.run(&flag).unwrap());
    Running {
        robot,
        sensor,
        stop,
        handle,
    }
}

/// The cell's parameters for the emulator `em` of `params`: the same cycle, frames and
/// sensor map, loopback sockets, a deadline of `deadline_cycles`.
pub fn cell_params(em: &Running, params: &EmulatorParams, deadline_cycles: u32) -> CellParams {
    CellParams {
        robot: em.robot,
        sensor: em.sensor,
        bind_robot: "127.0.0.1:0".parse().unwrap(),
        bind_sensor: "127.0.0.1:0".parse().unwrap(),
        cycle: params.testbed.timing.dt,
        deadline_cycles,
        frames: params.frames,
        sensor_mapping: params.sensor_mapping,
        ..CellParams::default()
    }
}

/// Checked.
pub fn checked<T: Validate>(t: T) -> Valid<T> {
    t.check().unwrap()
}
