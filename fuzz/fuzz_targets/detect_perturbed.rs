//! Blind detection on randomly perturbed watermarked meshes. A small solid is watermarked once
//! (4 bits in 8 patches); each input then applies a sequence of edits (similarity transforms,
//! noise, hostile coordinates, bad indices, dropped or flipped triangles, re-ordered
//! triangles) and calls `sm_detect`. Asserts: no panic escapes, every status is documented,
//! outputs untouched on failure, bits 0/1 and no NaN ratio or margin on success, and, when
//! the only edits were similarity transforms, the payload reads back exactly.
#![no_main]

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| common::detect_perturbed(data));
