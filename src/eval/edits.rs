//! The edits a mark should survive, always built (the library's own robustness check,
//! `crate::embed_recommended`, reads its output after them; the bench's attacks,
//! `eval::attacks`, re-export them): uniform noise, umbrella smoothing, coordinate
//! quantisation and simplification of the benchmark of Wang, Lavoué, Denis, Baskurt, He
//! (SMI 2010). Each is a pure function of its inputs and seed: the same inputs give
//! bit-identical outputs.

use rand_chacha::ChaCha20Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

type Positions = Vec<[f64; 3]>;
type Triangles = Vec<[u32; 3]>;

/// λ of the benchmark's smoothing levels.
pub const SMOOTH_LAMBDA: f64 = 0.1;

pub(crate) fn rng(seed: u64, label: u64) -> ChaCha20Rng {
    ChaCha20Rng::seed_from_u64(seed ^ label.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

pub(crate) fn uniform(r: &mut ChaCha20Rng) -> f64 {
    (r.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// Mean of the vertex positions.
pub fn centroid(pos: &[[f64; 3]]) -> [f64; 3] {
    let mut s = [0.0; 3];
    for p in pos {
        for k in 0..3 {
            s[k] += p[k];
        }
    }
    s.map(|x| x / pos.len().max(1) as f64)
}

/// Mean distance from the vertices to their centroid: the unit of the noise levels.
pub fn mean_centroid_distance(pos: &[[f64; 3]]) -> f64 {
    let c = centroid(pos);
    pos.iter().map(|p| dist(*p, c)).sum::<f64>() / pos.len().max(1) as f64
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Additive noise, uniform in [-a, a] per coordinate, a = `fraction` × mean distance to the
/// centroid.
pub fn noise(pos: &[[f64; 3]], fraction: f64, seed: u64) -> Positions {
    let a = fraction * mean_centroid_distance(pos);
    let mut r = rng(seed, 1);
    pos.iter()
        .map(|p| p.map(|x| x + a * (2.0 * uniform(&mut r) - 1.0)))
        .collect()
}

/// Sorted, deduplicated neighbours of every vertex (compressed rows).
fn neighbours(n: usize, tris: &[[u32; 3]]) -> (Vec<usize>, Vec<u32>) {
    let mut rows: Vec<Vec<u32>> = vec![Vec::new(); n];
    for t in tris {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if a != b {
                rows[a as usize].push(b);
                rows[b as usize].push(a);
            }
        }
    }
    let mut offsets = Vec::with_capacity(n + 1);
    let mut items = Vec::new();
    offsets.push(0);
    for mut r in rows {
        r.sort_unstable();
        r.dedup();
        items.extend_from_slice(&r);
        offsets.push(items.len());
    }
    (offsets, items)
}

/// Uniform (umbrella) Laplacian smoothing: v += λ (mean of neighbours − v), Jacobi-style
/// (every step reads the previous positions). Isolated vertices stay put.
pub fn smooth(pos: &[[f64; 3]], tris: &[[u32; 3]], lambda: f64, iterations: usize) -> Positions {
    let (off, nb) = neighbours(pos.len(), tris);
    let mut cur = pos.to_vec();
    let mut next = cur.clone();
    for _ in 0..iterations {
        for i in 0..cur.len() {
            let row = &nb[off[i]..off[i + 1]];
            if row.is_empty() {
                next[i] = cur[i];
                continue;
            }
            let mut m = [0.0; 3];
            for &j in row {
                for k in 0..3 {
                    m[k] += cur[j as usize][k];
                }
            }
            let inv = 1.0 / row.len() as f64;
            for k in 0..3 {
                next[i][k] = cur[i][k] + lambda * (m[k] * inv - cur[i][k]);
            }
        }
        std::mem::swap(&mut cur, &mut next);
    }
    cur
}

/// Axis-aligned bounding box (min, max).
pub fn bounding_box(pos: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in pos {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// Quantisation to `bits` bits per axis: 2^bits evenly spaced levels spanning the bounding box
/// on each axis, every coordinate rounded to the nearest.
pub fn quantize(pos: &[[f64; 3]], bits: u32) -> Positions {
    let (lo, hi) = bounding_box(pos);
    let steps = ((1u64 << bits.min(52)) - 1) as f64;
    pos.iter()
        .map(|p| {
            let mut o = *p;
            for k in 0..3 {
                let w = hi[k] - lo[k];
                if w > 0.0 {
                    let q = ((p[k] - lo[k]) / w * steps).round();
                    o[k] = lo[k] + q * w / steps;
                }
            }
            o
        })
        .collect()
}

/// Drops unused vertices (keeping the order of the others) and renumbers the triangles.
pub fn compact(pos: &[[f64; 3]], tris: &[[u32; 3]]) -> (Positions, Triangles) {
    let mut map = vec![u32::MAX; pos.len()];
    for t in tris {
        for &i in t {
            map[i as usize] = 0;
        }
    }
    let mut out = Vec::new();
    for (i, m) in map.iter_mut().enumerate() {
        if *m == 0 {
            *m = out.len() as u32;
            out.push(pos[i]);
        }
    }
    let tris = tris.iter().map(|t| t.map(|i| map[i as usize])).collect();
    (out, tris)
}

/// Quadric edge-collapse simplification by meshoptimizer (`meshopt::simplify`), aiming at
/// `keep` × the face count, with no error limit. Collapses move no vertex (the survivors keep
/// their f64 positions); unused vertices are dropped afterwards.
pub fn simplify(pos: &[[f64; 3]], tris: &[[u32; 3]], keep: f64) -> (Positions, Triangles) {
    let target = ((keep.clamp(0.0, 1.0) * tris.len() as f64).round() as usize).max(1);
    if target >= tris.len() {
        return compact(pos, tris);
    }
    // meshoptimizer works in f32: centre and scale first so that the rounding is uniform.
    let (lo, hi) = bounding_box(pos);
    let c = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
    let s = (0..3)
        .map(|k| hi[k] - lo[k])
        .fold(0.0, f64::max)
        .max(1e-300);
    let p32: Vec<[f32; 3]> = pos
        .iter()
        .map(|p| [0, 1, 2].map(|k| ((p[k] - c[k]) / s) as f32))
        .collect();
    let indices: Vec<u32> = tris.iter().flatten().copied().collect();
    let out = meshopt::simplify_decoder(
        &indices,
        &p32,
        target * 3,
        f32::MAX,
        meshopt::SimplifyOptions::None,
        None,
    );
    let tris: Vec<[u32; 3]> = out.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    compact(pos, &tris)
}
