//! A low-poly asset as exporters produce them (issue 21): an open mesh of 3 parts with holes
//! and duplicate vertices, about 3,600 vertices, built deterministically from three of the
//! bundled meshes (`LOWPOLY_SOURCES`), for the acceptance "defaults embed a 48-bit payload into
//! an open 3-part low-poly mesh with holes and duplicate vertices, and read it back".
//!
//! - each source is simplified (`attacks::simplify`) to a low-poly count, centred and scaled
//!   (the first to a bounding-box diagonal of 1, the others to `SIDE_SCALE`) and the two small
//!   ones placed beside the first along x, apart from it: 3 connected components;
//! - holes: the faces around `HOLES` vertices (each vertex and its neighbours), spread by
//!   farthest-point sampling, are removed, and the vertices no face uses any more dropped;
//! - duplicates: each part is cut into charts by a grid of cubes (`CHART_CELLS`), as a UV
//!   unwrap cuts a mesh into islands, and every vertex on a chart border gets one copy per
//!   further chart, at the identical position, used by that chart's faces only (what an
//!   exporter writes at UV seams: the surface is not torn, its indices are);
//! - positions are rounded to f32, so that the float32 files `to_ply_f32` and `to_obj` write
//!   hold exactly the mesh returned.

use super::attacks::{bounding_box, compact, simplify};

/// The bundled meshes (`data/meshes/`) the asset is made from, in the order `lowpoly` takes
/// them: the main part, then the two small parts beside it.
pub const LOWPOLY_SOURCES: [&str; 3] = ["homer.obj", "spot.obj", "fandisk.obj"];

/// Faces each source keeps after simplification: 2,502 + 382 + 382 vertices of the closed
/// sources (V ≈ F / 2), before the seams add their copies. Sources and counts where
/// meshoptimizer leaves no non-manifold edge (bunny at 4,700-5,600 faces and cow at 760 keep
/// 1-3 edges of three faces).
const FACES: [usize; 3] = [5000, 760, 760];

/// Bounding-box diagonal of the two small parts (the main part's is 1).
const SIDE_SCALE: f64 = 0.45;

/// Holes cut in each part: 4 in the main part, 1 in each small one.
const HOLES: [usize; 3] = [4, 1, 1];

/// Chart grid per part, in cells along the bounding box's longest side.
const CHART_CELLS: [f64; 3] = [3.0, 2.0, 2.0];

/// The asset: positions (f32 values) and triangles.
pub type LowPoly = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// The low-poly asset from the three meshes of `LOWPOLY_SOURCES` (positions and triangles as
/// read from the files, in that order).
pub fn lowpoly(sources: [(&[[f64; 3]], &[[u32; 3]]); 3]) -> LowPoly {
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut right_of_main = 0.0;
    let mut left_of_main = 0.0;
    for (k, (p, t)) in sources.into_iter().enumerate() {
        // As f32 first: the same asset whether the files were read as f32 or f64.
        let p: Vec<[f64; 3]> = p.iter().map(|q| q.map(|x| x as f32 as f64)).collect();
        let keep = FACES[k] as f64 / t.len().max(1) as f64;
        let (mut p, t) = simplify(&p, t, keep);
        // Centre and scale by the bounding box.
        let (lo, hi) = bounding_box(&p);
        let c = [0, 1, 2].map(|d| 0.5 * (lo[d] + hi[d]));
        let diag = (0..3)
            .map(|d| (hi[d] - lo[d]).powi(2))
            .sum::<f64>()
            .sqrt()
            .max(f64::MIN_POSITIVE);
        let s = if k == 0 { 1.0 } else { SIDE_SCALE } / diag;
        for q in &mut p {
            *q = [0, 1, 2].map(|d| (q[d] - c[d]) * s);
        }
        // Beside the main part along x, a tenth of its diagonal apart.
        let half = 0.5 * (hi[0] - lo[0]) * s;
        let shift = match k {
            0 => {
                right_of_main = half;
                left_of_main = -half;
                0.0
            }
            1 => right_of_main + 0.1 + half,
            _ => left_of_main - 0.1 - half,
        };
        for q in &mut p {
            q[0] += shift;
        }
        let t = cut_holes(&p, &t, HOLES[k]);
        let (p, t) = compact(&p, &t);
        let (p, t) = split_charts(&p, &t, CHART_CELLS[k]);
        let base = positions.len() as u32;
        positions.extend(p);
        triangles.extend(t.iter().map(|f| f.map(|i| i + base)));
    }
    for q in &mut positions {
        *q = q.map(|x| x as f32 as f64);
    }
    (positions, triangles)
}

/// The asset from the `LOWPOLY_SOURCES` files in `dir` (`data/meshes/` of the repository),
/// read with the library's own reader.
#[cfg(feature = "formats")]
pub fn from_dir(dir: impl AsRef<std::path::Path>) -> Result<LowPoly, String> {
    let read = |name: &str| {
        let path = dir.as_ref().join(name);
        crate::formats::read(&path.to_string_lossy())
    };
    let [a, b, c] = [0, 1, 2].map(|k| read(LOWPOLY_SOURCES[k]));
    let (a, b, c) = (a?, b?, c?);
    Ok(lowpoly([
        (&a.positions, &a.triangles),
        (&b.positions, &b.triangles),
        (&c.positions, &c.triangles),
    ]))
}

/// `t` without the faces around `holes` vertices spread by farthest-point sampling (from the
/// vertex farthest from the centroid): each vertex's faces and its neighbours' faces.
fn cut_holes(p: &[[f64; 3]], t: &[[u32; 3]], holes: usize) -> Vec<[u32; 3]> {
    let n = p.len();
    let dist = |a: [f64; 3], b: [f64; 3]| (0..3).map(|d| (a[d] - b[d]).powi(2)).sum::<f64>();
    let mut centroid = [0.0; 3];
    for q in p {
        for d in 0..3 {
            centroid[d] += q[d] / n as f64;
        }
    }
    let farthest = |from: &[f64]| -> usize {
        (0..n)
            .max_by(|&a, &b| from[a].total_cmp(&from[b]).then(b.cmp(&a)))
            .expect("a simplified mesh has vertices")
    };
    let mut nearest: Vec<f64> = p.iter().map(|&q| dist(q, centroid)).collect();
    let mut centres = Vec::new();
    for _ in 0..holes {
        let v = farthest(&nearest);
        centres.push(v);
        for (i, q) in p.iter().enumerate() {
            nearest[i] = nearest[i].min(dist(*q, p[v]));
        }
    }
    let mut ring = vec![false; n];
    for &v in &centres {
        ring[v] = true;
        for f in t {
            if f.contains(&(v as u32)) {
                for &i in f {
                    ring[i as usize] = true;
                }
            }
        }
    }
    t.iter()
        .filter(|f| !f.iter().any(|&i| ring[i as usize]))
        .copied()
        .collect()
}

/// Splits the vertices on chart borders: charts are the cubes of a grid of `cells` cells
/// along the bounding box's longest side, a face's chart the cube of its centroid; a vertex
/// used by faces of several charts keeps its index in the first (lowest chart number) and
/// gets an appended copy for each other chart.
fn split_charts(p: &[[f64; 3]], t: &[[u32; 3]], cells: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let (lo, hi) = bounding_box(p);
    let side = (0..3).map(|d| hi[d] - lo[d]).fold(0.0, f64::max) / cells;
    let chart = |f: &[u32; 3]| -> [i64; 3] {
        [0, 1, 2].map(|d| {
            let c = f.iter().map(|&i| p[i as usize][d]).sum::<f64>() / 3.0;
            ((c - lo[d]) / side).floor() as i64
        })
    };
    let charts: Vec<[i64; 3]> = t.iter().map(chart).collect();
    // Each vertex's charts, in order of first use by the lowest chart.
    let mut first: Vec<Option<[i64; 3]>> = vec![None; p.len()];
    for (f, c) in t.iter().zip(&charts) {
        for &i in f {
            let e = &mut first[i as usize];
            if e.is_none_or(|x| *c < x) {
                *e = Some(*c);
            }
        }
    }
    let mut positions = p.to_vec();
    let mut copies: std::collections::BTreeMap<(u32, [i64; 3]), u32> = Default::default();
    let mut triangles = Vec::with_capacity(t.len());
    for (f, c) in t.iter().zip(&charts) {
        triangles.push(f.map(|i| {
            if first[i as usize] == Some(*c) {
                return i;
            }
            *copies.entry((i, *c)).or_insert_with(|| {
                positions.push(p[i as usize]);
                (positions.len() - 1) as u32
            })
        }));
    }
    (positions, triangles)
}

/// A binary little-endian PLY of float32 positions and triangles (`vertex_indices` as a
/// uchar-counted list of uint), as exporters write low-poly assets.
pub fn to_ply_f32(positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> Vec<u8> {
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\ncomment spectralmark low-poly asset (eval::lowpoly)\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        positions.len(),
        triangles.len()
    )
    .into_bytes();
    for q in positions {
        for &x in q {
            out.extend((x as f32).to_le_bytes());
        }
    }
    for f in triangles {
        out.push(3);
        for &i in f {
            out.extend(i.to_le_bytes());
        }
    }
    out
}

/// An OBJ of the positions (each the exact decimal of its f32 value, so that it reads back
/// as the same number) and triangles.
pub fn to_obj(positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> String {
    use std::fmt::Write as _;
    let mut s = String::from("# spectralmark low-poly asset (eval::lowpoly)\n");
    for q in positions {
        let q = q.map(|x| x as f32 as f64);
        let _ = writeln!(s, "v {:?} {:?} {:?}", q[0], q[1], q[2]);
    }
    for f in triangles {
        let _ = writeln!(s, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    s
}
