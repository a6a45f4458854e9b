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
//! The bare trunk neither moves nor need be green: it is found as the still, thin structure
//! that carries the moving crown to the ground ([`find_trunk`]). From under the crown's lowest
//! moving rows, a bar of the median image (two edges [`TRUNK_MIN_HALF`] to [`TRUNK_MAX_HALF`]
//! pixels either side of its centre, apart from the bar's mean by the same sign, the weaker by
//! twice the bar's own mean deviation and [`TRUNK_CONTRAST`] sigmas of the median's noise) is
//! followed down row by row, its centre moving at most a pixel a row, across short stretches
//! where it fades; where it ends is the trunk's foot. Found over at least [`TRUNK_MIN_ROWS`]
//! rows, the bar is plant in every frame (added after the mask's cleaning, which would open a
//! thin trunk away), and the plant's base, its lowest point, is the foot.
//!
//! In: the clip. Out: a [`Segmentation`], whose [`Segmentation::classify`] makes each frame's
//! mask.

use crate::colour::luma;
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
pub const MOVING_SHARE: f64 = 1.0 / 3.0;
/// The trunk's half-width range, pixels, from its centre to the edge pixels beside it.
pub const TRUNK_MIN_HALF: usize = 1;
pub const TRUNK_MAX_HALF: usize = 6;
/// How many sigmas of the median image's noise the trunk's weaker edge stands out by.
pub const TRUNK_CONTRAST: f32 = 6.0;
/// The fewest rows a trunk is followed over to count.
pub const TRUNK_MIN_ROWS: usize = 6;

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
    /// Per pixel, whether it is on the bare trunk under the crown ([`find_trunk`]).
    pub trunk: Vec<bool>,
}

fn excess_green(p: &[f32]) -> f32 {
    2.0 * p[1] - p[0] - p[2]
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
        lum.push(frame.rgb.chunks_exact(3).map(luma).collect());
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
    let trunk = crate::profile::stage("trunk", || {
        find_trunk(&median_luminance, &moving, width, height, noise_sigma, lum.len())
    });
    Ok(Segmentation { width, height, green_threshold, noise_sigma, moving, median_luminance, near_motion, trunk })
}

/// The bare trunk's pixels in the clip's median luminance `median` (`width` x `height`, the
/// median of `frames` frames whose noise is `noise_sigma`): the still bar followed down from
/// under the lowest rows of the crown's motion (`moving`) to where it ends, as the module's doc
/// says; none where no such bar is found.
pub fn find_trunk(
    median: &[f32],
    moving: &[bool],
    width: usize,
    height: usize,
    noise_sigma: f32,
    frames: usize,
) -> Vec<bool> {
    let mut trunk = vec![false; width * height];
    let at = |x: usize, y: usize| median[y * width + x];
    // The crown: the largest piece of motion, its leaves joined across a few pixels (a moving
    // shadow on the ground is a piece of its own).
    let motion: Vec<u8> = moving.iter().map(|&m| if m { PLANT } else { 0 }).collect();
    let joined = crate::mask::dilate(&motion, width, height, 2);
    let (labels, sizes) = crate::mask::pieces(&joined, width, height);
    let Some(largest) = (1..sizes.len()).max_by_key(|&l| sizes[l]) else { return trunk };
    let crown: Vec<bool> = labels.iter().zip(moving).map(|(&l, &m)| m && l as usize == largest).collect();
    let row_moving = |y: usize| crown[y * width..(y + 1) * width].iter().filter(|&&m| m).count();
    let widest = (0..height).map(row_moving).max().unwrap_or(0);
    if widest < 3 {
        return trunk;
    }
    // The crown's bottom: the lowest row still holding a twentieth of its widest row's motion.
    let least = (widest / 20).max(3);
    let Some(bottom) = (0..height).rev().find(|&y| row_moving(y) >= least) else { return trunk };
    // Where the crown's lowest rows move, the trunk may leave it.
    let band = bottom.saturating_sub(height / 10)..=bottom;
    let columns: Vec<usize> = band
        .clone()
        .flat_map(|y| (0..width).map(move |x| (x, y)))
        .filter(|&(x, y)| crown[y * width + x])
        .map(|(x, _)| x)
        .collect();
    let (Some(&left), Some(&right)) = (columns.iter().min(), columns.iter().max()) else { return trunk };
    // A bar at centre x, row y, half-width h: both edge pixels apart from the bar's mean by the
    // same sign, the weaker edge's contrast at least twice the bar's own mean deviation.
    let bar = |x: usize, y: usize, h: usize| -> Option<f32> {
        if x < h + 1 || x + h + 1 >= width {
            return None;
        }
        let inside: Vec<f32> = (x + 1 - h..x + h).map(|u| at(u, y)).collect();
        let mean = inside.iter().sum::<f32>() / inside.len() as f32;
        let deviation = inside.iter().map(|v| (v - mean).abs()).sum::<f32>() / inside.len() as f32;
        let (l, r) = (at(x - h - 1, y) - mean, at(x + h + 1, y) - mean);
        let weaker = l.abs().min(r.abs());
        (l.signum() == r.signum() && weaker >= 2.0 * deviation).then_some(weaker)
    };
    let strength = |x: usize, y: usize| -> (f32, usize) {
        (TRUNK_MIN_HALF..=TRUNK_MAX_HALF)
            .filter_map(|h| bar(x, y, h).map(|s| (s, h)))
            .fold((f32::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a })
    };
    // The median of n frames' noise has about 1.25 sigma / sqrt(n).
    let needed = TRUNK_CONTRAST * noise_sigma * 1.25 / (frames as f32).sqrt();
    // The first row below the crown: the strongest bar among the crown's lowest columns.
    let start = bottom + 1;
    if start >= height {
        return trunk;
    }
    let (mut x, mut best) = (0, f32::NEG_INFINITY);
    for c in left..=right {
        let (s, _) = strength(c, start);
        if s > best {
            (x, best) = (c, s);
        }
    }
    if best < needed {
        return trunk;
    }
    let mut rows: Vec<(usize, usize, usize)> = Vec::new();
    let mut misses = 0;
    for y in start..height {
        let candidates = x.saturating_sub(1)..=(x + 1).min(width - 1);
        let (c, (s, h)) = candidates
            .map(|c| (c, strength(c, y)))
            .fold((x, (f32::NEG_INFINITY, 0)), |a, b| if b.1.0 > a.1.0 { b } else { a });
        if s >= needed {
            rows.push((y, c, h));
            x = c;
            misses = 0;
        } else {
            misses += 1;
            if misses > (height / 30).max(2) {
                break;
            }
        }
    }
    if rows.len() < TRUNK_MIN_ROWS {
        return trunk;
    }
    for &(y, c, h) in &rows {
        for u in c + 1 - h..c + h {
            trunk[y * width + u] = true;
        }
    }
    trunk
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
                let moved_in = self.moving[i] && (luma(p) - self.median_luminance[i]).abs() > apart;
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

    /// A 60 x 80 median image: grey ground, a dark bar 5 px wide at x = 30 from row 41 to
    /// `foot`, and a crown of motion over rows 10 to 40, 20 to 40 wide.
    fn scene(foot: usize, bar_x: usize) -> (Vec<f32>, Vec<bool>, usize, usize) {
        let (w, h) = (60, 80);
        let mut median = vec![0.5f32; w * h];
        let mut moving = vec![false; w * h];
        for y in 0..h {
            for x in 0..w {
                // A little texture, as the ground has.
                median[y * w + x] += 0.004 * (((x * 7 + y * 13) % 5) as f32 - 2.0);
                if (10..=40).contains(&y) && (20..=40).contains(&x) {
                    moving[y * w + x] = true;
                }
                if (41..=foot).contains(&y) && x.abs_diff(bar_x) <= 2 {
                    median[y * w + x] = 0.3;
                }
            }
        }
        (median, moving, w, h)
    }

    #[test]
    fn the_bare_trunk_under_the_crown_is_followed_to_its_foot() {
        let (median, moving, w, h) = scene(70, 30);
        let trunk = find_trunk(&median, &moving, w, h, 0.01, 31);
        let rows: Vec<usize> = (0..h).filter(|&y| (0..w).any(|x| trunk[y * w + x])).collect();
        assert_eq!((rows.first(), rows.last()), (Some(&41), Some(&70)), "{rows:?}");
        // Only the bar's own pixels.
        assert!((0..w * h).all(|i| !trunk[i] || ((i % w).abs_diff(30) <= 2 && (41..=70).contains(&(i / w)))));
    }

    #[test]
    fn no_bar_or_one_away_from_the_crown_is_no_trunk() {
        let (median, moving, w, h) = scene(40, 30);
        assert!(find_trunk(&median, &moving, w, h, 0.01, 31).iter().all(|&t| !t));
        // A post beside the plant, not under its crown.
        let (median, moving, w, h) = scene(70, 52);
        assert!(find_trunk(&median, &moving, w, h, 0.01, 31).iter().all(|&t| !t));
    }
}
