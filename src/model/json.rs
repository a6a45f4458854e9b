//! `skeleton.json`, the [`Skeleton`] for tools that do not read USD (schema
//! `schemas/skeleton.schema.json`): written by serialising the model, read by
//! [`read_skeleton_json`].
//!
//! The file holds each frame's world transforms beside its local ones, for readers that do not
//! compose a joint tree; windcap writes them from the local ones and reads the local ones only.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::{Cycle, Depth, Joint, Skeleton, Transform, compute_world_transforms};

/// The identifier in `skeleton.json`'s `format` field.
pub const FORMAT: &str = "windcap-skeleton";

/// One frame as the file writes it.
#[derive(Debug, Serialize, Deserialize)]
struct Frame<T> {
    local: T,
    world: Vec<Transform>,
}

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
    animation: Vec<Frame<&'a [Transform]>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    cycle: &'a Option<Cycle>,
    #[serde(skip_serializing_if = "<[Skeleton]>::is_empty")]
    levels_of_detail: &'a [Skeleton],
}

impl Serialize for Skeleton {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let parents = self.parents();
        SkeletonOut {
            format: FORMAT,
            version: 1,
            fps: self.fps,
            start_time_code: self.start_time_code,
            frames: self.local.len(),
            meters_per_unit: 1.0,
            up_axis: "Y",
            scene_units_per_pixel: self.scene_units_per_pixel,
            base_px: self.base_px,
            depth: self.depth,
            groups: self.groups,
            variant: &self.variant,
            joints: &self.joints,
            rest_transforms: &self.rest_transforms,
            bind_transforms: &self.bind_transforms,
            animation: self
                .local
                .iter()
                .map(|l| Frame { local: l.as_slice(), world: compute_world_transforms(&parents, l) })
                .collect(),
            cycle: &self.cycle,
            levels_of_detail: &self.levels_of_detail,
        }
        .serialize(s)
    }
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
    animation: Vec<Frame<Vec<Transform>>>,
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

    fn variants(&self) -> impl Iterator<Item = &SkeletonIn> {
        std::iter::once(self).chain(&self.levels_of_detail)
    }
}

/// Reads a skeleton file (`skeleton.json`) and checks that every level of detail is whole: a
/// transform per joint at every frame, parents before children, unit rotations, the same frames
/// throughout. A skeleton asset is read with [`crate::usd::skel_read::read_skeleton_asset`],
/// which takes the joints and poses from its USD and the rest from this file.
pub fn read_skeleton_json(json: &Path) -> Result<Skeleton> {
    let bytes = std::fs::read(json).map_err(|e| Error::io(json, "read", e))?;
    let file: SkeletonIn = serde_json::from_slice(&bytes)
        .map_err(|e| Error::invalid(json.display(), format!("not a windcap skeleton file: {e}")))?;
    let bad = |what: String| Error::invalid(json.display(), what);
    if file.format != FORMAT {
        return Err(bad(format!("format is '{}', expected '{FORMAT}'", file.format)));
    }
    for v in file.variants() {
        let n = v.joints.len();
        let name = &v.variant;
        if n == 0 || v.bind_transforms.len() != n || v.rest_transforms.len() != n || v.animation.is_empty() {
            return Err(bad(format!(
                "level of detail '{name}': {n} joints with {} bind and {} rest transforms over {} frames",
                v.bind_transforms.len(),
                v.rest_transforms.len(),
                v.animation.len()
            )));
        }
        if v.animation.len() != file.animation.len() || v.frames != v.animation.len() || v.fps != file.fps {
            return Err(bad(format!(
                "level of detail '{name}' has {} frames (says {}) at {} fps, the file {} at {} fps",
                v.animation.len(),
                v.frames,
                v.fps,
                file.animation.len(),
                file.fps
            )));
        }
        if !(v.fps.is_finite() && v.fps > 0.0) {
            return Err(bad(format!("{} frames per second", v.fps)));
        }
        if let Some((f, _)) = v.animation.iter().enumerate().find(|(_, a)| a.local.len() != n || a.world.len() != n) {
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
        let poses = v.animation.iter().flat_map(|a| a.local.iter().chain(&a.world));
        let all = poses.chain(&v.bind_transforms).chain(&v.rest_transforms);
        if let Some(t) = all.into_iter().find(|t| !t.is_sound()) {
            let q = t.rotation.quaternion();
            return Err(bad(format!(
                "level of detail '{name}': a transform {:?} {:?} is not finite or not a unit rotation",
                [t.translation.x, t.translation.y, t.translation.z],
                [q.w, q.i, q.j, q.k]
            )));
        }
    }
    Ok(file.into_model())
}
