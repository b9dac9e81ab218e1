//! Writes an exactly mirror-symmetric copy of a mesh (issue 27): the half on the positive side
//! of the plane through the volume centre normal to the frame's second axis, and its mirror
//! image, welded along the cut (`spectralmark::eval::symmetric::mirror_half`), as binary
//! float32 PLY, so that symmetric objects can be tried with the CLI:
//!
//!     cargo run --release --example mirror -- data/meshes/horse.obj /tmp/horse-mirrored.ply
//!     spectralmark inspect /tmp/horse-mirrored.ply
//!
//! An optional third argument names the axis (1, 2 or 3; default 2).
use spectralmark::Mesh;
use spectralmark::eval::{lowpoly, symmetric};

fn fail(what: String) -> ! {
    eprintln!("mirror: {what}");
    std::process::exit(1)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        fail("usage: mirror IN OUT.ply [AXIS]".into());
    }
    let axis: usize = match args.get(3).map(|s| s.parse::<usize>()) {
        None => 2,
        Some(Ok(a)) if (1..=3).contains(&a) => a,
        Some(_) => fail(format!("the axis must be 1, 2 or 3, not {}", args[3])),
    };
    let file = spectralmark::formats::read(&args[1]).unwrap_or_else(|e| fail(e));
    let mesh = Mesh::new(&file.positions, &file.triangles)
        .unwrap_or_else(|e| fail(format!("{}: {e}", args[1])));
    let frame = spectralmark::frame(&mesh).unwrap_or_else(|e| fail(format!("{}: {e}", args[1])));
    let (p, t) = symmetric::mirror_half(
        &file.positions,
        &file.triangles,
        frame.centre,
        frame.axes[axis - 1],
    );
    // Never a half-written output (the library's writer: temporary file, then rename).
    spectralmark::formats::atomic_write_bytes(&args[2], &lowpoly::to_ply_f32(&p, &t))
        .unwrap_or_else(|e| fail(format!("cannot write {}: {e}", args[2])));
    println!("{} ({} vertices, {} triangles)", args[2], p.len(), t.len());
}
