//! The Cho et al. (2007) baselines: blind round trips, invariance, wrong keys, bad input.
mod common;
use common::{Rng, load, similarity_and_shuffle};
use spectralmark::{ChoParams, ChoVariant, Error, Mesh, Params, detect, embed};

fn errors(a: &[bool], b: &[bool]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}

fn round_trips(name: &str, variant: ChoVariant, seed: u64) {
    let (p, t) = load(name);
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params {
        method: ChoParams {
            variant,
            ..ChoParams::default()
        }
        .into(),
        ..Params::default()
    };
    let mut rng = Rng(seed);
    for trial in 0..3 {
        let key = format!("{name} cho key {}", rng.next_u64());
        let payload = rng.bits(params.bits);
        let out = embed(&mesh, key.as_bytes(), &payload, &params).unwrap();
        let r = &out.report;
        let marked = Mesh::new(&out.positions, &t).unwrap();
        let d = detect(&marked, key.as_bytes(), &params).unwrap();
        println!(
            "{name} {variant:?} #{trial}: rounds {} converged {} margin {:.4}; detect margin {:.4}",
            r.iterations, r.converged, r.min_margin, d.min_margin
        );
        assert_eq!(errors(&d.bits, &payload), 0, "{name} {variant:?} #{trial}");
        assert!(r.min_margin > 1.0);
        assert!(r.converged);
        assert_eq!(r.ratios, d.ratios);
        assert_eq!(r.capacity, params.as_cho().unwrap().bins);
        // Vertices move along rays from the centre only: connectivity untouched, same count.
        assert_eq!(out.positions.len(), p.len());
        let (q, u) = similarity_and_shuffle(&mut rng, &out.positions, &t);
        let moved = Mesh::new(&q, &u).unwrap();
        let d2 = detect(&moved, key.as_bytes(), &params).unwrap();
        assert_eq!(
            errors(&d2.bits, &payload),
            0,
            "{name} {variant:?} #{trial}: after similarity + re-ordering"
        );
    }
}

#[test]
fn cho_mean_bunny() {
    round_trips("bunny.obj", ChoVariant::Mean, 11);
}

#[test]
fn cho_var_bunny() {
    round_trips("bunny.obj", ChoVariant::Var, 12);
}

#[test]
fn cho_mean_horse() {
    round_trips("horse.obj", ChoVariant::Mean, 13);
}

#[test]
fn cho_var_horse() {
    round_trips("horse.obj", ChoVariant::Var, 14);
}

#[test]
fn wrong_keys_read_noise() {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    for params in [Params::cho_mean(), Params::cho_var()] {
        let mut rng = Rng(77);
        let payload = rng.bits(params.bits);
        let out = embed(&mesh, b"the right key", &payload, &params).unwrap();
        let marked = Mesh::new(&out.positions, &t).unwrap();
        let mut total = 0;
        for k in 0..10 {
            let d = detect(&marked, format!("wrong key {k}").as_bytes(), &params).unwrap();
            total += errors(&d.bits, &payload);
        }
        let ber = total as f64 / (10 * params.bits) as f64;
        println!(
            "{:?} wrong-key bit error rate {ber:.3}",
            params.as_cho().unwrap().variant
        );
        assert!((0.3..=0.7).contains(&ber), "wrong-key BER {ber}");
    }
}

#[test]
fn unmarked_mesh_reads_near_neutral() {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let d = detect(&mesh, b"k", &Params::cho_mean()).unwrap();
    let mean = d.ratios.iter().sum::<f64>() / d.ratios.len() as f64;
    assert!((mean - 1.0).abs() < 0.05, "mean soft value {mean}");
}

#[test]
fn bad_input() {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params::cho_mean();
    let payload = vec![true; params.bits];
    assert_eq!(
        embed(&mesh, b"", &payload, &params).unwrap_err(),
        Error::EmptyKey
    );
    assert_eq!(
        embed(&mesh, b"k", &payload[..10], &params).unwrap_err(),
        Error::PayloadLength {
            expected: 64,
            got: 10
        }
    );
    let too_many = Params { bits: 65, ..params };
    assert!(matches!(
        embed(&mesh, b"k", &vec![true; 65], &too_many).unwrap_err(),
        Error::Capacity { .. }
    ));
    for strength in [0.0, -0.1, 0.5, f64::NAN] {
        let bad = Params {
            method: ChoParams {
                strength,
                ..ChoParams::mean()
            }
            .into(),
            ..params
        };
        assert!(matches!(
            detect(&mesh, b"k", &bad).unwrap_err(),
            Error::InvalidParameter(_)
        ));
    }
}

#[test]
fn fewer_bits_than_bins() {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params {
        bits: 16,
        ..Params::cho_var()
    };
    let payload = Rng(5).bits(16);
    let out = embed(&mesh, b"k16", &payload, &params).unwrap();
    let d = detect(&Mesh::new(&out.positions, &t).unwrap(), b"k16", &params).unwrap();
    assert_eq!(d.bits, payload);
}
