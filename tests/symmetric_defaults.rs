//! Issue 27 for the defaults: mirror-symmetric objects embedded with `embed_recommended` and
//! read with the key alone (`detect_any`) after mild attacks. The measurement behind the
//! closing note is `defaults_table` (ignored: minutes; run with `--ignored --nocapture`).

mod common;

use spectralmark::eval::{attacks, symmetric};
use spectralmark::{Mesh, frame, verdict};

type Solid = (Vec<[f64; 3]>, Vec<[u32; 3]>);

fn mirrored(name: &str) -> Solid {
    let (p, t) = common::load(&format!("{name}.obj"));
    let f = frame(&Mesh::new(&p, &t).unwrap()).unwrap();
    symmetric::mirror_half(&p, &t, f.centre, f.axes[1])
}

fn payload_of(k: u64, n: usize) -> Vec<bool> {
    (0..n).map(|i| ((i as u64 * 13 + k * 7) % 11) < 5).collect()
}

#[test]
#[ignore]
fn defaults_table() {
    let names: Vec<String> = std::env::var("SM_MESHES")
        .unwrap_or_else(|_| "bunny,horse,rocker-arm,homer,fandisk".into())
        .split(',')
        .map(String::from)
        .collect();
    let keys: u64 = std::env::var("SM_KEYS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let nbits: usize = std::env::var("SM_PAYLOAD")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(32);
    for name in &names {
        let (p, t) = if std::env::var("SM_MIRROR").as_deref() == Ok("0") {
            common::load(&format!("{name}.obj"))
        } else {
            mirrored(name)
        };
        let mesh = Mesh::new(&p, &t).unwrap();
        let (mut bad, mut found, mut reads, mut worst, mut wrong_payload) = (0, 0, 0, 0, 0);
        for k in 0..keys {
            let key = format!("sym-{k}");
            let payload = payload_of(k, nbits);
            let rec = match spectralmark::embed_recommended(
                &mesh,
                key.as_bytes(),
                &payload,
                &Default::default(),
            ) {
                Ok(r) => r,
                Err(e) => {
                    println!("{name} key {k}: embed refused: {e}");
                    continue;
                }
            };
            let mut params = rec.params;
            let mut m = rec.embedding.positions;
            // SM_LEVEL=k: the surface method at ladder level k instead of the defaults' choice.
            if let Some(k) = std::env::var("SM_LEVEL").ok().and_then(|s| s.parse().ok()) {
                params.method = spectralmark::MethodParams::Surface(
                    spectralmark::SurfaceParams::at_level(k).unwrap(),
                );
                m = spectralmark::embed(&mesh, key.as_bytes(), &payload, &params)
                    .unwrap()
                    .positions;
            }
            let mut carried = payload.clone();
            carried.extend(verdict::check_value(&payload, params.check_bits));
            carried.resize(params.bits, false);
            for (what, q) in [
                ("none", m.clone()),
                ("noise 0.1 %", attacks::noise(&m, 0.001, k + 1)),
                ("quantisation 9 bits", attacks::quantize(&m, 9)),
                (
                    "smoothing 5 it",
                    attacks::smooth(&m, &t, attacks::SMOOTH_LAMBDA, 5),
                ),
            ] {
                let sus = Mesh::new(&q, &t).unwrap();
                let d = spectralmark::detect(&sus, key.as_bytes(), &params).unwrap();
                let wrong = d.bits.iter().zip(&carried).filter(|(a, b)| a != b).count();
                let any =
                    spectralmark::detect_any(&sus, key.as_bytes(), &Default::default()).unwrap();
                let ok = any.detection.verdict == spectralmark::Verdict::Found;
                let exact = ok
                    && any.detection.payload_bits == nbits
                    && any.detection.bits[..nbits] == payload[..];
                reads += 1;
                bad += (wrong > 2) as usize;
                found += exact as usize;
                wrong_payload += (ok && !exact) as usize;
                worst = worst.max(wrong);
                if wrong > 2 || !exact {
                    // Rank of each wrong bit among the least reliable (0 = weakest).
                    let rel: Vec<f64> = d
                        .ratios
                        .iter()
                        .map(|&r| (r / d.threshold).ln().abs())
                        .collect();
                    let mut order: Vec<usize> = (0..rel.len()).collect();
                    order.sort_by(|&a, &b| rel[a].total_cmp(&rel[b]));
                    let ranks: Vec<usize> = (0..carried.len())
                        .filter(|&i| d.bits[i] != carried[i])
                        .map(|i| order.iter().position(|&o| o == i).unwrap())
                        .collect();
                    println!(
                        "{name} key {k} {what}: wrong ranks {ranks:?}, {wrong} of {} wrong, key-only {}, method {}",
                        params.bits,
                        if exact { "found" } else { "not found" },
                        params.method.method().name()
                    );
                }
            }
        }
        println!("| {name} | {bad}/{reads} | {found}/{reads} | {worst} | {wrong_payload} |");
    }
}

/// A vase: a surface of revolution whose profile has a bulge and a neck.
fn vase(around: usize) -> Solid {
    symmetric::revolution(
        |t| 0.35 + 0.25 * (std::f64::consts::PI * t).sin() - 0.12 * (3.0 * t).sin() * t,
        160,
        around,
        1.6,
    )
}

#[test]
#[ignore]
fn revolution_table() {
    let keys: u64 = std::env::var("SM_KEYS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let (p, t) = vase(200);
    let mesh = Mesh::new(&p, &t).unwrap();
    let f = frame(&mesh).unwrap();
    println!(
        "vase: {} vertices, eigenvalues {:?}",
        p.len(),
        f.eigenvalues
    );
    for k in 0..keys {
        let key = format!("rev-{k}");
        let payload = payload_of(k, 32);
        let rec = match spectralmark::embed_recommended(
            &mesh,
            key.as_bytes(),
            &payload,
            &Default::default(),
        ) {
            Ok(r) => r,
            Err(e) => {
                println!("key {k}: embed refused: {e}");
                continue;
            }
        };
        let m = rec.embedding.positions;
        let fm = frame(&Mesh::new(&m, &t).unwrap()).unwrap();
        for (what, q) in [
            ("none", m.clone()),
            ("noise 0.1 %", attacks::noise(&m, 0.001, k + 1)),
            ("quantisation 9 bits", attacks::quantize(&m, 9)),
            (
                "smoothing 5 it",
                attacks::smooth(&m, &t, attacks::SMOOTH_LAMBDA, 5),
            ),
        ] {
            let sus = Mesh::new(&q, &t).unwrap();
            let fq = frame(&sus).unwrap();
            let turn = (fq.axes[0][0] * fm.axes[0][0]
                + fq.axes[0][1] * fm.axes[0][1]
                + fq.axes[0][2] * fm.axes[0][2])
                .abs()
                .min(1.0)
                .acos()
                .to_degrees();
            let any = spectralmark::detect_any(&sus, key.as_bytes(), &Default::default()).unwrap();
            println!(
                "key {k} {what}: method {}, w1 turned {turn:.2} deg, key-only {:?}",
                rec.params.method.method().name(),
                any.detection.verdict
            );
        }
    }
}

/// A surface of revolution has two equal second moments: `inspect` and `embed` say that its
/// frame is ill-defined and what that costs (measured by `revolution_table`), the library's
/// frame reports the equal pair, and the mark still reads back from the file as written.
#[test]
fn a_surface_of_revolution_is_named_ill_defined_and_reads_back_unattacked() {
    let (p, t) = vase(96);
    let f = frame(&Mesh::new(&p, &t).unwrap()).unwrap();
    // The profile is taller than wide: w1 is the axis of revolution, w2 and w3 lie across it
    // with second moments equal to rounding.
    assert!(f.axes[0][2].abs() > 1.0 - 1e-9, "{:?}", f.axes);
    let r = f.eigenvalues[2] / f.eigenvalues[1];
    assert!((r - 1.0).abs() < 1e-9, "{r}");
    assert!(f.eigenvalues[1] / f.eigenvalues[0] < spectralmark::align::NEAR_EQUAL_MOMENTS);

    let dir = std::env::temp_dir().join(format!("sm-vase-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut obj = String::new();
    for q in &p {
        obj += &format!("v {} {} {}\n", q[0], q[1], q[2]);
    }
    for tr in &t {
        obj += &format!("f {} {} {}\n", tr[0] + 1, tr[1] + 1, tr[2] + 1);
    }
    let (input, output) = (dir.join("vase.obj"), dir.join("vase-marked.obj"));
    std::fs::write(&input, obj).unwrap();
    let bin = env!("CARGO_BIN_EXE_spectralmark");
    let run =
        |args: &[&std::ffi::OsStr]| std::process::Command::new(bin).args(args).output().unwrap();

    let inspect = run(&["inspect".as_ref(), input.as_os_str()]);
    let text = String::from_utf8_lossy(&inspect.stdout);
    assert!(inspect.status.success(), "{text}");
    assert!(
        text.contains("axes w2 w3  nearly equal second moments"),
        "{text}"
    );
    assert!(!text.contains("axes w1 w2  nearly equal"), "{text}");

    let embed = run(&[
        "embed".as_ref(),
        input.as_os_str(),
        output.as_os_str(),
        "--key".as_ref(),
        "vase key".as_ref(),
        "--payload".as_ref(),
        "0123abcd".as_ref(),
    ]);
    let err = String::from_utf8_lossy(&embed.stderr);
    assert!(embed.status.success(), "{err}");
    assert!(
        err.contains("warning:") && err.contains("nearly round about one axis"),
        "{err}"
    );
    assert!(err.contains("δ3/δ2 = 1.0000"), "{err}");

    let detect = run(&[
        "detect".as_ref(),
        output.as_os_str(),
        "--key".as_ref(),
        "vase key".as_ref(),
    ]);
    let out = String::from_utf8_lossy(&detect.stdout);
    assert_eq!(detect.status.code(), Some(0), "{out}");
    assert!(out.contains("watermark found"), "{out}");
    // A mesh with distinct moments gets no such warning.
    let plain = run(&[
        "embed".as_ref(),
        common::mesh_path("fandisk.obj").as_os_str(),
        dir.join("fandisk-marked.obj").as_os_str(),
        "--key".as_ref(),
        "k".as_ref(),
        "--payload".as_ref(),
        "0123abcd".as_ref(),
    ]);
    assert!(plain.status.success());
    assert!(!String::from_utf8_lossy(&plain.stderr).contains("nearly round"));
    std::fs::remove_dir_all(&dir).ok();
}

/// The robustness check of `embed_recommended`: on homer mirrored (6,051 vertices) the
/// default strength's mark is lost to one of the mild edits for this key, so the output is
/// the surface method's at the first stronger margin that survives every edit of the check
/// (or the mild ones); on the bunny the default's output survives the mild ones and is kept
/// as it is.
#[test]
fn the_defaults_strengthen_a_mark_that_a_mild_edit_would_erase() {
    use spectralmark::{
        MILD_EDITS, Params, ROBUST_STRENGTHS, USER_EDITS, USER_LEVEL_BELOW_VERTICES, budget, embed,
        embed_recommended,
    };
    let hex = |h: u64, n: usize| {
        (0..n)
            .map(|i| (h >> (n - 1 - i)) & 1 == 1)
            .collect::<Vec<_>>()
    };
    let ctl = spectralmark::Control::default();
    let (p, t) = mirrored("homer");
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload = hex(0x5a17c0d0, 32);
    let rec = embed_recommended(&mesh, b"hk0", &payload, &ctl).unwrap();
    let default = Params::recommended(32);
    // The default strength's output reads back unattacked, and loses the mark to an edit of
    // the check (homer is small: the check holds it to the edits users meet too).
    let weak = embed(&mesh, b"hk0", &payload, &default).unwrap();
    let mild =
        spectralmark::mild_reads(&mesh, &weak.positions, b"hk0", &default, &payload, &ctl).unwrap();
    assert_eq!(mild.len(), MILD_EDITS.len());
    let reads =
        spectralmark::robustness_reads(&mesh, &weak.positions, b"hk0", &default, &payload, &ctl)
            .unwrap();
    assert_eq!(&reads[..MILD_EDITS.len()], &mild[..]);
    assert!(reads.iter().any(|r| !r.found), "{reads:?}");
    // So the output is the first stronger one that survives every edit of the check (homer
    // has fewer than USER_LEVEL_BELOW_VERTICES vertices: the edits users meet as well), or
    // failing that the first that survives the mild ones; each strength's reads are the
    // check's own.
    assert!(mesh.vertex_count() < USER_LEVEL_BELOW_VERTICES);
    let reads_at = |s: f64| {
        let p = budget::with_strength(&default, s);
        let e = embed(&mesh, b"hk0", &payload, &p).unwrap();
        spectralmark::robustness_reads(&mesh, &e.positions, b"hk0", &p, &payload, &ctl).unwrap()
    };
    let at: Vec<(f64, Vec<spectralmark::MildRead>)> =
        ROBUST_STRENGTHS.iter().map(|&s| (s, reads_at(s))).collect();
    assert_eq!(at[0].1.len(), MILD_EDITS.len() + USER_EDITS.len());
    let mild_ok = |r: &[spectralmark::MildRead]| r[..MILD_EDITS.len()].iter().all(|r| r.found);
    assert_eq!(at[0].1, reads);
    let survives = at.iter().find(|(_, r)| r.iter().all(|r| r.found));
    let expected = survives
        .or_else(|| at.iter().find(|(_, r)| mild_ok(r)))
        .map_or(1.0, |(s, _)| *s);
    assert!(expected > 1.0);
    if survives.is_some() || rec.params.method.method() == default.method.method() {
        assert_eq!(rec.strength, expected);
        assert_eq!(rec.params, budget::with_strength(&default, expected));
    } else {
        // No strength of the default method survives every edit: the surface method's
        // output, which does, is chosen instead.
        assert_eq!(rec.params.method.method(), spectralmark::Method::Surface);
        assert!(
            rec.robustness.iter().all(|r| r.found),
            "{:?}",
            rec.robustness
        );
    }
    let strong = embed(&mesh, b"hk0", &payload, &rec.params).unwrap();
    assert_eq!(strong.positions, rec.embedding.positions);
    assert!(mild_ok(&rec.robustness), "{:?}", rec.robustness);

    let (p, t) = common::load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let rec = embed_recommended(&mesh, b"hk0", &payload, &ctl).unwrap();
    assert_eq!(rec.strength, 1.0);
    assert_eq!(rec.params, default);
    assert_eq!(
        rec.embedding.positions,
        embed(&mesh, b"hk0", &payload, &default).unwrap().positions
    );
    // The bunny is held to the default's distortion: the mild edits survive, and the check
    // reads the others too.
    assert!(
        rec.robustness[..MILD_EDITS.len()].iter().all(|r| r.found),
        "{:?}",
        rec.robustness
    );
    assert_eq!(rec.robustness.len(), MILD_EDITS.len() + USER_EDITS.len());
}
