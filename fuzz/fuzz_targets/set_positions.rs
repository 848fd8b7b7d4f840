#![no_main]
//! Fuzz target `set_positions`: the body is `epithelium::ffi::fuzzing::set_positions` (replayed by `cargo test`).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| epithelium::ffi::fuzzing::set_positions(data));
