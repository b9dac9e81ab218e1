//! Quick parameter probe for the decoupled method (issue 6): embeds random payloads into one
//! mesh and prints MRMS and the bit error rate after a few attacks.
//!
//! cargo run --release --example decoupled_probe -- MESH.obj [METHOD] [K] [T] [BAND] [SEEDS]

use spectralmark::eval::attacks::{Attack, SMOOTH_LAMBDA};
use spectralmark::eval::metrics;
use spectralmark::{Mesh, Method, Params};

fn load(path: &str) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let (models, _) = tobj::load_obj(
        path,
        &tobj::LoadOptions {
            triangulate: true,
            ..Default::default()
        },
    )
    .expect("load");
    let (mut p, mut t) = (Vec::new(), Vec::new());
    for m in models {
        let base = p.len() as u32;
        p.extend(
            m.mesh
                .positions
                .chunks(3)
                .map(|c| [c[0] as f64, c[1] as f64, c[2] as f64]),
        );
        t.extend(
            m.mesh
                .indices
                .chunks(3)
                .map(|c| [base + c[0], base + c[1], base + c[2]]),
        );
    }
    (p, t)
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (p, t) = load(&a[1]);
    let method = match a.get(2).map(String::as_str) {
        Some("spectral") => Method::Spectral,
        Some("cho-mean") => Method::ChoMean,
        Some("surface") => Method::Surface,
        _ => Method::Decoupled,
    };
    let mut params = Params {
        method,
        ..Params::default()
    };
    let arg = |i: usize, d: f64| a.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    params.decoupled_strength = arg(3, params.decoupled_strength);
    params.decoupled_threshold = arg(4, params.decoupled_threshold);
    params.decoupled_high_band = arg(5, params.decoupled_high_band);
    if method == Method::Surface {
        // K T BAND are the surface method's margin, wavelength and filter.
        params.surface_margin = arg(3, params.surface_margin);
        params.surface_wavelength = arg(4, params.surface_wavelength);
        params.surface_filter = arg(5, params.surface_filter);
    }
    let seeds = arg(6, 1.0) as u64;
    if let Some(it) = std::env::var("SM_ITER").ok().and_then(|s| s.parse().ok()) {
        params.max_iterations = it;
    }
    let attacks = [
        Attack::Smooth {
            lambda: SMOOTH_LAMBDA,
            iterations: 5,
        },
        Attack::Smooth {
            lambda: SMOOTH_LAMBDA,
            iterations: 10,
        },
        Attack::Smooth {
            lambda: SMOOTH_LAMBDA,
            iterations: 30,
        },
        Attack::Noise(0.003),
        Attack::Noise(0.005),
        Attack::Quantize(8),
        Attack::Quantize(7),
        Attack::Simplify(0.7),
        Attack::Simplify(0.3),
    ];
    let mesh = Mesh::new(&p, &t).unwrap();
    let mut errs = vec![0usize; attacks.len()];
    // Errors on carried ones read as zeros, and zeros read as ones.
    let mut kinds = vec![(0usize, 0usize); attacks.len()];
    let (_, t_rule, _) = params.bit_rule();
    let mut mrms = 0.0;
    for seed in 0..seeds {
        let key = format!("probe {seed}");
        let payload: Vec<bool> = (0..64).map(|i| (seed * 7 + i * 13) % 3 == 0).collect();
        let out = match spectralmark::embed(&mesh, key.as_bytes(), &payload, &params) {
            Ok(o) => o,
            Err(e) => {
                println!("seed {seed}: {e}");
                continue;
            }
        };
        mrms += metrics::distortion(&p, &t, &out.positions, &t).mrms / seeds as f64;
        for (i, at) in attacks.iter().enumerate() {
            let (q, u) = at.apply(&out.positions, &t, seed * 31 + i as u64);
            let d = Mesh::new(&q, &u)
                .ok()
                .and_then(|m| spectralmark::detect(&m, key.as_bytes(), &params).ok());
            let Some(d) = d else {
                errs[i] += 32;
                continue;
            };
            for (j, (x, y)) in d.bits.iter().zip(&payload).enumerate() {
                if x != y {
                    errs[i] += 1;
                    if out.report.ratios.get(j).is_some_and(|&r| r > t_rule) {
                        kinds[i].0 += 1;
                    } else {
                        kinds[i].1 += 1;
                    }
                }
            }
        }
    }
    print!(
        "{:?} K={} T={} band={} MRMS={:.3}e-4",
        method,
        params.decoupled_strength,
        params.decoupled_threshold,
        params.decoupled_high_band,
        mrms * 1e4
    );
    for ((at, e), k) in attacks.iter().zip(&errs).zip(&kinds) {
        print!(
            " | {at}: {:.3} ({}/{})",
            *e as f64 / (64 * seeds) as f64,
            k.0,
            k.1
        );
    }
    println!();
}
