#![no_main]
//! Fuzz target `scene_parse`: the body is `epithelium::ffi::fuzzing::scene_parse` (replayed by `cargo test`).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| epithelium::ffi::fuzzing::scene_parse(data));
