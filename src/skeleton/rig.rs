//! The rig fitted to the motion field: windcap's default skeleton construction, beyond the
//! paper's (which [`crate::skeleton::fit`] keeps as `--rig paper`).
//!
//! The joints form the same tree as the paper's ([`crate::skeleton::topology`]): a branch joint
//! per group, at its parent group's point, turning everything above it; a terminal group's
//! features hang rigidly on its branch. What differs is how the tree is placed and moved: every
//! point and every angle is chosen so the features, carried by the rig, reproduce their tracks
//! in the image as closely as possible (least squares over all features and frames), instead of
//! following the groups' centroids.
//!
//! In the image plane (scene units, Y up) a joint `j` turns by the world angle `phi_j(t)` about
//! its parent group's point, so with `P_j` the groups' points at the first frame and `B` the
//! trunk base,
//!
//! ```text
//! P_j(t) = P_parent(t) + R(phi_j(t)) (P_j - P_parent),     P_base(t) = B,
//! x_f(t) = P_parent(g)(t) + R(phi_g(t)) (x_f(0) - P_parent(g))   for a feature f of group g.
//! ```
//!
//! The first angles of each frame are closed-form rotations about each joint, root first, then
//! refined (Levenberg-Marquardt) with the points at the paper's construction. Then the points
//! and all angles are solved together: given the angles, the features' positions are linear in
//! the points (the joint-centre estimation of motion capture: the point about which a group
//! turns relative to its parent), so each frame's angles are eliminated and the points solved
//! first, in every Levenberg-Marquardt step. The angles are 0 at the first frame, which is the bind pose; a terminal group's
//! own point (its tip) is its features' centroid there. Branch lengths are fixed by
//! construction: a point never moves in its parent's frame.
//!
//! In: the group tree, the features' paths in scene units (`None` where not tracked), the base.
//! Out: a [`FittedRig`]: the points, the angles and every group's point at every frame.

use nalgebra::{DMatrix, DVector, Matrix2, UnitQuaternion, Vector2, Vector3};

use crate::error::Result;
use crate::skeleton::animation::{Animation, NamedJoints, PlaneEdit, arc, compose};
use crate::skeleton::model::JointKind;
use crate::skeleton::topology::{Node, NodeKind};

/// Levenberg-Marquardt iterations per frame for the first angles.
const STEPS: usize = 24;
/// Levenberg-Marquardt iterations over points and angles together.
const ITERATIONS: usize = 40;
/// The ridge pulling the points towards their first guess, as a share of the normal
/// equations' mean diagonal: it decides only where the motion does not (a group that never
/// turns against its parent could turn about any point).
const RIDGE: f64 = 1e-6;
/// The shortest branch, as a share of the plant's height: a joint needs a direction.
pub const MIN_BRANCH: f64 = 0.01;

/// The fitted rig in the image plane, scene units.
#[derive(Debug, Clone)]
pub struct FittedRig {
    /// Every node's point at the first frame (the base's is the trunk base).
    pub points: Vec<Vector2<f64>>,
    /// `[frame][node]` world angles of the joint into each node, radians (0 for the base).
    pub angles: Vec<Vec<f64>>,
    /// `[node][frame]` every node's point.
    pub positions: Vec<Vec<Vector2<f64>>>,
}

fn rotation(phi: f64) -> Matrix2<f64> {
    let (s, c) = phi.sin_cos();
    Matrix2::new(c, -s, s, c)
}

fn perp(v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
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

/// Every node's point at one frame from the points and that frame's angles.
fn place(nodes: &[Node], points: &[Vector2<f64>], angles: &[f64]) -> Vec<Vector2<f64>> {
    let mut at = points.to_vec();
    for i in 1..nodes.len() {
        let p = nodes[i].parent.expect("every node but the base has a parent");
        at[i] = at[p] + rotation(angles[i]) * (points[i] - points[p]);
    }
    at
}

/// The features the rig carries: per terminal node, its features' first-frame points and paths.
struct Carried<'a> {
    /// `(terminal node, feature)` pairs.
    members: Vec<(usize, usize)>,
    paths: &'a [Vec<Option<Vector2<f64>>>],
    rest: Vec<Vector2<f64>>,
    chains: Vec<Vec<usize>>,
}

/// Fits the rig of `nodes` to `paths` (`[feature][frame]`, scene units; `rest[feature]` each
/// feature's first-frame point, filled where it was not tracked then), with the trunk base
/// `base` and `guess`, the first-frame points to start from (the paper's construction).
pub fn fit_rig(
    nodes: &[Node],
    paths: &[Vec<Option<Vector2<f64>>>],
    rest: &[Vector2<f64>],
    base: Vector2<f64>,
    guess: &[Vector2<f64>],
    plant_height: f64,
) -> FittedRig {
    let frames = paths.first().map_or(0, Vec::len);
    let mut members = Vec::new();
    let mut chains = vec![Vec::new(); nodes.len()];
    let mut points = guess.to_vec();
    points[0] = base;
    for (i, node) in nodes.iter().enumerate() {
        if let NodeKind::Terminal { features, .. } = &node.kind {
            members.extend(features.iter().map(|&f| (i, f)));
            chains[i] = chain(nodes, i);
            points[i] = features.iter().map(|&f| rest[f]).sum::<Vector2<f64>>() / features.len().max(1) as f64;
        }
    }
    let carried = Carried { members, paths, rest: rest.to_vec(), chains };
    let mut angles = vec![vec![0.0; nodes.len()]; frames];
    solve_angles(nodes, &carried, &points, &mut angles, false);
    solve_jointly(nodes, &carried, &mut points, &mut angles, guess);
    if keep_branches_long(nodes, &mut points, guess, MIN_BRANCH * plant_height) {
        solve_angles(nodes, &carried, &points, &mut angles, true);
    }
    let mut positions = vec![Vec::with_capacity(frames); nodes.len()];
    for a in &angles {
        for (i, p) in place(nodes, &points, a).into_iter().enumerate() {
            positions[i].push(p);
        }
    }
    FittedRig { points, angles, positions }
}

/// The joints of `named` animated by `rig`, each node at the depth `depth[node]` (scene units,
/// towards the camera): a branch joint at its parent's point, pointing at its own, turned at
/// every frame about the view axis by its angle. Also every node's 3D point at every frame
/// (`[node][frame]`).
pub fn animate_fitted(
    nodes: &[Node],
    named: NamedJoints,
    rig: &FittedRig,
    depth: &[f64],
    edits: &[PlaneEdit],
) -> Result<(Animation, Vec<Vec<Vector3<f64>>>)> {
    let NamedJoints { mut joints, nodes: node_of } = named;
    let point = |i: usize| Vector3::new(rig.points[i].x, rig.points[i].y, if i == 0 { 0.0 } else { depth[i] });
    let frames = rig.angles.len();
    let mut rotations = vec![vec![UnitQuaternion::identity(); joints.len()]; frames];
    for (k, j) in joints.iter_mut().enumerate() {
        if j.kind != JointKind::Branch {
            continue;
        }
        let node = node_of[k];
        let v = point(node) - point(nodes[node].parent.expect("a branch has a parent"));
        j.length = v.norm();
        let rest = arc(&Vector3::y(), &v.normalize());
        for (t, frame) in rotations.iter_mut().enumerate() {
            frame[k] = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rig.angles[t][node]) * rest;
        }
    }
    let origin = vec![point(0); frames];
    let animation = compose(NamedJoints { joints, nodes: node_of }, &rotations, &origin, edits)?;
    let positions = (0..nodes.len())
        .map(|i| (0..frames).map(|t| Vector3::new(rig.positions[i][t].x, rig.positions[i][t].y, point(i).z)).collect())
        .collect();
    Ok((animation, positions))
}

/// The squared residual of the features tracked at frame `t`.
fn frame_cost(nodes: &[Node], c: &Carried, points: &[Vector2<f64>], phi: &[f64], t: usize) -> f64 {
    let at = place(nodes, points, phi);
    c.members
        .iter()
        .filter_map(|&(g, f)| {
            let seen = c.paths[f][t]?;
            let parent = nodes[g].parent.expect("a terminal has a parent");
            Some((at[parent] + rotation(phi[g]) * (c.rest[f] - points[parent]) - seen).norm_squared())
        })
        .sum()
}

/// Each joint's angle at frame `t`, root first, as the rotation about its (already placed)
/// joint that best carries every feature above it: a closed form, free of local minima, that
/// ignores the joints further up.
fn first_angles(nodes: &[Node], c: &Carried, points: &[Vector2<f64>], t: usize) -> Vec<f64> {
    let mut phi = vec![0.0; nodes.len()];
    let mut at = points.to_vec();
    for j in 1..nodes.len() {
        let p = nodes[j].parent.expect("not the base");
        let (mut dot, mut cross) = (0.0, 0.0);
        for &(g, f) in &c.members {
            let Some(seen) = c.paths[f][t] else { continue };
            if !c.chains[g].contains(&j) {
                continue;
            }
            let (a, b) = (c.rest[f] - points[p], seen - at[p]);
            dot += a.dot(&b);
            cross += a.x * b.y - a.y * b.x;
        }
        phi[j] = if dot == 0.0 && cross == 0.0 { phi[p] } else { cross.atan2(dot) };
        at[j] = at[p] + rotation(phi[j]) * (points[j] - points[p]);
    }
    phi
}

/// Each frame's angles with the points fixed, by Levenberg-Marquardt from `first_angles` (or,
/// with `refine`, from the angles given); frame 0 stays at 0.
fn solve_angles(nodes: &[Node], c: &Carried, points: &[Vector2<f64>], angles: &mut [Vec<f64>], refine: bool) {
    let m = nodes.len();
    let slot = vec![None; m];
    for (t, frame) in angles.iter_mut().enumerate().skip(1) {
        let mut phi = if refine { frame.clone() } else { first_angles(nodes, c, points, t) };
        let mut current = frame_cost(nodes, c, points, &phi, t);
        let mut damping = 1e-4;
        for _ in 0..STEPS {
            let r: Vec<Matrix2<f64>> = phi.iter().map(|&a| rotation(a)).collect();
            let at = place(nodes, points, &phi);
            let mut jtj = DMatrix::<f64>::zeros(m, m);
            let mut jtr = DVector::<f64>::zeros(m);
            for &(g, f) in &c.members {
                let Some(seen) = c.paths[f][t] else { continue };
                let (columns, _, residual) = feature_terms(nodes, c, &slot, points, &r, &at, (g, f), seen);
                for &(a, da) in &columns {
                    jtr[a] += da.dot(&residual);
                    for &(b, db) in &columns {
                        jtj[(a, b)] += da.dot(&db);
                    }
                }
            }
            for i in 0..m {
                jtj[(i, i)] = jtj[(i, i)] * (1.0 + damping) + 1e-12;
            }
            let Some(step) = jtj.cholesky().map(|ch| ch.solve(&jtr)) else { break };
            let tried: Vec<f64> = phi.iter().zip(step.iter()).map(|(a, d)| a - d).collect();
            let cost = frame_cost(nodes, c, points, &tried, t);
            if cost < current {
                let gain = current - cost;
                phi = tried;
                current = cost;
                damping = (damping * 0.3).max(1e-9);
                if gain <= 1e-12 * current {
                    break;
                }
            } else {
                damping *= 10.0;
                if damping > 1e8 {
                    break;
                }
            }
        }
        *frame = phi;
    }
}

/// The derivatives of one feature's position at one frame: `(node, d x / d phi)` for the
/// angles up its chain and `(point slot, d x / d P)` for the intermediate points on it, and its
/// residual against `seen`.
#[allow(clippy::type_complexity, clippy::too_many_arguments)]
fn feature_terms(
    nodes: &[Node],
    c: &Carried,
    slot: &[Option<usize>],
    points: &[Vector2<f64>],
    r: &[Matrix2<f64>],
    at: &[Vector2<f64>],
    (g, f): (usize, usize),
    seen: Vector2<f64>,
) -> (Vec<(usize, Vector2<f64>)>, Vec<(usize, Matrix2<f64>)>, Vector2<f64>) {
    let chain = &c.chains[g];
    let parent = nodes[g].parent.expect("a terminal has a parent");
    let arm = r[g] * (c.rest[f] - points[parent]);
    let mut angles: Vec<(usize, Vector2<f64>)> = chain[..chain.len() - 1]
        .iter()
        .map(|&j| (j, perp(at[j] - at[nodes[j].parent.expect("not the base")])))
        .collect();
    angles.push((g, perp(arm)));
    let blocks = chain[..chain.len() - 1]
        .iter()
        .enumerate()
        .filter_map(|(k, &j)| slot[j].map(|s| (s, r[j] - r[chain[k + 1]])))
        .collect();
    (angles, blocks, at[parent] + arm - seen)
}

/// The summed squared residual of the rig.
fn cost(nodes: &[Node], c: &Carried, points: &[Vector2<f64>], angles: &[Vec<f64>]) -> f64 {
    let mut sum = 0.0;
    for (t, phi) in angles.iter().enumerate().skip(1) {
        let at = place(nodes, points, phi);
        for &(g, f) in &c.members {
            if let Some(seen) = c.paths[f][t] {
                let parent = nodes[g].parent.expect("a terminal has a parent");
                sum += (at[parent] + rotation(phi[g]) * (c.rest[f] - points[parent]) - seen).norm_squared();
            }
        }
    }
    sum
}

/// Levenberg-Marquardt over the intermediate points and every frame's angles at once. The
/// normal equations are a block per frame (its angles) bordered by the shared points, so the
/// frames are eliminated (their Schur complement) and the points solved first.
fn solve_jointly(
    nodes: &[Node],
    c: &Carried,
    points: &mut [Vector2<f64>],
    angles: &mut [Vec<f64>],
    guess: &[Vector2<f64>],
) {
    let m = nodes.len();
    let unknown: Vec<usize> = (1..m).filter(|&i| nodes[i].kind == NodeKind::Intermediate).collect();
    let mut slot = vec![None; m];
    for (k, &i) in unknown.iter().enumerate() {
        slot[i] = Some(k);
    }
    let n = 2 * unknown.len();
    let mut damping = 1e-4;
    let mut current = cost(nodes, c, points, angles);
    for _ in 0..ITERATIONS {
        let mut d = DMatrix::<f64>::zeros(n, n);
        let mut gp = DVector::<f64>::zeros(n);
        let mut frames = Vec::with_capacity(angles.len());
        for (t, phi) in angles.iter().enumerate().skip(1) {
            let r: Vec<Matrix2<f64>> = phi.iter().map(|&a| rotation(a)).collect();
            let at = place(nodes, points, phi);
            let mut a = DMatrix::<f64>::zeros(m, m);
            let mut cross = DMatrix::<f64>::zeros(m, n);
            let mut ga = DVector::<f64>::zeros(m);
            for &(g, f) in &c.members {
                let Some(seen) = c.paths[f][t] else { continue };
                let (da, dp, res) = feature_terms(nodes, c, &slot, points, &r, &at, (g, f), seen);
                for &(i, u) in &da {
                    ga[i] += u.dot(&res);
                    for &(j, v) in &da {
                        a[(i, j)] += u.dot(&v);
                    }
                    for &(s, b) in &dp {
                        let row = u.transpose() * b;
                        cross[(i, 2 * s)] += row[0];
                        cross[(i, 2 * s + 1)] += row[1];
                    }
                }
                for &(s, b) in &dp {
                    let g2 = b.transpose() * res;
                    gp[2 * s] += g2.x;
                    gp[2 * s + 1] += g2.y;
                    for &(q, e) in &dp {
                        let block = b.transpose() * e;
                        for (u, v) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                            d[(2 * s + u, 2 * q + v)] += block[(u, v)];
                        }
                    }
                }
            }
            frames.push((t, a, cross, ga));
        }
        let ridge = RIDGE * (0..n).map(|i| d[(i, i)]).sum::<f64>() / n.max(1) as f64 + 1e-12;
        for (k, &i) in unknown.iter().enumerate() {
            for u in 0..2 {
                d[(2 * k + u, 2 * k + u)] += ridge;
                gp[2 * k + u] += ridge * (points[i][u] - guess[i][u]);
            }
        }
        for i in 0..n {
            d[(i, i)] *= 1.0 + damping;
        }
        let mut schur = d;
        let mut rhs = -gp;
        let mut inverses = Vec::with_capacity(frames.len());
        for (_, a, cross, ga) in &mut frames {
            for i in 0..m {
                a[(i, i)] = a[(i, i)] * (1.0 + damping) + 1e-12;
            }
            let Some(inv) = a.clone().cholesky().map(|ch| ch.inverse()) else { return };
            let ic = &inv * &*cross;
            schur -= cross.transpose() * &ic;
            rhs += cross.transpose() * (&inv * &*ga);
            inverses.push((inv, ic));
        }
        let dp = if n > 0 {
            match schur.cholesky() {
                Some(ch) => ch.solve(&rhs),
                None => return,
            }
        } else {
            DVector::zeros(0)
        };
        let mut tried_points = points.to_vec();
        for (k, &i) in unknown.iter().enumerate() {
            tried_points[i] += Vector2::new(dp[2 * k], dp[2 * k + 1]);
        }
        let mut tried_angles = angles.to_vec();
        for ((t, _, _, ga), (inv, ic)) in frames.iter().zip(&inverses) {
            let step = -(inv * ga) - ic * &dp;
            for i in 0..m {
                tried_angles[*t][i] += step[i];
            }
        }
        let tried = cost(nodes, c, &tried_points, &tried_angles);
        if tried < current {
            let gain = current - tried;
            points.copy_from_slice(&tried_points);
            angles.clone_from_slice(&tried_angles);
            current = tried;
            damping = (damping * 0.3).max(1e-9);
            if gain <= 1e-12 * current.max(1e-300) {
                break;
            }
        } else {
            damping *= 10.0;
            if damping > 1e8 {
                break;
            }
        }
    }
}

/// Moves a point that lies within `shortest` of its parent's out to that distance, along the
/// direction of the guess (or straight up), so every branch has a direction; says whether any
/// moved.
fn keep_branches_long(nodes: &[Node], points: &mut [Vector2<f64>], guess: &[Vector2<f64>], shortest: f64) -> bool {
    let mut moved = false;
    for i in 1..nodes.len() {
        let p = nodes[i].parent.expect("not the base");
        let v = points[i] - points[p];
        if v.norm() < shortest {
            let g = guess[i] - guess[p];
            let dir = if g.norm() > 1e-12 { g.normalize() } else { Vector2::y() };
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
        let rig = fit_rig(&nodes, &paths, &rest, Vector2::zeros(), &guess, 1.0);
        assert!((rig.points[1] - fork).norm() < 1e-4, "fork at {:?}", rig.points[1]);
        for t in 0..frames {
            for f in 0..6 {
                let g = owner[f];
                let carried = rig.positions[1][t] + rotation(rig.angles[t][g]) * (rest[f] - rig.points[1]);
                assert!((carried - paths[f][t].unwrap()).norm() < 1e-4, "feature {f} frame {t}");
            }
        }
        assert!(rig.angles[0].iter().all(|&a| a == 0.0));
    }
}
