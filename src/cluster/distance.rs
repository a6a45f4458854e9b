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
//! Every pass goes row by row over the condensed matrix (feature i against features i + 1..),
//! one row to a task: the rigid variant's mean distances are first written into the matrix
//! itself, a first pass gathers each frame's sums, a second accumulates the inlier frames and
//! overwrites each row in place, so the matrix is the only O(n^2) memory.

use rayon::prelude::*;

use crate::error::{Error, Result, option_ref};
use crate::numeric::dot;

/// Below this motion in a frame, pixels, a feature has no direction.
pub const STILL_PX: f32 = 0.05;

/// How the terms combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Composite {
    /// The change of the pair's distance from its clip mean times the velocity angle.
    Rigid,
    /// Position times velocity angle (the paper's).
    Product,
    /// Position plus velocity angle.
    Sum,
    /// Position alone.
    Position,
    /// The rigid distance's affinity times the trajectories' self-expression and shape
    /// interaction, in a spectral embedding ([`crate::cluster::subspace`]): rigid parts turning
    /// in depth. Its distance terms and outlier frames are the rigid variant's.
    Subspace,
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

/// Per velocity frame and feature: whether the feature is tracked at both ends.
fn tracked(paths: &Paths) -> Vec<Vec<bool>> {
    let here = |t: usize, i: usize| !paths.x[t][i].is_nan() && !paths.y[t][i].is_nan();
    (0..paths.x.len() - 1).map(|t| (0..paths.x[t].len()).map(|i| here(t, i) && here(t + 1, i)).collect()).collect()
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
#[inline]
fn angle_between(a: f32, b: f32) -> f32 {
    let d = (a - b).abs();
    let d = d.min(std::f32::consts::TAU - d);
    if d.is_nan() { std::f32::consts::FRAC_PI_2 } else { d }
}

/// One row of the condensed matrix: feature `i` against features `i + 1..`.
struct Row<'a> {
    paths: &'a Paths,
    dirs: &'a [Vec<f32>],
    tracked: &'a [Vec<bool>],
    i: usize,
}

impl Row<'_> {
    fn len(&self) -> usize {
        self.paths.x[0].len() - 1 - self.i
    }

    /// Fills `pos` with the pair distances at frame `t`.
    fn distances(&self, t: usize, pos: &mut [f32]) {
        let (i, x, y) = (self.i, &self.paths.x[t], &self.paths.y[t]);
        let (xi, yi) = (x[i], y[i]);
        for ((p, &xj), &yj) in pos.iter_mut().zip(&x[i + 1..]).zip(&y[i + 1..]) {
            *p = ((xi - xj) * (xi - xj) + (yi - yj) * (yi - yj)).sqrt();
        }
    }

    /// Fills `ok` with 1 for the pairs tracked at both ends of velocity frame `t`, 0 for the
    /// others.
    fn counted(&self, t: usize, ok: &mut [f32]) {
        let (i, tracked) = (self.i, &self.tracked[t]);
        let ti = tracked[i];
        for (o, &tj) in ok.iter_mut().zip(&tracked[i + 1..]) {
            *o = if ti && tj { 1.0 } else { 0.0 };
        }
    }

    /// Fills `pos` and `ang` with the two terms at velocity frame `t`, before scaling, and `ok`
    /// with which pairs count there (the terms of the others are 0); `mean` holds the rigid
    /// variant's mean distances.
    fn terms(&self, t: usize, composite: Composite, mean: &[f32], pos: &mut [f32], ang: &mut [f32], ok: &mut [f32]) {
        self.distances(t, pos);
        if composite == Composite::Rigid {
            deviate(pos, mean);
        }
        let (i, dir) = (self.i, &self.dirs[t]);
        let di = dir[i];
        for (a, &dj) in ang.iter_mut().zip(&dir[i + 1..]) {
            *a = angle_between(di, dj);
        }
        self.counted(t, ok);
        for ((p, a), &o) in pos.iter_mut().zip(ang.iter_mut()).zip(ok.iter()) {
            if o == 0.0 {
                (*p, *a) = (0.0, 0.0);
            }
        }
    }

    /// The row's mean distances over the frames both features are tracked in, into `mean`.
    fn mean_distances(&self, pos: &mut [f32], mean: &mut [f32], count: &mut [f32]) {
        mean.fill(0.0);
        count.fill(0.0);
        for t in 0..self.paths.x.len() {
            self.distances(t, pos);
            for ((m, c), &p) in mean.iter_mut().zip(count.iter_mut()).zip(pos.iter()) {
                if !p.is_nan() {
                    *m += p;
                    *c += 1.0;
                }
            }
        }
        for (m, &c) in mean.iter_mut().zip(count.iter()) {
            *m = if c > 0.0 { *m * (1.0 / c) } else { 0.0 };
        }
    }
}

/// Turns distances into the rigid variant's position term: their deviation from `mean`.
fn deviate(pos: &mut [f32], mean: &[f32]) {
    for (p, &m) in pos.iter_mut().zip(mean) {
        *p = (*p - m).abs();
    }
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

/// Splits the condensed matrix of `n` features into its rows.
fn rows_of(condensed: &mut [f64], n: usize) -> Vec<(usize, &mut [f64])> {
    let mut rest = condensed;
    let mut rows = Vec::with_capacity(n.saturating_sub(1));
    for i in 0..n.saturating_sub(1) {
        let (row, tail) = rest.split_at_mut(n - 1 - i);
        rows.push((i, row));
        rest = tail;
    }
    rows
}

/// Sums of a slice in eight independent lanes (see [`dot`]).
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

/// Computes the composite distances of the features in `paths`, rejecting outlier frames more
/// than `rejection_sigmas` from the mean.
pub fn compute_distances(paths: &Paths, composite: Composite, rejection_sigmas: f64) -> Result<Distances> {
    // The subspace distance's terms are the rigid variant's; its embedding is made after.
    let composite = if composite == Composite::Subspace { Composite::Rigid } else { composite };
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
    let mut condensed = crate::numeric::zeroed_matrix(n * (n - 1) / 2);
    let row = |i: usize| Row { paths, dirs: &dirs, tracked: &tracked, i };
    if composite == Composite::Rigid {
        rows_of(&mut condensed, n).into_par_iter().for_each_init(
            || Scratch::new(n),
            |s, (i, out)| {
                let m = out.len();
                row(i).mean_distances(&mut s.pos[..m], &mut s.mean[..m], &mut s.count[..m]);
                for (o, &v) in out.iter_mut().zip(&s.mean[..m]) {
                    *o = v as f64;
                }
            },
        );
    }
    let sums = frame_sums(&condensed, n, &row, composite);
    let total = sums.iter().map(|s| s[7]).sum::<f64>().max(1.0);
    let moment = |k: usize| sums.iter().map(|s| s[k]).sum::<f64>() / total;
    let sigma_d = (moment(1) - moment(0).powi(2)).max(0.0).sqrt();
    let sigma_a = (moment(3) - moment(2).powi(2)).max(0.0).sqrt();
    let sigma_p = if composite == Composite::Rigid { (moment(6) - moment(5).powi(2)).max(0.0).sqrt() } else { sigma_d };
    if sigma_d <= 0.0 || sigma_p <= 0.0 {
        return Err(Error::invalid(
            "tracks",
            match composite {
                _ if sigma_d <= 0.0 => "all features are at one place: there is nothing to cluster".to_string(),
                _ => format!(
                    "every pair of features keeps its distance (the plant moves as one rigid body): try {} product",
                    option_ref("distance")
                ),
            },
        ));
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
                Composite::Rigid | Composite::Subspace | Composite::Product => s[4] / (sigma_d * sigma_a),
                Composite::Sum => s[0] / sigma_d + s[2] / sigma_a,
                Composite::Position => s[0] / sigma_d,
            };
            if s[7] > 0.0 { composite / s[7] } else { f64::NAN }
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
    let (wp, wa) = ((1.0 / sigma_p) as f32, (1.0 / sigma_a) as f32);
    rows_of(&mut condensed, n).into_par_iter().for_each_init(
        || Scratch::new(n),
        |s, (i, out)| {
            let m = out.len();
            let r = row(i);
            let (pos, ang, mean, acc) = (&mut s.pos[..m], &mut s.ang[..m], &mut s.mean[..m], &mut s.acc[..m]);
            let (ok, count) = (&mut s.ok[..m], &mut s.count[..m]);
            for (v, &o) in mean.iter_mut().zip(out.iter()) {
                *v = o as f32;
            }
            acc.fill(0.0);
            count.fill(0.0);
            for &t in &inlier_frames {
                r.terms(t, composite, mean, pos, ang, ok);
                let terms = acc.iter_mut().zip(pos.iter()).zip(ang.iter().zip(ok.iter()));
                match composite {
                    Composite::Rigid | Composite::Subspace | Composite::Product => {
                        terms.for_each(|((c, &p), (&a, _))| *c += p * a)
                    }
                    Composite::Sum => terms.for_each(|((c, &p), (&a, &o))| *c += (p * wp + a * wa) * o),
                    Composite::Position => terms.for_each(|((c, &p), _)| *c += p),
                }
                for (c, &o) in count.iter_mut().zip(ok.iter()) {
                    *c += o;
                }
            }
            let k = match composite {
                Composite::Rigid | Composite::Subspace | Composite::Product => (wp * wa) as f64,
                Composite::Sum => 1.0,
                Composite::Position => wp as f64,
            };
            for ((o, &c), &n) in out.iter_mut().zip(acc.iter()).zip(count.iter()) {
                *o = if n > 0.0 { c as f64 * (k * (1.0 / n as f64)) } else { f64::NAN };
            }
        },
    );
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

/// Per velocity frame, sums over all pairs of distance, distance^2, angle, angle^2, distance x
/// angle and, for the rigid variant (whose mean distances `condensed` holds), the deviation
/// from the mean distance and its square; all unscaled.
fn frame_sums<'a>(
    condensed: &[f64],
    n: usize,
    row: &(impl Fn(usize) -> Row<'a> + Sync),
    composite: Composite,
) -> Vec<[f64; 8]> {
    let velocity_frames = row(0).dirs.len();
    let starts: Vec<usize> = (0..n - 1)
        .scan(0, |at, i| {
            let s = *at;
            *at += n - 1 - i;
            Some(s)
        })
        .collect();
    // Rows are summed in fixed blocks, each block in row order and the blocks in order, so the
    // sums (and every figure from them) do not depend on how the threads shared the work.
    let blocks: Vec<std::ops::Range<usize>> =
        (0..n - 1).step_by(SUM_BLOCK).map(|start| start..(start + SUM_BLOCK).min(n - 1)).collect();
    let partial: Vec<Vec<[f64; 8]>> = blocks
        .into_par_iter()
        .map(|rows| {
            let (mut sums, mut s) = (vec![[0f64; 8]; velocity_frames], Scratch::new(n));
            for i in rows {
                let r = row(i);
                let m = r.len();
                let (pos, ang, mean, ok) = (&mut s.pos[..m], &mut s.ang[..m], &mut s.mean[..m], &mut s.ok[..m]);
                if composite == Composite::Rigid {
                    for (v, &o) in mean.iter_mut().zip(&condensed[starts[i]..starts[i] + m]) {
                        *v = o as f32;
                    }
                }
                for (t, acc) in sums.iter_mut().enumerate() {
                    r.terms(t, Composite::Product, mean, pos, ang, ok);
                    let v = [sum(pos), dot(pos, pos), sum(ang), dot(ang, ang), dot(pos, ang)];
                    for (a, v) in acc.iter_mut().zip(v) {
                        *a += v as f64;
                    }
                    if composite == Composite::Rigid {
                        deviate(pos, mean);
                        for (p, &o) in pos.iter_mut().zip(ok.iter()) {
                            *p *= o;
                        }
                        acc[5] += sum(pos) as f64;
                        acc[6] += dot(pos, pos) as f64;
                    }
                    acc[7] += sum(ok) as f64;
                }
            }
            sums
        })
        .collect();
    let mut total = vec![[0f64; 8]; velocity_frames];
    for block in partial {
        for (x, y) in total.iter_mut().zip(block) {
            for k in 0..8 {
                x[k] += y[k];
            }
        }
    }
    total
}

/// Rows of the condensed matrix summed together before their sums are added up.
const SUM_BLOCK: usize = 32;

#[cfg(test)]
#[path = "distance_tests.rs"]
mod tests;
