//! What a command did, for people and for scripts: every command's summary says it in words
//! (`Display`) and as an [`Outcome`] (the files written, the counts that matter, warnings,
//! failed frames), which `--json` prints as one object (`schemas/run.schema.json`).

use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

/// A command's result as scripts read it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Outcome {
    /// The subcommand (`extract`, `bind`).
    pub command: &'static str,
    /// The files (and folders of numbered files) written, as the user named them.
    pub outputs: Vec<PathBuf>,
    /// What the command counted and measured, by name.
    pub counts: Map<String, Value>,
    pub warnings: Vec<String>,
    /// Frames (time codes) that failed; the command then exits non-zero.
    pub failed_frames: Vec<i64>,
}

/// A command's summary: its words and its [`Outcome`].
pub trait Summary: std::fmt::Display {
    fn outcome(&self) -> Outcome;
}

/// An [`Outcome`] of `command` with `outputs` and the counts of the JSON object `counts`.
pub fn outcome(command: &'static str, outputs: Vec<PathBuf>, counts: Value) -> Outcome {
    let counts = match counts {
        Value::Object(m) => m,
        _ => Map::new(),
    };
    Outcome { command, outputs, counts, ..Outcome::default() }
}

/// `folder/name` for each of `names`.
pub fn files_in(folder: &Path, names: &[&str]) -> Vec<PathBuf> {
    names.iter().map(|n| folder.join(n)).collect()
}

/// An asset and the `.json` of the same name beside it (a skeleton asset, a patch).
pub fn with_json(asset: &Path) -> Vec<PathBuf> {
    vec![asset.to_path_buf(), asset.with_extension("json")]
}
