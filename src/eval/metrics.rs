//! Distortion metrics: MRMS (the larger of the two one-sided RMS surface distances) and the
//! two-sided Hausdorff distance, both over the bounding-box diagonal of the original mesh.
//!
//! Each surface is sampled densely and deterministically: a triangle is cut into the m²
//! congruent sub-triangles of its regular m-subdivision, each integrated by the symmetric
//! 3-point rule of degree 2 (exact when d² is quadratic over it), so RMS values are area
//! integrals, not sample counts. m grows with the triangle's share of the area.
//! Every sample's distance to the other surface is the exact point-to-triangle distance,
//! found through a uniform grid of triangles (a ring search with a proven lower bound, so the
//! nearest triangle is never missed). Sums are taken in a fixed order: results are identical
//! for any thread count.

use super::grid::{Ties, TriangleGrid};
use rayon::prelude::*;

/// Distances between an original mesh `a` and a modified mesh `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Distortion {
    /// max(rms_ab, rms_ba) / diagonal.
    pub mrms: f64,
    /// Two-sided Hausdorff distance / diagonal.
    pub hausdorff: f64,
    /// One-sided RMS distance from the surface of a to b (absolute).
    pub rms_ab: f64,
    /// One-sided RMS distance from the surface of b to a (absolute).
    pub rms_ba: f64,
    /// Bounding-box diagonal of a.
    pub diagonal: f64,
}

/// Default number of samples per surface: the larger of this and 6 per triangle (3 per
/// sub-triangle).
pub const DEFAULT_SAMPLES: usize = 200_000;

/// MRMS of `b` against the original `a`, over a's bounding-box diagonal.
pub fn mrms(
    a_pos: &[[f64; 3]],
    a_tris: &[[u32; 3]],
    b_pos: &[[f64; 3]],
    b_tris: &[[u32; 3]],
) -> f64 {
    distortion(a_pos, a_tris, b_pos, b_tris).mrms
}

/// Two-sided Hausdorff distance over a's bounding-box diagonal.
pub fn hausdorff(
    a_pos: &[[f64; 3]],
    a_tris: &[[u32; 3]],
    b_pos: &[[f64; 3]],
    b_tris: &[[u32; 3]],
) -> f64 {
    distortion(a_pos, a_tris, b_pos, b_tris).hausdorff
}

/// Both metrics with the default sampling density.
pub fn distortion(
    a_pos: &[[f64; 3]],
    a_tris: &[[u32; 3]],
    b_pos: &[[f64; 3]],
    b_tris: &[[u32; 3]],
) -> Distortion {
    let n = DEFAULT_SAMPLES.max(4 * a_tris.len()).max(4 * b_tris.len());
    distortion_with(a_pos, a_tris, b_pos, b_tris, n)
}

/// Both metrics with about `samples` samples per surface.
pub fn distortion_with(
    a_pos: &[[f64; 3]],
    a_tris: &[[u32; 3]],
    b_pos: &[[f64; 3]],
    b_tris: &[[u32; 3]],
    samples: usize,
) -> Distortion {
    let (lo, hi) = super::attacks::bounding_box(a_pos);
    let diagonal = ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2))
        .sqrt()
        .max(f64::MIN_POSITIVE);
    let grid_a = Grid::new(a_pos, a_tris);
    let grid_b = Grid::new(b_pos, b_tris);
    let (rms_ab, max_ab) = one_sided(a_pos, a_tris, &grid_b, samples);
    let (rms_ba, max_ba) = one_sided(b_pos, b_tris, &grid_a, samples);
    Distortion {
        mrms: rms_ab.max(rms_ba) / diagonal,
        hausdorff: max_ab.max(max_ba) / diagonal,
        rms_ab,
        rms_ba,
        diagonal,
    }
}

/// RMS and maximum distance from the surface (pos, tris) to the mesh in `grid`. The maximum
/// also covers the vertices.
fn one_sided(pos: &[[f64; 3]], tris: &[[u32; 3]], grid: &Grid, samples: usize) -> (f64, f64) {
    if tris.is_empty() || grid.tris.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let area: Vec<f64> = tris
        .iter()
        .map(|t| super::attacks::triangle_area(pos, t))
        .collect();
    let total: f64 = area.iter().sum();
    let per_area = samples as f64 / total.max(f64::MIN_POSITIVE);
    let partial: Vec<(f64, f64)> = tris
        .par_iter()
        .zip(area.par_iter())
        .with_min_len(256)
        .map(|(t, &ar)| {
            let [a, b, c] = t.map(|i| pos[i as usize]);
            // m² sub-triangles, 3 samples each.
            let m = ((ar * per_area / 3.0).sqrt().round() as usize).max(1);
            let w = ar / (3 * m * m) as f64;
            let inv = 1.0 / m as f64;
            let (mut sum, mut max) = (0.0f64, 0.0f64);
            let mut visit = |u: f64, v: f64| {
                let p = [0, 1, 2].map(|k| a[k] + u * (b[k] - a[k]) + v * (c[k] - a[k]));
                let d2 = grid.nearest_sq(p);
                sum += w * d2;
                max = max.max(d2);
            };
            // The degree-2 rule: weight 1/3 at (2/3, 1/6, 1/6) and its permutations, exact for
            // a quadratic d² (one nearest plane, displacement linear across the triangle).
            let mut sub_triangle = |q: [[f64; 2]; 3]| {
                for k in 0..3 {
                    let (x, y, z) = (q[k], q[(k + 1) % 3], q[(k + 2) % 3]);
                    let u = (4.0 * x[0] + y[0] + z[0]) / 6.0;
                    let v = (4.0 * x[1] + y[1] + z[1]) / 6.0;
                    visit(u * inv, v * inv);
                }
            };
            for i in 0..m {
                for j in 0..m - i {
                    let (x, y) = (i as f64, j as f64);
                    sub_triangle([[x, y], [x + 1.0, y], [x, y + 1.0]]);
                    if i + j + 2 <= m {
                        sub_triangle([[x + 1.0, y], [x + 1.0, y + 1.0], [x, y + 1.0]]);
                    }
                }
            }
            (sum, max)
        })
        .collect();
    let vertex_max = pos
        .par_iter()
        .map(|&p| grid.nearest_sq(p))
        .reduce(|| 0.0, f64::max);
    let (mut sum, mut max) = (0.0, vertex_max);
    for (s, m) in partial {
        sum += s;
        max = max.max(m);
    }
    ((sum / total).sqrt(), max.sqrt())
}

/// Triangles bucketed into a uniform grid over their bounding box (`grid::TriangleGrid`).
struct Grid<'a> {
    pos: &'a [[f64; 3]],
    tris: &'a [[u32; 3]],
    cells: TriangleGrid,
}

impl<'a> Grid<'a> {
    fn new(pos: &'a [[f64; 3]], tris: &'a [[u32; 3]]) -> Grid<'a> {
        let used: Vec<[f64; 3]> = tris.iter().flatten().map(|&i| pos[i as usize]).collect();
        let (lo, hi) = super::attacks::bounding_box(&used);
        Grid {
            pos,
            tris,
            cells: TriangleGrid::new(pos, tris, lo, hi),
        }
    }

    /// Squared distance from p to the nearest triangle.
    fn nearest_sq(&self, p: [f64; 3]) -> f64 {
        let mut best = f64::INFINITY;
        self.cells.search(
            p,
            Ties::Skip,
            &mut best,
            |b| *b,
            |best, f| {
                let t = self.tris[f as usize].map(|i| self.pos[i as usize]);
                let d = point_triangle_sq(p, t[0], t[1], t[2]);
                if d < *best {
                    *best = d;
                }
            },
        );
        best
    }
}

#[inline]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn seg_sq(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let ab = sub(b, a);
    let l = dot(ab, ab);
    let t = if l > 0.0 {
        (dot(sub(p, a), ab) / l).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [0, 1, 2].map(|k| a[k] + t * ab[k]);
    let d = sub(p, q);
    dot(d, d)
}

/// Exact squared distance from p to the triangle abc (Ericson, Real-Time Collision Detection,
/// 5.1.5); degenerate triangles fall back to their edges.
pub fn point_triangle_sq(p: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let n = [
        ab[1] * ac[2] - ab[2] * ac[1],
        ab[2] * ac[0] - ab[0] * ac[2],
        ab[0] * ac[1] - ab[1] * ac[0],
    ];
    let scale = dot(ab, ab).max(dot(ac, ac));
    if !(dot(n, n) > 1e-24 * scale * scale) {
        return seg_sq(p, a, b).min(seg_sq(p, b, c)).min(seg_sq(p, c, a));
    }
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    let closest = if d1 <= 0.0 && d2 <= 0.0 {
        a
    } else {
        let bp = sub(p, b);
        let d3 = dot(ab, bp);
        let d4 = dot(ac, bp);
        if d3 >= 0.0 && d4 <= d3 {
            b
        } else {
            let vc = d1 * d4 - d3 * d2;
            if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
                let v = d1 / (d1 - d3);
                [0, 1, 2].map(|k| a[k] + v * ab[k])
            } else {
                let cp = sub(p, c);
                let d5 = dot(ab, cp);
                let d6 = dot(ac, cp);
                if d6 >= 0.0 && d5 <= d6 {
                    c
                } else {
                    let vb = d5 * d2 - d1 * d6;
                    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
                        let w = d2 / (d2 - d6);
                        [0, 1, 2].map(|k| a[k] + w * ac[k])
                    } else {
                        let va = d3 * d6 - d5 * d4;
                        if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
                            let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
                            [0, 1, 2].map(|k| b[k] + w * (c[k] - b[k]))
                        } else {
                            let denom = 1.0 / (va + vb + vc);
                            let v = vb * denom;
                            let w = vc * denom;
                            [0, 1, 2].map(|k| a[k] + ab[k] * v + ac[k] * w)
                        }
                    }
                }
            }
        }
    };
    let d = sub(p, closest);
    dot(d, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_triangle_regions() {
        let (a, b, c) = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        assert_eq!(point_triangle_sq([0.2, 0.2, 3.0], a, b, c), 9.0);
        assert_eq!(point_triangle_sq([-1.0, -1.0, 0.0], a, b, c), 2.0);
        assert!((point_triangle_sq([0.5, -2.0, 0.0], a, b, c) - 4.0).abs() < 1e-15);
        assert!((point_triangle_sq([1.0, 1.0, 0.0], a, b, c) - 0.5).abs() < 1e-15);
        assert!((point_triangle_sq([2.0, 0.0, 1.0], a, b, c) - 2.0).abs() < 1e-15);
        // Degenerate: a segment.
        assert!((point_triangle_sq([0.5, 1.0, 0.0], a, b, b) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn grid_search_matches_brute_force() {
        use rand_chacha::ChaCha20Rng;
        use rand_chacha::rand_core::{Rng, SeedableRng};
        let mut r = ChaCha20Rng::seed_from_u64(5);
        let mut u = || (r.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        // Small random triangles scattered in a box, plus a few long thin ones.
        let mut pos = Vec::new();
        let mut tris = Vec::new();
        for i in 0..400u32 {
            let c = [u() * 4.0, u() * 2.0, u()];
            let s = if i % 50 == 0 { 2.0 } else { 0.1 };
            for _ in 0..3 {
                pos.push([0, 1, 2].map(|k| c[k] + s * (u() - 0.5)));
            }
            tris.push([3 * i, 3 * i + 1, 3 * i + 2]);
        }
        let grid = Grid::new(&pos, &tris);
        for _ in 0..3000 {
            // Inside and well outside the grid.
            let p = [u() * 12.0 - 4.0, u() * 6.0 - 2.0, u() * 5.0 - 2.0];
            let brute = tris
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|i| pos[i as usize]);
                    point_triangle_sq(p, a, b, c)
                })
                .fold(f64::INFINITY, f64::min);
            assert_eq!(grid.nearest_sq(p), brute, "{p:?}");
        }
    }
}
