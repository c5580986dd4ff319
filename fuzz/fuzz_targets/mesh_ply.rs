#![no_main]
//! Fuzz target `mesh_ply`: see ../targets.rs.
#[path = "../targets.rs"]
mod targets;
libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::mesh_ply(data));
