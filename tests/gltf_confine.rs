//! glTF files from strangers (docs/security.md): a buffer or image URI that leaves the asset's
//! directory, in any form, is refused by `embed` and `detect` with exit code 3, no output, an
//! error that names the URI and nothing about what it points to, and without opening it. The
//! file outside is a FIFO with no writer: opening it would block, and the run would time out.
#![cfg(unix)]
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sm-confine-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// An octahedron (positions, then u16 indices) as one buffer.
fn octahedron_bin() -> Vec<u8> {
    let p: [[f32; 3]; 6] = [
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
    ];
    let t: [[u16; 3]; 8] = [
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    let mut b: Vec<u8> = p.iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
    b.extend(t.iter().flatten().flat_map(|i| i.to_le_bytes()));
    b
}

/// A .gltf whose buffer 0 has URI `buffer_uri` (JSON string contents, escapes as given) and,
/// when given, an image with URI `image_uri`.
fn gltf(buffer_uri: &str, byte_length: u64, image_uri: Option<&str>) -> String {
    let image = image_uri.map_or(String::new(), |u| {
        format!(",\"images\":[{{\"uri\":\"{u}\"}}]")
    });
    format!(
        "{{\"asset\":{{\"version\":\"2.0\"}},\"scenes\":[{{\"nodes\":[0]}}],\"nodes\":[{{\"mesh\":0}}],\
         \"meshes\":[{{\"primitives\":[{{\"attributes\":{{\"POSITION\":0}},\"indices\":1}}]}}],\
         \"accessors\":[{{\"bufferView\":0,\"componentType\":5126,\"count\":6,\"type\":\"VEC3\"}},\
         {{\"bufferView\":1,\"componentType\":5123,\"count\":24,\"type\":\"SCALAR\"}}],\
         \"bufferViews\":[{{\"buffer\":0,\"byteOffset\":0,\"byteLength\":72}},{{\"buffer\":0,\"byteOffset\":72,\"byteLength\":48}}],\
         \"buffers\":[{{\"byteLength\":{byte_length},\"uri\":\"{buffer_uri}\"}}]{image}}}"
    )
}

fn mkfifo(p: &Path) {
    let c = std::ffi::CString::new(p.as_os_str().as_encoded_bytes()).unwrap();
    assert_eq!(
        unsafe { libc::mkfifo(c.as_ptr(), 0o644) },
        0,
        "mkfifo {p:?}"
    );
}

/// Runs the CLI with a deadline: a run that opened the FIFO would never end.
fn run(args: &[&str]) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_spectralmark"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > Duration::from_secs(60) {
            child.kill().unwrap();
            let _ = child.wait();
            panic!("{args:?} did not end: it opened the FIFO outside the asset");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    let mut text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.push_str(&String::from_utf8_lossy(&out.stderr));
    (out.status.code(), text)
}

/// The layout each case runs in: `root/asset/scene.gltf` (with its own `mesh.bin`, a valid
/// file) and `root/outside/`, whose `data.bin` and `tex.png` are FIFOs (`fifo`) or regular files
/// of 835,968 bytes of text that must not show up anywhere.
struct Case {
    root: PathBuf,
    asset: PathBuf,
    outside: PathBuf,
}

const SECRET: &str = "SECRET-OUTSIDE-BYTES";
const SECRET_LEN: usize = 835_968;

impl Case {
    fn new(name: &str, fifo: bool) -> Case {
        let root = dir(name);
        let asset = root.join("asset");
        let outside = root.join("outside");
        std::fs::create_dir_all(&asset).unwrap();
        std::fs::create_dir_all(&outside).unwrap();
        std::fs::write(asset.join("mesh.bin"), octahedron_bin()).unwrap();
        for f in ["data.bin", "tex.png"] {
            if fifo {
                mkfifo(&outside.join(f));
            } else {
                let text = SECRET.repeat(SECRET_LEN / SECRET.len() + 1);
                std::fs::write(outside.join(f), &text.as_bytes()[..SECRET_LEN]).unwrap();
            }
        }
        Case {
            root,
            asset,
            outside,
        }
    }
}

/// One escape: the .gltf written with `buffer_uri` (or a good buffer and `image_uri`), `setup`
/// run in the asset's directory (links), then embed and detect refused as the module says.
fn refused(name: &str, buffer_uri: &str, image_uri: Option<&str>, shown: &str, setup: fn(&Case)) {
    for fifo in [true, false] {
        let c = Case::new(&format!("{name}-{fifo}"), fifo);
        setup(&c);
        let buffer_uri = buffer_uri.replace("OUTSIDE", c.outside.to_str().unwrap());
        let shown = shown.replace("OUTSIDE", c.outside.to_str().unwrap());
        let input = c.asset.join("scene.gltf");
        std::fs::write(&input, gltf(&buffer_uri, 120, image_uri)).unwrap();
        let output = c.root.join("marked.gltf");
        let i = input.to_str().unwrap();
        let o = output.to_str().unwrap();
        for args in [
            &["embed", i, o, "--key", "k", "--payload", "c0de"][..],
            &["detect", i, "--key", "k"][..],
        ] {
            let (code, text) = run(args);
            assert_eq!(code, Some(3), "{name} {args:?}: {text}");
            // The URI, as the JSON gives it, in quotes; the rule it breaks.
            assert!(text.contains(&format!("URI {shown} ")), "{name}: {text}");
            assert!(
                text.contains("asset's directory")
                    || text.contains("backslash")
                    || text.contains("symbolic link"),
                "{name}: {text}"
            );
            // Nothing about the file outside: neither its length, nor its content, nor its
            // resolved name (but for the absolute URI, which is that name).
            assert!(!text.contains(&SECRET_LEN.to_string()), "{name}: {text}");
            assert!(!text.contains(SECRET), "{name}: {text}");
            assert!(
                !text.contains("FIFO") && !text.contains("fifo"),
                "{name}: {text}"
            );
            if !buffer_uri.starts_with('/') {
                assert!(
                    !text.contains(c.outside.to_str().unwrap()),
                    "{name}: {text}"
                );
            }
            assert!(!output.exists(), "{name}: an output was written");
            assert!(
                !c.root.join("marked.bin").exists() && !c.root.join("data.bin").exists(),
                "{name}: a buffer was written"
            );
        }
        // The files outside are as they were (a FIFO still a FIFO, a file still its bytes).
        for f in ["data.bin", "tex.png"] {
            let m = std::fs::symlink_metadata(c.outside.join(f)).unwrap();
            if fifo {
                use std::os::unix::fs::FileTypeExt;
                assert!(m.file_type().is_fifo());
            } else {
                assert_eq!(m.len(), SECRET_LEN as u64);
            }
        }
        std::fs::remove_dir_all(&c.root).unwrap();
    }
}

fn nothing(_: &Case) {}

#[test]
fn relative_parent_is_refused() {
    refused(
        "dotdot",
        "../outside/data.bin",
        None,
        "\"../outside/data.bin\"",
        nothing,
    );
    // Deeper: down, then up more than down.
    refused(
        "dotdot2",
        "sub/../../outside/data.bin",
        None,
        "\"sub/../../outside/data.bin\"",
        nothing,
    );
}

#[test]
fn percent_encoded_parent_is_refused() {
    refused(
        "encoded",
        "..%2Foutside%2Fdata.bin",
        None,
        "\"..%2Foutside%2Fdata.bin\"",
        nothing,
    );
    refused(
        "encoded-dots",
        "%2e%2e/outside/data.bin",
        None,
        "\"%2e%2e/outside/data.bin\"",
        nothing,
    );
}

#[test]
fn absolute_is_refused() {
    refused(
        "absolute",
        "OUTSIDE/data.bin",
        None,
        "\"OUTSIDE/data.bin\"",
        nothing,
    );
    refused(
        "absolute-encoded",
        "%2Fetc%2Fpasswd",
        None,
        "\"%2Fetc%2Fpasswd\"",
        nothing,
    );
}

#[test]
fn backslash_and_drive_are_refused() {
    // In the JSON text `..\\outside\\data.bin`: the URI has backslashes.
    refused(
        "backslash",
        "..\\\\outside\\\\data.bin",
        None,
        "\"..\\\\outside\\\\data.bin\"",
        nothing,
    );
    refused(
        "drive",
        "C:/outside/data.bin",
        None,
        "\"C:/outside/data.bin\"",
        nothing,
    );
}

#[test]
fn symlink_out_is_refused() {
    // A link to the file outside, and a link to the directory outside.
    refused("link-file", "link.bin", None, "\"link.bin\"", |c| {
        std::os::unix::fs::symlink("../outside/data.bin", c.asset.join("link.bin")).unwrap();
    });
    refused("link-dir", "sub/data.bin", None, "\"sub/data.bin\"", |c| {
        std::os::unix::fs::symlink("../outside", c.asset.join("sub")).unwrap();
    });
    refused("link-abs", "abs.bin", None, "\"abs.bin\"", |c| {
        std::os::unix::fs::symlink(c.outside.join("data.bin"), c.asset.join("abs.bin")).unwrap();
    });
}

#[test]
fn image_uri_out_is_refused() {
    refused(
        "image",
        "mesh.bin",
        Some("../outside/tex.png"),
        "\"../outside/tex.png\"",
        nothing,
    );
    refused("image-link", "mesh.bin", Some("t.png"), "\"t.png\"", |c| {
        std::os::unix::fs::symlink("../outside/tex.png", c.asset.join("t.png")).unwrap();
    });
}

#[test]
fn inside_references_are_read() {
    // The same file through a link inside the directory, a sub-directory and an encoded name:
    // read and marked.
    let c = Case::new("inside", true);
    std::fs::create_dir_all(c.asset.join("my dir")).unwrap();
    std::fs::rename(c.asset.join("mesh.bin"), c.asset.join("my dir/mesh.bin")).unwrap();
    std::os::unix::fs::symlink("my dir/mesh.bin", c.asset.join("link.bin")).unwrap();
    for uri in ["my%20dir/mesh.bin", "./my%20dir/./mesh.bin", "link.bin"] {
        let input = c.asset.join("scene.gltf");
        std::fs::write(&input, gltf(uri, 120, Some("missing.png"))).unwrap();
        let (code, text) = run(&["detect", input.to_str().unwrap(), "--key", "k"]);
        // Read: an octahedron is too small to carry a mark (exit 4), never refused as input.
        assert_ne!(code, Some(3), "{uri}: {text}");
        assert!(!text.contains("URI"), "{uri}: {text}");
    }
    std::fs::remove_dir_all(&c.root).unwrap();
}

#[test]
fn declared_sizes_larger_than_the_file_are_refused() {
    let c = Case::new("sizes", true);
    let input = c.asset.join("scene.gltf");
    for (len, words) in [
        (
            121u64,
            "names a file shorter than the buffer's byteLength 121",
        ),
        (1u64 << 50, "the most a buffer may hold"),
    ] {
        std::fs::write(&input, gltf("mesh.bin", len, None)).unwrap();
        let (code, text) = run(&["detect", input.to_str().unwrap(), "--key", "k"]);
        assert_eq!(code, Some(3), "{text}");
        assert!(text.contains(words), "{text}");
        // The file's own length (120) is not told.
        assert!(!text.contains("120"), "{text}");
    }
    std::fs::remove_dir_all(&c.root).unwrap();
}
