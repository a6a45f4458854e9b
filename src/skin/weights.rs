//! Distance-based skin weights, in the manner of Maya's smooth bind by closest distance: each
//! point is weighted to the bones (branch segments at the bind pose) by `(1 / d)^dropoff`, the
//! strongest `max_influences` kept and normalised to sum to 1.
//!
//! Every point is compared with every bone, in parallel over points: a skeleton has tens to a
//! few hundred bones, and a flat pass over them, in cache and without branches, is faster than
//! querying a spatial index for the nearest few (a 1M-point mesh against 64 bones takes well
//! under the 2 s budget on two cores, `tools/bench_bind.py`).

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::model::mesh::{pieces, polygons, sides};

/// A bone: the segment from `start` to `end` at the bind pose, in skeleton space, and the joint
/// whose motion it follows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bone {
    pub joint: usize,
    pub start: Vector3<f64>,
    pub end: Vector3<f64>,
}

/// The binding choices.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightOptions {
    pub dropoff: f64,
    pub max_influences: usize,
    /// Passes of averaging each point's weights with its mesh neighbours'.
    pub smooth: usize,
    /// Bind every connected piece wholly to the strongest bone of its attachment point (its
    /// point nearest a bone), so that it moves rigidly.
    pub rigid_parts: bool,
}

impl Default for WeightOptions {
    fn default() -> Self {
        Self { dropoff: 4.0, max_influences: 4, smooth: 0, rigid_parts: false }
    }
}

pub use crate::model::weights::Weights;
use crate::model::weights::keep_strongest;

/// The `k` nearest bones of `p` and their weights, strongest first, normalised; and the
/// nearest distance. Distances are kept in a small sorted array: no allocation per bone.
fn raw_weights(p: &Vector3<f64>, bones: &[Prepared], o: &WeightOptions, floor: f64) -> (Vec<(u32, f64)>, f64) {
    let k = o.max_influences.min(bones.len());
    let mut best = [(f64::INFINITY, 0u32); 16];
    for b in bones {
        let ap = p - b.start;
        let t = (ap.dot(&b.axis) * b.inverse_length2).clamp(0.0, 1.0);
        let d2 = (ap - b.axis * t).norm_squared();
        if d2 < best[k - 1].0 {
            let mut i = k - 1;
            while i > 0 && best[i - 1].0 > d2 {
                best[i] = best[i - 1];
                i -= 1;
            }
            best[i] = (d2, b.joint);
        }
    }
    let nearest = best[0].0.sqrt().max(floor);
    // Relative to the nearest, so that (1/d)^dropoff cannot underflow for far points; a whole
    // dropoff (the default 4) by repeated multiplication, the same to rounding and far cheaper.
    let whole = (o.dropoff.fract() == 0.0 && o.dropoff.abs() <= 64.0).then_some(o.dropoff as i32);
    let power = |x: f64| whole.map_or_else(|| x.powf(o.dropoff), |n| x.powi(n));
    let mut w: Vec<(u32, f64)> =
        best[..k].iter().map(|&(d2, joint)| (joint, power(nearest / d2.sqrt().max(floor)))).collect();
    keep_strongest(&mut w, k);
    (w, nearest)
}

/// A bone made ready for distance queries.
struct Prepared {
    joint: u32,
    start: Vector3<f64>,
    axis: Vector3<f64>,
    inverse_length2: f64,
}

/// Weights for `points` (skeleton space), whose polygons `faces` (counts, indices) tie them into
/// neighbours and pieces; `rigid_pieces` (per point, a piece number: a point instancer's
/// instances) are bound rigidly whatever `o` says, each wholly to the bone nearest it.
pub fn compute_weights(
    points: &[Vector3<f64>],
    faces: (&[u32], &[u32]),
    bones: &[Bone],
    o: &WeightOptions,
    rigid_pieces: Option<&[u32]>,
) -> Result<Weights> {
    if bones.is_empty() {
        return Err(Error::invalid("skeleton", "it has no bones to bind to"));
    }
    if !(o.dropoff.is_finite() && o.dropoff > 0.0) {
        return Err(Error::option("dropoff", format!("{} is not a positive number", o.dropoff)));
    }
    if o.max_influences == 0 || o.max_influences > 16 {
        return Err(Error::option("max_influences", format!("{}; give 1 to 16", o.max_influences)));
    }
    let size = bones.iter().flat_map(|b| [b.start.norm(), b.end.norm()]).fold(0.0, f64::max).max(1e-9);
    let floor = 1e-6 * size;
    let prepared: Vec<Prepared> = bones
        .iter()
        .map(|b| {
            let axis = b.end - b.start;
            let l2 = axis.norm_squared();
            Prepared {
                joint: b.joint as u32,
                start: b.start,
                axis,
                inverse_length2: if l2 > 0.0 { 1.0 / l2 } else { 0.0 },
            }
        })
        .collect();
    let (mut per_point, nearest): (Vec<Vec<(u32, f64)>>, Vec<f64>) =
        points.par_iter().map(|p| raw_weights(p, &prepared, o, floor)).unzip();
    let (counts, indices) = faces;
    if o.smooth > 0 {
        let neighbours = neighbours(points.len(), counts, indices);
        for _ in 0..o.smooth {
            per_point = (0..points.len())
                .into_par_iter()
                .map(|i| {
                    let mut acc: Vec<(u32, f64)> = per_point[i].clone();
                    for &j in &neighbours[i] {
                        for &(joint, w) in &per_point[j as usize] {
                            match acc.iter_mut().find(|x| x.0 == joint) {
                                Some(x) => x.1 += w,
                                None => acc.push((joint, w)),
                            }
                        }
                    }
                    keep_strongest(&mut acc, o.max_influences);
                    acc
                })
                .collect();
        }
    }
    let rigid = o.rigid_parts || rigid_pieces.is_some();
    if rigid {
        let piece = match rigid_pieces {
            Some(given) => given.iter().map(|&p| p as usize).collect(),
            None => pieces(points.len(), counts, indices),
        };
        let mut anchor: std::collections::HashMap<usize, usize> = std::collections::HashMap::new();
        for (i, &p) in piece.iter().enumerate() {
            let a = anchor.entry(p).or_insert(i);
            if nearest[i] < nearest[*a] {
                *a = i;
            }
        }
        // One joint per piece: a blend of rigid transforms is not rigid, a single one is.
        per_point = piece.iter().map(|p| vec![(per_point[anchor[p]][0].0, 1.0)]).collect();
    }
    // A rigid binding has one influence a point: written so, the binding is a quarter the size.
    let k = if rigid { 1 } else { o.max_influences };
    let mut out = Weights {
        element_size: k,
        joint_indices: vec![0; points.len() * k],
        joint_weights: vec![0.0; points.len() * k],
    };
    for (i, w) in per_point.iter().enumerate() {
        for (slot, &(joint, weight)) in w.iter().enumerate() {
            out.joint_indices[i * k + slot] = joint;
            out.joint_weights[i * k + slot] = weight as f32;
        }
    }
    Ok(out)
}

/// Each point's neighbours along polygon edges.
fn neighbours(n: usize, counts: &[u32], indices: &[u32]) -> Vec<Vec<u32>> {
    let mut out = vec![Vec::new(); n];
    for (a, b) in polygons(counts, indices).flat_map(sides) {
        out[a as usize].push(b);
        out[b as usize].push(a);
    }
    for v in &mut out {
        v.sort_unstable();
        v.dedup();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::mesh::segment_distance;

    #[test]
    fn nearer_bones_weigh_more_and_weights_sum_to_one() {
        let bones = [
            Bone { joint: 0, start: Vector3::zeros(), end: Vector3::new(0.0, 1.0, 0.0) },
            Bone { joint: 1, start: Vector3::new(0.0, 1.0, 0.0), end: Vector3::new(1.0, 1.0, 0.0) },
        ];
        assert!((segment_distance(&Vector3::new(0.5, 0.5, 0.0), &bones[0].start, &bones[0].end) - 0.5).abs() < 1e-12);
        let points = [Vector3::new(0.1, 0.5, 0.0), Vector3::new(0.5, 1.1, 0.0), Vector3::new(0.0, 0.5, 0.0)];
        let w = compute_weights(
            &points,
            (&[], &[]),
            &bones,
            &WeightOptions { max_influences: 2, ..Default::default() },
            None,
        )
        .unwrap();
        // Point 0: 0.1 from bone 0, 0.5 from bone 1: weights 0.5^4 : 0.1^4 inverted.
        let expect0 = 1.0 / (1.0 + (0.1f64 / 0.5).powi(4));
        assert_eq!(w.joint_indices[0..2], [0, 1]);
        assert!((w.joint_weights[0] as f64 - expect0).abs() < 1e-6);
        assert_eq!(w.joint_indices[2], 1);
        // On a bone: all to it.
        assert!((w.joint_weights[4] - 1.0).abs() < 1e-6);
        for p in w.joint_weights.chunks(2) {
            assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn rigid_parts_share_their_anchor_weights_and_smoothing_mixes() {
        let bones = [
            Bone { joint: 0, start: Vector3::zeros(), end: Vector3::new(1.0, 0.0, 0.0) },
            Bone { joint: 3, start: Vector3::new(0.0, 2.0, 0.0), end: Vector3::new(1.0, 2.0, 0.0) },
        ];
        // A quad from near bone 0 up towards bone 1.
        let points =
            [[0.0, 0.1, 0.0], [0.2, 0.1, 0.0], [0.2, 1.5, 0.0], [0.0, 1.5, 0.0]].map(|p: [f64; 3]| Vector3::from(p));
        let faces: (&[u32], &[u32]) = (&[4], &[0, 1, 2, 3]);
        let rigid =
            compute_weights(&points, faces, &bones, &WeightOptions { rigid_parts: true, ..Default::default() }, None)
                .unwrap();
        let k = rigid.element_size;
        for i in 0..4 {
            assert_eq!(rigid.joint_weights[i * k..i * k + k], [1.0], "one influence a point");
            assert_eq!(rigid.joint_indices[i * k], 0, "the piece's anchor is nearest bone 0");
        }
        let plain = compute_weights(&points, faces, &bones, &WeightOptions::default(), None).unwrap();
        let smooth =
            compute_weights(&points, faces, &bones, &WeightOptions { smooth: 3, ..Default::default() }, None).unwrap();
        let top = |w: &Weights, i: usize| w.joint_weights[i * w.element_size];
        assert!(top(&smooth, 0) < top(&plain, 0), "smoothing pulls the bottom towards the top's bone");
        assert_eq!(pieces(4, &[4], &[0, 1, 2, 3]), vec![0; 4]);
        assert!(compute_weights(&points, faces, &[], &WeightOptions::default(), None).is_err());
    }
}
