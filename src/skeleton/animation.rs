//! From group positions to an animated joint hierarchy with fixed-length branches.
//!
//! Every branch (parent node to child node) is one joint, placed at the branch's start and
//! pointing its local +Y along the branch; every terminal branch also gets a tip joint at its
//! end, which carries the branch's leaves. A branch joint's translation in its parent joint's
//! frame is therefore constant, `(0, parent length, 0)`, and its motion is a rotation curve
//! alone: the lengths are fixed by construction, at each branch's mean length over the clip.
//!
//! The rotation of a branch at frame t is the shortest arc from its frame-0 direction to its
//! direction at t, after the shortest arc from +Y to its frame-0 direction. For branches in the
//! image plane both arcs turn about the axis perpendicular to the image: the paper's polar
//! rotation curve. In 3D they are its spherical coordinates, as quaternions.

use nalgebra::{Unit, UnitQuaternion, Vector3};

use crate::error::{Error, Result};
use crate::model::{Joint, JointKind, Transform, compute_world_transforms};
use crate::skeleton::topology::{Node, NodeKind};

/// A plane edit: turn the motion plane of the branch `joint` by `angle_rad` about its own axis,
/// as it stands at `frame` (the paper's manual 3D edit).
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneEdit {
    pub joint: String,
    pub angle_rad: f64,
    pub frame: usize,
}

/// The animated joints of one cut, as the fit makes them.
#[derive(Debug, Clone)]
pub struct Animation {
    pub joints: Vec<Joint>,
    /// The node of the group tree each joint stands for: a branch joint the branch into that
    /// node, a tip joint that node's end.
    pub nodes: Vec<usize>,
    /// `[frame][joint]` transforms in the parent joint's frame (the root's in world space).
    pub local: Vec<Vec<Transform>>,
    /// `[frame][joint]` world transforms, composed from `local`.
    pub world: Vec<Vec<Transform>>,
}

/// The joints of `nodes` named and ordered as [`name_joints`] does, with the node of each.
pub struct NamedJoints {
    pub joints: Vec<Joint>,
    pub nodes: Vec<usize>,
}

/// Names and orders the joints of `nodes`: a branch joint per node but the base, named after
/// the root (`trunk`), the intermediate groups (`b` and the node index) and the terminal groups
/// (`g` and their label), and a tip joint under each terminal branch, named after it (`g0_tip`).
pub fn name_joints(nodes: &[Node]) -> NamedJoints {
    let mut joints: Vec<Joint> = Vec::new();
    let mut node_of = Vec::new();
    let mut joint_of_node = vec![None; nodes.len()];
    for (i, node) in nodes.iter().enumerate().skip(1) {
        let parent = node.parent.and_then(|p| joint_of_node[p]);
        let name = match &node.kind {
            _ if i == 1 => "trunk".to_string(),
            NodeKind::Terminal { label, .. } => format!("g{label}"),
            _ => format!("b{i}"),
        };
        let path = parent.map_or(name.clone(), |p: usize| format!("{}/{name}", joints[p].name));
        joint_of_node[i] = Some(joints.len());
        joints.push(Joint::new(path.clone(), parent, JointKind::Branch));
        node_of.push(i);
        if matches!(node.kind, NodeKind::Terminal { .. }) {
            joints.push(Joint::new(format!("{path}/{name}_tip"), Some(joints.len() - 1), JointKind::Tip));
            node_of.push(i);
        }
    }
    NamedJoints { joints, nodes: node_of }
}

/// The shortest-arc rotation taking unit `a` to unit `b` (a half turn about a perpendicular
/// axis when they are opposite).
pub fn arc(a: &Vector3<f64>, b: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(a, b).unwrap_or_else(|| {
        let perpendicular = if a.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        UnitQuaternion::from_axis_angle(&Unit::new_normalize(a.cross(&perpendicular)), std::f64::consts::PI)
    })
}

/// Animates `joints` from the world positions of `nodes` (`positions[node][frame]`, scene
/// units), fixing each branch's length at its mean, then applies `edits`.
pub fn animate(
    nodes: &[Node],
    named: NamedJoints,
    positions: &[Vec<Vector3<f64>>],
    edits: &[PlaneEdit],
) -> Result<Animation> {
    let NamedJoints { mut joints, nodes: node_of } = named;
    let frames = positions[0].len();
    // Directions and mean lengths of the branches.
    let mut directions = vec![Vec::new(); joints.len()];
    for (k, j) in joints.iter_mut().enumerate() {
        if j.kind == JointKind::Branch {
            let node = node_of[k];
            let parent = nodes[node].parent.expect("a branch has a parent node");
            let v: Vec<Vector3<f64>> = (0..frames).map(|t| positions[node][t] - positions[parent][t]).collect();
            j.length = v.iter().map(|d| d.norm()).sum::<f64>() / frames as f64;
            if j.length.is_nan() || j.length <= 0.0 {
                return Err(Error::invalid(
                    "skeleton",
                    format!("branch {} has no length: its two ends coincide", j.name),
                ));
            }
            // A branch whose ends meet in some frame keeps its previous direction.
            let mut last = v.iter().find(|d| d.norm() > 0.0).map_or(Vector3::y(), |d| d.normalize());
            directions[k] = v
                .iter()
                .map(|d| {
                    if d.norm() > 1e-12 * j.length {
                        last = d.normalize();
                    }
                    last
                })
                .collect();
        }
    }
    // World rotations from the measured directions.
    let mut measured = vec![vec![UnitQuaternion::identity(); joints.len()]; frames];
    for (k, j) in joints.iter().enumerate() {
        if j.kind == JointKind::Branch {
            let rest = arc(&Vector3::y(), &directions[k][0]);
            for t in 0..frames {
                measured[t][k] = arc(&directions[k][0], &directions[k][t]) * rest;
            }
        }
    }
    let root = joints.iter().position(|j| j.parent.is_none()).map_or(0, |k| node_of[k]);
    let base = nodes[root].parent.expect("the trunk starts at the base");
    let origin: Vec<Vector3<f64>> = (0..frames).map(|t| positions[base][t]).collect();
    compose(NamedJoints { joints, nodes: node_of }, &measured, &origin, edits)
}

/// The animation of `named` (their lengths set) from every branch joint's world rotation at
/// every frame (`[frame][joint]`; a tip turns with its branch) and the root's world position,
/// each branch joint at the end of its parent's; then applies `edits`.
pub fn compose(
    named: NamedJoints,
    world_rotations: &[Vec<UnitQuaternion<f64>>],
    origin: &[Vector3<f64>],
    edits: &[PlaneEdit],
) -> Result<Animation> {
    let NamedJoints { joints, nodes: node_of } = named;
    let frames = world_rotations.len();
    let mut edit_of = vec![None; joints.len()];
    for e in edits {
        let k = joints.iter().position(|j| j.name == e.joint && j.kind == JointKind::Branch).ok_or_else(|| {
            let names: Vec<&str> =
                joints.iter().filter(|j| j.kind == JointKind::Branch).map(|j| j.name.as_str()).collect();
            Error::option(
                "plane_edits",
                format!("no branch joint is named '{}'; the joints are {}", e.joint, names.join(", ")),
            )
        })?;
        if e.frame >= frames {
            return Err(Error::option("plane_edits", format!("frame {} is past the clip's {frames} frames", e.frame)));
        }
        edit_of[k] = Some(e);
    }
    let mut local = vec![vec![Transform::identity(); joints.len()]; frames];
    for t in 0..frames {
        for (k, j) in joints.iter().enumerate() {
            let parent_world = j.parent.map_or(UnitQuaternion::identity(), |p| world_rotations[t][p]);
            let mut l = match j.kind {
                JointKind::Branch => Transform {
                    translation: j.parent.map_or(Vector3::zeros(), |p| Vector3::new(0.0, joints[p].length, 0.0)),
                    rotation: parent_world.inverse() * world_rotations[t][k],
                },
                JointKind::Tip => Transform {
                    translation: Vector3::new(0.0, joints[j.parent.expect("a tip has a branch")].length, 0.0),
                    rotation: UnitQuaternion::identity(),
                },
            };
            if j.parent.is_none() {
                l.translation = origin[t];
            }
            local[t][k] = l;
        }
    }
    // Plane edits turn a branch's local rotation about its local direction at the edit frame.
    for (k, e) in edit_of.iter().enumerate() {
        if let Some(e) = e {
            let axis = Unit::new_normalize(local[e.frame][k].rotation * Vector3::y());
            let turn = UnitQuaternion::from_axis_angle(&axis, e.angle_rad);
            for frame in local.iter_mut() {
                frame[k].rotation = turn * frame[k].rotation;
            }
        }
    }
    let parents: Vec<Option<usize>> = joints.iter().map(|j| j.parent).collect();
    let world = local.iter().map(|l| compute_world_transforms(&parents, l)).collect();
    Ok(Animation { joints, nodes: node_of, local, world })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::topology::build_tree;

    #[test]
    #[allow(clippy::needless_range_loop)] // frames index several node paths at once
    fn branches_keep_their_length_and_follow_their_direction() {
        let nodes = build_tree(&[(0, 1, 1.0, 2)], 2, 2, &[0, 1]).unwrap();
        let joints = name_joints(&nodes);
        let paths: Vec<&str> = joints.joints.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(paths, ["trunk", "trunk/g0", "trunk/g0/g0_tip", "trunk/g1", "trunk/g1/g1_tip"]);
        let frames = 12;
        let mut p = vec![vec![Vector3::zeros(); frames]; nodes.len()];
        for t in 0..frames {
            let a = 0.2 * t as f64;
            p[1][t] = Vector3::new(a.sin(), 2.0 + 0.1 * a.cos(), 0.0);
            p[2][t] = p[1][t] + Vector3::new(-1.0 - 0.05 * a, 1.0, 0.0);
            p[3][t] = p[1][t] + Vector3::new(1.0, 1.0 + 0.05 * a, 0.3 * a);
        }
        let anim = animate(&nodes, joints, &p, &[]).unwrap();
        for t in 0..frames {
            for (k, j) in anim.joints.iter().enumerate() {
                if j.kind == JointKind::Branch {
                    let node = anim.nodes[k];
                    let w = anim.world[t][k];
                    let tip = w.translation + w.rotation * Vector3::new(0.0, j.length, 0.0);
                    let start = w.translation;
                    assert!(((tip - start).norm() - j.length).abs() < 1e-12);
                    let parent = nodes[node].parent.unwrap();
                    let want = (p[node][t] - p[parent][t]).normalize();
                    assert!(((tip - start).normalize() - want).norm() < 1e-9, "joint {} frame {t}", j.name);
                }
            }
        }
        // The trunk starts at the base.
        assert!(anim.world[5][0].translation.norm() < 1e-12);
        // A plane edit keeps the edited frame's pose of that branch and moves its motion out of plane.
        let edits = [PlaneEdit { joint: "trunk/g0".into(), angle_rad: 0.7, frame: 3 }];
        let edited = animate(&nodes, name_joints(&nodes), &p, &edits).unwrap();
        let dir = |a: &Animation, t: usize| a.world[t][1].rotation * Vector3::y();
        assert!((dir(&edited, 3) - dir(&anim, 3)).norm() < 1e-9);
        assert!((dir(&edited, 9) - dir(&anim, 9)).norm() > 1e-3);
        let bad = [PlaneEdit { joint: "trunk/nope".into(), angle_rad: 0.1, frame: 0 }];
        assert!(animate(&nodes, name_joints(&nodes), &p, &bad).unwrap_err().to_string().contains("trunk/g0"));
    }
}
