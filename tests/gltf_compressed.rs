//! glTF files as they are shipped, compressed by `@gltf-transform/cli` 4.5.1 from the bundled
//! test asset data/meshes/spot.glb (how: data/meshes/README.md). Quantised positions
//! (KHR_mesh_quantization) are read and written back in their own encoding: embedded by the
//! CLI and read back with the key alone, exact payload, every byte but the positions and their
//! accessor's min/max kept; a file marked before it was compressed is found with the key alone.
//! Draco (KHR_draco_mesh_compression) is decoded by libdraco and written back re-encoded with
//! the file's own quantisation: the BIN chunk relaid around the new Draco bytes, every other
//! byte kept; meshopt (EXT_meshopt_compression) is read.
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
fn meshopt_is_embedded_in_its_own_encoding() {
    // The POSITION stream (meshopt vertex codec over 16-bit integers) is encoded again; the
    // other streams (indices, octahedral normals, UVs), the PNG and the JSON but min/max are
    // kept byte for byte.
    let d = dir("meshopt-embed");
    let input = fixture("spot-meshopt.glb");
    let out = d.join("out.glb");
    let o = run(&[
        "embed",
        s(&input),
        s(&out),
        "--key",
        KEY,
        "--payload",
        PAYLOAD,
    ]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(
        t.contains("re-encoding: positions stored as 16-bit normalised signed integers (KHR_mesh_quantization) and meshopt vertex streams (EXT_meshopt_compression, encoded again losslessly); the mark read back from the re-encoded positions with 0 of 24 payload bits wrong"),
        "{t}"
    );
    found_with_key_alone(&out);
    let (da, _, ba) = glb(&input);
    let (db, _, bb) = glb(&out);
    // The POSITION view's compressed range in the BIN chunk.
    let pa = da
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
        .n();
    let pv = da
        .get("accessors")
        .unwrap()
        .at(pa)
        .get("bufferView")
        .unwrap()
        .n();
    let ext = |doc: &J| {
        let e = doc
            .get("bufferViews")
            .unwrap()
            .at(pv)
            .get("extensions")
            .unwrap()
            .get("EXT_meshopt_compression")
            .unwrap()
            .clone();
        (
            e.get("byteOffset").unwrap().n(),
            e.get("byteLength").unwrap().n(),
        )
    };
    let (off, len) = ext(&da);
    let (off_b, len_b) = ext(&db);
    assert_eq!(off_b, off);
    // This stream's new encoding has the same length (the codec's output depends on the
    // values' byte patterns, here alike); the JSON is the input's but min/max.
    assert_eq!(len_b, len);
    assert_eq!(
        without_bounds(&da),
        without_bounds(&db),
        "JSON beyond min/max changed"
    );
    assert_eq!(ba.len(), bb.len());
    let changed: Vec<usize> = (0..ba.len()).filter(|&i| ba[i] != bb[i]).collect();
    assert!(!changed.is_empty());
    assert!(
        changed.iter().all(|&i| (off..off + len).contains(&i)),
        "bytes outside the POSITION stream changed: {:?}",
        changed
            .iter()
            .filter(|&&i| !(off..off + len).contains(&i))
            .take(5)
            .collect::<Vec<_>>()
    );
    // The output decodes to what the same embedding writes into the quantised file (the codec
    // is lossless and the integers are the same), vertex for vertex.
    let q = d.join("q.glb");
    let o = run(&[
        "embed",
        s(&fixture("spot-quantize.glb")),
        s(&q),
        "--key",
        KEY,
        "--payload",
        PAYLOAD,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let a = spectralmark::formats::read(s(&out)).unwrap();
    let b = spectralmark::formats::read(s(&q)).unwrap();
    assert_eq!(a.positions.len(), 3225);
    let key = |p: &[f64; 3]| p.map(|x| (x * 1e5).round() as i64);
    let mut ka: Vec<_> = a.positions.iter().map(key).collect();
    let mut kb: Vec<_> = b.positions.iter().map(key).collect();
    ka.sort_unstable();
    kb.sort_unstable();
    assert_eq!(ka, kb);
    // Into another format it is embedded too (the minimal file of positions and triangles).
    let ply = d.join("out.ply");
    let o = run(&[
        "embed",
        s(&input),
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

/// Whether this build reads Draco: every build but one made with `SPECTRALMARK_NO_DRACO=1`
/// (build.rs; the tests are then run with the same variable). A build that lost libdraco
/// otherwise fails these tests instead of skipping them. Without Draco, each Draco test checks
/// the refusal instead: exit 3, the message, nothing written.
fn draco_built() -> bool {
    if std::env::var_os("SPECTRALMARK_NO_DRACO").is_some_and(|v| v == "1") {
        // A directory per call: the tests run in parallel.
        static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let d = dir(&format!("no-draco-{n}"));
        let out = d.join("out.glb");
        for args in [
            &["detect", s(&fixture("spot-draco.glb")), "--key", KEY][..],
            &[
                "embed",
                s(&fixture("spot-draco.glb")),
                s(&out),
                "--key",
                KEY,
                "--payload",
                PAYLOAD,
            ][..],
        ] {
            let o = run(args);
            let t = text(&o);
            assert_eq!(o.status.code(), Some(3), "{t}");
            assert!(t.contains("is compressed with KHR_draco_mesh_compression: Draco is not available in this build"), "{t}");
            assert!(!out.exists());
        }
        std::fs::remove_dir_all(&d).unwrap();
        return false;
    }
    true
}

/// A GLB of this JSON text and BIN chunk (both padded as the specification says).
fn make_glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    j.resize(j.len().div_ceil(4) * 4, b' ');
    let mut b = bin.to_vec();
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

/// spot-draco.glb's JSON text and BIN chunk, and its two views: the PNG (0..81) and the Draco
/// mesh (88..+22079).
fn spot_draco() -> (String, Vec<u8>) {
    let (_, json, bin) = glb(&fixture("spot-draco.glb"));
    let json = String::from_utf8(json).unwrap().trim_end().to_string();
    assert!(json.contains(r#""bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":81},{"buffer":0,"byteOffset":88,"byteLength":22079}]"#));
    (json, bin)
}

/// The quantisation step of gltf-transform's default 14 bits over spot-draco.glb's grid (its
/// range 1.71791, which libdraco reports).
const DRACO_STEP: f64 = 1.71791 / 16383.0;

#[test]
fn draco_decodes_to_the_positions_it_stands_for() {
    if !draco_built() {
        return;
    }
    let a = spectralmark::formats::read(s(&fixture("spot-draco.glb"))).unwrap();
    let c = spectralmark::formats::read(s(&fixture("spot.glb"))).unwrap();
    // Draco splits 4 more seam points than the exporter had (3,229 for 3,225), the same
    // triangles; welded (exact duplicates), both are spot's 2,930 vertices.
    assert_eq!((a.positions.len(), a.triangles.len()), (3229, 5856));
    assert_eq!((c.positions.len(), c.triangles.len()), (3225, 5856));
    let welded = |p: &[[f64; 3]]| {
        let mut k: Vec<[u64; 3]> = p.iter().map(|q| q.map(f64::to_bits)).collect();
        k.sort_unstable();
        k.dedup();
        k.len()
    };
    assert_eq!(welded(&a.positions), 2930);
    assert_eq!(welded(&c.positions), 2930);
    // Each decoded position within half a quantisation step (per axis) of an original one, in
    // the world frame (the node's translation applied to both).
    let mut worst: f64 = 0.0;
    for p in &a.positions {
        let d = c
            .positions
            .iter()
            .map(|q| (0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0, f64::max))
            .fold(f64::INFINITY, f64::min);
        worst = worst.max(d);
    }
    assert!(
        worst <= DRACO_STEP / 2.0 + 1e-6,
        "{worst} vs step {DRACO_STEP}"
    );
    assert!(worst > 0.0, "no quantisation seen");
    // The triangles are the same ones: the same area (to the quantisation).
    let area = |r: &spectralmark::formats::MeshFile| -> f64 {
        r.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| r.positions[i as usize]);
                let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
                let n = [
                    u[1] * v[2] - u[2] * v[1],
                    u[2] * v[0] - u[0] * v[2],
                    u[0] * v[1] - u[1] * v[0],
                ];
                0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
            })
            .sum()
    };
    let (aa, ac) = (area(&a), area(&c));
    assert!((aa - ac).abs() < 1e-3 * ac, "{aa} vs {ac}");
}

#[test]
fn marked_then_draco_compressed_is_found_with_the_key_alone() {
    if !draco_built() {
        return;
    }
    found_with_key_alone(&fixture("spot-marked-draco.glb"));
    let o = run(&["detect", s(&fixture("spot-draco.glb")), "--key", KEY]);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
}

/// Embeds `input` (a Draco GLB whose BIN holds the PNG at `png` and the Draco mesh at
/// `draco`, byte ranges) and checks the output: found with the key alone, exact payload; the
/// JSON the same but for the Draco view's byteLength, the byteOffset of views after it, the
/// buffer's byteLength and POSITION's min/max; every BIN byte outside the Draco view the same,
/// moved by a multiple of 4 when after it; the new Draco mesh of the same points and triangles.
fn draco_embed_keeps_the_rest(
    input: &Path,
    png: std::ops::Range<usize>,
    draco: std::ops::Range<usize>,
) -> String {
    let d = input.parent().unwrap();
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
    let views = |doc: &J| -> Vec<(usize, usize)> {
        let J::Arr(v) = doc.get("bufferViews").unwrap() else {
            panic!()
        };
        v.iter()
            .map(|x| {
                (
                    x.get("byteOffset").map_or(0, J::n),
                    x.get("byteLength").unwrap().n(),
                )
            })
            .collect()
    };
    let (va, vb) = (views(&da), views(&db));
    let dv = va.iter().position(|v| v.0 == draco.start).unwrap();
    let pv = va.iter().position(|v| v.0 == png.start).unwrap();
    let new_len = vb[dv].1;
    let delta = (new_len as i64 - draco.len() as i64).rem_euclid(4);
    let shift = new_len as i64 - draco.len() as i64 + (4 - delta) % 4;
    assert_eq!(shift % 4, 0);
    // The PNG's bytes, where the JSON now says they are.
    let png_at = if png.start > draco.start {
        (png.start as i64 + shift) as usize
    } else {
        png.start
    };
    assert_eq!(vb[pv], (png_at, png.len()));
    assert_eq!(
        bb[png_at..png_at + png.len()],
        ba[png.clone()],
        "the PNG changed"
    );
    // Every byte outside the Draco view, before it and after it (moved).
    assert_eq!(bb[..draco.start], ba[..draco.start]);
    let after = (draco.end as i64 + shift) as usize;
    let pad_old = (4 - draco.len() % 4) % 4;
    assert_eq!(
        bb[after..],
        ba[draco.end..],
        "bytes after the Draco view changed"
    );
    let _ = pad_old;
    assert_eq!(
        db.get("buffers")
            .unwrap()
            .at(0)
            .get("byteLength")
            .unwrap()
            .n() as i64,
        da.get("buffers")
            .unwrap()
            .at(0)
            .get("byteLength")
            .unwrap()
            .n() as i64
            + shift
    );
    // The JSON: the same once the changed numbers are put back.
    let mut fixed = db.clone();
    if let J::Obj(top) = &mut fixed {
        for (k, x) in top.iter_mut() {
            match (k.as_str(), x) {
                ("bufferViews", J::Arr(v)) => {
                    for (i, view) in v.iter_mut().enumerate() {
                        if let J::Obj(f) = view {
                            for (k, n) in f.iter_mut() {
                                if k == "byteOffset" {
                                    *n = J::Num(va[i].0 as f64);
                                }
                                if k == "byteLength" {
                                    *n = J::Num(va[i].1 as f64);
                                }
                            }
                        }
                    }
                }
                ("buffers", J::Arr(b)) => {
                    if let J::Obj(f) = &mut b[0] {
                        for (k, n) in f.iter_mut() {
                            if k == "byteLength" {
                                *n = da
                                    .get("buffers")
                                    .unwrap()
                                    .at(0)
                                    .get("byteLength")
                                    .unwrap()
                                    .clone();
                            }
                        }
                    }
                }
                _ => {}
            }
        }
    }
    assert_eq!(
        without_bounds(&da),
        without_bounds(&fixed),
        "JSON beyond the layout and min/max changed"
    );
    // The output: the same points and triangles, moved by less than 1 % of the size; its
    // bounds are those of the positions it holds.
    let a = spectralmark::formats::read(s(input)).unwrap();
    let b = spectralmark::formats::read(s(&output)).unwrap();
    assert_eq!((b.positions.len(), b.triangles.len()), (3229, 5856));
    // (Edgebreaker numbers the points anew: each output point is compared with its nearest.)
    let nearest = |p: &[f64; 3]| {
        a.positions
            .iter()
            .map(|q| (0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0, f64::max))
            .fold(f64::INFINITY, f64::min)
    };
    let moved = b.positions.iter().map(nearest).fold(0.0, f64::max);
    assert!(moved > 0.0 && moved < 0.02, "{moved}");
    let acc = db.get("accessors").unwrap().at(1);
    let t3 = [0.25, 0.5, -0.125];
    for (key, pick) in [("min", f64::min as fn(f64, f64) -> f64), ("max", f64::max)] {
        for k in 0..3 {
            let want = b
                .positions
                .iter()
                .map(|p| p[k] - t3[k])
                .reduce(pick)
                .unwrap();
            let J::Num(got) = acc.get(key).unwrap().at(k) else {
                panic!()
            };
            assert!((got - want).abs() < 1e-6, "{key}[{k}]: {got} vs {want}");
        }
    }
    t
}

#[test]
fn draco_is_embedded_in_its_own_encoding() {
    if !draco_built() {
        return;
    }
    let d = dir("draco-embed");
    let input = d.join("spot-draco.glb");
    std::fs::copy(fixture("spot-draco.glb"), &input).unwrap();
    let t = draco_embed_keeps_the_rest(&input, 0..81, 88..88 + 22079);
    assert!(
        t.contains("re-encoding: positions stored as Draco (KHR_draco_mesh_compression): 14-bit positions, edgebreaker, encoder speed 5; the mark read back from the re-encoded positions with 0 of 24 payload bits wrong, smallest margin"),
        "{t}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn draco_view_before_others_moves_them() {
    if !draco_built() {
        return;
    }
    // The Draco mesh first, the PNG after it: the PNG's view moves with the new length.
    let (json, bin) = spot_draco();
    let json = json.replace(
        r#""bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":81},{"buffer":0,"byteOffset":88,"byteLength":22079}]"#,
        r#""bufferViews":[{"buffer":0,"byteOffset":22080,"byteLength":81},{"buffer":0,"byteOffset":0,"byteLength":22079}]"#,
    ).replace(r#""buffers":[{"byteLength":22167}]"#, r#""buffers":[{"byteLength":22161}]"#);
    let mut b = bin[88..88 + 22079].to_vec();
    b.push(0);
    b.extend_from_slice(&bin[..81]);
    let d = dir("draco-first");
    let input = d.join("first.glb");
    std::fs::write(&input, make_glb(&json, &b)).unwrap();
    found_with_key_alone_or_none(&input);
    draco_embed_keeps_the_rest(&input, 22080..22080 + 81, 0..22079);
    std::fs::remove_dir_all(&d).unwrap();
}

/// The rearranged file reads (no mark: exit 5).
fn found_with_key_alone_or_none(path: &Path) {
    let o = run(&["detect", s(path), "--key", KEY]);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
}

#[test]
fn corrupt_draco_is_refused_with_nothing_written() {
    if !draco_built() {
        return;
    }
    let (json, bin) = spot_draco();
    let d = dir("draco-corrupt");
    let cases: Vec<(&str, String, Vec<u8>)> = vec![
        // Not a Draco stream (its "DRACO" magic overwritten).
        ("magic", json.clone(), {
            let mut b = bin.clone();
            b[88..93].copy_from_slice(b"XXXXX");
            b
        }),
        // Truncated: the view holds its first 300 bytes.
        (
            "truncated",
            json.replace(
                r#""byteOffset":88,"byteLength":22079"#,
                r#""byteOffset":88,"byteLength":300"#,
            ),
            bin.clone(),
        ),
        // The stream cut after its header.
        (
            "header",
            json.replace(
                r#""byteOffset":88,"byteLength":22079"#,
                r#""byteOffset":88,"byteLength":11"#,
            ),
            bin.clone(),
        ),
    ];
    for (name, json, bin) in cases {
        let input = d.join(format!("{name}.glb"));
        std::fs::write(&input, make_glb(&json, &bin)).unwrap();
        let out = d.join(format!("{name}-out.glb"));
        for args in [
            &[
                "embed",
                s(&input),
                s(&out),
                "--key",
                KEY,
                "--payload",
                PAYLOAD,
            ][..],
            &["detect", s(&input), "--key", KEY][..],
        ] {
            let o = run(args);
            let t = text(&o);
            assert_eq!(o.status.code(), Some(3), "{name}: {t}");
            assert!(
                t.contains("mesh 0 primitive 0 (KHR_draco_mesh_compression): libdraco cannot decode it (corrupt or truncated Draco data)"),
                "{name}: {t}"
            );
            assert!(!out.exists(), "{name}");
        }
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn draco_with_data_in_point_order_outside_it_is_not_renumbered() {
    if !draco_built() {
        return;
    }
    // An attribute of the primitive outside the Draco mesh follows its point order, which an
    // edgebreaker re-encoding changes: refused before any work (exit 3), nothing written;
    // detection reads it.
    let (json, bin) = spot_draco();
    let json = json.replace(
        r#""attributes":{"POSITION":1,"NORMAL":2,"TEXCOORD_0":3},"#,
        r#""attributes":{"POSITION":1,"NORMAL":2,"TEXCOORD_0":3,"_EXTRA":3},"#,
    );
    assert!(json.contains("_EXTRA"));
    let d = dir("draco-outside");
    let input = d.join("outside.glb");
    std::fs::write(&input, make_glb(&json, &bin)).unwrap();
    let out = d.join("out.glb");
    let o = run(&[
        "embed",
        s(&input),
        s(&out),
        "--key",
        KEY,
        "--payload",
        PAYLOAD,
    ]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(3), "{t}");
    assert!(
        t.contains(r#"mesh 0 primitive 0 (KHR_draco_mesh_compression): its attributes ["_EXTRA"] are stored outside the Draco mesh: those data follow the Draco point order"#),
        "{t}"
    );
    assert!(!out.exists());
    found_with_key_alone_or_none(&input);
    std::fs::remove_dir_all(&d).unwrap();
}
