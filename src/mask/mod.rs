//! Stage 2, mask: separating the plant from the background.
//!
//! In: the plant clip and what separates it ([`Background`]): a short clip of the background
//! alone, the clip's own temporal median, the user's matte, or nothing (windcap segments the
//! plant itself). Out: per frame an 8-bit mask (255 plant, 0 background) and the frame with its
//! background set to black. Start with [`Masker::fit`], which every stage that masks uses, and
//! [`run_mask`].
//!
//! With a background, each pixel's background colour is modelled as an independent Gaussian
//! per channel ([`BackgroundModel`], `model.rs`): mean and standard deviation over the
//! background frames, the deviation floored so that a noise-free background still works. A
//! pixel is background when its colour lies inside the `confidence` region of that Gaussian: its
//! squared Mahalanobis distance is below the chi-square quantile with 3 degrees of freedom (7.81
//! for 95%). Without one, `segment.rs` combines vegetation colour and motion; a matte is taken
//! as it is (white plant). `morphology.rs` cleans every mask.

mod model;
mod morphology;
pub mod segment;

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::footage::{self, Clip, Frame, SampleDepth};
use crate::output::{create_dir, write_json};

pub use model::{BackgroundModel, chi_square_quantile, fit_background, fit_median_background};
pub use morphology::{clean_mask, dilate, pieces};

/// The mask value of plant pixels.
pub const PLANT: u8 = 255;

/// What separates the plant from the rest of the picture.
#[derive(Debug, Clone)]
pub enum Background {
    /// A clip of the background alone, filmed with the same camera.
    Clip(Clip),
    /// The per-pixel temporal median of the plant clip itself: a weaker fallback, wrong
    /// wherever the plant covers a pixel for more than half of the clip.
    Median,
    /// The user's matte: one still for every frame, or a sequence of as many frames as the
    /// clip; white (luminance at least one half) is plant, the compositing convention.
    Matte(Clip),
    /// No clean plate: windcap segments the plant by vegetation colour and motion.
    Segment,
}

impl Background {
    /// The name `mask.json` records.
    pub fn name(&self) -> &'static str {
        match self {
            Background::Clip(_) => "clip",
            Background::Median => "median",
            Background::Matte(_) => "matte",
            Background::Segment => "segment",
        }
    }
}

/// How each frame's mask is made, fitted once per clip.
#[derive(Debug, Clone)]
pub enum Masker {
    /// A Gaussian background model and its squared Mahalanobis threshold.
    Gaussian {
        model: BackgroundModel,
        threshold: f64,
    },
    Segment(segment::Segmentation),
    /// A matte sequence, read frame by frame.
    MatteSequence(Clip),
    /// A still matte, read once.
    MatteStill(Vec<u8>),
}

/// The plant mask of a matte frame: white (luminance at least one half) is plant.
fn matte_mask(matte: &Frame) -> Vec<u8> {
    matte.rgb.chunks_exact(3).map(|p| if p[0] + p[1] + p[2] >= 1.5 { PLANT } else { 0 }).collect()
}

impl Masker {
    /// Fits the masker `background` describes to `clip`, checking it covers the clip's frames.
    pub fn fit(clip: &Clip, background: &Background, options: &MaskOptions) -> Result<Masker> {
        if !(options.confidence > 0.0 && options.confidence < 1.0) {
            return Err(Error::option("confidence", format!("{} is not a probability in (0, 1)", options.confidence)));
        }
        let info = clip.info();
        let same_size = |w: usize, h: usize, what: &str| {
            if (w, h) == (info.width, info.height) {
                return Ok(());
            }
            Err(Error::option(
                if what == "matte" { "matte" } else { "background" },
                format!(
                    "the {what} is {w}x{h} but the clip is {}x{}: both must come from the same camera",
                    info.width, info.height
                ),
            ))
        };
        match background {
            Background::Clip(_) | Background::Median => {
                let model = match background {
                    Background::Clip(bg) => fit_background(bg, options.min_sigma)?,
                    _ => fit_median_background(clip, options.min_sigma)?,
                };
                same_size(model.width, model.height, "background")?;
                let threshold = chi_square_quantile(3, options.confidence);
                Ok(Masker::Gaussian { model, threshold })
            }
            Background::Segment => Ok(Masker::Segment(segment::fit_segmentation(clip)?)),
            Background::Matte(matte) => {
                let m = matte.info();
                same_size(m.width, m.height, "matte")?;
                if m.frame_count != 1 && m.frame_count != info.frame_count {
                    return Err(Error::option(
                        "matte",
                        format!(
                            "the matte has {} frames and the clip {}: give one still or a frame per frame",
                            m.frame_count, info.frame_count
                        ),
                    ));
                }
                let first = matte.read_frame(0)?;
                Ok(match m.frame_count {
                    1 => Masker::MatteStill(matte_mask(&first)),
                    _ => Masker::MatteSequence(matte.clone()),
                })
            }
        }
    }

    /// The plant mask of `frame` (the clip's frame `frame.index`), cleaned by `clean_radius`.
    pub fn mask(&self, frame: &Frame, clean_radius: usize) -> Result<Vec<u8>> {
        let mask = match self {
            Masker::Gaussian { model, threshold } => classify(model, frame, *threshold as f32),
            Masker::Segment(s) => s.classify(frame),
            Masker::MatteSequence(matte) => matte_mask(&matte.read_frame(frame.index)?),
            Masker::MatteStill(mask) => mask.clone(),
        };
        let mut mask = if clean_radius > 0 { clean_mask(&mask, frame.width, frame.height, clean_radius) } else { mask };
        // The bare trunk is found as a thin bar: cleaning would open it away.
        if let Masker::Segment(s) = self {
            for (m, &t) in mask.iter_mut().zip(&s.trunk) {
                if t {
                    *m = PLANT;
                }
            }
        }
        Ok(mask)
    }

    /// Where `frame` may show the plant, for keeping camera references off it: the plant mask,
    /// or for the segmentation, where the clip has vegetation colour, that colour alone (its
    /// motion term takes a shaking camera's textured background for the plant). Uncleaned, so
    /// that specks count too.
    pub fn may_be_plant(&self, frame: &Frame) -> Result<Vec<u8>> {
        match self {
            Masker::Segment(s) => match s.vegetation(frame) {
                Some(mask) => Ok(mask),
                None => self.mask(frame, 0),
            },
            _ => self.mask(frame, 0),
        }
    }

    /// The squared Mahalanobis distance above which a pixel is plant, for the Gaussian model.
    pub fn threshold(&self) -> Option<f64> {
        match self {
            Masker::Gaussian { threshold, .. } => Some(*threshold),
            _ => None,
        }
    }
}

/// The choices of the mask stage.
#[derive(Debug, Clone, PartialEq)]
pub struct MaskOptions {
    /// The probability mass of the background Gaussian counted as background.
    pub confidence: f64,
    /// The floor on each pixel's standard deviation, in sample units (1/255 is one 8-bit step).
    pub min_sigma: f32,
    /// Radius in pixels of the morphological open-then-close applied to each mask; 0 for none.
    pub clean_radius: usize,
    /// The time code of the clip's first frame: the masks are `frame.CODE.png`.
    pub start_time_code: i64,
}

impl Default for MaskOptions {
    fn default() -> Self {
        Self { confidence: 0.95, min_sigma: 0.004, clean_radius: 1, start_time_code: footage::STUDIO_FIRST_FRAME }
    }
}

/// The name (without extension) of the mask and masked frame of clip frame `index`.
pub fn output_name(options: &MaskOptions, index: usize) -> String {
    format!("frame.{:04}", options.start_time_code + index as i64)
}

/// What `windcap mask` did, written as `mask.json`.
#[derive(Debug, Clone, Serialize)]
pub struct MaskReport {
    pub width: usize,
    pub height: usize,
    pub frames: usize,
    /// How the plant was told from the rest: `"clip"` or `"median"` (a Gaussian background
    /// model), `"matte"` (the user's), `"segment"` (windcap's own segmentation).
    pub background: String,
    /// The mean share of plant pixels over the frames.
    pub coverage: f64,
    pub confidence: f64,
    /// The squared Mahalanobis distance above which a pixel is plant (a background model only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub threshold: Option<f64>,
    /// The excess-green level above which a pixel's colour is vegetation (segmentation only,
    /// where the clip shows vegetation colour).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub green_threshold: Option<f32>,
    /// The clip's noise level the segmentation measured, one frame's luminance sigma.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_sigma: Option<f32>,
    pub clean_radius: usize,
    /// The clip's frame names (its files' stems), in order.
    pub names: Vec<String>,
    /// Each frame's time code, which its mask and masked frame are named by.
    pub time_codes: Vec<i64>,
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

/// Specks of plant smaller than this share of the mask's plant pixels, and at least
/// [`SPECK_PIXELS`] (at most four times that), are left out of the plant's extent: a fleck of
/// moving shadow at the frame's edge is not where the plant stands.
pub const SPECK_SHARE: f64 = 0.002;
pub const SPECK_PIXELS: usize = 16;

/// The plant's extent in `mask` (`width` wide), or `None` where it holds no plant. The base is
/// the mean column of the plant pixels in the lowest 2% of the plant's height (at least 2 rows),
/// at its lowest row; specks (8-connected pieces under [`SPECK_SHARE`] of the plant's pixels,
/// that share taken between [`SPECK_PIXELS`] and four times as many; never the largest piece)
/// are left out.
pub fn plant_extent(mask: &[u8], width: usize) -> Option<PlantExtent> {
    let rows = mask.len() / width.max(1);
    let (labels, sizes) = pieces(mask, width, rows);
    let total: usize = sizes[1..].iter().sum();
    // The largest piece is never a speck.
    let largest = sizes[1..].iter().copied().max().unwrap_or(0);
    let least = ((SPECK_SHARE * total as f64) as usize).clamp(SPECK_PIXELS, 4 * SPECK_PIXELS).min(largest);
    let kept: Vec<u8> = labels.iter().map(|&l| if l != 0 && sizes[l as usize] >= least { PLANT } else { 0 }).collect();
    let mask = &kept[..];
    let row_has_plant = |y: usize| mask[y * width..(y + 1) * width].contains(&PLANT);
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

/// `frame`'s samples with every background pixel of `mask` set to black.
pub fn apply_mask(frame: &Frame, mask: &[u8]) -> Vec<f32> {
    frame
        .rgb
        .chunks_exact(3)
        .zip(mask)
        .flat_map(|(p, &m)| if m == PLANT { [p[0], p[1], p[2]] } else { [0.0; 3] })
        .collect()
}

/// Fits the background model, then writes `out/masks/frame.CODE.png`,
/// `out/masked/frame.CODE.{png,exr}` (CODE the frame's time code, [`output_name`]) and
/// `out/mask.json` for every frame of `clip`.
pub fn run_mask(clip: &Clip, background: &Background, options: &MaskOptions, out: &Path) -> Result<MaskReport> {
    let masker = Masker::fit(clip, background, options)?;
    let info = clip.info();
    let (masks_dir, masked_dir) = (out.join("masks"), out.join("masked"));
    create_dir(&masks_dir)?;
    create_dir(&masked_dir)?;
    let foreground_fraction = footage::map_frames(clip, "mask", |frame| {
        let mask = masker.mask(frame, options.clean_radius)?;
        let name = output_name(options, frame.index);
        write_masked(&masked_dir, &name, frame, &mask)?;
        let count = mask.iter().filter(|&&m| m == PLANT).count();
        footage::write_gray_png(&masks_dir.join(format!("{name}.png")), frame.width, frame.height, mask)?;
        Ok(count as f64 / (frame.width * frame.height) as f64)
    })?;
    let report = MaskReport {
        width: info.width,
        height: info.height,
        frames: foreground_fraction.len(),
        background: background.name().into(),
        coverage: foreground_fraction.iter().sum::<f64>() / foreground_fraction.len().max(1) as f64,
        confidence: options.confidence,
        threshold: masker.threshold(),
        green_threshold: match &masker {
            Masker::Segment(s) => s.green_threshold,
            _ => None,
        },
        noise_sigma: match &masker {
            Masker::Segment(s) => Some(s.noise_sigma),
            _ => None,
        },
        clean_radius: options.clean_radius,
        names: clip.frame_names().to_vec(),
        time_codes: (0..foreground_fraction.len()).map(|i| options.start_time_code + i as i64).collect(),
        foreground_fraction,
    };
    write_json(&out.join("mask.json"), &report)?;
    Ok(report)
}

/// Writes the masked `frame` as `dir/name.exr` (floating-point input) or `dir/name.png`.
fn write_masked(dir: &Path, name: &str, frame: &Frame, mask: &[u8]) -> Result<()> {
    let rgb = apply_mask(frame, mask);
    let path: PathBuf = match frame.depth {
        SampleDepth::F32 => dir.join(format!("{name}.exr")),
        _ => dir.join(format!("{name}.png")),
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

    #[test]
    fn a_speck_below_the_plant_is_not_its_base() {
        // A 40-wide plant of 30 rows, its trunk in column 20 down to row 33, and a 2-pixel fleck
        // of moving shadow at the bottom edge, row 39.
        let (w, h) = (40, 40);
        let mut m = vec![0u8; w * h];
        for y in 2..30 {
            for x in 5..35 {
                m[y * w + x] = PLANT;
            }
        }
        for y in 30..=33 {
            m[y * w + 20] = PLANT;
        }
        m[39 * w + 8] = PLANT;
        m[39 * w + 9] = PLANT;
        let e = plant_extent(&m, w).unwrap();
        assert_eq!(e, PlantExtent { base: [20.0, 33.0], top: 2.0 });
    }
}
