//! A counting global allocator for the no-allocation tests (included with `#[path]` by each
//! test binary that needs it, so it affects no other binary).
//!
//! It counts per thread, and only while the current thread has armed it: tests running in
//! parallel on the harness's other threads cannot disturb a count. The counters are
//! const-initialised `Cell`s, so reading them never allocates.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Forwards to the system allocator and counts.
pub struct Counting;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
    static FREES: Cell<u64> = const { Cell::new(0) };
}

fn note(counter: &'static std::thread::LocalKey<Cell<u64>>) {
    // `try_with`: the allocator may run while thread-locals are torn down
    if ARMED.try_with(|a| a.get()).unwrap_or(false) {
        let _ = counter.try_with(|n| n.set(n.get() + 1));
    }
}

// SAFETY: every call forwards to `System` with the same arguments; counting has no effect on
// the memory handed out.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(&ALLOCS);
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(&ALLOCS);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(&ALLOCS);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note(&FREES);
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// What the heap saw from this thread during a call.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Heap {
    /// Allocations, zeroed allocations and reallocations.
    pub allocs: u64,
    /// Frees.
    pub frees: u64,
}

impl Heap {
    /// Every heap event, allocation or free.
    #[allow(dead_code)]
    pub fn events(&self) -> u64 {
        self.allocs + self.frees
    }
}

/// Runs `f` with counting armed on this thread; returns its result and what the heap saw.
pub fn count<R>(f: impl FnOnce() -> R) -> (R, Heap) {
    let (a0, f0) = (ALLOCS.with(|n| n.get()), FREES.with(|n| n.get()));
    ARMED.with(|a| a.set(true));
    let r = f();
    ARMED.with(|a| a.set(false));
    let heap = Heap {
        allocs: ALLOCS.with(|n| n.get()) - a0,
        frees: FREES.with(|n| n.get()) - f0,
    };
    (r, heap)
}
