//! Perceptual masking of the surface method (issue 22, part 2): the moves shaped by the local
//! roughness of the original, so that its smooth regions move least, with the blind detector
//! unchanged. Measured on the bunny with the key and payload below.
mod common;
use common::{Rng, load};
use spectralmark::eval::attacks::noise;
use spectralmark::methods::surface::{MASKING_EXPONENT, roughness};
use spectralmark::{Error, Mesh, Params, SurfaceParams, detect, embed};

fn errors(a: &[bool], b: &[bool]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}

/// The surface method with masking exponent `gamma`.
fn surface(gamma: f64) -> Params {
    let mut p = Params::surface();
    p.as_surface_mut().unwrap().masking = gamma;
    p
}

/// Vertex areas (a third of each adjacent face's).
fn areas(p: &[[f64; 3]], t: &[[u32; 3]]) -> Vec<f64> {
    let mut m = vec![0.0; p.len()];
    for f in t {
        let [a, b, c] = f.map(|i| p[i as usize]);
        let (u, v) = (
            [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
            [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
        );
        let x = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let area = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt() / 6.0;
        for &i in f {
            m[i as usize] += area;
        }
    }
    m
}

/// Area-weighted RMS displacement over the vertices `vs`.
fn rms(vs: &[usize], m: &[f64], a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for &v in vs {
        let d2: f64 = (0..3).map(|k| (b[v][k] - a[v][k]).powi(2)).sum();
        num += m[v] * d2;
        den += m[v];
    }
    (num / den).sqrt()
}

#[test]
fn the_smoothest_decile_moves_less_and_the_mark_reads_blindly() {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let mut rng = Rng(2201);
    let key = b"masking test key";
    let payload = rng.bits(Params::surface().bits);
    let plain = embed(&mesh, key, &payload, &surface(0.0)).unwrap();
    let masked = embed(&mesh, key, &payload, &surface(MASKING_EXPONENT)).unwrap();
    assert!(masked.report.converged && masked.report.min_margin >= 0.99f64.exp());

    // Deciles of the original's roughness (the masking's own measure, at the defaults).
    let rho = roughness(&mesh, &SurfaceParams::default()).unwrap();
    let m = areas(&p, &t);
    let mut order: Vec<usize> = (0..p.len()).filter(|&v| m[v] > 0.0).collect();
    order.sort_by(|&a, &b| rho[a].total_cmp(&rho[b]).then(a.cmp(&b)));
    let decile = order.len() / 10;
    let (smooth, rough) = (&order[..decile], &order[order.len() - decile..]);
    let ratio_smooth =
        rms(smooth, &m, &p, &masked.positions) / rms(smooth, &m, &p, &plain.positions);
    let ratio_rough = rms(rough, &m, &p, &masked.positions) / rms(rough, &m, &p, &plain.positions);
    let ratio_all = rms(&order, &m, &p, &masked.positions) / rms(&order, &m, &p, &plain.positions);
    println!(
        "RMS displacement masked / plain: smoothest decile {ratio_smooth:.3}, roughest {ratio_rough:.3}, all {ratio_all:.3}"
    );
    // Measured 0.543 / 1.956 / 1.136 (the probe's 4 other keys: 0.51 of the plain RMS in
    // the smoothest decile, 0.58 in the smoothest 20 %).
    assert!(ratio_smooth < 0.65, "smoothest decile {ratio_smooth}");
    assert!(ratio_rough > 1.5, "roughest decile {ratio_rough}");
    // The energy is moved, not multiplied: the total grows only by the Cauchy-Schwarz factor
    // of the reshaped moves (the same correlation from a less even shape).
    assert!(ratio_all < 1.25, "all {ratio_all}");

    // Blind: the detector has no masking map, and reads the masked mark with the parameters
    // of either embedding.
    let marked = Mesh::new(&masked.positions, &t).unwrap();
    for gamma in [0.0, MASKING_EXPONENT] {
        let d = detect(&marked, key, &surface(gamma)).unwrap();
        assert_eq!(errors(&d.bits, &payload), 0, "read with masking {gamma}");
        assert_eq!(d.ratios, masked.report.ratios);
    }

    // Noise of 0.5 % of the mean distance to the centroid, the bench's strongest level.
    let noisy = noise(&masked.positions, 0.005, 7);
    let d = detect(
        &Mesh::new(&noisy, &t).unwrap(),
        key,
        &surface(MASKING_EXPONENT),
    )
    .unwrap();
    assert_eq!(errors(&d.bits, &payload), 0, "after noise 0.5 %");
}

#[test]
fn masking_is_deterministic_whatever_the_thread_count() {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = surface(MASKING_EXPONENT);
    let payload = Rng(2202).bits(params.bits);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let a = one.install(|| embed(&mesh, b"determinism", &payload, &params).unwrap());
    let b = embed(&mesh, b"determinism", &payload, &params).unwrap();
    let bits = |e: &spectralmark::Embedding| {
        e.positions
            .iter()
            .flatten()
            .map(|x| x.to_bits())
            .collect::<Vec<u64>>()
    };
    assert_eq!(bits(&a), bits(&b));
    // And masking changes the output (the gain is not silently 1).
    let plain = embed(&mesh, b"determinism", &payload, &surface(0.0)).unwrap();
    assert_ne!(bits(&plain), bits(&b));
}

#[test]
fn roughness_is_near_zero_on_a_sphere_grows_with_noise_and_has_no_unit() {
    // Constant curvature has no variation: a sphere is smooth, however curved; the same
    // sphere with noise is rough; and the roughness is dimensionless and independent of the
    // pose (curvature times the size S, cotangent weights invariant to similarities).
    let (p, t) = common::icosphere(5);
    let sp = SurfaceParams::default();
    let mean = |r: &[f64]| r.iter().sum::<f64>() / r.len() as f64;
    let sphere = roughness(&Mesh::new(&p, &t).unwrap(), &sp).unwrap();
    let mut rng = Rng(2203);
    let noisy: Vec<[f64; 3]> = p
        .iter()
        .map(|q| q.map(|x| x * (1.0 + 0.002 * rng.normal())))
        .collect();
    let rough = roughness(&Mesh::new(&noisy, &t).unwrap(), &sp).unwrap();
    let rougher: Vec<[f64; 3]> = p
        .iter()
        .map(|q| q.map(|x| x * (1.0 + 0.006 * rng.normal())))
        .collect();
    let rougher = roughness(&Mesh::new(&rougher, &t).unwrap(), &sp).unwrap();
    println!(
        "mean roughness: sphere {:.3e}, noise 0.2 % {:.3e}, 0.6 % {:.3e}",
        mean(&sphere),
        mean(&rough),
        mean(&rougher)
    );
    // Measured 6.2e-3 against 8.5 (the sphere's is the discretisation's curvature error).
    assert!(mean(&sphere) < 0.01 * mean(&rough));
    // Linear in the noise amplitude, to the statistics of the sample: 3x the amplitude gave
    // 2.81x (24.0).
    let growth = mean(&rougher) / mean(&rough);
    assert!((2.7..3.3).contains(&growth), "growth {growth}");
    // Similarity: scaled by 7, rotated, moved.
    let (c, s) = (0.6f64, 0.8f64);
    let moved: Vec<[f64; 3]> = noisy
        .iter()
        .map(|q| {
            [
                7.0 * (c * q[0] - s * q[1]) + 3.0,
                7.0 * (s * q[0] + c * q[1]) - 1.0,
                7.0 * q[2] + 0.5,
            ]
        })
        .collect();
    let same = roughness(&Mesh::new(&moved, &t).unwrap(), &sp).unwrap();
    let worst = rough
        .iter()
        .zip(&same)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-6 * mean(&rough),
        "similarity changed it by {worst:e}"
    );
}

#[test]
fn a_bad_masking_exponent_is_refused() {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload = vec![true; Params::surface().bits];
    for gamma in [-0.5, f64::NAN, 4.5, f64::INFINITY] {
        match embed(&mesh, b"k", &payload, &surface(gamma)) {
            Err(Error::InvalidParameter(msg)) => assert!(msg.contains("masking"), "{msg}"),
            other => panic!("masking {gamma}: {:?}", other.map(|_| ())),
        }
    }
}
