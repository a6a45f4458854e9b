//! Stage 6a, the plant's structure: the target plant's own branches, read off its mesh (between
//! `mesh`, which imports it, and `skin`, which binds it): a plant graph of branches, each with its
//! base (the pivot it turns about, on its parent), its end, its thickness, its parent and its
//! order (the trunk 0, its children 1, ...), and for every point of the mesh the branch that
//! carries it. [`crate::skin::retarget`] drives the graph's branches by the captured joints, and
//! [`crate::skin::wholeness`] measures how whole the bound plant stays.
//!
//! The mesh's connected pieces come first ([`crate::model::mesh::pieces`], or a point
//! instancer's instances): flat pieces facing across their thin axis, not large against the
//! plant, are leaves, the others branch pieces. The branch pieces form a tree: each hangs from
//! the piece it comes nearest at one of its ends, its wider one (the cheapest tree of contacts
//! from the trunk, `arborescence.rs`, each contact weighed by how far along the piece it lies,
//! whether at its narrow end, and whether at the parent's own base), and where the file nests
//! its meshes (a mesh per branch in its branch's glTF node or USD prim) and the geometry bears
//! that out, from a piece of its own mesh or of the mesh it is nested under. The trunk is the
//! piece among those reaching lowest that the others hang from most cheaply (`attach.rs`).
//! Within a piece, the branches are its curve skeleton (`level_sets.rs`):
//! geodesic level sets from the piece's base (its contact with its parent; the trunk's foot)
//! split into connected bands, the bands form a tree, and a fork starts new branches (the
//! largest continues its parent), so a mesh that is one piece still gets its branches. Each
//! branch's axis runs through its band parts' centres (`axis.rs`); a fork's pivot is where its
//! axis, run back, meets its parent's. Where the wood is welded (a piece of several branches),
//! each stem gets joints where its axis bends and where other stems grow from it, and each point
//! is carried by the segment of its stem it projects onto, blending across the joints
//! (`carry.rs`); a piece that is one stem moves as one. Each leaf hangs by its stalk (its point
//! nearest a branch's centre line) as the wood there moves.

use std::cmp::Reverse;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::mesh::Model;
use crate::model::mesh::sides;

mod arborescence;
mod attach;
mod axis;
mod carry;
mod leaves;
pub(crate) mod level_sets;
mod stems;

use attach::{BranchPieces, attach_pieces};
use leaves::{Stems, hang_leaves};
use stems::{Grown, grow_branches};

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
    /// Where its axis bends, base to end: a joint at each, so that its bones lie on the axis.
    pub bends: Vec<V3>,
    pub end: V3,
    /// The segment of its parent's axis it grows from (0 for the trunk).
    pub parent_segment: usize,
    /// Its mean radius.
    pub thickness: f64,
    /// The leaves it carries.
    pub leaves: usize,
}

impl PlantBranch {
    /// From base to end, straight.
    pub fn length(&self) -> f64 {
        (self.end - self.base).norm()
    }

    /// Its axis: base, bends, end.
    pub fn axis(&self) -> Vec<V3> {
        std::iter::once(self.base).chain(self.bends.iter().copied()).chain([self.end]).collect()
    }

    /// Its axis's segments: one joint each.
    pub fn segments(&self) -> usize {
        self.bends.len() + 1
    }
}

/// What carries one point: a segment of its branch's axis, and the share of the joint before
/// it (the segment before, or where the branch grows from its parent; the anchored foot, for
/// the trunk's first), blending across the joint at the segment's start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointOwner {
    pub branch: u32,
    pub segment: u16,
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
pub(super) struct Piece {
    pub(super) mesh: usize,
    pub(super) points: Vec<u32>,
    pub(super) leaf: bool,
}

/// How small and how flat a leaf is: its extent under this share of the plant's height, and its
/// thickness under this share of its extent.
const LEAF_EXTENT: f64 = 0.5;
const LEAF_FLATNESS: f64 = 0.08;
/// A leaf's faces face along its thin axis: the area-weighted mean of how much, at least. A card's
/// faces all do (1); a thin stem bowed in one plane is as flat, but its faces look out all round
/// it, 2/pi along any axis across it on average.
const LEAF_FACING: f64 = 0.8;
/// The trunk's foot: its points within this share of the height of its lowest.
pub const FOOT: f64 = 0.02;
/// So many of the branch pieces reaching lowest are tried as the trunk.
const TRUNK_CANDIDATES: usize = 64;
/// What reaching higher than the lowest costs a trunk, per unit of height.
const TRUNK_LOWER: f64 = 0.1;
/// A branch blends into its parent over this share of its length from its base.
const BLEND_SHARE: f64 = 0.3;
/// Level-set bands are this share of the height wide.
const BAND_SHARE: f64 = 0.01;
/// A piece's base: its points within this share of the height of its contact, and nearly as
/// near its parent.
pub(super) const BASE_SHARE: f64 = 0.02;
/// A contact is looked for this far from a piece, as a share of the height.
const CONTACT_SHARE: f64 = 0.06;
/// A mesh the file nests under another comes within this share of the height of it, for the
/// nesting to be the plant's.
const NESTED_SHARE: f64 = 0.25;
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
    // The file's own hierarchy, over the meshes holding branches.
    let holds_branch: Vec<bool> =
        (0..model.meshes.len()).map(|m| branch_pieces.iter().any(|&i| pieces[i].mesh == m)).collect();
    let mesh_parent: Vec<Option<usize>> = model
        .meshes
        .iter()
        .map(|m| {
            let mut up = m.parent;
            while let Some(p) = up.filter(|&p| !holds_branch[p]) {
                up = model.meshes[p].parent;
            }
            up
        })
        .collect();
    // A nesting the geometry does not bear out (every branch a child of one container's mesh,
    // twigs far from it) is not the plant's.
    let mesh_parent = match nesting_holds(&meshes, &mesh_parent, height) {
        true => mesh_parent,
        false => vec![None; mesh_parent.len()],
    };
    let edges = piece_edges(model, &pieces_of, &pieces, &meshes);
    let attach = attach_pieces(&BranchPieces::new(&pieces, &branch_pieces, &meshes, &edges, height), &mesh_parent);
    let Grown { mut branches, mut owners, centre_lines, bending } =
        grow_branches(model, &pieces, &branch_pieces, &meshes, &edges, &attach, height);
    let mut piece_parents: Vec<Option<u32>> = vec![None; pieces.len()];
    for a in &attach {
        piece_parents[a.piece] = a.parent.map(|q| pieces_of[q.mesh][q.point as usize]);
    }
    for (leaf, owner, q) in hang_leaves(
        &pieces,
        &branch_pieces,
        &meshes,
        &owners,
        &Stems { axes: &centre_lines, branches: &branches, bending: &bending },
        height,
    ) {
        piece_parents[leaf] = Some(pieces_of[q.mesh][q.point as usize]);
        for &k in &pieces[leaf].points {
            owners[pieces[leaf].mesh][k as usize] = owner;
        }
        branches[owner.branch as usize].leaves += 1;
    }
    let leaf_pieces = pieces.iter().map(|p| p.leaf).collect();
    Ok(PlantGraph { height, branches, owners, pieces: pieces_of, leaf_pieces, piece_parents })
}

/// Whether most meshes the file nests under another come within [`NESTED_SHARE`] of the height
/// of it.
fn nesting_holds(meshes: &[Vec<V3>], mesh_parent: &[Option<usize>], height: f64) -> bool {
    let nested: Vec<(usize, usize)> = mesh_parent.iter().enumerate().filter_map(|(m, p)| p.map(|p| (m, p))).collect();
    if nested.is_empty() {
        return false;
    }
    let mut trees: std::collections::HashMap<usize, ImmutableKdTree<f64, 3>> = std::collections::HashMap::new();
    for &(_, p) in &nested {
        trees.entry(p).or_insert_with(|| {
            let pts: Vec<[f64; 3]> = meshes[p].iter().map(|&q| q.into()).collect();
            ImmutableKdTree::new_from_slice(&pts).expect("a mesh holding branches has points")
        });
    }
    let reach2 = (NESTED_SHARE * height).powi(2);
    let near = nested
        .par_iter()
        .filter(|&&(m, p)| {
            let step = meshes[m].len().div_ceil(CONTACT_SAMPLES).max(1);
            meshes[m].iter().step_by(step).any(|&q| {
                let q: [f64; 3] = q.into();
                trees[&p].query(&q).nearest_one::<SquaredEuclidean<f64>>().execute().distance <= reach2
            })
        })
        .count();
    2 * near >= nested.len()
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
        for f in m.polygons() {
            let piece = pieces_of[mi][f[0] as usize] as usize;
            if pieces[piece].leaf {
                continue;
            }
            for (a, b) in sides(f) {
                let (a, b) = (a as usize, b as usize);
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
            None => crate::model::mesh::pieces(m.points.len(), &m.face_vertex_counts, &m.face_vertex_indices),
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

/// The eigen-decomposition of points' scatter about their mean: the directions they spread
/// along and how much.
fn scatter_eigen(points: impl Iterator<Item = V3> + Clone) -> nalgebra::SymmetricEigen<f64, nalgebra::U3> {
    let n = points.clone().count().max(1) as f64;
    let mean = points.clone().sum::<V3>() / n;
    points.fold(Matrix3::zeros(), |a, p| a + (p - mean) * (p - mean).transpose()).symmetric_eigen()
}

/// A piece's thin axis when it is flat and not large against the plant, as a leaf is.
fn flat_axis(points: &[V3], height: f64) -> Option<V3> {
    let b = crate::bounds::Bounds::of(points.iter().map(|&p| p.into()));
    if (V3::from(b.hi) - V3::from(b.lo)).norm() > LEAF_EXTENT * height {
        return None;
    }
    let eigen = scatter_eigen(points.iter().copied());
    let mut order: Vec<usize> = (0..3).collect();
    order.sort_by(|&a, &b| eigen.eigenvalues[a].total_cmp(&eigen.eigenvalues[b]));
    let e: Vec<f64> = order.iter().map(|&k| eigen.eigenvalues[k].max(0.0)).collect();
    // Flat: thin across its face, which is not itself thin (as a twig's tube would be).
    let flat = e[1] > 0.0 && (e[0] / e[1]).sqrt() < LEAF_FLATNESS && (e[1] / e[2]).sqrt() > LEAF_FLATNESS;
    flat.then(|| eigen.eigenvectors.column(order[0]).into_owned())
}

#[cfg(test)]
mod tests;
