//! The file as read: what the rewrite needs to change positions and nothing else.

use super::buffers::Buffer;
use super::json::Node;
use super::transform::Affine;
use std::path::PathBuf;

/// The most bytes a buffer may hold (a GLB, whose lengths are 32-bit, cannot hold more): a
/// larger byteLength is refused before anything is allocated for it.
pub(super) const MAX_BUFFER: usize = u32::MAX as usize;

/// JSON patches: (byte range, new text), sorted and disjoint.
pub(super) type Patches = Vec<(std::ops::Range<usize>, String)>;

/// A buffer view: buffer, byte offset, byte length, byte stride, and its JSON.
pub(super) type View<'a> = (usize, usize, usize, Option<usize>, &'a Node);

/// The spans and float32 values of the 3 numbers of a `min` or `max`.
pub(super) type Bound = [(std::ops::Range<usize>, f32); 3];

/// One POSITION accessor: its analysis vertices in element order, and its min/max numbers.
pub(super) struct PosAccessor {
    pub(super) vertices: Vec<u32>,
    /// Spans and float32 values of the 3 numbers of `min` and of `max`, when present.
    pub(super) bounds: [Option<Bound>; 2],
}

/// A stored position: where its 12 bytes are, and the frame it is analysed in.
pub(super) struct Stored {
    pub(super) buffer: usize,
    pub(super) offset: usize,
    pub(super) frame: usize,
    pub(super) enc: Enc,
}

/// A glTF or GLB file as read, with what its rewrite needs.
pub struct GltfFile {
    pub(super) glb: bool,
    /// The path read from (None: parsed from bytes, no external buffers).
    pub(super) origin: Option<PathBuf>,
    /// The whole input (GLB: for its chunks).
    pub(super) raw: Vec<u8>,
    /// The JSON text (GLB: the JSON chunk's data, with its padding) and where it is in `raw`.
    pub(super) json: std::ops::Range<usize>,
    pub(super) buffers: Vec<Buffer>,
    pub(super) stored: Vec<Stored>,
    /// World transform (for reading) and its inverse (for writing) of each frame.
    pub(super) frames: Vec<(Affine, Affine)>,
    pub(super) accessors: Vec<PosAccessor>,
    /// The world positions as read (a vertex given back unchanged keeps its bytes).
    pub(super) original: Vec<[f64; 3]>,
    /// Where the views and buffers are, for a rewrite that changes a view's length (Draco).
    pub(super) layout: super::relayout::Layout,
}

/// What `parse` gives: the file, its world positions, triangles and triangle count.
pub struct Read {
    pub file: GltfFile,
    pub positions: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

/// How a stored position's three components are encoded: float32, or an integer type of
/// `KHR_mesh_quantization` (normalised or not), the accessor's `componentType` and
/// `normalized`. Its node transform then maps the integers to the mesh's frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Enc {
    F32,
    I8(bool),
    U8(bool),
    I16(bool),
    U16(bool),
}

impl Enc {
    pub(super) fn of(component_type: usize, normalized: bool) -> Option<Enc> {
        Some(match component_type {
            5126 => Enc::F32,
            5120 => Enc::I8(normalized),
            5121 => Enc::U8(normalized),
            5122 => Enc::I16(normalized),
            5123 => Enc::U16(normalized),
            _ => return None,
        })
    }
    /// Bytes of one component.
    pub(super) fn width(self) -> usize {
        match self {
            Enc::F32 => 4,
            Enc::I8(_) | Enc::U8(_) => 1,
            Enc::I16(_) | Enc::U16(_) => 2,
        }
    }
    /// The integer range and whether it is normalised (None: float32).
    fn range(self) -> Option<(f64, f64, bool)> {
        match self {
            Enc::F32 => None,
            Enc::I8(n) => Some((-128.0, 127.0, n)),
            Enc::U8(n) => Some((0.0, 255.0, n)),
            Enc::I16(n) => Some((-32768.0, 32767.0, n)),
            Enc::U16(n) => Some((0.0, 65535.0, n)),
        }
    }
    /// The raw stored value of a component (float32, or the integer as it is stored: what an
    /// accessor's `min`/`max` hold, whatever `normalized` says).
    pub(super) fn raw(self, b: &[u8]) -> f64 {
        match self {
            Enc::F32 => f32::from_le_bytes(b[..4].try_into().expect("4")) as f64,
            Enc::I8(_) => b[0] as i8 as f64,
            Enc::U8(_) => b[0] as f64,
            Enc::I16(_) => i16::from_le_bytes([b[0], b[1]]) as f64,
            Enc::U16(_) => u16::from_le_bytes([b[0], b[1]]) as f64,
        }
    }
    /// The value a component stands for (glTF 2.0 §3.11: normalised integers divided by
    /// their largest value, signed ones clamped at -1).
    pub(super) fn decode(self, b: &[u8]) -> f64 {
        let r = self.raw(b);
        match self.range() {
            Some((_, hi, true)) => (r / hi).max(-1.0),
            _ => r,
        }
    }
    /// The bytes of `x` in this encoding: rounded to the nearest integer (normalised:
    /// scaled first) and clamped to the type's range, with whether it was clamped; float32
    /// as `x as f32` (None when it does not fit).
    pub(super) fn encode(self, x: f64, out: &mut Vec<u8>) -> Option<bool> {
        let Some((lo, hi, norm)) = self.range() else {
            let c = x as f32;
            out.extend_from_slice(&c.to_le_bytes());
            return c.is_finite().then_some(false);
        };
        if !x.is_finite() {
            return None;
        }
        let q = if norm { x * hi } else { x }.round();
        let lo = if norm && lo < 0.0 { -hi } else { lo };
        let c = q.clamp(lo, hi);
        match self {
            Enc::I8(_) => out.push(c as i8 as u8),
            Enc::U8(_) => out.push(c as u8),
            Enc::I16(_) => out.extend_from_slice(&(c as i16).to_le_bytes()),
            Enc::U16(_) => out.extend_from_slice(&(c as u16).to_le_bytes()),
            Enc::F32 => unreachable!("handled above"),
        }
        Some(c != q)
    }
    /// Words for the CLI: what writing positions in this encoding does to them.
    pub(super) fn words(self) -> Option<String> {
        let (bits, signed, norm) = match self {
            Enc::F32 => return None,
            Enc::I8(n) => (8, true, n),
            Enc::U8(n) => (8, false, n),
            Enc::I16(n) => (16, true, n),
            Enc::U16(n) => (16, false, n),
        };
        Some(format!(
            "{bits}-bit {}{} integers (KHR_mesh_quantization)",
            if norm { "normalised " } else { "" },
            if signed { "signed" } else { "unsigned" }
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantised_components_round_trip() {
        // glTF 2.0 §3.11: i16 normalised c / 32767, clamped at -1; u8 c / 255.
        let mut b = Vec::new();
        assert_eq!(Enc::I16(true).encode(0.5, &mut b), Some(false));
        assert_eq!(i16::from_le_bytes([b[0], b[1]]), 16384); // round(0.5 * 32767)
        assert_eq!(Enc::I16(true).decode(&b), 16384.0 / 32767.0);
        assert_eq!(Enc::I16(true).decode(&(-32768i16).to_le_bytes()), -1.0);
        b.clear();
        assert_eq!(Enc::I16(true).encode(1.25, &mut b), Some(true)); // clamped
        assert_eq!(i16::from_le_bytes([b[0], b[1]]), 32767);
        b.clear();
        assert_eq!(Enc::I16(true).encode(-1.5, &mut b), Some(true));
        assert_eq!(i16::from_le_bytes([b[0], b[1]]), -32767);
        b.clear();
        assert_eq!(Enc::U8(true).encode(0.2, &mut b), Some(false));
        assert_eq!(b, [51]);
        assert_eq!(Enc::U8(true).decode(&b), 0.2);
        b.clear();
        assert_eq!(Enc::I8(false).encode(-3.4, &mut b), Some(false));
        assert_eq!((b[0] as i8, Enc::I8(false).raw(&b)), (-3, -3.0));
        b.clear();
        assert_eq!(Enc::U16(false).encode(70000.0, &mut b), Some(true));
        assert_eq!(u16::from_le_bytes([b[0], b[1]]), 65535);
        b.clear();
        assert_eq!(Enc::F32.encode(0.1, &mut b), Some(false));
        assert_eq!(Enc::F32.decode(&b), 0.1f32 as f64);
        assert_eq!(Enc::F32.encode(1e300, &mut Vec::new()), None);
        assert_eq!(Enc::I16(true).encode(f64::NAN, &mut Vec::new()), None);
        assert_eq!(Enc::of(5122, true), Some(Enc::I16(true)));
        assert_eq!(Enc::of(5125, false), None);
    }
}
