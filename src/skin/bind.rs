//! `windcap bind`: an extracted skeleton fitted to a plant mesh and bound to it by distance.
//!
//! The skeleton is the model [`crate::model::Skeleton`]. The fit is a similarity
//! `world_from_skel` ([`compute_placement`]) baked into the skeleton's joints
//! ([`Skeleton::placed`]), so the placed skeleton lives in the mesh's own space: the weights
//! are computed there, against the branch bones at the bind pose, and the meshes skin with the
//! identity as their `geomBindTransform`.

use nalgebra::{Matrix4, Vector3};

use crate::error::{Error, Result};
use crate::mesh::Model;
use crate::model::{JointKind, Skeleton};
use crate::skin::weights::{Bone, WeightOptions, Weights, compute_weights};

/// How the skeleton is placed on the mesh.
#[derive(Debug, Clone, PartialEq)]
pub enum Placement {
    /// The skeleton's base on the mesh's lowest centre, scaled to the mesh's height.
    Height,
    /// The skeleton's bounding box onto the mesh's: centres matched, scaled by the diagonals.
    Bbox,
    /// As it is.
    None,
    /// This `world_from_skel` matrix (column vectors).
    Matrix(Matrix4<f64>),
}

/// How `bind` places the skeleton when told nothing.
pub const DEFAULT_PLACEMENT: Placement = Placement::Height;

/// The branch bones at the bind pose, in skeleton space.
pub fn bones(s: &Skeleton) -> Vec<Bone> {
    s.joints
        .iter()
        .enumerate()
        .filter(|(_, j)| j.kind == JointKind::Branch)
        .map(|(k, j)| {
            let t = &s.bind_transforms[k];
            Bone { joint: k, start: t.translation, end: t.translation + t.rotation * Vector3::new(0.0, j.length, 0.0) }
        })
        .collect()
}

/// The skeleton's extent at the bind pose: every joint and every branch's end.
fn skeleton_bounds(s: &Skeleton) -> (Vector3<f64>, Vector3<f64>) {
    let b = crate::bounds::Bounds::of(bones(s).iter().flat_map(|b| [b.start.into(), b.end.into()]));
    (Vector3::from(b.lo), Vector3::from(b.hi))
}

/// The `world_from_skel` transform that `placement` asks for.
pub fn compute_placement(s: &Skeleton, model: &Model, placement: &Placement) -> Result<Matrix4<f64>> {
    let (mlo, mhi) = model.bounds();
    let (mlo, mhi) = (Vector3::from(mlo.map(f64::from)), Vector3::from(mhi.map(f64::from)));
    let (slo, shi) = skeleton_bounds(s);
    let similarity = |scale: f64, from: Vector3<f64>, to: Vector3<f64>| -> Result<Matrix4<f64>> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(Error::option("placement", "the mesh or the skeleton has no extent to scale by"));
        }
        Ok(Matrix4::new_translation(&(to - from * scale)) * Matrix4::new_scaling(scale))
    };
    match placement {
        Placement::None => Ok(Matrix4::identity()),
        Placement::Matrix(m) => {
            if m.try_inverse().is_none() {
                return Err(Error::option("world_from_skel", "the matrix is not invertible"));
            }
            Ok(*m)
        }
        Placement::Height => {
            let base = Vector3::new(0.5 * (mlo.x + mhi.x), mlo.y, 0.5 * (mlo.z + mhi.z));
            // The skeleton's base is its origin; its height is its highest point above it.
            similarity((mhi.y - mlo.y) / shi.y, Vector3::zeros(), base)
        }
        Placement::Bbox => similarity((mhi - mlo).norm() / (shi - slo).norm(), 0.5 * (slo + shi), 0.5 * (mlo + mhi)),
    }
}

/// Binds every mesh of `model` to the placed skeleton `s` (in the mesh's space): each mesh's
/// weights.
pub fn bind_model(s: &Skeleton, model: &Model, o: &WeightOptions) -> Result<Vec<Weights>> {
    let bones = bones(s);
    let bar = crate::progress::bar(model.meshes.len(), "bind");
    let out = model
        .meshes
        .iter()
        .map(|m| {
            let points: Vec<Vector3<f64>> =
                m.points.iter().map(|p| Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)).collect();
            let faces = (m.face_vertex_counts.as_slice(), m.face_vertex_indices.as_slice());
            let weights = compute_weights(&points, faces, &bones, o, m.rigid_pieces.as_deref())?;
            bar.inc(1);
            Ok(weights)
        })
        .collect::<Result<Vec<_>>>();
    bar.finish_and_clear();
    out
}
