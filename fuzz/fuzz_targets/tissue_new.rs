#![no_main]
//! Fuzz target `tissue_new`: the body is `epithelium::ffi::fuzzing::tissue_new` (replayed by `cargo test`).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| epithelium::ffi::fuzzing::tissue_new(data));
