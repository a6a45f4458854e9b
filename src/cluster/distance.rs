//! The composite motion distance between features (the paper's section 3.2, and windcap's
//! rigidity variant), its outlier frames, and its accumulation into a condensed matrix for the
//! linkage.
//!
//! At velocity frame `t` (the step from frame t to t + 1; a clip of F frames has F - 1), two
//! features i and j are apart by
//! - a position term: the Euclidean distance `d_ij(t)` between their image positions at t
//!   (the paper's), or, for [`Composite::Rigid`], how far that distance strays from its own
//!   mean over the clip, `|d_ij(t) - mean_t d_ij|`: two points on one rigid branch keep their
//!   distance however the branch sways, points on branches that move apart do not, and
//!   branches that overlap on screen are not made near by it;
//! - a velocity term: the angle between their directions of motion at t, in `[0, pi]`.
//!
//! A feature moving less than [`STILL_PX`] in a frame has no direction; its velocity term with
//! any other feature is pi/2, the mean angle between unrelated directions, so stillness counts
//! as neither near nor far. Each term is divided by its own standard deviation over all pairs
//! and all frames; the composite is their product ([`Composite::Rigid`] and the paper's
//! [`Composite::Product`]), their sum, or the position term alone (the paper's Figure 1
//! baseline).
//!
//! A frame whose mean composite over all pairs lies more than `rejection_sigmas` standard
//! deviations from the mean over frames is an outlier: calm air gives noise, a strong gust one
//! motion for all (the paper's Figure 2). For the rigid variant the paper's composite is the one
//! averaged, since its own position term follows the plant's pose (how far it is bent from its
//! mean), not the air. The distance between two features is the mean of their composite over
//! the inlier frames.
//!
//! Tracks may be partial: a position that is NaN was not tracked at that frame. A pair's terms
//! count at the velocity frames where both features are tracked at both ends; each mean above
//! (the rigid variant's clip mean, the frame means, the pair's distance) is over the pairs and
//! frames that count.
//!
//! Both passes go over the condensed matrix row by row (feature i against features i + 1..), a
//! block of rows to a task, each compiled for the widest vector instructions the processor has:
//! the first gathers each frame's sums (and writes the rigid variant's mean distances into the
//! matrix itself), the second accumulates the inlier frames and overwrites each row in place
//! (the rigid variant's sums and counts kept bit for bit until its position scale is known), so
//! the matrix is the only O(n^2) memory.

use rayon::prelude::*;

pub use crate::cluster::passes::{Composite, Paths};
use crate::cluster::passes::{DEVIATION, PAIRS, Rows, Second, add_blocks, blocks_of, first_pass, unpack};
use crate::error::{Error, Result, option_ref};

/// Below this motion in a frame, pixels, a feature has no direction.
pub const STILL_PX: f32 = 0.05;

/// The distance stage's result.
#[derive(Debug, Clone)]
pub struct Distances {
    /// The condensed matrix (row-major upper triangle) of mean inlier composite distances.
    pub condensed: Vec<f64>,
    /// Each velocity frame's mean composite distance over all pairs.
    pub frame_means: Vec<f64>,
    pub inlier_frames: Vec<usize>,
    pub rejected_frames: Vec<usize>,
    /// The standard deviations the two terms were divided by.
    pub sigma_position_px: f64,
    pub sigma_angle_rad: f64,
}

/// Per velocity frame and feature: 1 where the feature is tracked at both ends, 0 where not.
fn tracked(paths: &Paths) -> Vec<Vec<f32>> {
    let here = |t: usize, i: usize| !paths.x[t][i].is_nan() && !paths.y[t][i].is_nan();
    (0..paths.x.len() - 1)
        .map(|t| (0..paths.x[t].len()).map(|i| if here(t, i) && here(t + 1, i) { 1.0 } else { 0.0 }).collect())
        .collect()
}

/// Per velocity frame and feature: the direction of motion, or NaN where the feature is still
/// (or not tracked).
fn directions(paths: &Paths) -> Vec<Vec<f32>> {
    (0..paths.x.len() - 1)
        .map(|t| {
            (0..paths.x[t].len())
                .map(|i| {
                    let (dx, dy) = (paths.x[t + 1][i] - paths.x[t][i], paths.y[t + 1][i] - paths.y[t][i]);
                    if dx * dx + dy * dy < STILL_PX * STILL_PX { f32::NAN } else { dy.atan2(dx) }
                })
                .collect()
        })
        .collect()
}

/// Checks `paths` can be clustered by `composite`: at least 3 features over 2 frames, finite,
/// moving where the composite needs motion. Their directions of motion.
fn check_paths(paths: &Paths, composite: Composite) -> Result<Vec<Vec<f32>>> {
    let (frames, n) = (paths.x.len(), paths.x.first().map_or(0, Vec::len));
    if n < 3 {
        return Err(Error::invalid("tracks", format!("{n} complete feature(s); clustering needs at least 3")));
    }
    if frames < 2 {
        return Err(Error::invalid("tracks", format!("{frames} frame(s); motion needs at least 2")));
    }
    if paths.x.iter().chain(&paths.y).flatten().any(|v| v.is_infinite()) {
        return Err(Error::invalid("tracks", "a track position is not a finite number"));
    }
    let dirs = directions(paths);
    let moving = dirs.iter().flatten().any(|d| !d.is_nan());
    if composite != Composite::Position && !moving {
        return Err(Error::invalid(
            "tracks",
            format!(
                "the features do not move: the motion distance needs motion; try {} position",
                option_ref("distance")
            ),
        ));
    }
    Ok(dirs)
}

/// Each velocity frame's mean composite over its pairs (from the first pass's `sums`, scaled by
/// `(sigma_d, sigma_a)`; 0 for a frame no pair is tracked over), and the frames kept and
/// rejected: a frame further than `rejection_sigmas` standard deviations from the mean of the
/// frames' means is rejected, as is a frame with no mean.
fn reject_frames(
    sums: &[[f64; 8]],
    composite: Composite,
    (sigma_d, sigma_a): (f64, f64),
    rejection_sigmas: f64,
) -> Result<(Vec<f64>, Vec<usize>, Vec<usize>)> {
    let frame_means: Vec<f64> = sums
        .iter()
        .map(|s| {
            let composite = match composite {
                Composite::Rigid | Composite::Product => s[4] / (sigma_d * sigma_a),
                Composite::Sum => s[0] / sigma_d + s[2] / sigma_a,
                Composite::Position => s[0] / sigma_d,
            };
            if s[PAIRS] > 0.0 { composite / s[PAIRS] } else { f64::NAN }
        })
        .collect();
    let counted: Vec<f64> = frame_means.iter().copied().filter(|m| !m.is_nan()).collect();
    let mean = counted.iter().sum::<f64>() / counted.len().max(1) as f64;
    let spread = (counted.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / counted.len().max(1) as f64).sqrt();
    let (inlier_frames, rejected_frames): (Vec<usize>, Vec<usize>) =
        (0..frame_means.len()).partition(|&t| (frame_means[t] - mean).abs() <= rejection_sigmas * spread);
    let frame_means: Vec<f64> = frame_means.iter().map(|m| if m.is_nan() { 0.0 } else { *m }).collect();
    if inlier_frames.is_empty() {
        return Err(Error::option("reject_sigmas", format!("{rejection_sigmas} rejects every frame")));
    }
    Ok((frame_means, inlier_frames, rejected_frames))
}

/// Computes the composite distances of the features in `paths`, rejecting outlier frames more
/// than `rejection_sigmas` from the mean.
///
/// Two passes over the pairs and frames, each block of rows a task, its work compiled for the
/// widest vector instructions the processor has (which change no result: each sum keeps its
/// order): the first gathers each frame's sums (and, for the rigid variant, each pair's mean
/// distance), from which the scales and the outlier frames follow; the second accumulates each
/// pair's composite over the inlier frames (and the rigid variant's deviations, which need the
/// mean distances, for its scale).
pub fn compute_distances(paths: &Paths, composite: Composite, rejection_sigmas: f64) -> Result<Distances> {
    distances_on(pulp::Arch::new(), paths, composite, rejection_sigmas)
}

/// [`compute_distances`] with its passes compiled for `arch`.
fn distances_on(arch: pulp::Arch, paths: &Paths, composite: Composite, rejection_sigmas: f64) -> Result<Distances> {
    // The subspace distance's terms are the rigid variant's; its embedding is made after.
    let rigid = composite == Composite::Rigid;
    let (frames, n) = (paths.x.len(), paths.x.first().map_or(0, Vec::len));
    let dirs = check_paths(paths, composite)?;
    let tracked = tracked(paths);
    let velocity_frames = frames - 1;
    let mut condensed = crate::numeric::zeroed_matrix(crate::cluster::linkage::condensed_len(n));
    let rows = Rows { paths, dirs: &dirs, tracked: &tracked };
    // The first pass: each frame's sums and, for the rigid variant, each pair's mean distance
    // over the frames both features are tracked in, into the matrix.
    let blocks: Vec<Vec<[f64; 8]>> = blocks_of(&mut condensed, n)
        .into_par_iter()
        .map(|(block, out)| arch.dispatch(|| first_pass(&rows, block, out, rigid)))
        .collect();
    let mut sums = add_blocks(blocks, velocity_frames);
    let total = sums.iter().map(|s| s[PAIRS]).sum::<f64>().max(1.0);
    let moment = |sums: &[[f64; 8]], k: usize| sums.iter().map(|s| s[k]).sum::<f64>() / total;
    let sigma_d = (moment(&sums, 1) - moment(&sums, 0).powi(2)).max(0.0).sqrt();
    let sigma_a = (moment(&sums, 3) - moment(&sums, 2).powi(2)).max(0.0).sqrt();
    if sigma_d <= 0.0 {
        return Err(Error::invalid("tracks", "all features are at one place: there is nothing to cluster"));
    }
    if composite != Composite::Position && sigma_a <= 1e-9 {
        return Err(Error::invalid(
            "tracks",
            format!(
                "the features all move alike: the motion distance needs differing motion; try {} position",
                option_ref("distance")
            ),
        ));
    }
    // The rigid variant's position term follows the plant's pose (how far it is bent from its
    // mean), not the air; the frames are judged by the paper's composite, which follows how
    // alike the features move.
    // A frame no pair is tracked over has no mean; it is left out of the statistics and
    // rejected.
    let (frame_means, inlier_frames, rejected_frames) =
        reject_frames(&sums, composite, (sigma_d, sigma_a), rejection_sigmas)?;
    let mut inlier = vec![false; velocity_frames];
    inlier_frames.iter().for_each(|&t| inlier[t] = true);
    // The second pass: each pair's composite over the inlier frames; the rigid variant's
    // position scale is only known after it, so its sum and count are kept, bit for bit, in
    // the pair's entry until then.
    let (wp, wa) = ((1.0 / sigma_d) as f32, (1.0 / sigma_a) as f32);
    let k_plain = match composite {
        Composite::Product => (wp * wa) as f64,
        Composite::Sum => 1.0,
        _ => wp as f64,
    };
    let second = Second { composite, inlier: &inlier, wp, wa, k: k_plain };
    let blocks: Vec<Vec<[f64; 8]>> = blocks_of(&mut condensed, n)
        .into_par_iter()
        .map(|(block, out)| arch.dispatch(|| second.pass(&rows, block, out)))
        .collect();
    let sigma_p = if rigid {
        for (x, y) in sums.iter_mut().zip(add_blocks(blocks, velocity_frames)) {
            x[DEVIATION] = y[DEVIATION];
            x[DEVIATION + 1] = y[DEVIATION + 1];
        }
        let sigma_p = (moment(&sums, DEVIATION + 1) - moment(&sums, DEVIATION).powi(2)).max(0.0).sqrt();
        if sigma_p <= 0.0 {
            return Err(Error::invalid(
                "tracks",
                format!(
                    "every pair of features keeps its distance (the plant moves as one rigid body): try {} product",
                    option_ref("distance")
                ),
            ));
        }
        let k = ((1.0 / sigma_p) as f32 * wa) as f64;
        condensed.par_chunks_mut(1 << 16).for_each(|chunk| {
            chunk.iter_mut().for_each(|o| *o = unpack(*o, k));
        });
        sigma_p
    } else {
        sigma_d
    };
    // Two partial tracks never tracked together are as far apart as any pair.
    let farthest = condensed.iter().copied().filter(|d| !d.is_nan()).fold(0.0, f64::max);
    condensed.iter_mut().filter(|d| d.is_nan()).for_each(|d| *d = farthest);
    Ok(Distances {
        condensed,
        frame_means,
        inlier_frames,
        rejected_frames,
        sigma_position_px: sigma_p,
        sigma_angle_rad: sigma_a,
    })
}

#[cfg(test)]
#[path = "distance_tests.rs"]
mod tests;
