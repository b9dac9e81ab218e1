#[path = "../tests/common/mod.rs"]
mod common;
use spectralmark::{Mesh, Params};
use std::time::Instant;

fn main() {
    let name = std::env::args().nth(1).unwrap_or("bunny.obj".into());
    let (p, t) = common::load(&name);
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params::default();
    let mut rng = common::Rng(7);
    for trial in 0..3 {
        let key = format!("key-{trial}");
        let payload = rng.bits(64);
        let t0 = Instant::now();
        let e = spectralmark::embed(&mesh, key.as_bytes(), &payload, &params).unwrap();
        let te = t0.elapsed();
        let m2 = Mesh::new(&e.positions, &t).unwrap();
        let t1 = Instant::now();
        let d = spectralmark::detect(&m2, key.as_bytes(), &params).unwrap();
        let td = t1.elapsed();
        let errs = d.bits.iter().zip(&payload).filter(|(a, b)| a != b).count();
        println!("{name} trial {trial}: embed {:.2?} (iter {}, conv {}, margin {:.3}, cap {}) detect {:.2?} errors {errs} margin {:.3}",
            te, e.report.iterations, e.report.converged, e.report.min_margin, e.report.capacity, td, d.min_margin);
    }
}
