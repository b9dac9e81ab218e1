//! External references of a mesh file (glTF buffer and image URIs), confined to the file's own
//! directory. A file from a stranger must not make the tool read, or copy into its output,
//! anything outside the asset (CWE-22): a reference resolves inside the directory of the file
//! that makes it, or it is refused before anything it names is opened, with an error that
//! names the reference and the rule it breaks, never what is at the place it points to (its
//! existence, length or content). There is no switch to turn this off.
//!
//! # The rules (docs/security.md)
//! A reference is a relative URI reference (RFC 3986 §4.2), percent-decoded once. Refused:
//! - a scheme (`file:`, `http:`, ...; `data:` is handled by the format before this);
//! - an absolute path (`/etc/passwd`, `//host/share`), also when percent-encoded (`%2Fetc`);
//! - a `..` segment, in any encoding (`../x`, `..%2Fx`, `%2e%2e/x`);
//! - a backslash (`..\x`, `C:\x`, encoded `%5C`): a separator on Windows;
//! - a drive letter (`C:`, `c%3A`) at its start;
//! - a NUL byte (`%00`), bad percent-encoding or text that is not UTF-8 once decoded;
//! - an empty reference (the directory itself).
//!
//! Then the path is resolved one component at a time from the directory (canonical), reading
//! each symbolic link found on the way (`readlink`, a link inside the directory) and checking
//! its target before anything it names is looked at: a target that is absolute, or whose `..`
//! climbs above the directory, is refused; so are more than 40 links. The file opened is the
//! resolved path, without following a link at its last component (`O_NOFOLLOW`, and
//! `O_NONBLOCK` so that a FIFO put there cannot block), and must be a regular file.
//!
//! What this does not defend against: a directory inside the asset replaced by a link between
//! the check and the open (the asset's directory is assumed not to change while it is read).

use std::collections::VecDeque;
use std::ffi::OsString;
use std::path::{Component, Path, PathBuf};

/// Why a reference is refused. Its text names no file: it is shown after the reference.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refused {
    Empty,
    Scheme,
    Absolute,
    Parent,
    Backslash,
    Drive,
    Nul,
    BadEncoding,
    LinkOutside,
    TooManyLinks,
    NotAFile,
}

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Refused::Empty => "is empty (it names the asset's directory itself)",
            Refused::Scheme => "has a scheme: only relative paths and data: URIs are read",
            Refused::Absolute => {
                "is an absolute path: references must stay inside the asset's directory"
            }
            Refused::Parent => {
                "has a '..' segment: references must stay inside the asset's directory"
            }
            Refused::Backslash => "has a backslash (a Windows path separator): use '/'",
            Refused::Drive => {
                "starts with a drive letter: references must stay inside the asset's directory"
            }
            Refused::Nul => "has a NUL byte",
            Refused::BadEncoding => "has bad percent-encoding or is not UTF-8 once decoded",
            Refused::LinkOutside => {
                "goes through a symbolic link that leaves the asset's directory"
            }
            Refused::TooManyLinks => "goes through more than 40 symbolic links",
            Refused::NotAFile => "does not name a regular file",
        })
    }
}

/// The reference as shown in an error: quoted, escaped, at most 200 characters.
pub fn shown(uri: &str) -> String {
    let mut s: String = uri.chars().take(200).collect();
    if s.len() < uri.len() {
        s.push('…');
    }
    format!("{s:?}")
}

/// `scheme:` at the start of a URI (RFC 3986: a letter, then letters, digits, `+-.`).
pub fn has_scheme(uri: &str) -> bool {
    let b = uri.as_bytes();
    let n = b
        .iter()
        .take_while(|c| c.is_ascii_alphanumeric() || b"+-.".contains(c))
        .count();
    n > 0 && b[0].is_ascii_alphabetic() && b.get(n) == Some(&b':')
}

fn percent_decode(uri: &str) -> Option<Vec<u8>> {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let h = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            if !h.bytes().all(|c| c.is_ascii_hexdigit()) {
                return None;
            }
            out.push(u8::from_str_radix(h, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    Some(out)
}

/// The relative path a reference names, checked by the rules above without touching the file
/// system: only normal components (`.` segments and empty segments dropped).
pub fn relative_path(uri: &str) -> Result<PathBuf, Refused> {
    if uri.is_empty() {
        return Err(Refused::Empty);
    }
    let raw_drive = |b: &[u8]| b.len() >= 2 && b[0].is_ascii_alphabetic() && b[1] == b':';
    if raw_drive(uri.as_bytes()) {
        return Err(Refused::Drive);
    }
    if has_scheme(uri) {
        return Err(Refused::Scheme);
    }
    let decoded = percent_decode(uri).ok_or(Refused::BadEncoding)?;
    let text = String::from_utf8(decoded).map_err(|_| Refused::BadEncoding)?;
    let b = text.as_bytes();
    if b.contains(&0) {
        return Err(Refused::Nul);
    }
    if b.contains(&b'\\') || uri.contains('\\') {
        return Err(Refused::Backslash);
    }
    if b[0] == b'/' {
        return Err(Refused::Absolute);
    }
    if raw_drive(b) {
        return Err(Refused::Drive);
    }
    let mut path = PathBuf::new();
    for seg in text.split('/') {
        match seg {
            "" | "." => {}
            ".." => return Err(Refused::Parent),
            s => path.push(s),
        }
    }
    // Only normal components can be left; checked again, as the path type sees them.
    if path.as_os_str().is_empty() {
        return Err(Refused::Empty);
    }
    if !path.components().all(|c| matches!(c, Component::Normal(_))) {
        return Err(Refused::Absolute);
    }
    Ok(path)
}

/// An error resolving or opening a reference: refused by a rule, or (inside the directory)
/// an I/O error of the asset's own file.
#[derive(Debug)]
pub enum Error {
    Refused(Refused),
    Io(std::io::Error),
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Error::Refused(r) => write!(f, "{r}"),
            Error::Io(e) => write!(f, "cannot be read ({})", io_words(e)),
        }
    }
}

/// An I/O error without the path the standard library may add: its kind's words.
fn io_words(e: &std::io::Error) -> String {
    match e.raw_os_error() {
        // The OS's own text ("No such file or directory (os error 2)") names no file.
        Some(_) => e.to_string(),
        None => e.kind().to_string(),
    }
}

impl From<Refused> for Error {
    fn from(r: Refused) -> Self {
        Error::Refused(r)
    }
}

/// Resolves `rel` (from [`relative_path`]) inside `dir`: every symbolic link on the way read
/// and its target checked before anything it names is looked at. The result is a path whose
/// every component is a real directory or file inside `dir` (canonical), or, from the first
/// component that does not exist, the remaining components as given.
pub fn resolve(dir: &Path, rel: &Path) -> Result<PathBuf, Error> {
    let root = std::fs::canonicalize(dir).map_err(Error::Io)?;
    let mut cur = root.clone();
    let mut pending: VecDeque<OsString> = VecDeque::new();
    for c in rel.components() {
        match c {
            Component::Normal(n) => pending.push_back(n.to_os_string()),
            Component::CurDir => {}
            Component::ParentDir => return Err(Refused::Parent.into()),
            Component::RootDir | Component::Prefix(_) => return Err(Refused::Absolute.into()),
        }
    }
    let mut links = 0;
    let mut missing = false;
    while let Some(n) = pending.pop_front() {
        if n == ".." {
            // Only from a link's target: `cur` is a real directory, so its parent is `..`.
            if cur == root {
                return Err(Refused::LinkOutside.into());
            }
            cur.pop();
            continue;
        }
        if n == "." {
            continue;
        }
        let next = cur.join(&n);
        if missing {
            cur = next;
            continue;
        }
        match std::fs::symlink_metadata(&next) {
            Ok(m) if m.file_type().is_symlink() => {
                links += 1;
                if links > 40 {
                    return Err(Refused::TooManyLinks.into());
                }
                let target = std::fs::read_link(&next).map_err(Error::Io)?;
                let mut parts = Vec::new();
                for c in target.components() {
                    match c {
                        Component::Normal(x) => parts.push(x.to_os_string()),
                        Component::CurDir => {}
                        Component::ParentDir => parts.push("..".into()),
                        Component::RootDir | Component::Prefix(_) => {
                            return Err(Refused::LinkOutside.into());
                        }
                    }
                }
                for p in parts.into_iter().rev() {
                    pending.push_front(p);
                }
            }
            Ok(_) => cur = next,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                missing = true;
                cur = next;
            }
            Err(e) => return Err(Error::Io(e)),
        }
        if !cur.starts_with(&root) {
            return Err(Refused::LinkOutside.into());
        }
    }
    Ok(cur)
}

/// A regular file inside `dir` named by `uri`, opened: the rules checked, links resolved
/// (see [`resolve`]), not following a link at the last component, not blocking on a FIFO.
/// Returns the resolved path, the open file and its length (read nothing yet).
pub fn open(dir: &Path, uri: &str) -> Result<(PathBuf, std::fs::File, u64), Error> {
    let rel = relative_path(uri)?;
    let path = resolve(dir, &rel)?;
    let meta = std::fs::symlink_metadata(&path).map_err(Error::Io)?;
    if !meta.file_type().is_file() {
        return Err(Refused::NotAFile.into());
    }
    let mut o = std::fs::OpenOptions::new();
    o.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        o.custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK);
    }
    let f = o.open(&path).map_err(Error::Io)?;
    let meta = f.metadata().map_err(Error::Io)?;
    if !meta.is_file() {
        return Err(Refused::NotAFile.into());
    }
    Ok((path, f, meta.len()))
}

/// Checks a reference that is not opened (a glTF image the tool does not read): the same rules
/// and, with a directory, the same link resolution. A file that does not exist is no error.
pub fn check(dir: Option<&Path>, uri: &str) -> Result<(), Error> {
    let rel = relative_path(uri)?;
    if let Some(dir) = dir {
        match resolve(dir, &rel) {
            Ok(_) => {}
            Err(Error::Io(e)) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lexical_rules() {
        for (uri, why) in [
            ("", Refused::Empty),
            (".", Refused::Empty),
            ("../x.bin", Refused::Parent),
            ("a/../../x.bin", Refused::Parent),
            ("a/..", Refused::Parent),
            ("..%2Fx.bin", Refused::Parent),
            ("%2e%2e/x.bin", Refused::Parent),
            ("%2E%2E%2Fx.bin", Refused::Parent),
            ("/etc/passwd", Refused::Absolute),
            ("//host/share/x", Refused::Absolute),
            ("%2Fetc%2Fpasswd", Refused::Absolute),
            ("..\\x.bin", Refused::Backslash),
            ("a%5C..%5Cx", Refused::Backslash),
            ("C:/x.bin", Refused::Drive),
            ("C:x.bin", Refused::Drive),
            ("c%3A/x.bin", Refused::Drive),
            ("file:///etc/passwd", Refused::Scheme),
            ("http://example.com/x.bin", Refused::Scheme),
            ("x%00.bin", Refused::Nul),
            ("x%zz.bin", Refused::BadEncoding),
            ("x%2", Refused::BadEncoding),
            ("x%ff.bin", Refused::BadEncoding),
            ("x%+1.bin", Refused::BadEncoding),
        ] {
            assert_eq!(relative_path(uri), Err(why), "{uri}");
        }
        assert_eq!(relative_path("mesh.bin").unwrap(), Path::new("mesh.bin"));
        assert_eq!(
            relative_path("./sub//a%20b.bin").unwrap(),
            Path::new("sub/a b.bin")
        );
        // Encoded once: "%252e%252e" is the file literally named "%2e%2e".
        assert_eq!(relative_path("%252e%252e").unwrap(), Path::new("%2e%2e"));
        assert_eq!(relative_path("...").unwrap(), Path::new("..."));
    }

    #[cfg(unix)]
    #[test]
    fn links_resolved_inside_only() {
        use std::os::unix::fs::symlink;
        let d = std::env::temp_dir().join(format!("sm-confine-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        let asset = d.join("asset");
        std::fs::create_dir_all(asset.join("sub")).unwrap();
        std::fs::create_dir_all(d.join("outside")).unwrap();
        std::fs::write(asset.join("sub/real.bin"), b"abcd").unwrap();
        std::fs::write(d.join("outside/secret.bin"), b"secret").unwrap();
        symlink("sub/real.bin", asset.join("in.bin")).unwrap();
        symlink("../sub/real.bin", asset.join("sub/up.bin")).unwrap();
        symlink("sub", asset.join("dir")).unwrap();
        symlink("../outside/secret.bin", asset.join("out.bin")).unwrap();
        symlink(d.join("outside/secret.bin"), asset.join("abs.bin")).unwrap();
        symlink("..", asset.join("parent")).unwrap();
        symlink("loop", asset.join("loop")).unwrap();
        symlink("../outside/nothing", asset.join("dangling-out.bin")).unwrap();
        let real = std::fs::canonicalize(asset.join("sub/real.bin")).unwrap();
        for ok in ["in.bin", "sub/up.bin", "dir/real.bin", "dir/up.bin"] {
            let (p, _, len) = open(&asset, ok).unwrap();
            assert_eq!((p, len), (real.clone(), 4), "{ok}");
        }
        for (bad, why) in [
            ("out.bin", Refused::LinkOutside),
            ("abs.bin", Refused::LinkOutside),
            ("parent/outside/secret.bin", Refused::LinkOutside),
            ("dangling-out.bin", Refused::LinkOutside),
            ("loop", Refused::TooManyLinks),
            ("sub", Refused::NotAFile),
        ] {
            match open(&asset, bad) {
                Err(Error::Refused(r)) => assert_eq!(r, why, "{bad}"),
                other => panic!("{bad}: {other:?}"),
            }
        }
        // An image reference that does not exist is no error; one that leaves is.
        assert!(check(Some(&asset), "missing.png").is_ok());
        assert!(matches!(
            check(Some(&asset), "dangling-out.bin"),
            Err(Error::Refused(Refused::LinkOutside))
        ));
        std::fs::remove_dir_all(&d).unwrap();
    }
}
