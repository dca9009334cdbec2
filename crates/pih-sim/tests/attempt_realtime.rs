//! A steered attempt's control cycle (accommodation controller, policy offset, plant, sensor) is
//! real-time code like the episode's: after set-up it allocates nothing, moving or not.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::Vector3;
use pih_sim::{Attempt, Scenario, TestBedConfig};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|a| a.set(a.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|a| a.set(a.get() + 1));
        unsafe { System.realloc(ptr, layout, size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|a| a.get())
}

#[test]
fn steered_cycles_in_contact_do_not_allocate() {
    let cfg = TestBedConfig::default();
    for controller in ["linear", "nonlinear"] {
        let kind = cfg.controllers.kind(controller).unwrap();
        let mut at = Attempt::new(&cfg, &kind, &Scenario::misaligned(0.002, 0.001), 1).unwrap();
        let before = allocations();
        let mut in_contact = 0;
        for k in 0..6000 {
            // Press, then slide, then a frozen retreat.
            let s = if k < 4000 {
                at.step(&Vector3::zeros())
            } else if k < 5000 {
                at.step(&Vector3::new(-1e-6, 0.0, 0.0))
            } else {
                at.step_frozen(&Vector3::new(0.0, 0.0, 1e-5))
            };
            in_contact += usize::from(s.wrench[2] > 1.0);
        }
        assert_eq!(allocations(), before, "{controller}");
        assert!(in_contact > 1000, "{controller}: {in_contact}");
    }
}
