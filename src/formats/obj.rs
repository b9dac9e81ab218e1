//! OBJ reading and rewriting that loses nothing: only the coordinates of `v` lines change on
//! write; every other line, and whatever follows xyz on a `v` line (vertex colours), is kept
//! byte for byte. Polygons are fan-triangulated for the analysis only.
//!
//! Scan-sized files (issue 24: 235 MB for 2M vertices) are parsed and rewritten in parallel
//! chunks of whole lines: a first pass counts each chunk's `v` lines, so that every chunk
//! then knows how many vertices precede it (what relative indices and the range check
//! need) and the result, errors included, is the one a single pass gives.

use rayon::prelude::*;
use std::fmt::Write as _;
use std::io::{self, Write};

pub struct ObjFile {
    pub text: String,
    pub positions: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Faces in the file before triangulation.
    pub polygons: usize,
    /// Chunks of whole lines: (byte range start, vertices before it); the last ends the text.
    chunks: Vec<(usize, usize)>,
}

/// Bytes per chunk at least: below it one thread is faster than several.
const MIN_CHUNK: usize = 1 << 20;

fn parse_index(tok: &str, count: usize, line: usize) -> Result<u32, String> {
    let first = tok.split('/').next().unwrap_or("");
    let i: i64 = first
        .parse()
        .map_err(|_| format!("line {line}: bad face index '{tok}'"))?;
    let idx = if i > 0 {
        i - 1
    } else if i < 0 {
        count as i64 + i
    } else {
        -1
    };
    if idx < 0 || idx >= count as i64 {
        return Err(format!(
            "line {line}: face index {i} out of range ({count} vertices so far)"
        ));
    }
    Ok(idx as u32)
}

/// The first whitespace-separated token is "v": the test of `parse` and `rewrite` alike.
fn is_vertex(line: &str) -> bool {
    line.split_whitespace().next() == Some("v")
}

/// Chunk starts at line boundaries, about `len / (4 threads)` bytes each.
fn chunk_starts(text: &str) -> Vec<usize> {
    let len = text.len();
    let size = (len / (4 * rayon::current_num_threads().max(1))).max(MIN_CHUNK);
    let mut starts = vec![0];
    let mut at = size;
    while at < len {
        match text.as_bytes()[at..].iter().position(|&b| b == b'\n') {
            Some(k) if at + k + 1 < len => {
                starts.push(at + k + 1);
                at += k + 1 + size;
            }
            _ => break,
        }
    }
    starts
}

struct Chunk {
    positions: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
    polygons: usize,
}

/// One chunk of lines, the first being line `line0 + 1` of the file, after `before` vertices.
fn parse_chunk(text: &str, line0: usize, before: usize) -> Result<Chunk, String> {
    let mut polygons = 0;
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    let mut idx: Vec<u32> = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let ln = line0 + ln;
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let mut c = [0.0; 3];
                for k in &mut c {
                    *k = it
                        .next()
                        .and_then(|s| s.parse().ok())
                        .ok_or_else(|| format!("line {}: bad vertex line", ln + 1))?;
                }
                positions.push(c);
            }
            Some("f") => {
                idx.clear();
                for t in it {
                    idx.push(parse_index(t, before + positions.len(), ln + 1)?);
                }
                if idx.len() < 3 {
                    return Err(format!("line {}: face with fewer than 3 vertices", ln + 1));
                }
                polygons += 1;
                for k in 1..idx.len() - 1 {
                    triangles.push([idx[0], idx[k], idx[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok(Chunk {
        positions,
        triangles,
        polygons,
    })
}

pub fn parse(text: String) -> Result<ObjFile, String> {
    let starts = chunk_starts(&text);
    let piece = |k: usize| &text[starts[k]..starts.get(k + 1).copied().unwrap_or(text.len())];
    // Lines and vertex lines of each chunk (a chunk ends with '\n' except the last, so its
    // newlines are its lines).
    let counts: Vec<(usize, usize)> = (0..starts.len())
        .into_par_iter()
        .map(|k| {
            let s = piece(k);
            let lines = s.bytes().filter(|&b| b == b'\n').count();
            (lines, s.lines().filter(|l| is_vertex(l)).count())
        })
        .collect();
    let (mut line0, mut before) = (Vec::new(), Vec::new());
    let (mut l, mut v) = (0, 0);
    for &(lines, verts) in &counts {
        line0.push(l);
        before.push(v);
        l += lines;
        v += verts;
    }
    let parsed: Vec<Result<Chunk, String>> = (0..starts.len())
        .into_par_iter()
        .map(|k| parse_chunk(piece(k), line0[k], before[k]))
        .collect();
    // The first chunk's error is the first error of the file: a single pass stops there.
    let mut chunks = Vec::with_capacity(parsed.len());
    for c in parsed {
        chunks.push(c?);
    }
    let mut positions = Vec::with_capacity(v);
    let mut triangles = Vec::with_capacity(chunks.iter().map(|c| c.triangles.len()).sum());
    let mut polygons = 0;
    for c in chunks {
        positions.extend_from_slice(&c.positions);
        triangles.extend_from_slice(&c.triangles);
        polygons += c.polygons;
    }
    Ok(ObjFile {
        chunks: starts.into_iter().zip(before).collect(),
        text,
        positions,
        triangles,
        polygons,
    })
}

/// The lines of `text` with the xyz of each `v` line replaced by the next of `positions`.
fn rewrite_chunk(text: &str, positions: &[[f64; 3]], out: &mut String) {
    let mut vi = 0;
    for piece in text.split_inclusive('\n') {
        let body = piece.trim_end_matches(['\n', '\r']);
        let ending = &piece[body.len()..];
        let trimmed = body.trim_start();
        // The same test as `parse` (first whitespace-separated token), or a line such as
        // "v\r 1 2 3" would be read as a vertex and not rewritten (found by fuzzing).
        if is_vertex(trimmed) {
            let indent = &body[..body.len() - trimmed.len()];
            // Skip the keyword and the three coordinates, keep the rest (colours, comments).
            let mut rest = &trimmed[1..];
            for _ in 0..3 {
                rest = rest.trim_start();
                rest = &rest[rest.find(char::is_whitespace).unwrap_or(rest.len())..];
            }
            let p = positions[vi];
            vi += 1;
            let _ = write!(
                out,
                "{indent}v {:?} {:?} {:?}{rest}{ending}",
                p[0], p[1], p[2]
            );
        } else {
            out.push_str(piece);
        }
    }
}

/// Writes the input text with the xyz of the i-th `v` line replaced by `positions[i]`, in
/// the shortest representation that round-trips the f64 exactly. Chunks are formatted in
/// parallel a few at a time and written in order (memory: those chunks, not the file).
pub fn write_to(obj: &ObjFile, positions: &[[f64; 3]], w: &mut dyn Write) -> io::Result<()> {
    let ends: Vec<usize> = obj
        .chunks
        .iter()
        .skip(1)
        .map(|c| c.0)
        .chain([obj.text.len()])
        .collect();
    let vend: Vec<usize> = obj
        .chunks
        .iter()
        .skip(1)
        .map(|c| c.1)
        .chain([positions.len()])
        .collect();
    let batch = 2 * rayon::current_num_threads().max(1);
    let all: Vec<usize> = (0..obj.chunks.len()).collect();
    for group in all.chunks(batch) {
        let texts: Vec<String> = group
            .par_iter()
            .map(|&k| {
                let (start, before) = obj.chunks[k];
                let text = &obj.text[start..ends[k]];
                let mut out = String::with_capacity(text.len() + text.len() / 4);
                rewrite_chunk(text, &positions[before..vend[k]], &mut out);
                out
            })
            .collect();
        for t in texts {
            w.write_all(t.as_bytes())?;
        }
    }
    Ok(())
}

/// `write_to` into a string.
pub fn rewrite(obj: &ObjFile, positions: &[[f64; 3]]) -> String {
    let mut out = Vec::with_capacity(obj.text.len() + obj.text.len() / 4);
    write_to(obj, positions, &mut out).expect("writing to memory");
    String::from_utf8(out).expect("the text and formatted numbers are UTF-8")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file of several chunks: comments, CRLF lines, quads, relative indices, colours.
    fn big_text() -> String {
        let mut s = String::from("# test\r\nmtllib x.mtl\n");
        let mut v = 0usize;
        while s.len() < 5 * MIN_CHUNK {
            for k in 0..4 {
                let _ = writeln!(s, "v {} {}.5 -{} 0.25 0.5 0.75\r", v + k, k, v);
            }
            v += 4;
            let _ = writeln!(s, "f {} {} {} {}", v - 3, v - 2, v - 1, v);
            s += "f -1 -2 -3\nvn 0 0 1\n";
        }
        s
    }

    #[test]
    fn chunked_parsing_and_rewriting_equal_one_pass() {
        let text = big_text();
        let f = parse(text.clone()).unwrap();
        assert!(f.chunks.len() > 1, "{} chunks", f.chunks.len());
        let one = parse_chunk(&text, 0, 0).unwrap();
        assert_eq!(f.positions, one.positions);
        assert_eq!(f.triangles, one.triangles);
        assert_eq!(f.polygons, one.polygons);
        // The rewrite of the positions as read changes only the numbers' spelling.
        let moved: Vec<[f64; 3]> = f.positions.iter().map(|p| p.map(|x| x + 0.125)).collect();
        let mut whole = String::new();
        rewrite_chunk(&text, &moved, &mut whole);
        assert_eq!(rewrite(&f, &moved), whole);
        assert_eq!(parse(whole).unwrap().positions, moved);
        // An error in a later chunk: the line and the vertex count a single pass reports.
        let at = text.len() - 100;
        let cut = at + text[at..].find('\n').unwrap() + 1;
        let bad = format!("{}f 1 2 999999999\n{}", &text[..cut], &text[cut..]);
        let line = bad[..cut].matches('\n').count() + 1;
        let e = parse(bad.clone()).err().unwrap();
        assert_eq!(e, parse_chunk(&bad, 0, 0).err().unwrap());
        assert!(
            e.starts_with(&format!("line {line}: face index 999999999")),
            "{e}"
        );
    }
}
