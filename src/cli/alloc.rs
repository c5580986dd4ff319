//! Tuning for mimalloc, the global allocator of the `bonefrac` binary and the
//! benches (the library itself allocates through whatever allocator its user
//! installs; call this only from a program whose global allocator is
//! `mimalloc::MiMalloc`).

use std::os::raw::{c_int, c_long};

// `mi_option_purge_delay` in mimalloc.h (`mi_option_e`; mimalloc keeps the
// numbering of existing options stable and adds new ones at the end). The
// `mimalloc` crate links the static library but exports no constant for it.
const MI_OPTION_PURGE_DELAY: c_int = 15;

unsafe extern "C" {
    fn mi_option_set(option: c_int, value: c_long);
    fn mi_option_get(option: c_int) -> c_long;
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
