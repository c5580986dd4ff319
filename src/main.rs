//! The `bonefrac` binary: the command line of [`bonefrac`] (see `src/cli/`).

mod cli;

use std::process::ExitCode;

// mimalloc keeps freed memory for reuse: a case allocates and frees tens of
// MB of mesh buffers, which the system allocator hands back to the kernel and
// then faults in (zeroed) again for the next case. `Allocator` is mimalloc
// with the middle-sized blocks kept out of per-thread size-class pages.
#[global_allocator]
static GLOBAL: cli::alloc::Allocator = cli::alloc::Allocator;

fn main() -> ExitCode {
    cli::alloc::keep_freed_memory();
    cli::main()
}
