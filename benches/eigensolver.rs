//! faer against nalgebra for the dense symmetric eigendecomposition of patch-sized
//! Laplacians (grid graphs of n vertices): medians of 5 runs each.
//!
//!     cargo bench --bench eigensolver
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self, ComputeEigenvectors};
use faer::{Mat, Par};
#[path = "../tests/common/mod.rs"]
mod common;
use std::time::Instant;
fn main() {
    projector_paths();
    for &n in &[200usize, 400, 800] {
        // grid-like Laplacian
        let w = (n as f64).sqrt() as usize;
        let mut l = Mat::<f64>::zeros(n, n);
        for i in 0..n {
            for &j in &[i + 1, i + w] {
                if j < n {
                    l[(i, j)] = -1.0;
                    l[(j, i)] = -1.0;
                    l[(i, i)] += 1.0;
                    l[(j, j)] += 1.0;
                }
            }
        }
        let reps = 5;
        let mut tf = vec![];
        for _ in 0..reps {
            let t = Instant::now();
            let mut s = faer::diag::Diag::<f64>::zeros(n);
            let mut u = Mat::<f64>::zeros(n, n);
            let params = Default::default();
            let req =
                evd::self_adjoint_evd_scratch::<f64>(n, ComputeEigenvectors::Yes, Par::Seq, params);
            let mut buf = MemBuffer::new(req);
            evd::self_adjoint_evd(
                l.as_ref(),
                s.as_mut(),
                Some(u.as_mut()),
                Par::Seq,
                MemStack::new(&mut buf),
                params,
            )
            .unwrap();
            tf.push(t.elapsed().as_secs_f64());
        }
        let ln = nalgebra::DMatrix::from_fn(n, n, |i, j| l[(i, j)]);
        let mut tn = vec![];
        for _ in 0..reps {
            let t = Instant::now();
            let e = nalgebra::SymmetricEigen::new(ln.clone());
            std::hint::black_box(e);
            tn.push(t.elapsed().as_secs_f64());
        }
        tf.sort_by(f64::total_cmp);
        tn.sort_by(f64::total_cmp);
        println!(
            "n={n}: faer {:.1} ms, nalgebra {:.1} ms (medians), ratio {:.1}",
            tf[reps / 2] * 1e3,
            tn[reps / 2] * 1e3,
            tn[reps / 2] / tf[reps / 2]
        );
    }
}

/// The two ways to form P_h V (src/spectral.rs) on real patches: the dense eigendecomposition
/// against the rational (Zolotarev) projector, per patch, medians over the first patches of
/// each mesh's paper-preset segmentation, and on subdivided copies for larger patches.
fn projector_paths() {
    use spectralmark::internals::{DENSE_MAX, high_band};
    use spectralmark::{Mesh, Params, SpectralParams, analyse};
    println!("\nhigh-band projection per patch (dense EVD vs rational), paper preset:");
    // (mesh, subdivision steps, patch count): small patches near the switch-over, the paper
    // preset's, and the larger patches of subdivided copies.
    for (name, levels, patches) in [
        ("bunny.obj", 0usize, 240usize),
        ("bunny.obj", 0, 160),
        ("bunny.obj", 0, 70),
        ("horse.obj", 0, 70),
        ("bunny.obj", 1, 70),
        ("bunny.obj", 2, 70),
    ] {
        let params = Params {
            method: SpectralParams {
                patches,
                ..SpectralParams::default()
            }
            .into(),
            ..Params::default()
        };
        let high = params.as_spectral().unwrap().high_band;
        let (mut p, mut t) = common::load(name);
        for _ in 0..levels {
            (p, t) = spectralmark::eval::attacks::Attack::Subdivide.apply(&p, &t, 0);
        }
        let mesh = Mesh::new(&p, &t).unwrap();
        let an = analyse(&mesh, &p, b"bench", &params).unwrap();
        let (mut td, mut tr, mut sizes, mut worst, mut poles) =
            (vec![], vec![], vec![], 0f64, vec![]);
        let take = if levels >= 2 { 4 } else { 12 };
        for &c in an.carriers.iter().take(take) {
            let verts = &an.segmentation.patches[c].vertices;
            let n = verts.len();
            let mut mean = [0.0; 3];
            for &v in verts {
                for k in 0..3 {
                    mean[k] += p[v as usize][k] / n as f64;
                }
            }
            let v: Vec<[f64; 3]> = verts
                .iter()
                .map(|&i| std::array::from_fn(|k| p[i as usize][k] - mean[k]))
                .collect();
            let t0 = Instant::now();
            let (hr, r) = high_band(&mesh, verts, &v, high, false).unwrap();
            tr.push(t0.elapsed().as_secs_f64());
            if n > 4000 {
                // The dense EVD takes minutes here; time the rational path only.
                sizes.push(n as f64);
                poles.push(r as f64);
                continue;
            }
            let t0 = Instant::now();
            let (hd, _) = high_band(&mesh, verts, &v, high, true).unwrap();
            td.push(t0.elapsed().as_secs_f64());
            let scale = v.iter().flatten().fold(0f64, |a, &x| a.max(x.abs()));
            let dev = hd
                .iter()
                .flatten()
                .zip(hr.iter().flatten())
                .fold(0f64, |a, (x, y)| a.max((x - y).abs()));
            worst = worst.max(dev / scale);
            sizes.push(n as f64);
            poles.push(r as f64);
        }
        if td.is_empty() {
            println!(
                "  {name} x{levels} subdiv, N={patches}: {} patches, median n {:.0}, poles {:.0}: rational {:.1} ms (dense not run)",
                sizes.len(),
                median(sizes),
                median(poles),
                median(tr) * 1e3
            );
            continue;
        }
        let (d, r) = (median(td), median(tr));
        println!(
            "  {name} x{levels} subdiv, N={patches}: {} patches, median n {:.0}, poles {:.0}: dense {:.1} ms, rational {:.1} ms (ratio {:.1}); max |diff| {:.1e} rel.",
            sizes.len(),
            median(sizes),
            median(poles),
            d * 1e3,
            r * 1e3,
            d / r,
            worst
        );
    }
    println!("  (patches of at most {DENSE_MAX} vertices use the dense path)");
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
