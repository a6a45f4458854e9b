//! The composite distance's two passes over the condensed matrix (see [`super::distance`], which
//! re-exports [`Paths`] and [`Composite`]):
//! rows of features read a block at a time, the first pass's per-frame sums and the rigid
//! variant's mean distances, the second's composite over the inlier frames, each block compiled
//! for the widest vector instructions the processor has.

use crate::numeric::dot;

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

/// The angle between two directions, `[0, pi]`; pi/2 where either is still (NaN).
#[inline(always)]
pub fn angle_between(a: f32, b: f32) -> f32 {
    let d = (a - b).abs();
    let d = d.min(std::f32::consts::TAU - d);
    if d.is_nan() { std::f32::consts::FRAC_PI_2 } else { d }
}

/// The features' paths, directions and tracking, which both passes read a row at a time.
pub(super) struct Rows<'a> {
    pub(super) paths: &'a Paths,
    pub(super) dirs: &'a [Vec<f32>],
    pub(super) tracked: &'a [Vec<f32>],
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
pub(super) fn distance(xi: f32, yi: f32, xj: f32, yj: f32) -> f32 {
    ((xi - xj) * (xi - xj) + (yi - yj) * (yi - yj)).sqrt()
}

/// Adds the distance `d` to `sum` and 1 to `count` where it was tracked (not NaN), without
/// a branch.
#[inline(always)]
pub(super) fn add_tracked(d: f32, sum: &mut f32, count: &mut f32) {
    // NaN where either is not tracked; otherwise not negative.
    *sum += d.max(0.0);
    *count += f32::from(u8::from(!d.is_nan()));
}

/// Per-task buffers, one feature count long.
pub(super) struct Scratch {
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
pub(super) fn blocks_of(condensed: &mut [f64], n: usize) -> Vec<(std::ops::Range<usize>, &mut [f64])> {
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
pub(super) fn sum(a: &[f32]) -> f32 {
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
pub(super) fn add_blocks(blocks: Vec<Vec<[f64; 8]>>, velocity_frames: usize) -> Vec<[f64; 8]> {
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
pub(super) const DEVIATION: usize = 5;
pub(super) const PAIRS: usize = 7;

/// The first pass over the rows `block` of the condensed matrix (their entries `out`): each
/// velocity frame's sums over their pairs and, for the `rigid` variant, each pair's mean
/// distance over the frames both features are tracked in, into `out`.
#[inline(always)]
pub(super) fn first_pass(rows: &Rows, block: std::ops::Range<usize>, out: &mut [f64], rigid: bool) -> Vec<[f64; 8]> {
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
pub(super) struct Second<'a> {
    pub(super) composite: Composite,
    pub(super) inlier: &'a [bool],
    pub(super) wp: f32,
    pub(super) wa: f32,
    pub(super) k: f64,
}

impl Second<'_> {
    /// The second pass over the rows `block` (their entries `out`, which hold the rigid
    /// variant's mean distances): each pair's composite over the inlier frames into `out`; for
    /// the rigid variant, whose position scale is known only after this pass, its sum and
    /// count bit for bit (see [`unpack`]), and each velocity frame's sums of its position
    /// term.
    #[inline(always)]
    pub(super) fn pass(&self, rows: &Rows, block: std::ops::Range<usize>, out: &mut [f64]) -> Vec<[f64; 8]> {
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
pub(super) fn unpack(entry: f64, k: f64) -> f64 {
    let bits = entry.to_bits();
    finish(f32::from_bits((bits >> 32) as u32), f32::from_bits(bits as u32), k)
}

/// The distance of a pair from its composite's sum `c` over `count` frames, scaled by `k`; NaN
/// for a pair never tracked together.
pub(super) fn finish(c: f32, count: f32, k: f64) -> f64 {
    if count > 0.0 { c as f64 * (k * (1.0 / count as f64)) } else { f64::NAN }
}

/// Rows of the condensed matrix summed together before their sums are added up, and a task of
/// each pass.
pub(super) const SUM_BLOCK: usize = 32;
