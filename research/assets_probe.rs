//! Production-like assets through the defaults (48-bit payload, key alone): a character of a
//! bundled mesh plus small closed parts (eyes, buttons) and an open cape, the 5k-vertex
//! decimated bunny, the low-poly prop (`eval::lowpoly`), homer and cow; each embedded with
//! `embed_recommended`, attacked (noise 0.3 %, 10 smoothing iterations, 8-bit quantisation,
//! simplification to 50 %), read with `detect_any`. Prints "found / keys" per cell, the MRMS,
//! the method and strength chosen, and for misses the best guess's wrong bits.
//! Copy to examples/ and run as `assets_probe KEYS [MESH_DIR]`.
use spectralmark::eval::attacks::{Attack, SMOOTH_LAMBDA, simplify};
use spectralmark::eval::metrics::mrms;
use spectralmark::{Control, Mesh, Verdict, detect_any, embed_recommended, formats};

type P = Vec<[f64; 3]>;
type T = Vec<[u32; 3]>;

/// An icosphere of `levels` subdivisions, radius r, centre c.
fn sphere(c: [f64; 3], r: f64, levels: usize) -> (P, T) {
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    let mut p: P = vec![
        [-1.0, g, 0.0], [1.0, g, 0.0], [-1.0, -g, 0.0], [1.0, -g, 0.0],
        [0.0, -1.0, g], [0.0, 1.0, g], [0.0, -1.0, -g], [0.0, 1.0, -g],
        [g, 0.0, -1.0], [g, 0.0, 1.0], [-g, 0.0, -1.0], [-g, 0.0, 1.0],
    ];
    let mut t: T = vec![
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
        [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
        [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut nt = vec![];
        for f in &t {
            let mut m = [0u32; 3];
            for k in 0..3 {
                let (a, b) = (f[k].min(f[(k + 1) % 3]), f[k].max(f[(k + 1) % 3]));
                m[k] = *mid.entry((a, b)).or_insert_with(|| {
                    let (pa, pb) = (p[a as usize], p[b as usize]);
                    p.push([(pa[0] + pb[0]) / 2.0, (pa[1] + pb[1]) / 2.0, (pa[2] + pb[2]) / 2.0]);
                    (p.len() - 1) as u32
                });
            }
            nt.extend([[f[0], m[0], m[2]], [f[1], m[1], m[0]], [f[2], m[2], m[1]], [m[0], m[1], m[2]]]);
        }
        t = nt;
    }
    let p = p
        .iter()
        .map(|v| {
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            [c[0] + r * v[0] / n, c[1] + r * v[1] / n, c[2] + r * v[2] / n]
        })
        .collect();
    (p, t)
}

fn append(into: &mut (P, T), part: (P, T)) {
    let off = into.0.len() as u32;
    into.0.extend(part.0);
    into.1.extend(part.1.iter().map(|f| [f[0] + off, f[1] + off, f[2] + off]));
}

/// The body plus `parts` small spheres half sunk into its surface at vertices spread over it
/// (eyes, buttons), and an open cape: a curved sheet behind it.
pub fn character(body: (P, T), parts: usize, cape: bool) -> (P, T) {
    let (lo, hi) = bbox(&body.0);
    let diag = ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt();
    let mut out = body.clone();
    let n = body.0.len();
    for i in 0..parts {
        let v = body.0[(i * 7919 + 13) % n];
        let r = diag * (0.01 + 0.015 * ((i * 37) % 10) as f64 / 10.0);
        append(&mut out, sphere(v, r, 2));
    }
    if !cape {
        return out;
    }
    // The cape: 48 x 32 vertices, an open sheet curved about the body's y axis, behind it.
    let (w, h) = (48usize, 32usize);
    let mut cp: P = vec![];
    let mut ct: T = vec![];
    let cx = (lo[0] + hi[0]) / 2.0;
    let cz = lo[2] - 0.05 * diag;
    for j in 0..h {
        for i in 0..w {
            let a = (i as f64 / (w - 1) as f64 - 0.5) * 1.6;
            let y = lo[1] + (hi[1] - lo[1]) * j as f64 / (h - 1) as f64;
            cp.push([cx + 0.4 * diag * a.sin(), y, cz + 0.4 * diag * (1.0 - a.cos()) * 0.3 + 0.01 * diag * (3.0 * a + y).sin()]);
        }
    }
    for j in 0..h - 1 {
        for i in 0..w - 1 {
            let q = (j * w + i) as u32;
            ct.push([q, q + 1, q + w as u32]);
            ct.push([q + 1, q + 1 + w as u32, q + w as u32]);
        }
    }
    append(&mut out, (cp, ct));
    out
}

fn bbox(p: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for v in p {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    (lo, hi)
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let keys: usize = a.get(1).and_then(|k| k.parse().ok()).unwrap_or(2);
    let dir = a.get(2).cloned().unwrap_or("data/meshes".into());
    let only: Option<String> = std::env::var("ONLY").ok();
    let read = |n: &str| {
        let f = formats::read(&format!("{dir}/{n}")).unwrap();
        (f.positions, f.triangles)
    };
    let bunny = read("bunny.obj");
    let homer = read("homer.obj");
    let mut assets: Vec<(String, (P, T))> = vec![
        ("character (bunny + 32 parts + cape)".into(), character(bunny.clone(), 32, true)),
        ("bunny + 32 parts".into(), character(bunny.clone(), 32, false)),
        ("bunny + cape".into(), character(bunny.clone(), 0, true)),
        ("character (homer + 32 parts + cape)".into(), character(homer.clone(), 32, true)),
        ("bunny decimated to 5k".into(), simplify(&bunny.0, &bunny.1, 0.143)),
        ("homer".into(), homer.clone()),
        ("cow".into(), read("cow.obj")),
    ];
    if let Ok(lp) = spectralmark::eval::lowpoly::from_dir(&dir) {
        assets.push(("low-poly prop".into(), lp));
    }
    let attacks = [
        ("noise 0.3 %", Attack::Noise(0.003)),
        ("smooth 10", Attack::Smooth { lambda: SMOOTH_LAMBDA, iterations: 10 }),
        ("quant 8", Attack::Quantize(8)),
        ("simp 50 %", Attack::Simplify(0.5)),
    ];
    let ctl = Control::default();
    for (name, (p, t)) in &assets {
        if only.as_ref().is_some_and(|o| !name.contains(o.as_str())) {
            continue;
        }
        let mesh = Mesh::new(p, t).unwrap();
        let mut found = vec![0usize; attacks.len()];
        let mut notes = vec![String::new(); attacks.len()];
        let mut info = String::new();
        for k in 0..keys {
            let key = format!("asset key {k}");
            let payload: Vec<bool> = (0..48).map(|i| (i * 5 + k) % 7 < 3).collect();
            let r = match embed_recommended(&mesh, key.as_bytes(), &payload, &ctl) {
                Ok(r) => r,
                Err(e) => {
                    info = format!("refused: {e}");
                    continue;
                }
            };
            let q = &r.embedding.positions;
            info = format!(
                "{} carriers {}, strength {}, MRMS {:.2}e-4, robustness {:?}",
                r.params.method.method().name(),
                r.params.bits,
                r.strength,
                mrms(p, t, q, t) * 1e4,
                r.robustness.iter().map(|m| (m.edit, m.found)).collect::<Vec<_>>()
            );
            for (i, (_, at)) in attacks.iter().enumerate() {
                let (ap, atr) = at.apply(q, t, 7 + k as u64);
                let Ok(am) = Mesh::new(&ap, &atr) else { continue };
                let d = detect_any(&am, key.as_bytes(), &ctl).unwrap();
                if d.detection.verdict == Verdict::Found && d.detection.payload() == &payload[..] {
                    found[i] += 1;
                } else {
                    let g = d.detection.payload();
                    let wrong = if g.len() == 48 {
                        g.iter().zip(&payload).filter(|(a, b)| a != b).count().to_string()
                    } else {
                        format!("len {}", g.len())
                    };
                    notes[i] += &format!(" {wrong}w");
                }
            }
        }
        println!("{name}: {} vertices; {info}", mesh.vertex_count());
        for (i, (label, _)) in attacks.iter().enumerate() {
            println!("   {label:<12} {}/{keys}{}", found[i], notes[i]);
        }
    }
}
