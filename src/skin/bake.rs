//! Baked frames: a bound plant's skinned points at chosen clip frames, written as PLY (one
//! merged mesh per frame, `skinned.NNNN.ply`), for tools that read no skeleton at all.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::mesh::Model;
use crate::model::Skeleton;
use crate::skin::lbs::skinned_frame;
use crate::skin::weights::Weights;

/// Checks that every one of `frames` is a frame of `skeleton`'s clip.
pub fn check_frames(skeleton: &Skeleton, frames: &[usize]) -> Result<()> {
    let clip = skeleton.frames();
    match frames.iter().find(|&&f| f >= clip) {
        Some(f) => Err(Error::option("bake_frames", format!("frame {f} is past the clip's {clip} frames"))),
        None => Ok(()),
    }
}

/// Writes the skinned points of `model` (bound to the placed `skeleton`) at each of `frames` (0 is the clip's first) into
/// `dir`, and returns the files written. A frame past the clip is refused before any is
/// written.
pub fn write_baked_frames(
    skeleton: &Skeleton,
    model: &Model,
    weights: &[Weights],
    frames: &[usize],
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    check_frames(skeleton, frames)?;
    if frames.is_empty() {
        return Ok(Vec::new());
    }
    crate::output::create_dir(dir)?;
    let mut written = Vec::new();
    for &f in frames {
        let skinned = skinned_frame(skeleton, model, weights, f);
        let mut meshes = model.meshes.clone();
        for (m, p) in meshes.iter_mut().zip(skinned) {
            m.points = p;
            m.normals = None;
        }
        let merged = Model { meshes: vec![crate::model::mesh::merge(&meshes)] };
        let path = dir.join(format!("skinned.{f:04}.ply"));
        crate::mesh::ply::write_ply(&path, &merged, true)?;
        written.push(path);
    }
    Ok(written)
}
