//! The STL reader on arbitrary bytes, then a lossless rewrite read back (see
//! `common::parse_and_rewrite`).
#![no_main]

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    common::parse_and_rewrite(spectralmark::formats::Kind::Stl, data);
});
