//! Validated triangle mesh: borrowed buffers plus the adjacency every later stage needs.

use crate::error::{Error, Result};

pub use crate::limits::{MAX_TRIANGLES, MAX_VERTICES};
use rayon::prelude::*;
use std::sync::{Arc, OnceLock};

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
    // The adjacency depends on the triangles and the weld only, so [`Mesh::moved`] shares it
    // between a mesh and its moved copy (the embedding's read-back check, issue 24).
    /// Representative (lowest index at the same position) of each vertex.
    pub(crate) rep: Arc<Vec<u32>>,
    /// Triangles over representatives.
    pub(crate) welded: Arc<Vec<[u32; 3]>>,
    /// True for representatives that some face uses: the vertices the analysis works on.
    pub(crate) in_use: Arc<Vec<bool>>,
    /// Part of each face.
    pub(crate) face_part: Arc<Vec<u32>>,
    pub(crate) boundary: Arc<Vec<BoundaryEdge>>,
    pub(crate) vertex_faces: Arc<Csr>,
    pub(crate) neighbours: Arc<Csr>,
    topology: Topology,
    /// The frame, moments and part signs of `positions` (`align::frame_and_moments`), computed
    /// once: the command line's warnings, the methods' choice, the proxy's grid and
    /// detection's count of orientations all ask for them (0.5 s each at 2.2M vertices).
    /// Typed by `align`, which owns it: this module does not import `align` (which imports
    /// it), as the module graph has no cycles.
    pub(crate) frame: OnceLock<Arc<dyn std::any::Any + Send + Sync>>,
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
        let degenerate_faces = degenerate_faces(positions, triangles);
        if degenerate_faces == triangles.len() {
            return Err(Error::Degenerate);
        }

        let rep = weld(positions);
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

        let vertex_faces = vertex_faces(n, &welded);
        let neighbours = neighbours(&welded, &vertex_faces);

        // Parts: faces connected through shared vertices.
        let mut parent: Vec<u32> = (0..n as u32).collect();
        for t in &welded {
            union(&mut parent, t[0], t[1]);
            union(&mut parent, t[1], t[2]);
        }
        let (face_part, parts) = compact(&mut parent, welded.iter().map(|t| t[0]));

        // Boundary: undirected edges used by exactly one face, kept in that face's winding.
        // Each edge {lo, hi} (lo < hi) counted over the faces of lo, in face order (rows of
        // `vertex_faces` are), each face's edges in winding order: the uses and the first use
        // are those of one pass over the faces, without a map of every edge (issue 24:
        // hundreds of MB at 2M vertices).
        // (open edges (a, b, face), non-manifold edges, scratch).
        type Found = (Vec<(u32, u32, u32)>, usize, Vec<(u32, u32, u32, u32)>);
        let per_vertex = |(mut open, mut non_manifold, mut uses): Found, lo: usize| -> Found {
            // The uses of the edges {lo, hi > lo} of lo's faces as (hi, order, start, face),
            // sorted: a run of one hi is that edge's uses in face order (the faces' order,
            // then the winding's), its first use the run's first. One pass over lo's faces
            // instead of one per neighbour (0.25 s of `Mesh::new` at 2.2M vertices).
            uses.clear();
            for &f in vertex_faces.row(lo) {
                let t = welded[f as usize];
                for k in 0..3 {
                    let (a, b) = (t[k], t[(k + 1) % 3]);
                    if a != b && a.min(b) as usize == lo {
                        uses.push((a.max(b), uses.len() as u32, a, f));
                    }
                }
            }
            uses.sort_unstable();
            let lo = lo as u32;
            for run in uses.chunk_by(|x, y| x.0 == y.0) {
                if run.len() > 2 {
                    non_manifold += 1;
                }
                if let [(hi, _, a, f)] = *run {
                    open.push(if a == lo { (lo, hi, f) } else { (hi, lo, f) });
                }
            }
            (open, non_manifold, uses)
        };
        // Any order of the vertices: `open` is sorted next, the count is a sum.
        let (mut open, non_manifold_edges, _) = (0..n)
            .into_par_iter()
            .with_min_len(4096)
            .fold(|| (Vec::new(), 0, Vec::new()), per_vertex)
            .reduce(
                || (Vec::new(), 0, Vec::new()),
                |(mut a, i, s), (b, j, _)| {
                    a.extend(b);
                    (a, i + j, s)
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
            rep: Arc::new(rep),
            welded: Arc::new(welded),
            in_use: Arc::new(in_use),
            face_part: Arc::new(face_part),
            boundary: Arc::new(boundary),
            vertex_faces: Arc::new(vertex_faces),
            neighbours: Arc::new(neighbours),
            topology,
            frame: OnceLock::new(),
        })
    }

    /// The same triangles with the vertices at `positions`: equal in every field to
    /// `Mesh::new(positions, self.triangles())`, and sharing this mesh's adjacency when the
    /// moves kept the weld (every welded copy still at its representative's point, no two
    /// representatives at one point), as a watermark's moves do; otherwise built anew. For a
    /// 2.2M-vertex mesh this is the weld (0.3 s) instead of all of `Mesh::new` (1.1 s).
    pub fn moved<'b>(&self, positions: &'b [[f64; 3]]) -> Result<Mesh<'b>>
    where
        'a: 'b,
    {
        if positions.len() != self.positions.len() {
            return Mesh::new(positions, self.triangles);
        }
        validate_positions(positions)?;
        if weld(positions) != *self.rep {
            return Mesh::new(positions, self.triangles);
        }
        let degenerate_faces = degenerate_faces(positions, self.triangles);
        if degenerate_faces == self.triangles.len() {
            return Err(Error::Degenerate);
        }
        // Every heavy field is an `Arc`: the clone shares them.
        Ok(Mesh {
            positions,
            topology: Topology {
                degenerate_faces,
                ..self.topology
            },
            frame: OnceLock::new(),
            ..self.clone()
        })
    }

    /// Whether `other` is this mesh's triangles on this mesh's very adjacency (`moved`).
    pub(crate) fn shares_adjacency(&self, other: &Mesh) -> bool {
        std::ptr::eq(self.triangles, other.triangles)
            && Arc::ptr_eq(&self.rep, &other.rep)
            && Arc::ptr_eq(&self.welded, &other.welded)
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

/// The representative of each vertex: the lowest index at the same point.
fn weld(positions: &[[f64; 3]]) -> Vec<u32> {
    let n = positions.len();
    // Welding by sorting (issue 24: a hash map of every vertex cost ~100 MB and a
    // hash per vertex at 2M vertices): the vertices ordered by their coordinates' bits,
    // ties by index, so that the first of each run is the lowest index at that point.
    // +0.0 folds -0.0 into 0.0: the same point either way. They are sorted by a 64-bit
    // hash of the bits kept beside the index (16 bytes an entry; the bits themselves, 32
    // bytes, made the sort a third of `Mesh::new` at 2.2M vertices, and looked up per
    // comparison a random read each time); a run of one hash, the copies of one point
    // unless two points collide, is sorted again by the bits, so the welds are exact.
    let key = |v: u32| positions[v as usize].map(|c| (c + 0.0).to_bits());
    let hash = |k: [u64; 3]| {
        let h = k[0].wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ k[1].wrapping_mul(0xC2B2_AE3D_27D4_EB4F).rotate_left(21)
            ^ k[2].wrapping_mul(0x1656_67B1_9E37_79F9).rotate_left(42);
        h ^ (h >> 29)
    };
    let mut order: Vec<(u64, u32)> = (0..n as u32)
        .into_par_iter()
        .map(|v| (hash(key(v)), v))
        .collect();
    order.par_sort_unstable();
    let mut rep = vec![0u32; n];
    let mut same: Vec<([u64; 3], u32)> = Vec::new();
    for run in order.chunk_by(|a, b| a.0 == b.0) {
        if let [(_, v)] = *run {
            rep[v as usize] = v;
            continue;
        }
        same.clear();
        same.extend(run.iter().map(|&(_, v)| (key(v), v)));
        same.sort_unstable();
        for point in same.chunk_by(|a, b| a.0 == b.0) {
            for &(_, v) in point {
                rep[v as usize] = point[0].1;
            }
        }
    }
    rep
}

/// Faces with a repeated vertex or zero area.
fn degenerate_faces(positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> usize {
    triangles
        .par_iter()
        .filter(|t| !(triangle_area(positions, t) > 0.0))
        .count()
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

/// The faces of each vertex in face order (the boundary search below relies on it); a vertex
/// repeated in a degenerate face is listed once. Plain loops: the iterator chain it replaces
/// (pairs flat-mapped through filters, walked twice) took 0.6 s of `Mesh::new`'s 2.0 s at
/// 2.2M vertices.
fn vertex_faces(n: usize, welded: &[[u32; 3]]) -> Csr {
    let distinct = |t: &[u32; 3], k: usize| match k {
        0 => true,
        1 => t[1] != t[0],
        _ => t[2] != t[0] && t[2] != t[1],
    };
    let mut offsets = vec![0u32; n + 1];
    for t in welded {
        for k in 0..3 {
            if distinct(t, k) {
                offsets[t[k] as usize + 1] += 1;
            }
        }
    }
    for i in 0..n {
        offsets[i + 1] += offsets[i];
    }
    let mut fill = offsets.clone();
    let mut items = vec![0u32; offsets[n] as usize];
    for (f, t) in welded.iter().enumerate() {
        for k in 0..3 {
            if distinct(t, k) {
                let v = t[k] as usize;
                items[fill[v] as usize] = f as u32;
                fill[v] += 1;
            }
        }
    }
    Csr { offsets, items }
}

/// The vertices sharing a face with each vertex, each row sorted and without repeats: from
/// the rows of `vertex_faces`, in parallel over fixed chunks of vertices concatenated in
/// order (so the result does not depend on the thread count). It replaces a serial counting
/// sort of every directed edge followed by a per-row sort and dedup (0.6 s at 2.2M vertices).
fn neighbours(welded: &[[u32; 3]], vertex_faces: &Csr) -> Csr {
    const CHUNK: usize = 1 << 12;
    let n = vertex_faces.offsets.len() - 1;
    let pieces: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|k| {
            let (mut lens, mut items, mut row) = (Vec::new(), Vec::new(), Vec::new());
            for v in k * CHUNK..((k + 1) * CHUNK).min(n) {
                row.clear();
                for &f in vertex_faces.row(v) {
                    row.extend(welded[f as usize].iter().filter(|&&u| u as usize != v));
                }
                row.sort_unstable();
                row.dedup();
                lens.push(row.len() as u32);
                items.extend_from_slice(&row);
            }
            (lens, items)
        })
        .collect();
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0u32);
    let mut items = Vec::with_capacity(pieces.iter().map(|p| p.1.len()).sum());
    for (lens, chunk) in pieces {
        for l in lens {
            offsets.push(offsets[offsets.len() - 1] + l);
        }
        items.extend(chunk);
    }
    Csr { offsets, items }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// An ellipsoid whose vertex 5 is split into a copy (as files split vertices for UVs),
    /// with a second part (one triangle far away), a degenerate face and an isolated vertex.
    fn awkward() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let (mut p, mut t) = uv_ellipsoid([1.0, 0.8, 0.6], 8, 12);
        let copy = p.len() as u32;
        p.push(p[5]);
        for tri in t.iter_mut().filter(|tri| tri.contains(&5)).take(2) {
            tri.iter_mut().filter(|i| **i == 5).for_each(|i| *i = copy);
        }
        let base = p.len() as u32;
        p.extend([
            [5.0, 0.0, 0.0],
            [6.0, 0.0, 0.0],
            [5.0, 1.0, 0.0],
            [9.0, 9.0, 9.0],
        ]);
        t.push([base, base + 1, base + 2]);
        t.push([3, 3, 4]);
        (p, t)
    }

    fn same(a: &Mesh, b: &Mesh) -> bool {
        let edges = |m: &Mesh| -> Vec<(u32, u32, u32, u32)> {
            m.boundary
                .iter()
                .map(|e| (e.a, e.b, e.part, e.lp))
                .collect()
        };
        a.rep == b.rep
            && a.welded == b.welded
            && a.in_use == b.in_use
            && a.face_part == b.face_part
            && edges(a) == edges(b)
            && a.vertex_faces.offsets == b.vertex_faces.offsets
            && a.vertex_faces.items == b.vertex_faces.items
            && a.neighbours.offsets == b.neighbours.offsets
            && a.neighbours.items == b.neighbours.items
            && a.topology == b.topology
    }

    #[test]
    fn the_adjacency_is_its_definition() {
        let (p, t) = awkward();
        let m = Mesh::new(&p, &t).unwrap();
        let topo = m.topology();
        assert_eq!((topo.parts, topo.welded_duplicates), (2, 1));
        assert_eq!((topo.isolated_vertices, topo.degenerate_faces), (1, 1));
        for v in 0..p.len() {
            // The faces of v in face order, each once; the vertices sharing a face, sorted.
            let faces: Vec<u32> = (0..t.len() as u32)
                .filter(|&f| m.welded[f as usize].contains(&(v as u32)))
                .collect();
            assert_eq!(m.vertex_faces.row(v), &faces[..], "faces of {v}");
            let mut near: Vec<u32> = faces
                .iter()
                .flat_map(|&f| m.welded[f as usize])
                .filter(|&u| u as usize != v)
                .collect();
            near.sort_unstable();
            near.dedup();
            assert_eq!(m.neighbours.row(v), &near[..], "neighbours of {v}");
        }
        // The degenerate face [3, 3, 4] lists vertex 3 once and links 3 with 4.
        let f = t.len() as u32 - 1;
        assert_eq!(m.vertex_faces.row(3).iter().filter(|&&g| g == f).count(), 1);
        assert!(m.neighbours.row(3).contains(&4));
    }

    #[test]
    fn a_moved_mesh_is_the_mesh_built_anew_and_shares_the_adjacency_when_the_weld_holds() {
        let (p, t) = awkward();
        let m = Mesh::new(&p, &t).unwrap();
        // Every vertex moved, the copy with its representative: the weld holds.
        let mut q: Vec<[f64; 3]> = p
            .iter()
            .map(|x| [x[0] + 0.01 * x[1], x[1] - 0.02 * x[2] * x[0], x[2] * 1.001])
            .collect();
        m.sync_welded(&mut q);
        let moved = m.moved(&q).unwrap();
        assert!(same(&moved, &Mesh::new(&q, &t).unwrap()));
        assert!(Arc::ptr_eq(&moved.welded, &m.welded));
        assert_eq!(moved.positions().as_ptr(), q.as_ptr());

        // The copy torn from its representative, two vertices brought together, a face
        // made degenerate: each is built anew (or counted anew) as `Mesh::new` would.
        let copy = p.len() - 5;
        let mut torn = q.clone();
        torn[copy][0] += 1e-3;
        let mut merged = q.clone();
        merged[20] = merged[21];
        let mut flat = q.clone();
        let tri = t[30];
        flat[tri[2] as usize] = flat[tri[0] as usize];
        for (what, x) in [("torn", &torn), ("merged", &merged), ("flat", &flat)] {
            let moved = m.moved(x).unwrap();
            let new = Mesh::new(x, &t).unwrap();
            assert!(same(&moved, &new), "{what}");
        }
        assert_eq!(m.moved(&torn).unwrap().topology().welded_duplicates, 0);
        assert_eq!(m.moved(&merged).unwrap().topology().welded_duplicates, 2);
        assert!(!Arc::ptr_eq(&m.moved(&merged).unwrap().welded, &m.welded));

        // Bad positions are refused as `Mesh::new` refuses them.
        let mut bad = q.clone();
        bad[7][1] = f64::NAN;
        assert_eq!(m.moved(&bad).unwrap_err(), Error::NonFinite { vertex: 7 });
        // Fewer vertices than the triangles use (the last is the isolated one).
        let short = m.moved(&q[..q.len() - 2]).unwrap_err();
        assert!(matches!(short, Error::IndexOutOfRange { .. }), "{short:?}");
    }
}
