//! The binary's allocator: the system one, counting bytes in use while a measurement asks it to,
//! so that `stl-zero scale` can report the peak heap memory of each run.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};

use stl_bench::scale::MemoryProbe;

/// The system allocator with an optional byte count. Counting is off until the first `reset`,
/// so other commands pay one relaxed load per allocation.
pub struct PeakAlloc {
    on: AtomicBool,
    current: AtomicI64,
    peak: AtomicI64,
    /// `current` at the last reset.
    base: AtomicI64,
}

impl PeakAlloc {
    pub const fn new() -> Self {
        PeakAlloc {
            on: AtomicBool::new(false),
            current: AtomicI64::new(0),
            peak: AtomicI64::new(0),
            base: AtomicI64::new(0),
        }
    }

    fn grow(&self, bytes: usize) {
        if self.on.load(Ordering::Relaxed) {
            let now = self.current.fetch_add(bytes as i64, Ordering::Relaxed) + bytes as i64;
            self.peak.fetch_max(now, Ordering::Relaxed);
        }
    }

    fn shrink(&self, bytes: usize) {
        if self.on.load(Ordering::Relaxed) {
            self.current.fetch_sub(bytes as i64, Ordering::Relaxed);
        }
    }
}

// SAFETY: every call is forwarded to `System` with the same arguments; the counters only
// observe sizes.
unsafe impl GlobalAlloc for PeakAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller's contract is `System`'s.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            self.grow(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as above.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            self.grow(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) };
        self.shrink(layout.size());
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: as above.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                self.grow(new_size - layout.size());
            } else {
                self.shrink(layout.size() - new_size);
            }
        }
        p
    }
}

impl MemoryProbe for PeakAlloc {
    fn reset(&self) {
        // Bytes freed that were allocated before counting started drive `current` below zero;
        // measuring from the current level makes the peak "bytes above now".
        self.on.store(true, Ordering::Relaxed);
        let now = self.current.load(Ordering::Relaxed);
        self.peak.store(now, Ordering::Relaxed);
        self.base.store(now, Ordering::Relaxed);
    }

    fn peak_bytes(&self) -> u64 {
        let base = self.base.load(Ordering::Relaxed);
        (self.peak.load(Ordering::Relaxed) - base).max(0) as u64
    }
}

#[global_allocator]
pub static ALLOCATOR: PeakAlloc = PeakAlloc::new();
