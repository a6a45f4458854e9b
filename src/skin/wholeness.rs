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

/// Measures `model` bound by `weights` to `skeleton` (in the mesh's space); `graph` says which
/// points are one piece, which pieces are leaves and which branch carries each point.
pub fn measure_wholeness(model: &Model, skeleton: &Skeleton, weights: &[Weights], graph: &PlantGraph) -> Wholeness {
    let h = graph.height;
    let frames: Vec<Vec<Vec<[f32; 3]>>> =
        measured_frames(skeleton.frames()).iter().map(|&f| skinned_frame(skeleton, model, weights, f)).collect();
    let v = |p: &[f32; 3]| Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
    let refs: Vec<(usize, usize)> =
        model.meshes.iter().enumerate().flat_map(|(m, mesh)| (0..mesh.points.len()).map(move |i| (m, i))).collect();
    // How far each point moves from the first frame, at most.
    let moved: Vec<f64> = refs
        .par_iter()
        .map(|&(m, i)| {
            let first = v(&frames[0][m][i]);
            frames.iter().map(|f| (v(&f[m][i]) - first).norm()).fold(0.0, f64::max)
        })
        .collect();
    let step = refs.len().div_ceil(SAMPLES).max(1);
    // The trunk's foot: its points near its lowest (a branch may droop lower).
    let y = |&(m, i): &(usize, usize)| model.meshes[m].points[i][1] as f64;
    let trunk =
        |&(m, i): &(usize, usize)| graph.owners[m][i].branch == 0 && !graph.leaf_pieces[graph.pieces[m][i] as usize];
    let lowest = refs.iter().filter(|r| trunk(r)).map(y).fold(f64::INFINITY, f64::min);
    let foot = refs
        .iter()
        .zip(&moved)
        .filter(|(r, _)| trunk(r) && y(r) < lowest + FOOT * h)
        .map(|(_, &d)| d)
        .fold(0.0, f64::max);
    let mut sampled: Vec<f64> = moved.iter().step_by(step).copied().collect();
    let motion_p95 = percentile(&mut sampled, 0.95);
    let mut branch_moves = vec![0.0f64; graph.branches.len()];
    for (&(m, i), &d) in refs.iter().zip(&moved) {
        let b = graph.owners[m][i].branch as usize;
        branch_moves[b] = branch_moves[b].max(d);
    }
    let branches_moving =
        branch_moves.iter().filter(|&&d| d > MOVES * h).count() as f64 / graph.branches.len().max(1) as f64;
    // Edges: every polygon's sides, leaves' apart.
    let edges: Vec<(usize, u32, u32)> = (model.meshes.iter().enumerate())
        .flat_map(|(m, mesh)| mesh.polygons().flat_map(sides).map(move |(a, b)| (m, a, b)))
        .collect();
    let edge_step = edges.len().div_ceil(SAMPLES).max(1);
    let stretch: Vec<(bool, f64)> = edges
        .par_iter()
        .step_by(edge_step)
        .filter_map(|&(m, a, b)| {
            let rest = (v(&frames[0][m][a as usize]) - v(&frames[0][m][b as usize])).norm();
            (rest > 1e-9 * h).then(|| {
                let change = frames
                    .iter()
                    .map(|f| ((v(&f[m][a as usize]) - v(&f[m][b as usize])).norm() / rest - 1.0).abs())
                    .fold(0.0, f64::max);
                (graph.leaf_pieces[graph.pieces[m][a as usize] as usize], change)
            })
        })
        .collect();
    let mut all: Vec<f64> = stretch.iter().map(|s| s.1).collect();
    let mut leaves: Vec<f64> = stretch.iter().filter(|s| s.0).map(|s| s.1).collect();
    // Touching pieces: each sampled point and the nearest point within reach at rest of the
    // piece it hangs from or of a piece hanging from it (a branch and its parent, a leaf and its
    // twig); pieces that merely cross part as their branches sway.
    // Only branch pieces carry others, so the points looked among are theirs.
    let piece = |r: (usize, usize)| graph.pieces[r.0][r.1] as usize;
    let carriers: Vec<(usize, usize)> = refs.iter().copied().filter(|&r| !graph.leaf_pieces[piece(r)]).collect();
    let coords: Vec<[f64; 3]> = carriers.iter().map(|&(m, i)| v(&model.meshes[m].points[i]).into()).collect();
    let tree = ImmutableKdTree::<f64, 3>::new_from_slice(&coords).expect("the plant graph has branch points");
    let reach2 = (TOUCHING * h).powi(2);
    let mut separation: Vec<f64> = (0..refs.len())
        .into_par_iter()
        .step_by(step)
        .filter_map(|k| {
            let own = piece(refs[k]);
            let at: [f64; 3] = v(&model.meshes[refs[k].0].points[refs[k].1]).into();
            let near = tree.query(&at).within::<SquaredEuclidean<f64>>(reach2).unsorted().execute();
            let hangs = |a: usize, b: usize| graph.piece_parents[a] == Some(b as u32);
            let other = near
                .iter()
                .filter(|n| {
                    let p = piece(carriers[n.item as usize]);
                    hangs(own, p) || hangs(p, own)
                })
                .min_by(|a, b| a.distance.total_cmp(&b.distance).then(a.item.cmp(&b.item)))?;
            let (a, b) = (refs[k], carriers[other.item as usize]);
            let apart = |f: &Vec<Vec<[f32; 3]>>| (v(&f[a.0][a.1]) - v(&f[b.0][b.1])).norm();
            let first = apart(&frames[0]);
            Some(frames.iter().map(|f| (apart(f) - first).max(0.0)).fold(0.0, f64::max))
        })
        .collect();
    Wholeness {
        separation_p99: percentile(&mut separation, 0.99) / h,
        stretch_p99: percentile(&mut all, 0.99),
        leaf_stretch_p99: percentile(&mut leaves, 0.99),
        foot: foot / h,
        motion_p95: motion_p95 / h,
        branches_moving,
    }
}
