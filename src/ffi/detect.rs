//! Detection: with the key alone (the library's defaults), as a named method, with a verdict.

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

#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn detect_impl<T: Coord>(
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
    // No parameters (ABI major 1; before, the paper's preset, now `sm_params_paper`): with a
    // verdict, detection with the key alone, as `sm_detect_key` of any payload length;
    // `sm_detect`, which gives no verdict, has nothing to read without parameters, and
    // `sm_detect_auto` reads the automatic preset's ladder from the paper's preset as before.
    if params.is_null() && auto.is_none() {
        return match out_detection {
            Some(out) => unsafe {
                detect_key_impl(
                    vertex_positions,
                    vertex_count,
                    vertex_positions_stride,
                    indices,
                    triangle_count,
                    key,
                    key_length,
                    0,
                    bit_count,
                    out_bits,
                    out,
                    std::ptr::null_mut(),
                    std::ptr::null_mut(),
                )
            },
            None => SM_ERR_NULL_POINTER,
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
/// - `params`: the embedding parameters (e.g. `sm_params_paper`'s), required: bits
///   without a verdict are only meaningful for a known method (NULL: SM_ERR_NULL_POINTER; a
///   mark of the library's defaults is read by `sm_detect_verdict` with `params` NULL);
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

/// Blind detection with a verdict: "is this my watermark?". With `params` NULL, with the key
/// alone: the way to read a mark of `sm_embed` with `params` NULL (the library's defaults),
/// exactly `sm_detect_key` for a payload of any length. Else reads `params->bits` bits like
/// `sm_detect` and judges them (`SmDetection`): found when, with `params->check_bits` > 0,
/// the check value of some payload length matches (and a calibrated score is significant);
/// raw mode is never found.
///
/// - mesh arguments and `key` as in `sm_embed`;
/// - `params` NULL: `bit_count` is the length of `out_bits`, at least
///   `SM_DETECT_ANY_MAX_PAYLOAD_BITS` (64), and `out_bits` receives the payload found
///   (`out_detection->payload_bits` bytes, the rest left alone); `out_ratios` is not written
///   (key-only detection reports no soft values);
/// - else `params`, `bit_count`, `out_bits` and `out_ratios` as in `sm_detect` (`out_bits`
///   receives the payload, its check bits, then the zero padding);
/// - `out_detection`: receives the verdict, the check result, the score and the
///   probabilities (with `params` NULL as `sm_detect_key`'s); required.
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

#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn detect_key_impl<T: Coord>(
    vertex_positions: *const T,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    payload_bits: usize,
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
        let longest = match payload_bits {
            0 => SM_DETECT_ANY_MAX_PAYLOAD_BITS,
            l => l,
        };
        if payload_capacity < longest {
            return Err(SM_ERR_BUFFER_TOO_SMALL);
        }
        let mesh = Mesh::new(&input.positions, &input.triangles)?;
        let k = match payload_bits {
            0 => crate::detect_any(&mesh, &key, &Control::default())?,
            l => crate::detect_plan(
                &mesh,
                &key,
                &crate::key_only_plan_of(Some(l)),
                &Control::default(),
            )?,
        };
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
        detect_key_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            0,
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
        detect_key_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            0,
            payload_capacity,
            out_payload,
            out_detection,
            out_method,
            out_readings,
        )
    }
}

/// Blind detection with the key alone, of a payload of `payload_bits` bits when its length is
/// known (the command line's `detect --key K --bits L`, Python's `detect(..., bits=L)`):
/// only the readings of `sm_detect_any` that carry an L-bit payload are made (fewer chances
/// for a wrong key: a smaller `p_false`, and less time); `payload_bits` = 0 reads every
/// length, exactly `sm_detect_any`. A payload longer than `SM_DETECT_ANY_MAX_PAYLOAD_BITS`
/// (64), which `sm_embed` with `params` NULL carries in L + 32 carriers, is read at that
/// count. No method is named: a mark embedded with explicit parameters is read with them
/// (`sm_detect_verdict`).
///
/// - mesh arguments and `key` as in `sm_embed`;
/// - `payload_bits`: the payload's length L, or 0 for any length up to 64;
/// - `payload_capacity`: the length of `out_payload` in bytes, at least L (with L = 0: at
///   least `SM_DETECT_ANY_MAX_PAYLOAD_BITS`), else SM_ERR_BUFFER_TOO_SMALL before any work;
/// - `out_payload`, `out_detection`, `out_method`, `out_readings` as in `sm_detect_any`.
///
/// Returns the statuses of `sm_detect_any`; on failure nothing is written. Thread safe; no
/// memory is retained after return.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_detect_key(
    vertex_positions: *const f64,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    payload_bits: usize,
    payload_capacity: usize,
    out_payload: *mut u8,
    out_detection: *mut SmDetection,
    out_method: *mut i32,
    out_readings: *mut usize,
) -> SmStatus {
    unsafe {
        detect_key_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            payload_bits,
            payload_capacity,
            out_payload,
            out_detection,
            out_method,
            out_readings,
        )
    }
}

/// `sm_detect_key` for single-precision positions (x, y, z as `float`, stride >= 12 bytes).
/// Same arguments, statuses and guarantees.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_detect_key_f32(
    vertex_positions: *const f32,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    key: *const u8,
    key_length: usize,
    payload_bits: usize,
    payload_capacity: usize,
    out_payload: *mut u8,
    out_detection: *mut SmDetection,
    out_method: *mut i32,
    out_readings: *mut usize,
) -> SmStatus {
    unsafe {
        detect_key_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            key,
            key_length,
            payload_bits,
            payload_capacity,
            out_payload,
            out_detection,
            out_method,
            out_readings,
        )
    }
}
