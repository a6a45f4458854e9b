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

use crate::error::{Error, Result, option_ref};
use crate::numeric::dot;

/// Below this motion in a frame, pixels, a feature has no direction.
pub const STILL_PX: f32 = 0.05;

/// How the pass's terms combine (the user's choice is [`crate::cluster::hierarchy::Distance`],
/// whose subspace distance starts from the rigid terms).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Composite {
    /// The change of the pair's distance from its clip mean times the velocity angle.
    Rigid,
    /// Position times velocity angle (the paper's).
    Product,
    /// Position plus velocity angle.
    Sum,
    /// Position alone.
    Position,
}

/// The features' tracks, frame-major: `x[t][i]`, `y[t][i]`; NaN where a partial track was not
/// tracked.
#[derive(Debug, Clone)]
pub struct Paths {
    pub x: Vec<Vec<f32>>,
    pub y: Vec<Vec<f32>>,
}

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

/// The angle between two directions, `[0, pi]`; pi/2 where either is still (NaN).
#[inline(always)]
fn angle_between(a: f32, b: f32) -> f32 {
    let d = (a - b).abs();
    let d = d.min(std::f32::consts::TAU - d);
    if d.is_nan() { std::f32::consts::FRAC_PI_2 } else { d }
}

/// The features' paths, directions and tracking, which both passes read a row at a time.
struct Rows<'a> {
    paths: &'a Paths,
    dirs: &'a [Vec<f32>],
    tracked: &'a [Vec<f32>],
}

impl Rows<'_> {
    /// The entries of row `i` (feature `i` against features `i + 1..`).
    fn len(&self, i: usize) -> usize {
        self.paths.x[0].len() - 1 - i
    }

    /// Adds row `i`'s pair distances at frame `t` to `sum` and 1 to `count` where both
    /// features are tracked there.
    #[inline(always)]
    fn add_distances(&self, i: usize, t: usize, sum: &mut [f32], count: &mut [f32]) {
        let m = sum.len();
        let (x, y) = (&self.paths.x[t], &self.paths.y[t]);
        let (xi, yi, xs, ys, count) = (x[i], y[i], &x[i + 1..][..m], &y[i + 1..][..m], &mut count[..m]);
        for j in 0..m {
            add_tracked(distance(xi, yi, xs[j], ys[j]), &mut sum[j], &mut count[j]);
        }
    }

    /// Fills `pos` and `ang` with row `i`'s two terms at velocity frame `t`, before scaling,
    /// and `ok` with 1 for the pairs that count there, 0 for the others (whose terms are 0).
    /// The position term is how far the pair's distance strays from `mean` (the rigid
    /// variant's mean distances; zeros for the distance itself).
    #[inline(always)]
    fn terms(&self, i: usize, t: usize, mean: &[f32], pos: &mut [f32], ang: &mut [f32], ok: &mut [f32]) {
        self.terms_adding::<false>(i, t, mean, pos, ang, ok, &mut [], &mut []);
    }

    /// [`Self::terms`], and with `ADD` as [`Self::add_distances`] does, the distances computed once.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn terms_adding<const ADD: bool>(
        &self,
        i: usize,
        t: usize,
        mean: &[f32],
        pos: &mut [f32],
        ang: &mut [f32],
        ok: &mut [f32],
        sum: &mut [f32],
        count: &mut [f32],
    ) {
        let m = pos.len();
        let (sum, count) = if ADD { (&mut sum[..m], &mut count[..m]) } else { (sum, count) };
        let (x, y, dir, tracked) = (&self.paths.x[t], &self.paths.y[t], &self.dirs[t], &self.tracked[t]);
        let (xi, yi, di, ti) = (x[i], y[i], dir[i], tracked[i]);
        let (xs, ys) = (&x[i + 1..][..m], &y[i + 1..][..m]);
        let (ds, ts, mean) = (&dir[i + 1..][..m], &tracked[i + 1..][..m], &mean[..m]);
        let (ang, ok) = (&mut ang[..m], &mut ok[..m]);
        for j in 0..m {
            let d = distance(xi, yi, xs[j], ys[j]);
            if ADD {
                add_tracked(d, &mut sum[j], &mut count[j]);
            }
            // Every term is computed and then chosen, so that no load is conditional.
            let (p, a, counts) = ((d - mean[j]).abs(), angle_between(di, ds[j]), ti * ts[j]);
            ok[j] = counts;
            pos[j] = if counts == 0.0 { 0.0 } else { p };
            ang[j] = if counts == 0.0 { 0.0 } else { a };
        }
    }
}

/// The distance between two image points; NaN where either is not tracked.
#[inline(always)]
fn distance(xi: f32, yi: f32, xj: f32, yj: f32) -> f32 {
    ((xi - xj) * (xi - xj) + (yi - yj) * (yi - yj)).sqrt()
}

/// Adds the distance `d` to `sum` and 1 to `count` where it was tracked (not NaN), without
/// a branch.
#[inline(always)]
fn add_tracked(d: f32, sum: &mut f32, count: &mut f32) {
    // NaN where either is not tracked; otherwise not negative.
    *sum += d.max(0.0);
    *count += f32::from(u8::from(!d.is_nan()));
}

/// Per-task buffers, one feature count long.
struct Scratch {
    pos: Vec<f32>,
    ang: Vec<f32>,
    mean: Vec<f32>,
    acc: Vec<f32>,
    ok: Vec<f32>,
    count: Vec<f32>,
}

impl Scratch {
    fn new(n: usize) -> Self {
        let zeros = || vec![0.0; n];
        Self { pos: zeros(), ang: zeros(), mean: zeros(), acc: zeros(), ok: zeros(), count: zeros() }
    }
}

/// Splits the condensed matrix of `n` features into blocks of [`SUM_BLOCK`] rows: each block's
/// rows and their entries, one after another.
fn blocks_of(condensed: &mut [f64], n: usize) -> Vec<(std::ops::Range<usize>, &mut [f64])> {
    let mut rest = condensed;
    let mut blocks = Vec::with_capacity(n.div_ceil(SUM_BLOCK));
    for start in (0..n.saturating_sub(1)).step_by(SUM_BLOCK) {
        let rows = start..(start + SUM_BLOCK).min(n - 1);
        let len = rows.clone().map(|i| n - 1 - i).sum();
        let (block, tail) = rest.split_at_mut(len);
        blocks.push((rows, block));
        rest = tail;
    }
    blocks
}

/// Sums of a slice in eight independent lanes (see [`dot`]).
#[inline(always)]
fn sum(a: &[f32]) -> f32 {
    let mut lanes = [0f32; 8];
    let chunks = a.chunks_exact(8);
    let tail: f32 = chunks.remainder().iter().sum();
    for c in chunks {
        for k in 0..8 {
            lanes[k] += c[k];
        }
    }
    lanes.iter().sum::<f32>() + tail
}

/// Per velocity frame, the sums over all pairs ([`PAIRS`]), added block by block in order.
fn add_blocks(blocks: Vec<Vec<[f64; 8]>>, velocity_frames: usize) -> Vec<[f64; 8]> {
    let mut total = vec![[0f64; 8]; velocity_frames];
    for block in blocks {
        for (x, y) in total.iter_mut().zip(block) {
            for k in 0..8 {
                x[k] += y[k];
            }
        }
    }
    total
}

/// Each velocity frame's sums over all pairs are an `[f64; 8]`, all unscaled: the distance, its
/// square, the angle, its square, their product; at `DEVIATION` and after it, the rigid
/// variant's deviation from the pair's mean distance and its square; at `PAIRS`, the pairs
/// counted.
const DEVIATION: usize = 5;
const PAIRS: usize = 7;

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
    let frames = paths.x.len();
    let n = paths.x.first().map_or(0, Vec::len);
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
    let tracked = tracked(paths);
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

/// The first pass over the rows `block` of the condensed matrix (their entries `out`): each
/// velocity frame's sums over their pairs and, for the `rigid` variant, each pair's mean
/// distance over the frames both features are tracked in, into `out`.
#[inline(always)]
fn first_pass(rows: &Rows, block: std::ops::Range<usize>, out: &mut [f64], rigid: bool) -> Vec<[f64; 8]> {
    let n = rows.paths.x[0].len();
    let velocity_frames = rows.dirs.len();
    let (mut sums, mut s) = (vec![[0f64; 8]; velocity_frames], Scratch::new(n));
    let mut at = 0;
    for i in block {
        let m = rows.len(i);
        let (pos, ang, ok, zeros) = (&mut s.pos[..m], &mut s.ang[..m], &mut s.ok[..m], &s.acc[..m]);
        let (total, count) = (&mut s.mean[..m], &mut s.count[..m]);
        total.fill(0.0);
        count.fill(0.0);
        for (t, acc) in sums.iter_mut().enumerate() {
            if rigid {
                rows.terms_adding::<true>(i, t, zeros, pos, ang, ok, total, count);
            } else {
                rows.terms(i, t, zeros, pos, ang, ok);
            }
            let v = [sum(pos), dot(pos, pos), sum(ang), dot(ang, ang), dot(pos, ang)];
            for (a, v) in acc.iter_mut().zip(v) {
                *a += v as f64;
            }
            acc[PAIRS] += sum(ok) as f64;
        }
        if rigid {
            rows.add_distances(i, velocity_frames, total, count);
            for ((o, &d), &c) in out[at..at + m].iter_mut().zip(total.iter()).zip(count.iter()) {
                *o = if c > 0.0 { (d * (1.0 / c)) as f64 } else { 0.0 };
            }
        }
        at += m;
    }
    sums
}

/// The second pass's choices: the composite, the inlier frames, the terms' scales (`wp` the
/// position's, `wa` the angle's) and the factor `k` its mean is scaled by.
struct Second<'a> {
    composite: Composite,
    inlier: &'a [bool],
    wp: f32,
    wa: f32,
    k: f64,
}

impl Second<'_> {
    /// The second pass over the rows `block` (their entries `out`, which hold the rigid
    /// variant's mean distances): each pair's composite over the inlier frames into `out`; for
    /// the rigid variant, whose position scale is known only after this pass, its sum and
    /// count bit for bit (see [`unpack`]), and each velocity frame's sums of its position
    /// term.
    #[inline(always)]
    fn pass(&self, rows: &Rows, block: std::ops::Range<usize>, out: &mut [f64]) -> Vec<[f64; 8]> {
        let rigid = self.composite == Composite::Rigid;
        let n = rows.paths.x[0].len();
        let velocity_frames = rows.dirs.len();
        let (mut sums, mut s) = (vec![[0f64; 8]; if rigid { velocity_frames } else { 0 }], Scratch::new(n));
        let mut at = 0;
        for i in block {
            let m = rows.len(i);
            let out = &mut out[at..at + m];
            at += m;
            let (pos, ang, mean, acc) = (&mut s.pos[..m], &mut s.ang[..m], &mut s.mean[..m], &mut s.acc[..m]);
            let (ok, count) = (&mut s.ok[..m], &mut s.count[..m]);
            for (v, &o) in mean.iter_mut().zip(out.iter()) {
                *v = if rigid { o as f32 } else { 0.0 };
            }
            acc.fill(0.0);
            count.fill(0.0);
            for (t, &inlier) in self.inlier.iter().enumerate() {
                if !(rigid || inlier) {
                    continue;
                }
                rows.terms(i, t, mean, pos, ang, ok);
                if rigid {
                    sums[t][DEVIATION] += sum(pos) as f64;
                    sums[t][DEVIATION + 1] += dot(pos, pos) as f64;
                }
                if !inlier {
                    continue;
                }
                let (pos, ang, ok) = (&pos[..m], &ang[..m], &ok[..m]);
                let (acc, count) = (&mut acc[..m], &mut count[..m]);
                let (wp, wa) = (self.wp, self.wa);
                match self.composite {
                    Composite::Rigid | Composite::Product => (0..m).for_each(|j| acc[j] += pos[j] * ang[j]),
                    Composite::Sum => (0..m).for_each(|j| acc[j] += (pos[j] * wp + ang[j] * wa) * ok[j]),
                    Composite::Position => (0..m).for_each(|j| acc[j] += pos[j]),
                }
                (0..m).for_each(|j| count[j] += ok[j]);
            }
            for ((o, &c), &count) in out.iter_mut().zip(acc.iter()).zip(count.iter()) {
                *o = if rigid {
                    f64::from_bits((u64::from(c.to_bits()) << 32) | u64::from(count.to_bits()))
                } else {
                    finish(c, count, self.k)
                };
            }
        }
        sums
    }
}

/// The rigid variant's entry after the second pass, kept as its sum and count: its distance,
/// the mean scaled by `k`.
fn unpack(entry: f64, k: f64) -> f64 {
    let bits = entry.to_bits();
    finish(f32::from_bits((bits >> 32) as u32), f32::from_bits(bits as u32), k)
}

/// The distance of a pair from its composite's sum `c` over `count` frames, scaled by `k`; NaN
/// for a pair never tracked together.
fn finish(c: f32, count: f32, k: f64) -> f64 {
    if count > 0.0 { c as f64 * (k * (1.0 / count as f64)) } else { f64::NAN }
}

/// Rows of the condensed matrix summed together before their sums are added up, and a task of
/// each pass.
const SUM_BLOCK: usize = 32;

#[cfg(test)]
#[path = "distance_tests.rs"]
mod tests;
