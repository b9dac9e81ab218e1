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

/// One POSITION accessor: its analysis vertices in element order, and its min/max numbers.
pub(super) struct PosAccessor {
    pub(super) vertices: Vec<u32>,
    /// Spans and float32 values of the 3 numbers of `min` and of `max`, when present.
    pub(super) bounds: [Option<[(std::ops::Range<usize>, f32); 3]>; 2],
}

/// A stored position: where its 12 bytes are, and the frame it is analysed in.
pub(super) struct Stored {
    pub(super) buffer: usize,
    pub(super) offset: usize,
    pub(super) frame: usize,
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
}

/// What `parse` gives: the file, its world positions, triangles and triangle count.
pub struct Read {
    pub file: GltfFile,
    pub positions: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
}
