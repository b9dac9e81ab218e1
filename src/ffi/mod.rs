//! C ABI: a thin layer that converts plain buffers, validates them and calls the Rust API.
//!
//! Conventions (after meshoptimizer and rustls-ffi):
//! - buffers are caller-owned; nothing allocated here crosses the boundary and nothing is
//!   retained after a call returns;
//! - positions are `vertex_count` xyz triples of `double` or `float`, `stride` bytes apart
//!   (stride >= 3 * sizeof(T)), with no alignment requirement; triangles are tightly packed
//!   `uint32_t` triples;
//! - every function returns an `SmStatus` and writes its outputs only on `SM_OK`: on any
//!   failure the caller's output buffers are left exactly as they were;
//! - every function catches Rust panics and reports them as `SM_ERR_PANIC`, because unwinding
//!   into C is undefined behaviour;
//! - there is no global mutable state: every function may be called from any number of
//!   threads at once, provided the output buffers of concurrent calls do not overlap;
//! - the ABI is versioned: the library is `libspectralmark.so.<major>` (SONAME, build.rs),
//!   `SmParams` starts with its own size and only ever grows at the end (see `SmParams`),
//!   and abi/libspectralmark.abi is the baseline that `abidiff` holds each build to.

// One file per area: the statuses and input checks every export shares, the parameter
// struct and its versioned layouts, embedding, detection, moments. The areas import from
// each other, never from this file (no module imports one that imports it back).
mod detect;
mod embed;
mod moments;
mod params;
mod status;
#[cfg(test)]
mod tests;

pub use detect::*;
pub use embed::*;
pub use moments::*;
pub use params::*;
pub use status::*;
