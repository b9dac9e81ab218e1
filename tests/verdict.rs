//! "Is this my watermark?": the check value, the verdict, `detect_many`, and their errors.
mod common;
use common::{Rng, load};
use spectralmark::{Error, Mesh, Params, Verdict, detect, detect_many, embed};

fn keys(n: usize, label: &str) -> Vec<Vec<u8>> {
    (0..n)
        .map(|i| format!("{label} {i}").into_bytes())
        .collect()
}

#[test]
fn detect_many_is_detect_for_every_key() {
    let (p, t) = load("spot.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    // Spot carries 40 bits at every α level (bench/calibration).
    let params = Params {
        bits: 40,
        ..Params::default()
    };
    let ks = keys(12, "many");
    let refs: Vec<&[u8]> = ks.iter().map(Vec::as_slice).collect();
    let many = detect_many(&mesh, &refs, &params).unwrap();
    assert_eq!(many.len(), ks.len());
    for (k, d) in ks.iter().zip(&many) {
        // Bit-identical: same ratios, bits, margin and verdict as one detection.
        assert_eq!(*d, detect(&mesh, k, &params).unwrap());
    }
    assert!(detect_many(&mesh, &[], &params).unwrap().is_empty());
    assert_eq!(
        detect_many(&mesh, &[b"a".as_slice(), b"".as_slice()], &params),
        Err(Error::EmptyKey)
    );
}

#[test]
fn check_bits_tell_the_owner_from_every_other_key() {
    let (p, t) = load("spot.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params {
        bits: 40,
        check_bits: 16,
        ..Params::default()
    };
    let mut rng = Rng(9);
    let payload = rng.bits(params.payload_bits());
    assert_eq!(payload.len(), 24);
    // The calibration's owner key: it embeds stably on spot at M = 40 (some keys get
    // Error::Unstable there, a refusal, not a wrong mark).
    let out = embed(&mesh, b"the owner's key", &payload, &params).unwrap();
    let marked = Mesh::new(&out.positions, &t).unwrap();
    let own = detect(&marked, b"the owner's key", &params).unwrap();
    println!(
        "own key: score {:.3} p_score {:.3e} p_false {:.3e}",
        own.score, own.p_score, own.p_false
    );
    assert_eq!(own.verdict, Verdict::Found);
    assert_eq!(own.check, Some(true));
    assert_eq!(own.payload(), &payload[..]);
    assert_eq!(own.bits.len(), 40);
    assert_eq!(own.p_false, spectralmark::verdict::p_unseal(40, 16));
    assert!(own.p_score <= spectralmark::verdict::SCORE_GATE);
    // Other keys: none found, whether their α matches the owner's (the same marked patches)
    // or not. 200 keys cover all 8 α levels; a false alarm has chance 200 / 2^16.
    let others = keys(200, "other");
    let refs: Vec<&[u8]> = others.iter().map(Vec::as_slice).collect();
    let wrong = detect_many(&marked, &refs, &params).unwrap();
    assert!(wrong.iter().all(|d| d.verdict == Verdict::NotFound));
    assert!(
        wrong
            .iter()
            .all(|d| d.check == Some(false) && d.p_false == 1.0)
    );
    // Raw mode cannot tell keys apart: some of the same keys (those sharing the owner's α)
    // score like the owner. That is what the check value is for.
    let raw_score = wrong.iter().map(|d| d.score).fold(0.0f64, f64::max);
    println!("highest wrong-key score {raw_score:.3}");
    assert!(
        raw_score >= 0.75 * own.score,
        "{raw_score} vs {}",
        own.score
    );
    // The unmarked original: not found with any key.
    let unmarked = detect_many(&mesh, &refs, &params).unwrap();
    assert!(unmarked.iter().all(|d| d.verdict == Verdict::NotFound));
}

#[test]
fn raw_mode_sees_the_mark_by_its_score_but_never_says_found() {
    let (p, t) = load("cow.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    // Cow carries 24 bits at every α level (bench/calibration).
    let params = Params {
        bits: 24,
        ..Params::default()
    };
    let mut rng = Rng(10);
    let payload = rng.bits(24);
    let out = embed(&mesh, b"raw owner", &payload, &params).unwrap();
    let marked = Mesh::new(&out.positions, &t).unwrap();
    let own = detect(&marked, b"raw owner", &params).unwrap();
    // Issue 21: raw mode reports the bits unverified; the score still says a mark is there.
    assert_eq!(own.verdict, Verdict::NotFound);
    assert_eq!(own.check, None);
    assert_eq!(own.payload(), &payload[..]);
    assert_eq!(own.p_false, 1.0);
    assert!(
        own.p_score <= spectralmark::verdict::SCORE_GATE,
        "{}",
        own.p_score
    );
    let ks = keys(100, "raw");
    let refs: Vec<&[u8]> = ks.iter().map(Vec::as_slice).collect();
    let unmarked = detect_many(&mesh, &refs, &params).unwrap();
    // The unmarked mesh: no key's score claims a mark.
    let claims = unmarked
        .iter()
        .filter(|d| d.p_score <= spectralmark::verdict::SCORE_GATE)
        .count();
    assert_eq!(claims, 0);
    assert!(unmarked.iter().all(|d| d.verdict == Verdict::NotFound));
}

#[test]
fn cho_needs_the_check_value_for_a_verdict() {
    let (p, t) = load("spot.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let raw = Params::cho_mean();
    let checked = Params {
        check_bits: 16,
        ..raw
    };
    let mut rng = Rng(11);
    let payload = rng.bits(48);
    let out = embed(&mesh, b"cho owner", &payload, &checked).unwrap();
    let marked = Mesh::new(&out.positions, &t).unwrap();
    let own = detect(&marked, b"cho owner", &checked).unwrap();
    assert_eq!(own.verdict, Verdict::Found);
    assert_eq!(own.payload(), &payload[..]);
    // Cho's bins ignore the key: a wrong key reads the marked bins but fails the check.
    for k in keys(20, "cho other") {
        let d = detect(&marked, &k, &checked).unwrap();
        assert_eq!(d.verdict, Verdict::NotFound);
        assert_eq!(d.check, Some(false));
    }
    // Raw Cho has no calibrated test: never found, even with the right key.
    let d = detect(&marked, b"cho owner", &raw).unwrap();
    assert_eq!(d.verdict, Verdict::NotFound);
}

#[test]
fn bad_check_parameters_get_their_own_error() {
    let (p, t) = load("spot.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params {
        check_bits: 16,
        ..Params::default()
    };
    // The payload is M - c bits.
    assert_eq!(
        embed(&mesh, b"k", &[true; 64], &params),
        Err(Error::PayloadLength {
            expected: 48,
            got: 64
        })
    );
    for bad in [
        Params {
            check_bits: 33,
            bits: 64,
            ..params
        },
        Params {
            check_bits: 8,
            bits: 8,
            ..params
        },
    ] {
        assert!(matches!(
            detect(&mesh, b"k", &bad),
            Err(Error::InvalidParameter(_))
        ));
        assert!(matches!(
            embed(&mesh, b"k", &[false; 1], &bad),
            Err(Error::InvalidParameter(_))
        ));
    }
}
