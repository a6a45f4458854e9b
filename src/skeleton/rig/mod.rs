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
//! `X_f` being the feature's first-frame point at its group's depth plus its relief (its depth
//! within the group, from the group's affine factorisation: `factorised_relief`, with depth
//! only). The swings come first: each frame from closed-form swings about each joint, root
//! first, refined by Levenberg-Marquardt with the points at the paper's construction; then the
//! points and all swings together: given the turns, the features' positions are linear in the
//! points (the joint-centre estimation of motion capture: the point about which a group turns
//! relative to its parent), so every step eliminates each frame's turns and solves the points
//! first. Then, with depth, the tilts: frame by frame, each from the previous frame's lean and
//! priced for leaving it (a branch in the image plane leans either way alike), then points and
//! turns together once more, then frame by frame again; then the relief is read, and the
//! frames, the relief's scale, and the points and turns together are solved once more. The
//! turns are 0 at the first frame, which is the bind pose; a terminal group's own point (its
//! tip) is its features' centroid there.
//! Branch lengths are fixed by construction: a point never moves in its parent's frame.
//!
//! The least-squares solvers are in `solve`.
//!
//! In: the group tree, the features' paths in scene units (`None` where not tracked), the base,
//! the depths. Out: a [`FittedRig`]: the points, the turns, every group's point at every frame
//! and every feature's relief.

mod solve;

use nalgebra::{DMatrix, Matrix3, Rotation3, Unit, UnitQuaternion, Vector2, Vector3};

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
/// How many times the next pattern of motion a group's relief must stand above, beyond its
/// image rows, to be read as depth.
const RELIEF_RANK: f64 = 2.0;
/// The least and most a group's relief is rescaled by its tilts.
const RELIEF_SCALES: (f64, f64) = (0.25, 4.0);
/// The fewest features tracked at every frame a group's relief is read from.
const RELIEF_FEATURES: usize = 6;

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
    /// `[feature]` each feature's depth from its group's point, from the group's affine
    /// factorisation (0 where the group shows no rigid turn in depth, and without depth).
    pub relief: Vec<f64>,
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
    let mut relief = vec![0.0; rest.len()];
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
        relief = crate::profile::stage("relief", || factorised_relief(&carried, &points, &turns));
        if relief.iter().any(|&z| z != 0.0) {
            for (f, z) in relief.iter().enumerate() {
                carried.rest[f].z += z;
            }
            solve_turns(&carried, &points, &mut turns, true);
            scale_relief(&mut carried, &points, &turns, &mut relief);
            solve_jointly(&carried, &mut points, &mut turns, &guess3);
            solve_turns(&carried, &points, &mut turns, true);
        }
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
    FittedRig { points, axes, turns, positions, relief }
}

/// Each feature's depth from its group's point (`[feature]`, scene units), from the group's
/// affine factorisation (Tomasi and Kanade 1992): the centred tracks of a rigid group are of
/// rank 3, its first-frame image points two of the rows of its shape; what the tracks keep
/// beyond those two rows, where it is one pattern of motion (the largest singular value at
/// least [`RELIEF_RANK`] times the next), is the third row, the depth, up to scale and sign.
/// Under an orthographic camera a small turn shows only the product of the depths and the
/// turn, so the scale is the paper's ellipsoid's: the relief is as deep as the group's shorter
/// image axis. The sign (the Necker reversal) is the one that the rig's tilts, as fitted so
/// far, move the features by. 0 for the features of a group that shows no such pattern.
fn factorised_relief(c: &Carried, points: &[Vector3<f64>], turns: &[Vec<Turn>]) -> Vec<f64> {
    let frames = turns.len();
    let mut relief = vec![0.0; c.rest.len()];
    let rotations: Vec<Vec<Matrix3<f64>>> = turns.iter().map(|u| c.place(points, u).0).collect();
    for (g, node) in c.nodes.iter().enumerate() {
        let NodeKind::Terminal { features, .. } = &node.kind else { continue };
        let complete: Vec<usize> =
            features.iter().copied().filter(|&f| c.paths[f].iter().all(Option::is_some)).collect();
        if complete.len() < RELIEF_FEATURES || frames < 3 {
            continue;
        }
        // Rows: x at every frame, then y; each row centred on the complete features' centroid.
        let n = complete.len();
        let seen = |f: usize, t: usize| c.paths[f][t].expect("complete");
        let centroid: Vec<Vector2<f64>> =
            (0..frames).map(|t| complete.iter().map(|&f| seen(f, t)).sum::<Vector2<f64>>() / n as f64).collect();
        let w = DMatrix::from_fn(2 * frames, n, |r, k| {
            let (t, axis) = (r % frames, r / frames);
            (seen(complete[k], t) - centroid[t])[axis]
        });
        let shape = DMatrix::from_fn(2, n, |a, k| w[(a * frames, k)]);
        let gram = &shape * shape.transpose();
        let Some(inverse) = gram.clone().try_inverse() else { continue };
        let motion = &w * shape.transpose() * inverse;
        let beyond = &w - &motion * &shape;
        let svd = beyond.svd(true, false);
        let (Some(u), sigma) = (svd.u.as_ref(), &svd.singular_values) else { continue };
        let top = sigma.argmax().0;
        let next = (0..sigma.len()).filter(|&k| k != top).map(|k| sigma[k]).fold(0.0, f64::max);
        // A flat group's tracks keep nothing beyond its image rows but rounding.
        if sigma[top] < RELIEF_RANK * next || sigma[top] <= 1e-9 * w.norm() {
            continue;
        }
        let pattern: Vec<f64> = u.column(top).iter().map(|v| v * sigma[top]).collect();
        // The sign the fitted tilts move a feature lifted towards the camera by.
        let along: f64 = (0..frames)
            .map(|t| {
                let d = rotations[t][g] * Vector3::z();
                d.x * pattern[t] + d.y * pattern[frames + t]
            })
            .sum();
        let depth = gram.symmetric_eigenvalues().min().max(0.0).sqrt() * if along < 0.0 { -1.0 } else { 1.0 };
        for &f in features {
            let offset = c.rest[f].xy() - centroid[0];
            let (mut across, mut norm, mut seen_frames) = (0.0, 0.0, 0);
            for (t, p) in c.paths[f].iter().enumerate() {
                let Some(p) = p else { continue };
                let m = Vector2::new(
                    motion[(t, 0)] * offset.x + motion[(t, 1)] * offset.y,
                    motion[(frames + t, 0)] * offset.x + motion[(frames + t, 1)] * offset.y,
                );
                let r = p - centroid[t] - m;
                across += r.x * pattern[t] + r.y * pattern[frames + t];
                norm += pattern[t] * pattern[t] + pattern[frames + t] * pattern[frames + t];
                seen_frames += 1;
            }
            if seen_frames >= 3 && norm > 0.0 {
                relief[f] = depth * across / norm;
            }
        }
    }
    relief
}

/// Rescales each group's relief to the depth its tilts, as fitted, see: given the turns, the
/// features' image positions are linear in the scale. Where a group hardly tilts, the tracks
/// cannot tell its depth, so the scale is drawn towards 1 (the ellipsoid's) with the weight of
/// tracks that tilt by a radian in all, and kept within [`RELIEF_SCALES`].
fn scale_relief(c: &mut Carried, points: &[Vector3<f64>], turns: &[Vec<Turn>], relief: &mut [f64]) {
    let placed: Vec<_> = turns.iter().map(|u| c.place(points, u)).collect();
    let mut sums = vec![(0.0, 0.0, 0.0); c.nodes.len()];
    for &(g, f) in &c.members {
        if relief[f] == 0.0 {
            continue;
        }
        let parent = c.nodes[g].parent.expect("a terminal has a parent");
        let flat = c.rest[f] - Vector3::z() * relief[f];
        let (along, data, prior) = &mut sums[g];
        *prior += relief[f] * relief[f];
        for (t, (q, at)) in placed.iter().enumerate() {
            let Some(seen) = c.paths[f][t] else { continue };
            let lifted = xy(q[g] * Vector3::z() * relief[f]);
            let residual = seen - xy(at[parent] + q[g] * (flat - points[parent]));
            *along += lifted.dot(&residual);
            *data += lifted.norm_squared();
        }
    }
    for &(g, f) in &c.members {
        let (along, data, prior) = sums[g];
        // A feature with a relief gave its group's prior a positive share.
        if relief[f] == 0.0 {
            continue;
        }
        let scale = ((along + prior) / (data + prior)).clamp(RELIEF_SCALES.0, RELIEF_SCALES.1);
        c.rest[f].z += (scale - 1.0) * relief[f];
        relief[f] *= scale;
    }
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
    fn a_group_turning_in_depth_shows_its_relief() {
        // Two groups of eight features on one fork. One is a cloud whose features lie at
        // different depths, tilting towards the camera and back: its features shift on screen
        // by their depth times the tilt, which its image rows do not explain. The other swings
        // in the image plane and is flat. The relief is recovered up to scale and sign, and
        // with it the rig reproduces the tracks; the flat group gets none.
        let per = 8;
        let mut merges = Vec::new();
        for g in 0..2 {
            let first = g * per;
            let mut id = first;
            for k in 1..per {
                merges.push((id, first + k, 1.0, k + 1));
                id = 2 * per + merges.len() - 1;
            }
        }
        merges.push((2 * per + per - 2, 2 * per + 2 * per - 3, 5.0, 2 * per));
        let labels: Vec<usize> = (0..2 * per).map(|f| f / per).collect();
        let nodes = build_tree(&merges, 2 * per, 2, &labels).unwrap();
        let fork = Vector3::new(0.0, 1.0, 0.0);
        // The cloud's image points, and depths with no part along them or their mean (what an
        // orthographic camera cannot tell from a shear of the turn).
        let ring = |k: usize| {
            let (a, r) = (k as f64 * 0.8, 0.06 + 0.01 * k as f64);
            Vector2::new(-0.35 + r * a.cos(), 0.4 + r * a.sin())
        };
        let design = DMatrix::from_fn(per, 3, |k, c| [1.0, ring(k).x, ring(k).y][c]);
        let raw = nalgebra::DVector::from_fn(per, |k, _| 0.08 * (1.9 * k as f64 + 0.4).sin());
        let offsets = &raw - &design * design.clone().svd(true, true).solve(&raw, 1e-12).unwrap();
        let (mut rest, mut owner) = (vec![Vector3::zeros(); 2 * per], vec![0; 2 * per]);
        let mut depth = vec![0.0; nodes.len()];
        for (i, node) in nodes.iter().enumerate() {
            if let NodeKind::Terminal { features, .. } = &node.kind {
                let cloud = features[0] < per;
                depth[i] = if cloud { 0.3 } else { 0.0 };
                for (k, &f) in features.iter().enumerate() {
                    let p = ring(k);
                    rest[f] = if cloud {
                        fork + Vector3::new(p.x, p.y, depth[i] + offsets[k])
                    } else {
                        fork + Vector3::new(-p.x, p.y, 0.0)
                    };
                    owner[f] = i;
                }
            }
        }
        let cloud = owner[0];
        let centroid = (0..per).map(|f| rest[f]).sum::<Vector3<f64>>() / per as f64;
        let axis = tilt_axes(&nodes, &[Vector3::zeros(), fork, centroid, centroid])[cloud];
        let frames = 40;
        let true_tilt = |t: usize| 0.3 * (0.25 * t as f64).sin();
        let paths: Vec<Vec<Option<Vector2<f64>>>> = (0..2 * per)
            .map(|f| {
                (0..frames)
                    .map(|t| {
                        let turn = if owner[f] == cloud {
                            Turn { swing: 0.05 * (0.2 * t as f64).sin(), tilt: true_tilt(t) }
                        } else {
                            Turn { swing: 0.2 * (0.4 * t as f64).sin(), tilt: 0.0 }
                        };
                        Some(xy(fork + turn_matrix(turn, &axis) * (rest[f] - fork)))
                    })
                    .collect()
            })
            .collect();
        let rest2: Vec<Vector2<f64>> = rest.iter().map(|p| xy(*p)).collect();
        let mut guess = vec![Vector2::zeros(); nodes.len()];
        guess[1] = xy(fork);
        let rig = fit_rig(&nodes, &paths, &rest2, Vector2::zeros(), &guess, Some(&depth), 1.0);
        let truth = offsets;
        let found = nalgebra::DVector::from_fn(per, |k, _| rig.relief[k]);
        let agree = truth.dot(&found) / (truth.norm() * found.norm());
        assert!(agree.abs() > 0.99, "relief {found} against {truth}: cosine {agree}");
        assert!(rig.relief[per..].iter().all(|&r| r == 0.0), "{:?}", &rig.relief[per..]);
        // The reversal: a mirrored relief turns the other way.
        let tilts: f64 = (0..frames).map(|t| rig.turns[t][cloud].tilt * true_tilt(t)).sum();
        assert_eq!(tilts.signum(), agree.signum(), "tilts {tilts}, relief {agree}");
        let worst = |relief: &[f64]| {
            let mut worst: f64 = 0.0;
            for t in 0..frames {
                for f in 0..2 * per {
                    let z = rig.points[owner[f]].z + relief[f];
                    let arm = Vector3::new(rest[f].x, rest[f].y, z) - rig.points[1];
                    let carried = xy(rig.positions[1][t] + rig.rotation(t, owner[f]) * arm);
                    worst = worst.max((carried - paths[f][t].unwrap()).norm());
                }
            }
            worst
        };
        let (with, without) = (worst(&rig.relief), worst(&vec![0.0; 2 * per]));
        let tilt_max = (0..frames).map(|t| rig.turns[t][cloud].tilt.abs()).fold(0.0, f64::max);
        println!(
            "worst error: {with} with the relief, {without} without; scale {}, tilt {tilt_max}",
            found.norm() / truth.norm()
        );
        assert!(with < 5e-3 && without > 5.0 * with, "{with} against {without}");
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
