//! A coarse stand-in for a scan-sized mesh (issue 24): vertex clustering on a grid of the
//! aligned frame (Rossignac and Borrel, "Multi-resolution 3D approximations for rendering
//! complex scenes", 1993).
//!
//! The `surface` method reads quantities of the continuous surface (heat-filtered positions,
//! heights over them, correlations with patterns of a wavelength of 1.5 % of the object's
//! size), which is why it survives simplification to a tenth of the vertices. A mesh far
//! finer than its patterns is then analysed on a proxy instead: one vertex per occupied cell,
//! at the mean of the cell's vertices, and the triangles whose corners fall in three
//! different cells. The analysis (the heat filter's conjugate gradients above all, whose
//! iterations also grow with the resolution) then costs what the proxy costs, and the mesh
//! itself is only read and moved in linear passes.
//!
//! The grid is placed in the frame of the volume moments (section 2 of the paper), so that a
//! rotated, scaled, translated or re-ordered copy is cut into the same cells; its cell is a
//! fixed fraction of the object's size, so that the proxy does not depend on the resolution
//! of the mesh it is made from.

use crate::align::Frame;
use crate::mesh::Mesh;
use rayon::prelude::*;

/// The proxy of a mesh: its vertices, its triangles, and the cell of every vertex of the
/// mesh it stands for.
pub(crate) struct Proxy {
    /// Mean position of each occupied cell's vertices.
    pub positions: Vec<[f64; 3]>,
    /// The mesh's welded triangles over cells, those with three different cells, each once.
    pub triangles: Vec<[u32; 3]>,
    /// The cell (proxy vertex) of each vertex of the mesh that the analysis uses (a welded
    /// representative some face uses); `u32::MAX` for the others.
    pub cell: Vec<u32>,
    /// Vertices of the mesh in each cell.
    count: Vec<u32>,
}

/// Cell coordinates are kept in 21 bits each (±2^20 cells from the centre), packed in a u64.
const COORD_BITS: u32 = 21;

fn pack(c: [i64; 3]) -> u64 {
    let half = 1i64 << (COORD_BITS - 1);
    c.iter().fold(0u64, |acc, &x| {
        (acc << COORD_BITS) | (x.clamp(-half, half - 1) + half) as u64
    })
}

impl Proxy {
    /// Clusters the used vertices of `mesh` at positions `p` into cubes of side `cell` in the
    /// local coordinates of `frame`. The cells are numbered in the order of their packed
    /// coordinates and each cell's positions summed in vertex order: the proxy is the same
    /// whatever the thread count.
    pub fn new(mesh: &Mesh, p: &[[f64; 3]], frame: &Frame, cell: f64) -> Proxy {
        let inv = 1.0 / cell;
        // Unused vertices are keyed past every cell (a packed key has 63 bits) rather than
        // filtered out: an indexed collect writes in place, a filtered one gathers pieces.
        let mut keyed: Vec<(u64, u32)> = (0..p.len())
            .into_par_iter()
            .map(|v| match mesh.in_use[v] {
                true => {
                    let u = frame.to_local(p[v]);
                    (pack(u.map(|x| (x * inv).floor() as i64)), v as u32)
                }
                false => (u64::MAX, v as u32),
            })
            .collect();
        keyed.par_sort_unstable();
        let mut cell_of = vec![u32::MAX; p.len()];
        let mut count: Vec<u32> = Vec::new();
        let mut last = None;
        for &(key, v) in keyed.iter().take_while(|k| k.0 != u64::MAX) {
            if last != Some(key) {
                last = Some(key);
                count.push(0);
            }
            let c = count.len() - 1;
            count[c] += 1;
            cell_of[v as usize] = c as u32;
        }
        drop(keyed);
        let mut proxy = Proxy {
            positions: Vec::new(),
            triangles: Vec::new(),
            cell: cell_of,
            count,
        };
        proxy.positions = proxy.positions_for(p);
        let mut triangles: Vec<[u32; 3]> = mesh
            .welded
            .par_iter()
            .filter_map(|t| {
                let c = t.map(|v| proxy.cell[v as usize]);
                if c[0] == c[1] || c[1] == c[2] || c[0] == c[2] {
                    return None;
                }
                // The rotation that puts the least cell first keeps the orientation, so that
                // copies of one triangle compare equal and are kept once.
                let k = (0..3).min_by_key(|&k| c[k]).expect("three corners");
                Some([c[k], c[(k + 1) % 3], c[(k + 2) % 3]])
            })
            .collect();
        triangles.par_sort_unstable();
        triangles.dedup();
        proxy.triangles = triangles;
        proxy
    }

    /// The proxy's positions for positions `p` of the mesh's vertices, in the same cells.
    pub fn positions_for(&self, p: &[[f64; 3]]) -> Vec<[f64; 3]> {
        let mut sum = vec![[0.0f64; 3]; self.count.len()];
        for (v, &c) in self.cell.iter().enumerate() {
            if c != u32::MAX {
                for d in 0..3 {
                    sum[c as usize][d] += p[v][d];
                }
            }
        }
        sum.iter()
            .zip(&self.count)
            .map(|(s, &n)| s.map(|x| x / n as f64))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{norm, sub};

    #[test]
    fn cells_are_packed_in_order_and_the_proxy_of_a_sphere_stays_on_it() {
        assert!(pack([-1, 0, 0]) < pack([0, 0, 0]));
        assert!(pack([0, 0, 5]) < pack([0, 1, -5]));
        // A UV ellipsoid of semi-axes 1.3, 1, 0.8 (a sphere has no unique frame), 200 × 400:
        // cells of 0.05 hold a few vertices each; every cluster's mean lies within a cell's
        // diagonal of the surface (inside it, by the chord), and every proxy vertex is used
        // by a triangle.
        let (p, t) = crate::mesh::uv_ellipsoid([1.3, 1.0, 0.8], 200, 400);
        let mesh = Mesh::new(&p, &t).unwrap();
        let frame = crate::align::frame_of(&mesh, &p).unwrap();
        let cell = 0.05;
        let proxy = Proxy::new(&mesh, &p, &frame, cell);
        let n = proxy.positions.len();
        // The ellipsoid's area (13.5) over a cell's: 5,400 cells cut by the surface at least,
        // and fewer than a third of the vertices.
        assert!(n > 5000 && n < p.len() / 3, "{n} cells");
        // Inside the ellipsoid and within a cell's diagonal of it (the implicit function
        // |q / axes| - 1 has a gradient of at most 1 / 0.8).
        let level = |q: [f64; 3]| norm([q[0] / 1.3, q[1], q[2] / 0.8]) - 1.0;
        for q in &proxy.positions {
            let l = level(*q);
            assert!(l <= 1e-12 && l > -cell * 3f64.sqrt() / 0.8, "{l} at {q:?}");
        }
        let mut used = vec![false; n];
        for tri in &proxy.triangles {
            for &c in tri {
                used[c as usize] = true;
            }
        }
        assert!(used.iter().all(|&u| u));
        // Every vertex has a cell, and its cell's mean is within a cell's diagonal of it.
        for (v, &c) in proxy.cell.iter().enumerate() {
            assert!(c != u32::MAX);
            assert!(norm(sub(p[v], proxy.positions[c as usize])) <= cell * 3f64.sqrt());
        }
        // The proxy is a closed surface of the sphere's area to a few per cent.
        let pm = Mesh::new(&proxy.positions, &proxy.triangles).unwrap();
        let area: f64 = proxy
            .triangles
            .iter()
            .map(|t| crate::mesh::triangle_area(&proxy.positions, t))
            .sum();
        let exact: f64 = t.iter().map(|t| crate::mesh::triangle_area(&p, t)).sum();
        assert!(
            (area - exact).abs() < 0.05 * exact,
            "area {area} against {exact}"
        );
        assert_eq!(pm.topology().parts, 1);
        // The same mesh rotated and moved gives the same cells, up to vertices within rounding
        // of a cell border.
        let rot = |q: [f64; 3]| [0.6 * q[0] - 0.8 * q[1] + 3.0, 0.8 * q[0] + 0.6 * q[1], q[2]];
        let pr: Vec<[f64; 3]> = p.iter().map(|&q| rot(q)).collect();
        let mr = Mesh::new(&pr, &t).unwrap();
        let fr = crate::align::frame_of(&mr, &pr).unwrap();
        let proxy_r = Proxy::new(&mr, &pr, &fr, cell);
        let nr = proxy_r.positions.len();
        assert!(nr.abs_diff(n) <= n / 100, "{nr} cells against {n}");
        let ar: f64 = proxy_r
            .triangles
            .iter()
            .map(|t| crate::mesh::triangle_area(&proxy_r.positions, t))
            .sum();
        assert!((ar - area).abs() < 0.01 * area, "{ar} against {area}");
    }
}
