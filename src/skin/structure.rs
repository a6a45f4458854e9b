//! The target plant's own structure, read off its mesh: a plant graph of branches, each with its
//! base (the pivot it turns about, on its parent), its end, its thickness, its parent and its
//! order (the trunk 0, its children 1, ...), and for every point of the mesh the branch that
//! carries it. [`crate::skin::retarget`] drives the graph's branches by the captured joints.
//!
//! The mesh's connected pieces come first ([`crate::skin::weights::pieces`], or a point
//! instancer's instances): flat pieces facing across their thin axis, not large against the
//! plant, are leaves, the others branch pieces. The branch pieces form a tree: each hangs from
//! the piece it comes nearest at one of its ends (Prim's tree over the contacts, each weighed by
//! how far along the piece it lies and whether it is at the parent's own base), grown from the
//! trunk, which is the piece among those reaching lowest that the others hang from most cheaply. Within a piece, the branches are the
//! piece's curve skeleton: geodesic level sets from the piece's base (its contact with its
//! parent; the trunk's foot) split into connected bands, the bands form a tree, and a fork
//! starts new branches (the largest continues its parent), so a mesh that is one piece still
//! gets its branches. Each leaf hangs rigidly from the branch nearest its stalk.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::mesh::Model;

type V3 = Vector3<f64>;

/// One branch of the plant graph, in the mesh's space.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantBranch {
    /// An earlier branch; `None` for the trunk.
    pub parent: Option<usize>,
    /// Forks from the trunk: 0 for the trunk.
    pub order: usize,
    /// Where it joins its parent (the trunk's foot): its pivot.
    pub base: V3,
    pub end: V3,
    /// Its mean radius.
    pub thickness: f64,
    /// The leaves it carries.
    pub leaves: usize,
}

impl PlantBranch {
    pub fn length(&self) -> f64 {
        (self.end - self.base).norm()
    }
}

/// What carries one point: its branch and the share of that branch's parent (of the anchored
/// foot, for the trunk), blending across the joint at the branch's base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointOwner {
    pub branch: u32,
    pub to_parent: f32,
}

/// The plant graph: branches in parents-first order, the trunk first.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantGraph {
    /// The mesh's height: its extent along +Y.
    pub height: f64,
    pub branches: Vec<PlantBranch>,
    /// Per mesh, per point.
    pub owners: Vec<Vec<PointOwner>>,
    /// Per mesh, per point: its connected piece, numbered over the whole model.
    pub pieces: Vec<Vec<u32>>,
    /// Per piece: whether it is a leaf.
    pub leaf_pieces: Vec<bool>,
    /// Per piece: the piece it hangs from (a branch's parent piece, a leaf's twig); `None` for
    /// the trunk's.
    pub piece_parents: Vec<Option<u32>>,
}

/// A connected piece: its mesh and its points there.
struct Piece {
    mesh: usize,
    points: Vec<u32>,
    leaf: bool,
}

/// How small and how flat a leaf is: its extent under this share of the plant's height, and its
/// thickness under this share of its extent.
const LEAF_EXTENT: f64 = 0.5;
const LEAF_FLATNESS: f64 = 0.08;
/// A leaf's faces face along its thin axis: the area-weighted mean of how much, at least.
const LEAF_FACING: f64 = 0.5;
/// The trunk's foot: its points within this share of the height of its lowest.
const FOOT: f64 = crate::skin::wholeness::FOOT;
/// So many of the branch pieces reaching lowest are tried as the trunk.
const TRUNK_CANDIDATES: usize = 64;
/// What reaching higher than the lowest costs a trunk, per unit of height.
const TRUNK_LOWER: f64 = 0.1;
/// A branch blends into its parent over this share of its length from its base.
const BLEND_SHARE: f64 = 0.3;
/// Level-set bands are this share of the height wide.
const BAND_SHARE: f64 = 0.02;
/// A contact is looked for this far from a piece, as a share of the height.
const CONTACT_SHARE: f64 = 0.06;
/// Points of a piece tried for its contact, at most.
const CONTACT_SAMPLES: usize = 256;

fn point(p: &[f32; 3]) -> V3 {
    V3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

/// Recovers the plant graph of `model`.
pub fn compute_plant_graph(model: &Model) -> Result<PlantGraph> {
    let (lo, hi) = model.bounds();
    let height = (hi[1] - lo[1]) as f64;
    if !(height.is_finite() && height > 0.0) {
        return Err(Error::invalid(
            "mesh",
            "it has no height to find branches in: windcap binds plants standing along +Y",
        ));
    }
    let (pieces_of, mut pieces) = connected_pieces(model, height);
    if pieces.iter().all(|p| p.leaf) {
        // Cards only: the largest carries the rest.
        let largest = (0..pieces.len()).max_by_key(|&i| (pieces[i].points.len(), Reverse(i))).expect("a point");
        pieces[largest].leaf = false;
    }
    let meshes: Vec<Vec<V3>> = model.meshes.iter().map(|m| m.points.iter().map(point).collect()).collect();
    let branch_pieces: Vec<usize> = (0..pieces.len()).filter(|&i| !pieces[i].leaf).collect();
    let attach = attach_pieces(&pieces, &branch_pieces, &meshes, height);
    let mut owners: Vec<Vec<PointOwner>> =
        model.meshes.iter().map(|m| vec![PointOwner { branch: 0, to_parent: 0.0 }; m.points.len()]).collect();
    let edges = piece_edges(model, &pieces_of, &pieces, &meshes);
    let mut branches: Vec<PlantBranch> = Vec::new();
    for &(piece, root, parent_point) in &attach {
        let parent_branch = parent_point.map(|(mesh, p)| owners[mesh][p as usize].branch as usize);
        let p = &pieces[piece];
        // The trunk grows from its whole foot; another piece from where it touches its parent.
        let roots: Vec<usize> = match parent_point {
            Some((mesh, q)) => {
                // Its base: its points about as near its parent as the nearest.
                let contact = meshes[p.mesh][root as usize];
                let gap = (contact - meshes[mesh][q as usize]).norm();
                let reach = 2.0 * gap + BAND_SHARE * height;
                let base =
                    (0..p.points.len()).filter(|&i| (meshes[p.mesh][p.points[i] as usize] - contact).norm() <= reach);
                base.collect()
            }
            None => {
                let lowest = meshes[p.mesh][root as usize].y;
                let foot =
                    (0..p.points.len()).filter(|&i| meshes[p.mesh][p.points[i] as usize].y < lowest + FOOT * height);
                foot.collect()
            }
        };
        let sub = level_set_branches(&meshes[p.mesh], &edges[piece], &p.points, &roots, height);
        let first = branches.len();
        for b in &sub.branches {
            let parent = match b.parent {
                Some(q) => Some(first + q),
                None => parent_branch,
            };
            let order = parent.map_or(0, |q| branches[q].order + 1);
            branches.push(PlantBranch { parent, order, ..b.branch.clone() });
        }
        for (&v, o) in p.points.iter().zip(&sub.owners) {
            // A piece of its own turns rigidly about its pivot on its parent: blending it into a
            // parent that turns otherwise would stretch it, and where it touches its parent (about
            // its pivot) it barely moves. Forks within a piece, and the trunk's foot, blend.
            let own = o.branch == 0 && parent_point.is_some();
            let to_parent = if own { 0.0 } else { o.to_parent };
            owners[p.mesh][v as usize] = PointOwner { branch: (first + o.branch as usize) as u32, to_parent };
        }
    }
    let mut piece_parents: Vec<Option<u32>> = vec![None; pieces.len()];
    for &(piece, _, parent_point) in &attach {
        piece_parents[piece] = parent_point.map(|(mesh, q)| pieces_of[mesh][q as usize]);
    }
    for (leaf, (mesh, q)) in hang_leaves(&pieces, &branch_pieces, &meshes, &mut owners, &mut branches) {
        piece_parents[leaf] = Some(pieces_of[mesh][q as usize]);
    }
    let leaf_pieces = pieces.iter().map(|p| p.leaf).collect();
    Ok(PlantGraph { height, branches, owners, pieces: pieces_of, leaf_pieces, piece_parents })
}

/// Every branch piece's edges (with their lengths), its points numbered by their place in the
/// piece's list; leaf pieces get none.
fn piece_edges(
    model: &Model,
    pieces_of: &[Vec<u32>],
    pieces: &[Piece],
    meshes: &[Vec<V3>],
) -> Vec<Vec<Vec<(usize, f64)>>> {
    let mut index_in_piece: Vec<Vec<u32>> = meshes.iter().map(|m| vec![0; m.len()]).collect();
    for p in pieces {
        for (i, &k) in p.points.iter().enumerate() {
            index_in_piece[p.mesh][k as usize] = i as u32;
        }
    }
    let mut edges: Vec<Vec<Vec<(usize, f64)>>> =
        pieces.iter().map(|p| if p.leaf { Vec::new() } else { vec![Vec::new(); p.points.len()] }).collect();
    for (mi, m) in model.meshes.iter().enumerate() {
        let mut at = 0;
        for &c in &m.face_vertex_counts {
            let f = &m.face_vertex_indices[at..at + c as usize];
            at += c as usize;
            let piece = pieces_of[mi][f[0] as usize] as usize;
            if pieces[piece].leaf {
                continue;
            }
            for k in 0..f.len() {
                let (a, b) = (f[k] as usize, f[(k + 1) % f.len()] as usize);
                let d = (meshes[mi][a] - meshes[mi][b]).norm();
                let (ia, ib) = (index_in_piece[mi][a] as usize, index_in_piece[mi][b] as usize);
                edges[piece][ia].push((ib, d));
                edges[piece][ib].push((ia, d));
            }
        }
    }
    edges
}

/// Every mesh's connected pieces (a point instancer's instances where the mesh has them),
/// numbered over the model, and each piece classified.
fn connected_pieces(model: &Model, height: f64) -> (Vec<Vec<u32>>, Vec<Piece>) {
    let mut pieces: Vec<Piece> = Vec::new();
    let mut pieces_of = Vec::with_capacity(model.meshes.len());
    for (mi, m) in model.meshes.iter().enumerate() {
        let local: Vec<usize> = match &m.rigid_pieces {
            Some(given) => given.iter().map(|&p| p as usize).collect(),
            None => crate::skin::weights::pieces(m.points.len(), &m.face_vertex_counts, &m.face_vertex_indices),
        };
        let mut number = std::collections::HashMap::new();
        let of: Vec<u32> = local
            .iter()
            .enumerate()
            .map(|(i, &r)| {
                let n = *number.entry(r).or_insert_with(|| {
                    pieces.push(Piece { mesh: mi, points: Vec::new(), leaf: false });
                    pieces.len() - 1
                });
                pieces[n].points.push(i as u32);
                n as u32
            })
            .collect();
        pieces_of.push(of);
    }
    let thin: Vec<Option<V3>> = pieces
        .par_iter()
        .map(|p| {
            let pts: Vec<V3> = p.points.iter().map(|&i| point(&model.meshes[p.mesh].points[i as usize])).collect();
            flat_axis(&pts, height)
        })
        .collect();
    // A leaf faces across its thin axis; a short wide tube (a trunk's stub) is as flat, but its
    // faces look out sideways.
    let mut facing = vec![(0.0f64, 0.0f64); pieces.len()];
    for (mi, m) in model.meshes.iter().enumerate() {
        for t in m.triangles() {
            let piece = pieces_of[mi][t[0] as usize] as usize;
            let Some(axis) = thin[piece] else { continue };
            let [a, b, c] = t.map(|k| point(&m.points[k as usize]));
            let n = (b - a).cross(&(c - a));
            facing[piece].0 += n.dot(&axis).abs();
            facing[piece].1 += n.norm();
        }
    }
    for (p, (along, total)) in pieces.iter_mut().zip(facing) {
        p.leaf = total > 0.0 && along >= LEAF_FACING * total;
    }
    (pieces_of, pieces)
}

/// A piece's thin axis when it is flat and not large against the plant, as a leaf is.
fn flat_axis(points: &[V3], height: f64) -> Option<V3> {
    let lo = points.iter().fold(V3::repeat(f64::INFINITY), |a, p| a.inf(p));
    let hi = points.iter().fold(V3::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
    if (hi - lo).norm() > LEAF_EXTENT * height {
        return None;
    }
    let mean = points.iter().sum::<V3>() / points.len() as f64;
    let cov = points.iter().fold(Matrix3::zeros(), |a, p| a + (p - mean) * (p - mean).transpose());
    let eigen = cov.symmetric_eigen();
    let mut order: Vec<usize> = (0..3).collect();
    order.sort_by(|&a, &b| eigen.eigenvalues[a].total_cmp(&eigen.eigenvalues[b]));
    let e: Vec<f64> = order.iter().map(|&k| eigen.eigenvalues[k].max(0.0)).collect();
    // Flat: thin across its face, which is not itself thin (as a twig's tube would be).
    let flat = e[1] > 0.0 && (e[0] / e[1]).sqrt() < LEAF_FLATNESS && (e[1] / e[2]).sqrt() > LEAF_FLATNESS;
    flat.then(|| eigen.eigenvectors.column(order[0]).into_owned())
}

/// The branch pieces in the order they hang from one another, the trunk first: each piece,
/// its root point (where its level sets start) and the parent piece's point it touches there.
#[allow(clippy::type_complexity)]
fn attach_pieces(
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
struct Ordered(f64);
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
    let n = points.clone().count().max(1) as f64;
    let mean = points.clone().sum::<V3>() / n;
    let cov = points.fold(Matrix3::zeros(), |a, p| a + (p - mean) * (p - mean).transpose());
    let e = cov.symmetric_eigen();
    let k = e.eigenvalues.imax();
    e.eigenvectors.column(k).into_owned()
}

/// The branches of one piece and which carries each of its points.
struct PieceBranches {
    /// Each branch's parent within the piece (`None` for the piece's first) and its geometry.
    branches: Vec<SubBranch>,
    /// Per point of the piece, in its order.
    owners: Vec<PointOwner>,
}

struct SubBranch {
    parent: Option<usize>,
    branch: PlantBranch,
}

/// The piece's curve skeleton by geodesic level sets from `roots` (points of the piece).
fn level_set_branches(
    points: &[V3],
    edges: &[Vec<(usize, f64)>],
    piece: &[u32],
    roots: &[usize],
    height: f64,
) -> PieceBranches {
    let n = piece.len();
    let band = (BAND_SHARE * height).max(1e-12);
    // Geodesic distance from the root along edges.
    let mut dist = vec![f64::INFINITY; n];
    let r = roots[0];
    let mut heap = BinaryHeap::new();
    for &r in roots {
        dist[r] = 0.0;
        heap.push(Reverse((Ordered(0.0), r)));
    }
    while let Some(Reverse((Ordered(d), v))) = heap.pop() {
        if d > dist[v] {
            continue;
        }
        for &(w, l) in &edges[v] {
            if d + l < dist[w] {
                dist[w] = d + l;
                heap.push(Reverse((Ordered(d + l), w)));
            }
        }
    }
    // Points no edge reaches (loose points of the piece) sit at the root.
    let level: Vec<i64> = dist.iter().map(|&d| if d.is_finite() { (d / band) as i64 } else { 0 }).collect();
    // Connected parts of each band: the nodes of the level-set tree.
    let mut node: Vec<usize> = (0..n).collect();
    fn find(node: &mut [usize], mut i: usize) -> usize {
        while node[i] != i {
            node[i] = node[node[i]];
            i = node[i];
        }
        i
    }
    for v in 0..n {
        for &(w, _) in &edges[v] {
            if level[v] == level[w] {
                let (a, b) = (find(&mut node, v), find(&mut node, w));
                node[a.max(b)] = a.min(b);
            }
        }
    }
    let node_of: Vec<usize> = (0..n).map(|v| find(&mut node, v)).collect();
    // Each node's parent: the node of the highest band below it that it shares an edge with
    // (edges longer than a band skip bands).
    let mut parent_node: Vec<Option<(i64, usize)>> = vec![None; n];
    for v in 0..n {
        for &(w, _) in &edges[v] {
            if level[w] < level[v] {
                let (a, b) = (node_of[v], node_of[w]);
                if parent_node[a].is_none_or(|(l, p)| level[w] > l || (level[w] == l && b < p)) {
                    parent_node[a] = Some((level[w], b));
                }
            }
        }
    }
    let parent_node: Vec<Option<usize>> = parent_node.iter().map(|p| p.map(|(_, b)| b)).collect();
    let root_node = node_of[r];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
    for v in (0..n).filter(|&v| node_of[v] == v) {
        match parent_node[v] {
            Some(p) => children[p].push(v),
            // A band part reached from nowhere below (a second start) hangs from the root's.
            None if v != root_node => children[root_node].push(v),
            None => {}
        }
    }
    // Each node's points and the size and depth of what grows from it.
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); n];
    for v in 0..n {
        members[node_of[v]].push(v);
    }
    let mut order = vec![root_node];
    let mut i = 0;
    while i < order.len() {
        let v = order[i];
        order.extend(children[v].iter().copied());
        i += 1;
    }
    let mut size = vec![0usize; n];
    let mut depth = vec![0i64; n];
    for &v in order.iter().rev() {
        size[v] += members[v].len();
        depth[v] = depth[v].max(1);
        for &c in &children[v] {
            size[v] += size[c];
            depth[v] = depth[v].max(depth[c] + 1);
        }
    }
    // Branches: the largest child continues its parent's branch; another starts a branch of its
    // own when what grows from it spans two bands or more, else it stays with its parent.
    let mut branch_of_node = vec![usize::MAX; n];
    let mut chains: Vec<(Option<usize>, Vec<usize>)> = vec![(None, vec![root_node])];
    branch_of_node[root_node] = 0;
    for &v in &order {
        let b = branch_of_node[v];
        let mut kids = children[v].clone();
        kids.sort_by_key(|&c| (Reverse(size[c]), c));
        for (k, &c) in kids.iter().enumerate() {
            if k > 0 && depth[c] >= 2 {
                chains.push((Some(b), vec![c]));
                branch_of_node[c] = chains.len() - 1;
            } else {
                branch_of_node[c] = b;
                chains[b].1.push(c);
            }
        }
    }
    let mut branches = Vec::with_capacity(chains.len());
    let mut owners = vec![PointOwner { branch: 0, to_parent: 0.0 }; n];
    for (b, (parent, nodes)) in chains.iter().enumerate() {
        let centroid =
            |v: usize| members[v].iter().map(|&k| points[piece[k] as usize]).sum::<V3>() / members[v].len() as f64;
        let base = centroid(nodes[0]);
        // The end: the centroid of the branch's farthest band part from its base.
        let far = *nodes.iter().max_by_key(|&&v| (level[v], Reverse(v))).expect("a node");
        let end = centroid(far);
        let all: Vec<usize> = nodes.iter().flat_map(|&v| members[v].iter().copied()).collect();
        let thickness = all
            .iter()
            .map(|&k| crate::skin::weights::segment_distance(&points[piece[k] as usize], &base, &end))
            .sum::<f64>()
            / all.len() as f64;
        let start = nodes[0];
        let d0 = members[start].iter().map(|&k| dist[k]).filter(|d| d.is_finite()).fold(f64::INFINITY, f64::min);
        // Blended across the joint at the base, over a share of the branch's length: the bend
        // spread along it stretches it less.
        let blend = band.max(BLEND_SHARE * (end - base).norm());
        for &k in &all {
            let t = if dist[k].is_finite() && d0.is_finite() { ((dist[k] - d0) / blend).clamp(0.0, 1.0) } else { 1.0 };
            owners[k] = PointOwner { branch: b as u32, to_parent: (1.0 - t) as f32 };
        }
        branches.push(SubBranch {
            parent: *parent,
            branch: PlantBranch { parent: None, order: 0, base, end, thickness, leaves: 0 },
        });
    }
    PieceBranches { branches, owners }
}

/// Hangs every leaf piece rigidly from the branch that carries the branch point nearest it:
/// each leaf piece and that point (its mesh, its index).
fn hang_leaves(
    pieces: &[Piece],
    branch_pieces: &[usize],
    meshes: &[Vec<V3>],
    owners: &mut [Vec<PointOwner>],
    branches: &mut [PlantBranch],
) -> Vec<(usize, (usize, u32))> {
    let carriers: Vec<(usize, u32)> =
        branch_pieces.iter().flat_map(|&i| pieces[i].points.iter().map(move |&k| (pieces[i].mesh, k))).collect();
    let coords: Vec<[f64; 3]> = carriers.iter().map(|&(m, k)| meshes[m][k as usize].into()).collect();
    let tree = ImmutableKdTree::<f64, 3>::new_from_slice(&coords).expect("a branch piece has points");
    let owner_of_carrier = |c: usize| owners[carriers[c].0][carriers[c].1 as usize].branch;
    let hung: Vec<(usize, u32)> = pieces
        .par_iter()
        .enumerate()
        .filter(|(_, p)| p.leaf)
        .map(|(i, p)| {
            let step = p.points.len().div_ceil(16).max(1);
            let nearest = p
                .points
                .iter()
                .step_by(step)
                .map(|&k| {
                    let q: [f64; 3] = meshes[p.mesh][k as usize].into();
                    let n = tree.query(&q).nearest_one::<SquaredEuclidean<f64>>().execute();
                    (n.distance, n.item as usize)
                })
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                .expect("a point");
            (i, nearest.1 as u32)
        })
        .collect();
    let owned: Vec<u32> = hung.iter().map(|&(_, c)| owner_of_carrier(c as usize)).collect();
    for (&(i, _), &branch) in hung.iter().zip(&owned) {
        let p = &pieces[i];
        for &k in &p.points {
            owners[p.mesh][k as usize] = PointOwner { branch, to_parent: 0.0 };
        }
        branches[branch as usize].leaves += 1;
    }
    hung.into_iter().map(|(i, c)| (i, carriers[c as usize])).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;

    /// An open tube of `sides` around the segment `a`-`b`, `rings` + 1 rings.
    pub fn tube(a: V3, b: V3, r: f64, rings: usize, sides: usize) -> Mesh {
        let axis = (b - a).normalize();
        let side = if axis.x.abs() < 0.9 { V3::x() } else { V3::z() };
        let u = axis.cross(&side).normalize();
        let v = axis.cross(&u);
        let mut m = Mesh { name: "tube".into(), ..Mesh::default() };
        for ring in 0..=rings {
            let c = a + (b - a) * (ring as f64 / rings as f64);
            for s in 0..sides {
                let t = std::f64::consts::TAU * s as f64 / sides as f64;
                let p = c + (u * t.cos() + v * t.sin()) * r;
                m.points.push([p.x as f32, p.y as f32, p.z as f32]);
            }
        }
        for ring in 0..rings as u32 {
            for s in 0..sides as u32 {
                let n = sides as u32;
                let (p, q) = (ring * n + s, ring * n + (s + 1) % n);
                m.face_vertex_counts.push(4);
                m.face_vertex_indices.extend([p, q, q + n, p + n]);
            }
        }
        m
    }

    fn merged(meshes: &[Mesh]) -> Model {
        Model { meshes: vec![crate::model::mesh::merge(meshes)] }
    }

    #[test]
    fn separate_tubes_and_a_card_make_a_trunk_a_branch_and_a_leaf() {
        let trunk = tube(V3::zeros(), V3::new(0.0, 1.0, 0.0), 0.05, 6, 8);
        let branch = tube(V3::new(0.0, 0.6, 0.0), V3::new(0.5, 1.0, 0.0), 0.02, 4, 6);
        let leaf = Mesh {
            points: vec![[0.5, 1.0, 0.0], [0.55, 1.0, 0.0], [0.55, 1.08, 0.0], [0.5, 1.08, 0.0]],
            face_vertex_counts: vec![4],
            face_vertex_indices: vec![0, 1, 2, 3],
            ..Mesh::default()
        };
        let g = compute_plant_graph(&merged(&[trunk, branch, leaf])).unwrap();
        assert_eq!(g.branches.len(), 2, "{:?}", g.branches);
        assert_eq!(g.branches[0].parent, None);
        assert_eq!(g.branches[1].parent, Some(0));
        assert_eq!(g.branches[1].order, 1);
        assert!(g.branches[0].base.y < 0.1, "the trunk starts at its foot: {:?}", g.branches[0].base);
        assert!((g.branches[1].base - V3::new(0.0, 0.6, 0.0)).norm() < 0.1, "{:?}", g.branches[1].base);
        assert_eq!(g.branches[1].leaves, 1, "the leaf hangs from the branch it touches");
        assert_eq!(g.leaf_pieces.iter().filter(|&&l| l).count(), 1);
        let owners = &g.owners[0];
        assert!(owners[owners.len() - 4..].iter().all(|o| o.branch == 1 && o.to_parent == 0.0), "a rigid leaf");
    }

    #[test]
    fn a_forked_mesh_in_one_piece_gets_its_branches_from_level_sets() {
        // A Y of three tubes sharing their rings' points is one piece: weld the forks onto the
        // trunk's top ring by merging points that coincide.
        let trunk = tube(V3::zeros(), V3::new(0.0, 1.0, 0.0), 0.05, 10, 8);
        let left = tube(V3::new(0.0, 1.0, 0.0), V3::new(-0.6, 1.8, 0.0), 0.04, 10, 8);
        let right = tube(V3::new(0.0, 1.0, 0.0), V3::new(0.6, 1.8, 0.0), 0.04, 10, 8);
        let mut m = crate::model::mesh::merge(&[trunk, left, right]);
        // Tie each fork's first ring to the trunk's last by a strip of faces.
        let n = 8u32;
        for fork in [1u32, 2] {
            let base = fork * 11 * n;
            for s in 0..n {
                m.face_vertex_counts.push(4);
                m.face_vertex_indices.extend([10 * n + s, 10 * n + (s + 1) % n, base + (s + 1) % n, base + s]);
            }
        }
        let g = compute_plant_graph(&Model { meshes: vec![m] }).unwrap();
        assert_eq!(g.pieces[0].iter().max(), Some(&0), "one piece");
        assert!(g.branches.len() >= 2, "{:?}", g.branches);
        let forks: Vec<&PlantBranch> = g.branches.iter().filter(|b| b.parent.is_some()).collect();
        assert!(!forks.is_empty());
        for f in forks {
            assert!(f.base.y > 0.9 && f.end.y > 1.5, "a fork from the top of the trunk: {f:?}");
        }
    }
}
