#![no_main]
//! Fuzz target `journal`: see ../targets.rs.
#[path = "../targets.rs"]
mod targets;
libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::journal(data));
