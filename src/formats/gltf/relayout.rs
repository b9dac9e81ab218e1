//! A buffer view whose bytes change length (a re-encoded Draco mesh): the view's bytes
//! replaced in its buffer, every later view (and meshopt source range) of that buffer moved by
//! the same amount, a multiple of 4 so that every element keeps its alignment, the view's and
//! the buffer's `byteLength` rewritten. Every other byte of the buffer and of the JSON is kept.

use super::json::{Node, field, list};
use std::ops::Range;

/// JSON patches: (byte range, new text), as `file::Patches` (not imported: file.rs holds a
/// `Layout`, and the module graph stays acyclic).
type Patches = Vec<(Range<usize>, String)>;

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
            l.views
                .push(item(v, &what, field(v, "buffer", None, &what)?)?);
            for name in ["EXT_meshopt_compression", "KHR_meshopt_compression"] {
                if let Some(e) = v.get("extensions").and_then(|e| e.get(name)) {
                    let what = format!("{what} ({name})");
                    l.sources
                        .push((i, item(e, &what, field(e, "buffer", None, &what)?)?));
                }
            }
        }
        for (i, b) in list(root, "buffers")?.iter().enumerate() {
            let n = b
                .get("byteLength")
                .ok_or_else(|| format!("buffer {i} has no byteLength"))?;
            l.buffers.push((
                field(b, "byteLength", None, &format!("buffer {i}"))?,
                n.start..n.end,
            ));
        }
        Ok(l)
    }

    /// All ranges: (target, item).
    fn all(&self) -> impl Iterator<Item = (Target, &Item)> + Clone {
        self.views
            .iter()
            .enumerate()
            .map(|(view, x)| {
                (
                    Target {
                        view,
                        source: false,
                    },
                    x,
                )
            })
            .chain(self.sources.iter().map(|(view, x)| {
                (
                    Target {
                        view: *view,
                        source: true,
                    },
                    x,
                )
            }))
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
                return Err(format!(
                    "buffer {buffer}: its new length {new_len} does not fit"
                ));
            }
            patches.push((span.clone(), new_len.to_string()));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::gltf::json::parse_json;

    fn apply(text: &str, patches: &mut Patches) -> String {
        patches.sort_by_key(|p| p.0.start);
        let mut out = String::new();
        let mut at = 0;
        for (r, s) in patches.iter() {
            out.push_str(&text[at..r.start]);
            out.push_str(s);
            at = r.end;
        }
        out + &text[at..]
    }

    #[test]
    fn a_longer_or_shorter_view_moves_the_later_ones_by_a_multiple_of_4() {
        // View 0: bytes 0..5; view 1 (replaced): 8..18; view 2: 20..24 of buffer 0; view 3 in
        // buffer 1; a meshopt source in buffer 0 at 24..28.
        let text = r#"{"bufferViews":[{"buffer":0,"byteLength":5},{"buffer":0,"byteOffset":8,"byteLength":10},{"buffer":0,"byteOffset":20,"byteLength":4},{"buffer":1,"byteOffset":20,"byteLength":4,"extensions":{"EXT_meshopt_compression":{"buffer":0,"byteOffset":24,"byteLength":4}}}],"buffers":[{"byteLength":28},{"byteLength":24}]}"#;
        let root = parse_json(text.as_bytes()).unwrap();
        let l = Layout::of(&root).unwrap();
        let data: Vec<u8> = (0..28).collect();
        let t = Target {
            view: 1,
            source: false,
        };
        // 13 bytes for 10: padded to 14 (10 ≡ 14 mod 4), the rest moves by 4.
        let mut p = Patches::new();
        let out = l.splice(0, &data, &[(t, vec![99; 13])], &mut p).unwrap();
        assert_eq!(out.len(), 32);
        assert_eq!(&out[..8], &data[..8]);
        assert_eq!(&out[8..21], &[99; 13]);
        assert_eq!(out[21], 0);
        assert_eq!(&out[22..], &data[18..]);
        assert_eq!(
            apply(text, &mut p),
            r#"{"bufferViews":[{"buffer":0,"byteLength":5},{"buffer":0,"byteOffset":8,"byteLength":13},{"buffer":0,"byteOffset":24,"byteLength":4},{"buffer":1,"byteOffset":20,"byteLength":4,"extensions":{"EXT_meshopt_compression":{"buffer":0,"byteOffset":28,"byteLength":4}}}],"buffers":[{"byteLength":32},{"byteLength":24}]}"#
        );
        // 3 bytes: padded to 6, the rest moves back by 4.
        let mut p = Patches::new();
        let out = l.splice(0, &data, &[(t, vec![7; 3])], &mut p).unwrap();
        assert_eq!(out.len(), 24);
        assert_eq!(&out[8..14], &[7, 7, 7, 0, 0, 0]);
        assert_eq!(&out[14..], &data[18..]);
        assert!(apply(text, &mut p).contains(r#""byteOffset":16,"byteLength":4}"#));
        // The meshopt source replaced: nothing after it, only lengths change.
        let s = Target {
            view: 3,
            source: true,
        };
        let mut p = Patches::new();
        let out = l.splice(0, &data, &[(s, vec![1; 8])], &mut p).unwrap();
        assert_eq!(out.len(), 32);
        assert_eq!(
            apply(text, &mut p),
            text.replace(
                r#""byteOffset":24,"byteLength":4"#,
                r#""byteOffset":24,"byteLength":8"#
            )
            .replace(r#"{"byteLength":28}"#, r#"{"byteLength":32}"#)
        );
        // A view that overlaps the replaced one: refused.
        let text2 = text.replace(
            r#""byteOffset":20,"byteLength":4},{"buffer":1"#,
            r#""byteOffset":16,"byteLength":4},{"buffer":1"#,
        );
        let l2 = Layout::of(&parse_json(text2.as_bytes()).unwrap()).unwrap();
        let e = l2
            .splice(0, &data, &[(t, vec![0; 13])], &mut Patches::new())
            .unwrap_err();
        assert!(e.contains("overlap"), "{e}");
    }
}
