//! Buffers: where their bytes come from, base64 (RFC 4648, standard alphabet) and
//! percent-encoding.

use std::fmt::Write as _;
use std::path::PathBuf;

// Buffers and base64 (RFC 4648, standard alphabet).

pub(super) enum Source {
    /// The GLB BIN chunk.
    Bin,
    /// A `data:...;base64,` URI: the byte range of the base64 text in the JSON, or None when the
    /// JSON string has escapes (the whole string is then written anew), and the string's span.
    Data {
        b64: Option<std::ops::Range<usize>>,
        string: std::ops::Range<usize>,
        head: String,
    },
    /// A relative file URI, decoded to a path, and the span of the URI string in the JSON.
    File {
        path: PathBuf,
        rel: String,
        string: std::ops::Range<usize>,
    },
    /// A buffer whose bytes cannot be had (no URI in a .gltf, an external file when only bytes
    /// were given): an error only if POSITION or index data live in it.
    Unavailable(String),
    /// The decoded bytes of a compressed view (`EXT_meshopt_compression`), and the view and its
    /// compression: written back by encoding them again.
    Decoded(Box<(usize, super::meshopt_view::Compressed)>),
    /// The positions of a Draco-compressed primitive (`KHR_draco_mesh_compression`), decoded
    /// to float32 per point: written back by encoding them into the view again.
    Draco(Box<super::draco::DracoView>),
}

pub(super) struct Buffer {
    pub(super) src: Source,
    pub(super) data: Vec<u8>,
}

pub(super) const B64: &[u8; 64] =
    b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

pub(super) fn b64_decode(s: &[u8]) -> Option<Vec<u8>> {
    let s = match s.iter().position(|&c| c == b'=') {
        Some(p) if s[p..].iter().all(|&c| c == b'=') && s.len() - p <= 2 => &s[..p],
        Some(_) => return None,
        None => s,
    };
    if s.len() % 4 == 1 {
        return None;
    }
    let val = |c: u8| B64.iter().position(|&b| b == c).map(|v| v as u32);
    let mut out = Vec::with_capacity(s.len() / 4 * 3 + 2);
    for chunk in s.chunks(4) {
        let mut acc = 0u32;
        for (k, &c) in chunk.iter().enumerate() {
            acc |= val(c)? << (18 - 6 * k);
        }
        let bytes = acc.to_be_bytes();
        out.extend_from_slice(&bytes[1..chunk.len()]);
    }
    Some(out)
}

/// Base64 of one group of 1-3 bytes, as `width` characters (4 with padding, else 2-4).
pub(super) fn b64_group(g: &[u8], width: usize, out: &mut String) {
    let acc = (g[0] as u32) << 16
        | (*g.get(1).unwrap_or(&0) as u32) << 8
        | *g.get(2).unwrap_or(&0) as u32;
    for k in 0..width {
        let c = if k <= g.len() {
            B64[(acc >> (18 - 6 * k) & 63) as usize]
        } else {
            b'='
        };
        out.push(c as char);
    }
}

pub(super) fn b64_encode(data: &[u8]) -> String {
    let mut s = String::with_capacity(data.len().div_ceil(3) * 4);
    for g in data.chunks(3) {
        b64_group(g, 4, &mut s);
    }
    s
}

pub(super) fn percent_encode(name: &str) -> String {
    let mut s = String::new();
    for &c in name.as_bytes() {
        if c.is_ascii_alphanumeric() || b"-._~".contains(&c) {
            s.push(c as char);
        } else {
            let _ = write!(s, "%{c:02X}");
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips_and_patches_by_group() {
        for n in 0..10 {
            let d: Vec<u8> = (0..n as u8).map(|i| i.wrapping_mul(37)).collect();
            let s = b64_encode(&d);
            assert_eq!(b64_decode(s.as_bytes()).unwrap(), d);
            assert_eq!(b64_decode(s.trim_end_matches('=').as_bytes()).unwrap(), d);
        }
        assert_eq!(b64_encode(b"Man"), "TWFu");
        assert_eq!(b64_encode(b"Ma"), "TWE=");
        assert!(b64_decode(b"TW=u").is_none());
    }
}
