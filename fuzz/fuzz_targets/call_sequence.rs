#![no_main]
//! Fuzz target `call_sequence`: the body is `epithelium::ffi::fuzzing::call_sequence` (replayed by `cargo test`).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| epithelium::ffi::fuzzing::call_sequence(data));
