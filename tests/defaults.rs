//! Issue 21: right answers by default. Embedding without a named method, detection with only
//! the key, and the layout (payload | check | zero padding) that lets it read any length.

mod common;

use spectralmark::verdict::{self, DEFAULT_CHECK_BITS};
use spectralmark::{
    CARRIER_COUNTS, Control, Mesh, Method, Params, Verdict, carriers_for, detect, detect_any,
    detect_any_many, embed, embed_recommended, key_only_plan,
};

fn bits(n: usize, seed: usize) -> Vec<bool> {
    (0..n).map(|i| (i * 13 + seed * 7) % 11 < 5).collect()
}

#[test]
fn the_layout_reads_back_every_payload_length_and_counts_every_hypothesis() {
    for m in CARRIER_COUNTS {
        for l in [1, 7, 16, m - DEFAULT_CHECK_BITS - 1, m - DEFAULT_CHECK_BITS] {
            let payload = bits(l, l);
            let sealed = verdict::seal(&payload, m, DEFAULT_CHECK_BITS);
            assert_eq!(sealed.len(), m);
            assert_eq!(
                verdict::unseal(&sealed, DEFAULT_CHECK_BITS),
                Some(l),
                "M {m} L {l}"
            );
            // One flipped bit anywhere: no length passes (the CRC catches single errors and
            // the padding is checked).
            for i in 0..m {
                let mut b = sealed.clone();
                b[i] = !b[i];
                assert_eq!(
                    verdict::unseal(&b, DEFAULT_CHECK_BITS),
                    None,
                    "M {m} L {l} bit {i}"
                );
            }
        }
    }
    assert_eq!(carriers_for(48, 32), 80);
    assert_eq!(carriers_for(64, 32), 96);
    assert_eq!(carriers_for(32, 32), 64);
    assert_eq!(carriers_for(65, 32), 97);
    assert_eq!(carriers_for(48, 0), 48);
    // The union over L = 1..=M-c of 2^-(M-L): 2^-c (2 - 2^-(M-c-1)).
    let p = verdict::p_unseal(80, 32);
    assert!(
        (p - 0.5f64.powi(32) * (2.0 - 0.5f64.powi(47))).abs() < 1e-24,
        "{p:e}"
    );
}

fn sealed16() -> Vec<bool> {
    verdict::seal(&bits(48, 5), 64, 16)
}

#[test]
fn soft_decoding_corrects_the_most_likely_errors_only() {
    let payload = bits(48, 3);
    let sealed = verdict::seal(&payload, 80, 32);
    let mut reliability: Vec<f64> = (0..80).map(|i| 1.0 + i as f64).collect();
    // Two errors on the two least reliable bits: corrected.
    let mut b = sealed.clone();
    reliability[10] = 0.01;
    reliability[60] = 0.02;
    b[10] = !b[10];
    b[60] = !b[60];
    let (l, fixed) = verdict::unseal_soft(&b, &reliability, 32).expect("corrected");
    assert_eq!((l, fixed), (48, sealed.clone()));
    // An error on a reliable bit: not corrected, and not mistaken for another payload.
    let mut b = sealed.clone();
    b[40] = !b[40];
    assert_eq!(verdict::unseal_soft(&b, &reliability, 32), None);
    // A single error of middling reliability (rank 13 of 80, as smoothing left on mirrored
    // fandisk) is cheaper than most pairs of weak bits: corrected.
    let mut b = sealed.clone();
    b[12] = !b[12];
    assert_eq!(
        verdict::unseal_soft(&b, &reliability, 32),
        Some((48, sealed.clone()))
    );
    // 16 check bits: no soft decoding (a check keeps its 2^-c meaning); 32: 1024 patterns,
    // so that a reading's false alarm stays below 2^-21.
    assert_eq!(verdict::decoding_patterns(16), 1);
    assert_eq!(verdict::decoding_patterns(22), 1);
    assert_eq!(verdict::decoding_patterns(32), 1024);
    assert!(1024.0 * verdict::p_unseal(80, 32) <= 0.5f64.powi(21));
    assert_eq!(verdict::patterns_tried(5, 32), 32);
    // Without reliabilities (16 check bits), the bits as read only.
    let mut b = sealed16();
    b[3] = !b[3];
    assert_eq!(verdict::unseal_soft(&b, &[0.0; 64], 16), None);
}

#[test]
fn the_defaults_embed_with_the_surface_method_and_detection_needs_only_the_key() {
    let (p, t) = common::load("rocker-arm.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let ctl = Control::default();
    let payload = bits(48, 1);
    let r = embed_recommended(&mesh, b"owner", &payload, &ctl).unwrap();
    assert_eq!(r.params.method.method(), Method::RECOMMENDED);
    assert_eq!((r.params.bits, r.params.check_bits), (80, 32));
    assert!(r.passed_over.is_empty());
    // The same as embedding with the recommended parameters.
    let same = embed(&mesh, b"owner", &payload, &Params::recommended(48)).unwrap();
    assert_eq!(same.positions, r.embedding.positions);
    let marked = Mesh::new(&r.embedding.positions, &t).unwrap();
    let k = detect_any(&marked, b"owner", &ctl).unwrap();
    assert_eq!(k.detection.verdict, Verdict::Found);
    assert_eq!(k.detection.payload(), &payload[..]);
    assert_eq!(k.params, r.params);
    // Every reading of the plan but surface-sync's search of open meshes (the bunny is closed).
    assert_eq!(k.readings, key_only_plan().len() - 1);
    // p_false counts every reading of the plan, each with its orientations, lengths and the
    // 1024 error patterns of soft decoding: between n × 1024 × 2^-32 and 4 × n × 1024 × 2^-31.
    let n = k.readings as f64;
    assert!(
        k.detection.p_false >= n * 1024.0 * 0.5f64.powi(32),
        "{:e}",
        k.detection.p_false
    );
    assert!(
        k.detection.p_false <= 4.0 * 1024.0 * n * 0.5f64.powi(31),
        "{:e}",
        k.detection.p_false
    );
    // Named detection with the embedding's parameters reads the same payload.
    let d = detect(&marked, b"owner", &r.params).unwrap();
    assert_eq!(d.payload(), &payload[..]);
    // Other keys: none found, key-only or named; many keys at once equal one at a time.
    let keys: Vec<Vec<u8>> = (0..60).map(|i| format!("other {i}").into_bytes()).collect();
    let refs: Vec<&[u8]> = keys.iter().map(Vec::as_slice).collect();
    let many = detect_any_many(&marked, &refs).unwrap();
    assert!(
        many.iter()
            .all(|k| k.detection.verdict == Verdict::NotFound)
    );
    for i in [0, 17, 59] {
        assert_eq!(
            many[i],
            detect_any(&marked, refs[i], &ctl).unwrap(),
            "key {i}"
        );
    }
    // The unmarked original: nothing with the owner's key either.
    let k = detect_any(&mesh, b"owner", &ctl).unwrap();
    assert_eq!(k.detection.verdict, Verdict::NotFound);
    assert_eq!(k.detection.p_false, 1.0);
}

#[test]
fn a_method_that_cannot_carry_the_payload_is_passed_over_and_said_so() {
    // Spot is too coarse for the default method's wavelength and the surface method's
    // default one: the surface method's next level carries it, and the choices passed over
    // are reported with their reasons.
    let (p, t) = common::load("spot.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let ctl = Control::default();
    let payload = bits(48, 2);
    let r = embed_recommended(&mesh, b"spot owner", &payload, &ctl).unwrap();
    assert_eq!(r.passed_over.len(), 2);
    assert_eq!(r.passed_over[0].0.method.method(), Method::SurfaceSync);
    assert_eq!(r.passed_over[1].0.method.method(), Method::Surface);
    assert!(
        r.passed_over
            .iter()
            .all(|(_, e)| e.to_string().contains("too coarse"))
    );
    let sp = r.params.as_surface().unwrap();
    assert_eq!(
        sp.wavelength,
        spectralmark::methods::surface::WAVELENGTH_LADDER[1]
    );
    let marked = Mesh::new(&r.embedding.positions, &t).unwrap();
    let k = detect_any(&marked, b"spot owner", &ctl).unwrap();
    assert_eq!(k.detection.verdict, Verdict::Found);
    assert_eq!(k.detection.payload(), &payload[..]);
    // A payload no method can carry: the error says what the mesh can carry.
    let e = embed_recommended(&mesh, b"spot owner", &bits(600, 0), &ctl).unwrap_err();
    assert!(
        matches!(
            e,
            spectralmark::Error::Capacity { .. } | spectralmark::Error::TooFewVertices { .. }
        ),
        "{e}"
    );
}

#[test]
fn raw_mode_is_never_found_but_the_paper_preset_reads_its_bits() {
    let (p, t) = common::load("rocker-arm.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload = bits(64, 4);
    let out = embed(&mesh, b"paper", &payload, &Params::paper()).unwrap();
    let marked = Mesh::new(&out.positions, &t).unwrap();
    let d = detect(&marked, b"paper", &Params::paper()).unwrap();
    assert_eq!(d.bits, payload);
    assert_eq!(d.verdict, Verdict::NotFound);
    assert_eq!(d.check, None);
    assert_eq!(d.p_false, 1.0);
}

/// Issue 24: the readings of the key-only plan share the surface method's filtered surface
/// between carrier counts (each level's counts in turn), and give exactly what each reading
/// gives alone: the found reading, and every reading of a wrong key (the best guess among
/// them), equal to `detect` with the same parameters but for the plan's p_false.
#[test]
fn the_plan_shares_the_filtered_surface_and_reads_as_each_reading_alone() {
    let (p, t) = common::load("rocker-arm.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let ctl = Control::default();
    // A 64-bit payload: 96 carriers, read after the plan's 64 and 80 at the same level.
    let payload = bits(64, 3);
    let r = embed_recommended(&mesh, b"shared", &payload, &ctl).unwrap();
    assert_eq!(r.params.bits, 96);
    let plan = key_only_plan();
    // The plan's own-frame reading of the mark: the parameters reported but for the search,
    // which the plan makes once at its end.
    let own_frame = |q: &Params| match (q.method, r.params.method) {
        (
            spectralmark::MethodParams::SurfaceSync(a),
            spectralmark::MethodParams::SurfaceSync(b),
        ) => {
            q.bits == r.params.bits
                && a.search == spectralmark::SyncSearch::Never
                && spectralmark::SurfaceSyncParams {
                    search: b.search,
                    ..a
                } == b
        }
        _ => *q == r.params,
    };
    let at = plan.iter().position(own_frame).unwrap();
    assert!(
        plan[..at]
            .iter()
            .filter(|q| q.method == plan[at].method)
            .count()
            >= 2,
        "the counts of the mark's level come one after another"
    );
    let marked = Mesh::new(&r.embedding.positions, &t).unwrap();
    for key in [&b"shared"[..], b"someone else"] {
        let k = detect_any(&marked, key, &ctl).unwrap();
        let mut alone = detect(&marked, key, &k.params).unwrap();
        if alone.verdict == Verdict::Found {
            alone.p_false = k.detection.p_false;
        }
        assert_eq!(k.detection, alone, "{}", String::from_utf8_lossy(key));
    }
}
