//! Stage 3, track: following a few hundred points on the moving leaves through the whole clip.
//!
//! In: a clip and its background (the mask stage runs inside, to keep features on the plant).
//! Out: [`Tracks`], written as `tracks.json` (schema `schemas/tracks.schema.json`): per feature
//! its pixel position at every frame, `null` once it is lost.
//!
//! The paper wants N features "correctly tracked over the whole sequence": so [`track_clip`]
//! selects several times N Shi-Tomasi candidates at frame 0 (`detect.rs`), follows them all
//! frame to frame with pyramidal Lucas-Kanade and a forward-backward check (`lk.rs`), re-aligns
//! each to its own original window by an affine warp so it does not drift (`refine.rs`), and
//! keeps N complete, well-spread tracks of features that move (`tracks.rs`; `still.rs` finds the
//! static structure, which carries no wind). Pyramids are built once per frame and
//! shared by all features (`pyramid.rs`); frames are decoded, masked and pyramided on a second
//! thread while the features of the previous frame are tracked.

pub mod detect;
pub mod lk;
mod overlay;
pub mod pyramid;
pub mod refine;
pub mod resample;
pub mod still;
pub mod tracks;

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, option_ref};
use crate::footage::Clip;
use crate::mask::{self, Background, MaskOptions, Masker};
use crate::output::write_json;
use detect::{DetectOptions, good_features};
use pyramid::Pyramid;
use tracks::{Feature, Loss, StepOptions, choose_complete, luma_plane, near_plant, start_features, step_features};

pub use overlay::write_overlays;

/// The choices of the track stage.
#[derive(Debug, Clone)]
pub struct TrackOptions {
    /// Complete tracks wanted (the paper's 200).
    pub features: usize,
    /// Candidates selected at frame 0, as a multiple of `features`.
    pub candidates_factor: usize,
    /// Shi-Tomasi selection; its `min_distance` is the spacing of the kept tracks, candidates
    /// are selected at half that spacing.
    pub detect: DetectOptions,
    /// Pyramid levels above the full-resolution image.
    pub levels: usize,
    pub step: StepOptions,
    pub mask: MaskOptions,
    /// Keep every candidate's track, lost ones with `null` after their loss, not only the
    /// chosen complete ones.
    pub keep_partial: bool,
}

impl Default for TrackOptions {
    fn default() -> Self {
        Self {
            features: 200,
            candidates_factor: 8,
            detect: DetectOptions { block_size: 3, quality: 0.01, min_distance: 15.0, max_features: 1600 },
            levels: 3,
            step: StepOptions {
                lk: lk::LkOptions::default(),
                fb_threshold: 1.0,
                refine: Some(refine::RefineOptions::default()),
            },
            mask: MaskOptions::default(),
            keep_partial: false,
        }
    }
}

/// Candidates are selected this much closer together than the kept tracks.
const CANDIDATE_SPACING: f32 = 0.34;

/// The identifier in `tracks.json`'s `format` field.
pub const FORMAT: &str = "windcap-tracks";

/// Feature tracks over a clip, as written to `tracks.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Tracks {
    pub format: String,
    pub version: u32,
    pub width: usize,
    pub height: usize,
    pub fps: f64,
    pub first_frame: i64,
    pub frames: usize,
    /// Complete tracks asked for.
    pub requested: usize,
    /// Candidates followed.
    pub candidates: usize,
    /// Candidates tracked over the whole clip.
    pub complete: usize,
    /// How many candidates were lost to each cause.
    pub losses: LossCounts,
    /// Where the plant's foreground stands in each frame (`None` where the mask is empty).
    pub plant_extent: Vec<Option<mask::PlantExtent>>,
    /// The tracking noise measured from the complete tracks, pixels per axis.
    #[serde(default)]
    pub noise_px: f64,
    /// Complete tracks whose motion stays within the noise (static structure), left out of the
    /// kept features (or, with every track kept, marked `still`).
    #[serde(default)]
    pub still: usize,
    /// Where the footage's frames were unevenly spaced: their time stamps, seconds from the
    /// first, and the tracks here resampled from them to `fps` over the filmed duration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source_times: Option<Vec<f64>>,
    pub features: Vec<Track>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct LossCounts {
    pub matching: usize,
    pub forward_backward: usize,
    pub residual: usize,
    pub background: usize,
}

/// One feature's track: its pixel position at every frame (OpenCV's convention, the centre of
/// the top-left pixel at (0, 0)), `None` from the frame it was lost on.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Track {
    pub id: usize,
    pub positions: Vec<Option<[f32; 2]>>,
    /// For a lost feature (kept with `--all-tracks`): the frame it was lost on, and why.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lost: Option<Lost>,
    /// A complete track whose motion stays within the noise: static structure, not the plant.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub still: bool,
}

/// When and why a feature was lost.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Lost {
    pub frame: usize,
    pub cause: Loss,
}

impl Tracks {
    /// Tracks present at every frame.
    pub fn complete_tracks(&self) -> impl Iterator<Item = &Track> {
        self.features.iter().filter(|t| t.positions.iter().all(Option::is_some))
    }

    /// Complete tracks that move: what the clustering and the rig use.
    pub fn moving_tracks(&self) -> impl Iterator<Item = &Track> {
        self.complete_tracks().filter(|t| !t.still)
    }
}

/// Reads and checks `tracks.json`.
pub fn read_tracks(path: &Path) -> Result<Tracks> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, "read", e))?;
    let tracks: Tracks = serde_json::from_slice(&bytes)
        .map_err(|e| Error::invalid(path.display(), format!("not a windcap tracks.json: {e}")))?;
    if tracks.format != FORMAT {
        return Err(Error::invalid(path.display(), format!("format is '{}', expected '{FORMAT}'", tracks.format)));
    }
    if tracks.plant_extent.len() != tracks.frames {
        return Err(Error::invalid(
            path.display(),
            format!("plant_extent has {} entries for {} frames", tracks.plant_extent.len(), tracks.frames),
        ));
    }
    for t in &tracks.features {
        if t.positions.len() != tracks.frames {
            return Err(Error::invalid(
                path.display(),
                format!("feature {} has {} positions for {} frames", t.id, t.positions.len(), tracks.frames),
            ));
        }
        if let Some(bad) = t.positions.iter().flatten().find(|p| !(p[0].is_finite() && p[1].is_finite())) {
            return Err(Error::invalid(path.display(), format!("feature {} has a non-finite position {bad:?}", t.id)));
        }
    }
    Ok(tracks)
}

/// Writes `tracks.json`, atomically.
pub fn write_tracks(path: &Path, tracks: &Tracks) -> Result<()> {
    write_json(path, tracks)
}

fn check(o: &TrackOptions) -> Result<()> {
    let bad = |field: &str, why: String| Err(Error::option(field, why));
    if o.features == 0 {
        return bad("features", "at least 1 feature is needed".into());
    }
    if o.step.lk.half_window < 2 || o.step.lk.half_window > lk::MAX_HALF_WINDOW {
        return bad(
            "half_window",
            format!("{} is outside 5 to {}", 2 * o.step.lk.half_window + 1, 2 * lk::MAX_HALF_WINDOW + 1),
        );
    }
    if o.detect.block_size.is_multiple_of(2) || o.detect.block_size > 15 {
        return bad("block_size", format!("{} is not an odd size up to 15", o.detect.block_size));
    }
    if !(o.detect.quality > 0.0 && o.detect.quality < 1.0) {
        return bad("quality", format!("{} is outside (0, 1)", o.detect.quality));
    }
    if !(o.detect.min_distance >= 0.0 && o.detect.min_distance.is_finite()) {
        return bad("min_distance", format!("{} is not a distance", o.detect.min_distance));
    }
    if o.levels > 8 {
        return bad("levels", format!("{} levels is more than 8", o.levels));
    }
    Ok(())
}

/// A frame made ready for tracking: its pyramid and its plant mask.
struct Prepared {
    pyramid: Pyramid,
    mask: Vec<u8>,
    extent: Option<mask::PlantExtent>,
}

fn prepare(frame: &crate::footage::Frame, masker: &Masker, o: &TrackOptions) -> Result<Prepared> {
    let plant = masker.mask(frame, o.mask.clean_radius)?;
    let min_size = 2 * o.step.lk.half_window + 3;
    let extent = mask::plant_extent(&plant, frame.width);
    Ok(Prepared { pyramid: Pyramid::build(luma_plane(frame), o.levels, min_size), mask: plant, extent })
}

/// Tracks features over `clip`, keeping them on the plant as `background` separates it.
pub fn track_clip(clip: &Clip, background: &Background, o: &TrackOptions) -> Result<Tracks> {
    check(o)?;
    let info = clip.info().clone();
    if info.frame_count < 2 {
        return Err(Error::invalid(
            "footage",
            format!("the clip has {} frame; tracking needs at least 2", info.frame_count),
        ));
    }
    let masker = Masker::fit(clip, background, &o.mask)?;
    let (w, h) = (info.width, info.height);
    let bar = crate::progress::bar(info.frame_count, "track");
    let (sender, receiver) = std::sync::mpsc::sync_channel::<Result<Prepared>>(2);
    let frames = clip.frames()?;
    let mut plant_extent = Vec::with_capacity(info.frame_count);
    let (features, foreground) = std::thread::scope(|scope| -> Result<(Vec<Feature>, usize)> {
        scope.spawn(|| {
            use rayon::prelude::*;
            let mut frames = frames;
            let batch = rayon::current_num_threads();
            loop {
                let chunk: Vec<Result<crate::footage::Frame>> = frames.by_ref().take(batch).collect();
                if chunk.is_empty() {
                    break;
                }
                let prepared: Vec<Result<Prepared>> =
                    chunk.into_par_iter().map(|f| f.and_then(|f| prepare(&f, &masker, o))).collect();
                for p in prepared {
                    if sender.send(p).is_err() {
                        return;
                    }
                }
            }
        });
        let mut prev = receiver.recv().map_err(|_| Error::invalid("footage", "the clip has no frames"))??;
        let foreground = prev.mask.iter().filter(|&&m| m != 0).count();
        plant_extent.push(prev.extent);
        let level = &prev.pyramid.levels[0];
        let spacing = DetectOptions {
            min_distance: CANDIDATE_SPACING * o.detect.min_distance,
            max_features: o.candidates_factor.max(1) * o.features,
            ..o.detect.clone()
        };
        let prev_mask = &prev.mask;
        let corners = good_features(&level.dx, &level.dy, &|x, y| prev_mask[y * w + x] != 0, &spacing);
        let mut features = start_features(&corners, &prev.pyramid, info.frame_count, &o.step);
        bar.inc(1);
        for frame in 1..info.frame_count {
            let next = receiver.recv().map_err(|_| {
                Error::invalid("footage", format!("the clip ended at frame {frame} of {}", info.frame_count))
            })??;
            let on_plant = |x: f32, y: f32| near_plant(&next.mask, w, h, x, y);
            step_features(&mut features, &prev.pyramid, &next.pyramid, &on_plant, frame, &o.step);
            plant_extent.push(next.extent);
            prev = next;
            bar.inc(1);
        }
        bar.finish_and_clear();
        Ok((features, foreground))
    })?;
    let candidates = features.len();
    let complete: Vec<&tracks::Feature> = features.iter().filter(|f| f.lost.is_none()).collect();
    let paths: Vec<Vec<[f32; 2]>> =
        complete.iter().map(|f| f.positions.iter().map(|p| p.expect("complete")).collect()).collect();
    let stillness = still::find_still(&paths);
    let mut still_ids: Vec<usize> =
        complete.iter().zip(&stillness.still).filter(|(_, s)| **s).map(|(f, _)| f.id).collect();
    still_ids.sort_unstable();
    let chosen = choose_complete(&features, &still_ids, o.features, o.detect.min_distance, w, h);
    if chosen.len() < 10 {
        return Err(too_few(chosen.len(), foreground, candidates, w * h));
    }
    let mut losses = LossCounts::default();
    for f in &features {
        match f.lost {
            Some((_, Loss::Match)) => losses.matching += 1,
            Some((_, Loss::ForwardBackward)) => losses.forward_backward += 1,
            Some((_, Loss::Residual)) => losses.residual += 1,
            Some((_, Loss::Background)) => losses.background += 1,
            None => {}
        }
    }
    let complete = features.iter().filter(|f| f.lost.is_none()).count();
    let kept: Vec<Track> = features
        .into_iter()
        .filter(|f| o.keep_partial || chosen.binary_search(&f.id).is_ok())
        .map(|f| Track {
            id: f.id,
            positions: f.positions,
            lost: f.lost.map(|(frame, cause)| Lost { frame, cause }),
            still: still_ids.binary_search(&f.id).is_ok(),
        })
        .collect();
    Ok(Tracks {
        format: FORMAT.into(),
        version: 1,
        width: w,
        height: h,
        fps: info.fps,
        first_frame: info.first_frame,
        frames: info.frame_count,
        requested: o.features,
        candidates,
        complete,
        losses,
        plant_extent,
        noise_px: stillness.noise_px,
        still: still_ids.len(),
        source_times: None,
        features: kept,
    })
}

/// The error for a clip that left fewer than 10 complete tracks, naming the likely cause.
fn too_few(kept: usize, foreground: usize, candidates: usize, pixels: usize) -> Error {
    let cause = if foreground * 1000 < pixels {
        "there is (almost) no plant in the first frame: check that the background clip matches the camera and that the plant is in view"
    } else if candidates < 10 {
        &format!(
            "the plant shows too little texture for corner features: lower {} or {}",
            option_ref("quality"),
            option_ref("min_distance")
        )
    } else {
        &format!(
            "the features were lost: the plant may leave the frame, or move too fast for the pyramid (try {} 4 or {} 31), or be occluded",
            option_ref("levels"),
            option_ref("half_window")
        )
    };
    Error::invalid("track", format!("only {kept} complete tracks (at least 10 are needed): {cause}"))
}
