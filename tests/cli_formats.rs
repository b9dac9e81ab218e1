//! The CLI on every format: lossless rewrites, round trips, pictures and exit codes.
mod common;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

// The paper method in raw mode on 24 patches: fast, and the layout these file tests were written for.
const FAST: [&str; 4] = ["--patches", "24", "--check", "0"];

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spectralmark"))
        .args(args)
        .output()
        .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sm-fmt-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn embed_detect(input: &Path, output: &Path) {
    let e = run(&[
        &[
            "embed",
            s(input),
            s(output),
            "--key",
            "fmt",
            "--payload",
            "c0de",
        ][..],
        &FAST,
    ]
    .concat());
    assert!(
        e.status.success(),
        "embed {}: {}",
        s(input),
        String::from_utf8_lossy(&e.stderr)
    );
    let d = run(&[
        &["detect", s(output), "--key", "fmt", "--expect", "c0de"][..],
        &FAST,
    ]
    .concat());
    assert!(
        d.status.success(),
        "detect {}: {}",
        s(output),
        String::from_utf8_lossy(&d.stdout)
    );
    assert!(String::from_utf8_lossy(&d.stdout).contains("bit errors 0 / 16"));
}

fn spot() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    common::load("spot.obj")
}

#[test]
fn obj_with_everything_keeps_every_other_line() {
    let (p, t) = spot();
    let mut text = String::from("# comment\nmtllib m.mtl\no spot\n");
    for v in &p {
        text += &format!("v {} {} {}\n", v[0], v[1], v[2]);
    }
    text += "vt 0.5 0.5\nvn 0 0 1\ng body\nusemtl skin\ns 1\n";
    // Pair triangles into quads where two consecutive ones share an edge [a,b,c],[a,c,d].
    let mut i = 0;
    while i < t.len() {
        let (a, b) = (t[i], t.get(i + 1).copied());
        match b {
            Some(b) if b[0] == a[0] && b[1] == a[2] => {
                text += &format!(
                    "f {}/1/1 {}/1/1 {}/1/1 {}/1/1\n",
                    a[0] + 1,
                    a[1] + 1,
                    a[2] + 1,
                    b[2] + 1
                );
                i += 2;
            }
            _ => {
                text += &format!("f {}//1 {}//1 {}//1\n", a[0] + 1, a[1] + 1, a[2] + 1);
                i += 1;
            }
        }
    }
    let (input, output) = (tmp("rich.obj"), tmp("rich-out.obj"));
    std::fs::write(&input, &text).unwrap();
    embed_detect(&input, &output);
    let out = std::fs::read_to_string(&output).unwrap();
    let (a, b): (Vec<&str>, Vec<&str>) = (text.lines().collect(), out.lines().collect());
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        if !x.starts_with("v ") {
            assert_eq!(x, y);
        }
    }
}

/// A binary little-endian PLY with colours, a float quality per vertex and an extra element.
fn rich_ply(p: &[[f64; 3]], t: &[[u32; 3]]) -> Vec<u8> {
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\ncomment made by a test\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nproperty float quality\nelement face {}\nproperty list uchar int vertex_indices\nelement note 2\nproperty int value\nend_header\n",
        p.len(),
        t.len()
    )
    .into_bytes();
    for (i, v) in p.iter().enumerate() {
        for c in v {
            out.extend((*c as f32).to_le_bytes());
        }
        out.extend([(i % 251) as u8, 7, 200]);
        out.extend((i as f32 * 0.25).to_le_bytes());
    }
    for f in t {
        out.push(3);
        for &i in f {
            out.extend((i as i32).to_le_bytes());
        }
    }
    out.extend(41i32.to_le_bytes());
    out.extend((-5i32).to_le_bytes());
    out
}

#[test]
fn binary_ply_keeps_its_other_properties_and_elements() {
    let (p, t) = spot();
    let (input, output) = (tmp("rich.ply"), tmp("rich-out.ply"));
    let bytes = rich_ply(&p, &t);
    std::fs::write(&input, &bytes).unwrap();
    embed_detect(&input, &output);
    let out = std::fs::read(&output).unwrap();
    let split = |b: &[u8]| {
        let at = b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        (b[..at].to_vec(), b[at..].to_vec())
    };
    let ((h1, d1), (h2, d2)) = (split(&bytes), split(&out));
    assert_eq!(
        String::from_utf8_lossy(&h1),
        String::from_utf8_lossy(&h2),
        "header kept"
    );
    assert_eq!(d1.len(), d2.len());
    let stride = 12 + 3 + 4;
    let mut moved = 0;
    for i in 0..p.len() {
        let (a, b) = (
            &d1[i * stride..(i + 1) * stride],
            &d2[i * stride..(i + 1) * stride],
        );
        assert_eq!(a[12..], b[12..], "vertex {i}: colour and quality kept");
        moved += (a[..12] != b[..12]) as usize;
    }
    assert!(moved > p.len() / 4, "{moved} vertices moved");
    assert_eq!(
        d1[p.len() * stride..],
        d2[p.len() * stride..],
        "faces and the extra element kept"
    );
}

#[test]
fn every_format_round_trips() {
    let src = common::mesh_path("spot.obj");
    for ext in ["ply", "off", "stl"] {
        // Convert once (a plain file of that format), then embed and detect within it.
        let plain = tmp(&format!("spot.{ext}"));
        let out = tmp(&format!("spot-marked.{ext}"));
        let c = run(&[
            &[
                "embed",
                s(&src),
                s(&plain),
                "--key",
                "convert",
                "--payload",
                "0000",
            ][..],
            &FAST,
        ]
        .concat());
        assert!(
            c.status.success(),
            "{ext}: {}",
            String::from_utf8_lossy(&c.stderr)
        );
        embed_detect(&plain, &out);
    }
    // ASCII STL.
    let (p, t) = spot();
    let mut text = String::from("solid spot\n");
    for f in &t {
        text += "facet normal 0 0 0\n outer loop\n";
        for &i in f {
            let v = p[i as usize];
            text += &format!("  vertex {} {} {}\n", v[0] as f32, v[1] as f32, v[2] as f32);
        }
        text += " endloop\nendfacet\n";
    }
    text += "endsolid spot\n";
    let (input, output) = (tmp("ascii.stl"), tmp("ascii-out.stl"));
    std::fs::write(&input, text).unwrap();
    embed_detect(&input, &output);
    assert!(
        std::fs::read_to_string(&output)
            .unwrap()
            .starts_with("solid spot")
    );
}

#[test]
fn pictures_are_written_and_not_blank() {
    let src = common::mesh_path("spot.obj");
    let (out, seg, dist) = (tmp("pic.obj"), tmp("seg.ply"), tmp("dist.ply"));
    let e = run(&[
        &[
            "embed",
            s(&src),
            s(&out),
            "--key",
            "pic",
            "--payload",
            "beef",
            "--segmentation-out",
            s(&seg),
            "--distortion-out",
            s(&dist),
        ][..],
        &FAST,
    ]
    .concat());
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    for ply in [&seg, &dist] {
        assert!(
            std::fs::read_to_string(ply)
                .unwrap()
                .contains("property uchar red")
        );
        let png = ply.with_extension("png");
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        let px = &buf[..info.buffer_size()];
        let distinct: std::collections::HashSet<&[u8]> = px.chunks(3).collect();
        let covered = px.chunks(3).filter(|c| c != &[255, 255, 255]).count();
        assert!(
            distinct.len() > 50,
            "{}: {} colours",
            png.display(),
            distinct.len()
        );
        assert!(
            covered > px.len() / 3 / 10,
            "{}: the mesh covers {covered} pixels",
            png.display()
        );
    }
}

#[test]
fn errors_have_messages_and_exit_codes() {
    let src = common::mesh_path("spot.obj");
    let marked = tmp("codes.obj");
    let cases: Vec<(Vec<String>, i32, &str)> = vec![
        (
            vec![
                "embed".into(),
                "/no/such/file.obj".into(),
                s(&marked).into(),
                "--key".into(),
                "k".into(),
            ],
            3,
            "cannot read",
        ),
        (
            vec![
                "embed".into(),
                s(&src).into(),
                tmp("x.xyz").to_str().unwrap().into(),
                "--key".into(),
                "k".into(),
            ],
            2,
            "unsupported format",
        ),
        (
            vec![
                "detect".into(),
                "mesh.fbx".into(),
                "--key".into(),
                "k".into(),
            ],
            3,
            "unsupported format",
        ),
        (
            vec![
                "embed".into(),
                s(&src).into(),
                s(&marked).into(),
                "--key".into(),
                "k".into(),
                "--payload".into(),
                "0123456789abcdef0123".into(),
                "--method".into(),
                "spectral".into(),
            ],
            4,
            "can carry",
        ),
        (
            vec![
                "embed".into(),
                s(&src).into(),
                s(&marked).into(),
                "--key".into(),
                "k".into(),
                "--payload".into(),
                "xyz".into(),
            ],
            2,
            "not hex ('x' is not a hex digit; hex digits are 0-9 and a-f): for a text payload use --message",
        ),
        (vec!["embed".into()], 2, "Usage"),
    ];
    for (args, code, text) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = run(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(text), "{args:?}: {err}");
    }
    assert!(!marked.exists(), "no output on error");
    // Marked with one key: found with it, "no watermark" (exit 5) with another, and a wrong
    // --expect is exit 6.
    let e = run(&[
        &[
            "embed",
            s(&src),
            s(&marked),
            "--key",
            "right",
            "--payload",
            "a5a5",
        ][..],
        &FAST,
    ]
    .concat());
    assert!(e.status.success());
    let wrong = run(&[
        &["detect", s(&marked), "--key", "wrong", "--bits", "16"][..],
        &FAST,
    ]
    .concat());
    assert_eq!(
        wrong.status.code(),
        Some(5),
        "{}",
        String::from_utf8_lossy(&wrong.stdout)
    );
    // Raw mode: the bits are reported unverified, never "found".
    assert!(String::from_utf8_lossy(&wrong.stdout).contains("unverified"));
    let mismatch = run(&[
        &["detect", s(&marked), "--key", "right", "--expect", "a5a4"][..],
        &FAST,
    ]
    .concat());
    assert_eq!(mismatch.status.code(), Some(6));
    let msg = run(&[
        &[
            "embed",
            s(&src),
            s(&marked),
            "--key",
            "m",
            "--message",
            "hi",
        ][..],
        &FAST,
    ]
    .concat());
    assert!(msg.status.success());
    let read = run(&[
        &[
            "detect",
            s(&marked),
            "--key",
            "m",
            "--bits",
            "16",
            "--message",
        ][..],
        &FAST,
    ]
    .concat());
    assert!(
        String::from_utf8_lossy(&read.stdout).contains("message \"hi\""),
        "{}",
        String::from_utf8_lossy(&read.stdout)
    );
}
