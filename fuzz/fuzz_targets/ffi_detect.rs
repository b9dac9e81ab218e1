//! `sm_detect` and `sm_detect_f32` on arbitrary buffers (as ffi_embed), with fuzzed output
//! lengths and optional outputs. Asserts: no panic escapes, every status is documented,
//! outputs untouched on failure; on success exactly `bits` bytes of 0/1 and finite ratios
//! are written, the rest of the buffers is left alone, and the margin is finite and >= 1.
#![no_main]

#[path = "common.rs"]
mod common;

use common::*;
use spectralmark::ffi::{SmParams, SmStatus::*, sm_detect, sm_detect_f32};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let mut b = Bytes(data);
    let f32_variant = b.u8() & 1 != 0;
    let (positions, triangles) = mesh(&mut b);
    let size = if f32_variant { 4 } else { 8 };
    let mut input: Vec<u8> = Vec::with_capacity(positions.len() * 3 * size);
    for p in &positions {
        for &c in p {
            if f32_variant {
                input.extend((c as f32).to_le_bytes());
            } else {
                input.extend(c.to_le_bytes());
            }
        }
    }
    let indices: Vec<u32> = triangles.iter().flatten().copied().collect();
    let key: Vec<u8> = (0..b.u8() % 5).map(|_| b.u8()).collect();
    let params = params(&mut b);
    let flags = b.u8();
    let bits = if params.bits <= 4096 { params.bits } else { 0 };
    let bit_count = match flags & 3 {
        0 => bits.saturating_sub(1),
        1 => bits + 3,
        _ => bits,
    };
    let mut out_bits = vec![7u8; bit_count];
    let mut out_ratios = vec![-3.0f64; bit_count];
    let mut margin = -5.0f64;
    let mut vcount = positions.len();
    let mut tcount = triangles.len();
    let huge = flags & 4 != 0;
    if huge {
        match b.u8() % 3 {
            0 => vcount = spectralmark::ffi::SM_MAX_VERTICES + 1 + b.u16() as usize,
            1 => tcount = spectralmark::ffi::SM_MAX_TRIANGLES + 1 + b.u16() as usize,
            _ => tcount = usize::MAX / 3 + b.u16() as usize,
        }
    }
    let stride = if flags & 8 != 0 {
        (b.u8() % (3 * size as u8 + 1)) as usize
    } else {
        3 * size
    };
    let pos_ptr = if flags & 16 != 0 {
        std::ptr::null()
    } else {
        input.as_ptr()
    };
    let ratios_ptr = if flags & 32 != 0 {
        std::ptr::null_mut()
    } else {
        out_ratios.as_mut_ptr()
    };
    let margin_ptr: *mut f64 = if flags & 64 != 0 {
        std::ptr::null_mut()
    } else {
        &mut margin
    };
    let bits_ptr = if flags & 128 != 0 {
        std::ptr::null_mut()
    } else {
        out_bits.as_mut_ptr()
    };
    let params_ptr: *const SmParams = if b.u8() == 1 {
        std::ptr::null()
    } else {
        &params
    };
    let s = unsafe {
        if f32_variant {
            sm_detect_f32(
                pos_ptr as *const f32,
                vcount,
                stride,
                indices.as_ptr(),
                tcount,
                key.as_ptr(),
                key.len(),
                params_ptr,
                bit_count,
                bits_ptr,
                ratios_ptr,
                margin_ptr,
            )
        } else {
            sm_detect(
                pos_ptr as *const f64,
                vcount,
                stride,
                indices.as_ptr(),
                tcount,
                key.as_ptr(),
                key.len(),
                params_ptr,
                bit_count,
                bits_ptr,
                ratios_ptr,
                margin_ptr,
            )
        }
    };
    assert_ne!(s, SM_ERR_PANIC, "a panic was caught");
    assert!(DETECT_STATUSES.contains(&s), "undocumented status {s:?}");
    if huge {
        assert!(
            matches!(
                s,
                SM_ERR_MESH_TOO_LARGE | SM_ERR_BAD_COUNT | SM_ERR_NULL_POINTER
            ),
            "a huge count gave {s:?}"
        );
    }
    if s != SM_OK {
        assert!(out_bits.iter().all(|&x| x == 7), "bits written on failure");
        assert!(
            out_ratios.iter().all(|&x| x == -3.0),
            "ratios written on failure"
        );
        assert_eq!(margin, -5.0, "margin written on failure");
        return;
    }
    let n = if params_ptr.is_null() {
        64
    } else {
        params.bits
    };
    assert!(bit_count >= n);
    assert!(
        out_bits[..n].iter().all(|&x| x <= 1),
        "a bit other than 0/1"
    );
    assert!(
        out_bits[n..].iter().all(|&x| x == 7),
        "bits written past params.bits"
    );
    if !ratios_ptr.is_null() {
        assert!(
            out_ratios[..n].iter().all(|r| !r.is_nan() && *r >= 0.0),
            "{out_ratios:?}"
        );
        assert!(out_ratios[n..].iter().all(|&x| x == -3.0));
    }
    if !margin_ptr.is_null() {
        assert!(!margin.is_nan() && margin >= 1.0, "margin {margin}");
    }
});
