//! The automatic preset (beyond the paper): patch count from the mesh size, every bit spread
//! over several patches, detection combining them and finding the ladder level itself.
mod common;
use common::{Rng, load, similarity_and_shuffle};
use spectralmark::eval::attacks::Attack;
use spectralmark::{Mesh, Params, Verdict, detect, detect_auto, embed};

fn errors(a: &[bool], b: &[bool]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}

#[test]
fn small_meshes_get_the_paper_preset_and_large_ones_more_patches_per_bit() {
    // bunny (35k) and horse (48k) are paper-sized: the preset is exactly the paper's.
    assert_eq!(Params::auto(34_834, 64), Params::default());
    assert_eq!(Params::auto(48_485, 64), Params::default());
    // 4x and 30x the vertices: N = 280 (κ = 8) and N = 2240 (κ = 64), ~500 vertices a patch.
    let p = *Params::auto(140_000, 64).as_spectral().unwrap();
    assert_eq!((p.patches, p.layers, p.repeats), (280, 8, 4));
    assert!((140_000 / p.patches).abs_diff(500) < 100);
    let auto = Params::auto(1_100_000, 64);
    let p = auto.as_spectral().unwrap();
    assert_eq!((p.patches, p.layers), (2240, 64));
    assert_eq!(p.repeats, (0.95 * (2240.0 - 64.0)) as usize / 64);
    assert!(auto.bits * p.repeats <= p.patches - p.layers);
}

#[test]
fn repeated_bits_round_trip_on_a_subdivided_bunny() {
    let (p, t) = load("bunny.obj");
    let (p, t) = Attack::Subdivide.apply(&p, &t, 0);
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params::auto(mesh.vertex_count(), 64);
    let repeats = params.as_spectral().unwrap().repeats;
    assert!(repeats >= 2, "{params:?}");
    let mut rng = Rng(7);
    let payload = rng.bits(64);
    let out = embed(&mesh, b"auto preset", &payload, &params).unwrap();
    assert_eq!(out.report.patches_used, 64 * repeats);
    let marked = Mesh::new(&out.positions, &t).unwrap();
    let d = detect(&marked, b"auto preset", &params).unwrap();
    assert_eq!(errors(&d.bits, &payload), 0);
    // Every bit's combined ratio sits where the loop put its patches: K or 1.
    for (r, &b) in d.ratios.iter().zip(&out.report.ratios) {
        assert!((r - b).abs() <= 1e-9 * b);
        assert!((r - 15.0).abs() < 1e-6 || (r - 1.0).abs() < 1e-6, "{r}");
    }
    // Blind, without the parameters: the level is found from the suspect, also after a
    // similarity transform and re-ordering.
    let (q, u) = similarity_and_shuffle(&mut rng, &out.positions, &t);
    let moved = Mesh::new(&q, &u).unwrap();
    let (d2, used) = detect_auto(&moved, b"auto preset", 64).unwrap();
    assert_eq!(used, params);
    assert_eq!(errors(&d2.bits, &payload), 0);
    // 30 % of the faces removed: the suspect's own level is one lower, the search finds the
    // embedding's level.
    let (s, st) = Attack::Simplify(0.7).apply(&out.positions, &t, 3);
    let simplified = Mesh::new(&s, &st).unwrap();
    assert!(Params::auto(simplified.vertex_count(), 64) != params);
    let (_, used) = detect_auto(&simplified, b"auto preset", 64).unwrap();
    assert_eq!(used, params);
    // An unmarked mesh shows no level's structure: the suspect's own level is read.
    let (d, used) = detect_auto(&mesh, b"auto preset", 64).unwrap();
    assert_eq!(used, params);
    assert_eq!(d.verdict, Verdict::NotFound, "{}", d.p_score);
    // At the embedding's level another key groups the marked patches otherwise: they agree
    // no more than chance (the F test), so even raw mode tells this key from others there.
    for other in [&b"not the auto preset key"[..], b"another"] {
        let d = detect(&marked, other, &params).unwrap();
        assert_eq!(d.verdict, Verdict::NotFound, "{}", d.p_score);
        assert!(d.p_score > 1e-3, "{}", d.p_score);
    }
    // Attacks that move a whole cluster of bit ratios past T: the mesh's own threshold
    // (`bit_threshold`) reads what the fixed T misreads.
    let fixed_t = params.as_spectral().unwrap().threshold;
    let smooth = Attack::Smooth {
        lambda: spectralmark::eval::attacks::SMOOTH_LAMBDA,
        iterations: 10,
    };
    for (attack, most) in [(Attack::Simplify(0.9), 0), (smooth, 2)] {
        let (q, u) = attack.apply(&out.positions, &t, 1);
        let (d, used) = detect_auto(&Mesh::new(&q, &u).unwrap(), b"auto preset", 64).unwrap();
        assert_eq!(used, params);
        let split = errors(&d.bits, &payload);
        // The bits T would read: those the two thresholds put on different sides flip.
        let by_t = d
            .bits
            .iter()
            .zip(&d.ratios)
            .zip(&payload)
            .filter(|&((&b, &r), &p)| (b ^ ((r > fixed_t) != (r > d.threshold))) != p)
            .count();
        eprintln!(
            "{attack}: split {split} (t {:.3}), T {by_t}, p {:e} score {}",
            d.threshold, d.p_score, d.score
        );
        // The bits' patches still agree (the F test), though few ratios are left near 1.
        // (Raw mode: significant, though never `Found`, issue 21.)
        assert!(
            d.p_score <= spectralmark::verdict::SCORE_GATE,
            "{attack}: p_score {}",
            d.p_score
        );
        assert!(split <= most, "{attack}: {split} errors");
        assert!(
            by_t >= 5 && by_t >= 4 * split.max(1),
            "{attack}: T misreads {by_t}"
        );
    }
}

#[test]
fn a_paper_preset_mark_is_found_on_a_subdivided_suspect() {
    // Subdivision quadruples the vertex count: the suspect's own ladder level is 2, while the
    // mark (one patch per bit) is at level 0, which only the verdict can recognise.
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload = Rng(21).bits(64);
    let out = embed(&mesh, b"subdivided", &payload, &Params::default()).unwrap();
    let (s, st) = Attack::Subdivide.apply(&out.positions, &t, 0);
    let suspect = Mesh::new(&s, &st).unwrap();
    assert_eq!(Params::auto_level_for(suspect.vertex_count()), 2);
    let (d, used) = detect_auto(&suspect, b"subdivided", 64).unwrap();
    let paper = detect(&suspect, b"subdivided", &Params::default()).unwrap();
    eprintln!(
        "paper preset read: {} errors (p_score {:e}); automatic: {} errors",
        errors(&paper.bits, &payload),
        paper.p_score,
        errors(&d.bits, &payload)
    );
    // The level is found, and what is read there is exactly the paper preset's detection.
    assert_eq!(used, Params::default());
    assert_eq!(d, paper);
}

#[test]
fn methods_without_the_ladder_read_as_detect_or_are_refused() {
    // The table says what the automatic preset does with each method: the surface method
    // reads the same at any vertex count, Cho's baselines have no ladder.
    let (p, t) = load("rocker-arm.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let ctl = spectralmark::Control::default();
    let surface = Params::surface();
    let (d, used) = spectralmark::detect_auto_with(&mesh, b"k", &surface, &ctl).unwrap();
    assert_eq!(used, surface);
    assert_eq!(d, detect(&mesh, b"k", &surface).unwrap());
    assert!(matches!(
        spectralmark::detect_auto_with(&mesh, b"k", &Params::cho_mean(), &ctl),
        Err(spectralmark::Error::InvalidParameter(_))
    ));
}
