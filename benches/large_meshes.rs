//! Large meshes (issue: scale): the bench's midpoint subdivision of bunny.obj, `SM_LARGE_STEPS`
//! times each (default "1": 140k vertices, the Venus head's size; "1,3" adds 2.2M), with the
//! paper preset and the automatic preset: wall and CPU time of embed and detect with all
//! threads, bit errors, and the process's peak memory.
//!
//!     cargo bench --bench large_meshes
//!     SM_LARGE_STEPS=1,3 cargo bench --bench large_meshes
//!     SM_LARGE_STEPS=3 SM_LARGE_PRESETS=auto cargo bench --bench large_meshes
//!     SM_LARGE_MESH=horse.obj SM_LARGE_STEPS=2 ...   # another bundled mesh (data/meshes)
//!     SM_LARGE_ATTACKS=1 ...   # then bit errors after noise, smoothing, quantisation and
//!                              # simplification of the marked mesh (one level each)
//!     SM_LARGE_ATTACKS=2 ...   # ten levels: milder ones too
#[path = "../tests/common/mod.rs"]
mod common;
use spectralmark::eval::attacks::{Attack, SMOOTH_LAMBDA};
use spectralmark::{Mesh, Params, detect, detect_auto, embed};
use std::time::Instant;

fn cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            let rest = &s[s.rfind(')')? + 2..];
            let f: Vec<&str> = rest.split_whitespace().collect();
            Some((f[11].parse::<f64>().ok()? + f[12].parse::<f64>().ok()?) / 100.0)
        })
        .unwrap_or(0.0)
}

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .unwrap_or(0.0)
        / 1024.0
}

fn main() {
    let steps: Vec<usize> = std::env::var("SM_LARGE_STEPS")
        .unwrap_or_else(|_| "1".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    println!(
        "{:<16} {:>9} {:<7} {:>5} {:>7} {:>9} {:>9} {:>9} {:>9} {:>6} {:>9}",
        "mesh",
        "vertices",
        "preset",
        "N",
        "repeats",
        "embed s",
        "cpu s",
        "detect s",
        "cpu s",
        "errors",
        "peak MiB"
    );
    let base = std::env::var("SM_LARGE_MESH").unwrap_or_else(|_| "bunny.obj".into());
    let (mut p, mut t) = common::load(&base);
    let mut done = 0;
    for &s in &steps {
        while done < s {
            (p, t) = Attack::Subdivide.apply(&p, &t, 0);
            done += 1;
        }
        let mesh = Mesh::new(&p, &t).unwrap();
        let payload = common::Rng(5).bits(64);
        let presets = std::env::var("SM_LARGE_PRESETS").unwrap_or_else(|_| "paper,auto".into());
        for (preset, params) in [
            ("paper", Params::default()),
            ("auto", Params::auto(mesh.vertex_count(), 64)),
        ] {
            if !presets.split(',').any(|p| p.trim() == preset) {
                continue;
            }
            // The budget's bound counts the dense fallback for every patch (tens of GB at
            // millions of vertices); the bench measures the real peak instead.
            let params = Params {
                memory_budget: usize::MAX,
                ..params
            };
            let (t0, c0) = (Instant::now(), cpu_seconds());
            let out = embed(&mesh, b"large", &payload, &params).unwrap();
            let (te, ce) = (t0.elapsed().as_secs_f64(), cpu_seconds() - c0);
            let marked = Mesh::new(&out.positions, &t).unwrap();
            let (t1, c1) = (Instant::now(), cpu_seconds());
            let d = if preset == "auto" {
                detect_auto(&marked, b"large", 64).unwrap().0
            } else {
                detect(&marked, b"large", &params).unwrap()
            };
            let (td, cd) = (t1.elapsed().as_secs_f64(), cpu_seconds() - c1);
            let errors = d.bits.iter().zip(&payload).filter(|(a, b)| a != b).count();
            let attacks = std::env::var("SM_LARGE_ATTACKS").unwrap_or_default();
            let smooth = |iterations| Attack::Smooth {
                lambda: SMOOTH_LAMBDA,
                iterations,
            };
            let list: Vec<Attack> = match attacks.as_str() {
                "" | "0" => Vec::new(),
                // Milder levels as well: at millions of vertices the object-relative attacks
                // of level 1 are far stronger against the per-vertex high band.
                "2" => vec![
                    Attack::Noise(0.0001),
                    Attack::Noise(0.0003),
                    Attack::Noise(0.001),
                    smooth(5),
                    smooth(10),
                    Attack::Quantize(11),
                    Attack::Quantize(10),
                    Attack::Quantize(9),
                    Attack::Simplify(0.9),
                    Attack::Simplify(0.7),
                ],
                _ => vec![
                    Attack::Noise(0.001),
                    smooth(5),
                    Attack::Quantize(9),
                    Attack::Simplify(0.7),
                ],
            };
            let attacked: Vec<(String, usize, f64)> = if !list.is_empty() {
                list.iter()
                    .map(|a| {
                        let (q, u) = a.apply(&out.positions, &t, 1);
                        let t2 = Instant::now();
                        let m = Mesh::new(&q, &u).unwrap();
                        let d = if preset == "auto" {
                            detect_auto(&m, b"large", 64).map(|d| d.0)
                        } else {
                            detect(&m, b"large", &params)
                        };
                        let e = d.map_or(64, |d| {
                            d.bits.iter().zip(&payload).filter(|(a, b)| a != b).count()
                        });
                        (a.to_string(), e, t2.elapsed().as_secs_f64())
                    })
                    .collect()
            } else {
                Vec::new()
            };
            println!(
                "{:<16} {:>9} {:<7} {:>5} {:>7} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>6} {:>9.0}",
                format!("{} x{s}", base.trim_end_matches(".obj")),
                mesh.vertex_count(),
                preset,
                params.as_spectral().unwrap().patches,
                params.as_spectral().unwrap().repeats,
                te,
                ce,
                td,
                cd,
                errors,
                peak_rss_mib()
            );
            for (label, e, secs) in attacked {
                println!("    after {label:<28} {e:>3} / 64 bit errors  (detect {secs:.1} s)");
            }
        }
    }
}
