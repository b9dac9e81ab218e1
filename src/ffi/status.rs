//! Statuses, the panic boundary and the checks of the raw inputs every export shares: the
//! one result enum (`SmStatus`), `guard`, and the readers of positions, triangles, keys and
//! payloads.

use crate::{Error, Params};
use std::ffi::{c_char, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// Result of every `sm_` call. `SM_OK` is 0; every other value is a failure, after which no
/// output was written. `sm_status_message` describes each value. Values never change meaning;
/// new ones are appended.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SmStatus {
    /// Success.
    SM_OK = 0,
    /// A required pointer is NULL (a buffer may be NULL only when its count is 0).
    SM_ERR_NULL_POINTER = 1,
    /// A count or stride is invalid, or count * stride overflows the address space.
    SM_ERR_BAD_COUNT = 2,
    /// A triangle refers to a vertex index >= vertex_count.
    SM_ERR_INDEX_OUT_OF_RANGE = 3,
    /// A vertex coordinate is NaN or infinite.
    SM_ERR_NON_FINITE = 4,
    /// Every triangle has zero area.
    SM_ERR_DEGENERATE = 5,
    /// The mesh has neither a volume nor an area that could define the aligned frame.
    SM_ERR_NO_VOLUME = 6,
    /// The mesh has too few vertices for the requested number of bits.
    SM_ERR_TOO_FEW_VERTICES = 7,
    /// The mesh has fewer usable patches than the requested number of bits.
    SM_ERR_CAPACITY = 8,
    /// The payload does not fit the carriers: with check bits it must have 1 to
    /// `SmParams.bits` - `SmParams.check_bits` bits, in raw mode exactly `SmParams.bits`; for
    /// `sm_embed_recommended`, it is empty.
    SM_ERR_PAYLOAD_LENGTH = 9,
    /// The key is empty.
    SM_ERR_EMPTY_KEY = 10,
    /// A field of `SmParams` is out of range, or a payload byte is neither 0 nor 1.
    SM_ERR_INVALID_PARAMETER = 11,
    /// The spectral decomposition of a patch did not converge.
    SM_ERR_EIGEN_FAILURE = 12,
    /// An output buffer has fewer elements than the call must write.
    SM_ERR_BUFFER_TOO_SMALL = 13,
    /// The mesh has no vertices or no triangles.
    SM_ERR_EMPTY_MESH = 14,
    /// An internal error (a caught Rust panic); please report it.
    SM_ERR_PANIC = 15,
    /// The watermark would not read back from the marked mesh (flat or too irregular
    /// patches); nothing was written. Fewer bits or patches may work.
    SM_ERR_UNSTABLE = 16,
    /// The mesh has more than 2^26 = 67108864 vertices or 2^27 = 134217728 triangles, the
    /// documented maximum; refused before anything was read or allocated for it.
    SM_ERR_MESH_TOO_LARGE = 17,
    /// The call would need more memory than `SmParams.memory_budget`; refused before the
    /// large allocations. A larger budget or more patches may work.
    SM_ERR_MEMORY_BUDGET = 18,
    /// The progress callback returned 0: the call stopped early and wrote nothing.
    SM_ERR_CANCELLED = 19,
    /// `SmParams.struct_size` is not the size of a layout this library knows, or
    /// `SmParams.reserved` is not 0: the struct was not filled by `sm_params_default` (or
    /// `sm_params_auto`), or comes from a newer header than the library. Nothing was read
    /// beyond the first 8 bytes and nothing was written.
    SM_ERR_PARAMS_STRUCT = 20,
    /// `sm_embed_within_msdm2`: no strength of the chosen method keeps the mark within the
    /// MSDM2 budget and still reads back; nothing was written. A larger budget, or a shorter
    /// payload, may work.
    SM_ERR_PERCEPTUAL_BUDGET = 21,
}

/// Most vertices a mesh may have: 2^26 (beyond: SM_ERR_MESH_TOO_LARGE). Rust only: C has the
/// number in the documentation of SM_ERR_MESH_TOO_LARGE.
pub const SM_MAX_VERTICES: usize = crate::MAX_VERTICES;
/// Most triangles a mesh may have: 2^27 (beyond: SM_ERR_MESH_TOO_LARGE).
pub const SM_MAX_TRIANGLES: usize = crate::MAX_TRIANGLES;

pub(super) use SmStatus::*;

impl From<Error> for SmStatus {
    fn from(e: Error) -> SmStatus {
        // Exhaustive on purpose: a new Error variant must be given a status here.
        match e {
            Error::EmptyMesh { .. } => SM_ERR_EMPTY_MESH,
            Error::IndexOutOfRange { .. } => SM_ERR_INDEX_OUT_OF_RANGE,
            Error::NonFinite { .. } => SM_ERR_NON_FINITE,
            Error::Degenerate => SM_ERR_DEGENERATE,
            Error::NoVolume { .. } => SM_ERR_NO_VOLUME,
            Error::TooFewVertices { .. } => SM_ERR_TOO_FEW_VERTICES,
            Error::Capacity { .. } => SM_ERR_CAPACITY,
            Error::PayloadLength { .. } => SM_ERR_PAYLOAD_LENGTH,
            Error::EmptyKey => SM_ERR_EMPTY_KEY,
            Error::InvalidParameter(_) => SM_ERR_INVALID_PARAMETER,
            Error::EigenFailure => SM_ERR_EIGEN_FAILURE,
            Error::Unstable { .. } => SM_ERR_UNSTABLE,
            Error::MeshTooLarge { .. } => SM_ERR_MESH_TOO_LARGE,
            Error::MemoryBudget { .. } => SM_ERR_MEMORY_BUDGET,
            Error::Cancelled => SM_ERR_CANCELLED,
            Error::PerceptualBudget { .. } => SM_ERR_PERCEPTUAL_BUDGET,
        }
    }
}

/// Runs `f`, turning a panic into `SM_ERR_PANIC` so that no unwind reaches C.
pub(super) fn guard(f: impl FnOnce() -> Result<(), SmStatus>) -> SmStatus {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => SM_OK,
        Ok(Err(s)) => s,
        Err(_) => SM_ERR_PANIC,
    }
}

/// One coordinate type of a position buffer.
pub(super) trait Coord: Copy {
    fn to_f64(self) -> f64;
    fn from_f64(x: f64) -> Self;
}

impl Coord for f64 {
    fn to_f64(self) -> f64 {
        self
    }
    fn from_f64(x: f64) -> f64 {
        x
    }
}

impl Coord for f32 {
    fn to_f64(self) -> f64 {
        self as f64
    }
    fn from_f64(x: f64) -> f32 {
        x as f32
    }
}

/// Checks that `count` elements of `elem` bytes, `stride` bytes apart, fit the address space.
pub(super) fn check_extent(
    ptr_is_null: bool,
    count: usize,
    stride: usize,
    elem: usize,
) -> Result<(), SmStatus> {
    if stride < elem {
        return Err(SM_ERR_BAD_COUNT);
    }
    // Rust pointer offsets must stay within isize::MAX bytes of one allocation.
    match count.checked_mul(stride) {
        Some(bytes) if bytes <= isize::MAX as usize => {}
        _ => return Err(SM_ERR_BAD_COUNT),
    }
    if ptr_is_null && count > 0 {
        return Err(SM_ERR_NULL_POINTER);
    }
    Ok(())
}

/// Copies strided positions out of the caller's buffer. Raw unaligned reads, never a Rust
/// reference, so the same memory may be written afterwards (in-place embedding).
pub(super) unsafe fn read_positions<T: Coord>(
    ptr: *const T,
    count: usize,
    stride: usize,
) -> Vec<[f64; 3]> {
    let base = ptr as *const u8;
    (0..count)
        .map(|i| {
            // SAFETY: the caller guarantees `count` records of `stride` bytes at `ptr`, and
            // check_extent ruled out overflow.
            let p = unsafe { base.add(i * stride) } as *const T;
            [0, 1, 2].map(|k| unsafe { p.add(k).read_unaligned() }.to_f64())
        })
        .collect()
}

/// Writes xyz of each position into the caller's strided buffer; bytes between records are
/// left alone (other vertex attributes survive).
pub(super) unsafe fn write_positions<T: Coord>(ptr: *mut T, stride: usize, positions: &[[f64; 3]]) {
    let base = ptr as *mut u8;
    for (i, v) in positions.iter().enumerate() {
        // SAFETY: as in read_positions; the output has the input's layout.
        let p = unsafe { base.add(i * stride) } as *mut T;
        for (k, &x) in v.iter().enumerate() {
            unsafe { p.add(k).write_unaligned(T::from_f64(x)) };
        }
    }
}

pub(super) unsafe fn read_triangles(ptr: *const u32, count: usize) -> Vec<[u32; 3]> {
    (0..count)
        .map(|t| [0, 1, 2].map(|k| unsafe { ptr.add(3 * t + k).read_unaligned() }))
        .collect()
}

/// The validated inputs common to every mesh function, copied out of the caller's buffers.
pub(super) struct MeshInput {
    pub(super) positions: Vec<[f64; 3]>,
    pub(super) triangles: Vec<[u32; 3]>,
}

/// Checks pointers, counts, the maximum mesh size and the mesh's share of `budget` (bytes),
/// then copies the buffers: nothing is allocated for a mesh that is refused.
pub(super) unsafe fn mesh_input<T: Coord>(
    positions: *const T,
    vertex_count: usize,
    stride: usize,
    indices: *const u32,
    triangle_count: usize,
    budget: &Params,
) -> Result<MeshInput, SmStatus> {
    check_extent(
        positions.is_null(),
        vertex_count,
        stride,
        3 * size_of::<T>(),
    )?;
    let index_bytes = triangle_count.checked_mul(3).ok_or(SM_ERR_BAD_COUNT)?;
    check_extent(
        indices.is_null(),
        index_bytes,
        size_of::<u32>(),
        size_of::<u32>(),
    )?;
    budget.check_mesh_budget(vertex_count, triangle_count)?;
    Ok(MeshInput {
        positions: unsafe { read_positions(positions, vertex_count, stride) },
        triangles: unsafe { read_triangles(indices, triangle_count) },
    })
}

/// Copies the key, so that no Rust reference into caller memory outlives the read (the caller
/// may hand in overlapping buffers; only raw reads and writes touch them).
pub(super) unsafe fn read_key(key: *const u8, key_length: usize) -> Result<Vec<u8>, SmStatus> {
    if key_length > isize::MAX as usize {
        return Err(SM_ERR_BAD_COUNT);
    }
    if key_length == 0 {
        return Err(SM_ERR_EMPTY_KEY);
    }
    if key.is_null() {
        return Err(SM_ERR_NULL_POINTER);
    }
    // SAFETY: the caller guarantees `key_length` readable bytes.
    Ok(unsafe { std::slice::from_raw_parts(key, key_length) }.to_vec())
}

/// Reads a payload of `payload_bits` bytes, each 0 or 1.
pub(super) unsafe fn read_payload(
    payload: *const u8,
    payload_bits: usize,
) -> Result<Vec<bool>, SmStatus> {
    check_extent(payload.is_null(), payload_bits, 1, 1)?;
    (0..payload_bits)
        // SAFETY: the caller guarantees `payload_bits` readable bytes (checked non-NULL).
        .map(|i| match unsafe { payload.add(i).read() } {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(SM_ERR_INVALID_PARAMETER),
        })
        .collect()
}

/// A static, NUL-terminated English description of a status value; never NULL, never to be
/// freed. Takes an int rather than SmStatus so that any value, even one this version does
/// not know, is safe to pass (unknown values give "unknown status"). Thread safe.
#[unsafe(no_mangle)]
pub extern "C" fn sm_status_message(status: c_int) -> *const c_char {
    // Cannot panic; guarded all the same so that no export can unwind into C.
    let s: &'static [u8] = catch_unwind(|| -> &'static [u8] {
        match status {
            0 => b"success\0",
            1 => b"a required pointer is NULL\0",
            2 => b"invalid count or stride, or count * stride overflows\0",
            3 => b"a triangle refers to a vertex index out of range\0",
            4 => b"a vertex coordinate is NaN or infinite\0",
            5 => b"every triangle is degenerate (zero area)\0",
            6 => b"the mesh encloses no volume; a closed solid is needed\0",
            7 => b"the mesh has too few vertices for the requested bits\0",
            8 => b"the mesh has fewer usable patches than requested bits\0",
            9 => b"the payload length does not fit params.bits and params.check_bits\0",
            10 => b"the key is empty\0",
            11 => b"invalid parameter or payload value\0",
            12 => b"the spectral decomposition of a patch did not converge\0",
            13 => b"an output buffer is too small\0",
            14 => b"the mesh has no vertices or no triangles\0",
            15 => b"internal error (caught panic)\0",
            16 => b"the watermark would not read back from the marked mesh\0",
            17 => b"the mesh has more than 2^26 vertices or 2^27 triangles\0",
            18 => b"the call would need more memory than params.memory_budget\0",
            19 => b"cancelled by the progress callback\0",
            20 => {
                b"SmParams.struct_size is not a layout this library knows, or reserved is not 0\0"
            }
            21 => b"the payload cannot be carried within the MSDM2 budget\0",
            _ => b"unknown status\0",
        }
    })
    .unwrap_or(b"internal error (caught panic)\0");
    s.as_ptr() as *const c_char
}

/// The library version, a static NUL-terminated string such as "0.1.0"; never to be freed.
/// Thread safe.
#[unsafe(no_mangle)]
pub extern "C" fn sm_version() -> *const c_char {
    let v: &'static str = catch_unwind(|| concat!(env!("CARGO_PKG_VERSION"), "\0")).unwrap_or("\0");
    v.as_ptr() as *const c_char
}
