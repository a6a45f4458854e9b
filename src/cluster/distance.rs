//! The composite motion distance between features (the paper's section 3.2), its outlier
//! frames, and its accumulation into a condensed matrix for the linkage.
//!
//! At velocity frame `t` (the step from frame t to t + 1; a clip of F frames has F - 1), two
//! features are apart by
//! - position: the Euclidean distance between their image positions at t, and
//! - velocity: the angle between their directions of motion at t, in `[0, pi]`.
//!
//! A feature moving less than [`STILL_PX`] in a frame has no direction; its velocity term with
//! any other feature is pi/2, the mean angle between unrelated directions, so stillness counts
//! as neither near nor far. Each term is divided by its own standard deviation over all pairs
//! and all frames; the composite is their product (the paper's choice), their sum, or the
//! position term alone (the paper's Figure 1 baseline).
//!
//! A frame whose mean composite over all pairs lies more than `rejection_sigmas` standard
//! deviations from the mean over frames is an outlier (calm air gives noise, a strong gust one
//! motion for all, the paper's Figure 2); the distance between two features is the mean of
//! their composite over the inlier frames. Two passes over the pairs: the first gathers each
//! frame's sums, the second accumulates the inlier frames straight into the condensed matrix,
//! the only O(n^2) memory.

use rayon::prelude::*;

use crate::error::{Error, Result};

/// Below this motion in a frame, pixels, a feature has no direction.
pub const STILL_PX: f32 = 0.05;

/// How the two terms combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Composite {
    /// Position times velocity angle (the paper's).
    Product,
    /// Position plus velocity angle.
    Sum,
    /// Position alone.
    Position,
}

/// The features' complete tracks, frame-major: `x[t][i]`, `y[t][i]`.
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

/// Per feature and velocity frame: the direction of motion, or NaN where the feature is still.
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
    let d = if d > std::f32::consts::PI { std::f32::consts::TAU - d } else { d };
    if d.is_nan() { std::f32::consts::FRAC_PI_2 } else { d }
}

/// Per velocity frame: sums over pairs of position, position^2, angle, angle^2, their product.
fn frame_sums(paths: &Paths, dirs: &[Vec<f32>]) -> Vec<[f64; 5]> {
    dirs.par_iter()
        .enumerate()
        .map(|(t, dir)| {
            let (x, y) = (&paths.x[t], &paths.y[t]);
            let n = x.len();
            let mut s = [0f64; 5];
            for i in 0..n {
                let mut row = [0f32; 5];
                for j in i + 1..n {
                    let p = ((x[i] - x[j]).powi(2) + (y[i] - y[j]).powi(2)).sqrt();
                    let a = angle_between(dir[i], dir[j]);
                    row[0] += p;
                    row[1] += p * p;
                    row[2] += a;
                    row[3] += a * a;
                    row[4] += p * a;
                }
                for (acc, v) in s.iter_mut().zip(row) {
                    *acc += v as f64;
                }
            }
            s
        })
        .collect()
}

/// Computes the composite distances of the features in `paths`, rejecting outlier frames more
/// than `rejection_sigmas` from the mean.
pub fn compute_distances(paths: &Paths, composite: Composite, rejection_sigmas: f64) -> Result<Distances> {
    let frames = paths.x.len();
    let n = paths.x.first().map_or(0, Vec::len);
    if n < 3 {
        return Err(Error::invalid("tracks", format!("{n} complete feature(s); clustering needs at least 3")));
    }
    if frames < 2 {
        return Err(Error::invalid("tracks", format!("{frames} frame(s); motion needs at least 2")));
    }
    let dirs = directions(paths);
    let sums = frame_sums(paths, &dirs);
    let pairs = (n * (n - 1) / 2) as f64;
    let total = pairs * sums.len() as f64;
    let moment = |k: usize| sums.iter().map(|s| s[k]).sum::<f64>() / total;
    let sigma_p = (moment(1) - moment(0).powi(2)).max(0.0).sqrt();
    let sigma_a = (moment(3) - moment(2).powi(2)).max(0.0).sqrt();
    if sigma_p <= 0.0 {
        return Err(Error::invalid("tracks", "all features are at one place: there is nothing to cluster"));
    }
    let moving = dirs.iter().flatten().any(|d| !d.is_nan());
    if composite != Composite::Position && (!moving || sigma_a <= 1e-9) {
        return Err(Error::invalid(
            "tracks",
            "the features do not move (or all move alike): the motion distance needs motion; try --distance position",
        ));
    }
    let frame_means: Vec<f64> = sums
        .iter()
        .map(|s| match composite {
            Composite::Product => s[4] / (sigma_p * sigma_a),
            Composite::Sum => s[0] / sigma_p + s[2] / sigma_a,
            Composite::Position => s[0] / sigma_p,
        } / pairs)
        .collect();
    let mean = frame_means.iter().sum::<f64>() / frame_means.len() as f64;
    let spread = (frame_means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / frame_means.len() as f64).sqrt();
    let (inlier_frames, rejected_frames): (Vec<usize>, Vec<usize>) =
        (0..frame_means.len()).partition(|&t| (frame_means[t] - mean).abs() <= rejection_sigmas * spread);
    if inlier_frames.is_empty() {
        return Err(Error::invalid("--reject-sigmas", format!("{rejection_sigmas} rejects every frame")));
    }
    let condensed = accumulate(paths, &dirs, &inlier_frames, composite, sigma_p, sigma_a);
    Ok(Distances {
        condensed,
        frame_means,
        inlier_frames,
        rejected_frames,
        sigma_position_px: sigma_p,
        sigma_angle_rad: sigma_a,
    })
}

/// The mean composite over `frames` of every pair, straight into the condensed matrix; each
/// thread fills whole rows.
fn accumulate(
    paths: &Paths,
    dirs: &[Vec<f32>],
    frames: &[usize],
    composite: Composite,
    sigma_p: f64,
    sigma_a: f64,
) -> Vec<f64> {
    let n = paths.x[0].len();
    let mut condensed = vec![0f64; n * (n - 1) / 2];
    let rows: Vec<(usize, &mut [f64])> = {
        let mut rest = condensed.as_mut_slice();
        let mut rows = Vec::with_capacity(n - 1);
        for i in 0..n - 1 {
            let (row, tail) = rest.split_at_mut(n - 1 - i);
            rows.push((i, row));
            rest = tail;
        }
        rows
    };
    let (wp, wa) = ((1.0 / sigma_p) as f32, (1.0 / sigma_a) as f32);
    let scale = 1.0 / frames.len() as f64;
    rows.into_par_iter().for_each_init(
        || vec![0f32; n],
        |acc, (i, row)| {
            let acc = &mut acc[..row.len()];
            acc.fill(0.0);
            for &t in frames {
                let (x, y, dir) = (&paths.x[t][i + 1..], &paths.y[t][i + 1..], &dirs[t][i + 1..]);
                let (xi, yi, di) = (paths.x[t][i], paths.y[t][i], dirs[t][i]);
                for (((a, &xj), &yj), &dj) in acc.iter_mut().zip(x).zip(y).zip(dir) {
                    let p = ((xi - xj).powi(2) + (yi - yj).powi(2)).sqrt() * wp;
                    *a += match composite {
                        Composite::Product => p * angle_between(di, dj) * wa,
                        Composite::Sum => p + angle_between(di, dj) * wa,
                        Composite::Position => p,
                    };
                }
            }
            for (r, a) in row.iter_mut().zip(acc.iter()) {
                *r = *a as f64 * scale;
            }
        },
    );
    condensed
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three features: 0 and 1 side by side moving right, 2 beside them moving up.
    fn paths() -> Paths {
        let mut x = Vec::new();
        let mut y = Vec::new();
        for t in 0..6 {
            let s = t as f32;
            x.push(vec![s, s + 3.0, 6.0]);
            y.push(vec![0.0, 0.0, -s]);
        }
        Paths { x, y }
    }

    #[test]
    fn angles_wrap_and_still_features_count_as_unrelated() {
        assert!((angle_between(3.0, -3.0) - (std::f32::consts::TAU - 6.0)).abs() < 1e-6);
        assert_eq!(angle_between(f32::NAN, 1.0), std::f32::consts::FRAC_PI_2);
        assert_eq!(angle_between(0.5, 0.5), 0.0);
    }

    #[test]
    fn motion_separates_what_position_cannot() {
        let p = paths();
        let d = compute_distances(&p, Composite::Product, 10.0).unwrap();
        // Pairs (0,1), (0,2), (1,2): 0 and 1 move alike, so their product is 0.
        assert_eq!(d.condensed[0], 0.0);
        assert!(d.condensed[1] > 0.0 && d.condensed[2] > 0.0);
        assert_eq!(d.inlier_frames.len(), 5);
        let position = compute_distances(&p, Composite::Position, 10.0).unwrap();
        assert!(position.condensed[0] > 0.0);
    }

    #[test]
    fn matches_a_direct_computation() {
        let p = paths();
        let d = compute_distances(&p, Composite::Sum, 10.0).unwrap();
        let dirs = directions(&p);
        let (i, j) = (1, 2);
        let mut expect = 0.0;
        for ((x, y), dir) in p.x.iter().zip(&p.y).zip(&dirs) {
            let pos = ((x[i] - x[j]).powi(2) + (y[i] - y[j]).powi(2)).sqrt() as f64;
            expect += pos / d.sigma_position_px + angle_between(dir[i], dir[j]) as f64 / d.sigma_angle_rad;
        }
        assert!((d.condensed[2] - expect / 5.0).abs() < 1e-5 * expect, "{} vs {}", d.condensed[2], expect / 5.0);
    }

    #[test]
    fn no_motion_and_too_few_features_are_errors() {
        let still = Paths { x: vec![vec![0.0, 1.0, 2.0]; 4], y: vec![vec![0.0; 3]; 4] };
        assert!(compute_distances(&still, Composite::Product, 2.0).unwrap_err().to_string().contains("do not move"));
        assert!(compute_distances(&still, Composite::Position, 2.0).is_ok());
        let two = Paths { x: vec![vec![0.0, 1.0]; 4], y: vec![vec![0.0; 2]; 4] };
        assert!(compute_distances(&two, Composite::Product, 2.0).unwrap_err().to_string().contains("at least 3"));
    }
}
