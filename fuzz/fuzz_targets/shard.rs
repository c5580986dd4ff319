#![no_main]
//! Fuzz target `shard`: see ../targets.rs.
#[path = "../targets.rs"]
mod targets;
libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::shard(data));
