//! `windcap retime`: the captured motion made stronger or weaker, mirrored, faster or slower.
//!
//! Strength and mirroring work on each joint's rotation away from the rest pose, which is the
//! clip's mean pose (each joint's mean local rotation: the plant's shape under the footage's
//! mean wind), written as the result's `restTransforms`. Strength `S` scales the angle of each
//! joint's local rotation from its rest rotation about that rotation's own axis. Mirroring
//! reflects each joint's world rotation from its rest (x to -x: the sway to the left becomes
//! the same sway to the right) and keeps the plant's rest shape. Speed resamples the clip by
//! slerp; a loop stays a loop (its cycle resampled around the seam).

use nalgebra::UnitQuaternion;

use crate::author::{Poses, compute_world_transforms, local_poses, map_levels, mean_pose, parents, slerp_short};
use crate::error::{Error, Result};
use crate::skeleton::animation::Transform;
use crate::skeleton::json::{SkeletonFile, Trs};

/// The choices of `windcap retime`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetimeOptions {
    /// 0 holds the rest pose, 1 is the footage, 2 twice its sway.
    pub strength: f64,
    pub mirror: bool,
    /// Playback speed: 2 plays the motion twice as fast (half the frames).
    pub speed: f64,
}

impl Default for RetimeOptions {
    fn default() -> Self {
        Self { strength: 1.0, mirror: false, speed: 1.0 }
    }
}

/// `poses` with every joint's rotation from `rest` scaled by `strength`.
pub fn scale_strength(poses: &Poses, rest: &[Transform], strength: f64) -> Poses {
    poses
        .iter()
        .map(|p| {
            p.iter()
                .zip(rest)
                .map(|(t, r)| {
                    let away = t.rotation * r.rotation.inverse();
                    Transform { translation: t.translation, rotation: away.powf(strength) * r.rotation }
                })
                .collect()
        })
        .collect()
}

/// The reflection x to -x of a rotation: `M R M` with `M = diag(-1, 1, 1)`.
fn reflect(q: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    let q = q.quaternion();
    UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(q.w, q.i, -q.j, -q.k))
}

/// `poses` with each joint's world rotation from its rest mirrored (see the module's doc).
pub fn mirror(poses: &Poses, rest: &[Transform], parents: &[Option<usize>]) -> Poses {
    let rest_world = compute_world_transforms(parents, rest);
    poses
        .iter()
        .map(|p| {
            let world = compute_world_transforms(parents, p);
            let mirrored: Vec<UnitQuaternion<f64>> = world
                .iter()
                .zip(&rest_world)
                .map(|(w, r)| reflect(&(w.rotation * r.rotation.inverse())) * r.rotation)
                .collect();
            p.iter()
                .enumerate()
                .map(|(k, t)| Transform {
                    translation: t.translation,
                    rotation: match parents[k] {
                        Some(q) => mirrored[q].inverse() * mirrored[k],
                        None => mirrored[k],
                    },
                })
                .collect()
        })
        .collect()
}

/// The pose at fractional frame `time` of `poses`; a loop (`wrap`) interpolates its last frame
/// into its first.
fn pose_at(poses: &Poses, time: f64, wrap: bool) -> Vec<Transform> {
    let n = poses.len();
    let a = (time.floor() as usize).min(n - 1);
    let w = time - a as f64;
    let b = if wrap { (a + 1) % n } else { (a + 1).min(n - 1) };
    if w == 0.0 || a == b {
        return poses[a].clone();
    }
    poses[a]
        .iter()
        .zip(&poses[b])
        .map(|(x, y)| Transform {
            translation: x.translation.lerp(&y.translation, w),
            rotation: slerp_short(&x.rotation, &y.rotation, w),
        })
        .collect()
}

/// How many frames `frames` become at `speed`; a loop of `frames` keeps a whole cycle.
pub fn retimed_frames(frames: usize, speed: f64, is_loop: bool) -> usize {
    if is_loop {
        ((frames as f64 / speed).round() as usize).max(2)
    } else {
        ((frames - 1) as f64 / speed).floor() as usize + 1
    }
}

/// `poses` played at `speed`: a clip samples its frames at `k * speed`; a loop of n frames
/// becomes `round(n / speed)` frames sampled evenly around its cycle.
pub fn change_speed(poses: &Poses, speed: f64, is_loop: bool) -> Poses {
    let n = retimed_frames(poses.len(), speed, is_loop);
    let step = if is_loop { poses.len() as f64 / n as f64 } else { speed };
    (0..n).map(|k| pose_at(poses, k as f64 * step, is_loop)).collect()
}

/// Applies `o` to every level of detail of `file`.
pub fn retime(file: &mut SkeletonFile, o: &RetimeOptions) -> Result<()> {
    if !(o.strength.is_finite() && o.strength >= 0.0) {
        return Err(Error::invalid("--strength", format!("{} is not a strength of 0 or more", o.strength)));
    }
    if !(o.speed.is_finite() && o.speed > 0.0) {
        return Err(Error::invalid("--speed", format!("{} is not a speed above 0", o.speed)));
    }
    let is_loop = file.cycle.is_some();
    if !is_loop && retimed_frames(file.animation.len(), o.speed, false) < 2 {
        return Err(Error::invalid(
            "--speed",
            format!("at {} the clip's {} frames leave fewer than two", o.speed, file.animation.len()),
        ));
    }
    let moves_pose = o.strength != 1.0 || o.mirror;
    // The rest pose is the mean over the whole clip: the same for every speed.
    let set_rest = |v: &mut SkeletonFile| {
        if moves_pose {
            v.rest_transforms = mean_pose(&local_poses(v)).iter().map(Trs::from).collect();
        }
    };
    set_rest(file);
    file.levels_of_detail.iter_mut().for_each(set_rest);
    map_levels(file, |v| {
        let mut poses = local_poses(v);
        let rest: Vec<Transform> = v.rest_transforms.iter().map(Transform::from).collect();
        // Exactly 1 leaves the footage's rotations untouched, bit for bit.
        if o.strength != 1.0 {
            poses = scale_strength(&poses, &rest, o.strength);
        }
        if o.mirror {
            poses = mirror(&poses, &rest, &parents(v));
        }
        if o.speed != 1.0 {
            poses = change_speed(&poses, o.speed, is_loop);
        }
        poses
    });
    Ok(())
}
