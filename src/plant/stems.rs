//! The plant's branches over all its pieces, parents first: each branch piece's curve skeleton
//! (`level_sets.rs`) hung from the branch it touches, joints where welded wood's stems grow from
//! one another, and the segment carrying every wood point (`carry.rs`).

use std::cmp::Reverse;

use super::attach::Attachment;
use super::level_sets::level_set_branches;
use super::{BASE_SHARE, FOOT, Piece, PlantBranch, PointOwner, V3, axis, carry};
use crate::mesh::Model;

/// A branch's parent gets a joint where it grows, unless one is this near, as a share of the
/// height.
const JUNCTION_GAP: f64 = 0.02;

/// The branches grown over every piece, and what carries each wood point.
pub(super) struct Grown {
    pub(super) branches: Vec<PlantBranch>,
    /// Per mesh, per point; leaves' points are not set.
    pub(super) owners: Vec<Vec<PointOwner>>,
    /// Per branch: its axis as found (the leaves hang from it).
    pub(super) centre_lines: Vec<Vec<V3>>,
    /// Per branch: whether it is welded wood, which bends.
    pub(super) bending: Vec<bool>,
}

/// The branches of every piece in `attach`'s order (parents first), each piece's first hung
/// from the branch carrying its contact.
pub(super) fn grow_branches(
    model: &Model,
    pieces: &[Piece],
    branch_pieces: &[usize],
    meshes: &[Vec<V3>],
    edges: &[Vec<Vec<(usize, f64)>>],
    attach: &[Attachment],
    height: f64,
) -> Grown {
    let mut owners: Vec<Vec<PointOwner>> = model
        .meshes
        .iter()
        .map(|m| vec![PointOwner { branch: 0, segment: 0, to_parent: 0.0 }; m.points.len()])
        .collect();
    let mut branches: Vec<PlantBranch> = Vec::new();
    // Per branch: its axis as found (the leaves hang from it), and whether it is a piece of its
    // own hanging from another: rigid at its base, where it touches its parent and barely moves;
    // blending it into a parent that turns otherwise would stretch it.
    let mut centre_lines: Vec<Vec<V3>> = Vec::new();
    let mut rigid_base: Vec<bool> = Vec::new();
    let mut bending: Vec<bool> = Vec::new();
    for &Attachment { piece, root, parent: parent_point } in attach {
        let parent_owner = parent_point.map(|q| owners[q.mesh][q.point as usize]);
        let p = &pieces[piece];
        // The trunk grows from its whole foot; another piece from where it touches its parent.
        let roots: Vec<usize> = match parent_point {
            Some(q) => {
                // Its base: its points about as near its parent as the nearest.
                let contact = meshes[p.mesh][root as usize];
                let gap = (contact - meshes[q.mesh][q.point as usize]).norm();
                let reach = 2.0 * gap + BASE_SHARE * height;
                let base =
                    (0..p.points.len()).filter(|&i| (meshes[p.mesh][p.points[i] as usize] - contact).norm() <= reach);
                base.collect()
            }
            None => {
                let lowest = meshes[p.mesh][root as usize].y;
                let low: Vec<bool> =
                    p.points.iter().map(|&k| meshes[p.mesh][k as usize].y < lowest + FOOT * height).collect();
                largest_part(&edges[piece], &low)
            }
        };
        let sub = level_set_branches(&meshes[p.mesh], &edges[piece], &p.points, &roots, height);
        let first = branches.len();
        centre_lines.extend(sub.branches.iter().map(|b| b.centre_line.clone()));
        rigid_base.extend((0..sub.branches.len()).map(|b| b == 0 && parent_point.is_some()));
        // A piece that is one stem is modelled to move as one (a rigid piece on its pivot, as
        // the plant's own leaves lie along it); wood welded from several bends along its stems.
        let welded = sub.branches.len() > 1;
        bending.extend(std::iter::repeat_n(welded, sub.branches.len()));
        for b in &sub.branches {
            let (parent, parent_segment) = match b.parent {
                Some(q) => (Some(first + q), b.branch.parent_segment),
                None => (parent_owner.map(|o| o.branch as usize), parent_owner.map_or(0, |o| o.segment as usize)),
            };
            let order = parent.map_or(0, |q| branches[q].order + 1);
            let bends = if welded { b.branch.bends.clone() } else { Vec::new() };
            branches.push(PlantBranch { parent, order, parent_segment, bends, ..b.branch.clone() });
        }
        for (&v, &b) in p.points.iter().zip(&sub.carriers) {
            owners[p.mesh][v as usize].branch = (first + b as usize) as u32;
        }
    }
    add_junction_joints(&mut branches, &bending, height);
    let stems: Vec<carry::StemCarrier> = (branches.iter().enumerate())
        .map(|(k, b)| carry::StemCarrier::new(b, k as u32, rigid_base[k], height))
        .collect();
    for &i in branch_pieces {
        let p = &pieces[i];
        for &v in &p.points {
            let o = &mut owners[p.mesh][v as usize];
            *o = stems[o.branch as usize].carry(&meshes[p.mesh][v as usize]);
        }
    }
    Grown { branches, owners, centre_lines, bending }
}

/// A joint on each `bending` parent's axis where a branch grows from it (unless one is near
/// already), so that the branch's pivot turns with the wood around it however the parent bends;
/// and each branch's segment of its parent's axis.
pub(super) fn add_junction_joints(branches: &mut [PlantBranch], bending: &[bool], height: f64) {
    let gap = JUNCTION_GAP * height;
    for k in 0..branches.len() {
        let Some(p) = branches[k].parent.filter(|&p| bending[p]) else { continue };
        let axis = branches[p].axis();
        let (segment, arc) = axis::project(&axis, &branches[k].base);
        let arcs = axis::arcs(&axis);
        if arcs.iter().all(|&a| (a - arc).abs() >= gap) {
            let w = (arc - arcs[segment]) / (arcs[segment + 1] - arcs[segment]).max(1e-300);
            let at = axis[segment] + w * (axis[segment + 1] - axis[segment]);
            branches[p].bends.insert(segment, at);
        }
    }
    for k in 0..branches.len() {
        if let Some(p) = branches[k].parent {
            branches[k].parent_segment = axis::project(&branches[p].axis(), &branches[k].base).0;
        }
    }
}

/// The largest connected part of the points marked `on` (the first, of parts as large): a
/// piece's foot, not a stem trailing on the ground beside it.
fn largest_part(edges: &[Vec<(usize, f64)>], on: &[bool]) -> Vec<usize> {
    let mut parts = crate::unionfind::UnionFind::new(on.len());
    for (v, e) in edges.iter().enumerate().filter(|(v, _)| on[*v]) {
        for &(w, _) in e.iter().filter(|(w, _)| on[*w]) {
            parts.union(v, w);
        }
    }
    let part = parts.roots();
    let mut size = vec![0usize; on.len()];
    for v in (0..on.len()).filter(|&v| on[v]) {
        size[part[v]] += 1;
    }
    let largest = (0..on.len()).filter(|&v| on[v]).max_by_key(|&v| (size[part[v]], Reverse(part[v])));
    largest.map_or_else(Vec::new, |l| (0..on.len()).filter(|&v| on[v] && part[v] == part[l]).collect())
}
