//! glTF 2.0 (Khronos, "glTF 2.0 Specification", 2021): `.gltf` (JSON with its buffers in
//! `.bin` files or `data:` URIs) and `.glb` (the binary container: a 12-byte header, a JSON
//! chunk, a BIN chunk). Read for the analysis and rewritten so that only the bytes of the
//! POSITION data and the numbers of those accessors' `min`/`max` change.
//!
//! # What is read
//! Every triangle primitive (`mode` 4, the default; with or without `indices`) of every mesh
//! is one object for the analysis, as the groups of an OBJ file are: its vertices are the
//! stored POSITION elements, one analysis vertex per distinct storage location (buffer and byte
//! offset), so an accessor shared by several primitives, or two accessors over the same bytes,
//! give one vertex that moves once. Copies of a point at UV or normal seams (distinct storage,
//! equal coordinates) are separate vertices here; the library welds exact duplicates itself
//! and moves them together (`Mesh::new`, `Topology::welded_duplicates`), so seams stay
//! closed. Primitives of other modes (points, lines, strips, fans) are kept and ignored.
//!
//! # Node transforms
//! The analysis sees the scene as it is displayed: each mesh in the world frame of its first
//! instance, in the order: the default scene (`scene`, else scene 0), then the other scenes,
//! each depth first through its root nodes and their children in order (matrix, or T·R·S,
//! through the hierarchy). A mesh instanced by several nodes is analysed once, in its first
//! instance's frame (the others show the same, moved, data); a mesh no node uses is analysed
//! in its own frame; a storage location is analysed in the frame of the first mesh that reaches
//! it. Moved positions go back to that frame's local coordinates by the inverse transform
//! (refused when singular) and are stored as float32; a position the embedding did not move
//! keeps its bytes.
//!
//! # Byte-exact rewrite
//! The output has the input's bytes except: (1) the 12 bytes of each moved position; (2) the
//! numbers of the POSITION accessors' `min` and `max` (required by the specification) of
//! each accessor whose data changed, recomputed from the written data, each number whose float32 value changed being replaced
//! by the shortest decimal that reads back as that float32 (`{:?}`: `0.25`, `-1.0`, `1e-7`),
//! everything around it (spaces, other numbers, key order) kept; an absent `min`/`max` stays
//! absent; (3) for a `data:` URI buffer, the base64 characters of the 3-byte groups that
//! changed (when the URI contains JSON escapes, such as `\/`, the whole URI string is written
//! anew); (4) in a `.glb`, the JSON chunk's length when the patched text is longer or shorter:
//! padding spaces to a multiple of 4 as the specification requires, the file length in the
//! header; (5) in a `.gltf` written beside its input under another name, the URI of each
//! changed `.bin` buffer (see below). Unknown GLB chunks are kept in place.
//!
//! # Files of a `.gltf`
//! A changed external buffer is written beside the output `.gltf` at its URI; when that is a
//! file the input itself reads (another name in the same directory), it would change the input
//! under it: the buffer is then named after the output (`out.bin`, `out-1.bin`, ...) and its
//! URI in the JSON changed to that name. Files that do not change (other buffers, images) are
//! neither copied nor written: an output in another directory needs them beside it. The
//! buffers are written first, the `.gltf` last, each atomically (`atomic_write`), all of them
//! complete in temporary files before the first rename. [`GltfFile::rewrite`] (one file of
//! bytes) serves a `.glb` and a `.gltf` whose changed buffers are `data:` URIs; so does
//! `formats::parse` (bytes, no path: the CLI's `--batch` mode), where an external buffer that
//! holds POSITION or index data is refused. Writing another extension than the input's (`.glb`
//! from `.gltf` too) writes the minimal file of positions and triangles ([`plain`]).
//!
//! # Refused, with a message
//! Truncated or malformed GLB or JSON; indices or views outside their buffers; non-finite
//! positions or transforms; sparse POSITION or index accessors; Draco
//! (`KHR_draco_mesh_compression`) and meshopt (`EXT_meshopt_compression`) compression;
//! quantised positions (`KHR_mesh_quantization`: integer components) — dequantise first; POSITION
//! data sharing bytes with another accessor or an image; buffers by URLs other than relative
//! paths and `data:`.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------------------------
// JSON with byte spans (RFC 8259): the rewrite patches numbers and strings in place, so every
// value keeps the range of the text it came from.

#[derive(Debug)]
enum J {
    Null,
    Bool,
    Num(f64),
    Str(String),
    Arr(Vec<Node>),
    Obj(Vec<(String, Node)>),
}

#[derive(Debug)]
struct Node {
    v: J,
    start: usize,
    end: usize,
}

/// Nesting beyond this is refused (a parser recursing on `[[[[...` would overflow its stack).
const MAX_DEPTH: usize = 128;

struct Parser<'a> {
    b: &'a [u8],
    i: usize,
}

impl Parser<'_> {
    fn err(&self, what: &str) -> String {
        format!("bad glTF JSON at byte {}: {what}", self.i)
    }
    fn ws(&mut self) {
        while self.i < self.b.len() && matches!(self.b[self.i], b' ' | b'\t' | b'\n' | b'\r') {
            self.i += 1;
        }
    }
    fn value(&mut self, depth: usize) -> Result<Node, String> {
        if depth > MAX_DEPTH {
            return Err(self.err("nested too deeply"));
        }
        self.ws();
        let start = self.i;
        let v = match self.b.get(self.i) {
            None => return Err(self.err("unexpected end")),
            Some(b'{') => {
                self.i += 1;
                let mut items = Vec::new();
                self.ws();
                if self.b.get(self.i) == Some(&b'}') {
                    self.i += 1;
                } else {
                    loop {
                        self.ws();
                        if self.b.get(self.i) != Some(&b'"') {
                            return Err(self.err("expected a key"));
                        }
                        let k = self.string()?;
                        self.ws();
                        if self.b.get(self.i) != Some(&b':') {
                            return Err(self.err("expected ':'"));
                        }
                        self.i += 1;
                        let v = self.value(depth + 1)?;
                        items.push((k, v));
                        self.ws();
                        match self.b.get(self.i) {
                            Some(b',') => self.i += 1,
                            Some(b'}') => {
                                self.i += 1;
                                break;
                            }
                            _ => return Err(self.err("expected ',' or '}'")),
                        }
                    }
                }
                J::Obj(items)
            }
            Some(b'[') => {
                self.i += 1;
                let mut items = Vec::new();
                self.ws();
                if self.b.get(self.i) == Some(&b']') {
                    self.i += 1;
                } else {
                    loop {
                        items.push(self.value(depth + 1)?);
                        self.ws();
                        match self.b.get(self.i) {
                            Some(b',') => self.i += 1,
                            Some(b']') => {
                                self.i += 1;
                                break;
                            }
                            _ => return Err(self.err("expected ',' or ']'")),
                        }
                    }
                }
                J::Arr(items)
            }
            Some(b'"') => J::Str(self.string()?),
            Some(b't') => self.word("true", J::Bool)?,
            Some(b'f') => self.word("false", J::Bool)?,
            Some(b'n') => self.word("null", J::Null)?,
            Some(b'-' | b'0'..=b'9') => J::Num(self.number()?),
            Some(_) => return Err(self.err("unexpected character")),
        };
        Ok(Node {
            v,
            start,
            end: self.i,
        })
    }
    fn word(&mut self, w: &str, v: J) -> Result<J, String> {
        if self.b[self.i..].starts_with(w.as_bytes()) {
            self.i += w.len();
            Ok(v)
        } else {
            Err(self.err("unexpected word"))
        }
    }
    fn number(&mut self) -> Result<f64, String> {
        let s = self.i;
        let digits = |p: &mut Self| {
            let a = p.i;
            while p.i < p.b.len() && p.b[p.i].is_ascii_digit() {
                p.i += 1;
            }
            p.i > a
        };
        if self.b.get(self.i) == Some(&b'-') {
            self.i += 1;
        }
        if self.b.get(self.i) == Some(&b'0') {
            self.i += 1;
        } else if !digits(self) {
            return Err(self.err("bad number"));
        }
        if self.b.get(self.i) == Some(&b'.') {
            self.i += 1;
            if !digits(self) {
                return Err(self.err("bad number"));
            }
        }
        if matches!(self.b.get(self.i), Some(b'e' | b'E')) {
            self.i += 1;
            if matches!(self.b.get(self.i), Some(b'+' | b'-')) {
                self.i += 1;
            }
            if !digits(self) {
                return Err(self.err("bad number"));
            }
        }
        std::str::from_utf8(&self.b[s..self.i])
            .ok()
            .and_then(|t| t.parse().ok())
            .ok_or_else(|| self.err("bad number"))
    }
    fn hex4(&mut self) -> Result<u32, String> {
        let h = self
            .b
            .get(self.i..self.i + 4)
            .and_then(|h| std::str::from_utf8(h).ok())
            .and_then(|h| u32::from_str_radix(h, 16).ok())
            .ok_or_else(|| self.err("bad \\u escape"))?;
        self.i += 4;
        Ok(h)
    }
    fn string(&mut self) -> Result<String, String> {
        self.i += 1; // the opening quote
        let mut out = Vec::new();
        loop {
            let c = *self
                .b
                .get(self.i)
                .ok_or_else(|| self.err("unterminated string"))?;
            self.i += 1;
            match c {
                b'"' => break,
                b'\\' => {
                    let e = *self.b.get(self.i).ok_or_else(|| self.err("bad escape"))?;
                    self.i += 1;
                    let ch = match e {
                        b'"' => '"',
                        b'\\' => '\\',
                        b'/' => '/',
                        b'b' => '\u{8}',
                        b'f' => '\u{c}',
                        b'n' => '\n',
                        b'r' => '\r',
                        b't' => '\t',
                        b'u' => {
                            let mut u = self.hex4()?;
                            if (0xD800..0xDC00).contains(&u) && self.b[self.i..].starts_with(b"\\u")
                            {
                                let back = self.i;
                                self.i += 2;
                                let lo = self.hex4()?;
                                if (0xDC00..0xE000).contains(&lo) {
                                    u = 0x10000 + ((u - 0xD800) << 10) + (lo - 0xDC00);
                                } else {
                                    self.i = back;
                                }
                            }
                            char::from_u32(u).unwrap_or('\u{FFFD}')
                        }
                        _ => return Err(self.err("bad escape")),
                    };
                    let mut buf = [0; 4];
                    out.extend_from_slice(ch.encode_utf8(&mut buf).as_bytes());
                }
                0..=0x1f => return Err(self.err("control character in a string")),
                _ => out.push(c),
            }
        }
        // The whole text was checked to be UTF-8 and escapes give whole characters.
        String::from_utf8(out).map_err(|_| self.err("string is not UTF-8"))
    }
}

fn parse_json(text: &[u8]) -> Result<Node, String> {
    std::str::from_utf8(text).map_err(|e| format!("glTF JSON is not UTF-8: {e}"))?;
    let mut p = Parser { b: text, i: 0 };
    // A byte order mark is not allowed by the specification but written by some tools.
    if text.starts_with("\u{feff}".as_bytes()) {
        p.i = 3;
    }
    let root = p.value(0)?;
    p.ws();
    // A GLB JSON chunk is padded with spaces (handled by `ws`); some writers pad with NULs.
    while p.i < text.len() && text[p.i] == 0 {
        p.i += 1;
    }
    if p.i != text.len() {
        return Err(p.err("text after the JSON value"));
    }
    Ok(root)
}

impl Node {
    fn get(&self, key: &str) -> Option<&Node> {
        match &self.v {
            // The last of duplicate keys, as most JSON readers do.
            J::Obj(items) => items.iter().rev().find(|(k, _)| k == key).map(|(_, v)| v),
            _ => None,
        }
    }
    fn arr(&self) -> Option<&[Node]> {
        match &self.v {
            J::Arr(a) => Some(a),
            _ => None,
        }
    }
    fn num(&self) -> Option<f64> {
        match self.v {
            J::Num(x) => Some(x),
            _ => None,
        }
    }
    fn str(&self) -> Option<&str> {
        match &self.v {
            J::Str(s) => Some(s),
            _ => None,
        }
    }
    /// A non-negative integer (glTF indices, counts, offsets).
    fn index(&self) -> Option<usize> {
        self.num()
            .filter(|x| *x >= 0.0 && x.fract() == 0.0 && *x <= 9.007_199_254_740_992e15)
            .map(|x| x as usize)
    }
}

/// The array `root[key]` (absent: empty), refused when not an array.
fn list<'a>(root: &'a Node, key: &str) -> Result<&'a [Node], String> {
    match root.get(key) {
        None => Ok(&[]),
        Some(n) => n
            .arr()
            .ok_or_else(|| format!("glTF '{key}' is not an array")),
    }
}

/// `obj[key]` as an index or size; `default` when absent.
fn field(obj: &Node, key: &str, default: Option<usize>, what: &str) -> Result<usize, String> {
    match obj.get(key) {
        None => default.ok_or_else(|| format!("{what} has no '{key}'")),
        Some(n) => n
            .index()
            .ok_or_else(|| format!("{what}: '{key}' is not a non-negative integer")),
    }
}

fn has_extension(obj: &Node, names: &[&str]) -> Option<String> {
    let ext = obj.get("extensions")?;
    names
        .iter()
        .find(|n| ext.get(n).is_some())
        .map(|n| n.to_string())
}

// ---------------------------------------------------------------------------------------------
// Affine transforms: rows of a 3×4 matrix, x' = A x + t.

type Affine = [[f64; 4]; 3];

const IDENTITY: Affine = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
];

fn compose(a: &Affine, b: &Affine) -> Affine {
    let mut m = [[0.0; 4]; 3];
    for r in 0..3 {
        for c in 0..4 {
            m[r][c] =
                (0..3).map(|k| a[r][k] * b[k][c]).sum::<f64>() + if c == 3 { a[r][3] } else { 0.0 };
        }
    }
    m
}

fn apply(m: &Affine, p: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|r| m[r][0] * p[0] + m[r][1] * p[1] + m[r][2] * p[2] + m[r][3])
}

fn inverse(m: &Affine) -> Option<Affine> {
    let a = |r: usize, c: usize| m[r][c];
    let cof = |r: usize, c: usize| {
        let (r1, r2) = ((r + 1) % 3, (r + 2) % 3);
        let (c1, c2) = ((c + 1) % 3, (c + 2) % 3);
        a(r1, c1) * a(r2, c2) - a(r1, c2) * a(r2, c1)
    };
    let det = a(0, 0) * cof(0, 0) + a(0, 1) * cof(0, 1) + a(0, 2) * cof(0, 2);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    // The adjugate is the transposed cofactor matrix; then t' = -A⁻¹ t.
    let mut inv: Affine = std::array::from_fn(|r| {
        let row: [f64; 3] = std::array::from_fn(|c| cof(c, r) / det);
        [row[0], row[1], row[2], 0.0]
    });
    for row in inv.iter_mut() {
        row[3] = -(0..3).map(|k| row[k] * m[k][3]).sum::<f64>();
    }
    inv.iter().flatten().all(|x| x.is_finite()).then_some(inv)
}

fn numbers<const N: usize>(n: &Node, what: &str) -> Result<[f64; N], String> {
    let a = n
        .arr()
        .filter(|a| a.len() == N)
        .ok_or_else(|| format!("{what} is not an array of {N} numbers"))?;
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x
            .num()
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("{what} is not an array of {N} finite numbers"))?;
    }
    Ok(out)
}

/// A node's local transform: `matrix` (column-major, affine), else T·R·S.
fn local_transform(node: &Node, i: usize) -> Result<Affine, String> {
    let what = |k: &str| format!("node {i}: '{k}'");
    if let Some(m) = node.get("matrix") {
        let a: [f64; 16] = numbers(m, &what("matrix"))?;
        if a[3].abs() > 1e-9
            || a[7].abs() > 1e-9
            || a[11].abs() > 1e-9
            || (a[15] - 1.0).abs() > 1e-9
        {
            return Err(format!(
                "node {i}: 'matrix' is not affine (its last row is not 0 0 0 1)"
            ));
        }
        return Ok(std::array::from_fn(|r| {
            std::array::from_fn(|c| a[c * 4 + r])
        }));
    }
    let t: [f64; 3] = match node.get("translation") {
        Some(n) => numbers(n, &what("translation"))?,
        None => [0.0; 3],
    };
    let q: [f64; 4] = match node.get("rotation") {
        Some(n) => numbers(n, &what("rotation"))?,
        None => [0.0, 0.0, 0.0, 1.0],
    };
    let s: [f64; 3] = match node.get("scale") {
        Some(n) => numbers(n, &what("scale"))?,
        None => [1.0; 3],
    };
    let len = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if len == 0.0 || !len.is_finite() {
        return Err(format!(
            "node {i}: 'rotation' is the zero quaternion or overflows"
        ));
    }
    // Unit quaternion (x, y, z, w) to a rotation matrix; normalised, as viewers do.
    let [x, y, z, w] = q.map(|c| c / len);
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    Ok(std::array::from_fn(|row| {
        [r[row][0] * s[0], r[row][1] * s[1], r[row][2] * s[2], t[row]]
    }))
}

/// The world transform of each mesh's first instance (see the module documentation).
fn mesh_frames(root: &Node, meshes: usize) -> Result<Vec<Option<Affine>>, String> {
    let nodes = list(root, "nodes")?;
    let scenes = list(root, "scenes")?;
    let mut order: Vec<usize> = (0..scenes.len()).collect();
    if let Some(s) = root.get("scene") {
        let s = s
            .index()
            .filter(|&s| s < scenes.len())
            .ok_or("glTF 'scene' is not the index of a scene")?;
        order.retain(|&k| k != s);
        order.insert(0, s);
    }
    let mut frame = vec![None; meshes];
    // Each node is visited once (a node has one parent in a valid file): a cycle or a node
    // listed twice cannot loop or blow up.
    let mut seen = vec![false; nodes.len()];
    for s in order {
        let roots = list(&scenes[s], "nodes").map_err(|e| format!("scene {s}: {e}"))?;
        let mut stack: Vec<(usize, Affine)> = Vec::new();
        for r in roots.iter().rev() {
            let r = r
                .index()
                .filter(|&r| r < nodes.len())
                .ok_or_else(|| format!("scene {s} lists a node that does not exist"))?;
            stack.push((r, IDENTITY));
        }
        while let Some((n, parent)) = stack.pop() {
            if std::mem::replace(&mut seen[n], true) {
                continue;
            }
            let node = &nodes[n];
            let world = compose(&parent, &local_transform(node, n)?);
            if let Some(m) = node.get("mesh") {
                let m = m
                    .index()
                    .filter(|&m| m < meshes)
                    .ok_or_else(|| format!("node {n}: 'mesh' is not the index of a mesh"))?;
                if frame[m].is_none() {
                    frame[m] = Some(world);
                }
            }
            for c in list(node, "children")?.iter().rev() {
                let c = c
                    .index()
                    .filter(|&c| c < nodes.len())
                    .ok_or_else(|| format!("node {n} has a child that does not exist"))?;
                stack.push((c, world));
            }
        }
    }
    Ok(frame)
}

// ---------------------------------------------------------------------------------------------
// Buffers and base64 (RFC 4648, standard alphabet).

enum Source {
    /// The GLB BIN chunk.
    Bin,
    /// A `data:...;base64,` URI: the byte range of the base64 text in the JSON, or None when the
    /// JSON string has escapes (the whole string is then written anew), and the string's span.
    Data {
        b64: Option<std::ops::Range<usize>>,
        string: std::ops::Range<usize>,
        head: String,
    },
    /// A relative file URI, decoded to a path, and the span of the URI string in the JSON.
    File {
        path: PathBuf,
        rel: String,
        string: std::ops::Range<usize>,
    },
    /// A buffer whose bytes cannot be had (no URI in a .gltf, an external file when only bytes
    /// were given): an error only if POSITION or index data live in it.
    Unavailable(String),
}

struct Buffer {
    src: Source,
    data: Vec<u8>,
}

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

fn b64_decode(s: &[u8]) -> Option<Vec<u8>> {
    let s = match s.iter().position(|&c| c == b'=') {
        Some(p) if s[p..].iter().all(|&c| c == b'=') && s.len() - p <= 2 => &s[..p],
        Some(_) => return None,
        None => s,
    };
    if s.len() % 4 == 1 {
        return None;
    }
    let val = |c: u8| B64.iter().position(|&b| b == c).map(|v| v as u32);
    let mut out = Vec::with_capacity(s.len() / 4 * 3 + 2);
    for chunk in s.chunks(4) {
        let mut acc = 0u32;
        for (k, &c) in chunk.iter().enumerate() {
            acc |= val(c)? << (18 - 6 * k);
        }
        let bytes = acc.to_be_bytes();
        out.extend_from_slice(&bytes[1..chunk.len()]);
    }
    Some(out)
}

/// Base64 of one group of 1-3 bytes, as `width` characters (4 with padding, else 2-4).
fn b64_group(g: &[u8], width: usize, out: &mut String) {
    let acc = (g[0] as u32) << 16
        | (*g.get(1).unwrap_or(&0) as u32) << 8
        | *g.get(2).unwrap_or(&0) as u32;
    for k in 0..width {
        let c = if k <= g.len() {
            B64[(acc >> (18 - 6 * k) & 63) as usize]
        } else {
            b'='
        };
        out.push(c as char);
    }
}

fn b64_encode(data: &[u8]) -> String {
    let mut s = String::with_capacity(data.len().div_ceil(3) * 4);
    for g in data.chunks(3) {
        b64_group(g, 4, &mut s);
    }
    s
}

/// `scheme:` at the start of a URI (RFC 3986: a letter, then letters, digits, `+-.`).
fn has_scheme(uri: &str) -> bool {
    let b = uri.as_bytes();
    let n = b
        .iter()
        .take_while(|c| c.is_ascii_alphanumeric() || b"+-.".contains(c))
        .count();
    n > 0 && b[0].is_ascii_alphabetic() && b.get(n) == Some(&b':')
}

fn percent_decode(uri: &str) -> Option<String> {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let h = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(h, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

fn percent_encode(name: &str) -> String {
    let mut s = String::new();
    for &c in name.as_bytes() {
        if c.is_ascii_alphanumeric() || b"-._~".contains(&c) {
            s.push(c as char);
        } else {
            let _ = write!(s, "%{c:02X}");
        }
    }
    s
}

// ---------------------------------------------------------------------------------------------
// The file.

/// JSON patches: (byte range, new text), sorted and disjoint.
type Patches = Vec<(std::ops::Range<usize>, String)>;

/// A buffer view: buffer, byte offset, byte length, byte stride, and its JSON.
type View<'a> = (usize, usize, usize, Option<usize>, &'a Node);

/// One POSITION accessor: its analysis vertices in element order, and its min/max numbers.
struct PosAccessor {
    vertices: Vec<u32>,
    /// Spans and float32 values of the 3 numbers of `min` and of `max`, when present.
    bounds: [Option<[(std::ops::Range<usize>, f32); 3]>; 2],
}

/// A stored position: where its 12 bytes are, and the frame it is analysed in.
struct Stored {
    buffer: usize,
    offset: usize,
    frame: usize,
}

/// A glTF or GLB file as read, with what its rewrite needs.
pub struct GltfFile {
    glb: bool,
    /// The path read from (None: parsed from bytes, no external buffers).
    origin: Option<PathBuf>,
    /// The whole input (GLB: for its chunks).
    raw: Vec<u8>,
    /// The JSON text (GLB: the JSON chunk's data, with its padding) and where it is in `raw`.
    json: std::ops::Range<usize>,
    buffers: Vec<Buffer>,
    stored: Vec<Stored>,
    /// World transform (for reading) and its inverse (for writing) of each frame.
    frames: Vec<(Affine, Affine)>,
    accessors: Vec<PosAccessor>,
    /// The world positions as read (a vertex given back unchanged keeps its bytes).
    original: Vec<[f64; 3]>,
}

/// What `parse` gives: the file, its world positions, triangles and triangle count.
pub struct Read {
    pub file: GltfFile,
    pub positions: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

const GLB_MAGIC: u32 = 0x4654_6C67; // "glTF"
const CHUNK_JSON: u32 = 0x4E4F_534A; // "JSON"
const CHUNK_BIN: u32 = 0x004E_4942; // "BIN\0"

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

/// The GLB chunks: (type, data range), checked to fit the file.
fn glb_chunks(b: &[u8]) -> Result<Vec<(u32, std::ops::Range<usize>)>, String> {
    if b.len() < 12 {
        return Err(format!(
            "truncated GLB: {} bytes, the header alone is 12",
            b.len()
        ));
    }
    if u32_at(b, 0) != GLB_MAGIC {
        return Err("not a GLB file (no 'glTF' magic)".into());
    }
    let version = u32_at(b, 4);
    if version != 2 {
        return Err(format!("GLB version {version}: only glTF 2.0 is read"));
    }
    let length = u32_at(b, 8) as usize;
    if length != b.len() {
        return Err(format!(
            "truncated or padded GLB: its header gives {length} bytes, the file has {}",
            b.len()
        ));
    }
    let mut chunks = Vec::new();
    let mut at = 12;
    while at < b.len() {
        if b.len() - at < 8 {
            return Err(format!(
                "truncated GLB: a chunk header at byte {at} is cut off"
            ));
        }
        let (len, ty) = (u32_at(b, at) as usize, u32_at(b, at + 4));
        let data = at + 8..at + 8 + len;
        if data.end > b.len() {
            return Err(format!(
                "truncated GLB: a chunk of {len} bytes at byte {at}, but the file ends at {}",
                b.len()
            ));
        }
        chunks.push((ty, data.clone()));
        at = data.end;
    }
    match chunks.first() {
        Some((CHUNK_JSON, _)) => {}
        _ => return Err("bad GLB: its first chunk is not JSON".into()),
    }
    if chunks.iter().skip(2).any(|(t, _)| *t == CHUNK_BIN)
        || chunks.iter().skip(1).any(|(t, _)| *t == CHUNK_JSON)
    {
        return Err("bad GLB: a second JSON chunk, or a BIN chunk that is not the second".into());
    }
    Ok(chunks)
}

/// Parses a `.gltf` (`glb` false) or `.glb` read from `origin`. External buffers are read
/// relative to its directory; without a path they are unavailable (an error if needed).
pub fn parse(bytes: &[u8], glb: bool, origin: Option<&Path>) -> Result<Read, String> {
    let base = origin.map(|p| match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    });
    let (json, bin) = if glb {
        let chunks = glb_chunks(bytes)?;
        let bin = chunks
            .get(1)
            .filter(|(t, _)| *t == CHUNK_BIN)
            .map(|(_, r)| r.clone());
        (chunks[0].1.clone(), bin)
    } else {
        (0..bytes.len(), None)
    };
    let text = &bytes[json.clone()];
    let root = parse_json(text)?;
    if !matches!(root.v, J::Obj(_)) {
        return Err("glTF JSON is not an object".into());
    }
    let version = root
        .get("asset")
        .and_then(|a| a.get("version"))
        .and_then(Node::str)
        .ok_or("glTF has no asset.version")?;
    if !version.starts_with("2.") {
        return Err(format!("glTF version {version}: only 2.x is read"));
    }
    for e in list(&root, "extensionsRequired")? {
        if let Some(
            name @ ("KHR_draco_mesh_compression"
            | "EXT_meshopt_compression"
            | "KHR_meshopt_compression"),
        ) = e.str()
        {
            return Err(format!(
                "glTF requires {name}: compressed geometry is not supported (decompress it first)"
            ));
        }
    }

    // Buffers.
    let mut buffers = Vec::new();
    for (i, b) in list(&root, "buffers")?.iter().enumerate() {
        let len = field(b, "byteLength", None, &format!("buffer {i}"))?;
        let (src, data) = match b.get("uri") {
            None if glb && i == 0 => match &bin {
                Some(r) => (Source::Bin, bytes[r.clone()].to_vec()),
                None => (
                    Source::Unavailable("the GLB has no BIN chunk".into()),
                    Vec::new(),
                ),
            },
            None => (Source::Unavailable("it has no URI".into()), Vec::new()),
            Some(u) => {
                let uri = u
                    .str()
                    .ok_or_else(|| format!("buffer {i}: 'uri' is not a string"))?;
                let string = u.start..u.end;
                if let Some(rest) = uri.strip_prefix("data:") {
                    let comma = rest
                        .find(',')
                        .ok_or_else(|| format!("buffer {i}: bad data URI"))?;
                    if !rest[..comma].ends_with(";base64") {
                        return Err(format!("buffer {i}: a data URI that is not base64"));
                    }
                    let payload = &rest[comma + 1..];
                    let data = b64_decode(payload.as_bytes())
                        .ok_or_else(|| format!("buffer {i}: bad base64 in its data URI"))?;
                    // The raw text between the quotes is the URI itself unless it has escapes.
                    let inner = &text[u.start + 1..u.end - 1];
                    let b64 =
                        (!inner.contains(&b'\\')).then(|| u.end - 1 - payload.len()..u.end - 1);
                    let head = format!("data:{},", &rest[..comma]);
                    (Source::Data { b64, string, head }, data)
                } else if has_scheme(uri) {
                    return Err(format!(
                        "buffer {i}: URI '{uri}' is neither a relative path nor a data: URI"
                    ));
                } else {
                    let rel = percent_decode(uri)
                        .ok_or_else(|| format!("buffer {i}: bad percent-encoding in '{uri}'"))?;
                    match base {
                        Some(dir) => {
                            let path = dir.join(&rel);
                            let data = std::fs::read(&path).map_err(|e| {
                                format!("buffer {i}: cannot read {}: {e}", path.display())
                            })?;
                            (Source::File { path, rel, string }, data)
                        }
                        None => (
                            Source::Unavailable(format!("it is the external file '{rel}'")),
                            Vec::new(),
                        ),
                    }
                }
            }
        };
        if !matches!(src, Source::Unavailable(_)) && data.len() < len {
            return Err(format!(
                "buffer {i}: byteLength {len}, but only {} bytes are there",
                data.len()
            ));
        }
        buffers.push(Buffer { src, data });
    }
    let buffer_len: Vec<usize> = list(&root, "buffers")?
        .iter()
        .map(|b| b.get("byteLength").and_then(Node::index).unwrap_or(0))
        .collect();

    // Buffer views: (buffer, start, length, stride), checked against the buffer's byteLength.
    let views: Vec<View> = list(&root, "bufferViews")?
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let what = format!("bufferView {i}");
            let b = field(v, "buffer", None, &what)?;
            let off = field(v, "byteOffset", Some(0), &what)?;
            let len = field(v, "byteLength", None, &what)?;
            let stride = v
                .get("byteStride")
                .map(|_| field(v, "byteStride", None, &what))
                .transpose()?;
            if b >= buffers.len() {
                return Err(format!("{what}: buffer {b} does not exist"));
            }
            if off.checked_add(len).is_none_or(|e| e > buffer_len[b]) {
                return Err(format!(
                    "{what}: bytes {off}..+{len} are outside buffer {b} ({} bytes)",
                    buffer_len[b]
                ));
            }
            Ok((b, off, len, stride, v))
        })
        .collect::<Result<_, String>>()?;
    let accessors = list(&root, "accessors")?;

    // An accessor's elements: (buffer, byte offset of element 0, stride, count), checked to fit
    // its view; `size` bytes per element.
    let layout = |a: usize,
                  size: usize,
                  role: &str|
     -> Result<(usize, usize, usize, usize), String> {
        let acc = accessors
            .get(a)
            .ok_or_else(|| format!("{role} accessor {a} does not exist"))?;
        let what = format!("{role} accessor {a}");
        if acc.get("sparse").is_some() {
            return Err(format!(
                "{what} is sparse: sparse accessors are not supported"
            ));
        }
        let count = field(acc, "count", None, &what)?;
        let v = field(acc, "bufferView", None, &what)
            .map_err(|_| format!("{what} has no bufferView (no stored data to move)"))?;
        let &(b, voff, vlen, stride, view) = views
            .get(v)
            .ok_or_else(|| format!("{what}: bufferView {v} does not exist"))?;
        if let Some(x) = has_extension(
            view,
            &["EXT_meshopt_compression", "KHR_meshopt_compression"],
        ) {
            return Err(format!(
                "{what}: bufferView {v} is compressed ({x}): not supported"
            ));
        }
        if let Source::Unavailable(why) = &buffers[b].src {
            return Err(format!("{what}: its buffer {b} cannot be read ({why})"));
        }
        let off = field(acc, "byteOffset", Some(0), &what)?;
        let stride = stride.unwrap_or(size);
        if stride < size {
            return Err(format!(
                "{what}: byteStride {stride} is smaller than an element ({size} bytes)"
            ));
        }
        let fits = count == 0
            || (count - 1)
                .checked_mul(stride)
                .and_then(|x| x.checked_add(off))
                .and_then(|x| x.checked_add(size))
                .is_some_and(|end| end <= vlen);
        if !fits {
            return Err(format!(
                "{what}: {count} elements of {size} bytes every {stride} from byte {off} do not fit \
                 its bufferView {v} ({vlen} bytes)"
            ));
        }
        Ok((b, voff + off, stride, count))
    };

    let meshes = list(&root, "meshes")?;
    let frames_of_mesh = mesh_frames(&root, meshes.len())?;
    let mut frames: Vec<(Affine, Affine)> = Vec::new();
    let mut frame_index: HashMap<[u64; 12], usize> = HashMap::new();
    let mut location: HashMap<(usize, usize), u32> = HashMap::new();
    let mut stored: Vec<Stored> = Vec::new();
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut pos_accessors: Vec<PosAccessor> = Vec::new();
    let mut acc_slot: HashMap<usize, usize> = HashMap::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();

    for (m, mesh) in meshes.iter().enumerate() {
        let world = frames_of_mesh[m].unwrap_or(IDENTITY);
        if world.iter().flatten().any(|x| !x.is_finite()) {
            return Err(format!("mesh {m}: its node transform is not finite"));
        }
        let key: [u64; 12] = std::array::from_fn(|k| world[k / 4][k % 4].to_bits());
        let frame = match frame_index.get(&key) {
            Some(&f) => f,
            None => {
                let inv = inverse(&world).ok_or_else(|| {
                    format!("mesh {m}: the transform of its first node is singular (cannot write positions back)")
                })?;
                frames.push((world, inv));
                frame_index.insert(key, frames.len() - 1);
                frames.len() - 1
            }
        };
        for (p, prim) in list(mesh, "primitives")?.iter().enumerate() {
            let what = format!("mesh {m} primitive {p}");
            if field(prim, "mode", Some(4), &what)? != 4 {
                continue; // points, lines, strips and fans: kept as they are, not analysed
            }
            if let Some(x) = has_extension(prim, &["KHR_draco_mesh_compression"]) {
                return Err(format!(
                    "{what} is compressed ({x}): not supported (decompress it first)"
                ));
            }
            let Some(pos) = prim.get("attributes").and_then(|a| a.get("POSITION")) else {
                continue;
            };
            let a = pos
                .index()
                .ok_or_else(|| format!("{what}: POSITION is not an accessor index"))?;
            let slot = match acc_slot.get(&a) {
                Some(&s) => s,
                None => {
                    let acc = accessors
                        .get(a)
                        .ok_or_else(|| format!("{what}: POSITION accessor {a} does not exist"))?;
                    if acc.get("type").and_then(Node::str) != Some("VEC3") {
                        return Err(format!("POSITION accessor {a} is not VEC3"));
                    }
                    let ct = field(
                        acc,
                        "componentType",
                        None,
                        &format!("POSITION accessor {a}"),
                    )?;
                    if ct != 5126 {
                        return Err(format!(
                            "POSITION accessor {a} has componentType {ct} (integer: KHR_mesh_quantization): \
                             quantised positions are not supported (dequantise the asset first)"
                        ));
                    }
                    let (b, start, stride, count) = layout(a, 12, "POSITION")?;
                    if positions.len() + count > crate::MAX_VERTICES {
                        return Err(format!(
                            "glTF has more than {} positions, the limit",
                            crate::MAX_VERTICES
                        ));
                    }
                    let mut vertices = Vec::with_capacity(count);
                    for e in 0..count {
                        let off = start + e * stride;
                        let id = *location.entry((b, off)).or_insert_with(|| {
                            let d = &buffers[b].data[off..off + 12];
                            let local: [f64; 3] = std::array::from_fn(|k| {
                                f32::from_le_bytes(d[4 * k..4 * k + 4].try_into().expect("4"))
                                    as f64
                            });
                            positions.push(apply(&frames[frame].0, local));
                            stored.push(Stored {
                                buffer: b,
                                offset: off,
                                frame,
                            });
                            (positions.len() - 1) as u32
                        });
                        let w = positions[id as usize];
                        if !w.iter().all(|c| c.is_finite()) {
                            return Err(format!(
                                "POSITION accessor {a}: element {e} is not finite (or its transform overflows)"
                            ));
                        }
                        vertices.push(id);
                    }
                    let mut bounds = [None, None];
                    for (k, key) in ["min", "max"].iter().enumerate() {
                        if let Some(n) = acc.get(key) {
                            let arr = n
                                .arr()
                                .filter(|a| a.len() == 3 && a.iter().all(|x| x.num().is_some()));
                            let arr = arr.ok_or_else(|| {
                                format!(
                                    "POSITION accessor {a}: '{key}' is not an array of 3 numbers"
                                )
                            })?;
                            bounds[k] = Some(std::array::from_fn(|c| {
                                (
                                    arr[c].start..arr[c].end,
                                    arr[c].num().expect("checked") as f32,
                                )
                            }));
                        }
                    }
                    pos_accessors.push(PosAccessor { vertices, bounds });
                    acc_slot.insert(a, pos_accessors.len() - 1);
                    pos_accessors.len() - 1
                }
            };
            let ids = &pos_accessors[slot].vertices;
            let n = ids.len();
            match prim.get("indices") {
                None => {
                    if n % 3 != 0 {
                        return Err(format!(
                            "{what}: {n} vertices without indices is not a list of triangles"
                        ));
                    }
                    if triangles.len() + n / 3 > crate::MAX_TRIANGLES {
                        return Err(format!(
                            "glTF has more than {} triangles, the limit",
                            crate::MAX_TRIANGLES
                        ));
                    }
                    triangles
                        .extend((0..n / 3).map(|t| [ids[3 * t], ids[3 * t + 1], ids[3 * t + 2]]));
                }
                Some(ix) => {
                    let ia = ix
                        .index()
                        .ok_or_else(|| format!("{what}: 'indices' is not an accessor index"))?;
                    let acc = accessors
                        .get(ia)
                        .ok_or_else(|| format!("{what}: index accessor {ia} does not exist"))?;
                    if acc.get("type").and_then(Node::str) != Some("SCALAR") {
                        return Err(format!("index accessor {ia} is not SCALAR"));
                    }
                    let size = match field(
                        acc,
                        "componentType",
                        None,
                        &format!("index accessor {ia}"),
                    )? {
                        5121 => 1,
                        5123 => 2,
                        5125 => 4,
                        ct => {
                            return Err(format!(
                                "index accessor {ia}: componentType {ct} is not an unsigned integer"
                            ));
                        }
                    };
                    let (b, start, stride, count) = layout(ia, size, "index")?;
                    if count % 3 != 0 {
                        return Err(format!(
                            "{what}: {count} indices is not a list of triangles"
                        ));
                    }
                    if triangles.len() + count / 3 > crate::MAX_TRIANGLES {
                        return Err(format!(
                            "glTF has more than {} triangles, the limit",
                            crate::MAX_TRIANGLES
                        ));
                    }
                    let d = &buffers[b].data;
                    let read = |e: usize| -> Result<u32, String> {
                        let at = start + e * stride;
                        let i = match size {
                            1 => d[at] as usize,
                            2 => u16::from_le_bytes([d[at], d[at + 1]]) as usize,
                            _ => u32_at(d, at) as usize,
                        };
                        ids.get(i).copied().ok_or_else(|| {
                            format!("{what}: index {i} (element {e} of accessor {ia}) is out of range ({n} vertices)")
                        })
                    };
                    triangles.reserve(count / 3);
                    for t in 0..count / 3 {
                        triangles.push([read(3 * t)?, read(3 * t + 1)?, read(3 * t + 2)?]);
                    }
                }
            }
        }
    }

    check_no_sharing(&root, &stored, &views, accessors, &pos_accessors, &acc_slot)?;

    let file = GltfFile {
        glb,
        origin: origin.map(Path::to_path_buf),
        raw: bytes.to_vec(),
        json,
        buffers,
        stored,
        frames,
        accessors: pos_accessors,
        original: positions.clone(),
    };
    Ok(Read {
        file,
        positions,
        triangles,
    })
}

/// Refuses POSITION data whose bytes another accessor or an image also uses, or that
/// partially overlaps other POSITION data: rewriting the positions would change them.
fn check_no_sharing(
    root: &Node,
    stored: &[Stored],
    views: &[View],
    accessors: &[Node],
    pos: &[PosAccessor],
    acc_slot: &HashMap<usize, usize>,
) -> Result<(), String> {
    let _ = pos;
    let mut starts: Vec<(usize, usize)> = stored.iter().map(|s| (s.buffer, s.offset)).collect();
    starts.sort_unstable();
    if let Some(w) = starts
        .windows(2)
        .find(|w| w[0].0 == w[1].0 && w[1].1 < w[0].1 + 12)
    {
        return Err(format!(
            "POSITION data overlap in buffer {} at bytes {} and {} (neither the same vertex nor apart)",
            w[0].0, w[0].1, w[1].1
        ));
    }
    // Whether [a, a+len) in buffer b meets a stored position.
    let hits = |b: usize, a: usize, len: usize| {
        let k = starts.partition_point(|&s| s < (b, a));
        let before = k > 0 && starts[k - 1].0 == b && starts[k - 1].1 + 12 > a;
        let after = starts
            .get(k)
            .is_some_and(|&(sb, so)| sb == b && so < a + len);
        before || after
    };
    let mut layouts = std::collections::HashSet::new();
    for (i, acc) in accessors.iter().enumerate() {
        if acc_slot.contains_key(&i) {
            continue;
        }
        let (Some(v), Some(count)) = (
            acc.get("bufferView").and_then(Node::index),
            acc.get("count").and_then(Node::index),
        ) else {
            continue;
        };
        let Some(&(b, voff, vlen, stride, _)) = views.get(v) else {
            continue;
        };
        let comps = match acc.get("type").and_then(Node::str) {
            Some("SCALAR") => 1,
            Some("VEC2") => 2,
            Some("VEC3") => 3,
            Some("VEC4") | Some("MAT2") => 4,
            Some("MAT3") => 12, // column-padded to 4 bytes for 1- and 2-byte components: an upper bound
            Some("MAT4") => 16,
            _ => continue,
        };
        let csize = match acc.get("componentType").and_then(Node::index) {
            Some(5120 | 5121) => 1,
            Some(5122 | 5123) => 2,
            _ => 4,
        };
        let size = comps * csize;
        let stride = stride.unwrap_or(size).max(1);
        let Some(off) = acc
            .get("byteOffset")
            .map_or(Some(0), Node::index)
            .and_then(|o| o.checked_add(voff))
        else {
            continue;
        };
        // Only the elements inside the view and beside the positions of this buffer are looked
        // at (each layout once): the others cannot touch them. A malformed accessor that no
        // primitive reads is not this reader's to refuse otherwise.
        if !layouts.insert((b, off, stride, size)) {
            continue;
        }
        let (Some(&(_, lo)), Some(&(_, hi))) = (
            starts.iter().find(|s| s.0 == b),
            starts.iter().rev().find(|s| s.0 == b),
        ) else {
            continue;
        };
        let end = voff.saturating_add(vlen);
        if off.saturating_add(size) > end {
            continue;
        }
        let in_view = (end - off - size) / stride + 1;
        let first = (lo.saturating_sub(off + size) / stride).min(count);
        let last = count
            .min(in_view)
            .min((hi + 12).saturating_sub(off) / stride + 1);
        for e in first..last {
            if hits(b, off + e * stride, size) {
                return Err(format!(
                    "accessor {i} shares bytes with POSITION data (element {e}): rewriting the \
                     positions would change it"
                ));
            }
        }
    }
    for (i, img) in list(root, "images")?.iter().enumerate() {
        if let Some(&(b, off, len, _, _)) = img
            .get("bufferView")
            .and_then(Node::index)
            .and_then(|v| views.get(v))
        {
            if len > 0 && hits(b, off, len) {
                return Err(format!("image {i} shares bytes with POSITION data"));
            }
        }
    }
    Ok(())
}

/// Shortest decimal that reads back as `x` (an f32): Rust's `{:?}` (`1.0`, `0.25`, `1e-7`),
/// valid JSON for finite values.
fn f32_text(x: f32) -> String {
    format!("{x:?}")
}

impl GltfFile {
    pub fn is_glb(&self) -> bool {
        self.glb
    }

    /// The new buffers (only those that change) and the JSON patches: (span, text), sorted.
    fn patched(&self, positions: &[[f64; 3]]) -> Result<(Vec<Option<Vec<u8>>>, Patches), String> {
        if positions.len() != self.stored.len() {
            return Err(format!(
                "{} positions given for a glTF of {}",
                positions.len(),
                self.stored.len()
            ));
        }
        let mut out: Vec<Option<Vec<u8>>> = vec![None; self.buffers.len()];
        // Whether a stored position's bytes change (a move below float32 resolution does not).
        let mut changed = vec![false; self.stored.len()];
        for (v, (s, p)) in self.stored.iter().zip(positions).enumerate() {
            let same = p
                .iter()
                .zip(&self.original[v])
                .all(|(a, b)| a.to_bits() == b.to_bits());
            if same {
                continue;
            }
            let local = apply(&self.frames[s.frame].1, *p).map(|c| c as f32);
            if !local.iter().all(|c| c.is_finite()) {
                return Err(format!("vertex {v}: its position does not fit in float32"));
            }
            let bytes: Vec<u8> = local.iter().flat_map(|c| c.to_le_bytes()).collect();
            if self.buffers[s.buffer].data[s.offset..s.offset + 12] == bytes[..] {
                continue;
            }
            changed[v] = true;
            let buf = out[s.buffer].get_or_insert_with(|| self.buffers[s.buffer].data.clone());
            for (k, c) in local.iter().enumerate() {
                buf[s.offset + 4 * k..s.offset + 4 * k + 4].copy_from_slice(&c.to_le_bytes());
            }
        }
        let data = |b: usize| out[b].as_deref().unwrap_or(&self.buffers[b].data);
        let mut patches = Vec::new();
        for acc in &self.accessors {
            // An accessor whose data do not change keeps its JSON, even bounds that were wrong.
            if acc.bounds.iter().all(Option::is_none)
                || !acc.vertices.iter().any(|&v| changed[v as usize])
            {
                continue;
            }
            let mut lo = [f32::INFINITY; 3];
            let mut hi = [f32::NEG_INFINITY; 3];
            for &v in &acc.vertices {
                let s = &self.stored[v as usize];
                let d = &data(s.buffer)[s.offset..s.offset + 12];
                for k in 0..3 {
                    let c = f32::from_le_bytes(d[4 * k..4 * k + 4].try_into().expect("4"));
                    lo[k] = lo[k].min(c);
                    hi[k] = hi[k].max(c);
                }
            }
            if acc.vertices.is_empty() {
                continue;
            }
            for (bounds, new) in acc.bounds.iter().zip([lo, hi]) {
                if let Some(b) = bounds {
                    for ((span, old), x) in b.iter().zip(new) {
                        if *old != x {
                            patches.push((span.clone(), f32_text(x)));
                        }
                    }
                }
            }
        }
        for (b, buf) in self.buffers.iter().enumerate() {
            let (Some(new), Source::Data { b64, string, head }) = (&out[b], &buf.src) else {
                continue;
            };
            match b64 {
                Some(r) => {
                    // Only the groups of 3 bytes that changed: 4 characters each (the last one
                    // as wide as it was, with or without its '=' padding).
                    let text = &self.raw[self.json.clone()];
                    for (g, (a, n)) in buf.data.chunks(3).zip(new.chunks(3)).enumerate() {
                        if a != n {
                            let at = r.start + 4 * g;
                            let width = (r.end - at).min(4);
                            let mut s = String::new();
                            b64_group(n, width, &mut s);
                            if s.as_bytes() != &text[at..at + width] {
                                patches.push((at..at + width, s));
                            }
                        }
                    }
                }
                None => patches.push((string.clone(), format!("\"{head}{}\"", b64_encode(new)))),
            }
        }
        patches.sort_by_key(|(r, _)| r.start);
        Ok((out, patches))
    }

    fn json_with(&self, patches: &[(std::ops::Range<usize>, String)]) -> Vec<u8> {
        let text = &self.raw[self.json.clone()];
        let mut j = Vec::with_capacity(text.len() + 64);
        let mut at = 0;
        for (r, s) in patches {
            j.extend_from_slice(&text[at..r.start]);
            j.extend_from_slice(s.as_bytes());
            at = r.end;
        }
        j.extend_from_slice(&text[at..]);
        j
    }

    /// The GLB with new JSON and BIN data, every other chunk as it was.
    fn glb_with(&self, json: Vec<u8>, bin: Option<&[u8]>) -> Vec<u8> {
        let chunks = glb_chunks(&self.raw).expect("checked on read");
        let mut json = json;
        if json.len() != self.json.len() && json.len() % 4 != 0 {
            // The specification's padding: spaces to a multiple of 4. The input's trailing
            // spaces were padding too: dropped first, so that the chunk does not keep growing.
            while json.last() == Some(&b' ') {
                json.pop();
            }
            json.resize(json.len().div_ceil(4) * 4, b' ');
        }
        let mut out = self.raw[..12].to_vec();
        for (k, (ty, r)) in chunks.iter().enumerate() {
            let data: &[u8] = match (k, bin) {
                (0, _) => &json,
                (1, Some(b)) if *ty == CHUNK_BIN => b,
                _ => &self.raw[r.clone()],
            };
            out.extend_from_slice(&(data.len() as u32).to_le_bytes());
            out.extend_from_slice(&ty.to_le_bytes());
            out.extend_from_slice(data);
        }
        let len = out.len() as u32;
        out[8..12].copy_from_slice(&len.to_le_bytes());
        out
    }

    /// The file's bytes with new positions (see the module documentation). A `.gltf` whose
    /// changed buffers are external files is refused: that takes `write`.
    pub fn rewrite(&self, positions: &[[f64; 3]]) -> Result<Vec<u8>, String> {
        let (out, patches) = self.patched(positions)?;
        for (b, new) in out.iter().enumerate() {
            if new.is_some() && matches!(self.buffers[b].src, Source::File { .. }) {
                return Err(format!(
                    "buffer {b} is an external file: a .gltf with external buffers is written with its files (not as one file of bytes)"
                ));
            }
        }
        let json = self.json_with(&patches);
        Ok(if self.glb {
            let bin = out
                .first()
                .and_then(|b| b.as_deref())
                .filter(|_| matches!(self.buffers.first().map(|b| &b.src), Some(Source::Bin)));
            self.glb_with(json, bin)
        } else {
            json
        })
    }

    /// Writes the file to `path` with new positions: a `.glb` or self-contained `.gltf` as one
    /// file, a `.gltf` with its changed `.bin` buffers beside it (see the module documentation).
    pub fn write(&self, path: &Path, positions: &[[f64; 3]]) -> Result<(), String> {
        let (mut out, mut patches) = self.patched(positions)?;
        // A GLB has one buffer of its own (the BIN chunk); others are external files.
        let bin = match self.buffers.first().map(|b| &b.src) {
            Some(Source::Bin) => out.get_mut(0).and_then(Option::take),
            _ => None,
        };
        let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
        let canon = |p: &Path| -> Option<PathBuf> {
            let dir = match p.parent() {
                Some(d) if !d.as_os_str().is_empty() => d,
                _ => Path::new("."),
            };
            Some(std::fs::canonicalize(dir).ok()?.join(p.file_name()?))
        };
        let in_place = self
            .origin
            .as_deref()
            .and_then(canon)
            .is_some_and(|a| Some(a) == canon(path));
        let inputs: Vec<PathBuf> = self
            .buffers
            .iter()
            .filter_map(|b| match &b.src {
                Source::File { path, .. } => canon(path),
                _ => None,
            })
            .collect();
        let out_dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        let mut renamed = 0;
        for (b, new) in out.into_iter().enumerate() {
            let (Some(new), Source::File { rel, string, .. }) = (new, &self.buffers[b].src) else {
                continue;
            };
            let mut target = out_dir.join(rel);
            let clash = |t: &Path, files: &[(PathBuf, Vec<u8>)]| {
                let c = canon(t);
                c.is_some()
                    && (inputs.contains(c.as_ref().expect("some"))
                        || files.iter().any(|(f, _)| canon(f) == c))
            };
            if !in_place && clash(&target, &files) {
                // Beside the output, named after it, never a file the input reads.
                loop {
                    let name = if renamed == 0 {
                        format!("{stem}.bin")
                    } else {
                        format!("{stem}-{renamed}.bin")
                    };
                    renamed += 1;
                    target = out_dir.join(&name);
                    if !clash(&target, &files) {
                        patches.push((string.clone(), format!("\"{}\"", percent_encode(&name))));
                        break;
                    }
                }
            }
            if let Some(d) = target.parent() {
                std::fs::create_dir_all(d)
                    .map_err(|e| format!("cannot write {}: {e}", target.display()))?;
            }
            files.push((target, new));
        }
        patches.sort_by_key(|(r, _)| r.start);
        let json = self.json_with(&patches);
        let main = if self.glb {
            self.glb_with(json, bin.as_deref())
        } else {
            json
        };
        files.insert(0, (path.to_path_buf(), main));
        // Every file is complete in its temporary file before the first rename: the buffers
        // are renamed innermost first, the .gltf (or .glb) last.
        fn nest(files: &[(PathBuf, Vec<u8>)]) -> std::io::Result<()> {
            let Some(((p, b), rest)) = files.split_first() else {
                return Ok(());
            };
            super::atomic::atomic_write(p, |w| {
                w.write_all(b)?;
                w.flush()?;
                nest(rest)
            })
        }
        nest(&files).map_err(|e| format!("cannot write {}: {e}", path.display()))
    }
}

/// A minimal glTF of positions (float32) and triangles (u32 indices): one buffer (the GLB BIN
/// chunk, or a base64 data URI in a .gltf), one mesh, one node, one scene. For a mesh read from
/// another format.
pub fn plain(glb: bool, positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> Vec<u8> {
    let mut bin = Vec::with_capacity(12 * positions.len() + 12 * triangles.len());
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in positions {
        for k in 0..3 {
            let c = p[k] as f32;
            lo[k] = lo[k].min(c);
            hi[k] = hi[k].max(c);
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    let vlen = bin.len();
    for t in triangles {
        for &i in t {
            bin.extend_from_slice(&i.to_le_bytes());
        }
    }
    let ilen = bin.len() - vlen;
    let (lo, hi) = if positions.is_empty() {
        ([0.0; 3], [0.0; 3])
    } else {
        (lo, hi)
    };
    let v3 = |a: [f32; 3]| format!("[{},{},{}]", f32_text(a[0]), f32_text(a[1]), f32_text(a[2]));
    let uri = if glb {
        String::new()
    } else {
        format!(
            ",\"uri\":\"data:application/octet-stream;base64,{}\"",
            b64_encode(&bin)
        )
    };
    let json = format!(
        "{{\"asset\":{{\"version\":\"2.0\",\"generator\":\"spectralmark\"}},\"scene\":0,\"scenes\":[{{\"nodes\":[0]}}],\
         \"nodes\":[{{\"mesh\":0}}],\"meshes\":[{{\"primitives\":[{{\"attributes\":{{\"POSITION\":0}},\"indices\":1,\"mode\":4}}]}}],\
         \"accessors\":[{{\"bufferView\":0,\"componentType\":5126,\"count\":{},\"type\":\"VEC3\",\"min\":{},\"max\":{}}},\
         {{\"bufferView\":1,\"componentType\":5125,\"count\":{},\"type\":\"SCALAR\"}}],\
         \"bufferViews\":[{{\"buffer\":0,\"byteOffset\":0,\"byteLength\":{vlen},\"target\":34962}},\
         {{\"buffer\":0,\"byteOffset\":{vlen},\"byteLength\":{ilen},\"target\":34963}}],\
         \"buffers\":[{{\"byteLength\":{}{uri}}}]}}",
        positions.len(),
        v3(lo),
        v3(hi),
        3 * triangles.len(),
        bin.len()
    );
    if !glb {
        return json.into_bytes();
    }
    let mut j = json.into_bytes();
    j.resize(j.len().div_ceil(4) * 4, b' ');
    bin.resize(bin.len().div_ceil(4) * 4, 0);
    let mut out = Vec::with_capacity(28 + j.len() + bin.len());
    out.extend_from_slice(&GLB_MAGIC.to_le_bytes());
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((28 + j.len() + bin.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
    out.extend_from_slice(&j);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
    out.extend_from_slice(&bin);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips_and_patches_by_group() {
        for n in 0..10 {
            let d: Vec<u8> = (0..n as u8).map(|i| i.wrapping_mul(37)).collect();
            let s = b64_encode(&d);
            assert_eq!(b64_decode(s.as_bytes()).unwrap(), d);
            assert_eq!(b64_decode(s.trim_end_matches('=').as_bytes()).unwrap(), d);
        }
        assert_eq!(b64_encode(b"Man"), "TWFu");
        assert_eq!(b64_encode(b"Ma"), "TWE=");
        assert!(b64_decode(b"TW=u").is_none());
    }

    #[test]
    fn json_spans_and_values() {
        let t = br#" {"a": [1, -2.5e1, 0.0], "s": "x\u00e9\/y", "n": null, "b": true} "#;
        let r = parse_json(t).unwrap();
        let a = r.get("a").unwrap().arr().unwrap();
        assert_eq!(a[1].num(), Some(-25.0));
        assert_eq!(&t[a[1].start..a[1].end], b"-2.5e1");
        assert_eq!(r.get("s").unwrap().str(), Some("xé/y"));
        for bad in [
            &b"{"[..],
            b"[1,]",
            b"{\"a\" 1}",
            b"01",
            b"[1] x",
            b"\"\x01\"",
            b"-",
            b"1.",
        ] {
            assert!(
                parse_json(bad).is_err(),
                "{:?}",
                String::from_utf8_lossy(bad)
            );
        }
        let deep = "[".repeat(MAX_DEPTH + 2);
        assert!(parse_json(deep.as_bytes()).unwrap_err().contains("deeply"));
    }

    #[test]
    fn trs_and_inverse() {
        // 90° about z, scale 2, translate (1, 2, 3): (1, 0, 0) -> (1, 4, 3).
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let t = format!(r#"{{"translation":[1,2,3],"rotation":[0,0,{h},{h}],"scale":[2,2,2]}}"#);
        let n = parse_json(t.as_bytes()).unwrap();
        let m = local_transform(&n, 0).unwrap();
        let p = apply(&m, [1.0, 0.0, 0.0]);
        for (a, b) in p.iter().zip([1.0, 4.0, 3.0]) {
            assert!((a - b).abs() < 1e-12, "{p:?}");
        }
        let back = apply(&inverse(&m).unwrap(), p);
        for (a, b) in back.iter().zip([1.0, 0.0, 0.0]) {
            assert!((a - b).abs() < 1e-12, "{back:?}");
        }
        let z = parse_json(br#"{"scale":[1,0,1]}"#).unwrap();
        assert!(inverse(&local_transform(&z, 0).unwrap()).is_none());
    }
}
