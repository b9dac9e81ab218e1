//! The bench command end to end on a small mesh, one seed, the quick attack set.
mod common;
use std::process::Command;

#[test]
fn bench_writes_tables_for_every_method() {
    let out = std::env::temp_dir().join(format!("sm-bench-{}", std::process::id()));
    let mesh = common::mesh_path("rocker-arm.obj");
    let st = Command::new(env!("CARGO_BIN_EXE_spectralmark"))
        .args([
            "bench",
            mesh.to_str().unwrap(),
            "--seeds",
            "1",
            "--quick",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ])
        .status()
        .unwrap();
    assert!(st.success());
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    for needle in [
        "## Distortion",
        "| rocker-arm |",
        "spectral",
        "cho-mean",
        "cho-var",
        "surface",
        "surface-sync",
        "| none | 0.000 (1.00) | 0.000 (1.00) | 0.000 (1.00) | 0.000 (1.00) | 0.000 (1.00) |",
        "similarity",
    ] {
        assert!(md.contains(needle), "results.md lacks {needle:?}:\n{md}");
    }
    let json = std::fs::read_to_string(out.join("results.json")).unwrap();
    assert_eq!(
        json.matches("\"mesh\":\"rocker-arm\"").count(),
        5,
        "one run per method"
    );
    // Each run: no attack plus the six quick attacks.
    assert_eq!(json.matches("\"attack\":").count(), 5 * 7);
    // Distortion is measured, positive and small.
    for mrms in json
        .split("\"mrms\":")
        .skip(1)
        .map(|s| s.split(',').next().unwrap().parse::<f64>().unwrap())
    {
        assert!(mrms > 0.0 && mrms < 1e-2, "mrms {mrms}");
    }
    // Reusing every run of that results.json reproduces it and the tables exactly.
    let again = out.join("again");
    let st = Command::new(env!("CARGO_BIN_EXE_spectralmark"))
        .args([
            "bench",
            mesh.to_str().unwrap(),
            "--seeds",
            "1",
            "--quick",
            "--quiet",
            "--out",
            again.to_str().unwrap(),
            "--reuse",
            out.join("results.json").to_str().unwrap(),
        ])
        .status()
        .unwrap();
    assert!(st.success());
    for f in ["results.json", "results.md"] {
        assert_eq!(
            std::fs::read_to_string(again.join(f)).unwrap(),
            std::fs::read_to_string(out.join(f)).unwrap(),
            "{f} differs after --reuse"
        );
    }
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn the_auto_method_is_the_paper_method_below_the_ladder_and_reuses() {
    let out = std::env::temp_dir().join(format!("sm-bench-auto-{}", std::process::id()));
    let mesh = common::mesh_path("rocker-arm.obj");
    let bench = |dir: &std::path::Path, reuse: Option<&std::path::Path>| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_spectralmark"));
        c.args([
            "bench",
            mesh.to_str().unwrap(),
            "--methods",
            "spectral,auto",
        ])
        .args([
            "--seeds",
            "1",
            "--quick",
            "--quiet",
            "--out",
            dir.to_str().unwrap(),
        ]);
        if let Some(r) = reuse {
            c.args(["--reuse", r.to_str().unwrap()]);
        }
        assert!(c.status().unwrap().success());
    };
    bench(&out, None);
    let json = std::fs::read_to_string(out.join("results.json")).unwrap();
    let runs: Vec<&str> = json.lines().filter(|l| l.contains("\"mesh\":")).collect();
    assert_eq!(runs.len(), 2);
    assert!(runs[0].contains("\"method\":\"spectral\"") && !runs[0].contains("\"level\""));
    assert!(runs[1].contains("\"method\":\"auto\""));
    // 10k vertices: level 0 (the paper preset) after every quick attack.
    assert_eq!(runs[1].matches("\"level\":0").count(), 7, "{}", runs[1]);
    // Same parameters, so the same distortion and bit errors as the paper method.
    let strip = |r: &str, m: &str| {
        let r = r
            .trim_end_matches(',')
            .replace(&format!("\"method\":\"{m}\""), "")
            .replace(",\"level\":0", "");
        let (head, rows) = r.split_once("\"attacks\":").unwrap();
        let head: Vec<&str> = head.split(',').filter(|f| !f.contains("_s\":")).collect();
        format!("{}{rows}", head.join(","))
    };
    assert_eq!(strip(runs[0], "spectral"), strip(runs[1], "auto"));
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    assert!(md.contains("| mesh | spectral | auto |"), "{md}");
    // Reused, the auto runs (with their levels) come back exactly.
    let again = out.join("again");
    bench(&again, Some(&out.join("results.json")));
    for f in ["results.json", "results.md"] {
        assert_eq!(
            std::fs::read_to_string(again.join(f)).unwrap(),
            std::fs::read_to_string(out.join(f)).unwrap(),
            "{f} differs after --reuse"
        );
    }
    // A results.json from before the verdict columns (no found/score/p_score) is reused and
    // written back as it was.
    let old: String = json
        .split(",\"found\":")
        .enumerate()
        .map(|(i, part)| {
            if i == 0 {
                part
            } else {
                {
                    let end = part.find('}').unwrap();
                    &part[part[..end].find(",\"level\"").unwrap_or(end)..]
                }
            }
        })
        .collect();
    assert!(!old.contains("p_score") && old.contains("\"level\":0"));
    let old_file = out.join("old.json");
    std::fs::write(&old_file, &old).unwrap();
    let third = out.join("third");
    bench(&third, Some(&old_file));
    assert_eq!(
        std::fs::read_to_string(third.join("results.json")).unwrap(),
        old
    );
    std::fs::remove_dir_all(&out).ok();
}
