//! The surface-sync method (issue 23) end to end: a whole copy and copies cropped by 10 and
//! 30 % read back blindly with every payload bit, the distortion within the budget,
//! wrong keys and an unmarked mesh not found on a crop (the search's negative answer),
//! thread-count determinism of the search, key-only detection of a whole copy and of a crop,
//! and bad
//! parameters refused.
mod common;
use common::{Rng, load, similarity_and_shuffle};
use spectralmark::eval::attacks::Attack;
use spectralmark::eval::metrics;
use spectralmark::{
    Error, Mesh, Method, Params, SurfaceSyncParams, SyncSearch, Verdict, detect, detect_any,
    detect_many, embed, key_only_plan,
};

fn errors(a: &[bool], b: &[bool]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}

/// The method's defaults for a 64-bit payload: 96 carriers, 32 of them check bits.
fn sync() -> Params {
    Params::for_payload(Method::SurfaceSync, 64)
}

fn sync_with(change: fn(&mut SurfaceSyncParams)) -> Params {
    let mut p = sync();
    match &mut p.method {
        spectralmark::MethodParams::SurfaceSync(s) => change(s),
        _ => unreachable!(),
    }
    p
}

/// The bunny marked with `key` and a payload of `seed`.
fn marked_bunny(key: &[u8], seed: u64) -> (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<[u32; 3]>, Vec<bool>) {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload = Rng(seed).bits(64);
    let out = embed(&mesh, key, &payload, &sync()).unwrap();
    (p, out.positions, t, payload)
}

#[test]
fn whole_and_cropped_copies_read_back_every_bit() {
    let (p, marked, t, payload) = marked_bunny(b"sync owner", 1);
    assert_eq!(sync().bits, 96);
    // The distortion budget: MRMS <= 1.0e-4 of the bounding-box diagonal.
    let mrms = metrics::mrms(&p, &t, &marked, &t);
    assert!(mrms > 1e-6 && mrms <= 1.0e-4, "MRMS {mrms:.3e}");
    // A whole copy, rotated, scaled, moved and re-ordered: read in its own frame.
    let (q, u) = similarity_and_shuffle(&mut Rng(3), &marked, &t);
    let d = detect(&Mesh::new(&q, &u).unwrap(), b"sync owner", &sync()).unwrap();
    assert_eq!(d.verdict, Verdict::Found);
    assert_eq!(errors(d.payload(), &payload), 0);
    // Crops, whose own frame reads at chance: the search finds the original's.
    for (f, seed) in [(0.1, 11), (0.3, 12)] {
        let (q, u) = Attack::Crop(f).apply(&marked, &t, seed);
        let removed = 1.0
            - spectralmark::eval::attacks::surface_area(&q, &u)
                / spectralmark::eval::attacks::surface_area(&marked, &t);
        assert!((removed - f).abs() < 0.05, "crop {f}: removed {removed:.3}");
        let d = detect(&Mesh::new(&q, &u).unwrap(), b"sync owner", &sync()).unwrap();
        assert_eq!(d.verdict, Verdict::Found, "crop {f}");
        assert_eq!(errors(d.payload(), &payload), 0, "crop {f}");
        // Every reading the search may make is counted: more than one reading's 2^-31.
        assert!(
            d.p_false > 4.0 * 0.5f64.powi(31) && d.p_false < 1e-5,
            "{}",
            d.p_false
        );
        // The surface method's own-frame reading of the same copy does not find it.
        let own = detect(
            &Mesh::new(&q, &u).unwrap(),
            b"sync owner",
            &sync_with(|s| s.search = SyncSearch::Never),
        )
        .unwrap();
        assert_eq!(
            own.verdict,
            Verdict::NotFound,
            "crop {f} without the search"
        );
    }
}

#[test]
fn wrong_keys_and_an_unmarked_mesh_are_not_found_on_a_crop() {
    let (p, marked, t, _) = marked_bunny(b"sync owner", 2);
    let (q, u) = Attack::Crop(0.3).apply(&marked, &t, 21);
    let crop = Mesh::new(&q, &u).unwrap();
    let keys: Vec<Vec<u8>> = (0..3)
        .map(|i| format!("not the owner {i}").into_bytes())
        .collect();
    let refs: Vec<&[u8]> = keys.iter().map(|k| k.as_slice()).collect();
    for d in detect_many(&crop, &refs, &sync()).unwrap() {
        assert_eq!(d.verdict, Verdict::NotFound);
        assert_eq!(d.p_false, 1.0);
    }
    // The original, never marked, cropped alike: the owner's key finds nothing.
    let (q, u) = Attack::Crop(0.3).apply(&p, &t, 21);
    let d = detect(&Mesh::new(&q, &u).unwrap(), b"sync owner", &sync()).unwrap();
    assert_eq!(d.verdict, Verdict::NotFound);
}

#[test]
fn the_search_is_bit_identical_with_one_thread_and_with_all() {
    let (_, marked, t, payload) = marked_bunny(b"determinism", 3);
    let (q, u) = Attack::Crop(0.3).apply(&marked, &t, 31);
    let crop = Mesh::new(&q, &u).unwrap();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let a = one.install(|| detect(&crop, b"determinism", &sync()).unwrap());
    let b = detect(&crop, b"determinism", &sync()).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.verdict, Verdict::Found);
    assert_eq!(errors(a.payload(), &payload), 0);
    // Embedding too.
    let (p, _) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let e1 = one.install(|| embed(&mesh, b"determinism", &payload, &sync()).unwrap());
    assert_eq!(e1.positions, marked);
}

#[test]
fn key_only_detection_reads_a_whole_copy_and_searches_a_crop() {
    let (_, marked, t, payload) = marked_bunny(b"key only", 4);
    let whole = Mesh::new(&marked, &t).unwrap();
    let k = detect_any(&whole, b"key only", &Default::default()).unwrap();
    assert_eq!(k.detection.verdict, Verdict::Found);
    assert_eq!(k.params.method.method(), Method::SurfaceSync);
    assert_eq!(errors(k.detection.payload(), &payload), 0);
    // The closed bunny is not searched.
    let plan = key_only_plan();
    assert!(matches!(
        plan.last().unwrap().method,
        spectralmark::MethodParams::SurfaceSync(s) if s.search == SyncSearch::WhenOpen
    ));
    assert!(!SyncSearch::WhenOpen.runs_on(&whole));
    // A crop is open: the plan's last reading searches it, and counts the search.
    let (q, u) = Attack::Crop(0.3).apply(&marked, &t, 41);
    let crop = Mesh::new(&q, &u).unwrap();
    assert!(SyncSearch::WhenOpen.runs_on(&crop));
    let c = detect_any(&crop, b"key only", &Default::default()).unwrap();
    assert_eq!(c.detection.verdict, Verdict::Found);
    // The plan's search, reported at the count it found.
    let mut searched = *plan.last().unwrap();
    if let spectralmark::MethodParams::SurfaceSync(s) = &mut searched.method {
        s.search_from = 0;
        s.search = SyncSearch::Always;
    }
    assert_eq!(c.params, searched);
    assert_eq!(errors(c.detection.payload(), &payload), 0);
    // Every reading of the plan (each with at least its 1,024 error patterns at 2^-32), the
    // search's four hypotheses among them, and its 686 cloud readings.
    let readings = (plan.len() + 4) as f64 * 1024.0 * 0.5f64.powi(32);
    let cloud = 686.0 * 0.5f64.powi(32);
    assert_eq!(c.readings, plan.len());
    assert!(
        c.detection.p_false > readings + cloud && c.detection.p_false < 1e-4,
        "{}",
        c.detection.p_false
    );
}

#[test]
fn bad_parameters_are_refused() {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let bad = |params: Params| {
        let payload = vec![true; params.payload_bits()];
        matches!(
            embed(&mesh, b"k", &payload, &params),
            Err(Error::InvalidParameter(_))
        )
    };
    assert!(bad(Params {
        bits: 300,
        ..sync()
    }));
    assert!(bad(sync_with(|s| s.margin = 0.0)));
    assert!(bad(sync_with(|s| s.margin = f64::NAN)));
    assert!(bad(sync_with(|s| s.filter = 1e3)));
    assert!(bad(sync_with(|s| s.wavelength = 0.0)));
    assert!(bad(sync_with(|s| s.max_iterations = 0)));
    // Raw mode embeds, but nothing tells this key's bits from another's: never found.
    let raw = Params {
        check_bits: 0,
        bits: 64,
        ..sync()
    };
    let payload = Rng(5).bits(64);
    let out = embed(&mesh, b"raw", &payload, &raw).unwrap();
    let d = detect(&Mesh::new(&out.positions, &t).unwrap(), b"raw", &raw).unwrap();
    assert_eq!(d.verdict, Verdict::NotFound);
    assert_eq!(errors(&d.bits, &payload), 0);
}

#[test]
fn key_only_detection_searches_every_payload_length_the_defaults_write_at_once() {
    // One search of a crop covers the 64, 80 and 96 carriers of 32-, 48- and 64-bit payloads
    // (every layout begins with the shorter ones' waves): each length found with the key
    // alone, and p_false counts the search's readings at all three counts.
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let plan = key_only_plan();
    let searched = *plan.last().unwrap();
    let counts = match searched.method {
        spectralmark::MethodParams::SurfaceSync(s) => s.search_counts(searched.bits),
        _ => unreachable!(),
    };
    assert_eq!(counts, spectralmark::CARRIER_COUNTS.to_vec());
    let mut rng = Rng(7);
    for (len, attack) in [(32, Attack::Crop(0.3)), (48, Attack::KeepPart)] {
        let payload = rng.bits(len);
        let params = Params::for_payload(Method::SurfaceSync, len);
        let marked = embed(&mesh, b"any length", &payload, &params).unwrap();
        let (q, u) = attack.apply(&marked.positions, &t, 51);
        let cut = Mesh::new(&q, &u).unwrap();
        let k = detect_any(&cut, b"any length", &Default::default()).unwrap();
        assert_eq!(k.detection.verdict, Verdict::Found, "{len} bits, {attack}");
        assert_eq!(k.detection.payload(), &payload[..], "{len} bits, {attack}");
        // Found by the search, which reports the count it read.
        assert_eq!(k.params.method.method(), Method::SurfaceSync);
        assert_eq!(k.params.bits, spectralmark::carriers_for(len, 32));
        // At least the search's 4 hypotheses and 686 cloud readings at each of the 3 counts.
        let least = 3.0 * (4.0 * 1024.0 + 686.0) * 0.5f64.powi(32);
        assert!(
            k.detection.p_false > least && k.detection.p_false < 1e-3,
            "{}",
            k.detection.p_false
        );
        // Told the length, key-only detection searches that count only, and finds it too.
        if len == 32 {
            let told = spectralmark::key_only_plan_of(Some(len));
            assert!(told.iter().all(|p| p.bits == 64));
            let d =
                spectralmark::detect_plan(&cut, b"any length", &told, &Default::default()).unwrap();
            assert_eq!(d.detection.payload(), &payload[..], "{len} bits told");
        }
    }
}
