//! Motion authoring beyond the footage: the captured animation made into a seamless loop
//! ([`cycle`]), scaled, mirrored and retimed ([`retime`]), and planted many times over with
//! per-instance variation ([`scatter`]).
//!
//! In: the skeleton model ([`crate::model::Skeleton`], every level of detail). Out: another
//! skeleton (written by [`crate::usd::skel`]) or a patch of plants ([`scatter::Patch`], written
//! by [`crate::usd::patch`]). Every operation works on local joint transforms, frame
//! by frame, and never changes a translation: the branches keep their lengths. Every level of
//! detail gets the same treatment at the same frames, so switching levels keeps the timing.
//! Start with [`cycle::make_loop`].

pub mod cycle;
pub mod retime;
pub mod scatter;
pub mod wind;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::model::Skeleton;
use crate::model::{Transform, compute_world_transforms};

/// `[frame][joint]` local transforms of one level of detail.
pub type Poses = Vec<Vec<Transform>>;

/// Each joint's mean local rotation over `poses` (quaternions sign-aligned to the first frame,
/// averaged and normalised: exact enough for the spread of a plant's sway), with the first
/// frame's translation.
pub fn mean_pose(poses: &[Vec<Transform>]) -> Vec<Transform> {
    (0..poses[0].len())
        .map(|j| Transform {
            translation: poses[0][j].translation,
            rotation: mean_rotation(poses.iter().map(|p| p[j].rotation)),
        })
        .collect()
}

/// The mean of `rotations`: each sign-aligned to the first (`q` and `-q` are one rotation),
/// summed in order and normalised.
pub fn mean_rotation(rotations: impl Iterator<Item = UnitQuaternion<f64>>) -> UnitQuaternion<f64> {
    let mut first = None;
    let mut sum = Quaternion::new(0.0, 0.0, 0.0, 0.0);
    for q in rotations {
        let q = q.into_inner();
        let f = *first.get_or_insert(q);
        sum += if q.dot(&f) < 0.0 { -q } else { q };
    }
    UnitQuaternion::from_quaternion(sum)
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
    // The ends exactly: a blend's first and last frames are source frames, bit for bit.
    if w == 0.0 {
        return *a;
    }
    if w == 1.0 {
        return *b;
    }
    // `try_slerp` takes the shorter arc itself, and declines nearly equal rotations, where a
    // normalised straight blend is exact enough.
    a.try_slerp(b, w, 1e-12).unwrap_or_else(|| {
        let b = if a.coords.dot(&b.coords) < 0.0 { UnitQuaternion::new_unchecked(-b.into_inner()) } else { *b };
        a.nlerp(&b, w)
    })
}

/// Replaces every level of detail's animation by `f` of it.
pub fn map_levels(skeleton: &mut Skeleton, f: impl Fn(&Skeleton) -> Poses) {
    let poses = f(skeleton);
    skeleton.set_local_poses(poses);
    for v in &mut skeleton.levels_of_detail {
        let poses = f(v);
        v.set_local_poses(poses);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::skeleton::tests::swinging_file;

    #[test]
    fn slerp_ends_are_exact_and_world_transforms_compose() {
        let a = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        let b = UnitQuaternion::from_euler_angles(-0.2, 0.1, 0.5);
        assert_eq!(slerp_short(&a, &b, 0.0), a);
        assert_eq!(slerp_short(&a, &b, 1.0), b);
        // -b is b: the blend takes the short way either way.
        let minus_b = UnitQuaternion::new_unchecked(-b.into_inner());
        assert!(slerp_short(&a, &minus_b, 0.5).angle_to(&slerp_short(&a, &b, 0.5)) < 1e-12);
        let file = swinging_file(3, |t| 0.2 * t);
        let w = &file.world_transforms(2)[1];
        // The tip sits 1 unit up the branch, turned 0.4 rad about Z (and tilted about X).
        let q = UnitQuaternion::from_euler_angles(0.04, 0.0, 0.4);
        assert!((Vector3::from(w.translation) - q * Vector3::y()).norm() < 1e-12);
    }
}
