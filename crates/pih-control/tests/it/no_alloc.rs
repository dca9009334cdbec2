//! A control cycle must not touch the heap: allocation can block in a real-time loop. That
//! covers the controllers, the force-limit monitor that runs beside them, the control cycle on a
//! cell and the signature window that watches it.
//!
//! The counts come from the binary's counting allocator ([`crate::alloc_count`]), which tallies
//! allocations per thread, so the test harness's other threads cannot disturb them.

use std::hint::black_box;

use nalgebra::{UnitQuaternion, Vector3};
use pih_control::{
    BoundedNonlinearParams, Cell, CellError, ControlCycle, ControlInput, Controller,
    ControllerKind, ControllerName, ControllersConfig, ForceLimit, ForceLimitParams,
    LinearAccommodationParams, Measurement, NonlinearAccommodationParams, SafetyParams,
    SignatureParams, SignatureWindow, StepStatus, ToolLoad, TrajectoryParams, Vector6,
};
use pih_core::Validate;

use crate::alloc_count::allocations;

#[test]
fn ten_thousand_steps_allocate_nothing() {
    let kinds = [
        ControllerKind::Stock,
        ControllerKind::Linear(LinearAccommodationParams {
            gamma: 0.35,
            gain: [1e-6, 1e-6, 5e-7, 1e-4, 1e-4, 1e-4],
        }),
        ControllerKind::Nonlinear(NonlinearAccommodationParams::default()),
        ControllerKind::BoundedNonlinear(BoundedNonlinearParams::default()),
    ];
    for kind in kinds {
        let mut controller = kind.build().unwrap();
        controller.reset(Vector6::new(0.0, 0.0, 1e-3, 0.0, 0.0, 0.0));
        let increment = Vector6::new(2e-7, -1e-7, -1e-5, 0.0, 1e-6, 0.0);
        let stiffness = 2e5;
        let mut held = 0;

        let before = allocations();
        for k in 0..10_000u32 {
            // A spring wall at z = 0, plus an occasional corrupt sample.
            let depth = (-controller.command()[2]).max(0.0);
            let mut wrench = Vector6::new(0.1, -0.2, stiffness * depth, 0.01, 0.0, -0.01);
            if k % 997 == 500 {
                wrench[3] = f64::NAN;
            }
            let out = controller.step(black_box(&ControlInput::new(increment, wrench)));
            if out.status == StepStatus::HeldNonFiniteInput {
                held += 1;
            }
            black_box(out);
        }
        let during = allocations() - before;

        assert_eq!(during, 0, "{} allocated {during} times", kind.name());
        assert_eq!(held, 10, "{}", kind.name());
    }
}

/// The force-limit monitor checks every reading, safe or not, finite or not.
#[test]
fn checking_readings_does_not_allocate() {
    let mut monitor = ForceLimit::new(ForceLimitParams { max_force: 20.0 }.check().unwrap());
    let readings = [
        Vector6::new(0.1, -0.2, 11.8, 0.01, 0.0, 0.0),
        Vector6::new(0.0, 0.0, 25.0, 0.0, 0.0, 0.0),
        Vector6::new(f64::NAN, 0.0, 1.0, 0.0, 0.0, 0.0),
        Vector6::new(0.0, f64::INFINITY, 1.0, 0.0, 0.0, 0.0),
    ];
    let before = allocations();
    let mut violations = 0;
    for k in 0..100_000 {
        let r = black_box(readings[k % readings.len()]);
        violations += usize::from(monitor.check(&r).is_violation());
    }
    black_box(monitor.peak());
    assert_eq!(allocations(), before);
    assert_eq!(violations, 75_000);
}

/// A cell for the test: a spring wall at z = 0 under a point that follows the command exactly,
/// read by a sensor with a bias; everything inline, nothing allocated.
struct SpringWall {
    stiffness: f64,
    command: Vector6,
}

impl Cell for SpringWall {
    fn period(&self) -> f64 {
        0.0035
    }

    fn measure(&mut self) -> Result<Measurement, CellError> {
        Ok(self.reading())
    }

    fn exchange(&mut self, command: &Vector6) -> Result<Measurement, CellError> {
        self.command = *command;
        Ok(self.reading())
    }
}

impl SpringWall {
    fn reading(&self) -> Measurement {
        let depth = (-self.command[2]).max(0.0);
        let mut wrench = Vector6::new(0.3, -0.1, self.stiffness * depth, 0.0, 0.0, 0.0);
        // Bias and the default tool's weight, which the tare removes.
        wrench[2] -= ToolLoad::default().mass * pih_control::STANDARD_GRAVITY;
        Measurement {
            position: Vector3::new(self.command[0], self.command[1], self.command[2]),
            orientation: UnitQuaternion::identity(),
            wrench,
        }
    }
}

/// The control cycle on a cell and the signature window that watches it: after the set-up, a
/// cycle touches no heap.
#[test]
fn control_cycles_and_signature_windows_allocate_nothing() {
    for name in ControllerName::ALL {
        let kind = ControllersConfig::default().kind(name);
        let cell = SpringWall {
            stiffness: 2e4,
            command: Vector6::new(0.001, 0.0, 0.003, 0.0, 0.0, 0.0),
        };
        let trajectory = TrajectoryParams::default().check().unwrap();
        let tool = ToolLoad::default().check().unwrap();
        let controller = kind.build().unwrap();
        let safety = SafetyParams::default().check().unwrap();
        let mut cycle = ControlCycle::start(cell, controller, &trajectory, &tool, &safety).unwrap();
        let params = SignatureParams::default().convergence(cycle.dt(), 0.05);
        let mut window = SignatureWindow::new(params.check().unwrap());
        let mut windows = 0;
        let before = allocations();
        for k in 0..20_000u32 {
            let lateral = if k % 2000 < 10 { 1e-6 } else { 0.0 };
            let s = if k % 5000 == 4999 {
                cycle.step_frozen(&Vector3::new(0.0, 0.0, 1e-5))
            } else {
                cycle.step(&Vector3::new(lateral, 0.0, 0.0))
            };
            let s = black_box(s.unwrap());
            windows += usize::from(window.push(&s.wrench).is_some());
        }
        assert_eq!(allocations(), before, "{name}");
        assert!(windows > 50, "{name}: {windows}");
        // The tare removed the tool's weight: pressing gives f_z > 0.
        let s = cycle.step(&Vector3::zeros()).unwrap();
        if name != ControllerName::Stock {
            assert!(
                s.wrench[2] > 1.0 && s.wrench[2] < 100.0,
                "{name}: {}",
                s.wrench
            );
        }
    }
}
