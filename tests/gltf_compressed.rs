//! glTF files as they are shipped, compressed by `@gltf-transform/cli` 4.5.1 from the bundled
//! test asset data/meshes/spot.glb (how: data/meshes/README.md). Quantised positions
//! (KHR_mesh_quantization) are read and written back in their own encoding: embedded by the
//! CLI and read back with the key alone, exact payload, every byte but the positions and their
//! accessor's min/max kept; a file marked before it was compressed is found with the key alone.
mod common;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const KEY: &str = "spot key";
const PAYLOAD: &str = "c0ffee";

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spectralmark"))
        .args(args)
        .output()
        .unwrap()
}

fn fixture(name: &str) -> PathBuf {
    common::mesh_path(name)
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sm-gltfc-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Detection with the key alone: found, this payload.
fn found_with_key_alone(path: &Path) {
    let d = run(&["detect", s(path), "--key", KEY]);
    let t = text(&d);
    assert_eq!(d.status.code(), Some(0), "{}: {t}", s(path));
    assert!(
        t.contains("watermark found") && t.contains(&format!("payload {PAYLOAD}\n")),
        "{}: {t}",
        s(path)
    );
}

// A small JSON reader for the checks (the test must not trust the library's own).
#[derive(Debug, Clone, PartialEq)]
enum J {
    Null,
    Bool(bool),
    Num(f64),
    Str(String),
    Arr(Vec<J>),
    Obj(Vec<(String, J)>),
}

impl J {
    fn get(&self, k: &str) -> Option<&J> {
        match self {
            J::Obj(v) => v.iter().find(|(a, _)| a == k).map(|(_, b)| b),
            _ => None,
        }
    }
    fn at(&self, i: usize) -> &J {
        match self {
            J::Arr(v) => &v[i],
            _ => panic!("not an array"),
        }
    }
    fn n(&self) -> usize {
        match self {
            J::Num(x) => *x as usize,
            _ => panic!("not a number: {self:?}"),
        }
    }
}

fn parse(b: &[u8], i: &mut usize) -> J {
    while b[*i].is_ascii_whitespace() {
        *i += 1;
    }
    match b[*i] {
        b'{' => {
            *i += 1;
            let mut v = Vec::new();
            loop {
                while b[*i].is_ascii_whitespace() || b[*i] == b',' {
                    *i += 1;
                }
                if b[*i] == b'}' {
                    *i += 1;
                    return J::Obj(v);
                }
                let J::Str(k) = parse(b, i) else { panic!() };
                while b[*i] != b':' {
                    *i += 1;
                }
                *i += 1;
                v.push((k, parse(b, i)));
            }
        }
        b'[' => {
            *i += 1;
            let mut v = Vec::new();
            loop {
                while b[*i].is_ascii_whitespace() || b[*i] == b',' {
                    *i += 1;
                }
                if b[*i] == b']' {
                    *i += 1;
                    return J::Arr(v);
                }
                v.push(parse(b, i));
            }
        }
        b'"' => {
            let start = *i + 1;
            *i += 1;
            while b[*i] != b'"' {
                *i += if b[*i] == b'\\' { 2 } else { 1 };
            }
            *i += 1;
            J::Str(String::from_utf8(b[start..*i - 1].to_vec()).unwrap())
        }
        b't' => {
            *i += 4;
            J::Bool(true)
        }
        b'f' => {
            *i += 5;
            J::Bool(false)
        }
        b'n' => {
            *i += 4;
            J::Null
        }
        _ => {
            let start = *i;
            while *i < b.len() && b"+-.eE0123456789".contains(&b[*i]) {
                *i += 1;
            }
            J::Num(std::str::from_utf8(&b[start..*i]).unwrap().parse().unwrap())
        }
    }
}

/// A GLB's JSON (parsed) and BIN chunk.
fn glb(path: &Path) -> (J, Vec<u8>, Vec<u8>) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..4], b"glTF");
    let n = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    let json = b[20..20 + n].to_vec();
    let bin = b[28 + n..].to_vec();
    (parse(&json, &mut 0), json, bin)
}

/// The byte ranges of every POSITION element (its components) in the BIN chunk.
fn position_bytes(doc: &J) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let J::Arr(meshes) = doc.get("meshes").unwrap() else {
        panic!()
    };
    for m in meshes {
        let J::Arr(prims) = m.get("primitives").unwrap() else {
            panic!()
        };
        for p in prims {
            let a = doc.get("accessors").unwrap().at(p
                .get("attributes")
                .unwrap()
                .get("POSITION")
                .unwrap()
                .n());
            let v = doc
                .get("bufferViews")
                .unwrap()
                .at(a.get("bufferView").unwrap().n());
            let width = match a.get("componentType").unwrap().n() {
                5126 => 4,
                5122 | 5123 => 2,
                _ => 1,
            };
            let start = v.get("byteOffset").map_or(0, J::n) + a.get("byteOffset").map_or(0, J::n);
            let stride = v.get("byteStride").map_or(3 * width, J::n);
            for e in 0..a.get("count").unwrap().n() {
                out.push(start + e * stride..start + e * stride + 3 * width);
            }
        }
    }
    out
}

/// The JSON with every accessor's min and max removed (the only JSON the rewrite changes).
fn without_bounds(doc: &J) -> J {
    let mut d = doc.clone();
    if let J::Obj(v) = &mut d {
        for (k, x) in v.iter_mut() {
            if k == "accessors" {
                if let J::Arr(accs) = x {
                    for a in accs {
                        if let J::Obj(f) = a {
                            f.retain(|(k, _)| k != "min" && k != "max");
                        }
                    }
                }
            }
        }
    }
    d
}

/// Embeds `input` with the CLI's defaults (key, payload): the output found with the key alone,
/// every byte but the positions and their bounds identical, the bounds those of the data.
fn embed_keeps_the_rest(input: &Path, name: &str) -> String {
    let d = dir(name);
    let output = d.join("marked.glb");
    let e = run(&[
        "embed",
        s(input),
        s(&output),
        "--key",
        KEY,
        "--payload",
        PAYLOAD,
    ]);
    let t = text(&e);
    assert_eq!(e.status.code(), Some(0), "{t}");
    found_with_key_alone(&output);
    let (da, _, ba) = glb(input);
    let (db, _, bb) = glb(&output);
    assert_eq!(
        without_bounds(&da),
        without_bounds(&db),
        "JSON beyond min/max changed"
    );
    // (The JSON may change length: float bounds are written as the shortest float32 text.)
    assert_eq!(ba.len(), bb.len(), "the BIN chunk changed length");
    let pos = position_bytes(&da);
    let mut is_pos = vec![false; ba.len()];
    for r in &pos {
        is_pos[r.clone()].iter_mut().for_each(|x| *x = true);
    }
    let changed: Vec<usize> = (0..ba.len()).filter(|&i| ba[i] != bb[i]).collect();
    assert!(!changed.is_empty(), "no position moved");
    assert!(
        changed.iter().all(|&i| is_pos[i]),
        "bytes outside the positions changed: {:?}",
        changed
            .iter()
            .filter(|&&i| !is_pos[i])
            .take(5)
            .collect::<Vec<_>>()
    );
    // The bounds are the stored values' (integers for a quantised accessor).
    let a = db.get("accessors").unwrap().at(db
        .get("meshes")
        .unwrap()
        .at(0)
        .get("primitives")
        .unwrap()
        .at(0)
        .get("attributes")
        .unwrap()
        .get("POSITION")
        .unwrap()
        .n());
    let ct = a.get("componentType").unwrap().n();
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for r in &pos {
        for k in 0..3 {
            let c = match ct {
                5126 => {
                    f32::from_le_bytes(bb[r.start + 4 * k..r.start + 4 * k + 4].try_into().unwrap())
                        as f64
                }
                5122 => i16::from_le_bytes([bb[r.start + 2 * k], bb[r.start + 2 * k + 1]]) as f64,
                5123 => u16::from_le_bytes([bb[r.start + 2 * k], bb[r.start + 2 * k + 1]]) as f64,
                5120 => bb[r.start + k] as i8 as f64,
                _ => bb[r.start + k] as f64,
            };
            lo[k] = lo[k].min(c);
            hi[k] = hi[k].max(c);
        }
    }
    for (key, want) in [("min", lo), ("max", hi)] {
        let got: Vec<f64> = (0..3)
            .map(|k| match a.get(key).unwrap().at(k) {
                J::Num(x) => *x,
                _ => panic!(),
            })
            .collect();
        for k in 0..3 {
            assert!(
                (got[k] - want[k]).abs() <= want[k].abs() * 1e-7,
                "{key}: {got:?} vs {want:?}"
            );
        }
    }
    std::fs::remove_dir_all(&d).unwrap();
    t
}

#[test]
fn quantized_is_embedded_in_its_own_encoding() {
    let input = fixture("spot-quantize.glb");
    let t = embed_keeps_the_rest(&input, "quantize");
    // The CLI says what the re-encoding cost.
    assert!(
        t.contains("re-encoding: positions stored as 16-bit normalised signed integers (KHR_mesh_quantization); the mark read back from the re-encoded positions with 0 of 24 payload bits wrong, smallest margin"),
        "{t}"
    );
}

#[test]
fn uncompressed_asset_is_embedded_as_before() {
    let t = embed_keeps_the_rest(&fixture("spot.glb"), "plain");
    assert!(!t.contains("re-encoding"), "{t}");
}

#[test]
fn marked_then_quantized_is_found_with_the_key_alone() {
    found_with_key_alone(&fixture("spot-marked-quantize.glb"));
}

#[test]
fn marked_then_meshopt_compressed_is_found_with_the_key_alone() {
    // EXT_meshopt_compression over KHR_mesh_quantization: decoded by meshoptimizer's decoders.
    found_with_key_alone(&fixture("spot-marked-meshopt.glb"));
    // The unmarked one: read (not refused), and no mark of this key.
    let o = run(&["detect", s(&fixture("spot-meshopt.glb")), "--key", KEY]);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
}

#[test]
fn meshopt_decodes_to_the_positions_it_stands_for() {
    // The meshopt file holds the quantised file's positions: gltf-transform quantises first
    // (the same 16-bit grid and node transform), then compresses losslessly.
    let a = spectralmark::formats::read(s(&fixture("spot-meshopt.glb"))).unwrap();
    let b = spectralmark::formats::read(s(&fixture("spot-quantize.glb"))).unwrap();
    let c = spectralmark::formats::read(s(&fixture("spot.glb"))).unwrap();
    assert_eq!(a.positions.len(), 3225);
    assert_eq!(a.triangles.len(), 5856);
    let key = |p: &[f64; 3]| p.map(|x| (x * 1e5).round() as i64);
    let mut pa: Vec<_> = a.positions.iter().map(key).collect();
    let mut pb: Vec<_> = b.positions.iter().map(key).collect();
    pa.sort_unstable();
    pb.sort_unstable();
    assert_eq!(pa, pb);
    // Within 14-bit quantisation of the original (world frame): the mesh is about 2 units wide.
    let lo = |p: &[[f64; 3]]| p.iter().fold(f64::INFINITY, |m, q| m.min(q[1]));
    assert!((lo(&a.positions) - lo(&c.positions)).abs() < 2.0 / 16384.0 * 2.0);
}

#[test]
fn meshopt_embedding_is_refused_before_any_work() {
    let d = dir("meshopt-embed");
    let out = d.join("out.glb");
    let o = run(&[
        "embed",
        s(&fixture("spot-meshopt.glb")),
        s(&out),
        "--key",
        KEY,
        "--payload",
        PAYLOAD,
    ]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(3), "{t}");
    assert!(t.contains("compressed with EXT_meshopt_compression: they are read (detect works) but not yet written back"), "{t}");
    assert!(!out.exists());
    // Into another format it is embedded (the minimal file of positions and triangles).
    let ply = d.join("out.ply");
    let o = run(&[
        "embed",
        s(&fixture("spot-meshopt.glb")),
        s(&ply),
        "--key",
        KEY,
        "--payload",
        PAYLOAD,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    found_with_key_alone(&ply);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn draco_is_refused_clearly() {
    // Not read yet: exit 3 (input), the extension named, what is read said, nothing written.
    for name in ["spot-draco.glb", "spot-marked-draco.glb"] {
        let ext = "KHR_draco_mesh_compression";
        let d = dir(name);
        let out = d.join("out.glb");
        for args in [
            &[
                "embed",
                s(&fixture(name)),
                s(&out),
                "--key",
                KEY,
                "--payload",
                PAYLOAD,
            ][..],
            &["detect", s(&fixture(name)), "--key", KEY][..],
        ] {
            let o = run(args);
            let t = text(&o);
            assert_eq!(o.status.code(), Some(3), "{name}: {t}");
            assert!(
                t.contains(&format!(
                    "glTF requires {ext}: this compressed geometry is not read yet"
                )),
                "{name}: {t}"
            );
            assert!(!out.exists());
        }
        std::fs::remove_dir_all(&d).unwrap();
    }
}
