//! Section 4: the combinatorial Laplacian of a patch (eq. 10), its eigenvectors (eq. 11) and
//! the split of the spectrum into a low band and the high band that carries the bit.
//!
//! Only the projection P_h V of the coordinates onto the high band is ever needed (the
//! statistic is V^T P_h V and the embedding adds P_h V (M - I)), never the individual
//! eigenvectors. Two ways to form it, chosen by patch size:
//! - dense: the full eigendecomposition (eq. 11), keeping the orthonormal basis Q_l of the
//!   low band, P_h V = V - Q_l (Q_l^T V). O(n³): fine for small patches, and the oracle the
//!   tests hold the other way to.
//! - rational: P_h = (I + sign(A)) / 2 with A = (L - σI) / s, σ in the spectral gap at the
//!   cut, sign() by Zolotarev's rational function (src/zolotarev.rs) through sparse Cholesky
//!   solves with A² + c_j I (on large patches the well-conditioned poles, c_j >= 1e-2, by
//!   one multi-shift conjugate-gradient run instead). σ and a guaranteed lower bound on the
//!   gap come from inertia counts (Sylvester's law: the number of negative pivots of an
//!   LDL^T factorisation of L - xI is the number of eigenvalues below x), searched by
//!   regula falsi. Its cost grows like a sparse factorisation of a planar graph, about
//!   n^1.5, instead of n³.

use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::zolotarev::Zolotarev;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self, ComputeEigenvectors};
use faer::sparse::linalg::cholesky::{
    self, CholeskySymbolicParams, LltRef, SymbolicCholesky, SymbolicCholeskyRaw,
};
use faer::sparse::linalg::{SupernodalThreshold, amd};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, Mat, Par, Side};

/// Patches with at most this many vertices use the dense eigendecomposition (measured: the
/// rational projector wins from about this size on; `cargo bench --bench eigensolver`).
pub(crate) const DENSE_MAX: usize = 300;
/// The dense path is the fallback when the rational one cannot certify its gap, up to here.
const DENSE_FALLBACK_MAX: usize = 6000;
/// Accuracy of sign() in the rational projector, where the dense path is its oracle (the
/// tests hold the two to 1e-8).
const SIGN_TOLERANCE: f64 = 1e-10;
/// Above `DENSE_FALLBACK_MAX` vertices there is no oracle and the error only has to be small
/// against the high band it measures: an error ε in sign() moves P_h V by at most ε/2 |V|,
/// and on the smoothest patches measured (bunny subdivided three times, 30,000 vertices)
/// |P_h V| ≈ 3e-4 |V|, so 1e-7 keeps the cloud within 2e-4 of itself, far inside any bit's
/// margin, with a third fewer poles than 1e-10 (about 22 instead of 30 at ℓ = 2e-5).
const SIGN_TOLERANCE_LARGE: f64 = 1e-7;
const MAX_POLES: usize = 48;
/// Poles with c_j at least this are solved by multi-shift conjugate gradients instead of a
/// factorisation, on patches above `DENSE_FALLBACK_MAX` vertices (measured on 30,000-vertex
/// patches: a fifth to a quarter of the poles, about 90 products with A² for all of them at
/// once, where each factorisation of A² + c_j I costs about as much as 60).
const KRYLOV_SHIFT: f64 = 1e-2;
/// A relative half-gap ℓ this wide needs at most about 26 poles for `SIGN_TOLERANCE_LARGE`.
const WIDE_GAP: f64 = 2e-6;
/// How far (a fraction of the spectrum) the cut of a patch above `DENSE_FALLBACK_MAX`
/// vertices may move to find a wide gap.
const CUT_WINDOW: f64 = 1e-3;

/// The high band of a patch's spectrum. It depends on connectivity only, never on positions,
/// so it can be reused when a patch keeps its vertex set.
#[derive(Debug)]
pub(crate) enum Band {
    /// The first `n_l` eigenvectors (n × n_l, orthonormal columns): the low band.
    Dense {
        q: Mat<f64>,
    },
    Rational(Box<RationalBand>),
}

/// P_h = (I + Z(A)) / 2 with Z Zolotarev's approximation of sign and A = (L - σI) / s.
#[derive(Debug)]
pub(crate) struct RationalBand {
    /// A, all entries (column-major CSC), for the product A x.
    a: SparseColMat<usize, f64>,
    /// A², all entries; `a2_diag[j]` is the position of entry (j, j) in its values.
    a2: SparseColMat<usize, f64>,
    a2_diag: Vec<usize>,
    a2_symbolic: SymbolicCholesky<usize>,
    /// The fill-reducing order of A and A²: row i of them is patch vertex `fwd[i]`, and
    /// patch vertex j is row `inv[j]`.
    fwd: Vec<usize>,
    inv: Vec<usize>,
    sign: std::sync::Arc<Zolotarev>,
    /// σ and the half-width of the certified gap around it.
    #[allow(dead_code)] // kept for debugging output ({:?})
    pub sigma: f64,
    #[cfg_attr(not(test), allow(dead_code))]
    pub half_gap: f64,
}

/// Eq. 10 on the subgraph induced by `vertices` (sorted): degree within the patch on the
/// diagonal, -1 for every edge between two patch vertices. As (row, column) lists per column.
fn adjacency(mesh: &Mesh, vertices: &[u32]) -> Vec<Vec<usize>> {
    vertices
        .iter()
        .map(|&v| {
            let mut nb: Vec<usize> = mesh
                .neighbours
                .row(v as usize)
                .iter()
                .filter_map(|u| vertices.binary_search(u).ok())
                .collect();
            nb.sort_unstable();
            nb.dedup();
            nb
        })
        .collect()
}

/// Eq. 10 as a dense matrix.
pub(crate) fn laplacian(mesh: &Mesh, vertices: &[u32]) -> Mat<f64> {
    let n = vertices.len();
    let mut l = Mat::<f64>::zeros(n, n);
    for (i, nb) in adjacency(mesh, vertices).iter().enumerate() {
        for &j in nb {
            l[(i, j)] = -1.0;
            l[(i, i)] += 1.0;
        }
    }
    l
}

/// Number of low-band eigenvectors when the top `high_band` fraction is watermarked.
pub(crate) fn low_count(n: usize, high_band: f64) -> usize {
    (((1.0 - high_band) * n as f64).round() as usize).clamp(1, n.saturating_sub(3).max(1))
}

/// Upper bounds of the bytes of the band of an n-vertex patch with the top `high_band` of
/// its spectrum: (kept: what the cached band holds while the call lasts; peak: the transient
/// extra of forming and applying it, on one thread at a time).
/// Dense path: the kept low band, 8 n m bytes; peak 32 n² (Laplacian, eigenvectors,
/// scratch). Rational path: kept A, A², the symbolic factor, the last V and P_h V, within
/// 64 n log2 n + 1 KiB n; peak the numeric Cholesky factor of A² (measured about 96 entries a
/// vertex at n = 30,000 on subdivided patches, growing like log n) and its workspace, within
/// 128 n log2 n + 4 KiB n. A patch whose gap cannot be certified falls back to dense up to
/// `DENSE_FALLBACK_MAX` vertices, so there both are counted.
pub(crate) fn memory_bound(n: usize, high_band: f64) -> (u64, u64) {
    let n64 = n as u64;
    let m = low_count(n.max(1), high_band) as u64;
    let dense = (
        n64.saturating_mul(m).saturating_mul(8),
        n64.saturating_mul(n64).saturating_mul(32),
    );
    if n <= DENSE_MAX {
        return dense;
    }
    let log = (usize::BITS - n.leading_zeros()) as u64;
    let rational = (
        n64.saturating_mul(64 * log + 1024),
        n64.saturating_mul(128 * log + 4096),
    );
    if n <= DENSE_FALLBACK_MAX {
        (rational.0.max(dense.0), rational.1.max(dense.1))
    } else {
        rational
    }
}

/// The band of a patch, by the dense or the rational path according to its size.
pub(crate) fn band(mesh: &Mesh, vertices: &[u32], high_band: f64) -> Result<Band> {
    if vertices.len() <= DENSE_MAX {
        return dense_band(mesh, vertices, high_band);
    }
    match RationalBand::new(mesh, vertices, high_band)? {
        Some(r) => Ok(Band::Rational(Box::new(r))),
        None if vertices.len() <= DENSE_FALLBACK_MAX => dense_band(mesh, vertices, high_band),
        None => Err(Error::EigenFailure),
    }
}

/// Eigenvalues (ascending) and orthonormal eigenvectors of a dense symmetric matrix, by faer,
/// sequential inside (patches run in parallel outside, and a fixed schedule keeps the result
/// bit-identical whatever the thread count).
pub(crate) fn dense_eigen(m: &Mat<f64>) -> Result<(faer::diag::Diag<f64>, Mat<f64>)> {
    let n = m.nrows();
    let mut s = faer::diag::Diag::<f64>::zeros(n);
    let mut u = Mat::<f64>::zeros(n, n);
    let params = Default::default();
    let req = evd::self_adjoint_evd_scratch::<f64>(n, ComputeEigenvectors::Yes, Par::Seq, params);
    let mut buf = MemBuffer::new(req);
    evd::self_adjoint_evd(
        m.as_ref(),
        s.as_mut(),
        Some(u.as_mut()),
        Par::Seq,
        MemStack::new(&mut buf),
        params,
    )
    .map_err(|_| Error::EigenFailure)?;
    Ok((s, u))
}

/// Eq. 11 by the dense eigendecomposition.
pub(crate) fn dense_band(mesh: &Mesh, vertices: &[u32], high_band: f64) -> Result<Band> {
    let n = vertices.len();
    // The paper's cut, as it is, even inside a cluster of equal eigenvalues: moving it to the
    // nearest gap (as the removed decoupled method did, until commit 75ca9d1) changed which
    // keys embed on spot's 42-vertex patches.
    let (_, u) = dense_eigen(&laplacian(mesh, vertices))?;
    let nl = low_count(n, high_band);
    // Eigenvalues come in ascending order: the first columns are the low frequencies.
    Ok(Band::Dense {
        q: u.subcols(0, nl).to_owned(),
    })
}

/// Sparse symmetric matrix from per-column sorted row lists with values.
fn csc(n: usize, cols: &[Vec<(usize, f64)>]) -> SparseColMat<usize, f64> {
    let trip: Vec<Triplet<usize, usize, f64>> = cols
        .iter()
        .enumerate()
        .flat_map(|(j, c)| c.iter().map(move |&(i, v)| Triplet::new(i, j, v)))
        .collect();
    SparseColMat::try_new_from_triplets(n, n, &trip).expect("indices are in range")
}

fn diag_positions(m: &SparseColMat<usize, f64>) -> Vec<usize> {
    let sym = m.symbolic();
    (0..m.ncols())
        .map(|j| {
            let start = sym.col_ptr()[j];
            start
                + sym
                    .row_idx_of_col_raw(j)
                    .iter()
                    .position(|&i| i == j)
                    .expect("the diagonal is stored")
        })
        .collect()
}

/// Inertia counts ν(x) = #{eigenvalues of L below x} from the negative pivots of L - xI.
struct Inertia {
    l: SparseColMat<usize, f64>,
    diag: Vec<usize>,
    base: Vec<f64>,
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    buf: MemBuffer,
}

impl Inertia {
    fn new(l: SparseColMat<usize, f64>) -> Result<Self> {
        let diag = diag_positions(&l);
        let base = l.val().to_vec();
        // Simplicial for small patches, supernodal (dense diagonal blocks) for large ones;
        // the pivots D are read from either.
        let threshold = if l.ncols() <= 3000 {
            SupernodalThreshold::FORCE_SIMPLICIAL
        } else {
            SupernodalThreshold::AUTO
        };
        let symbolic = cholesky::factorize_symbolic_cholesky(
            l.symbolic(),
            Side::Lower,
            Default::default(),
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: threshold,
                ..Default::default()
            },
        )
        .map_err(|_| Error::EigenFailure)?;
        let values = vec![0.0; symbolic.len_val()];
        let buf = MemBuffer::new(
            symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
        );
        Ok(Inertia {
            l,
            diag,
            base,
            symbolic,
            values,
            buf,
        })
    }

    /// ν(x), or None when a pivot is too small to trust its sign (x at or next to an
    /// eigenvalue, or a breakdown of the pivot-free factorisation).
    fn count(&mut self, x: f64, scale: f64) -> Option<usize> {
        let vals = self.l.val_mut();
        vals.copy_from_slice(&self.base);
        for &d in &self.diag {
            vals[d] -= x;
        }
        self.symbolic
            .factorize_numeric_ldlt(
                &mut self.values,
                self.l.as_ref(),
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut self.buf),
                Default::default(),
            )
            .ok()?;
        let mut neg = 0;
        let mut pivot = |d: f64| {
            if d.abs() > 1e-12 * scale {
                neg += (d < 0.0) as usize;
                true
            } else {
                false
            }
        };
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => {
                // The first entry of each column of the unit lower factor holds D.
                let cp = s.col_ptr();
                for j in 0..self.l.ncols() {
                    if !pivot(self.values[cp[j]]) {
                        return None;
                    }
                }
            }
            SymbolicCholeskyRaw::Supernodal(s) => {
                let f = cholesky::supernodal::SupernodalLdltRef::new(s, &self.values);
                for k in 0..s.n_supernodes() {
                    let block = f.supernode(k).val();
                    for j in 0..block.ncols() {
                        if !pivot(block[(j, j)]) {
                            return None;
                        }
                    }
                }
            }
        }
        Some(neg)
    }
}

impl RationalBand {
    /// The rational projector for the cut below eigenvalue index `low_count`, or None when
    /// the gap at the cut cannot be certified wide enough (degenerate eigenvalues).
    fn new(mesh: &Mesh, vertices: &[u32], high_band: f64) -> Result<Option<Self>> {
        let n = vertices.len();
        let m = low_count(n, high_band);
        let adj = adjacency(mesh, vertices);
        let deg: Vec<f64> = adj.iter().map(|nb| nb.len() as f64).collect();
        // Every eigenvalue of L lies in [0, max over edges uv of d_u + d_v] (Anderson and
        // Morley, 1985; tighter than Gershgorin's 2 max degree): the tighter the interval,
        // the wider the relative gap ℓ and the fewer the poles. The margin keeps the top
        // eigenvalue strictly inside it.
        let edge_max = adj
            .iter()
            .enumerate()
            .flat_map(|(j, nb)| nb.iter().map(move |&i| (j, i)))
            .map(|(j, i)| deg[j] + deg[i])
            .fold(0.0, f64::max);
        let top = edge_max.max(1.0) * (1.0 + 1e-6);
        let lower: Vec<Vec<(usize, f64)>> = adj
            .iter()
            .enumerate()
            .map(|(j, nb)| {
                let mut c = vec![(j, deg[j])];
                c.extend(nb.iter().filter(|&&i| i > j).map(|&i| (i, -1.0)));
                c
            })
            .collect();
        let mut inertia = Inertia::new(csc(n, &lower))?;
        // The cut below eigenvalue m, or, for a patch too large for the dense fallback whose
        // gap at m is too narrow (a near-degenerate pair straddling the cut: measured once in
        // 64 patches of 30,000 vertices), the nearest cut within CUT_WINDOW of the spectrum
        // whose gap is wide: "the top 70 %" then means 70 % ± 0.1 %, decided by the
        // connectivity alone, so embedding and detection still agree.
        let window = if n > DENSE_FALLBACK_MAX {
            ((n as f64 * CUT_WINDOW) as usize).max(2)
        } else {
            0
        };
        let mut best: Option<(f64, f64, f64)> = None; // (ℓ, σ, half gap)
        for j in 0..=2 * window {
            let cut = if j % 2 == 1 {
                m + j.div_ceil(2)
            } else {
                match m.checked_sub(j / 2) {
                    Some(c) => c,
                    None => continue,
                }
            };
            if cut == 0 || cut + 3 > n {
                continue;
            }
            let Some((b1, a2)) = certify_gap(&mut inertia, cut, n, top) else {
                continue;
            };
            let sigma = (b1 + a2) / 2.0;
            let half_gap = (a2 - b1) / 2.0;
            let ell = half_gap / sigma.max(top - sigma);
            if best.is_none_or(|b| ell > b.0) {
                best = Some((ell, sigma, half_gap));
            }
            if ell >= WIDE_GAP {
                break;
            }
        }
        let Some((ell, sigma, half_gap)) = best else {
            return Ok(None);
        };
        let s = sigma.max(top - sigma);
        if !(ell > 1e-9) {
            return Ok(None);
        }
        let tolerance = if n > DENSE_FALLBACK_MAX {
            SIGN_TOLERANCE_LARGE
        } else {
            SIGN_TOLERANCE
        };
        let Some(sign) = Zolotarev::cached_for_tolerance(ell, tolerance, MAX_POLES) else {
            return Ok(None);
        };
        // A = (L - σI) / s, all entries; A² by the product of its rows (A is symmetric).
        let rows: Vec<Vec<(usize, f64)>> = adj
            .iter()
            .enumerate()
            .map(|(j, nb)| {
                let mut c: Vec<(usize, f64)> = nb.iter().map(|&i| (i, -1.0 / s)).collect();
                c.push((j, (deg[j] - sigma) / s));
                c.sort_unstable_by_key(|e| e.0);
                c
            })
            .collect();
        let mut acc = vec![0.0f64; n];
        let mut mark = vec![usize::MAX; n];
        let sq: Vec<Vec<(usize, f64)>> = (0..n)
            .map(|j| {
                let mut touched = Vec::new();
                for &(k, ajk) in &rows[j] {
                    for &(i, aki) in &rows[k] {
                        if mark[i] != j {
                            mark[i] = j;
                            acc[i] = 0.0;
                            touched.push(i);
                        }
                        acc[i] += ajk * aki;
                    }
                }
                touched.sort_unstable();
                touched.into_iter().map(|i| (i, acc[i])).collect()
            })
            .collect();
        // The fill-reducing order (AMD on A²) is applied to A and A² once here, and the
        // factorisation told to keep the order: otherwise every pole re-permutes A² (measured
        // a fifth of the cost of a 500-vertex patch).
        let (fwd, inv) = {
            let pattern = csc(n, &sq);
            let (mut fwd, mut inv) = (vec![0usize; n], vec![0usize; n]);
            let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(n, pattern.compute_nnz()))
                .map_err(|_| Error::EigenFailure)?;
            amd::order(
                &mut fwd,
                &mut inv,
                pattern.symbolic(),
                amd::Control::default(),
                MemStack::new(&mut mem),
            )
            .map_err(|_| Error::EigenFailure)?;
            (fwd, inv)
        };
        let permute = |cols: &[Vec<(usize, f64)>]| -> Vec<Vec<(usize, f64)>> {
            fwd.iter()
                .map(|&old| {
                    let mut c: Vec<(usize, f64)> =
                        cols[old].iter().map(|&(i, x)| (inv[i], x)).collect();
                    c.sort_unstable_by_key(|e| e.0);
                    c
                })
                .collect()
        };
        let a = csc(n, &permute(&rows));
        // Only the upper triangle of A²: what the factorisation reads (without a copy in the
        // simplicial case, the one of small patches).
        let upper: Vec<Vec<(usize, f64)>> = permute(&sq)
            .into_iter()
            .enumerate()
            .map(|(j, c)| c.into_iter().filter(|&(i, _)| i <= j).collect())
            .collect();
        let a2 = csc(n, &upper);
        let a2_diag = diag_positions(&a2);
        let a2_symbolic = cholesky::factorize_symbolic_cholesky(
            a2.symbolic(),
            Side::Upper,
            cholesky::SymmetricOrdering::Identity,
            Default::default(),
        )
        .map_err(|_| Error::EigenFailure)?;
        Ok(Some(RationalBand {
            a,
            a2,
            a2_diag,
            a2_symbolic,
            fwd,
            inv,
            sign,
            sigma,
            half_gap,
        }))
    }

    /// Σ_j w_j (A² + c_j I)^{-1} V over the poles `js`, one sparse Cholesky factorisation
    /// each (sharing the symbolic one).
    fn factored(&self, v: &Mat<f64>, js: &[usize]) -> Result<Mat<f64>> {
        let sym = &self.a2_symbolic;
        let mut values = vec![0.0f64; sym.len_val()];
        let mut shifted = self.a2.clone();
        let mut buf = MemBuffer::new(
            sym.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default())
                .or(sym.solve_in_place_scratch::<f64>(v.ncols(), Par::Seq)),
        );
        let mut acc = Mat::<f64>::zeros(v.nrows(), v.ncols());
        for &j in js {
            let vals = shifted.val_mut();
            vals.copy_from_slice(self.a2.val());
            for &d in &self.a2_diag {
                vals[d] += self.sign.shifts[j];
            }
            sym.factorize_numeric_llt(
                &mut values,
                shifted.as_ref(),
                Side::Upper,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut buf),
                Default::default(),
            )
            .map_err(|_| Error::EigenFailure)?;
            let mut x = v.clone();
            LltRef::new(sym, &values).solve_in_place_with_conj(
                Conj::No,
                x.as_mut(),
                Par::Seq,
                MemStack::new(&mut buf),
            );
            acc += x * faer::Scale(self.sign.weights[j]);
        }
        Ok(acc)
    }

    /// y = A x (A symmetric, all entries stored).
    fn apply_a(&self, x: &[f64], y: &mut [f64]) {
        let sa = self.a.symbolic();
        let (cp, ri, av) = (sa.col_ptr(), sa.row_idx(), self.a.val());
        y.fill(0.0);
        for (j, &xj) in x.iter().enumerate() {
            for p in cp[j]..cp[j + 1] {
                y[ri[p]] += av[p] * xj;
            }
        }
    }

    /// Σ_j w_j (A² + c_j I)^{-1} V over the poles `js` (ascending c_j), by one conjugate-
    /// gradient run per column on the best conditioned system of them, A² + c_0 I with c_0
    /// their smallest shift: Krylov spaces do not depend on the shift, so every shifted
    /// system is solved from the same iterates (multi-shift CG: B. Jegerlehner, "Krylov space
    /// solvers for shifted linear systems", 1996). The spectrum of A² lies in [ℓ², 1], so the
    /// condition number is at most (1 + c_0) / c_0. It stops when the residual r has
    /// |r| Σ_j |w_j| / c_j <= (the sign approximation's own error) |v|, which bounds what the
    /// solves add to the error of sign(A) V by that error. None if it does not converge
    /// within twice the iterations the condition number predicts (the poles are then
    /// factorised instead).
    fn multishift(&self, v: &Mat<f64>, js: &[usize]) -> Option<Mat<f64>> {
        let n = v.nrows();
        let c0 = js
            .iter()
            .map(|&j| self.sign.shifts[j])
            .fold(f64::INFINITY, f64::min);
        let sigma: Vec<f64> = js.iter().map(|&j| self.sign.shifts[j] - c0).collect();
        let w: Vec<f64> = js.iter().map(|&j| self.sign.weights[j]).collect();
        let gain: f64 = js
            .iter()
            .map(|&j| self.sign.weights[j].abs() / self.sign.shifts[j])
            .sum();
        let tau = self.sign.error.max(1e-16) / gain;
        let kappa = (1.0 + c0) / c0;
        let cap = (kappa.sqrt() * (2.0 / tau).ln()) as usize + 100;
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let mut out = Mat::<f64>::zeros(n, v.ncols());
        let (mut tmp, mut ap) = (vec![0.0; n], vec![0.0; n]);
        for k in 0..v.ncols() {
            let b: Vec<f64> = (0..n).map(|i| v[(i, k)]).collect();
            let bb = dot(&b, &b);
            if bb == 0.0 {
                continue;
            }
            let s = js.len();
            let (mut r, mut p) = (b.clone(), b.clone());
            let mut xs = vec![vec![0.0; n]; s];
            let mut ps = vec![b.clone(); s];
            let (mut z_old, mut z) = (vec![1.0f64; s], vec![1.0f64; s]);
            let mut z_new = vec![0.0f64; s];
            // A shifted system whose residual ζ_t r is far below the target stops updating
            // (its ζ would underflow: the larger shifts converge much faster than c_0's).
            let mut active = vec![true; s];
            let (mut alpha_prev, mut beta_prev) = (1.0f64, 0.0f64);
            let mut rr = bb;
            let mut converged = false;
            for _ in 0..cap {
                if rr <= tau * tau * bb {
                    converged = true;
                    break;
                }
                self.apply_a(&p, &mut tmp);
                self.apply_a(&tmp, &mut ap);
                for (a, &pi) in ap.iter_mut().zip(&p) {
                    *a += c0 * pi;
                }
                let alpha = rr / dot(&p, &ap);
                for t in (0..s).filter(|&t| active[t]) {
                    let den = alpha * beta_prev * (z_old[t] - z[t])
                        + z_old[t] * alpha_prev * (1.0 + sigma[t] * alpha);
                    z_new[t] = z[t] * z_old[t] * alpha_prev / den;
                    let a_t = alpha * z_new[t] / z[t];
                    for (x, &pi) in xs[t].iter_mut().zip(&ps[t]) {
                        *x += a_t * pi;
                    }
                }
                for (ri, &a) in r.iter_mut().zip(&ap) {
                    *ri -= alpha * a;
                }
                let rr_new = dot(&r, &r);
                let beta = rr_new / rr;
                for t in 0..s {
                    if !active[t] {
                        continue;
                    }
                    let b_t = beta * (z_new[t] / z[t]).powi(2);
                    for (pi, &ri) in ps[t].iter_mut().zip(&r) {
                        *pi = z_new[t] * ri + b_t * *pi;
                    }
                    z_old[t] = z[t];
                    z[t] = z_new[t];
                    active[t] = z[t].abs() * rr_new.sqrt() > 1e-3 * tau * bb.sqrt();
                }
                for (pi, &ri) in p.iter_mut().zip(&r) {
                    *pi = ri + beta * *pi;
                }
                (alpha_prev, beta_prev, rr) = (alpha, beta, rr_new);
                if !rr.is_finite() {
                    return None;
                }
            }
            if !converged {
                return None;
            }
            for (t, x) in xs.iter().enumerate() {
                for i in 0..n {
                    out[(i, k)] += w[t] * x[i];
                }
            }
        }
        Some(out)
    }

    /// Number of poles of the sign approximation.
    pub(crate) fn poles(&self) -> usize {
        self.sign.shifts.len()
    }

    /// P_h V = (V + A (m0 V + Σ_j w_j (A² + c_j I)^{-1} V)) / 2.
    fn high_part(&self, v_patch: &Mat<f64>) -> Result<Mat<f64>> {
        let n = v_patch.nrows();
        let v = &Mat::<f64>::from_fn(n, v_patch.ncols(), |i, k| v_patch[(self.fwd[i], k)]);
        let cs = &self.sign.shifts;
        let mut acc = v * faer::Scale(self.sign.m0);
        let mut factored: Vec<usize> = (0..cs.len()).collect();
        if n > DENSE_FALLBACK_MAX {
            let krylov: Vec<usize> = (0..cs.len()).filter(|&j| cs[j] >= KRYLOV_SHIFT).collect();
            if !krylov.is_empty() {
                if let Some(sum) = self.multishift(v, &krylov) {
                    acc += sum;
                    factored.retain(|j| !krylov.contains(j));
                }
            }
        }
        acc += self.factored(v, &factored)?;
        // high = (V + A acc) / 2, with A applied column by column.
        let sa = self.a.symbolic();
        let av = self.a.val();
        let mut high = v * faer::Scale(0.5);
        for k in 0..v.ncols() {
            for j in 0..n {
                let x = acc[(j, k)];
                for p in sa.col_ptr()[j]..sa.col_ptr()[j + 1] {
                    high[(sa.row_idx()[p], k)] += 0.5 * av[p] * x;
                }
            }
        }
        Ok(Mat::from_fn(n, v.ncols(), |j, k| high[(self.inv[j], k)]))
    }
}

/// Regula falsi on inertia counts (Illinois variant) for the point where ν crosses a target
/// in a bracket [lo, hi]: the counts grow smoothly with x at scales above the eigenvalue
/// spacing, so interpolating them lands next to the eigenvalue sought in a few counts where
/// bisection from [0, top] needs log2 of the ratio of the bracket to the gap (14-20 counts on
/// 30,000-vertex patches). An end kept twice has its weight halved, and every point is kept
/// inside the inner 62/64 of the bracket, so it is never much slower than bisection.
#[derive(Default)]
struct Falsi {
    /// Which end the last step replaced (-1 lo, 1 hi) and the current weights of the ends.
    side: i8,
    w_lo: f64,
    w_hi: f64,
}

impl Falsi {
    fn next(&self, lo: (f64, usize), hi: (f64, usize), target: f64) -> f64 {
        let f_lo = (lo.1 as f64 - target) * if self.side == 1 { self.w_lo } else { 1.0 };
        let f_hi = (hi.1 as f64 - target) * if self.side == -1 { self.w_hi } else { 1.0 };
        let t = if f_hi > f_lo {
            -f_lo / (f_hi - f_lo)
        } else {
            0.5
        };
        lo.0 + (hi.0 - lo.0) * t.clamp(1.0 / 64.0, 63.0 / 64.0)
    }

    /// Records that the step replaced the low end (`low`) or the high one.
    fn replaced(&mut self, low: bool) {
        let side = if low { -1 } else { 1 };
        if side == self.side {
            if low {
                self.w_hi /= 2.0;
            } else {
                self.w_lo /= 2.0;
            }
        } else {
            (self.w_lo, self.w_hi) = (1.0, 1.0);
        }
        self.side = side;
    }
}

/// (x, ν(x)) bracketing λ_{m-1} ∈ [a1, b1) and λ_m ∈ [a2, b2): ν(a1) < m <= ν(b1) and
/// ν(a2) <= m < ν(b2).
struct Brackets {
    m: usize,
    a1: (f64, usize),
    b1: (f64, usize),
    a2: (f64, usize),
    b2: (f64, usize),
}

impl Brackets {
    fn record(&mut self, x: f64, c: usize) {
        let m = self.m;
        if c < m && x > self.a1.0 {
            self.a1 = (x, c);
        }
        if c >= m && x < self.b1.0 {
            self.b1 = (x, c);
        }
        if c <= m && x > self.a2.0 {
            self.a2 = (x, c);
        }
        if c > m && x < self.b2.0 {
            self.b2 = (x, c);
        }
    }
}

/// Inertia counts for the gap between eigenvalues λ_{m-1} and λ_m (ascending, 0-based):
/// returns (b1, a2) with λ_{m-1} < b1 < a2 <= λ_m, refined until each eigenvalue's bracket is
/// at most half the certified gap (b1, a2) (one more count costs about half a pole and
/// doubling ℓ saves little more than one: refining further does not pay). None when no point
/// with ν = m is found (λ_{m-1} = λ_m to working precision) or a count cannot be trusted.
fn certify_gap(inertia: &mut Inertia, m: usize, n: usize, top: f64) -> Option<(f64, f64)> {
    let mut br = Brackets {
        m,
        a1: (0.0, 0),
        b1: (top, n),
        a2: (0.0, 0),
        b2: (top, n),
    };
    let count = |inertia: &mut Inertia, x: f64| -> Option<usize> {
        // A pivot too small to trust: step aside by a hair, deterministically.
        (0..4).find_map(|t| inertia.count(x * (1.0 + 1e-9 * t as f64), top))
    };
    // Phase 1: a point with exactly m eigenvalues below it, between br.a1 and br.b2.
    let mut falsi = Falsi::default();
    let mut found = false;
    for _ in 0..96 {
        let x = falsi.next(br.a1, br.b2, m as f64);
        let c = count(inertia, x)?;
        br.record(x, c);
        if c == m {
            found = true;
            break;
        }
        falsi.replaced(c < m);
        if br.b2.0 - br.a1.0 <= 1e-14 * top {
            break;
        }
    }
    if !found {
        return None;
    }
    // Phase 2: shrink the brackets of λ_{m-1} (ν crosses m - 1/2) and λ_m (m + 1/2).
    let (mut below, mut above) = (Falsi::default(), Falsi::default());
    for _ in 0..64 {
        let gap = br.a2.0 - br.b1.0;
        let (w1, w2) = (br.b1.0 - br.a1.0, br.b2.0 - br.a2.0);
        if w1.max(w2) <= 0.5 * gap {
            break;
        }
        if w1 >= w2 {
            let x = below.next(br.a1, br.b1, m as f64 - 0.5);
            let c = count(inertia, x)?;
            br.record(x, c);
            below.replaced(c < m);
        } else {
            let x = above.next(br.a2, br.b2, m as f64 + 0.5);
            let c = count(inertia, x)?;
            br.record(x, c);
            above.replaced(c <= m);
        }
    }
    Some((br.b1.0, br.a2.0))
}

/// P_h V for the patch coordinates `v` (n × 3, already centred): the high-band part.
pub(crate) fn high_part(band: &Band, v: &Mat<f64>) -> Result<Mat<f64>> {
    match band {
        Band::Dense { q } => {
            let coeff = q.transpose() * v;
            Ok(v - q * coeff)
        }
        Band::Rational(r) => r.high_part(v),
    }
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
        let band = dense_band(&mesh, &verts, 0.7).unwrap();
        let Band::Dense { q } = &band else { panic!() };
        assert_eq!(q.ncols(), low_count(n, 0.7));
        let high = high_part(&band, &v).unwrap();
        let low = q * (q.transpose() * &v);
        assert!((&(&low + &high) - &v).norm_max() < 1e-12 * scale);
        assert!((&high_part(&band, &high).unwrap() - &high).norm_max() < 1e-12 * scale);
        // The high band is orthogonal to constants (translation invariance of the statistic).
        for k in 0..3 {
            let s: f64 = (0..n).map(|i| high[(i, k)]).sum();
            assert!(s.abs() < 1e-10 * scale * n as f64);
        }
    }

    #[test]
    fn inertia_counts_match_the_dense_spectrum() {
        let (p, t) = grid(17, 13);
        let mesh = Mesh::new(&p, &t).unwrap();
        let verts: Vec<u32> = (0..p.len() as u32).collect();
        let n = verts.len();
        let eig = laplacian(&mesh, &verts)
            .self_adjoint_eigen(faer::Side::Lower)
            .unwrap();
        let lam: Vec<f64> = (0..n).map(|i| eig.S()[i]).collect();
        let adj = adjacency(&mesh, &verts);
        let lower: Vec<Vec<(usize, f64)>> = adj
            .iter()
            .enumerate()
            .map(|(j, nb)| {
                let mut c = vec![(j, nb.len() as f64)];
                c.extend(nb.iter().filter(|&&i| i > j).map(|&i| (i, -1.0)));
                c
            })
            .collect();
        let mut inertia = Inertia::new(csc(n, &lower)).unwrap();
        for x in [0.05, 0.9, 2.345, 3.7, 5.5, 7.9] {
            let want = lam.iter().filter(|&&l| l < x).count();
            assert_eq!(inertia.count(x, 12.0), Some(want), "x = {x}");
        }
        // The supernodal factorisation (used for large patches) counts the same.
        let l = csc(n, &lower);
        let sym = cholesky::factorize_symbolic_cholesky(
            l.symbolic(),
            Side::Lower,
            Default::default(),
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(matches!(sym.raw(), SymbolicCholeskyRaw::Supernodal(_)));
        let mut sup = Inertia::new(l).unwrap();
        sup.values = vec![0.0; sym.len_val()];
        sup.buf =
            MemBuffer::new(sym.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()));
        sup.symbolic = sym;
        for x in [0.05, 0.9, 2.345, 3.7, 5.5, 7.9] {
            let want = lam.iter().filter(|&&l| l < x).count();
            assert_eq!(sup.count(x, 12.0), Some(want), "supernodal, x = {x}");
        }
        // The certified gap holds the cut and no eigenvalue.
        let m = low_count(n, 0.7);
        let (b1, a2) = certify_gap(&mut inertia, m, n, 13.0).unwrap();
        assert!(lam[m - 1] < b1 && b1 < a2 && a2 <= lam[m]);
        assert!(a2 - b1 >= 0.6 * (lam[m] - lam[m - 1]));
    }

    #[test]
    fn multishift_cg_agrees_with_the_factorised_poles() {
        let (p, t) = grid(41, 37);
        let mesh = Mesh::new(&p, &t).unwrap();
        let verts: Vec<u32> = (0..p.len() as u32).collect();
        let n = verts.len();
        let band = band(&mesh, &verts, 0.7).unwrap();
        let Band::Rational(r) = &band else {
            panic!("expected the rational path")
        };
        let v = Mat::<f64>::from_fn(n, 3, |i, k| p[i][k] + 0.01 * ((i * (k + 3)) % 7) as f64);
        let cs = &r.sign.shifts;
        for lowest in [KRYLOV_SHIFT, 1e-4] {
            let js: Vec<usize> = (0..cs.len()).filter(|&j| cs[j] >= lowest).collect();
            assert!(js.len() >= 2, "{cs:?}");
            let cg = r.multishift(&v, &js).expect("converges");
            let direct = r.factored(&v, &js).unwrap();
            // The stopping rule bounds the difference by the sign approximation's error.
            let err = (&cg - &direct).norm_l2() / v.norm_l2();
            assert!(err <= 2.0 * r.sign.error + 1e-12, "c >= {lowest}: {err:e}");
            assert!((&direct).norm_l2() > 1e-3 * v.norm_l2());
        }
    }

    #[test]
    fn rational_projector_agrees_with_the_dense_one() {
        // A patch above DENSE_MAX.
        let (p, t) = grid(23, 19);
        let mesh = Mesh::new(&p, &t).unwrap();
        let verts: Vec<u32> = (0..p.len() as u32).collect();
        let n = verts.len();
        assert!(n > DENSE_MAX);
        let v = Mat::<f64>::from_fn(n, 3, |i, k| p[i][k]);
        for hb in [0.7, 0.9, 0.5] {
            let dense = high_part(&dense_band(&mesh, &verts, hb).unwrap(), &v).unwrap();
            let band = band(&mesh, &verts, hb).unwrap();
            let Band::Rational(r) = &band else {
                panic!("expected the rational path")
            };
            assert!(r.poles() >= 4 && r.half_gap > 0.0);
            let rat = high_part(&band, &v).unwrap();
            let err = (&rat - &dense).norm_max() / v.norm_max();
            assert!(err < 1e-8, "band {hb}: {err:e}");
            // Still a projector.
            let again = high_part(&band, &rat).unwrap();
            assert!((&again - &rat).norm_max() / v.norm_max() < 1e-8);
        }
    }
}
