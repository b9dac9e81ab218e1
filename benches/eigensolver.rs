//! faer against nalgebra for the dense symmetric eigendecomposition of patch-sized
//! Laplacians (grid graphs of n vertices): medians of 5 runs each.
//!
//!     cargo bench --bench eigensolver
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self, ComputeEigenvectors};
use faer::{Mat, Par};
use std::time::Instant;
fn main() {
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
