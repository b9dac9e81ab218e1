//! The perceptual budget (issue 22): `budget::embed_within_msdm2` keeps the output within the
//! MSDM2 asked for, the payload reads back with no bit wrong, an impossible budget gives the
//! distinct error and no output, and the result is deterministic.
mod common;
use common::load;
use spectralmark::budget::{MIN_STRENGTH, embed_within_msdm2, with_strength};
use spectralmark::eval::msdm2::msdm2;
use spectralmark::methods::surface::MASKING_EXPONENT;
use spectralmark::{Control, Error, Mesh, MethodParams, Params, detect_any, embed};

#[test]
fn the_budget_is_held_and_the_payload_reads_back() {
    let (p, t) = load("rocker-arm.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload: Vec<bool> = (0..64).map(|i| (i * 5 + 1) % 3 == 0).collect();
    let key = b"budget test";
    let ctl = Control::default();
    // A budget below the default strength's MSDM2 (masked or not), so that the search turns
    // it down.
    let full = spectralmark::embed_recommended(&mesh, key, &payload, &ctl).unwrap();
    let m_full = msdm2(&mesh, &Mesh::new(&full.embedding.positions, &t).unwrap()).value;
    let budget = 0.65 * m_full;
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
    // The parameters reported are the method's, its moves masked (issue 22), with the
    // strength used.
    let mut masked = full.params;
    match &mut masked.method {
        MethodParams::SurfaceSync(s) => s.masking = MASKING_EXPONENT,
        m => panic!("the default is surface-sync: {m:?}"),
    }
    assert_eq!(r.params, with_strength(&masked, r.strength));
    // Deterministic: the same call gives the same output.
    let again = embed_within_msdm2(&mesh, key, &payload, budget, &ctl).unwrap();
    assert_eq!(again.embedding.positions, r.embedding.positions);

    // A budget above the default's MSDM2 keeps the default strength, masked: the same
    // strength moves the smooth regions less, and the MSDM2 is lower than unmasked.
    let loose = embed_within_msdm2(&mesh, key, &payload, 1.5 * m_full, &ctl).unwrap();
    assert_eq!(loose.strength, 1.0);
    let at_default = embed(&mesh, key, &payload, &masked).unwrap();
    assert_eq!(loose.embedding.positions, at_default.positions);
    assert!(
        loose.msdm2 < 0.97 * m_full,
        "{} against {m_full}",
        loose.msdm2
    );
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
        (MethodParams::SurfaceSync(a), MethodParams::SurfaceSync(b)) => {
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

/// The measurement behind issue 22's closing note (ignored: minutes; run with
/// `--ignored --nocapture`): per shared mesh (`SM_MESHES`) and budget (`SM_BUDGETS`, default
/// 0.10, 0.07, 0.05), 2 keys of 64-bit payloads, the MSDM2 reached, the strength, the MRMS,
/// and the BER of the carried bits (payload and check value) after the bench's attacks, read
/// with the parameters used; and whether key-only detection still finds the payload after
/// each.
#[test]
#[ignore]
fn budget_table() {
    use spectralmark::eval::{attacks::Attack, metrics};
    let budgets: Vec<f64> = std::env::var("SM_BUDGETS")
        .unwrap_or_else(|_| "0.10,0.07,0.05".into())
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    let attacks = [
        ("noise 0.3 %", Attack::Noise(0.003)),
        ("noise 0.5 %", Attack::Noise(0.005)),
        (
            "smoothing 10 it",
            Attack::Smooth {
                lambda: 0.1,
                iterations: 10,
            },
        ),
        ("quantisation 8 bits", Attack::Quantize(8)),
        ("simplification 30 %", Attack::Simplify(0.3)),
        ("simplification 10 %", Attack::Simplify(0.1)),
    ];
    let ctl = Control::default();
    let names = std::env::var("SM_MESHES").unwrap_or_else(|_| "bunny,horse,rocker-arm".into());
    for name in names.split(',') {
        let (p, t) = load(&format!("{name}.obj"));
        let mesh = Mesh::new(&p, &t).unwrap();
        for &budget in &budgets {
            let mut rows = vec![(0.0, 0usize); attacks.len()];
            let (mut reached, mut strength, mut mrms) = (Vec::new(), Vec::new(), Vec::new());
            for k in 0..2u64 {
                let key = format!("budget-{k}");
                let payload: Vec<bool> = (0..64).map(|i| (i * 7 + k * 3) % 5 < 2).collect();
                let r = match embed_within_msdm2(&mesh, key.as_bytes(), &payload, budget, &ctl) {
                    Ok(r) => r,
                    Err(e) => {
                        println!("| {name} | {budget} | key {k}: {e} |");
                        continue;
                    }
                };
                reached.push(r.msdm2);
                strength.push(r.strength);
                mrms.push(metrics::distortion(&p, &t, &r.embedding.positions, &t).mrms);
                let mut carried = payload.clone();
                carried.extend(spectralmark::verdict::check_value(
                    &payload,
                    r.params.check_bits,
                ));
                carried.resize(r.params.bits, false);
                for (i, (_, a)) in attacks.iter().enumerate() {
                    let (q, qt) = a.apply(&r.embedding.positions, &t, k + 1);
                    let sus = Mesh::new(&q, &qt).unwrap();
                    // A copy too small for the carriers reads at chance, and is not found.
                    let Ok(d) = spectralmark::detect(&sus, key.as_bytes(), &r.params) else {
                        rows[i].0 += 0.5;
                        continue;
                    };
                    let wrong = d.bits.iter().zip(&carried).filter(|(a, b)| a != b).count();
                    rows[i].0 += wrong as f64 / carried.len() as f64;
                    let any = detect_any(&sus, key.as_bytes(), &ctl).unwrap();
                    rows[i].1 += (any.detection.verdict == spectralmark::Verdict::Found
                        && any.detection.payload() == &payload[..])
                        as usize;
                }
            }
            if reached.is_empty() {
                continue;
            }
            // Means over the keys that embedded within the budget.
            let n = reached.len();
            let cells: Vec<String> = rows
                .iter()
                .map(|(ber, found)| format!("{:.3} ({found}/{n})", ber / n as f64))
                .collect();
            println!(
                "| {name} | {budget} | {:?} | {:?} | {:?} | {} |",
                reached
                    .iter()
                    .map(|m| format!("{m:.4}"))
                    .collect::<Vec<_>>(),
                strength
                    .iter()
                    .map(|s| format!("{s:.3}"))
                    .collect::<Vec<_>>(),
                mrms.iter()
                    .map(|m| format!("{:.2}", m * 1e4))
                    .collect::<Vec<_>>(),
                cells.join(" | ")
            );
        }
    }
}
