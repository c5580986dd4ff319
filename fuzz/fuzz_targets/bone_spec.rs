#![no_main]
//! Fuzz target `bone_spec`: see ../targets.rs.
#[path = "../targets.rs"]
mod targets;
libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::bone_spec(data));
