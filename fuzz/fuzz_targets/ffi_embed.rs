//! `sm_embed` and `sm_embed_f32` on arbitrary buffers: hostile coordinates, bad indices,
//! strides, NULL pointers, huge counts, fuzzed parameters, in-place output. Asserts: no
//! panic escapes (SM_ERR_PANIC is a failure too), every status is one the function documents,
//! outputs are untouched on failure, and on success every output coordinate is finite and the
//! report is sane.
#![no_main]

#[path = "common.rs"]
mod common;

use common::*;
use spectralmark::ffi::{SmEmbedReport, SmStatus::*, sm_embed, sm_embed_f32};

fn run<T: Copy + PartialEq + std::fmt::Debug>(
    b: &mut Bytes,
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    conv: fn(f64) -> T,
    finite: fn(T) -> bool,
    f: unsafe extern "C" fn(
        *const T,
        usize,
        usize,
        *const u32,
        usize,
        *const u8,
        usize,
        *const u8,
        usize,
        *const spectralmark::ffi::SmParams,
        *mut T,
        *mut SmEmbedReport,
    ) -> spectralmark::ffi::SmStatus,
) {
    let size = std::mem::size_of::<T>();
    // Records of 3 coordinates plus 0-2 extra elements (other vertex attributes).
    let extra = (b.u8() % 3) as usize;
    let per = 3 + extra;
    let sentinel = conv(-7.25);
    let mut input: Vec<T> = vec![sentinel; positions.len() * per];
    for (i, p) in positions.iter().enumerate() {
        for k in 0..3 {
            input[i * per + k] = conv(p[k]);
        }
    }
    let indices: Vec<u32> = triangles.iter().flatten().copied().collect();
    let key: Vec<u8> = (0..b.u8() % 5).map(|_| b.u8()).collect();
    let params = params(b);
    let bits = match b.u8() {
        0 => params.bits.wrapping_add(1),
        _ => params.bits.min(64),
    };
    let payload: Vec<u8> = (0..bits)
        .map(|_| match b.u8() {
            255 => 2,
            x => x & 1,
        })
        .collect();
    let flags = b.u8();
    let in_place = flags & 1 != 0;
    let mut out: Vec<T> = vec![conv(3.5); input.len()];
    let mut report = SmEmbedReport {
        bits: 77,
        patches_used: 77,
        capacity: 77,
        iterations: 77,
        min_margin: -1.0,
        converged: 9,
    };
    let untouched_report = report;
    let mut vcount = positions.len();
    let mut tcount = triangles.len();
    let mut huge = false;
    if flags & 2 != 0 {
        // A count far beyond the buffer: must be refused before any read.
        huge = true;
        match b.u8() % 3 {
            0 => vcount = spectralmark::ffi::SM_MAX_VERTICES + 1 + b.u16() as usize,
            1 => tcount = spectralmark::ffi::SM_MAX_TRIANGLES + 1 + b.u16() as usize,
            _ => vcount = usize::MAX / (b.u8() as usize + 1),
        }
    }
    let stride = match flags & 4 != 0 {
        true => (b.u8() % 64) as usize, // often too small
        false => per * size,
    };
    let bad_stride = stride != per * size;
    let original = input.clone();
    let pos_ptr = if flags & 8 != 0 {
        std::ptr::null()
    } else {
        input.as_ptr()
    };
    let idx_ptr = if flags & 16 != 0 {
        std::ptr::null()
    } else {
        indices.as_ptr()
    };
    let key_ptr = if flags & 32 != 0 {
        std::ptr::null()
    } else {
        key.as_ptr()
    };
    let params_ptr = if flags & 64 != 0 {
        std::ptr::null()
    } else {
        &params
    };
    let out_ptr = if in_place {
        input.as_mut_ptr()
    } else {
        out.as_mut_ptr()
    };
    let report_ptr: *mut SmEmbedReport = if flags & 128 != 0 {
        std::ptr::null_mut()
    } else {
        &mut report
    };
    if bad_stride && stride > per * size && vcount > 0 && !huge {
        // A larger stride than the buffer's would read past it: not a valid call.
        return;
    }
    let s = unsafe {
        f(
            pos_ptr,
            vcount,
            stride,
            idx_ptr,
            tcount,
            key_ptr,
            key.len(),
            payload.as_ptr(),
            payload.len(),
            params_ptr,
            out_ptr,
            report_ptr,
        )
    };
    assert_ne!(s, SM_ERR_PANIC, "a panic was caught");
    assert!(EMBED_STATUSES.contains(&s), "undocumented status {s:?}");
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
        assert!(bytes(&input) == bytes(&original), "input changed on failure");
        assert!(
            out.iter().all(|&x| x == conv(3.5)),
            "output written on failure"
        );
        assert_eq!(report, untouched_report, "report written on failure");
        return;
    }
    let written = if in_place { &input } else { &out };
    if bad_stride {
        return; // records overlap or leave gaps: only the status and the report are checked
    }
    for i in 0..positions.len() {
        for k in 0..per {
            let x = written[i * per + k];
            if k < 3 {
                assert!(finite(x), "non-finite output coordinate {x:?}");
            } else if in_place {
                assert_eq!(x, sentinel, "bytes between records changed");
            } else {
                assert_eq!(x, conv(3.5), "bytes between records changed");
            }
        }
    }
    if !report_ptr.is_null() {
        assert!(
            report.min_margin > 1.0 && report.min_margin.is_finite(),
            "{report:?}"
        );
        assert_eq!(report.bits, params.bits);
        assert!(report.capacity >= report.bits && report.converged <= 1);
    }
}

/// The bytes of a buffer: NaN compares unequal to itself, its bits do not.
fn bytes<T>(v: &[T]) -> &[u8] {
    unsafe { std::slice::from_raw_parts(v.as_ptr() as *const u8, std::mem::size_of_val(v)) }
}

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let mut b = Bytes(data);
    let f32_variant = b.u8() & 1 != 0;
    let (p, t) = mesh(&mut b);
    if f32_variant {
        run(&mut b, &p, &t, |x| x as f32, f32::is_finite, sm_embed_f32);
    } else {
        run(&mut b, &p, &t, |x| x, f64::is_finite, sm_embed);
    }
});
