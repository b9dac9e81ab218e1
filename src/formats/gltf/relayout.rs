//! A buffer view whose bytes change length (a re-encoded Draco mesh): the view's bytes
//! replaced in its buffer, every later view (and meshopt source range) of that buffer moved by
//! the same amount, a multiple of 4 so that every element keeps its alignment, the view's and
//! the buffer's `byteLength` rewritten. Every other byte of the buffer and of the JSON is kept.

use super::file::Patches;
use super::json::{Node, field, list};
use std::ops::Range;

/// A byte range of a buffer named in the JSON: where its `byteOffset` number is (None: absent,
/// 0) and its `byteLength` number.
#[derive(Clone, Debug)]
struct Item {
    buffer: usize,
    offset: usize,
    length: usize,
    offset_span: Option<Range<usize>>,
    length_span: Range<usize>,
}

/// The byte range a rewrite replaces: a buffer view's, or the compressed bytes its meshopt
/// extension names (`source`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Target {
    pub(super) view: usize,
    pub(super) source: bool,
}

/// The views, meshopt source ranges (with their view's index) and buffer lengths of a file.
#[derive(Clone, Debug, Default)]
pub(crate) struct Layout {
    views: Vec<Item>,
    sources: Vec<(usize, Item)>,
    buffers: Vec<(usize, Range<usize>)>,
}

fn item(n: &Node, what: &str, buffer: usize) -> Result<Item, String> {
    let length = n
        .get("byteLength")
        .ok_or_else(|| format!("{what} has no byteLength"))?;
    Ok(Item {
        buffer,
        offset: field(n, "byteOffset", Some(0), what)?,
        length: field(n, "byteLength", None, what)?,
        offset_span: n.get("byteOffset").map(|o| o.start..o.end),
        length_span: length.start..length.end,
    })
}

impl Layout {
    pub(super) fn of(root: &Node) -> Result<Layout, String> {
        let mut l = Layout::default();
        for (i, v) in list(root, "bufferViews")?.iter().enumerate() {
            let what = format!("bufferView {i}");
            l.views.push(item(v, &what, field(v, "buffer", None, &what)?)?);
            for name in ["EXT_meshopt_compression", "KHR_meshopt_compression"] {
                if let Some(e) = v.get("extensions").and_then(|e| e.get(name)) {
                    let what = format!("{what} ({name})");
                    l.sources.push((i, item(e, &what, field(e, "buffer", None, &what)?)?));
                }
            }
        }
        for (i, b) in list(root, "buffers")?.iter().enumerate() {
            let n = b
                .get("byteLength")
                .ok_or_else(|| format!("buffer {i} has no byteLength"))?;
            l.buffers
                .push((field(b, "byteLength", None, &format!("buffer {i}"))?, n.start..n.end));
        }
        Ok(l)
    }

    /// All ranges: (target, item).
    fn all(&self) -> impl Iterator<Item = (Target, &Item)> + Clone {
        self.views
            .iter()
            .enumerate()
            .map(|(view, x)| (Target { view, source: false }, x))
            .chain(
                self.sources
                    .iter()
                    .map(|(view, x)| (Target { view: *view, source: true }, x)),
            )
    }

    /// Replaces the bytes of each range of `new` ((target, bytes), ranges of buffer `buffer`)
    /// in `data` (that buffer's bytes), each zero-padded so that the bytes after it move by a
    /// multiple of 4; gives the new bytes and pushes the JSON patches. Refused when another
    /// view or meshopt source overlaps a replaced range.
    pub(super) fn splice(
        &self,
        buffer: usize,
        data: &[u8],
        new: &[(Target, Vec<u8>)],
        patches: &mut Patches,
    ) -> Result<Vec<u8>, String> {
        // (start, end, bytes, padded length), by start.
        let mut parts = Vec::with_capacity(new.len());
        for (target, bytes) in new {
            let view = target.view;
            let v = self
                .all()
                .find(|(t, x)| t == target && x.buffer == buffer)
                .map(|(_, x)| x)
                .ok_or_else(|| format!("bufferView {view}: no such range in buffer {buffer}"))?;
            let (start, end) = (v.offset, v.offset + v.length);
            if end > data.len() {
                return Err(format!("bufferView {view} is outside its buffer"));
            }
            for (t, x) in self.all() {
                let (a, b) = (x.offset, x.offset + x.length);
                if t != *target && x.buffer == buffer && a < end && b > start {
                    return Err(format!(
                        "bufferView {view}: its bytes {start}..{end} overlap others (bytes {a}..{b}): its new length cannot be written"
                    ));
                }
            }
            let pad = (v.length % 4 + 4 - bytes.len() % 4) % 4;
            patches.push((v.length_span.clone(), bytes.len().to_string()));
            parts.push((start, end, bytes, bytes.len() + pad));
        }
        parts.sort_by_key(|p| p.0);
        // How far a byte at `at` (outside the replaced views) moves.
        let shift = |at: usize| -> i64 {
            parts
                .iter()
                .filter(|p| p.1 <= at && p.0 < at)
                .map(|p| p.3 as i64 - (p.1 - p.0) as i64)
                .sum()
        };
        let mut out = Vec::with_capacity(data.len() + new.iter().map(|n| n.1.len()).sum::<usize>());
        let mut at = 0;
        for (start, end, bytes, grown) in &parts {
            if *start < at {
                return Err(format!("buffer {buffer}: two replaced views overlap"));
            }
            out.extend_from_slice(&data[at..*start]);
            let base = out.len();
            out.extend_from_slice(bytes);
            out.resize(base + grown, 0);
            at = *end;
        }
        out.extend_from_slice(&data[at..]);
        for (_, x) in self.all() {
            if x.buffer != buffer {
                continue;
            }
            let d = shift(x.offset);
            if d != 0 {
                let span = x.offset_span.clone().ok_or_else(|| {
                    format!("buffer {buffer}: a range that moves has no byteOffset")
                })?;
                patches.push((span, (x.offset as i64 + d).to_string()));
            }
        }
        let delta = out.len() as i64 - data.len() as i64;
        if delta != 0 {
            let (len, span) = self
                .buffers
                .get(buffer)
                .ok_or_else(|| format!("buffer {buffer} does not exist"))?;
            let new_len = *len as i64 + delta;
            if new_len < 0 || new_len as u64 > u32::MAX as u64 {
                return Err(format!("buffer {buffer}: its new length {new_len} does not fit"));
            }
            patches.push((span.clone(), new_len.to_string()));
        }
        Ok(out)
    }
}
