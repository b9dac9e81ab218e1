//! Batch mode (issue 24): `embed --batch` / `detect --batch` over a manifest with a missing
//! file and a file that is not a mesh among good ones; the report in manifest order, the exit
//! code, resuming (done rows skipped, outputs untouched), the same outputs and report for any
//! thread count, and fingerprinting with `detect --keys`.
mod common;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spectralmark"))
}

/// A fresh directory with copies of spot, cow and rocker-arm, and a file that is not a mesh.
fn workdir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sm-batch-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for m in ["spot.obj", "cow.obj", "rocker-arm.obj"] {
        std::fs::copy(common::mesh_path(m), dir.join(m)).unwrap();
    }
    std::fs::write(dir.join("notamesh.obj"), "this is not a mesh\n").unwrap();
    dir
}

/// Six rows: four good ones (one to PLY, one with a quoted key holding a comma), a missing
/// file and a file that is not a mesh. Paths are relative to the manifest.
const MANIFEST: &str = "input,output,key,payload\n\
spot.obj,out/spot-m.obj,alice,cafe0001\n\
cow.obj,out/cow-m.ply,bob,cafe0002\n\
missing.obj,out/missing-m.obj,carol,cafe0003\n\
notamesh.obj,out/notamesh-m.obj,dave,cafe0004\n\
rocker-arm.obj,out/rocker-m.obj,erin,cafe0005\n\
\"spot.obj\",out/spot-2.obj,\"bob, jr\",5a17c0de2026beef\n";

const GOOD: [(usize, &str, &str, &str); 4] = [
    (0, "out/spot-m.obj", "alice", "cafe0001"),
    (1, "out/cow-m.ply", "bob", "cafe0002"),
    (4, "out/rocker-m.obj", "erin", "cafe0005"),
    (5, "out/spot-2.obj", "bob, jr", "5a17c0de2026beef"),
];

fn run(dir: &Path, args: &[&str]) -> Output {
    bin().current_dir(dir).args(args).output().unwrap()
}

fn report(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect()
}

fn field<'a>(line: &'a str, name: &str) -> &'a str {
    let tag = format!("\"{name}\":");
    let start = line
        .find(&tag)
        .unwrap_or_else(|| panic!("no {name} in {line}"))
        + tag.len();
    let rest = &line[start..];
    let end = if let Some(s) = rest.strip_prefix('"') {
        s.find('"').unwrap() + 2
    } else {
        rest.find([',', '}']).unwrap()
    };
    rest[..end].trim_matches('"')
}

fn embed_batch(dir: &Path, threads: &str, report: &str) -> Output {
    run(
        dir,
        &[
            "embed",
            "--batch",
            "m.csv",
            "--report",
            report,
            "--threads",
            threads,
            "-q",
        ],
    )
}

#[test]
fn embed_batch_reports_errors_detects_and_resumes() {
    let dir = workdir("embed");
    std::fs::write(dir.join("m.csv"), MANIFEST).unwrap();
    let out = embed_batch(&dir, "2", "r.jsonl");
    // Two rows failed with input errors: exit 3 (the first failed row's), after all rows.
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = report(&dir.join("r.jsonl"));
    assert_eq!(lines.len(), 6);
    for (i, l) in lines.iter().enumerate() {
        assert_eq!(field(l, "row"), i.to_string());
    }
    for &(i, output, _, payload) in &GOOD {
        let l = &lines[i];
        assert_eq!(field(l, "status"), "ok", "{l}");
        assert_eq!(field(l, "output"), output);
        assert_eq!(field(l, "payload"), payload);
        assert!(!field(l, "method").is_empty());
        assert!(field(l, "carriers").parse::<usize>().unwrap() >= 64);
        assert_eq!(field(l, "digest").len(), 64);
        assert!(dir.join(output).exists());
    }
    for (i, what) in [(2, "cannot read missing.obj"), (3, "notamesh.obj")] {
        let l = &lines[i];
        assert_eq!(field(l, "status"), "error", "{l}");
        assert_eq!(field(l, "code"), "3");
        assert!(field(l, "error").contains(what), "{l}");
    }
    assert!(!dir.join("out/missing-m.obj").exists());
    assert!(!dir.join("out/notamesh-m.obj").exists());

    // Every output is detectable with only its key (a .jsonl manifest); the report carries
    // the payload embedded.
    let jsonl: String = GOOD
        .iter()
        .map(|(_, o, k, _)| format!("{{\"input\":\"{o}\",\"key\":\"{k}\"}}\n"))
        .collect();
    std::fs::write(dir.join("d.jsonl"), jsonl).unwrap();
    let out = run(
        &dir,
        &[
            "detect",
            "--batch",
            "d.jsonl",
            "--report",
            "d.out.jsonl",
            "-q",
        ],
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let det = report(&dir.join("d.out.jsonl"));
    assert_eq!(det.len(), 4);
    for (l, (_, o, _, payload)) in det.iter().zip(&GOOD) {
        assert_eq!(field(l, "input"), *o);
        assert_eq!(field(l, "verdict"), "found", "{l}");
        assert_eq!(field(l, "payload"), *payload);
        assert!(field(l, "p_false").parse::<f64>().unwrap() < 3e-5);
    }

    // A re-run with the same report skips the done rows and leaves their outputs untouched;
    // the failed rows are tried again (and fail again).
    let before: Vec<(Vec<u8>, std::time::SystemTime)> = GOOD
        .iter()
        .map(|(_, o, _, _)| {
            let p = dir.join(o);
            (
                std::fs::read(&p).unwrap(),
                std::fs::metadata(&p).unwrap().modified().unwrap(),
            )
        })
        .collect();
    std::thread::sleep(std::time::Duration::from_millis(20));
    let out = embed_batch(&dir, "2", "r.jsonl");
    assert_eq!(out.status.code(), Some(3));
    let again = report(&dir.join("r.jsonl"));
    assert_eq!(again.len(), 6);
    for (&(i, o, _, _), (bytes, mtime)) in GOOD.iter().zip(&before) {
        assert_eq!(field(&again[i], "status"), "skipped", "{}", again[i]);
        // The results recorded by the first run are carried over.
        assert_eq!(again[i].replace("\"skipped\"", "\"ok\""), lines[i]);
        let p = dir.join(o);
        assert_eq!(&std::fs::read(&p).unwrap(), bytes);
        assert_eq!(&std::fs::metadata(&p).unwrap().modified().unwrap(), mtime);
    }
    assert_eq!(field(&again[2], "status"), "error");
    assert_eq!(field(&again[3], "status"), "error");

    // An output changed since (or removed) is done again; a changed payload too.
    std::fs::remove_file(dir.join("out/cow-m.ply")).unwrap();
    let changed = MANIFEST.replace("cafe0005", "cafe0006");
    std::fs::write(dir.join("m.csv"), changed).unwrap();
    let out = embed_batch(&dir, "1", "r.jsonl");
    assert_eq!(out.status.code(), Some(3));
    let third = report(&dir.join("r.jsonl"));
    assert_eq!(field(&third[0], "status"), "skipped");
    assert_eq!(field(&third[1], "status"), "ok");
    assert_eq!(third[1], lines[1], "the same file again");
    assert_eq!(field(&third[4], "status"), "ok");
    assert_eq!(field(&third[4], "payload"), "cafe0006");
    assert_eq!(field(&third[5], "status"), "skipped");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn embed_batch_resumes_after_a_kill() {
    // A run killed after two rows leaves them in the report (appended as they finish, maybe
    // with a line cut short); the next run skips them and does the rest.
    let dir = workdir("resume");
    std::fs::write(dir.join("m.csv"), MANIFEST).unwrap();
    let out = embed_batch(&dir, "2", "r.jsonl");
    assert_eq!(out.status.code(), Some(3));
    let full = report(&dir.join("r.jsonl"));
    // What a kill could have left: rows 4 and 0 done (in the order they finished), half a line.
    std::fs::write(
        dir.join("r.jsonl"),
        format!("{}\n{}\n{}", full[4], full[0], &full[1][..40]),
    )
    .unwrap();
    std::fs::remove_file(dir.join("out/cow-m.ply")).unwrap();
    std::fs::remove_file(dir.join("out/spot-2.obj")).unwrap();
    let out = embed_batch(&dir, "2", "r.jsonl");
    assert_eq!(out.status.code(), Some(3));
    let after = report(&dir.join("r.jsonl"));
    assert_eq!(after.len(), 6);
    let status: Vec<&str> = after.iter().map(|l| field(l, "status")).collect();
    assert_eq!(status, ["skipped", "ok", "error", "error", "skipped", "ok"]);
    assert_eq!(after[1], full[1]);
    assert_eq!(after[5], full[5]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn any_thread_count_gives_the_same_outputs_and_report() {
    let dir = workdir("threads");
    std::fs::write(dir.join("m.csv"), MANIFEST).unwrap();
    let outputs = |dir: &Path| -> Vec<Vec<u8>> {
        GOOD.iter()
            .map(|(_, o, _, _)| std::fs::read(dir.join(o)).unwrap())
            .collect()
    };
    assert_eq!(embed_batch(&dir, "1", "r1.jsonl").status.code(), Some(3));
    let one = outputs(&dir);
    std::fs::remove_dir_all(dir.join("out")).unwrap();
    // A new report, so that nothing is skipped.
    assert_eq!(embed_batch(&dir, "2", "r2.jsonl").status.code(), Some(3));
    assert_eq!(outputs(&dir), one);
    assert_eq!(
        std::fs::read(dir.join("r1.jsonl")).unwrap(),
        std::fs::read(dir.join("r2.jsonl")).unwrap()
    );
    // On stdout too.
    let a = run(&dir, &["embed", "--batch", "m.csv", "--threads", "1", "-q"]);
    let b = run(&dir, &["embed", "--batch", "m.csv", "--threads", "2", "-q"]);
    assert_eq!(a.status.code(), Some(3));
    assert_eq!(a.stdout, b.stdout);
    assert_eq!(String::from_utf8(a.stdout).unwrap().lines().count(), 6);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn detect_batch_with_keys_finds_each_files_key() {
    let dir = workdir("keys");
    std::fs::write(
        dir.join("m.csv"),
        "input,output,key,payload\n\
         spot.obj,spot-a.obj,buyer-a,0a\n\
         cow.obj,cow-b.obj,buyer-b,0b\n\
         rocker-arm.obj,rocker-c.obj,buyer-c,0c\n\
         spot.obj,spot-c.obj,buyer-c,1c\n",
    )
    .unwrap();
    let out = embed_batch(&dir, "2", "r.jsonl");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::write(dir.join("keys.txt"), "buyer-a\nbuyer-b\nbuyer-c\n").unwrap();
    // The key column is optional with --keys; an unmarked file is not found (exit 5).
    std::fs::write(
        dir.join("d.csv"),
        "input\nspot-a.obj\ncow-b.obj\nrocker-c.obj\nspot-c.obj\nspot.obj\n",
    )
    .unwrap();
    let out = run(
        &dir,
        &[
            "detect",
            "--batch",
            "d.csv",
            "--keys",
            "keys.txt",
            "--threads",
            "2",
            "-q",
        ],
    );
    assert_eq!(
        out.status.code(),
        Some(5),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 5);
    let expected = [
        ("buyer-a", "0a"),
        ("buyer-b", "0b"),
        ("buyer-c", "0c"),
        ("buyer-c", "1c"),
    ];
    for (l, (key, payload)) in lines.iter().zip(expected) {
        assert_eq!(field(l, "status"), "ok", "{l}");
        assert_eq!(field(l, "verdict"), "found", "{l}");
        assert!(l.contains(&format!("\"keys_found\":[\"{key}\"]")), "{l}");
        assert_eq!(field(l, "payload"), payload);
        // Three keys read: the family's p_false is three times the one key's (the union
        // bound), in each match and in the row.
        let family: f64 = field(l, "p_false").parse().unwrap();
        let per_key: f64 = field(l, "p_false_per_key").parse().unwrap();
        assert!(per_key > 0.0 && per_key < 1e-3, "{l}");
        assert!((family - 3.0 * per_key).abs() <= 1e-12 * family, "{l}");
    }
    assert_eq!(field(lines[4], "verdict"), "not found");
    assert!(lines[4].contains("\"keys_found\":[]"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn batch_usage_errors() {
    let dir = workdir("usage");
    // A header without a needed column, a manifest of another format, a named method.
    std::fs::write(dir.join("bad.csv"), "input,key\nspot.obj,k\n").unwrap();
    std::fs::write(dir.join("m.txt"), "input,key\n").unwrap();
    std::fs::write(dir.join("m.csv"), MANIFEST).unwrap();
    for args in [
        &["embed", "--batch", "bad.csv"][..],
        &["detect", "--batch", "m.txt"],
        &["embed", "--batch", "m.csv", "--method", "spectral"],
        &["embed", "--batch", "m.csv", "in.obj"],
        &["detect", "--report", "r.jsonl", "x.obj", "--key", "k"],
    ] {
        let out = run(&dir, args);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert!(!dir.join("out").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_payload_batch_detection_could_not_find_is_refused_per_row() {
    let dir = workdir("long");
    // 72 bits: embedded, it would never be found by batch detection's key-only reading.
    std::fs::write(
        dir.join("m.csv"),
        "input,output,key,payload\nspot.obj,out/long.obj,alice,5a17c0de2026beef00\n\
         spot.obj,out/short.obj,alice,5a17c0de2026beef\n",
    )
    .unwrap();
    let out = embed_batch(&dir, "1", "r.jsonl");
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = report(&dir.join("r.jsonl"));
    assert_eq!(field(&lines[0], "status"), "error", "{}", lines[0]);
    assert!(field(&lines[0], "error").contains("72 bits, but batch mode carries at most 64"));
    assert!(!dir.join("out/long.obj").exists());
    assert_eq!(field(&lines[1], "status"), "ok", "{}", lines[1]);
    assert!(dir.join("out/short.obj").exists());
}
