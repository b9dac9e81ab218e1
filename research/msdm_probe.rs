//! Issue 22 probe (session 22): MSDM2, MRMS and BER rows of the surface or surface-sync method
//! at the bench's settings (surface 64 raw bits; surface-sync 64 + 32 check bits, own frame
//! only), parameters overridden by METHOD, WAVELENGTH, FILTER, MARGIN, GAMMA.
use spectralmark::eval::attacks::Attack;
use spectralmark::eval::{metrics, msdm2};
use spectralmark::{Mesh, Method, MethodParams, Params, SyncSearch, detect, embed};

fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let keys: u64 = args[1].parse().unwrap();
    let var = |n: &str| std::env::var(n).ok().and_then(|x| x.parse::<f64>().ok());
    let method = std::env::var("METHOD").unwrap_or("surface".into());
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
        Attack::Quantize(7),
        Attack::Simplify(0.3),
        Attack::Simplify(0.1),
    ];
    for path in &args[2..] {
        let (p, t) = spectralmark::formats::read(path)
            .map(|m| (m.positions, m.triangles))
            .unwrap();
        let mesh = Mesh::new(&p, &t).unwrap();
        let mut params = if method == "surface" {
            Params::surface()
        } else {
            Params::for_payload(Method::SurfaceSync, 64)
        };
        let desc;
        match &mut params.method {
            MethodParams::Surface(sp) => {
                if let Some(w) = var("WAVELENGTH") {
                    sp.wavelength = w;
                }
                if let Some(w) = var("FILTER") {
                    sp.filter = w;
                }
                if let Some(w) = var("MARGIN") {
                    sp.margin = w;
                }
                if let Some(w) = var("GAMMA") {
                    sp.masking = w;
                }
                desc = format!(
                    "surface w {} f {} m {} g {}",
                    sp.wavelength, sp.filter, sp.margin, sp.masking
                );
            }
            MethodParams::SurfaceSync(sp) => {
                if let Some(w) = var("WAVELENGTH") {
                    sp.wavelength = w;
                }
                if let Some(w) = var("FILTER") {
                    sp.filter = w;
                }
                if let Some(w) = var("MARGIN") {
                    sp.margin = w;
                }
                sp.search = SyncSearch::Never;
                desc = format!("sync w {} f {} m {}", sp.wavelength, sp.filter, sp.margin);
            }
            _ => unreachable!(),
        }
        let payload_bits = params.bits - params.check_bits;
        let (mut msd, mut mrms) = (0.0, 0.0);
        let mut errs = vec![0usize; attacks.len() + 1];
        let mut per_key = Vec::new();
        let mut failed = 0;
        for seed in 0..keys {
            let key = format!("masking probe {seed}");
            let payload: Vec<bool> = (0..payload_bits)
                .map(|i| splitmix(seed * 1000 + i as u64) & 1 == 1)
                .collect();
            let out = match embed(&mesh, key.as_bytes(), &payload, &params) {
                Ok(o) => o,
                Err(e) => {
                    eprintln!("embed failed: {e}");
                    failed += 1;
                    continue;
                }
            };
            mrms += metrics::distortion(&p, &t, &out.positions, &t).mrms;
            let marked = Mesh::new(&out.positions, &t).unwrap();
            let v = msdm2::msdm2(&mesh, &marked).value;
            msd += v;
            per_key.push(v);
            let count = |b: &[bool]| b.iter().zip(&payload).filter(|(x, y)| x != y).count();
            errs[0] += detect(&marked, key.as_bytes(), &params)
                .map_or(payload_bits / 2, |d| count(&d.bits[..payload_bits]));
            for (i, a) in attacks.iter().enumerate() {
                let (q, u) = a.apply(&out.positions, &t, splitmix(seed ^ (i as u64) << 32));
                let e = Mesh::new(&q, &u)
                    .ok()
                    .and_then(|m| detect(&m, key.as_bytes(), &params).ok())
                    .map_or(payload_bits / 2, |d| count(&d.bits[..payload_bits]));
                errs[i + 1] += e;
            }
        }
        let ok = keys - failed;
        let n = ok as f64;
        let total = (ok as usize * payload_bits) as f64;
        let ber: Vec<String> = errs
            .iter()
            .map(|&e| format!("{:.3}", e as f64 / total))
            .collect();
        let pk: Vec<String> = per_key.iter().map(|v| format!("{v:.3}")).collect();
        println!(
            "{path} {desc}: MSDM2 {:.4} [{}] MRMS {:.3} | BER none/n0.5/s10/s30/q8/q7/simp30/simp10 {}{}",
            msd / n,
            pk.join(" "),
            mrms / n * 1e4,
            ber.join(" "),
            if failed > 0 {
                format!(" ({failed} failed)")
            } else {
                String::new()
            }
        );
    }
}
