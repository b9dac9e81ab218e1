//! Embed a 64-bit payload into a mesh with the default parameters (the paper's preset), read it
//! back blindly with the key, and print what was read. Exits 1 if the payload does not read
//! back.
//!
//!     cargo run --release --example embed_detect [-- MESH]   # default: the bundled bunny
use spectralmark::{Mesh, Params, detect, embed};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).unwrap_or_else(|| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/data/meshes/bunny.obj").to_string()
    });
    // The library's own reader (feature `formats`); any source of positions and triangles works.
    let file = spectralmark::formats::read(&path)?;
    let mesh = Mesh::new(&file.positions, &file.triangles)?;

    let key = b"example key";
    let payload = hex_bits("5a17c0ffee2009d2"); // 64 bits, the default Params::bits
    let params = Params::default();
    let marked = embed(&mesh, key, &payload, &params)?;

    // Detection is blind: it sees only the marked positions (and the same triangles).
    let suspect = Mesh::new(&marked.positions, &file.triangles)?;
    let found = detect(&suspect, key, &params)?;
    let errors = (0..payload.len())
        .filter(|&i| found.bits[i] != payload[i])
        .count();
    println!(
        "{path}: {} vertices; embedded {}, read {} ({errors} bit errors), verdict {:?}",
        file.positions.len(),
        bits_hex(&payload),
        bits_hex(&found.bits),
        found.verdict
    );
    if errors != 0 {
        eprintln!("the payload did not read back");
        std::process::exit(1);
    }
    Ok(())
}

/// Hex digits to bits, most significant first.
fn hex_bits(hex: &str) -> Vec<bool> {
    let digit = |c: char| c.to_digit(16).expect("hex digit");
    hex.chars()
        .flat_map(|c| (0..4).rev().map(move |i| digit(c) >> i & 1 == 1))
        .collect()
}

fn bits_hex(bits: &[bool]) -> String {
    bits.chunks(4)
        .map(|c| {
            let v = c.iter().fold(0, |v, &b| v << 1 | b as u32);
            char::from_digit(v, 16).unwrap()
        })
        .collect()
}
