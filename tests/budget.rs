//! The perceptual budget (issue 22): `budget::embed_within_msdm2` keeps the output within the
//! MSDM2 asked for, the payload reads back with no bit wrong, an impossible budget gives the
//! distinct error and no output, and the result is deterministic.
mod common;
use common::load;
use spectralmark::budget::{MIN_STRENGTH, embed_within_msdm2, with_strength};
use spectralmark::eval::msdm2::msdm2;
use spectralmark::{Control, Error, Mesh, MethodParams, Params, detect_any};

#[test]
fn the_budget_is_held_and_the_payload_reads_back() {
    let (p, t) = load("rocker-arm.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload: Vec<bool> = (0..64).map(|i| (i * 5 + 1) % 3 == 0).collect();
    let key = b"budget test";
    let ctl = Control::default();
    // A budget below the default strength's MSDM2, so that the search turns it down.
    let full = spectralmark::embed_recommended(&mesh, key, &payload, &ctl).unwrap();
    let m_full = msdm2(&mesh, &Mesh::new(&full.embedding.positions, &t).unwrap()).value;
    let budget = 0.9 * m_full;
    let r = embed_within_msdm2(&mesh, key, &payload, budget, &ctl).unwrap();
    println!(
        "default MSDM2 {m_full:.4}; budget {budget:.4}: reached {:.4} at strength {:.3}; {:?}",
        r.msdm2, r.strength, r.candidates
    );
    assert!(r.strength < 1.0 && r.strength >= MIN_STRENGTH);
    // The reported value is the output's, measured again here, and within the budget.
    let out = Mesh::new(&r.embedding.positions, &t).unwrap();
    let measured = msdm2(&mesh, &out).value;
    assert_eq!(measured, r.msdm2);
    assert!(measured <= budget, "{measured} > {budget}");
    // Read back blindly with only the key: every payload bit right.
    let found = detect_any(&out, key, &ctl).unwrap();
    assert_eq!(found.detection.payload(), &payload[..]);
    // The parameters reported are the method's with the strength used.
    assert_eq!(r.params, with_strength(&full.params, r.strength));
    // Deterministic: the same call gives the same output.
    let again = embed_within_msdm2(&mesh, key, &payload, budget, &ctl).unwrap();
    assert_eq!(again.embedding.positions, r.embedding.positions);

    // A budget above the default's MSDM2 keeps the default strength and its output.
    let loose = embed_within_msdm2(&mesh, key, &payload, 1.5 * m_full, &ctl).unwrap();
    assert_eq!(loose.strength, 1.0);
    assert_eq!(loose.embedding.positions, full.embedding.positions);
}

#[test]
fn an_impossible_budget_is_a_clear_error() {
    let (p, t) = load("rocker-arm.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload = vec![true, false, true, true];
    let e = embed_within_msdm2(&mesh, b"k", &payload, 1e-6, &Control::default()).unwrap_err();
    println!("{e}");
    match e {
        Error::PerceptualBudget { budget, smallest } => {
            assert_eq!(budget, 1e-6);
            // The weakest mark tried carried the payload, far beyond the budget.
            assert!(smallest.is_some_and(|m| m > 1e-3), "{smallest:?}");
        }
        e => panic!("expected PerceptualBudget, got {e:?}"),
    }
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            embed_within_msdm2(&mesh, b"k", &payload, bad, &Control::default()),
            Err(Error::InvalidParameter(_))
        ));
    }
}

#[test]
fn with_strength_scales_each_method_amplitude() {
    let base = Params::recommended(64);
    let half = with_strength(&base, 0.5);
    match (base.method, half.method) {
        (MethodParams::Surface(a), MethodParams::Surface(b)) => {
            assert_eq!(b.margin, 0.5 * a.margin);
            assert_eq!((b.wavelength, b.filter), (a.wavelength, a.filter));
        }
        m => panic!("{m:?}"),
    }
    let paper = Params::default();
    match with_strength(&paper, 0.25).method {
        MethodParams::Spectral(s) => {
            // K = T + 0.25 (15 - 2.25): stays above the threshold.
            assert!((s.strength - (2.25 + 0.25 * 12.75)).abs() < 1e-12);
        }
        m => panic!("{m:?}"),
    }
    assert_eq!(with_strength(&paper, 1.0), paper);
}
