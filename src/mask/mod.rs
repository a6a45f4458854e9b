//! Stage 2, mask: separating the plant from the background.
//!
//! In: the plant clip and either a short clip of the background alone or nothing (then the
//! background is estimated from the plant clip itself). Out: per frame an 8-bit mask (255 plant,
//! 0 background) and the frame with its background set to black.
//!
//! Each pixel's background colour is modelled as an independent Gaussian per channel
//! ([`BackgroundModel`]): mean and standard deviation over the background frames, the deviation
//! floored so that a noise-free background still works. A pixel is background when its colour
//! lies inside the `confidence` region of that Gaussian: its squared Mahalanobis distance is
//! below the chi-square quantile with 3 degrees of freedom (7.81 for 95%). Start with
//! [`run_mask`]; `model.rs` fits the Gaussians, `morphology.rs` cleans the mask.

mod model;
mod morphology;

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::footage::{self, Clip, Frame, SampleDepth};
use crate::output::{create_dir, write_json};

pub use model::{BackgroundModel, chi_square_quantile, fit_background, fit_median_background};
pub use morphology::clean_mask;

/// The mask value of plant pixels.
pub const PLANT: u8 = 255;

/// Where the background model comes from.
#[derive(Debug, Clone)]
pub enum Background {
    /// A clip of the background alone, filmed with the same camera.
    Clip(Clip),
    /// The per-pixel temporal median of the plant clip itself: a weaker fallback, wrong
    /// wherever the plant covers a pixel for more than half of the clip.
    Median,
}

/// The choices of the mask stage.
#[derive(Debug, Clone)]
pub struct MaskOptions {
    /// The probability mass of the background Gaussian counted as background.
    pub confidence: f64,
    /// The floor on each pixel's standard deviation, in sample units (1/255 is one 8-bit step).
    pub min_sigma: f32,
    /// Radius in pixels of the morphological open-then-close applied to each mask; 0 for none.
    pub clean_radius: usize,
}

impl Default for MaskOptions {
    fn default() -> Self {
        Self { confidence: 0.95, min_sigma: 0.004, clean_radius: 1 }
    }
}

/// What `windcap mask` did, written as `mask.json`.
#[derive(Debug, Clone, Serialize)]
pub struct MaskReport {
    pub width: usize,
    pub height: usize,
    pub frames: usize,
    /// `"clip"` or `"median"`.
    pub background: String,
    pub confidence: f64,
    /// The squared Mahalanobis distance above which a pixel is plant.
    pub threshold: f64,
    pub clean_radius: usize,
    /// The frame names, in order.
    pub names: Vec<String>,
    /// The share of plant pixels in each frame.
    pub foreground_fraction: Vec<f64>,
}

/// The per-pixel plant mask of `frame` under `model`: 255 where the colour's squared
/// Mahalanobis distance exceeds `threshold`, else 0.
pub fn classify(model: &BackgroundModel, frame: &Frame, threshold: f32) -> Vec<u8> {
    let w = frame.width;
    let mut mask = vec![0u8; w * frame.height];
    mask.par_chunks_mut(w)
        .zip(frame.rgb.par_chunks(3 * w))
        .zip(model.mean.par_chunks(3 * w).zip(model.inv_sigma.par_chunks(3 * w)))
        .for_each(|((out, px), (mean, inv))| {
            for (((m, p), mu), s) in
                out.iter_mut().zip(px.chunks_exact(3)).zip(mean.chunks_exact(3)).zip(inv.chunks_exact(3))
            {
                let d2 =
                    ((p[0] - mu[0]) * s[0]).powi(2) + ((p[1] - mu[1]) * s[1]).powi(2) + ((p[2] - mu[2]) * s[2]).powi(2);
                *m = if d2 > threshold { PLANT } else { 0 };
            }
        });
    mask
}

/// Where the plant stands in one frame's mask, pixels: the bottom centre of its foreground (the
/// trunk's base, for a plant standing on the ground) and its top row.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct PlantExtent {
    pub base: [f32; 2],
    pub top: f32,
}

/// The plant's extent in `mask` (`width` wide), or `None` where it holds no plant. The base is
/// the mean column of the plant pixels in the lowest 2% of the plant's height (at least 2 rows),
/// at its lowest row.
pub fn plant_extent(mask: &[u8], width: usize) -> Option<PlantExtent> {
    let row_has_plant = |y: usize| mask[y * width..(y + 1) * width].contains(&PLANT);
    let rows = mask.len() / width.max(1);
    let top = (0..rows).find(|&y| row_has_plant(y))?;
    let bottom = (0..rows).rev().find(|&y| row_has_plant(y))?;
    let band = ((bottom - top) / 50).max(1);
    let (mut sum, mut count) = (0f64, 0usize);
    for y in bottom.saturating_sub(band)..=bottom {
        for (x, &m) in mask[y * width..(y + 1) * width].iter().enumerate() {
            if m == PLANT {
                sum += x as f64;
                count += 1;
            }
        }
    }
    Some(PlantExtent { base: [(sum / count as f64) as f32, bottom as f32], top: top as f32 })
}

/// Fits the background model `background` describes for `clip`, checking it covers the clip's
/// frame size.
pub fn fit_model(clip: &Clip, background: &Background, min_sigma: f32) -> Result<BackgroundModel> {
    let model = match background {
        Background::Clip(bg) => fit_background(bg, min_sigma)?,
        Background::Median => fit_median_background(clip, min_sigma)?,
    };
    let info = clip.info();
    if (model.width, model.height) != (info.width, info.height) {
        return Err(Error::option(
            "background",
            format!(
                "the background is {}x{} but the clip is {}x{}: both must come from the same camera",
                model.width, model.height, info.width, info.height
            ),
        ));
    }
    Ok(model)
}

/// `frame`'s samples with every background pixel of `mask` set to black.
pub fn apply_mask(frame: &Frame, mask: &[u8]) -> Vec<f32> {
    frame
        .rgb
        .chunks_exact(3)
        .zip(mask)
        .flat_map(|(p, &m)| if m == PLANT { [p[0], p[1], p[2]] } else { [0.0; 3] })
        .collect()
}

/// Fits the background model, then writes `out/masks/NAME.png`, `out/masked/NAME.{png,exr}`
/// and `out/mask.json` for every frame of `clip`.
pub fn run_mask(clip: &Clip, background: &Background, options: &MaskOptions, out: &Path) -> Result<MaskReport> {
    if !(options.confidence > 0.0 && options.confidence < 1.0) {
        return Err(Error::option("confidence", format!("{} is not a probability in (0, 1)", options.confidence)));
    }
    let model = fit_model(clip, background, options.min_sigma)?;
    let info = clip.info();
    let threshold = chi_square_quantile(3, options.confidence);
    let (masks_dir, masked_dir) = (out.join("masks"), out.join("masked"));
    create_dir(&masks_dir)?;
    create_dir(&masked_dir)?;
    let foreground_fraction = footage::map_frames(clip, "mask", |frame| {
        let mut mask = classify(&model, frame, threshold as f32);
        if options.clean_radius > 0 {
            mask = clean_mask(&mask, frame.width, frame.height, options.clean_radius);
        }
        write_masked(&masked_dir, frame, &mask)?;
        let count = mask.iter().filter(|&&m| m == PLANT).count();
        footage::write_gray_png(&masks_dir.join(format!("{}.png", frame.name)), frame.width, frame.height, mask)?;
        Ok(count as f64 / (frame.width * frame.height) as f64)
    })?;
    let report = MaskReport {
        width: info.width,
        height: info.height,
        frames: foreground_fraction.len(),
        background: match background {
            Background::Clip(_) => "clip".into(),
            Background::Median => "median".into(),
        },
        confidence: options.confidence,
        threshold,
        clean_radius: options.clean_radius,
        names: clip.frame_names().to_vec(),
        foreground_fraction,
    };
    write_json(&out.join("mask.json"), &report)?;
    Ok(report)
}

fn write_masked(dir: &Path, frame: &Frame, mask: &[u8]) -> Result<()> {
    let rgb = apply_mask(frame, mask);
    let path: PathBuf = match frame.depth {
        SampleDepth::F32 => dir.join(format!("{}.exr", frame.name)),
        _ => dir.join(format!("{}.png", frame.name)),
    };
    match frame.depth {
        SampleDepth::F32 => footage::write_exr(&path, frame.width, frame.height, &rgb),
        depth => footage::write_png(&path, frame.width, frame.height, &rgb, depth),
    }
}

/// Reads one 8-bit mask (as `windcap mask` writes into `masks/`), checking it is `width` x `height`.
pub fn read_mask(path: &Path, width: usize, height: usize) -> Result<Vec<u8>> {
    let img = image::ImageReader::open(path)
        .map_err(|e| Error::io(path, "open the mask", e))?
        .decode()
        .map_err(|e| Error::invalid(path.display(), format!("cannot decode the mask: {e}")))?
        .to_luma8();
    if (img.width() as usize, img.height() as usize) != (width, height) {
        return Err(Error::invalid(
            path.display(),
            format!("the mask is {}x{} but the clip is {width}x{height}", img.width(), img.height()),
        ));
    }
    Ok(img.into_raw())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plant_extent_finds_the_base_and_top() {
        // A 7-wide mask: a trunk in column 3 from row 2 down to row 5, a crown on rows 1-2.
        let mut m = vec![0u8; 7 * 7];
        for y in 2..=5 {
            m[y * 7 + 3] = PLANT;
        }
        for x in 1..6 {
            m[7 + x] = PLANT;
        }
        let e = plant_extent(&m, 7).unwrap();
        assert_eq!(e, PlantExtent { base: [3.0, 5.0], top: 1.0 });
        assert_eq!(plant_extent(&[0u8; 49], 7), None);
    }
}
