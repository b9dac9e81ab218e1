//! Issue 23: embedding and detection times of the surface-sync method beside the surface
//! method's, through the library's public calls, on whole copies and on copies cropped by
//! 10, 30 and 50 % (medians over KEYS keys), and what each read. Copy to examples/ and run as
//! `sync_times KEYS MESH...`.
use spectralmark::eval::attacks::Attack;
use spectralmark::{Mesh, Method, Params, Verdict, detect, embed};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let keys: u64 = a[1].parse().unwrap();
    for path in &a[2..] {
        let m = spectralmark::formats::read(path).unwrap();
        let mesh = Mesh::new(&m.positions, &m.triangles).unwrap();
        for method in [Method::Surface, Method::SurfaceSync] {
            let params = Params::for_payload(method, 64);
            let mut te: Vec<f64> = vec![];
            let mut td: [Vec<f64>; 4] = Default::default();
            let mut found = [0usize; 4];
            let mut errs = [0usize; 4];
            for k in 0..keys {
                let key = format!("times {k}");
                let payload: Vec<bool> = (0..64).map(|i| (i * 3 + k as usize) % 7 < 3).collect();
                let t0 = Instant::now();
                let out = embed(&mesh, key.as_bytes(), &payload, &params).unwrap();
                te.push(t0.elapsed().as_secs_f64());
                for (i, f) in [0.0, 0.1, 0.3, 0.5].into_iter().enumerate() {
                    let (q, u) = if f > 0.0 {
                        Attack::Crop(f).apply(&out.positions, &m.triangles, 100 + k)
                    } else {
                        (out.positions.clone(), m.triangles.clone())
                    };
                    let cm = Mesh::new(&q, &u).unwrap();
                    let t1 = Instant::now();
                    let d = detect(&cm, key.as_bytes(), &params).unwrap();
                    td[i].push(t1.elapsed().as_secs_f64());
                    found[i] += usize::from(d.verdict == Verdict::Found);
                    errs[i] += d.bits.iter().zip(&payload).filter(|(x, y)| x != y).count();
                }
            }
            let labels = ["whole", "crop 10 %", "crop 30 %", "crop 50 %"];
            let parts: Vec<String> = (0..4)
                .map(|i| {
                    format!(
                        "{} {:.2} s, found {}/{keys}, BER {:.3}",
                        labels[i],
                        median(td[i].clone()),
                        found[i],
                        errs[i] as f64 / (64 * keys) as f64
                    )
                })
                .collect();
            println!(
                "{path} {}: embed {:.2} s | {}",
                method.name(),
                median(te.clone()),
                parts.join(" | ")
            );
        }
    }
}
