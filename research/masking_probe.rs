//! Issue 22 probe: the surface method with and without perceptual masking.
//! Not built here: copy it to examples/ on a tree with `eval::msdm2` (branch msdm2), then
//! MSDM2=1 cargo run --release --example masking_probe -- GAMMAS SEEDS MESH...
//! (without MSDM2 set, the MSDM2 column reads 0). The numbers of `MASKING_EXPONENT`'s
//! comment: `MSDM2=1 masking_probe 0,1.5 4 data/meshes/{bunny,horse,rocker-arm,homer,fandisk}.obj`
//! (run with the metric's commit d3d8e24 included through a module path).
//! GAMMAS comma-separated masking exponents (0 = off). Prints per mesh and gamma: MRMS,
//! RMS displacement overall and in the smoothest 20 % / 10 % of vertices (by the
//! roughness of the original, `surface::roughness` at the defaults), the masked energy
//! Σ m |d|² / (ρ/ρ̃) over Σ m |d|², and BER after the bench attacks.
use spectralmark::eval::msdm2;
use spectralmark::eval::attacks::Attack;
use spectralmark::eval::metrics;
use spectralmark::methods::surface::roughness;
use spectralmark::{Mesh, Params, SurfaceParams, detect, embed};

fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let gammas: Vec<f64> = args[1].split(',').map(|g| g.parse().unwrap()).collect();
    let seeds: u64 = args[2].parse().unwrap();
    let attacks = [
        Attack::Noise(0.005),
        Attack::Smooth {
            lambda: 0.1,
            iterations: 10,
        },
        Attack::Smooth {
            lambda: 0.1,
            iterations: 30,
        },
        Attack::Quantize(8),
        Attack::Simplify(0.1),
    ];
    for path in &args[3..] {
        let (p, t) = spectralmark::formats::read(path)
            .map(|m| (m.positions, m.triangles))
            .unwrap();
        let mesh = Mesh::new(&p, &t).unwrap();
        let rho = roughness(&mesh, &SurfaceParams::default()).unwrap();
        // Vertex areas (one third of the adjacent faces').
        let mut mass = vec![0.0; p.len()];
        for f in &t {
            let [a, b, c] = f.map(|i| p[i as usize]);
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let x = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            let ar = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt() / 6.0;
            for &i in f {
                mass[i as usize] += ar;
            }
        }
        let mut order: Vec<usize> = (0..p.len()).filter(|&v| mass[v] > 0.0).collect();
        order.sort_by(|&a, &b| rho[a].total_cmp(&rho[b]).then(a.cmp(&b)));
        let median = rho[order[order.len() / 2]];
        let smooth20 = &order[..order.len() / 5];
        let smooth10 = &order[..order.len() / 10];
        let diag = {
            let (lo, hi) = spectralmark::eval::attacks::bounding_box(&p);
            ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt()
        };
        for &g in &gammas {
            let mut params = Params::surface();
            params.as_surface_mut().unwrap().masking = g;
            let mut msd = 0.0;
            let (mut mrms, mut all, mut s20, mut s10, mut masked) = (0.0, 0.0, 0.0, 0.0, 0.0);
            let mut errs = vec![0usize; attacks.len() + 1];
            let mut total_bits = 0;
            for seed in 0..seeds {
                let key = format!("masking probe {seed}");
                let payload: Vec<bool> = (0..params.bits)
                    .map(|i| splitmix(seed * 1000 + i as u64) & 1 == 1)
                    .collect();
                let out = embed(&mesh, key.as_bytes(), &payload, &params).unwrap();
                mrms += metrics::distortion(&p, &t, &out.positions, &t).mrms;
                let d2: Vec<f64> = p
                    .iter()
                    .zip(&out.positions)
                    .map(|(a, b)| (0..3).map(|k| (b[k] - a[k]).powi(2)).sum())
                    .collect();
                let rms = |vs: &[usize]| {
                    let (n, m): (f64, f64) = vs
                        .iter()
                        .fold((0.0, 0.0), |(n, m), &v| (n + mass[v] * d2[v], m + mass[v]));
                    (n / m).sqrt() / diag
                };
                all += rms(&order);
                s20 += rms(smooth20);
                s10 += rms(smooth10);
                let (num, den) = order.iter().fold((0.0, 0.0), |(n, d), &v| {
                    (
                        n + mass[v] * d2[v] / (rho[v] / median).max(1e-3),
                        d + mass[v] * d2[v],
                    )
                });
                masked += num / den;
                let marked = Mesh::new(&out.positions, &t).unwrap();
                if std::env::var("MSDM2").is_ok() {
                    msd += msdm2::msdm2_value(&mesh, &marked);
                    let lm = msdm2::local_map(&mesh, &marked);
                    let n5 = order.len() / 5;
                    let part = |vs: &[usize]| {
                        (vs.iter()
                            .map(|&v| lm[v].powi(3))
                            .filter(|x| x.is_finite())
                            .sum::<f64>()
                            / vs.len() as f64)
                            .cbrt()
                    };
                    println!(
                        "  lmsdm by roughness quintile: {:.4} {:.4} {:.4} {:.4} {:.4}",
                        part(&order[..n5]),
                        part(&order[n5..2 * n5]),
                        part(&order[2 * n5..3 * n5]),
                        part(&order[3 * n5..4 * n5]),
                        part(&order[4 * n5..])
                    );
                }
                let e0 = detect(&marked, key.as_bytes(), &params).unwrap();
                let count = |b: &[bool]| b.iter().zip(&payload).filter(|(x, y)| x != y).count();
                errs[0] += count(&e0.bits);
                for (i, a) in attacks.iter().enumerate() {
                    let (q, u) = a.apply(&out.positions, &t, splitmix(seed ^ (i as u64) << 32));
                    let e = Mesh::new(&q, &u)
                        .ok()
                        .and_then(|m| detect(&m, key.as_bytes(), &params).ok())
                        .map_or(params.bits / 2, |d| count(&d.bits));
                    errs[i + 1] += e;
                }
                total_bits += params.bits;
            }
            let n = seeds as f64;
            let ber: Vec<String> = errs
                .iter()
                .map(|&e| format!("{:.3}", e as f64 / total_bits as f64))
                .collect();
            println!(
                "{path} gamma {g}: MSDM2 {:.4} MRMS {:.3}e-4 rms_all {:.3}e-4 smooth20 {:.3}e-4 smooth10 {:.3}e-4 masked_energy {:.3} | BER none/noise0.5/smooth10/smooth30/quant8/simpl10 {}",
                msd / n,
                mrms / n * 1e4,
                all / n * 1e4,
                s20 / n * 1e4,
                s10 / n * 1e4,
                masked / n,
                ber.join(" ")
            );
        }
    }
}
