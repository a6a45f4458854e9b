//! The pipeline as library calls: one function per `windcap` command, over resolved options
//! (never the command line's own types), each reading its inputs, running its stages and
//! writing its outputs, and returning a report the caller shows (`Display`: one line).
//!
//! This is the one layer that sees every stage: [`extract`] (mask, track, cluster, skeleton),
//! [`bind`] (bind, synth-mesh), [`authoring`] (loop, retime, scatter), [`demo`] (everything, on
//! a synthetic clip). The stages below it know nothing of each other's files.

pub mod authoring;
pub mod bind;
pub mod demo;
pub mod extract;

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The folder an output file `path` is written into (`.` for a bare name).
pub fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Checks that the output `out` (the option `field`) names a `.usda` file of `what`, and makes
/// its folder.
pub fn usda_output(out: &Path, field: &str, what: &str) -> Result<()> {
    if out.extension().is_none_or(|e| e != "usda") {
        return Err(Error::option(field, format!("{}: {what} is written as .usda", out.display())));
    }
    crate::output::create_dir(&folder_of(out))
}
