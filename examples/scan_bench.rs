//! Scan-sized meshes end to end (issue 24, part 5): the bench generates the mesh itself (a
//! bundled mesh midpoint-subdivided `SM_SCAN_STEPS` times: bunny.obj x3 has 2,228,830
//! vertices, the 2.15M-vertex head is the size), writes it as binary PLY (f64 x y z,
//! `list uchar int` faces) and as OBJ, and for each file measures, in the same run:
//!
//! - pymeshlab's load and save of the file (MeshLab's C++ I/O, the reference the issue's
//!   acceptance compares with), from the venv `.ci/python-tests.sh` makes (`target/py-venv`,
//!   or `SM_SCAN_PYTHON`);
//! - the command line, `spectralmark embed IN OUT --key K` (the default method) and
//!   `spectralmark detect OUT --key K` (key-only), wall time and peak memory of the process
//!   (`wait4`'s max RSS of the child), with the payload read back checked bit for bit;
//! - a profile of the same embedding through the library calls the command line makes, in a
//!   child process of its own (its peak memory is then its own): read, mesh, frame, each
//!   reported stage of the embedding (per round) and of its read-back check, write.
//!
//! Not a timed test: it prints numbers; `SM_SCAN_REPEATS=3` gives medians of three.
//!
//! An example rather than a `cargo bench` target so that it runs in the release build the
//! command line is built with (`target/release/spectralmark`, or `SM_SCAN_CLI`):
//!
//!     cargo build --release && cargo run --release --example scan_bench
//!     SM_SCAN_STEPS=2 SM_SCAN_FORMATS=ply cargo run --release --example scan_bench
//!     SM_SCAN_CLI=/path/to/other/spectralmark SM_SCAN_PROFILE=0 ...   # another build's CLI
//!     SM_SCAN_MESH=horse.obj SM_SCAN_STEPS=4 SM_SCAN_PROFILE=0 ...    # 12.4M vertices
use spectralmark::{Control, Mesh, Progress, formats};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Instant;

const KEY: &str = "scan-bench";
const PAYLOAD: &str = "5a17c0de2026beef";

fn env_or(name: &str, default: &str) -> String {
    std::env::var(name).unwrap_or_else(|_| default.into())
}

/// CPU seconds (user + system) of the last `run` (on a shared machine wall time also counts
/// other processes' load; CPU time much less).
static LAST_CPU: Mutex<f64> = Mutex::new(0.0);

/// Runs `cmd` to completion: (wall seconds, peak RSS in MiB, stdout, stderr, success).
fn run(cmd: &mut Command) -> (f64, f64, String, String, bool) {
    let t0 = Instant::now();
    let child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {cmd:?}: {e}"));
    let pid = child.id() as libc::pid_t;
    // The pipes are drained by threads so that a chatty child cannot block on a full pipe
    // while this waits for it.
    let (mut out, mut err) = (child.stdout.unwrap(), child.stderr.unwrap());
    let to = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut out, &mut s);
        s
    });
    let te = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut err, &mut s);
        s
    });
    let mut status = 0;
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // wait4, not Child::wait: the child's own rusage (ru_maxrss, KiB on Linux).
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid, "wait4 failed");
    let wall = t0.elapsed().as_secs_f64();
    let ok = libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0;
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    *LAST_CPU.lock().unwrap() = secs(usage.ru_utime) + secs(usage.ru_stime);
    (
        wall,
        usage.ru_maxrss as f64 / 1024.0,
        to.join().unwrap(),
        te.join().unwrap(),
        ok,
    )
}

fn cpu() -> f64 {
    *LAST_CPU.lock().unwrap()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn write_binary_ply(path: &Path, p: &[[f64; 3]], t: &[[u32; 3]]) {
    let mut out = Vec::with_capacity(200 + p.len() * 24 + t.len() * 13);
    write!(
        out,
        "ply\nformat binary_little_endian 1.0\ncomment scan bench\nelement vertex {}\n\
         property double x\nproperty double y\nproperty double z\nelement face {}\n\
         property list uchar int vertex_indices\nend_header\n",
        p.len(),
        t.len()
    )
    .unwrap();
    for q in p {
        for x in q {
            out.extend(x.to_le_bytes());
        }
    }
    for f in t {
        out.push(3);
        for &i in f {
            out.extend((i as i32).to_le_bytes());
        }
    }
    std::fs::write(path, out).unwrap();
}

/// The profile child: the command line's embedding, stage by stage.
fn child(input: &str, output: &str) {
    let mark = Instant::now();
    let lap = |what: &str, since: &mut Instant| {
        println!("stage {what} {:.3}", since.elapsed().as_secs_f64());
        *since = Instant::now();
    };
    let mut t = mark;
    let file = formats::read(input).unwrap();
    lap("read", &mut t);
    let mesh = Mesh::new(&file.positions, &file.triangles).unwrap();
    lap("mesh", &mut t);
    let _ = spectralmark::frame(&mesh).unwrap();
    lap("frame(align)", &mut t);
    // Stage starts as the library reports them (a report with done = 0 opens a stage).
    let starts: Mutex<Vec<(String, Instant)>> = Mutex::new(Vec::new());
    let cb = |p: &Progress| {
        if p.done == 0 {
            starts
                .lock()
                .unwrap()
                .push((format!("{:?}-r{}", p.stage, p.round), Instant::now()));
        }
        true
    };
    let ctl = Control::new(&cb);
    let bits: Vec<bool> = (0..64)
        .map(|i| (u64::from_str_radix(PAYLOAD, 16).unwrap() >> (63 - i)) & 1 == 1)
        .collect();
    let t_embed = Instant::now();
    let r = spectralmark::embed_recommended(&mesh, KEY.as_bytes(), &bits, &ctl).unwrap();
    let end = Instant::now();
    let starts = starts.into_inner().unwrap();
    println!(
        "stage embed_total {:.3} ({} reported stages; the last Patches-r0 is the read-back check)",
        t_embed.elapsed().as_secs_f64(),
        starts.len()
    );
    for (k, (name, at)) in starts.iter().enumerate() {
        let next = starts.get(k + 1).map_or(end, |s| s.1);
        println!("stage   {name} {:.3}", (next - *at).as_secs_f64());
    }
    t = Instant::now();
    file.write(output, &r.embedding.positions).unwrap();
    lap("write", &mut t);
    println!("stage total {:.3}", mark.elapsed().as_secs_f64());
}

fn main() {
    if let Ok(arg) = std::env::var("SM_SCAN_CHILD") {
        let (i, o) = arg.split_once('\t').expect("IN\\tOUT");
        child(i, o);
        return;
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let steps: usize = env_or("SM_SCAN_STEPS", "3").parse().unwrap();
    let base = env_or("SM_SCAN_MESH", "bunny.obj");
    let repeats: usize = env_or("SM_SCAN_REPEATS", "1").parse().unwrap();
    let profile = env_or("SM_SCAN_PROFILE", "1") != "0";
    let dir = PathBuf::from(env_or(
        "SM_SCAN_DIR",
        root.join("target/scan-bench").to_str().unwrap(),
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let python = env_or(
        "SM_SCAN_PYTHON",
        root.join("target/py-venv/bin/python").to_str().unwrap(),
    );
    let exe = std::env::current_exe().unwrap();
    // target/release/examples/scan_bench -> target/release/spectralmark
    let default_cli = exe.parent().unwrap().parent().unwrap().join("spectralmark");
    let cli = env_or("SM_SCAN_CLI", default_cli.to_str().unwrap());
    assert!(
        Path::new(&cli).exists(),
        "{cli}: build the command line first (cargo build --release)"
    );
    let cli = cli.as_str();

    let t0 = Instant::now();
    let src = formats::read(root.join("data/meshes").join(&base).to_str().unwrap()).unwrap();
    let (mut p, mut t) = (src.positions.clone(), src.triangles.clone());
    for _ in 0..steps {
        (p, t) = spectralmark::eval::attacks::subdivide(&p, &t);
    }
    let stem = format!("{}-x{steps}", base.trim_end_matches(".obj"));
    let formats_list = env_or("SM_SCAN_FORMATS", "ply,obj");
    for f in formats_list.split(',') {
        let path = dir.join(format!("{stem}.{f}"));
        match f {
            "ply" => write_binary_ply(&path, &p, &t),
            "obj" => std::fs::write(&path, formats::plain(formats::Kind::Obj, &p, &t)).unwrap(),
            _ => panic!("SM_SCAN_FORMATS: ply or obj"),
        }
    }
    println!(
        "{stem}: {} vertices, {} triangles (generated and written in {:.1} s); {repeats} run(s), medians",
        p.len(),
        t.len(),
        t0.elapsed().as_secs_f64()
    );
    drop((p, t, src));

    for f in formats_list.split(',') {
        let input = dir.join(format!("{stem}.{f}"));
        let size = std::fs::metadata(&input).unwrap().len() as f64 / 1e6;
        let (input, marked) = (
            input.to_str().unwrap().to_string(),
            dir.join(format!("{stem}-marked.{f}"))
                .to_str()
                .unwrap()
                .to_string(),
        );
        println!("\n== {f} ({size:.0} MB)");
        // pymeshlab: load, then save to a file of the same format (binary for PLY).
        let script = format!(
            "import time, pymeshlab\nms = pymeshlab.MeshSet()\nt0 = time.perf_counter()\n\
             ms.load_new_mesh({input:?})\nt1 = time.perf_counter()\n\
             ms.save_current_mesh({:?}{})\nt2 = time.perf_counter()\n\
             print(t1 - t0, t2 - t1, ms.current_mesh().vertex_number())\n",
            dir.join(format!("{stem}-pymeshlab.{f}")).to_str().unwrap(),
            if f == "ply" { ", binary=True" } else { "" }
        );
        let (mut load, mut save, mut pm_rss, mut pm_cpu) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let have_python = Path::new(&python).exists();
        for _ in 0..repeats.max(1) {
            if !have_python {
                break;
            }
            let (_, rss, out, err, ok) = run(Command::new(&python).arg("-c").arg(&script));
            if !ok {
                println!("pymeshlab failed: {err}");
                break;
            }
            let v: Vec<f64> = out.split_whitespace().map(|s| s.parse().unwrap()).collect();
            load.push(v[0]);
            save.push(v[1]);
            pm_rss.push(rss);
            pm_cpu.push(cpu());
        }
        let (pm_load, pm_save) = if load.is_empty() {
            println!("pymeshlab: not run (no {python}; bash .ci/python-tests.sh makes it)");
            (f64::NAN, f64::NAN)
        } else {
            let (l, s) = (median(load), median(save));
            println!(
                "pymeshlab load {l:.2} s + save {s:.2} s = {:.2} s, peak {:.0} MiB (process: {:.2} s CPU with Python's start)",
                l + s,
                median(pm_rss),
                median(pm_cpu.clone())
            );
            (l, s)
        };

        let (mut et, mut er, mut dt, mut dr) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut ec, mut dc) = (Vec::new(), Vec::new());
        for _ in 0..repeats.max(1) {
            let (wall, rss, _, err, ok) = run(Command::new(cli).args([
                "--quiet",
                "embed",
                &input,
                &marked,
                "--key",
                KEY,
                "--payload",
                PAYLOAD,
            ]));
            assert!(ok, "embed failed: {err}");
            et.push(wall);
            er.push(rss);
            ec.push(cpu());
            let (wall, rss, out, err, ok) =
                run(Command::new(cli).args(["--quiet", "detect", &marked, "--key", KEY, "--json"]));
            assert!(ok, "detect failed: {err}");
            let found = out.contains("\"found\":true")
                && out.contains(&format!("\"payload\":\"{PAYLOAD}\""));
            assert!(found, "the payload did not read back: {out}");
            dt.push(wall);
            dr.push(rss);
            dc.push(cpu());
        }
        let (e, d) = (median(et), median(dt));
        println!(
            "spectralmark embed  {e:.2} s ({:.2} s CPU), peak {:.0} MiB   ({:.2}x pymeshlab load+save)",
            median(ec),
            median(er),
            e / (pm_load + pm_save)
        );
        println!(
            "spectralmark detect {d:.2} s ({:.2} s CPU), peak {:.0} MiB   ({:.2}x pymeshlab load); payload read back, 0 bit errors",
            median(dc),
            median(dr),
            d / pm_load
        );
        if profile {
            let (wall, rss, out, err, ok) = run(Command::new(std::env::current_exe().unwrap())
                .env("SM_SCAN_CHILD", format!("{input}\t{marked}.profile.{f}")));
            assert!(ok, "profile child failed: {err}");
            println!(
                "profile (library calls of the command line; {wall:.2} s, {:.2} s CPU, peak {rss:.0} MiB):",
                cpu()
            );
            for l in out.lines().filter_map(|l| l.strip_prefix("stage ")) {
                println!("  {l}");
            }
        }
    }
}
