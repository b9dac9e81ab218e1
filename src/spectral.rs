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
    evd::self_adjoint_evd(l.as_ref(), s.as_mut(), Some(u.as_mut()), Par::Seq, MemStack::new(&mut buf), params)
        .map_err(|_| Error::EigenFailure)?;
    let nl = low_count(n, high_band);
    // Eigenvalues come in ascending order: the first columns are the low frequencies.
    Ok(LowBand { q: u.subcols(0, nl).to_owned() })
}

/// P_h V for the patch coordinates `v` (n × 3, already centred): the high-band part.
pub(crate) fn high_part(band: &LowBand, v: &Mat<f64>) -> Mat<f64> {
    let coeff = band.q.transpose() * v;
    v - &band.q * coeff
}
