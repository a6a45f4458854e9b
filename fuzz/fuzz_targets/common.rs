//! Shared by the fuzz targets: windcap's readers take paths, so each input is written to a
//! file (named for the reader) in one temporary folder per process.

use std::path::PathBuf;
use std::sync::OnceLock;

/// Writes `data` to `name` in this process's scratch folder and returns its path.
pub fn scratch(name: &str, data: &[u8]) -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    let dir = DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("windcap-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("a scratch folder");
        d
    });
    let path = dir.join(name);
    std::fs::write(&path, data).expect("the scratch file is written");
    path
}
