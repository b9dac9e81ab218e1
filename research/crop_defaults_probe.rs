//! The defaults (`embed_recommended`) on crops, read with the key alone (`detect_any`): per
//! mesh, KEYS keys of an L-bit payload, cropped 10 / 30 / 50 %, one part kept, cropped 30 %
//! and simplified to half; prints the method, strength, MRMS and embedding time of the last
//! key and "found / keys" per crop. Copy to examples/ and run as
//! `crop_defaults_probe MESH[,MESH...] KEYS L`.
use spectralmark::eval::attacks::Attack;
use spectralmark::eval::metrics::mrms;
use spectralmark::{Control, Mesh, Verdict, detect_any, embed_recommended, formats};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let keys: usize = a[2].parse().unwrap();
    let len: usize = a[3].parse().unwrap();
    for m in a[1].split(',') {
        let f = formats::read(m).unwrap();
        let mesh = Mesh::new(&f.positions, &f.triangles).unwrap();
        let attacks = [Attack::Crop(0.1), Attack::Crop(0.3), Attack::Crop(0.5), Attack::KeepPart, Attack::CropSimplify(0.3)];
        let mut found = vec![0; attacks.len()];
        let mut info = String::new();
        for k in 0..keys {
            let key = format!("crop key {k}");
            let payload: Vec<bool> = (0..len).map(|i| (i * 5 + k) % 7 < 3).collect();
            let t0 = std::time::Instant::now();
            let r = embed_recommended(&mesh, key.as_bytes(), &payload, &Control::default()).unwrap();
            info = format!("{} strength {} MRMS {:.2}e-4 embed {:.1}s", r.params.method.method().name(), r.strength, mrms(&f.positions, &f.triangles, &r.embedding.positions, &f.triangles) * 1e4, t0.elapsed().as_secs_f64());
            for (i, at) in attacks.iter().enumerate() {
                let (p, t) = at.apply(&r.embedding.positions, &f.triangles, 11 + k as u64);
                let s = Mesh::new(&p, &t).unwrap();
                let d = detect_any(&s, key.as_bytes(), &Control::default()).unwrap();
                if d.detection.verdict == Verdict::Found && d.detection.payload() == payload.as_slice() { found[i] += 1; }
            }
        }
        println!("{m} L{len}: {info} | {}", attacks.iter().zip(&found).map(|(a, c)| format!("{a}: {c}/{keys}")).collect::<Vec<_>>().join(", "));
    }
}
