//! The binary's counting global allocator (`pih_core::alloc_count`): one per binary, for every
//! module.

use pih_core::alloc_count::ThreadCounting;
pub use pih_core::alloc_count::allocations;
use std::hint::black_box;

#[global_allocator]
static GLOBAL: ThreadCounting = ThreadCounting;

#[test]
fn the_counter_sees_allocations() {
    let before = allocations();
    let v = black_box(Vec::<u64>::with_capacity(16));
    drop(v);
    assert!(allocations() > before);
}
