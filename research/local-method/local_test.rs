//! The local method (issue 23): the payload read from the whole mesh and from a cropped copy,
//! a wrong key not found, and deterministic output.
mod common;
use common::load;
use spectralmark::eval::attacks::{Attack, crop};
use spectralmark::eval::metrics;
use spectralmark::{Mesh, Method, Params, Verdict, detect, embed};

fn errors(a: &[bool], b: &[bool]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}

fn payload(seed: u64) -> Vec<bool> {
    (0..64)
        .map(|i| (seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (i % 60)) & 1 == 1 || i % 7 == 0)
        .collect()
}

/// Research probe (not a test): BER, verdict, MRMS and times on the three bench meshes, 3 seeds,
/// after cropping and the other attacks. `cargo test --release --test local probe -- --ignored
/// --nocapture`.
#[test]
#[ignore]
fn probe() {
    let meshes: Vec<String> = std::env::var("LOCAL_MESHES")
        .unwrap_or("bunny.obj,horse.obj,rocker-arm.obj".into())
        .split(',')
        .map(String::from)
        .collect();
    let seeds: u64 = std::env::var("LOCAL_SEEDS").map_or(3, |s| s.parse().unwrap());
    let method = std::env::var("LOCAL_METHOD").unwrap_or("local".into());
    let mut params = Params::for_payload(Method::from_name(&method).unwrap(), 64);
    if let spectralmark::MethodParams::Local(l) = &mut params.method {
        let env = |k: &str, v: &mut f64| {
            if let Ok(x) = std::env::var(k) {
                *v = x.parse().unwrap();
            }
        };
        env("LOCAL_BW", &mut l.bandwidth);
        env("LOCAL_R", &mut l.radius);
        env("LOCAL_WL", &mut l.wavelength);
        env("LOCAL_MARGIN", &mut l.margin);
        env("LOCAL_MAXSCALE", &mut l.max_scale);
        println!("{l:?}");
    }
    let all: Vec<Attack> = vec![
        Attack::Crop(0.1),
        Attack::Crop(0.3),
        Attack::Crop(0.5),
        Attack::Noise(0.003),
        Attack::Smooth {
            lambda: 0.1,
            iterations: 10,
        },
        Attack::Quantize(8),
        Attack::Simplify(0.5),
        Attack::Similarity,
        Attack::Subdivide,
    ];
    let n: usize = std::env::var("LOCAL_ATTACKS").map_or(all.len(), |s| s.parse().unwrap());
    let attacks = &all[..n];
    for name in &meshes {
        let (p, t) = load(name);
        let mesh = Mesh::new(&p, &t).unwrap();
        for seed in 0..seeds {
            let key = format!("local probe {seed}");
            let bits = payload(seed);
            let t0 = std::time::Instant::now();
            let out = match embed(&mesh, key.as_bytes(), &bits, &params) {
                Ok(o) => o,
                Err(e) => {
                    println!("{name} seed {seed}: embed failed: {e}");
                    continue;
                }
            };
            let te = t0.elapsed().as_secs_f64();
            let d = metrics::distortion(&p, &t, &out.positions, &t);
            let marked = Mesh::new(&out.positions, &t).unwrap();
            let t1 = std::time::Instant::now();
            let own = detect(&marked, key.as_bytes(), &params).unwrap();
            let td = t1.elapsed().as_secs_f64();
            let mut line = format!(
                "{name} s{seed} mrms {:.2e} regions {} embed {te:.2}s detect {td:.2}s | none {} {}",
                d.mrms,
                out.report.patches_used / params.bits,
                errors(own.payload(), &bits),
                own.verdict == Verdict::Found
            );
            for (i, a) in attacks.iter().enumerate() {
                let (q, u) = a.apply(&out.positions, &t, seed * 31 + i as u64);
                let r = Mesh::new(&q, &u)
                    .ok()
                    .and_then(|m| detect(&m, key.as_bytes(), &params).ok());
                match r {
                    Some(r) => {
                        let e = errors(&r.bits[..64], &bits);
                        line += &format!(
                            " | {} {e} {}",
                            a.family().chars().take(5).collect::<String>(),
                            if r.verdict == Verdict::Found {
                                "F"
                            } else {
                                "-"
                            }
                        )
                    }
                    None => line += " | err",
                }
            }
            println!("{line}");
        }
    }
    let _ = crop;
}

#[test]
fn reads_the_whole_mesh_and_a_ten_percent_crop_and_refuses_a_wrong_key() {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params::for_payload(Method::Local, 64);
    let bits = payload(1);
    let out = embed(&mesh, b"local test key", &bits, &params).unwrap();
    let again = embed(&mesh, b"local test key", &bits, &params).unwrap();
    assert_eq!(out.positions, again.positions, "deterministic");
    let marked = Mesh::new(&out.positions, &t).unwrap();
    let d = detect(&marked, b"local test key", &params).unwrap();
    assert_eq!(d.verdict, Verdict::Found);
    assert_eq!(errors(d.payload(), &bits), 0);
    let wrong = detect(&marked, b"another key", &params).unwrap();
    assert_eq!(wrong.verdict, Verdict::NotFound);
    let (q, u) = crop(&out.positions, &t, 0.1, 7);
    let cropped = Mesh::new(&q, &u).unwrap();
    let c = detect(&cropped, b"local test key", &params).unwrap();
    assert_eq!(errors(&c.bits[..64], &bits), 0);
}
