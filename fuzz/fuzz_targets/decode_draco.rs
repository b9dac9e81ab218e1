//! The Draco path of the glTF reader and writer on arbitrary bytes: the bytes are the Draco
//! stream of a GLB's one primitive (`KHR_draco_mesh_compression`), decoded by libdraco
//! through the shim; when they decode, every position is moved by a small step and the file
//! re-encoded (`as_written`, then `rewrite`), and the rewritten GLB must read again with the
//! same number of points and triangles. Errors are fine; a panic, a sanitizer report or a
//! leak is not.
#![no_main]

use spectralmark::formats::{Kind, parse};

/// A GLB whose BIN chunk is `draco` and whose one primitive is that Draco mesh, its POSITION
/// accessor of `count` elements.
fn glb(draco: &[u8], count: usize) -> Vec<u8> {
    let json = format!(
        "{{\"asset\":{{\"version\":\"2.0\"}},\"extensionsUsed\":[\"KHR_draco_mesh_compression\"],\
         \"extensionsRequired\":[\"KHR_draco_mesh_compression\"],\
         \"accessors\":[{{\"type\":\"VEC3\",\"componentType\":5126,\"count\":{count}}}],\
         \"bufferViews\":[{{\"buffer\":0,\"byteOffset\":0,\"byteLength\":{}}}],\
         \"buffers\":[{{\"byteLength\":{}}}],\
         \"meshes\":[{{\"primitives\":[{{\"attributes\":{{\"POSITION\":0}},\"mode\":4,\
         \"extensions\":{{\"KHR_draco_mesh_compression\":{{\"bufferView\":0,\"attributes\":{{\"POSITION\":0}}}}}}}}]}}],\
         \"nodes\":[{{\"mesh\":0}}],\"scenes\":[{{\"nodes\":[0]}}],\"scene\":0}}",
        draco.len(),
        draco.len()
    );
    let mut j = json.into_bytes();
    j.resize(j.len().div_ceil(4) * 4, b' ');
    let mut b = draco.to_vec();
    b.resize(b.len().div_ceil(4) * 4, 0);
    let mut out = b"glTF".to_vec();
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((28 + j.len() + b.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if data.is_empty() {
        return;
    }
    // The accessor's count must be the decoded point count: a first reading says it.
    let file = match parse(Kind::Glb, &glb(data, 0)) {
        Ok(f) => f,
        Err(e) => {
            let Some(n) = e
                .split("decodes to ")
                .nth(1)
                .and_then(|r| r.split(' ').next())
                .and_then(|n| n.parse::<usize>().ok())
            else {
                return;
            };
            match parse(Kind::Glb, &glb(data, n)) {
                Ok(f) => f,
                Err(_) => return,
            }
        }
    };
    let (points, faces) = (file.positions.len(), file.triangles.len());
    // Every position moved by the same step: points that share a stored position move
    // together, as the embedding moves welded duplicates.
    let moved: Vec<[f64; 3]> = file
        .positions
        .iter()
        .map(|p| [p[0] + 1e-3, p[1], p[2] - 1e-3])
        .collect();
    let Ok((held, _)) = file.as_written(&moved) else {
        return;
    };
    assert_eq!(held.len(), points);
    let Ok(out) = file.rewrite(&moved) else {
        return;
    };
    let again = parse(Kind::Glb, &out).expect("the rewritten file reads");
    assert_eq!((again.positions.len(), again.triangles.len()), (points, faces));
});
