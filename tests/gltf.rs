//! glTF 2.0 (.gltf with .bin and data: URIs, .glb) through the CLI: every byte but the POSITION
//! data and the POSITION accessors' min/max numbers kept, the payload read back with 0 bit
//! errors, bad input refused with no output file.
mod common;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const FAST: [&str; 4] = ["--patches", "24", "--check", "0"];

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spectralmark"))
        .args(args)
        .output()
        .unwrap()
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sm-gltf-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn embed(input: &Path, output: &Path) -> Output {
    run(&[
        &[
            "embed",
            s(input),
            s(output),
            "--key",
            "gltf",
            "--payload",
            "c0de",
        ][..],
        &FAST,
    ]
    .concat())
}

fn detect_ok(path: &Path) {
    let d = run(&[
        &["detect", s(path), "--key", "gltf", "--expect", "c0de"][..],
        &FAST,
    ]
    .concat());
    let out = String::from_utf8_lossy(&d.stdout);
    assert!(
        d.status.success() && out.contains("bit errors 0 / 16"),
        "detect {}: {out}{}",
        s(path),
        String::from_utf8_lossy(&d.stderr)
    );
}

/// A piece of the JSON text: literal, or a place the rewrite may change.
enum Piece {
    Lit(String),
    /// The `[x,y,z]` of min (false) or max (true) of a POSITION accessor (index into `pos`).
    Bound(usize, bool),
    /// The URI string of buffer 0 (.gltf) or the data: URI of buffer 1.
    Uri(usize),
}

/// Where a POSITION accessor's elements are: buffer, offset of element 0, stride, count.
#[derive(Clone, Copy)]
struct Pos {
    buffer: usize,
    start: usize,
    stride: usize,
    count: usize,
}

impl Pos {
    fn ranges(&self) -> impl Iterator<Item = Range<usize>> + '_ {
        (0..self.count).map(|e| self.start + e * self.stride..self.start + e * self.stride + 12)
    }
    fn bounds(&self, data: &[u8]) -> [[f32; 3]; 2] {
        let mut b = [[f32::INFINITY; 3], [f32::NEG_INFINITY; 3]];
        for r in self.ranges() {
            for k in 0..3 {
                let c = f32::from_le_bytes(
                    data[r.start + 4 * k..r.start + 4 * k + 4]
                        .try_into()
                        .unwrap(),
                );
                b[0][k] = b[0][k].min(c);
                b[1][k] = b[1][k].max(c);
            }
        }
        b
    }
}

/// What the test asset can be spoiled with (bad-input tests).
#[derive(Default, Clone, Copy)]
struct Spoil {
    count_too_large: bool,
    nan_position: bool,
    sparse: bool,
    draco: bool,
    quantised: bool,
}

struct Asset {
    pieces: Vec<Piece>,
    /// buffer 0 (the .bin or BIN chunk), buffer 1 (a data: URI).
    buffers: [Vec<u8>; 2],
    pos: Vec<Pos>,
}

fn align(b: &mut Vec<u8>, fill: u8) {
    while b.len() % 4 != 0 {
        b.push(fill);
    }
}

fn png_2x2() -> Vec<u8> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, 2, 2);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().unwrap();
    w.write_image_data(&[255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255])
        .unwrap();
    drop(w);
    out
}

/// The long decimal of an f32 widened to f64, as exporters such as Blender's write it.
fn long(x: f32) -> String {
    format!("{:?}", x as f64)
}

/// spot split in two primitives of mesh 0 (node 0: TRS; a second instance, node 2, elsewhere),
/// an octahedron as mesh 1 (node 1, child of node 0: a matrix) in a data: URI buffer, a points
/// primitive over the first POSITION accessor, normals, 16-bit normalised UVs, a textured
/// material with an extension, an image in a buffer view, an unused buffer view, padding.
fn asset(spoil: Spoil) -> Asset {
    let (p, t) = common::load("spot.obj");
    let half = t.len() / 2;
    // World -> node 0 local: T (0.5,-1,2), R 90° about y, S 2: local = R^T (p - T) / 2.
    let to_local = |w: [f64; 3]| {
        let v = [(w[0] - 0.5) / 2.0, (w[1] + 1.0) / 2.0, (w[2] - 2.0) / 2.0];
        [-v[2], v[1], v[0]].map(|c| c as f32)
    };
    let mut bin = b"PAD!".to_vec();
    // Buffer 1, a data: URI: spot's second half (interleaved) and the octahedron.
    let mut data1: Vec<u8> = Vec::new();
    let mut views: Vec<String> = Vec::new();
    let mut view = |bin: &mut Vec<u8>, data: &[u8], stride: Option<usize>, buffer: usize| {
        let at = bin.len();
        bin.extend_from_slice(data);
        align(bin, 0xEE);
        bin.extend_from_slice(&[0xEE; 8]); // a gap between views
        let stride = stride.map_or(String::new(), |s| format!(",\"byteStride\":{s}"));
        views.push(format!(
            "{{\"buffer\":{buffer},\"byteOffset\":{at},\"byteLength\":{}{stride}}}",
            data.len()
        ));
        (views.len() - 1, at)
    };
    let mut accessors: Vec<Vec<Piece>> = Vec::new();
    let mut pos = Vec::new();
    let mut prims = Vec::new();
    for (k, tris) in [&t[..half], &t[half..]].into_iter().enumerate() {
        let mut used: Vec<u32> = tris.iter().flatten().copied().collect();
        used.sort_unstable();
        used.dedup();
        let remap: std::collections::HashMap<u32, u32> = used
            .iter()
            .enumerate()
            .map(|(i, &v)| (v, i as u32))
            .collect();
        let n = used.len();
        let local: Vec<[f32; 3]> = used.iter().map(|&v| to_local(p[v as usize])).collect();
        let normal = |q: [f32; 3]| {
            let l = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt().max(1e-6);
            q.map(|c| c / l)
        };
        let uv: Vec<[u16; 2]> = (0..n)
            .map(|i| [(i * 7919 % 65536) as u16, (i * 104729 % 65536) as u16])
            .collect();
        let (pa, na) = (accessors.len(), accessors.len() + 1);
        let (pv, start, stride) = if k == 0 {
            let mut d: Vec<u8> = local
                .iter()
                .flatten()
                .flat_map(|c| c.to_le_bytes())
                .collect();
            if spoil.nan_position {
                d[12 * 5..12 * 5 + 4].copy_from_slice(&f32::NAN.to_le_bytes());
            }
            let (v, at) = view(&mut bin, &d, None, 0);
            let nd: Vec<u8> = local
                .iter()
                .flat_map(|&q| normal(q))
                .flat_map(|c| c.to_le_bytes())
                .collect();
            let (nv, _) = view(&mut bin, &nd, None, 0);
            accessors.push(vec![]); // filled below
            accessors.push(vec![Piece::Lit(format!(
                "{{\"bufferView\":{nv},\"componentType\":5126,\"count\":{n},\"type\":\"VEC3\"}}"
            ))]);
            (v, at, 12)
        } else {
            // Interleaved: position and normal every 24 bytes.
            let d: Vec<u8> = local
                .iter()
                .flat_map(|&q| q.into_iter().chain(normal(q)))
                .flat_map(|c| c.to_le_bytes())
                .collect();
            let (v, at) = view(&mut data1, &d, Some(24), 1);
            accessors.push(vec![]);
            accessors.push(vec![Piece::Lit(format!(
                "{{\"bufferView\":{v},\"byteOffset\":12,\"componentType\":5126,\"count\":{n},\"type\":\"VEC3\"}}"
            ))]);
            (v, at, 24)
        };
        let b = Pos {
            buffer: k,
            start,
            stride,
            count: n,
        };
        let count = if spoil.count_too_large && k == 0 {
            n + 1000
        } else {
            n
        };
        // u32 components: neither float32 nor a type KHR_mesh_quantization allows.
        let ct = if spoil.quantised && k == 0 {
            5125
        } else {
            5126
        };
        let sparse = if spoil.sparse && k == 0 {
            ",\"sparse\":{\"count\":1,\"indices\":{\"bufferView\":0,\"componentType\":5125},\"values\":{\"bufferView\":0}}"
        } else {
            ""
        };
        accessors[pa] = vec![
            Piece::Lit(format!(
                "{{\"bufferView\":{pv},\"componentType\":{ct},\"count\":{count},\"type\":\"VEC3\",\"min\": "
            )),
            Piece::Bound(pos.len(), false),
            Piece::Lit(",\n      \"max\": ".into()),
            Piece::Bound(pos.len(), true),
            Piece::Lit(format!("{sparse}}}")),
        ];
        pos.push(b);
        let uvd: Vec<u8> = uv.iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
        let (uvv, _) = view(&mut bin, &uvd, Some(4), 0);
        let ua = accessors.len();
        accessors.push(vec![Piece::Lit(format!(
            "{{\"bufferView\":{uvv},\"componentType\":5123,\"normalized\":true,\"count\":{n},\"type\":\"VEC2\"}}"
        ))]);
        let (ict, id): (u32, Vec<u8>) = if k == 0 {
            (
                5123,
                tris.iter()
                    .flatten()
                    .flat_map(|v| (remap[v] as u16).to_le_bytes())
                    .collect(),
            )
        } else {
            (
                5125,
                tris.iter()
                    .flatten()
                    .flat_map(|v| remap[v].to_le_bytes())
                    .collect(),
            )
        };
        let (iv, _) = view(&mut bin, &id, None, 0);
        let ia = accessors.len();
        accessors.push(vec![Piece::Lit(format!(
            "{{\"bufferView\":{iv},\"componentType\":{ict},\"count\":{},\"type\":\"SCALAR\"}}",
            3 * tris.len()
        ))]);
        let draco = if spoil.draco && k == 1 {
            ",\"extensions\":{\"KHR_draco_mesh_compression\":{\"bufferView\":0,\"attributes\":{\"POSITION\":0}}}"
        } else {
            ""
        };
        prims.push(format!(
            "{{\"attributes\":{{\"POSITION\":{pa},\"NORMAL\":{na},\"TEXCOORD_0\":{ua}}},\"indices\":{ia},\"material\":0{draco}}}"
        ));
    }
    // Points over the first POSITION accessor: kept, not analysed.
    prims.push("{\"attributes\":{\"POSITION\":0},\"mode\":0}".into());
    let (blob, _) = view(&mut bin, b"unrelated bytes!", None, 0);
    let png = png_2x2();
    let (img, _) = view(&mut bin, &png, None, 0);
    bin.truncate(bin.len() - 8); // no gap after the last view
    // Octahedron in buffer 1 (a data: URI): 6 vertices, 8 triangles, u8 indices.
    let mut oct: Vec<u8> = Vec::new();
    let mut oct_tris: Vec<u8> = Vec::new();
    for k in 0..6 {
        let mut v = [0f32; 3];
        v[k / 2] = if k % 2 == 0 { 0.125 } else { -0.125 };
        oct.extend(v.iter().flat_map(|c| c.to_le_bytes()));
    }
    let tri: [[u8; 3]; 8] = [
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    oct_tris.extend(tri.iter().flatten());
    let (ov, ostart) = view(&mut data1, &oct, None, 1);
    let (oi, _) = view(&mut data1, &oct_tris, None, 1);
    data1.truncate(data1.len() - 8);
    let oct_pos = Pos {
        buffer: 1,
        start: ostart,
        stride: 12,
        count: 6,
    };
    let oa = accessors.len();
    accessors.push(vec![
        Piece::Lit(format!(
            "{{\"bufferView\":{ov},\"componentType\":5126,\"count\":6,\"type\":\"VEC3\",\"max\":"
        )),
        Piece::Bound(pos.len(), true),
        Piece::Lit(",\"min\":".into()),
        Piece::Bound(pos.len(), false),
        Piece::Lit("}".into()),
    ]);
    pos.push(oct_pos);
    accessors.push(vec![Piece::Lit(format!(
        "{{\"bufferView\":{oi},\"componentType\":5121,\"count\":24,\"type\":\"SCALAR\"}}"
    ))]);

    let mut pieces = vec![Piece::Lit(format!(
        "{{\n  \"asset\": {{\"version\": \"2.0\", \"generator\": \"spectralmark test \\u00e9\"}},\n  \
         \"extensionsUsed\": [\"KHR_materials_emissive_strength\"],\n  \"scene\": 0,\n  \
         \"scenes\": [{{\"nodes\": [0, 2]}}],\n  \"nodes\": [\n    \
         {{\"name\": \"spot\", \"mesh\": 0, \"children\": [1], \"translation\": [0.5, -1, 2], \
         \"rotation\": [0, {r}, 0, {r}], \"scale\": [2, 2, 2]}},\n    \
         {{\"mesh\": 1, \"matrix\": [1,0,0,0, 0,0,1,0, 0,-1,0,0, 0.25,0.5,0,1]}},\n    \
         {{\"mesh\": 0, \"translation\": [10, 0, 0]}}\n  ],\n  \
         \"meshes\": [{{\"primitives\": [{}]}}, {{\"primitives\": [{{\"attributes\": {{\"POSITION\": {oa}}}, \"indices\": {}}}]}}],\n  \
         \"materials\": [{{\"name\": \"skin\", \"pbrMetallicRoughness\": {{\"baseColorTexture\": {{\"index\": 0}}, \"metallicFactor\": 0.25}}, \
         \"extensions\": {{\"KHR_materials_emissive_strength\": {{\"emissiveStrength\": 2.0}}}}}}],\n  \
         \"textures\": [{{\"sampler\": 0, \"source\": 0}}],\n  \"samplers\": [{{\"magFilter\": 9729}}],\n  \
         \"images\": [{{\"bufferView\": {img}, \"mimeType\": \"image/png\"}}],\n  \
         \"extras\": {{\"blobView\": {blob}}},\n  \"accessors\": [\n    ",
        prims.join(",\n      "),
        oa + 1,
        r = std::f64::consts::FRAC_1_SQRT_2,
    ))];
    for (i, a) in accessors.into_iter().enumerate() {
        if i > 0 {
            pieces.push(Piece::Lit(",\n    ".into()));
        }
        pieces.extend(a);
    }
    pieces.push(Piece::Lit(format!(
        "\n  ],\n  \"bufferViews\": [\n    {}\n  ],\n  \"buffers\": [{{\"byteLength\": {}",
        views.join(",\n    "),
        bin.len()
    )));
    pieces.push(Piece::Uri(0));
    pieces.push(Piece::Lit(format!(
        "}}, {{\"byteLength\": {}, \"uri\": ",
        data1.len()
    )));
    pieces.push(Piece::Uri(1));
    pieces.push(Piece::Lit("}]\n}\n".into()));
    Asset {
        pieces,
        buffers: [bin, data1],
        pos,
    }
}

fn b64(data: &[u8]) -> String {
    const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for g in data.chunks(3) {
        let v = (g[0] as u32) << 16
            | (*g.get(1).unwrap_or(&0) as u32) << 8
            | *g.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            s.push(if k <= g.len() {
                A[(v >> (18 - 6 * k) & 63) as usize] as char
            } else {
                '='
            });
        }
    }
    s
}

fn unb64(s: &str) -> Vec<u8> {
    const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let s = s.trim_end_matches('=').as_bytes();
    let mut out = Vec::new();
    for c in s.chunks(4) {
        let mut v = 0u32;
        for (k, &ch) in c.iter().enumerate() {
            v |= (A.iter().position(|&a| a == ch).unwrap() as u32) << (18 - 6 * k);
        }
        out.extend_from_slice(&v.to_be_bytes()[1..c.len()]);
    }
    out
}

const DATA_HEAD: &str = "data:application/octet-stream;base64,";

impl Asset {
    fn json(&self, glb: bool, bin_uri: &str) -> String {
        let mut j = String::new();
        for p in &self.pieces {
            match p {
                Piece::Lit(s) => j += s,
                Piece::Bound(a, max) => {
                    let b = self.pos[*a].bounds(&self.buffers[self.pos[*a].buffer])[*max as usize];
                    j += &format!("[{}, {}, {}]", long(b[0]), long(b[1]), long(b[2]));
                }
                Piece::Uri(0) if glb => {}
                Piece::Uri(0) => j += &format!(", \"uri\": \"{bin_uri}\""),
                Piece::Uri(_) => j += &format!("\"{DATA_HEAD}{}\"", b64(&self.buffers[1])),
            }
        }
        j
    }

    fn glb(&self) -> Vec<u8> {
        let mut j = self.json(true, "").into_bytes();
        align(&mut j, b' ');
        let mut bin = self.buffers[0].clone();
        align(&mut bin, 0);
        let mut out = Vec::new();
        out.extend(b"glTF");
        out.extend(2u32.to_le_bytes());
        out.extend(((28 + j.len() + bin.len()) as u32).to_le_bytes());
        out.extend((j.len() as u32).to_le_bytes());
        out.extend(b"JSON");
        out.extend(j);
        out.extend((bin.len() as u32).to_le_bytes());
        out.extend(b"BIN\0");
        out.extend(bin);
        out
    }

    fn write_gltf(&self, dir: &Path, name: &str) -> PathBuf {
        std::fs::write(dir.join("mesh.bin"), &self.buffers[0]).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, self.json(false, "mesh.bin")).unwrap();
        p
    }

    /// Checks an output JSON against the pieces: every literal identical, each min/max the
    /// bounds of the output's data, the URI of buffer 0 `bin_uri` (None: .glb), buffer 1's data
    /// URI changed only in the base64 groups of changed bytes. Returns buffer 1's bytes.
    fn check_json(&self, json: &str, bin_uri: Option<&str>, bin: &[u8]) -> Vec<u8> {
        let mut at = 0;
        let mut bounds_seen = 0;
        let mut oct = Vec::new();
        // The data: URI comes after every min/max: decoded first, to check the bounds.
        let data_uri_start = {
            let k = json.find(DATA_HEAD).expect("buffer 1 is a data URI") + DATA_HEAD.len();
            let e = json[k..].find('"').unwrap() + k;
            &json[k..e]
        };
        let new_oct = unb64(data_uri_start);
        assert_eq!(new_oct.len(), self.buffers[1].len());
        for p in &self.pieces {
            match p {
                Piece::Lit(s) => {
                    assert!(
                        json[at..].starts_with(s.as_str()),
                        "JSON differs at byte {at}: {:?} vs {:?}",
                        &json[at..(at + 80).min(json.len())],
                        &s[..s.len().min(80)]
                    );
                    at += s.len();
                }
                Piece::Bound(a, max) => {
                    let e = json[at..].find(']').unwrap() + at + 1;
                    let nums: Vec<f32> = json[at + 1..e - 1]
                        .split(',')
                        .map(|x| x.trim().parse::<f64>().unwrap() as f32)
                        .collect();
                    let pa = self.pos[*a];
                    let data = if pa.buffer == 0 { bin } else { &new_oct };
                    assert_eq!(
                        nums,
                        pa.bounds(data)[*max as usize],
                        "min/max of POSITION {a}"
                    );
                    // A number keeps its text when its value did not change.
                    let old = pa.bounds(&self.buffers[pa.buffer])[*max as usize];
                    for ((text, n), o) in json[at + 1..e - 1].split(',').zip(&nums).zip(old) {
                        if *n == o {
                            assert_eq!(text.trim(), long(o));
                        } else {
                            assert_eq!(text.trim(), format!("{n:?}"));
                        }
                    }
                    bounds_seen += 1;
                    at = e;
                }
                Piece::Uri(0) => {
                    if let Some(u) = bin_uri {
                        let want = format!(", \"uri\": \"{u}\"");
                        assert!(
                            json[at..].starts_with(&want),
                            "buffer 0's URI: {}",
                            &json[at..at + 40]
                        );
                        at += want.len();
                    }
                }
                Piece::Uri(_) => {
                    let old = b64(&self.buffers[1]);
                    let want_head = format!("\"{DATA_HEAD}");
                    assert!(json[at..].starts_with(&want_head));
                    at += want_head.len();
                    let new = &json[at..at + old.len()];
                    for (i, (a, b)) in old.bytes().zip(new.bytes()).enumerate() {
                        let g = i / 4 * 3;
                        let same = self.buffers[1][g..(g + 3).min(new_oct.len())]
                            == new_oct[g..(g + 3).min(new_oct.len())];
                        if same {
                            assert_eq!(a, b, "base64 character {i} of an unchanged group");
                        }
                    }
                    at += old.len();
                    assert_eq!(&json[at..at + 1], "\"");
                    at += 1;
                    oct = new_oct.clone();
                }
            }
        }
        assert_eq!(bounds_seen, 6);
        assert_eq!(json[at..].trim_end_matches(' '), "", "text after the JSON");
        oct
    }

    /// Every byte outside POSITION data identical; some position bytes changed in each buffer.
    fn check_buffers(&self, bin: &[u8], oct: &[u8]) {
        for (b, new) in [bin, oct].into_iter().enumerate() {
            let old = &self.buffers[b];
            assert!(new.len() >= old.len() && new[old.len()..].iter().all(|&x| x == 0));
            let mut in_pos = vec![false; old.len()];
            for p in self.pos.iter().filter(|p| p.buffer == b) {
                for r in p.ranges() {
                    in_pos[r].iter_mut().for_each(|x| *x = true);
                }
            }
            let mut moved = 0;
            for i in 0..old.len() {
                if in_pos[i] {
                    moved += (old[i] != new[i]) as usize;
                } else {
                    assert_eq!(
                        old[i], new[i],
                        "buffer {b} byte {i} (not a position) changed"
                    );
                }
            }
            assert!(moved > 0, "no position byte of buffer {b} changed");
        }
    }
}

fn glb_chunks(b: &[u8]) -> (String, Vec<u8>) {
    assert_eq!(&b[..4], b"glTF");
    assert_eq!(
        u32::from_le_bytes(b[8..12].try_into().unwrap()) as usize,
        b.len()
    );
    let jl = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    assert_eq!(jl % 4, 0, "JSON chunk padded to 4 bytes");
    assert_eq!(&b[16..20], b"JSON");
    let json = String::from_utf8(b[20..20 + jl].to_vec()).unwrap();
    let at = 20 + jl;
    let bl = u32::from_le_bytes(b[at..at + 4].try_into().unwrap()) as usize;
    assert_eq!(&b[at + 4..at + 8], b"BIN\0");
    assert_eq!(at + 8 + bl, b.len());
    (json, b[at + 8..].to_vec())
}

#[test]
fn glb_keeps_every_byte_but_positions_and_bounds() {
    let a = asset(Spoil::default());
    let d = dir("glb");
    let (input, output) = (d.join("spot.glb"), d.join("marked.glb"));
    std::fs::write(&input, a.glb()).unwrap();
    let e = embed(&input, &output);
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let (json, bin) = glb_chunks(&std::fs::read(&output).unwrap());
    let oct = a.check_json(&json, None, &bin);
    a.check_buffers(&bin, &oct);
    detect_ok(&output);
    // The input was not touched.
    assert_eq!(std::fs::read(&input).unwrap(), a.glb());
}

#[test]
fn gltf_beside_its_input_gets_its_own_bin() {
    let a = asset(Spoil::default());
    let d = dir("beside");
    let input = a.write_gltf(&d, "spot.gltf");
    let output = d.join("marked.gltf");
    let e = embed(&input, &output);
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let json = std::fs::read_to_string(&output).unwrap();
    let bin = std::fs::read(d.join("marked.bin")).unwrap();
    let oct = a.check_json(&json, Some("marked.bin"), &bin);
    a.check_buffers(&bin, &oct);
    detect_ok(&output);
    // The input and its .bin are as they were.
    assert_eq!(std::fs::read(d.join("mesh.bin")).unwrap(), a.buffers[0]);
    assert_eq!(
        std::fs::read_to_string(&input).unwrap(),
        a.json(false, "mesh.bin")
    );
    detect_ok(&d.join("marked.gltf"));
}

#[test]
fn gltf_elsewhere_and_in_place_keep_the_uri() {
    let a = asset(Spoil::default());
    let (d, o) = (dir("src"), dir("out"));
    let input = a.write_gltf(&d, "spot.gltf");
    let output = o.join("spot.gltf");
    let e = embed(&input, &output);
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let json = std::fs::read_to_string(&output).unwrap();
    let bin = std::fs::read(o.join("mesh.bin")).unwrap();
    let oct = a.check_json(&json, Some("mesh.bin"), &bin);
    a.check_buffers(&bin, &oct);
    detect_ok(&output);
    assert_eq!(std::fs::read(d.join("mesh.bin")).unwrap(), a.buffers[0]);

    // In place: the .gltf and its .bin replaced, nothing else written.
    let e = embed(&input, &input);
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let json = std::fs::read_to_string(&input).unwrap();
    let bin = std::fs::read(d.join("mesh.bin")).unwrap();
    let oct = a.check_json(&json, Some("mesh.bin"), &bin);
    a.check_buffers(&bin, &oct);
    detect_ok(&input);
    let mut names: Vec<String> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names, ["mesh.bin", "spot.gltf"]);
}

#[test]
fn unchanged_positions_rewrite_to_the_same_bytes() {
    let a = asset(Spoil::default());
    let glb = a.glb();
    let f = spectralmark::formats::parse(spectralmark::formats::Kind::Glb, &glb).unwrap();
    // 2 spot halves (sharing their cut) and an octahedron; the points primitive adds nothing.
    let (_, t) = common::load("spot.obj");
    assert_eq!(f.triangles.len(), t.len() + 8);
    assert_eq!(f.polygons, t.len() + 8);
    assert!(f.rewrite(&f.positions).unwrap() == glb);
    // The world frame: spot as loaded (to f32 rounding through its node's inverse transform).
    let (p, _) = common::load("spot.obj");
    let n0 = a.pos[0].count + a.pos[1].count;
    let lo = (0..3).map(|k| {
        f.positions
            .iter()
            .take(n0)
            .map(|q| q[k])
            .fold(f64::INFINITY, f64::min)
    });
    let plo = (0..3).map(|k| p.iter().map(|q| q[k]).fold(f64::INFINITY, f64::min));
    for (x, y) in lo.zip(plo) {
        assert!((x - y).abs() < 1e-5, "world bounds {x} vs spot's {y}");
    }
    // The octahedron's +x vertex (0.125, 0, 0) through node 1, (x, y, z) -> (x + 0.25, -z + 0.5,
    // y), then its parent node 0, v -> 2 R v + (0.5, -1, 2) with R (x, y, z) -> (z, y, -x).
    let o = f.positions[f.positions.len() - 6];
    let n1 = [0.125 + 0.25, 0.5, 0.0];
    let want = [2.0 * n1[2] + 0.5, 2.0 * n1[1] - 1.0, -2.0 * n1[0] + 2.0];
    for k in 0..3 {
        assert!((o[k] - want[k]).abs() < 1e-9, "{o:?} vs {want:?}");
    }

    // The .gltf (external .bin) written with its own positions: both files byte-identical.
    let d = dir("same");
    let input = a.write_gltf(&d, "spot.gltf");
    let f = spectralmark::formats::read(s(&input)).unwrap();
    f.write(s(&input), &f.positions).unwrap();
    assert_eq!(std::fs::read(d.join("mesh.bin")).unwrap(), a.buffers[0]);
    assert_eq!(
        std::fs::read_to_string(&input).unwrap(),
        a.json(false, "mesh.bin")
    );
}

#[test]
fn bad_input_is_refused_with_no_output() {
    let d = dir("bad");
    let good = asset(Spoil::default()).glb();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "truncated.glb",
            good[..good.len() - 10].to_vec(),
            "truncated",
        ),
        ("header.glb", good[..7].to_vec(), "truncated"),
        (
            "json.glb",
            {
                let mut g = good.clone();
                g[20] = b'[';
                g
            },
            "bad glTF JSON",
        ),
        (
            "range.glb",
            asset(Spoil {
                count_too_large: true,
                ..Default::default()
            })
            .glb(),
            "do not fit",
        ),
        (
            "nan.glb",
            asset(Spoil {
                nan_position: true,
                ..Default::default()
            })
            .glb(),
            "not finite",
        ),
        (
            "sparse.glb",
            asset(Spoil {
                sparse: true,
                ..Default::default()
            })
            .glb(),
            "sparse",
        ),
        (
            "draco.glb",
            asset(Spoil {
                draco: true,
                ..Default::default()
            })
            .glb(),
            "KHR_draco_mesh_compression",
        ),
        (
            "u32-positions.glb",
            asset(Spoil {
                quantised: true,
                ..Default::default()
            })
            .glb(),
            "not float32 or an integer type of KHR_mesh_quantization",
        ),
    ];
    for (name, bytes, message) in cases {
        let input = d.join(name);
        std::fs::write(&input, &bytes).unwrap();
        let output = d.join(format!("out-{name}"));
        let e = embed(&input, &output);
        let err = String::from_utf8_lossy(&e.stderr);
        assert_eq!(e.status.code(), Some(3), "{name}: {err}");
        assert!(err.contains(message), "{name}: {err}");
        assert!(!output.exists(), "{name}: an output was written");
    }
    // A .gltf whose .bin is missing or short.
    let a = asset(Spoil::default());
    let input = a.write_gltf(&d, "nobin.gltf");
    std::fs::write(d.join("mesh.bin"), &a.buffers[0][..100]).unwrap();
    let e = embed(&input, &d.join("out.gltf"));
    assert_eq!(e.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&e.stderr).contains("byteLength"));
    std::fs::remove_file(d.join("mesh.bin")).unwrap();
    let e = embed(&input, &d.join("out.gltf"));
    assert_eq!(e.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&e.stderr).contains("URI \"mesh.bin\" cannot be read"));
    assert!(!d.join("out.gltf").exists() && !d.join("out.bin").exists());
}

#[test]
fn other_formats_convert_to_gltf_and_back() {
    // An OBJ written as .glb and .gltf (a minimal file) carries the mark; a .glb back to OBJ too.
    let d = dir("convert");
    let src = common::mesh_path("spot.obj");
    for name in ["spot.glb", "spot.gltf"] {
        let out = d.join(name);
        let e = embed(&src, &out);
        assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
        detect_ok(&out);
    }
    let a = asset(Spoil::default());
    let input = d.join("asset.glb");
    std::fs::write(&input, a.glb()).unwrap();
    let out = d.join("asset.obj");
    let e = embed(&input, &out);
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    detect_ok(&out);
}

/// The fuzz target's property (fuzz/fuzz_targets/parse_gltf.rs) on seeded mutations of its
/// seeds: no panic; what parses rewrites with its own positions to the very same bytes, and
/// with moved positions to a file that reads back with those positions (to float32) and the
/// same triangles.
#[test]
fn mutated_seeds_parse_or_fail_cleanly() {
    use spectralmark::formats::{Kind, parse};
    let seeds = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus/parse_gltf");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&seeds)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_str()
                .unwrap()
                .starts_with("seed-")
        })
        .collect();
    names.sort();
    assert!(names.len() >= 4);
    let mut rng = common::Rng(26);
    let (mut parsed, mut tried) = (0, 0);
    for name in &names {
        let seed = std::fs::read(name).unwrap();
        let kind = if seed.starts_with(b"glTF") {
            Kind::Glb
        } else {
            Kind::Gltf
        };
        for round in 0..400 {
            let mut b = seed.clone();
            if round > 0 {
                for _ in 0..1 + rng.next_u64() % 3 {
                    let at = rng.next_u64() as usize % b.len();
                    match rng.next_u64() % 5 {
                        0 => b[at] = rng.next_u64() as u8,
                        1 => b[at] = b"0123456789-.e,[]{}\""[rng.next_u64() as usize % 19],
                        2 => b.truncate(at.max(1)),
                        3 => {
                            b.remove(at);
                        }
                        _ => b.insert(at, b"0123456789 ,"[rng.next_u64() as usize % 12]),
                    }
                }
            }
            tried += 1;
            let Ok(f) = parse(kind, &b) else {
                assert!(round > 0, "seed {} does not parse", name.display());
                continue;
            };
            parsed += 1;
            let n = f.positions.len();
            assert!(f.triangles.iter().flatten().all(|&i| (i as usize) < n));
            assert!(f.rewrite(&f.positions).unwrap() == b, "identity rewrite");
            let moved: Vec<[f64; 3]> = f.positions.iter().map(|p| p.map(|c| c + 0.001)).collect();
            let Ok(out) = f.rewrite(&moved) else { continue };
            let g = parse(kind, &out).expect("a rewritten file parses");
            assert_eq!(g.triangles, f.triangles);
            // What the file holds: float32, or a quantised file's integers (exactly those).
            let held = f.as_written(&moved).unwrap().0;
            for (a, b) in g.positions.iter().zip(&held) {
                for k in 0..3 {
                    assert!(
                        (a[k] - b[k]).abs() <= 1e-5 * (1.0 + b[k].abs()),
                        "{a:?} vs {b:?}"
                    );
                }
            }
        }
    }
    // The mutations reach both outcomes.
    assert!(
        parsed > names.len() && parsed < tried,
        "{parsed} of {tried} parsed"
    );
}
