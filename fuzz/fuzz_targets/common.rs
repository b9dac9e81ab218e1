//! Shared by the fuzz targets: a reader of the fuzzer's bytes, hostile numbers, a small solid
//! to perturb, and the documented statuses of each exported function.
#![allow(dead_code)]

use spectralmark::ffi::SmStatus::{self, *};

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
        p.method = (b.u8() % 4) as i32; // 3 is unknown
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
