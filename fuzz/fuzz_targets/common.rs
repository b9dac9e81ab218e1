//! The fuzz targets' bodies, shared with the regression tests (tests/hardening.rs replays
//! every input in tests/fuzz-regressions/ through them): a reader of the fuzzer's bytes,
//! hostile numbers, a small solid to perturb, the documented statuses of each exported
//! function, and one function per target.
#![allow(dead_code)]

use spectralmark::ffi::SmStatus::{self, *};
use spectralmark::ffi::{
    SmEmbedReport, SmParams, sm_detect, sm_detect_f32, sm_embed, sm_embed_f32, sm_params_default,
};
use std::sync::OnceLock;

/// Reads values off the fuzzer's bytes; past the end every read is 0.
pub struct Bytes<'a>(pub &'a [u8]);

impl<'a> Bytes<'a> {
    pub fn u8(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }
    pub fn u64(&mut self) -> u64 {
        (self.u32() as u64) | ((self.u32() as u64) << 32)
    }
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    pub fn rest(&mut self) -> &'a [u8] {
        std::mem::take(&mut self.0)
    }

    /// A coordinate: mostly ordinary, often hostile (NaN, infinities, subnormals, 1e±300,
    /// signed zeros, the extremes of f64, raw bit patterns).
    pub fn coord(&mut self) -> f64 {
        match self.u8() {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => f64::from_bits(1 + self.u8() as u64), // subnormal
            4 => f64::MIN_POSITIVE * 0.5,
            5 => 1e-300,
            6 => -1e-300,
            7 => 1e300,
            8 => -1e300,
            9 => f64::MAX,
            10 => f64::MIN,
            11 => -0.0,
            12 => f64::from_bits(self.u64()),
            13 => f64::EPSILON,
            _ => self.u16() as i16 as f64 / 256.0,
        }
    }
}

/// A bumpy ellipsoid (UV sphere, `rings` × `segments`, radii 1, 0.7, 0.5): a solid with a
/// unique aligned frame, small enough to embed and detect in milliseconds.
pub fn solid(rings: usize, segments: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let mut p = vec![[0.0, 0.0, 0.5]];
    for r in 1..rings {
        let th = std::f64::consts::PI * r as f64 / rings as f64;
        for s in 0..segments {
            let ph = 2.0 * std::f64::consts::PI * s as f64 / segments as f64;
            let bump = 1.0 + 0.04 * (3.0 * ph + 2.0 * th).sin() + 0.03 * (5.0 * th).cos();
            p.push([
                bump * th.sin() * ph.cos(),
                bump * 0.7 * th.sin() * ph.sin() + 0.05 * th.cos(),
                bump * 0.5 * th.cos() + 0.04 * (th.sin() * ph.cos()).powi(3),
            ]);
        }
    }
    p.push([0.0, 0.0, -0.5]);
    let last = (p.len() - 1) as u32;
    let at = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as u32;
    let mut t = Vec::new();
    for s in 0..segments {
        t.push([0, at(1, s), at(1, s + 1)]);
        t.push([last, at(rings - 1, s + 1), at(rings - 1, s)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            let (a, b, c, d) = (at(r, s), at(r, s + 1), at(r + 1, s), at(r + 1, s + 1));
            t.push([a, c, b]);
            t.push([b, c, d]);
        }
    }
    (p, t)
}

/// Statuses `sm_embed` / `sm_embed_f32` document (SM_ERR_PANIC is documented too, but it is
/// a bug: the targets fail on it).
pub const EMBED_STATUSES: &[SmStatus] = &[
    SM_OK,
    SM_ERR_NULL_POINTER,
    SM_ERR_BAD_COUNT,
    SM_ERR_EMPTY_MESH,
    SM_ERR_INDEX_OUT_OF_RANGE,
    SM_ERR_NON_FINITE,
    SM_ERR_DEGENERATE,
    SM_ERR_NO_VOLUME,
    SM_ERR_TOO_FEW_VERTICES,
    SM_ERR_CAPACITY,
    SM_ERR_PAYLOAD_LENGTH,
    SM_ERR_EMPTY_KEY,
    SM_ERR_INVALID_PARAMETER,
    SM_ERR_EIGEN_FAILURE,
    SM_ERR_UNSTABLE,
    SM_ERR_MESH_TOO_LARGE,
    SM_ERR_MEMORY_BUDGET,
    SM_ERR_PARAMS_STRUCT,
];

/// Statuses `sm_detect` / `sm_detect_f32` document.
pub const DETECT_STATUSES: &[SmStatus] = &[
    SM_OK,
    SM_ERR_NULL_POINTER,
    SM_ERR_BAD_COUNT,
    SM_ERR_EMPTY_MESH,
    SM_ERR_INDEX_OUT_OF_RANGE,
    SM_ERR_NON_FINITE,
    SM_ERR_DEGENERATE,
    SM_ERR_NO_VOLUME,
    SM_ERR_TOO_FEW_VERTICES,
    SM_ERR_CAPACITY,
    SM_ERR_EMPTY_KEY,
    SM_ERR_INVALID_PARAMETER,
    SM_ERR_EIGEN_FAILURE,
    SM_ERR_BUFFER_TOO_SMALL,
    SM_ERR_MESH_TOO_LARGE,
    SM_ERR_MEMORY_BUDGET,
    SM_ERR_PARAMS_STRUCT,
];

/// Small parameters (a few bits, a few patches) with fuzzed fields, some out of range.
pub fn params(b: &mut Bytes) -> spectralmark::ffi::SmParams {
    let mut p = std::mem::MaybeUninit::uninit();
    let s = unsafe { spectralmark::ffi::sm_params_default(p.as_mut_ptr()) };
    assert_eq!(s, SM_OK);
    let mut p = unsafe { p.assume_init() };
    p.bits = 1 + (b.u8() % 4) as usize;
    p.patches = 2 + (b.u8() % 8) as usize;
    p.layers = 1 + (b.u8() % 2) as usize;
    p.max_iterations = 1 + (b.u8() % 4) as usize;
    p.segment_smoothing = (b.u8() % 4) as usize;
    p.min_patch_vertices = 8 + (b.u8() % 8) as usize;
    let flags = b.u8();
    if flags & 1 != 0 {
        // 0, 1, 2, 4 and 5 are the methods; 3 (the removed decoupled method's) and 6 are
        // refused.
        p.method = (b.u8() % 7) as i32;
    }
    if flags & 2 != 0 {
        p.alpha = b.coord();
    }
    if flags & 4 != 0 {
        p.strength = b.coord();
        p.threshold = b.coord();
    }
    if flags & 8 != 0 {
        p.high_band = b.coord();
        p.min_piece_fraction = b.coord();
    }
    if flags & 16 != 0 {
        p.memory_budget = (b.u32() as usize) << (b.u8() % 16);
    }
    if flags & 32 != 0 {
        p.bits = b.u16() as usize;
        p.patches = b.u16() as usize;
        p.layers = b.u8() as usize;
    }
    if flags & 64 != 0 {
        p.cho_bins = b.u8() as usize;
        p.cho_strength = b.coord();
    }
    if flags & 128 != 0 {
        p.surface_wavelength = b.coord();
        p.surface_filter = b.coord();
        p.surface_margin = b.coord();
    }
    // Read last, so that older inputs (0 past their end) keep their meaning: a struct not
    // filled by sm_params_default, or from another header (SM_ERR_PARAMS_STRUCT).
    let abi = b.u8();
    if abi & 1 != 0 {
        p.struct_size = b.u32();
    }
    if abi & 2 != 0 {
        p.reserved = b.u32();
    }
    if abi & 4 != 0 {
        p.sync_wavelength = b.coord();
        p.sync_filter = b.coord();
        p.sync_margin = b.coord();
    }
    p
}

/// A mesh from the bytes: either raw (vertex and index values straight from the fuzzer) or
/// the small solid with fuzzed edits (hostile coordinates, bad or repeated indices,
/// duplicated triangles).
pub fn mesh(b: &mut Bytes) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    if b.u8() % 2 == 0 {
        let nv = (b.u8() % 64) as usize;
        let nt = (b.u8() % 96) as usize;
        let p = (0..nv).map(|_| [b.coord(), b.coord(), b.coord()]).collect();
        let t = (0..nt)
            .map(|_| {
                [0; 3].map(|_| match b.u8() {
                    255 => b.u32(),
                    x => x as u32 % (nv as u32 + 1),
                })
            })
            .collect();
        (p, t)
    } else {
        let (rings, segments) = (4 + (b.u8() % 12) as usize, 4 + (b.u8() % 16) as usize);
        let (mut p, mut t) = solid(rings, segments);
        let edits = b.u8() % 8;
        for _ in 0..edits {
            match b.u8() % 5 {
                0 => {
                    let i = b.u16() as usize % p.len();
                    p[i][b.u8() as usize % 3] = b.coord();
                }
                1 => {
                    let i = b.u16() as usize % t.len();
                    t[i][b.u8() as usize % 3] = b.u32() % (p.len() as u32 + 2);
                }
                2 => {
                    let i = b.u16() as usize % t.len();
                    let tri = t[i];
                    t.push(tri);
                }
                3 => {
                    let i = b.u16() as usize % t.len();
                    t[i] = [t[i][0]; 3];
                }
                _ => {
                    let i = b.u16() as usize % p.len();
                    let k = b.u16() as usize % p.len();
                    p[i] = p[k];
                }
            }
        }
        (p, t)
    }
}

/// One parser on arbitrary bytes. Asserts: no panic; on success every triangle index is in
/// range, and rewriting the file with its own positions and parsing that again gives the same
/// positions (bit for bit; NaN as NaN) and the same triangles.
pub fn parse_and_rewrite(kind: spectralmark::formats::Kind, data: &[u8]) {
    let Ok(f) = spectralmark::formats::parse(kind, data) else {
        return;
    };
    let n = f.positions.len();
    assert!(
        f.triangles.iter().flatten().all(|&i| (i as usize) < n),
        "index out of range"
    );
    let Ok(bytes) = f.rewrite(&f.positions) else {
        return;
    };
    let g = spectralmark::formats::parse(kind, &bytes).expect("a rewritten file parses");
    let same = |a: &[[f64; 3]], b: &[[f64; 3]]| {
        a.len() == b.len()
            && a.iter()
                .flatten()
                .zip(b.iter().flatten())
                .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
    };
    if kind == spectralmark::formats::Kind::Stl && f.positions.iter().flatten().any(|x| x.is_nan())
    {
        return; // NaN payloads are not kept by text STL, so corners may weld differently
    }
    assert!(
        same(&f.positions, &g.positions),
        "positions changed by a rewrite"
    );
    assert_eq!(f.triangles, g.triangles, "triangles changed by a rewrite");
    assert_eq!(f.polygons, g.polygons);
}

fn embed_run<T: Copy + PartialEq + std::fmt::Debug>(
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
        assert!(
            bytes(&input) == bytes(&original),
            "input changed on failure"
        );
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
        // +inf is a patch whose high band is flat (λ3 = 0, ratio λ1/λ3 infinite): no NaN.
        assert!(report.min_margin >= 1.0, "{report:?}");
        // NULL params: the library's defaults, which choose their carriers.
        if !params_ptr.is_null() {
            assert_eq!(report.bits, params.bits);
        }
        assert!(report.capacity >= report.bits && report.converged <= 1);
    }
}

/// The bytes of a buffer: NaN compares unequal to itself, its bits do not.
fn bytes<T>(v: &[T]) -> &[u8] {
    unsafe { std::slice::from_raw_parts(v.as_ptr() as *const u8, std::mem::size_of_val(v)) }
}

/// `sm_embed` and `sm_embed_f32` on arbitrary buffers: hostile coordinates, bad indices,
/// strides, NULL pointers, huge counts, fuzzed parameters, in-place output. Asserts: no
/// panic escapes (SM_ERR_PANIC is a failure too), every status is one the function documents,
/// outputs are untouched on failure, and on success every output coordinate is finite and the
/// report is sane.
pub fn ffi_embed(data: &[u8]) {
    let mut b = Bytes(data);
    let f32_variant = b.u8() & 1 != 0;
    let (p, t) = mesh(&mut b);
    if f32_variant {
        embed_run(&mut b, &p, &t, |x| x as f32, f32::is_finite, sm_embed_f32);
    } else {
        embed_run(&mut b, &p, &t, |x| x, f64::is_finite, sm_embed);
    }
}

/// `sm_detect` and `sm_detect_f32` on arbitrary buffers (as ffi_embed), with fuzzed output
/// lengths and optional outputs. Asserts: no panic escapes, every status is documented,
/// outputs untouched on failure; on success exactly `bits` bytes of 0/1 and finite ratios
/// are written, the rest of the buffers is left alone, and the margin is finite and >= 1.
pub fn ffi_detect(data: &[u8]) {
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
}

const PERTURBED_KEY: &[u8] = b"fuzz key";
const PAYLOAD: [bool; 4] = [true, false, false, true];

fn perturbed_params() -> SmParams {
    let mut p = std::mem::MaybeUninit::uninit();
    assert_eq!(unsafe { sm_params_default(p.as_mut_ptr()) }, SM_OK);
    let mut p = unsafe { p.assume_init() };
    p.bits = 4;
    p.patches = 8;
    p
}

struct Marked {
    positions: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
}

fn marked() -> &'static Marked {
    static M: OnceLock<Marked> = OnceLock::new();
    M.get_or_init(|| {
        let (p, t) = solid(16, 24);
        let mesh = spectralmark::Mesh::new(&p, &t).expect("a valid solid");
        let params = spectralmark::Params {
            bits: 4,
            method: spectralmark::SpectralParams {
                patches: 8,
                ..Default::default()
            }
            .into(),
            ..Default::default()
        };
        let e = spectralmark::embed(&mesh, PERTURBED_KEY, &PAYLOAD, &params)
            .expect("embedding the solid");
        Marked {
            positions: e.positions,
            triangles: t,
        }
    })
}

fn rotation(a: f64, b: f64, c: f64) -> [[f64; 3]; 3] {
    let (sa, ca, sb, cb, sc, cc) = (a.sin(), a.cos(), b.sin(), b.cos(), c.sin(), c.cos());
    [
        [ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc],
        [sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc],
        [-sb, cb * sc, cb * cc],
    ]
}

/// Blind detection on randomly perturbed watermarked meshes. A small solid is watermarked once
/// (4 bits in 8 patches); each input then applies a sequence of edits (similarity transforms,
/// noise, hostile coordinates, bad indices, dropped or flipped triangles, re-ordered
/// triangles) and calls `sm_detect`. Asserts: no panic escapes, every status is documented,
/// outputs untouched on failure, bits 0/1 and no NaN ratio or margin on success, and, when
/// the only edits were similarity transforms, the payload reads back exactly.
pub fn detect_perturbed(data: &[u8]) {
    let m = marked();
    let mut b = Bytes(data);
    let mut p = m.positions.clone();
    let mut t = m.triangles.clone();
    let mut benign = true;
    let mut seed = 0x9e3779b97f4a7c15u64;
    let steps = b.u8() % 6;
    for _ in 0..steps {
        match b.u8() % 8 {
            0 | 1 => {
                let angle = |x: u16| x as f64 / 65536.0 * std::f64::consts::TAU;
                let r = rotation(angle(b.u16()), angle(b.u16()), angle(b.u16()));
                let s = 2f64.powf((b.u8() as i8) as f64 / 32.0);
                let tr = [0; 3].map(|_| (b.u16() as i16) as f64 / 100.0);
                for q in &mut p {
                    let v = *q;
                    for i in 0..3 {
                        q[i] = s * (r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2]) + tr[i];
                    }
                }
            }
            2 => {
                benign = false;
                let amp = 10f64.powi(-((b.u8() % 8) as i32) - 2);
                seed ^= b.u32() as u64;
                for q in &mut p {
                    for c in q.iter_mut() {
                        seed = seed
                            .wrapping_mul(6364136223846793005)
                            .wrapping_add(1442695040888963407);
                        *c += amp * ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
                    }
                }
            }
            3 => {
                benign = false;
                let i = b.u16() as usize % p.len();
                p[i][b.u8() as usize % 3] = b.coord();
            }
            4 => {
                benign = false;
                let i = b.u16() as usize % t.len();
                t[i][b.u8() as usize % 3] = match b.u8() {
                    255 => b.u32(),
                    x => x as u32 % (p.len() as u32 + 1),
                };
            }
            5 => {
                benign = false;
                let keep = 1 + b.u16() as usize % t.len();
                t.truncate(keep);
            }
            6 => {
                benign = false;
                let i = b.u16() as usize % t.len();
                t[i].swap(0, 1);
            }
            _ => {
                benign = false;
                let k = b.u16() as usize % t.len();
                t.rotate_left(k);
            }
        }
    }
    let flat: Vec<f64> = p.iter().flatten().copied().collect();
    let idx: Vec<u32> = t.iter().flatten().copied().collect();
    let params = perturbed_params();
    let mut bits = [9u8; 4];
    let mut ratios = [-1.0f64; 4];
    let mut margin = -1.0f64;
    let s = unsafe {
        sm_detect(
            flat.as_ptr(),
            p.len(),
            24,
            idx.as_ptr(),
            t.len(),
            PERTURBED_KEY.as_ptr(),
            PERTURBED_KEY.len(),
            &params as *const SmParams,
            4,
            bits.as_mut_ptr(),
            ratios.as_mut_ptr(),
            &mut margin,
        )
    };
    assert_ne!(s, SM_ERR_PANIC, "a panic was caught");
    assert!(DETECT_STATUSES.contains(&s), "undocumented status {s:?}");
    if s != SM_OK {
        assert!(!benign, "a similarity transform made detection fail: {s:?}");
        assert_eq!(
            (bits, ratios, margin),
            ([9; 4], [-1.0; 4], -1.0),
            "written on failure"
        );
        return;
    }
    assert!(bits.iter().all(|&x| x <= 1));
    assert!(
        ratios.iter().all(|r| !r.is_nan() && *r >= 0.0),
        "{ratios:?}"
    );
    assert!(!margin.is_nan() && margin >= 1.0, "margin {margin}");
    if benign {
        let read: Vec<bool> = bits.iter().map(|&x| x == 1).collect();
        assert_eq!(
            read, PAYLOAD,
            "bits lost under a similarity transform (ratios {ratios:?})"
        );
    }
}

/// A GLB whose BIN chunk is `draco` and whose one primitive is that Draco mesh, its POSITION
/// accessor of `count` elements.
pub fn draco_glb(draco: &[u8], count: usize) -> Vec<u8> {
    let json = format!(
        "{{\"asset\":{{\"version\":\"2.0\"}},\"extensionsUsed\":[\"KHR_draco_mesh_compression\"],\
         \"extensionsRequired\":[\"KHR_draco_mesh_compression\"],\
         \"accessors\":[{{\"type\":\"VEC3\",\"componentType\":5126,\"count\":{count}}}],\
         \"bufferViews\":[{{\"buffer\":0,\"byteOffset\":0,\"byteLength\":{}}}],\
         \"buffers\":[{{\"byteLength\":{}}}],\
         \"meshes\":[{{\"primitives\":[{{\"attributes\":{{\"POSITION\":0}},\"mode\":4,\
         \"extensions\":{{\"KHR_draco_mesh_compression\":{{\"bufferView\":0,\"attributes\":{{\"POSITION\":0}}}}}}}}]}}],\
         \"nodes\":[{{\"mesh\":0}}],\"scenes\":[{{\"nodes\":[0]}}],\"scene\":0}}",
        draco.len(),
        draco.len()
    );
    let mut j = json.into_bytes();
    j.resize(j.len().div_ceil(4) * 4, b' ');
    let mut b = draco.to_vec();
    b.resize(b.len().div_ceil(4) * 4, 0);
    let mut out = b"glTF".to_vec();
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((28 + j.len() + b.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

/// The decode_draco target: `data` as a GLB's Draco stream, read, moved, re-encoded, read again.
pub fn decode_draco(data: &[u8]) {
    use spectralmark::formats::{Kind, parse};
    if data.is_empty() {
        return;
    }
    // The accessor's count must be the decoded point count: a first reading says it.
    let file = match parse(Kind::Glb, &draco_glb(data, 0)) {
        Ok(f) => f,
        Err(e) => {
            let Some(n) = e
                .split("decodes to ")
                .nth(1)
                .and_then(|r| r.split(' ').next())
                .and_then(|n| n.parse::<usize>().ok())
            else {
                return;
            };
            match parse(Kind::Glb, &draco_glb(data, n)) {
                Ok(f) => f,
                Err(_) => return,
            }
        }
    };
    let (points, faces) = (file.positions.len(), file.triangles.len());
    // Every position moved by the same step: points that share a stored position move
    // together, as the embedding moves welded duplicates.
    let moved: Vec<[f64; 3]> = file
        .positions
        .iter()
        .map(|p| [p[0] + 1e-3, p[1], p[2] - 1e-3])
        .collect();
    let Ok((held, _)) = file.as_written(&moved) else {
        return;
    };
    assert_eq!(held.len(), points);
    let Ok(out) = file.rewrite(&moved) else {
        return;
    };
    let again = parse(Kind::Glb, &out).expect("the rewritten file reads");
    assert_eq!(
        (again.positions.len(), again.triangles.len()),
        (points, faces)
    );
}
