//! Helpers shared by the integration tests: the bundled meshes and seeded transforms.
#![allow(dead_code)]

use std::path::PathBuf;

/// Path of a bundled test mesh (`data/meshes/`, inside the repository).
pub fn mesh_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("data/meshes")
        .join(name)
}

/// Loads a bundled mesh through tobj (positions and triangles).
pub fn load(name: &str) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let (models, _) = tobj::load_obj(
        mesh_path(name),
        &tobj::LoadOptions {
            triangulate: true,
            single_index: false,
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("cannot load {name}: {e}"));
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for m in models {
        let base = positions.len() as u32;
        positions.extend(
            m.mesh
                .positions
                .chunks(3)
                .map(|c| [c[0] as f64, c[1] as f64, c[2] as f64]),
        );
        triangles.extend(
            m.mesh
                .indices
                .chunks(3)
                .map(|c| [base + c[0], base + c[1], base + c[2]]),
        );
    }
    (positions, triangles)
}

/// Small deterministic generator (SplitMix64) for test transforms.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
    pub fn bits(&mut self, n: usize) -> Vec<bool> {
        (0..n).map(|_| self.next_u64() & 1 == 1).collect()
    }
    /// A uniformly random rotation (from a random unit quaternion).
    pub fn rotation(&mut self) -> [[f64; 3]; 3] {
        let q: Vec<f64> = (0..4).map(|_| self.normal()).collect();
        let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        let (w, x, y, z) = (q[0] / n, q[1] / n, q[2] / n, q[3] / n);
        [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ]
    }
}

pub fn apply(r: &[[f64; 3]; 3], s: f64, t: [f64; 3], p: [f64; 3]) -> [f64; 3] {
    let mut o = [0.0; 3];
    for i in 0..3 {
        o[i] = s * (r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2]) + t[i];
    }
    o
}

/// Random rotation, translation and uniform scale plus a random re-ordering of vertices and
/// faces (and of the corners within each face, keeping orientation).
pub fn similarity_and_shuffle(
    rng: &mut Rng,
    p: &[[f64; 3]],
    t: &[[u32; 3]],
) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let r = rng.rotation();
    let s = 0.2 + 5.0 * rng.uniform();
    let tr = [rng.normal(), rng.normal(), rng.normal()];
    let mut perm: Vec<usize> = (0..p.len()).collect();
    for i in (1..perm.len()).rev() {
        perm.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
    }
    let mut new_index = vec![0u32; p.len()];
    let mut np = vec![[0.0; 3]; p.len()];
    for (new, &old) in perm.iter().enumerate() {
        new_index[old] = new as u32;
        np[new] = apply(&r, s, tr, p[old]);
    }
    let mut nt: Vec<[u32; 3]> = t
        .iter()
        .map(|f| {
            let f = f.map(|i| new_index[i as usize]);
            match rng.next_u64() % 3 {
                0 => f,
                1 => [f[1], f[2], f[0]],
                _ => [f[2], f[0], f[1]],
            }
        })
        .collect();
    for i in (1..nt.len()).rev() {
        nt.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
    }
    (np, nt)
}

/// UV ellipsoid with semi-axes (a, b, c), `rings` x `segs` quads, wound outwards.
pub fn ellipsoid(
    a: f64,
    b: f64,
    c: f64,
    rings: usize,
    segs: usize,
) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    use std::f64::consts::PI;
    let mut p = vec![[0.0, 0.0, c]];
    for i in 1..rings {
        let th = PI * i as f64 / rings as f64;
        for j in 0..segs {
            let ph = 2.0 * PI * j as f64 / segs as f64;
            p.push([
                a * th.sin() * ph.cos(),
                b * th.sin() * ph.sin(),
                c * th.cos(),
            ]);
        }
    }
    p.push([0.0, 0.0, -c]);
    let id = |i: usize, j: usize| (1 + (i - 1) * segs + j % segs) as u32;
    let mut t = Vec::new();
    for j in 0..segs {
        t.push([0, id(1, j), id(1, j + 1)]);
        t.push([(p.len() - 1) as u32, id(rings - 1, j + 1), id(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segs {
            t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (p, t)
}

/// Appends mesh `b` to mesh `a`.
pub fn merge(a: &mut (Vec<[f64; 3]>, Vec<[u32; 3]>), b: &(Vec<[f64; 3]>, Vec<[u32; 3]>)) {
    let base = a.0.len() as u32;
    a.0.extend_from_slice(&b.0);
    a.1.extend(b.1.iter().map(|t| t.map(|i| i + base)));
}

/// Moves every vertex by a deterministic pseudo-random amount up to `amp` per coordinate.
pub fn roughen(p: &mut [[f64; 3]], amp: f64, seed: u64) {
    let mut r = Rng(seed);
    for v in p {
        for c in v.iter_mut() {
            *c += amp * (2.0 * r.uniform() - 1.0);
        }
    }
}

/// Unit icosphere: the icosahedron subdivided `levels` times, midpoints projected onto the
/// sphere at each level, triangles wound outward.
pub fn icosphere(levels: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    let mut p: Vec<[f64; 3]> = vec![
        [-1.0, g, 0.0],
        [1.0, g, 0.0],
        [-1.0, -g, 0.0],
        [1.0, -g, 0.0],
        [0.0, -1.0, g],
        [0.0, 1.0, g],
        [0.0, -1.0, -g],
        [0.0, 1.0, -g],
        [g, 0.0, -1.0],
        [g, 0.0, 1.0],
        [-g, 0.0, -1.0],
        [-g, 0.0, 1.0],
    ];
    let mut t: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let unit = |v: [f64; 3]| {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|x| x / n)
    };
    p = p.into_iter().map(unit).collect();
    for _ in 0..levels {
        let mut mid: std::collections::HashMap<(u32, u32), u32> = std::collections::HashMap::new();
        let mut nt = Vec::new();
        let mut m = |a: u32, b: u32, p: &mut Vec<[f64; 3]>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let (x, y) = (p[a as usize], p[b as usize]);
                p.push(unit([0, 1, 2].map(|k| x[k] + y[k])));
                (p.len() - 1) as u32
            })
        };
        for &[a, b, c] in &t {
            let (ab, bc, ca) = (m(a, b, &mut p), m(b, c, &mut p), m(c, a, &mut p));
            nt.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        t = nt;
    }
    (p, t)
}

/// `SM_KEYS` (default 1,000) wrong keys, "wrong 0", "wrong 1", ...: the false-alarm tests'.
pub fn wrong_keys() -> Vec<Vec<u8>> {
    let keys: usize = std::env::var("SM_KEYS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    (0..keys)
        .map(|i| format!("wrong {i}").into_bytes())
        .collect()
}
