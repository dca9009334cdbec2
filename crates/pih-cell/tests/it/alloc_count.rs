//! The binary's counting global allocator (`pih_core::alloc_count`): one per binary, for every
//! module.

use pih_core::alloc_count::ThreadCounting;
pub use pih_core::alloc_count::allocations;

#[global_allocator]
static GLOBAL: ThreadCounting = ThreadCounting;

#[test]
fn the_counter_sees_allocations() {
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 64]);
    assert!(allocations() > before);
    drop(v);
}
