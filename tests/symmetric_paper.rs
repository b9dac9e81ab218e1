//! Issue 27 for the paper's method: mirror-symmetric objects read with check bits after mild
//! attacks. The measurements behind the fix are `paper_table` and `paper_patch_stability`
//! (ignored: minutes; run with `--ignored --nocapture`).

mod common;

use spectralmark::eval::{attacks, symmetric};
use spectralmark::{Mesh, Method, Params, frame, verdict};

type Solid = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// A shared mesh mirrored across the plane through its centre normal to its second axis.
fn mirrored(name: &str) -> Solid {
    let (p, t) = common::load(name);
    let f = frame(&Mesh::new(&p, &t).unwrap()).unwrap();
    symmetric::mirror_half(&p, &t, f.centre, f.axes[1])
}

/// Check bits of the measurement: 16, or `SM_CHECK` (32: the defaults' check).
fn check() -> usize {
    std::env::var("SM_CHECK")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(16)
}

/// The paper preset (N = 70, κ = 2), M = 64 of which `check()` check bits.
fn paper_with_check() -> Params {
    Params {
        bits: 64,
        check_bits: check(),
        ..Params::for_method(Method::Spectral)
    }
}

fn payload_of(k: u64) -> Vec<bool> {
    (0..64 - check() as u64)
        .map(|i| ((i as u64 * 13 + k * 7) % 11) < 5)
        .collect()
}

fn reads(m: &[[f64; 3]], t: &[[u32; 3]], k: u64) -> Vec<(&'static str, Vec<[f64; 3]>)> {
    vec![
        ("none", m.to_vec()),
        ("noise 0.1 %", attacks::noise(m, 0.001, k + 1)),
        ("quantisation 9 bits", attacks::quantize(m, 9)),
        (
            "smoothing 5 it",
            attacks::smooth(m, t, attacks::SMOOTH_LAMBDA, 5),
        ),
    ]
}

/// Wrong carried bits of each read of each key: (key, read, wrong, found).
fn wrong_bits(solid: &Solid, keys: u64) -> Vec<(u64, &'static str, usize, bool)> {
    let (p, t) = solid;
    let mesh = Mesh::new(p, t).unwrap();
    let params = paper_with_check();
    let mut out = Vec::new();
    for k in 0..keys {
        let key = format!("sym-{k}");
        let payload = payload_of(k);
        let mut carried = payload.clone();
        carried.extend(verdict::check_value(&payload, check()));
        let m = match spectralmark::embed(&mesh, key.as_bytes(), &payload, &params) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("key {k}: embed refused: {e}");
                for name in ["none", "noise", "quant", "smooth"] {
                    out.push((k, name, 64, false));
                }
                continue;
            }
        };
        for (name, q) in reads(&m.positions, t, k) {
            let d =
                spectralmark::detect(&Mesh::new(&q, t).unwrap(), key.as_bytes(), &params).unwrap();
            let wrong = d.bits.iter().zip(&carried).filter(|(a, b)| a != b).count();
            out.push((k, name, wrong, d.verdict == spectralmark::Verdict::Found));
        }
    }
    out
}

#[test]
#[ignore]
fn paper_table() {
    let keys: u64 = std::env::var("SM_KEYS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let names = std::env::var("SM_MESHES")
        .unwrap_or_else(|_| "bunny,horse,rocker-arm,homer,fandisk".into());
    for name in names.split(',') {
        let solid = if std::env::var("SM_PLAIN").is_ok() {
            common::load(&format!("{name}.obj"))
        } else {
            mirrored(&format!("{name}.obj"))
        };
        let f = frame(&Mesh::new(&solid.0, &solid.1).unwrap()).unwrap();
        let w = wrong_bits(&solid, keys);
        let bad = w.iter().filter(|r| r.2 > 2).count();
        let found = w.iter().filter(|r| r.3).count();
        let detail: Vec<String> = w
            .iter()
            .filter(|r| r.2 > 2)
            .map(|r| format!("k{} {} {}", r.0, r.1, r.2))
            .collect();
        eprintln!(
            "TABLE {name}: {bad}/{} reads > 2 wrong, {found} found; skew {:?}; {}",
            w.len(),
            f.skew,
            detail.join(", ")
        );
    }
}

fn to_local(f: &spectralmark::Frame, p: [f64; 3]) -> [f64; 3] {
    let d = [p[0] - f.centre[0], p[1] - f.centre[1], p[2] - f.centre[2]];
    f.axes.map(|a| a[0] * d[0] + a[1] * d[1] + a[2] * d[2])
}

/// Per-carrier stability between the marked mesh and an attacked copy, where both frames
/// agree in sign (the rule's frame is then the right one for both): the share of each
/// carrier's vertices kept, and how many of the vertices that changed patch lie near the
/// mirror plane.
#[test]
#[ignore]
fn paper_patch_stability() {
    let name = std::env::var("SM_MESH").unwrap_or_else(|_| "bunny".into());
    let (p, t) = mirrored(&format!("{name}.obj"));
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = paper_with_check();
    for k in 0..3u64 {
        let key = format!("sym-{k}");
        let m = spectralmark::embed(&mesh, key.as_bytes(), &payload_of(k), &params).unwrap();
        let a0 = spectralmark::analyse(&mesh, &m.positions, key.as_bytes(), &params).unwrap();
        let d0 = spectralmark::detect(
            &Mesh::new(&m.positions, &t).unwrap(),
            key.as_bytes(),
            &params,
        )
        .unwrap();
        let yr = {
            let ys: Vec<f64> = m
                .positions
                .iter()
                .map(|&q| to_local(&a0.frame, q)[1])
                .collect();
            ys.iter().cloned().fold(f64::MIN, f64::max)
                - ys.iter().cloned().fold(f64::MAX, f64::min)
        };
        for (name, q) in reads(&m.positions, &t, k).into_iter().skip(1) {
            let am = Mesh::new(&q, &t).unwrap();
            let a1 = spectralmark::analyse(&am, &q, key.as_bytes(), &params).unwrap();
            let same = (0..2).all(|i| {
                let d: f64 = (0..3)
                    .map(|c| a0.frame.axes[i][c] * a1.frame.axes[i][c])
                    .sum();
                d > 0.0
            });
            if !same {
                eprintln!("key {k} {name}: frame flipped, skipped");
                continue;
            }
            let d1 = spectralmark::detect(&am, key.as_bytes(), &params).unwrap();
            let layers = |a: &spectralmark::Analysis| -> String {
                (0..2)
                    .map(|l| {
                        let ps: Vec<_> = a
                            .segmentation
                            .patches
                            .iter()
                            .filter(|p| p.layer == l)
                            .collect();
                        let last = ps.last().unwrap();
                        format!(
                            "L{l}: {} patches, {} usable, last {:.3} A_p n{}",
                            ps.len(),
                            ps.iter().filter(|p| p.usable).count(),
                            last.swept_area / a.segmentation.target_area,
                            last.vertices.len()
                        )
                    })
                    .collect::<Vec<_>>()
                    .join("; ")
            };
            eprintln!("  marked   {}", layers(&a0));
            eprintln!("  attacked {}", layers(&a1));
            let (mut changed, mut near) = (0usize, 0usize);
            for v in 0..q.len() {
                if a0.segmentation.labels[v] != a1.segmentation.labels[v] {
                    changed += 1;
                    if to_local(&a0.frame, m.positions[v])[1].abs() < 1e-3 * yr {
                        near += 1;
                    }
                }
            }
            let mut kept = Vec::new();
            let mut flips = 0;
            for (j, (&c0, &c1)) in a0.carriers.iter().zip(&a1.carriers).enumerate() {
                let (s0, s1) = (
                    &a0.segmentation.patches[c0].vertices,
                    &a1.segmentation.patches[c1].vertices,
                );
                let inter = s0.iter().filter(|v| s1.binary_search(v).is_ok()).count();
                let frac = inter as f64 / s0.len().max(s1.len()) as f64;
                let (r0, r1) = (d0.ratios[j], d1.ratios[j]);
                let flip = (r0 > 2.25) != (r1 > 2.25);
                flips += flip as usize;
                if flip || frac < 0.98 {
                    kept.push(format!(
                        "b{j} L{} #{} n{}->{} kept {:.3} r {:.2}->{:.2}{}",
                        a0.segmentation.patches[c0].layer,
                        a0.segmentation.patches[c0].index_in_layer,
                        s0.len(),
                        s1.len(),
                        frac,
                        r0,
                        r1,
                        if flip { " FLIP" } else { "" }
                    ));
                }
            }
            eprintln!(
                "key {k} {name}: {flips} bits flipped; {changed} vertices changed patch, {near} within 0.1 % of the plane; A_t {:?}",
                a1.segmentation.trimmed_area
            );
            for s in kept {
                eprintln!("    {s}");
            }
        }
    }
}
