//! Embed a 48-bit payload into a mesh with the library's defaults (it chooses the method and
//! adds a 32-bit check value), read it back blindly with only the key, and print the verdict,
//! the method and the payload read; then the paper's method as published (`Params::paper()`,
//! raw mode: bits without a verdict). Exits 1 if a payload does not read back.
//!
//!     cargo run --release --example embed_detect [-- MESH]   # default: the bundled bunny
use spectralmark::{Control, Mesh, Params, Verdict, detect, detect_any, embed, embed_recommended};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).unwrap_or_else(|| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/data/meshes/bunny.obj").to_string()
    });
    // The library's own reader (feature `formats`); any source of positions and triangles works.
    let file = spectralmark::formats::read(&path)?;
    let (positions, triangles) = (&file.positions, &file.triangles);
    let payload = hex_bits("5a17c0ffee20"); // 48 bits

    // snippet: README.md Rust
    let mesh = Mesh::new(&positions, &triangles)?;
    let chosen = embed_recommended(&mesh, b"my key", &payload, &Control::default())?; // payload: up to 64 bools
    let suspect = Mesh::new(&chosen.embedding.positions, &triangles)?;
    let found = detect_any(&suspect, b"my key", &Control::default())?;
    // end snippet
    let read = found.detection.payload();
    println!(
        "{path}: {} vertices; defaults: embedded {} with method {}, key alone: {}, payload {}, p_false {:.1e}",
        positions.len(),
        bits_hex(&payload),
        chosen.params.method.info().name(),
        if found.detection.verdict == Verdict::Found {
            "found"
        } else {
            "not found"
        },
        bits_hex(read),
        found.detection.p_false,
    );
    let defaults_ok = found.detection.verdict == Verdict::Found && read == payload.as_slice();

    // The paper's method as published: the same parameters on both sides, bits without a verdict.
    let paper_payload = hex_bits("5a17c0ffee2009d2"); // 64 bits, Params::paper().bits
    let params = Params::paper();
    let marked = embed(&mesh, b"my key", &paper_payload, &params)?;
    let bits = detect(
        &Mesh::new(&marked.positions, &triangles)?,
        b"my key",
        &params,
    )?
    .bits;
    let errors = (0..paper_payload.len())
        .filter(|&i| bits[i] != paper_payload[i])
        .count();
    println!(
        "paper (spectral): embedded {}, read {} ({errors} bit errors; raw mode: bits, no verdict)",
        bits_hex(&paper_payload),
        bits_hex(&bits)
    );
    if !defaults_ok || errors != 0 {
        eprintln!("a payload did not read back");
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
