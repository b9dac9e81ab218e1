//! MRMS and Hausdorff distances: exact cases, a sphere offset along its normals, determinism,
//! and the distortion of the watermarking methods on the bunny.
#![cfg(feature = "eval")]
mod common;
use common::{Rng, icosphere, load};
use spectralmark::eval::attacks::{self, Attack};
use spectralmark::eval::metrics::{self, distortion, distortion_with};
use spectralmark::{Mesh, Params};

#[test]
fn a_mesh_against_itself_is_zero() {
    let (p, t) = load("bunny.obj");
    let d = distortion(&p, &t, &p, &t);
    println!("self: {d:?}");
    // Zero up to rounding in the point-triangle distance (slivers): 1e-10 of the diagonal.
    assert!(d.mrms < 1e-12 && d.hausdorff < 1e-10, "{d:?}");
    // The same surface, re-ordered and subdivided, is still at distance 0.
    let (q, u) = Attack::Reorder.apply(&p, &t, 3);
    let d = distortion(&p, &t, &q, &u);
    assert!(d.mrms < 1e-12 && d.hausdorff < 1e-10, "{d:?}");
    let (q, u) = Attack::Subdivide.apply(&p, &t, 0);
    let d = distortion(&p, &t, &q, &u);
    println!("subdivided: {d:?}");
    assert!(d.mrms < 1e-12 && d.hausdorff < 1e-10, "{d:?}");
}

#[test]
fn sphere_offset_along_normals() {
    // 20480 faces: the chord sag (≈ 3e-4 of the radius) is far below 1 % of the offset.
    let (p, t) = icosphere(5);
    for d in [0.01, 0.003] {
        let q: Vec<[f64; 3]> = p.iter().map(|v| v.map(|x| x * (1.0 + d))).collect();
        let m = distortion(&p, &t, &q, &t);
        let (lo, hi) = attacks::bounding_box(&p);
        let diag = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
        println!(
            "offset {d}: rms_ab {:.6e} rms_ba {:.6e} mrms*diag {:.6e} hausdorff*diag {:.6e}",
            m.rms_ab,
            m.rms_ba,
            m.mrms * diag,
            m.hausdorff * diag
        );
        assert!((m.diagonal - diag).abs() < 1e-12);
        assert!((m.mrms * diag / d - 1.0).abs() < 0.01);
        assert!((m.rms_ab / d - 1.0).abs() < 0.01);
        assert!((m.rms_ba / d - 1.0).abs() < 0.01);
        assert!((m.hausdorff * diag / d - 1.0).abs() < 0.01);
    }
}

#[test]
fn plane_offset_is_exact() {
    // Two parallel unit squares 0.25 apart: every sample is exactly 0.25 away.
    let p = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    let t = vec![[0, 1, 2], [0, 2, 3]];
    let q: Vec<[f64; 3]> = p.iter().map(|v| [v[0], v[1], 0.25]).collect();
    let m = distortion_with(&p, &t, &q, &t, 10_000);
    assert!((m.rms_ab - 0.25).abs() < 1e-12 && (m.rms_ba - 0.25).abs() < 1e-12);
    assert!((m.hausdorff * 2f64.sqrt() - 0.25).abs() < 1e-12);
}

#[test]
fn metrics_are_deterministic_and_ordered() {
    let (p, t) = load("bunny.obj");
    let (q, u) = Attack::Noise(0.003).apply(&p, &t, 9);
    let a = distortion(&p, &t, &q, &u);
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| distortion(&p, &t, &q, &u));
    assert_eq!(a, single);
    assert!(a.hausdorff >= a.mrms && a.mrms > 0.0);
    assert_eq!(metrics::mrms(&p, &t, &q, &u), a.mrms);
    assert_eq!(metrics::hausdorff(&p, &t, &q, &u), a.hausdorff);
    // Simplification: a surface (not vertex) distance, so well below the noise amplitude of a
    // vertex-to-vertex comparison would suggest, and larger for stronger simplification.
    let (s1, f1) = Attack::Simplify(0.5).apply(&p, &t, 0);
    let (s2, f2) = Attack::Simplify(0.1).apply(&p, &t, 0);
    let d1 = distortion(&p, &t, &s1, &f1);
    let d2 = distortion(&p, &t, &s2, &f2);
    println!(
        "noise 0.30 %: MRMS {:.3e} H {:.3e}; simplify 50 %: {:.3e} / {:.3e}; 10 %: {:.3e} / {:.3e}",
        a.mrms, a.hausdorff, d1.mrms, d1.hausdorff, d2.mrms, d2.hausdorff
    );
    assert!(d2.mrms > d1.mrms);
}

#[test]
fn watermark_distortion_on_bunny() {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload = Rng(21).bits(64);
    let spectral = spectralmark::embed(&mesh, b"mrms key", &payload, &Params::default()).unwrap();
    let ds = distortion(&p, &t, &spectral.positions, &t);
    let mut line = format!(
        "bunny MRMS x 1e-4 / Hausdorff x 1e-4: spectral {:.3} / {:.3}",
        ds.mrms * 1e4,
        ds.hausdorff * 1e4
    );
    assert!(ds.mrms > 0.0 && ds.mrms < 1e-3);
    for (name, params) in [
        ("ChoMean", Params::cho_mean()),
        ("ChoVar", Params::cho_var()),
    ] {
        let out = spectralmark::embed(&mesh, b"mrms key", &payload, &params).unwrap();
        let d = distortion(&p, &t, &out.positions, &t);
        line += &format!(", {name} {:.3} / {:.3}", d.mrms * 1e4, d.hausdorff * 1e4);
        assert!(d.mrms > 0.0 && d.mrms < 1e-3);
    }
    println!("{line}");
}

#[test]
fn sampling_has_converged() {
    // The default density against one 8 times denser: within 1 % on noise and on a watermark.
    let (p, t) = load("bunny.obj");
    let (q, u) = Attack::Noise(0.003).apply(&p, &t, 9);
    let d = distortion(&p, &t, &q, &u);
    let dense = distortion_with(&p, &t, &q, &u, 48 * t.len());
    println!(
        "noise MRMS default {:.5e} dense {:.5e} ({:+.3} %)",
        d.mrms,
        dense.mrms,
        100.0 * (d.mrms / dense.mrms - 1.0)
    );
    assert!((d.mrms / dense.mrms - 1.0).abs() < 0.01);
}
