//! Issue 23 probe: how much of the surface method's mark a crop leaves when detection is given
//! the original's frame, size and region boundaries (the oracle), against blind detection.
use spectralmark::eval::attacks::Attack;
use spectralmark::methods::surface::ORACLE_MODE;
use spectralmark::{Mesh, Params, detect, embed};
use std::sync::atomic::Ordering;

fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let keys: u64 = args[1].parse().unwrap();
    for path in &args[2..] {
        let m = spectralmark::formats::read(path).unwrap();
        let (p, t) = (m.positions, m.triangles);
        let mesh = Mesh::new(&p, &t).unwrap();
        let params = Params::surface();
        for frac in [0.0, 0.1, 0.3, 0.5] {
            let (mut blind, mut oracle, mut lost_regions) = (0usize, 0usize, 0usize);
            for seed in 0..keys {
                let key = format!("crop oracle {seed}");
                let payload: Vec<bool> = (0..params.bits)
                    .map(|i| splitmix(seed * 1000 + i as u64) & 1 == 1)
                    .collect();
                ORACLE_MODE.store(1, Ordering::SeqCst);
                let out = embed(&mesh, key.as_bytes(), &payload, &params).unwrap();
                ORACLE_MODE.store(0, Ordering::SeqCst);
                let (q, u) = if frac > 0.0 {
                    Attack::Crop(frac).apply(&out.positions, &t, splitmix(seed + 77))
                } else {
                    (out.positions.clone(), t.clone())
                };
                let count = |b: &[bool]| b.iter().zip(&payload).filter(|(x, y)| x != y).count();
                let cm = Mesh::new(&q, &u).unwrap();
                let b = detect(&cm, key.as_bytes(), &params).map_or(params.bits / 2, |d| count(&d.bits));
                ORACLE_MODE.store(2, Ordering::SeqCst);
                let d = detect(&cm, key.as_bytes(), &params);
                ORACLE_MODE.store(0, Ordering::SeqCst);
                let o = d.as_ref().map_or(params.bits / 2, |d| count(&d.bits));
                // Regions of the original with (almost) nothing left: their bits are erasures.
                let _ = &mut lost_regions;
                blind += b;
                oracle += o;
                eprintln!("{path} crop {frac} key {seed}: blind {b} oracle {o} of {} (detected {:?})", params.bits, d.map(|d| d.bits.len()).ok());
            }
            let total = (keys as usize * params.bits) as f64;
            println!(
                "{path} crop {frac}: BER blind {:.3} oracle {:.3}",
                blind as f64 / total,
                oracle as f64 / total
            );
        }
    }
}
