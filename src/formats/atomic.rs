//! Atomic replacement of output files: every file the tool writes goes through
//! [`atomic_write`].
//!
//! The bytes go to a temporary file in the target's directory, named
//! `.<name>.sm-tmp-<pid>-<n>` (`<name>` the target's file name, cut to 200 bytes; `<pid>` the
//! writing process; `<n>` a counter within it), created exclusively with mode 0600. It is
//! flushed and fsynced, given the permissions (and, where allowed, the owner and group) of the
//! file it replaces, renamed over the target only when complete, and the directory is fsynced.
//! The target is therefore either its old bytes or the complete new ones, never a part: an
//! error (including `EFBIG` under `RLIMIT_FSIZE` and `ENOSPC` on a full disk) or a panic
//! removes the temporary file and leaves the original byte-identical. Writing in place (the
//! output is the input) is safe.
//!
//! Signals: [`install_signal_cleanup`] (the CLI calls it first thing) makes SIGINT, SIGTERM
//! and SIGHUP remove the temporary files being written before the process dies of the
//! signal, and ignores SIGXFSZ, so that exceeding `RLIMIT_FSIZE` makes `write` fail with
//! `EFBIG` (and the error path clean up) instead of killing the process. SIGKILL cannot be
//! caught: after one the original is still intact, but a `.<name>.sm-tmp-<pid>-<n>` file may
//! stay beside it, safe to delete.
//!
//! A target that is not a regular file (a device such as /dev/null, a FIFO) is written to
//! directly, since there is nothing to replace; a directory is refused by the rename. A
//! replaced file gets a new inode: other hard links to it keep the old contents.
//!
//! Test hook: when `SPECTRALMARK_TEST_WRITE_DELAY_MS` is set, writes go out in 64 KiB
//! chunks with that many milliseconds of sleep between them, so that a test can interrupt a
//! write half-way. Unset, nothing changes.

use std::ffi::{CString, c_char};
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicUsize, Ordering};
use std::time::Duration;

/// The marker in every temporary file name: `.<name>` + `TEMP_MARKER` + `<pid>-<n>`.
pub const TEMP_MARKER: &str = ".sm-tmp-";

/// Writes a file atomically: `write` fills a buffered writer whose bytes land in a temporary
/// file beside `path`, which replaces `path` by a rename only once `write` returned `Ok` and
/// the data is on disk (see the module documentation). On any error nothing at `path`
/// changes and the temporary file is removed. A symbolic link at `path` is followed: the
/// file it points to is replaced, the link kept.
pub fn atomic_write<T>(
    path: impl AsRef<Path>,
    write: impl FnOnce(&mut dyn Write) -> io::Result<T>,
) -> io::Result<T> {
    let path = path.as_ref();
    let target = match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(path)?,
        _ => path.to_path_buf(),
    };
    let name = target
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "not a file name"))?;
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let old = std::fs::metadata(&target).ok();
    if let Some(m) = &old {
        if !m.is_file() && !m.is_dir() {
            // A device, FIFO or socket (/dev/null, a pipe): nothing to replace, and renaming
            // over it would put a regular file in its place. Written to directly.
            let file = OpenOptions::new().write(true).open(&target)?;
            let mut out = BufWriter::with_capacity(CHUNK, Paced::new(&file));
            let value = write(&mut out)?;
            out.flush()?;
            return Ok(value);
        }
    }
    let old = old.filter(|m| m.is_file());

    let mut tmp_name = b".".to_vec();
    let name = name.as_bytes();
    tmp_name.extend_from_slice(&name[..name.len().min(200)]);
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    tmp_name.extend_from_slice(
        format!(
            "{TEMP_MARKER}{}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        )
        .as_bytes(),
    );
    let tmp = dir.join(std::ffi::OsStr::from_bytes(&tmp_name));

    // Registered before it exists, so that a signal at any moment finds it.
    let mut guard = TempGuard::new(&tmp);
    let file = OpenOptions::new()
        .write(true)
        .create_new(true)
        // Private while incomplete; given its final permissions before the rename.
        .mode(if old.is_some() { 0o600 } else { 0o666 })
        .open(&tmp)?;
    guard.armed = true;
    let mut out = BufWriter::with_capacity(CHUNK, Paced::new(&file));
    let value = write(&mut out)?;
    out.flush()?;
    drop(out);
    if let Some(m) = &old {
        // Owner and group first (chown may clear set-id bits), then the exact mode. Only
        // root, or an owner changing to one of its groups, may chown: best effort.
        let _ = std::os::unix::fs::fchown(&file, Some(m.uid()), Some(m.gid()));
        file.set_permissions(m.permissions())?;
    }
    file.sync_all()?;
    drop(file);
    std::fs::rename(&tmp, &target)?;
    guard.armed = false;
    drop(guard);
    // The rename is durable once the directory is; some file systems refuse to sync one.
    if let Ok(d) = File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(value)
}

/// `atomic_write` of a whole buffer.
pub fn atomic_write_bytes(path: impl AsRef<Path>, bytes: &[u8]) -> io::Result<()> {
    atomic_write(path, |w| w.write_all(bytes))
}

/// Size of the writes to the temporary file (and of the test hook's chunks).
const CHUNK: usize = 64 * 1024;

/// The file, or with `SPECTRALMARK_TEST_WRITE_DELAY_MS` set a writer that sleeps between
/// chunks.
struct Paced<'a> {
    file: &'a File,
    delay: Option<Duration>,
}

impl<'a> Paced<'a> {
    fn new(file: &'a File) -> Paced<'a> {
        let delay = std::env::var("SPECTRALMARK_TEST_WRITE_DELAY_MS")
            .ok()
            .and_then(|v| v.parse().ok())
            .map(Duration::from_millis);
        Paced { file, delay }
    }
}

impl Write for Paced<'_> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self.delay {
            None => self.file.write(buf),
            Some(d) => {
                let n = self.file.write(&buf[..buf.len().min(CHUNK)])?;
                std::thread::sleep(d);
                Ok(n)
            }
        }
    }
    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

/// Temporary files being written, as C strings (from `CString::into_raw`) for `unlink` in a
/// signal handler; at most 32 at once (beyond, a file is still written atomically, but a
/// signal leaves its temporary file).
const SLOTS: usize = 32;
static IN_FLIGHT: [AtomicPtr<c_char>; SLOTS] =
    [const { AtomicPtr::new(std::ptr::null_mut()) }; SLOTS];
/// Set by the signal cleanup before it reads a slot. A path taken out of its slot is freed
/// only while this is unset: with sequentially consistent order, a cleanup that starts after
/// that check sees the slot empty, so no handler ever reads freed memory (once it is set,
/// the process is about to end and the few bytes are left).
static CLEANING: AtomicBool = AtomicBool::new(false);

/// Registers a temporary path for signal cleanup; on drop removes the file unless it was
/// renamed (error or panic paths), and unregisters it.
struct TempGuard {
    path: PathBuf,
    slot: Option<usize>,
    /// Created by us and not renamed yet.
    armed: bool,
}

impl TempGuard {
    fn new(path: &Path) -> TempGuard {
        let slot = CString::new(path.as_os_str().as_bytes())
            .ok()
            .and_then(|c| {
                let p = c.into_raw();
                let slot = (0..SLOTS).find(|&i| {
                    IN_FLIGHT[i]
                        .compare_exchange(
                            std::ptr::null_mut(),
                            p,
                            Ordering::SeqCst,
                            Ordering::SeqCst,
                        )
                        .is_ok()
                });
                if slot.is_none() {
                    // SAFETY: `p` came from into_raw above and was never shared.
                    drop(unsafe { CString::from_raw(p) });
                }
                slot
            });
        TempGuard {
            path: path.to_path_buf(),
            slot,
            armed: false,
        }
    }
}

impl Drop for TempGuard {
    fn drop(&mut self) {
        if self.armed {
            let _ = std::fs::remove_file(&self.path);
        }
        if let Some(i) = self.slot.take() {
            let p = IN_FLIGHT[i].swap(std::ptr::null_mut(), Ordering::SeqCst);
            if !p.is_null() && !CLEANING.load(Ordering::SeqCst) {
                // SAFETY: from into_raw in `new`, out of its slot, and no cleanup is reading.
                drop(unsafe { CString::from_raw(p) });
            }
        }
    }
}

/// Removes every temporary file being written by `atomic_write` in this process.
/// Async-signal-safe (atomic loads and `unlink` only): for a signal handler of the
/// application's own that then ends the process (after a call, the library no longer frees
/// the few bytes of each path it registers). Returns how many paths were registered.
pub fn remove_in_flight_temp_files() -> usize {
    CLEANING.store(true, Ordering::SeqCst);
    let mut n = 0;
    for slot in &IN_FLIGHT {
        let p = slot.load(Ordering::SeqCst);
        if !p.is_null() {
            // SAFETY: a NUL-terminated string from TempGuard::new, not freed once CLEANING is set.
            unsafe { libc::unlink(p) };
            n += 1;
        }
    }
    n
}

/// Whether `atomic_write` is writing a file right now (in any thread). Async-signal-safe.
pub fn writing() -> bool {
    IN_FLIGHT
        .iter()
        .any(|s| !s.load(Ordering::SeqCst).is_null())
}

extern "C" fn on_fatal_signal(sig: libc::c_int) {
    remove_in_flight_temp_files();
    // SAFETY: signal and raise are async-signal-safe; with the default disposition restored
    // the raised signal, blocked while this handler runs, ends the process once it returns,
    // so the parent sees the usual "killed by signal" status.
    unsafe {
        libc::signal(sig, libc::SIG_DFL);
        libc::raise(sig);
    }
}

/// For a program that writes with `atomic_write` (the CLI calls it before anything else):
/// SIGINT, SIGTERM and SIGHUP remove the temporary files being written, then end the process
/// as the signal would have; SIGXFSZ is ignored, so that a write past `RLIMIT_FSIZE` fails
/// with `EFBIG` and the error path cleans up. A program may later install its own SIGINT
/// handler, which should call [`remove_in_flight_temp_files`] before it exits.
pub fn install_signal_cleanup() {
    let handler: extern "C" fn(libc::c_int) = on_fatal_signal;
    // SAFETY: the handler is async-signal-safe (see above).
    unsafe {
        for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::signal(sig, handler as libc::sighandler_t);
        }
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    /// The tests of this module one at a time: `writing()` sees every thread's writes, so a
    /// test asserting that none is in flight must not overlap another test's write.
    fn serial() -> std::sync::MutexGuard<'static, ()> {
        static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
        SERIAL.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("sm-atomic-unit-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn entries(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_failed_or_panicking_write_leaves_the_target_and_no_temporary_file() {
        let _serial = serial();
        let d = dir("fail");
        let target = d.join("out.txt");
        std::fs::write(&target, b"old").unwrap();
        let e = atomic_write(&target, |w| {
            w.write_all(&[b'x'; 3 * CHUNK])?;
            Err::<(), _>(io::Error::other("stop"))
        })
        .unwrap_err();
        assert_eq!(e.to_string(), "stop");
        assert_eq!(std::fs::read(&target).unwrap(), b"old");
        assert_eq!(entries(&d), ["out.txt"]);
        let r = std::panic::catch_unwind(|| {
            atomic_write(&target, |w| -> io::Result<()> {
                w.write_all(b"new")?;
                panic!("boom")
            })
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&target).unwrap(), b"old");
        assert_eq!(entries(&d), ["out.txt"]);
        assert!(!writing());
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn a_replaced_file_keeps_its_mode_a_new_one_gets_the_usual_and_links_are_followed() {
        let _serial = serial();
        let d = dir("mode");
        let target = d.join("out.txt");
        std::fs::write(&target, b"old").unwrap();
        std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o604)).unwrap();
        atomic_write_bytes(&target, b"new").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o7777;
        assert_eq!(mode(&target), 0o604);
        // A new file: 0666 less the umask, as std::fs::write would create it.
        let fresh = d.join("fresh.txt");
        atomic_write_bytes(&fresh, b"1").unwrap();
        let plain = d.join("plain.txt");
        std::fs::write(&plain, b"1").unwrap();
        assert_eq!(mode(&fresh), mode(&plain));
        // Through a symbolic link: the file it names is replaced, the link stays a link.
        let link = d.join("link.txt");
        std::os::unix::fs::symlink("out.txt", &link).unwrap();
        atomic_write_bytes(&link, b"via link").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read(&target).unwrap(), b"via link");
        // A relative path in the current directory's terms works too (parent "").
        assert_eq!(
            entries(&d),
            ["fresh.txt", "link.txt", "out.txt", "plain.txt"]
        );
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn a_device_is_written_to_not_replaced() {
        let _serial = serial();
        atomic_write_bytes("/dev/null", b"discarded").unwrap();
        let m = std::fs::metadata("/dev/null").unwrap();
        use std::os::unix::fs::FileTypeExt;
        assert!(m.file_type().is_char_device());
    }

    #[test]
    fn the_temporary_file_sits_beside_the_target_under_the_documented_name() {
        let _serial = serial();
        let d = dir("name");
        let target = d.join("mesh.obj");
        let seen = atomic_write(&target, |_| Ok(entries(&d))).unwrap();
        assert_eq!(seen.len(), 1);
        let prefix = format!(".mesh.obj{TEMP_MARKER}{}-", std::process::id());
        assert!(seen[0].starts_with(&prefix), "{seen:?}");
        assert_eq!(entries(&d), ["mesh.obj"]);
        // A long name is cut so that the temporary name stays within NAME_MAX.
        let long = d.join(format!("{}.obj", "n".repeat(250)));
        atomic_write_bytes(&long, b"x").unwrap();
        assert_eq!(std::fs::read(&long).unwrap(), b"x");
        std::fs::remove_dir_all(&d).ok();
    }
}
