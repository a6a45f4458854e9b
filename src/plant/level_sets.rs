//! One piece's curve skeleton: geodesic level sets from its base, split into connected bands
//! whose tree gives the piece's branches, and which branch carries each of its points.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::attach::Ordered;
use super::{BAND_SHARE, BLEND_SHARE, PlantBranch, PointOwner, V3};
use crate::unionfind::UnionFind;

/// The branches of one piece and which carries each of its points.
pub(super) struct PieceBranches {
    /// Each branch's parent within the piece (`None` for the piece's first) and its geometry.
    pub(super) branches: Vec<SubBranch>,
    /// Per point of the piece, in its order.
    pub(super) owners: Vec<PointOwner>,
}

pub(super) struct SubBranch {
    pub(super) parent: Option<usize>,
    pub(super) branch: PlantBranch,
}

/// The piece's curve skeleton by geodesic level sets from `roots` (points of the piece).
pub(super) fn level_set_branches(
    points: &[V3],
    edges: &[Vec<(usize, f64)>],
    piece: &[u32],
    roots: &[usize],
    height: f64,
) -> PieceBranches {
    let band = (BAND_SHARE * height).max(1e-12);
    let dist = geodesic_distances(edges, roots);
    // Points no edge reaches (loose points of the piece) sit at the root.
    let level: Vec<i64> = dist.iter().map(|&d| if d.is_finite() { (d / band) as i64 } else { 0 }).collect();
    let tree = band_tree(edges, &level, roots[0]);
    let chains = branch_chains(&tree, &level);
    let mut branches = Vec::with_capacity(chains.len());
    let mut owners = vec![PointOwner { branch: 0, to_parent: 0.0 }; piece.len()];
    for (b, (parent, nodes)) in chains.iter().enumerate() {
        let centroid = |v: usize| {
            tree.members[v].iter().map(|&k| points[piece[k] as usize]).sum::<V3>() / tree.members[v].len() as f64
        };
        let base = centroid(nodes[0]);
        // The end: the centroid of the branch's farthest band part from its base.
        let far = *nodes.iter().max_by_key(|&&v| (level[v], Reverse(v))).expect("a node");
        let end = centroid(far);
        let all: Vec<usize> = nodes.iter().flat_map(|&v| tree.members[v].iter().copied()).collect();
        let thickness = all
            .iter()
            .map(|&k| crate::model::mesh::segment_distance(&points[piece[k] as usize], &base, &end))
            .sum::<f64>()
            / all.len() as f64;
        let start = nodes[0];
        let d0 = tree.members[start].iter().map(|&k| dist[k]).filter(|d| d.is_finite()).fold(f64::INFINITY, f64::min);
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

/// Each point's geodesic distance along `edges` from the nearest of `roots` (Dijkstra);
/// infinite where no edge reaches.
pub(super) fn geodesic_distances(edges: &[Vec<(usize, f64)>], roots: &[usize]) -> Vec<f64> {
    let mut dist = vec![f64::INFINITY; edges.len()];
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
    dist
}

/// The level-set tree: its nodes are the connected parts of each band (a node named by its
/// smallest point), each hanging from the node of the highest band below it that it shares an
/// edge with (edges longer than a band skip bands).
pub(super) struct BandTree {
    /// Per node: its points (empty for a point that names no node).
    pub(super) members: Vec<Vec<usize>>,
    /// Per node: the nodes hanging from it.
    pub(super) children: Vec<Vec<usize>>,
    /// The node of the root point, which the others hang from.
    pub(super) root: usize,
    /// Nodes parents first, breadth first from the root.
    pub(super) order: Vec<usize>,
}

/// The level-set tree of points at band `level` joined by `edges`, from the point `root`.
pub(super) fn band_tree(edges: &[Vec<(usize, f64)>], level: &[i64], root: usize) -> BandTree {
    let n = level.len();
    let mut bands = UnionFind::new(n);
    for v in 0..n {
        for &(w, _) in &edges[v] {
            if level[v] == level[w] {
                bands.union(v, w);
            }
        }
    }
    let node_of: Vec<usize> = bands.roots();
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
    let root_node = node_of[root];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
    for v in (0..n).filter(|&v| node_of[v] == v) {
        match parent_node[v] {
            Some((_, p)) => children[p].push(v),
            // A band part reached from nowhere below (a second start) hangs from the root's.
            None if v != root_node => children[root_node].push(v),
            None => {}
        }
    }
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
    BandTree { members, children, root: root_node, order }
}

/// The tree's nodes as branches, each its parent branch (`None` for the first) and its nodes
/// from its base out: the largest child continues its parent's branch; another starts a branch
/// of its own when what grows from it spans two bands or more, else it stays with its parent.
pub(super) fn branch_chains(tree: &BandTree, level: &[i64]) -> Vec<(Option<usize>, Vec<usize>)> {
    let n = level.len();
    // The size and depth of what grows from each node.
    let mut size = vec![0usize; n];
    let mut depth = vec![0i64; n];
    for &v in tree.order.iter().rev() {
        size[v] += tree.members[v].len();
        depth[v] = depth[v].max(1);
        for &c in &tree.children[v] {
            size[v] += size[c];
            depth[v] = depth[v].max(depth[c] + 1);
        }
    }
    let mut branch_of_node = vec![usize::MAX; n];
    let mut chains: Vec<(Option<usize>, Vec<usize>)> = vec![(None, vec![tree.root])];
    branch_of_node[tree.root] = 0;
    for &v in &tree.order {
        let b = branch_of_node[v];
        let mut kids = tree.children[v].clone();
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
    chains
}
