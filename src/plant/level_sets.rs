//! One piece's curve skeleton: geodesic level sets from its base, split into connected bands
//! whose tree gives the piece's branches, and which branch carries each of its points.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::attach::Ordered;
use super::{BAND_SHARE, PlantBranch, V3, axis};
use crate::unionfind::UnionFind;

/// The branches of one piece and which carries each of its points.
pub(super) struct PieceBranches {
    /// Each branch's parent within the piece (`None` for the piece's first) and its geometry.
    pub(super) branches: Vec<SubBranch>,
    /// Per point of the piece, in its order: the branch carrying it.
    pub(super) carriers: Vec<u32>,
}

pub(super) struct SubBranch {
    pub(super) parent: Option<usize>,
    pub(super) branch: PlantBranch,
    /// Its axis as found, before it was simplified to its bends.
    pub(super) centre_line: Vec<V3>,
}

/// The piece's curve skeleton by geodesic level sets from `roots` (points of the piece): each
/// branch's axis through the centres of the band parts along it, simplified to the bends it
/// needs; a fork's pivot where its axis, run back, meets its parent's; and the branch carrying
/// each point.
pub(super) fn level_set_branches(
    points: &[V3],
    edges: &[Vec<(usize, f64)>],
    piece: &[u32],
    roots: &[usize],
    height: f64,
) -> PieceBranches {
    let band = band_width(edges, height);
    let dist = geodesic_distances(edges, roots);
    // Points no edge reaches (loose points of the piece) sit at the root.
    let level: Vec<i64> = dist.iter().map(|&d| if d.is_finite() { (d / band) as i64 } else { 0 }).collect();
    let tree = band_tree(edges, &level, roots[0]);
    let chains = branch_chains(&tree, &level, ((MIN_BRANCH_SHARE * height / band).ceil() as i64).max(2));
    let centroid = |v: usize| {
        tree.members[v].iter().map(|&k| points[piece[k] as usize]).sum::<V3>() / tree.members[v].len() as f64
    };
    let mut branches: Vec<SubBranch> = Vec::with_capacity(chains.len());
    // Per chain: the branch carrying it, its own or, for a fork that never leaves its parent's
    // tube (the two sides of a tube reached apart), its parent's.
    let mut carrier: Vec<usize> = Vec::with_capacity(chains.len());
    for chain in &chains {
        let mut centres: Vec<V3> = chain.spine.iter().map(|&v| centroid(v)).collect();
        let mut parent_segment = 0;
        let parent = chain.parent.map(|q| carrier[q]);
        match parent {
            // The piece's base: where it grows from (a band can be wider than the foot).
            None => centres[0] = roots.iter().map(|&k| points[piece[k] as usize]).sum::<V3>() / roots.len() as f64,
            Some(q) => {
                // A fork: its axis run back from its first band part to its parent's.
                let ahead = centres.get(1).copied().unwrap_or(centres[0]);
                let (pivot, segment) = axis::pivot_on(&branches[q].branch.axis(), &centres[0], &(ahead - centres[0]));
                centres.insert(0, pivot);
                parent_segment = segment;
            }
        }
        let centre_line = smooth(&centres);
        let mut axis = axis::simplify(&centre_line, AXIS_TOLERANCE * height, MOST_BENDS + 2);
        if axis.len() == 1 {
            // One band part: a stem of no length.
            axis.push(axis[0]);
        }
        axis = subdivide(&axis, FEWEST_SEGMENTS);
        let (base, end) = (axis[0], axis[axis.len() - 1]);
        if let Some(q) =
            parent.filter(|&q| off_axis(&branches[q].branch.axis(), &end) <= INSIDE * branches[q].branch.thickness)
        {
            carrier.push(q);
            continue;
        }
        let all: Vec<usize> = chain.nodes().flat_map(|v| tree.members[v].iter().copied()).collect();
        let thickness =
            all.iter().map(|&k| off_axis(&axis, &points[piece[k] as usize])).sum::<f64>() / all.len().max(1) as f64;
        carrier.push(branches.len());
        branches.push(SubBranch {
            parent,
            branch: PlantBranch {
                parent: None,
                order: 0,
                base,
                bends: axis[1..axis.len() - 1].to_vec(),
                end,
                parent_segment,
                thickness,
                leaves: 0,
            },
            centre_line,
        });
    }
    let mut carriers = vec![0u32; piece.len()];
    for (chain, &b) in chains.iter().zip(&carrier) {
        for v in chain.nodes() {
            for &k in &tree.members[v] {
                carriers[k] = b as u32;
            }
        }
    }
    PieceBranches { branches, carriers }
}

/// How wide a piece's level-set bands are: [`BAND_SHARE`] of the height, or wider where the
/// mesh's edges are longer (the 90th percentile of their lengths), lest a ring of points whose
/// distances from the base differ by more than a band fall into parts that look like forks.
fn band_width(edges: &[Vec<(usize, f64)>], height: f64) -> f64 {
    let mut lengths: Vec<f64> = edges.iter().flatten().map(|&(_, l)| l).collect();
    let long = if lengths.is_empty() { 0.0 } else { crate::numeric::percentile(&mut lengths, 0.9) };
    (BAND_SHARE * height).max(long).max(1e-12)
}

/// A fork is a branch of its own when what grows from it is this long, as a share of the height.
const MIN_BRANCH_SHARE: f64 = 0.04;
/// Bends along one stem, at most, and how far a centre of the band parts may lie off the axis
/// through them, as a share of the plant's height.
const MOST_BENDS: usize = 8;
const AXIS_TOLERANCE: f64 = 0.001;

/// A stem's axis has this many segments at least, so that the bend where it grows from its
/// parent spreads along it rather than all at its base.
const FEWEST_SEGMENTS: usize = 3;

/// `axis` with its longest segments halved until it has `fewest` segments.
fn subdivide(axis: &[V3], fewest: usize) -> Vec<V3> {
    let mut out = axis.to_vec();
    while out.len() < fewest + 1 {
        let longest = (0..out.len() - 1)
            .max_by(|&a, &b| (out[a + 1] - out[a]).norm().total_cmp(&(out[b + 1] - out[b]).norm()).then(b.cmp(&a)))
            .expect("a segment");
        let mid = 0.5 * (out[longest] + out[longest + 1]);
        out.insert(longest + 1, mid);
    }
    out
}

/// How far `p` lies off the polyline `axis`.
fn off_axis(axis: &[V3], p: &V3) -> f64 {
    axis.windows(2).map(|w| crate::model::mesh::segment_distance(p, &w[0], &w[1])).fold(f64::INFINITY, f64::min)
}

/// A fork whose end lies within so many times its parent's thickness of its parent's axis never
/// leaves its parent.
const INSIDE: f64 = 1.5;

/// The band parts' centres, each averaged with its neighbours', the ends kept: a band part at a
/// fork is pulled toward the fork's other side.
fn smooth(centres: &[V3]) -> Vec<V3> {
    (0..centres.len())
        .map(|i| match i {
            0 => centres[0],
            i if i + 1 == centres.len() => centres[i],
            i => (centres[i - 1] + 2.0 * centres[i] + centres[i + 1]) / 4.0,
        })
        .collect()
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

/// One branch of the level-set tree: its parent branch (`None` for the first), the nodes its
/// axis runs through from its base out, and the nodes of twigs too short for a branch of their
/// own, which it carries.
pub(super) struct Chain {
    pub(super) parent: Option<usize>,
    pub(super) spine: Vec<usize>,
    pub(super) carried: Vec<usize>,
}

impl Chain {
    pub(super) fn nodes(&self) -> impl Iterator<Item = usize> + '_ {
        self.spine.iter().chain(&self.carried).copied()
    }
}

/// The tree's nodes as branches: the largest child continues its parent's branch; another
/// starts a branch of its own when what grows from it spans `min_bands` bands or more, else it
/// stays with its parent, off its axis.
pub(super) fn branch_chains(tree: &BandTree, level: &[i64], min_bands: i64) -> Vec<Chain> {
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
    let mut on_spine = vec![false; n];
    let mut chains = vec![Chain { parent: None, spine: vec![tree.root], carried: Vec::new() }];
    branch_of_node[tree.root] = 0;
    on_spine[tree.root] = true;
    for &v in &tree.order {
        let b = branch_of_node[v];
        let mut kids = tree.children[v].clone();
        kids.sort_by_key(|&c| (Reverse(size[c]), c));
        for (k, &c) in kids.iter().enumerate() {
            if k > 0 && depth[c] >= min_bands {
                chains.push(Chain { parent: Some(b), spine: vec![c], carried: Vec::new() });
                branch_of_node[c] = chains.len() - 1;
                on_spine[c] = true;
            } else {
                branch_of_node[c] = b;
                on_spine[c] = k == 0 && on_spine[v];
                match on_spine[c] {
                    true => chains[b].spine.push(c),
                    false => chains[b].carried.push(c),
                }
            }
        }
    }
    chains
}
