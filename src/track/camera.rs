//! Camera motion: a tripod shaking in the same wind moves every feature together, and that
//! motion is not the plant's. Each frame's camera motion is a 2D similarity (zoom, roll and
//! shift) from the first frame's view to that frame's, estimated robustly (RANSAC over pairs of
//! points, then least squares over the inliers) from features that stand still in the world:
//! corners off the plant, the background's. Tracks are kept as seen; the clustering, the rig
//! and the capture report use them stabilised, mapped back through the inverse of their
//! frame's camera motion.
//!
//! In: the reference features' positions per frame. Out: one [`Similarity`] per frame, and how
//! many references carried it.

pub use crate::similarity::Similarity;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The choices of the robust fit.
#[derive(Debug, Clone, Copy)]
pub struct RansacOptions {
    /// A reference within this many pixels of the model is an inlier.
    pub threshold_px: f64,
    pub iterations: usize,
    pub seed: u64,
}

impl Default for RansacOptions {
    fn default() -> Self {
        Self { threshold_px: 1.0, iterations: 200, seed: 1 }
    }
}

/// The robust similarity from `from` to `to` (paired points): the pair-sampled model with the
/// most inliers, refitted by least squares over them. Returns it with its inliers' mask;
/// `None` with fewer than 2 points.
pub fn ransac_similarity(from: &[[f64; 2]], to: &[[f64; 2]], o: &RansacOptions) -> Option<(Similarity, Vec<bool>)> {
    let n = from.len().min(to.len());
    if n < 2 {
        return None;
    }
    let inliers_of = |s: &Similarity| -> Vec<bool> {
        from[..n]
            .iter()
            .zip(&to[..n])
            .map(|(f, t)| {
                let q = s.apply(*f);
                (q[0] - t[0]).hypot(q[1] - t[1]) <= o.threshold_px
            })
            .collect()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let mut best: Option<(usize, Vec<bool>)> = None;
    for _ in 0..o.iterations {
        let i = rng.random_range(0..n);
        let j = rng.random_range(0..n);
        if i == j || (from[i][0] - from[j][0]).hypot(from[i][1] - from[j][1]) < 2.0 {
            continue;
        }
        let Some(model) = Similarity::fit(&[from[i], from[j]], &[to[i], to[j]]) else { continue };
        let inliers = inliers_of(&model);
        let count = inliers.iter().filter(|&&b| b).count();
        if best.as_ref().is_none_or(|(c, _)| count > *c) {
            best = Some((count, inliers));
        }
    }
    let (_, mut inliers) = best?;
    let fit_to = |inliers: &[bool]| {
        let (f, t): (Vec<[f64; 2]>, Vec<[f64; 2]>) = (0..n).filter(|&k| inliers[k]).map(|k| (from[k], to[k])).unzip();
        Similarity::fit(&f, &t)
    };
    // Refit on the inliers, then take the refit's own inliers once more.
    for _ in 0..2 {
        let model = fit_to(&inliers)?;
        let refit = inliers_of(&model);
        if refit.iter().filter(|&&b| b).count() < 2 {
            return Some((model, inliers));
        }
        inliers = refit;
    }
    Some((fit_to(&inliers)?, inliers))
}

/// The least references, and the least share of those present, that must agree on a frame's
/// camera motion for it to be trusted.
pub const MIN_REFERENCES: usize = 6;
pub const MIN_INLIER_SHARE: f64 = 0.5;

/// The camera motion estimated over a clip.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraMotion {
    /// Per frame, the similarity from frame 0's view to that frame's.
    pub motion: Vec<Similarity>,
    /// Frames whose references did not agree (or were too few): they hold the previous
    /// frame's motion.
    pub unreliable: usize,
    /// The median number of reference inliers per frame.
    pub median_inliers: usize,
    /// How far the agreeing references stray from the motion (the median over frames of their
    /// RMS distance from it), pixels: a camera's motion moves the static world as one, far
    /// more than this.
    pub residual_px: f64,
}

/// A reference counts as part of the static world when it agrees with its frame's camera
/// motion in at least this share of the frames it is followed in, over at least
/// [`MIN_FOLLOWED`] of the clip: swaying leaves can outvote the background in a gust, but not
/// frame after frame.
pub const MIN_AGREEMENT: f64 = 0.8;
pub const MIN_FOLLOWED: f64 = 0.5;

/// One pass of per-frame robust fits over the references `use_ref` allows: the motion per
/// frame, which references agreed at each frame, and the inlier counts.
fn fit_frames(references: &[Vec<Option<[f32; 2]>>], frames: usize, use_ref: &[bool], o: &RansacOptions) -> FramesFit {
    let mut motion = vec![Similarity::IDENTITY];
    let (mut agreed, mut counts, mut unreliable, mut residuals) = (vec![Vec::new()], Vec::new(), 0, Vec::new());
    let mut previous = Similarity::IDENTITY;
    for t in 1..frames {
        let (mut ids, mut from, mut to) = (Vec::new(), Vec::new(), Vec::new());
        for (k, r) in references.iter().enumerate().filter(|(k, _)| use_ref[*k]) {
            if let (Some(a), Some(b)) = (r[0], r.get(t).copied().flatten()) {
                ids.push(k);
                from.push([a[0] as f64, a[1] as f64]);
                to.push([b[0] as f64, b[1] as f64]);
            }
        }
        let fit = ransac_similarity(&from, &to, &RansacOptions { seed: o.seed.wrapping_add(t as u64), ..*o });
        let mut here = Vec::new();
        match fit {
            Some((s, inliers)) => {
                let count = inliers.iter().filter(|&&b| b).count();
                counts.push(count);
                if count >= MIN_REFERENCES && count as f64 >= MIN_INLIER_SHARE * from.len() as f64 {
                    previous = s;
                    here = ids.iter().zip(&inliers).filter(|(_, b)| **b).map(|(k, _)| *k).collect();
                    let sse: f64 =
                        (0..from.len()).filter(|&i| inliers[i]).map(|i| s.squared_error(from[i], to[i])).sum();
                    residuals.push((sse / count as f64).sqrt());
                } else {
                    unreliable += 1;
                }
            }
            None => {
                counts.push(0);
                unreliable += 1;
            }
        }
        motion.push(previous);
        agreed.push(here);
    }
    residuals.sort_by(f64::total_cmp);
    let residual_px = residuals.get(residuals.len() / 2).copied().unwrap_or(0.0);
    FramesFit { motion, agreed, unreliable, counts, residual_px }
}

/// What [`fit_frames`] found.
struct FramesFit {
    motion: Vec<Similarity>,
    agreed: Vec<Vec<usize>>,
    unreliable: usize,
    counts: Vec<usize>,
    /// The median over frames of the agreeing references' RMS distance from the motion.
    residual_px: f64,
}

/// Estimates each frame's camera motion from `references`, each a reference feature's positions
/// per frame (`None` once lost): frame 0's positions against each frame's. A first pass finds
/// which references agree with their frame's motion frame after frame (the static world, see
/// [`MIN_AGREEMENT`]); the second fits every frame to those alone. With fewer than
/// [`MIN_REFERENCES`] of them, there is no estimate.
pub fn estimate(references: &[Vec<Option<[f32; 2]>>], frames: usize, o: &RansacOptions) -> Option<CameraMotion> {
    let all = vec![true; references.len()];
    let first = fit_frames(references, frames, &all, o);
    let mut agreements = vec![0usize; references.len()];
    for k in first.agreed.iter().flatten() {
        agreements[*k] += 1;
    }
    let steady: Vec<bool> = references
        .iter()
        .zip(&agreements)
        .map(|(r, &a)| {
            let followed = r.iter().skip(1).filter(|p| p.is_some()).count();
            followed as f64 >= MIN_FOLLOWED * (frames - 1) as f64 && a as f64 >= MIN_AGREEMENT * followed as f64
        })
        .collect();
    if steady.iter().filter(|&&s| s).count() < MIN_REFERENCES {
        return None;
    }
    let FramesFit { motion, unreliable, mut counts, residual_px, .. } = fit_frames(references, frames, &steady, o);
    counts.sort_unstable();
    Some(CameraMotion {
        motion,
        unreliable,
        median_inliers: counts.get(counts.len() / 2).copied().unwrap_or(0),
        residual_px,
    })
}

/// The root-mean-square displacement the camera motion gives the points `at` (frame 0
/// positions) over the frames, pixels.
pub fn rms_motion(motion: &[Similarity], at: &[[f64; 2]]) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for s in motion {
        for p in at {
            sum += s.displacement(*p).powi(2);
            n += 1;
        }
    }
    if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ransac_recovers_a_similarity_despite_outliers_and_fit_inverts() {
        let truth = Similarity { a: 1.01 * 0.02f64.cos(), b: 1.01 * 0.02f64.sin(), tx: 3.2, ty: -1.7 };
        let from: Vec<[f64; 2]> = (0..40).map(|k| [(k * 37 % 300) as f64, (k * 53 % 200) as f64]).collect();
        let mut to: Vec<[f64; 2]> = from.iter().map(|p| truth.apply(*p)).collect();
        // A third of the points move on their own, as a plant's would.
        for (k, p) in to.iter_mut().enumerate().filter(|(k, _)| k % 3 == 0) {
            p[0] += 5.0 + k as f64;
            p[1] -= 4.0;
        }
        let (s, inliers) = ransac_similarity(&from, &to, &RansacOptions::default()).unwrap();
        assert_eq!(inliers.iter().filter(|&&b| b).count(), 26);
        for p in [[0.0, 0.0], [300.0, 200.0]] {
            let (q, r) = (s.apply(p), truth.apply(p));
            assert!((q[0] - r[0]).abs() < 1e-6 && (q[1] - r[1]).abs() < 1e-6, "{s:?}");
        }
        let back = s.inverse().apply(s.apply([12.0, 34.0]));
        assert!((back[0] - 12.0).abs() < 1e-9 && (back[1] - 34.0).abs() < 1e-9);
        // Least squares on exact points is exact; one point gives a translation.
        assert!(
            (Similarity::fit(&from, &from.iter().map(|p| truth.apply(*p)).collect::<Vec<_>>()).unwrap().a - truth.a)
                .abs()
                < 1e-12
        );
        assert_eq!(
            Similarity::fit(&[[1.0, 1.0]], &[[3.0, 0.0]]).unwrap(),
            Similarity { a: 1.0, b: 0.0, tx: 2.0, ty: -1.0 }
        );
    }
}
