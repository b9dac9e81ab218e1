//! Atomic output (formats::atomic_write): an in-place embedding that fails for any reason
//! (file-size limit, a signal while writing, a full file system) leaves the original
//! byte-identical (same SHA-256) and no temporary file behind; one that succeeds replaces it
//! whole and keeps its permissions.
mod common;
use sha2::{Digest, Sha256};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spectralmark"))
}

/// A fresh directory holding a copy of spot.obj (484 KB) as victim.obj.
fn victim(test: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("sm-atomic-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("victim.obj");
    std::fs::copy(common::mesh_path("spot.obj"), &file).unwrap();
    (dir, file)
}

fn sha256(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap();
    Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Everything in `dir` but `keep`.
fn strays(dir: &Path, keep: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p != keep)
        .map(|p| p.display().to_string())
        .collect()
}

/// `spectralmark embed FILE FILE` (in place), few patches for speed.
fn embed_in_place(file: &Path) -> Command {
    let mut c = bin();
    c.args(["embed", file.to_str().unwrap(), file.to_str().unwrap()])
        .args([
            "--key",
            "k",
            "--payload",
            "c0de",
            "--patches",
            "24",
            "--check",
            "0",
        ]);
    c
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn in_place_embedding_replaces_the_file_whole_and_keeps_its_permissions() {
    let (dir, file) = victim("ok");
    std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o640)).unwrap();
    let before = sha256(&file);
    let out = embed_in_place(&file).output().unwrap();
    assert!(out.status.success(), "{}", text(&out));
    assert_ne!(sha256(&file), before, "the file was marked");
    let mode = std::fs::metadata(&file).unwrap().permissions().mode() & 0o7777;
    assert_eq!(mode, 0o640, "permissions kept");
    assert_eq!(strays(&dir, &file), Vec::<String>::new());
    let d = bin()
        .args([
            "detect",
            file.to_str().unwrap(),
            "--key",
            "k",
            "--patches",
            "24",
            "--check",
            "0",
        ])
        .args(["--expect", "c0de"])
        .output()
        .unwrap();
    assert!(d.status.success(), "{}", text(&d));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn in_place_embedding_past_the_file_size_limit_leaves_the_original() {
    let (dir, file) = victim("fsize");
    let size = std::fs::metadata(&file).unwrap().len();
    let before = sha256(&file);
    let limit = 200_000u64;
    assert!(limit < size);
    let mut cmd = embed_in_place(&file);
    // SAFETY: only setrlimit, async-signal-safe, between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            let r = libc::rlimit {
                rlim_cur: limit as libc::rlim_t,
                rlim_max: limit as libc::rlim_t,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &r) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let out = cmd.output().unwrap();
    let msg = text(&out);
    // Not killed by SIGXFSZ: the write failed with EFBIG and the tool said so.
    assert_eq!(out.status.code(), Some(1), "{msg}");
    assert!(msg.contains("File too large"), "{msg}");
    let after = sha256(&file);
    println!("RLIMIT_FSIZE {limit} B < {size} B: sha256 before {before}, after {after}");
    assert_eq!(after, before, "the original is byte-identical");
    assert_eq!(
        strays(&dir, &file),
        Vec::<String>::new(),
        "no temporary file"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Starts a slowed-down in-place embedding, waits until its temporary file exists, sends
/// `sig`, and returns the exit status, the temporary file's name and the output.
fn interrupt_while_writing(
    file: &Path,
    sig: libc::c_int,
) -> (std::process::ExitStatus, String, String) {
    let dir = file.parent().unwrap();
    let mut child = embed_in_place(file)
        .env("SPECTRALMARK_TEST_WRITE_DELAY_MS", "250")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let tmp = loop {
        let found = strays(dir, file);
        if let Some(t) = found.into_iter().find(|p| p.contains(".sm-tmp-")) {
            break t;
        }
        if let Some(st) = child.try_wait().unwrap() {
            panic!("finished before it was interrupted: {st}");
        }
        assert!(t0.elapsed() < Duration::from_secs(300), "no temporary file");
        std::thread::sleep(Duration::from_millis(20));
    };
    // A chunk or two into the file.
    std::thread::sleep(Duration::from_millis(400));
    assert!(Path::new(&tmp).exists(), "still writing");
    // SAFETY: a signal to our own child process.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
    let out = child.wait_with_output().unwrap();
    (out.status, tmp, text(&out))
}

#[test]
fn a_signal_while_writing_leaves_the_original_and_no_temporary_file() {
    for (sig, name) in [(libc::SIGTERM, "SIGTERM"), (libc::SIGINT, "SIGINT")] {
        let (dir, file) = victim(name);
        let before = sha256(&file);
        let (status, tmp, msg) = interrupt_while_writing(&file, sig);
        if sig == libc::SIGINT {
            // Ctrl-C: the tool's own handler, exit code 130.
            assert_eq!(status.code(), Some(130), "{msg}");
        } else {
            // Cleaned up, then killed by the signal itself, as the parent expects.
            assert_eq!(status.signal(), Some(sig), "{status} {msg}");
        }
        let after = sha256(&file);
        println!("{name} while writing {tmp}: sha256 before {before}, after {after}");
        assert_eq!(after, before, "{name}: the original is byte-identical");
        assert_eq!(
            strays(&dir, &file),
            Vec::<String>::new(),
            "{name}: no temporary file"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}

#[test]
fn sigkill_while_writing_leaves_the_original_and_a_documented_temporary_file() {
    // SIGKILL cannot be caught: the original is intact all the same, and what may stay is
    // `.<name>.sm-tmp-<pid>-<n>` beside it (formats::atomic_write), safe to delete.
    let (dir, file) = victim("SIGKILL");
    let before = sha256(&file);
    let (status, tmp, msg) = interrupt_while_writing(&file, libc::SIGKILL);
    assert_eq!(status.signal(), Some(libc::SIGKILL), "{msg}");
    assert_eq!(sha256(&file), before);
    let left = strays(&dir, &file);
    assert_eq!(left, vec![tmp.clone()]);
    let name = Path::new(&tmp).file_name().unwrap().to_str().unwrap();
    assert!(name.starts_with(".victim.obj.sm-tmp-"), "{name}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Unmounts on drop.
struct Mount(PathBuf);

impl Drop for Mount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn in_place_embedding_on_a_full_file_system_leaves_the_original() {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        println!("skipped: not root, so no tmpfs can be mounted for a full file system");
        return;
    }
    let dir = std::env::temp_dir().join(format!("sm-atomic-full-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let src = common::mesh_path("spot.obj");
    let size = std::fs::metadata(&src).unwrap().len();
    // Room for the original and a quarter of a copy.
    let kib = (size + size / 4) / 1024;
    let st = Command::new("mount")
        .args(["-t", "tmpfs", "-o", &format!("size={kib}k"), "tmpfs"])
        .arg(&dir)
        .stderr(Stdio::piped())
        .output();
    match st {
        Ok(o) if o.status.success() => {}
        Ok(o) => {
            println!(
                "skipped: cannot mount a tmpfs here ({})",
                String::from_utf8_lossy(&o.stderr).trim()
            );
            return;
        }
        Err(e) => {
            println!("skipped: no mount command ({e})");
            return;
        }
    }
    let mount = Mount(dir.clone());
    let file = dir.join("victim.obj");
    std::fs::copy(&src, &file).unwrap();
    let before = sha256(&file);
    let out = embed_in_place(&file).output().unwrap();
    let msg = text(&out);
    assert_eq!(out.status.code(), Some(1), "{msg}");
    assert!(msg.contains("No space left on device"), "{msg}");
    let after = sha256(&file);
    println!("full tmpfs of {kib} KiB: sha256 before {before}, after {after}");
    assert_eq!(after, before, "the original is byte-identical");
    assert_eq!(
        strays(&dir, &file),
        Vec::<String>::new(),
        "no temporary file"
    );
    drop(mount);
    std::fs::remove_dir_all(&dir).ok();
}
