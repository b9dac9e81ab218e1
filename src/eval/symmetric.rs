//! Mirror-symmetric test meshes (issue 27): half of a mesh reflected across a plane, the way
//! characters, vehicles and furniture are modelled. The third-order moment across the plane
//! of such a mesh is exactly 0, so the aligned frame's sign along its normal is decided by
//! rounding alone: the hardest case for the frame of section 2.

use std::collections::HashMap;

type Positions = Vec<[f64; 3]>;
type Triangles = Vec<[u32; 3]>;

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The part of the mesh on the side `(x - point) · normal >= 0`, cut exactly at the plane
/// (triangles across it are clipped, new vertices on the plane shared along each cut edge),
/// and its reflection across the plane, welded along the cut. A closed input gives a closed,
/// exactly mirror-symmetric output; the reflected half winds the other way so that both
/// halves keep the input's orientation. Vertices closer to the plane than a quarter of the
/// mean edge are moved onto it first, so that the cut leaves no sliver triangles at the seam
/// (slivers would carry most of a mark whose weights are cotangents, and any smoothing would
/// then erase it: a property of the test mesh, not of the method).
pub fn mirror_half(
    pos: &[[f64; 3]],
    tris: &[[u32; 3]],
    point: [f64; 3],
    normal: [f64; 3],
) -> (Positions, Triangles) {
    let len = dot(normal, normal).sqrt();
    let n = normal.map(|x| x / len);
    let (mut sum, mut count) = (0.0, 0usize);
    for t in tris {
        for k in 0..3 {
            let (a, b) = (pos[t[k] as usize], pos[t[(k + 1) % 3] as usize]);
            sum += dot(
                [a[0] - b[0], a[1] - b[1], a[2] - b[2]],
                [a[0] - b[0], a[1] - b[1], a[2] - b[2]],
            )
            .sqrt();
            count += 1;
        }
    }
    let eps = 0.25 * sum / count.max(1) as f64;
    let side: Vec<f64> = pos
        .iter()
        .map(|&p| {
            let s = dot([p[0] - point[0], p[1] - point[1], p[2] - point[2]], n);
            if s.abs() <= eps { 0.0 } else { s }
        })
        .collect();
    let on_plane = |p: [f64; 3], s: f64| [0, 1, 2].map(|d| p[d] - s * n[d]);
    // Output vertices: kept input vertices (projected onto the plane when on it), then the
    // cut points of edges across the plane.
    let mut out: Positions = Vec::new();
    let mut plane: Vec<bool> = Vec::new();
    let mut kept = vec![u32::MAX; pos.len()];
    let mut keep = |i: usize, out: &mut Positions, plane: &mut Vec<bool>| -> u32 {
        if kept[i] == u32::MAX {
            kept[i] = out.len() as u32;
            out.push(if side[i] == 0.0 {
                on_plane(
                    pos[i],
                    dot(
                        [
                            pos[i][0] - point[0],
                            pos[i][1] - point[1],
                            pos[i][2] - point[2],
                        ],
                        n,
                    ),
                )
            } else {
                pos[i]
            });
            plane.push(side[i] == 0.0);
        }
        kept[i]
    };
    let mut cuts: HashMap<(u32, u32), u32> = HashMap::new();
    let mut half: Triangles = Vec::new();
    for t in tris {
        let s = t.map(|i| side[i as usize]);
        if s.iter().all(|&x| x >= 0.0) {
            let a = t.map(|i| keep(i as usize, &mut out, &mut plane));
            if s.iter().any(|&x| x > 0.0) {
                half.push(a);
            }
            continue;
        }
        if s.iter().all(|&x| x <= 0.0) {
            continue;
        }
        // Sutherland-Hodgman against the half-space s >= 0.
        let mut poly: Vec<u32> = Vec::with_capacity(4);
        for k in 0..3 {
            let (i, j) = (t[k] as usize, t[(k + 1) % 3] as usize);
            let (si, sj) = (side[i], side[j]);
            if si >= 0.0 {
                poly.push(keep(i, &mut out, &mut plane));
            }
            if (si > 0.0 && sj < 0.0) || (si < 0.0 && sj > 0.0) {
                let key = (i.min(j) as u32, i.max(j) as u32);
                let id = *cuts.entry(key).or_insert_with(|| {
                    let (a, b) = (key.0 as usize, key.1 as usize);
                    let w = side[a] / (side[a] - side[b]);
                    let p = [0, 1, 2].map(|d| pos[a][d] + w * (pos[b][d] - pos[a][d]));
                    let s = dot([p[0] - point[0], p[1] - point[1], p[2] - point[2]], n);
                    out.push(on_plane(p, s));
                    plane.push(true);
                    (out.len() - 1) as u32
                });
                poly.push(id);
            }
        }
        for k in 1..poly.len().saturating_sub(1) {
            half.push([poly[0], poly[k], poly[k + 1]]);
        }
    }
    // Reflect: vertices on the plane are shared, the others get a mirror image.
    let base = out.len();
    let mut image = vec![u32::MAX; base];
    for i in 0..base {
        if plane[i] {
            image[i] = i as u32;
        } else {
            let p = out[i];
            let s = dot([p[0] - point[0], p[1] - point[1], p[2] - point[2]], n);
            image[i] = out.len() as u32;
            out.push([0, 1, 2].map(|d| p[d] - 2.0 * s * n[d]));
        }
    }
    let mut all = half.clone();
    all.extend(half.iter().map(|t| {
        [
            image[t[0] as usize],
            image[t[2] as usize],
            image[t[1] as usize],
        ]
    }));
    crate::eval::attacks::compact(&out, &all)
}

/// A closed surface of revolution about the z axis (issue 27: a vase, a wheel): the profile
/// radius `r(t)` for heights t in [0, 1] (`rings` rings of `around` vertices, plus a pole at
/// each end), outward-facing. Its second moments about the two axes across z are equal (up to
/// the sampling's `around`-fold symmetry), so the aligned frame's w1 and w2 are ill-defined in
/// that plane: the case `align::NEAR_EQUAL_MOMENTS` names.
pub fn revolution(
    r: impl Fn(f64) -> f64,
    rings: usize,
    around: usize,
    height: f64,
) -> (Positions, Triangles) {
    assert!(rings >= 2 && around >= 3);
    let mut pos = vec![[0.0, 0.0, 0.0]];
    for i in 0..rings {
        let t = (i as f64 + 0.5) / rings as f64;
        let rad = r(t);
        for j in 0..around {
            let a = std::f64::consts::TAU * j as f64 / around as f64;
            pos.push([rad * a.cos(), rad * a.sin(), t * height]);
        }
    }
    pos.push([0.0, 0.0, height]);
    let top = (pos.len() - 1) as u32;
    let at = |i: usize, j: usize| (1 + i * around + j % around) as u32;
    let mut tris = Vec::new();
    for j in 0..around {
        tris.push([0, at(0, j + 1), at(0, j)]);
        tris.push([top, at(rings - 1, j), at(rings - 1, j + 1)]);
    }
    for i in 0..rings - 1 {
        for j in 0..around {
            tris.push([at(i, j), at(i, j + 1), at(i + 1, j + 1)]);
            tris.push([at(i, j), at(i + 1, j + 1), at(i + 1, j)]);
        }
    }
    (pos, tris)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mirrored_tetrahedron_is_symmetric_and_closed() {
        let pos = vec![
            [0.3, 0.1, 0.0],
            [1.0, 0.2, 0.1],
            [0.1, 1.0, 0.3],
            [0.2, 0.3, 1.0],
        ];
        let tris = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
        let (p, t) = mirror_half(&pos, &tris, [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]);
        // Every vertex has its mirror image.
        for q in &p {
            let m = [1.0 - q[0], q[1], q[2]];
            assert!(
                p.iter()
                    .any(|r| (0..3).all(|d| (r[d] - m[d]).abs() < 1e-12)),
                "{q:?}"
            );
        }
        // Closed: every edge is used twice, once in each direction.
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for tr in &t {
            for k in 0..3 {
                let (a, b) = (tr[k], tr[(k + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
            }
        }
        assert!(edges.values().all(|&c| c == 0), "{edges:?}");
    }
}
