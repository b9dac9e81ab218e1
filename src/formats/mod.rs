//! Mesh files by extension: OBJ, PLY (ASCII and binary, through ply-rs-bw), OFF, STL (ASCII
//! and binary). Each reader keeps what it read so that a rewrite changes vertex positions and
//! nothing else; polygons are fan-triangulated for the analysis only. glTF 2.0 (`.gltf`,
//! `.glb`): `gltf`.

mod atomic;
pub mod confine;
pub mod gltf;
pub mod obj;
mod ply;

pub use atomic::{
    TEMP_MARKER, atomic_write, atomic_write_bytes, install_signal_cleanup,
    remove_in_flight_temp_files, writing,
};

use obj::ObjFile;
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{DefaultElement, Header, Ply, Property};
use ply_rs_bw::writer::Writer;
use std::fmt::Write as _;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Obj,
    Ply,
    Off,
    Stl,
    Gltf,
    Glb,
}

impl Kind {
    pub fn of(path: &str) -> Result<Kind, String> {
        let ext = std::path::Path::new(path)
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        match ext.as_str() {
            "obj" => Ok(Kind::Obj),
            "ply" => Ok(Kind::Ply),
            "off" => Ok(Kind::Off),
            "stl" => Ok(Kind::Stl),
            "gltf" => Ok(Kind::Gltf),
            "glb" => Ok(Kind::Glb),
            _ => Err(format!(
                "{path}: unsupported format '.{ext}' (use .obj, .ply, .off, .stl, .gltf or .glb)"
            )),
        }
    }
}

enum Source {
    Obj(ObjFile),
    Ply(Box<Ply<DefaultElement>>),
    /// A binary PLY read in place (`ply`): its bytes, and where its coordinates lie.
    BinaryPly(ply::BinaryPly),
    Off(String),
    Stl(Stl),
    Gltf(Box<gltf::GltfFile>),
}

/// A mesh as read from a file, with what is needed to write it back losslessly.
pub struct MeshFile {
    pub kind: Kind,
    pub positions: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Polygons in the file (before triangulation).
    pub polygons: usize,
    source: Source,
}

/// Reads a mesh file, its format chosen by the extension of `path`.
pub fn read(path: &str) -> Result<MeshFile, String> {
    let kind = Kind::of(path)?;
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {path}: {e}"))?;
    if matches!(kind, Kind::Gltf | Kind::Glb) {
        // External buffers are read beside the file.
        return gltf_mesh(kind, &bytes, Some(std::path::Path::new(path)))
            .map_err(|e| format!("{path}: {e}"));
    }
    parse_owned(kind, bytes).map_err(|e| format!("{path}: {e}"))
}

/// Parses the bytes of a mesh file of the given format. Any bytes give a value or an error
/// message, never a panic, and nothing larger than the input is allocated in advance: counts
/// in headers beyond `MAX_VERTICES` or `MAX_TRIANGLES`, or beyond what the bytes could hold,
/// are refused.
pub fn parse(kind: Kind, bytes: &[u8]) -> Result<MeshFile, String> {
    parse_owned(kind, bytes.to_vec())
}

/// `parse` of bytes it may keep (a file's, read whole): an OBJ in UTF-8 and a binary PLY keep
/// them for the rewrite without a copy.
pub fn parse_owned(kind: Kind, bytes: Vec<u8>) -> Result<MeshFile, String> {
    let mesh = match kind {
        Kind::Obj => {
            let text = String::from_utf8(bytes)
                .unwrap_or_else(|e| String::from_utf8_lossy(e.as_bytes()).into_owned());
            let mut o = obj::parse(text)?;
            // The arrays move to the MeshFile: the rewrite needs only the text.
            MeshFile {
                kind,
                positions: std::mem::take(&mut o.positions),
                triangles: std::mem::take(&mut o.triangles),
                polygons: o.polygons,
                source: Source::Obj(o),
            }
        }
        Kind::Ply => {
            let (header, data_start) = read_ply_header(&bytes)?;
            if ply::handled(&header) {
                let (b, positions, triangles, polygons) = ply::read(bytes, &header, data_start)?;
                return Ok(MeshFile {
                    kind,
                    positions,
                    triangles,
                    polygons,
                    source: Source::BinaryPly(b),
                });
            }
            let ply = read_ply_payload(&bytes, header, data_start)?;
            ascii_values_fit(&ply)?;
            let (positions, triangles, polygons) = ply_geometry(&ply)?;
            MeshFile {
                kind,
                positions,
                triangles,
                polygons,
                source: Source::Ply(Box::new(ply)),
            }
        }
        Kind::Off => {
            let text = String::from_utf8_lossy(&bytes).into_owned();
            let (positions, triangles, polygons) = off_geometry(&text)?;
            MeshFile {
                kind,
                positions,
                triangles,
                polygons,
                source: Source::Off(text),
            }
        }
        Kind::Stl => {
            let stl = Stl::parse(&bytes)?;
            let polygons = stl.corners.len();
            MeshFile {
                kind,
                positions: stl.welded.clone(),
                triangles: stl.corners.clone(),
                polygons,
                source: Source::Stl(stl),
            }
        }
        Kind::Gltf | Kind::Glb => gltf_mesh(kind, &bytes, None)?,
    };
    Ok(mesh)
}

fn gltf_mesh(kind: Kind, bytes: &[u8], path: Option<&std::path::Path>) -> Result<MeshFile, String> {
    let r = gltf::parse(bytes, kind == Kind::Glb, path)?;
    Ok(MeshFile {
        kind,
        polygons: r.triangles.len(),
        positions: r.positions,
        triangles: r.triangles,
        source: Source::Gltf(Box::new(r.file)),
    })
}

impl MeshFile {
    /// What writing does to positions when the file stores them with less precision than
    /// the embedding's (a quantised glTF: `KHR_mesh_quantization`), in words; None when they
    /// are written as given (to float32 or better).
    pub fn reencoding(&self) -> Option<String> {
        match &self.source {
            Source::Gltf(g) => g.reencoding(),
            _ => None,
        }
    }

    /// Whether `rewrite`/`write` can give the file its new positions in its own encoding (a
    /// meshopt-compressed glTF cannot yet): checked before embedding.
    pub fn rewritable(&self) -> Result<(), String> {
        match &self.source {
            Source::Gltf(g) => g.rewritable(),
            _ => Ok(()),
        }
    }

    /// The positions the written file will hold for `positions` (see `reencoding`), and how
    /// many had a component clamped to their stored type's range.
    pub fn as_written(&self, positions: &[[f64; 3]]) -> Result<(Vec<[f64; 3]>, usize), String> {
        match &self.source {
            Source::Gltf(g) => g.as_written(positions),
            _ => Ok((positions.to_vec(), 0)),
        }
    }

    /// The file's bytes with the vertex positions replaced, everything else kept.
    pub fn rewrite(&self, positions: &[[f64; 3]]) -> Result<Vec<u8>, String> {
        match &self.source {
            Source::Obj(o) => Ok(obj::rewrite(o, positions).into_bytes()),
            Source::Ply(p) => {
                let mut ply = (**p).clone();
                for (el, p) in ply
                    .payload
                    .get_mut("vertex")
                    .expect("checked on read")
                    .iter_mut()
                    .zip(positions)
                {
                    for (name, &c) in ["x", "y", "z"].iter().zip(p) {
                        // f32 files stay f32: the nearest f32 is what a binary f32 file can hold.
                        let v = el.get_mut(*name).expect("checked on read");
                        *v = match v {
                            Property::Float(_) => Property::Float(c as f32),
                            _ => Property::Double(c),
                        };
                    }
                }
                let mut out = Vec::new();
                Writer::new()
                    .write_ply(&mut out, &mut ply)
                    .map_err(|e| format!("cannot encode PLY: {e}"))?;
                Ok(out)
            }
            Source::BinaryPly(b) => {
                let mut out = Vec::with_capacity(b.bytes.len());
                b.write_to(positions, &mut out)
                    .map_err(|e| format!("cannot encode PLY: {e}"))?;
                Ok(out)
            }
            Source::Off(text) => Ok(off_rewrite(text, positions).into_bytes()),
            Source::Stl(s) => Ok(s.rewrite(positions)),
            Source::Gltf(g) => g.rewrite(positions),
        }
    }

    /// Writes `positions` to `path`: a lossless rewrite when the format is the input's, a
    /// plain positions-and-triangles file otherwise. Atomic (`atomic_write`): `path` is
    /// either left as it was or replaced whole, so it may be the file this was read from.
    pub fn write(&self, path: &str, positions: &[[f64; 3]]) -> Result<(), String> {
        let kind = Kind::of(path)?;
        let failed = |e: std::io::Error| format!("cannot write {path}: {e}");
        // Scan-sized OBJ and binary PLY are written as they are encoded, in one pass (issue
        // 24): no copy of the whole output in memory.
        match (&self.source, kind == self.kind) {
            (Source::Obj(o), true) => {
                return atomic_write(path, |w| obj::write_to(o, positions, w)).map_err(failed);
            }
            (Source::BinaryPly(b), true) => {
                return atomic_write(path, |w| b.write_to(positions, w)).map_err(failed);
            }
            // A .gltf may come with .bin files: written together (gltf::GltfFile::write).
            (Source::Gltf(g), true) => {
                return g.write(std::path::Path::new(path), positions);
            }
            _ => {}
        }
        let bytes = if kind == self.kind {
            self.rewrite(positions)?
        } else {
            plain(kind, positions, &self.triangles)
        };
        atomic_write_bytes(path, &bytes).map_err(failed)
    }
}

/// A minimal file of the given kind (used across formats and for pictures of patches).
pub fn plain(kind: Kind, positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> Vec<u8> {
    let mut s = String::new();
    match kind {
        Kind::Obj => {
            for p in positions {
                let _ = writeln!(s, "v {:?} {:?} {:?}", p[0], p[1], p[2]);
            }
            for t in triangles {
                let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
            }
        }
        Kind::Off => {
            let _ = writeln!(s, "OFF\n{} {} 0", positions.len(), triangles.len());
            for p in positions {
                let _ = writeln!(s, "{:?} {:?} {:?}", p[0], p[1], p[2]);
            }
            for t in triangles {
                let _ = writeln!(s, "3 {} {} {}", t[0], t[1], t[2]);
            }
        }
        Kind::Ply => return coloured_ply(positions, triangles, None),
        Kind::Gltf | Kind::Glb => return gltf::plain(kind == Kind::Glb, positions, triangles),
        Kind::Stl => {
            let stl = Stl::from_indexed(positions, triangles);
            return stl.rewrite(positions);
        }
    }
    s.into_bytes()
}

/// An ASCII PLY with optional per-vertex colours (pictures of patches and distortion).
pub fn coloured_ply(
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    colours: Option<&[[u8; 3]]>,
) -> Vec<u8> {
    let mut s = format!(
        "ply\nformat ascii 1.0\ncomment written by spectralmark\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\n",
        positions.len()
    );
    if colours.is_some() {
        s += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    }
    let _ = write!(
        s,
        "element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        triangles.len()
    );
    for (i, p) in positions.iter().enumerate() {
        let _ = write!(s, "{:?} {:?} {:?}", p[0], p[1], p[2]);
        if let Some(c) = colours {
            let _ = write!(s, " {} {} {}", c[i][0], c[i][1], c[i][2]);
        }
        s.push('\n');
    }
    for t in triangles {
        let _ = writeln!(s, "3 {} {} {}", t[0], t[1], t[2]);
    }
    s.into_bytes()
}

fn prop_f64(p: &Property) -> Option<f64> {
    Some(match p {
        Property::Float(v) => *v as f64,
        Property::Double(v) => *v,
        Property::Char(v) => *v as f64,
        Property::UChar(v) => *v as f64,
        Property::Short(v) => *v as f64,
        Property::UShort(v) => *v as f64,
        Property::Int(v) => *v as f64,
        Property::UInt(v) => *v as f64,
        _ => return None,
    })
}

fn prop_indices(p: &Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUChar(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListShort(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUShort(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListInt(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUInt(v) => v.iter().map(|&x| x as i64).collect(),
        _ => return None,
    })
}

/// Records of a binary PLY element without properties take no bytes, so the file's length
/// cannot bound their count (a rewrite writes none of the bytes that followed them): a fixed
/// limit does, a few MB of empty records at most.
pub const MAX_EMPTY_PLY_RECORDS: usize = 1 << 16;

/// The header's element counts, checked before the payload is read (`read_ply`): the reader keeps
/// reading records until a count is reached, and a binary element without properties costs no
/// bytes per record, so `element vertex 555555555555555555` grew without bound (found by
/// fuzzing parse_ply). Each record of an element takes at least its smallest encoding (binary:
/// the sizes of its scalars and list counts; ASCII: a digit and a separator per property), so a
/// count the remaining bytes cannot hold is refused, as are more empty binary records than
/// `MAX_EMPTY_PLY_RECORDS`, more vertices or faces than the mesh limits, and an element or
/// property declared twice (the reader would merge the two and a rewrite would lose one).
fn read_ply_header(bytes: &[u8]) -> Result<(Header, usize), String> {
    let parser = Parser::<DefaultElement>::new();
    let mut rest = bytes;
    let header = parser
        .read_header(&mut rest)
        .map_err(|e| format!("bad PLY: {e}"))?;
    let data_start = bytes.len() - rest.len();
    ply_counts_fit(&header, &bytes[..data_start], rest.len())?;
    Ok((header, data_start))
}

/// The payload of a PLY whose header `read_ply_header` read, through ply-rs-bw (ASCII files
/// and binary layouts the in-place reader `ply` does not take).
fn read_ply_payload(
    bytes: &[u8],
    header: Header,
    data_start: usize,
) -> Result<Ply<DefaultElement>, String> {
    let parser = Parser::<DefaultElement>::new();
    let mut rest = &bytes[data_start..];
    let payload = parser
        .read_payload(&mut rest, &header)
        .map_err(|e| format!("bad PLY: {e}"))?;
    let mut ply = Ply::new();
    ply.header = header;
    ply.payload = payload;
    Ok(ply)
}

fn ply_counts_fit(header: &Header, head: &[u8], mut left: usize) -> Result<(), String> {
    use ply_rs_bw::ply::{Encoding, PropertyType, ScalarType};
    let head = String::from_utf8_lossy(head);
    let declared = |word: &str| {
        head.lines()
            .filter(|l| l.split_whitespace().next() == Some(word))
            .count()
    };
    let properties: usize = header.elements.values().map(|e| e.properties.len()).sum();
    if declared("element") != header.elements.len() || declared("property") != properties {
        return Err("bad PLY: an element or property is declared twice in the header".into());
    }
    let size = |t: &ScalarType| match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    };
    for (name, e) in &header.elements {
        let limit = match name.as_str() {
            "vertex" => crate::MAX_VERTICES,
            "face" => crate::MAX_TRIANGLES,
            _ => usize::MAX,
        };
        if e.count > limit {
            return Err(format!(
                "PLY declares {} {name} elements, more than the limit of {limit}",
                e.count
            ));
        }
        let least: usize = match header.encoding {
            // "0 0 0": the last record may lack its newline; a record is at least a line.
            Encoding::Ascii => (2 * e.properties.len()).saturating_sub(1).max(1),
            _ => e
                .properties
                .values()
                .map(|p| match &p.data_type {
                    PropertyType::Scalar(t) => size(t),
                    PropertyType::List(count, _) => size(count),
                })
                .sum(),
        };
        if least == 0 && e.count > MAX_EMPTY_PLY_RECORDS {
            return Err(format!(
                "PLY declares {} {name} elements without properties, more than the limit of \
                 {MAX_EMPTY_PLY_RECORDS}",
                e.count
            ));
        }
        let need = e.count.saturating_mul(least);
        if need > left {
            return Err(format!(
                "PLY declares {} {name} elements of at least {least} bytes each, but only {left} \
                 bytes follow",
                e.count
            ));
        }
        left -= need;
    }
    Ok(())
}

/// An ASCII PLY number too large for its property type (1e76 as a `float`) reads as ±inf,
/// which the ASCII grammar cannot write back: refused, so that a file that parses can always
/// be rewritten (found by fuzzing parse_ply). Binary files keep their bits and are not checked.
fn ascii_values_fit(ply: &Ply<DefaultElement>) -> Result<(), String> {
    if ply.header.encoding != ply_rs_bw::ply::Encoding::Ascii {
        return Ok(());
    }
    for (name, elements) in &ply.payload {
        for (i, e) in elements.iter().enumerate() {
            for (prop, v) in e.iter() {
                let fits = match v {
                    Property::Float(x) => x.is_finite(),
                    Property::Double(x) => x.is_finite(),
                    Property::ListFloat(xs) => xs.iter().all(|x| x.is_finite()),
                    Property::ListDouble(xs) => xs.iter().all(|x| x.is_finite()),
                    _ => true,
                };
                if !fits {
                    return Err(format!(
                        "bad PLY: {name} {i}: '{prop}' is out of range for its type"
                    ));
                }
            }
        }
    }
    Ok(())
}

fn ply_geometry(
    ply: &Ply<DefaultElement>,
) -> Result<(Vec<[f64; 3]>, Vec<[u32; 3]>, usize), String> {
    let verts = ply
        .payload
        .get("vertex")
        .ok_or("PLY has no 'vertex' element")?;
    let mut positions = Vec::with_capacity(verts.len());
    for (i, v) in verts.iter().enumerate() {
        let mut p = [0.0; 3];
        for (k, name) in ["x", "y", "z"].iter().enumerate() {
            p[k] = v
                .get(*name)
                .and_then(prop_f64)
                .ok_or_else(|| format!("PLY vertex {i} has no numeric '{name}'"))?;
        }
        positions.push(p);
    }
    let mut triangles = Vec::new();
    let faces = ply.payload.get("face").map(Vec::as_slice).unwrap_or(&[]);
    for (i, f) in faces.iter().enumerate() {
        let idx = f
            .get("vertex_indices")
            .or_else(|| f.get("vertex_index"))
            .and_then(prop_indices)
            .ok_or_else(|| format!("PLY face {i} has no vertex_indices list"))?;
        ply::fan(
            &idx,
            positions.len(),
            &mut triangles,
            &format!("PLY face {i}"),
        )?;
    }
    Ok((positions, triangles, faces.len()))
}

/// OFF data lines: comments (#) and blank lines skipped, with their byte ranges.
fn off_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    let mut start = 0;
    text.split_inclusive('\n').filter_map(move |piece| {
        let at = start;
        start += piece.len();
        let body = piece.split('#').next().unwrap_or("").trim();
        (!body.is_empty()).then_some((at, body))
    })
}

fn off_geometry(text: &str) -> Result<(Vec<[f64; 3]>, Vec<[u32; 3]>, usize), String> {
    let mut lines = off_lines(text).map(|(_, l)| l);
    let first = lines.next().ok_or("empty OFF file")?;
    let mut head: Vec<&str> = first.split_whitespace().collect();
    if !head.first().is_some_and(|h| h.ends_with("OFF")) {
        return Err("OFF file does not start with 'OFF'".into());
    }
    head.remove(0);
    if head.is_empty() {
        head = lines
            .next()
            .ok_or("OFF file has no counts")?
            .split_whitespace()
            .collect();
    }
    let num = |s: Option<&&str>| {
        s.and_then(|s| s.parse::<usize>().ok())
            .ok_or("bad OFF counts")
    };
    let (nv, nf) = (num(head.first())?, num(head.get(1))?);
    if nv > crate::MAX_VERTICES || nf > crate::MAX_TRIANGLES {
        return Err(format!(
            "OFF counts {nv} vertices and {nf} faces, more than the {} and {} accepted",
            crate::MAX_VERTICES,
            crate::MAX_TRIANGLES
        ));
    }
    // Never trust a header for an allocation: a vertex line takes at least 6 bytes.
    let mut positions = Vec::with_capacity(nv.min(text.len() / 6));
    for i in 0..nv {
        let l = lines
            .next()
            .ok_or_else(|| format!("OFF ends before vertex {i}"))?;
        let c: Vec<f64> = l
            .split_whitespace()
            .take(3)
            .map(|t| t.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("bad OFF vertex {i}"))?;
        if c.len() < 3 {
            return Err(format!("OFF vertex {i} has fewer than 3 coordinates"));
        }
        positions.push([c[0], c[1], c[2]]);
    }
    let mut triangles = Vec::new();
    for i in 0..nf {
        let l = lines
            .next()
            .ok_or_else(|| format!("OFF ends before face {i}"))?;
        let t: Vec<i64> = l
            .split_whitespace()
            .map(|t| t.parse::<i64>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("bad OFF face {i}"))?;
        let n = *t.first().ok_or_else(|| format!("empty OFF face {i}"))?;
        let n = usize::try_from(n)
            .ok()
            .filter(|&n| n < t.len())
            .ok_or_else(|| format!("OFF face {i} lists fewer than {n} vertices"))?;
        if t.len() < n + 1 {
            return Err(format!("OFF face {i} lists fewer than {n} vertices"));
        }
        ply::fan(&t[1..=n], nv, &mut triangles, &format!("OFF face {i}"))?;
    }
    Ok((positions, triangles, nf))
}

fn off_rewrite(text: &str, positions: &[[f64; 3]]) -> String {
    // The vertex lines are the data lines after the header (and the counts line if separate).
    let data: Vec<(usize, &str)> = off_lines(text).collect();
    let first_tokens = data[0].1.split_whitespace().count();
    let skip = if first_tokens > 1 { 1 } else { 2 };
    let mut out = String::with_capacity(text.len() + text.len() / 4);
    let mut cursor = 0;
    for (k, p) in positions.iter().enumerate() {
        let (at, _) = data[skip + k];
        let line_end = text[at..].find('\n').map_or(text.len(), |e| at + e);
        let line = &text[at..line_end];
        // Replace the first three tokens, keep indentation, colours and comments.
        let indent = line.len() - line.trim_start().len();
        let mut rest = line.trim_start();
        for _ in 0..3 {
            rest = rest.trim_start();
            rest = &rest[rest.find(char::is_whitespace).unwrap_or(rest.len())..];
        }
        out.push_str(&text[cursor..at + indent]);
        let _ = write!(out, "{:?} {:?} {:?}{rest}", p[0], p[1], p[2]);
        cursor = line_end;
    }
    out.push_str(&text[cursor..]);
    out
}

/// STL keeps one vertex per facet corner; corners with identical coordinates are welded for
/// the analysis, and each corner is written back from its welded vertex.
struct Stl {
    binary: bool,
    /// Binary: the 80-byte header and each facet's 2 attribute bytes. ASCII: the solid name.
    header: Vec<u8>,
    attributes: Vec<[u8; 2]>,
    welded: Vec<[f64; 3]>,
    corners: Vec<[u32; 3]>,
}

/// Whether `bytes` read as binary STL: its facet count (bytes 80-84) gives exactly its size.
/// A header starting with "solid" does not decide it (binary files from many tools have one).
fn stl_looks_binary(bytes: &[u8]) -> bool {
    bytes.len() >= 84 && {
        let n = u32::from_le_bytes(bytes[80..84].try_into().expect("4 bytes")) as usize;
        n.checked_mul(50).and_then(|b| b.checked_add(84)) == Some(bytes.len())
    }
}

impl Stl {
    fn parse(bytes: &[u8]) -> Result<Stl, String> {
        let is_binary = stl_looks_binary(bytes);
        let mut raw: Vec<[[f32; 3]; 3]> = Vec::new();
        let mut attributes = Vec::new();
        let header;
        if is_binary {
            header = bytes[..80].to_vec();
            let n = u32::from_le_bytes(bytes[80..84].try_into().expect("4 bytes")) as usize;
            for f in 0..n {
                let rec = &bytes[84 + 50 * f..84 + 50 * (f + 1)];
                let fl = |k: usize| {
                    f32::from_le_bytes(rec[4 * k..4 * k + 4].try_into().expect("4 bytes"))
                };
                raw.push([
                    [fl(3), fl(4), fl(5)],
                    [fl(6), fl(7), fl(8)],
                    [fl(9), fl(10), fl(11)],
                ]);
                attributes.push([rec[48], rec[49]]);
            }
        } else {
            let text = std::str::from_utf8(bytes).map_err(|_| "STL is neither binary nor ASCII")?;
            let first = text.lines().next().unwrap_or("");
            if !first.trim_start().starts_with("solid") {
                return Err(
                    "STL is neither a valid binary file nor ASCII starting with 'solid'".into(),
                );
            }
            header = first.trim().as_bytes().to_vec();
            let mut corner = Vec::with_capacity(3);
            for l in text.lines() {
                let mut it = l.split_whitespace();
                if it.next() == Some("vertex") {
                    let c: Vec<f32> = it
                        .take(3)
                        .map(|t| t.parse::<f32>())
                        .collect::<Result<_, _>>()
                        .map_err(|_| format!("bad STL vertex line '{l}'"))?;
                    if c.len() != 3 {
                        return Err(format!("bad STL vertex line '{l}'"));
                    }
                    corner.push([c[0], c[1], c[2]]);
                    if corner.len() == 3 {
                        raw.push([corner[0], corner[1], corner[2]]);
                        corner.clear();
                    }
                }
            }
        }
        let mut index = std::collections::HashMap::new();
        let mut welded = Vec::new();
        let corners = raw
            .iter()
            .map(|f| {
                f.map(|c| {
                    *index.entry(c.map(f32::to_bits)).or_insert_with(|| {
                        welded.push(c.map(|x| x as f64));
                        (welded.len() - 1) as u32
                    })
                })
            })
            .collect();
        Ok(Stl {
            binary: is_binary,
            header,
            attributes,
            welded,
            corners,
        })
    }

    fn from_indexed(positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> Stl {
        let mut header = b"binary STL written by spectralmark".to_vec();
        header.resize(80, b' ');
        Stl {
            binary: true,
            header,
            attributes: vec![[0, 0]; triangles.len()],
            welded: positions.to_vec(),
            corners: triangles.to_vec(),
        }
    }

    fn rewrite(&self, positions: &[[f64; 3]]) -> Vec<u8> {
        // Facet normals follow from the moved corners; STL stores f32.
        let normal = |f: &[u32; 3]| {
            let [a, b, c] = f.map(|i| positions[i as usize]);
            unit_normal(a, b, c).map_or([0.0; 3], |n| n.map(|x| x as f32))
        };
        if self.binary {
            let mut out = self.header.clone();
            out.extend((self.corners.len() as u32).to_le_bytes());
            for (f, attr) in self.corners.iter().zip(&self.attributes) {
                for x in normal(f) {
                    out.extend(x.to_le_bytes());
                }
                for &i in f {
                    for x in positions[i as usize] {
                        out.extend((x as f32).to_le_bytes());
                    }
                }
                out.extend(attr);
            }
            out
        } else {
            let name = String::from_utf8_lossy(&self.header).into_owned();
            let mut s = format!("{name}\n");
            for f in &self.corners {
                let n = normal(f);
                let _ = writeln!(
                    s,
                    "  facet normal {:?} {:?} {:?}\n    outer loop",
                    n[0], n[1], n[2]
                );
                for &i in f {
                    let p = positions[i as usize].map(|x| x as f32);
                    let _ = writeln!(s, "      vertex {:?} {:?} {:?}", p[0], p[1], p[2]);
                }
                s += "    endloop\n  endfacet\n";
            }
            let end = name.trim_start().strip_prefix("solid").unwrap_or("").trim();
            let _ = writeln!(s, "endsolid {end}");
            let mut out = s.into_bytes();
            // A text file whose bytes 80-84 happen to count its own size would read back as
            // binary (fuzzing found one: a solid name of 72 bytes and no facets); one more
            // newline changes the size and nothing else.
            if stl_looks_binary(&out) {
                out.push(b'\n');
            }
            out
        }
    }
}

/// The unit normal of triangle (a, b, c) by its winding; None for a zero-area triangle.
pub fn unit_normal(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> Option<[f64; 3]> {
    let (u, v) = (
        [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
        [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
    );
    let n = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    (len > 0.0).then(|| n.map(|x| x / len))
}

/// The in-place binary PLY reader (`ply`) against ply-rs-bw's: kept here, in the parent, so
/// that `ply` imports nothing from it (tests/module_graph.rs).
#[cfg(test)]
mod ply_tests {
    use super::{Kind, Source, parse, ply_geometry, read_ply_header, read_ply_payload};
    use ply_rs_bw::ply::{Encoding, Ply};
    use ply_rs_bw::writer::Writer;

    /// A binary PLY: `double` or `float` coordinates between other vertex properties, faces
    /// with a scalar before their (quad and triangle) index lists, and an element with a list
    /// after them.
    fn file(big: bool, double: bool) -> Vec<u8> {
        let (ty, fmt) = (
            if double { "double" } else { "float" },
            if big {
                "binary_big_endian"
            } else {
                "binary_little_endian"
            },
        );
        let mut b = format!(
            "ply\nformat {fmt} 1.0\ncomment test\nelement vertex 5\nproperty uchar red\n\
             property {ty} x\nproperty {ty} y\nproperty short s\nproperty {ty} z\n\
             element face 2\nproperty int flags\nproperty list uchar uint vertex_indices\n\
             element strip 1\nproperty list int int items\nend_header\n"
        )
        .into_bytes();
        let f = |b: &mut Vec<u8>, x: f64| {
            if double {
                b.extend(if big {
                    x.to_be_bytes()
                } else {
                    x.to_le_bytes()
                })
            } else {
                let x = x as f32;
                b.extend(if big {
                    x.to_be_bytes()
                } else {
                    x.to_le_bytes()
                })
            }
        };
        let i32b = |b: &mut Vec<u8>, x: i32| {
            b.extend(if big {
                x.to_be_bytes()
            } else {
                x.to_le_bytes()
            })
        };
        for v in 0..5 {
            b.push(v as u8 * 10);
            f(&mut b, v as f64 * 0.1 + 1.0 / 3.0);
            f(&mut b, -(v as f64));
            b.extend(if big {
                (-7i16).to_be_bytes()
            } else {
                (-7i16).to_le_bytes()
            });
            f(&mut b, 1e-3 * v as f64);
        }
        for (flags, face) in [(9, &[0u32, 1, 2, 3][..]), (-1, &[2, 3, 4][..])] {
            i32b(&mut b, flags);
            b.push(face.len() as u8);
            for &i in face {
                b.extend(if big {
                    i.to_be_bytes()
                } else {
                    i.to_le_bytes()
                });
            }
        }
        i32b(&mut b, 2);
        i32b(&mut b, 4);
        i32b(&mut b, 1);
        b
    }

    #[test]
    fn in_place_reading_and_rewriting_equal_ply_rs() {
        for big in [false, true] {
            for double in [false, true] {
                let bytes = file(big, double);
                let f = parse(Kind::Ply, &bytes).unwrap();
                assert!(
                    matches!(f.source, Source::BinaryPly(_)),
                    "the in-place reader"
                );
                // ply-rs-bw's reading of the same bytes.
                let (header, start) = read_ply_header(&bytes).unwrap();
                assert_ne!(header.encoding, Encoding::Ascii);
                let mut ply: Ply<_> = read_ply_payload(&bytes, header, start).unwrap();
                let (p, t, n) = ply_geometry(&ply).unwrap();
                assert_eq!(
                    (f.positions.clone(), f.triangles.clone(), f.polygons),
                    (p, t, n)
                );
                assert_eq!(f.triangles, [[0, 1, 2], [0, 2, 3], [2, 3, 4]]);
                // The rewrite with the positions as read is the file itself, and with moved
                // positions it is what ply-rs-bw writes (which keeps this header as it is).
                assert_eq!(f.rewrite(&f.positions).unwrap(), bytes);
                let moved: Vec<[f64; 3]> = f
                    .positions
                    .iter()
                    .map(|q| q.map(|x| x * 1.5 + 0.25))
                    .collect();
                let ours = f.rewrite(&moved).unwrap();
                for (el, q) in ply
                    .payload
                    .get_mut("vertex")
                    .unwrap()
                    .iter_mut()
                    .zip(&moved)
                {
                    for (name, &c) in ["x", "y", "z"].iter().zip(q) {
                        let v = el.get_mut(*name).unwrap();
                        *v = match v {
                            ply_rs_bw::ply::Property::Float(_) => {
                                ply_rs_bw::ply::Property::Float(c as f32)
                            }
                            _ => ply_rs_bw::ply::Property::Double(c),
                        };
                    }
                }
                let mut theirs = Vec::new();
                Writer::new().write_ply(&mut theirs, &mut ply).unwrap();
                assert_eq!(ours, theirs, "big {big} double {double}");
                let g = parse(Kind::Ply, &ours).unwrap();
                let expect: Vec<[f64; 3]> = if double {
                    moved.clone()
                } else {
                    moved.iter().map(|q| q.map(|x| x as f32 as f64)).collect()
                };
                assert_eq!(g.positions, expect);
            }
        }
    }

    #[test]
    fn truncated_or_bad_binary_files_are_errors() {
        let bytes = file(false, true);
        for cut in [bytes.len() - 1, bytes.len() - 13, bytes.len() - 60] {
            assert!(parse(Kind::Ply, &bytes[..cut]).is_err(), "cut at {cut}");
        }
        // A face index past the vertices.
        let mut bad = bytes.clone();
        let at = bytes.len() - 12 - 4;
        bad[at..at + 4].copy_from_slice(&5u32.to_le_bytes());
        let e = parse(Kind::Ply, &bad).err().unwrap();
        assert!(e.contains("PLY face 1 refers to vertex 5"), "{e}");
    }
}
