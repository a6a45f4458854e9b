//! How the branch pieces of a plant hang from one another: contacts between pieces
//! ([`find_contacts`]), a tree over them from the trunk, the cheapest reaching every piece
//! ([`grow_from`]), and the choice of trunk ([`attach_pieces`]).

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use super::arborescence::{Edge, min_arborescence};
use super::{CONTACT_SAMPLES, CONTACT_SHARE, Piece, TRUNK_CANDIDATES, TRUNK_LOWER, V3};
use crate::bounds::Bounds;

/// The most a contact at its parent's base costs more, as a share of the plant's height.
const BASE_PENALTY_SHARE: f64 = 0.005;

/// A piece's width about a point is read off this many points nearest it.
const WIDTH_POINTS: std::num::NonZeroUsize = std::num::NonZeroUsize::new(8).expect("not zero");

/// A point of the model: its mesh and its index there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PointRef {
    pub mesh: usize,
    pub point: u32,
}

/// Where one branch piece hangs: the piece, its root point (where its level sets start) and the
/// parent piece's point it touches there (`None` for the trunk).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    pub piece: usize,
    pub root: u32,
    pub parent: Option<PointRef>,
}

/// Where piece `child` may hang from piece `parent` (both indices into the branch pieces), at
/// what cost: its point and the parent's there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    pub cost: f64,
    pub child: usize,
    pub parent: usize,
    pub child_point: u32,
    pub parent_point: u32,
}

/// Where one piece comes nearest another: how near, its point and the other's.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Touch {
    distance: f64,
    point: u32,
    other: u32,
}

/// The branch pieces with what the contacts between them are read from: each one's bounds and a
/// tree of its points.
pub(super) struct BranchPieces<'a> {
    pieces: &'a [Piece],
    /// The branch pieces' indices among `pieces`.
    branch: &'a [usize],
    meshes: &'a [Vec<V3>],
    edges: &'a [Vec<Vec<(usize, f64)>>],
    height: f64,
    bounds: Vec<(V3, V3)>,
    trees: Vec<ImmutableKdTree<f64, 3>>,
}

impl<'a> BranchPieces<'a> {
    pub(super) fn new(
        pieces: &'a [Piece],
        branch: &'a [usize],
        meshes: &'a [Vec<V3>],
        edges: &'a [Vec<Vec<(usize, f64)>>],
        height: f64,
    ) -> Self {
        let at = |i: usize, k: u32| meshes[pieces[i].mesh][k as usize];
        let bounds = branch
            .iter()
            .map(|&i| {
                let b = Bounds::of(pieces[i].points.iter().map(|&k| at(i, k).into()));
                (V3::from(b.lo), V3::from(b.hi))
            })
            .collect();
        let trees = branch
            .par_iter()
            .map(|&i| {
                let pts: Vec<[f64; 3]> = pieces[i].points.iter().map(|&k| at(i, k).into()).collect();
                ImmutableKdTree::new_from_slice(&pts).expect("a piece has points")
            })
            .collect();
        BranchPieces { pieces, branch, meshes, edges, height, bounds, trees }
    }

    fn len(&self) -> usize {
        self.branch.len()
    }

    /// The piece of branch piece `a`.
    fn piece(&self, a: usize) -> &Piece {
        &self.pieces[self.branch[a]]
    }

    /// Point `k` of (model) piece `piece`.
    fn at(&self, piece: usize, k: u32) -> V3 {
        self.meshes[self.pieces[piece].mesh][k as usize]
    }

    /// Point `k` of branch piece `a`.
    fn at_branch(&self, a: usize, k: u32) -> V3 {
        self.at(self.branch[a], k)
    }

    /// The lowest point of (model) piece `piece`, ties to the earlier.
    fn lowest(&self, piece: usize) -> u32 {
        let p = &self.pieces[piece];
        let y = |k: u32| self.at(piece, k).y;
        *p.points.iter().min_by(|&&a, &&b| y(a).total_cmp(&y(b)).then(a.cmp(&b))).expect("a point")
    }

    /// Where branch piece `a` comes nearest branch piece `b`, from a sample of its points.
    fn nearest(&self, a: usize, b: usize) -> Touch {
        let pa = self.piece(a);
        let step = pa.points.len().div_ceil(CONTACT_SAMPLES).max(1);
        let mut best = (f64::INFINITY, 0u32, 0u32);
        for &k in pa.points.iter().step_by(step) {
            let q: [f64; 3] = self.at_branch(a, k).into();
            let n = self.trees[b].query(&q).nearest_one::<SquaredEuclidean<f64>>().execute();
            if n.distance < best.0 {
                best = (n.distance, k, self.piece(b).points[n.item as usize]);
            }
        }
        Touch { distance: best.0.sqrt(), point: best.1, other: best.2 }
    }

    /// The point of branch piece `a` farthest from `from`, and how far: about its length from
    /// one of its ends, half that from its middle (however it curves).
    fn farthest(&self, a: usize, from: V3) -> (u32, f64) {
        let far = self.piece(a).points.iter().map(|&k| (k, (self.at_branch(a, k) - from).norm()));
        far.max_by(|x, y| x.1.total_cmp(&y.1).then(y.0.cmp(&x.0))).expect("a point")
    }

    /// How wide branch piece `a`'s mesh is about its point `k`: its shortest edges there (a
    /// tube's rings narrow as it tapers from its base). A ring closed to a point, as a tip may
    /// be, is no width at all: skipping its edges of no length would leave the tube's long edges
    /// and make the tip look wider than the base.
    fn width_at(&self, a: usize, k: u32) -> f64 {
        let q: [f64; 3] = self.at_branch(a, k).into();
        let near = self.trees[a].query(&q).nearest_n::<SquaredEuclidean<f64>>(WIDTH_POINTS).execute();
        let shortest = |i: usize| {
            let lengths = self.edges[self.branch[a]][i].iter().map(|e| e.1);
            lengths.fold(f64::INFINITY, f64::min)
        };
        let mut w: Vec<f64> = near.iter().map(|n| shortest(n.item as usize)).collect();
        w.sort_by(f64::total_cmp);
        w[w.len() / 2]
    }

    /// The extent of branch piece `a`: its bounds' diagonal.
    fn extent(&self, a: usize) -> f64 {
        (self.bounds[a].1 - self.bounds[a].0).norm()
    }
}

/// The cost of hanging branch piece `a` from `b` where they touch at `t`: how near, and more
/// for a contact away from `a`'s ends (up to a quarter of its extent halfway along it) and at
/// its narrower end (up to half its extent), since a piece hangs from its parent at its base.
fn weigh(g: &BranchPieces, a: usize, b: usize, t: Touch, length: f64) -> Contact {
    let extent = g.extent(a).max(1e-12);
    let (far, reach_from) = g.farthest(a, g.at_branch(a, t.point));
    let along = (1.0 - reach_from / length).max(0.0);
    let (here, there) = (g.width_at(a, t.point), g.width_at(a, far));
    let narrow = match here.is_finite() && there.is_finite() && there > here {
        true => (there - here) / there * (1.0 - 2.0 * along).max(0.0),
        false => 0.0,
    };
    let cost = t.distance + 0.5 * along * extent + 0.5 * narrow * extent;
    Contact { cost, child: a, parent: b, child_point: t.point, parent_point: t.other }
}

/// Branch piece `a`'s contacts with every piece near it that it may hang from; where the file
/// hangs its mesh from another (`mesh_parent`), with the nearest piece of that mesh however far.
fn piece_contacts(g: &BranchPieces, a: usize, mesh_parent: &[Option<usize>]) -> Vec<Contact> {
    let reach = CONTACT_SHARE * g.height;
    // Where the file says which mesh hangs from which, a piece hangs from a piece of its own mesh
    // or of its mesh's parent (a mesh the file hangs from none, from another such).
    let hierarchy = mesh_parent.iter().any(Option::is_some);
    let may_hang = |child: usize, parent: usize| {
        !hierarchy
            || child == parent
            || mesh_parent[child] == Some(parent)
            || (mesh_parent[child].is_none() && mesh_parent[parent].is_none())
    };
    let (alo, ahi) = g.bounds[a];
    let (lo, hi) = (alo - V3::repeat(reach), ahi + V3::repeat(reach));
    let pa = g.piece(a);
    let sweep = g.farthest(a, g.at_branch(a, pa.points[0])).0;
    let length = g.farthest(a, g.at_branch(a, sweep)).1.max(1e-12);
    let own = pa.mesh;
    let mut out = Vec::new();
    for b in 0..g.len() {
        let (blo, bhi) = g.bounds[b];
        if b == a || !may_hang(own, g.piece(b).mesh) || (0..3).any(|c| blo[c] > hi[c] || bhi[c] < lo[c]) {
            continue;
        }
        let t = g.nearest(a, b);
        if t.distance <= reach {
            out.push(weigh(g, a, b, t, length));
        }
    }
    if let Some(up) = mesh_parent[own].filter(|&up| !out.iter().any(|o| g.piece(o.parent).mesh == up)) {
        let nearest = (0..g.len())
            .filter(|&b| g.piece(b).mesh == up)
            .map(|b| (g.nearest(a, b), b))
            .min_by(|x, y| x.0.distance.total_cmp(&y.0.distance));
        out.extend(nearest.map(|(t, b)| weigh(g, a, b, t, length)));
    }
    out
}

/// Every branch piece's contacts with the pieces it may hang from, piece by piece.
pub(super) fn find_contacts(g: &BranchPieces, mesh_parent: &[Option<usize>]) -> Vec<Contact> {
    let per_piece: Vec<Vec<Contact>> =
        (0..g.len()).into_par_iter().map(|a| piece_contacts(g, a, mesh_parent)).collect();
    per_piece.into_iter().flatten().collect()
}

/// `contacts` and, for every piece the trunk (branch piece `trunk`) cannot reach through them,
/// a link from the nearest piece it can (pieces reached one by one, in order).
fn link_unreached(g: &BranchPieces, contacts: &[Contact], trunk: usize) -> Vec<Contact> {
    let mut links = contacts.to_vec();
    let mut reached = vec![false; g.len()];
    let mut below: Vec<Vec<usize>> = vec![Vec::new(); g.len()];
    for c in &links {
        below[c.parent].push(c.child);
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
    reach_from(&mut reached, &below, trunk);
    while let Some(a) = (0..g.len()).find(|&a| !reached[a]) {
        let (t, b) = (0..g.len())
            .filter(|&b| reached[b])
            .map(|b| (g.nearest(a, b), b))
            .min_by(|x, y| x.0.distance.total_cmp(&y.0.distance))
            .expect("the trunk is reached");
        links.push(Contact { cost: t.distance, child: a, parent: b, child_point: t.point, parent_point: t.other });
        below[b].push(a);
        reach_from(&mut reached, &below, a);
    }
    links
}

/// The cheapest tree of `links` (at `costs`) from branch piece `trunk`: each piece's entering
/// link.
fn cheapest_tree(g: &BranchPieces, links: &[Contact], costs: &[f64], trunk: usize) -> Vec<Option<usize>> {
    let edges: Vec<Edge> =
        links.iter().zip(costs).map(|(c, &cost)| Edge { from: c.parent, to: c.child, cost }).collect();
    min_arborescence(g.len(), trunk, &edges).expect("every piece is reached")
}

/// The links' costs once a piece hanging at its parent's own base pays for it: a piece hangs
/// from its parent along the parent, not at the parent's base, where the parent's siblings
/// start too, so a contact there costs more, up to half the child's extent (the trunk aside,
/// whose base is the ground: stems start from its foot), but never more than
/// [`BASE_PENALTY_SHARE`] of the height: enough to choose between pieces it touches about as
/// near, never enough to hang it from a piece it does not touch (children do grow from their
/// parent's very base, and one hung from a piece well apart tears away from it as they move).
/// `into` is the tree of the first costs.
fn base_costs(g: &BranchPieces, links: &[Contact], into: &[Option<usize>], trunk: usize) -> Vec<f64> {
    let trunk_piece = g.branch[trunk];
    let base: Vec<V3> = (0..g.len())
        .map(|b| match into[b] {
            Some(e) => g.at_branch(b, links[e].child_point),
            None => g.at(trunk_piece, g.lowest(trunk_piece)),
        })
        .collect();
    links
        .iter()
        .map(|c| {
            let near = match c.parent == trunk {
                true => 0.0,
                false => {
                    let from_base = (g.at_branch(c.parent, c.parent_point) - base[c.parent]).norm();
                    1.0 - from_base / (0.25 * g.extent(c.parent)).max(1e-12)
                }
            };
            c.cost + (0.5 * g.extent(c.child) * near.max(0.0)).min(BASE_PENALTY_SHARE * g.height)
        })
        .collect()
}

/// The pieces hanging from branch piece `trunk` as the tree of contacts from it says, the
/// trunk first and parents before children (breadth first), and what the tree's contacts cost
/// in all.
pub(super) fn grow_from(g: &BranchPieces, contacts: &[Contact], trunk: usize) -> (Vec<Attachment>, f64) {
    let links = link_unreached(g, contacts, trunk);
    let first: Vec<f64> = links.iter().map(|c| c.cost).collect();
    let into = cheapest_tree(g, &links, &first, trunk);
    let second = base_costs(g, &links, &into, trunk);
    let into = cheapest_tree(g, &links, &second, trunk);
    let total: f64 = into.iter().flatten().map(|&e| second[e]).sum();
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); g.len()];
    for (a, e) in into.iter().enumerate() {
        if let Some(e) = *e {
            children[links[e].parent].push(a);
        }
    }
    let trunk_piece = g.branch[trunk];
    let mut out = vec![Attachment { piece: trunk_piece, root: g.lowest(trunk_piece), parent: None }];
    let mut queue = std::collections::VecDeque::from([trunk]);
    while let Some(b) = queue.pop_front() {
        for &a in &children[b] {
            let c = links[into[a].expect("a child has its edge")];
            let parent = PointRef { mesh: g.piece(b).mesh, point: c.parent_point };
            out.push(Attachment { piece: g.branch[a], root: c.child_point, parent: Some(parent) });
            queue.push_back(a);
        }
    }
    (out, total)
}

/// The branch pieces in the order they hang from one another, the trunk first. The trunk: of
/// the pieces reaching lowest (and not nested under another mesh), the one the others hang from
/// most cheaply (a drooping branch made the trunk would have the trunk hang from it halfway along
/// the trunk); near ties (a piece and those starting where it ends hang as cheaply from one
/// another) go to the piece reaching lower.
pub(super) fn attach_pieces(g: &BranchPieces, mesh_parent: &[Option<usize>]) -> Vec<Attachment> {
    let lowest_y = |i: usize| g.at(i, g.lowest(i)).y;
    if g.len() == 1 {
        return vec![Attachment { piece: g.branch[0], root: g.lowest(g.branch[0]), parent: None }];
    }
    let contacts = find_contacts(g, mesh_parent);
    let mut candidates: Vec<usize> = (0..g.len()).filter(|&a| mesh_parent[g.piece(a).mesh].is_none()).collect();
    candidates.sort_by(|&a, &b| lowest_y(g.branch[a]).total_cmp(&lowest_y(g.branch[b])).then(a.cmp(&b)));
    candidates.truncate(TRUNK_CANDIDATES);
    let bottom = lowest_y(g.branch[candidates[0]]);
    candidates
        .into_iter()
        .map(|a| {
            let (tree, cost) = grow_from(g, &contacts, a);
            (tree, cost + TRUNK_LOWER * (lowest_y(g.branch[a]) - bottom))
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
