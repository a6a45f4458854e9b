//! The pipeline as library calls: one function per `windcap` command, over resolved options
//! (never the command line's own types), each reading its inputs, running its stages and
//! writing its outputs, and returning a report the caller shows (`Display`: one line).
//!
//! This is the one layer that sees every stage: [`synth`] (test footage), [`extract`] (mask, track, cluster, skeleton),
//! [`bind`] (bind, synth-mesh), [`authoring`] (loop, retime, scatter), [`render`], [`demo`] (everything, on
//! a synthetic clip). The stages below it know nothing of each other's files.

pub mod authoring;
pub mod batch;
pub mod bind;
pub mod demo;
pub mod extract;
pub mod outcome;
pub mod render;

use std::fmt;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::synth::{Shot, SynthOptions, write_synth};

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

/// What `windcap synth` wrote.
pub struct SynthSummary {
    pub options: SynthOptions,
    pub scene: Shot,
    pub out: PathBuf,
}

impl fmt::Display for SynthSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (o, s) = (&self.options, &self.scene);
        write!(
            f,
            "synth: {} frames + {} background frames at {}x{}, {} joints, {} leaves, {} gust and {} calm frames -> {}",
            o.frames,
            o.background_frames,
            o.width,
            o.height,
            s.plant.joints.len(),
            s.plant.leaves.len(),
            s.wind.gust_frames.len(),
            s.wind.calm_frames.len(),
            self.out.display()
        )
    }
}

impl outcome::Summary for SynthSummary {
    fn outcome(&self) -> outcome::Outcome {
        let (o, s) = (&self.options, &self.scene);
        let counts = serde_json::json!({
            "frames": o.frames,
            "background_frames": o.background_frames,
            "width": o.width,
            "height": o.height,
            "joints": s.plant.joints.len(),
            "leaves": s.plant.leaves.len(),
        });
        outcome::outcome("synth", vec![self.out.clone()], counts)
    }
}

/// Synthesises a wind-blown shrub clip, its background clip and its ground truth into `out`.
pub fn synth(o: &SynthOptions, out: &Path) -> Result<SynthSummary> {
    let scene = write_synth(o, out)?;
    Ok(SynthSummary { options: o.clone(), scene, out: out.to_path_buf() })
}
