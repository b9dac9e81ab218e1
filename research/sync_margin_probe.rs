//! surface-sync at a margin: per mesh, margin and payload length, the MRMS and MSDM2 of SEEDS
//! keys' marks (`Params::for_payload`, the margin set), and "found / seeds" after noise 0.3 %,
//! 10 smoothing iterations, 8-bit quantisation, simplification to 50 %, crops of 10 / 30 / 50 %,
//! one part kept and a crop of 30 % simplified to half, read with the method named. The
//! default margin 3.3e-6 was chosen with it. Env WL: the wavelength. Copy to examples/ and run
//! as `sync_margin_probe MESH[,..] MARGIN[,..] L[,..] SEEDS [noattack]`.
use spectralmark::eval::attacks::{Attack, SMOOTH_LAMBDA};
use spectralmark::eval::metrics::mrms;
use spectralmark::eval::msdm2::msdm2;
use spectralmark::{Mesh, MethodParams, Params, Verdict, Method, detect, embed};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let meshes: Vec<&str> = args[1].split(',').collect();
    let margins: Vec<f64> = args[2].split(',').map(|s| s.parse().unwrap()).collect();
    let lens: Vec<usize> = args[3].split(',').map(|s| s.parse().unwrap()).collect();
    let seeds: u64 = args[4].parse().unwrap();
    let attacks_on = args.get(5).map(|s| s.as_str()) != Some("noattack");
    let all = [
        Attack::Noise(0.003), Attack::Smooth { lambda: SMOOTH_LAMBDA, iterations: 10 },
        Attack::Quantize(8), Attack::Simplify(0.5), Attack::Crop(0.1), Attack::Crop(0.3),
        Attack::Crop(0.5), Attack::KeepPart, Attack::CropSimplify(0.3),
    ];
    let attacks: Vec<Attack> = match std::env::var("ONLY") { Ok(o) => o.split(',').map(|i| all[i.parse::<usize>().unwrap()]).collect(), Err(_) => all.to_vec() };
    for m in &meshes {
        let f = spectralmark::formats::read(m).unwrap();
        let mesh = Mesh::new(&f.positions, &f.triangles).unwrap();
        for &margin in &margins {
            for &len in &lens {
                let (mut mr, mut ms) = (0.0, 0.0);
                let mut cells = vec![0usize; attacks.len()];
                for seed in 0..seeds {
                    let key = format!("key-{seed}");
                    let payload: Vec<bool> = (0..len).map(|i| ((i as u64 * 7 + seed * 13) ^ (i as u64 >> 2)) % 3 == 0).collect();
                    let mut p = Params::for_payload(Method::SurfaceSync, len);
                    if let MethodParams::SurfaceSync(s) = &mut p.method { s.margin = margin; if let Ok(w) = std::env::var("WL") { s.wavelength = w.parse().unwrap(); } if let Ok(w) = std::env::var("IT") { s.max_iterations = w.parse().unwrap(); } }
                    let e = embed(&mesh, key.as_bytes(), &payload, &p).unwrap();
                    mr += mrms(&f.positions, &f.triangles, &e.positions, &f.triangles) / seeds as f64;
                    let marked = Mesh::new(&e.positions, &f.triangles).unwrap();
                    ms += msdm2(&mesh, &marked).value / seeds as f64;
                    if !attacks_on { continue; }
                    for (i, a) in attacks.iter().enumerate() {
                        let (ap, at) = a.apply(&e.positions, &f.triangles, seed + std::env::var("SEED").map(|s| s.parse().unwrap()).unwrap_or(100));
                        let s = Mesh::new(&ap, &at).unwrap();
                        let d = if std::env::var("KO").is_ok() { spectralmark::detect_any(&s, key.as_bytes(), &Default::default()).unwrap().detection } else { detect(&s, key.as_bytes(), &p).unwrap() };
                        if d.verdict == Verdict::Found && d.payload() == payload.as_slice() { cells[i] += 1; }
                    }
                }
                let name = m.rsplit('/').next().unwrap();
                println!("{name} margin {margin:.2e} L {len}: MRMS {:.3}e-4 MSDM2 {:.3} | {}", mr * 1e4, ms,
                    attacks.iter().zip(&cells).map(|(a, c)| format!("{a}: {c}/{seeds}")).collect::<Vec<_>>().join(", "));
            }
        }
    }
}
