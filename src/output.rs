//! Writing outputs safely: every file windcap writes goes to a temporary name in the same
//! folder and is renamed into place only when it is complete, so an interrupted run leaves
//! either the previous file or none, never a half-written one.
//!
//! Start with [`write_atomic`]; [`write_json`] and [`create_dir`] are one-line helpers over it.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Creates `dir` and its parents, with an error naming the folder.
pub fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, "create the folder", e))
}

/// Writes `bytes` as `path` (atomically, its folder made) unless the file there already holds
/// them: a re-run leaves what it would write again as it is.
pub fn write_unless_same(path: &Path, bytes: &[u8]) -> Result<()> {
    if std::fs::read(path).ok().as_deref() == Some(bytes) {
        return Ok(());
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        create_dir(dir)?;
    }
    write_atomic(path, |w| w.write_all(bytes))
}

/// Writes `path` through `fill`, atomically: the bytes go to a temporary file in the same
/// folder, which is flushed, synced and put in place only when `fill` succeeded.
///
/// On Linux the temporary file has no name at all (`O_TMPFILE`) until it is complete, so a
/// process killed at any moment (SIGKILL, a full disk) leaves nothing behind: the file is
/// linked in under its own name when it is new, or under a hidden temporary name renamed over
/// the old one. Where the file system cannot do that, a named temporary file
/// (`.windcap-*.partial`) is written and renamed instead.
pub fn write_atomic(path: &Path, fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    #[cfg(target_os = "linux")]
    if let Some(file) = unnamed::create(dir) {
        let file = file.map_err(|e| write_error(path, "create a temporary file beside", e))?;
        fill_and_sync(&file, path, fill)?;
        return unnamed::link(&file, dir, path);
    }
    let mut builder = tempfile::Builder::new();
    builder.prefix(".windcap-").suffix(".partial");
    // A temporary file is private by default; the output is an ordinary file others may read.
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o644));
    let tmp = builder.tempfile_in(dir).map_err(|e| write_error(path, "create a temporary file beside", e))?;
    fill_and_sync(tmp.as_file(), path, fill)?;
    tmp.persist(path).map_err(|e| Error::io(path, "rename into place", e.error))?;
    Ok(())
}

fn fill_and_sync(
    file: &std::fs::File,
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let mut w = BufWriter::new(file);
    fill(&mut w).map_err(|e| write_error(path, "write", e))?;
    w.flush().map_err(|e| write_error(path, "write", e))?;
    drop(w);
    file.sync_all().map_err(|e| write_error(path, "write", e))
}

/// An I/O error writing `path`, saying so plainly when the disk (or the file-size limit) is full.
fn write_error(path: &Path, action: &str, e: std::io::Error) -> Error {
    match e.raw_os_error() {
        #[cfg(unix)]
        Some(libc::ENOSPC) | Some(libc::EDQUOT) | Some(libc::EFBIG) => Error::io(
            path,
            &format!(
                "{action} (the disk is full, or a quota or file-size limit is reached; nothing was left in its place)"
            ),
            e,
        ),
        _ => Error::io(path, action, e),
    }
}

#[cfg(target_os = "linux")]
mod unnamed {
    use std::ffi::CString;
    use std::fs::{File, OpenOptions};
    use std::os::fd::AsRawFd;
    use std::os::unix::ffi::OsStrExt;
    use std::os::unix::fs::OpenOptionsExt;
    use std::path::Path;

    use crate::error::{Error, Result};

    /// An unnamed file in `dir`; `None` where the file system does not offer them.
    pub fn create(dir: &Path) -> Option<std::io::Result<File>> {
        let file = OpenOptions::new().write(true).mode(0o644).custom_flags(libc::O_TMPFILE).open(dir);
        match file {
            Err(e) if matches!(e.raw_os_error(), Some(libc::EOPNOTSUPP) | Some(libc::EISDIR) | Some(libc::EINVAL)) => {
                None
            }
            other => Some(other),
        }
    }

    fn linkat(file: &File, to: &Path) -> std::io::Result<()> {
        let from = CString::new(format!("/proc/self/fd/{}", file.as_raw_fd())).expect("no NUL in a number");
        let to = CString::new(to.as_os_str().as_bytes()).map_err(std::io::Error::other)?;
        // SAFETY: both are valid NUL-terminated paths; AT_FDCWD resolves them as given.
        let r = unsafe {
            libc::linkat(libc::AT_FDCWD, from.as_ptr(), libc::AT_FDCWD, to.as_ptr(), libc::AT_SYMLINK_FOLLOW)
        };
        if r == 0 { Ok(()) } else { Err(std::io::Error::last_os_error()) }
    }

    /// Gives the complete unnamed `file` the name `path` (in `dir`).
    pub fn link(file: &File, dir: &Path, path: &Path) -> Result<()> {
        match linkat(file, path) {
            Ok(()) => return Ok(()),
            Err(e) if e.raw_os_error() == Some(libc::EEXIST) => {}
            Err(e) => return Err(Error::io(path, "link into place", e)),
        }
        // The file exists: link under a fresh hidden name, then rename over it.
        for attempt in 0..100u32 {
            let name = format!(".windcap-{}-{attempt}.partial", std::process::id());
            let tmp = dir.join(name);
            match linkat(file, &tmp) {
                Ok(()) => {
                    std::fs::rename(&tmp, path).map_err(|e| {
                        let _ = std::fs::remove_file(&tmp);
                        Error::io(path, "rename into place", e)
                    })?;
                    super::remove_stale(dir);
                    return Ok(());
                }
                Err(e) if e.raw_os_error() == Some(libc::EEXIST) => continue,
                Err(e) => return Err(Error::io(path, "link into place", e)),
            }
        }
        Err(Error::io(path, "link into place", std::io::Error::from(std::io::ErrorKind::AlreadyExists)))
    }
}

/// Removes the hidden names (`.windcap-PID-N.partial`) that a windcap process killed between
/// linking and renaming left in `dir`: only those of processes no longer running.
#[cfg(target_os = "linux")]
fn remove_stale(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(|n| n.strip_prefix(".windcap-")?.split('-').next()?.parse::<i32>().ok())
        else {
            continue;
        };
        // SAFETY: signal 0 sends nothing; it only asks whether the process exists.
        let gone =
            unsafe { libc::kill(pid, 0) } == -1 && std::io::Error::last_os_error().raw_os_error() == Some(libc::ESRCH);
        if gone && pid != std::process::id() as i32 && name.to_string_lossy().ends_with(".partial") {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// Writes `value` as JSON with a trailing newline, atomically: an object's fields and an
/// array's objects and arrays each on a line of their own, indented, and arrays of plain values
/// (numbers, strings) on one line, as a person reads them and a diff shows them.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    // Serialised first, so that a failing write reports the file system's own error.
    let mut bytes = Vec::new();
    let mut serializer = serde_json::Serializer::with_formatter(&mut bytes, crate::json_layout::Layout::default());
    value
        .serialize(&mut serializer)
        .map_err(|e| Error::invalid(path.display(), format!("cannot be written as JSON: {e}")))?;
    // Every object file records where it came from, as its last field, the others in their
    // own order.
    if bytes.ends_with(b"\n}") {
        let record = serde_json::to_string(&crate::provenance::current()).expect("strings serialise");
        bytes.truncate(bytes.len() - 2);
        bytes.extend_from_slice(format!(",\n  \"provenance\": {record}\n}}").as_bytes());
    }
    bytes.push(b'\n');
    write_atomic(path, |w| w.write_all(&bytes))
}

/// `to` relative to the folder `from_dir`, when both resolve; otherwise `to` made absolute.
pub fn relative_path(from_dir: &Path, to: &Path) -> PathBuf {
    let (Ok(from), Ok(to_abs)) = (std::fs::canonicalize(from_dir), std::fs::canonicalize(to)) else {
        return to.to_path_buf();
    };
    let (a, b): (Vec<_>, Vec<_>) = (from.components().collect(), to_abs.components().collect());
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..a.len() {
        out.push("..");
    }
    for c in &b[common..] {
        out.push(c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_fill_leaves_previous_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.txt");
        write_atomic(&path, |w| w.write_all(b"first")).unwrap();
        let err = write_atomic(&path, |w| {
            w.write_all(b"second, half")?;
            Err(std::io::Error::other("interrupted"))
        })
        .unwrap_err();
        assert!(err.to_string().contains("a.txt"), "{err}");
        assert_eq!(std::fs::read(&path).unwrap(), b"first");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn an_overwrite_clears_what_a_killed_writer_left() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.txt");
        write_atomic(&path, |w| w.write_all(b"first")).unwrap();
        // A hidden name of a process that no longer runs (pid_max is at most 2^22), and one of
        // this process, which may be mid-write.
        let stale = dir.path().join(".windcap-4194305-0.partial");
        let ours = dir.path().join(format!(".windcap-{}-7.partial", std::process::id()));
        std::fs::write(&stale, "left").unwrap();
        std::fs::write(&ours, "mine").unwrap();
        write_atomic(&path, |w| w.write_all(b"second")).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        assert!(!stale.exists() && ours.exists());
    }
}
