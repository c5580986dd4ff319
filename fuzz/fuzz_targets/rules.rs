#![no_main]
//! Fuzz target `rules`: see ../targets.rs.
#[path = "../targets.rs"]
mod targets;
libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::rules(data));
