//! Binary PLY read straight into position and index arrays (issue 24): the file's bytes are
//! kept, each record is read where it lies (no per-element property maps: ply-rs-bw's
//! `DefaultElement` costs a hash map per vertex and per face, 2.7 KB per vertex of a scan),
//! and a rewrite copies the bytes with only the x, y and z of each vertex replaced, so every
//! other byte (header, comments, other properties and elements, bytes after the last element)
//! stays as it was.
//!
//! Taken for binary files whose vertex element has only scalar properties with x, y, z of
//! type float or double, whose list counts are integers and whose face indices (if any) are
//! an integer list; anything else goes through ply-rs-bw as before (`super::read_ply`).
//! The header is ply-rs-bw's, checked by `super::ply_counts_fit` before this runs.

use ply_rs_bw::ply::{Encoding, Header, PropertyType, ScalarType};
use std::io::{self, Write};

/// Where the vertex coordinates lie in the kept bytes.
pub struct BinaryPly {
    pub bytes: Vec<u8>,
    big_endian: bool,
    /// Byte offset of the first vertex record, the record size and the vertex count.
    vertex_start: usize,
    stride: usize,
    count: usize,
    /// Offset of x, y, z within a record, and whether each is a double (else a float).
    xyz: [(usize, bool); 3],
}

fn size(t: &ScalarType) -> usize {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

fn integer(t: &ScalarType) -> bool {
    !matches!(t, ScalarType::Float | ScalarType::Double)
}

/// The integer at `b[at..]` of type `t` (an integer type), or None past the end.
fn int_at(b: &[u8], at: usize, t: &ScalarType, big: bool) -> Option<i64> {
    let s = b.get(at..at + size(t))?;
    macro_rules! num {
        ($ty:ty) => {{
            let a = s.try_into().ok()?;
            (if big {
                <$ty>::from_be_bytes(a)
            } else {
                <$ty>::from_le_bytes(a)
            }) as i64
        }};
    }
    Some(match t {
        ScalarType::Char => s[0] as i8 as i64,
        ScalarType::UChar => s[0] as i64,
        ScalarType::Short => num!(i16),
        ScalarType::UShort => num!(u16),
        ScalarType::Int => num!(i32),
        ScalarType::UInt => num!(u32),
        ScalarType::Float | ScalarType::Double => return None,
    })
}

/// Whether the fast path reads this header (see the module documentation).
pub fn handled(header: &Header) -> bool {
    if header.encoding == Encoding::Ascii {
        return false;
    }
    let Some(v) = header.elements.get("vertex") else {
        return false;
    };
    let scalar = |p: &PropertyType| matches!(p, PropertyType::Scalar(_));
    let xyz_real = ["x", "y", "z"].iter().all(|n| {
        v.properties.get(*n).is_some_and(|p| {
            matches!(
                p.data_type,
                PropertyType::Scalar(ScalarType::Float | ScalarType::Double)
            )
        })
    });
    let counts_integer = header.elements.values().all(|e| {
        e.properties.values().all(|p| match &p.data_type {
            PropertyType::Scalar(_) => true,
            PropertyType::List(c, _) => integer(c),
        })
    });
    let faces_ok = header.elements.get("face").is_none_or(|f| {
        let idx = f
            .properties
            .get("vertex_indices")
            .or_else(|| f.properties.get("vertex_index"));
        matches!(idx.map(|p| &p.data_type), Some(PropertyType::List(_, t)) if integer(t))
    });
    xyz_real && counts_integer && faces_ok && v.properties.values().all(|p| scalar(&p.data_type))
}

/// Reads a binary PLY whose header (`header`, ending at `data_start`) `handled` accepts:
/// positions, fan-triangulated faces and the face count, as `super::ply_geometry` gives them.
#[allow(clippy::type_complexity)]
pub fn read(
    bytes: Vec<u8>,
    header: &Header,
    data_start: usize,
) -> Result<(BinaryPly, Vec<[f64; 3]>, Vec<[u32; 3]>, usize), String> {
    let big = header.encoding == Encoding::BinaryBigEndian;
    let short = || "bad PLY: the file ends inside its data".to_string();
    let mut at = data_start;
    let (mut positions, mut triangles, mut polygons) = (Vec::new(), Vec::new(), 0);
    let mut layout = None;
    // A face error is reported only if the whole payload reads (as the generic reader, which
    // reads the payload before the geometry).
    let mut face_error: Option<String> = None;
    let vertex_count = header.elements.get("vertex").map_or(0, |v| v.count);
    let mut poly: Vec<i64> = Vec::new();
    for (name, e) in &header.elements {
        let fixed: Option<usize> = e
            .properties
            .values()
            .map(|p| match &p.data_type {
                PropertyType::Scalar(t) => Some(size(t)),
                PropertyType::List(..) => None,
            })
            .sum();
        if name == "vertex" {
            let stride = fixed.expect("handled: scalar vertex properties");
            let mut xyz = [(0, false); 3];
            let mut off = 0;
            for (pname, p) in &e.properties {
                let PropertyType::Scalar(t) = &p.data_type else {
                    unreachable!("handled")
                };
                if let Some(k) = ["x", "y", "z"].iter().position(|n| n == pname) {
                    xyz[k] = (off, *t == ScalarType::Double);
                }
                off += size(t);
            }
            let end = e
                .count
                .checked_mul(stride)
                .and_then(|n| n.checked_add(at))
                .filter(|&end| end <= bytes.len())
                .ok_or_else(short)?;
            let l = BinaryPly {
                bytes: Vec::new(),
                big_endian: big,
                vertex_start: at,
                stride,
                count: e.count,
                xyz,
            };
            positions = (0..e.count).map(|i| l.get(&bytes, i)).collect();
            layout = Some(l);
            at = end;
        } else if let Some(stride) = fixed {
            at = e
                .count
                .checked_mul(stride)
                .and_then(|n| n.checked_add(at))
                .filter(|&end| end <= bytes.len())
                .ok_or_else(short)?;
        } else {
            let is_face = name == "face";
            let index = if e.properties.contains_key("vertex_indices") {
                "vertex_indices"
            } else {
                "vertex_index"
            };
            if is_face {
                polygons = e.count;
                // At least one triangle per face; never more than the bytes could hold
                // (ply_counts_fit checked the count against them).
                triangles.reserve(e.count);
            }
            for i in 0..e.count {
                for (pname, p) in &e.properties {
                    match &p.data_type {
                        PropertyType::Scalar(t) => at += size(t),
                        PropertyType::List(ct, it) => {
                            let n = int_at(&bytes, at, ct, big).ok_or_else(short)?;
                            at += size(ct);
                            let n = usize::try_from(n).map_err(|_| {
                                format!("bad PLY: {name} {i}: negative list length")
                            })?;
                            let len = n.checked_mul(size(it)).ok_or_else(short)?;
                            if at.checked_add(len).is_none_or(|end| end > bytes.len()) {
                                return Err(short());
                            }
                            if is_face && pname == index && face_error.is_none() {
                                poly.clear();
                                poly.extend((0..n).map(|k| {
                                    int_at(&bytes, at + k * size(it), it, big).expect("in bounds")
                                }));
                                if let Err(m) = fan(
                                    &poly,
                                    vertex_count,
                                    &mut triangles,
                                    &format!("PLY face {i}"),
                                ) {
                                    face_error = Some(m);
                                }
                            }
                            at += len;
                        }
                    }
                }
            }
            if at > bytes.len() {
                return Err(short());
            }
        }
    }
    if let Some(m) = face_error {
        return Err(m);
    }
    let mut layout = layout.expect("handled: a vertex element");
    layout.bytes = bytes;
    Ok((layout, positions, triangles, polygons))
}

impl BinaryPly {
    fn coord(&self, b: &[u8], at: usize, double: bool) -> f64 {
        if double {
            let a: [u8; 8] = b[at..at + 8].try_into().expect("in bounds");
            if self.big_endian {
                f64::from_be_bytes(a)
            } else {
                f64::from_le_bytes(a)
            }
        } else {
            let a: [u8; 4] = b[at..at + 4].try_into().expect("in bounds");
            (if self.big_endian {
                f32::from_be_bytes(a)
            } else {
                f32::from_le_bytes(a)
            }) as f64
        }
    }

    fn get(&self, b: &[u8], i: usize) -> [f64; 3] {
        let r = self.vertex_start + i * self.stride;
        self.xyz.map(|(off, double)| self.coord(b, r + off, double))
    }

    /// Writes the file with the coordinates of each vertex replaced by `positions` (float
    /// files keep floats: the nearest f32), every other byte as read. One pass, in blocks.
    pub fn write_to(&self, positions: &[[f64; 3]], w: &mut dyn Write) -> io::Result<()> {
        let b = &self.bytes;
        w.write_all(&b[..self.vertex_start])?;
        const BLOCK: usize = 1 << 14;
        let mut buf = Vec::with_capacity(BLOCK * self.stride);
        for first in (0..self.count).step_by(BLOCK) {
            let last = (first + BLOCK).min(self.count);
            let (s, e) = (
                self.vertex_start + first * self.stride,
                self.vertex_start + last * self.stride,
            );
            buf.clear();
            buf.extend_from_slice(&b[s..e]);
            for (i, p) in positions[first..last].iter().enumerate() {
                for (&(off, double), &c) in self.xyz.iter().zip(p) {
                    let at = i * self.stride + off;
                    if double {
                        let v = if self.big_endian {
                            c.to_be_bytes()
                        } else {
                            c.to_le_bytes()
                        };
                        buf[at..at + 8].copy_from_slice(&v);
                    } else {
                        let c = c as f32;
                        let v = if self.big_endian {
                            c.to_be_bytes()
                        } else {
                            c.to_le_bytes()
                        };
                        buf[at..at + 4].copy_from_slice(&v);
                    }
                }
            }
            w.write_all(&buf)?;
        }
        w.write_all(&b[self.vertex_start + self.count * self.stride..])
    }
}

/// Fan-triangulates one polygon of `count`-vertex indices into `tris` (PLY and OFF faces):
/// an error naming `what` when it has fewer than 3 corners or an index out of range.
pub(super) fn fan(
    poly: &[i64],
    count: usize,
    tris: &mut Vec<[u32; 3]>,
    what: &str,
) -> Result<(), String> {
    if poly.len() < 3 {
        return Err(format!("{what} with fewer than 3 vertices"));
    }
    if let Some(&bad) = poly.iter().find(|&&i| i < 0 || i as usize >= count) {
        return Err(format!(
            "{what} refers to vertex {bad}, but there are {count}"
        ));
    }
    for k in 1..poly.len() - 1 {
        tris.push([poly[0] as u32, poly[k] as u32, poly[k + 1] as u32]);
    }
    Ok(())
}
