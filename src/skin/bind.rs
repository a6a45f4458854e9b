//! `windcap bind`: an extracted skeleton fitted to a plant mesh and bound to it by distance.
//!
//! The skeleton comes from the `.json` beside the given skeleton asset (the same joints and
//! poses, in a form windcap reads back exactly). The fit is a similarity (uniform scale, then
//! translation) `world_from_skel` put on the `Skeleton` prim; each mesh's
//! `geomBindTransform` is its inverse, so the meshes stay where they are at the bind pose and
//! the weights are computed in skeleton space, against the branch bones at the bind pose.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix4, Point3, Vector3};

use crate::error::{Error, Result};
use crate::mesh::Model;
use crate::skeleton::animation::Transform;
use crate::skeleton::json::{SkeletonFile, Trs};
use crate::skin::lbs::{skin_points_lbs, skinning_transforms};
use crate::skin::weights::{Bone, WeightOptions, Weights, compute_weights};

/// How the skeleton is placed on the mesh.
#[derive(Debug, Clone, PartialEq)]
pub enum Fit {
    /// The skeleton's base on the mesh's lowest centre, scaled to the mesh's height.
    Height,
    /// The skeleton's bounding box onto the mesh's: centres matched, scaled by the diagonals.
    Bbox,
    /// As it is.
    None,
    /// This `world_from_skel` matrix (column vectors).
    Matrix(Matrix4<f64>),
}

/// The skeleton as bind reads it.
#[derive(Debug, Clone)]
pub struct BoundSkeleton {
    pub file: SkeletonFile,
    pub joints: Vec<String>,
    pub bind: Vec<Transform>,
    pub rest: Vec<Transform>,
    pub local: Vec<Vec<Transform>>,
    pub world: Vec<Vec<Transform>>,
}

/// Reads the skeleton of the asset `skeleton_usda` (its default level of detail) from the
/// `.json` written beside it.
pub fn read_skeleton(skeleton_usda: &Path) -> Result<BoundSkeleton> {
    Ok(BoundSkeleton::from_file(crate::skeleton::json::read_skeleton_file(skeleton_usda)?))
}

/// The matrix (column vectors) of `t`.
pub fn matrix(t: &Transform) -> Matrix4<f64> {
    t.rotation.to_homogeneous().append_translation(&t.translation)
}

impl BoundSkeleton {
    /// One level of detail of a skeleton file (its own `levels_of_detail` dropped).
    pub fn from_file(mut file: SkeletonFile) -> Self {
        file.levels_of_detail.clear();
        let pose = |p: &[Trs]| p.iter().map(Transform::from).collect::<Vec<_>>();
        Self {
            joints: file.joints.iter().map(|j| j.name.clone()).collect(),
            bind: pose(&file.bind_transforms),
            rest: pose(&file.rest_transforms),
            local: file.animation.iter().map(|a| pose(&a.local)).collect(),
            world: file.animation.iter().map(|a| pose(&a.world)).collect(),
            file,
        }
    }
}

/// The branch bones at the bind pose, in skeleton space.
pub fn bones(s: &BoundSkeleton) -> Vec<Bone> {
    s.file
        .joints
        .iter()
        .enumerate()
        .filter(|(_, j)| j.kind == "branch")
        .map(|(k, j)| {
            let t = &s.bind[k];
            Bone { joint: k, start: t.translation, end: t.translation + t.rotation * Vector3::new(0.0, j.length, 0.0) }
        })
        .collect()
}

/// The skeleton's extent at the bind pose: every joint and every branch's end.
fn skeleton_bounds(s: &BoundSkeleton) -> (Vector3<f64>, Vector3<f64>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for b in bones(s) {
        for p in [b.start, b.end] {
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
    }
    (lo, hi)
}

/// The `world_from_skel` transform that `fit` asks for.
pub fn fit_transform(s: &BoundSkeleton, model: &Model, fit: &Fit) -> Result<Matrix4<f64>> {
    let (mlo, mhi) = model.bounds();
    let (mlo, mhi) = (Vector3::from(mlo.map(f64::from)), Vector3::from(mhi.map(f64::from)));
    let (slo, shi) = skeleton_bounds(s);
    let similarity = |scale: f64, from: Vector3<f64>, to: Vector3<f64>| -> Result<Matrix4<f64>> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(Error::invalid("--fit", "the mesh or the skeleton has no extent to scale by"));
        }
        Ok(Matrix4::new_translation(&(to - from * scale)) * Matrix4::new_scaling(scale))
    };
    match fit {
        Fit::None => Ok(Matrix4::identity()),
        Fit::Matrix(m) => {
            if m.try_inverse().is_none() {
                return Err(Error::invalid("--skeleton-transform", "the matrix is not invertible"));
            }
            Ok(*m)
        }
        Fit::Height => {
            let base = Vector3::new(0.5 * (mlo.x + mhi.x), mlo.y, 0.5 * (mlo.z + mhi.z));
            // The skeleton's base is its origin; its height is its highest point above it.
            similarity((mhi.y - mlo.y) / shi.y, Vector3::zeros(), base)
        }
        Fit::Bbox => similarity((mhi - mlo).norm() / (shi - slo).norm(), 0.5 * (slo + shi), 0.5 * (mlo + mhi)),
    }
}

/// One mesh's binding.
#[derive(Debug, Clone)]
pub struct BoundMesh {
    pub weights: Weights,
}

/// Binds every mesh of `model` to `s`, placed by `world_from_skel`.
pub fn bind_model(
    s: &BoundSkeleton,
    model: &Model,
    world_from_skel: &Matrix4<f64>,
    o: &WeightOptions,
) -> Result<Vec<BoundMesh>> {
    let skel_from_world =
        world_from_skel.try_inverse().ok_or_else(|| Error::invalid("--fit", "the fit is not invertible"))?;
    let bones = bones(s);
    let bar = crate::progress::bar(model.meshes.len(), "bind");
    let out = model
        .meshes
        .iter()
        .map(|m| {
            let points: Vec<Vector3<f64>> = m
                .points
                .iter()
                .map(|p| skel_from_world.transform_point(&Point3::new(p[0] as f64, p[1] as f64, p[2] as f64)).coords)
                .collect();
            let weights = compute_weights(&points, (&m.face_vertex_counts, &m.face_vertex_indices), &bones, o)?;
            bar.inc(1);
            Ok(BoundMesh { weights })
        })
        .collect::<Result<Vec<_>>>();
    bar.finish_and_clear();
    out
}

/// The skinned points of every mesh at clip frame `frame`, in world space (the skeleton-space
/// result of [`skin_points_lbs`], taken through `world_from_skel`).
pub fn skinned_frame(
    s: &BoundSkeleton,
    model: &Model,
    bound: &[BoundMesh],
    world_from_skel: &Matrix4<f64>,
    frame: usize,
) -> Vec<Vec<[f32; 3]>> {
    let world: Vec<Matrix4<f64>> = s.world[frame].iter().map(matrix).collect();
    let bind: Vec<Matrix4<f64>> = s.bind.iter().map(matrix).collect();
    // Skeleton space to world folded into every joint's map: one affine map per influence.
    let transforms: Vec<Matrix4<f64>> =
        skinning_transforms(&world, &bind).iter().map(|m| world_from_skel * m).collect();
    let geom_bind = world_from_skel.try_inverse().unwrap_or_else(Matrix4::identity);
    model
        .meshes
        .iter()
        .zip(bound)
        .map(|(m, b)| skin_points_lbs(&m.points, &b.weights, &transforms, &geom_bind))
        .collect()
}

/// `to` relative to the folder `from_dir`, when both resolve; otherwise `to` made absolute.
pub fn relative_path(from_dir: &Path, to: &Path) -> PathBuf {
    let (Ok(from), Ok(to_abs)) = (std::fs::canonicalize(from_dir), std::fs::canonicalize(to)) else {
        return to.to_path_buf();
    };
    let (a, b): (Vec<_>, Vec<_>) = (from.components().collect(), to_abs.components().collect());
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..a.len() {
        out.push("..");
    }
    for c in &b[common..] {
        out.push(c);
    }
    out
}
