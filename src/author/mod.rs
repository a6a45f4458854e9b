//! Motion authoring beyond the footage: the captured animation made into a seamless loop
//! ([`cycle`]), scaled, mirrored and retimed ([`retime`]), and planted many times over with
//! per-instance variation ([`scatter`]).
//!
//! In: a skeleton asset's `.json` (as [`crate::skeleton::json`] reads it, every level of
//! detail). Out: another skeleton asset (written by [`crate::usd::skel`]) or a patch of plants
//! (written by [`crate::usd::patch`]). Every operation works on local joint transforms, frame
//! by frame, and never changes a translation: the branches keep their lengths. Every level of
//! detail gets the same treatment at the same frames, so switching levels keeps the timing.
//! Start with [`cycle::make_loop`].

pub mod cycle;
pub mod retime;
pub mod scatter;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::skeleton::animation::Transform;
use crate::skeleton::json::{FrameTransforms, SkeletonFile, Trs};

/// `[frame][joint]` local transforms of one level of detail.
pub type Poses = Vec<Vec<Transform>>;

/// The local transforms of `v` at every frame of its animation.
pub fn local_poses(v: &SkeletonFile) -> Poses {
    v.animation.iter().map(|a| a.local.iter().map(Transform::from).collect()).collect()
}

/// The joints' parents of `v` (`None` for the root).
pub fn parents(v: &SkeletonFile) -> Vec<Option<usize>> {
    v.joints.iter().map(|j| usize::try_from(j.parent).ok()).collect()
}

/// World transforms from local ones (parents come before their children).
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

/// Replaces the animation of `v` by `local`, recomputing the world transforms. The footage's
/// per-frame image positions and ellipses no longer match the frames, so they are dropped.
pub fn set_local_poses(v: &mut SkeletonFile, local: &[Vec<Transform>]) {
    let parents = parents(v);
    v.animation = local
        .iter()
        .map(|l| FrameTransforms {
            local: l.iter().map(Trs::from).collect(),
            world: compute_world_transforms(&parents, l).iter().map(Trs::from).collect(),
        })
        .collect();
    v.frames = local.len();
    for j in &mut v.joints {
        j.image_positions.clear();
        j.ellipses = None;
    }
}

/// Each joint's mean local rotation over `poses` (quaternions sign-aligned to the first frame,
/// averaged and normalised: exact enough for the spread of a plant's sway), with the first
/// frame's translation.
pub fn mean_pose(poses: &[Vec<Transform>]) -> Vec<Transform> {
    (0..poses[0].len())
        .map(|j| {
            let first = poses[0][j].rotation.into_inner();
            let mut sum = Quaternion::new(0.0, 0.0, 0.0, 0.0);
            for p in poses {
                let q = p[j].rotation.into_inner();
                sum += if q.dot(&first) < 0.0 { -q } else { q };
            }
            Transform { translation: poses[0][j].translation, rotation: UnitQuaternion::from_quaternion(sum) }
        })
        .collect()
}

/// The positions of every joint (its world translation) in the pose `local`.
pub fn joint_positions(parents: &[Option<usize>], local: &[Transform]) -> Vec<Vector3<f64>> {
    compute_world_transforms(parents, local).iter().map(|w| w.translation).collect()
}

/// The largest distance between the same joint in two lists of positions.
pub fn largest_displacement(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max)
}

/// `a` blended towards `b` by `w` (0 gives `a`): rotations slerped along the shorter arc,
/// translations interpolated.
pub fn blend_pose(a: &[Transform], b: &[Transform], w: f64) -> Vec<Transform> {
    a.iter()
        .zip(b)
        .map(|(x, y)| Transform {
            translation: x.translation.lerp(&y.translation, w),
            rotation: slerp_short(&x.rotation, &y.rotation, w),
        })
        .collect()
}

/// Slerp from `a` to `b` by `w` along the shorter arc (`q` and `-q` are the same rotation).
pub fn slerp_short(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>, w: f64) -> UnitQuaternion<f64> {
    // `try_slerp` takes the shorter arc itself, and declines nearly equal rotations, where a
    // normalised straight blend is exact enough.
    a.try_slerp(b, w, 1e-12).unwrap_or_else(|| {
        let b = if a.coords.dot(&b.coords) < 0.0 { UnitQuaternion::new_unchecked(-b.into_inner()) } else { *b };
        a.nlerp(&b, w)
    })
}

/// Replaces every level of detail's animation by `f` of it.
pub fn map_levels(file: &mut SkeletonFile, f: impl Fn(&SkeletonFile) -> Poses) {
    let poses = f(file);
    set_local_poses(file, &poses);
    for v in &mut file.levels_of_detail {
        let poses = f(v);
        set_local_poses(v, &poses);
    }
}
