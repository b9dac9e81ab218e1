//! Meshes as content tools make them: open, multi-part, inside-out parts, non-manifold,
//! duplicated vertices, degenerate faces, flat. Each either works or is refused clearly.
mod common;
use common::{Rng, apply, ellipsoid, load, merge, roughen, similarity_and_shuffle};
use spectralmark::{
    Error, Mesh, MomentBasis, Params, SpectralParams, detect, embed, frame, volume_moments,
};

type M = (Vec<[f64; 3]>, Vec<[u32; 3]>);

fn errors(a: &[bool], b: &[bool]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}

/// Embeds, detects blindly, and detects again after a similarity transform and re-ordering.
fn round_trip(name: &str, m: &M, params: &Params, seed: u64) -> Result<(), Error> {
    let mesh = Mesh::new(&m.0, &m.1)?;
    let mut rng = Rng(seed);
    let payload = rng.bits(params.bits);
    let out = embed(&mesh, name.as_bytes(), &payload, params)?;
    let marked = Mesh::new(&out.positions, &m.1).unwrap();
    let d = detect(&marked, name.as_bytes(), params).unwrap();
    assert_eq!(errors(&d.bits, &payload), 0, "{name}: blind detection");
    let (q, u) = similarity_and_shuffle(&mut rng, &out.positions, &m.1);
    let d2 = detect(&Mesh::new(&q, &u).unwrap(), name.as_bytes(), params).unwrap();
    assert_eq!(
        errors(&d2.bits, &payload),
        0,
        "{name}: after similarity + re-ordering"
    );
    println!(
        "{name}: 0 bit errors, margin {:.3}, {} rounds",
        out.report.min_margin, out.report.iterations
    );
    Ok(())
}

#[test]
fn open_bunny_has_an_origin_free_frame_and_round_trips() {
    let (p, t) = load("bunny-open.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    assert_eq!(mesh.topology().boundary_loops, 5, "{:?}", mesh.topology());
    let (m, f) = (volume_moments(&mesh).unwrap(), frame(&mesh).unwrap());
    assert_eq!(m.basis, MomentBasis::Volume);
    let mut rng = Rng(21);
    for _ in 0..3 {
        let (r, s, tr) = (
            rng.rotation(),
            0.3 + 3.0 * rng.uniform(),
            [rng.normal(), rng.normal(), rng.normal()],
        );
        let q: Vec<[f64; 3]> = p.iter().map(|&v| apply(&r, s, tr, v)).collect();
        let moved = Mesh::new(&q, &t).unwrap();
        let (m2, f2) = (volume_moments(&moved).unwrap(), frame(&moved).unwrap());
        assert!(
            (m2.volume - s.powi(3) * m.volume).abs() < 1e-9 * m2.volume,
            "volume"
        );
        let c = apply(&r, s, tr, m.centre);
        let size = s * 0.15;
        for k in 0..3 {
            assert!((m2.centre[k] - c[k]).abs() < 1e-9 * size, "centre");
        }
        let scale = s.powi(5) * m.second[0][0].abs().max(m.second[1][1]).max(m.second[2][2]);
        for i in 0..3 {
            for j in 0..3 {
                let want: f64 = (0..3)
                    .map(|a| {
                        (0..3)
                            .map(|b| r[i][a] * m.second[a][b] * r[j][b])
                            .sum::<f64>()
                    })
                    .sum::<f64>()
                    * s.powi(5);
                assert!(
                    (m2.second[i][j] - want).abs() < 1e-9 * scale,
                    "second[{i}][{j}]"
                );
            }
        }
        for i in 0..3 {
            let rotated: Vec<f64> = (0..3)
                .map(|k| (0..3).map(|j| r[k][j] * f.axes[i][j]).sum())
                .collect();
            let cos: f64 = (0..3).map(|k| rotated[k] * f2.axes[i][k]).sum();
            assert!(cos > 1.0 - 1e-9, "axis {i}: {cos}");
        }
    }
    round_trip("bunny-open", &(p, t), &Params::default(), 5).unwrap();
}

fn three_parts(flip_one: bool) -> M {
    let mut m = load("spot.obj");
    let mut cow = load("cow.obj");
    for v in &mut cow.0 {
        v[0] += 3.0;
    }
    let mut ball = ellipsoid(0.8, 0.5, 0.6, 40, 80);
    for v in &mut ball.0 {
        v[1] += 2.5;
    }
    roughen(&mut ball.0, 0.004, 9);
    if flip_one {
        for t in &mut cow.1 {
            t.swap(1, 2);
        }
    }
    merge(&mut m, &cow);
    merge(&mut m, &ball);
    m
}

#[test]
fn three_disjoint_parts_round_trip_even_with_one_inside_out() {
    let a = three_parts(false);
    let b = three_parts(true);
    let (ma, mb) = (
        Mesh::new(&a.0, &a.1).unwrap(),
        Mesh::new(&b.0, &b.1).unwrap(),
    );
    assert_eq!(ma.topology().parts, 3);
    let (va, vb) = (volume_moments(&ma).unwrap(), volume_moments(&mb).unwrap());
    assert!(
        (va.volume - vb.volume).abs() < 1e-12 * va.volume,
        "an inside-out part counts as outward"
    );
    let (fa, fb) = (frame(&ma).unwrap(), frame(&mb).unwrap());
    for i in 0..3 {
        let cos: f64 = (0..3).map(|k| fa.axes[i][k] * fb.axes[i][k]).sum();
        assert!(cos > 1.0 - 1e-12, "axis {i}: {cos}");
    }
    let params = Params {
        bits: 32,
        method: SpectralParams {
            patches: 40,
            ..SpectralParams::default()
        }
        .into(),
        ..Params::default()
    };
    round_trip("three parts", &a, &params, 1).unwrap();
    round_trip("three parts, one inside out", &b, &params, 2).unwrap();
}

/// A (n x n) grid over [0,1]^2 with heights from `h`.
fn grid(n: usize, h: impl Fn(f64, f64) -> f64) -> M {
    let mut p = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (i as f64 / (n - 1) as f64, j as f64 / (n - 1) as f64 * 0.7);
            p.push([x, y, h(x, y)]);
        }
    }
    let mut t = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = (j * n + i) as u32;
            let n = n as u32;
            t.push([a, a + 1, a + n + 1]);
            t.push([a, a + n + 1, a + n]);
        }
    }
    (p, t)
}

#[test]
fn flat_and_bumped_grids_work_or_are_refused_clearly() {
    let flat = grid(245, |_, _| 0.0);
    assert!(flat.0.len() >= 60_000);
    let bumped = grid(245, |x, y| {
        0.01 * (9.0 * x).sin() * (7.0 * y).cos() + 0.002 * (53.0 * x * y).sin()
    });
    for (name, m) in [("flat grid", &flat), ("bumped grid", &bumped)] {
        let mesh = Mesh::new(&m.0, &m.1).unwrap();
        if name == "flat grid" {
            assert_eq!(frame(&mesh).unwrap().basis, MomentBasis::Surface);
        }
        match round_trip(name, m, &Params::default(), 3) {
            Ok(()) => {}
            Err(e @ Error::Unstable { .. }) => println!("{name}: refused: {e}"),
            Err(e) => panic!("{name}: unexpected error {e}"),
        }
    }
}

#[test]
fn duplicate_vertices_are_welded_and_move_together() {
    // Every face gets its own three vertices, as an STL or a per-face-normal export has.
    let (p, t) = load("rocker-arm.obj");
    let q: Vec<[f64; 3]> = t.iter().flat_map(|f| f.map(|i| p[i as usize])).collect();
    let u: Vec<[u32; 3]> = (0..t.len() as u32)
        .map(|f| [3 * f, 3 * f + 1, 3 * f + 2])
        .collect();
    let mesh = Mesh::new(&q, &u).unwrap();
    assert_eq!(mesh.topology().welded_duplicates, q.len() - p.len());
    assert_eq!(
        mesh.topology().boundary_loops,
        0,
        "welded, the surface is closed again"
    );
    let params = Params::default();
    let payload = Rng(4).bits(64);
    let out = embed(&mesh, b"split", &payload, &params).unwrap();
    // Coincident copies stay coincident: no cracks.
    for f in 0..t.len() {
        for k in 0..3 {
            let orig = t[f][k] as usize;
            let first = t.iter().position(|g| g.contains(&(orig as u32))).unwrap();
            let kk = t[first].iter().position(|&i| i as usize == orig).unwrap();
            assert_eq!(out.positions[3 * f + k], out.positions[3 * first + kk]);
        }
    }
    let d = detect(&Mesh::new(&out.positions, &u).unwrap(), b"split", &params).unwrap();
    assert_eq!(errors(&d.bits, &payload), 0);
    // The same watermark reads from the indexed mesh rebuilt from the split one.
    let rebuilt: Vec<[f64; 3]> = (0..p.len())
        .map(|v| {
            let f = t.iter().position(|g| g.contains(&(v as u32))).unwrap();
            out.positions[3 * f + t[f].iter().position(|&i| i as usize == v).unwrap()]
        })
        .collect();
    let d2 = detect(&Mesh::new(&rebuilt, &t).unwrap(), b"split", &params).unwrap();
    assert_eq!(errors(&d2.bits, &payload), 0);
}

#[test]
fn degenerate_faces_and_isolated_vertices_change_nothing() {
    let (mut p, mut t) = load("rocker-arm.obj");
    let n = p.len() as u32;
    t.extend([[0, 0, 1], [5, 6, 6], [7, 7, 7]]);
    p.push([1e3, 1e3, 1e3]); // isolated and far away
    t.push([n - 3, n - 2, n - 3]);
    let mesh = Mesh::new(&p, &t).unwrap();
    let topo = mesh.topology();
    assert_eq!((topo.isolated_vertices, topo.degenerate_faces), (1, 4));
    let params = Params::default();
    let payload = Rng(6).bits(64);
    let out = embed(&mesh, b"degenerate", &payload, &params).unwrap();
    assert_eq!(
        out.positions[n as usize], p[n as usize],
        "isolated vertices never move"
    );
    assert!(
        out.positions
            .iter()
            .all(|v| v.iter().all(|c| c.is_finite()))
    );
    let d = detect(
        &Mesh::new(&out.positions, &t).unwrap(),
        b"degenerate",
        &params,
    )
    .unwrap();
    assert_eq!(errors(&d.bits, &payload), 0);
}

/// A closed, bumpy box [x0, x0+1] x [y0, y0+1] x [0, 1] with `n` x `n` quads per face; grid
/// points on the box edges are exact so that two boxes can share an edge.
fn bumpy_box(n: usize, x0: f64, y0: f64, seed: u64) -> M {
    let mut p: Vec<[f64; 3]> = Vec::new();
    let mut t = Vec::new();
    let mut rng = Rng(seed);
    let mut index = std::collections::HashMap::new();
    let faces: [([f64; 3], [f64; 3], [f64; 3]); 6] = [
        ([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),
        ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
    ];
    for (o, u, v) in faces {
        let mut id = vec![0u32; (n + 1) * (n + 1)];
        for j in 0..=n {
            for i in 0..=n {
                let (a, b) = (i as f64 / n as f64, j as f64 / n as f64);
                let q = [
                    o[0] + a * u[0] + b * v[0],
                    o[1] + a * u[1] + b * v[1],
                    o[2] + a * u[2] + b * v[2],
                ];
                let key = q.map(|c| (c * n as f64).round() as i64);
                id[j * (n + 1) + i] = *index.entry(key).or_insert_with(|| {
                    p.push([q[0] + x0, q[1] + y0, q[2]]);
                    (p.len() - 1) as u32
                });
            }
        }
        for j in 0..n {
            for i in 0..n {
                let a = id[j * (n + 1) + i];
                let b = id[j * (n + 1) + i + 1];
                let c = id[(j + 1) * (n + 1) + i + 1];
                let d = id[(j + 1) * (n + 1) + i];
                t.push([a, b, c]);
                t.push([a, c, d]);
            }
        }
    }
    // Bumps everywhere but on the box's edges (kept exact for sharing).
    let on_edge = |q: &[f64; 3]| {
        let e = |c: f64| (c - c.round()).abs() < 1e-12;
        [e(q[0] - x0), e(q[1] - y0), e(q[2])]
            .iter()
            .filter(|b| **b)
            .count()
            >= 2
    };
    for q in p.iter_mut() {
        if !on_edge(q) {
            for c in q.iter_mut() {
                *c += 0.004 * (2.0 * rng.uniform() - 1.0);
            }
        }
    }
    (p, t)
}

#[test]
fn non_manifold_edge_and_bow_tie_vertex_are_handled() {
    // Two boxes sharing the edge x = y = 1: four faces meet there after welding.
    let mut two = bumpy_box(40, 0.0, 0.0, 1);
    merge(&mut two, &bumpy_box(40, 1.0, 1.0, 2));
    let mesh = Mesh::new(&two.0, &two.1).unwrap();
    let topo = mesh.topology();
    assert_eq!(topo.non_manifold_edges, 40, "{topo:?}");
    assert_eq!(topo.parts, 1);
    let params = Params::default();
    match round_trip("boxes sharing an edge", &two, &params, 7) {
        Ok(()) => {}
        Err(e @ Error::Unstable { .. }) => println!("boxes sharing an edge: refused: {e}"),
        Err(e) => panic!("unexpected {e}"),
    }
    // Two balls touching at one vertex (north pole of one = south pole of the other).
    let mut a = ellipsoid(1.0, 0.7, 0.5, 50, 100);
    roughen(&mut a.0, 0.002, 3);
    let pole = a.0[0];
    let mut b = ellipsoid(0.6, 0.9, 0.5, 50, 100);
    roughen(&mut b.0, 0.002, 4);
    let south = *b.0.last().unwrap();
    for v in &mut b.0 {
        for k in 0..3 {
            *v = {
                let mut w = *v;
                w[k] += pole[k] - south[k];
                w
            };
        }
    }
    *b.0.last_mut().unwrap() = pole;
    merge(&mut a, &b);
    let bow = Mesh::new(&a.0, &a.1).unwrap();
    assert_eq!(bow.topology().welded_duplicates, 1);
    assert_eq!(bow.topology().parts, 1, "joined at the bow-tie vertex");
    round_trip("bow-tie", &a, &params, 8).unwrap();
}
