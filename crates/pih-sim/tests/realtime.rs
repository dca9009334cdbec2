//! The closed loop is real-time code: after set-up, a control cycle (controller, plant, sensor)
//! allocates nothing.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use pih_sim::{Episode, Scenario, TestBedConfig};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, size: usize) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        unsafe { System.realloc(ptr, layout, size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|a| a.get())
}

#[test]
fn the_counter_sees_allocations() {
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 64]);
    assert!(allocations() > before);
    drop(v);
}

#[test]
fn control_cycles_in_contact_do_not_allocate() {
    let cfg = TestBedConfig::default();
    for controller in ["stock", "linear", "nonlinear"] {
        let kind = cfg.controllers.kind(controller).unwrap();
        let mut ep = Episode::new(&cfg, &kind, &Scenario::misaligned(0.002, 0.001), 1).unwrap();
        let before = allocations();
        let mut in_contact = 0;
        while let Some(s) = ep.step() {
            in_contact += usize::from(s.wrench[2] > 1.0);
        }
        assert_eq!(
            allocations(),
            before,
            "{controller}: allocations during the attempt"
        );
        assert!(
            in_contact > 1000,
            "{controller}: only {in_contact} cycles in contact"
        );
    }
}
