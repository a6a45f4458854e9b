//! What glTF holds per vertex and per joint, as `mesh::gltf_out` writes it: accessor bounds,
//! tangent frames for normal maps, unit rotations, and the strongest four influences by the
//! USD's own rule.

use crate::model::Transform;
use crate::model::weights::{Weights, keep_strongest};

/// The influences a glTF vertex holds (`JOINTS_0`, `WEIGHTS_0`).
pub(super) const GLTF_INFLUENCES: usize = 4;

/// The per-component bounds of `values`, `width` floats an element.
pub(super) fn float_bounds(values: &[f32], width: usize) -> (Vec<f32>, Vec<f32>) {
    let (mut lo, mut hi) = (vec![f32::INFINITY; width], vec![f32::NEG_INFINITY; width]);
    for c in values.chunks_exact(width) {
        for k in 0..width {
            lo[k] = lo[k].min(c[k]);
            hi[k] = hi[k].max(c[k]);
        }
    }
    (lo, hi)
}

/// Per vertex, the tangent of the UV map's u direction in glTF's texture space (`(u, 1 - t)`),
/// made orthogonal to the vertex's normal and of unit length, and the handedness of the
/// bitangent in `w` (+1 or -1): summed over the triangles around the vertex, weighted by their
/// area in space. Where the UVs do not span the vertex's triangles, any unit vector across the
/// normal.
pub(super) fn vertex_tangents(
    points: &[[f32; 3]],
    normals: &[[f32; 3]],
    uvs: &[[f32; 2]],
    triangles: &[u32],
) -> Vec<[f32; 4]> {
    use nalgebra::Vector3;
    let v3 = |p: &[f32; 3]| Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
    let uv = |k: usize| [uvs[k][0] as f64, 1.0 - uvs[k][1] as f64];
    let (mut tangent, mut bitangent) = (vec![Vector3::zeros(); points.len()], vec![Vector3::zeros(); points.len()]);
    for t in triangles.chunks_exact(3) {
        let [a, b, c] = [t[0] as usize, t[1] as usize, t[2] as usize];
        let (e1, e2) = (v3(&points[b]) - v3(&points[a]), v3(&points[c]) - v3(&points[a]));
        let (ua, ub, uc) = (uv(a), uv(b), uv(c));
        let (du1, dv1, du2, dv2) = (ub[0] - ua[0], ub[1] - ua[1], uc[0] - ua[0], uc[1] - ua[1]);
        let det = du1 * dv2 - du2 * dv1;
        if det.abs() < 1e-20 {
            continue;
        }
        // Weighted by the triangle's area: (e1 dv2 - e2 dv1) / det is per unit of u.
        let area = e1.cross(&e2).norm();
        let (tu, tv) = ((e1 * dv2 - e2 * dv1) / det, (e2 * du1 - e1 * du2) / det);
        let (tu, tv) = (tu.try_normalize(1e-30).unwrap_or_default(), tv.try_normalize(1e-30).unwrap_or_default());
        for k in [a, b, c] {
            tangent[k] += tu * area;
            bitangent[k] += tv * area;
        }
    }
    (0..points.len())
        .map(|k| {
            let n = v3(&normals[k]).try_normalize(1e-30).unwrap_or_else(Vector3::y);
            let across = if n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
            let t = tangent[k] - n * n.dot(&tangent[k]);
            let t = t.try_normalize(1e-12).unwrap_or_else(|| (across - n * n.dot(&across)).normalize());
            let w = if n.cross(&t).dot(&bitangent[k]) < 0.0 { -1.0 } else { 1.0 };
            [t.x as f32, t.y as f32, t.z as f32, w]
        })
        .collect()
}

/// A transform's translation and rotation as glTF holds them: the rotation a unit quaternion
/// `[x, y, z, w]` to `f32` precision, each component within [-1, 1].
pub(super) fn trs(t: &Transform) -> ([f32; 3], [f32; 4]) {
    let q = t.rotation.quaternion();
    let n = q.norm();
    let unit = [q.i, q.j, q.k, q.w].map(|c| ((c / n) as f32).clamp(-1.0, 1.0));
    (t.translation.map(|v| v as f32).into(), unit)
}

/// Per vertex, `w`'s influences as the USD holds them, in its order, where they fit in
/// `GLTF_INFLUENCES` slots; where they do not, the strongest, renormalised by the USD's own rule
/// for its `--max-influences`: their joints (an unused slot joint 0) and weights, as `JOINTS_0`
/// and `WEIGHTS_0` bytes.
pub(super) fn influences(w: &Weights, points: usize) -> (Vec<u8>, Vec<u8>) {
    let k = w.element_size;
    let (mut joints, mut weights) = (Vec::with_capacity(8 * points), Vec::with_capacity(16 * points));
    let mut pairs = Vec::with_capacity(k);
    for v in 0..points {
        pairs.clear();
        pairs.extend((0..k).map(|s| (w.joint_indices[v * k + s], f64::from(w.joint_weights[v * k + s]))));
        pairs.retain(|p| p.1 > 0.0);
        if pairs.len() > GLTF_INFLUENCES {
            keep_strongest(&mut pairs, GLTF_INFLUENCES);
        }
        for slot in 0..GLTF_INFLUENCES {
            let (j, wt) = pairs.get(slot).map_or((0, 0.0), |&(j, wt)| (j, wt as f32));
            let j = if wt > 0.0 { j } else { 0 };
            joints.extend((j as u16).to_le_bytes());
            weights.extend(wt.to_le_bytes());
        }
    }
    (joints, weights)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Quaternion, UnitQuaternion, Vector3};

    #[test]
    fn rotations_are_unit_and_within_range_and_bounds_are_per_component() {
        // A quaternion a hair off unit length, as composed rotations come out.
        let q = UnitQuaternion::new_unchecked(Quaternion::new(1.0 + 2e-16, 0.0, 0.0, 1e-17));
        let (t, r) = trs(&Transform { translation: Vector3::new(1.0, 2.0, 3.0), rotation: q });
        assert_eq!((t, r), ([1.0, 2.0, 3.0], [0.0, 0.0, 1e-17, 1.0]));
        assert_eq!(float_bounds(&[1.0, 5.0, -2.0, 3.0, 0.5, 4.0], 2), (vec![-2.0, 3.0], vec![1.0, 5.0]));
    }

    #[test]
    fn influences_keep_the_strongest_four_and_pad_with_joint_0() {
        // Two points of five influences: one with five, one all on joint 3.
        let w = Weights {
            element_size: 5,
            joint_indices: vec![4, 1, 7, 2, 9, 3, 5, 6, 8, 2],
            joint_weights: vec![0.1, 0.4, 0.05, 0.25, 0.2, 1.0, 0.0, 0.0, 0.0, 0.0],
        };
        let (joints, weights) = influences(&w, 2);
        let joints: Vec<u16> = joints.chunks(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect();
        let weights: Vec<f32> = weights.chunks(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
        assert_eq!(joints, [1, 2, 9, 4, 3, 0, 0, 0]);
        let kept = 0.4f32 as f64 + 0.25f32 as f64 + 0.2f32 as f64 + 0.1f32 as f64;
        let expected: Vec<f32> = [0.4f32, 0.25, 0.2, 0.1].iter().map(|&v| (f64::from(v) / kept) as f32).collect();
        assert_eq!(&weights[..4], expected.as_slice());
        assert_eq!(&weights[4..], [1.0, 0.0, 0.0, 0.0]);
        // The structure binding's two, a point's branch then its parent, stay in that order
        // whichever is stronger.
        let w = Weights { element_size: 2, joint_indices: vec![5, 2], joint_weights: vec![0.25, 0.75] };
        let (joints, weights) = influences(&w, 1);
        assert_eq!(joints, [5, 0, 2, 0, 0, 0, 0, 0]);
        assert_eq!(
            weights.chunks(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect::<Vec<_>>(),
            [0.25, 0.75, 0.0, 0.0]
        );
    }

    #[test]
    fn a_quads_tangent_runs_along_u_with_the_handedness_of_v() {
        // A unit quad in the XY plane facing +Z, u along +X and t along +Y: glTF's v runs down
        // (1 - t), so its bitangent points along -Y and the frame is left-handed (w = -1).
        let points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        let normals = [[0.0, 0.0, 1.0]; 4];
        let uvs = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let tangents = vertex_tangents(&points, &normals, &uvs, &[0, 1, 2, 0, 2, 3]);
        assert!(tangents.iter().all(|t| *t == [1.0, 0.0, 0.0, -1.0]), "{tangents:?}");
    }
}
