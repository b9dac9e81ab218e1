//! Reading: buffers, views and accessors checked, the triangle primitives' positions in the
//! world frame.

use super::buffers::*;
use super::draco;
use super::file::*;
use super::glb::*;
use super::json::*;
use super::meshopt_view;
use super::relayout::Layout;
use super::transform::*;
use crate::formats::confine;
use std::path::Path;

use std::collections::HashMap;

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
        if e.str() == Some("KHR_draco_mesh_compression") && !draco::AVAILABLE {
            return Err(draco::unavailable("glTF"));
        }
    }

    // Buffers.
    let mut buffers = Vec::new();
    for (i, b) in list(&root, "buffers")?.iter().enumerate() {
        let len = field(b, "byteLength", None, &format!("buffer {i}"))?;
        let (src, data) = match b.get("uri") {
            None if glb && i == 0 => match &bin {
                Some(r) if r.len() < len => {
                    return Err(format!(
                        "buffer {i}: byteLength {len}, but the GLB's BIN chunk has {} bytes",
                        r.len()
                    ));
                }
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
                } else {
                    // Confined to the asset's directory (formats::confine): refused before
                    // anything the URI names is opened.
                    let refused = |e: &dyn std::fmt::Display| {
                        format!("buffer {i}: URI {} {e}", confine::shown(uri))
                    };
                    let rel = confine::relative_path(uri).map_err(|e| refused(&e))?;
                    let rel = rel.to_string_lossy().into_owned();
                    if len > MAX_BUFFER {
                        return Err(format!(
                            "buffer {i}: byteLength {len} is more than {MAX_BUFFER}, the most a buffer may hold"
                        ));
                    }
                    match base {
                        Some(dir) => {
                            let (path, f, file_len) =
                                confine::open(dir, uri).map_err(|e| refused(&e))?;
                            if file_len < len as u64 {
                                return Err(refused(&format_args!(
                                    "names a file shorter than the buffer's byteLength {len}"
                                )));
                            }
                            if file_len > MAX_BUFFER as u64 {
                                return Err(refused(&format_args!(
                                    "names a file of more than {MAX_BUFFER} bytes, the most a buffer may hold"
                                )));
                            }
                            let mut data = Vec::with_capacity(file_len as usize);
                            use std::io::Read as _;
                            f.take(MAX_BUFFER as u64 + 1)
                                .read_to_end(&mut data)
                                .map_err(|e| refused(&confine::Error::Io(e)))?;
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
    // Image URIs are not read, but confined all the same: a file that names something outside
    // itself is refused whatever the tool would do with it.
    for (i, img) in list(&root, "images")?.iter().enumerate() {
        let Some(u) = img.get("uri") else { continue };
        let uri = u
            .str()
            .ok_or_else(|| format!("image {i}: 'uri' is not a string"))?;
        if uri.starts_with("data:") {
            continue;
        }
        confine::check(base, uri)
            .map_err(|e| format!("image {i}: URI {} {e}", confine::shown(uri)))?;
    }
    let buffer_len: Vec<usize> = list(&root, "buffers")?
        .iter()
        .map(|b| b.get("byteLength").and_then(Node::index).unwrap_or(0))
        .collect();

    // Buffer views: (buffer, start, length, stride), checked against the buffer's byteLength.
    let mut views: Vec<View> = list(&root, "bufferViews")?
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
    // Compressed views (meshopt): decoded into buffers of their own, the view then pointing
    // at the decoded bytes. Their buffer must be there and hold the compressed range.
    let mut buffer_len = buffer_len;
    let mut room = meshopt_view::MAX_DECODED;
    for (i, view) in views.iter_mut().enumerate() {
        let what = format!("bufferView {i}");
        let Some(c) = meshopt_view::compressed(view.4, &what)? else {
            continue;
        };
        let src = buffers
            .get(c.buffer)
            .ok_or_else(|| format!("{what}: compressed buffer {} does not exist", c.buffer))?;
        if let Source::Unavailable(why) = &src.src {
            return Err(format!(
                "{what}: its compressed buffer {} cannot be read ({why})",
                c.buffer
            ));
        }
        let data = c
            .offset
            .checked_add(c.length)
            .and_then(|e| {
                src.data
                    .get(c.offset..e)
                    .filter(|_| e <= buffer_len[c.buffer])
            })
            .ok_or_else(|| {
                format!(
                    "{what}: compressed bytes {}..+{} are outside buffer {}",
                    c.offset, c.length, c.buffer
                )
            })?;
        let len = c.decoded_len(&what, room)?;
        room -= len;
        let decoded = c.decode(data, &what)?;
        buffers.push(Buffer {
            src: Source::Decoded(Box::new((i, c.clone()))),
            data: decoded,
        });
        buffer_len.push(len);
        *view = (buffers.len() - 1, 0, len, Some(c.stride), view.4);
    }
    let views = views;
    let accessors = list(&root, "accessors")?;
    let relayout = Layout::of(&root)?;
    // Draco primitives decoded: by their buffer view and POSITION id, the decoded buffer and
    // the triangles.
    let mut draco_done: HashMap<(usize, u32), DracoDone> = HashMap::new();
    // Draco primitives, decoded before anything else reads the buffers.
    let mut draco_points = 0usize;
    let mut draco_faces = 0usize;
    for (m, mesh) in list(&root, "meshes")?.iter().enumerate() {
        for (p, prim) in list(mesh, "primitives")?.iter().enumerate() {
            let what = format!("mesh {m} primitive {p}");
            if field(prim, "mode", Some(4), &what)? != 4 {
                continue;
            }
            let Some((v, id)) = draco_key(prim, &what)? else {
                continue;
            };
            let what = format!("{what} (KHR_draco_mesh_compression)");
            // What ties this primitive's other data to the Draco point order.
            let names = |n: Option<&Node>| -> Vec<String> {
                match n.map(|n| &n.v) {
                    Some(J::Obj(f)) => f.iter().map(|(k, _)| k.clone()).collect(),
                    _ => Vec::new(),
                }
            };
            let ext = prim
                .get("extensions")
                .and_then(|e| e.get("KHR_draco_mesh_compression"));
            let inside = names(ext.and_then(|e| e.get("attributes")));
            let outside: Vec<String> = names(prim.get("attributes"))
                .into_iter()
                .filter(|k| !inside.contains(k))
                .collect();
            let fallback = prim
                .get("attributes")
                .and_then(|a| a.get("POSITION"))
                .and_then(Node::index)
                .and_then(|a| accessors_of_root(&root, a))
                .is_some_and(|a| a.get("bufferView").is_some());
            let fixed = if !outside.is_empty() {
                Some(format!(
                    "{what}: its attributes {outside:?} are stored outside the Draco mesh"
                ))
            } else if prim.get("targets").is_some() {
                Some(format!("{what}: it has morph targets"))
            } else if fallback {
                Some(format!(
                    "{what}: its POSITION accessor has uncompressed data as well"
                ))
            } else {
                None
            };
            if let Some(&(b, _)) = draco_done.get(&(v, id)) {
                if let (Some(f), Source::Draco(d)) = (fixed, &mut buffers[b].src) {
                    d.fixed_order.get_or_insert(f);
                }
                continue;
            }
            let &(b, off, len, _, _) = views
                .get(v)
                .ok_or_else(|| format!("{what}: bufferView {v} does not exist"))?;
            if let Source::Unavailable(why) = &buffers[b].src {
                return Err(format!("{what}: its buffer {b} cannot be read ({why})"));
            }
            if matches!(buffers[b].src, Source::Decoded(_) | Source::Draco(_)) {
                return Err(format!("{what}: bufferView {v} is itself compressed"));
            }
            let data = &buffers[b].data[off..off + len];
            let room = (
                crate::MAX_VERTICES.saturating_sub(draco_points),
                crate::MAX_TRIANGLES.saturating_sub(draco_faces),
            );
            let d = draco::decode(data, id, room, &what)?;
            let coding = draco::coding(data, id, &what)?;
            draco_points += d.positions.len();
            draco_faces += d.faces.len();
            let mut bytes = Vec::with_capacity(12 * d.positions.len());
            for p in &d.positions {
                if !p.iter().all(|c| c.is_finite()) {
                    return Err(format!("{what}: a decoded position is not finite"));
                }
                for c in p {
                    bytes.extend_from_slice(&c.to_le_bytes());
                }
            }
            buffers.push(Buffer {
                src: Source::Draco(Box::new(draco::DracoView {
                    view: v,
                    buffer: b,
                    offset: off,
                    length: len,
                    position_id: id,
                    points: d.positions.len(),
                    coding,
                    fixed_order: fixed,
                })),
                data: bytes,
            });
            draco_done.insert((v, id), (buffers.len() - 1, d.faces));
        }
    }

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
        let &(b, voff, vlen, stride, _) = views
            .get(v)
            .ok_or_else(|| format!("{what}: bufferView {v} does not exist"))?;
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
            let Some(pos) = prim.get("attributes").and_then(|a| a.get("POSITION")) else {
                continue;
            };
            let a = pos
                .index()
                .ok_or_else(|| format!("{what}: POSITION is not an accessor index"))?;
            // Draco: the primitive's positions and triangles are in the extension's view,
            // decoded above.
            let draco_key = draco_key(prim, &what)?;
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
                    let normalized =
                        matches!(acc.get("normalized").map(|n| &n.v), Some(J::Bool(true)));
                    let enc = Enc::of(ct, normalized).ok_or_else(|| {
                        format!(
                            "POSITION accessor {a} has componentType {ct}: not float32 or an integer type of KHR_mesh_quantization"
                        )
                    })?;
                    let (b, start, stride, count) = match draco_key {
                        Some(k) => {
                            let b = draco_done[&k].0;
                            let n = buffers[b].data.len() / 12;
                            let count =
                                field(acc, "count", None, &format!("POSITION accessor {a}"))?;
                            if count != n || enc != Enc::F32 {
                                return Err(format!(
                                    "POSITION accessor {a}: count {count} and componentType {ct}, but its Draco mesh decodes to {n} float32 positions"
                                ));
                            }
                            (b, 0, 12, n)
                        }
                        None => layout(a, 3 * enc.width(), "POSITION")?,
                    };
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
                            let w = enc.width();
                            let d = &buffers[b].data[off..off + 3 * w];
                            let local: [f64; 3] =
                                std::array::from_fn(|k| enc.decode(&d[w * k..w * k + w]));
                            positions.push(apply(&frames[frame].0, local));
                            stored.push(Stored {
                                buffer: b,
                                offset: off,
                                frame,
                                enc,
                            });
                            (positions.len() - 1) as u32
                        });
                        if stored[id as usize].enc != enc {
                            return Err(format!(
                                "POSITION accessor {a}: element {e} is read by another POSITION accessor as another component type"
                            ));
                        }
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
            if let Some(k) = draco_key {
                let faces = &draco_done[&k].1;
                if let Some(ia) = prim.get("indices").and_then(Node::index) {
                    let count = accessors
                        .get(ia)
                        .map(|x| field(x, "count", None, &format!("index accessor {ia}")))
                        .transpose()?;
                    if count != Some(3 * faces.len()) {
                        return Err(format!(
                            "{what}: index accessor {ia} has count {count:?}, but its Draco mesh has {} triangles",
                            faces.len()
                        ));
                    }
                }
                if triangles.len() + faces.len() > crate::MAX_TRIANGLES {
                    return Err(format!(
                        "glTF has more than {} triangles, the limit",
                        crate::MAX_TRIANGLES
                    ));
                }
                if ids.len() != buffers[draco_done[&k].0].data.len() / 12 {
                    return Err(format!(
                        "{what}: its POSITION accessor is read by another primitive with other data"
                    ));
                }
                triangles.extend(faces.iter().map(|f| f.map(|i| ids[i as usize])));
                continue;
            }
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
        layout: relayout,
    };
    Ok(Read {
        file,
        positions,
        triangles,
    })
}

/// Refuses POSITION data whose bytes another accessor or an image also uses, or that
/// partially overlaps other POSITION data: rewriting the positions would change them.
pub(super) fn check_no_sharing(
    root: &Node,
    stored: &[Stored],
    views: &[View],
    accessors: &[Node],
    pos: &[PosAccessor],
    acc_slot: &HashMap<usize, usize>,
) -> Result<(), String> {
    let _ = pos;
    // Each stored position's bytes: 12 for float32, 3 or 6 for quantised components.
    let mut sized: Vec<(usize, usize, usize)> = stored
        .iter()
        .map(|s| (s.buffer, s.offset, 3 * s.enc.width()))
        .collect();
    sized.sort_unstable();
    let starts: Vec<(usize, usize)> = sized.iter().map(|s| (s.0, s.1)).collect();
    let widest = sized.iter().map(|s| s.2).max().unwrap_or(12);
    if let Some(w) = starts
        .windows(2)
        .zip(sized.windows(2))
        .find(|(w, z)| w[0].0 == w[1].0 && w[1].1 < w[0].1 + z[0].2)
        .map(|(w, _)| w)
    {
        return Err(format!(
            "POSITION data overlap in buffer {} at bytes {} and {} (neither the same vertex nor apart)",
            w[0].0, w[0].1, w[1].1
        ));
    }
    // Whether [a, a+len) in buffer b meets a stored position.
    let hits = |b: usize, a: usize, len: usize| {
        let k = starts.partition_point(|&s| s < (b, a));
        let before = k > 0 && starts[k - 1].0 == b && starts[k - 1].1 + sized[k - 1].2 > a;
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
            .min((hi + widest).saturating_sub(off) / stride + 1);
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

/// A decoded Draco mesh: its buffer of positions and its triangles.
type DracoDone = (usize, Vec<[u32; 3]>);

/// A triangle primitive's Draco mesh: its buffer view and the Draco id of its POSITION
/// attribute (None: not compressed, or its positions are outside the Draco mesh).
fn draco_key(prim: &Node, what: &str) -> Result<Option<(usize, u32)>, String> {
    let Some(ext) = prim
        .get("extensions")
        .and_then(|e| e.get("KHR_draco_mesh_compression"))
    else {
        return Ok(None);
    };
    let what = format!("{what} (KHR_draco_mesh_compression)");
    if !draco::AVAILABLE {
        return Err(draco::unavailable(&what));
    }
    let v = field(ext, "bufferView", None, &what)?;
    let Some(id) = ext.get("attributes").and_then(|x| x.get("POSITION")) else {
        return Ok(None);
    };
    let id = id
        .index()
        .filter(|&i| i <= u32::MAX as usize)
        .ok_or_else(|| format!("{what}: attributes.POSITION is not a Draco attribute id"))?;
    Ok(Some((v, id as u32)))
}

fn accessors_of_root(root: &Node, a: usize) -> Option<&Node> {
    root.get("accessors")
        .and_then(Node::arr)
        .and_then(|x| x.get(a))
}
