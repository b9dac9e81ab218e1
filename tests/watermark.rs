//! Section 5 end to end: blind round trips, invariance, wrong keys, determinism, bad input.
mod common;
use common::{Rng, load, similarity_and_shuffle};
use spectralmark::{Error, Mesh, Params, SpectralParams, detect, embed};

fn errors(a: &[bool], b: &[bool]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}

fn round_trips(name: &str, seed: u64) {
    let (p, t) = load(name);
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params::default();
    let mut rng = Rng(seed);
    for trial in 0..5 {
        let key = format!("{name} key {}", rng.next_u64());
        let payload = rng.bits(params.bits);
        let out = embed(&mesh, key.as_bytes(), &payload, &params).unwrap();
        let r = &out.report;
        let marked = Mesh::new(&out.positions, &t).unwrap();
        let d = detect(&marked, key.as_bytes(), &params).unwrap();
        println!(
            "{name} #{trial}: rounds {} converged {} margin {:.3} capacity {}; detect margin {:.3}",
            r.iterations, r.converged, r.min_margin, r.capacity, d.min_margin
        );
        assert_eq!(
            errors(&d.bits, &payload),
            0,
            "{name} #{trial}: blind detection"
        );
        assert!(r.min_margin > 1.0);
        // The report is the detector's own view of the output (the loop updates P_h V
        // incrementally between rounds, so equal to the rounding of the rational projector).
        assert_eq!(r.ratios.len(), d.ratios.len());
        for (a, b) in r.ratios.iter().zip(&d.ratios) {
            assert!((a - b).abs() <= 1e-9 * b, "report {a} vs detector {b}");
        }
        // Similarity transform and re-ordering of vertices, faces and corners.
        let (q, u) = similarity_and_shuffle(&mut rng, &out.positions, &t);
        let moved = Mesh::new(&q, &u).unwrap();
        let d2 = detect(&moved, key.as_bytes(), &params).unwrap();
        assert_eq!(
            errors(&d2.bits, &payload),
            0,
            "{name} #{trial}: after similarity + re-ordering"
        );
    }
}

#[test]
fn bunny_round_trips_blindly() {
    round_trips("bunny.obj", 1);
}

#[test]
fn horse_round_trips_blindly() {
    round_trips("horse.obj", 2);
}

#[test]
fn rocker_arm_round_trips_blindly() {
    round_trips("rocker-arm.obj", 3);
}

#[test]
fn wrong_keys_read_noise() {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params::default();
    let mut rng = Rng(99);
    let payload = rng.bits(params.bits);
    let out = embed(&mesh, b"the right key", &payload, &params).unwrap();
    let marked = Mesh::new(&out.positions, &t).unwrap();
    let mut total = 0;
    for k in 0..10 {
        let d = detect(&marked, format!("wrong key {k}").as_bytes(), &params).unwrap();
        total += errors(&d.bits, &payload);
    }
    let ber = total as f64 / (10 * params.bits) as f64;
    println!("wrong-key bit error rate {ber:.3}");
    assert!((0.3..=0.7).contains(&ber), "wrong-key BER {ber}");
}

#[test]
fn output_is_bit_identical_with_one_thread_and_with_all() {
    let (p, t) = load("rocker-arm.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params::default();
    let payload = Rng(5).bits(params.bits);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let a = one.install(|| embed(&mesh, b"determinism", &payload, &params).unwrap());
    let b = embed(&mesh, b"determinism", &payload, &params).unwrap();
    let bits = |e: &spectralmark::Embedding| {
        e.positions
            .iter()
            .flat_map(|p| p.map(f64::to_bits))
            .collect::<Vec<u64>>()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.report, b.report);
    let marked = Mesh::new(&a.positions, &t).unwrap();
    let da = one.install(|| detect(&marked, b"determinism", &params).unwrap());
    let db = detect(&marked, b"determinism", &params).unwrap();
    assert_eq!(da, db);
}

#[test]
fn the_watermark_moves_vertices_only_slightly() {
    let (p, t) = load("rocker-arm.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params::default();
    let out = embed(&mesh, b"distortion", &Rng(8).bits(params.bits), &params).unwrap();
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for v in &p {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    let diag = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    let rms = (p
        .iter()
        .zip(&out.positions)
        .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>())
        .sum::<f64>()
        / p.len() as f64)
        .sqrt();
    println!(
        "vertex RMS displacement / bbox diagonal = {:.2e}",
        rms / diag
    );
    assert!(rms > 0.0 && rms / diag < 5e-3, "rms/diag = {}", rms / diag);
}

fn tetra() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    (
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
}

#[test]
fn bad_input_gets_its_own_error() {
    let (p, t) = tetra();
    assert!(matches!(Mesh::new(&[], &t), Err(Error::EmptyMesh { .. })));
    assert!(matches!(Mesh::new(&p, &[]), Err(Error::EmptyMesh { .. })));
    let mut bad_t = t.clone();
    bad_t[2][1] = 4;
    assert_eq!(
        Mesh::new(&p, &bad_t).unwrap_err(),
        Error::IndexOutOfRange {
            triangle: 2,
            index: 4,
            vertex_count: 4
        }
    );
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut q = p.clone();
        q[3][1] = bad;
        assert_eq!(
            Mesh::new(&q, &t).unwrap_err(),
            Error::NonFinite { vertex: 3 }
        );
    }
    let degenerate = vec![[0, 0, 1], [1, 2, 2], [3, 3, 3]];
    assert_eq!(Mesh::new(&p, &degenerate).unwrap_err(), Error::Degenerate);
    let collinear: Vec<[f64; 3]> = (0..4).map(|i| [i as f64, 2.0 * i as f64, 0.0]).collect();
    assert_eq!(Mesh::new(&collinear, &t).unwrap_err(), Error::Degenerate);

    let params = Params::default();
    let payload = vec![true; params.bits];
    let small = Mesh::new(&p, &t).unwrap();
    assert!(matches!(
        embed(&small, b"k", &payload, &params),
        Err(Error::TooFewVertices { vertices: 4, .. })
    ));
    assert!(matches!(
        detect(&small, b"k", &params),
        Err(Error::TooFewVertices { vertices: 4, .. })
    ));

    let (bp, bt) = load("spot.obj");
    let spot = Mesh::new(&bp, &bt).unwrap();
    assert_eq!(
        embed(&spot, b"k", &payload[..10], &params).unwrap_err(),
        Error::PayloadLength {
            expected: 64,
            got: 10
        }
    );
    assert_eq!(
        embed(&spot, b"", &payload, &params).unwrap_err(),
        Error::EmptyKey
    );
    assert_eq!(detect(&spot, b"", &params).unwrap_err(), Error::EmptyKey);
    // More bits than usable patches: N = 70 patches leave at most 70 - κ usable.
    let greedy = Params { bits: 69, ..params };
    match embed(&spot, b"k", &vec![false; 69], &greedy) {
        Err(Error::Capacity {
            requested: 69,
            available,
        }) => assert!(available < 69),
        other => panic!("expected a capacity error, got {other:?}"),
    }
    assert!(matches!(
        detect(&spot, b"k", &greedy),
        Err(Error::Capacity { requested: 69, .. })
    ));
    let spectral = |change: fn(&mut SpectralParams)| {
        let mut p = params;
        change(p.as_spectral_mut().unwrap());
        p
    };
    for bad in [
        spectral(|s| s.strength = 1.0),
        spectral(|s| s.threshold = 20.0),
        spectral(|s| s.high_band = 1.0),
        spectral(|s| s.alpha = Some(0.5)),
        spectral(|s| s.layers = 0),
        Params { bits: 0, ..params },
    ] {
        assert!(
            matches!(detect(&spot, b"k", &bad), Err(Error::InvalidParameter(_))),
            "{bad:?}"
        );
    }
    // Every error carries a readable message.
    assert!(
        Error::Capacity {
            requested: 69,
            available: 60
        }
        .to_string()
        .contains("60")
    );
}
