//! Beyond the paper (issue 6): the boundary-decoupled analysis of a patch.
//!
//! The patch's boundary ring B (its vertices with a neighbour outside the patch) is coupled to
//! the rest of the mesh: a global smoothing moves it with the large shape, and through the
//! combinatorial Laplacian of eq. 10 that large shape leaks into the patch's high band. Here
//! the interior I is analysed relative to the harmonic extension of the ring,
//! H = -L_II^{-1} L_IB X_B (L the patch Laplacian of eq. 10, split by I and B), in the
//! eigenbasis of the Dirichlet Laplacian L_II: R = X_I - H is what the ring does not explain,
//! and the bit lives in the top of R's Dirichlet spectrum. Only interior vertices move, so H
//! (and the ring, and every neighbour patch) stays put and the constraint on P_h R is exact.

use crate::error::Result;
use crate::mesh::Mesh;
use faer::Mat;

/// Everything of a patch's decoupled analysis that depends on connectivity only.
#[derive(Debug, Clone)]
pub(crate) struct DirichletBand {
    /// Interior vertices (no neighbour outside the patch), ascending: the rows of R.
    pub interior: Vec<u32>,
    /// The boundary ring, ascending.
    pub boundary: Vec<u32>,
    /// E = -L_II^{-1} L_IB, n_I × n_B: the harmonic extension H = E X_B.
    pub extension: Mat<f64>,
    /// n_I × n_l, orthonormal: the lowest Dirichlet eigenvectors (the band left alone).
    pub q: Mat<f64>,
}

/// Splits `vertices` (sorted) into interior and boundary ring on the mesh graph.
pub(crate) fn split(mesh: &Mesh, vertices: &[u32]) -> (Vec<u32>, Vec<u32>) {
    vertices.iter().partition(|&&v| {
        mesh.neighbours
            .row(v as usize)
            .iter()
            .all(|u| vertices.binary_search(u).is_ok())
    })
}

/// Fewest interior vertices for the decoupled analysis of a patch: its residual needs at
/// least 4 rows to take a full-rank 3 × 3 shape. Thinner patches are analysed whole (the
/// paper's band, the decoupled rule). Patches of the shared meshes at N = 70 have 0-190
/// interior vertices (rocker-arm: two with none, three with 4); dropping thin patches from
/// the carriers instead left fewer than 64 on rocker-arm at 8 or 16, and at 4 let
/// quantisation and remeshing shift the carrier order.
pub(crate) const MIN_INTERIOR: usize = 4;

/// Number of interior vertices of the patch `vertices` (sorted).
pub(crate) fn interior_count(mesh: &Mesh, vertices: &[u32]) -> usize {
    vertices
        .iter()
        .filter(|&&v| {
            mesh.neighbours
                .row(v as usize)
                .iter()
                .all(|u| vertices.binary_search(u).is_ok())
        })
        .count()
}

/// L_II and L_IB of the patch Laplacian (eq. 10 on the subgraph induced by the patch): the
/// degree counts patch neighbours only, so the rows of [L_II L_IB] sum to zero and a constant
/// field is its own harmonic extension.
pub(crate) fn blocks(
    mesh: &Mesh,
    vertices: &[u32],
    interior: &[u32],
    boundary: &[u32],
) -> (Mat<f64>, Mat<f64>) {
    let (ni, nb) = (interior.len(), boundary.len());
    let mut lii = Mat::<f64>::zeros(ni, ni);
    let mut lib = Mat::<f64>::zeros(ni, nb);
    for (i, &v) in interior.iter().enumerate() {
        for &u in mesh.neighbours.row(v as usize) {
            if vertices.binary_search(&u).is_err() {
                continue;
            }
            lii[(i, i)] += 1.0;
            if let Ok(j) = interior.binary_search(&u) {
                lii[(i, j)] = -1.0;
            } else if let Ok(j) = boundary.binary_search(&u) {
                lib[(i, j)] = -1.0;
            }
        }
    }
    (lii, lib)
}

/// Number of low Dirichlet eigenvectors left alone when the top `high_band` carries the bit.
pub(crate) fn low_count(n: usize, high_band: f64) -> usize {
    (((1.0 - high_band) * n as f64).round() as usize).min(n.saturating_sub(3))
}

/// The decoupled analysis of one patch, sequential inside (patches run in parallel outside;
/// a fixed schedule keeps results bit-identical whatever the thread count).
pub(crate) fn band(mesh: &Mesh, vertices: &[u32], high_band: f64) -> Result<DirichletBand> {
    let (interior, boundary) = split(mesh, vertices);
    let n = interior.len();
    let (lii, lib) = blocks(mesh, vertices, &interior, &boundary);
    let (s, u) = crate::spectral::dense_eigen(&lii)?;
    // L_II is positive definite on every interior component that touches the ring. A component
    // that does not (a closed part wholly inside the patch) has a zero eigenvalue: the
    // pseudo-inverse gives it no extension, and the patch-mean centring of `residual` keeps
    // the statistic translation invariant there.
    let top = (0..n).map(|k| s[k]).fold(0.0f64, f64::max);
    let w = u.transpose() * &lib;
    let scaled = Mat::<f64>::from_fn(n, boundary.len(), |k, j| {
        if s[k] > 1e-10 * top {
            -w[(k, j)] / s[k]
        } else {
            0.0
        }
    });
    let extension = &u * scaled;
    let nl = crate::spectral::gap_cut(|k| s[k], n, low_count(n, high_band), top);
    Ok(DirichletBand {
        interior,
        boundary,
        extension,
        // Ascending eigenvalues: the first columns are the smooth Dirichlet modes.
        q: u.subcols(0, nl).to_owned(),
    })
}

/// R = X_I - E X_B, n_I × 3, after centring on the patch mean (for precision; R itself does
/// not change under translation because the extension reproduces constants).
pub(crate) fn residual(band: &DirichletBand, positions: &[[f64; 3]]) -> Mat<f64> {
    let all = band.interior.iter().chain(&band.boundary);
    let count = (band.interior.len() + band.boundary.len()).max(1) as f64;
    let mut mean = [0.0; 3];
    for &v in all {
        for k in 0..3 {
            mean[k] += positions[v as usize][k];
        }
    }
    let mean = mean.map(|m| m / count);
    let xb = Mat::<f64>::from_fn(band.boundary.len(), 3, |j, k| {
        positions[band.boundary[j] as usize][k] - mean[k]
    });
    let xi = Mat::<f64>::from_fn(band.interior.len(), 3, |i, k| {
        positions[band.interior[i] as usize][k] - mean[k]
    });
    xi - &band.extension * xb
}

/// P_h R: the part of the residual in the top of the Dirichlet spectrum.
pub(crate) fn high_part(band: &DirichletBand, r: &Mat<f64>) -> Mat<f64> {
    let coeff = band.q.transpose() * r;
    r - &band.q * coeff
}

/// The soft value of the decoupled bit rule: ρ = (λ1 - λ3) / (λ2 - λ3) for λ1 >= λ2 >= λ3.
///
/// Additive noise that is white across the band adds about the same energy to every λk, and
/// smoothing or a change of scale multiplies them alike: ρ ignores both, where the paper's
/// λ1/λ3 drifts to 1 under noise and away from it under smoothing. ρ is 1 for an oblate cloud
/// (λ1 = λ2, the bit 0 of this method) and large for a prolate one (λ2 near λ3, the bit 1).
pub(crate) fn soft_ratio(lambda: [f64; 3]) -> f64 {
    let spread = lambda[0] - lambda[2];
    spread
        / (lambda[1] - lambda[2])
            .max(spread * 1e-12)
            .max(f64::MIN_POSITIVE)
}

/// Targets of the decoupled rule for a cloud with eigenvalues `lambda` (descending): the
/// shape is fixed by the bit and K (bit 1: prolate (a, a/K + (a - a/K)/K, a/K), ρ = K;
/// bit 0: oblate (a, a, a/K), ρ = 1; λ1/λ3 = K in both), and the size a is the one that
/// moves the vertices least, times `gain`. The change of P_h R is
/// ||P_h R (M - I)||² = Σk (√tk - √λk)² over the principal axes, so with tk = ck a,
/// √a = Σk √ck √λk / Σk ck. A gain above 1 spends distortion on a larger spread λ1 - λ3, the
/// signal that noise and quantisation must blur. Returns the axis scales sk = √(tk / λk) of
/// eqs. 17-20.
pub(crate) fn scales(lambda: [f64; 3], bit: bool, k: f64, gain: f64) -> [f64; 3] {
    let c = if bit {
        [1.0, 1.0 / k + (1.0 - 1.0 / k) / k, 1.0 / k]
    } else {
        [1.0, 1.0, 1.0 / k]
    };
    let floor = lambda[0] * 1e-12; // a flat direction cannot be inflated without bound
    let l = lambda.map(|x| x.max(floor).max(f64::MIN_POSITIVE));
    let root_a =
        gain * (0..3).map(|j| c[j].sqrt() * l[j].sqrt()).sum::<f64>() / c.iter().sum::<f64>();
    [0, 1, 2].map(|j| root_a * c[j].sqrt() / l[j].sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A (w x h) grid with a bumpy height field; every vertex off the grid's rim is interior
    /// when the patch is the inner rectangle.
    fn grid(w: usize, h: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        for j in 0..h {
            for i in 0..w {
                let (x, y) = (i as f64, j as f64);
                p.push([
                    x + 0.1 * ((i * 3 + j) % 4) as f64,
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

    fn inner(w: usize, h: usize) -> Vec<u32> {
        (1..h - 1)
            .flat_map(|j| (1..w - 1).map(move |i| (j * w + i) as u32))
            .collect()
    }

    #[test]
    fn the_ring_is_the_patch_rim_and_the_blocks_are_the_dirichlet_laplacian() {
        let (w, h) = (9, 7);
        let (p, t) = grid(w, h);
        let mesh = Mesh::new(&p, &t).unwrap();
        let verts = inner(w, h);
        let (interior, boundary) = split(&mesh, &verts);
        // The patch is (w-2) x (h-2); its rim has 2 (w-2) + 2 (h-2) - 4 vertices.
        assert_eq!(boundary.len(), 2 * (w - 2) + 2 * (h - 2) - 4);
        assert_eq!(interior.len(), (w - 4) * (h - 4));
        let (lii, lib) = blocks(&mesh, &verts, &interior, &boundary);
        // Rows of [L_II L_IB] sum to zero: interior vertices see only patch vertices.
        for i in 0..interior.len() {
            let s: f64 = (0..interior.len()).map(|j| lii[(i, j)]).sum::<f64>()
                + (0..boundary.len()).map(|j| lib[(i, j)]).sum::<f64>();
            assert_eq!(s, 0.0);
        }
    }

    #[test]
    fn harmonic_extension_reproduces_affine_fields_exactly() {
        // On the grid each interior vertex of this triangulation has the 6 neighbours
        // (±1, 0), (0, ±1), ±(1, 1): their mean is the vertex itself, so every affine function
        // of the grid indices is discrete harmonic and must be its own extension (R = 0).
        let (w, h) = (12, 10);
        let (_, t) = grid(w, h);
        let p: Vec<[f64; 3]> = (0..w * h)
            .map(|k| {
                let (i, j) = ((k % w) as f64, (k / w) as f64);
                [
                    2.0 * i - 0.5 * j + 3.0,
                    0.25 * i + 1.5 * j - 7.0,
                    -i + 4.0 * j + 0.5,
                ]
            })
            .collect();
        let mesh = Mesh::new(&p, &t).unwrap();
        let verts = inner(w, h);
        let b = band(&mesh, &verts, 0.9).unwrap();
        let r = residual(&b, &p);
        let scale = 40.0;
        assert!(r.norm_max() < 1e-12 * scale, "residual {}", r.norm_max());
        // A non-harmonic field leaves a residual, and R is invariant under translation.
        let (q, _) = grid(w, h);
        let r1 = residual(&b, &q);
        assert!(r1.norm_max() > 1e-3);
        let shifted: Vec<[f64; 3]> = q
            .iter()
            .map(|v| [v[0] + 5.0, v[1] - 3.0, v[2] + 1e3])
            .collect();
        let r2 = residual(&b, &shifted);
        assert!((&r1 - &r2).norm_max() < 1e-10);
    }

    #[test]
    fn the_targets_have_the_enforced_soft_ratio_and_least_change() {
        let k = 15.0;
        let lambda_of = || [3.0, 2.0, 1.0];
        for lambda in [[5.0, 2.0, 0.5], [1.0, 1.0, 1.0], [9.0, 0.1, 0.01]] {
            for bit in [false, true] {
                let s = scales(lambda, bit, k, 1.0);
                let t = [0, 1, 2].map(|j| lambda[j] * s[j] * s[j]);
                let want = if bit { k } else { 1.0 };
                assert!((soft_ratio(t) - want).abs() < 1e-12 * want);
                assert!((t[0] / t[2] - k).abs() < 1e-12 * k);
                // The size is a stationary point of the change: scaling the targets by
                // 1 ± 1e-3 moves more.
                let cost = |g: f64| -> f64 {
                    (0..3)
                        .map(|j| ((g * t[j]).sqrt() - lambda[j].sqrt()).powi(2))
                        .sum()
                };
                assert!(cost(1.0) < cost(1.001) && cost(1.0) < cost(0.999));
            }
        }
        // The gain scales every target by gain².
        let (s1, s2) = (
            scales(lambda_of(), true, k, 1.0),
            scales(lambda_of(), true, k, 1.1),
        );
        for j in 0..3 {
            assert!((s2[j] - 1.1 * s1[j]).abs() < 1e-12 * s2[j]);
        }
        // Isotropic energy and scale leave ρ unchanged.
        let l = [4.0, 1.5, 0.25];
        let r = soft_ratio(l);
        assert!((soft_ratio(l.map(|x| 3.0 * x + 0.7)) - r).abs() < 1e-12 * r);
    }

    #[test]
    fn the_band_does_not_depend_on_the_vertex_order() {
        // Square grids are symmetric under (i, j) -> (j, i): their Dirichlet spectra have
        // equal pairs, and a cut inside one made the band follow the vertex order.
        let gcd = |mut a: usize, mut b: usize| {
            while b != 0 {
                (a, b) = (b, a % b);
            }
            a
        };
        let mut moved = 0;
        for w in 9..=18 {
            let (p, t) = grid(w, w);
            let p: Vec<[f64; 3]> = p.iter().map(|q| [q[0], q[1], 0.3 * q[2]]).collect();
            let n = p.len();
            let a = (7..).find(|&a| gcd(a, n) == 1).unwrap();
            let perm: Vec<u32> = (0..n).map(|v| ((v * a + 3) % n) as u32).collect();
            let mut p2 = vec![[0.0; 3]; n];
            for v in 0..n {
                p2[perm[v] as usize] = p[v];
            }
            let t2: Vec<[u32; 3]> = t.iter().map(|f| f.map(|v| perm[v as usize])).collect();
            let (m1, m2) = (Mesh::new(&p, &t).unwrap(), Mesh::new(&p2, &t2).unwrap());
            let verts = inner(w, w);
            let mut verts2: Vec<u32> = verts.iter().map(|&v| perm[v as usize]).collect();
            verts2.sort_unstable();
            let (b1, b2) = (
                band(&m1, &verts, 0.7).unwrap(),
                band(&m2, &verts2, 0.7).unwrap(),
            );
            let (h1, h2) = (
                high_part(&b1, &residual(&b1, &p)),
                high_part(&b2, &residual(&b2, &p2)),
            );
            let scale = h1.norm_max();
            for (i, &v) in b1.interior.iter().enumerate() {
                let j = b2.interior.binary_search(&perm[v as usize]).unwrap();
                for k in 0..3 {
                    assert!(
                        (h1[(i, k)] - h2[(j, k)]).abs() < 1e-9 * scale,
                        "grid {w}: vertex {v}: {} vs {}",
                        h1[(i, k)],
                        h2[(j, k)]
                    );
                }
            }
            moved += (b1.q.ncols() != low_count(b1.interior.len(), 0.7)) as usize;
        }
        // Some of these cuts fell inside an equal pair and were moved.
        assert!(moved > 0);
    }

    #[test]
    fn dirichlet_basis_reconstructs_the_residual_and_the_bands_split_it() {
        let (w, h) = (16, 13);
        let (p, t) = grid(w, h);
        let mesh = Mesh::new(&p, &t).unwrap();
        let verts = inner(w, h);
        let (interior, boundary) = split(&mesh, &verts);
        let (lii, lib) = blocks(&mesh, &verts, &interior, &boundary);
        let eig = lii.self_adjoint_eigen(faer::Side::Lower).unwrap();
        let n = interior.len();
        // L_II is positive definite (every interior component touches the ring).
        assert!((0..n).all(|k| eig.S()[k] > 1e-3));
        let b = band(&mesh, &verts, 0.7).unwrap();
        let r = residual(&b, &p);
        let scale = r.norm_max();
        // Full Dirichlet basis: C = U^T R, U C = R.
        let back = eig.U() * (eig.U().transpose() * &r);
        assert!((&back - &r).norm_max() < 1e-12 * scale.max(1.0));
        // L_II H + L_IB X_B = 0 for H = X_I - R: the extension is harmonic.
        let xb = Mat::<f64>::from_fn(boundary.len(), 3, |j, k| p[boundary[j] as usize][k]);
        let xi = Mat::<f64>::from_fn(n, 3, |i, k| p[interior[i] as usize][k]);
        let hx = &xi - &r;
        // R was formed from centred positions; centring moves H by the same constant, which
        // L_II + L_IB annihilates row by row.
        assert!((&(&lii * &hx) + &lib * &xb).norm_max() < 1e-10);
        // Low plus high is R; P_h is a projector.
        assert_eq!(b.q.ncols(), low_count(n, 0.7));
        let high = high_part(&b, &r);
        let low = &b.q * (b.q.transpose() * &r);
        assert!((&(&low + &high) - &r).norm_max() < 1e-12 * scale);
        assert!((&high_part(&b, &high) - &high).norm_max() < 1e-12 * scale);
    }
}
