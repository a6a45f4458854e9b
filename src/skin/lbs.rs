//! Linear blend skinning exactly as UsdSkel defines it: a point `p` of a prim with
//! `geomBindTransform` G, at a time whose joint skeleton-space transforms are `W_j` and whose
//! bind transforms are `B_j`, goes to `sum_j w_j * W_j * B_j^-1 * G * p` (column vectors), in
//! skeleton space. Parallel over points.

use nalgebra::Matrix4;
use rayon::prelude::*;

use crate::bounds::Bounds;
use crate::model::Skeleton;
use crate::skin::weights::Weights;

/// The points of each of `meshes` (its rest points, weights and `geomBindTransform`) skinned
/// by `skeleton` at `frame`, taken from skeleton space to world space by `world_from_skel`:
/// what bind's baked frames and the renderer's frames both are.
pub fn skin_meshes_at<'a>(
    skeleton: &Skeleton,
    frame: usize,
    world_from_skel: &Matrix4<f64>,
    meshes: impl IntoIterator<Item = (&'a [[f32; 3]], &'a Weights, &'a Matrix4<f64>)>,
) -> Vec<Vec<[f32; 3]>> {
    // Skeleton space to world folded into every joint's map: one affine map per influence.
    let transforms: Vec<Matrix4<f64>> =
        skeleton.skinning_transforms(frame).iter().map(|m| world_from_skel * m).collect();
    meshes.into_iter().map(|(points, w, geom_bind)| skin_points_lbs(points, w, &transforms, geom_bind)).collect()
}

/// The points of every mesh of `model`, bound by `weights` to `skeleton` in the mesh's own space
/// (a placed skeleton, every `geomBindTransform` the identity), skinned at clip frame `frame`:
/// bind's baked frames and its wholeness measure.
pub fn skinned_frame(
    skeleton: &Skeleton,
    model: &crate::mesh::Model,
    weights: &[Weights],
    frame: usize,
) -> Vec<Vec<[f32; 3]>> {
    let identity = Matrix4::identity();
    let meshes = model.meshes.iter().zip(weights).map(|(m, w)| (m.points.as_slice(), w, &identity));
    skin_meshes_at(skeleton, frame, &identity, meshes)
}

/// Point-frames (points x frames) up to which [`clip_bounds`] skins every point at every frame.
const EXACT_BOUNDS_BUDGET: usize = 20_000_000;

/// A box holding every point of `meshes` (rest points, weights and `geomBindTransform`) at
/// every frame of `skeleton`'s animation, in the space `world_from_skel` takes skeleton space
/// to: what a `SkelRoot`'s `extentsHint` over the clip says, and what the renderer frames. Up to [`EXACT_BOUNDS_BUDGET`] point-frames every point is skinned at every
/// frame, for the exact box. Past it, the box is bounded instead at a cost of joints x frames: a
/// skinned point is a weighted mean of its rest point moved rigidly by each joint that weighs
/// on it, so it lies in the box of those moved points, and each joint's box of the rest points
/// it weighs on, moved by the joint at every frame (its corners), bounds them all.
pub fn clip_bounds<'a>(
    skeleton: &Skeleton,
    world_from_skel: &Matrix4<f64>,
    meshes: impl IntoIterator<Item = (&'a [[f32; 3]], &'a Weights, &'a Matrix4<f64>)> + Clone,
) -> Option<([f64; 3], [f64; 3])> {
    clip_bounds_within(skeleton, world_from_skel, meshes, EXACT_BOUNDS_BUDGET)
}

fn clip_bounds_within<'a>(
    skeleton: &Skeleton,
    world_from_skel: &Matrix4<f64>,
    meshes: impl IntoIterator<Item = (&'a [[f32; 3]], &'a Weights, &'a Matrix4<f64>)> + Clone,
    exact_budget: usize,
) -> Option<([f64; 3], [f64; 3])> {
    let mut bounds = Bounds::default();
    let points: usize = meshes.clone().into_iter().map(|(p, _, _)| p.len()).sum();
    if points * skeleton.frames() <= exact_budget {
        for frame in 0..skeleton.frames() {
            for moved in skin_meshes_at(skeleton, frame, world_from_skel, meshes.clone()) {
                moved.iter().for_each(|q| bounds.add(q.map(f64::from)));
            }
        }
        return bounds.corners();
    }
    let mut boxes = vec![Bounds::default(); skeleton.joints.len()];
    for (points, w, geom_bind) in meshes {
        let k = w.element_size;
        for (i, p) in points.iter().enumerate() {
            let bound = geom_bind.transform_point(&nalgebra::Point3::from(p.map(f64::from))).coords.into();
            for slot in 0..k {
                if w.joint_weights[i * k + slot] != 0.0 {
                    boxes[w.joint_indices[i * k + slot] as usize].add(bound);
                }
            }
        }
    }
    for frame in 0..skeleton.frames() {
        for (m, b) in skeleton.skinning_transforms(frame).iter().map(|m| world_from_skel * m).zip(&boxes) {
            let Some((lo, hi)) = b.corners() else { continue };
            for corner in 0..8 {
                let c =
                    nalgebra::Point3::from(std::array::from_fn(|a| if corner >> a & 1 == 0 { lo[a] } else { hi[a] }));
                bounds.add(m.transform_point(&c).coords.into());
            }
        }
    }
    bounds.corners()
}

/// The top three rows of an affine matrix, row-major.
type Affine = [[f64; 4]; 3];

fn affine(m: &Matrix4<f64>) -> Affine {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

/// Skins `points` by `weights` under `transforms` (from [`Skeleton::skinning_transforms`]) after the
/// geometry's bind transform `geom_bind`; the result is in skeleton space (or in whatever space
/// `transforms` map to, when they are premultiplied by a placement).
pub fn skin_points_lbs(
    points: &[[f32; 3]],
    weights: &Weights,
    transforms: &[Matrix4<f64>],
    geom_bind: &Matrix4<f64>,
) -> Vec<[f32; 3]> {
    let k = weights.element_size;
    // One affine map per joint, the bind transform folded in.
    let maps: Vec<Affine> = transforms.iter().map(|m| affine(&(m * geom_bind))).collect();
    points
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let (x, y, z) = (p[0] as f64, p[1] as f64, p[2] as f64);
            let mut out = [0f64; 3];
            for slot in 0..k {
                let w = weights.joint_weights[i * k + slot] as f64;
                if w != 0.0 {
                    let m = &maps[weights.joint_indices[i * k + slot] as usize];
                    for (o, row) in out.iter_mut().zip(m) {
                        *o += w * (row[0] * x + row[1] * y + row[2] * z + row[3]);
                    }
                }
            }
            [out[0] as f32, out[1] as f32, out[2] as f32]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    #[test]
    fn bind_pose_is_identity_and_blends_are_linear() {
        let bind = [Matrix4::identity(), Translation3::new(0.0, 1.0, 0.0).to_homogeneous()];
        let weights =
            Weights { element_size: 2, joint_indices: vec![0, 1, 1, 0], joint_weights: vec![0.5, 0.5, 1.0, 0.0] };
        let pts = [[0.0, 1.0, 0.0], [1.0, 1.0, 0.0]];
        let skinning = |world: &[Matrix4<f64>]| -> Vec<Matrix4<f64>> {
            world.iter().zip(&bind).map(|(w, b)| w * b.try_inverse().unwrap()).collect()
        };
        let at_bind = skin_points_lbs(&pts, &weights, &skinning(&bind), &Matrix4::identity());
        assert_eq!(at_bind, pts.to_vec());
        // Joint 1 turns a quarter about Z at its own position: point 1 (weight 1) swings to
        // (0, 2, 0); point 0, sitting on the joint, stays whatever the blend.
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let world = [Matrix4::identity(), Translation3::new(0.0, 1.0, 0.0).to_homogeneous() * turn.to_homogeneous()];
        let moved = skin_points_lbs(&pts, &weights, &skinning(&world), &Matrix4::identity());
        assert!((moved[1][0] - 0.0).abs() < 1e-6 && (moved[1][1] - 2.0).abs() < 1e-6);
        assert!((moved[0][1] - 1.0).abs() < 1e-6 && moved[0][0].abs() < 1e-6);
    }

    #[test]
    fn clip_bounds_hold_every_skinned_point_exactly_or_conservatively() {
        let s = crate::model::skeleton::tests::swinging_file(20, |t| 0.6 * (0.3 * t).sin());
        let pts: Vec<[f32; 3]> = (0..30).map(|i| [0.1 * (i % 5) as f32 - 0.2, 0.05 * i as f32, 0.02]).collect();
        let weights = Weights {
            element_size: 2,
            joint_indices: (0..30).flat_map(|_| [0, 1]).collect(),
            joint_weights: (0..30).flat_map(|i| [1.0 - i as f32 / 29.0, i as f32 / 29.0]).collect(),
        };
        let identity = Matrix4::identity();
        let meshes = [(pts.as_slice(), &weights, &identity)];
        let (lo, hi) = clip_bounds_within(&s, &identity, meshes, usize::MAX).unwrap();
        let (blo, bhi) = clip_bounds_within(&s, &identity, meshes, 0).unwrap();
        let mut reach = Bounds::default();
        for f in 0..s.frames() {
            skin_points_lbs(&pts, &weights, &s.skinning_transforms(f), &Matrix4::identity())
                .iter()
                .for_each(|q| reach.add(q.map(f64::from)));
        }
        let (rlo, rhi) = reach.corners().unwrap();
        for c in 0..3 {
            // Exact: the skinned points' own box (to f32 rounding); bounded: holds it.
            assert!((lo[c] - rlo[c]).abs() < 1e-6 && (hi[c] - rhi[c]).abs() < 1e-6);
            assert!(blo[c] <= rlo[c] + 1e-6 && bhi[c] >= rhi[c] - 1e-6, "{blo:?} {bhi:?} {rlo:?} {rhi:?}");
        }
    }
}
