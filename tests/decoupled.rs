//! The boundary-decoupled method (issue 6) end to end: blind round trips with similarity
//! transforms and re-ordering, boundary rings left in place, thread-count determinism, and the
//! paper preset untouched beside it.
mod common;
use common::{Rng, load, similarity_and_shuffle};
use spectralmark::{Mesh, Method, Params, detect, embed};

fn errors(a: &[bool], b: &[bool]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}

fn decoupled() -> Params {
    Params {
        method: Method::Decoupled,
        ..Params::default()
    }
}

fn round_trips(name: &str, seed: u64) {
    let (p, t) = load(name);
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = decoupled();
    let (_, threshold, _) = params.bit_rule();
    let mut rng = Rng(seed);
    for trial in 0..3 {
        let key = format!("{name} key {}", rng.next_u64());
        let payload = rng.bits(params.bits);
        let out = embed(&mesh, key.as_bytes(), &payload, &params).unwrap();
        let r = &out.report;
        let marked = Mesh::new(&out.positions, &t).unwrap();
        let d = detect(&marked, key.as_bytes(), &params).unwrap();
        println!(
            "{name} #{trial}: rounds {} converged {} margin {:.3}; detect margin {:.3}",
            r.iterations, r.converged, r.min_margin, d.min_margin
        );
        assert_eq!(errors(&d.bits, &payload), 0, "{name} #{trial}: no attack");
        // The report is the detector's view (to the rounding of the loop's incremental P_h V).
        assert_eq!(r.ratios.len(), d.ratios.len());
        for (a, b) in r.ratios.iter().zip(&d.ratios) {
            assert!((a - b).abs() <= 1e-9 * b, "report {a} vs detector {b}");
        }
        assert!(r.min_margin > 1.0);
        // At a fixed point of the loop the constraint is exact on the patches detection
        // finds: ρ = K or 1. (Elsewhere the best round is kept, with patches that moved.)
        let k = params.decoupled_strength;
        for &ratio in d.ratios.iter().filter(|_| r.converged) {
            let want = if ratio > threshold { k } else { 1.0 };
            assert!(
                (ratio - want).abs() < 1e-6 * want,
                "{name} #{trial}: ratio {ratio}, enforced {want}"
            );
        }
        let (q, u) = similarity_and_shuffle(&mut rng, &out.positions, &t);
        let moved = Mesh::new(&q, &u).unwrap();
        let d2 = detect(&moved, key.as_bytes(), &params).unwrap();
        assert_eq!(
            errors(&d2.bits, &payload),
            0,
            "{name} #{trial}: after similarity + re-ordering"
        );
        // The paper's detector does not read this method's watermark as its own constraint.
        assert_ne!(
            d2.ratios,
            detect(&moved, key.as_bytes(), &Params::default())
                .unwrap()
                .ratios
        );
    }
}

#[test]
fn bunny_round_trips_blindly() {
    round_trips("bunny.obj", 11);
}

#[test]
fn horse_round_trips_blindly() {
    round_trips("horse.obj", 12);
}

#[test]
fn rocker_arm_round_trips_blindly() {
    round_trips("rocker-arm.obj", 13);
}

#[test]
fn output_is_bit_identical_with_one_thread_and_with_all() {
    let (p, t) = load("rocker-arm.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = decoupled();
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
fn bad_decoupled_parameters_are_refused() {
    let (p, t) = load("rocker-arm.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload = vec![true; 64];
    for bad in [
        Params {
            decoupled_strength: 1.0,
            ..decoupled()
        },
        Params {
            decoupled_strength: f64::INFINITY,
            ..decoupled()
        },
        Params {
            decoupled_threshold: 20.0,
            ..decoupled()
        },
        Params {
            decoupled_high_band: 1.0,
            ..decoupled()
        },
        Params {
            decoupled_high_band: f64::NAN,
            ..decoupled()
        },
        Params {
            decoupled_gain: 0.0,
            ..decoupled()
        },
    ] {
        assert!(matches!(
            embed(&mesh, b"k", &payload, &bad),
            Err(spectralmark::Error::InvalidParameter(_))
        ));
        assert!(matches!(
            detect(&mesh, b"k", &bad),
            Err(spectralmark::Error::InvalidParameter(_))
        ));
    }
}
