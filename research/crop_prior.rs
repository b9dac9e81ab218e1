//! Issue 23 (session 21): the bench's crop-family copies of one mesh (cropping 10/30/50 %, one part
//! kept, crop + simplify; the bench's keys, payloads and attack seeds), read by surface-sync with
//! the method named. Copy to examples/ and run as `crop_prior MESH SEEDS` (e.g. 0,1,2).
use spectralmark::eval::attacks::Attack;
use spectralmark::{Mesh, Method, Params, Verdict, detect, embed};
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = spectralmark::formats::read(&a[1]).unwrap();
    let seeds: Vec<u64> = a[2].split(',').map(|x| x.parse().unwrap()).collect();
    let mesh = Mesh::new(&m.positions, &m.triangles).unwrap();
    let params = Params::for_payload(Method::SurfaceSync, 64);
    for seed in seeds {
        let key = format!("bench key {seed}");
        let payload: Vec<bool> = (0..64)
            .map(|i| splitmix(seed * 1000 + i as u64) & 1 == 1)
            .collect();
        let out = match embed(&mesh, key.as_bytes(), &payload, &params) {
            Ok(o) => o,
            Err(e) => return println!("{}: not embedded: {e}", a[1]),
        };
        for (i, at) in Attack::standard().iter().enumerate() {
            if !matches!(
                at,
                Attack::Crop(_) | Attack::KeepPart | Attack::CropSimplify(_)
            ) {
                continue;
            }
            let (q, u) = at.apply(
                &out.positions,
                &m.triangles,
                splitmix(seed ^ (i as u64) << 32),
            );
            let t = std::time::Instant::now();
            let d = detect(&Mesh::new(&q, &u).unwrap(), key.as_bytes(), &params).unwrap();
            let e = d.bits.iter().zip(&payload).filter(|(x, y)| x != y).count();
            println!(
                "{} seed {seed} {at}: found {} errors {e} {:.1}s",
                a[1],
                d.verdict == Verdict::Found,
                t.elapsed().as_secs_f64()
            );
        }
    }
}
