//! `sm_embed` and `sm_embed_f32` on arbitrary buffers: hostile coordinates, bad indices,
//! strides, NULL pointers, huge counts, fuzzed parameters, in-place output. Asserts: no
//! panic escapes (SM_ERR_PANIC is a failure too), every status is one the function documents,
//! outputs are untouched on failure, and on success every output coordinate is finite and the
//! report is sane.
#![no_main]

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| common::ffi_embed(data));
