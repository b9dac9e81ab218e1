//! The glTF reader on arbitrary bytes (GLB when they start with the `glTF` magic, else JSON
//! with data: URIs), then a lossless rewrite read back (see `common::parse_and_rewrite`).
#![no_main]

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let kind = if data.starts_with(b"glTF") {
        spectralmark::formats::Kind::Glb
    } else {
        spectralmark::formats::Kind::Gltf
    };
    common::parse_and_rewrite(kind, data);
});
