//! How the branch pieces of a plant hang from one another: contacts between pieces, a tree
//! over them grown from the trunk (Prim's), and the choice of trunk.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use super::{CONTACT_SAMPLES, CONTACT_SHARE, Piece, TRUNK_CANDIDATES, TRUNK_LOWER, V3};

/// The branch pieces in the order they hang from one another, the trunk first: each piece,
/// its root point (where its level sets start) and the parent piece's point it touches there.
#[allow(clippy::type_complexity)]
pub(super) fn attach_pieces(
    pieces: &[Piece],
    branch_pieces: &[usize],
    meshes: &[Vec<V3>],
    height: f64,
) -> Vec<(usize, u32, Option<(usize, u32)>)> {
    let at = |piece: usize, k: u32| meshes[pieces[piece].mesh][k as usize];
    let lowest = |piece: usize| {
        let p = &pieces[piece];
        *p.points.iter().min_by(|&&a, &&b| at(piece, a).y.total_cmp(&at(piece, b).y).then(a.cmp(&b))).expect("a point")
    };
    if branch_pieces.len() == 1 {
        return vec![(branch_pieces[0], lowest(branch_pieces[0]), None)];
    }
    // Each branch piece's bounds and a tree of its points, for contacts between pieces.
    let bounds: Vec<(V3, V3)> = branch_pieces
        .iter()
        .map(|&i| {
            let pts = pieces[i].points.iter().map(|&k| at(i, k));
            pts.fold((V3::repeat(f64::INFINITY), V3::repeat(f64::NEG_INFINITY)), |(l, h), p| (l.inf(&p), h.sup(&p)))
        })
        .collect();
    let trees: Vec<ImmutableKdTree<f64, 3>> = branch_pieces
        .par_iter()
        .map(|&i| {
            let pts: Vec<[f64; 3]> = pieces[i].points.iter().map(|&k| at(i, k).into()).collect();
            ImmutableKdTree::new_from_slice(&pts).expect("a piece has points")
        })
        .collect();
    let reach = CONTACT_SHARE * height;
    // Every piece's contact with every piece near it: (cost, child, parent, child point, parent point).
    let contacts: Vec<Vec<(f64, usize, usize, u32, u32)>> = (0..branch_pieces.len())
        .into_par_iter()
        .map(|a| {
            let pa = &pieces[branch_pieces[a]];
            let (alo, ahi) = bounds[a];
            let axis_lo = alo - V3::repeat(reach);
            let axis_hi = ahi + V3::repeat(reach);
            let step = pa.points.len().div_ceil(CONTACT_SAMPLES).max(1);
            let extent = (ahi - alo).norm().max(1e-12);
            let along = principal_axis(pa.points.iter().map(|&k| at(branch_pieces[a], k)));
            let (t_lo, t_hi) = pa.points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &k| {
                let t = at(branch_pieces[a], k).dot(&along);
                (l.min(t), h.max(t))
            });
            let mut out = Vec::new();
            for b in 0..branch_pieces.len() {
                let (blo, bhi) = bounds[b];
                if b == a || (0..3).any(|c| blo[c] > axis_hi[c] || bhi[c] < axis_lo[c]) {
                    continue;
                }
                let mut best = (f64::INFINITY, 0u32, 0u32);
                for &k in pa.points.iter().step_by(step) {
                    let q: [f64; 3] = at(branch_pieces[a], k).into();
                    let n = trees[b].query(&q).nearest_one::<SquaredEuclidean<f64>>().execute();
                    if n.distance < best.0 {
                        best = (n.distance, k, pieces[branch_pieces[b]].points[n.item as usize]);
                    }
                }
                let d = best.0.sqrt();
                if d <= reach {
                    // A piece hangs from its parent at one of its ends: a contact halfway along
                    // it costs a quarter of its extent more.
                    let t = (at(branch_pieces[a], best.1).dot(&along) - t_lo) / (t_hi - t_lo).max(1e-12);
                    let cost = d + 0.5 * t.min(1.0 - t).max(0.0) * extent;
                    out.push((cost, a, b, best.1, best.2));
                }
            }
            out
        })
        .collect();
    let mut into: Vec<Vec<(f64, usize, u32, u32)>> = vec![Vec::new(); branch_pieces.len()];
    for c in contacts.iter().flatten() {
        into[c.2].push((c.0, c.1, c.3, c.4));
    }
    // Prim's tree over the contacts from a trunk, and what its contacts cost in all.
    let extent = |i: usize| (bounds[i].1 - bounds[i].0).norm();
    let grow = |trunk: usize| {
        let trunk_at = branch_pieces.iter().position(|&i| i == trunk).expect("the trunk is a branch piece");
        let mut done = vec![false; branch_pieces.len()];
        let mut out = vec![(trunk, lowest(trunk), None)];
        let mut total = 0.0;
        let mut heap = BinaryHeap::new();
        // A piece hangs from its parent along the parent, not at the parent's own base, where the
        // parent's siblings start too: a contact there costs up to half the child's extent more
        // (the trunk aside, whose base is the ground: stems start from its foot).
        let push_from = |heap: &mut BinaryHeap<_>, b: usize, root: u32| {
            let base = at(branch_pieces[b], root);
            for &(cost, a, ka, kb) in &into[b] {
                let near = match branch_pieces[b] == trunk {
                    true => 0.0,
                    false => 1.0 - (at(branch_pieces[b], kb) - base).norm() / (0.25 * extent(b)).max(1e-12),
                };
                heap.push(Reverse((Ordered(cost + 0.5 * extent(a) * near.max(0.0)), a, b, ka, kb)));
            }
        };
        done[trunk_at] = true;
        push_from(&mut heap, trunk_at, lowest(trunk));
        loop {
            while let Some(Reverse((Ordered(cost), a, b, ka, kb))) = heap.pop() {
                if done[a] {
                    continue;
                }
                done[a] = true;
                total += cost;
                out.push((branch_pieces[a], ka, Some((pieces[branch_pieces[b]].mesh, kb))));
                push_from(&mut heap, a, ka);
            }
            // A piece that touches nothing hangs from the nearest piece already in the tree.
            let Some(a) = (0..branch_pieces.len()).find(|&a| !done[a]) else { break };
            let pa = &pieces[branch_pieces[a]];
            let step = pa.points.len().div_ceil(CONTACT_SAMPLES).max(1);
            let mut best = (f64::INFINITY, 0usize, 0u32, 0u32);
            for b in (0..branch_pieces.len()).filter(|&b| done[b]) {
                for &k in pa.points.iter().step_by(step) {
                    let q: [f64; 3] = at(branch_pieces[a], k).into();
                    let n = trees[b].query(&q).nearest_one::<SquaredEuclidean<f64>>().execute();
                    if n.distance < best.0 {
                        best = (n.distance, b, k, pieces[branch_pieces[b]].points[n.item as usize]);
                    }
                }
            }
            heap.push(Reverse((Ordered(best.0), a, best.1, best.2, best.3)));
        }
        (out, total)
    };
    // The trunk: of the pieces reaching lowest, the one the others hang from most cheaply (a
    // drooping branch made the trunk would have the trunk hang from it halfway along the trunk).
    let mut candidates: Vec<usize> = branch_pieces.to_vec();
    candidates.sort_by(|&a, &b| at(a, lowest(a)).y.total_cmp(&at(b, lowest(b)).y).then(a.cmp(&b)));
    candidates.truncate(TRUNK_CANDIDATES);
    // Near ties (a piece and those starting where it ends hang as cheaply from one another) go
    // to the piece reaching lower.
    let bottom = at(candidates[0], lowest(candidates[0])).y;
    candidates
        .into_iter()
        .map(|i| {
            let (tree, cost) = grow(i);
            (tree, cost + TRUNK_LOWER * (at(i, lowest(i)).y - bottom))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("a branch piece")
        .0
}

/// An `f64` ordered by `total_cmp`, for heaps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Ordered(pub(super) f64);
impl Eq for Ordered {}
impl PartialOrd for Ordered {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Ordered {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// The direction along which points spread most.
fn principal_axis(points: impl Iterator<Item = V3> + Clone) -> V3 {
    let e = super::scatter_eigen(points);
    let k = e.eigenvalues.imax();
    e.eigenvectors.column(k).into_owned()
}
