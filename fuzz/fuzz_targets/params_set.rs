#![no_main]
//! Fuzz target `params_set`: the body is `epithelium::ffi::fuzzing::params_set` (replayed by `cargo test`).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| epithelium::ffi::fuzzing::params_set(data));
