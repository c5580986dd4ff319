//! Tuning for mimalloc, the global allocator of the `bonefrac` binary and the
//! benches (the library itself allocates through whatever allocator its user
//! installs; call this only from a program whose global allocator is
//! `mimalloc::MiMalloc`).

use mimalloc::MiMalloc;
use std::alloc::{GlobalAlloc, Layout};
use std::ffi::c_void;
use std::os::raw::{c_int, c_long};

// `mi_option_purge_delay` in mimalloc.h (`mi_option_e`; mimalloc keeps the
// numbering of existing options stable and adds new ones at the end). The
// `mimalloc` crate links the static library but exports no constant for it.
const MI_OPTION_PURGE_DELAY: c_int = 15;

unsafe extern "C" {
    fn mi_option_set(option: c_int, value: c_long);
    fn mi_option_get(option: c_int) -> c_long;
    fn mi_usable_size(p: *const c_void) -> usize;
}

/// Keep freed memory for reuse instead of returning it to the kernel after a
/// delay. A case allocates and frees tens of MB of mesh buffers; purged
/// memory comes back as fresh pages that the kernel must zero on first touch,
/// and each purge and fault takes the process's memory-map lock, which the
/// other workers' faults then wait for. Measured on the 2-core VM (100 k
/// triangles, 200 cases, every output, 2 threads): 15,322 page faults
/// become 1,253, system time drops by about 12 % and wall time by about 1 %.
/// The cost: the process keeps its peak heap (tens of MB per worker) until
/// it exits. `MIMALLOC_PURGE_DELAY` in the environment still wins. Returns
/// the purge delay now in force, ms (−1: never).
pub fn keep_freed_memory() -> i64 {
    // SAFETY: sets and reads one of mimalloc's option values; no memory is touched.
    unsafe {
        if std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() {
            mi_option_set(MI_OPTION_PURGE_DELAY, -1);
        }
        mi_option_get(MI_OPTION_PURGE_DELAY) as i64
    }
}

/// The binary's global allocator: mimalloc, with the blocks of a middle
/// size ([`SPAN_MIN`] to [`MI_LARGE_MAX`] bytes) each given a span of its
/// own from mimalloc's shared arena instead of a place in a size-class page.
///
/// Why: mimalloc gives every thread its own page per size class, 512 KiB
/// for blocks up to 84 KiB and 4 MiB up to 512 KiB, and with transparent
/// huge pages the first block placed in one makes the kernel zero 2 MiB.
/// A fracture of a 166 k-triangle femur asks for about 1,300 such blocks in
/// many size classes on three threads, so most of those pages hold a
/// block or two: 120 MiB of memory committed (mimalloc's own count) for a
/// peak heap of 36 MiB (heaptrack, the same run on the system allocator).
/// A block above 512 KiB is a span of the arena, which any thread reuses
/// once it is freed. Measured on the 2-core VM, the same bytes out: a
/// `fracture --bone` of the 166 k femur resides in 78–85 MB instead of
/// 108–122 MB, and the kernel's page zeroing (`perf`, `clear_page_erms`)
/// from 5–21 % to 3–14 % of the samples in three pairs of runs (the share
/// depends on how much of the VM's free memory is cold); run straight
/// after the Manifold peer
/// (`benches/manifold_split.py`), 110 ms instead of 128 ms (medians of 25
/// rounds); a 60-case `generate` resides in 120–122 MB instead of
/// 166–184 MB in the same time. Fresh memory is dearest on a VM that hands
/// freed memory back to its host (free page reporting): there each fresh
/// MiB costs about a millisecond.
pub struct Allocator;

/// The smallest block given a span of its own, bytes.
pub const SPAN_MIN: usize = 16 * 1024;

/// mimalloc's largest block kept in size-class pages (`MI_LARGE_MAX_OBJ_SIZE`
/// of its v3 on 64-bit), bytes.
const MI_LARGE_MAX: usize = 512 * 1024;

/// What is asked of mimalloc for a block of `size` bytes: past its size-class
/// pages for a block of the middle sizes, else `size`.
fn span(size: usize) -> usize {
    if (SPAN_MIN..=MI_LARGE_MAX).contains(&size) {
        MI_LARGE_MAX + 1
    } else {
        size
    }
}

// SAFETY: every block comes from mimalloc with at least the size asked and
// the alignment asked, and goes back to it by `MiMalloc::dealloc`
// (`mi_free`, which does not use the layout); a block given more than was
// asked holds what was asked.
unsafe impl GlobalAlloc for Allocator {
    #[inline]
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the span is at least the size asked, with its alignment.
        unsafe {
            MiMalloc.alloc(Layout::from_size_align_unchecked(
                span(layout.size()),
                layout.align(),
            ))
        }
    }

    #[inline]
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let size = layout.size();
        if span(size) == size {
            return unsafe { MiMalloc.alloc_zeroed(layout) };
        }
        // (zero what was asked, not the whole span)
        let p = unsafe { self.alloc(layout) };
        if !p.is_null() {
            unsafe { p.write_bytes(0, size) };
        }
        p
    }

    #[inline]
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { MiMalloc.dealloc(ptr, layout) }
    }

    #[inline]
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if span(new_size) == new_size {
            return unsafe { MiMalloc.realloc(ptr, layout, new_size) };
        }
        // A middle size: the block as it is if it is a span already (or a
        // block not much larger), else a new span with the contents moved.
        let usable = unsafe { mi_usable_size(ptr as *const c_void) };
        if (new_size..=2 * (MI_LARGE_MAX + 1)).contains(&usable) {
            return ptr;
        }
        // SAFETY: the new layout's alignment is the old one's, a power of
        // two, and new_size does not overflow it (GlobalAlloc::realloc's
        // contract on the caller).
        let new =
            unsafe { self.alloc(Layout::from_size_align_unchecked(new_size, layout.align())) };
        if !new.is_null() {
            unsafe {
                std::ptr::copy_nonoverlapping(ptr, new, layout.size().min(new_size));
                self.dealloc(ptr, layout);
            }
        }
        new
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sizes on both sides of each boundary the allocator draws.
    const SIZES: [usize; 10] = [
        1,
        4096,
        SPAN_MIN - 1,
        SPAN_MIN,
        100_000,
        MI_LARGE_MAX,
        MI_LARGE_MAX + 1,
        2 * MI_LARGE_MAX + 3,
        3 << 20,
        40,
    ];

    fn fill(p: *mut u8, n: usize, seed: u8) {
        for i in 0..n {
            unsafe { *p.add(i) = (i as u8).wrapping_mul(31).wrapping_add(seed) };
        }
    }

    fn holds(p: *const u8, n: usize, seed: u8) -> bool {
        (0..n).all(|i| unsafe { *p.add(i) } == (i as u8).wrapping_mul(31).wrapping_add(seed))
    }

    #[test]
    fn blocks_keep_their_bytes_and_alignment_through_every_resize() {
        let a = Allocator;
        for align in [8, 64, 4096] {
            for &from in &SIZES {
                for &to in &SIZES {
                    let layout = Layout::from_size_align(from, align).unwrap();
                    unsafe {
                        let p = a.alloc(layout);
                        assert!(!p.is_null() && p as usize % align == 0);
                        fill(p, from, 7);
                        let q = a.realloc(p, layout, to);
                        assert!(
                            !q.is_null() && q as usize % align == 0,
                            "{from} -> {to}, align {align}"
                        );
                        assert!(
                            holds(q, from.min(to), 7),
                            "{from} -> {to}, align {align}: bytes lost"
                        );
                        // the whole new size is usable
                        fill(q, to, 9);
                        assert!(holds(q, to, 9));
                        a.dealloc(q, Layout::from_size_align(to, align).unwrap());
                    }
                }
            }
        }
    }

    #[test]
    fn zeroed_blocks_are_zero_even_where_memory_was_used() {
        let a = Allocator;
        for &n in &SIZES {
            let layout = Layout::from_size_align(n, 16).unwrap();
            unsafe {
                // dirty a block of this size, free it, then ask for zeroes
                let p = a.alloc(layout);
                p.write_bytes(0xAB, n);
                a.dealloc(p, layout);
                let z = a.alloc_zeroed(layout);
                assert!((0..n).all(|i| *z.add(i) == 0), "{n} bytes not zeroed");
                a.dealloc(z, layout);
            }
        }
    }

    #[test]
    fn the_middle_sizes_get_spans_past_the_size_class_pages() {
        assert_eq!(span(SPAN_MIN - 1), SPAN_MIN - 1);
        assert_eq!(span(SPAN_MIN), MI_LARGE_MAX + 1);
        assert_eq!(span(MI_LARGE_MAX), MI_LARGE_MAX + 1);
        assert_eq!(span(MI_LARGE_MAX + 1), MI_LARGE_MAX + 1);
        let p = unsafe { Allocator.alloc(Layout::from_size_align(SPAN_MIN, 8).unwrap()) };
        assert!(unsafe { mi_usable_size(p as *const c_void) } > MI_LARGE_MAX);
        unsafe { Allocator.dealloc(p, Layout::from_size_align(SPAN_MIN, 8).unwrap()) };
    }
}
