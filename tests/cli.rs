//! The command-line tool: embed then detect, JSON output, and an OBJ rewrite that keeps
//! every line but the vertex coordinates.
mod common;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spectralmark"))
}

#[test]
fn embed_then_detect_keeps_the_file_and_reads_the_payload() {
    let dir = std::env::temp_dir().join(format!("sm-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Decorate a shared mesh with lines a rewrite must keep: comments, a group, a normal,
    // a vertex colour and a quad-free face list in its original order.
    let src = std::fs::read_to_string(common::shared_mesh_path("rocker-arm.obj")).unwrap();
    let mut text = String::from("# provenance comment\nmtllib none.mtl\ng part\nvn 0 0 1\n");
    let mut first_v = true;
    for line in src.lines() {
        if first_v && line.starts_with("v ") {
            text += &format!("{line} 0.5 0.25 1\n");
            first_v = false;
        } else {
            text += line;
            text.push('\n');
        }
    }
    let input = dir.join("in.obj");
    let output = dir.join("out.obj");
    std::fs::write(&input, &text).unwrap();
    let st = bin()
        .args([
            "embed",
            input.to_str().unwrap(),
            output.to_str().unwrap(),
            "--key",
            "cli key",
            "--payload",
            "0123456789abcdef",
        ])
        .status()
        .unwrap();
    assert!(st.success());
    let out = std::fs::read_to_string(&output).unwrap();
    let (a, b): (Vec<&str>, Vec<&str>) = (text.lines().collect(), out.lines().collect());
    assert_eq!(a.len(), b.len());
    let mut moved = 0;
    for (x, y) in a.iter().zip(&b) {
        if x.starts_with("v ") {
            let (xs, ys): (Vec<&str>, Vec<&str>) = (
                x.split_whitespace().collect(),
                y.split_whitespace().collect(),
            );
            assert_eq!(xs.len(), ys.len(), "vertex colours kept");
            assert_eq!(xs[4..], ys[4..]);
            moved += (xs[1..4] != ys[1..4]) as usize;
        } else {
            assert_eq!(x, y, "non-vertex lines are kept byte for byte");
        }
    }
    assert!(moved > 1000, "{moved} vertices moved");

    let res = bin()
        .args([
            "detect",
            output.to_str().unwrap(),
            "--key",
            "cli key",
            "--expect",
            "0123456789abcdef",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(res.status.success());
    let json = String::from_utf8(res.stdout).unwrap();
    assert!(json.contains("\"payload\":\"0123456789abcdef\""), "{json}");
    assert!(json.contains("\"bit_errors\":0"), "{json}");
    assert_eq!(
        json.matches(',').count() >= 64,
        true,
        "one ratio per bit: {json}"
    );

    // Bad input: a clear message and a failing exit code, no output file.
    let missing = dir.join("missing.obj");
    let res = bin()
        .args([
            "embed",
            "/nonexistent.obj",
            missing.to_str().unwrap(),
            "--key",
            "k",
        ])
        .output()
        .unwrap();
    assert!(!res.status.success());
    assert!(String::from_utf8_lossy(&res.stderr).contains("cannot read"));
    assert!(!missing.exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_decoupled_method_round_trips_through_the_cli() {
    let dir = std::env::temp_dir().join(format!("sm-cli-dec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let input = common::shared_mesh_path("rocker-arm.obj");
    let output = dir.join("out.obj");
    let run = |args: &[&str]| bin().args(args).output().unwrap();
    let embed = run(&[
        "embed",
        input.to_str().unwrap(),
        output.to_str().unwrap(),
        "--key",
        "cli key",
        "--payload",
        "0123456789abcdef",
        "--method",
        "decoupled",
    ]);
    assert!(embed.status.success());
    let expect = |method: &str| {
        run(&[
            "detect",
            output.to_str().unwrap(),
            "--key",
            "cli key",
            "--expect",
            "0123456789abcdef",
            "--method",
            method,
        ])
    };
    let same = expect("decoupled");
    assert!(
        same.status.success(),
        "{}",
        String::from_utf8_lossy(&same.stderr)
    );
    assert!(String::from_utf8_lossy(&same.stdout).contains("bit errors 0 / 64"));
    // Read with the paper's rule the same mesh gives other bits (exit 5 or 6).
    assert!(!expect("spectral").status.success());
    // --threshold applies to the chosen method's T, checked against its own K.
    let bad = run(&[
        "detect",
        output.to_str().unwrap(),
        "--key",
        "cli key",
        "--method",
        "decoupled",
        "--threshold",
        "12",
    ]);
    assert_eq!(bad.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn detect_says_found_with_p_false_or_no_watermark_and_exits_accordingly() {
    let dir = std::env::temp_dir().join(format!("sm-cli-verdict-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let src = common::shared_mesh_path("spot.obj");
    let marked = dir.join("marked.obj");
    let fast = ["--patches", "24", "--check", "8"];
    let st = bin()
        .args(["embed", src.to_str().unwrap(), marked.to_str().unwrap()])
        .args(["--key", "right", "--payload", "a5"])
        .args(fast)
        .status()
        .unwrap();
    assert!(st.success());
    let detect = |path: &std::path::Path, key: &str, json: bool| {
        let mut c = bin();
        c.args([
            "detect",
            path.to_str().unwrap(),
            "--key",
            key,
            "--bits",
            "8",
        ])
        .args(fast);
        if json {
            c.arg("--json");
        }
        c.output().unwrap()
    };
    // 8 payload bits + 8 check bits: found with p_false = 2^-8, the payload read back.
    let own = detect(&marked, "right", false);
    let text = String::from_utf8_lossy(&own.stdout);
    assert_eq!(own.status.code(), Some(0), "{text}");
    assert!(
        text.starts_with("watermark found (p_false = 3.906e-3)"),
        "{text}"
    );
    assert!(text.contains("payload a5") && text.contains("check value matches (8 bits)"));
    let json = String::from_utf8_lossy(&detect(&marked, "right", true).stdout).into_owned();
    for field in [
        "\"verdict\":\"found\"",
        "\"found\":true",
        "\"p_false\":0.00390625",
        "\"check\":true",
        "\"check_bits\":8",
        "\"payload\":\"a5\"",
    ] {
        assert!(json.contains(field), "{field} in {json}");
    }
    // Another key, and the unmarked original: "no watermark found", exit 5.
    for (path, key) in [(&marked, "wrong"), (&src, "right")] {
        let o = detect(path, key, false);
        let text = String::from_utf8_lossy(&o.stdout);
        assert_eq!(o.status.code(), Some(5), "{text}");
        assert!(text.starts_with("no watermark found"), "{text}");
        let json = String::from_utf8_lossy(&detect(path, key, true).stdout).into_owned();
        assert!(json.contains("\"verdict\":\"not found\"") && json.contains("\"p_false\":1.0"));
    }
}
