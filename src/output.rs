//! Writing outputs safely: every file windcap writes goes to a temporary name in the same
//! folder and is renamed into place only when it is complete, so an interrupted run leaves
//! either the previous file or none, never a half-written one.
//!
//! Start with [`write_atomic`]; [`write_json`] and [`create_dir`] are one-line helpers over it.

use std::io::{BufWriter, Write};
use std::path::Path;

use crate::error::{Error, Result};

/// Creates `dir` and its parents, with an error naming the folder.
pub fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, "create the folder", e))
}

/// Writes `path` through `fill`, atomically: the bytes go to a temporary file beside `path`,
/// which is flushed, synced and renamed over `path` only when `fill` succeeded.
pub fn write_atomic(path: &Path, fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut builder = tempfile::Builder::new();
    builder.prefix(".windcap-").suffix(".partial");
    // A temporary file is private by default; the output is an ordinary file others may read.
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o644));
    let tmp = builder.tempfile_in(dir).map_err(|e| Error::io(path, "create a temporary file beside", e))?;
    {
        let mut w = BufWriter::new(tmp.as_file());
        fill(&mut w).map_err(|e| Error::io(path, "write", e))?;
        w.flush().map_err(|e| Error::io(path, "write", e))?;
    }
    tmp.as_file().sync_all().map_err(|e| Error::io(path, "write", e))?;
    tmp.persist(path).map_err(|e| Error::io(path, "rename into place", e.error))?;
    Ok(())
}

/// Writes `value` as pretty-printed JSON with a trailing newline, atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value).map_err(std::io::Error::other)?;
        w.write_all(b"\n")
    })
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
}
