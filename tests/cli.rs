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
    // Decorate a bundled mesh with lines a rewrite must keep: comments, a group, a normal,
    // a vertex colour and a quad-free face list in its original order.
    let src = std::fs::read_to_string(common::mesh_path("rocker-arm.obj")).unwrap();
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
fn the_surface_method_round_trips_through_the_cli_and_refuses_the_auto_preset() {
    let dir = std::env::temp_dir().join(format!("sm-cli-surf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let input = common::mesh_path("rocker-arm.obj");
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
        "surface",
    ]);
    assert!(
        embed.status.success(),
        "{}",
        String::from_utf8_lossy(&embed.stderr)
    );
    let detect = |method: &str| {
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
    let same = detect("surface");
    assert!(
        same.status.success(),
        "{}",
        String::from_utf8_lossy(&same.stderr)
    );
    assert!(String::from_utf8_lossy(&same.stdout).contains("bit errors 0 / 64"));
    assert!(!detect("spectral").status.success());
    // No patches: the automatic preset does not apply (exit 2, nothing written).
    let auto_out = dir.join("auto.obj");
    let auto = run(&[
        "embed",
        input.to_str().unwrap(),
        auto_out.to_str().unwrap(),
        "--key",
        "cli key",
        "--payload",
        "0123456789abcdef",
        "--method",
        "surface",
        "--preset",
        "auto",
    ]);
    assert_eq!(auto.status.code(), Some(2));
    let why = String::from_utf8_lossy(&auto.stderr);
    assert!(
        why.contains("the surface method") && why.contains("have no patches"),
        "{why}"
    );
    assert!(!auto_out.exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn detect_says_found_with_p_false_or_no_watermark_and_exits_accordingly() {
    let dir = std::env::temp_dir().join(format!("sm-cli-verdict-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let src = common::mesh_path("spot.obj");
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
    // 8 payload bits + 8 check bits: found with p_false = the union over the payload lengths
    // 1..=8 (2^-8 + ... + 2^-15), the payload read back.
    let own = detect(&marked, "right", false);
    let text = String::from_utf8_lossy(&own.stdout);
    assert_eq!(own.status.code(), Some(0), "{text}");
    assert!(
        text.starts_with("watermark found: this key's mark, method spectral, 8 payload bits"),
        "{text}"
    );
    assert!(text.contains("p_false 7.8e-3"), "{text}");
    assert!(text.contains("payload a5") && text.contains("8-bit check value"));
    let json = String::from_utf8_lossy(&detect(&marked, "right", true).stdout).into_owned();
    for field in [
        "\"verdict\":\"found\"",
        "\"found\":true",
        "\"p_false\":0.007781982421875",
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
        assert!(text.starts_with("no watermark of this key found"), "{text}");
        let json = String::from_utf8_lossy(&detect(path, key, true).stdout).into_owned();
        assert!(json.contains("\"verdict\":\"not found\"") && json.contains("\"p_false\":1.0"));
    }
}

/// The bundled bunny (34,834 vertices), where the automatic preset is the paper's.
fn bunny() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/meshes/bunny.obj")
}

#[test]
fn the_automatic_preset_round_trips_and_reports_its_level() {
    let dir = std::env::temp_dir().join(format!("sm-cli-auto-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (auto, paper) = (dir.join("auto.obj"), dir.join("paper.obj"));
    let embed = |out: &std::path::Path, preset: &str| {
        bin()
            .args(["embed", bunny().to_str().unwrap(), out.to_str().unwrap()])
            .args(["--key", "auto key", "--payload", "0123456789abcdef"])
            .args(["--preset", preset, "--progress", "--check", "0"])
            .output()
            .unwrap()
    };
    let e = embed(&auto, "auto");
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(e.status.success(), "{err}");
    // --progress on a pipe: a line per stage and about every 10 %, not one per patch.
    for needle in [
        "reading...",
        "embed: round 0: segmenting 0/1",
        "embed: round 0: patches 0/",
        "embed: round 1: segmenting",
        "writing...",
        "preset auto: level 0 (N = 70, κ = 2, repeats = 1)",
    ] {
        assert!(err.contains(needle), "stderr lacks {needle:?}:\n{err}");
    }
    assert!(!err.contains('\r'), "no carriage returns in a log:\n{err}");
    let lines = err.lines().filter(|l| l.starts_with("embed: ")).count();
    assert!(lines < 200, "{lines} progress lines:\n{err}");
    // Below the ladder the automatic preset is the paper's: the same file.
    assert!(embed(&paper, "paper").status.success());
    assert_eq!(
        std::fs::read(&auto).unwrap(),
        std::fs::read(&paper).unwrap(),
        "auto = paper on the bunny"
    );

    let detect = |preset: &str| {
        bin()
            .args(["detect", auto.to_str().unwrap(), "--key", "auto key"])
            .args(["--expect", "0123456789abcdef", "--json", "--preset", preset])
            .args(["--check", "0"])
            .output()
            .unwrap()
    };
    let d = detect("auto");
    let json = String::from_utf8_lossy(&d.stdout);
    assert!(d.status.success(), "{json}");
    for field in [
        "\"bit_errors\":0",
        "\"preset\":\"auto\"",
        "\"level\":0",
        "\"patches\":70",
        "\"layers\":2",
        "\"repeats\":1",
    ] {
        assert!(json.contains(field), "{field} in {json}");
    }
    let d = detect("paper");
    let json = String::from_utf8_lossy(&d.stdout);
    assert!(d.status.success(), "{json}");
    assert!(json.contains("\"preset\":\"paper\",\"level\":null,\"patches\":70"));

    // Human output names the level; --no-progress silences the progress.
    let d = bin()
        .args(["detect", auto.to_str().unwrap(), "--key", "auto key"])
        .args(["--preset", "auto", "--progress", "--no-progress"])
        .output()
        .unwrap();
    assert_eq!(d.status.code(), Some(2), "the two flags conflict");
    let d = bin()
        .args(["detect", auto.to_str().unwrap(), "--key", "auto key"])
        .args(["--preset", "auto", "--no-progress", "--check", "0"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&d.stdout);
    // Raw mode: the bits unverified, exit 5, never "found" (issue 21).
    assert_eq!(d.status.code(), Some(5), "{text}");
    assert!(
        text.starts_with("raw mode (--check 0): 64 bits read, unverified"),
        "{text}"
    );
    assert!(
        text.contains("preset auto: read at level 0 (N = 70, κ = 2, repeats = 1)"),
        "{text}"
    );
    assert!(!String::from_utf8_lossy(&d.stderr).contains("detect:"));

    // The Cho baselines have no patches: refused with a usage error, nothing written.
    let cho = dir.join("cho.obj");
    let r = bin()
        .args(["embed", bunny().to_str().unwrap(), cho.to_str().unwrap()])
        .args(["--key", "k", "--preset", "auto", "--method", "cho-mean"])
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("--preset auto is for --method spectral"));
    assert!(!cho.exists());

    // inspect shows the automatic preset beside the paper preset's capacity.
    let r = bin()
        .args(["inspect", bunny().to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{text}");
    assert!(text.contains("bits (the paper preset)"), "{text}");
    assert!(
        text.contains(
            "auto preset level 0: N = 70, κ = 2, repeats = 1 for M = 64 bits (= the paper preset)"
        ),
        "{text}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn ctrl_c_cancels_an_embedding_with_exit_code_130_and_no_output() {
    use std::io::{BufRead, BufReader};
    let dir = std::env::temp_dir().join(format!("sm-cli-sigint-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // The bunny subdivided once (139k vertices): an embedding of many seconds.
    let (p, t) = common::load("bunny.obj");
    let (q, u) = spectralmark::eval::attacks::Attack::Subdivide.apply(&p, &t, 1);
    let mut text = String::new();
    for v in &q {
        text += &format!("v {} {} {}\n", v[0], v[1], v[2]);
    }
    for f in &u {
        text += &format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    let input = dir.join("big.obj");
    let output = dir.join("out.obj");
    std::fs::write(&input, text).unwrap();
    let mut child = bin()
        .args(["embed", input.to_str().unwrap(), output.to_str().unwrap()])
        .args(["--key", "k", "--progress"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    // The first report of the library: the handler is installed before the work starts.
    loop {
        let mut line = String::new();
        assert!(err.read_line(&mut line).unwrap() > 0, "no progress: {seen}");
        seen += &line;
        if line.starts_with("embed: ") {
            break;
        }
    }
    // SAFETY: a signal to our own child process.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    let st = child.wait().unwrap();
    assert_eq!(st.code(), Some(130), "{seen}{rest}");
    assert!(
        rest.contains("interrupted: nothing written"),
        "{seen}{rest}"
    );
    assert!(!output.exists(), "no output file after Ctrl-C");
    std::fs::remove_dir_all(&dir).ok();
}

/// A mesh no method can carry the default payload on: the error speaks of what the user
/// asked (the defaults), not of options of the last method tried, exits 4 and writes nothing.
#[test]
fn a_payload_the_defaults_cannot_carry_is_explained_in_the_users_terms() {
    let dir = std::env::temp_dir().join(format!("sm-cli-small-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (p, t) = common::ellipsoid(1.0, 0.7, 0.5, 10, 16);
    let mut obj = String::new();
    for q in &p {
        obj += &format!("v {} {} {}\n", q[0], q[1], q[2]);
    }
    for tr in &t {
        obj += &format!("f {} {} {}\n", tr[0] + 1, tr[1] + 1, tr[2] + 1);
    }
    let (input, output) = (dir.join("small.obj"), dir.join("small-marked.obj"));
    std::fs::write(&input, obj).unwrap();
    let out = bin()
        .args(["embed", input.to_str().unwrap(), output.to_str().unwrap()])
        .args(["--key", "k"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    println!("{err}");
    assert_eq!(out.status.code(), Some(4), "{err}");
    assert!(err.contains("by any method"), "{err}");
    assert!(err.contains("64-bit payload"), "{err}");
    assert!(!err.contains("--patches"), "{err}");
    assert!(!output.exists());
    std::fs::remove_dir_all(&dir).ok();
}

/// `embed --max-msdm2`: the MSDM2 the output reached is within the budget and the mark reads
/// back with the key alone; a budget no mark meets exits 4 (capacity) and writes nothing.
#[test]
fn embed_within_a_perceptual_budget_holds_it_or_refuses_it() {
    let dir = std::env::temp_dir().join(format!("sm-cli-msdm2-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let input = common::mesh_path("fandisk.obj");
    let (ok, refused) = (dir.join("within.obj"), dir.join("refused.obj"));
    let run = |out: &std::path::Path, budget: &str| {
        bin()
            .args(["embed", input.to_str().unwrap(), out.to_str().unwrap()])
            .args(["--key", "k", "--max-msdm2", budget])
            .output()
            .unwrap()
    };
    let r = run(&ok, "0.3");
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(0), "{err}");
    let reached: f64 = err
        .lines()
        .find_map(|l| l.strip_prefix("MSDM2 "))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no MSDM2 line: {err}"));
    assert!(reached > 0.0 && reached <= 0.3, "{reached}");
    let d = bin()
        .args(["detect", ok.to_str().unwrap(), "--key", "k"])
        .output()
        .unwrap();
    assert_eq!(d.status.code(), Some(0));
    let r = run(&refused, "0.01");
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(4), "{err}");
    assert!(err.contains("MSDM2 of 0.01"), "{err}");
    assert!(!refused.exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_text_payload_is_read_back_as_text_without_a_flag() {
    let dir = std::env::temp_dir().join(format!("sm-cli-text-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let src = common::mesh_path("rocker-arm.obj");
    let detect = |file: &std::path::Path| {
        let out = bin()
            .args(["detect", file.to_str().unwrap(), "--key", "text key"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0), "found");
        String::from_utf8(out.stdout).unwrap()
    };
    let (text, hex) = (dir.join("text.obj"), dir.join("hex.obj"));
    for (out, flag, payload) in [
        (&text, "--message", "car-0042"),
        (&hex, "--payload", "0123456789abcdef"),
    ] {
        let st = bin()
            .args(["embed", src.to_str().unwrap(), out.to_str().unwrap()])
            .args(["--key", "text key", flag, payload])
            .status()
            .unwrap();
        assert!(st.success());
    }
    // "car-0042" is 63 61 72 2d 30 30 34 32: the hex line and the text line.
    let read = detect(&text);
    assert!(read.contains("payload 6361722d30303432"), "{read}");
    assert!(read.contains("message \"car-0042\""), "{read}");
    // 01 23 45 ...: not printable, so no text line is made up.
    let read = detect(&hex);
    assert!(read.contains("payload 0123456789abcdef"), "{read}");
    assert!(!read.contains("message"), "{read}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_payload_over_64_bits_is_embedded_with_the_detect_command_that_reads_it() {
    let dir = std::env::temp_dir().join(format!("sm-cli-long-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (src, out) = (common::mesh_path("rocker-arm.obj"), dir.join("long.obj"));
    // 9 bytes, 72 bits: beyond the 64 that key-only detection's carrier counts hold.
    let embed = bin()
        .args(["embed", src.to_str().unwrap(), out.to_str().unwrap()])
        .args(["--key", "long key", "--message", "sym-alpha"])
        .output()
        .unwrap();
    assert!(embed.status.success());
    let said = String::from_utf8_lossy(&embed.stderr);
    assert!(
        said.contains("in 104 carriers") && said.contains("detect FILE --key KEY --bits 72"),
        "{said}"
    );
    let detect = |extra: &[&str]| {
        let r = bin()
            .args(["detect", out.to_str().unwrap(), "--key", "long key"])
            .args(extra)
            .output()
            .unwrap();
        (r.status.code(), String::from_utf8(r.stdout).unwrap())
    };
    let (code, text) = detect(&[]);
    assert_eq!(code, Some(5), "{text}");
    assert!(text.contains("--bits L"), "{text}");
    for extra in [
        &["--bits", "72"][..],
        &["--method", "surface-sync", "--bits", "72"],
    ] {
        let (code, text) = detect(extra);
        assert_eq!(code, Some(0), "{extra:?}: {text}");
        assert!(text.contains("message \"sym-alpha\""), "{extra:?}: {text}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// What `embed`'s robustness check should print for `input`, computed here through the
/// library: the defaults' embedding (which the CLI's output must equal), each mild edit, a
/// reading with the parameters used.
fn expected_robustness(input: &std::path::Path, output: &std::path::Path, key: &str) -> String {
    use spectralmark::eval::attacks;
    let read = |f: &std::path::Path| spectralmark::formats::read(f.to_str().unwrap()).unwrap();
    let (inp, out) = (read(input), read(output));
    let mesh = spectralmark::Mesh::new(&inp.positions, &inp.triangles).unwrap();
    let payload = (0..64)
        .map(|i| (0x5a17c0de2026beefu64 >> (63 - i)) & 1 == 1)
        .collect::<Vec<_>>();
    let rec = spectralmark::embed_recommended(&mesh, key.as_bytes(), &payload, &Default::default())
        .unwrap();
    assert_eq!(
        out.positions, rec.embedding.positions,
        "the CLI's output is the library's"
    );
    let (p, t, params) = (&out.positions, &inp.triangles, &rec.params);
    let mut carried = payload.clone();
    carried.extend(spectralmark::verdict::check_value(
        &payload,
        params.check_bits,
    ));
    carried.resize(params.bits, false);
    let same = |q: Vec<[f64; 3]>| (q, t.to_vec());
    let cells: Vec<String> = [
        ("noise 0.1 %", same(attacks::noise(p, 0.001, 1))),
        ("quantisation 9 bits", same(attacks::quantize(p, 9))),
        (
            "smoothing 5 it",
            same(attacks::smooth(p, t, attacks::SMOOTH_LAMBDA, 5)),
        ),
        ("noise 0.3 %", same(attacks::noise(p, 0.003, 1))),
        ("quantisation 8 bits", same(attacks::quantize(p, 8))),
        (
            "smoothing 10 it",
            same(attacks::smooth(p, t, attacks::SMOOTH_LAMBDA, 10)),
        ),
        ("simplification 50 %", attacks::simplify(p, t, 0.5)),
    ]
    .into_iter()
    .map(|(what, (q, t))| {
        let m = spectralmark::Mesh::new(&q, &t).unwrap();
        let d = spectralmark::detect(&m, key.as_bytes(), params).unwrap();
        let wrong = d.bits.iter().zip(&carried).filter(|(a, b)| a != b).count();
        let found = d.verdict == spectralmark::Verdict::Found && d.payload() == &payload[..];
        format!(
            "{what} {wrong}/{} bits wrong{}",
            params.bits,
            if found { "" } else { " (not found)" }
        )
    })
    .collect();
    format!(
        "mild: {}; at the levels users meet: {}",
        cells[..3].join(", "),
        cells[3..].join(", ")
    )
}

#[test]
fn embed_says_whether_its_output_survives_mild_edits() {
    let dir = std::env::temp_dir().join(format!("sm-cli-robust-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let embed = |input: &std::path::Path, out: &std::path::Path| {
        let r = bin()
            .args(["embed", input.to_str().unwrap(), out.to_str().unwrap()])
            .args(["--key", "robust key", "--payload", "5a17c0de2026beef"])
            .output()
            .unwrap();
        assert!(r.status.success());
        String::from_utf8(r.stderr).unwrap()
    };
    // The bunny (362 vertices per carrier), and the horse decimated to 4,123 vertices (43 per
    // carrier), which does not survive and is told what survives more.
    let (p, t) = common::load("horse.obj");
    let (q, u) = spectralmark::eval::attacks::simplify(&p, &t, 0.085);
    let coarse = dir.join("horse-4k.obj");
    std::fs::write(&coarse, spectralmark::eval::lowpoly::to_obj(&q, &u)).unwrap();
    for (input, warned) in [(common::mesh_path("bunny.obj"), None), (coarse, Some(true))] {
        let out = dir.join("out.obj");
        let said = embed(&input, &out);
        let line = expected_robustness(&input, &out, "robust key");
        assert!(
            said.contains(&format!("read with the key): {line}\n")),
            "{said}\n{line}"
        );
        let (mild, user) = line.split_once("; at the levels users meet: ").unwrap();
        let fails = mild.contains("(not found)");
        assert_eq!(
            said.contains("warning: the mark does not survive every mild edit above on this mesh"),
            fails,
            "{said}"
        );
        // An edit users meet that the mark does not survive is named, when the mild ones pass.
        for cell in user.split(", ").filter(|c| c.ends_with("(not found)")) {
            // "EDIT N/M bits wrong (not found)"
            let (edit, _) = cell
                .rsplit_once(" bits wrong")
                .unwrap()
                .0
                .rsplit_once(' ')
                .unwrap();
            let named = said
                .lines()
                .any(|l| l.starts_with("warning: ") && l.contains("but not ") && l.contains(edit));
            assert!(fails || named, "{edit}: {said}");
        }
        if let Some(w) = warned {
            assert_eq!(fails, w, "{said}");
            assert!(
                said.contains("a payload of at most 32 bits goes into 64 carriers"),
                "{said}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Issue 23 as a user meets it: a surface-sync mark, then a cropped copy of the file. Key-only
/// detection reads the whole copy in its own frame and the cropped one by the plan's search of
/// an open mesh; the named method finds the cropped one too, with its payload.
#[test]
fn a_surface_sync_mark_is_read_from_a_cropped_file() {
    let dir = std::env::temp_dir().join(format!("sm-cli-sync-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let input = common::mesh_path("bunny.obj");
    let marked = dir.join("marked.obj");
    let embed = bin()
        .args([
            "embed",
            input.to_str().unwrap(),
            marked.to_str().unwrap(),
            "--key",
            "crop key",
            "--payload",
            "0123456789abcdef",
            "--method",
            "surface-sync",
        ])
        .output()
        .unwrap();
    assert!(
        embed.status.success(),
        "{}",
        String::from_utf8_lossy(&embed.stderr)
    );
    let detect = |file: &std::path::Path, extra: &[&str]| {
        let mut args = vec!["detect", file.to_str().unwrap(), "--key", "crop key"];
        args.extend_from_slice(extra);
        bin().args(&args).output().unwrap()
    };
    let whole = detect(&marked, &[]);
    let text = String::from_utf8_lossy(&whole.stdout);
    assert!(whole.status.success(), "{text}");
    assert!(text.contains("method surface-sync") && text.contains("payload 0123456789abcdef"));
    // 30 % of the area cut away, written as a new file.
    let m = spectralmark::formats::read(marked.to_str().unwrap()).unwrap();
    let (q, u) =
        spectralmark::eval::attacks::Attack::Crop(0.3).apply(&m.positions, &m.triangles, 5);
    let cropped = dir.join("cropped.obj");
    let mut obj = String::new();
    for p in &q {
        obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for t in &u {
        obj += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    std::fs::write(&cropped, obj).unwrap();
    // Key only: the plan's search of an open mesh finds the 64-bit payload's mark.
    let key_only = detect(&cropped, &[]);
    let text = String::from_utf8_lossy(&key_only.stdout);
    assert!(key_only.status.success(), "{text}");
    assert!(text.contains("method surface-sync") && text.contains("payload 0123456789abcdef"));
    assert!(
        text.contains("each search reads up to 4 hypotheses"),
        "{text}"
    );
    let named = detect(&cropped, &["--method", "surface-sync"]);
    let text = String::from_utf8_lossy(&named.stdout);
    assert!(named.status.success(), "{text}");
    assert!(text.contains("payload 0123456789abcdef"), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}
