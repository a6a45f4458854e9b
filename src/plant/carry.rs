//! Which joint carries each point of a branch: the segment of its branch's axis it projects
//! onto, blending into the joint before near each joint (into the branch's parent near its
//! base), so that a stem bends along its length and across its junction without tearing.

use super::{BAND_SHARE, BLEND_SHARE, PlantBranch, PointOwner, V3, axis};

/// How one branch carries its points.
pub(super) struct StemCarrier {
    number: u32,
    axis: Vec<V3>,
    joints: Vec<(f64, f64)>,
    blend: f64,
    rigid_base: bool,
}

impl StemCarrier {
    /// Branch `b`, numbered `number`; `rigid_base`: whether it is a piece of its own, rigid
    /// where it meets its parent.
    pub(super) fn new(b: &PlantBranch, number: u32, rigid_base: bool, height: f64) -> Self {
        let axis = b.axis();
        // Blended across the joint at the base over a share of the branch's length: the bend
        // spread along it stretches it less.
        let blend = (BAND_SHARE * height).max(BLEND_SHARE * b.length()).max(1e-12);
        StemCarrier { number, joints: joint_arcs(&axis), axis, blend, rigid_base }
    }

    /// What carries the branch's point `p`.
    pub(super) fn carry(&self, p: &V3) -> PointOwner {
        let (_, arc) = axis::project(&self.axis, p);
        let owner = carried_at(&self.joints, arc, self.blend, self.number);
        match owner.segment == 0 && self.rigid_base {
            true => PointOwner { to_parent: 0.0, ..owner },
            false => owner,
        }
    }
}

/// Each joint's arc length along `axis` (its first at 0) and how far either side of it points
/// blend across it: half the shorter of its two segments, so that a bend spreads over them.
fn joint_arcs(axis: &[V3]) -> Vec<(f64, f64)> {
    let arcs = axis::arcs(axis);
    let length = |i: usize| arcs[i + 1] - arcs[i];
    (0..arcs.len() - 1).map(|i| (arcs[i], if i == 0 { 0.0 } else { 0.5 * length(i).min(length(i - 1)) })).collect()
}

/// What carries a point at `arc` along branch `branch`'s axis with `joints` (from
/// [`joint_arcs`]): the segment whose joint it is past or near, and the share of the joint
/// before; at the base, blending over `blend` from the pivot.
fn carried_at(joints: &[(f64, f64)], arc: f64, blend: f64, branch: u32) -> PointOwner {
    let segment = joints.iter().rposition(|&(at, reach)| arc >= at - reach).unwrap_or(0);
    let (at, reach) = joints[segment];
    let to_parent = match segment {
        0 => 1.0 - (arc / blend).clamp(0.0, 1.0),
        _ => (0.5 * (1.0 - (arc - at) / reach.max(1e-12))).clamp(0.0, 1.0),
    };
    PointOwner { branch, segment: segment as u16, to_parent: to_parent as f32 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stem(bends: Vec<V3>) -> PlantBranch {
        PlantBranch {
            parent: Some(0),
            order: 1,
            base: V3::zeros(),
            bends,
            end: V3::new(0.0, 2.0, 0.0),
            parent_segment: 0,
            thickness: 0.01,
            leaves: 0,
        }
    }

    #[test]
    fn a_point_blends_across_the_joint_it_is_near_and_into_the_parent_at_the_base() {
        // Joints at 0 and 1 (segments of 1 and 1): the middle joint blends over 0.5 either side;
        // the base over 0.3 of the stem's length of 2, 0.6.
        let c = StemCarrier::new(&stem(vec![V3::new(0.0, 1.0, 0.0)]), 3, false, 10.0);
        let at = |y: f64| c.carry(&V3::new(0.05, y, 0.0));
        assert_eq!(at(0.0), PointOwner { branch: 3, segment: 0, to_parent: 1.0 });
        assert_eq!(at(0.3), PointOwner { branch: 3, segment: 0, to_parent: 0.5 });
        assert_eq!(at(0.5), PointOwner { branch: 3, segment: 1, to_parent: 1.0 }, "a reach before the joint");
        assert_eq!(at(1.0), PointOwner { branch: 3, segment: 1, to_parent: 0.5 });
        assert_eq!(at(1.25), PointOwner { branch: 3, segment: 1, to_parent: 0.25 });
        assert_eq!(at(1.9), PointOwner { branch: 3, segment: 1, to_parent: 0.0 });
        // A piece of its own is rigid at its base; its later joints still blend.
        let rigid = StemCarrier::new(&stem(vec![V3::new(0.0, 1.0, 0.0)]), 3, true, 10.0);
        assert_eq!(rigid.carry(&V3::new(0.0, 0.1, 0.0)).to_parent, 0.0);
        assert_eq!(rigid.carry(&V3::new(0.0, 1.0, 0.0)).to_parent, 0.5);
    }
}
