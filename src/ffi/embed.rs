//! Embedding: with the library's defaults, as a named method, within a perceptual budget.

#[allow(unused_imports)]
use super::{params::*, status::*};
#[allow(unused_imports)]
use crate::{
    AutoPreset, ChoParams, Control, Error, METHODS, Mesh, Method, MethodParams, MomentBasis,
    Params, Progress, SpectralParams, Stage, SurfaceParams, SurfaceSyncParams, Verdict,
};
#[allow(unused_imports)]
use std::ffi::{c_char, c_int, c_void};
#[allow(unused_imports)]
use std::panic::{AssertUnwindSafe, catch_unwind};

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

#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn embed_impl<T: Coord>(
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
    // No parameters: the library's defaults, as `sm_embed_recommended` (ABI major 1; before,
    // NULL was the paper's preset, now `sm_params_paper`).
    if params.is_null() {
        return unsafe {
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
                std::ptr::null_mut(),
                std::ptr::null_mut(),
                std::ptr::null_mut(),
            )
        };
    }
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

/// Embeds a payload into a triangle mesh with double-precision positions: with `params` NULL
/// the library's defaults (it chooses the method and adds a 32-bit check value; read back
/// with the key alone by `sm_detect_verdict` with `params` NULL), else exactly the method and
/// parameters given (`sm_params_paper` for the paper's preset).
///
/// - `vertex_positions`: `vertex_count` records, `vertex_positions_stride` bytes apart
///   (>= 24, no alignment required), each starting with x, y, z as `double`, in any unit.
/// - `indices`: `triangle_count` * 3 vertex indices, tightly packed, each < vertex_count.
///   The mesh should be a solid; open meshes are closed virtually for the alignment, and a
///   sheet falls back to surface moments (see `SmMoments.basis`).
/// - `key`: `key_length` (> 0) arbitrary secret bytes; detection needs the same key.
/// - `payload`: `payload_bits` bytes, each 0 or 1. With `params` NULL, 1 to
///   `SM_DETECT_ANY_MAX_PAYLOAD_BITS` (64) bits for detection with the key alone (a longer
///   payload is embedded, and read only as the method `sm_embed_recommended`'s `out_used`
///   names). With `params->check_bits` = c > 0, 1 <= `payload_bits` <= `params->bits` - c:
///   the check value follows the payload and zeros pad the carriers up to `params->bits`
///   (`sm_detect_verdict` finds the payload's length itself); in raw mode (c = 0) exactly
///   `params->bits`. Else SM_ERR_PAYLOAD_LENGTH.
/// - `params`: NULL for the library's defaults: exactly `sm_embed_recommended` (the method
///   chosen, the output read back after mild edits and strengthened where they would erase
///   it; `sm_embed_recommended` also says which method and parameters it used). Else the
///   parameters (`sm_params_paper`: the paper's preset, raw mode, 64 bits), which detection
///   then needs. Library versions before ABI major 1 read NULL as the paper's preset.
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

/// The caller's layout of an optional SmParams output, read from its `struct_size` before
/// any work: `None` for NULL.
pub(super) unsafe fn out_params_size(out: *mut SmParams) -> Result<Option<usize>, SmStatus> {
    if out.is_null() {
        return Ok(None);
    }
    // SAFETY: a non-NULL out pointer points to an SmParams whose struct_size is set.
    let size = unsafe { (out as *const u32).read_unaligned() } as usize;
    params_size(size).map(Some)
}

#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn embed_recommended_impl<T: Coord>(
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
                &Params::recommended(payload_bits.min(crate::MAX_KEY_ONLY_PAYLOAD_BITS)),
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
/// of preference (SM_METHOD_SURFACE_SYNC, the most robust at the lowest distortion and the one
/// whose marks are read from a cropped copy, then SM_METHOD_SURFACE, SM_METHOD_CHO_MEAN,
/// SM_METHOD_SPECTRAL, SM_METHOD_CHO_VAR), each at its defaults with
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
/// (uniform noise of 0.1 %, 9-bit quantisation, 5 smoothing iterations) and four at the
/// levels users meet (noise of 0.3 %, 8-bit quantisation, 10 smoothing iterations,
/// simplification to half the faces); when a mild one erases the mark (on a mesh of fewer
/// than 10,000 vertices: any of them), the same method is embedded at 1.5, then 2 (on such a
/// small mesh then 3) times its default strength, and the first output that survives them is
/// written (`out_used` has the strength used); a small mesh then tries the surface method's
/// longer wavelengths; else the first output that survives the mild edits, else the default
/// strength's. Takes as long as one `sm_embed` plus eight detections when the first method
/// carries the payload and survives, longer when it falls back or is strengthened.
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
/// method's amplitude (the surface methods' margin, Cho's α, the part of the paper method's K
/// above T), turned down from its default to at least 1/64 of it; each candidate is embedded
/// and measured in full (at most 8, after the default's choice). With the surface methods the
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
                &Params::recommended(payload_bits.min(crate::MAX_KEY_ONLY_PAYLOAD_BITS)),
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
