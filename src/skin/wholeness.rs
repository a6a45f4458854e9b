//! Whether a bound plant stays whole while it moves, measured as UsdSkel skins it (windcap's
//! skinning is UsdSkel's, `lbs`): at [`FRAMES`] frames spread over the clip, against the first,
//! how far pieces that touch at rest separate (a branch and the piece it hangs from, a leaf and
//! its twig, as the plant graph says), how much mesh edges stretch (leaves apart), how far the
//! trunk's foot (its points within [`FOOT`] of its lowest) moves and how much the plant moves at
//! all, every length a share of the plant's height. `tools/tests/test_bind.py`
//! measures the same with usd-core's own skinning.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::Serialize;

use crate::mesh::Model;
use crate::model::Skeleton;
use crate::model::mesh::sides;
use crate::numeric::percentile;
use crate::plant::FOOT;
use crate::plant::PlantGraph;
use crate::skin::lbs::skinned_frame;
use crate::skin::weights::Weights;

/// Frames measured, spread evenly from the first to the last.
pub const FRAMES: usize = 12;
/// Points of two pieces nearer than this share of the height at rest touch.
pub const TOUCHING: f64 = 0.005;
/// A branch moves when some point of it moves by more than this share of the height.
pub const MOVES: f64 = 0.005;
/// Edges shorter than this share of the height are left out of the stretch: a remeshed plant's
/// slivers change length by large shares of almost nothing.
pub const SHORTEST: f64 = 0.0005;
/// Points and edges looked at, at most (evenly spaced through the meshes).
const SAMPLES: usize = 400_000;

/// The measures, each a share of the plant's height unless named otherwise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Wholeness {
    /// Pieces touching at rest: the 99th percentile of how far their touching points part.
    pub separation_p99: f64,
    /// The 99th percentile of how much an edge's length changes, as a share of its length.
    pub stretch_p99: f64,
    /// The same over the leaves' edges.
    pub leaf_stretch_p99: f64,
    /// Each leaf's stalk (its point nearest the wood of the branch carrying it, near or not) and
    /// that wood: the 99th percentile over the leaves of how far the two part. On wood in one
    /// piece, where leaves are cards near (not on) the twigs, this is how far they move off it.
    pub stalk_p99: f64,
    /// How far the foot's points move, at most.
    pub foot: f64,
    /// The 95th percentile of how far the points move.
    pub motion_p95: f64,
    /// The share of the plant graph's branches that move by more than [`MOVES`].
    pub branches_moving: f64,
}

/// The clip frames measured.
pub fn measured_frames(frames: usize) -> Vec<usize> {
    let last = frames.saturating_sub(1);
    let mut f: Vec<usize> = (0..FRAMES).map(|i| (i * last + (FRAMES - 1) / 2) / (FRAMES - 1)).collect();
    f.dedup();
    f
}

/// A point of the model: its mesh and its index there.
type PointRef = (usize, usize);
/// Per measured frame, per mesh, the skinned points.
type Frames = [Vec<Vec<[f32; 3]>>];

fn v(p: &[f32; 3]) -> Vector3<f64> {
    Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

/// Measures `model` bound by `weights` to `skeleton` (in the mesh's space); `graph` says which
/// points are one piece, which pieces are leaves and which branch carries each point.
pub fn measure_wholeness(model: &Model, skeleton: &Skeleton, weights: &[Weights], graph: &PlantGraph) -> Wholeness {
    let h = graph.height;
    let frames: Vec<Vec<Vec<[f32; 3]>>> =
        measured_frames(skeleton.frames()).iter().map(|&f| skinned_frame(skeleton, model, weights, f)).collect();
    let refs: Vec<PointRef> =
        model.meshes.iter().enumerate().flat_map(|(m, mesh)| (0..mesh.points.len()).map(move |i| (m, i))).collect();
    let moved = point_motion(&refs, &frames);
    let step = refs.len().div_ceil(SAMPLES).max(1);
    let mut sampled: Vec<f64> = moved.iter().step_by(step).copied().collect();
    let (mut all, mut leaves) = edge_stretch(model, graph, &frames);
    let mut separation = separations(model, graph, &refs, &frames, step);
    let mut stalks = stalk_gaps(model, graph, &refs, &frames);
    Wholeness {
        separation_p99: percentile(&mut separation, 0.99) / h,
        stretch_p99: percentile(&mut all, 0.99),
        leaf_stretch_p99: percentile(&mut leaves, 0.99),
        stalk_p99: percentile(&mut stalks, 0.99) / h,
        foot: foot_motion(model, graph, &refs, &moved) / h,
        motion_p95: percentile(&mut sampled, 0.95) / h,
        branches_moving: branches_moving(graph, &refs, &moved),
    }
}

/// How far each point moves from the first frame, at most.
fn point_motion(refs: &[PointRef], frames: &Frames) -> Vec<f64> {
    refs.par_iter()
        .map(|&(m, i)| {
            let first = v(&frames[0][m][i]);
            frames.iter().map(|f| (v(&f[m][i]) - first).norm()).fold(0.0, f64::max)
        })
        .collect()
}

/// How far the trunk's foot moves, at most: its points near its lowest (a branch may droop
/// lower).
fn foot_motion(model: &Model, graph: &PlantGraph, refs: &[PointRef], moved: &[f64]) -> f64 {
    let y = |&(m, i): &PointRef| model.meshes[m].points[i][1] as f64;
    let trunk = |&(m, i): &PointRef| graph.owners[m][i].branch == 0 && !graph.leaf_pieces[graph.pieces[m][i] as usize];
    let lowest = refs.iter().filter(|r| trunk(r)).map(y).fold(f64::INFINITY, f64::min);
    refs.iter()
        .zip(moved)
        .filter(|(r, _)| trunk(r) && y(r) < lowest + FOOT * graph.height)
        .map(|(_, &d)| d)
        .fold(0.0, f64::max)
}

/// The share of the graph's branches some point of which moves by more than [`MOVES`].
fn branches_moving(graph: &PlantGraph, refs: &[PointRef], moved: &[f64]) -> f64 {
    let mut branch_moves = vec![0.0f64; graph.branches.len()];
    for (&(m, i), &d) in refs.iter().zip(moved) {
        let b = graph.owners[m][i].branch as usize;
        branch_moves[b] = branch_moves[b].max(d);
    }
    let moving = branch_moves.iter().filter(|&&d| d > MOVES * graph.height).count();
    moving as f64 / graph.branches.len().max(1) as f64
}

/// How much each (sampled) polygon side's length changes at most, as a share of its length at
/// the first frame: every side's of [`SHORTEST`] or more, and the leaves' apart.
fn edge_stretch(model: &Model, graph: &PlantGraph, frames: &Frames) -> (Vec<f64>, Vec<f64>) {
    let h = graph.height;
    let edges: Vec<(usize, u32, u32)> = (model.meshes.iter().enumerate())
        .flat_map(|(m, mesh)| mesh.polygons().flat_map(sides).map(move |(a, b)| (m, a, b)))
        .collect();
    let edge_step = edges.len().div_ceil(SAMPLES).max(1);
    let stretch: Vec<(bool, f64)> = edges
        .par_iter()
        .step_by(edge_step)
        .filter_map(|&(m, a, b)| {
            let length = |f: &Vec<Vec<[f32; 3]>>| (v(&f[m][a as usize]) - v(&f[m][b as usize])).norm();
            let rest = length(&frames[0]);
            (rest > SHORTEST * h).then(|| {
                let change = frames.iter().map(|f| (length(f) / rest - 1.0).abs()).fold(0.0, f64::max);
                (graph.leaf_pieces[graph.pieces[m][a as usize] as usize], change)
            })
        })
        .collect();
    let all = stretch.iter().map(|s| s.1).collect();
    let leaves = stretch.iter().filter(|s| s.0).map(|s| s.1).collect();
    (all, leaves)
}

/// How far touching pieces part, at most, per sampled point (every `step`-th): each point and
/// the nearest point within reach at rest of the piece it hangs from or of a piece hanging from
/// it (a branch and its parent, a leaf and its twig: the wood of the branch carrying it, where
/// the wood is one piece); pieces that merely cross part as their branches sway. Only branch pieces carry others, so the points looked among are theirs.
fn separations(model: &Model, graph: &PlantGraph, refs: &[PointRef], frames: &Frames, step: usize) -> Vec<f64> {
    let piece = |r: PointRef| graph.pieces[r.0][r.1] as usize;
    let carriers: Vec<PointRef> = refs.iter().copied().filter(|&r| !graph.leaf_pieces[piece(r)]).collect();
    let coords: Vec<[f64; 3]> = carriers.iter().map(|&(m, i)| v(&model.meshes[m].points[i]).into()).collect();
    let tree = ImmutableKdTree::<f64, 3>::new_from_slice(&coords).expect("the plant graph has branch points");
    let reach2 = (TOUCHING * graph.height).powi(2);
    let hangs = |a: usize, b: usize| graph.piece_parents[a] == Some(b as u32);
    let branch = |r: PointRef| graph.owners[r.0][r.1].branch;
    // The pieces that touch a branch piece they hang from or that hangs from them: only their
    // points are looked at (wood in one piece touches none but its leaves, which look at it).
    let mut related = vec![false; graph.leaf_pieces.len()];
    for (a, parent) in graph.piece_parents.iter().enumerate() {
        if let Some(b) = parent.map(|b| b as usize) {
            related[a] |= !graph.leaf_pieces[b];
            related[b] |= !graph.leaf_pieces[a];
        }
    }
    (0..refs.len())
        .into_par_iter()
        .step_by(step)
        .filter(|&k| related[piece(refs[k])])
        .filter_map(|k| {
            let own = piece(refs[k]);
            let leaf = graph.leaf_pieces[own];
            let at: [f64; 3] = v(&model.meshes[refs[k].0].points[refs[k].1]).into();
            let near = tree.query(&at).within::<SquaredEuclidean<f64>>(reach2).unsorted().execute();
            let other = near
                .iter()
                .filter(|n| {
                    let c = carriers[n.item as usize];
                    let p = piece(c);
                    // A leaf touches its own twig, not the wood of another it brushes.
                    (hangs(own, p) || hangs(p, own)) && (!leaf || branch(c) == branch(refs[k]))
                })
                .min_by(|a, b| a.distance.total_cmp(&b.distance).then(a.item.cmp(&b.item)))?;
            let (a, b) = (refs[k], carriers[other.item as usize]);
            let apart = |f: &Vec<Vec<[f32; 3]>>| (v(&f[a.0][a.1]) - v(&f[b.0][b.1])).norm();
            let first = apart(&frames[0]);
            Some(frames.iter().map(|f| (apart(f) - first).max(0.0)).fold(0.0, f64::max))
        })
        .collect()
}

/// A leaf's points looked at for its stalk, at most (evenly spaced through it).
const STALK_POINTS: usize = 16;

/// Per leaf piece, how far its stalk and the wood it grows from part, at most: the stalk its
/// (sampled) point nearest at rest to the wood of the branch carrying it, the wood that nearest
/// point of it.
fn stalk_gaps(model: &Model, graph: &PlantGraph, refs: &[PointRef], frames: &Frames) -> Vec<f64> {
    let piece = |r: &PointRef| graph.pieces[r.0][r.1] as usize;
    let branch = |r: &PointRef| graph.owners[r.0][r.1].branch as usize;
    let mut leaves: Vec<Vec<PointRef>> = vec![Vec::new(); graph.leaf_pieces.len()];
    let mut wood: Vec<Vec<PointRef>> = vec![Vec::new(); graph.branches.len()];
    for r in refs {
        match graph.leaf_pieces[piece(r)] {
            true => leaves[piece(r)].push(*r),
            false => wood[branch(r)].push(*r),
        }
    }
    let at = |r: &PointRef| -> [f64; 3] { v(&model.meshes[r.0].points[r.1]).into() };
    let mut carrying = vec![false; wood.len()];
    for l in leaves.iter().filter_map(|l| l.first()) {
        carrying[branch(l)] = true;
    }
    let trees: Vec<Option<ImmutableKdTree<f64, 3>>> = (wood.par_iter().zip(&carrying))
        .map(|(w, &c)| {
            let points: Vec<[f64; 3]> = w.iter().map(at).collect();
            c.then(|| ImmutableKdTree::new_from_slice(&points).ok()).flatten()
        })
        .collect();
    leaves
        .par_iter()
        .filter(|l| !l.is_empty())
        .filter_map(|l| {
            let b = branch(&l[0]);
            let tree = trees[b].as_ref()?;
            let (leaf, near) = (l.iter().step_by(l.len().div_ceil(STALK_POINTS).max(1)))
                .map(|r| (r, tree.query(&at(r)).nearest_one::<SquaredEuclidean<f64>>().execute()))
                .min_by(|a, b| a.1.distance.total_cmp(&b.1.distance).then(a.1.item.cmp(&b.1.item)))?;
            let bark = wood[b][near.item as usize];
            let apart = |f: &Vec<Vec<[f32; 3]>>| (v(&f[leaf.0][leaf.1]) - v(&f[bark.0][bark.1])).norm();
            let first = apart(&frames[0]);
            Some(frames.iter().map(|f| (apart(f) - first).abs()).fold(0.0, f64::max))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use nalgebra::UnitQuaternion;

    use super::*;
    use crate::mesh::Mesh;
    use crate::model::transform::Transform;
    use crate::plant::{PlantBranch, PointOwner};

    /// A two-joint skeleton (a root, a child 1 up) whose child slides along +X by `slide[t]`.
    fn sliding(slide: &[f64]) -> Skeleton {
        let mut s = crate::model::skeleton::tests::swinging_file(slide.len(), |_| 0.0);
        let pose = |d: f64| {
            let still = UnitQuaternion::identity();
            vec![
                Transform { translation: Vector3::zeros(), rotation: still },
                Transform { translation: Vector3::new(d, 1.0, 0.0), rotation: still },
            ]
        };
        s.set_local_poses(slide.iter().map(|&d| pose(d)).collect());
        s.bind_transforms = s.world_transforms(0);
        s
    }

    fn mesh(points: Vec<[f32; 3]>) -> Mesh {
        let n = points.len() as u32;
        Mesh { face_vertex_counts: vec![n], face_vertex_indices: (0..n).collect(), points, ..Mesh::default() }
    }

    /// A trunk card 1 tall, a leaf card touching it at the trunk's top right corner (carried by
    /// the trunk's branch), and a triangle reaching out from the trunk (a branch of its own):
    /// 1.1 tall.
    fn plant() -> (Model, PlantGraph) {
        let trunk = mesh(vec![[-0.05, 0.0, 0.0], [0.05, 0.0, 0.0], [0.05, 1.0, 0.0], [-0.05, 1.0, 0.0]]);
        let leaf = mesh(vec![[0.05, 1.0, 0.0], [0.15, 1.0, 0.0], [0.15, 1.1, 0.0], [0.05, 1.1, 0.0]]);
        let bridge = mesh(vec![[0.0, 0.5, 0.0], [0.2, 0.5, 0.0], [0.0, 0.7, 0.0]]);
        let branch = |parent, base: Vector3<f64>| PlantBranch {
            parent,
            order: parent.map_or(0, |_| 1),
            base,
            end: base + Vector3::y(),
            thickness: 0.01,
            leaves: 0,
            bends: Vec::new(),
            parent_segment: 0,
        };
        let owned = |branch: u32, n: usize| vec![PointOwner { branch, segment: 0, to_parent: 0.0 }; n];
        let graph = PlantGraph {
            height: 1.1,
            branches: vec![branch(None, Vector3::zeros()), branch(Some(0), Vector3::new(0.05, 1.0, 0.0))],
            owners: vec![owned(0, 4), owned(0, 4), owned(1, 3)],
            pieces: vec![vec![0; 4], vec![1; 4], vec![2; 3]],
            leaf_pieces: vec![false, true, false],
            piece_parents: vec![None, Some(0), Some(0)],
        };
        (Model { meshes: vec![trunk, leaf, bridge] }, graph)
    }

    fn on(joints: &[u32]) -> Weights {
        Weights { element_size: 1, joint_indices: joints.to_vec(), joint_weights: vec![1.0; joints.len()] }
    }

    #[test]
    fn a_leaf_sliding_off_its_trunk_parts_by_its_slide_and_an_edge_across_them_stretches() {
        let (model, graph) = plant();
        // The trunk on the root, the leaf on the child, the triangle's second corner too.
        let weights = [on(&[0; 4]), on(&[1; 4]), on(&[0, 1, 0])];
        let w = measure_wholeness(&model, &sliding(&[0.0, 0.05, 0.1]), &weights, &graph);
        let h = 1.1;
        // Only the leaf's corner touches the trunk: it parts by the whole slide.
        assert!((w.separation_p99 - 0.1 / h).abs() < 1e-7, "{w:?}");
        // The leaf's stalk is that corner, on the trunk's: it leaves it by the slide.
        assert!((w.stalk_p99 - 0.1 / h).abs() < 1e-7, "{w:?}");
        // The triangle's sides from 0.2 to 0.3 long (+50%) and from 0.283 to 0.361; no other
        // side changes.
        assert!((w.stretch_p99 - 0.5).abs() < 1e-6, "{w:?}");
        // The leaf moves rigidly (to f32 rounding), the trunk's foot not at all.
        assert!(w.leaf_stretch_p99 < 1e-6 && w.foot == 0.0, "{w:?}");
        // 5 of 11 points move by 0.1: the 95th percentile is one of them.
        assert!((w.motion_p95 - 0.1 / h).abs() < 1e-7, "{w:?}");
        assert_eq!(w.branches_moving, 1.0);
    }

    #[test]
    fn a_leaf_carried_by_another_branch_does_not_part_from_wood_it_only_brushes() {
        // The same slide, the leaf carried by the triangle's branch: where it touches the
        // trunk's wood it brushes bark of another branch, which it may leave.
        let (model, mut graph) = plant();
        graph.owners[1] = vec![PointOwner { branch: 1, segment: 0, to_parent: 0.0 }; 4];
        let weights = [on(&[0; 4]), on(&[1; 4]), on(&[0, 1, 0])];
        let w = measure_wholeness(&model, &sliding(&[0.0, 0.05, 0.1]), &weights, &graph);
        assert_eq!(w.separation_p99, 0.0, "{w:?}");
        // Its stalk is the corner nearest the triangle's wood, (0.05, 1) by its still apex
        // (0, 0.7): as the leaf slides 0.1 along +X that corner's distance grows from
        // sqrt(0.05² + 0.3²) to sqrt(0.15² + 0.3²).
        let gap = (0.15f64.hypot(0.3) - 0.05f64.hypot(0.3)) / 1.1;
        assert!((w.stalk_p99 - gap).abs() < 1e-6, "{w:?} {gap}");
    }

    #[test]
    fn a_plant_moving_as_one_keeps_whole_and_its_foot_is_measured() {
        let (model, graph) = plant();
        let weights = [on(&[1; 4]), on(&[1; 4]), on(&[1; 3])];
        let w = measure_wholeness(&model, &sliding(&[0.0, 0.02, -0.03]), &weights, &graph);
        assert!(w.separation_p99 < 1e-7 && w.stretch_p99 < 1e-6 && w.leaf_stretch_p99 < 1e-6, "{w:?}");
        assert!(w.stalk_p99 < 1e-7, "{w:?}");
        assert!((w.foot - 0.03 / 1.1).abs() < 1e-7, "{w:?}");
        let still = measure_wholeness(&model, &sliding(&[0.0, 0.0]), &weights, &graph);
        assert_eq!((still.motion_p95, still.branches_moving), (0.0, 0.0));
    }
}
