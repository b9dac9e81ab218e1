//! Writes the low-poly test asset of issue 21 (`spectralmark::eval::lowpoly`: an open mesh of
//! 3 parts with holes and duplicate vertices, about 3,600 vertices, made from homer, spot and
//! fandisk of data/meshes) as `lowpoly.ply` (binary, float32) and `lowpoly.obj`, so that it can
//! be tried with the CLI:
//!
//!     cargo run --release --example lowpoly -- /tmp/asset
//!     spectralmark inspect /tmp/asset/lowpoly.ply
use spectralmark::eval::lowpoly;
use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| ".".into()));
    let meshes = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/meshes");
    let (p, t) = lowpoly::from_dir(&meshes).unwrap_or_else(|e| {
        eprintln!("lowpoly: {e}");
        std::process::exit(1)
    });
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("lowpoly: cannot create {}: {e}", out.display());
        std::process::exit(1)
    }
    for (name, bytes) in [
        ("lowpoly.ply", lowpoly::to_ply_f32(&p, &t)),
        ("lowpoly.obj", lowpoly::to_obj(&p, &t).into_bytes()),
    ] {
        let path = out.join(name);
        if let Err(e) = std::fs::write(&path, bytes) {
            eprintln!("lowpoly: cannot write {}: {e}", path.display());
            std::process::exit(1)
        }
        println!(
            "{} ({} vertices, {} triangles)",
            path.display(),
            p.len(),
            t.len()
        );
    }
}
