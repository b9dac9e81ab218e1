//! MSDM2, the multiscale mesh structural distortion measure of G. Lavoué, "A multiscale
//! metric for 3D mesh visual quality assessment", Computer Graphics Forum 30(5) (Eurographics
//! SGP 2011): a full-reference perceptual metric, 0 for identical surfaces and growing towards
//! 1 as a distortion becomes more visible. Written after the paper and the authors' reference
//! implementation (MEPP2, `FEVV/Filters/CGAL/Surface_mesh/msdm2.h`), whose settings it takes:
//!
//! - **Curvature** (section 3.1): the normal-cycle tensor of Cohen-Steiner and Morvan (SoCG
//!   2003), `T(v) = 1/|B| Σ_e β(e) |e ∩ B| ê êᵀ` over the edges of the geodesic disk B of
//!   radius r around v (approximated, as in MEPP2, by the edges reached from v without leaving
//!   the ball of radius r, clipped at its sphere; |B| = π r²); β(e) is the signed dihedral
//!   angle at e. The two eigenvalues of largest magnitude are the principal curvatures; the
//!   field compared is the mean curvature amplitude `(|κ1| + |κ2|) / 2`, times the scale L of
//!   the model (below) so that it has no unit.
//! - **Matching** (section 3.2): every vertex of the distorted mesh Y is projected onto the
//!   nearest point of the reference surface X, where X's curvature is interpolated
//!   barycentrically; no common connectivity is needed.
//! - **Local statistics** (section 3.3): around each vertex v of Y, a window of radius h
//!   (the vertices of Y reached from v inside the ball of radius h, and the points where the
//!   edges leaving the ball cross its sphere, their values interpolated along the edge);
//!   Gaussian weights of standard deviation h/2 around v; weighted means μ, standard
//!   deviations σ and covariance σ_xy of the curvature of Y and of the matched curvature of X.
//!   Luminance `L = |μx − μy| / (max(μx, μy) + K)`, contrast `C = |σx − σy| / (max(σx, σy) +
//!   K)`, structure `S = |σx σy − σxy| / (σx σy + K)` with K = 1, and the local distortion
//!   `LMSDM_h(v) = (α L + β C + γ S) / (α + β + γ)` with α = β = 1, γ = 0.5 (MEPP2's weights).
//! - **Scales** (section 3.4): three, curvature radii r = 0.002 L, 0.003 L, 0.004 L and window
//!   radii h = 5 r; the local distortion is the mean over the scales.
//! - **Pooling**: Minkowski of exponent 3 over the vertices of Y,
//!   `MSDM2(X, Y) = (1/|Y| Σ_v LMSDM(v)³)^(1/3)`; the symmetric value is the mean of both
//!   directions, `(MSDM2(X, Y) + MSDM2(Y, X)) / 2` (section 3.5).
//!
//! Where this implementation differs from MEPP2, and why:
//! - The scale L: MEPP2 takes the longest side of the axis-aligned bounding box of Y, which
//!   changes when the model is rotated. Here L is the longest extent of the surface along its
//!   principal axes (area-weighted second moments), the larger of the two meshes' values, so
//!   that the metric is exactly symmetric and invariant to rotation, translation and uniform
//!   scale. For a model whose principal axes are its box's axes both definitions agree.
//! - One set of Gaussian weights (distances on Y) serves both curvature fields of a window;
//!   MEPP2 weighs the matched values by distances between the projected points, which
//!   normalises the covariance by the wrong weight sum. With one set, |σxy| ≤ σx σy.
//! - Every edge inside the ball counts once in the curvature tensor (MEPP2 may count an edge
//!   from both ends); β is the full signed angle (`atan2`) rather than `asin` of its sine.
//!
//! Welded copies of a vertex count once (the analysis' representatives, see `Mesh`);
//! degenerate faces are left out; boundary and non-manifold edges carry no dihedral angle.
//! Every per-vertex value is computed in a fixed order and summed in vertex order, so the
//! result is identical for any thread count.

use super::grid::{Ties, TriangleGrid};
use crate::mesh::Mesh;
use nalgebra::{Matrix3, SymmetricEigen};
use rayon::prelude::*;

/// Curvature radii of the three scales, over the scale L of the model (MEPP2: 0.002, +0.001
/// per scale).
pub const CURVATURE_RADII: [f64; 3] = [0.002, 0.003, 0.004];
/// Window radius over curvature radius (MEPP2: `radius_curvature * 5`).
pub const WINDOW_FACTOR: f64 = 5.0;
/// Weights of luminance, contrast and structure (MEPP2: 1, 1 and 0.5).
pub const WEIGHTS: [f64; 3] = [1.0, 1.0, 0.5];
/// Exponent of the Minkowski pooling over the vertices (paper, eq. 6).
pub const POOLING: f64 = 3.0;

/// MSDM2 between two meshes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Msdm2 {
    /// The symmetric value, `(x_to_y + y_to_x) / 2`: what the bench and the budget use.
    pub value: f64,
    /// MSDM2(X, Y): windows on the second mesh, matched onto the first.
    pub x_to_y: f64,
    /// MSDM2(Y, X): windows on the first mesh, matched onto the second.
    pub y_to_x: f64,
    /// The scale L both directions use (longest principal extent of the larger mesh).
    pub scale: f64,
}

/// Symmetric MSDM2 between the reference `x` and the distorted `y` (the order only names the
/// one-sided values: the symmetric value does not depend on it).
pub fn msdm2(x: &Mesh, y: &Mesh) -> Msdm2 {
    let sx = Surface::new(x);
    let sy = Surface::new(y);
    let scale = sx.principal_extent().max(sy.principal_extent());
    let x_to_y = one_sided(&sx, &sy, scale);
    let y_to_x = one_sided(&sy, &sx, scale);
    Msdm2 {
        value: 0.5 * (x_to_y + y_to_x),
        x_to_y,
        y_to_x,
        scale,
    }
}

/// The symmetric value of [`msdm2`].
pub fn msdm2_value(x: &Mesh, y: &Mesh) -> f64 {
    msdm2(x, y).value
}

/// The one-sided local distortion map of `y` against the reference `x`: LMSDM (mean over the
/// scales) at each of y's vertices, NaN for vertices the analysis does not use (isolated or
/// welded copies: read the representative's). For pictures of where a distortion is seen.
pub fn local_map(x: &Mesh, y: &Mesh) -> Vec<f64> {
    let sx = Surface::new(x);
    let sy = Surface::new(y);
    let scale = sx.principal_extent().max(sy.principal_extent());
    let local = local_values(&sx, &sy, scale);
    let mut out = vec![f64::NAN; sy.pos.len()];
    for (&v, l) in sy.verts.iter().zip(local) {
        out[v as usize] = l;
    }
    out
}

/// The mean curvature amplitude `(|κ1| + |κ2|) / 2` at every vertex (1/length; 0 where
/// unused), from the normal-cycle tensor over the geodesic disk of the given radius: the
/// field MSDM2 compares, before its normalisation by the scale of the model.
pub fn curvature(mesh: &Mesh, radius: f64) -> Vec<f64> {
    Surface::new(mesh).curvature(radius, 1.0)
}

/// One direction, MSDM2(reference, distorted): Minkowski pooling of the local values over the
/// distorted mesh's vertices.
fn one_sided(reference: &Surface, distorted: &Surface, scale: f64) -> f64 {
    let local = local_values(reference, distorted, scale);
    if local.is_empty() {
        return 0.0;
    }
    let sum: f64 = local.iter().map(|l| l.powf(POOLING)).sum();
    (sum / local.len() as f64).powf(1.0 / POOLING)
}

/// LMSDM (mean over the scales) at each vertex of `distorted.verts`.
fn local_values(reference: &Surface, distorted: &Surface, scale: f64) -> Vec<f64> {
    let grid = Grid::new(reference);
    // The projection of each distorted vertex: triangle and barycentric coordinates.
    let matched: Vec<(u32, [f64; 3])> = distorted
        .verts
        .par_iter()
        .with_min_len(256)
        .map(|&v| grid.nearest(distorted.pos[v as usize]))
        .collect();
    let mut total = vec![0.0f64; distorted.verts.len()];
    for &rel in &CURVATURE_RADII {
        let r = rel * scale;
        let h = WINDOW_FACTOR * r;
        let cr = reference.curvature(r, scale);
        let cd = distorted.curvature(r, scale);
        // Matched curvature of the reference, per vertex of the distorted mesh (dense by
        // vertex index; unused entries stay 0 and are never read).
        let mut cm = vec![0.0f64; distorted.pos.len()];
        for (&v, &(t, b)) in distorted.verts.iter().zip(&matched) {
            let tri = reference.tris[t as usize];
            cm[v as usize] = (0..3).map(|k| b[k] * cr[tri[k] as usize]).sum();
        }
        let local: Vec<f64> = distorted
            .verts
            .par_iter()
            .with_min_len(64)
            .map_init(
                || Scratch::new(distorted.pos.len()),
                |s, &v| distorted.window_distortion(v, h, &cd, &cm, s),
            )
            .collect();
        for (t, l) in total.iter_mut().zip(local) {
            *t += l;
        }
    }
    total
        .into_iter()
        .map(|t| t / CURVATURE_RADII.len() as f64)
        .collect()
}

/// A visited-set that is reset in O(1): `mark[v] == stamp` means visited.
struct Scratch {
    mark: Vec<u32>,
    stamp: u32,
    stack: Vec<u32>,
    /// A window's samples (weight, value on this mesh, matched value), reused.
    samples: Vec<(f64, f64, f64)>,
}

impl Scratch {
    fn new(n: usize) -> Scratch {
        Scratch {
            mark: vec![0; n],
            stamp: 0,
            stack: Vec::new(),
            samples: Vec::new(),
        }
    }

    fn next(&mut self) {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.mark.fill(0);
            self.stamp = 1;
        }
        self.stack.clear();
    }
}

/// The geometry MSDM2 reads from a mesh: welded positions, the vertices in use, the
/// non-degenerate triangles and, per vertex, its neighbours with the dihedral angle of the
/// edge between them.
struct Surface<'a> {
    pos: &'a [[f64; 3]],
    /// Representatives used by a non-degenerate face, ascending.
    verts: Vec<u32>,
    tris: Vec<[u32; 3]>,
    adj_offsets: Vec<u32>,
    /// (neighbour, signed dihedral angle β of the edge).
    adj: Vec<(u32, f64)>,
}

impl<'a> Surface<'a> {
    fn new(mesh: &Mesh<'a>) -> Surface<'a> {
        let pos = mesh.positions();
        let n = pos.len();
        let tris: Vec<[u32; 3]> = mesh
            .welded
            .iter()
            .copied()
            .filter(|t| {
                t[0] != t[1] && t[1] != t[2] && t[2] != t[0] && {
                    let c = cross(sub(pos[t[1] as usize], pos[t[0] as usize]), {
                        sub(pos[t[2] as usize], pos[t[0] as usize])
                    });
                    dot(c, c) > 0.0
                }
            })
            .collect();
        let normals: Vec<[f64; 3]> = tris
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| pos[i as usize]);
                let nrm = cross(sub(b, a), sub(c, a));
                let l = dot(nrm, nrm).sqrt();
                nrm.map(|x| x / l)
            })
            .collect();
        // Half-edges keyed by their undirected edge; `forward` when wound low → high.
        let mut half: Vec<(u32, u32, u32, bool)> = Vec::with_capacity(3 * tris.len());
        for (f, t) in tris.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                half.push((a.min(b), a.max(b), f as u32, a < b));
            }
        }
        half.sort_unstable();
        let mut edges: Vec<(u32, u32, f64)> = Vec::with_capacity(half.len() / 2 + 1);
        let mut i = 0;
        while i < half.len() {
            let mut j = i + 1;
            while j < half.len() && half[j].0 == half[i].0 && half[j].1 == half[i].1 {
                j += 1;
            }
            let (lo, hi) = (half[i].0, half[i].1);
            // Only a manifold interior edge has a dihedral angle.
            let beta = if j - i == 2 {
                let (f1, fw1) = (half[i].2 as usize, half[i].3);
                let (f2, fw2) = (half[i + 1].2 as usize, half[i + 1].3);
                // n1 is the normal of the face wound lo → hi; a neighbour wound the same way
                // (inconsistent orientation) is turned round so that the edge stays convex or
                // concave as the surface is.
                let (n1, mut n2) = if fw1 {
                    (normals[f1], normals[f2])
                } else {
                    (normals[f2], normals[f1])
                };
                if fw1 == fw2 {
                    n2 = n2.map(|x| -x);
                }
                let e = sub(pos[hi as usize], pos[lo as usize]);
                let el = dot(e, e).sqrt();
                dot(cross(n1, n2), e).atan2(dot(n1, n2) * el)
            } else {
                0.0
            };
            edges.push((lo, hi, beta));
            i = j;
        }
        let mut adj_offsets = vec![0u32; n + 1];
        for &(a, b, _) in &edges {
            adj_offsets[a as usize + 1] += 1;
            adj_offsets[b as usize + 1] += 1;
        }
        for v in 0..n {
            adj_offsets[v + 1] += adj_offsets[v];
        }
        let mut fill = adj_offsets.clone();
        let mut adj = vec![(0u32, 0.0f64); adj_offsets[n] as usize];
        for &(a, b, beta) in &edges {
            adj[fill[a as usize] as usize] = (b, beta);
            fill[a as usize] += 1;
            adj[fill[b as usize] as usize] = (a, beta);
            fill[b as usize] += 1;
        }
        let verts = (0..n as u32)
            .filter(|&v| adj_offsets[v as usize + 1] > adj_offsets[v as usize])
            .collect();
        Surface {
            pos,
            verts,
            tris,
            adj_offsets,
            adj,
        }
    }

    fn neighbours(&self, v: u32) -> &[(u32, f64)] {
        &self.adj[self.adj_offsets[v as usize] as usize..self.adj_offsets[v as usize + 1] as usize]
    }

    /// Longest extent of the surface along its principal axes (eigenvectors of the
    /// area-weighted second moments about the area centroid).
    fn principal_extent(&self) -> f64 {
        let (mut area, mut m1, mut m2) = (0.0, [0.0; 3], Matrix3::<f64>::zeros());
        for t in &self.tris {
            let [a, b, c] = t.map(|i| self.pos[i as usize]);
            let ar = 0.5 * norm(cross(sub(b, a), sub(c, a)));
            area += ar;
            for k in 0..3 {
                m1[k] += ar * (a[k] + b[k] + c[k]) / 3.0;
            }
            // ∫ x xᵀ dA over a triangle = A/12 (Σ p pᵀ + (Σ p)(Σ p)ᵀ).
            let s = [a[0] + b[0] + c[0], a[1] + b[1] + c[1], a[2] + b[2] + c[2]];
            for i in 0..3 {
                for j in 0..3 {
                    m2[(i, j)] +=
                        ar / 12.0 * (a[i] * a[j] + b[i] * b[j] + c[i] * c[j] + s[i] * s[j]);
                }
            }
        }
        let area = area.max(f64::MIN_POSITIVE);
        let mean = m1.map(|x| x / area);
        let mut cov = m2 / area;
        for i in 0..3 {
            for j in 0..3 {
                cov[(i, j)] -= mean[i] * mean[j];
            }
        }
        let axes = SymmetricEigen::new(cov).eigenvectors;
        let mut longest = 0.0f64;
        for k in 0..3 {
            let ax = [axes[(0, k)], axes[(1, k)], axes[(2, k)]];
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for &v in &self.verts {
                let d = dot(self.pos[v as usize], ax);
                lo = lo.min(d);
                hi = hi.max(d);
            }
            longest = longest.max(hi - lo);
        }
        longest.max(f64::MIN_POSITIVE)
    }

    /// Mean curvature amplitude `(|κ1| + |κ2|) / 2 · scale` at every vertex (dense by index;
    /// 0 where unused), from the normal-cycle tensor over the geodesic disk of radius r.
    fn curvature(&self, r: f64, scale: f64) -> Vec<f64> {
        let per: Vec<f64> = self
            .verts
            .par_iter()
            .with_min_len(128)
            .map_init(
                || Scratch::new(self.pos.len()),
                |s, &v| self.curvature_at(v, r, s) * scale,
            )
            .collect();
        let mut out = vec![0.0; self.pos.len()];
        for (&v, c) in self.verts.iter().zip(per) {
            out[v as usize] = c;
        }
        out
    }

    fn curvature_at(&self, v: u32, r: f64, s: &mut Scratch) -> f64 {
        let o = self.pos[v as usize];
        let r2 = r * r;
        let mut t = Matrix3::<f64>::zeros();
        s.next();
        s.mark[v as usize] = s.stamp;
        s.stack.push(v);
        while let Some(u) = s.stack.pop() {
            let pu = self.pos[u as usize];
            for &(w, beta) in self.neighbours(u) {
                let pw = self.pos[w as usize];
                let inside = dist_sq(pw, o) < r2;
                let e = sub(pw, pu);
                let el = norm(e);
                if el == 0.0 {
                    continue;
                }
                // Length of the edge inside the ball: all of it (counted from its lower end)
                // or up to the sphere.
                let len = if inside {
                    if s.mark[w as usize] != s.stamp {
                        s.mark[w as usize] = s.stamp;
                        s.stack.push(w);
                    }
                    if u < w { el } else { 0.0 }
                } else {
                    sphere_exit(o, r, pu, e) * el
                };
                if len > 0.0 && beta != 0.0 {
                    let f = beta * len / (el * el);
                    for i in 0..3 {
                        for j in 0..3 {
                            t[(i, j)] += f * e[i] * e[j];
                        }
                    }
                }
            }
        }
        t /= std::f64::consts::PI * r2;
        let mut ev: Vec<f64> = SymmetricEigen::new(t)
            .eigenvalues
            .iter()
            .map(|x| x.abs())
            .collect();
        ev.sort_unstable_by(|a, b| b.total_cmp(a));
        0.5 * (ev[0] + ev[1])
    }

    /// LMSDM_h at vertex v: the luminance, contrast and structure terms of the window of
    /// radius h around v, between this mesh's curvature `cd` and the matched curvature `cm`.
    fn window_distortion(&self, v: u32, h: f64, cd: &[f64], cm: &[f64], s: &mut Scratch) -> f64 {
        let o = self.pos[v as usize];
        let h2 = h * h;
        // Gaussian of standard deviation σ = h/2: exp(-d²/(2σ²)) = exp(-2 d²/h²).
        let weight = |d2: f64| (-2.0 * d2 / h2).exp();
        // Samples (weight, y value, x value); moments accumulated in two passes below.
        s.samples.clear();
        s.next();
        s.mark[v as usize] = s.stamp;
        s.stack.push(v);
        s.samples.push((1.0, cd[v as usize], cm[v as usize]));
        while let Some(u) = s.stack.pop() {
            let pu = self.pos[u as usize];
            for &(w, _) in self.neighbours(u) {
                let pw = self.pos[w as usize];
                let d2 = dist_sq(pw, o);
                if d2 < h2 {
                    if s.mark[w as usize] != s.stamp {
                        s.mark[w as usize] = s.stamp;
                        s.stack.push(w);
                        s.samples.push((weight(d2), cd[w as usize], cm[w as usize]));
                    }
                } else {
                    // Where the edge leaves the ball: values interpolated along it.
                    let t = sphere_exit(o, h, pu, sub(pw, pu));
                    let (u, w) = (u as usize, w as usize);
                    s.samples.push((
                        weight(h2),
                        cd[u] + t * (cd[w] - cd[u]),
                        cm[u] + t * (cm[w] - cm[u]),
                    ));
                }
            }
        }
        let samples = &s.samples;
        let sw: f64 = samples.iter().map(|s| s.0).sum();
        let my = samples.iter().map(|s| s.0 * s.1).sum::<f64>() / sw;
        let mx = samples.iter().map(|s| s.0 * s.2).sum::<f64>() / sw;
        let (mut vy, mut vx, mut cxy) = (0.0, 0.0, 0.0);
        for &(w, y, x) in samples {
            vy += w * (y - my) * (y - my);
            vx += w * (x - mx) * (x - mx);
            cxy += w * (x - mx) * (y - my);
        }
        let (sy, sx, cxy) = ((vy / sw).sqrt(), (vx / sw).sqrt(), cxy / sw);
        const K: f64 = 1.0;
        let l = (mx - my).abs() / (mx.max(my) + K);
        let c = (sx - sy).abs() / (sx.max(sy) + K);
        let st = (sx * sy - cxy).abs() / (sx * sy + K);
        let [a, b, g] = WEIGHTS;
        (a * l + b * c + g * st) / (a + b + g)
    }
}

/// The parameter t in [0, 1] where p + t e leaves the ball of centre o and radius r, for p
/// inside it (1 when the segment stays inside).
fn sphere_exit(o: [f64; 3], r: f64, p: [f64; 3], e: [f64; 3]) -> f64 {
    let w = sub(p, o);
    let a = dot(e, e);
    if a == 0.0 {
        return 0.0;
    }
    let b = 2.0 * dot(e, w);
    let c = dot(w, w) - r * r;
    let disc = (b * b - 4.0 * a * c).max(0.0);
    ((-b + disc.sqrt()) / (2.0 * a)).clamp(0.0, 1.0)
}

/// Triangles of a surface bucketed into a uniform grid (`grid::TriangleGrid`), for
/// nearest-point queries that also return the triangle and the barycentric coordinates.
struct Grid<'s> {
    surface: &'s Surface<'s>,
    cells: TriangleGrid,
}

impl<'s> Grid<'s> {
    fn new(surface: &'s Surface<'s>) -> Grid<'s> {
        let pos = surface.pos;
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for &v in &surface.verts {
            for k in 0..3 {
                lo[k] = lo[k].min(pos[v as usize][k]);
                hi[k] = hi[k].max(pos[v as usize][k]);
            }
        }
        Grid {
            surface,
            cells: TriangleGrid::new(pos, &surface.tris, lo, hi),
        }
    }

    /// Nearest triangle to p and p's projection on it in barycentric coordinates.
    fn nearest(&self, p: [f64; 3]) -> (u32, [f64; 3]) {
        let mut best = (f64::INFINITY, u32::MAX, [1.0, 0.0, 0.0]);
        self.cells.search(
            p,
            Ties::Visit,
            &mut best,
            |b| b.0,
            |best, f| {
                let t = self.surface.tris[f as usize].map(|i| self.surface.pos[i as usize]);
                let (d, bary) = closest_on_triangle(p, t[0], t[1], t[2]);
                // Ties (a point on a shared edge or vertex) go to the lower triangle index, so
                // that the answer does not depend on the order of the cells visited.
                if d < best.0 || (d == best.0 && f < best.1) {
                    *best = (d, f, bary);
                }
            },
        );
        (best.1, best.2)
    }
}

/// Squared distance from p to the triangle abc and the barycentric coordinates of the nearest
/// point (Ericson, Real-Time Collision Detection, 5.1.5). Triangles here have non-zero area.
fn closest_on_triangle(p: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> (f64, [f64; 3]) {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    let bary = if d1 <= 0.0 && d2 <= 0.0 {
        [1.0, 0.0, 0.0]
    } else {
        let bp = sub(p, b);
        let d3 = dot(ab, bp);
        let d4 = dot(ac, bp);
        if d3 >= 0.0 && d4 <= d3 {
            [0.0, 1.0, 0.0]
        } else {
            let vc = d1 * d4 - d3 * d2;
            if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
                let v = d1 / (d1 - d3);
                [1.0 - v, v, 0.0]
            } else {
                let cp = sub(p, c);
                let d5 = dot(ab, cp);
                let d6 = dot(ac, cp);
                if d6 >= 0.0 && d5 <= d6 {
                    [0.0, 0.0, 1.0]
                } else {
                    let vb = d5 * d2 - d1 * d6;
                    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
                        let w = d2 / (d2 - d6);
                        [1.0 - w, 0.0, w]
                    } else {
                        let va = d3 * d6 - d5 * d4;
                        if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
                            let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
                            [0.0, 1.0 - w, w]
                        } else {
                            let denom = 1.0 / (va + vb + vc);
                            let v = vb * denom;
                            let w = vc * denom;
                            [1.0 - v - w, v, w]
                        }
                    }
                }
            }
        }
    };
    let q = [0, 1, 2].map(|k| bary[0] * a[k] + bary[1] * b[k] + bary[2] * c[k]);
    (dist_sq(p, q), bary)
}

#[inline]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

#[inline]
fn dist_sq(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = sub(a, b);
    dot(d, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn barycentric_projection_regions() {
        let (a, b, c) = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        let (d, w) = closest_on_triangle([0.25, 0.25, 2.0], a, b, c);
        assert!((d - 4.0).abs() < 1e-15 && (w[0] - 0.5).abs() < 1e-15);
        let (d, w) = closest_on_triangle([-1.0, -1.0, 0.0], a, b, c);
        assert_eq!((d, w), (2.0, [1.0, 0.0, 0.0]));
        let (d, w) = closest_on_triangle([1.0, 1.0, 0.0], a, b, c);
        assert!((d - 0.5).abs() < 1e-15 && (w[1] - 0.5).abs() < 1e-15 && w[0] == 0.0);
    }

    #[test]
    fn sphere_exit_of_a_segment() {
        // From the centre along x, radius 0.5: leaves at t = 0.5 of a unit edge.
        let t = sphere_exit([0.0; 3], 0.5, [0.0; 3], [1.0, 0.0, 0.0]);
        assert!((t - 0.5).abs() < 1e-15);
        assert_eq!(sphere_exit([0.0; 3], 2.0, [0.0; 3], [1.0, 0.0, 0.0]), 1.0);
    }
}
