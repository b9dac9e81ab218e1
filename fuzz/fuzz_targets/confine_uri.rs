//! The URI confinement of external references (`formats::confine`, docs/security.md) on
//! arbitrary text, resolved in a fixed sandbox whose directory holds links inside and out:
//! whatever is accepted is a relative path of normal components, and resolves to a path inside
//! the sandbox's asset directory (never its sibling `outside/`, whose only file is a FIFO that
//! would block a run that opened it).
#![no_main]

use spectralmark::formats::confine;
use std::path::{Component, PathBuf};
use std::sync::OnceLock;

fn sandbox() -> &'static (PathBuf, PathBuf) {
    static S: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    S.get_or_init(|| {
        use std::os::unix::fs::symlink;
        let root = std::env::temp_dir().join(format!("sm-fuzz-confine-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let asset = root.join("asset");
        std::fs::create_dir_all(asset.join("sub/deeper")).unwrap();
        std::fs::create_dir_all(root.join("outside")).unwrap();
        std::fs::write(asset.join("mesh.bin"), b"inside").unwrap();
        std::fs::write(asset.join("sub/deeper/x.bin"), b"inside").unwrap();
        let fifo = std::ffi::CString::new(root.join("outside/data.bin").to_str().unwrap()).unwrap();
        unsafe { libc::mkfifo(fifo.as_ptr(), 0o644) };
        for (link, target) in [
            ("in", "mesh.bin"),
            ("sub/up", "../mesh.bin"),
            ("sub/deeper/up2", "../../sub"),
            ("out", "../outside/data.bin"),
            ("outdir", "../outside"),
            ("sub/climb", "../../outside"),
            ("parent", ".."),
            ("loop", "loop"),
            ("a", "b"),
            ("b", "a"),
        ] {
            symlink(target, asset.join(link)).unwrap();
        }
        symlink(root.join("outside/data.bin"), asset.join("abs")).unwrap();
        let canon = std::fs::canonicalize(&asset).unwrap();
        (asset, canon)
    })
}

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(uri) = std::str::from_utf8(data) else {
        return;
    };
    let (asset, canon) = sandbox();
    if let Ok(rel) = confine::relative_path(uri) {
        assert!(rel.components().all(|c| matches!(c, Component::Normal(_))), "{uri:?} -> {rel:?}");
        assert!(!rel.as_os_str().as_encoded_bytes().contains(&b'\\'), "{uri:?}");
        if let Ok(p) = confine::resolve(asset, &rel) {
            assert!(p.starts_with(canon), "{uri:?} -> {p:?}");
        }
        // Opening never blocks (the FIFO outside is never reached) and stays inside.
        if let Ok((p, _, _)) = confine::open(asset, uri) {
            assert!(p.starts_with(canon), "{uri:?} -> {p:?}");
        }
    } else {
        assert!(confine::open(asset, uri).is_err(), "{uri:?}");
    }
});
