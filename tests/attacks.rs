//! The benchmark attacks (Wang et al., SMI 2010): each checked against what it promises.
#![cfg(feature = "eval")]
mod common;
use common::load;
use spectralmark::eval::attacks::{self, Attack};
use std::collections::{BTreeSet, HashSet};

/// A flat n × n grid of unit squares, two triangles each, in the plane z = f(x, y).
fn grid(n: usize, f: impl Fn(f64, f64) -> f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let mut p = Vec::new();
    for i in 0..=n {
        for j in 0..=n {
            let (x, y) = (i as f64, j as f64);
            p.push([x, y, f(x, y)]);
        }
    }
    let id = |i: usize, j: usize| (i * (n + 1) + j) as u32;
    let mut t = Vec::new();
    for i in 0..n {
        for j in 0..n {
            t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (p, t)
}

fn signed_volume(p: &[[f64; 3]], t: &[[u32; 3]]) -> f64 {
    t.iter()
        .map(|f| {
            let [a, b, c] = f.map(|i| p[i as usize]);
            (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0]))
                / 6.0
        })
        .sum()
}

fn edge_count(t: &[[u32; 3]]) -> usize {
    let mut e = HashSet::new();
    for f in t {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            e.insert((a.min(b), a.max(b)));
        }
    }
    e.len()
}

/// Triangles as coordinate triples, each rotated to start at its smallest corner (orientation
/// kept), as a sorted multiset of bit patterns.
fn triangle_set(p: &[[f64; 3]], t: &[[u32; 3]]) -> Vec<[[u64; 3]; 3]> {
    let mut v: Vec<[[u64; 3]; 3]> = t
        .iter()
        .map(|f| {
            let c = f.map(|i| p[i as usize].map(f64::to_bits));
            let k = (0..3).min_by_key(|&k| c[k]).unwrap();
            [c[k], c[(k + 1) % 3], c[(k + 2) % 3]]
        })
        .collect();
    v.sort_unstable();
    v
}

#[test]
fn noise_amplitude_statistics() {
    let (p, t) = load("bunny.obj");
    let unit = attacks::mean_centroid_distance(&p);
    for level in [0.0005, 0.001, 0.003, 0.005] {
        let (q, u) = Attack::Noise(level).apply(&p, &t, 7);
        assert_eq!(u, t);
        let a = level * unit;
        let deltas: Vec<f64> = p
            .iter()
            .zip(&q)
            .flat_map(|(x, y)| (0..3).map(move |k| y[k] - x[k]))
            .collect();
        let n = deltas.len() as f64;
        let max = deltas.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        let mean = deltas.iter().sum::<f64>() / n;
        let var = deltas.iter().map(|d| d * d).sum::<f64>() / n;
        println!(
            "noise {level}: a {a:e} max {:.5} a, mean {:.5} a, var {:.4} a²/3",
            max / a,
            mean / a,
            var / (a * a / 3.0)
        );
        assert!(max <= a * (1.0 + 1e-9));
        assert!(max >= 0.999 * a);
        assert!(mean.abs() < 0.01 * a);
        assert!((var / (a * a / 3.0) - 1.0).abs() < 0.02);
    }
    // Seeded: the same seed repeats, another seed differs.
    let a = attacks::noise(&p, 0.001, 1);
    assert_eq!(a, attacks::noise(&p, 0.001, 1));
    assert_ne!(a, attacks::noise(&p, 0.001, 2));
}

#[test]
fn smoothing_keeps_a_plane() {
    let (p, t) = grid(20, |_, _| 0.0);
    for iterations in [5, 10, 30, 50] {
        let q = attacks::smooth(&p, &t, 0.1, iterations);
        assert!(q.iter().all(|v| v[2] == 0.0));
        assert!(
            q.iter()
                .all(|v| (0.0..=20.0).contains(&v[0]) && (0.0..=20.0).contains(&v[1]))
        );
    }
    // A tilted plane: every vertex stays in it (an affine combination of points of the plane).
    let plane = |x: f64, y: f64| 0.3 * x - 0.2 * y + 1.0;
    let (p, t) = grid(20, plane);
    let (q, _) = Attack::Smooth {
        lambda: 0.1,
        iterations: 50,
    }
    .apply(&p, &t, 0);
    let worst = q
        .iter()
        .map(|v| (v[2] - plane(v[0], v[1])).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-12, "left the plane by {worst}");
    // Interior vertices far from the border have not moved (a regular grid is a fixed
    // point of the umbrella operator away from its border).
    let centre = 10 * 21 + 10;
    assert!((q[centre][0] - p[centre][0]).abs() < 1e-12);
    // And on a real mesh it smooths: the moved distance grows with the iterations.
    let (b, bt) = load("bunny.obj");
    let moved = |it| {
        let s = attacks::smooth(&b, &bt, 0.1, it);
        b.iter()
            .zip(&s)
            .map(|(x, y)| (0..3).map(|k| (x[k] - y[k]).powi(2)).sum::<f64>())
            .sum::<f64>()
    };
    assert!(moved(5) > 0.0 && moved(10) > moved(5));
}

#[test]
fn quantisation_levels() {
    let (p, t) = load("bunny.obj");
    let (lo, hi) = attacks::bounding_box(&p);
    for bits in (7..=11).rev() {
        let (q, u) = Attack::Quantize(bits).apply(&p, &t, 0);
        assert_eq!(u, t);
        for k in 0..3 {
            let distinct: BTreeSet<u64> = q.iter().map(|v| v[k].to_bits()).collect();
            assert!(distinct.len() <= 1 << bits, "{bits} bits axis {k}");
            // Dense mesh: nearly every level is used at 7 bits.
            if bits == 7 {
                assert!(distinct.len() > 100);
            }
            let step = (hi[k] - lo[k]) / ((1u64 << bits) - 1) as f64;
            let err = p
                .iter()
                .zip(&q)
                .map(|(a, b)| (a[k] - b[k]).abs())
                .fold(0.0, f64::max);
            assert!(err <= 0.5 * step * (1.0 + 1e-9));
        }
    }
}

#[test]
fn simplification_face_count() {
    let (p, t) = load("bunny.obj");
    let originals: HashSet<[u64; 3]> = p.iter().map(|v| v.map(f64::to_bits)).collect();
    for keep in [0.9, 0.7, 0.5, 0.3, 0.1] {
        let (q, u) = Attack::Simplify(keep).apply(&p, &t, 0);
        let target = keep * t.len() as f64;
        let rel = (u.len() as f64 - target).abs() / target;
        println!(
            "simplify {keep}: {} -> {} faces (target {target:.0}, {:.2} % off), {} vertices",
            t.len(),
            u.len(),
            100.0 * rel,
            q.len()
        );
        assert!(rel < 0.03);
        // Compact, and the survivors are original vertices, unmoved.
        let mut used = vec![false; q.len()];
        for f in &u {
            for &i in f {
                used[i as usize] = true;
            }
        }
        assert!(used.iter().all(|&x| x));
        assert!(q.iter().all(|v| originals.contains(&v.map(f64::to_bits))));
        // The shape is kept: the volume changes little.
        let (v0, v1) = (signed_volume(&p, &t), signed_volume(&q, &u));
        assert!((v1 / v0 - 1.0).abs() < 0.02, "volume {v0} -> {v1}");
    }
}

#[test]
fn similarity_and_reordering_are_exact() {
    let (p, t) = load("bunny.obj");
    let seed = 42;
    let s = attacks::random_similarity(seed);
    let (q, u) = Attack::Similarity.apply(&p, &t, seed);
    assert_eq!(u, t);
    assert_eq!(q, s.apply_all(&p));
    // A rotation: orthonormal, determinant +1.
    let r = s.rotation;
    for i in 0..3 {
        for j in 0..3 {
            let d: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
            assert!((d - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
        }
    }
    let (v0, v1) = (signed_volume(&p, &t), signed_volume(&q, &u));
    assert!(
        (v1 / v0 - s.scale.powi(3)).abs() < 1e-9 * s.scale.powi(3),
        "volume ratio {} vs s^3 {}",
        v1 / v0,
        s.scale.powi(3)
    );
    // Distances scale by s.
    let d = |a: [f64; 3], b: [f64; 3]| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
    assert!((d(q[0], q[100]) / d(p[0], p[100]) - s.scale).abs() < 1e-12);
    assert_ne!(
        attacks::random_similarity(seed),
        attacks::random_similarity(seed + 1)
    );

    // Re-ordering: the same triangles as coordinate triples, bit for bit, orientation kept.
    let (q, u) = Attack::Reorder.apply(&p, &t, seed);
    assert_ne!(u, t);
    assert_eq!(q.len(), p.len());
    assert_eq!(triangle_set(&q, &u), triangle_set(&p, &t));
    assert!((signed_volume(&q, &u) / signed_volume(&p, &t) - 1.0).abs() < 1e-12);
    let mut a: Vec<[u64; 3]> = p.iter().map(|v| v.map(f64::to_bits)).collect();
    let mut b: Vec<[u64; 3]> = q.iter().map(|v| v.map(f64::to_bits)).collect();
    a.sort_unstable();
    b.sort_unstable();
    assert_eq!(a, b);
}

#[test]
fn cropping_area_fraction() {
    let (p, t) = load("bunny.obj");
    let total = attacks::surface_area(&p, &t);
    for (i, fraction) in [0.1, 0.3, 0.5].into_iter().enumerate() {
        let seed = 100 + i as u64;
        let (q, u) = Attack::Crop(fraction).apply(&p, &t, seed);
        let removed = 1.0 - attacks::surface_area(&q, &u) / total;
        println!(
            "crop {fraction}: removed {:.4} of the area, {} -> {} faces",
            removed,
            t.len(),
            u.len()
        );
        assert!((removed - fraction).abs() < 0.01 * fraction);
        // One side: every kept face centroid lies below every removed one along d.
        let d = attacks::crop_direction(seed);
        let h = |pos: &[[f64; 3]], f: &[u32; 3]| -> f64 {
            f.iter()
                .map(|&i| (0..3).map(|k| pos[i as usize][k] * d[k]).sum::<f64>())
                .sum()
        };
        let kept: HashSet<[[u64; 3]; 3]> = triangle_set(&q, &u).into_iter().collect();
        let (mut max_kept, mut min_removed) = (f64::NEG_INFINITY, f64::INFINITY);
        for f in &t {
            let c = f.map(|i| p[i as usize].map(f64::to_bits));
            let k = (0..3).min_by_key(|&k| c[k]).unwrap();
            let key = [c[k], c[(k + 1) % 3], c[(k + 2) % 3]];
            if kept.contains(&key) {
                max_kept = max_kept.max(h(&p, f));
            } else {
                min_removed = min_removed.min(h(&p, f));
            }
        }
        assert!(max_kept <= min_removed);
        assert!(q.len() < p.len());
    }
}

#[test]
fn subdivision_counts() {
    let (p, t) = load("bunny.obj");
    let (q, u) = Attack::Subdivide.apply(&p, &t, 0);
    assert_eq!(u.len(), 4 * t.len());
    assert_eq!(q.len(), p.len() + edge_count(&t));
    assert_eq!(&q[..p.len()], &p[..]);
    let (a0, a1) = (attacks::surface_area(&p, &t), attacks::surface_area(&q, &u));
    assert!((a1 / a0 - 1.0).abs() < 1e-9);
    let (v0, v1) = (signed_volume(&p, &t), signed_volume(&q, &u));
    assert!((v1 / v0 - 1.0).abs() < 1e-9);
    // Closed grid check: a 2 × 2 grid has 8 faces, 9 vertices and 16 edges.
    let (gp, gt) = grid(2, |_, _| 0.0);
    let (sp, st) = attacks::subdivide(&gp, &gt);
    assert_eq!((sp.len(), st.len()), (9 + 16, 32));
}

#[test]
fn standard_levels() {
    let all = Attack::standard();
    assert_eq!(all.len(), 4 + 4 + 5 + 5 + 2 + 3 + 1 + 1 + 2);
    let labels: HashSet<String> = all.iter().map(|a| a.to_string()).collect();
    assert_eq!(labels.len(), all.len());
    assert!(labels.contains("noise 0.10 %"));
    assert!(labels.contains("quantisation 8 bits"));
    assert_eq!(attacks::standard_attacks().len(), all.len());
}

/// Robustness figures for the report (slow: `--ignored`): bit errors of the spectral method and
/// the Cho baselines on the bunny under a few attack levels. Prints; asserts only the
/// invariances (similarity, re-ordering).
#[test]
#[ignore]
fn robustness_on_bunny() {
    use spectralmark::{Mesh, Params};
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload = common::Rng(2024).bits(64);
    let key = b"robustness key";
    let spectral = spectralmark::embed(&mesh, key, &payload, &Params::default()).unwrap();
    let chos = [
        ("ChoMean", Params::cho_mean()),
        ("ChoVar", Params::cho_var()),
    ];
    let cho_marked: Vec<Vec<[f64; 3]>> = chos
        .iter()
        .map(|(_, c)| {
            spectralmark::embed(&mesh, key, &payload, c)
                .unwrap()
                .positions
        })
        .collect();
    let errors = |bits: &[bool]| bits.iter().zip(&payload).filter(|(a, b)| a != b).count();
    let mut list = vec![
        Attack::Similarity,
        Attack::Reorder,
        Attack::Subdivide,
        Attack::Noise(0.001),
        Attack::Noise(0.003),
        Attack::Noise(0.005),
        Attack::Smooth {
            lambda: 0.1,
            iterations: 5,
        },
        Attack::Smooth {
            lambda: 0.1,
            iterations: 10,
        },
        Attack::Smooth {
            lambda: 0.2,
            iterations: 5,
        },
        Attack::Quantize(9),
        Attack::Quantize(8),
        Attack::Simplify(0.7),
        Attack::Simplify(0.5),
        Attack::Crop(0.1),
    ];
    list.dedup();
    println!("attack | spectral | ChoMean | ChoVar (bit errors of 64)");
    for a in list {
        let seed = 7;
        let mut row = format!("{a}");
        let (q, u) = a.apply(&spectral.positions, &t, seed);
        let e = Mesh::new(&q, &u)
            .and_then(|m| spectralmark::detect(&m, key, &Params::default()))
            .map(|d| errors(&d.bits).to_string())
            .unwrap_or_else(|e| format!("error: {e}"));
        row += &format!(" | {e}");
        if matches!(a, Attack::Similarity | Attack::Reorder) {
            assert_eq!(e, "0", "{a}");
        }
        for ((_, c), marked) in chos.iter().zip(&cho_marked) {
            let (q, u) = a.apply(marked, &t, seed);
            let e = Mesh::new(&q, &u)
                .and_then(|m| spectralmark::detect(&m, key, c))
                .map(|d| errors(&d.bits).to_string())
                .unwrap_or_else(|e| format!("error: {e}"));
            if matches!(a, Attack::Similarity | Attack::Reorder) {
                assert_eq!(e, "0", "{a}");
            }
            row += &format!(" | {e}");
        }
        println!("{row}");
    }
}

/// Pieces of a mesh joined through shared edges.
fn edge_pieces(t: &[[u32; 3]]) -> usize {
    let mut parent: Vec<usize> = (0..t.len()).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            x = p[x];
        }
        x
    }
    let mut by_edge = std::collections::HashMap::new();
    for (f, tri) in t.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            if let Some(&g) = by_edge.get(&(a.min(b), a.max(b))) {
                let (x, y) = (find(&mut parent, f), find(&mut parent, g));
                parent[x] = y;
            } else {
                by_edge.insert((a.min(b), a.max(b)), f);
            }
        }
    }
    (0..t.len()).filter(|&f| find(&mut parent, f) == f).count()
}

#[test]
fn keep_part_keeps_one_piece_of_about_half_and_crop_simplify_halves_the_crop() {
    // A sphere cut through its centre: two hemispheres, one kept.
    let (p, t) = common::icosphere(4);
    let a0 = attacks::surface_area(&p, &t);
    for seed in 0..4 {
        let (q, u) = Attack::KeepPart.apply(&p, &t, seed);
        let kept = attacks::surface_area(&q, &u) / a0;
        assert!((0.45..0.55).contains(&kept), "seed {seed}: {kept}");
        assert_eq!(edge_pieces(&u), 1);
        assert!(u.iter().flatten().all(|&i| (i as usize) < q.len()));
    }
    // The bunny has separate pieces after a cut; the largest is kept, and it is one piece.
    let (p, t) = load("bunny.obj");
    let (q, u) = Attack::KeepPart.apply(&p, &t, 7);
    assert_eq!(edge_pieces(&u), 1);
    assert!(u.len() < t.len() && u.len() > t.len() / 4);
    assert!(u.iter().flatten().all(|&i| (i as usize) < q.len()));
    let (cq, cu) = Attack::Crop(0.3).apply(&p, &t, 9);
    let (sq, su) = Attack::CropSimplify(0.3).apply(&p, &t, 9);
    assert!((su.len() as f64 / cu.len() as f64 - 0.5).abs() < 0.02);
    assert!(sq.len() < cq.len());
}
