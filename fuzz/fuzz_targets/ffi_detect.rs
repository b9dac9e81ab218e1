//! `sm_detect` and `sm_detect_f32` on arbitrary buffers (as ffi_embed), with fuzzed output
//! lengths and optional outputs. Asserts: no panic escapes, every status is documented,
//! outputs untouched on failure; on success exactly `bits` bytes of 0/1 and finite ratios
//! are written, the rest of the buffers is left alone, and the margin is finite and >= 1.
#![no_main]

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| common::ffi_detect(data));
