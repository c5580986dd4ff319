#![no_main]
//! Fuzz target `config`: see ../targets.rs.
#[path = "../targets.rs"]
mod targets;
libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::config(data));
