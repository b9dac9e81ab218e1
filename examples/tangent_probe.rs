//! Issue 6 diagnosis: how much of the embedding's displacement is tangential (along the
//! surface, a pattern of the vertex sampling that remeshing and smoothing erase) and which way
//! the bits fail after simplification, smoothing and quantisation (0 read as 1: a sphere
//! relapsing to the patch's natural elongation; 1 read as 0).
//!
//! cargo run --release --example tangent_probe -- MESH.obj [spectral|decoupled] [SEEDS]
use spectralmark::eval::attacks::Attack;
use spectralmark::{Mesh, Method, Params};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (models, _) = tobj::load_obj(
        &a[1],
        &tobj::LoadOptions {
            triangulate: true,
            ..Default::default()
        },
    )
    .unwrap();
    let m0 = &models[0].mesh;
    let p: Vec<[f64; 3]> = m0
        .positions
        .chunks(3)
        .map(|c| [c[0] as f64, c[1] as f64, c[2] as f64])
        .collect();
    let t: Vec<[u32; 3]> = m0.indices.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    let method = if a.get(2).map(String::as_str) == Some("decoupled") {
        Method::Decoupled
    } else {
        Method::Spectral
    };
    let params = Params {
        method,
        ..Params::default()
    };
    let (_, thr, _) = params.bit_rule();
    let mesh = Mesh::new(&p, &t).unwrap();
    // area-weighted vertex normals of the original
    let mut nrm = vec![[0.0f64; 3]; p.len()];
    for f in &t {
        let (x, y, z) = (p[f[0] as usize], p[f[1] as usize], p[f[2] as usize]);
        let u = [y[0] - x[0], y[1] - x[1], y[2] - x[2]];
        let v = [z[0] - x[0], z[1] - x[1], z[2] - x[2]];
        let c = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        for &i in f {
            for k in 0..3 {
                nrm[i as usize][k] += c[k];
            }
        }
    }
    for n in &mut nrm {
        let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-300);
        for k in 0..3 {
            n[k] /= l;
        }
    }
    let seeds: u64 = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    for seed in 0..seeds {
        let key = format!("probe {seed}");
        let payload: Vec<bool> = (0..64).map(|i| (seed * 7 + i * 13) % 3 == 0).collect();
        let out = spectralmark::embed(&mesh, key.as_bytes(), &payload, &params).unwrap();
        let an = spectralmark::analyse(&mesh, &p, key.as_bytes(), &params).unwrap();
        // energy by raw bit of the marked carrier (ratio > T)
        let mut e = [[0.0f64; 2]; 2];
        for (j, &c) in an.carriers.iter().enumerate() {
            let b = (out.report.ratios[j] > thr) as usize;
            for &v in &an.segmentation.patches[c].vertices {
                let v = v as usize;
                let d = [
                    out.positions[v][0] - p[v][0],
                    out.positions[v][1] - p[v][1],
                    out.positions[v][2] - p[v][2],
                ];
                let dn = d[0] * nrm[v][0] + d[1] * nrm[v][1] + d[2] * nrm[v][2];
                let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                e[b][0] += dn * dn;
                e[b][1] += dd - dn * dn;
            }
        }
        // The mark with only its normal (or only its tangential) part of every vertex's move.
        for (name, keep_normal) in [("normal part only", true), ("tangential part only", false)] {
            let q: Vec<[f64; 3]> = (0..p.len())
                .map(|v| {
                    let d: [f64; 3] = std::array::from_fn(|k| out.positions[v][k] - p[v][k]);
                    let dn = d[0] * nrm[v][0] + d[1] * nrm[v][1] + d[2] * nrm[v][2];
                    std::array::from_fn(|k| {
                        let normal = dn * nrm[v][k];
                        p[v][k] + if keep_normal { normal } else { d[k] - normal }
                    })
                })
                .collect();
            let d = spectralmark::detect(&Mesh::new(&q, &t).unwrap(), key.as_bytes(), &params);
            let wrong = d.map(|d| d.bits.iter().zip(&payload).filter(|(a, b)| a != b).count());
            println!("  {name}: bit errors {wrong:?}");
        }
        let before =
            spectralmark::detect(&Mesh::new(&p, &t).unwrap(), key.as_bytes(), &params).unwrap();
        let unmarked_ones = before.ratios.iter().filter(|&&r| r > thr).count();
        println!(
            "seed {seed} {method:?}: unmarked carriers reading 1: {unmarked_ones}/64; tangential share of displacement energy: bit0 {:.2}, bit1 {:.2}; energy bit0/bit1 {:.2}",
            e[0][1] / (e[0][0] + e[0][1]),
            e[1][1] / (e[1][0] + e[1][1]),
            (e[0][0] + e[0][1]) / (e[1][0] + e[1][1])
        );
        for at in [
            Attack::Simplify(0.9),
            Attack::Simplify(0.7),
            Attack::Smooth {
                lambda: 0.1,
                iterations: 10,
            },
            Attack::Quantize(8),
        ] {
            let (q, u) = at.apply(&out.positions, &t, seed * 31 + 1);
            let d = spectralmark::detect(&Mesh::new(&q, &u).unwrap(), key.as_bytes(), &params);
            let Ok(d) = d else {
                println!("  {at}: {:?}", d.err());
                continue;
            };
            let (mut z1, mut o0) = (0, 0);
            for (j, &r) in d.ratios.iter().enumerate() {
                let was = out.report.ratios[j] > thr;
                if was && r <= thr {
                    o0 += 1;
                }
                if !was && r > thr {
                    z1 += 1;
                }
            }
            println!("  {at}: 0 read as 1: {z1}, 1 read as 0: {o0}");
        }
    }
}
