//! The GLB container: a 12-byte header, a JSON chunk, a BIN chunk, other chunks kept.

pub(super) const GLB_MAGIC: u32 = 0x4654_6C67; // "glTF"
pub(super) const CHUNK_JSON: u32 = 0x4E4F_534A; // "JSON"
pub(super) const CHUNK_BIN: u32 = 0x004E_4942; // "BIN\0"

pub(super) fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

/// The GLB chunks: (type, data range), checked to fit the file.
pub(super) fn glb_chunks(b: &[u8]) -> Result<Vec<(u32, std::ops::Range<usize>)>, String> {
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
