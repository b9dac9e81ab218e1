//! The surface method (issue 6) end to end: blind round trips under similarity transforms
//! and re-ordering, distortion under half the paper method's, moves along the normals,
//! simplification and subdivision survived, thread-count determinism, the check-bit verdict,
//! the C ABI, and bad parameters refused.
mod common;
use common::{Rng, load, similarity_and_shuffle};
use spectralmark::eval::attacks::{Attack, simplify, subdivide};
use spectralmark::eval::metrics;
use spectralmark::ffi::{SmMethod, SmParams, SmStatus, sm_detect, sm_embed, sm_params_default};
use spectralmark::{Error, Mesh, Params, SurfaceParams, Verdict, detect, embed};

fn errors(a: &[bool], b: &[bool]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}

fn surface() -> Params {
    Params::surface()
}

/// The surface method with its own parameters changed by `change`.
fn surface_with(change: fn(&mut SurfaceParams)) -> Params {
    let mut p = surface();
    change(p.as_surface_mut().unwrap());
    p
}

/// Area-weighted vertex normals of the original.
fn normals(p: &[[f64; 3]], t: &[[u32; 3]]) -> Vec<[f64; 3]> {
    let mut n = vec![[0.0; 3]; p.len()];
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
        for &i in f {
            for k in 0..3 {
                n[i as usize][k] += x[k];
            }
        }
    }
    n
}

fn round_trips(name: &str, seed: u64) {
    let (p, t) = load(name);
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = surface();
    let n = normals(&p, &t);
    let mut rng = Rng(seed);
    for trial in 0..2 {
        let key = format!("{name} key {}", rng.next_u64());
        let payload = rng.bits(params.bits);
        let out = embed(&mesh, key.as_bytes(), &payload, &params).unwrap();
        let r = &out.report;
        let marked = Mesh::new(&out.positions, &t).unwrap();
        let d = detect(&marked, key.as_bytes(), &params).unwrap();
        let mrms = metrics::distortion(&p, &t, &out.positions, &t).mrms;
        // The paper method with the same key and payload.
        let paper = embed(&mesh, key.as_bytes(), &payload, &Params::default()).unwrap();
        let paper_mrms = metrics::distortion(&p, &t, &paper.positions, &t).mrms;
        println!(
            "{name} #{trial}: rounds {} converged {} margin {:.3}; MRMS {:.3e} (paper {:.3e})",
            r.iterations, r.converged, r.min_margin, mrms, paper_mrms
        );
        assert_eq!(errors(&d.bits, &payload), 0, "{name} #{trial}: no attack");
        // The report is the detector's view of the output, and every bit clears 99 % of the
        // margin (ratio e^0.99).
        assert_eq!(r.ratios, d.ratios);
        assert!(r.converged && r.min_margin >= 0.99f64.exp());
        // Issue 6's budget: at most half the paper method's distortion.
        assert!(
            mrms <= 0.5 * paper_mrms,
            "{name}: MRMS {mrms} vs paper {paper_mrms}"
        );
        // The mark is a change of the surface, not of the sampling: nearly all of the
        // displacement is along the normals (measured 0.999; the paper method's is 13-23 %).
        let (mut along, mut total) = (0.0, 0.0);
        for ((a, b), m) in p.iter().zip(&out.positions).zip(&n) {
            let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let l = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt().max(1e-300);
            along += ((d[0] * m[0] + d[1] * m[1] + d[2] * m[2]) / l).powi(2);
            total += d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        }
        println!("{name} #{trial}: normal share {:.3}", along / total);
        assert!(
            along / total > 0.98,
            "{name}: normal share {}",
            along / total
        );
        let (q, u) = similarity_and_shuffle(&mut rng, &out.positions, &t);
        let moved = Mesh::new(&q, &u).unwrap();
        let d2 = detect(&moved, key.as_bytes(), &params).unwrap();
        assert_eq!(
            errors(&d2.bits, &payload),
            0,
            "{name} #{trial}: after similarity + re-ordering"
        );
        // Another key reads noise.
        let other = detect(&marked, b"another key", &params).unwrap();
        assert!(errors(&other.bits, &payload) > 10);
    }
}

#[test]
fn bunny_round_trips_blindly() {
    round_trips("bunny.obj", 21);
}

#[test]
fn horse_round_trips_blindly() {
    round_trips("horse.obj", 22);
}

#[test]
fn rocker_arm_round_trips_blindly() {
    round_trips("rocker-arm.obj", 23);
}

#[test]
fn simplification_and_subdivision_leave_the_bits() {
    // The bench (3 payloads per mesh) measured 0 errors on bunny down to 30 % of the faces
    // and after a midpoint subdivision; one error in 64 is allowed here for this payload.
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = surface();
    let payload = Rng(31).bits(64);
    let out = embed(&mesh, b"resampled", &payload, &params).unwrap();
    for (label, (q, u)) in [
        ("simplified to 50 %", simplify(&out.positions, &t, 0.5)),
        ("simplified to 30 %", simplify(&out.positions, &t, 0.3)),
        ("subdivided", subdivide(&out.positions, &t)),
    ] {
        let d = detect(&Mesh::new(&q, &u).unwrap(), b"resampled", &params).unwrap();
        let e = errors(&d.bits, &payload);
        println!("{label}: {} vertices, {e} errors", q.len());
        assert!(e <= 1, "{label}: {e} errors");
    }
    // Smoothing that the spectral methods lose (bench: paper 0.35, ChoMean 0.17 BER) too.
    let (q, u) = Attack::Smooth {
        lambda: spectralmark::eval::attacks::SMOOTH_LAMBDA,
        iterations: 10,
    }
    .apply(&out.positions, &t, 1);
    let d = detect(&Mesh::new(&q, &u).unwrap(), b"resampled", &params).unwrap();
    assert!(
        errors(&d.bits, &payload) <= 8,
        "smoothing: {}",
        errors(&d.bits, &payload)
    );
}

#[test]
fn output_is_bit_identical_with_one_thread_and_with_all() {
    let (p, t) = load("rocker-arm.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = surface();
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
fn check_bits_tell_the_key() {
    let (p, t) = load("rocker-arm.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params {
        check_bits: 16,
        ..surface()
    };
    let payload = Rng(9).bits(params.payload_bits());
    let out = embed(&mesh, b"owner", &payload, &params).unwrap();
    let marked = Mesh::new(&out.positions, &t).unwrap();
    let d = detect(&marked, b"owner", &params).unwrap();
    assert_eq!(d.verdict, Verdict::Found);
    assert_eq!(&d.bits[..params.payload_bits()], &payload[..]);
    // Any payload length up to M - c is tried: p_false is the union, just under 2^-15.
    assert_eq!(d.p_false, spectralmark::verdict::p_unseal(params.bits, 16));
    assert!(d.p_false > 0.5f64.powi(16) && d.p_false < 0.5f64.powi(15));
    assert_ne!(
        detect(&marked, b"not the owner", &params).unwrap().verdict,
        Verdict::Found
    );
    // Raw mode has no calibrated score for this method: never Found without check bits.
    let raw = surface();
    let out = embed(&mesh, b"owner", &Rng(9).bits(64), &raw).unwrap();
    let d = detect(&Mesh::new(&out.positions, &t).unwrap(), b"owner", &raw).unwrap();
    assert_eq!(d.verdict, Verdict::NotFound);
}

#[test]
fn the_c_abi_selects_the_method_and_round_trips() {
    let (p, t) = load("rocker-arm.obj");
    let flat: Vec<f64> = p.iter().flatten().copied().collect();
    let idx: Vec<u32> = t.iter().flatten().copied().collect();
    let mut sp = std::mem::MaybeUninit::<SmParams>::uninit();
    assert_eq!(
        unsafe { sm_params_default(sp.as_mut_ptr()) },
        SmStatus::SM_OK
    );
    let mut sp = unsafe { sp.assume_init() };
    sp.method = SmMethod::SM_METHOD_SURFACE as i32;
    assert_eq!(sp.surface_wavelength, SurfaceParams::default().wavelength);
    let payload: Vec<u8> = Rng(3).bits(64).iter().map(|&b| b as u8).collect();
    let embed_into = |sp: &SmParams, out: &mut [f64]| unsafe {
        sm_embed(
            flat.as_ptr(),
            p.len(),
            24,
            idx.as_ptr(),
            t.len(),
            b"abi".as_ptr(),
            3,
            payload.as_ptr(),
            64,
            sp,
            out.as_mut_ptr(),
            std::ptr::null_mut(),
        )
    };
    let mut out = vec![0.0; flat.len()];
    assert_eq!(embed_into(&sp, &mut out), SmStatus::SM_OK);
    let mut bits = vec![0u8; 64];
    let s = unsafe {
        sm_detect(
            out.as_ptr(),
            p.len(),
            24,
            idx.as_ptr(),
            t.len(),
            b"abi".as_ptr(),
            3,
            &sp,
            64,
            bits.as_mut_ptr(),
            std::ptr::null_mut(),
            std::ptr::null_mut(),
        )
    };
    assert_eq!(s, SmStatus::SM_OK);
    assert_eq!(bits, payload);
    // The Rust API gives the same output.
    let rust = embed(
        &Mesh::new(&p, &t).unwrap(),
        b"abi",
        &Rng(3).bits(64),
        &surface(),
    )
    .unwrap();
    let flat_rust: Vec<f64> = rust.positions.iter().flatten().copied().collect();
    assert_eq!(out, flat_rust);
    // A margin out of range is refused and writes nothing.
    sp.surface_margin = 0.0;
    let mut untouched = vec![7.0; flat.len()];
    assert_eq!(
        embed_into(&sp, &mut untouched),
        SmStatus::SM_ERR_INVALID_PARAMETER
    );
    assert!(untouched.iter().all(|&x| x == 7.0));
}

#[test]
fn bad_surface_parameters_and_small_meshes_are_refused() {
    let (p, t) = load("rocker-arm.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload = vec![true; 64];
    for bad in [
        surface_with(|s| s.margin = 0.0),
        surface_with(|s| s.margin = f64::NAN),
        surface_with(|s| s.wavelength = 0.0),
        surface_with(|s| s.wavelength = f64::INFINITY),
        surface_with(|s| s.filter = -1.0),
        surface_with(|s| s.max_iterations = 0),
    ] {
        assert!(matches!(
            embed(&mesh, b"k", &payload, &bad),
            Err(Error::InvalidParameter(_))
        ));
        assert!(matches!(
            detect(&mesh, b"k", &bad),
            Err(Error::InvalidParameter(_))
        ));
    }
    // 64 bits need 64 × 16 vertices.
    let (q, u) = load("spot.obj");
    let small = Mesh::new(&q, &u).unwrap();
    let too_many = Params {
        bits: 200,
        ..surface()
    };
    assert!(matches!(
        embed(&small, b"k", &vec![true; 200], &too_many),
        Err(Error::TooFewVertices { .. })
    ));
    assert!(matches!(
        embed(&mesh, b"", &payload, &surface()),
        Err(Error::EmptyKey)
    ));
}

#[test]
fn a_mesh_too_coarse_for_the_wavelength_is_refused_and_a_longer_one_embeds() {
    // spot: 2,930 vertices, the default wavelength is 0.85 of its mean edge.
    let (p, t) = load("spot.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload = Rng(4).bits(64);
    let before = p.clone();
    match embed(&mesh, b"coarse", &payload, &surface()) {
        Err(Error::InvalidParameter(msg)) => assert!(msg.contains("too coarse"), "{msg}"),
        other => panic!("expected a refusal, got {other:?}"),
    }
    assert_eq!(p, before);
    let longer = surface_with(|s| s.wavelength = 0.03);
    let out = embed(&mesh, b"coarse", &payload, &longer).unwrap();
    let d = detect(&Mesh::new(&out.positions, &t).unwrap(), b"coarse", &longer).unwrap();
    assert_eq!(d.bits, payload);
}

#[test]
fn far_from_the_origin_and_at_any_scale_it_embeds_the_same_bits() {
    // The heat filter's tolerance is relative to its right-hand side: filtered about the
    // frame's centre, an offset of 1e9 sizes costs no precision (before: SM_ERR_UNSTABLE).
    let (p, t) = load("rocker-arm.obj");
    let payload = Rng(8).bits(64);
    for (scale, offset) in [(1e3, 1e6), (1e-4, -3.0), (1.0, 1e4)] {
        let q: Vec<[f64; 3]> = p.iter().map(|v| v.map(|x| x * scale + offset)).collect();
        let mesh = Mesh::new(&q, &t).unwrap();
        let out = embed(&mesh, b"anywhere", &payload, &surface()).unwrap();
        let d = detect(
            &Mesh::new(&out.positions, &t).unwrap(),
            b"anywhere",
            &surface(),
        )
        .unwrap();
        assert_eq!(d.bits, payload, "scale {scale}, offset {offset}");
    }
}
