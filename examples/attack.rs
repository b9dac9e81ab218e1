//! Applies one of the bench's attacks (`spectralmark::eval::attacks`) to a mesh file and writes
//! the result as binary float32 PLY, so that a marked file can be edited the way the bench
//! edits it and read back with the CLI:
//!
//!     cargo run --release --example attack -- marked.ply noisy.ply noise 0.001
//!     spectralmark detect noisy.ply --key KEY
//!
//! Attacks (LEVEL as in bench/results.md): `noise A` (uniform, A of the mean distance to the
//! centroid), `smooth IT` (umbrella, λ = 0.1), `quantise BITS`, `simplify KEEP` (fraction of
//! faces kept), `crop FRACTION` (of the area removed), `similarity`, `reorder`, `subdivide`.
//! An optional last argument is the seed of the random ones (default 1).
use spectralmark::eval::attacks::{Attack, SMOOTH_LAMBDA};
use spectralmark::eval::lowpoly;

fn fail(what: String) -> ! {
    eprintln!("attack: {what}");
    std::process::exit(1)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        fail("usage: attack IN OUT.ply NAME [LEVEL] [SEED]".into());
    }
    let level = |i: usize| -> f64 {
        args.get(i)
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| fail(format!("{} needs a numeric level", args[3])))
    };
    let (attack, seed_at) = match args[3].as_str() {
        "noise" => (Attack::Noise(level(4)), 5),
        "smooth" => (
            Attack::Smooth {
                lambda: SMOOTH_LAMBDA,
                iterations: level(4) as usize,
            },
            5,
        ),
        "quantise" | "quantize" => (Attack::Quantize(level(4) as u32), 5),
        "simplify" => (Attack::Simplify(level(4)), 5),
        "crop" => (Attack::Crop(level(4)), 5),
        "similarity" => (Attack::Similarity, 4),
        "reorder" => (Attack::Reorder, 4),
        "subdivide" => (Attack::Subdivide, 4),
        other => fail(format!("unknown attack {other}")),
    };
    let seed = args.get(seed_at).map_or(1, |s| {
        s.parse()
            .unwrap_or_else(|_| fail(format!("the seed must be an integer, not {s}")))
    });
    let file = spectralmark::formats::read(&args[1]).unwrap_or_else(|e| fail(e));
    let (p, t) = attack.apply(&file.positions, &file.triangles, seed);
    // Never a half-written output (the library's writer: temporary file, then rename).
    spectralmark::formats::atomic_write_bytes(&args[2], &lowpoly::to_ply_f32(&p, &t))
        .unwrap_or_else(|e| fail(format!("cannot write {}: {e}", args[2])));
    println!("{} ({} vertices, {} triangles)", args[2], p.len(), t.len());
}
