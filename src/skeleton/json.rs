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

impl From<&Trs> for Transform {
    /// The rotation is taken as written (windcap writes unit quaternions; readers check them).
    fn from(t: &Trs) -> Self {
        let [w, x, y, z] = t.rotation;
        Transform {
            translation: nalgebra::Vector3::from(t.translation),
            rotation: nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(w, x, y, z)),
        }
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
    /// For tip joints: the terminal group's features at the bind pose, scene units: the
    /// replica's points.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub replica_points: Option<Vec<[f64; 3]>>,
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
    /// The name of this cut's variant in the USD `lod` variant set (`groups8`).
    pub variant: String,
    pub joints: Vec<JointEntry>,
    /// Local transforms at frame 0.
    pub rest_transforms: Vec<Trs>,
    /// World transforms at frame 0, the pose the replica is bound in.
    pub bind_transforms: Vec<Trs>,
    /// Per frame.
    pub animation: Vec<FrameTransforms>,
    /// When the animation is a seamless loop: how it was made and how often USD repeats it.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub cycle: Option<Cycle>,
    /// The other levels of detail (the USD file's other `lod` variants), in the order of
    /// `hierarchy.json`'s cuts, each with the same frames; empty in those entries themselves.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub levels_of_detail: Vec<SkeletonFile>,
}

/// A seamless loop: `animation` is one cycle, whose frame after the last is its first.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Cycle {
    /// How many times the USD file repeats the cycle, back to back.
    pub repeats: usize,
    /// The source clip's frame (0 is its first) the cycle starts at.
    pub source_first_frame: usize,
    /// Frames cross-faded at the end of the cycle into the frames before its start.
    pub blend_frames: usize,
    /// What a plain cut from the cycle's last source frame to its first would jump: the
    /// largest joint displacement, scene units.
    pub cut_jump: f64,
    /// The seam's departure from steady motion after the blend: the largest joint
    /// displacement from where the last two frames point, scene units.
    pub residual_jump: f64,
}

impl SkeletonFile {
    /// Every level of detail: this one first, then the others.
    pub fn variants(&self) -> impl Iterator<Item = &SkeletonFile> {
        std::iter::once(self).chain(&self.levels_of_detail)
    }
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
                replica_points: match j.kind {
                    JointKind::Tip { node } => s
                        .replica
                        .iter()
                        .find(|(n, _)| *n == node)
                        .map(|(_, points)| points.iter().map(|p| [p.x, p.y, p.z]).collect()),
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
        variant: variant_name(s.groups),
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
        cycle: None,
        levels_of_detail: Vec::new(),
    }
}

/// The `lod` variant name of a cut into `groups` terminal groups.
pub fn variant_name(groups: usize) -> String {
    format!("groups{groups}")
}

/// Reads the skeleton file beside the skeleton asset `usda` (named after it: `skeleton.json`
/// beside `skeleton.usda`) and checks that every level of detail is whole: a transform per
/// joint at every frame, parents before children, unit rotations, the same frames throughout.
pub fn read_skeleton_file(usda: &Path) -> Result<SkeletonFile> {
    if usda.extension().is_none_or(|e| e != "usda") {
        return Err(Error::invalid(
            usda.display(),
            "not a skeleton asset: give the .usda that windcap extract, skeleton, loop or retime wrote (the .json beside it is read)",
        ));
    }
    let json = usda.with_extension("json");
    let bytes = std::fs::read(&json).map_err(|e| {
        Error::io(&json, "read (windcap reads a skeleton asset's joints from the .json written beside it)", e)
    })?;
    let file: SkeletonFile = serde_json::from_slice(&bytes)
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
        if let Some((i, j)) = v.joints.iter().enumerate().find(|(i, j)| j.parent >= *i as i64 || j.parent < -1) {
            return Err(bad(format!("joint {i} ({}) has parent {}, not an earlier joint", j.name, j.parent)));
        }
        let poses = v.animation.iter().flat_map(|a| a.local.iter().chain(&a.world));
        let all = poses.chain(&v.bind_transforms).chain(&v.rest_transforms);
        if let Some(t) = all.into_iter().find(|t| !trs_is_sound(t)) {
            return Err(bad(format!(
                "level of detail '{name}': a transform {:?} {:?} is not finite or not a unit rotation",
                t.translation, t.rotation
            )));
        }
    }
    Ok(file)
}

fn trs_is_sound(t: &Trs) -> bool {
    let norm = t.rotation.iter().map(|x| x * x).sum::<f64>().sqrt();
    t.translation.iter().chain(&t.rotation).all(|x| x.is_finite()) && (norm - 1.0).abs() < 1e-6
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
