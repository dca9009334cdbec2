//! The force-limit monitor runs inside the control cycle: checking a reading must not touch the
//! heap, safe or not, finite or not.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;

use pih_control::{ForceLimit, ForceLimitParams, Vector6};

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

struct Counting;

impl Counting {
    fn record() {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
    }
}

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Self::record();
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        Self::record();
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        Self::record();
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|n| n.get())
}

#[test]
fn the_counter_sees_allocations() {
    let before = allocations();
    black_box(vec![0u8; 32]);
    assert!(allocations() > before);
}

#[test]
fn checking_readings_does_not_allocate() {
    let mut monitor = ForceLimit::new(ForceLimitParams { max_force: 20.0 }).unwrap();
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
