//! A counting global allocator for the benches: mimalloc (the allocator of
//! the `bonefrac` binary) with the live and peak heap bytes kept in atomics.
//!
//! Counting is off unless switched on ([`counting`]): the shared counters
//! are one cache line that every allocation of every thread writes, which
//! slows several threads down. Measure peaks in an untimed run.
#![allow(dead_code)] // each bench uses part of it

use mimalloc::MiMalloc as System;
use std::alloc::{GlobalAlloc, Layout};
use std::sync::atomic::{AtomicBool, AtomicIsize, Ordering};

/// mimalloc (the allocator of the `bonefrac` binary), counting live and peak bytes.
struct Counting;
// Signed: memory allocated before counting was switched on and freed after
// takes the count below zero rather than wrapping.
static LIVE: AtomicIsize = AtomicIsize::new(0);
static PEAK: AtomicIsize = AtomicIsize::new(0);
static ON: AtomicBool = AtomicBool::new(false);

/// Count (`true`) or not: with counting off the allocator is plain mimalloc.
/// Switching on starts from zero: `live()` is then the bytes allocated since
/// and not yet freed (less any older memory freed since).
pub fn counting(on: bool) {
    if on {
        LIVE.store(0, Ordering::Relaxed);
        PEAK.store(0, Ordering::Relaxed);
    }
    ON.store(on, Ordering::Relaxed);
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(l) };
        if !p.is_null() && ON.load(Ordering::Relaxed) {
            add(l.size() as isize);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) };
        if ON.load(Ordering::Relaxed) {
            add(-(l.size() as isize));
        }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, l, new) };
        if !q.is_null() && ON.load(Ordering::Relaxed) {
            add(new as isize - l.size() as isize);
        }
        q
    }
}

/// Count `delta` bytes more (or fewer) live, raising the peak.
fn add(delta: isize) {
    let live = LIVE.fetch_add(delta, Ordering::Relaxed) + delta;
    if delta > 0 {
        PEAK.fetch_max(live, Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Live heap bytes now.
pub fn live() -> usize {
    LIVE.load(Ordering::Relaxed).max(0) as usize
}

/// Start measuring a peak: from now, `peak()` is the largest live size seen.
pub fn reset_peak() {
    PEAK.store(LIVE.load(Ordering::Relaxed), Ordering::Relaxed);
}

/// The largest live heap size since `reset_peak`, bytes.
pub fn peak() -> usize {
    PEAK.load(Ordering::Relaxed).max(0) as usize
}
