//! The animated skeleton: the one model every stage after `skeleton` works on, kept below the
//! stages so none of them depends on the skeleton stage to read it (`usd` writes it,
//! `skin` binds meshes to it, `render` deforms them by it, `author` loops and retimes it).
//!
//! Plain data in UsdSkel's words: joints in parents-first order, each with its parent index
//! (`None` for the root, USD's -1), its kind and its fixed length; the rest and bind transforms;
//! a local transform per joint at every frame. Everything else is computed from it by the
//! query functions below ([`compute_world_transforms`], [`Skeleton::skinning_transforms`]), so
//! no stage keeps a second copy of the poses. [`json`](crate::model::json) reads and writes it as
//! `skeleton.json`.

use nalgebra::{Matrix4, Vector3};
use serde::{Deserialize, Serialize};

use crate::model::transform::{Transform, similarity_parts};

/// How the skeleton gets its third dimension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Depth {
    /// Depth from one global ellipsoid over all features, mirrored to both sides.
    Auto,
    /// Every branch in the image plane (plane edits may turn them out of it).
    Plane,
}

/// What a joint stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    /// A branch: at the branch's start, its local +Y along the branch.
    Branch,
    /// A terminal branch's end, which carries its leaves.
    Tip,
}

/// One joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// The path token, from the root joint: `trunk`, `trunk/b2`, `trunk/b2/g0/g0_tip` (each
    /// name unique, as Blender wants its bones).
    pub name: String,
    /// The parent joint, an earlier one; `None` for the root (-1 in files).
    #[serde(with = "parent_index")]
    pub parent: Option<usize>,
    pub kind: JointKind,
    /// A branch's fixed length in scene units; 0 for tips.
    pub length: f64,
    /// For joints of a terminal group (its branch and tip): the group's label in the cut.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub terminal_label: Option<usize>,
    /// For branches into an intermediate group: that group's shifting coefficient.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub alpha: Option<f64>,
    /// The joint's image position at every frame, pixels: the 2D hierarchy before the 3D
    /// extension and before the lengths are fixed (empty once the animation is re-authored).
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

impl Joint {
    /// A joint of `kind` named `name` under `parent`, with no length yet and none of the
    /// footage's per-joint data.
    pub fn new(name: String, parent: Option<usize>, kind: JointKind) -> Self {
        Joint {
            name,
            parent,
            kind,
            length: 0.0,
            terminal_label: None,
            alpha: None,
            image_positions: Vec::new(),
            ellipses: None,
            replica_points: None,
        }
    }
}

/// A joint's parent as files write it: its index, -1 for the root.
mod parent_index {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(parent: &Option<usize>, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_i64(parent.map_or(-1, |p| p as i64))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<usize>, D::Error> {
        let p = i64::deserialize(d)?;
        match p {
            -1 => Ok(None),
            p if p >= 0 => Ok(Some(p as usize)),
            p => Err(serde::de::Error::custom(format!("parent {p} is neither -1 nor a joint index"))),
        }
    }
}

/// A seamless loop: the animation is one cycle, whose frame after the last is its first.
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

/// The animated skeleton of one level of detail, with the others beside it.
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    pub fps: f64,
    /// The USD time code of the first frame.
    pub start_time_code: i64,
    pub scene_units_per_pixel: f64,
    /// The trunk base in the image, pixels (the scene's origin).
    pub base_px: [f64; 2],
    pub depth: Depth,
    /// The terminal groups of the cut this skeleton is built on.
    pub groups: usize,
    /// The name of this level's variant in the USD `lod` variant set (`groups8`).
    pub variant: String,
    pub joints: Vec<Joint>,
    /// Local transforms of the rest pose.
    pub rest_transforms: Vec<Transform>,
    /// World transforms of the bind pose (the footage's first frame), which the replica and
    /// the meshes are bound in.
    pub bind_transforms: Vec<Transform>,
    /// `[frame][joint]` local transforms, in the parent joint's frame (the root's in the
    /// scene's).
    pub local: Vec<Vec<Transform>>,
    /// When the animation is a seamless loop: how it was made and how often USD repeats it.
    pub cycle: Option<Cycle>,
    /// The other levels of detail (the USD file's other `lod` variants), coarser, each with
    /// the same frames; empty in those entries themselves.
    pub levels_of_detail: Vec<Skeleton>,
}

/// World transforms from local ones, `parents` before their children: the one place a pose is
/// composed down the joint tree.
pub fn compute_world_transforms(parents: &[Option<usize>], local: &[Transform]) -> Vec<Transform> {
    let mut world: Vec<Transform> = Vec::with_capacity(local.len());
    for (l, p) in local.iter().zip(parents) {
        let w = match p {
            Some(p) => world[*p].then_local(l),
            None => *l,
        };
        world.push(w);
    }
    world
}

/// The parents of `joints` named by UsdSkel's path tokens (`a/b` is the child of `a`), the
/// way UsdSkel's topology reads a `joints` array.
pub fn parents_from_paths(joints: &[String]) -> Vec<Option<usize>> {
    joints.iter().map(|j| j.rfind('/').and_then(|i| joints.iter().position(|p| p == &j[..i]))).collect()
}

impl Skeleton {
    /// Every level of detail: this one first, then the others.
    pub fn variants(&self) -> impl Iterator<Item = &Skeleton> {
        std::iter::once(self).chain(&self.levels_of_detail)
    }

    /// This level of detail alone, without the others.
    pub fn level_alone(&self) -> Skeleton {
        Skeleton {
            variant: self.variant.clone(),
            joints: self.joints.clone(),
            rest_transforms: self.rest_transforms.clone(),
            bind_transforms: self.bind_transforms.clone(),
            local: self.local.clone(),
            cycle: self.cycle.clone(),
            levels_of_detail: Vec::new(),
            ..*self
        }
    }

    /// The frames of the animation (one cycle, for a loop).
    pub fn frames(&self) -> usize {
        self.local.len()
    }

    /// The joints' parent indices.
    pub fn parents(&self) -> Vec<Option<usize>> {
        self.joints.iter().map(|j| j.parent).collect()
    }

    /// The joints' path tokens, as USD's `joints` array holds them.
    pub fn joint_names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// The world transforms at `frame`.
    pub fn world_transforms(&self, frame: usize) -> Vec<Transform> {
        compute_world_transforms(&self.parents(), &self.local[frame])
    }

    /// The skinning transforms `W_j * B_j^-1` of every joint at `frame` (UsdSkel's), in
    /// skeleton space.
    pub fn skinning_transforms(&self, frame: usize) -> Vec<Matrix4<f64>> {
        self.world_transforms(frame)
            .iter()
            .zip(&self.bind_transforms)
            .map(|(w, b)| w.matrix() * b.matrix().try_inverse().unwrap_or_else(Matrix4::identity))
            .collect()
    }

    /// The number of time samples a `.usda` of this skeleton holds: the animation, as many
    /// times over as its cycle repeats.
    pub fn sampled_frames(&self) -> usize {
        self.local.len() * self.cycle.as_ref().map_or(1, |c| c.repeats.max(1))
    }

    /// The local transforms at every time sample a `.usda` of this skeleton holds.
    pub fn sampled_local(&self) -> impl Iterator<Item = &Vec<Transform>> + Clone {
        let repeats = self.cycle.as_ref().map_or(1, |c| c.repeats.max(1));
        (0..repeats).flat_map(|_| self.local.iter())
    }

    /// This skeleton (every level of detail) placed by the similarity `world_from_skel`: the
    /// placement baked into the joints, so the placed skeleton's own transform is the identity
    /// and every UsdSkel client reads it one way. Each joint's world transform `W` becomes
    /// `world_from_skel * W * scale(1 / s)` (s the similarity's scale): rotated and moved, its
    /// translation scaled, no scale in any joint; skinning through it is the same as skinning
    /// through `W` and then `world_from_skel`. Lengths, the replica and the loop's jumps scale
    /// by s. `None` when `world_from_skel` is not a similarity (rotation, uniform scale,
    /// translation).
    pub fn placed(&self, world_from_skel: &Matrix4<f64>) -> Option<Skeleton> {
        let (scale, rotation, shift) = similarity_parts(world_from_skel)?;
        let world = |t: &Transform| Transform {
            translation: rotation * (t.translation * scale) + shift,
            rotation: rotation * t.rotation,
        };
        let parents = self.parents();
        let local = |pose: &[Transform]| -> Vec<Transform> {
            pose.iter()
                .zip(&parents)
                .map(|(t, p)| match p {
                    None => world(t),
                    Some(_) => Transform { translation: t.translation * scale, rotation: t.rotation },
                })
                .collect()
        };
        let mut out = self.level_alone();
        out.rest_transforms = local(&self.rest_transforms);
        out.bind_transforms = self.bind_transforms.iter().map(world).collect();
        out.local = self.local.iter().map(|p| local(p)).collect();
        out.scene_units_per_pixel *= scale;
        for j in &mut out.joints {
            j.length *= scale;
            if let Some(points) = &mut j.replica_points {
                for p in points.iter_mut() {
                    *p = (rotation * (Vector3::from(*p) * scale) + shift).into();
                }
            }
        }
        if let Some(c) = &mut out.cycle {
            c.cut_jump *= scale;
            c.residual_jump *= scale;
        }
        out.levels_of_detail =
            self.levels_of_detail.iter().map(|l| l.placed(world_from_skel)).collect::<Option<_>>()?;
        Some(out)
    }

    /// Replaces the animation by `local`. The footage's per-frame image positions and ellipses
    /// no longer match the frames, so they are dropped.
    pub fn set_local_poses(&mut self, local: Vec<Vec<Transform>>) {
        self.local = local;
        for j in &mut self.joints {
            j.image_positions.clear();
            j.ellipses = None;
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use nalgebra::UnitQuaternion;

    use super::*;

    /// A one-group skeleton of `joints` at 24 fps from time code 1001, its rest pose `rest` (the
    /// bind pose too) and its animation `local`.
    pub fn skeleton_of(joints: Vec<Joint>, rest: Vec<Transform>, local: Vec<Vec<Transform>>) -> Skeleton {
        let parents: Vec<Option<usize>> = joints.iter().map(|j| j.parent).collect();
        Skeleton {
            fps: 24.0,
            start_time_code: 1001,
            scene_units_per_pixel: 0.01,
            base_px: [0.0, 0.0],
            depth: Depth::Plane,
            groups: 1,
            variant: "groups1".into(),
            bind_transforms: compute_world_transforms(&parents, &rest),
            rest_transforms: rest,
            local,
            joints,
            cycle: None,
            levels_of_detail: Vec::new(),
        }
    }

    /// A two-joint skeleton (a 1-unit branch under a root and its tip) whose branch rotation
    /// about Z is `angle(t)` radians, with a small out-of-plane tilt, for `frames`.
    pub fn swinging_file(frames: usize, angle: impl Fn(f64) -> f64) -> Skeleton {
        let joint = |name: &str, parent: Option<usize>, kind: JointKind, length: f64| Joint {
            length,
            ..Joint::new(name.into(), parent, kind)
        };
        let pose = |t: f64| {
            let q = UnitQuaternion::from_euler_angles(0.1 * angle(t), 0.0, angle(t));
            vec![
                Transform { translation: Vector3::zeros(), rotation: q },
                Transform { translation: Vector3::new(0.0, 1.0, 0.0), rotation: UnitQuaternion::identity() },
            ]
        };
        let joints =
            vec![joint("trunk", None, JointKind::Branch, 1.0), joint("trunk/tip", Some(0), JointKind::Tip, 0.0)];
        let mut file = skeleton_of(joints, pose(0.0), Vec::new());
        file.fps = 25.0;
        file.set_local_poses((0..frames).map(|t| pose(t as f64)).collect());
        file.bind_transforms = file.world_transforms(0);
        file
    }

    #[test]
    fn world_transforms_compose_down_the_tree_and_parents_come_from_paths() {
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let local = [
            Transform { translation: Vector3::new(1.0, 0.0, 0.0), rotation: turn },
            Transform { translation: Vector3::new(0.0, 2.0, 0.0), rotation: UnitQuaternion::identity() },
        ];
        let world = compute_world_transforms(&[None, Some(0)], &local);
        // Two units up the turned root lands two units to the left of it.
        assert!((world[1].translation - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
        let names = ["trunk", "trunk/g0", "trunk/g0/g0_tip", "trunk/g1"].map(String::from);
        assert_eq!(parents_from_paths(&names), [None, Some(0), Some(1), Some(0)]);
        let t = Transform { translation: Vector3::new(1.0, 2.0, 3.0), rotation: turn };
        let json = serde_json::to_string(&t).unwrap();
        assert_eq!(json, r#"{"translation":[1.0,2.0,3.0],"rotation":[0.7071067811865476,0.0,0.0,0.7071067811865475]}"#);
        assert_eq!(serde_json::from_str::<Transform>(&json).unwrap(), t);
    }

    #[test]
    fn a_placed_skeleton_skins_as_the_skeleton_then_its_placement_and_scales_no_joint() {
        let turn = |a: f64| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a);
        let at = |x: f64, y: f64, a: f64| Transform { translation: Vector3::new(x, y, 0.0), rotation: turn(a) };
        let joint = |name: &str, parent| Joint { length: 0.3, ..Joint::new(name.into(), parent, JointKind::Branch) };
        let joints = vec![joint("trunk", None), joint("trunk/b", Some(0))];
        let bind_local = [at(0.1, 0.0, 0.0), at(0.0, 0.3, 0.4)];
        let local = vec![bind_local.to_vec(), vec![at(0.1, 0.0, 0.2), at(0.0, 0.3, -0.3)]];
        let s = skeleton_of(joints, bind_local.to_vec(), local);
        let yaw = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), 0.7).to_homogeneous();
        let place = Matrix4::new_translation(&Vector3::new(1.0, -2.0, 0.5)) * yaw * Matrix4::new_scaling(2.5);
        let p = s.placed(&place).unwrap();
        for f in 0..2 {
            for (a, b) in s.skinning_transforms(f).iter().zip(p.skinning_transforms(f)) {
                let expected = place * a * place.try_inverse().unwrap();
                assert!((expected - b).abs().max() < 1e-12, "{expected} {b}");
            }
        }
        assert!((p.joints[1].length - 0.75).abs() < 1e-12);
        assert!(s.placed(&Matrix4::new_nonuniform_scaling(&Vector3::new(1.0, 2.0, 1.0))).is_none());
    }
}
