//! `skeleton.json`, what a skeleton asset's USD does not hold (schema
//! `schemas/skeleton.schema.json`): the joints' kinds, lengths, groups, image positions and
//! replicas, the levels of detail, a loop's cycle. Written by serialising the model, read by
//! [`read_skeleton_json`].
//!
//! Every level's animation is the USD's alone (the `.usda` beside the file, named after it, the
//! other levels in its `lod` variants): the file is not a second copy of every sample. Files of
//! version 1, which held every level's animation with each frame's world transforms beside its
//! local ones, are read too.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::{Cycle, Depth, Joint, Skeleton, Transform};

/// The identifier in `skeleton.json`'s `format` field.
pub const FORMAT: &str = "windcap-skeleton";
/// The version written.
pub const VERSION: u32 = 2;

/// `skeleton.json` as written: the model's fields in the file's order, with its fixed ones.
#[derive(Debug, Serialize)]
struct SkeletonOut<'a> {
    format: &'a str,
    version: u32,
    fps: f64,
    start_time_code: i64,
    frames: usize,
    meters_per_unit: f64,
    up_axis: &'a str,
    scene_units_per_pixel: f64,
    base_px: [f64; 2],
    depth: Depth,
    groups: usize,
    variant: &'a str,
    joints: &'a [Joint],
    rest_transforms: &'a [Transform],
    bind_transforms: &'a [Transform],
    #[serde(skip_serializing_if = "Option::is_none")]
    cycle: &'a Option<Cycle>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    levels_of_detail: Vec<SkeletonOut<'a>>,
}

impl<'a> SkeletonOut<'a> {
    fn of(s: &'a Skeleton) -> Self {
        SkeletonOut {
            format: FORMAT,
            version: VERSION,
            fps: s.fps,
            start_time_code: s.start_time_code,
            frames: s.local.len(),
            meters_per_unit: 1.0,
            up_axis: "Y",
            scene_units_per_pixel: s.scene_units_per_pixel,
            base_px: s.base_px,
            depth: s.depth,
            groups: s.groups,
            variant: &s.variant,
            joints: &s.joints,
            rest_transforms: &s.rest_transforms,
            bind_transforms: &s.bind_transforms,
            cycle: &s.cycle,
            levels_of_detail: s.levels_of_detail.iter().map(SkeletonOut::of).collect(),
        }
    }
}

impl Serialize for Skeleton {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        SkeletonOut::of(self).serialize(s)
    }
}

/// One frame as a version 1 file holds it: local and world transforms (the world ones not read).
#[derive(Debug, Deserialize)]
struct FrameIn {
    local: Vec<Transform>,
}

/// `skeleton.json` as read.
#[derive(Debug, Deserialize)]
struct SkeletonIn {
    format: String,
    fps: f64,
    start_time_code: i64,
    frames: usize,
    scene_units_per_pixel: f64,
    base_px: [f64; 2],
    depth: Depth,
    groups: usize,
    variant: String,
    joints: Vec<Joint>,
    rest_transforms: Vec<Transform>,
    bind_transforms: Vec<Transform>,
    #[serde(default)]
    animation: Vec<FrameIn>,
    #[serde(default)]
    cycle: Option<Cycle>,
    #[serde(default)]
    levels_of_detail: Vec<SkeletonIn>,
}

impl SkeletonIn {
    fn into_model(self) -> Skeleton {
        Skeleton {
            fps: self.fps,
            start_time_code: self.start_time_code,
            scene_units_per_pixel: self.scene_units_per_pixel,
            base_px: self.base_px,
            depth: self.depth,
            groups: self.groups,
            variant: self.variant,
            joints: self.joints,
            rest_transforms: self.rest_transforms,
            bind_transforms: self.bind_transforms,
            local: self.animation.into_iter().map(|f| f.local).collect(),
            cycle: self.cycle,
            levels_of_detail: self.levels_of_detail.into_iter().map(SkeletonIn::into_model).collect(),
        }
    }
}

/// Reads a skeleton file (`skeleton.json`) and checks that every level of detail is whole: a
/// transform per joint at every frame it holds, parents before children, unit rotations, the
/// same frames throughout. Returns the skeleton and the frames the file says it has: a level's
/// animation is empty where the file leaves it to the USD beside it. A skeleton asset is
/// read with [`crate::usd::skel_read::read_skeleton_asset`], which takes the joints and poses
/// from its USD and the rest from this file.
pub fn read_skeleton_json(json: &Path) -> Result<(Skeleton, usize)> {
    let bytes = std::fs::read(json).map_err(|e| Error::io(json, "read", e))?;
    let file: SkeletonIn = serde_json::from_slice(&bytes)
        .map_err(|e| Error::invalid(json.display(), format!("not a windcap skeleton file: {e}")))?;
    let bad = |what: String| Error::invalid(json.display(), what);
    if file.format != FORMAT {
        return Err(bad(format!("format is '{}', expected '{FORMAT}'", file.format)));
    }
    let (frames, fps) = (file.frames, file.fps);
    let skeleton = file.into_model();
    for v in skeleton.variants() {
        let n = v.joints.len();
        let name = &v.variant;
        if n == 0 || v.bind_transforms.len() != n || v.rest_transforms.len() != n || frames == 0 {
            return Err(bad(format!(
                "level of detail '{name}': {n} joints with {} bind and {} rest transforms over {frames} frames",
                v.bind_transforms.len(),
                v.rest_transforms.len(),
            )));
        }
        // A level's animation is the USD's (version 2) or every frame of it (version 1).
        let held = v.local.len();
        if (held != frames && held > 0) || v.fps != fps {
            return Err(bad(format!(
                "level of detail '{name}' holds {held} frames at {} fps, the file {frames} at {fps} fps",
                v.fps
            )));
        }
        if !(v.fps.is_finite() && v.fps > 0.0) {
            return Err(bad(format!("{} frames per second", v.fps)));
        }
        if let Some((f, _)) = v.local.iter().enumerate().find(|(_, a)| a.len() != n) {
            return Err(bad(format!(
                "level of detail '{name}': frame {f} lacks a transform for some of its {n} joints"
            )));
        }
        if let Some((i, j)) = v.joints.iter().enumerate().find(|(i, j)| j.parent.is_some_and(|p| p >= *i)) {
            return Err(bad(format!(
                "joint {i} ({}) has parent {}, not an earlier joint",
                j.name,
                j.parent.map_or(-1, |p| p as i64)
            )));
        }
        let all = v.local.iter().flatten().chain(&v.bind_transforms).chain(&v.rest_transforms);
        if let Some(t) = all.into_iter().find(|t| !t.is_sound()) {
            let q = t.rotation.quaternion();
            return Err(bad(format!(
                "level of detail '{name}': a transform {:?} {:?} is not finite or not a unit rotation",
                [t.translation.x, t.translation.y, t.translation.z],
                [q.w, q.i, q.j, q.k]
            )));
        }
    }
    Ok((skeleton, frames))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn written(s: &Skeleton) -> (tempfile::TempDir, std::path::PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("skeleton.json");
        crate::output::write_json(&path, s).unwrap();
        (dir, path)
    }

    #[test]
    fn every_levels_animation_is_left_to_the_usd() {
        let mut s = crate::model::skeleton::tests::swinging_file(4, |t| 0.3 * t);
        let mut coarse = crate::model::skeleton::tests::swinging_file(4, |t| -0.2 * t);
        coarse.variant = "groups2".into();
        s.levels_of_detail = vec![coarse];
        let (_dir, path) = written(&s);
        let file: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(file["version"], 2);
        assert!(file.get("animation").is_none() && file["levels_of_detail"][0].get("animation").is_none());
        let (read, frames) = read_skeleton_json(&path).unwrap();
        assert_eq!((frames, read.local.len(), read.levels_of_detail[0].local.len()), (4, 0, 0));
        assert_eq!(read.levels_of_detail[0].joints, s.levels_of_detail[0].joints);
    }

    #[test]
    fn a_version_1_file_with_world_transforms_is_read_and_a_level_short_of_frames_is_refused() {
        let s = crate::model::skeleton::tests::swinging_file(3, |t| 0.1 * t);
        let (_dir, path) = written(&s);
        let mut file: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let frame = |pose: &[Transform]| {
            let pose = serde_json::to_value(pose).unwrap();
            serde_json::json!({"local": pose, "world": pose})
        };
        file["version"] = 1.into();
        file["animation"] = s.local.iter().map(|p| frame(p)).collect();
        std::fs::write(&path, file.to_string()).unwrap();
        let (read, frames) = read_skeleton_json(&path).unwrap();
        assert_eq!((frames, read.local), (3, s.local.clone()));
        // A level of detail that holds an animation holds every frame of it.
        let mut lod = serde_json::to_value(&s).unwrap();
        lod["animation"] = serde_json::json!([frame(&s.local[0])]);
        file["levels_of_detail"] = serde_json::json!([lod]);
        std::fs::write(&path, file.to_string()).unwrap();
        let e = read_skeleton_json(&path).unwrap_err().to_string();
        assert!(e.contains("holds 1 frames") && e.contains("skeleton.json"), "{e}");
    }
}
