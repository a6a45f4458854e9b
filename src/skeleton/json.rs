//! `skeleton.json`, the skeleton for tools that do not read USD (schema
//! `schemas/skeleton.schema.json`), and the plane-edits file `--plane-edits` reads (schema
//! `schemas/plane-edits.schema.json`).
//!
//! Transforms are written as a translation and a rotation quaternion `[w, x, y, z]` (real part
//! first, as `.usda` writes them): rotate, then translate.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::skeleton::animation::{JointKind, PlaneEdit, Transform};
use crate::skeleton::topology::NodeKind;
use crate::skeleton::{Depth, Skeleton};

/// The identifier in `skeleton.json`'s `format` field.
pub const FORMAT: &str = "windcap-skeleton";
/// The identifier in a plane-edits file's `format` field.
pub const PLANE_EDITS_FORMAT: &str = "windcap-plane-edits";

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Trs {
    pub translation: [f64; 3],
    /// `[w, x, y, z]`.
    pub rotation: [f64; 4],
}

impl From<&Transform> for Trs {
    fn from(t: &Transform) -> Self {
        let q = t.rotation.quaternion();
        Self { translation: [t.translation.x, t.translation.y, t.translation.z], rotation: [q.w, q.i, q.j, q.k] }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct JointEntry {
    /// The joint's path token, as in the USD `joints` array.
    pub name: String,
    /// Index of the parent joint, -1 for the root.
    pub parent: i64,
    /// `"branch"` (at the branch's start, +Y along it) or `"tip"` (a terminal branch's end).
    pub kind: String,
    /// A branch's fixed length in scene units; 0 for tips.
    pub length: f64,
    /// For joints of a terminal group (its branch and tip): the group's label in the cut.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub terminal_label: Option<usize>,
    /// For branches into an intermediate group: that group's shifting coefficient.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub alpha: Option<f64>,
    /// The joint's image position at every frame, pixels: the 2D hierarchy before the 3D
    /// extension and before the lengths are fixed.
    pub image_positions: Vec<[f64; 2]>,
    /// For tip joints: the terminal group's 95% ellipse at every frame, pixels, as
    /// `[centre x, centre y, longer semi-axis, shorter semi-axis, angle of the longer axis from
    /// +x in radians]`; the group's ellipsoid adds a depth semi-axis as long as the shorter one.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub ellipses: Option<Vec<[f64; 5]>>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FrameTransforms {
    /// In the parent joint's frame (the root's in the scene's).
    pub local: Vec<Trs>,
    pub world: Vec<Trs>,
}

/// `skeleton.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SkeletonFile {
    pub format: String,
    pub version: u32,
    pub fps: f64,
    /// The USD time code of the clip's first frame.
    pub start_time_code: i64,
    pub frames: usize,
    pub meters_per_unit: f64,
    pub up_axis: String,
    pub scene_units_per_pixel: f64,
    /// The trunk base in the image, pixels (the scene's origin).
    pub base_px: [f64; 2],
    pub depth: Depth,
    /// The terminal groups of the cut this skeleton is built on.
    pub groups: usize,
    pub joints: Vec<JointEntry>,
    /// Local transforms at frame 0.
    pub rest_transforms: Vec<Trs>,
    /// World transforms at frame 0, the pose the replica is bound in.
    pub bind_transforms: Vec<Trs>,
    /// Per frame.
    pub animation: Vec<FrameTransforms>,
}

/// The `skeleton.json` content of `s`.
pub fn skeleton_file(s: &Skeleton, fps: f64, start_time_code: i64, depth: Depth) -> SkeletonFile {
    let a = &s.animation;
    let joints = a
        .joints
        .iter()
        .map(|j| {
            let (node, at) = match j.kind {
                JointKind::Branch { node } => (node, s.nodes[node].parent.expect("a branch has a parent")),
                JointKind::Tip { node } => (node, node),
            };
            JointEntry {
                name: j.path.clone(),
                parent: j.parent.map_or(-1, |p| p as i64),
                kind: match j.kind {
                    JointKind::Branch { .. } => "branch".into(),
                    JointKind::Tip { .. } => "tip".into(),
                },
                length: j.length,
                terminal_label: match &s.nodes[node].kind {
                    NodeKind::Terminal { label, .. } => Some(*label),
                    _ => None,
                },
                alpha: match j.kind {
                    JointKind::Branch { node } => s.alphas[node],
                    JointKind::Tip { .. } => None,
                },
                image_positions: s.fitted_px[at].iter().map(|p| [p.x, p.y]).collect(),
                ellipses: match j.kind {
                    JointKind::Tip { node } => Some(
                        s.ellipses[node]
                            .iter()
                            .flatten()
                            .map(|e| [e.centre.x, e.centre.y, e.semi_axes[0], e.semi_axes[1], e.angle])
                            .collect(),
                    ),
                    JointKind::Branch { .. } => None,
                },
            }
        })
        .collect();
    SkeletonFile {
        format: FORMAT.into(),
        version: 1,
        fps,
        start_time_code,
        frames: a.local.len(),
        meters_per_unit: 1.0,
        up_axis: "Y".into(),
        scene_units_per_pixel: s.scale,
        base_px: s.base_px,
        depth,
        groups: s.groups,
        joints,
        rest_transforms: a.local[0].iter().map(Trs::from).collect(),
        bind_transforms: a.world[0].iter().map(Trs::from).collect(),
        animation: a
            .local
            .iter()
            .zip(&a.world)
            .map(|(l, w)| FrameTransforms {
                local: l.iter().map(Trs::from).collect(),
                world: w.iter().map(Trs::from).collect(),
            })
            .collect(),
    }
}

/// A plane-edits file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlaneEditsFile {
    pub format: String,
    pub version: u32,
    /// The clip frame (0 is the first) at which the edited planes are turned.
    pub frame: usize,
    pub edits: Vec<PlaneEditEntry>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlaneEditEntry {
    /// A branch joint's path token, as `skeleton.json` names it.
    pub joint: String,
    /// How far to turn the branch's motion plane about the branch, degrees.
    pub angle_deg: f64,
}

/// Reads a plane-edits file.
pub fn read_plane_edits(path: &Path) -> Result<Vec<PlaneEdit>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, "read", e))?;
    let file: PlaneEditsFile = serde_json::from_slice(&bytes)
        .map_err(|e| Error::invalid(path.display(), format!("not a windcap plane-edits file: {e}")))?;
    if file.format != PLANE_EDITS_FORMAT {
        return Err(Error::invalid(
            path.display(),
            format!("format is '{}', expected '{PLANE_EDITS_FORMAT}'", file.format),
        ));
    }
    file.edits
        .iter()
        .map(|e| {
            if !e.angle_deg.is_finite() {
                return Err(Error::invalid(
                    path.display(),
                    format!("joint {}: angle {} is not a number", e.joint, e.angle_deg),
                ));
            }
            Ok(PlaneEdit { joint: e.joint.clone(), angle_rad: e.angle_deg.to_radians(), frame: file.frame })
        })
        .collect()
}
