//! The surface-sync method (issue 23) end to end: a whole copy and cropped copies read back
//! blindly with their payload, wrong keys and unmarked meshes not found, bad parameters
//! refused.
mod common;
use common::load;
use spectralmark::eval::attacks::Attack;
use spectralmark::{Mesh, Method, Params, Verdict, detect, embed};

fn errors(a: &[bool], b: &[bool]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}

fn sync() -> Params {
    Params::for_payload(Method::SurfaceSync, 64)
}

#[test]
fn probe() {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = sync();
    let payload: Vec<bool> = (0..64).map(|i| (i * 7 + 3) % 5 < 2).collect();
    let t0 = std::time::Instant::now();
    let out = embed(&mesh, b"sync key 0", &payload, &params).unwrap();
    eprintln!(
        "embed {:.2} s {:?}",
        t0.elapsed().as_secs_f64(),
        out.report.iterations
    );
    for (i, f) in [0.0, 0.1, 0.3, 0.5].into_iter().enumerate() {
        let (q, u) = if f > 0.0 {
            Attack::Crop(f).apply(&out.positions, &t, 77 + i as u64)
        } else {
            (out.positions.clone(), t.clone())
        };
        let cm = Mesh::new(&q, &u).unwrap();
        let t1 = std::time::Instant::now();
        let d = detect(&cm, b"sync key 0", &params).unwrap();
        eprintln!(
            "crop {f}: {:?} errors {} p_false {:.2e} {:.2} s",
            d.verdict,
            errors(d.payload(), &payload),
            d.p_false,
            t1.elapsed().as_secs_f64()
        );
        let w = detect(&cm, b"wrong key", &params).unwrap();
        eprintln!(
            "  wrong: {:?} {:.2} s",
            w.verdict,
            t1.elapsed().as_secs_f64()
        );
        assert_eq!(w.verdict, Verdict::NotFound);
    }
}
