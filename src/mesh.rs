//! Validated triangle mesh: borrowed buffers plus the adjacency every later stage needs.

use crate::error::{Error, Result};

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

/// A triangle mesh checked once: every index in range, every coordinate finite, at least one
/// triangle with non-zero area. Positions are f64 xyz, triangles are u32 vertex triples.
#[derive(Debug, Clone)]
pub struct Mesh<'a> {
    positions: &'a [[f64; 3]],
    triangles: &'a [[u32; 3]],
    pub(crate) vertex_faces: Csr,
    pub(crate) neighbours: Csr,
}

impl<'a> Mesh<'a> {
    /// Validates the buffers and builds the vertex-face and vertex-vertex adjacency.
    pub fn new(positions: &'a [[f64; 3]], triangles: &'a [[u32; 3]]) -> Result<Mesh<'a>> {
        if positions.is_empty() || triangles.is_empty() {
            return Err(Error::EmptyMesh {
                vertices: positions.len(),
                triangles: triangles.len(),
            });
        }
        if positions.len() > u32::MAX as usize || triangles.len() > (u32::MAX / 3) as usize {
            return Err(Error::InvalidParameter("mesh too large for 32-bit indices"));
        }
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
        let any_area = triangles.iter().any(|t| triangle_area(positions, t) > 0.0);
        if !any_area {
            return Err(Error::Degenerate);
        }
        let vertex_faces = Csr::from_pairs(
            n,
            triangles.iter().enumerate().flat_map(|(f, t)| {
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
        let edges = triangles.iter().flat_map(|t| {
            let [a, b, c] = *t;
            [(a, b), (b, a), (b, c), (c, b), (c, a), (a, c)]
                .into_iter()
                .filter(|(x, y)| x != y)
        });
        let mut neighbours = Csr::from_pairs(n, edges);
        dedup_rows(&mut neighbours);
        Ok(Mesh {
            positions,
            triangles,
            vertex_faces,
            neighbours,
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
    let rows = csr.offsets.len() - 1;
    let mut out = Vec::with_capacity(csr.items.len() / 2 + 1);
    let mut offsets = Vec::with_capacity(rows + 1);
    offsets.push(0u32);
    for i in 0..rows {
        let mut row = csr.row(i).to_vec();
        row.sort_unstable();
        row.dedup();
        out.extend_from_slice(&row);
        offsets.push(out.len() as u32);
    }
    csr.items = out;
    csr.offsets = offsets;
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
