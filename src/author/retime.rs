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

use crate::author::{Poses, blend_pose, map_levels, mean_pose};
use crate::error::{Error, Result};
use crate::model::Skeleton;
use crate::model::{Transform, compute_world_transforms};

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
    blend_pose(&poses[a], &poses[b], w)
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
pub fn retime(file: &mut Skeleton, o: &RetimeOptions) -> Result<()> {
    if !(o.strength.is_finite() && o.strength >= 0.0) {
        return Err(Error::option("strength", format!("{} is not a strength of 0 or more", o.strength)));
    }
    if !(o.speed.is_finite() && o.speed > 0.0) {
        return Err(Error::option("speed", format!("{} is not a speed above 0", o.speed)));
    }
    let is_loop = file.cycle.is_some();
    if !is_loop && retimed_frames(file.frames(), o.speed, false) < 2 {
        return Err(Error::option(
            "speed",
            format!("at {} the clip's {} frames leave fewer than two", o.speed, file.frames()),
        ));
    }
    let moves_pose = o.strength != 1.0 || o.mirror;
    // The rest pose is the mean over the whole clip: the same for every speed.
    let set_rest = |v: &mut Skeleton| {
        if moves_pose {
            v.rest_transforms = mean_pose(&v.local);
        }
    };
    set_rest(file);
    file.levels_of_detail.iter_mut().for_each(set_rest);
    map_levels(file, |v| {
        let mut poses = v.local.clone();
        let rest = &v.rest_transforms;
        // Exactly 1 leaves the footage's rotations untouched, bit for bit.
        if o.strength != 1.0 {
            poses = scale_strength(&poses, rest, o.strength);
        }
        if o.mirror {
            poses = mirror(&poses, rest, &v.parents());
        }
        if o.speed != 1.0 {
            poses = change_speed(&poses, o.speed, is_loop);
        }
        poses
    });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::skeleton::tests::swinging_file;

    fn angle_from(poses: &Poses, rest: &[Transform], joint: usize) -> Vec<f64> {
        poses.iter().map(|p| p[joint].rotation.angle_to(&rest[joint].rotation)).collect()
    }

    #[test]
    fn strength_scales_the_sway_about_the_mean_pose_and_one_changes_nothing() {
        let source = swinging_file(50, |t| 0.4 * (t / 5.0).sin() + 0.1);
        for strength in [0.0, 0.5, 1.0, 2.0] {
            let mut file = source.clone();
            retime(&mut file, &RetimeOptions { strength, ..Default::default() }).unwrap();
            if strength == 1.0 {
                assert_eq!(file.local, source.local, "strength 1 is the footage, bit for bit");
                continue;
            }
            let rest = file.rest_transforms.clone();
            let mean = mean_pose(&source.local);
            assert!(rest[0].rotation.angle_to(&mean[0].rotation) < 1e-12, "the rest pose is the mean pose");
            let before = angle_from(&source.local, &rest, 0);
            let after = angle_from(&file.local, &rest, 0);
            for (a, b) in after.iter().zip(&before) {
                assert!((a - strength * b).abs() < 1e-9, "strength {strength}: {a} against {b}");
            }
            // Translations, and so the branch lengths, never change.
            for (a, b) in file.local.iter().zip(&source.local) {
                assert!(a.iter().zip(b).all(|(x, y)| x.translation == y.translation));
            }
        }
    }

    #[test]
    fn mirroring_twice_is_the_footage_and_mirrors_the_in_plane_sway() {
        let source = swinging_file(40, |t| 0.3 * (t / 4.0).sin() + 0.2);
        let mut once = source.clone();
        retime(&mut once, &RetimeOptions { mirror: true, ..Default::default() }).unwrap();
        let rest = once.rest_transforms.clone();
        // About the mean, a turn by +a about Z becomes a turn by -a: the swing goes the other way.
        for (m, s) in once.local.iter().zip(&source.local) {
            let away = |p: &Transform| (p.rotation * rest[0].rotation.inverse()).scaled_axis();
            let (a, b) = (away(&m[0]), away(&s[0]));
            assert!((a.z + b.z).abs() < 1e-9 && (a.x - b.x).abs() < 1e-9, "{a:?} {b:?}");
        }
        let mut twice = once.clone();
        retime(&mut twice, &RetimeOptions { mirror: true, ..Default::default() }).unwrap();
        for (a, b) in twice.local.iter().zip(&source.local) {
            assert!(a[0].rotation.angle_to(&b[0].rotation) < 1e-9);
        }
    }

    #[test]
    fn speed_resamples_by_slerp_and_a_loop_keeps_a_whole_cycle() {
        let source = swinging_file(41, |t| 0.05 * t);
        let mut fast = source.clone();
        retime(&mut fast, &RetimeOptions { speed: 2.0, ..Default::default() }).unwrap();
        assert_eq!(fast.frames(), 21);
        assert_eq!(fast.local[7], source.local[14]);
        let mut slow = source.clone();
        retime(&mut slow, &RetimeOptions { speed: 0.5, ..Default::default() }).unwrap();
        assert_eq!(slow.frames(), 81);
        // Frame 7 at half speed is half way along the shortest arc between frames 3 and 4.
        let half = slow.local[7][0].rotation;
        let (a, b) = (source.local[3][0], source.local[4][0]);
        let gap = a.rotation.angle_to(&b.rotation);
        assert!((half.angle_to(&a.rotation) - 0.5 * gap).abs() < 1e-12);
        assert!((half.angle_to(&b.rotation) - 0.5 * gap).abs() < 1e-12);
        // A loop of 30 frames at 1.5 is a loop of 20.
        let mut looped = swinging_file(30, |t| 0.2 * (std::f64::consts::TAU * t / 30.0).sin());
        looped.cycle = Some(crate::model::Cycle {
            repeats: 2,
            source_first_frame: 0,
            blend_frames: 0,
            cut_jump: 0.0,
            residual_jump: 0.0,
        });
        retime(&mut looped, &RetimeOptions { speed: 1.5, ..Default::default() }).unwrap();
        assert_eq!(looped.frames(), 20);
        assert!(retime(&mut looped.clone(), &RetimeOptions { speed: 0.0, ..Default::default() }).is_err());
        assert!(retime(&mut looped, &RetimeOptions { strength: -1.0, ..Default::default() }).is_err());
    }
}
