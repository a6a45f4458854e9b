//! The rig fitted to the motion field: windcap's default skeleton construction, beyond the
//! paper's (which [`crate::skeleton::fit`] keeps as `--rig paper`).
//!
//! The joints form the same tree as the paper's ([`crate::skeleton::topology`]): a branch joint
//! per group, at its parent group's point, turning everything above it; a terminal group's
//! features hang rigidly on its branch. What differs is how the tree is placed and moved: every
//! point and every turn is chosen so the features, carried by the rig, reproduce their tracks
//! in the image as closely as possible (least squares over all features and frames), instead of
//! following the groups' centroids.
//!
//! A joint `j` turns, relative to the first frame, by `Q_j(t) = Rz(phi_j(t)) Ra_j(psi_j(t))`: a
//! swing `phi` about the view axis and a tilt `psi` about the axis `a_j` in the image plane
//! across its branch, which leans the branch towards or away from the camera and so shortens it
//! on screen (the tilt only with depth; with `--depth plane` every branch stays in the plane).
//! With `P_j` the groups' points at the first frame (their depth from the paper's ellipsoid)
//! and `B` the trunk base, and the image being the X and Y of the scene (orthographic),
//!
//! ```text
//! P_j(t) = P_parent(t) + Q_j(t) (P_j - P_parent),     P_base(t) = B,
//! x_f(t) = P_parent(g)(t) + Q_g(t) (X_f - P_parent(g))   for a feature f of group g,
//! ```
//!
//! `X_f` being the feature's first-frame point at its group's depth. The swings come first:
//! each frame from closed-form swings about each joint, root first, refined by
//! Levenberg-Marquardt with the points at the paper's construction; then the points and all
//! swings together: given the turns, the features' positions are linear in the points (the
//! joint-centre estimation of motion capture: the point about which a group turns relative to
//! its parent), so every step eliminates each frame's turns and solves the points first. Then,
//! with depth, the tilts: frame by frame, each from the previous frame's lean and priced for
//! leaving it (a branch in the image plane leans either way alike), then points and turns
//! together once more, then frame by frame again. The turns are 0 at the first frame, which is
//! the bind pose; a terminal group's own point (its tip) is its features' centroid there.
//! Branch lengths are fixed by construction: a point never moves in its parent's frame.
//!
//! The least-squares solvers are in `solve`.
//!
//! In: the group tree, the features' paths in scene units (`None` where not tracked), the base,
//! the depths. Out: a [`FittedRig`]: the points, the turns and every group's point at every frame.

mod solve;

use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector2, Vector3};

use crate::error::Result;
use crate::model::JointKind;
use crate::skeleton::animation::{Animation, NamedJoints, PlaneEdit, arc, compose};
use crate::skeleton::topology::{Node, NodeKind};
use solve::{Carried, solve_jointly, solve_turns};

/// What a tilt costs, per radian squared, as a share of the plant's height squared: a tilt is
/// seen only as a branch shortening on screen, so without a price a branch could lean far to
/// explain a little noise.
const TILT_PRICE: f64 = 1e-4;
/// The shortest branch, as a share of the plant's height: a joint needs a direction.
pub const MIN_BRANCH: f64 = 0.01;

/// One joint's turn at one frame, from the first frame's pose, radians.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Turn {
    /// About the view axis (+Z, towards the camera).
    pub swing: f64,
    /// About the joint's tilt axis, across its branch in the image plane.
    pub tilt: f64,
}

/// The fitted rig, scene units.
#[derive(Debug, Clone)]
pub struct FittedRig {
    /// Every node's point at the first frame (the base's is the trunk base), with its depth.
    pub points: Vec<Vector3<f64>>,
    /// Each joint's tilt axis (unit, in the image plane).
    pub axes: Vec<Unit<Vector3<f64>>>,
    /// `[frame][node]` the turn of the joint into each node (none for the base).
    pub turns: Vec<Vec<Turn>>,
    /// `[node][frame]` every node's point.
    pub positions: Vec<Vec<Vector3<f64>>>,
}

impl FittedRig {
    /// The world rotation, from the first frame's, of the joint into `node` at `frame`.
    pub fn rotation(&self, frame: usize, node: usize) -> Matrix3<f64> {
        turn_matrix(self.turns[frame][node], &self.axes[node])
    }
}

pub(crate) fn turn_matrix(t: Turn, axis: &Unit<Vector3<f64>>) -> Matrix3<f64> {
    let swing = Rotation3::from_axis_angle(&Vector3::z_axis(), t.swing);
    if t.tilt == 0.0 {
        return *swing.matrix();
    }
    (swing * Rotation3::from_axis_angle(axis, t.tilt)).into_inner()
}

pub(crate) fn xy(v: Vector3<f64>) -> Vector2<f64> {
    Vector2::new(v.x, v.y)
}

/// The nodes from the root group down to `node`, inclusive, base excluded.
fn chain(nodes: &[Node], node: usize) -> Vec<usize> {
    let mut out = vec![node];
    while let Some(p) = nodes[*out.last().expect("not empty")].parent.filter(|&p| p != 0) {
        out.push(p);
    }
    out.reverse();
    out
}

/// Fits the rig of `nodes` to `paths` (`[feature][frame]`, scene units; `rest[feature]` each
/// feature's first-frame point, filled where it was not tracked then), with the trunk base
/// `base`, `guess` the first-frame points to start from (the paper's construction) and
/// `depth` each node's depth (`None`: every branch in the image plane, and no tilt).
pub fn fit_rig(
    nodes: &[Node],
    paths: &[Vec<Option<Vector2<f64>>>],
    rest: &[Vector2<f64>],
    base: Vector2<f64>,
    guess: &[Vector2<f64>],
    depth: Option<&[f64]>,
    plant_height: f64,
) -> FittedRig {
    let frames = paths.first().map_or(0, Vec::len);
    let z = |i: usize| if i == 0 { 0.0 } else { depth.map_or(0.0, |d| d[i]) };
    let mut members = Vec::new();
    let mut chains = vec![Vec::new(); nodes.len()];
    let mut points: Vec<Vector3<f64>> = guess.iter().enumerate().map(|(i, g)| Vector3::new(g.x, g.y, z(i))).collect();
    points[0] = Vector3::new(base.x, base.y, 0.0);
    let mut rest3 = vec![Vector3::zeros(); rest.len()];
    for (i, node) in nodes.iter().enumerate() {
        if let NodeKind::Terminal { features, .. } = &node.kind {
            members.extend(features.iter().map(|&f| (i, f)));
            chains[i] = chain(nodes, i);
            let centroid = features.iter().map(|&f| rest[f]).sum::<Vector2<f64>>() / features.len().max(1) as f64;
            points[i] = Vector3::new(centroid.x, centroid.y, z(i));
            for &f in features {
                rest3[f] = Vector3::new(rest[f].x, rest[f].y, z(i));
            }
        }
    }
    let axes = tilt_axes(nodes, &points);
    let mut carried = Carried {
        nodes,
        members,
        paths,
        rest: rest3,
        chains,
        axes: axes.clone(),
        tilt: false,
        tilt_price: TILT_PRICE * plant_height * plant_height,
    };
    let guess3 = points.clone();
    let mut turns = vec![vec![Turn::default(); nodes.len()]; frames];
    // Swings first: from the swings' best, the tilts can only improve the fit (started with
    // them, the solver settles in worse minima).
    solve_turns(&carried, &points, &mut turns, false);
    solve_jointly(&carried, &mut points, &mut turns, &guess3);
    if depth.is_some() {
        // The tilts frame by frame, each from the last's so that a lean keeps its side; then
        // with the points again (a local step, which keeps the sides), and frame by frame once
        // more to steady them.
        carried.tilt = true;
        solve_turns(&carried, &points, &mut turns, true);
        solve_jointly(&carried, &mut points, &mut turns, &guess3);
        solve_turns(&carried, &points, &mut turns, true);
    }
    if keep_branches_long(nodes, &mut points, &guess3, MIN_BRANCH * plant_height) {
        solve_turns(&carried, &points, &mut turns, true);
    }
    let mut positions = vec![Vec::with_capacity(frames); nodes.len()];
    for u in &turns {
        for (i, p) in carried.place(&points, u).1.into_iter().enumerate() {
            positions[i].push(p);
        }
    }
    FittedRig { points, axes, turns, positions }
}

/// Each joint's tilt axis: in the image plane, across its branch as the guess has it.
fn tilt_axes(nodes: &[Node], points: &[Vector3<f64>]) -> Vec<Unit<Vector3<f64>>> {
    (0..nodes.len())
        .map(|i| {
            let v = nodes[i].parent.map_or(Vector3::y(), |p| points[i] - points[p]);
            Unit::try_new(Vector3::new(-v.y, v.x, 0.0), 1e-12).unwrap_or(Vector3::x_axis())
        })
        .collect()
}

/// The joints of `named` animated by `rig`: a branch joint at its parent's point, pointing at
/// its own, turned at every frame by its turn. Also every node's point at every frame
/// (`[node][frame]`).
pub fn animate_fitted(
    nodes: &[Node],
    named: NamedJoints,
    rig: FittedRig,
    edits: &[PlaneEdit],
) -> Result<(Animation, Vec<Vec<Vector3<f64>>>)> {
    let NamedJoints { mut joints, nodes: node_of } = named;
    let frames = rig.turns.len();
    let mut rotations = vec![vec![UnitQuaternion::identity(); joints.len()]; frames];
    for (k, j) in joints.iter_mut().enumerate() {
        if j.kind != JointKind::Branch {
            continue;
        }
        let node = node_of[k];
        let v = rig.points[node] - rig.points[nodes[node].parent.expect("a branch has a parent")];
        j.length = v.norm();
        let rest = arc(&Vector3::y(), &v.normalize());
        for (t, frame) in rotations.iter_mut().enumerate() {
            let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rig.rotation(t, node)));
            frame[k] = q * rest;
        }
    }
    let origin = vec![rig.points[0]; frames];
    let animation = compose(NamedJoints { joints, nodes: node_of }, &rotations, &origin, edits)?;
    Ok((animation, rig.positions))
}

/// Moves a point that lies within `shortest` of its parent's out to that distance, along the
/// direction of the guess (or straight up), so every branch has a direction; says whether any
/// moved.
fn keep_branches_long(nodes: &[Node], points: &mut [Vector3<f64>], guess: &[Vector3<f64>], shortest: f64) -> bool {
    let mut moved = false;
    for i in 1..nodes.len() {
        let p = nodes[i].parent.expect("not the base");
        let v = points[i] - points[p];
        if v.norm() < shortest {
            let g = guess[i] - guess[p];
            let dir = if g.norm() > 1e-12 { g.normalize() } else { Vector3::y() };
            points[i] = points[p] + dir * shortest;
            moved = true;
        }
    }
    moved
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::topology::build_tree;
    use nalgebra::Matrix2;

    fn rotation(a: f64) -> Matrix2<f64> {
        let (s, c) = a.sin_cos();
        Matrix2::new(c, -s, s, c)
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // frames index the paths and the angles at once
    fn a_two_branch_plant_is_recovered_exactly() {
        // Base at the origin; the root group's point at (0, 1); two groups of three features
        // each, turning about it at their own pace while the trunk sways. The guess is off by
        // a quarter unit: the fit finds the fork and reproduces every track.
        let merges = [(0, 1, 1.0, 2), (6, 2, 1.0, 3), (3, 4, 1.0, 2), (8, 5, 1.0, 3), (7, 9, 5.0, 6)];
        let nodes = build_tree(&merges, 6, 2, &[0, 0, 0, 1, 1, 1]).unwrap();
        let fork = Vector2::new(0.0, 1.0);
        let mut rest = vec![Vector2::zeros(); 6];
        let mut owner = [0; 6];
        for (i, node) in nodes.iter().enumerate() {
            if let NodeKind::Terminal { features, .. } = &node.kind {
                let side = if features[0] == 0 { -1.0 } else { 1.0 };
                for (k, &f) in features.iter().enumerate() {
                    rest[f] = fork + Vector2::new(side * (0.3 + 0.1 * k as f64), 0.4 + 0.05 * k as f64);
                    owner[f] = i;
                }
            }
        }
        let frames = 30;
        let truth_angle = |node: usize, t: usize| match node {
            1 => 0.1 * (0.3 * t as f64).sin(),
            n if n == owner[0] => 0.1 * (0.3 * t as f64).sin() + 0.3 * (0.5 * t as f64).sin(),
            _ => 0.1 * (0.3 * t as f64).sin() - 0.2 * (0.7 * t as f64).cos() + 0.2,
        };
        let paths: Vec<Vec<Option<Vector2<f64>>>> = (0..6)
            .map(|f| {
                (0..frames)
                    .map(|t| {
                        let at_fork = rotation(truth_angle(1, t)) * fork;
                        Some(at_fork + rotation(truth_angle(owner[f], t)) * (rest[f] - fork))
                    })
                    .collect()
            })
            .collect();
        let mut guess = vec![Vector2::zeros(); nodes.len()];
        guess[1] = fork + Vector2::new(0.25, -0.2);
        let rig = fit_rig(&nodes, &paths, &rest, Vector2::zeros(), &guess, None, 1.0);
        assert!((xy(rig.points[1]) - fork).norm() < 1e-4, "fork at {:?}", rig.points[1]);
        for t in 0..frames {
            for f in 0..6 {
                let arm = Vector3::new(rest[f].x, rest[f].y, 0.0) - rig.points[1];
                let carried = xy(rig.positions[1][t] + rig.rotation(t, owner[f]) * arm);
                assert!((carried - paths[f][t].unwrap()).norm() < 1e-4, "feature {f} frame {t}");
            }
        }
        assert!(rig.turns.iter().flatten().all(|u| u.tilt == 0.0));
        assert!(rig.turns[0].iter().all(|u| *u == Turn::default()));
    }

    #[test]
    fn the_derivatives_match_finite_differences() {
        let merges = [(0, 1, 1.0, 2), (6, 2, 1.0, 3), (3, 4, 1.0, 2), (8, 5, 1.0, 3), (7, 9, 5.0, 6)];
        let nodes = build_tree(&merges, 6, 2, &[0, 0, 0, 1, 1, 1]).unwrap();
        let points: Vec<Vector3<f64>> =
            (0..nodes.len()).map(|i| Vector3::new(0.1 * i as f64, 0.3 + 0.2 * i as f64, 0.05 * i as f64)).collect();
        let rest: Vec<Vector3<f64>> = (0..6).map(|f| Vector3::new(0.2 * f as f64 - 0.5, 1.2, 0.1)).collect();
        let paths = vec![vec![Some(Vector2::new(0.0, 0.0)); 2]; 6];
        let mut members = Vec::new();
        let mut chains = vec![Vec::new(); nodes.len()];
        for (i, node) in nodes.iter().enumerate() {
            if let NodeKind::Terminal { features, .. } = &node.kind {
                members.extend(features.iter().map(|&f| (i, f)));
                chains[i] = chain(&nodes, i);
            }
        }
        let c = Carried {
            nodes: &nodes,
            members,
            paths: &paths,
            rest,
            chains,
            axes: tilt_axes(&nodes, &points),
            tilt: true,
            tilt_price: 0.0,
        };
        let v: Vec<f64> = (0..c.per_frame()).map(|k| 0.1 + 0.07 * k as f64).collect();
        let slot: Vec<Option<usize>> =
            (0..nodes.len()).map(|i| (nodes[i].kind == NodeKind::Intermediate).then_some(0)).collect();
        let position = |v: &[f64], points: &[Vector3<f64>], (g, f): (usize, usize)| {
            let u = c.turns_of(v);
            let (q, at) = c.place(points, &u);
            let parent = nodes[g].parent.unwrap();
            xy(at[parent] + q[g] * (c.rest[f] - points[parent]))
        };
        for &(g, f) in &c.members {
            let u = c.turns_of(&v);
            let placed = c.place(&points, &u);
            let (columns, blocks, _) = c.terms(&slot, &points, &placed, &u, (g, f), Vector2::zeros());
            for (k, d) in columns {
                let mut w = v.clone();
                w[k] += 1e-7;
                let numeric = (position(&w, &points, (g, f)) - position(&v, &points, (g, f))) / 1e-7;
                assert!((numeric - d).norm() < 1e-5, "parameter {k} of feature {f}: {numeric:?} against {d:?}");
            }
            for (_, b) in blocks {
                let mut moved = points.clone();
                moved[1].x += 1e-7;
                let numeric = (position(&v, &moved, (g, f)) - position(&v, &points, (g, f))) / 1e-7;
                assert!((numeric - b.column(0)).norm() < 1e-5, "point of feature {f}: {numeric:?} against {b:?}");
            }
        }
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // frames index the paths and the rig at once
    fn a_branch_leaning_towards_the_camera_is_followed_with_depth_only() {
        // One group swings in the image plane; the other, held off the plane by depth, tilts
        // towards the camera and back, so on screen it shortens: only a tilt reproduces that.
        // (Fast, 0.12 rad a frame: the price on a changing tilt leaves it a few thousandths
        // behind.)
        let merges = [(0, 1, 1.0, 2), (6, 2, 1.0, 3), (3, 4, 1.0, 2), (8, 5, 1.0, 3), (7, 9, 5.0, 6)];
        let nodes = build_tree(&merges, 6, 2, &[0, 0, 0, 1, 1, 1]).unwrap();
        let fork = Vector3::new(0.0, 1.0, 0.0);
        let (mut rest, mut owner) = (vec![Vector3::zeros(); 6], [0; 6]);
        let mut depth = vec![0.0; nodes.len()];
        for (i, node) in nodes.iter().enumerate() {
            if let NodeKind::Terminal { features, .. } = &node.kind {
                let (side, z) = if features[0] == 0 { (-1.0, 0.3) } else { (1.0, 0.0) };
                depth[i] = z;
                for (k, &f) in features.iter().enumerate() {
                    rest[f] = fork + Vector3::new(side * (0.3 + 0.1 * k as f64), 0.4 + 0.05 * k as f64, z);
                    owner[f] = i;
                }
            }
        }
        let mut guess = vec![Vector2::zeros(); nodes.len()];
        guess[1] = xy(fork);
        let leaning = owner[0];
        let centroid = (0..3).map(|f| rest[f]).sum::<Vector3<f64>>() / 3.0;
        let axis = tilt_axes(&nodes, &[Vector3::zeros(), fork, centroid, centroid])[leaning];
        let frames = 25;
        let paths: Vec<Vec<Option<Vector2<f64>>>> = (0..6)
            .map(|f| {
                (0..frames)
                    .map(|t| {
                        let q = if owner[f] == leaning {
                            turn_matrix(Turn { swing: 0.0, tilt: 0.4 * (0.3 * t as f64).sin() }, &axis)
                        } else {
                            turn_matrix(Turn { swing: 0.2 * (0.4 * t as f64).sin(), tilt: 0.0 }, &axis)
                        };
                        Some(xy(fork + q * (rest[f] - fork)))
                    })
                    .collect()
            })
            .collect();
        let rest2: Vec<Vector2<f64>> = rest.iter().map(|p| xy(*p)).collect();
        let worst = |rig: &FittedRig| {
            let mut worst: f64 = 0.0;
            for t in 0..frames {
                for f in 0..6 {
                    let arm = Vector3::new(rest[f].x, rest[f].y, rig.points[owner[f]].z) - rig.points[1];
                    let carried = xy(rig.positions[1][t] + rig.rotation(t, owner[f]) * arm);
                    worst = worst.max((carried - paths[f][t].unwrap()).norm());
                }
            }
            worst
        };
        let with_depth = fit_rig(&nodes, &paths, &rest2, Vector2::zeros(), &guess, Some(&depth), 1.0);
        let flat = fit_rig(&nodes, &paths, &rest2, Vector2::zeros(), &guess, None, 1.0);
        assert!(worst(&with_depth) < 5e-3, "{}", worst(&with_depth));
        println!("worst error: {} with depth, {} in the plane", worst(&with_depth), worst(&flat));
        assert!(worst(&flat) > 10.0 * worst(&with_depth), "{} against {}", worst(&flat), worst(&with_depth));
        assert!(with_depth.turns.iter().flatten().any(|u| u.tilt.abs() > 0.3));
    }
}
