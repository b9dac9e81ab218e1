//! Writing: the input's bytes with new positions and bounds, and the minimal file of another
//! format's mesh.

use super::buffers::*;
use super::draco;
use super::file::*;
use super::glb::*;
use super::relayout::Target;
use super::transform::*;
use std::path::{Path, PathBuf};

/// Whether an accessor's positions are stored as integers (its bounds are then integers).
fn acc_is_int(stored: &[Stored], acc: &PosAccessor) -> bool {
    acc.vertices
        .first()
        .is_some_and(|&v| stored[v as usize].enc != Enc::F32)
}

/// Shortest decimal that reads back as `x` (an f32): Rust's `{:?}` (`1.0`, `0.25`, `1e-7`),
/// valid JSON for finite values.
pub(super) fn f32_text(x: f32) -> String {
    format!("{x:?}")
}

/// The new bytes of each buffer that changes (None: kept) and the JSON patches.
type Patched = (Vec<Option<Vec<u8>>>, Patches);

impl GltfFile {
    pub fn is_glb(&self) -> bool {
        self.glb
    }

    /// The bytes of vertex `v` at world position `p` in its stored encoding, and whether a
    /// component was clamped to the integer type's range.
    fn encoded(&self, v: usize, p: &[f64; 3]) -> Result<(Vec<u8>, bool), String> {
        let s = &self.stored[v];
        let local = apply(&self.frames[s.frame].1, *p);
        let mut bytes = Vec::with_capacity(12);
        let mut clamped = false;
        for c in local {
            clamped |= s
                .enc
                .encode(c, &mut bytes)
                .ok_or_else(|| format!("vertex {v}: its position does not fit in float32"))?;
        }
        Ok((bytes, clamped))
    }

    /// Whether the positions can be written back in the file's own encoding: not yet when they
    /// are meshopt-compressed (they are read, for detection), nor for a Draco mesh (edgebreaker)
    /// whose primitive has data outside it that follow its point order.
    pub fn rewritable(&self) -> Result<(), String> {
        for s in &self.stored {
            if let Source::Decoded(m) = &self.buffers[s.buffer].src {
                m.1.writable()?;
            }
        }
        for b in &self.buffers {
            if let Source::Draco(d) = &b.src {
                if !draco::AVAILABLE {
                    return Err(draco::unavailable("glTF"));
                }
                // Edgebreaker numbers the points anew when it encodes them again.
                if let (Some(why), 1) = (&d.fixed_order, d.coding.method) {
                    return Err(format!(
                        "{why}: those data follow the Draco point order, which re-encoding the mesh (edgebreaker) changes; embed into another format (.ply)"
                    ));
                }
            }
        }
        Ok(())
    }

    /// What writing positions does to them when the file stores them with less than float32
    /// precision (KHR_mesh_quantization): the encodings' words, else None.
    pub fn reencoding(&self) -> Option<String> {
        let mut words: Vec<String> = self.stored.iter().filter_map(|s| s.enc.words()).collect();
        words.extend(self.buffers.iter().filter_map(|b| match &b.src {
            Source::Draco(d) => Some(d.coding.words()),
            _ => None,
        }));
        if self
            .stored
            .iter()
            .any(|s| matches!(self.buffers[s.buffer].src, Source::Decoded(_)))
        {
            words.push(
                "meshopt vertex streams (EXT_meshopt_compression, encoded again losslessly)".into(),
            );
        }
        words.sort();
        words.dedup();
        (!words.is_empty()).then(|| format!("positions stored as {}", words.join(" and ")))
    }

    /// The world positions the file holds once `positions` are written (a position that did
    /// not change keeps its bytes, the others are re-encoded as stored), and how many of them
    /// had a component clamped to their integer type's range.
    pub fn as_written(&self, positions: &[[f64; 3]]) -> Result<(Vec<[f64; 3]>, usize), String> {
        if positions.len() != self.stored.len() {
            return Err(format!(
                "{} positions given for a glTF of {}",
                positions.len(),
                self.stored.len()
            ));
        }
        let mut clamped = 0;
        let mut out = Vec::with_capacity(positions.len());
        // Draco positions: what the re-encoded mesh decodes to.
        let draco = self
            .buffers
            .iter()
            .any(|b| matches!(b.src, Source::Draco(_)));
        let written = if draco {
            Some(self.patched(positions)?.0)
        } else {
            None
        };
        for (v, p) in positions.iter().enumerate() {
            let s = &self.stored[v];
            if let (Some(w), Source::Draco(_)) = (&written, &self.buffers[s.buffer].src) {
                let d = w[s.buffer]
                    .as_deref()
                    .unwrap_or(&self.buffers[s.buffer].data);
                let local: [f64; 3] =
                    std::array::from_fn(|k| Enc::F32.decode(&d[s.offset + 4 * k..]));
                out.push(apply(&self.frames[s.frame].0, local));
                continue;
            }
            let same = p
                .iter()
                .zip(&self.original[v])
                .all(|(a, b)| a.to_bits() == b.to_bits());
            if same {
                out.push(*p);
                continue;
            }
            let (bytes, c) = self.encoded(v, p)?;
            clamped += c as usize;
            let s = &self.stored[v];
            let w = s.enc.width();
            let local: [f64; 3] = std::array::from_fn(|k| s.enc.decode(&bytes[w * k..w * k + w]));
            out.push(apply(&self.frames[s.frame].0, local));
        }
        Ok((out, clamped))
    }

    /// The new buffers (only those that change) and the JSON patches: (span, text), sorted.
    fn patched(&self, positions: &[[f64; 3]]) -> Result<Patched, String> {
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
            let bytes = self.encoded(v, p)?.0;
            let n = bytes.len();
            if self.buffers[s.buffer].data[s.offset..s.offset + n] == bytes[..] {
                continue;
            }
            changed[v] = true;
            let buf = out[s.buffer].get_or_insert_with(|| self.buffers[s.buffer].data.clone());
            buf[s.offset..s.offset + n].copy_from_slice(&bytes);
        }
        // Meshopt streams with filters are not written back: only a rewrite that leaves them
        // as they are passes.
        if out
            .iter()
            .zip(&self.buffers)
            .any(|(o, b)| o.is_some() && matches!(b.src, Source::Decoded(_)))
        {
            self.rewritable()?;
        }
        let mut patches = Vec::new();
        self.reencode_compressed(&mut out, &mut changed, &mut patches)?;
        let data = |b: usize| out[b].as_deref().unwrap_or(&self.buffers[b].data);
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
                let w = s.enc.width();
                let d = &data(s.buffer)[s.offset..s.offset + 3 * w];
                for k in 0..3 {
                    // float32, or the stored integer (what min/max hold, normalised or not).
                    let c = s.enc.raw(&d[w * k..w * k + w]) as f32;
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
                            let text = if x.fract() == 0.0
                                && x.abs() < 1e9
                                && acc_is_int(&self.stored, acc)
                            {
                                format!("{}", x as i64)
                            } else {
                                f32_text(x)
                            };
                            patches.push((span.clone(), text));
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
                Some(r) if new.len() == buf.data.len() => {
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
                _ => patches.push((string.clone(), format!("\"{head}{}\"", b64_encode(new)))),
            }
        }
        patches.sort_by_key(|(r, _)| r.start);
        Ok((out, patches))
    }

    /// Meshopt: each vertex stream whose bytes changed encoded again; Draco: each primitive whose positions changed (`out`, float32 per point) encoded again
    /// (`draco::encode`); its decoded buffer then holds what the new mesh decodes to, in the
    /// input's point order, and the compressed buffer the new bytes (`relayout`).
    fn reencode_compressed(
        &self,
        out: &mut [Option<Vec<u8>>],
        changed: &mut [bool],
        patches: &mut Patches,
    ) -> Result<(), String> {
        let mut by_buffer: std::collections::BTreeMap<usize, Vec<(Target, Vec<u8>)>> =
            Default::default();
        // Meshopt: the vertex streams encoded again (lossless: they decode to these bytes).
        for (b, buf) in self.buffers.iter().enumerate() {
            let (Source::Decoded(m), Some(new)) = (&buf.src, out[b].as_ref()) else {
                continue;
            };
            let (view, c) = (m.0, &m.1);
            let what = format!("bufferView {view} (meshopt)");
            let src = &self.buffers[c.buffer].data[c.offset..c.offset + c.length];
            let bytes = c.encode(new, src, &what)?;
            by_buffer
                .entry(c.buffer)
                .or_default()
                .push((Target { view, source: true }, bytes));
        }
        for (b, buf) in self.buffers.iter().enumerate() {
            let (Source::Draco(d), Some(new)) = (&buf.src, out[b].as_ref()) else {
                continue;
            };
            let what = format!("bufferView {} (KHR_draco_mesh_compression)", d.view);
            let positions: Vec<[f32; 3]> = new
                .chunks_exact(12)
                .map(|c| {
                    std::array::from_fn(|k| {
                        f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().expect("4"))
                    })
                })
                .collect();
            let src = &self.buffers[d.buffer].data[d.offset..d.offset + d.length];
            let (bytes, order) = draco::encode(src, d.position_id, &positions, &d.coding, &what)?;
            if let Some(why) = &d.fixed_order {
                // Edgebreaker numbers the points anew; what else follows their order would not.
                if order.iter().enumerate().any(|(i, &o)| o as usize != i) {
                    return Err(format!(
                        "{why}: its re-encoded Draco mesh numbers the points anew, which those data would not follow; embed into another format (.ply)"
                    ));
                }
            }
            let back = draco::decode(
                &bytes,
                d.position_id,
                (crate::MAX_VERTICES, crate::MAX_TRIANGLES),
                &what,
            )?;
            if back.positions.len() != d.points || order.len() != d.points {
                return Err(format!(
                    "{what}: the re-encoded mesh has {} points, not {}",
                    back.positions.len(),
                    d.points
                ));
            }
            let mut held = vec![0u8; 12 * d.points];
            for (p, &o) in back.positions.iter().zip(&order) {
                let o = o as usize;
                for k in 0..3 {
                    held[12 * o + 4 * k..12 * o + 4 * k + 4].copy_from_slice(&p[k].to_le_bytes());
                }
            }
            out[b] = Some(held);
            by_buffer.entry(d.buffer).or_default().push((
                Target {
                    view: d.view,
                    source: false,
                },
                bytes,
            ));
        }
        for (v, s) in self.stored.iter().enumerate() {
            if let (Source::Draco(_), Some(new)) = (&self.buffers[s.buffer].src, &out[s.buffer]) {
                changed[v] = new[s.offset..s.offset + 12]
                    != self.buffers[s.buffer].data[s.offset..s.offset + 12];
            }
        }
        for (c, views) in by_buffer {
            let data = out[c].as_deref().unwrap_or(&self.buffers[c].data);
            let spliced = self.layout.splice(c, data, &views, patches)?;
            out[c] = Some(spliced);
        }
        Ok(())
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
            crate::formats::atomic::atomic_write(p, |w| {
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
