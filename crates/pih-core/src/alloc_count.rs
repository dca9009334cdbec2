//! A counting global allocator for the proofs that real-time code does not allocate: it tallies
//! allocations per thread, so a test that counts sees only its own, whatever the harness's other
//! threads (and the other tests running in them) do.
//!
//! A binary opts in with `#[global_allocator] static A: ThreadCounting = ThreadCounting;` (one
//! per binary), then compares [`allocations`] before and after the code under test.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

/// The system allocator, counting each thread's allocations and reallocations.
pub struct ThreadCounting;

impl ThreadCounting {
    fn record() {
        // `try_with`: allocations during thread teardown must not panic in the allocator.
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
    }
}

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for ThreadCounting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Self::record();
        // SAFETY: the caller's layout, as `GlobalAlloc::alloc` requires.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        Self::record();
        // SAFETY: as in `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        Self::record();
        // SAFETY: `ptr` came from this allocator with `layout`; `new_size` is the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from this allocator with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Allocations (and reallocations) made so far by the calling thread, when [`ThreadCounting`] is
/// the program's allocator (0 otherwise).
pub fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}
