//! Seeded attacks of the 3D mesh watermarking benchmark of Wang, Lavoué, Denis, Baskurt, He
//! (SMI 2010): noise, smoothing, quantisation, simplification, similarity transform,
//! re-ordering, cropping and subdivision.
//!
//! Every attack is a pure function of the positions, the triangles, its level and a seed; the
//! same inputs give bit-identical outputs. Attacks that keep the connectivity return the
//! triangles unchanged.

pub use super::edits::{
    SMOOTH_LAMBDA, bounding_box, centroid, compact, mean_centroid_distance, noise, quantize,
    simplify, smooth,
};
use super::edits::{rng, uniform};
use rand_chacha::ChaCha20Rng;
use rand_chacha::rand_core::Rng;
use std::collections::HashMap;
use std::fmt;

type Positions = Vec<[f64; 3]>;
type Triangles = Vec<[u32; 3]>;

/// One attack at one level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Attack {
    /// Additive noise, uniform in [-a, a] per coordinate; the level is a as a fraction of the
    /// mean distance from the vertices to their centroid (0.001 = 0.10 %).
    Noise(f64),
    /// Uniform umbrella smoothing v += λ (mean of neighbours − v), `iterations` times.
    Smooth { lambda: f64, iterations: usize },
    /// Coordinate quantisation to this many bits per axis over the bounding box.
    Quantize(u32),
    /// Quadric edge-collapse simplification (meshoptimizer) keeping this fraction of faces.
    Simplify(f64),
    /// Random rotation, translation and uniform scale.
    Similarity,
    /// Random re-ordering of vertices, faces and the corners within each face.
    Reorder,
    /// Removal of this fraction of the surface area from one side, along a random direction.
    Crop(f64),
    /// One step of midpoint subdivision (each triangle into 4).
    Subdivide,
    /// Keep one part (issue 23): the mesh cut in two by a random plane through its vertex
    /// centroid, and only the largest connected piece by area kept (faces joined through
    /// shared edges, each face on the side of its centroid).
    KeepPart,
    /// `Crop` of this fraction, then `Simplify(0.5)` of what is left.
    CropSimplify(f64),
}

impl Attack {
    /// Applies the attack; `seed` drives every random choice.
    pub fn apply(&self, pos: &[[f64; 3]], tris: &[[u32; 3]], seed: u64) -> (Positions, Triangles) {
        match *self {
            Attack::Noise(a) => (noise(pos, a, seed), tris.to_vec()),
            Attack::Smooth { lambda, iterations } => {
                (smooth(pos, tris, lambda, iterations), tris.to_vec())
            }
            Attack::Quantize(b) => (quantize(pos, b), tris.to_vec()),
            Attack::Simplify(keep) => simplify(pos, tris, keep),
            Attack::Similarity => (random_similarity(seed).apply_all(pos), tris.to_vec()),
            Attack::Reorder => reorder(pos, tris, seed),
            Attack::Crop(fraction) => crop(pos, tris, fraction, seed),
            Attack::Subdivide => subdivide(pos, tris),
            Attack::KeepPart => keep_part(pos, tris, seed),
            Attack::CropSimplify(fraction) => {
                let (p, t) = crop(pos, tris, fraction, seed);
                simplify(&p, &t, 0.5)
            }
        }
    }

    /// The attack family, e.g. "noise" (one line per family in plots).
    pub fn family(&self) -> &'static str {
        match self {
            Attack::Noise(_) => "noise",
            Attack::Smooth { .. } => "smoothing",
            Attack::Quantize(_) => "quantisation",
            Attack::Simplify(_) => "simplification",
            Attack::Similarity => "similarity",
            Attack::Reorder => "reordering",
            Attack::Crop(_) => "cropping",
            Attack::Subdivide => "subdivision",
            Attack::KeepPart => "one part kept",
            Attack::CropSimplify(_) => "cropped and simplified",
        }
    }

    /// The level as a number for the x axis of a robustness plot: noise amplitude in %,
    /// smoothing iterations, quantisation bits (fewer is stronger), % of faces removed by
    /// simplification, % of area cropped; 0 for the attacks without a level.
    pub fn strength(&self) -> f64 {
        match *self {
            Attack::Noise(a) => 100.0 * a,
            Attack::Smooth { iterations, .. } => iterations as f64,
            Attack::Quantize(b) => b as f64,
            Attack::Simplify(keep) => 100.0 * (1.0 - keep),
            Attack::Crop(f) | Attack::CropSimplify(f) => 100.0 * f,
            Attack::Similarity | Attack::Reorder | Attack::Subdivide | Attack::KeepPart => 0.0,
        }
    }

    /// The level alone, e.g. "0.10 %", "10 it", "8 bits", "70 %".
    pub fn level_label(&self) -> String {
        match *self {
            Attack::Noise(a) => format!("{:.2} %", 100.0 * a),
            Attack::Smooth { lambda, iterations } => format!("λ={lambda} {iterations} it"),
            Attack::Quantize(b) => format!("{b} bits"),
            Attack::Simplify(keep) => format!("{:.0} % faces kept", 100.0 * keep),
            Attack::Crop(f) => format!("{:.0} % removed", 100.0 * f),
            Attack::Similarity => "random".into(),
            Attack::Reorder => "random".into(),
            Attack::Subdivide => "midpoint, 1 step".into(),
            Attack::KeepPart => "largest piece of a random cut through the centre".into(),
            Attack::CropSimplify(f) => format!("{:.0} % removed, 50 % of faces kept", 100.0 * f),
        }
    }

    /// The standard levels of the benchmark.
    pub fn standard() -> Vec<Attack> {
        let mut v = Vec::new();
        for a in [0.0005, 0.001, 0.003, 0.005] {
            v.push(Attack::Noise(a));
        }
        for iterations in [5, 10, 30, 50] {
            v.push(Attack::Smooth {
                lambda: SMOOTH_LAMBDA,
                iterations,
            });
        }
        for b in (7..=11).rev() {
            v.push(Attack::Quantize(b));
        }
        for keep in [0.9, 0.7, 0.5, 0.3, 0.1] {
            v.push(Attack::Simplify(keep));
        }
        v.push(Attack::Similarity);
        v.push(Attack::Reorder);
        for f in [0.1, 0.3, 0.5] {
            v.push(Attack::Crop(f));
        }
        v.push(Attack::Subdivide);
        v.push(Attack::KeepPart);
        for f in [0.1, 0.3] {
            v.push(Attack::CropSimplify(f));
        }
        v
    }
}

impl fmt::Display for Attack {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {}", self.family(), self.level_label())
    }
}

/// The standard levels as (family, level label, attack).
pub fn standard_attacks() -> Vec<(&'static str, String, Attack)> {
    Attack::standard()
        .into_iter()
        .map(|a| (a.family(), a.level_label(), a))
        .collect()
}

fn normal(r: &mut ChaCha20Rng) -> f64 {
    let (u, v) = (uniform(r).max(1e-300), uniform(r));
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

fn shuffle<T>(r: &mut ChaCha20Rng, v: &mut [T]) {
    for i in (1..v.len()).rev() {
        v.swap(i, (r.next_u64() % (i as u64 + 1)) as usize);
    }
}

/// A similarity transform x ↦ s R x + t.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    pub rotation: [[f64; 3]; 3],
    pub scale: f64,
    pub translation: [f64; 3],
}

impl Similarity {
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        [0, 1, 2].map(|i| {
            self.scale * (r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2]) + self.translation[i]
        })
    }

    pub fn apply_all(&self, pos: &[[f64; 3]]) -> Positions {
        pos.iter().map(|&p| self.apply(p)).collect()
    }
}

/// A uniformly random rotation (random unit quaternion), a scale in [0.5, 2) (log-uniform)
/// and a translation with standard normal components.
pub fn random_similarity(seed: u64) -> Similarity {
    let mut r = rng(seed, 2);
    let q: Vec<f64> = (0..4).map(|_| normal(&mut r)).collect();
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    let (w, x, y, z) = (q[0] / n, q[1] / n, q[2] / n, q[3] / n);
    let rotation = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    let scale = 2f64.powf(2.0 * uniform(&mut r) - 1.0);
    let translation = [normal(&mut r), normal(&mut r), normal(&mut r)];
    Similarity {
        rotation,
        scale,
        translation,
    }
}

/// Random permutation of the vertices and of the faces, and a random cyclic rotation of the
/// corners of each face (orientation kept). Positions are copied exactly.
pub fn reorder(pos: &[[f64; 3]], tris: &[[u32; 3]], seed: u64) -> (Positions, Triangles) {
    let mut r = rng(seed, 3);
    let mut perm: Vec<usize> = (0..pos.len()).collect();
    shuffle(&mut r, &mut perm);
    let mut new_index = vec![0u32; pos.len()];
    let mut np = vec![[0.0; 3]; pos.len()];
    for (new, &old) in perm.iter().enumerate() {
        new_index[old] = new as u32;
        np[new] = pos[old];
    }
    let mut nt: Vec<[u32; 3]> = tris
        .iter()
        .map(|f| {
            let f = f.map(|i| new_index[i as usize]);
            match r.next_u64() % 3 {
                0 => f,
                1 => [f[1], f[2], f[0]],
                _ => [f[2], f[0], f[1]],
            }
        })
        .collect();
    shuffle(&mut r, &mut nt);
    (np, nt)
}

pub(crate) fn triangle_area(pos: &[[f64; 3]], t: &[u32; 3]) -> f64 {
    let [a, b, c] = t.map(|i| pos[i as usize]);
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    let w = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    0.5 * (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt()
}

/// Total surface area.
pub fn surface_area(pos: &[[f64; 3]], tris: &[[u32; 3]]) -> f64 {
    tris.iter().map(|t| triangle_area(pos, t)).sum()
}

/// A random unit direction for cropping.
pub fn crop_direction(seed: u64) -> [f64; 3] {
    let mut r = rng(seed, 4);
    loop {
        let d = [normal(&mut r), normal(&mut r), normal(&mut r)];
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if n > 1e-6 {
            return d.map(|x| x / n);
        }
    }
}

/// Keep one part: the faces on each side of a random plane through the vertex centroid (by
/// their centroids), joined through shared edges into pieces on the same side; the largest
/// piece by area is kept, its unused vertices dropped.
pub fn keep_part(pos: &[[f64; 3]], tris: &[[u32; 3]], seed: u64) -> (Positions, Triangles) {
    let n = crop_direction(seed);
    let c = crate::eval::edits::centroid(pos);
    let side: Vec<bool> = tris
        .iter()
        .map(|t| {
            t.iter()
                .map(|&i| {
                    (0..3)
                        .map(|d| (pos[i as usize][d] - c[d]) * n[d])
                        .sum::<f64>()
                })
                .sum::<f64>()
                > 0.0
        })
        .collect();
    let mut parent: Vec<usize> = (0..tris.len()).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let mut edges: Vec<((u32, u32), usize)> = tris
        .iter()
        .enumerate()
        .flat_map(|(f, t)| {
            (0..3).map(move |k| {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                ((a.min(b), a.max(b)), f)
            })
        })
        .collect();
    edges.sort_unstable();
    for w in edges.windows(2) {
        let ((e0, f0), (e1, f1)) = (w[0], w[1]);
        if e0 == e1 && side[f0] == side[f1] {
            let (a, b) = (find(&mut parent, f0), find(&mut parent, f1));
            parent[a.max(b)] = a.min(b);
        }
    }
    let mut area = vec![0.0; tris.len()];
    let roots: Vec<usize> = (0..tris.len()).map(|f| find(&mut parent, f)).collect();
    for (f, &r) in roots.iter().enumerate() {
        area[r] += triangle_area(pos, &tris[f]);
    }
    let best = (0..tris.len())
        .max_by(|&a, &b| area[a].total_cmp(&area[b]).then(b.cmp(&a)))
        .unwrap_or(0);
    let kept: Vec<[u32; 3]> = tris
        .iter()
        .zip(&roots)
        .filter(|(_, r)| **r == best)
        .map(|(t, _)| *t)
        .collect();
    compact(pos, &kept)
}

/// Cropping: along a random direction d, drops the faces whose centroids lie furthest along d
/// until `fraction` of the surface area is gone (the last face is kept or dropped, whichever
/// lands closer to the request), then drops unused vertices.
pub fn crop(
    pos: &[[f64; 3]],
    tris: &[[u32; 3]],
    fraction: f64,
    seed: u64,
) -> (Positions, Triangles) {
    let d = crop_direction(seed);
    let area: Vec<f64> = tris.iter().map(|t| triangle_area(pos, t)).collect();
    let total: f64 = area.iter().sum();
    let height = |t: &[u32; 3]| -> f64 {
        t.iter()
            .map(|&i| {
                let p = pos[i as usize];
                p[0] * d[0] + p[1] * d[1] + p[2] * d[2]
            })
            .sum::<f64>()
    };
    let mut order: Vec<(f64, usize)> = tris
        .iter()
        .enumerate()
        .map(|(i, t)| (height(t), i))
        .collect();
    order.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let goal = fraction.clamp(0.0, 1.0) * total;
    let mut removed = 0.0;
    let mut drop = vec![false; tris.len()];
    for &(_, i) in &order {
        if removed >= goal || (removed + area[i] - goal) > (goal - removed) {
            break;
        }
        removed += area[i];
        drop[i] = true;
    }
    let kept: Vec<[u32; 3]> = tris
        .iter()
        .zip(&drop)
        .filter(|(_, d)| !**d)
        .map(|(t, _)| *t)
        .collect();
    compact(pos, &kept)
}

/// One step of midpoint subdivision: a new vertex at the midpoint of every edge (shared by the
/// faces of that edge), each triangle into 4 with the orientation kept. New vertices follow
/// the old ones, in order of first appearance.
pub fn subdivide(pos: &[[f64; 3]], tris: &[[u32; 3]]) -> (Positions, Triangles) {
    let mut out = pos.to_vec();
    let mut mid: HashMap<(u32, u32), u32> = HashMap::with_capacity(tris.len() * 3 / 2);
    let mut midpoint = |a: u32, b: u32, out: &mut Positions| -> u32 {
        let key = (a.min(b), a.max(b));
        *mid.entry(key).or_insert_with(|| {
            let (p, q) = (pos[a as usize], pos[b as usize]);
            out.push([0, 1, 2].map(|k| 0.5 * (p[k] + q[k])));
            (out.len() - 1) as u32
        })
    };
    let mut nt = Vec::with_capacity(tris.len() * 4);
    for &[a, b, c] in tris {
        let ab = midpoint(a, b, &mut out);
        let bc = midpoint(b, c, &mut out);
        let ca = midpoint(c, a, &mut out);
        nt.push([a, ab, ca]);
        nt.push([ab, b, bc]);
        nt.push([ca, bc, c]);
        nt.push([ab, bc, ca]);
    }
    (out, nt)
}
