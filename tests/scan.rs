//! Scan-sized meshes (issue 24): from `PROXY_MIN_VERTICES` vertices on, the surface method
//! analyses a vertex-clustered proxy of the mesh and moves the mesh's own vertices. What the
//! proxy must not change: the mark reads back whole, also on a copy read without the proxy
//! (simplified below the threshold) and on a rotated, re-ordered copy (the proxy's grid is in
//! the moments' frame); it is the same mark as on the mesh at its own resolution (the same
//! key on the bunny itself moves the surface by as much, and that mark, subdivided, reads
//! through the proxy); and the moves are as smooth as the pattern, not constant per cell.
mod common;
use common::{Rng, load, similarity_and_shuffle};
use spectralmark::eval::attacks::{Attack, subdivide};
use spectralmark::methods::surface::PROXY_MIN_VERTICES;
use spectralmark::{Mesh, Params, Verdict, detect, embed};

fn errors(a: &[bool], b: &[bool]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}

/// RMS of the vertex moves over the bounding box's diagonal.
fn rms_move(p: &[[f64; 3]], q: &[[f64; 3]]) -> f64 {
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for v in p {
        for d in 0..3 {
            lo[d] = lo[d].min(v[d]);
            hi[d] = hi[d].max(v[d]);
        }
    }
    let diag = (0..3).map(|d| (hi[d] - lo[d]).powi(2)).sum::<f64>().sqrt();
    let s: f64 = p
        .iter()
        .zip(q)
        .map(|(a, b)| (0..3).map(|d| (a[d] - b[d]).powi(2)).sum::<f64>())
        .sum();
    (s / p.len() as f64).sqrt() / diag
}

#[test]
fn a_scan_sized_mesh_is_marked_through_its_proxy_and_reads_back_every_way() {
    let (p0, t0) = load("bunny.obj");
    let (p1, t1) = subdivide(&p0, &t0);
    let (p, t) = subdivide(&p1, &t1);
    assert!(p.len() >= PROXY_MIN_VERTICES, "{} vertices", p.len());
    let mesh = Mesh::new(&p, &t).unwrap();
    // The defaults' parameters for a 64-bit payload: 96 carriers with 32 check bits.
    let params = Params::recommended(64);
    let mut rng = Rng(24);
    let key = b"scan-sized key";
    let payload = rng.bits(params.payload_bits());
    let out = embed(&mesh, key, &payload, &params).unwrap();
    let marked = Mesh::new(&out.positions, &t).unwrap();
    let d = detect(&marked, key, &params).unwrap();
    assert_eq!(d.verdict, Verdict::Found);
    assert_eq!(errors(&d.payload(), &payload), 0);
    // The report is detection's view of the output (its own proxy, cut from the marked
    // positions), and every bit clears 99 % of the margin there (ratio e^0.99), as on a mesh
    // read as it is.
    assert_eq!(out.report.ratios, d.ratios);
    assert!(
        out.report.min_margin >= 0.99f64.exp(),
        "{}",
        out.report.min_margin
    );

    // Simplified to 30 % (167k vertices): read on the mesh itself, without a proxy.
    let (q, u) = Attack::Simplify(0.3).apply(&out.positions, &t, 1);
    assert!(q.len() < PROXY_MIN_VERTICES);
    let ds = detect(&Mesh::new(&q, &u).unwrap(), key, &params).unwrap();
    assert_eq!(ds.verdict, Verdict::Found, "simplified to 30 %");
    assert_eq!(errors(&ds.payload(), &payload), 0, "simplified to 30 %");

    // Rotated, scaled, moved and re-ordered: the proxy's cells are the same cells.
    let (q, u) = similarity_and_shuffle(&mut rng, &out.positions, &t);
    let dr = detect(&Mesh::new(&q, &u).unwrap(), key, &params).unwrap();
    assert_eq!(dr.verdict, Verdict::Found, "similarity and re-ordering");
    assert_eq!(errors(&dr.payload(), &payload), 0);

    // Another key finds nothing.
    let other = detect(&marked, b"another key", &params).unwrap();
    assert_ne!(other.verdict, Verdict::Found);

    // The same key and payload on the bunny itself (35k vertices, no proxy): the same mark
    // of the same surface, so the moves are about as large (measured 1.08-1.09e-4 of the
    // diagonal through the proxy with its headroom, 0.89-0.90e-4 on the 557k mesh without
    // one).
    let small = embed(&Mesh::new(&p0, &t0).unwrap(), key, &payload, &params).unwrap();
    let (big, own) = (
        rms_move(&p, &out.positions),
        rms_move(&p0, &small.positions),
    );
    println!("RMS move {big:.3e} through the proxy, {own:.3e} on the bunny itself");
    assert!(
        big > 0.8 * own && big < 1.6 * own,
        "{big:e} against {own:e}"
    );
    // And that mark, subdivided twice, is read through the proxy.
    let (q1, u1) = subdivide(&small.positions, &t0);
    let (q, u) = subdivide(&q1, &u1);
    let dsub = detect(&Mesh::new(&q, &u).unwrap(), key, &params).unwrap();
    assert_eq!(
        dsub.verdict,
        Verdict::Found,
        "the bunny's mark subdivided twice"
    );
    assert_eq!(errors(&dsub.payload(), &payload), 0);

    // Smooth moves: a smooth field changes along an edge in proportion to the edge, and the
    // edges of the twice-subdivided bunny are a quarter of the bunny's, so the change of the
    // move along an edge over the move shrinks about 4 times (measured 0.44 against 1.25).
    // Moves constant per cell would jump at every cell border (a cell is 2.7 of the fine
    // edges) by about ω · cell = π / 2 of the pattern's amplitude, about 0.7 of the move.
    let (fine, coarse) = (
        roughness(&p, &out.positions, &t),
        roughness(&p0, &small.positions, &t0),
    );
    println!("change of the move along an edge over the move: {fine:.3}, bunny {coarse:.3}");
    assert!(fine < 0.4 * coarse, "{fine} against {coarse}");
}

/// RMS change of the move along an edge over the RMS move.
fn roughness(p: &[[f64; 3]], q: &[[f64; 3]], t: &[[u32; 3]]) -> f64 {
    let dmove: Vec<[f64; 3]> = p
        .iter()
        .zip(q)
        .map(|(a, b)| [0, 1, 2].map(|k| b[k] - a[k]))
        .collect();
    let (mut jump, mut size) = (0.0, 0.0);
    for tri in t {
        for k in 0..3 {
            let (a, b) = (tri[k] as usize, tri[(k + 1) % 3] as usize);
            jump += (0..3)
                .map(|d| (dmove[a][d] - dmove[b][d]).powi(2))
                .sum::<f64>();
            size += (0..3).map(|d| dmove[a][d].powi(2)).sum::<f64>();
        }
    }
    (jump / size).sqrt()
}

/// 1,000 wrong keys against scan-sized meshes marked with the defaults, read with
/// `detect_any_many` (key-only, every reading of the plan through the proxy). Ignored:
/// minutes; run with `--ignored --nocapture`; `SM_KEYS` sets the count.
#[test]
#[ignore]
fn wrong_keys_are_never_found_on_a_proxy() {
    let wrong = common::wrong_keys();
    let keys = wrong.len();
    let refs: Vec<&[u8]> = wrong.iter().map(Vec::as_slice).collect();
    let mut total = 0;
    for name in ["bunny", "horse"] {
        let (p0, t0) = load(&format!("{name}.obj"));
        let (p1, t1) = subdivide(&p0, &t0);
        let (p, t) = subdivide(&p1, &t1);
        assert!(p.len() >= PROXY_MIN_VERTICES);
        let mesh = Mesh::new(&p, &t).unwrap();
        let payload: Vec<bool> = (0..64).map(|i| i % 3 == 0).collect();
        let rec =
            spectralmark::embed_recommended(&mesh, b"the owner", &payload, &Default::default())
                .unwrap();
        let marked = Mesh::new(&rec.embedding.positions, &t).unwrap();
        let owner = spectralmark::detect_any(&marked, b"the owner", &Default::default()).unwrap();
        assert_eq!(owner.detection.verdict, Verdict::Found, "{name}: the owner");
        assert_eq!(owner.detection.payload(), &payload[..]);
        let got = spectralmark::detect_any_many(&marked, &refs).unwrap();
        let found = got
            .iter()
            .filter(|k| k.detection.verdict == Verdict::Found)
            .count();
        println!(
            "{name} x2 ({} vertices): {found} of {keys} wrong keys found",
            p.len()
        );
        total += found;
    }
    assert_eq!(total, 0);
}
