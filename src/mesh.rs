//! Validated triangle mesh: borrowed buffers plus the adjacency every later stage needs.

use crate::error::{Error, Result};

pub use crate::limits::{MAX_TRIANGLES, MAX_VERTICES};
use rayon::prelude::*;

/// Upper bound of the bytes a mesh costs the library per vertex and per triangle, outside the
/// patch spectra: the copies of the input, the welded adjacency and the sorts of `Mesh::new`,
/// the aligned and smoothed copies of the positions and the segmentation's labels. Per
/// triangle: the input's and the welded copy (24), its part (4), its three places in the
/// vertices' face lists (12), its six directed edges while the neighbour lists are formed
/// (24), and a file's bytes for it (a binary PLY's 13, an OBJ's 20-40): 96 (256 when
/// `Mesh::new` held hash maps of every edge and vertex, which refused a 12.4M-vertex mesh
/// within the default 8 GiB; the surface method's embedding of a 2.2M-vertex PLY peaks at
/// 743 MiB for the whole process, 349 bytes per vertex with its two triangles).
pub(crate) const BYTES_PER_VERTEX: u64 = 320;
pub(crate) const BYTES_PER_TRIANGLE: u64 = 96;

/// `Error::MeshTooLarge` beyond `MAX_VERTICES` or `MAX_TRIANGLES`.
pub(crate) fn check_size(vertices: usize, triangles: usize) -> Result<()> {
    if vertices > MAX_VERTICES || triangles > MAX_TRIANGLES {
        return Err(Error::MeshTooLarge {
            vertices,
            triangles,
        });
    }
    Ok(())
}

/// Estimated bytes for a mesh of this size outside the patch spectra (an upper bound).
pub(crate) fn linear_memory(vertices: usize, triangles: usize) -> u64 {
    (vertices as u64)
        .saturating_mul(BYTES_PER_VERTEX)
        .saturating_add((triangles as u64).saturating_mul(BYTES_PER_TRIANGLE))
}

/// Compressed sparse rows: `items[offsets[i]..offsets[i + 1]]` belong to row `i`.
#[derive(Debug, Clone)]
pub(crate) struct Csr {
    pub offsets: Vec<u32>,
    pub items: Vec<u32>,
}

impl Csr {
    #[inline]
    pub fn row(&self, i: usize) -> &[u32] {
        &self.items[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Builds rows from (row, item) pairs; items keep the order of `pairs` within a row.
    fn from_pairs(rows: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) -> Csr {
        let mut offsets = vec![0u32; rows + 1];
        for (r, _) in pairs.clone() {
            offsets[r as usize + 1] += 1;
        }
        for i in 0..rows {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let mut items = vec![0u32; offsets[rows] as usize];
        for (r, it) in pairs {
            items[fill[r as usize] as usize] = it;
            fill[r as usize] += 1;
        }
        Csr { offsets, items }
    }
}

/// How the mesh is put together, as the analysis sees it (see `Mesh::topology`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Topology {
    /// Connected parts (through shared, welded vertices).
    pub parts: usize,
    /// Boundary loops (connected sets of edges used by one face): 0 for a closed mesh.
    pub boundary_loops: usize,
    pub boundary_edges: usize,
    /// Edges used by more than two faces.
    pub non_manifold_edges: usize,
    /// Vertices at exactly the position of an earlier vertex, welded for the adjacency.
    pub welded_duplicates: usize,
    /// Vertices no face uses (ignored by the analysis, never moved).
    pub isolated_vertices: usize,
    /// Faces with a repeated vertex or zero area (no area, no moments).
    pub degenerate_faces: usize,
}

/// A boundary edge a→b as wound in its face, with its part and boundary loop.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BoundaryEdge {
    pub a: u32,
    pub b: u32,
    pub part: u32,
    pub lp: u32,
}

/// A triangle mesh checked once: every index in range, every coordinate finite, at least one
/// triangle with non-zero area. Positions are f64 xyz, triangles are u32 vertex triples.
///
/// Coincident vertices are welded for the analysis (the surface is not torn apart where a file
/// splits vertices for normals or UVs); the file's vertices are all kept and welded copies
/// always move together.
#[derive(Debug, Clone)]
pub struct Mesh<'a> {
    positions: &'a [[f64; 3]],
    triangles: &'a [[u32; 3]],
    /// Representative (lowest index at the same position) of each vertex.
    pub(crate) rep: Vec<u32>,
    /// Triangles over representatives.
    pub(crate) welded: Vec<[u32; 3]>,
    /// True for representatives that some face uses: the vertices the analysis works on.
    pub(crate) in_use: Vec<bool>,
    /// Part of each face.
    pub(crate) face_part: Vec<u32>,
    pub(crate) boundary: Vec<BoundaryEdge>,
    pub(crate) vertex_faces: Csr,
    pub(crate) neighbours: Csr,
    topology: Topology,
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        parent[x as usize] = parent[parent[x as usize] as usize];
        x = parent[x as usize];
    }
    x
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        // The smaller root wins, so labels do not depend on the order of unions.
        let (lo, hi) = (ra.min(rb), ra.max(rb));
        parent[hi as usize] = lo;
    }
}

/// Dense labels 0.. for the roots of `parent` over `items`, in order of first appearance.
fn compact(parent: &mut [u32], items: impl Iterator<Item = u32>) -> (Vec<u32>, usize) {
    let mut id = vec![u32::MAX; parent.len()];
    let mut labels = Vec::new();
    let mut count = 0;
    for x in items {
        let r = find(parent, x) as usize;
        if id[r] == u32::MAX {
            id[r] = count;
            count += 1;
        }
        labels.push(id[r]);
    }
    (labels, count as usize)
}

impl<'a> Mesh<'a> {
    /// Validates the buffers and builds the adjacency, parts and boundary loops.
    pub fn new(positions: &'a [[f64; 3]], triangles: &'a [[u32; 3]]) -> Result<Mesh<'a>> {
        if positions.is_empty() || triangles.is_empty() {
            return Err(Error::EmptyMesh {
                vertices: positions.len(),
                triangles: triangles.len(),
            });
        }
        check_size(positions.len(), triangles.len())?;
        validate_positions(positions)?;
        let n = positions.len();
        for (t, tri) in triangles.iter().enumerate() {
            for &i in tri {
                if i as usize >= n {
                    return Err(Error::IndexOutOfRange {
                        triangle: t,
                        index: i,
                        vertex_count: n,
                    });
                }
            }
        }
        let degenerate_faces = triangles
            .iter()
            .filter(|t| !(triangle_area(positions, t) > 0.0))
            .count();
        if degenerate_faces == triangles.len() {
            return Err(Error::Degenerate);
        }

        // Welding by sorting (issue 24: a hash map of every vertex cost ~100 MB and a
        // hash per vertex at 2M vertices): the vertices ordered by their coordinates' bits,
        // ties by index, so that the first of each run is the lowest index at that point.
        // +0.0 folds -0.0 into 0.0: the same point either way.
        // The keys sit beside the indices while sorting: looked up per comparison, they were
        // a random read of the positions each time (0.36 s of 1.6 s at 2.2M vertices).
        let key = |v: u32| positions[v as usize].map(|c| (c + 0.0).to_bits());
        let mut order: Vec<([u64; 3], u32)> =
            (0..n as u32).into_par_iter().map(|v| (key(v), v)).collect();
        order.par_sort_unstable();
        let mut rep = vec![0u32; n];
        let mut run = 0;
        for k in 0..n {
            if k == 0 || order[k].0 != order[k - 1].0 {
                run = order[k].1;
            }
            rep[order[k].1 as usize] = run;
        }
        drop(order);
        let welded_duplicates = rep
            .iter()
            .enumerate()
            .filter(|&(v, &r)| r as usize != v)
            .count();
        let welded: Vec<[u32; 3]> = triangles
            .iter()
            .map(|t| t.map(|i| rep[i as usize]))
            .collect();
        let mut in_use = vec![false; n];
        for t in &welded {
            for &i in t {
                in_use[i as usize] = true;
            }
        }
        let isolated_vertices = (0..n)
            .filter(|&v| rep[v] as usize == v && !in_use[v])
            .count();

        let vertex_faces = Csr::from_pairs(
            n,
            welded.iter().enumerate().flat_map(|(f, t)| {
                // A vertex repeated in a degenerate face is listed once.
                let [a, b, c] = *t;
                let f = f as u32;
                [(a, f), (b, f), (c, f)]
                    .into_iter()
                    .enumerate()
                    .filter(move |&(k, (v, _))| {
                        (k != 1 || v != a) && (k != 2 || (v != a && v != b))
                    })
                    .map(|(_, p)| p)
            }),
        );
        let edges = welded.iter().flat_map(|t| {
            let [a, b, c] = *t;
            [(a, b), (b, a), (b, c), (c, b), (c, a), (a, c)]
                .into_iter()
                .filter(|(x, y)| x != y)
        });
        let mut neighbours = Csr::from_pairs(n, edges);
        dedup_rows(&mut neighbours);

        // Parts: faces connected through shared vertices.
        let mut parent: Vec<u32> = (0..n as u32).collect();
        for t in &welded {
            union(&mut parent, t[0], t[1]);
            union(&mut parent, t[1], t[2]);
        }
        let (face_part, parts) = compact(&mut parent, welded.iter().map(|t| t[0]));

        // Boundary: undirected edges used by exactly one face, kept in that face's winding.
        // Each edge {lo, hi} (lo < hi, a row of `neighbours`) counted over the faces of lo, in
        // face order (rows of `vertex_faces` are), each face's edges in winding order: the
        // uses and the first use are those of one pass over the faces, without a map of
        // every edge (issue 24: hundreds of MB at 2M vertices).
        type Found = (Vec<(u32, u32, u32)>, usize);
        let per_vertex = |(mut open, mut non_manifold): Found, lo: usize| -> Found {
            for &hi in neighbours.row(lo) {
                let (lo, hi) = (lo as u32, hi);
                if hi <= lo {
                    continue;
                }
                let (mut uses, mut first) = (0u32, (0u32, 0u32));
                for &f in vertex_faces.row(lo as usize) {
                    let t = welded[f as usize];
                    for k in 0..3 {
                        let (a, b) = (t[k], t[(k + 1) % 3]);
                        if a != b && a.min(b) == lo && a.max(b) == hi {
                            uses += 1;
                            if uses == 1 {
                                first = (a, f);
                            }
                        }
                    }
                }
                if uses > 2 {
                    non_manifold += 1;
                }
                if uses == 1 {
                    let (a, f) = first;
                    open.push(if a == lo { (lo, hi, f) } else { (hi, lo, f) });
                }
            }
            (open, non_manifold)
        };
        // Any order of the vertices: `open` is sorted next, the count is a sum.
        let (mut open, non_manifold_edges) = (0..n)
            .into_par_iter()
            .with_min_len(4096)
            .fold(|| (Vec::new(), 0), per_vertex)
            .reduce(
                || (Vec::new(), 0),
                |(mut a, i), (b, j)| {
                    a.extend(b);
                    (a, i + j)
                },
            );
        open.sort_unstable();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        for &(a, b, _) in &open {
            union(&mut parent, a, b);
        }
        let (loops, boundary_loops) = compact(&mut parent, open.iter().map(|e| e.0));
        let boundary = open
            .iter()
            .zip(loops)
            .map(|(&(a, b, f), lp)| BoundaryEdge {
                a,
                b,
                part: face_part[f as usize],
                lp,
            })
            .collect::<Vec<_>>();
        let topology = Topology {
            parts,
            boundary_loops,
            boundary_edges: boundary.len(),
            non_manifold_edges,
            welded_duplicates,
            isolated_vertices,
            degenerate_faces,
        };
        Ok(Mesh {
            positions,
            triangles,
            rep,
            welded,
            in_use,
            face_part,
            boundary,
            vertex_faces,
            neighbours,
            topology,
        })
    }

    pub fn positions(&self) -> &'a [[f64; 3]] {
        self.positions
    }

    pub fn triangles(&self) -> &'a [[u32; 3]] {
        self.triangles
    }

    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Parts, holes, non-manifold edges, welded duplicates, isolated vertices, degenerate faces.
    pub fn topology(&self) -> Topology {
        self.topology
    }

    /// Gives welded copies the position of their representative (after moving the latter).
    pub(crate) fn sync_welded(&self, positions: &mut [[f64; 3]]) {
        for (v, &r) in self.rep.iter().enumerate() {
            if r as usize != v {
                positions[v] = positions[r as usize];
            }
        }
    }
}

pub(crate) fn validate_positions(positions: &[[f64; 3]]) -> Result<()> {
    match positions
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        Some(v) => Err(Error::NonFinite { vertex: v }),
        None => Ok(()),
    }
}

/// Sorts each row and removes repeated entries (an edge shared by two faces is listed twice).
fn dedup_rows(csr: &mut Csr) {
    // In place (issue 24: a copy of every row was an allocation per vertex).
    let rows = csr.offsets.len() - 1;
    let (mut w, mut start) = (0, 0);
    for i in 0..rows {
        let end = csr.offsets[i + 1] as usize;
        csr.items[start..end].sort_unstable();
        let row_start = w;
        for k in start..end {
            let x = csr.items[k];
            if w == row_start || csr.items[w - 1] != x {
                csr.items[w] = x;
                w += 1;
            }
        }
        csr.offsets[i + 1] = w as u32;
        start = end;
    }
    csr.items.truncate(w);
    csr.items.shrink_to_fit();
}

#[inline]
pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub(crate) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

pub(crate) fn triangle_area(p: &[[f64; 3]], t: &[u32; 3]) -> f64 {
    let [a, b, c] = t.map(|i| p[i as usize]);
    0.5 * norm(cross(sub(b, a), sub(c, a)))
}

/// A UV ellipsoid of semi-axes `axes` (closed, outward), `rings` × `segs`: the unit tests'.
#[cfg(test)]
pub(crate) fn uv_ellipsoid(
    axes: [f64; 3],
    rings: usize,
    segs: usize,
) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let mut p = vec![[0.0, 0.0, axes[2]]];
    for i in 1..rings {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segs {
            let ph = std::f64::consts::TAU * j as f64 / segs as f64;
            p.push([
                axes[0] * th.sin() * ph.cos(),
                axes[1] * th.sin() * ph.sin(),
                axes[2] * th.cos(),
            ]);
        }
    }
    p.push([0.0, 0.0, -axes[2]]);
    let last = p.len() as u32 - 1;
    let at = |i: usize, j: usize| (1 + (i - 1) * segs + j % segs) as u32;
    let mut t = Vec::new();
    for j in 0..segs {
        t.push([0, at(1, j), at(1, j + 1)]);
        t.push([last, at(rings - 1, j + 1), at(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segs {
            t.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            t.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    (p, t)
}
