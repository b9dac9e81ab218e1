//! OBJ reading and rewriting that loses nothing: only the coordinates of `v` lines change on
//! write; every other line, and whatever follows xyz on a `v` line (vertex colours), is kept
//! byte for byte. Polygons are fan-triangulated for the analysis only.

use std::fmt::Write as _;

pub struct ObjFile {
    pub text: String,
    pub positions: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Faces in the file before triangulation.
    pub polygons: usize,
}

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

pub fn parse(text: String) -> Result<ObjFile, String> {
    let mut polygons = 0;
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for (ln, line) in text.lines().enumerate() {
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
                let idx: Vec<u32> = it
                    .map(|t| parse_index(t, positions.len(), ln + 1))
                    .collect::<Result<_, _>>()?;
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
    Ok(ObjFile {
        text,
        positions,
        triangles,
        polygons,
    })
}

/// The input text with the xyz of the i-th `v` line replaced by `positions[i]`, written with
/// the shortest representation that round-trips the f64 exactly.
pub fn rewrite(obj: &ObjFile, positions: &[[f64; 3]]) -> String {
    let mut out = String::with_capacity(obj.text.len() + obj.text.len() / 4);
    let mut vi = 0;
    for piece in obj.text.split_inclusive('\n') {
        let body = piece.trim_end_matches(['\n', '\r']);
        let ending = &piece[body.len()..];
        let trimmed = body.trim_start();
        // The same test as `parse` (first whitespace-separated token), or a line such as
        // "v\r 1 2 3" would be read as a vertex and not rewritten (found by fuzzing).
        if trimmed.split_whitespace().next() == Some("v") {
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
    out
}
