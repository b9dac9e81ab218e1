//! What a "no" costs beside reading the file: per bundled mesh, and for its 30 % crop and its
//! copy simplified to half its faces, the median wall time of what `inspect` does (read the
//! file, weld, frame), of a key-only detection that finds the mark (`detect_any` on the copy
//! marked with the defaults) and of a negative one (`detect_any` with other keys on the same
//! marked copy, and with the owner's key on the unmarked copy), with the ratios to `inspect`.
//! Not a timed test: the numbers go into docs/bench.md and closing notes, never into an
//! assertion. The machine's load changes the seconds, far less the ratios.
//!
//!     cargo bench --bench negatives
//!     SM_NEG_MESHES=bunny.obj,bunny-open.obj SM_NEG_KEYS=10 cargo bench --bench negatives
use spectralmark::eval::attacks::{crop, simplify};
use spectralmark::{Control, Mesh, Verdict, detect_any, embed_recommended, formats};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn seconds(f: impl FnOnce()) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_secs_f64()
}

fn main() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/data/meshes");
    let meshes = std::env::var("SM_NEG_MESHES").unwrap_or_else(|_| {
        "bunny.obj,bunny-open.obj,horse.obj,rocker-arm.obj,fandisk.obj,homer.obj,spot.obj,cow.obj"
            .into()
    });
    let keys: usize = std::env::var("SM_NEG_KEYS")
        .ok()
        .and_then(|k| k.parse().ok())
        .unwrap_or(3);
    let ctl = Control::default();
    let tmp = std::env::temp_dir().join(format!("sm-negatives-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    println!(
        "{:<26} {:>8} {:>9} {:>9} {:>6} {:>9} {:>6} {:>6} {:>6}",
        "copy", "vertices", "inspect", "found", "x", "negative", "x", "missed", "wrong"
    );
    for name in meshes.split(',') {
        let whole = formats::read(&format!("{dir}/{name}")).unwrap();
        let (p, t) = (whole.positions.clone(), whole.triangles.clone());
        let copies = [
            (name.to_string(), p.clone(), t.clone()),
            (
                format!("{name} crop 30 %"),
                crop(&p, &t, 0.3, 1).0,
                crop(&p, &t, 0.3, 1).1,
            ),
            (
                format!("{name} simplified 50 %"),
                simplify(&p, &t, 0.5).0,
                simplify(&p, &t, 0.5).1,
            ),
        ];
        for (label, p, t) in copies {
            let Ok(mesh) = Mesh::new(&p, &t) else {
                continue;
            };
            let payload: Vec<bool> = (0..48).map(|i| i % 3 == 0).collect();
            let Ok(r) = embed_recommended(&mesh, b"the owner", &payload, &ctl) else {
                println!("{label:<26} (the defaults refuse it)");
                continue;
            };
            // Both copies go through a file, as a scan of an asset library reads them.
            let marked_path = tmp.join("marked.ply");
            let plain_path = tmp.join("plain.ply");
            let ply = |p: &[[f64; 3]]| formats::plain(formats::Kind::Ply, p, &t);
            std::fs::write(&marked_path, ply(&r.embedding.positions)).unwrap();
            std::fs::write(&plain_path, ply(&p)).unwrap();
            // What `inspect` does: read, weld, frame; then what is asked of the mesh.
            let read = |path: &std::path::Path, then: &mut dyn FnMut(&Mesh)| {
                let f = formats::read(path.to_str().unwrap()).unwrap();
                let m = Mesh::new(&f.positions, &f.triangles).unwrap();
                let _ = spectralmark::frame(&m);
                then(&m);
            };
            let mut t_inspect = vec![];
            let mut t_found = vec![];
            let mut t_neg = vec![];
            let mut wrong = 0;
            let mut missed = 0;
            for k in 0..keys {
                t_inspect.push(seconds(|| read(&marked_path, &mut |_| {})));
                t_found.push(seconds(|| {
                    read(&marked_path, &mut |m| {
                        let d = detect_any(m, b"the owner", &ctl).unwrap();
                        missed += (d.detection.verdict != Verdict::Found) as usize;
                    })
                }));
                let other = format!("another key {k}");
                t_neg.push(seconds(|| {
                    read(&marked_path, &mut |m| {
                        let d = detect_any(m, other.as_bytes(), &ctl).unwrap();
                        wrong += (d.detection.verdict == Verdict::Found) as usize;
                    })
                }));
                t_neg.push(seconds(|| {
                    read(&plain_path, &mut |m| {
                        let d = detect_any(m, b"the owner", &ctl).unwrap();
                        wrong += (d.detection.verdict == Verdict::Found) as usize;
                    })
                }));
            }
            let (i, f, n) = (median(t_inspect), median(t_found), median(t_neg));
            println!(
                "{label:<26} {:>8} {:>8.3}s {:>8.3}s {:>5.1}x {:>8.3}s {:>5.1}x {:>6} {:>6}",
                mesh.vertex_count(),
                i,
                f,
                f / i,
                n,
                n / i,
                missed,
                wrong
            );
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
