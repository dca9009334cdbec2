//! Traces one attempt through a lift-and-move (a development aid): t, command x, tip x, tip z,
//! fx, fz, contact fx (truth).
//!
//! `cargo run --release -p pih-insert --example insert_trace -- EX_MM LIFT_MM`

use nalgebra::Vector3;
use pih_sim::{Attempt, Scenario, TestBedConfig};

fn main() {
    let a: Vec<f64> = std::env::args()
        .skip(1)
        .map(|s| s.parse().unwrap())
        .collect();
    let cfg = TestBedConfig::default();
    let kind = cfg.controllers.kind("linear").unwrap();
    let mut at = Attempt::new(&cfg, &kind, &Scenario::misaligned(a[0] * 1e-3, 0.0), 1).unwrap();
    let dt = cfg.timing.dt;
    let n = (60.0 / dt) as usize;
    let lift_steps = (a[1] * 1e-3 / (0.01 * dt)) as usize;
    let start = (25.0 / dt) as usize;
    for k in 0..n {
        let inc = if k >= start && k < start + lift_steps {
            Vector3::new(0.0, 0.0, 0.01 * dt)
        } else if k >= start + lift_steps && k < start + lift_steps + 100 {
            Vector3::new(-0.000005, 0.0, 0.002 * dt)
        } else {
            Vector3::zeros()
        };
        let s = at.step(&inc);
        if k % 100 == 0 || (k >= start && k < start + lift_steps + 200 && k % 10 == 0) {
            let c = at.test_bed().contact_wrench();
            println!(
                "{:7.3} cx {:7.3} x {:7.3} z {:7.3} cz {:7.3} fx {:6.3} fz {:6.2} my {:6.3} true fx {:6.3} fz {:6.2}",
                s.t,
                s.command.x * 1e3,
                s.pose.x * 1e3,
                s.pose.z * 1e3,
                s.command.z * 1e3,
                s.wrench[0],
                s.wrench[2],
                s.wrench[4],
                c[0],
                c[2]
            );
        }
    }
}
