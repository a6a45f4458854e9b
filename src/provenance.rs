//! Where an output came from: windcap's version, the command line that wrote it (as typed) and
//! its source (the clip, tracks, skeleton, mesh or plant the command read). Recorded in every
//! USD layer (`customLayerData`), on every `SkelRoot` (`assetInfo`) and in every JSON file (a
//! `provenance` object). The command line is recorded as typed, so the same command gives the
//! same bytes; a library caller that sets nothing records the version alone.

use std::sync::OnceLock;

static RECORD: OnceLock<(Vec<String>, Option<String>)> = OnceLock::new();

/// Records the command line (`arguments`, after the program's name) and its `source` for every
/// output this process writes; the first call counts.
pub fn set(arguments: Vec<String>, source: Option<String>) {
    let _ = RECORD.set((arguments, source));
}

/// The record: the version, and the command line and source where they were set.
pub fn current() -> Provenance {
    let (arguments, source) = RECORD.get().cloned().unwrap_or_default();
    Provenance { windcap: env!("CARGO_PKG_VERSION").to_string(), arguments, source }
}

/// What an output records of its making.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Provenance {
    /// windcap's version.
    pub windcap: String,
    /// The command line after the program's name, as typed.
    pub arguments: Vec<String>,
    /// The input the command was run on, as typed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}
