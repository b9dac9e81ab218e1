//! Section 3, Algorithm 1: trimming by α (eqs. 5-6), κ layers across w2 (eqs. 7-8), patches of
//! equal area A_p = A_t / N (eq. 9) swept along w1, each triangle's area clipped to its layer.

use crate::align::Frame;
use crate::mesh::{Mesh, cross, norm, sub};
use rayon::prelude::*;

/// One patch of Algorithm 1.
#[derive(Debug, Clone, PartialEq)]
pub struct Patch {
    /// Layer index i - 1 (0-based).
    pub layer: usize,
    /// Position of the patch within its layer's sweep (0-based).
    pub index_in_layer: usize,
    /// Vertices kept for the spectral stage, sorted ascending (small disconnected pieces
    /// already removed).
    pub vertices: Vec<u32>,
    /// Clipped area of the faces the sweep counted while this patch was growing (A_p up to
    /// the residue carried in and the overshoot of its last face).
    pub swept_area: f64,
    /// False for the last patch of each layer (line 20 of Algorithm 1) and for patches left
    /// with too few vertices for a stable spectrum.
    pub usable: bool,
}

/// The result of Algorithm 1 on one mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Segmentation {
    pub patches: Vec<Patch>,
    /// Patch of each vertex (index into `patches`), or -1 for trimmed or dropped vertices.
    pub labels: Vec<i32>,
    /// A_t, the area of the trimmed object.
    pub trimmed_area: f64,
    /// A_p = A_t / N.
    pub target_area: f64,
}

pub(crate) struct SegmentParams {
    pub alpha: f64,
    pub layers: usize,
    pub patches: usize,
    pub min_patch_vertices: usize,
    /// A connected piece of a patch with fewer than this fraction of its vertices is dropped.
    pub min_piece_fraction: f64,
    /// Umbrella smoothing steps (λ = 1/2) applied to a copy of the positions before the sweep.
    pub smoothing: usize,
    /// The inner layer boundaries of eq. 7 moved along +w2 by this fraction of a layer's
    /// height; 0 in the paper (issue 27: `methods::patches` moves them off a symmetry plane).
    pub layer_offset: f64,
}

/// Low-pass copy of the positions that the segmentation sweeps instead of the raw ones.
///
/// The watermark lives in the top of each patch's spectrum; areas and sort keys taken after a
/// few umbrella steps barely see it, so the watermarked mesh is cut where the original was.
/// The raw areas of eq. 9 move by about a percent under embedding, and through the cumulative
/// sweep that shifts nearly every patch boundary (measured: 64 of 64 carriers changed).
pub(crate) fn low_pass(mesh: &Mesh, positions: &[[f64; 3]], steps: usize) -> Vec<[f64; 3]> {
    let mut cur = positions.to_vec();
    let mut next = cur.clone();
    for _ in 0..steps {
        // Each output depends on the previous step alone: parallel and still bit-identical.
        next.par_iter_mut().enumerate().for_each(|(v, out)| {
            let nb = mesh.neighbours.row(v);
            if nb.is_empty() {
                *out = cur[v];
                return;
            }
            let mut m = [0.0; 3];
            for &u in nb {
                for k in 0..3 {
                    m[k] += cur[u as usize][k];
                }
            }
            let inv = 1.0 / nb.len() as f64;
            *out = [0, 1, 2].map(|k| 0.5 * cur[v][k] + 0.5 * m[k] * inv);
        });
        std::mem::swap(&mut cur, &mut next);
    }
    cur
}

/// Σ f(i) for i < n in a fixed order of fixed-size chunks: parallel, and the same bits
/// whatever the thread count.
fn ordered_sum(n: usize, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    const CHUNK: usize = 1 << 14;
    let parts: Vec<f64> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| (c * CHUNK..((c + 1) * CHUNK).min(n)).map(&f).sum::<f64>())
        .collect();
    parts.into_iter().sum()
}

/// Area of the part of triangle `t` (in frame coordinates) with lo[k] <= t_k <= hi[k] for the
/// first two axes: Sutherland-Hodgman against at most four axis planes.
pub(crate) fn clipped_area(t: [[f64; 3]; 3], lo: [f64; 2], hi: [f64; 2]) -> f64 {
    let inside = |p: &[f64; 3]| p[0] >= lo[0] && p[0] <= hi[0] && p[1] >= lo[1] && p[1] <= hi[1];
    if t.iter().all(inside) {
        return 0.5 * norm(cross(sub(t[1], t[0]), sub(t[2], t[0])));
    }
    let mut poly: Vec<[f64; 3]> = t.to_vec();
    for (axis, bound, keep_below) in [
        (0, lo[0], false),
        (0, hi[0], true),
        (1, lo[1], false),
        (1, hi[1], true),
    ] {
        if !bound.is_finite() || poly.is_empty() {
            continue;
        }
        let d = |p: &[f64; 3]| {
            if keep_below {
                bound - p[axis]
            } else {
                p[axis] - bound
            }
        };
        let mut out = Vec::with_capacity(poly.len() + 2);
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            let (da, db) = (d(&a), d(&b));
            if da >= 0.0 {
                out.push(a);
            }
            if (da >= 0.0) != (db >= 0.0) {
                let s = da / (da - db);
                out.push([
                    a[0] + s * (b[0] - a[0]),
                    a[1] + s * (b[1] - a[1]),
                    a[2] + s * (b[2] - a[2]),
                ]);
            }
        }
        poly = out;
    }
    if poly.len() < 3 {
        return 0.0;
    }
    let mut n = [0.0; 3];
    for i in 1..poly.len() - 1 {
        let c = cross(sub(poly[i], poly[0]), sub(poly[i + 1], poly[0]));
        n = [n[0] + c[0], n[1] + c[1], n[2] + c[2]];
    }
    0.5 * norm(n)
}

/// Algorithm 1 on the mesh with the given positions (the mesh's own, or moved ones).
pub(crate) fn segment(
    mesh: &Mesh,
    positions: &[[f64; 3]],
    frame: &Frame,
    sp: &SegmentParams,
) -> Segmentation {
    let n = positions.len();
    let smooth = low_pass(mesh, positions, sp.smoothing);
    let local: Vec<[f64; 3]> = smooth.par_iter().map(|&p| frame.to_local(p)).collect();
    // Welded triangles: duplicates of a vertex are one vertex for the sweep.
    let tris = &mesh.welded;
    let tri_local = |f: usize| tris[f].map(|i| local[i as usize]);

    // Eq. 5: the trimming planes along w1.
    let (mut xmin, mut xmax) = (f64::INFINITY, f64::NEG_INFINITY);
    for (p, _) in local.iter().zip(mesh.in_use.iter()).filter(|(_, u)| **u) {
        xmin = xmin.min(p[0]);
        xmax = xmax.max(p[0]);
    }
    let b_min = (xmax - xmin) * sp.alpha + xmin;
    let b_max = (xmax - xmin) * (1.0 - sp.alpha) + xmin;
    // Eq. 6: the trimmed object O_T.
    // Eq. 6: the trimmed object O_T; welded copies and vertices no face uses take no part.
    let trimmed: Vec<bool> = local
        .iter()
        .zip(mesh.in_use.iter())
        .map(|(p, &used)| used && p[0] >= b_min && p[0] < b_max)
        .collect();
    let trimmed_area = ordered_sum(tris.len(), |f| {
        clipped_area(
            tri_local(f),
            [b_min, f64::NEG_INFINITY],
            [b_max, f64::INFINITY],
        )
    });
    let target_area = trimmed_area / sp.patches as f64;

    // Eq. 7: κ + 1 layer boundaries across w2, over the trimmed vertices.
    let (mut ymin, mut ymax) = (f64::INFINITY, f64::NEG_INFINITY);
    for (p, _) in local.iter().zip(&trimmed).filter(|(_, t)| **t) {
        ymin = ymin.min(p[1]);
        ymax = ymax.max(p[1]);
    }
    let kappa = sp.layers;
    let height = (ymax - ymin) / kappa as f64;
    let offset = sp.layer_offset;
    let bound = |i: usize| {
        if i == 0 {
            f64::NEG_INFINITY
        } else if i == kappa {
            f64::INFINITY
        } else if offset == 0.0 {
            ymin + height * i as f64
        } else {
            ymin + height * (i as f64 + offset)
        }
    };
    // Eq. 8: layer of each trimmed vertex (-1 outside O_T); the top boundary closes the last layer.
    let layer_of: Vec<i32> = (0..n)
        .map(|v| {
            if !trimmed[v] {
                return -1;
            }
            let l = if offset == 0.0 {
                ((local[v][1] - ymin) / height).floor()
            } else {
                ((local[v][1] - ymin) / height - offset).floor()
            };
            (if l.is_finite() {
                l.max(0.0) as usize
            } else {
                0
            })
            .min(kappa - 1) as i32
        })
        .collect();

    // The layers are swept independently (in parallel; each sweep in its own order, so the
    // result does not depend on the thread count): per layer, the patch of each of its
    // vertices (numbered within the layer) and the swept area of each patch.
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); kappa];
    for v in 0..n {
        if layer_of[v] >= 0 {
            members[layer_of[v] as usize].push(v as u32);
        }
    }
    type Sweep = (Vec<(u32, u32)>, Vec<f64>);
    let sweeps: Vec<Sweep> = members
        .into_par_iter()
        .enumerate()
        .map_init(
            || (vec![u32::MAX; tris.len()], vec![false; n]),
            |(face_stamp, assigned), (layer, mut order)| {
                // Ascending x; ties (rare) broken by the other coordinates so that re-ordering
                // the file cannot change the sweep.
                order.sort_by(|&a, &b| {
                    let (pa, pb) = (local[a as usize], local[b as usize]);
                    pa[0]
                        .total_cmp(&pb[0])
                        .then(pa[1].total_cmp(&pb[1]))
                        .then(pa[2].total_cmp(&pb[2]))
                        .then(a.cmp(&b))
                });
                let mut labelled = Vec::with_capacity(order.len());
                let mut areas = Vec::new();
                if order.is_empty() {
                    return (labelled, areas);
                }
                let lo = [b_min, bound(layer)];
                let hi = [b_max, bound(layer + 1)];
                let mut seg = 0u32;
                areas.push(0.0);
                let mut acc = 0.0;
                for &v in &order {
                    let v = v as usize;
                    let mut label = seg;
                    // This thread's `assigned` is only read for this layer's vertices, which
                    // only this sweep writes.
                    assigned[v] = true;
                    for &f in mesh.vertex_faces.row(v) {
                        let f = f as usize;
                        if face_stamp[f] == layer as u32 {
                            continue;
                        }
                        // Out-of-layer vertices count as assigned: a face crossing a layer
                        // boundary would otherwise never be counted.
                        if tris[f]
                            .iter()
                            .all(|&u| layer_of[u as usize] != layer as i32 || assigned[u as usize])
                        {
                            face_stamp[f] = layer as u32;
                            let a_in = clipped_area(tri_local(f), lo, hi);
                            acc += a_in;
                            areas[seg as usize] += a_in;
                            if acc > target_area {
                                seg += 1;
                                areas.push(0.0);
                                label = seg;
                                acc -= target_area;
                            }
                        }
                    }
                    labelled.push((v as u32, label));
                }
                for &v in &order {
                    assigned[v as usize] = false;
                }
                (labelled, areas)
            },
        )
        .collect();
    let mut labels = vec![-1i32; n];
    let mut patch_layer: Vec<(usize, usize, f64)> = Vec::new(); // (layer, index in layer, swept area)
    let mut last_of_layer = Vec::with_capacity(kappa);
    for (layer, (labelled, areas)) in sweeps.into_iter().enumerate() {
        if areas.is_empty() {
            continue;
        }
        let first = patch_layer.len();
        for (v, l) in labelled {
            labels[v as usize] = (first + l as usize) as i32;
        }
        patch_layer.extend(areas.into_iter().enumerate().map(|(i, a)| (layer, i, a)));
        last_of_layer.push(patch_layer.len() - 1);
    }

    let mut patches: Vec<Patch> = patch_layer
        .iter()
        .enumerate()
        .map(|(i, &(layer, index_in_layer, swept_area))| Patch {
            layer,
            index_in_layer,
            vertices: Vec::new(),
            swept_area,
            usable: !last_of_layer.contains(&i),
        })
        .collect();
    for v in 0..n {
        // Only representatives enter a patch: the spectral graph is over welded vertices.
        if labels[v] >= 0 && mesh.rep[v] as usize == v {
            patches[labels[v] as usize].vertices.push(v as u32);
        }
    }
    // Patches are disjoint and a piece search reads only its own patch's labels, so every
    // patch is searched at once and the drops applied after.
    let dropped: Vec<Vec<u32>> = patches
        .par_iter_mut()
        .enumerate()
        .map(|(i, patch)| {
            let d = drop_small_pieces(mesh, &labels, i as i32, patch, sp.min_piece_fraction);
            if patch.vertices.len() < sp.min_patch_vertices {
                patch.usable = false;
            }
            d
        })
        .collect();
    for v in dropped.into_iter().flatten() {
        labels[v as usize] = -1;
    }
    for v in 0..n {
        // Welded copies carry their representative's label.
        labels[v] = labels[mesh.rep[v] as usize];
    }
    Segmentation {
        patches,
        labels,
        trimmed_area,
        target_area,
    }
}

/// Removes connected pieces of the patch (in its induced subgraph) smaller than `fraction` of
/// its vertices: watermarking such islands would show (section 3, last paragraph).
/// Returns the dropped vertices, whose labels the caller clears.
fn drop_small_pieces(
    mesh: &Mesh,
    labels: &[i32],
    id: i32,
    patch: &mut Patch,
    fraction: f64,
) -> Vec<u32> {
    let verts = &patch.vertices;
    let mut piece = vec![usize::MAX; verts.len()];
    let local_index = |v: u32| verts.binary_search(&v).ok();
    let mut sizes = Vec::new();
    let mut stack = Vec::new();
    for s in 0..verts.len() {
        if piece[s] != usize::MAX {
            continue;
        }
        let c = sizes.len();
        sizes.push(0usize);
        piece[s] = c;
        stack.push(s);
        while let Some(i) = stack.pop() {
            sizes[c] += 1;
            for &u in mesh.neighbours.row(verts[i] as usize) {
                if labels[u as usize] == id {
                    if let Some(j) = local_index(u) {
                        if piece[j] == usize::MAX {
                            piece[j] = c;
                            stack.push(j);
                        }
                    }
                }
            }
        }
    }
    if sizes.len() <= 1 {
        return Vec::new();
    }
    let min = fraction * verts.len() as f64;
    let keep: Vec<bool> = sizes.iter().map(|&s| s as f64 >= min).collect();
    let mut kept = Vec::with_capacity(verts.len());
    let mut dropped = Vec::new();
    for (i, &v) in verts.iter().enumerate() {
        if keep[piece[i]] {
            kept.push(v);
        } else {
            dropped.push(v);
        }
    }
    patch.vertices = kept;
    dropped
}

#[cfg(test)]
mod tests {
    use super::clipped_area;

    #[test]
    fn clipped_triangle_areas_are_exact() {
        // Right triangle (0,0)-(2,0)-(0,2), area 2, tilted out of the plane by z = x.
        let t = [[0.0, 0.0, 0.0], [2.0, 0.0, 2.0], [0.0, 2.0, 0.0]];
        let tilt = 2f64.sqrt();
        let inf = f64::INFINITY;
        assert!((clipped_area(t, [-inf, -inf], [inf, inf]) - 2.0 * tilt).abs() < 1e-12);
        // x <= 1 keeps the trapezoid of planar area 2 - 0.5.
        assert!((clipped_area(t, [-inf, -inf], [1.0, inf]) - 1.5 * tilt).abs() < 1e-12);
        // x >= 1 keeps the corner triangle of planar area 0.5.
        assert!((clipped_area(t, [1.0, -inf], [inf, inf]) - 0.5 * tilt).abs() < 1e-12);
        // The unit square [0,1]^2 lies wholly inside: planar area 1.
        assert!((clipped_area(t, [0.0, 0.0], [1.0, 1.0]) - tilt).abs() < 1e-12);
        // Disjoint slab.
        assert_eq!(clipped_area(t, [3.0, -inf], [4.0, inf]), 0.0);
    }
}
