//! Blind detection on randomly perturbed watermarked meshes. A small solid is watermarked once
//! (4 bits in 8 patches); each input then applies a sequence of edits (similarity transforms,
//! noise, hostile coordinates, bad indices, dropped or flipped triangles, re-ordered
//! triangles) and calls `sm_detect`. Asserts: no panic escapes, every status is documented,
//! outputs untouched on failure, bits 0/1 and no NaN ratio or margin on success, and, when
//! the only edits were similarity transforms, the payload reads back exactly.
#![no_main]

#[path = "common.rs"]
mod common;

use common::*;
use spectralmark::ffi::{SmParams, SmStatus::*, sm_detect, sm_params_default};
use std::sync::OnceLock;

const KEY: &[u8] = b"fuzz key";
const PAYLOAD: [bool; 4] = [true, false, false, true];

fn params() -> SmParams {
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
            patches: 8,
            ..Default::default()
        };
        let e = spectralmark::embed(&mesh, KEY, &PAYLOAD, &params).expect("embedding the solid");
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

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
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
    let params = params();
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
            KEY.as_ptr(),
            KEY.len(),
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
});
