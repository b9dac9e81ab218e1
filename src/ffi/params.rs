//! `SmParams`, its versioned layouts, the method table and the presets.

#[allow(unused_imports)]
use super::status::*;
#[allow(unused_imports)]
use crate::{
    AutoPreset, ChoParams, Control, Error, METHODS, Mesh, Method, MethodParams, MomentBasis,
    Params, Progress, SpectralParams, Stage, SurfaceParams, SurfaceSyncParams, Verdict,
};
#[allow(unused_imports)]
use std::ffi::{c_char, c_int, c_void};
#[allow(unused_imports)]
use std::panic::{AssertUnwindSafe, catch_unwind};

/// Parameters of the method, shared by embedding and detection: both must use the same
/// values. Obtain the paper's preset from `sm_params_paper` (its older name:
/// `sm_params_default`), then change fields; `sm_embed` without an SmParams (NULL) uses the
/// library's defaults instead.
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
pub(super) fn lib_params(p: SmParams) -> LibParams {
    p
}

#[cfg(not(feature = "abi-grown-test"))]
pub(super) fn check_lib_params(p: LibParams) -> Result<SmParams, SmStatus> {
    Ok(p)
}

#[cfg(feature = "abi-grown-test")]
#[repr(C)]
#[derive(Clone, Copy)]
pub(super) struct LibParams {
    base: SmParams,
    grown_test_field: f64,
}

#[cfg(feature = "abi-grown-test")]
pub(super) fn lib_params(p: SmParams) -> LibParams {
    LibParams {
        base: p,
        grown_test_field: 1.0,
    }
}

#[cfg(feature = "abi-grown-test")]
pub(super) fn check_lib_params(p: LibParams) -> Result<SmParams, SmStatus> {
    if p.grown_test_field > 0.0 && p.grown_test_field <= 2.0 {
        Ok(p.base)
    } else {
        Err(SM_ERR_INVALID_PARAMETER)
    }
}

/// Size of the first versioned layout of `SmParams` (release 0.1): up to and including
/// `progress_user_data`. The unversioned layouts before it (with the `decoupled_*` fields,
/// removed with that method) had no `struct_size` and are not accepted.
pub(super) const PARAMS_SIZE_0_1: usize = (std::mem::offset_of!(SmParams, progress_user_data)
    + size_of::<*mut c_void>())
.next_multiple_of(align_of::<SmParams>());

/// Every `struct_size` accepted: the sizes of the released layouts, oldest first (0.1; 0.2,
/// this header's, which appended the `sync_*` fields), and the library's own (the same as
/// the header's except in the grown-struct test build). A release that appends fields adds
/// its header's size here.
pub(super) const PARAMS_SIZES: [usize; 3] = [
    PARAMS_SIZE_0_1,
    size_of::<SmParams>(),
    size_of::<LibParams>(),
];

/// The struct size that `sm_params_default_sized` and friends accept, or the status.
pub(super) fn params_size(size: usize) -> Result<usize, SmStatus> {
    if PARAMS_SIZES.contains(&size) {
        Ok(size)
    } else {
        Err(SM_ERR_PARAMS_STRUCT)
    }
}

/// Reads a caller's SmParams of any accepted layout: its `struct_size` bytes over the
/// defaults, so that the fields an older layout lacks keep their default values.
pub(super) unsafe fn read_sm_params(params: *const SmParams) -> Result<SmParams, SmStatus> {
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
pub(super) unsafe fn write_sm_params(out: *mut SmParams, size: usize, mut value: SmParams) {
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
pub(super) struct CProgress(
    pub(super) unsafe extern "C" fn(*mut c_void, *const SmProgress) -> c_int,
    pub(super) *mut c_void,
);
// SAFETY: the library calls the callback serialised (one call at a time, `Control` holds a
// lock around it), which is the contract documented on `SmParams.progress`; the user data
// pointer is only passed back to the callback.
unsafe impl Sync for CProgress {}

impl CProgress {
    pub(super) fn report(&self, p: &Progress) -> bool {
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
pub(super) unsafe fn read_progress(params: *const SmParams) -> Option<CProgress> {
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
    /// Beyond the paper, the one that survives cropping: every bit one plane wave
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
    pub(super) fn write(&mut self, p: &Params) {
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

    pub(super) fn to_params(&self) -> Result<Params, SmStatus> {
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
                search_from: 0,
                masking: 0.0,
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

pub(super) unsafe fn read_params(params: *const SmParams) -> Result<Params, SmStatus> {
    if params.is_null() {
        Ok(Params::default())
    } else {
        // SAFETY: a non-NULL params pointer points to an SmParams of its `struct_size`.
        unsafe { read_sm_params(params) }?.to_params()
    }
}

/// What the header's macros `sm_params_paper(out)` and `sm_params_default(out)` call, with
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
