//! Issue 21, part 3: the surface method's decoy-normalised score. Each region's correlation
//! with the key's pattern over its correlations with 16 public decoy patterns; S = Σ z_j² is
//! a sum of M F(1, 16) without this key's mark (`verdict::decoy_tail`), many times that with
//! it. The check value still decides (raw mode is never found, but reports p_score), and
//! `detect_many` shares the key-independent work.
mod common;
use common::{ellipsoid, roughen};
use spectralmark::{Mesh, Method, Params, Verdict, detect, detect_many, embed};

/// A generated solid the default wavelength suits (20k vertices; mean edge 0.05 against a
/// wavelength of 0.08), roughened so that its heights over the filtered copy are not only
/// the discretisation's.
fn solid() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let (mut p, t) = ellipsoid(2.0, 1.3, 1.0, 100, 200);
    roughen(&mut p, 0.002, 5);
    (p, t)
}

fn surface(check_bits: usize) -> Params {
    Params {
        bits: 64,
        check_bits,
        ..Params::for_method(Method::Surface)
    }
}

fn payload() -> Vec<bool> {
    (0..48).map(|i| (i * 7 + 3) % 5 < 2).collect()
}

#[test]
fn the_decoy_score_tells_the_owners_key_from_others_and_only_the_check_decides() {
    let (p, t) = solid();
    let mesh = Mesh::new(&p, &t).unwrap();
    let checked = surface(16);
    let marked = embed(&mesh, b"owner", &payload(), &checked).unwrap();
    let marked = Mesh::new(&marked.positions, &t).unwrap();

    let own = detect(&marked, b"owner", &checked).unwrap();
    assert_eq!(own.verdict, Verdict::Found);
    assert_eq!(own.payload(), &payload()[..]);
    // The score is S / M: about 16/14 without the mark.
    assert!(own.score > 4.0, "own key: S/M {}", own.score);
    assert!(own.p_score < 1e-9, "own key: p_score {:e}", own.p_score);
    // Raw mode reads the same regions (the same frame here) and never says found, but the
    // score's probability is there.
    let raw = detect(&marked, b"owner", &surface(0)).unwrap();
    assert_eq!(raw.verdict, Verdict::NotFound);
    assert_eq!(raw.check, None);
    assert_eq!(raw.p_false, 1.0);
    assert!(raw.p_score < 1e-9, "raw: p_score {:e}", raw.p_score);

    // Other keys, on the marked mesh and on the unmarked one: null scores. S/M above 2.5
    // (S = 160) has modelled probability 3.5e-4 per reading (the fitted sum of 64 F(1, 11);
    // 2e-5 for F(1, 16)), so 60 readings all stay below (the highest here: 1.56), and none
    // is significant at 1e-4.
    let keys: Vec<Vec<u8>> = (0..30).map(|i| format!("other {i}").into_bytes()).collect();
    let refs: Vec<&[u8]> = keys.iter().map(|k| k.as_slice()).collect();
    let mut worst: f64 = 0.0;
    for m in [&marked, &mesh] {
        for d in detect_many(m, &refs, &surface(0)).unwrap() {
            assert_eq!(d.verdict, Verdict::NotFound);
            assert!(
                d.p_score > 1e-4,
                "wrong key: S/M {} p {:e}",
                d.score,
                d.p_score
            );
            assert!(d.score < 2.5, "wrong key: S/M {}", d.score);
            worst = worst.max(d.score);
        }
    }
    println!(
        "own key S/M {:.2} (p {:.1e}), other keys' highest {worst:.2}",
        own.score, own.p_score
    );
    assert!(
        own.score > 3.0 * worst,
        "own {} vs others' best {worst}",
        own.score
    );
    // A wrong key with check bits: not found, whatever its score.
    let wrong = detect(&marked, b"other 0", &checked).unwrap();
    assert_eq!(wrong.verdict, Verdict::NotFound);
    assert_eq!(wrong.check, Some(false));
}

#[test]
fn detect_many_is_detect_key_by_key() {
    assert!(Method::Surface.info().shared_detection);
    let (p, t) = solid();
    let mesh = Mesh::new(&p, &t).unwrap();
    let marked = embed(&mesh, b"owner", &payload(), &surface(16)).unwrap();
    let marked = Mesh::new(&marked.positions, &t).unwrap();
    let keys: Vec<Vec<u8>> = std::iter::once(b"owner".to_vec())
        .chain((0..4).map(|i| format!("other {i}").into_bytes()))
        .collect();
    let refs: Vec<&[u8]> = keys.iter().map(|k| k.as_slice()).collect();
    // With check bits the ellipsoid's frame offers several orientations (its third moments
    // vanish but for the roughening): the readings of each are shared across keys.
    let orientations = spectralmark::frame(&marked).unwrap().candidates().len();
    assert!(orientations > 1, "{orientations}");
    for m in [&marked, &mesh] {
        for params in [surface(0), surface(16)] {
            let many = detect_many(m, &refs, &params).unwrap();
            assert_eq!(many.len(), refs.len());
            for (k, d) in refs.iter().zip(&many) {
                assert_eq!(*d, detect(m, k, &params).unwrap());
            }
        }
    }
    // Refusals are the same too: too few vertices for 4096 regions.
    let big = Params {
        bits: 4096,
        check_bits: 0,
        ..Params::for_method(Method::Surface)
    };
    assert_eq!(
        detect_many(&mesh, &refs, &big).unwrap_err(),
        detect(&mesh, refs[0], &big).unwrap_err()
    );
}
