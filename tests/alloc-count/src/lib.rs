//! A counting global allocator for the tests that prove per-cycle code never
//! allocates. It counts per thread, so the test harness's own threads do not count.
//!
//! In a test binary: `hisrig_alloc_count::install!();` once, then compare
//! [`count`] before and after the code under test.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The allocator: the system allocator, counting allocations and reallocations.
pub struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator unchanged; it only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations (and reallocations) made by the calling thread so far.
pub fn count() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

/// Makes [`Counting`] the global allocator of the binary it is written in.
#[macro_export]
macro_rules! install {
    () => {
        #[global_allocator]
        static COUNTING_ALLOCATOR: $crate::Counting = $crate::Counting;
    };
}
