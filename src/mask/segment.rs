//! windcap's own segmentation, for footage without a clean plate: a pixel is plant where its
//! colour is vegetation or where it moves more than the clip's own noise.
//!
//! - Colour: the excess-green index `2G - R - B` of each pixel, thresholded at Otsu's level of
//!   its histogram over up to [`SAMPLES`] evenly spaced frames. The threshold is used only when
//!   it really splits two populations (the darker class's and the brighter class's means at
//!   least [`MIN_SEPARATION`] apart): a clip with no vegetation colour gets no colour term.
//! - Motion: each pixel's temporal standard deviation of luminance over the same frames,
//!   against the clip's noise level, estimated from the footage itself as the 20th percentile
//!   over pixels of their median absolute frame-to-frame difference (scaled to a Gaussian's
//!   sigma of one frame; robust while the plant moves in fewer than four pixels in five). A
//!   pixel whose deviation exceeds [`MOTION_SIGMAS`] times the noise is one the plant moves
//!   over; in a given frame it is plant where its colour stands more than [`MOTION_SIGMAS`]
//!   noise sigmas from its temporal median (what the pixel shows most of the time: the
//!   background, at the plant's swaying edge), so the mask follows the plant frame by frame
//!   rather than covering everywhere it has been.
//!
//! Still vegetation (a hedge, a tree line) looks like plant to the colour test, and is told
//! apart: vegetation colour counts only within [`REACH`] of the plant's own motion (the moving
//! pixels, each kept only with at least [`SUPPORT`] moving neighbours, so that lone noisy pixels
//! do not count), or within a vegetation-coloured region at least [`MOVING_SHARE`] of which
//! moves (a canopy swaying in places); what never moves beyond the noise is scenery, whatever
//! its colour. A moving shadow still passes the motion test (told apart by its kept
//! chromaticity, it took pale foliage moving over foliage in real footage, tree.avi, for shadow
//! too).
//!
//! In: the clip. Out: a [`Segmentation`], whose [`Segmentation::classify`] makes each frame's
//! mask.

use crate::error::{Error, Result};
use crate::footage::{Clip, Frame};
use crate::mask::PLANT;
use crate::mask::model::median;

/// The most frames the fit reads.
pub const SAMPLES: usize = 31;
/// The least distance between Otsu's two class means, in excess-green units (samples in
/// [0, 1], so the index spans [-2, 2]), for the colour term to count.
pub const MIN_SEPARATION: f32 = 0.1;
/// How many noise sigmas of temporal variation make a pixel moving.
pub const MOTION_SIGMAS: f32 = 4.0;
/// Of a moving pixel's 8 neighbours, at least this many move too for it to count as motion.
pub const SUPPORT: usize = 3;
/// How far from the plant's motion vegetation colour still counts as plant, as a share of the
/// picture's diagonal.
pub const REACH: f32 = 1.0 / 60.0;
/// The least share of a vegetation-coloured region's pixels that move for it to be plant.
pub const MOVING_SHARE: f64 = 0.01;

/// The segmentation fitted to one clip.
#[derive(Debug, Clone, PartialEq)]
pub struct Segmentation {
    pub width: usize,
    pub height: usize,
    /// The excess-green threshold above which a pixel's colour is vegetation; `None` where the
    /// clip shows no vegetation colour apart from the rest.
    pub green_threshold: Option<f32>,
    /// The clip's noise level, one frame's luminance sigma in sample units.
    pub noise_sigma: f32,
    /// Per pixel, whether it moves more than the noise over the clip.
    pub moving: Vec<bool>,
    /// Per pixel, its luminance's temporal median over the frames read.
    pub median_luminance: Vec<f32>,
    /// Per pixel, whether it lies within [`REACH`] of the plant's motion or in a moving
    /// vegetation-coloured region.
    pub near_motion: Vec<bool>,
}

fn excess_green(p: &[f32]) -> f32 {
    2.0 * p[1] - p[0] - p[2]
}

fn luminance(p: &[f32]) -> f32 {
    0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]
}

/// Otsu's threshold of `values` (in [-2, 2]) and the distance between its two class means.
fn otsu(values: &[f32]) -> (f32, f32) {
    let to_level = |v: f32| (((v + 2.0) / 4.0).clamp(0.0, 1.0) * 255.0).round() as u8;
    let width = values.len().max(1) as u32;
    let levels: Vec<u8> = values.iter().map(|&v| to_level(v)).collect();
    let image = image::GrayImage::from_raw(width, 1, levels).expect("one row of the values' length");
    // Otsu's level is the last of the lower class; the threshold is its bin's upper edge, so
    // every value quantised to it stays below.
    let level = imageproc::contrast::otsu_level(&image);
    let threshold = (level as f32 + 0.5) / 255.0 * 4.0 - 2.0;
    let mean = |keep: &dyn Fn(f32) -> bool| {
        let (sum, n) = values.iter().filter(|v| keep(**v)).fold((0f64, 0usize), |(s, n), &v| (s + v as f64, n + 1));
        if n == 0 { None } else { Some((sum / n as f64) as f32) }
    };
    let separation = match (mean(&|v| v <= threshold), mean(&|v| v > threshold)) {
        (Some(low), Some(high)) => high - low,
        _ => 0.0,
    };
    (threshold, separation)
}

/// Fits the segmentation to `clip`.
pub fn fit_segmentation(clip: &Clip) -> Result<Segmentation> {
    let info = clip.info();
    let step = info.frame_count.div_ceil(SAMPLES).max(1);
    let count = info.frame_count.div_ceil(step);
    if count < 3 {
        return Err(Error::option(
            "background",
            format!("the clip has {} frame(s); segmenting the plant by its motion needs at least 3", info.frame_count),
        ));
    }
    let pixels = info.width * info.height;
    // Streamed: each frame read keeps only its luminance; the colour histogram takes every
    // pixel of up to 4 of them, spread over the clip.
    let colour_every = count.div_ceil(4);
    let mut green = Vec::with_capacity(pixels * count.min(4));
    let mut lum: Vec<Vec<f32>> = Vec::with_capacity(count);
    for (k, frame) in clip.frames()?.step_by(step).enumerate() {
        let frame = frame?;
        if k % colour_every == 0 {
            green.extend(frame.rgb.chunks_exact(3).map(excess_green));
        }
        lum.push(frame.rgb.chunks_exact(3).map(luminance).collect());
    }
    let (threshold, separation) = otsu(&green);
    let green_threshold = (separation >= MIN_SEPARATION).then_some(threshold);
    // Where any of the colour frames shows vegetation colour.
    let mut ever_green = vec![false; pixels];
    if let Some(t) = green_threshold {
        for frame in green.chunks_exact(pixels) {
            for (g, &v) in ever_green.iter_mut().zip(frame) {
                *g |= v > t;
            }
        }
    }
    drop(green);
    let mut deviation = vec![0f32; pixels];
    let mut step_mad = vec![0f32; pixels];
    let mut median_luminance = vec![0f32; pixels];
    let mut column = Vec::with_capacity(lum.len());
    let mut steps = Vec::with_capacity(lum.len());
    for i in 0..pixels {
        column.clear();
        column.extend(lum.iter().map(|l| l[i]));
        let mean = column.iter().sum::<f32>() / column.len() as f32;
        deviation[i] = (column.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / (column.len() - 1) as f32).sqrt();
        steps.clear();
        steps.extend(column.windows(2).map(|w| (w[1] - w[0]).abs()));
        step_mad[i] = median(&mut steps);
        median_luminance[i] = median(&mut column);
    }
    // A difference of two frames' noise has sigma sqrt(2) sigma; its median absolute value is
    // 0.6745 of that.
    let mut sorted = step_mad.clone();
    sorted.sort_by(f32::total_cmp);
    let noise_sigma = (sorted[pixels / 5] / (0.6745 * std::f32::consts::SQRT_2)).max(1.0 / 1024.0);
    let (width, height) = (info.width, info.height);
    let raw: Vec<bool> = deviation.iter().map(|&d| d > MOTION_SIGMAS * noise_sigma).collect();
    let moving = supported(&raw, width, height);
    let reach = ((REACH * (width as f32).hypot(height as f32)).round() as usize).max(2);
    let motion: Vec<u8> = moving.iter().map(|&m| if m { PLANT } else { 0 }).collect();
    let dilated = crate::mask::dilate(&motion, width, height, reach);
    let moving_regions = moving_green_regions(&ever_green, &moving, width, height);
    let near_motion = dilated.iter().zip(&moving_regions).map(|(&m, &region)| m == PLANT || region).collect();
    Ok(Segmentation { width, height, green_threshold, noise_sigma, moving, median_luminance, near_motion })
}

/// The pixels of the vegetation-coloured regions (8-connected in `green`) that move: at least
/// [`MOVING_SHARE`] of their pixels, and [`SUPPORT`] or more, are `moving`. A canopy swaying in
/// places is plant throughout; a hedge that never moves is not.
fn moving_green_regions(green: &[bool], moving: &[bool], width: usize, height: usize) -> Vec<bool> {
    let raw: Vec<u8> = green.iter().map(|&g| if g { PLANT } else { 0 }).collect();
    let (labels, sizes) = crate::mask::pieces(&raw, width, height);
    let mut moved = vec![0usize; sizes.len()];
    for (&l, &m) in labels.iter().zip(moving) {
        moved[l as usize] += m as usize;
    }
    let moves = |l: usize| moved[l] >= SUPPORT && moved[l] as f64 >= MOVING_SHARE * sizes[l] as f64;
    labels.iter().map(|&l| l != 0 && moves(l as usize)).collect()
}

/// `moving` keeping only pixels with at least [`SUPPORT`] moving neighbours.
fn supported(moving: &[bool], width: usize, height: usize) -> Vec<bool> {
    (0..moving.len())
        .map(|i| {
            if !moving[i] {
                return false;
            }
            let (x, y) = ((i % width) as isize, (i / width) as isize);
            let mut n = 0;
            for dy in -1..=1isize {
                for dx in -1..=1isize {
                    let (nx, ny) = (x + dx, y + dy);
                    if (dx, dy) != (0, 0)
                        && (0..width as isize).contains(&nx)
                        && (0..height as isize).contains(&ny)
                        && moving[ny as usize * width + nx as usize]
                    {
                        n += 1;
                    }
                }
            }
            n >= SUPPORT
        })
        .collect()
}

impl Segmentation {
    /// The plant mask of `frame`: vegetation colour near the plant's motion, or, where the
    /// plant moves, a colour apart from what the pixel shows most of the time.
    pub fn classify(&self, frame: &Frame) -> Vec<u8> {
        let apart = MOTION_SIGMAS * self.noise_sigma;
        frame
            .rgb
            .chunks_exact(3)
            .enumerate()
            .map(|(i, p)| {
                let green = self.near_motion[i] && self.green_threshold.is_some_and(|t| excess_green(p) > t);
                let moved_in = self.moving[i] && (luminance(p) - self.median_luminance[i]).abs() > apart;
                if green || moved_in { PLANT } else { 0 }
            })
            .collect()
    }
}

impl Segmentation {
    /// Where `frame`'s colour alone says vegetation; `None` where the clip shows no vegetation
    /// colour apart from the rest.
    pub fn vegetation(&self, frame: &Frame) -> Option<Vec<u8>> {
        let t = self.green_threshold?;
        Some(frame.rgb.chunks_exact(3).map(|p| if excess_green(p) > t { PLANT } else { 0 }).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn otsu_splits_two_populations_and_reports_their_distance() {
        let mut values = vec![-0.05f32; 300];
        values.extend(vec![0.5f32; 100]);
        let (t, separation) = otsu(&values);
        assert!(-0.05 < t && t < 0.5, "{t}: the lower population at or below, the upper above");
        assert!((separation - 0.55).abs() < 0.02, "{separation}");
        // One population: no split worth the name.
        let (_, flat) = otsu(&[0.2f32; 50]);
        assert!(flat < MIN_SEPARATION);
    }
}
