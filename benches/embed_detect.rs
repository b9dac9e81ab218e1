//! Wall time of embed and detect at the paper preset, with one thread and with all, and the
//! process's peak memory. Prints medians over `SM_BENCH_REPS` runs (default 3).
//!
//!     cargo bench --bench embed_detect [-- bunny.obj horse.obj]
#[path = "../tests/common/mod.rs"]
mod common;
use spectralmark::{Mesh, Params, detect, embed};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn peak_rss_mib() -> f64 {
    // VmHWM: the resident set's high-water mark of this process.
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).map(|l| {
                l.split_whitespace()
                    .nth(1)
                    .unwrap_or("0")
                    .parse::<f64>()
                    .unwrap_or(0.0)
            })
        })
        .unwrap_or(0.0)
        / 1024.0
}

/// CPU time (user + system) of the whole process so far, in seconds: on a machine shared
/// with other work it stays close to what the wall time would be on a quiet one.
fn cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            // Fields after the command name "(...)": utime and stime are fields 14 and 15.
            let rest = &s[s.rfind(')')? + 2..];
            let f: Vec<&str> = rest.split_whitespace().collect();
            Some((f[11].parse::<f64>().ok()? + f[12].parse::<f64>().ok()?) / 100.0)
        })
        .unwrap_or(0.0)
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a.ends_with(".obj"))
        .collect();
    let names = if args.is_empty() {
        vec!["bunny.obj".to_string(), "horse.obj".to_string()]
    } else {
        args
    };
    let reps: usize = std::env::var("SM_BENCH_REPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    let params = Params::default();
    println!(
        "{:<12} {:>7} {:>10} {:>10} {:>10} {:>10} {:>7} {:>9}",
        "mesh", "threads", "embed s", "detect s", "embed cpu", "detect cpu", "rounds", "peak MiB"
    );
    for name in &names {
        let (p, t) = common::load(name);
        let mesh = Mesh::new(&p, &t).unwrap();
        let payload = common::Rng(1).bits(params.bits);
        for threads in [1, all] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let (mut te, mut td, mut rounds) = (vec![], vec![], 0);
            let (mut ce, mut cd) = (vec![], vec![]);
            for _ in 0..reps {
                let (t0, c0) = (Instant::now(), cpu_seconds());
                let out = pool.install(|| embed(&mesh, b"bench", &payload, &params).unwrap());
                te.push(t0.elapsed().as_secs_f64());
                ce.push(cpu_seconds() - c0);
                rounds = out.report.iterations;
                let marked = Mesh::new(&out.positions, &t).unwrap();
                let (t1, c1) = (Instant::now(), cpu_seconds());
                let d = pool.install(|| detect(&marked, b"bench", &params).unwrap());
                td.push(t1.elapsed().as_secs_f64());
                cd.push(cpu_seconds() - c1);
                assert_eq!(d.bits, payload);
            }
            println!(
                "{:<12} {:>7} {:>10.3} {:>10.3} {:>10.2} {:>10.2} {:>7} {:>9.0}",
                name,
                threads,
                median(te),
                median(td),
                median(ce),
                median(cd),
                rounds,
                peak_rss_mib()
            );
        }
    }
}
