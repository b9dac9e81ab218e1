//! Issue 23: wrong keys against the surface-sync method's detection, as the library runs it
//! (`detect_many`: the suspect's own analysis and the synchronisation's spectrum shared by the
//! keys). The bunny is marked with one key; the suspect is the marked mesh whole, or cropped
//! by 30 %; keys FROM..FROM+N are read, and every one found is a false alarm. Copy to
//! examples/ and run as `sync_wrong_keys MESH WHOLE|CROP FROM N` (prints one line per batch of
//! keys and a total).
use spectralmark::eval::attacks::Attack;
use spectralmark::{Mesh, Method, Params, Verdict, detect_many, embed};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (path, which, from, n): (&str, &str, u64, u64) =
        (&a[1], &a[2], a[3].parse().unwrap(), a[4].parse().unwrap());
    let m = spectralmark::formats::read(path).unwrap();
    let mesh = Mesh::new(&m.positions, &m.triangles).unwrap();
    let params = Params::for_payload(Method::SurfaceSync, 64);
    let payload: Vec<bool> = (0..64).map(|i| (i * 5 + 1) % 3 == 0).collect();
    let out = embed(&mesh, b"the owner", &payload, &params).unwrap();
    let (q, u) = match which {
        "crop" => Attack::Crop(0.3).apply(&out.positions, &m.triangles, 30),
        _ => (out.positions.clone(), m.triangles.clone()),
    };
    let suspect = Mesh::new(&q, &u).unwrap();
    let (mut found, mut done) = (0, 0);
    let t0 = std::time::Instant::now();
    const BATCH: u64 = 10;
    let mut k = from;
    while k < from + n {
        let keys: Vec<Vec<u8>> = (k..(k + BATCH).min(from + n))
            .map(|i| format!("wrong key {i}").into_bytes())
            .collect();
        let refs: Vec<&[u8]> = keys.iter().map(|x| x.as_slice()).collect();
        let t1 = std::time::Instant::now();
        for (i, d) in detect_many(&suspect, &refs, &params).unwrap().iter().enumerate() {
            done += 1;
            if d.verdict == Verdict::Found {
                found += 1;
                println!("FALSE ALARM: wrong key {}", k + i as u64);
            }
        }
        println!(
            "{path} {which}: keys {k}..{}: {:.1} s per key; {found} found of {done} so far",
            k + keys.len() as u64,
            t1.elapsed().as_secs_f64() / keys.len() as f64
        );
        k += BATCH;
    }
    println!(
        "{path} {which}: {found} found of {done} wrong keys, {:.0} s",
        t0.elapsed().as_secs_f64()
    );
}
