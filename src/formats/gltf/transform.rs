//! Affine transforms (rows of a 3×4 matrix, x' = A x + t) and the node hierarchy's world
//! frame of each mesh.

use super::json::{Node, list};

pub(super) type Affine = [[f64; 4]; 3];

pub(super) const IDENTITY: Affine = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
];

pub(super) fn compose(a: &Affine, b: &Affine) -> Affine {
    let mut m = [[0.0; 4]; 3];
    for r in 0..3 {
        for c in 0..4 {
            m[r][c] =
                (0..3).map(|k| a[r][k] * b[k][c]).sum::<f64>() + if c == 3 { a[r][3] } else { 0.0 };
        }
    }
    m
}

pub(super) fn apply(m: &Affine, p: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|r| m[r][0] * p[0] + m[r][1] * p[1] + m[r][2] * p[2] + m[r][3])
}

pub(super) fn inverse(m: &Affine) -> Option<Affine> {
    let a = |r: usize, c: usize| m[r][c];
    let cof = |r: usize, c: usize| {
        let (r1, r2) = ((r + 1) % 3, (r + 2) % 3);
        let (c1, c2) = ((c + 1) % 3, (c + 2) % 3);
        a(r1, c1) * a(r2, c2) - a(r1, c2) * a(r2, c1)
    };
    let det = a(0, 0) * cof(0, 0) + a(0, 1) * cof(0, 1) + a(0, 2) * cof(0, 2);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    // The adjugate is the transposed cofactor matrix; then t' = -A⁻¹ t.
    let mut inv: Affine = std::array::from_fn(|r| {
        let row: [f64; 3] = std::array::from_fn(|c| cof(c, r) / det);
        [row[0], row[1], row[2], 0.0]
    });
    for row in inv.iter_mut() {
        row[3] = -(0..3).map(|k| row[k] * m[k][3]).sum::<f64>();
    }
    inv.iter().flatten().all(|x| x.is_finite()).then_some(inv)
}

pub(super) fn numbers<const N: usize>(n: &Node, what: &str) -> Result<[f64; N], String> {
    let a = n
        .arr()
        .filter(|a| a.len() == N)
        .ok_or_else(|| format!("{what} is not an array of {N} numbers"))?;
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x
            .num()
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("{what} is not an array of {N} finite numbers"))?;
    }
    Ok(out)
}

/// A node's local transform: `matrix` (column-major, affine), else T·R·S.
pub(super) fn local_transform(node: &Node, i: usize) -> Result<Affine, String> {
    let what = |k: &str| format!("node {i}: '{k}'");
    if let Some(m) = node.get("matrix") {
        let a: [f64; 16] = numbers(m, &what("matrix"))?;
        if a[3].abs() > 1e-9
            || a[7].abs() > 1e-9
            || a[11].abs() > 1e-9
            || (a[15] - 1.0).abs() > 1e-9
        {
            return Err(format!(
                "node {i}: 'matrix' is not affine (its last row is not 0 0 0 1)"
            ));
        }
        return Ok(std::array::from_fn(|r| {
            std::array::from_fn(|c| a[c * 4 + r])
        }));
    }
    let t: [f64; 3] = match node.get("translation") {
        Some(n) => numbers(n, &what("translation"))?,
        None => [0.0; 3],
    };
    let q: [f64; 4] = match node.get("rotation") {
        Some(n) => numbers(n, &what("rotation"))?,
        None => [0.0, 0.0, 0.0, 1.0],
    };
    let s: [f64; 3] = match node.get("scale") {
        Some(n) => numbers(n, &what("scale"))?,
        None => [1.0; 3],
    };
    let len = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if len == 0.0 || !len.is_finite() {
        return Err(format!(
            "node {i}: 'rotation' is the zero quaternion or overflows"
        ));
    }
    // Unit quaternion (x, y, z, w) to a rotation matrix; normalised, as viewers do.
    let [x, y, z, w] = q.map(|c| c / len);
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    Ok(std::array::from_fn(|row| {
        [r[row][0] * s[0], r[row][1] * s[1], r[row][2] * s[2], t[row]]
    }))
}

/// The world transform of each mesh's first instance (see the module documentation).
pub(super) fn mesh_frames(root: &Node, meshes: usize) -> Result<Vec<Option<Affine>>, String> {
    let nodes = list(root, "nodes")?;
    let scenes = list(root, "scenes")?;
    let mut order: Vec<usize> = (0..scenes.len()).collect();
    if let Some(s) = root.get("scene") {
        let s = s
            .index()
            .filter(|&s| s < scenes.len())
            .ok_or("glTF 'scene' is not the index of a scene")?;
        order.retain(|&k| k != s);
        order.insert(0, s);
    }
    let mut frame = vec![None; meshes];
    // Each node is visited once (a node has one parent in a valid file): a cycle or a node
    // listed twice cannot loop or blow up.
    let mut seen = vec![false; nodes.len()];
    for s in order {
        let roots = list(&scenes[s], "nodes").map_err(|e| format!("scene {s}: {e}"))?;
        let mut stack: Vec<(usize, Affine)> = Vec::new();
        for r in roots.iter().rev() {
            let r = r
                .index()
                .filter(|&r| r < nodes.len())
                .ok_or_else(|| format!("scene {s} lists a node that does not exist"))?;
            stack.push((r, IDENTITY));
        }
        while let Some((n, parent)) = stack.pop() {
            if std::mem::replace(&mut seen[n], true) {
                continue;
            }
            let node = &nodes[n];
            let world = compose(&parent, &local_transform(node, n)?);
            if let Some(m) = node.get("mesh") {
                let m = m
                    .index()
                    .filter(|&m| m < meshes)
                    .ok_or_else(|| format!("node {n}: 'mesh' is not the index of a mesh"))?;
                if frame[m].is_none() {
                    frame[m] = Some(world);
                }
            }
            for c in list(node, "children")?.iter().rev() {
                let c = c
                    .index()
                    .filter(|&c| c < nodes.len())
                    .ok_or_else(|| format!("node {n} has a child that does not exist"))?;
                stack.push((c, world));
            }
        }
    }
    Ok(frame)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::gltf::json::parse_json;

    #[test]
    fn trs_and_inverse() {
        // 90° about z, scale 2, translate (1, 2, 3): (1, 0, 0) -> (1, 4, 3).
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let t = format!(r#"{{"translation":[1,2,3],"rotation":[0,0,{h},{h}],"scale":[2,2,2]}}"#);
        let n = parse_json(t.as_bytes()).unwrap();
        let m = local_transform(&n, 0).unwrap();
        let p = apply(&m, [1.0, 0.0, 0.0]);
        for (a, b) in p.iter().zip([1.0, 4.0, 3.0]) {
            assert!((a - b).abs() < 1e-12, "{p:?}");
        }
        let back = apply(&inverse(&m).unwrap(), p);
        for (a, b) in back.iter().zip([1.0, 0.0, 0.0]) {
            assert!((a - b).abs() < 1e-12, "{back:?}");
        }
        let z = parse_json(br#"{"scale":[1,0,1]}"#).unwrap();
        assert!(inverse(&local_transform(&z, 0).unwrap()).is_none());
    }
}
