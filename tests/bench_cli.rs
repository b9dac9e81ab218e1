//! The bench command end to end on a small mesh, one seed, the quick attack set.
mod common;
use std::process::Command;

#[test]
fn bench_writes_tables_for_every_method() {
    let out = std::env::temp_dir().join(format!("sm-bench-{}", std::process::id()));
    let mesh = common::shared_mesh_path("rocker-arm.obj");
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
        "decoupled",
        "| none | 0.000 (1.00) | 0.000 (1.00) | 0.000 (1.00) | 0.000 (1.00) |",
        "similarity",
    ] {
        assert!(md.contains(needle), "results.md lacks {needle:?}:\n{md}");
    }
    let json = std::fs::read_to_string(out.join("results.json")).unwrap();
    assert_eq!(
        json.matches("\"mesh\":\"rocker-arm\"").count(),
        4,
        "one run per method"
    );
    // Each run: no attack plus the six quick attacks.
    assert_eq!(json.matches("\"attack\":").count(), 4 * 7);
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
