//! How the branch pieces of a plant hang from one another: contacts between pieces, a tree
//! over them from the trunk (the cheapest reaching every piece), and the choice of trunk.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use super::arborescence::{Edge, min_arborescence};
use super::{CONTACT_SAMPLES, CONTACT_SHARE, Piece, TRUNK_CANDIDATES, TRUNK_LOWER, V3};
use crate::bounds::Bounds;

/// A piece's width about a point is read off this many points nearest it.
const WIDTH_POINTS: std::num::NonZeroUsize = std::num::NonZeroUsize::new(8).expect("not zero");

/// The branch pieces in the order they hang from one another, the trunk first: each piece,
/// its root point (where its level sets start) and the parent piece's point it touches there.
#[allow(clippy::type_complexity)]
pub(super) fn attach_pieces(
    pieces: &[Piece],
    branch_pieces: &[usize],
    meshes: &[Vec<V3>],
    edges: &[Vec<Vec<(usize, f64)>>],
    mesh_parent: &[Option<usize>],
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
            let b = Bounds::of(pieces[i].points.iter().map(|&k| at(i, k).into()));
            (V3::from(b.lo), V3::from(b.hi))
        })
        .collect();
    let trees: Vec<ImmutableKdTree<f64, 3>> = branch_pieces
        .par_iter()
        .map(|&i| {
            let pts: Vec<[f64; 3]> = pieces[i].points.iter().map(|&k| at(i, k).into()).collect();
            ImmutableKdTree::new_from_slice(&pts).expect("a piece has points")
        })
        .collect();
    // Where piece `a` comes nearest piece `b`, from a sample of its points: how near, its point
    // and `b`'s.
    let nearest = |a: usize, b: usize| {
        let pa = &pieces[branch_pieces[a]];
        let step = pa.points.len().div_ceil(CONTACT_SAMPLES).max(1);
        let mut best = (f64::INFINITY, 0u32, 0u32);
        for &k in pa.points.iter().step_by(step) {
            let q: [f64; 3] = at(branch_pieces[a], k).into();
            let n = trees[b].query(&q).nearest_one::<SquaredEuclidean<f64>>().execute();
            if n.distance < best.0 {
                best = (n.distance, k, pieces[branch_pieces[b]].points[n.item as usize]);
            }
        }
        (best.0.sqrt(), best.1, best.2)
    };
    let reach = CONTACT_SHARE * height;
    // Where the file says which mesh hangs from which, a piece hangs from a piece of its own mesh
    // or of its mesh's parent (a mesh the file hangs from none, from another such).
    let hierarchy = mesh_parent.iter().any(Option::is_some);
    let may_hang = |child: usize, parent: usize| {
        !hierarchy
            || child == parent
            || mesh_parent[child] == Some(parent)
            || (mesh_parent[child].is_none() && mesh_parent[parent].is_none())
    };
    // Every piece's contact with every piece near it: (cost, child, parent, child point, parent point).
    let contacts: Vec<Vec<(f64, usize, usize, u32, u32)>> = (0..branch_pieces.len())
        .into_par_iter()
        .map(|a| {
            let pa = &pieces[branch_pieces[a]];
            let (alo, ahi) = bounds[a];
            let axis_lo = alo - V3::repeat(reach);
            let axis_hi = ahi + V3::repeat(reach);
            let extent = (ahi - alo).norm().max(1e-12);
            // Its point farthest from a point, and how far: about its length from one of its
            // ends, half that from its middle (however it curves).
            let farthest = |from: V3| {
                let far = pa.points.iter().map(|&k| (k, (at(branch_pieces[a], k) - from).norm()));
                far.max_by(|x, y| x.1.total_cmp(&y.1).then(y.0.cmp(&x.0))).expect("a point")
            };
            let sweep = farthest(at(branch_pieces[a], pa.points[0])).0;
            let length = farthest(at(branch_pieces[a], sweep)).1.max(1e-12);
            // How wide its mesh is about a point: its shortest edges there (a tube's rings narrow
            // as it tapers from its base).
            let width_at = |k: u32| {
                let q: [f64; 3] = at(branch_pieces[a], k).into();
                let near = trees[a].query(&q).nearest_n::<SquaredEuclidean<f64>>(WIDTH_POINTS).execute();
                let shortest = |i: usize| {
                    let lengths = edges[branch_pieces[a]][i].iter().map(|e| e.1);
                    lengths.filter(|&d| d > 1e-9 * height).fold(f64::INFINITY, f64::min)
                };
                let mut w: Vec<f64> = near.iter().map(|n| shortest(n.item as usize)).collect();
                w.sort_by(f64::total_cmp);
                w[w.len() / 2]
            };
            let weigh = |(d, k, kb): (f64, u32, u32), b: usize| {
                // A piece hangs from its parent at one of its ends: a contact halfway along it
                // costs a quarter of its extent more,
                let (far, reach_from) = farthest(at(branch_pieces[a], k));
                let t = (1.0 - reach_from / length).max(0.0);
                // and one at its narrower end up to half its extent more.
                let (here, there) = (width_at(k), width_at(far));
                let narrow = match here.is_finite() && there.is_finite() && there > here {
                    true => (there - here) / there * (1.0 - 2.0 * t).max(0.0),
                    false => 0.0,
                };
                (d + 0.5 * t * extent + 0.5 * narrow * extent, a, b, k, kb)
            };
            let own = pieces[branch_pieces[a]].mesh;
            let mut out = Vec::new();
            for b in 0..branch_pieces.len() {
                let (blo, bhi) = bounds[b];
                if b == a || !may_hang(own, pieces[branch_pieces[b]].mesh) {
                    continue;
                }
                if (0..3).any(|c| blo[c] > axis_hi[c] || bhi[c] < axis_lo[c]) {
                    continue;
                }
                let c = nearest(a, b);
                if c.0 <= reach {
                    out.push(weigh(c, b));
                }
            }
            // A mesh the file hangs from another reaches it, however far.
            if let Some(up) = mesh_parent[own].filter(|&up| !out.iter().any(|o| pieces[branch_pieces[o.2]].mesh == up))
            {
                let nearest = (0..branch_pieces.len())
                    .filter(|&b| pieces[branch_pieces[b]].mesh == up)
                    .map(|b| (nearest(a, b), b))
                    .min_by(|x, y| x.0.0.total_cmp(&y.0.0));
                out.extend(nearest.map(|(c, b)| weigh(c, b)));
            }
            out
        })
        .collect();
    let contacts: Vec<(f64, usize, usize, u32, u32)> = contacts.into_iter().flatten().collect();
    let extent = |i: usize| (bounds[i].1 - bounds[i].0).norm();
    // The cheapest tree of contacts from a trunk (every piece chooses the parent it hangs from
    // most cheaply, cycles broken where that costs least), and what its contacts cost in all.
    let grow = |trunk: usize| {
        let trunk_at = branch_pieces.iter().position(|&i| i == trunk).expect("the trunk is a branch piece");
        let mut links = contacts.clone();
        // A piece the trunk cannot reach through contacts hangs from the nearest piece it can.
        let mut reached = vec![false; branch_pieces.len()];
        let mut below: Vec<Vec<usize>> = vec![Vec::new(); branch_pieces.len()];
        for c in &links {
            below[c.2].push(c.1);
        }
        let reach_from = |reached: &mut Vec<bool>, below: &[Vec<usize>], from: usize| {
            let mut stack = vec![from];
            reached[from] = true;
            while let Some(b) = stack.pop() {
                for &a in &below[b] {
                    if !reached[a] {
                        reached[a] = true;
                        stack.push(a);
                    }
                }
            }
        };
        reach_from(&mut reached, &below, trunk_at);
        while let Some(a) = (0..branch_pieces.len()).find(|&a| !reached[a]) {
            let ((d, k, kb), b) = (0..branch_pieces.len())
                .filter(|&b| reached[b])
                .map(|b| (nearest(a, b), b))
                .min_by(|x, y| x.0.0.total_cmp(&y.0.0))
                .expect("the trunk is reached");
            links.push((d, a, b, k, kb));
            below[b].push(a);
            reach_from(&mut reached, &below, a);
        }
        let tree = |costs: &[f64]| {
            let edges: Vec<Edge> =
                links.iter().zip(costs).map(|(c, &cost)| Edge { from: c.2, to: c.1, cost }).collect();
            min_arborescence(branch_pieces.len(), trunk_at, &edges).expect("every piece is reached")
        };
        let first: Vec<f64> = links.iter().map(|c| c.0).collect();
        let into = tree(&first);
        // A piece hangs from its parent along the parent, not at the parent's own base, where the
        // parent's siblings start too: a contact there costs up to half the child's extent more
        // (the trunk aside, whose base is the ground: stems start from its foot).
        let base: Vec<V3> = (0..branch_pieces.len())
            .map(|b| match into[b] {
                Some(e) => at(branch_pieces[b], links[e].3),
                None => at(trunk, lowest(trunk)),
            })
            .collect();
        let second: Vec<f64> = links
            .iter()
            .map(|&(cost, a, b, _, kb)| {
                let near = match b == trunk_at {
                    true => 0.0,
                    false => 1.0 - (at(branch_pieces[b], kb) - base[b]).norm() / (0.25 * extent(b)).max(1e-12),
                };
                cost + 0.5 * extent(a) * near.max(0.0)
            })
            .collect();
        let into = tree(&second);
        let total: f64 = into.iter().flatten().map(|&e| second[e]).sum();
        // Parents before children, breadth first from the trunk.
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); branch_pieces.len()];
        for (a, e) in into.iter().enumerate() {
            if let Some(e) = *e {
                children[links[e].2].push(a);
            }
        }
        let mut out = vec![(trunk, lowest(trunk), None)];
        let mut queue = std::collections::VecDeque::from([trunk_at]);
        while let Some(b) = queue.pop_front() {
            for &a in &children[b] {
                let (_, _, _, ka, kb) = links[into[a].expect("a child has its edge")];
                out.push((branch_pieces[a], ka, Some((pieces[branch_pieces[b]].mesh, kb))));
                queue.push_back(a);
            }
        }
        (out, total)
    };
    // The trunk: of the pieces reaching lowest, the one the others hang from most cheaply (a
    // drooping branch made the trunk would have the trunk hang from it halfway along the trunk).
    let mut candidates: Vec<usize> =
        branch_pieces.iter().copied().filter(|&i| mesh_parent[pieces[i].mesh].is_none()).collect();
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
