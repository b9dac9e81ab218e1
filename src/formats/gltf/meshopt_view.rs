//! `EXT_meshopt_compression` (and its ratified twin `KHR_meshopt_compression`): a buffer view
//! whose bytes are meshoptimizer's vertex or index codec output, decoded by meshoptimizer's
//! own decoders (the `meshopt` crate vendors its C source) into the bytes the view stands for.
//! Every precondition of the C decoders is checked here first (a failed C `assert` would abort
//! the process): element size, count, filter and stride combinations, and the decoded size
//! against the library's limits before anything is allocated.

use super::json::{Node, field, has_extension};

/// The most bytes all decoded views of one file may take (4 GiB, as a GLB's buffers).
pub(super) const MAX_DECODED: usize = u32::MAX as usize;

/// A compressed view's extension object: where its compressed bytes are and what they decode to.
#[derive(Clone, Debug)]
pub(super) struct Compressed {
    pub(super) buffer: usize,
    pub(super) offset: usize,
    pub(super) length: usize,
    pub(super) stride: usize,
    pub(super) count: usize,
    mode: Mode,
    filter: Filter,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Mode {
    Attributes,
    Triangles,
    Indices,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Filter {
    None,
    Octahedral,
    Quaternion,
    Exponential,
}

/// The view's compression, None when it has none.
pub(super) fn compressed(view: &Node, what: &str) -> Result<Option<Compressed>, String> {
    let Some(name) = has_extension(
        view,
        &["EXT_meshopt_compression", "KHR_meshopt_compression"],
    ) else {
        return Ok(None);
    };
    let ext = view
        .get("extensions")
        .and_then(|e| e.get(&name))
        .expect("has_extension found it");
    let what = format!("{what} ({name})");
    let word = |k: &str| ext.get(k).and_then(Node::str);
    let mode = match word("mode") {
        Some("ATTRIBUTES") => Mode::Attributes,
        Some("TRIANGLES") => Mode::Triangles,
        Some("INDICES") => Mode::Indices,
        m => {
            return Err(format!(
                "{what}: mode {m:?} is not ATTRIBUTES, TRIANGLES or INDICES"
            ));
        }
    };
    let filter = match word("filter") {
        None | Some("NONE") => Filter::None,
        Some("OCTAHEDRAL") => Filter::Octahedral,
        Some("QUATERNION") => Filter::Quaternion,
        Some("EXPONENTIAL") => Filter::Exponential,
        Some(f) => return Err(format!("{what}: unknown filter {f:?}")),
    };
    let c = Compressed {
        buffer: field(ext, "buffer", None, &what)?,
        offset: field(ext, "byteOffset", Some(0), &what)?,
        length: field(ext, "byteLength", None, &what)?,
        stride: field(ext, "byteStride", None, &what)?,
        count: field(ext, "count", None, &what)?,
        mode,
        filter,
    };
    // meshoptimizer's preconditions (its decoders assert them).
    let ok = match mode {
        Mode::Attributes => c.stride % 4 == 0 && (4..=256).contains(&c.stride),
        Mode::Triangles => matches!(c.stride, 2 | 4) && c.count % 3 == 0,
        Mode::Indices => matches!(c.stride, 2 | 4),
    };
    if !ok {
        return Err(format!(
            "{what}: byteStride {} with count {} is not a valid {} stream",
            c.stride,
            c.count,
            match mode {
                Mode::Attributes => "vertex (a multiple of 4, at most 256)",
                Mode::Triangles => "triangle index (2 or 4 bytes, a multiple of 3 indices)",
                Mode::Indices => "index (2 or 4 bytes)",
            }
        ));
    }
    let filter_ok = match c.filter {
        Filter::None => true,
        _ if mode != Mode::Attributes => false,
        Filter::Octahedral => matches!(c.stride, 4 | 8),
        Filter::Quaternion => c.stride == 8,
        Filter::Exponential => c.stride % 4 == 0,
    };
    if !filter_ok {
        return Err(format!(
            "{what}: its filter does not fit byteStride {} and mode",
            c.stride
        ));
    }
    Ok(Some(c))
}

impl Compressed {
    /// Whether moved positions in these bytes can be encoded again: a vertex stream without a
    /// filter (what gltf-transform and gltfpack write for positions). The filters are lossy
    /// transforms whose encoders this writer does not run.
    pub(super) fn writable(&self) -> Result<(), String> {
        if self.mode != Mode::Attributes || self.filter != Filter::None {
            return Err(format!(
                "its positions are in a meshopt stream with mode {:?} and filter {:?}: only unfiltered vertex streams are written back; embed into another format (.ply)",
                self.mode, self.filter
            ));
        }
        Ok(())
    }

    /// The vertex codec's bytes for `decoded` (count × stride bytes) in the format version of
    /// `original` (the stream read: its first byte is 0xA0 | version), read back by the decoder
    /// and compared before they are given.
    pub(super) fn encode(
        &self,
        decoded: &[u8],
        original: &[u8],
        what: &str,
    ) -> Result<Vec<u8>, String> {
        self.writable()?;
        if decoded.len() != self.count * self.stride {
            return Err(format!(
                "{what}: {} bytes for {} elements of {}",
                decoded.len(),
                self.count,
                self.stride
            ));
        }
        let version = match original.first() {
            Some(&b) if b & 0xF0 == 0xA0 && b & 0x0F <= 1 => (b & 0x0F) as i32,
            _ => return Err(format!("{what}: its meshopt stream has an unknown version")),
        };
        // SAFETY: a pure function of the counts.
        let bound =
            unsafe { meshopt::ffi::meshopt_encodeVertexBufferBound(self.count, self.stride) };
        let mut out = vec![0u8; bound];
        // Aligned copy of the input (the encoder reads elements whole).
        let mut words = vec![0u32; decoded.len().div_ceil(4)];
        bytemuck_bytes(&mut words)[..decoded.len()].copy_from_slice(decoded);
        // SAFETY: out holds `bound` bytes, the input count × stride; stride is a multiple of 4 at
        // most 256 (checked when read), level 2 in 0..=9, version 0 or 1 (asserted by the C
        // code: all checked here first).
        let n = unsafe {
            meshopt::ffi::meshopt_encodeVertexBufferLevel(
                out.as_mut_ptr(),
                out.len(),
                words.as_ptr().cast(),
                self.count,
                self.stride,
                2,
                version,
            )
        };
        if n == 0 {
            return Err(format!(
                "{what}: meshopt could not encode the vertex stream"
            ));
        }
        out.truncate(n);
        if self.decode(&out, what)? != decoded {
            return Err(format!(
                "{what}: the re-encoded meshopt stream does not decode to its bytes"
            ));
        }
        Ok(out)
    }

    /// The decoded size, refused beyond `room` bytes (what the file may still decode).
    pub(super) fn decoded_len(&self, what: &str, room: usize) -> Result<usize, String> {
        self.count
            .checked_mul(self.stride)
            .filter(|&n| n <= room)
            .ok_or_else(|| {
                format!(
                    "{what}: {} elements of {} bytes decode to more than the {MAX_DECODED} bytes a file may decode to",
                    self.count, self.stride
                )
            })
    }

    /// Decodes `data` (the compressed bytes, checked to lie in their buffer) into `len` bytes.
    pub(super) fn decode(&self, data: &[u8], what: &str) -> Result<Vec<u8>, String> {
        let len = self.count * self.stride;
        // Decoded into 4-byte aligned memory: the filters read whole 16- and 32-bit values.
        let mut words = vec![0u32; len.div_ceil(4)];
        let out: &mut [u8] = &mut bytemuck_bytes(&mut words)[..len];
        let rc = match self.mode {
            Mode::Attributes => unsafe {
                meshopt::ffi::meshopt_decodeVertexBuffer(
                    out.as_mut_ptr().cast(),
                    self.count,
                    self.stride,
                    data.as_ptr(),
                    data.len(),
                )
            },
            Mode::Triangles => unsafe {
                meshopt::ffi::meshopt_decodeIndexBuffer(
                    out.as_mut_ptr().cast(),
                    self.count,
                    self.stride,
                    data.as_ptr(),
                    data.len(),
                )
            },
            Mode::Indices => unsafe {
                meshopt::ffi::meshopt_decodeIndexSequence(
                    out.as_mut_ptr().cast(),
                    self.count,
                    self.stride,
                    data.as_ptr(),
                    data.len(),
                )
            },
        };
        if rc != 0 {
            return Err(format!(
                "{what}: its meshopt data do not decode (error {rc})"
            ));
        }
        // Filters decode in place, on whole elements; the lengths were checked above.
        unsafe {
            match self.filter {
                Filter::None => {}
                Filter::Octahedral => meshopt::ffi::meshopt_decodeFilterOct(
                    out.as_mut_ptr().cast(),
                    self.count,
                    self.stride,
                ),
                Filter::Quaternion => meshopt::ffi::meshopt_decodeFilterQuat(
                    out.as_mut_ptr().cast(),
                    self.count,
                    self.stride,
                ),
                Filter::Exponential => meshopt::ffi::meshopt_decodeFilterExp(
                    out.as_mut_ptr().cast(),
                    self.count,
                    self.stride,
                ),
            }
        }
        Ok(out.to_vec())
    }
}

/// The bytes of a `u32` slice (any bit pattern is a valid `u8`).
fn bytemuck_bytes(w: &mut [u32]) -> &mut [u8] {
    let n = w.len() * 4;
    // SAFETY: u8 has no alignment or validity requirement; the length is the same memory.
    unsafe { std::slice::from_raw_parts_mut(w.as_mut_ptr().cast::<u8>(), n) }
}
