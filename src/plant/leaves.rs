//! Leaves hung on the plant graph's branches: each leaf piece by its stalk, rigidly on the
//! joint that carries most of the wood where it grows.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use super::attach::PointRef;
use super::{Piece, PlantBranch, PointOwner, V3};

/// Branch axes are sampled this far apart, as a share of the height, to find leaves' stalks.
const AXIS_STEP: f64 = 0.001;
/// The branches leaves hang from: their centre lines as found, the branches, and whether each
/// is welded wood that bends.
pub(super) struct Stems<'a> {
    pub(super) axes: &'a [Vec<V3>],
    pub(super) branches: &'a [PlantBranch],
    pub(super) bending: &'a [bool],
}

/// The one joint of the two carrying a point that carries it more: a leaf on it moves rigidly.
fn rigid(o: PointOwner, branches: &[PlantBranch]) -> PointOwner {
    let b = &branches[o.branch as usize];
    match (o.to_parent > 0.5, o.segment, b.parent) {
        (false, _, _) => PointOwner { to_parent: 0.0, ..o },
        (true, 0, Some(p)) => PointOwner { branch: p as u32, segment: b.parent_segment as u16, to_parent: 0.0 },
        (true, 0, None) => PointOwner { to_parent: 1.0, ..o },
        (true, s, _) => PointOwner { segment: s - 1, to_parent: 0.0, ..o },
    }
}

/// Hangs every leaf piece by its stalk, rigidly on the joint carrying most of the branch point
/// nearest it, so that the stalk stays on its stem however the stem bends. The stalk: the leaf's
/// point nearest the bark; on welded (`bending`) wood, of the leaf's points and the midpoints
/// between them, the one nearest the branches' `axes` (their centre lines as found, not the
/// bones: a twig's axis runs through its tube, its leaves' stalks on it, where a leaf's corners
/// may brush another twig's bark). Each leaf piece, what carries it, and that point.
pub(super) fn hang_leaves(
    pieces: &[Piece],
    branch_pieces: &[usize],
    meshes: &[Vec<V3>],
    owners: &[Vec<PointOwner>],
    stems: &Stems,
    height: f64,
) -> Vec<(usize, PointOwner, PointRef)> {
    let Stems { axes, branches, bending } = *stems;
    let step = AXIS_STEP * height;
    let samples: Vec<(usize, V3)> = axes
        .iter()
        .enumerate()
        .filter(|(b, _)| bending[*b])
        .flat_map(|(b, axis)| {
            axis.windows(2).flat_map(move |w| {
                let n = ((w[1] - w[0]).norm() / step).ceil().clamp(1.0, 1024.0) as usize;
                (0..=n).map(move |i| (b, w[0] + (i as f64 / n as f64) * (w[1] - w[0])))
            })
        })
        .collect();
    let coords: Vec<[f64; 3]> = samples.iter().map(|(_, p)| (*p).into()).collect();
    // Only welded wood's centre lines: a leaf on it looks among them alone.
    let axis_tree = ImmutableKdTree::<f64, 3>::new_from_slice(&coords).ok();
    let nearest_axis = |q: &V3| {
        let tree = axis_tree.as_ref().expect("welded wood has centre lines");
        let n = tree.query(&(*q).into()).nearest_one::<SquaredEuclidean<f64>>().execute();
        (n.distance, n.item as usize)
    };
    let carriers: Vec<(usize, u32)> =
        branch_pieces.iter().flat_map(|&i| pieces[i].points.iter().map(move |&k| (pieces[i].mesh, k))).collect();
    let coords: Vec<[f64; 3]> = carriers.iter().map(|&(m, k)| meshes[m][k as usize].into()).collect();
    let wood_tree = ImmutableKdTree::<f64, 3>::new_from_slice(&coords).expect("a branch piece has points");
    let hung: Vec<(usize, PointOwner, u32)> = pieces
        .par_iter()
        .enumerate()
        .filter(|(_, p)| p.leaf)
        .map(|(i, p)| {
            let step = p.points.len().div_ceil(16).max(1);
            let corners: Vec<V3> = p.points.iter().step_by(step).map(|&k| meshes[p.mesh][k as usize]).collect();
            let nearest_wood = |q: &V3| {
                let n = wood_tree.query(&(*q).into()).nearest_one::<SquaredEuclidean<f64>>().execute();
                (n.distance, n.item)
            };
            let by_bark = corners.iter().map(nearest_wood).min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let by_bark = by_bark.expect("a point").1;
            let welded =
                |w: u32| bending[owners[carriers[w as usize].0][carriers[w as usize].1 as usize].branch as usize];
            // Bark modelled as pieces is exact: a leaf grows where it comes nearest. Welded
            // wood's bark is an envelope (a remesh thickens twigs and joins those that touch):
            // its stalk is on a centre line.
            let wood = match welded(by_bark) {
                false => by_bark,
                true => {
                    let mids = corners
                        .iter()
                        .enumerate()
                        .flat_map(|(a, &x)| corners[a + 1..].iter().map(move |&y| 0.5 * (x + y)));
                    let stalk = (corners.iter().copied().chain(mids))
                        .map(|q| (nearest_axis(&q), q))
                        .min_by(|a, b| a.0.0.total_cmp(&b.0.0).then(a.0.1.cmp(&b.0.1)))
                        .expect("a point");
                    nearest_wood(&stalk.1).1
                }
            };
            let carrier = carriers[wood as usize];
            (i, rigid(owners[carrier.0][carrier.1 as usize], branches), wood)
        })
        .collect();
    hung.into_iter()
        .map(|(i, owner, c)| (i, owner, PointRef { mesh: carriers[c as usize].0, point: carriers[c as usize].1 }))
        .collect()
}
