//! The per-pixel Gaussian background model and the chi-square threshold it is tested with.

use crate::error::{Error, Result};
use crate::footage::Clip;
use crate::numeric;

/// An independent Gaussian per pixel and channel, as mean and reciprocal deviation.
#[derive(Debug, Clone, PartialEq)]
pub struct BackgroundModel {
    pub width: usize,
    pub height: usize,
    /// Interleaved RGB means.
    pub mean: Vec<f32>,
    /// Interleaved RGB reciprocal standard deviations (the deviation floored first).
    pub inv_sigma: Vec<f32>,
}

/// Fits the model to a clip of the background alone: the mean and standard deviation of each
/// pixel's channels over its frames (Welford's running update, in f64), the deviation floored at
/// `min_sigma`.
pub fn fit_background(background: &Clip, min_sigma: f32) -> Result<BackgroundModel> {
    let info = background.info();
    let n = 3 * info.width * info.height;
    let (mut mean, mut m2) = (vec![0f64; n], vec![0f64; n]);
    let mut count = 0usize;
    for frame in background.frames()? {
        let frame = frame?;
        count += 1;
        let k = count as f64;
        for ((m, s), &x) in mean.iter_mut().zip(m2.iter_mut()).zip(&frame.rgb) {
            let x = x as f64;
            let delta = x - *m;
            *m += delta / k;
            *s += delta * (x - *m);
        }
    }
    if count < 2 {
        return Err(Error::option(
            "background",
            format!("the background clip has {count} frame(s); at least 2 are needed to measure its noise"),
        ));
    }
    let inv_sigma = m2.iter().map(|&s| 1.0 / ((s / (count - 1) as f64).sqrt() as f32).max(min_sigma)).collect();
    Ok(BackgroundModel {
        width: info.width,
        height: info.height,
        mean: mean.into_iter().map(|m| m as f32).collect(),
        inv_sigma,
    })
}

/// The most frames the median fallback keeps in memory at once.
const MEDIAN_SAMPLES: usize = 31;

/// Estimates the model from the plant clip itself: each pixel's mean is its temporal median over
/// up to 31 evenly spaced frames; the deviation is one per channel for the whole picture, the
/// median over pixels of each pixel's median absolute deviation (scaled to a Gaussian's sigma),
/// because a pixel the plant crosses would otherwise get a deviation that hides the plant.
pub fn fit_median_background(clip: &Clip, min_sigma: f32) -> Result<BackgroundModel> {
    let info = clip.info();
    let step = info.frame_count.div_ceil(MEDIAN_SAMPLES).max(1);
    let samples: Vec<Vec<f32>> = clip.frames()?.step_by(step).map(|f| f.map(|f| f.rgb)).collect::<Result<_>>()?;
    if samples.len() < 3 {
        return Err(Error::option(
            "background",
            format!("the clip has {} frame(s); the median background needs at least 3", info.frame_count),
        ));
    }
    let n = 3 * info.width * info.height;
    let mut mean = vec![0f32; n];
    let mut mad = vec![0f32; n];
    let mut column = Vec::with_capacity(samples.len());
    for i in 0..n {
        column.clear();
        column.extend(samples.iter().map(|s| s[i]));
        let med = median(&mut column);
        mean[i] = med;
        for v in column.iter_mut() {
            *v = (*v - med).abs();
        }
        mad[i] = median(&mut column);
    }
    let sigma: Vec<f32> = (0..3)
        .map(|c| {
            let mut channel: Vec<f32> = mad.iter().skip(c).step_by(3).copied().collect();
            (1.4826 * median(&mut channel)).max(min_sigma)
        })
        .collect();
    let inv_sigma = (0..n).map(|i| 1.0 / sigma[i % 3]).collect();
    Ok(BackgroundModel { width: info.width, height: info.height, mean, inv_sigma })
}

/// The upper median of a column the caller has filled (at least 3 samples, or one value per
/// pixel).
pub(super) fn median(values: &mut [f32]) -> f32 {
    numeric::median(values, f32::total_cmp).expect("a column of samples is never empty")
}

/// The chi-square distribution function with 1 or 3 degrees of freedom.
fn chi_square_cdf(dof: u32, x: f64) -> f64 {
    let r = (x / 2.0).sqrt();
    match dof {
        1 => libm::erf(r),
        3 => libm::erf(r) - (2.0 * x / std::f64::consts::PI).sqrt() * (-x / 2.0).exp(),
        _ => unreachable!("only 1 and 3 degrees of freedom are used"),
    }
}

/// The `p` quantile of the chi-square distribution with `dof` (1 or 3) degrees of freedom.
pub fn chi_square_quantile(dof: u32, p: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while chi_square_cdf(dof, hi) < p {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi_square_cdf(dof, mid) < p { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi_square_quantiles_match_tables() {
        assert!((chi_square_quantile(1, 0.95) - 3.841459).abs() < 1e-5);
        assert!((chi_square_quantile(3, 0.95) - 7.814728).abs() < 1e-5);
        assert!((chi_square_quantile(3, 0.99) - 11.344867).abs() < 1e-5);
    }
}
