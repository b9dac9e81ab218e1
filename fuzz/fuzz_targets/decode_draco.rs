//! The Draco path of the glTF reader and writer on arbitrary bytes: the bytes are the Draco
//! stream of a GLB's one primitive (`KHR_draco_mesh_compression`), decoded by libdraco
//! through the shim; when they decode, every position is moved by a small step and the file
//! re-encoded (`as_written`, then `rewrite`), and the rewritten GLB must read again with the
//! same number of points and triangles. Errors are fine; a panic, a sanitizer report or a
//! leak is not.
#![no_main]

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| common::decode_draco(data));
