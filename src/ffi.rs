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

use crate::{
    AutoPreset, ChoParams, Control, Error, METHODS, Mesh, Method, MethodParams, MomentBasis,
    Params, Progress, SpectralParams, Stage, SurfaceParams, SurfaceSyncParams, Verdict,
};
use std::ffi::{c_char, c_int, c_void};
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

use SmStatus::*;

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

/// Parameters of the method, shared by embedding and detection: both must use the same
/// values. Obtain the paper's preset from `sm_params_default`, then change fields.
///
/// Safe to grow: new fields are only ever appended, and `struct_size` tells the library
/// which layout the caller was compiled with. A program built against an older header keeps
/// working with a newer library: the fields its struct lacks take their defaults. A struct
/// from a newer header than the library's is refused (SM_ERR_PARAMS_STRUCT).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct SmParams {
    /// sizeof(SmParams) as the caller's header declares it; set by `sm_params_default` and
    /// `sm_params_auto` (macros passing sizeof(SmParams)), read first by every function given
    /// an SmParams, in or out. Sizes of released layouts only (else SM_ERR_PARAMS_STRUCT).
    pub struct_size: u32,
    /// Must be 0 (set by `sm_params_default`); reserved for flags of later versions.
    pub reserved: u32,
    /// N, number of patches of equal area (paper: 70).
    pub patches: usize,
    /// κ, layers across the second principal axis (paper: 2); 1 <= layers <= patches.
    pub layers: usize,
    /// M, payload bits; one patch carries one bit (paper: 64).
    pub bits: usize,
    /// K, the ratio λ1/λk enforced for a bit of 1 (paper: 15); finite, > 1.
    pub strength: f64,
    /// T, detection threshold on λ1/λ3 (paper: 2.25); 1 < T < K. With `repeats` > 1 and at
    /// least 32 bits, detection reads with the mesh's own split and T only when it finds none.
    pub threshold: f64,
    /// Fraction of each patch spectrum, from the top, that carries the bit (paper: 0.7).
    pub high_band: f64,
    /// α, the trimming fraction of the alignment in [0, 0.5); NaN or negative lets the key
    /// choose it in [0.05, 0.15) (the default).
    pub alpha: f64,
    /// Most embed-analyse rounds of the closed embedding loop of SM_METHOD_SPECTRAL and
    /// SM_METHOD_SURFACE, 1..=100 (default 8; the Cho methods take at most 12 rounds).
    pub max_iterations: usize,
    /// Patches with fewer vertices are never modified nor read; >= 8 (default 16).
    pub min_patch_vertices: usize,
    /// Connected pieces of a patch smaller than this fraction of it are dropped, in [0, 1]
    /// (default 0.1).
    pub min_piece_fraction: f64,
    /// Umbrella smoothing steps on a copy of the mesh before the patch sweep, 0..=1000
    /// (default 10; 0 is the paper's raw areas).
    pub segment_smoothing: usize,
    /// The method, an `SmMethod` value (default SM_METHOD_SPECTRAL); any other value, 3 (the
    /// removed decoupled method's) among them, gives SM_ERR_INVALID_PARAMETER. The fields up
    /// to here except `bits` and `max_iterations` are SM_METHOD_SPECTRAL's; the others ignore
    /// them.
    pub method: i32,
    /// Cho's strength α for the SM_METHOD_CHO_* methods (default 0.05).
    pub cho_strength: f64,
    /// Cho's number of histogram bins, at least `bits` (default 64).
    pub cho_bins: usize,
    /// Wavelength of SM_METHOD_SURFACE's patterns over the object's size S = 4.74 x its
    /// radius of gyration (S is the square root of the area on the bunny),
    /// in [0.001, 1] (default 0.015).
    pub surface_wavelength: f64,
    /// t ω² of SM_METHOD_SURFACE's heat filter at the patterns' frequency, in [0.01, 100]
    /// (default 1): the heights keep t ω² / (1 + t ω²) of the mark.
    pub surface_filter: f64,
    /// SM_METHOD_SURFACE's margin, how far beyond 0 embedding puts each region's correlation,
    /// over the size S, in (0, 0.01] (default 3.2e-5). It sets the
    /// distortion: MRMS about 2.7 x the margin on the bunny and horse.
    pub surface_margin: f64,
    /// Most bytes of memory a call may need, estimated before allocating as an upper bound
    /// (default 8 GiB): 320 bytes per vertex and 96 per triangle, plus what the carrier
    /// patches' spectra keep (about 2.4 n^2 bytes for a patch of n <= 300 vertices, within
    /// 64 n log2 n + 1 KiB n above) and, once per worker thread, the largest transient of
    /// forming one (32 n^2 dense, 128 n log2 n + 4 KiB n above 300 vertices). Beyond it the
    /// call returns SM_ERR_MEMORY_BUDGET instead of exhausting memory.
    pub memory_budget: usize,
    /// c, check bits among the `bits` (0..=32, < bits; default 0, raw mode, the paper's; the
    /// library's defaults, `sm_embed_recommended`, use `SM_DEFAULT_CHECK_BITS` = 32). With
    /// c > 0 the payload given to `sm_embed` has L bits, 1 <= L <= bits - c, and the carriers
    /// hold the payload, the top c bits of a CRC-32 of it (and of L), then bits - L - c zeros;
    /// L = bits - c is the layout without padding. `sm_detect_verdict` finds L itself and
    /// tells this key's watermark from anything else with false-alarm probability below
    /// 2^-(c-1) (2^-c at L = bits - c). In raw mode (c = 0) the payload has exactly `bits`
    /// bits, and detection reports them unverified: never SM_VERDICT_FOUND.
    pub check_bits: usize,
    /// Patches per payload bit of SM_METHOD_SPECTRAL, 1..=4096 (default 1, the paper;
    /// `sm_params_auto` sets more for large meshes): the key spreads each bit over this many
    /// patches and detection combines their soft ratios (geometric mean), read with the mesh's
    /// own threshold (see `sm_detect`). Needs bits * repeats usable patches.
    pub repeats: usize,
    /// Optional (may be NULL): called with progress reports during long calls. Return
    /// nonzero to continue, 0 to cancel: the call then returns SM_ERR_CANCELLED and writes
    /// nothing. Calls are serialised (never two at once) but may come from the library's
    /// worker threads, not only the calling thread; the callback must not throw or unwind
    /// (C++ exceptions across it are undefined behaviour). Not a parameter of the method:
    /// embedding and detection may use different callbacks.
    pub progress: SmProgressFn,
    /// Passed unchanged as the first argument of `progress`.
    pub progress_user_data: *mut c_void,
    /// Wavelength of SM_METHOD_SURFACE_SYNC's waves over the object's size S, in
    /// [0.0075, 0.06] (default 0.015). Appended in release 0.2.
    pub sync_wavelength: f64,
    /// t ω² of SM_METHOD_SURFACE_SYNC's heat filter, applied twice, in [0.01, 100]
    /// (default 3): the heights keep (t ω² / (1 + t ω²))² of the mark. Appended in 0.2.
    pub sync_filter: f64,
    /// SM_METHOD_SURFACE_SYNC's margin, how far beyond 0 embedding puts each bit's
    /// correlation over the whole surface, over the size S, in (0, 0.01] (default 3.85e-6:
    /// MRMS 0.8-1.0e-4 of the bounding box diagonal on the bunny and horse). Appended in 0.2.
    pub sync_margin: f64,
    // New fields go here, after every existing one; never reorder, remove or retype one
    // (abi/README.md); the size of each released layout stays in PARAMS_SIZES.
}

/// The library's own layout of SmParams: SmParams itself, or, in the test build that
/// simulates the next release (Cargo feature abi-grown-test, cpp-tests/abi_grown.c),
/// SmParams with one field appended, default 1 and valid in (0, 2], so that a program
/// built against today's header meets a library whose struct is larger than its own.
#[cfg(not(feature = "abi-grown-test"))]
type LibParams = SmParams;

#[cfg(not(feature = "abi-grown-test"))]
fn lib_params(p: SmParams) -> LibParams {
    p
}

#[cfg(not(feature = "abi-grown-test"))]
fn check_lib_params(p: LibParams) -> Result<SmParams, SmStatus> {
    Ok(p)
}

#[cfg(feature = "abi-grown-test")]
#[repr(C)]
#[derive(Clone, Copy)]
struct LibParams {
    base: SmParams,
    grown_test_field: f64,
}

#[cfg(feature = "abi-grown-test")]
fn lib_params(p: SmParams) -> LibParams {
    LibParams {
        base: p,
        grown_test_field: 1.0,
    }
}

#[cfg(feature = "abi-grown-test")]
fn check_lib_params(p: LibParams) -> Result<SmParams, SmStatus> {
    if p.grown_test_field > 0.0 && p.grown_test_field <= 2.0 {
        Ok(p.base)
    } else {
        Err(SM_ERR_INVALID_PARAMETER)
    }
}

/// Size of the first versioned layout of `SmParams` (release 0.1): up to and including
/// `progress_user_data`. The unversioned layouts before it (with the `decoupled_*` fields,
/// removed with that method) had no `struct_size` and are not accepted.
const PARAMS_SIZE_0_1: usize = (std::mem::offset_of!(SmParams, progress_user_data)
    + size_of::<*mut c_void>())
.next_multiple_of(align_of::<SmParams>());

/// Every `struct_size` accepted: the sizes of the released layouts, oldest first (0.1; 0.2,
/// this header's, which appended the `sync_*` fields), and the library's own (the same as
/// the header's except in the grown-struct test build). A release that appends fields adds
/// its header's size here.
const PARAMS_SIZES: [usize; 3] = [
    PARAMS_SIZE_0_1,
    size_of::<SmParams>(),
    size_of::<LibParams>(),
];

/// The struct size that `sm_params_default_sized` and friends accept, or the status.
fn params_size(size: usize) -> Result<usize, SmStatus> {
    if PARAMS_SIZES.contains(&size) {
        Ok(size)
    } else {
        Err(SM_ERR_PARAMS_STRUCT)
    }
}

/// Reads a caller's SmParams of any accepted layout: its `struct_size` bytes over the
/// defaults, so that the fields an older layout lacks keep their default values.
unsafe fn read_sm_params(params: *const SmParams) -> Result<SmParams, SmStatus> {
    // SAFETY: a non-NULL params pointer points to at least the first 8 bytes of an
    // SmParams; read unaligned to demand nothing of the caller's struct placement.
    let head = unsafe { (params as *const [u32; 2]).read_unaligned() };
    let size = params_size(head[0] as usize)?;
    if head[1] != 0 {
        return Err(SM_ERR_PARAMS_STRUCT);
    }
    let mut p = lib_params(SmParams::from(&Params::default()));
    // SAFETY: the caller's struct has `size` bytes (its header's sizeof), and `size` is
    // at most ours; every bit pattern of the fields is a valid value (the method is an int,
    // the callback an Option of a function pointer).
    unsafe {
        std::ptr::copy_nonoverlapping(params as *const u8, &mut p as *mut _ as *mut u8, size)
    };
    let mut p = check_lib_params(p)?;
    p.struct_size = size_of::<SmParams>() as u32;
    Ok(p)
}

/// Writes `value` into a caller's SmParams of `size` bytes (an accepted layout): the first
/// `size` bytes, with `struct_size` = `size`.
unsafe fn write_sm_params(out: *mut SmParams, size: usize, mut value: SmParams) {
    value.struct_size = size as u32;
    value.reserved = 0;
    let value = lib_params(value);
    // SAFETY: the caller's struct has `size` <= size_of::<LibParams>() writable bytes.
    unsafe { std::ptr::copy_nonoverlapping(&value as *const _ as *const u8, out as *mut u8, size) };
}

/// What `SmProgress.stage` names.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SmStage {
    /// Alignment and equal-area segmentation of the whole mesh (done is 0 or 1 of 1).
    SM_STAGE_SEGMENT = 0,
    /// The spectra of the carrier patches: one unit per band formed and per patch measured.
    SM_STAGE_PATCHES = 1,
}

/// One progress report: `done` of `total` units of `stage`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SmProgress {
    pub stage: SmStage,
    /// Round of the closed embedding loop (0 for detection).
    pub round: u32,
    /// Ladder level of the automatic preset that `sm_detect_auto` is reading (0 otherwise).
    pub level: u32,
    pub done: u64,
    pub total: u64,
}

/// The progress callback of `SmParams.progress`: return nonzero to continue, 0 to cancel.
pub type SmProgressFn =
    Option<unsafe extern "C" fn(user_data: *mut c_void, progress: *const SmProgress) -> c_int>;

/// The C callback and its user data as the Rust API's `Control` callback.
struct CProgress(
    unsafe extern "C" fn(*mut c_void, *const SmProgress) -> c_int,
    *mut c_void,
);
// SAFETY: the library calls the callback serialised (one call at a time, `Control` holds a
// lock around it), which is the contract documented on `SmParams.progress`; the user data
// pointer is only passed back to the callback.
unsafe impl Sync for CProgress {}

impl CProgress {
    fn report(&self, p: &Progress) -> bool {
        let r = SmProgress {
            stage: match p.stage {
                Stage::Segment => SmStage::SM_STAGE_SEGMENT,
                Stage::Patches => SmStage::SM_STAGE_PATCHES,
            },
            round: p.round.min(u32::MAX as usize) as u32,
            level: p.level,
            done: p.done as u64,
            total: p.total as u64,
        };
        // SAFETY: a callback the caller gave with its own user data, per its contract.
        unsafe { (self.0)(self.1, &r) != 0 }
    }
}

/// The callback of a non-NULL `params`, if any.
unsafe fn read_progress(params: *const SmParams) -> Option<CProgress> {
    if params.is_null() {
        return None;
    }
    // SAFETY: as in `read_params`.
    let p = unsafe { read_sm_params(params) }.ok()?;
    p.progress.map(|f| CProgress(f, p.progress_user_data))
}

/// Values of `SmParams.method`: the C values of the library's table of methods (Rust
/// `METHODS`, also listed by `sm_method_info`). Values never change meaning and are never
/// reused: 3 is reserved, formerly the boundary-decoupled method (removed: the surface method
/// dominates it), and is refused with SM_ERR_INVALID_PARAMETER.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SmMethod {
    /// Luo, Wang, Bors, Lavoué 2009 (local patch spectra): the library's method.
    SM_METHOD_SPECTRAL = 0,
    /// Cho, Prost, Jung 2007, method I (mean of normalised vertex norms per bin): baseline.
    SM_METHOD_CHO_MEAN = 1,
    /// Cho, Prost, Jung 2007, method II (variance of normalised vertex norms per bin).
    SM_METHOD_CHO_VAR = 2,
    /// Beyond the paper: the bit in the surface, not a patch spectrum. M regions of equal
    /// area by direction in the aligned frame; bit j is the sign of the correlation of the
    /// surface's heights over its heat-filtered copy with a smooth key-chosen pattern over
    /// region j; embedding moves vertices along the normals only as far as the margin needs.
    /// Survives simplification and subdivision best of all methods. Uses the `surface_*`
    /// fields, `bits` (1..=4096), `max_iterations` and `check_bits`; ignores patches, layers
    /// and repeats (sm_detect_auto reads it as sm_detect does). sm_embed refuses with
    /// SM_ERR_INVALID_PARAMETER a mesh whose mean edge is longer than the patterns'
    /// wavelength (about 3,000 vertices or fewer at the default): raise `surface_wavelength`.
    SM_METHOD_SURFACE = 4,
    /// Beyond the paper, the one that survives cropping (issue 23): every bit one plane wave
    /// of the heights over the whole surface, so that a part of it carries them all, and
    /// detection that finds the original's frame again from the mark's own spectrum when the
    /// suspect's own frame does not read (a crop, a part kept). Uses the `sync_*` fields,
    /// `bits` (1..=256), `max_iterations` and `check_bits` (without them only the suspect's
    /// own frame is read). A detection that finds nothing costs the whole search: a few
    /// seconds on a 35k-vertex mesh.
    SM_METHOD_SURFACE_SYNC = 5,
}

/// The flat `SmParams` and the Rust `Params` (common fields plus the method's own), converted
/// here and nowhere else: `SmParams::from` writes every method's fields (the other methods'
/// at their defaults), `write` only the chosen method's, `to_params` reads the chosen
/// method's.
impl From<&Params> for SmParams {
    fn from(p: &Params) -> SmParams {
        let mut out = SmParams {
            struct_size: size_of::<SmParams>() as u32,
            reserved: 0,
            patches: 0,
            layers: 0,
            bits: 0,
            strength: 0.0,
            threshold: 0.0,
            high_band: 0.0,
            alpha: f64::NAN,
            max_iterations: 0,
            min_patch_vertices: 0,
            min_piece_fraction: 0.0,
            segment_smoothing: 0,
            method: 0,
            cho_strength: 0.0,
            cho_bins: 0,
            surface_wavelength: 0.0,
            surface_filter: 0.0,
            surface_margin: 0.0,
            memory_budget: 0,
            check_bits: 0,
            repeats: 0,
            progress: None,
            progress_user_data: std::ptr::null_mut(),
            sync_wavelength: 0.0,
            sync_filter: 0.0,
            sync_margin: 0.0,
        };
        // Every method's defaults first, so that a caller who switches `method` finds that
        // method's defaults in its fields.
        for m in METHODS {
            out.write(&Params {
                method: m.method.default_params(),
                ..*p
            });
        }
        out.write(p);
        out
    }
}

impl SmParams {
    /// Writes the common fields and the fields of `p.method`; the other methods' fields are
    /// left as they are.
    fn write(&mut self, p: &Params) {
        self.bits = p.bits;
        self.check_bits = p.check_bits;
        self.memory_budget = p.memory_budget;
        self.method = p.method.info().c_value;
        match &p.method {
            MethodParams::Spectral(s) => {
                self.patches = s.patches;
                self.layers = s.layers;
                self.strength = s.strength;
                self.threshold = s.threshold;
                self.high_band = s.high_band;
                self.alpha = s.alpha.unwrap_or(f64::NAN);
                self.max_iterations = s.max_iterations;
                self.min_patch_vertices = s.min_patch_vertices;
                self.min_piece_fraction = s.min_piece_fraction;
                self.segment_smoothing = s.segment_smoothing;
                self.repeats = s.repeats;
            }
            MethodParams::Cho(c) => {
                self.cho_strength = c.strength;
                self.cho_bins = c.bins;
            }
            MethodParams::Surface(s) => {
                self.surface_wavelength = s.wavelength;
                self.surface_filter = s.filter;
                self.surface_margin = s.margin;
                self.max_iterations = s.max_iterations;
            }
            MethodParams::SurfaceSync(s) => {
                self.sync_wavelength = s.wavelength;
                self.sync_filter = s.filter;
                self.sync_margin = s.margin;
                self.max_iterations = s.max_iterations;
            }
        }
    }

    fn to_params(&self) -> Result<Params, SmStatus> {
        // An int, not the enum, crosses the ABI: an out-of-range value must be an error,
        // not undefined behaviour.
        let method = Method::from_c_value(self.method).ok_or(SM_ERR_INVALID_PARAMETER)?;
        let method = match method.default_params() {
            MethodParams::Spectral(_) => MethodParams::Spectral(SpectralParams {
                patches: self.patches,
                layers: self.layers,
                strength: self.strength,
                threshold: self.threshold,
                high_band: self.high_band,
                alpha: (self.alpha >= 0.0).then_some(self.alpha),
                max_iterations: self.max_iterations,
                min_patch_vertices: self.min_patch_vertices,
                min_piece_fraction: self.min_piece_fraction,
                segment_smoothing: self.segment_smoothing,
                repeats: self.repeats,
            }),
            MethodParams::Cho(c) => MethodParams::Cho(ChoParams {
                variant: c.variant,
                strength: self.cho_strength,
                bins: self.cho_bins,
            }),
            MethodParams::Surface(s) => MethodParams::Surface(SurfaceParams {
                wavelength: self.surface_wavelength,
                filter: self.surface_filter,
                margin: self.surface_margin,
                max_iterations: self.max_iterations,
                ..s
            }),
            MethodParams::SurfaceSync(_) => MethodParams::SurfaceSync(SurfaceSyncParams {
                wavelength: self.sync_wavelength,
                filter: self.sync_filter,
                margin: self.sync_margin,
                max_iterations: self.max_iterations,
                search: crate::SyncSearch::Always,
            }),
        };
        Ok(Params {
            bits: self.bits,
            check_bits: self.check_bits,
            memory_budget: self.memory_budget,
            method,
        })
    }
}

/// One row of the library's table of methods (`sm_method_info`).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct SmMethodInfo {
    /// The method's name on the command line and in the Python package, e.g. "cho-mean": a
    /// static NUL-terminated string, never to be freed.
    pub name: *const c_char,
    /// Its `SmParams.method` value (an `SmMethod`).
    pub method: i32,
    /// One line on what the method is and what it is for: static, NUL-terminated.
    pub description: *const c_char,
    /// Nonzero when the automatic preset (`sm_params_auto`, `sm_detect_auto`'s ladder)
    /// applies to the method.
    pub auto_preset: u8,
    /// Nonzero when a bit can be spread over several carriers (`SmParams.repeats`).
    pub repeats: u8,
    /// Nonzero when check bits (`SmParams.check_bits`) can follow the payload.
    pub check_bits: u8,
}

/// The number of methods of this library, the rows of `sm_method_info`. Thread safe.
#[unsafe(no_mangle)]
pub extern "C" fn sm_method_count() -> usize {
    METHODS.len()
}

/// Fills `*out` with method `index` (0 <= index < `sm_method_count()`) of the library's table,
/// in the order the command line lists them. Returns SM_OK, SM_ERR_NULL_POINTER if `out` is
/// NULL, or SM_ERR_BAD_COUNT if `index` is out of range (then `*out` is not written). Thread
/// safe.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_method_info(index: usize, out: *mut SmMethodInfo) -> SmStatus {
    guard(|| {
        if out.is_null() {
            return Err(SM_ERR_NULL_POINTER);
        }
        let m = METHODS.get(index).ok_or(SM_ERR_BAD_COUNT)?;
        let info = SmMethodInfo {
            name: m.c_name.as_ptr(),
            method: m.c_value,
            description: m.c_description.as_ptr(),
            auto_preset: (m.auto_preset == AutoPreset::Ladder) as u8,
            repeats: m.repeats as u8,
            check_bits: m.check_bits as u8,
        };
        // SAFETY: non-NULL and, per the contract, pointing to a writable SmMethodInfo.
        unsafe { out.write_unaligned(info) };
        Ok(())
    })
}

/// What `sm_embed` did.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmEmbedReport {
    /// Bits embedded (= `SmParams.bits`).
    pub bits: usize,
    /// Patches modified, one per bit.
    pub patches_used: usize,
    /// Usable patches found on the mesh: the capacity in bits.
    pub capacity: usize,
    /// Embed-analyse rounds of the closed loop that produced the output.
    pub iterations: usize,
    /// Smallest detection margin on the output (max(ratio/T, T/ratio) on the correct side of
    /// T); above 1 every bit reads back correctly from the unmodified output. +inf only when
    /// every bit's ratio is +inf (flat high bands: λ3 = 0).
    pub min_margin: f64,
    /// Nonzero when the last round was an exact fixed point of the loop.
    pub converged: u8,
}

impl From<&crate::report::EmbedReport> for SmEmbedReport {
    fn from(r: &crate::report::EmbedReport) -> Self {
        SmEmbedReport {
            bits: r.bits,
            patches_used: r.patches_used,
            capacity: r.capacity,
            iterations: r.iterations,
            min_margin: r.min_margin,
            converged: r.converged as u8,
        }
    }
}

/// The answer of `sm_detect_verdict`.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SmVerdict {
    /// No watermark of this key: an unmarked mesh, another key's mark, or one erased by an
    /// attack. The bits are an unreliable best guess.
    SM_VERDICT_NOT_FOUND = 0,
    /// This key's watermark: the check value matches (for some payload length) and, for a
    /// method with a calibrated score, the score is significant (`p_score` <= 1e-4). Needs
    /// check bits: raw mode (`check_bits` = 0) is never found, its bits are unverified.
    SM_VERDICT_FOUND = 1,
}

/// What `sm_detect_verdict` concluded, with the numbers behind it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmDetection {
    pub verdict: SmVerdict,
    /// 1: the check value matches; 0: it does not; -1: raw mode (`check_bits` = 0).
    pub check: i32,
    /// Fraction of the carriers whose ratio λ1/λ3 sits near K, where embedding puts a 1:
    /// about 0.5 for a watermark (the key scrambles the bits), near 0 for most unmarked meshes.
    pub score: f64,
    /// Modelled probability that an unmarked mesh scores at least `score`. With
    /// `repeats` > 1 instead: the probability that a grouping of the patches which is not
    /// this key's makes each bit's patches agree as much (an F test, exact under the key's
    /// random grouping), which another key's mark does not pass either.
    pub p_score: f64,
    /// Probability that a mesh without this key's watermark is reported found: below
    /// 2^-(check_bits-1) for one reading (the chance another key's mark passes the check of
    /// some payload length; `sm_detect_any`: summed over its readings); 1 when not found,
    /// hence always in raw mode.
    pub p_false: f64,
    /// Smallest max(ratio/t, t/ratio) over the bits (t the threshold the bits were read with),
    /// as `sm_detect`'s `out_min_margin`.
    pub min_margin: f64,
    /// L, the payload bits at the front of `out_bits`: the length whose check value matched,
    /// else bits - check_bits; the check value follows, then zero padding up to `bits`.
    pub payload_bits: usize,
}

/// Which moments define the aligned frame.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SmMomentBasis {
    /// Volume moments of the solid (boundary loops of an open mesh closed virtually by fans),
    /// as in the paper.
    SM_BASIS_VOLUME = 0,
    /// Area-weighted surface moments: the mesh encloses almost no volume (a sheet).
    SM_BASIS_SURFACE = 1,
}

/// Volume moments and the aligned frame of a mesh, in the mesh's units.
/// Orientation-corrected: an inward-wound mesh gives the same values as the same mesh wound
/// outwards, except `signed_volume`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmMoments {
    /// Enclosed volume, >= 0 (units^3).
    pub volume: f64,
    /// Volume as wound in the input; negative when faces wind inwards.
    pub signed_volume: f64,
    /// Centre of mass of the solid (of the surface for SM_BASIS_SURFACE).
    pub centre: [f64; 3],
    /// Second-order central moments: second[i][j] = ∫ (x_i - c_i)(x_j - c_j) dV (units^5),
    /// symmetric.
    pub second: [[f64; 3]; 3],
    /// Rows are the aligned frame's unit axes w1, w2, w3 (right-handed, by decreasing
    /// eigenvalue of `second`, signs fixed by third-order moments).
    pub axes: [[f64; 3]; 3],
    /// Eigenvalues of `second`, decreasing, matching the rows of `axes`.
    pub eigenvalues: [f64; 3],
    /// SM_BASIS_SURFACE: `volume` is the surface area and the moments are area integrals.
    pub basis: SmMomentBasis,
}

/// Runs `f`, turning a panic into `SM_ERR_PANIC` so that no unwind reaches C.
fn guard(f: impl FnOnce() -> Result<(), SmStatus>) -> SmStatus {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => SM_OK,
        Ok(Err(s)) => s,
        Err(_) => SM_ERR_PANIC,
    }
}

/// One coordinate type of a position buffer.
trait Coord: Copy {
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
fn check_extent(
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
unsafe fn read_positions<T: Coord>(ptr: *const T, count: usize, stride: usize) -> Vec<[f64; 3]> {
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
unsafe fn write_positions<T: Coord>(ptr: *mut T, stride: usize, positions: &[[f64; 3]]) {
    let base = ptr as *mut u8;
    for (i, v) in positions.iter().enumerate() {
        // SAFETY: as in read_positions; the output has the input's layout.
        let p = unsafe { base.add(i * stride) } as *mut T;
        for (k, &x) in v.iter().enumerate() {
            unsafe { p.add(k).write_unaligned(T::from_f64(x)) };
        }
    }
}

unsafe fn read_triangles(ptr: *const u32, count: usize) -> Vec<[u32; 3]> {
    (0..count)
        .map(|t| [0, 1, 2].map(|k| unsafe { ptr.add(3 * t + k).read_unaligned() }))
        .collect()
}

/// The validated inputs common to every mesh function, copied out of the caller's buffers.
struct MeshInput {
    positions: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
}

/// Checks pointers, counts, the maximum mesh size and the mesh's share of `budget` (bytes),
/// then copies the buffers: nothing is allocated for a mesh that is refused.
unsafe fn mesh_input<T: Coord>(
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
unsafe fn read_key(key: *const u8, key_length: usize) -> Result<Vec<u8>, SmStatus> {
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

unsafe fn read_params(params: *const SmParams) -> Result<Params, SmStatus> {
    if params.is_null() {
        Ok(Params::default())
    } else {
        // SAFETY: a non-NULL params pointer points to an SmParams of its `struct_size`.
        unsafe { read_sm_params(params) }?.to_params()
    }
}

/// What the header's macro `sm_params_default(out)` calls, with
/// `struct_size` = sizeof(SmParams) of the caller's header: fills the first `struct_size`
/// bytes of `*out` with the paper's preset (N = 70, κ = 2, M = 64, K = 15, T = 2.25, top
/// 70 %, α chosen by the key), `out->struct_size` included; nothing beyond them is written,
/// so a program compiled against an older header is safe with a newer library.
/// Returns SM_OK, SM_ERR_NULL_POINTER if `out` is NULL, or SM_ERR_PARAMS_STRUCT if
/// `struct_size` is not the size of a layout this library knows (a newer header's).
/// Thread safe.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_params_default_sized(
    out: *mut SmParams,
    struct_size: usize,
) -> SmStatus {
    guard(|| {
        if out.is_null() {
            return Err(SM_ERR_NULL_POINTER);
        }
        let size = params_size(struct_size)?;
        // SAFETY: non-NULL and, per the contract, pointing to `size` writable bytes.
        unsafe { write_sm_params(out, size, SmParams::from(&Params::default())) };
        Ok(())
    })
}

/// Rust callers' `sm_params_default` (the C header's macro): `sm_params_default_sized` with
/// this crate's size of SmParams.
///
/// # Safety
/// `out` is NULL or points to writable memory for one `SmParams`.
pub unsafe fn sm_params_default(out: *mut SmParams) -> SmStatus {
    unsafe { sm_params_default_sized(out, size_of::<SmParams>()) }
}

/// Fills `*out` with the automatic preset for a mesh of `vertex_count` vertices and `bits`
/// carried bits (beyond the paper): patches of about 500 vertices on the ladder
/// N = 70 * 2^k, κ = 2^(k+1), every bit spread over `repeats` = floor(0.95 (N - κ) / bits)
/// patches; up to about 50,000 vertices this is the paper's preset. Other fields as in
/// `sm_params_default`. Detect with `sm_detect_auto`, which finds the level from the
/// suspect. What the header's macro `sm_params_auto(vertex_count, bits, out)` calls, with
/// `struct_size` = sizeof(SmParams): writes the first `struct_size` bytes of `*out`, as
/// `sm_params_default_sized`. Returns SM_OK, SM_ERR_NULL_POINTER if `out` is NULL,
/// SM_ERR_PARAMS_STRUCT for an unknown `struct_size`, or SM_ERR_INVALID_PARAMETER if `bits`
/// is 0. Thread safe.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_params_auto_sized(
    vertex_count: usize,
    bits: usize,
    out: *mut SmParams,
    struct_size: usize,
) -> SmStatus {
    guard(|| {
        if out.is_null() {
            return Err(SM_ERR_NULL_POINTER);
        }
        let size = params_size(struct_size)?;
        if bits == 0 {
            return Err(SM_ERR_INVALID_PARAMETER);
        }
        let value = SmParams::from(&Params::auto(vertex_count, bits));
        // SAFETY: non-NULL and, per the contract, pointing to `size` writable bytes.
        unsafe { write_sm_params(out, size, value) };
        Ok(())
    })
}

/// Rust callers' `sm_params_auto` (the C header's macro): `sm_params_auto_sized` with this
/// crate's size of SmParams.
///
/// # Safety
/// `out` is NULL or points to writable memory for one `SmParams`.
pub unsafe fn sm_params_auto(vertex_count: usize, bits: usize, out: *mut SmParams) -> SmStatus {
    unsafe { sm_params_auto_sized(vertex_count, bits, out, size_of::<SmParams>()) }
}

#[allow(clippy::too_many_arguments)]
unsafe fn embed_impl<T: Coord>(
    vertex_positions: *const T,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    payload: *const u8,
    payload_bits: usize,
    params: *const SmParams,
    out_positions: *mut T,
    out_report: *mut SmEmbedReport,
) -> SmStatus {
    guard(|| {
        let params_ptr = params;
        // Read first for the memory budget; an invalid struct is reported in its usual turn.
        let params = unsafe { read_params(params) };
        let budget = params.clone().unwrap_or_default();
        let input = unsafe {
            mesh_input(
                vertex_positions,
                vertex_count,
                vertex_positions_stride,
                indices,
                triangle_count,
                &budget,
            )?
        };
        if out_positions.is_null() && vertex_count > 0 {
            return Err(SM_ERR_NULL_POINTER);
        }
        let key = unsafe { read_key(key, key_length)? };
        check_extent(payload.is_null(), payload_bits, 1, 1)?;
        let payload: Vec<bool> = (0..payload_bits)
            .map(|i| match unsafe { payload.add(i).read() } {
                0 => Ok(false),
                1 => Ok(true),
                _ => Err(SM_ERR_INVALID_PARAMETER),
            })
            .collect::<Result<_, _>>()?;
        let params = params?;
        let cb = unsafe { read_progress(params_ptr) };
        let report = |p: &Progress| cb.as_ref().is_none_or(|c| c.report(p));
        let ctl = match cb {
            Some(_) => Control::new(&report),
            None => Control::default(),
        };
        let mesh = Mesh::new(&input.positions, &input.triangles)?;
        let marked = crate::embed_with(&mesh, &key, &payload, &params, &ctl)?;
        // Everything is computed and owned by now, so the output may alias the input.
        unsafe { write_positions(out_positions, vertex_positions_stride, &marked.positions) };
        if !out_report.is_null() {
            unsafe { out_report.write_unaligned(SmEmbedReport::from(&marked.report)) };
        }
        Ok(())
    })
}

/// Embeds a payload into a triangle mesh with double-precision positions.
///
/// - `vertex_positions`: `vertex_count` records, `vertex_positions_stride` bytes apart
///   (>= 24, no alignment required), each starting with x, y, z as `double`, in any unit.
/// - `indices`: `triangle_count` * 3 vertex indices, tightly packed, each < vertex_count.
///   The mesh should be a solid; open meshes are closed virtually for the alignment, and a
///   sheet falls back to surface moments (see `SmMoments.basis`).
/// - `key`: `key_length` (> 0) arbitrary secret bytes; detection needs the same key.
/// - `payload`: `payload_bits` bytes, each 0 or 1. With `params->check_bits` = c > 0,
///   1 <= `payload_bits` <= `params->bits` - c: the check value follows the payload and
///   zeros pad the carriers up to `params->bits` (`sm_detect_verdict` finds the payload's
///   length itself); in raw mode (c = 0) exactly `params->bits`. Else SM_ERR_PAYLOAD_LENGTH.
/// - `params`: NULL for `sm_params_default` (the paper's preset, raw mode, 64 bits);
///   detection needs the same parameters. Without a reason to name a method, prefer
///   `sm_embed_recommended` (the library's defaults, read back by `sm_detect_any`).
/// - `out_positions`: receives the watermarked positions in the input's layout (same count
///   and stride); only the 3 coordinates of each record are written, other bytes of the
///   record are left alone. It may be `vertex_positions` itself (in-place embedding):
///   everything is computed before the first write. Connectivity is unchanged.
/// - `out_report`: optional (may be NULL), receives what embedding did.
///
/// Returns SM_OK, or SM_ERR_NULL_POINTER, SM_ERR_BAD_COUNT, SM_ERR_EMPTY_MESH,
/// SM_ERR_INDEX_OUT_OF_RANGE, SM_ERR_NON_FINITE, SM_ERR_DEGENERATE, SM_ERR_NO_VOLUME,
/// SM_ERR_TOO_FEW_VERTICES, SM_ERR_CAPACITY, SM_ERR_PAYLOAD_LENGTH, SM_ERR_EMPTY_KEY,
/// SM_ERR_INVALID_PARAMETER, SM_ERR_EIGEN_FAILURE, SM_ERR_UNSTABLE, SM_ERR_MESH_TOO_LARGE,
/// SM_ERR_MEMORY_BUDGET, SM_ERR_PARAMS_STRUCT, SM_ERR_PANIC; on failure
/// nothing is written. The call takes seconds on meshes of tens of thousands of vertices and uses the
/// library's internal worker threads. Thread safe: concurrent calls share no state (their
/// output buffers must not overlap). No memory is retained after return.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_embed(
    vertex_positions: *const f64,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    payload: *const u8,
    payload_bits: usize,
    params: *const SmParams,
    out_positions: *mut f64,
    out_report: *mut SmEmbedReport,
) -> SmStatus {
    unsafe {
        embed_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            payload,
            payload_bits,
            params,
            out_positions,
            out_report,
        )
    }
}

/// `sm_embed` for single-precision positions: each record starts with x, y, z as `float`
/// (stride >= 12 bytes). Computation is in double precision; the output is rounded to
/// `float` and written in the input's layout. Same arguments, statuses and guarantees as
/// `sm_embed`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_embed_f32(
    vertex_positions: *const f32,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    payload: *const u8,
    payload_bits: usize,
    params: *const SmParams,
    out_positions: *mut f32,
    out_report: *mut SmEmbedReport,
) -> SmStatus {
    unsafe {
        embed_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            payload,
            payload_bits,
            params,
            out_positions,
            out_report,
        )
    }
}

#[allow(clippy::too_many_arguments)]
unsafe fn detect_impl<T: Coord>(
    vertex_positions: *const T,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    params: *const SmParams,
    bit_count: usize,
    out_bits: *mut u8,
    out_ratios: *mut f64,
    out_min_margin: *mut f64,
    out_detection: Option<*mut SmDetection>,
    auto: Option<*mut SmParams>,
) -> SmStatus {
    guard(|| {
        let params_ptr = params;
        // Read first for the memory budget; an invalid struct is reported in its usual turn.
        let params = unsafe { read_params(params) };
        let budget = params.clone().unwrap_or_default();
        let input = unsafe {
            mesh_input(
                vertex_positions,
                vertex_count,
                vertex_positions_stride,
                indices,
                triangle_count,
                &budget,
            )?
        };
        let key = unsafe { read_key(key, key_length)? };
        check_extent(out_bits.is_null(), bit_count, 1, 1)?;
        check_extent(false, bit_count, size_of::<f64>(), size_of::<f64>())?;
        if out_detection.is_some_and(|p| p.is_null()) {
            return Err(SM_ERR_NULL_POINTER);
        }
        let params = params?;
        params.validate()?;
        if bit_count < params.bits {
            return Err(SM_ERR_BUFFER_TOO_SMALL);
        }
        if auto.is_some() && params.method.info().auto_preset == AutoPreset::Unsupported {
            return Err(SM_ERR_INVALID_PARAMETER);
        }
        // The caller's layout of `out_used`, checked before any work.
        let used_size = match auto {
            Some(out) if !out.is_null() => {
                // SAFETY: a non-NULL out_used points to an SmParams whose struct_size is set.
                let size = unsafe { (out as *const u32).read_unaligned() } as usize;
                Some(params_size(size)?)
            }
            _ => None,
        };
        let cb = unsafe { read_progress(params_ptr) };
        let report = |p: &Progress| cb.as_ref().is_none_or(|c| c.report(p));
        let ctl = match cb {
            Some(_) => Control::new(&report),
            None => Control::default(),
        };
        let mesh = Mesh::new(&input.positions, &input.triangles)?;
        let (found, used) = match auto {
            None => (crate::detect_with(&mesh, &key, &params, &ctl)?, None),
            Some(_) => {
                let (d, used) = crate::detect_auto_with(&mesh, &key, &params, &ctl)?;
                (d, Some(used))
            }
        };
        for (i, (&b, &r)) in found.bits.iter().zip(&found.ratios).enumerate() {
            unsafe {
                out_bits.add(i).write(b as u8);
                if !out_ratios.is_null() {
                    out_ratios.add(i).write_unaligned(r);
                }
            }
        }
        if !out_min_margin.is_null() {
            unsafe { out_min_margin.write_unaligned(found.min_margin) };
        }
        if let Some(out) = out_detection {
            let d = SmDetection {
                verdict: match found.verdict {
                    Verdict::Found => SmVerdict::SM_VERDICT_FOUND,
                    Verdict::NotFound => SmVerdict::SM_VERDICT_NOT_FOUND,
                },
                check: found.check.map_or(-1, |ok| ok as i32),
                score: found.score,
                p_score: found.p_score,
                p_false: found.p_false,
                min_margin: found.min_margin,
                payload_bits: found.payload_bits,
            };
            unsafe { out.write_unaligned(d) };
        }
        if let (Some(out), Some(used), Some(size)) = (auto, used, used_size) {
            // The caller's struct with the level's fields: the other methods' fields come
            // back as they were given (those its layout lacks at their defaults).
            let mut u = if params_ptr.is_null() {
                SmParams::from(&Params::default())
            } else {
                // SAFETY: as in `read_params`, which accepted it above.
                unsafe { read_sm_params(params_ptr) }?
            };
            u.write(&used);
            if let Some(c) = &cb {
                (u.progress, u.progress_user_data) = (Some(c.0), c.1);
            }
            // SAFETY: non-NULL, with `size` writable bytes (its struct_size, checked above).
            unsafe { write_sm_params(out, size, u) };
        }
        Ok(())
    })
}

/// Blind detection: reads `params->bits` bits from a mesh with double-precision positions,
/// without the original.
///
/// - mesh arguments and `key` as in `sm_embed` (the mesh may have been edited, but it must
///   still be a solid);
/// - `params`: NULL for `sm_params_default`; must equal the embedding parameters;
/// - `bit_count`: the length, in elements, of `out_bits` and of `out_ratios`; at least
///   `params->bits`. Exactly `params->bits` elements are written, the rest are left alone;
/// - `out_bits`: receives one byte per bit, 0 or 1 (with `params->check_bits` > 0: the
///   payload, then the check bits; `sm_detect_verdict` also checks them);
/// - `out_ratios`: optional (may be NULL), receives per bit the patch's λ1/λ3 (with
///   `params->repeats` > 1 the geometric mean over the bit's patches), the soft value: the
///   bit is 1 when it exceeds the threshold t (before descrambling by key). t is
///   `params->threshold`; with `repeats` > 1 and at least 32 bits it is the mesh's own split
///   of the two clusters of ratios (an attack moves a cluster as a whole: Rust
///   `bit_threshold`), `params->threshold` when the ratios do not form two clusters;
/// - `out_min_margin`: optional (may be NULL), receives the smallest max(ratio/t, t/ratio)
///   over the bits, >= 1: how close the weakest bit is to flipping (+inf when every bit's
///   ratio is +inf: flat high bands).
///
/// Returns SM_OK, or SM_ERR_NULL_POINTER, SM_ERR_BAD_COUNT, SM_ERR_EMPTY_MESH,
/// SM_ERR_INDEX_OUT_OF_RANGE, SM_ERR_NON_FINITE, SM_ERR_DEGENERATE, SM_ERR_NO_VOLUME,
/// SM_ERR_TOO_FEW_VERTICES, SM_ERR_CAPACITY, SM_ERR_EMPTY_KEY, SM_ERR_INVALID_PARAMETER,
/// SM_ERR_EIGEN_FAILURE, SM_ERR_BUFFER_TOO_SMALL, SM_ERR_MESH_TOO_LARGE, SM_ERR_MEMORY_BUDGET,
/// SM_ERR_PARAMS_STRUCT, SM_ERR_PANIC; on failure nothing is
/// written. Thread safe; no memory is retained after return.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_detect(
    vertex_positions: *const f64,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    params: *const SmParams,
    bit_count: usize,
    out_bits: *mut u8,
    out_ratios: *mut f64,
    out_min_margin: *mut f64,
) -> SmStatus {
    unsafe {
        detect_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            params,
            bit_count,
            out_bits,
            out_ratios,
            out_min_margin,
            None,
            None,
        )
    }
}

/// `sm_detect` for single-precision positions (x, y, z as `float`, stride >= 12 bytes).
/// Same arguments, statuses and guarantees as `sm_detect`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_detect_f32(
    vertex_positions: *const f32,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    params: *const SmParams,
    bit_count: usize,
    out_bits: *mut u8,
    out_ratios: *mut f64,
    out_min_margin: *mut f64,
) -> SmStatus {
    unsafe {
        detect_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            params,
            bit_count,
            out_bits,
            out_ratios,
            out_min_margin,
            None,
            None,
        )
    }
}

/// Blind detection with a verdict: "is this my watermark?". Reads `params->bits` bits like
/// `sm_detect` and judges them (`SmDetection`): found when, with `params->check_bits` > 0,
/// the check value of some payload length matches (and a calibrated score is significant);
/// raw mode is never found. For marks of `sm_embed_recommended`, `sm_detect_any` needs only
/// the key.
///
/// - mesh arguments, `key`, `params`, `bit_count`, `out_bits` and `out_ratios` as in
///   `sm_detect` (`out_bits` receives the payload, its check bits, then the zero padding);
/// - `out_detection`: receives the verdict, the check result, the score and the
///   probabilities; required.
///
/// Returns the statuses of `sm_detect`; "no watermark found" is not an error (SM_OK with
/// `verdict` = SM_VERDICT_NOT_FOUND). On failure nothing is written. Thread safe; no memory
/// is retained after return.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_detect_verdict(
    vertex_positions: *const f64,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    params: *const SmParams,
    bit_count: usize,
    out_bits: *mut u8,
    out_ratios: *mut f64,
    out_detection: *mut SmDetection,
) -> SmStatus {
    unsafe {
        detect_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            params,
            bit_count,
            out_bits,
            out_ratios,
            std::ptr::null_mut(),
            Some(out_detection),
            None,
        )
    }
}

/// `sm_detect_verdict` for single-precision positions (x, y, z as `float`, stride >= 12
/// bytes). Same arguments, statuses and guarantees.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_detect_verdict_f32(
    vertex_positions: *const f32,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    params: *const SmParams,
    bit_count: usize,
    out_bits: *mut u8,
    out_ratios: *mut f64,
    out_detection: *mut SmDetection,
) -> SmStatus {
    unsafe {
        detect_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            params,
            bit_count,
            out_bits,
            out_ratios,
            std::ptr::null_mut(),
            Some(out_detection),
            None,
        )
    }
}

/// Blind detection with the automatic preset (`sm_params_auto`) and a verdict, without
/// knowing the embedding's ladder level: the suspect's vertex count gives a level, which
/// simplification or subdivision changes, so the levels next to it are read too and the one
/// whose patches agree within each bit wins (else the suspect's own level is read).
///
/// - mesh arguments, `key`, `bit_count`, `out_bits`, `out_ratios` and `out_detection` as in
///   `sm_detect_verdict`;
/// - `params`: NULL for the defaults, or the base whose `bits`, `check_bits`,
///   `memory_budget`, method and progress callback are used (`patches`, `layers` and
///   `repeats` come from the ladder);
/// - `out_used`: optional (may be NULL), receives the parameters of the level read; its
///   `struct_size` must be set first (by `sm_params_default`, or to sizeof(SmParams)), and
///   that many bytes are written.
///
/// Returns the statuses of `sm_detect_verdict`, and SM_ERR_INVALID_PARAMETER for a Cho
/// method (no ladder). On failure nothing is written. Thread safe; no memory is retained.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_detect_auto(
    vertex_positions: *const f64,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    params: *const SmParams,
    bit_count: usize,
    out_bits: *mut u8,
    out_ratios: *mut f64,
    out_detection: *mut SmDetection,
    out_used: *mut SmParams,
) -> SmStatus {
    unsafe {
        detect_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            params,
            bit_count,
            out_bits,
            out_ratios,
            std::ptr::null_mut(),
            Some(out_detection),
            Some(out_used),
        )
    }
}

/// `sm_detect_auto` for single-precision positions (x, y, z as `float`, stride >= 12
/// bytes). Same arguments, statuses and guarantees.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_detect_auto_f32(
    vertex_positions: *const f32,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    params: *const SmParams,
    bit_count: usize,
    out_bits: *mut u8,
    out_ratios: *mut f64,
    out_detection: *mut SmDetection,
    out_used: *mut SmParams,
) -> SmStatus {
    unsafe {
        detect_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            params,
            bit_count,
            out_bits,
            out_ratios,
            std::ptr::null_mut(),
            Some(out_detection),
            Some(out_used),
        )
    }
}

/// Check bits of the library's defaults (`verdict::DEFAULT_CHECK_BITS`): the C header's
/// `SM_DEFAULT_CHECK_BITS` (written into cbindgen.toml; a test holds the two equal).
pub const SM_DEFAULT_CHECK_BITS: usize = crate::verdict::DEFAULT_CHECK_BITS;

/// Most payload bits a reading of key-only detection carries (`MAX_KEY_ONLY_PAYLOAD_BITS`:
/// the largest carrier count of the defaults, 96, minus the default check bits), 64. The
/// capacity of `sm_detect_any`'s payload buffer, and the longest payload
/// `sm_embed_recommended` embeds so that `sm_detect_any` reads it back. The C header's
/// `SM_DETECT_ANY_MAX_PAYLOAD_BITS`.
pub const SM_DETECT_ANY_MAX_PAYLOAD_BITS: usize = crate::MAX_KEY_ONLY_PAYLOAD_BITS;

/// Reads a payload of `payload_bits` bytes, each 0 or 1.
unsafe fn read_payload(payload: *const u8, payload_bits: usize) -> Result<Vec<bool>, SmStatus> {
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

/// The caller's layout of an optional SmParams output, read from its `struct_size` before
/// any work: `None` for NULL.
unsafe fn out_params_size(out: *mut SmParams) -> Result<Option<usize>, SmStatus> {
    if out.is_null() {
        return Ok(None);
    }
    // SAFETY: a non-NULL out pointer points to an SmParams whose struct_size is set.
    let size = unsafe { (out as *const u32).read_unaligned() } as usize;
    params_size(size).map(Some)
}

#[allow(clippy::too_many_arguments)]
unsafe fn embed_recommended_impl<T: Coord>(
    vertex_positions: *const T,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    payload: *const u8,
    payload_bits: usize,
    out_positions: *mut T,
    out_report: *mut SmEmbedReport,
    out_method: *mut i32,
    out_carriers: *mut usize,
    out_used: *mut SmParams,
) -> SmStatus {
    guard(|| {
        let input = unsafe {
            mesh_input(
                vertex_positions,
                vertex_count,
                vertex_positions_stride,
                indices,
                triangle_count,
                &Params::recommended(payload_bits.min(SM_DETECT_ANY_MAX_PAYLOAD_BITS)),
            )?
        };
        if out_positions.is_null() && vertex_count > 0 {
            return Err(SM_ERR_NULL_POINTER);
        }
        let key = unsafe { read_key(key, key_length)? };
        let payload = unsafe { read_payload(payload, payload_bits)? };
        if payload.is_empty() {
            return Err(SM_ERR_PAYLOAD_LENGTH);
        }
        let used_size = unsafe { out_params_size(out_used)? };
        let mesh = Mesh::new(&input.positions, &input.triangles)?;
        let r = crate::embed_recommended(&mesh, &key, &payload, &Control::default())?;
        // Everything is computed and owned by now, so the output may alias the input.
        unsafe {
            write_positions(
                out_positions,
                vertex_positions_stride,
                &r.embedding.positions,
            )
        };
        if !out_report.is_null() {
            unsafe { out_report.write_unaligned(SmEmbedReport::from(&r.embedding.report)) };
        }
        if !out_method.is_null() {
            unsafe { out_method.write_unaligned(r.params.method.info().c_value) };
        }
        if !out_carriers.is_null() {
            unsafe { out_carriers.write_unaligned(r.params.bits) };
        }
        if let Some(size) = used_size {
            // SAFETY: non-NULL, with `size` writable bytes (its struct_size, checked above).
            unsafe { write_sm_params(out_used, size, SmParams::from(&r.params)) };
        }
        Ok(())
    })
}

/// Embeds a payload with the library's defaults (no `SmParams`: the library chooses), the
/// way to embed unless a method must be reproduced. Tries the methods in the library's order
/// of preference (SM_METHOD_SURFACE, the most robust at the lowest distortion, then
/// SM_METHOD_CHO_MEAN, SM_METHOD_SPECTRAL, SM_METHOD_CHO_VAR), each at its defaults with
/// `SM_DEFAULT_CHECK_BITS` (32) check bits, and keeps the first whose output reads back as
/// this key's mark with exactly this payload; a method that cannot carry the payload on this
/// mesh (too few vertices, capacity, unstable read-back, a mesh too coarse for the surface
/// method) is passed over. The carriers hold the payload, its 32-bit check value and zeros
/// up to M, the smallest of 64, 80 and 96 that holds them (a 48-bit payload: M = 80).
/// `sm_detect_any` reads the mark back with only the key.
///
/// - mesh arguments, `key`, `out_positions` and `out_report` as in `sm_embed`;
/// - `payload`: `payload_bits` bytes, each 0 or 1, 1 <= `payload_bits`; up to
///   `SM_DETECT_ANY_MAX_PAYLOAD_BITS` (64) bits `sm_detect_any` reads back. A longer payload
///   is carried in M = `payload_bits` + 32 carriers, which only `sm_detect_verdict` with
///   `out_used` reads;
/// - `out_method`: optional (may be NULL), receives the method chosen, an `SmMethod` value;
/// - `out_carriers`: optional (may be NULL), receives M, the carriers used (payload, check
///   value and padding; `SmParams.bits` of `out_used`);
/// - `out_used`: optional (may be NULL), receives the parameters used, which
///   `sm_detect_verdict` needs to read this mark as a named method; its `struct_size` must be
///   set first (by `sm_params_default`, or to sizeof(SmParams)), and that many bytes are
///   written.
///
/// The default memory budget (8 GiB) applies; there is no progress callback. Returns SM_OK,
/// or the statuses of `sm_embed` (SM_ERR_PAYLOAD_LENGTH for an empty payload; the first
/// method's status when no method can carry the payload); on failure nothing is written.
/// On meshes of up to 300,000 vertices the output is then read after three mild edits
/// (uniform noise of 0.1 %, 9-bit quantisation, 5 smoothing iterations); when one erases the
/// mark, the same method is embedded at 1.5, then 2 times its default strength, and the first
/// output that survives all three is written (`out_used` has the strength used), else the
/// default strength's. Takes as long as one `sm_embed` plus four detections when the first
/// method carries the payload and survives, longer when it falls back or is strengthened.
/// Thread safe; no memory is retained after return.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_embed_recommended(
    vertex_positions: *const f64,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    payload: *const u8,
    payload_bits: usize,
    out_positions: *mut f64,
    out_report: *mut SmEmbedReport,
    out_method: *mut i32,
    out_carriers: *mut usize,
    out_used: *mut SmParams,
) -> SmStatus {
    unsafe {
        embed_recommended_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            payload,
            payload_bits,
            out_positions,
            out_report,
            out_method,
            out_carriers,
            out_used,
        )
    }
}

/// `sm_embed_recommended` for single-precision positions (x, y, z as `float`, stride >= 12
/// bytes); computation in double precision, the output rounded to `float` (the read-back
/// check reads the double-precision result). Same arguments, statuses and guarantees.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_embed_recommended_f32(
    vertex_positions: *const f32,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    payload: *const u8,
    payload_bits: usize,
    out_positions: *mut f32,
    out_report: *mut SmEmbedReport,
    out_method: *mut i32,
    out_carriers: *mut usize,
    out_used: *mut SmParams,
) -> SmStatus {
    unsafe {
        embed_recommended_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            payload,
            payload_bits,
            out_positions,
            out_report,
            out_method,
            out_carriers,
            out_used,
        )
    }
}

/// Embeds a payload as `sm_embed_recommended` does (the same choice of method, check bits
/// and carriers), at the strongest strength found whose output stays within `max_msdm2` of
/// the input by the perceptual metric MSDM2 (Lavoué 2011, symmetric; 0 for no change, about
/// 1 at most) and still reads back blindly with exactly the payload. The strength is the
/// method's amplitude (SM_METHOD_SURFACE's margin, Cho's α, the part of the paper method's K
/// above T), turned down from its default to at least 1/64 of it; each candidate is embedded
/// and measured in full (at most 8, after the default's choice). With SM_METHOD_SURFACE the
/// moves are masked by the roughness of the surface (smooth regions move least), which at
/// the same MSDM2 leaves a stronger mark; detection does not depend on it.
///
/// - mesh arguments, `key`, `payload`, `payload_bits` and `out_positions` as in
///   `sm_embed_recommended`;
/// - `max_msdm2`: the budget, finite and > 0 (else SM_ERR_INVALID_PARAMETER);
/// - `out_report`: optional (may be NULL), the embedding's report as in `sm_embed`;
/// - `out_msdm2`: optional (may be NULL), receives the MSDM2 of the output, <= `max_msdm2`;
/// - `out_strength`: optional (may be NULL), receives the strength used as a fraction of the
///   method's default, in [1/64, 1];
/// - `out_method`, `out_used`: optional (may be NULL), as in `sm_embed_recommended`
///   (`out_used` holds the strength used).
///
/// Returns SM_OK; SM_ERR_PERCEPTUAL_BUDGET when no strength carries the payload within the
/// budget; or the statuses of `sm_embed_recommended`. On failure nothing is written.
/// Deterministic; takes up to 9 embeddings, detections and MSDM2 measures. The default
/// memory budget applies; there is no progress callback. Thread safe; no memory is retained
/// after return.
#[allow(clippy::too_many_arguments)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_embed_within_msdm2(
    vertex_positions: *const f64,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    payload: *const u8,
    payload_bits: usize,
    max_msdm2: f64,
    out_positions: *mut f64,
    out_report: *mut SmEmbedReport,
    out_msdm2: *mut f64,
    out_strength: *mut f64,
    out_method: *mut i32,
    out_used: *mut SmParams,
) -> SmStatus {
    guard(|| {
        let input = unsafe {
            mesh_input(
                vertex_positions,
                vertex_count,
                vertex_positions_stride,
                indices,
                triangle_count,
                &Params::recommended(payload_bits.min(SM_DETECT_ANY_MAX_PAYLOAD_BITS)),
            )?
        };
        if out_positions.is_null() && vertex_count > 0 {
            return Err(SM_ERR_NULL_POINTER);
        }
        let key = unsafe { read_key(key, key_length)? };
        let payload = unsafe { read_payload(payload, payload_bits)? };
        if payload.is_empty() {
            return Err(SM_ERR_PAYLOAD_LENGTH);
        }
        if !(max_msdm2.is_finite() && max_msdm2 > 0.0) {
            return Err(SM_ERR_INVALID_PARAMETER);
        }
        let used_size = unsafe { out_params_size(out_used)? };
        let mesh = Mesh::new(&input.positions, &input.triangles)?;
        let r = crate::budget::embed_within_msdm2(
            &mesh,
            &key,
            &payload,
            max_msdm2,
            &Control::default(),
        )?;
        // Everything is computed and owned by now, so the output may alias the input.
        unsafe {
            write_positions(
                out_positions,
                vertex_positions_stride,
                &r.embedding.positions,
            )
        };
        if !out_report.is_null() {
            unsafe { out_report.write_unaligned(SmEmbedReport::from(&r.embedding.report)) };
        }
        if !out_msdm2.is_null() {
            unsafe { out_msdm2.write_unaligned(r.msdm2) };
        }
        if !out_strength.is_null() {
            unsafe { out_strength.write_unaligned(r.strength) };
        }
        if !out_method.is_null() {
            unsafe { out_method.write_unaligned(r.params.method.info().c_value) };
        }
        if let Some(size) = used_size {
            // SAFETY: non-NULL, with `size` writable bytes (its struct_size, checked above).
            unsafe { write_sm_params(out_used, size, SmParams::from(&r.params)) };
        }
        Ok(())
    })
}

#[allow(clippy::too_many_arguments)]
unsafe fn detect_any_impl<T: Coord>(
    vertex_positions: *const T,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    payload_capacity: usize,
    out_payload: *mut u8,
    out_detection: *mut SmDetection,
    out_method: *mut i32,
    out_readings: *mut usize,
) -> SmStatus {
    guard(|| {
        let input = unsafe {
            mesh_input(
                vertex_positions,
                vertex_count,
                vertex_positions_stride,
                indices,
                triangle_count,
                &Params::recommended(SM_DETECT_ANY_MAX_PAYLOAD_BITS),
            )?
        };
        let key = unsafe { read_key(key, key_length)? };
        check_extent(out_payload.is_null(), payload_capacity, 1, 1)?;
        if out_detection.is_null() {
            return Err(SM_ERR_NULL_POINTER);
        }
        if payload_capacity < SM_DETECT_ANY_MAX_PAYLOAD_BITS {
            return Err(SM_ERR_BUFFER_TOO_SMALL);
        }
        let mesh = Mesh::new(&input.positions, &input.triangles)?;
        let k = crate::detect_any(&mesh, &key, &Control::default())?;
        let found = &k.detection;
        let payload = found.payload();
        // Every reading of the plan carries at most SM_DETECT_ANY_MAX_PAYLOAD_BITS; checked
        // all the same, before the first write.
        if payload.len() > payload_capacity {
            return Err(SM_ERR_BUFFER_TOO_SMALL);
        }
        for (i, &b) in payload.iter().enumerate() {
            unsafe { out_payload.add(i).write(b as u8) };
        }
        let d = SmDetection {
            verdict: match found.verdict {
                Verdict::Found => SmVerdict::SM_VERDICT_FOUND,
                Verdict::NotFound => SmVerdict::SM_VERDICT_NOT_FOUND,
            },
            check: found.check.map_or(-1, |ok| ok as i32),
            score: found.score,
            p_score: found.p_score,
            p_false: found.p_false,
            min_margin: found.min_margin,
            payload_bits: payload.len(),
        };
        unsafe { out_detection.write_unaligned(d) };
        if !out_method.is_null() {
            unsafe { out_method.write_unaligned(k.params.method.info().c_value) };
        }
        if !out_readings.is_null() {
            unsafe { out_readings.write_unaligned(k.readings) };
        }
        Ok(())
    })
}

/// Blind detection with only the key, the way to read a mark of `sm_embed_recommended` (and
/// of `sm_embed` with a method at its defaults, `SM_DEFAULT_CHECK_BITS` check bits and 64, 80
/// or 96 carriers): every method at each of those carrier counts is read, and the first
/// reading whose 32-bit check value matches some payload length is this key's mark; on an
/// open mesh (a cropped copy, one part) the last reading is surface-sync's search for the
/// original's frame at 96 carriers (a 64-bit payload's), a few seconds on 35k vertices.
/// Several readings are several chances for a wrong key, so `p_false` counts them all
/// (1e-8 to 2e-5; `out_readings`).
///
/// - mesh arguments and `key` as in `sm_embed`;
/// - `payload_capacity`: the length of `out_payload` in bytes, at least
///   `SM_DETECT_ANY_MAX_PAYLOAD_BITS` (64), else SM_ERR_BUFFER_TOO_SMALL before any work;
/// - `out_payload`: receives the payload found, one byte per bit (0 or 1), its length
///   `out_detection->payload_bits`; the other bytes are left alone. When not found: the best
///   guess (unreliable), the recommended method's reading at the carriers of a 48-bit
///   payload;
/// - `out_detection`: required, receives the verdict (SM_VERDICT_FOUND: this key's mark),
///   `check` (1 or 0), the reading's `score` and `p_score`, `p_false` (over every reading;
///   1 when not found), `min_margin` and `payload_bits` (L, the length whose check value
///   matched; else the guess's);
/// - `out_method`: optional (may be NULL), receives the method of that reading, an
///   `SmMethod` value;
/// - `out_readings`: optional (may be NULL), receives the number of readings the search
///   counts in `p_false` (methods x carrier counts).
///
/// The default memory budget (8 GiB) applies; there is no progress callback. Returns SM_OK
/// ("not found" is not an error: SM_OK with SM_VERDICT_NOT_FOUND), or SM_ERR_NULL_POINTER,
/// SM_ERR_BAD_COUNT, SM_ERR_EMPTY_MESH, SM_ERR_INDEX_OUT_OF_RANGE, SM_ERR_NON_FINITE,
/// SM_ERR_DEGENERATE, SM_ERR_NO_VOLUME, SM_ERR_TOO_FEW_VERTICES (no reading applies),
/// SM_ERR_EMPTY_KEY, SM_ERR_EIGEN_FAILURE, SM_ERR_BUFFER_TOO_SMALL, SM_ERR_MESH_TOO_LARGE,
/// SM_ERR_MEMORY_BUDGET, SM_ERR_PANIC; on failure nothing is written. Takes a dozen
/// detections' time at most, and the search's on an open mesh without the mark (it stops
/// at the first match). Thread safe; no memory is retained after return.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_detect_any(
    vertex_positions: *const f64,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    payload_capacity: usize,
    out_payload: *mut u8,
    out_detection: *mut SmDetection,
    out_method: *mut i32,
    out_readings: *mut usize,
) -> SmStatus {
    unsafe {
        detect_any_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            payload_capacity,
            out_payload,
            out_detection,
            out_method,
            out_readings,
        )
    }
}

/// `sm_detect_any` for single-precision positions (x, y, z as `float`, stride >= 12
/// bytes). Same arguments, statuses and guarantees.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_detect_any_f32(
    vertex_positions: *const f32,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    payload_capacity: usize,
    out_payload: *mut u8,
    out_detection: *mut SmDetection,
    out_method: *mut i32,
    out_readings: *mut usize,
) -> SmStatus {
    unsafe {
        detect_any_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            payload_capacity,
            out_payload,
            out_detection,
            out_method,
            out_readings,
        )
    }
}

unsafe fn moments_impl<T: Coord>(
    vertex_positions: *const T,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    out: *mut SmMoments,
) -> SmStatus {
    guard(|| {
        let input = unsafe {
            mesh_input(
                vertex_positions,
                vertex_count,
                vertex_positions_stride,
                indices,
                triangle_count,
                &Params::default(),
            )?
        };
        if out.is_null() {
            return Err(SM_ERR_NULL_POINTER);
        }
        let mesh = Mesh::new(&input.positions, &input.triangles)?;
        let m = crate::volume_moments(&mesh)?;
        let f = crate::frame(&mesh)?;
        let moments = SmMoments {
            volume: m.volume,
            signed_volume: m.signed_volume,
            centre: m.centre,
            second: m.second,
            axes: f.axes,
            eigenvalues: f.eigenvalues,
            basis: match m.basis {
                MomentBasis::Volume => SmMomentBasis::SM_BASIS_VOLUME,
                MomentBasis::Surface => SmMomentBasis::SM_BASIS_SURFACE,
            },
        };
        unsafe { out.write_unaligned(moments) };
        Ok(())
    })
}

/// Volume moments and aligned frame of a triangle mesh with double-precision positions (mesh
/// arguments as in `sm_embed`), written to `*out`: the alignment `sm_embed` and `sm_detect`
/// use. Parts wound inside out are flipped, boundary loops are closed virtually by fans, and
/// a mesh enclosing almost no volume gets surface moments (`out->basis`). Cheap: linear in
/// the triangle count.
///
/// Returns SM_OK, or SM_ERR_NULL_POINTER, SM_ERR_BAD_COUNT, SM_ERR_EMPTY_MESH,
/// SM_ERR_INDEX_OUT_OF_RANGE, SM_ERR_NON_FINITE, SM_ERR_DEGENERATE, SM_ERR_NO_VOLUME,
/// SM_ERR_MESH_TOO_LARGE, SM_ERR_MEMORY_BUDGET (the default budget), SM_ERR_PANIC; on failure
/// `*out` is not written. Thread safe.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_volume_moments(
    vertex_positions: *const f64,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    out: *mut SmMoments,
) -> SmStatus {
    unsafe {
        moments_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            out,
        )
    }
}

/// `sm_volume_moments` for single-precision positions (x, y, z as `float`, stride >= 12
/// bytes); the moments are computed in double precision. Same statuses and guarantees.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_volume_moments_f32(
    vertex_positions: *const f32,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    out: *mut SmMoments,
) -> SmStatus {
    unsafe {
        moments_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            out,
        )
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panics_become_a_status() {
        let s = guard(|| panic!("boom"));
        assert_eq!(s, SM_ERR_PANIC);
    }

    #[test]
    fn params_round_trip_and_an_unknown_method_is_refused() {
        let mut p = SmParams::from(&Params::default());
        assert_eq!(p.to_params(), Ok(Params::default()));
        let changed = [
            MethodParams::Spectral(SpectralParams {
                strength: 7.5,
                threshold: 2.5,
                high_band: 0.8,
                alpha: Some(0.12),
                repeats: 3,
                ..SpectralParams::default()
            }),
            MethodParams::Cho(ChoParams {
                strength: 0.1,
                bins: 80,
                ..ChoParams::var()
            }),
            MethodParams::Surface(SurfaceParams {
                wavelength: 0.02,
                max_iterations: 5,
                ..SurfaceParams::default()
            }),
        ];
        for method in METHODS
            .iter()
            .map(|m| m.method.default_params())
            .chain(changed)
        {
            let q = Params {
                bits: 24,
                check_bits: 8,
                memory_budget: 1 << 30,
                method,
            };
            let c = SmParams::from(&q);
            assert_eq!(c.method, q.method.info().c_value);
            assert_eq!(c.to_params(), Ok(q));
        }
        // The header's names are the table's values, appended and never renumbered.
        for (name, method) in [
            (SmMethod::SM_METHOD_SPECTRAL, Method::Spectral),
            (SmMethod::SM_METHOD_CHO_MEAN, Method::ChoMean),
            (SmMethod::SM_METHOD_CHO_VAR, Method::ChoVar),
            (SmMethod::SM_METHOD_SURFACE, Method::Surface),
            (SmMethod::SM_METHOD_SURFACE_SYNC, Method::SurfaceSync),
        ] {
            assert_eq!(name as i32, method.info().c_value);
        }
        assert_eq!(SmParams::from(&Params::surface()).method, 4);
        // An unknown method, or 3 (the decoupled method's, removed): a status, and the
        // outputs untouched.
        let pos = [
            0.0f64, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
        ];
        let idx = [0u32, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3];
        for method in [7, 3] {
            p.method = method;
            let mut bits = [9u8; 64];
            let mut ratios = [-1.0f64; 64];
            let s = unsafe {
                sm_detect(
                    pos.as_ptr(),
                    4,
                    24,
                    idx.as_ptr(),
                    4,
                    b"k".as_ptr(),
                    1,
                    &p,
                    64,
                    bits.as_mut_ptr(),
                    ratios.as_mut_ptr(),
                    std::ptr::null_mut(),
                )
            };
            assert_eq!(s, SM_ERR_INVALID_PARAMETER);
            assert!(bits.iter().all(|&b| b == 9) && ratios.iter().all(|&r| r == -1.0));
        }
    }

    #[test]
    fn the_table_of_methods_is_listed_in_order() {
        assert_eq!(sm_method_count(), METHODS.len());
        for (i, m) in METHODS.iter().enumerate() {
            let mut out = std::mem::MaybeUninit::<SmMethodInfo>::uninit();
            assert_eq!(unsafe { sm_method_info(i, out.as_mut_ptr()) }, SM_OK);
            let out = unsafe { out.assume_init() };
            let name = unsafe { std::ffi::CStr::from_ptr(out.name) };
            assert_eq!(name.to_str().unwrap(), m.name());
            assert_eq!(out.method, m.c_value);
            assert_eq!(out.auto_preset != 0, m.auto_preset == AutoPreset::Ladder);
        }
        let mut untouched = SmMethodInfo {
            name: std::ptr::null(),
            method: -5,
            description: std::ptr::null(),
            auto_preset: 9,
            repeats: 9,
            check_bits: 9,
        };
        assert_eq!(
            unsafe { sm_method_info(METHODS.len(), &mut untouched) },
            SM_ERR_BAD_COUNT
        );
        assert_eq!(untouched.method, -5);
        assert_eq!(
            unsafe { sm_method_info(0, std::ptr::null_mut()) },
            SM_ERR_NULL_POINTER
        );
    }

    #[test]
    fn the_struct_size_is_checked_and_older_layouts_get_defaults() {
        let d = SmParams::from(&Params::default());
        assert_eq!(d.struct_size as usize, size_of::<SmParams>());
        // 0.2 appended the surface-sync method's three fields to 0.1's layout.
        assert_eq!(
            PARAMS_SIZE_0_1 + 3 * size_of::<f64>(),
            size_of::<SmParams>(),
            "0.2 is the current layout"
        );
        // A 0.1 caller's struct: its bytes read, the appended fields at their defaults.
        let mut old = vec![0u8; PARAMS_SIZE_0_1];
        let out = old.as_mut_ptr() as *mut SmParams;
        assert_eq!(
            unsafe { sm_params_default_sized(out, PARAMS_SIZE_0_1) },
            SM_OK
        );
        let back = unsafe { read_sm_params(old.as_ptr() as *const SmParams) }.unwrap();
        assert_eq!(back.sync_margin, SurfaceSyncParams::default().margin);
        assert_eq!(back.sync_filter, SurfaceSyncParams::default().filter);
        assert_eq!(back.bits, 64);
        // Written: exactly the size given, refused for a size no layout has.
        let mut raw = vec![0xA5u8; size_of::<SmParams>() + 32];
        let out = raw.as_mut_ptr() as *mut SmParams;
        let n = size_of::<SmParams>();
        assert_eq!(unsafe { sm_params_default_sized(out, n) }, SM_OK);
        assert!(raw[n..].iter().all(|&b| b == 0xA5));
        assert_eq!(
            unsafe { read_sm_params(raw.as_ptr() as *const SmParams) }.map(|p| p.bits),
            Ok(64)
        );
        for bad in [0, 8, n - 8, n + 8, 1 << 20] {
            let mut raw = vec![0xA5u8; n + 32];
            let out = raw.as_mut_ptr() as *mut SmParams;
            assert_eq!(
                unsafe { sm_params_default_sized(out, bad) },
                SM_ERR_PARAMS_STRUCT
            );
            assert_eq!(
                unsafe { sm_params_auto_sized(5000, 64, out, bad) },
                SM_ERR_PARAMS_STRUCT
            );
            assert!(raw.iter().all(|&b| b == 0xA5));
            let mut p = d;
            p.struct_size = bad as u32;
            assert_eq!(
                unsafe { read_sm_params(&p) }.err(),
                Some(SM_ERR_PARAMS_STRUCT)
            );
        }
        let mut p = d;
        p.reserved = 1;
        assert_eq!(
            unsafe { read_sm_params(&p) }.err(),
            Some(SM_ERR_PARAMS_STRUCT)
        );
        // Older layouts than the current one: cpp-tests/abi_grown.c against a build with
        // the feature abi-grown-test.
        assert!(PARAMS_SIZES.iter().all(|&s| s >= PARAMS_SIZE_0_1));
    }

    #[test]
    fn the_header_constants_are_the_library_values() {
        let header = include_str!("../include/spectralmark.h");
        for (name, value) in [
            ("SM_DEFAULT_CHECK_BITS", SM_DEFAULT_CHECK_BITS),
            (
                "SM_DETECT_ANY_MAX_PAYLOAD_BITS",
                SM_DETECT_ANY_MAX_PAYLOAD_BITS,
            ),
        ] {
            assert!(
                header.contains(&format!("#define {name} {value}\n")),
                "include/spectralmark.h (cbindgen.toml) must define {name} as {value}"
            );
        }
        assert_eq!(SM_DEFAULT_CHECK_BITS, crate::verdict::DEFAULT_CHECK_BITS);
        // Every reading of key-only detection fits the payload buffer it demands.
        let most = crate::key_only_plan()
            .iter()
            .map(|p| p.bits - p.check_bits)
            .max();
        assert_eq!(most, Some(SM_DETECT_ANY_MAX_PAYLOAD_BITS));
    }

    #[test]
    fn the_defaults_refuse_bad_outputs_and_write_nothing() {
        let pos = [
            0.0f64, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
        ];
        let idx = [0u32, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3];
        let key = b"k";
        let mut out = [-7.0f64; 12];
        let (mut method, mut carriers) = (-5i32, 9usize);
        let payload = [1u8; 48];
        let embed = |payload: *const u8, bits: usize, out: *mut f64, m: *mut i32, c: *mut usize| unsafe {
            sm_embed_recommended(
                pos.as_ptr(),
                4,
                24,
                idx.as_ptr(),
                4,
                key.as_ptr(),
                1,
                payload,
                bits,
                out,
                std::ptr::null_mut(),
                m,
                c,
                std::ptr::null_mut(),
            )
        };
        let (o, m, c) = (
            out.as_mut_ptr(),
            &mut method as *mut i32,
            &mut carriers as *mut usize,
        );
        assert_eq!(
            embed(payload.as_ptr(), 48, std::ptr::null_mut(), m, c),
            SM_ERR_NULL_POINTER
        );
        assert_eq!(embed(std::ptr::null(), 48, o, m, c), SM_ERR_NULL_POINTER);
        assert_eq!(embed(payload.as_ptr(), 0, o, m, c), SM_ERR_PAYLOAD_LENGTH);
        let two = [2u8; 4];
        assert_eq!(embed(two.as_ptr(), 4, o, m, c), SM_ERR_INVALID_PARAMETER);
        // A tetrahedron carries nothing: every method is passed over, the first's status.
        assert_eq!(
            embed(payload.as_ptr(), 48, o, m, c),
            SM_ERR_TOO_FEW_VERTICES
        );
        assert!(out.iter().all(|&x| x == -7.0) && method == -5 && carriers == 9);

        let mut bits = [9u8; 64];
        let mut readings = 7usize;
        let mut det = SmDetection {
            verdict: SmVerdict::SM_VERDICT_FOUND,
            check: 5,
            score: -1.0,
            p_score: -1.0,
            p_false: -1.0,
            min_margin: -1.0,
            payload_bits: 999,
        };
        let before = det;
        let r = &mut readings as *mut usize;
        let detect = |cap: usize, b: *mut u8, d: *mut SmDetection| unsafe {
            sm_detect_any(
                pos.as_ptr(),
                4,
                24,
                idx.as_ptr(),
                4,
                key.as_ptr(),
                1,
                cap,
                b,
                d,
                m,
                r,
            )
        };
        let (b, d) = (bits.as_mut_ptr(), &mut det as *mut SmDetection);
        assert_eq!(detect(64, std::ptr::null_mut(), d), SM_ERR_NULL_POINTER);
        assert_eq!(detect(64, b, std::ptr::null_mut()), SM_ERR_NULL_POINTER);
        assert_eq!(detect(0, b, d), SM_ERR_BUFFER_TOO_SMALL);
        assert_eq!(detect(0, std::ptr::null_mut(), d), SM_ERR_BUFFER_TOO_SMALL);
        assert_eq!(detect(63, b, d), SM_ERR_BUFFER_TOO_SMALL);
        assert_eq!(detect(64, b, d), SM_ERR_TOO_FEW_VERTICES);
        assert!(bits.iter().all(|&x| x == 9) && det == before && readings == 7);
    }

    #[test]
    fn every_status_has_a_message() {
        for s in 0..=SM_ERR_PERCEPTUAL_BUDGET as c_int {
            let m = unsafe { std::ffi::CStr::from_ptr(sm_status_message(s)) };
            assert_ne!(m.to_str().unwrap(), "unknown status");
        }
    }
}
