//! MSDM2 (Lavoué, SGP 2011): the curvature it compares on a sphere (analytic), 0 for a mesh
//! against itself, symmetry, invariance to similarity transforms and re-ordering, growth with
//! noise, the observers' ranking of noise above smoothing of the same MRMS, and the same value
//! for any thread count.
#![cfg(feature = "eval")]
mod common;
use common::{Rng, apply, load};
use spectralmark::Mesh;
use spectralmark::eval::attacks;
use spectralmark::eval::metrics;
use spectralmark::eval::msdm2::{curvature, msdm2};

fn value(a: &(Vec<[f64; 3]>, Vec<[u32; 3]>), b: &(Vec<[f64; 3]>, Vec<[u32; 3]>)) -> f64 {
    let ma = Mesh::new(&a.0, &a.1).unwrap();
    let mb = Mesh::new(&b.0, &b.1).unwrap();
    msdm2(&ma, &mb).value
}

/// Geodesic sphere of radius `r`: an icosahedron subdivided `levels` times, projected.
fn sphere(r: f64, levels: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let (p, t) = common::ellipsoid(r, r, r, 8, 16);
    // Refine the UV sphere by midpoint subdivision, projecting onto the sphere each time.
    let (mut p, mut t) = (p, t);
    for _ in 0..levels {
        let (np, nt) = attacks::subdivide(&p, &t);
        p = np
            .into_iter()
            .map(|v| {
                let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                v.map(|x| r * x / n)
            })
            .collect();
        t = nt;
    }
    (p, t)
}

#[test]
fn curvature_of_a_sphere_is_one_over_its_radius() {
    // Mean curvature amplitude (|k1| + |k2|) / 2 = 1/R everywhere on a sphere of radius R.
    let r = 2.5;
    let (p, t) = sphere(r, 3);
    let m = Mesh::new(&p, &t).unwrap();
    let edge = 2.0 * std::f64::consts::PI * r / 128.0;
    // A ball over several edges (the estimator's convergence regime, Cohen-Steiner and
    // Morvan 2003); smaller than an edge it is the 1-ring estimate, scaled by edge / radius.
    for radius in [3.0 * edge, 6.0 * edge] {
        let c = curvature(&m, radius);
        let (lo, hi) = c
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
        let mean = c.iter().sum::<f64>() / c.len() as f64;
        println!(
            "radius {radius:.4}: mean {mean:.5}, range [{lo:.5}, {hi:.5}], 1/R {}",
            1.0 / r
        );
        assert!((mean * r - 1.0).abs() < 0.03, "mean {mean}");
        assert!(lo * r > 0.8 && hi * r < 1.2, "[{lo}, {hi}]");
    }
}

#[test]
fn identical_meshes_give_zero_and_the_value_is_symmetric() {
    let a = load("bunny.obj");
    let z = value(&a, &a);
    println!("bunny vs itself: {z:e}");
    assert!(z < 1e-12, "{z}");
    let b = (attacks::noise(&a.0, 0.001, 7), a.1.clone());
    let (ma, mb) = (
        Mesh::new(&a.0, &a.1).unwrap(),
        Mesh::new(&b.0, &b.1).unwrap(),
    );
    let ab = msdm2(&ma, &mb);
    let ba = msdm2(&mb, &ma);
    println!("noise 0.1%: {ab:?}");
    assert_eq!(ab.value, ba.value);
    assert_eq!((ab.x_to_y, ab.y_to_x), (ba.y_to_x, ba.x_to_y));
    // The one-sided values differ (the metric is not symmetric in itself): the mean matters.
    assert!(ab.x_to_y != ab.y_to_x);
    assert!(ab.value > 0.0 && ab.value < 1.0);
}

#[test]
fn invariant_to_similarity_and_reordering() {
    let a = load("rocker-arm.obj");
    let b = (attacks::noise(&a.0, 0.002, 3), a.1.clone());
    let d = value(&a, &b);
    let mut rng = Rng(11);
    let rot = rng.rotation();
    let (s, tr) = (3.7, [0.3, -2.0, 5.0]);
    // The same rotation, scale and translation of both meshes, each re-ordered differently.
    let moved = |m: &(Vec<[f64; 3]>, Vec<[u32; 3]>), seed: u64| {
        let p: Vec<[f64; 3]> = m.0.iter().map(|&x| apply(&rot, s, tr, x)).collect();
        attacks::reorder(&p, &m.1, seed)
    };
    let d2 = value(&moved(&a, 1), &moved(&b, 2));
    println!("rocker-arm noise 0.2%: {d} moved: {d2}");
    assert!(d > 0.01);
    assert!((d2 - d).abs() < 1e-9 * d, "{d} vs {d2}");
}

#[test]
fn grows_with_noise_and_ranks_noise_above_smoothing_of_the_same_mrms() {
    let a = load("bunny.obj");
    let levels = [0.0005, 0.001, 0.002];
    let v: Vec<f64> = levels
        .iter()
        .map(|&f| value(&a, &(attacks::noise(&a.0, f, 5), a.1.clone())))
        .collect();
    println!("noise {levels:?}: MSDM2 {v:?}");
    assert!(
        v[0] > 0.0 && v[0] < v[1] && v[1] < v[2] && v[2] < 1.0,
        "{v:?}"
    );

    // Laplacian smoothing, and noise scaled to the same MRMS (the noise displacement is
    // linear in its amplitude for a fixed seed; the MRMS is then checked).
    let smooth = (attacks::smooth(&a.0, &a.1, 0.5, 10), a.1.clone());
    let m_smooth = metrics::mrms(&a.0, &a.1, &smooth.0, &smooth.1);
    let probe = 0.001;
    let m_probe = metrics::mrms(&a.0, &a.1, &attacks::noise(&a.0, probe, 5), &a.1);
    let noisy = (
        attacks::noise(&a.0, probe * m_smooth / m_probe, 5),
        a.1.clone(),
    );
    let m_noisy = metrics::mrms(&a.0, &a.1, &noisy.0, &noisy.1);
    let (d_smooth, d_noisy) = (value(&a, &smooth), value(&a, &noisy));
    println!(
        "smoothing: MRMS {m_smooth:.3e} MSDM2 {d_smooth:.4}; noise: MRMS {m_noisy:.3e} MSDM2 {d_noisy:.4}"
    );
    assert!((m_noisy / m_smooth - 1.0).abs() < 0.1);
    // Lavoué et al. (2006) and the SGP 2011 databases: observers rate noise far more visible
    // than a smoothing that moves the surface as much.
    assert!(d_noisy > 1.3 * d_smooth, "{d_noisy} vs {d_smooth}");
}

#[test]
fn the_same_value_for_any_thread_count() {
    let a = load("rocker-arm.obj");
    let b = (attacks::noise(&a.0, 0.001, 9), a.1.clone());
    let many = value(&a, &b);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| value(&a, &b));
    assert_eq!(many.to_bits(), one.to_bits());
}

#[test]
fn different_connectivity_is_compared_through_the_surface() {
    // A midpoint-subdivided copy has other vertices and faces on the same surface. Windows on
    // the original, matched onto the copy by projection, see (almost) the same curvature: the
    // original's vertices are the copy's, and a curvature ball smaller than half an edge
    // meets the same edges at the same dihedral angles. The other direction is not small:
    // at the published radii (below the mean edge on these meshes) the estimator depends on
    // the sampling (a new mid-edge vertex sees one creased edge where an old one sees six).
    let a = load("rocker-arm.obj");
    let sub = attacks::subdivide(&a.0, &a.1);
    let (ma, ms) = (
        Mesh::new(&a.0, &a.1).unwrap(),
        Mesh::new(&sub.0, &sub.1).unwrap(),
    );
    let d = msdm2(&ms, &ma);
    let d_noise = value(&a, &(attacks::noise(&a.0, 0.001, 4), a.1.clone()));
    println!("subdivided: {d:?}, noise 0.1%: {d_noise:.4}");
    assert!(d.x_to_y < 0.25 * d_noise, "{d:?} vs {d_noise}");
}
