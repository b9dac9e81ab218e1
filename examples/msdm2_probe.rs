//! Probe of issue 22 (not a test): MSDM2 timings, the MSDM2 of the default method (surface)
//! and of the paper's preset, the MSDM2 against strength curve of the default method, and the
//! perceptual budget at a few budgets.
//!
//!     cargo run --release --example msdm2_probe -- data/meshes/bunny.obj [budgets...]
//!
//! With MSDM2_TIME_ONLY set in the environment: the default method's MSDM2 and the metric's
//! time only.
use spectralmark::budget::{embed_within_msdm2, with_strength};
use spectralmark::eval::msdm2::msdm2;
use spectralmark::{
    Control, Mesh, Params, Verdict, detect_with, embed, embed_recommended, embed_with,
};
use std::time::Instant;

/// CPU time of the process (all threads), seconds: the machine is shared, so wall time says
/// little.
fn cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid out pointer.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Medians of 3 (wall, CPU) seconds, and the value.
fn median3(mut f: impl FnMut() -> f64) -> (f64, f64, f64) {
    let (mut t, mut c) = (Vec::new(), Vec::new());
    let mut v = 0.0;
    for _ in 0..3 {
        let (s, c0) = (Instant::now(), cpu_seconds());
        v = f();
        t.push(s.elapsed().as_secs_f64());
        c.push(cpu_seconds() - c0);
    }
    t.sort_by(f64::total_cmp);
    c.sort_by(f64::total_cmp);
    (t[1], c[1], v)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .cloned()
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/data/meshes/bunny.obj").into());
    let budgets: Vec<f64> = args[1.min(args.len())..]
        .iter()
        .map(|s| s.parse().unwrap())
        .collect();
    let file = spectralmark::formats::read(&path)?;
    let mesh = Mesh::new(&file.positions, &file.triangles)?;
    let key = b"probe key";
    let payload: Vec<bool> = (0..64).map(|i| (i * 7 + 3) % 5 < 2).collect();
    let ctl = Control::default();

    let rec = embed_recommended(&mesh, key, &payload, &ctl)?;
    let marked = Mesh::new(&rec.embedding.positions, &file.triangles)?;
    let (t, c, v) = median3(|| msdm2(&mesh, &marked).value);
    println!(
        "{path}: {} vertices; default ({}) MSDM2 {v:.4}; metric median of 3: {t:.3} s wall, {c:.3} s CPU",
        file.positions.len(),
        rec.params.method.method().name()
    );
    if std::env::var_os("MSDM2_TIME_ONLY").is_some() {
        return Ok(());
    }
    let paper = Params::default();
    match embed(&mesh, key, &payload, &paper) {
        Ok(e) => {
            let m = Mesh::new(&e.positions, &file.triangles)?;
            println!(
                "paper preset (spectral) MSDM2 {:.4}",
                msdm2(&mesh, &m).value
            );
        }
        Err(e) => println!("paper preset: {e}"),
    }
    for s in [1.0, 0.7, 0.5, 0.35, 0.25, 0.125, 0.0625] {
        let p = with_strength(&rec.params, s);
        match embed_with(&mesh, key, &payload, &p, &ctl) {
            Ok(e) => {
                let m = Mesh::new(&e.positions, &file.triangles)?;
                let d = detect_with(&m, key, &p, &ctl)?;
                let wrong = d
                    .payload()
                    .iter()
                    .zip(&payload)
                    .filter(|(a, b)| a != b)
                    .count();
                println!(
                    "strength {s:.4}: MSDM2 {:.4}, verdict {:?}, {wrong} payload bits wrong",
                    msdm2(&mesh, &m).value,
                    d.verdict == Verdict::Found
                );
            }
            Err(e) => println!("strength {s:.4}: {e}"),
        }
    }
    for b in budgets {
        let s = Instant::now();
        match embed_within_msdm2(&mesh, key, &payload, b, &ctl) {
            Ok(r) => println!(
                "budget {b}: reached {:.4} at strength {:.4} ({} candidates, {:.1} s): {:?}",
                r.msdm2,
                r.strength,
                r.candidates.len(),
                s.elapsed().as_secs_f64(),
                r.candidates
                    .iter()
                    .map(|c| (c.strength, c.msdm2, c.carried))
                    .collect::<Vec<_>>()
            ),
            Err(e) => println!("budget {b}: {e} ({:.1} s)", s.elapsed().as_secs_f64()),
        }
    }
    Ok(())
}
