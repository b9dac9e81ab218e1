//! Section 4: the combinatorial Laplacian of a patch (eq. 10), its eigenvectors (eq. 11) and
//! the split of the spectrum into a low band and the high band that carries the bit.
//!
//! Only the projection P_h V of the coordinates onto the high band is ever needed (the
//! statistic is V^T P_h V and the embedding adds P_h V (M - I)), so a patch keeps the
//! orthonormal basis Q_l of its low band and forms P_h V = V - Q_l (Q_l^T V).

use crate::error::{Error, Result};
use crate::mesh::Mesh;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self, ComputeEigenvectors};
use faer::{Mat, Par};

/// The low band of a patch's spectrum: the first `n_l` eigenvectors of its Laplacian. It
/// depends on connectivity only, never on positions, so it can be reused when a patch keeps
/// its vertex set.
#[derive(Debug, Clone)]
pub(crate) struct LowBand {
    /// n × n_l, column-major, orthonormal columns.
    pub q: Mat<f64>,
}

/// Eq. 10 on the subgraph induced by `vertices` (sorted): degree within the patch on the
/// diagonal, -1 for every edge between two patch vertices.
pub(crate) fn laplacian(mesh: &Mesh, vertices: &[u32]) -> Mat<f64> {
    let n = vertices.len();
    let mut l = Mat::<f64>::zeros(n, n);
    for (i, &v) in vertices.iter().enumerate() {
        for &u in mesh.neighbours.row(v as usize) {
            if let Ok(j) = vertices.binary_search(&u) {
                l[(i, j)] = -1.0;
                l[(i, i)] += 1.0;
            }
        }
    }
    l
}

/// Number of low-band eigenvectors when the top `high_band` fraction is watermarked.
pub(crate) fn low_count(n: usize, high_band: f64) -> usize {
    (((1.0 - high_band) * n as f64).round() as usize).clamp(1, n.saturating_sub(3).max(1))
}

/// Eq. 11, sequential inside (patches run in parallel outside, and a fixed schedule keeps the
/// result bit-identical whatever the thread count).
pub(crate) fn low_band(mesh: &Mesh, vertices: &[u32], high_band: f64) -> Result<LowBand> {
    let n = vertices.len();
    let l = laplacian(mesh, vertices);
    let mut s = faer::diag::Diag::<f64>::zeros(n);
    let mut u = Mat::<f64>::zeros(n, n);
    let params = Default::default();
    let req = evd::self_adjoint_evd_scratch::<f64>(n, ComputeEigenvectors::Yes, Par::Seq, params);
    let mut buf = MemBuffer::new(req);
    evd::self_adjoint_evd(
        l.as_ref(),
        s.as_mut(),
        Some(u.as_mut()),
        Par::Seq,
        MemStack::new(&mut buf),
        params,
    )
    .map_err(|_| Error::EigenFailure)?;
    let nl = low_count(n, high_band);
    // Eigenvalues come in ascending order: the first columns are the low frequencies.
    Ok(LowBand {
        q: u.subcols(0, nl).to_owned(),
    })
}

/// P_h V for the patch coordinates `v` (n × 3, already centred): the high-band part.
pub(crate) fn high_part(band: &LowBand, v: &Mat<f64>) -> Mat<f64> {
    let coeff = band.q.transpose() * v;
    v - &band.q * coeff
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A triangulated (w x h) grid with a bumpy height field.
    fn grid(w: usize, h: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        for j in 0..h {
            for i in 0..w {
                let (x, y) = (i as f64, j as f64);
                p.push([
                    x,
                    y,
                    (0.7 * x).sin() * (1.3 * y).cos() + 0.1 * ((i * 7 + j * 3) % 5) as f64,
                ]);
            }
        }
        let mut t = Vec::new();
        for j in 0..h - 1 {
            for i in 0..w - 1 {
                let a = (j * w + i) as u32;
                t.push([a, a + 1, a + w as u32 + 1]);
                t.push([a, a + w as u32 + 1, a + w as u32]);
            }
        }
        (p, t)
    }

    #[test]
    fn path_graph_laplacian_has_the_known_spectrum() {
        // A strip one triangle high is not a path, so build the path from degenerate faces.
        let n = 12;
        let mut p: Vec<[f64; 3]> = (0..n).map(|i| [i as f64, 0.0, 0.0]).collect();
        p.extend([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        let n32 = n as u32;
        // Degenerate faces [i, i+1, i+1] give the path edges; one real face keeps the mesh
        // valid, on vertices outside the subgraph 1..n taken below.
        let t: Vec<[u32; 3]> = (0..n32 - 1)
            .map(|i| [i, i + 1, i + 1])
            .chain([[0, n32, n32 + 1]])
            .collect();
        let mesh = Mesh::new(&p, &t).unwrap();
        let verts: Vec<u32> = (1..n as u32).collect();
        let l = laplacian(&mesh, &verts);
        let m = verts.len();
        let eig = l.self_adjoint_eigen(faer::Side::Lower).unwrap();
        let mut got: Vec<f64> = (0..m).map(|i| eig.S()[i]).collect();
        got.sort_by(f64::total_cmp);
        for (k, g) in got.iter().enumerate() {
            let want = 2.0 - 2.0 * (std::f64::consts::PI * k as f64 / m as f64).cos();
            assert!((g - want).abs() < 1e-12, "eigenvalue {k}: {g} vs {want}");
        }
    }

    #[test]
    fn spectral_transform_reconstructs_exactly_and_the_bands_split_v() {
        let (p, t) = grid(14, 11);
        let mesh = Mesh::new(&p, &t).unwrap();
        let verts: Vec<u32> = (0..p.len() as u32).collect();
        let n = verts.len();
        let v = Mat::<f64>::from_fn(n, 3, |i, k| p[i][k]);
        // Eqs. 12-13 with the full basis.
        let l = laplacian(&mesh, &verts);
        let eig = l.self_adjoint_eigen(faer::Side::Lower).unwrap();
        let q = eig.U();
        let c = q.transpose() * &v;
        let back = q * &c;
        let scale = v.norm_max();
        assert!((&back - &v).norm_max() < 1e-12 * scale);
        // Low band plus high band is V; P_h is a projector (P_h P_h V = P_h V).
        let band = low_band(&mesh, &verts, 0.7).unwrap();
        assert_eq!(band.q.ncols(), low_count(n, 0.7));
        let high = high_part(&band, &v);
        let low = &band.q * (band.q.transpose() * &v);
        assert!((&(&low + &high) - &v).norm_max() < 1e-12 * scale);
        assert!((&high_part(&band, &high) - &high).norm_max() < 1e-12 * scale);
        // The high band is orthogonal to constants (translation invariance of the statistic).
        for k in 0..3 {
            let s: f64 = (0..n).map(|i| high[(i, k)]).sum();
            assert!(s.abs() < 1e-10 * scale * n as f64);
        }
    }
}
