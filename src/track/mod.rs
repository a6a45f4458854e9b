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

pub mod camera;
pub mod detect;
mod frames;
pub mod lk;
mod overlay;
pub mod pyramid;
pub mod refine;
pub mod resample;
pub mod still;
pub mod tracks;
mod tracks_file;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, option_ref};
use crate::footage::Clip;
use crate::mask::{self, Background, MaskOptions, Masker};
use detect::{DetectOptions, good_features};
use frames::{Prepared, decode_ahead};
use tracks::{Feature, Loss, StepOptions, choose_tracks, near_plant, start_features, step_features};

pub use overlay::write_overlays;
use tracks_file::stabilize_path;
pub use tracks_file::{FORMAT, LossCounts, Lost, Track, Tracks, read_tracks, write_tracks};

/// The choices of the track stage.
#[derive(Debug, Clone, PartialEq)]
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
    pub stabilize: Stabilize,
    /// Find new features where others were lost, early enough in the clip to be used.
    pub redetect: bool,
    /// Re-anchor features whose appearance changed (see [`StepOptions::reanchor_below`]) once
    /// fewer than twice the features asked for keep their first template.
    pub reanchor: bool,
}

/// Whether the tracks are stabilised against the camera's motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stabilize {
    /// Estimate the camera's motion from the background and remove it where it is measurable.
    Auto,
    /// Take the camera as fixed.
    None,
}

/// A partial track carries motion when it was tracked over at least this share of the clip.
pub const PARTIAL_SHARE: f64 = 0.6;

/// The frames a partial track of a clip of `frames` must be tracked in to be used.
pub fn min_tracked_frames(frames: usize) -> usize {
    ((PARTIAL_SHARE * frames as f64).ceil() as usize).max(2)
}

/// How many times over the clip new features are looked for where others were lost (only while
/// what is left of the clip is long enough for a partial track to be used).
pub const REDETECTIONS: usize = 20;

/// Background corners followed to estimate the camera's motion, at most.
pub const REFERENCES: usize = 200;
/// Camera motion below this root-mean-square displacement, pixels, is left in (it is within
/// what the estimate itself can tell).
pub const CAMERA_FLOOR_PX: f64 = 0.2;
/// Camera motion is removed only where it moves the references this many times more than they
/// stray from it: swaying foliage that outvoted the background moves nothing as one.
pub const CAMERA_COHERENCE: f64 = 3.0;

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
                reanchor_below: 0,
            },
            mask: MaskOptions::default(),
            keep_partial: false,
            stabilize: Stabilize::Auto,
            redetect: true,
            reanchor: true,
        }
    }
}

/// Candidates are selected this much closer together than the kept tracks.
const CANDIDATE_SPACING: f32 = 0.34;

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

/// Tracks features over `clip`, keeping them on the plant as `background` separates it.
pub fn track_clip(clip: &Clip, background: &Background, o: &TrackOptions) -> Result<Tracks> {
    check(o)?;
    let info = clip.info().clone();
    check_frames(info.frame_count)?;
    let masker = crate::profile::stage("background model", || Masker::fit(clip, background, &o.mask))?;
    let (w, h) = (info.width, info.height);
    let bar = crate::progress::bar(info.frame_count, "track");
    let (sender, receiver) = std::sync::mpsc::sync_channel::<Result<Prepared>>(2);
    let frames = clip.frames()?;
    let mut plant_extent = Vec::with_capacity(info.frame_count);
    let mut plant_pixels = 0usize;
    // Complete tracks, and partial ones tracked in at least this many frames, carry motion.
    let least = min_tracked_frames(info.frame_count);
    let recorder = crate::profile::current();
    let wait = || crate::profile::stage("wait for frames", || receiver.recv());
    let followed = std::thread::scope(|scope| -> Result<Followed> {
        scope.spawn(|| decode_ahead(frames, &sender, &masker, o, &recorder));
        let mut prev = wait().map_err(|_| Error::invalid("footage", "the clip has no frames"))??;
        let foreground = prev.mask.iter().filter(|&&m| m != 0).count();
        plant_pixels += foreground;
        plant_extent.push(prev.extent);
        let spacing = candidate_spacing(o);
        let (mut features, mut references) = crate::profile::stage("detect", || {
            // Background corners, well clear of the plant, for the camera's motion.
            (
                plant_features(&prev, &spacing, w, info.frame_count, o),
                background_references(&prev, (w, h), info.frame_count, o),
            )
        });
        bar.inc(1);
        let redetect_every = (info.frame_count / REDETECTIONS).max(1);
        let mut redetected = 0;
        // Re-anchoring starts once the features whose template held run short of twice those
        // asked for.
        let step = StepOptions { reanchor_below: if o.reanchor { 2 * o.features } else { 0 }, ..o.step };
        for frame in 1..info.frame_count {
            let next = wait().map_err(|_| {
                Error::invalid("footage", format!("the clip ended at frame {frame} of {}", info.frame_count))
            })??;
            let on_plant = |x: f32, y: f32| near_plant(&next.mask, w, h, x, y);
            step_features(&mut features, &prev.pyramid, &next.pyramid, &on_plant, frame, &step);
            step_features(&mut references, &prev.pyramid, &next.pyramid, &|_, _| true, frame, &o.step);
            // Where features were lost, new ones, early enough to be followed over enough of
            // the clip to be used.
            if o.redetect && frame % redetect_every == 0 && frame + least <= info.frame_count {
                let frames = (frame, info.frame_count);
                redetected +=
                    crate::profile::stage("detect", || redetect(&mut features, &next, &spacing, (w, h), frames, o));
            }
            plant_pixels += next.mask.iter().filter(|&&m| m != 0).count();
            plant_extent.push(next.extent);
            prev = next;
            bar.inc(1);
        }
        bar.finish_and_clear();
        Ok(Followed { features, references, foreground, redetected })
    })?;
    let Followed { features, references, foreground, redetected } = followed;
    let candidates = features.len() - redetected;
    let (camera, camera_rms_px, camera_references) =
        crate::profile::stage("camera", || camera_motion(references, &features, info.frame_count));
    let _select = crate::profile::begin("select");
    let (stillness, still_ids) = find_still_features(&features, camera.as_deref(), least);
    let chosen = choose_tracks(&features, &still_ids, o.features, o.detect.min_distance, (w, h), least);
    if chosen.len() < 10 {
        return Err(too_few(chosen.len(), foreground, candidates, w * h));
    }
    let losses = count_losses(&features);
    let complete = features.iter().filter(|f| f.is_complete()).count();
    let kept: Vec<Track> = features
        .into_iter()
        .filter(|f| o.keep_partial || chosen.binary_search(&f.id).is_ok())
        .map(|f| to_track(f, &still_ids))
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
        coverage: plant_pixels as f64 / (w * h * info.frame_count) as f64,
        redetected,
        camera_rms_px,
        camera_references,
        camera,
        features: kept,
    })
}

/// Which of the features tracked in at least `least` frames are static structure (their
/// paths stabilised by `camera`): the measure, and their ids, sorted.
fn find_still_features(
    features: &[Feature],
    camera: Option<&[crate::similarity::Similarity]>,
    least: usize,
) -> (still::Stillness, Vec<usize>) {
    let usable: Vec<&tracks::Feature> = features.iter().filter(|f| f.tracked_frames() >= least).collect();
    let paths: Vec<Vec<Option<[f32; 2]>>> = usable.iter().map(|f| stabilize_path(camera, &f.positions)).collect();
    let stillness = still::find_still(&paths);
    let mut still_ids: Vec<usize> =
        usable.iter().zip(&stillness.still).filter(|(_, s)| **s).map(|(f, _)| f.id).collect();
    still_ids.sort_unstable();
    (stillness, still_ids)
}

/// How candidates are detected: closer together than the kept tracks, several per track.
fn candidate_spacing(o: &TrackOptions) -> DetectOptions {
    DetectOptions {
        min_distance: CANDIDATE_SPACING * o.detect.min_distance,
        max_features: o.candidates_factor.max(1) * o.features,
        ..o.detect.clone()
    }
}

/// Background corners of the first frame `first`, well clear of the plant, to measure the
/// camera's motion by; none where the camera is not stabilised.
fn background_references(first: &Prepared, (w, h): (usize, usize), frames: usize, o: &TrackOptions) -> Vec<Feature> {
    let Some(may_be_plant) = &first.may_be_plant else { return Vec::new() };
    let level = &first.pyramid.levels[0];
    // Where no plant pixel lies within the window and a margin: the background alone.
    let near_plant = mask::dilate(may_be_plant, w, h, o.step.lk.half_window + 2);
    let clear: Vec<bool> = near_plant.iter().map(|&m| m == 0).collect();
    let spread =
        DetectOptions { max_features: REFERENCES, min_distance: 0.5 * o.detect.min_distance, ..o.detect.clone() };
    let corners = good_features(&level.dx, &level.dy, &|x, y| clear[y * w + x], &spread);
    start_features(&corners, &first.pyramid, frames, &o.step)
}

/// New features on the plant of `next` (at `frame` of `frames`) where features were lost, while
/// they run short (as for re-anchoring: up to twice those asked for), spaced by `spacing` from
/// the live ones: how many were added to `features`.
fn redetect(
    features: &mut Vec<Feature>,
    next: &Prepared,
    spacing: &DetectOptions,
    (w, h): (usize, usize),
    (frame, frames): (usize, usize),
    o: &TrackOptions,
) -> usize {
    let live: Vec<[f32; 2]> =
        features.iter().filter(|f| f.lost.is_none()).filter_map(|f| *f.positions.last()?).collect();
    let room = (2 * o.features).min(spacing.max_features).saturating_sub(live.len());
    if room == 0 {
        return 0;
    }
    let taken = occupied(&live, w, h, spacing.min_distance);
    let allowed = |x: usize, y: usize| next.mask[y * w + x] != 0 && !taken[y * w + x];
    let level = &next.pyramid.levels[0];
    let found = good_features(&level.dx, &level.dy, &allowed, &DetectOptions { max_features: room, ..spacing.clone() });
    let first_id = features.iter().map(|f| f.id + 1).max().unwrap_or(0);
    let new = tracks::start_features_at(&found, &next.pyramid, frames, frame, first_id, &o.step);
    let added = new.len();
    features.extend(new);
    added
}

/// The camera's motion per frame from the background corners `references`, where it is
/// measurable and moves the plant's complete `features` more than its own noise; how far it
/// moves them (RMS pixels); how many corners carried it (the median of RANSAC's inliers).
fn camera_motion(
    references: Vec<Feature>,
    features: &[Feature],
    frames: usize,
) -> (Option<Vec<crate::similarity::Similarity>>, f64, usize) {
    let reference_paths: Vec<Vec<Option<[f32; 2]>>> = references.into_iter().map(|f| f.positions).collect();
    let estimate = camera::estimate(&reference_paths, frames, &camera::RansacOptions::default());
    let plant_at_0: Vec<[f64; 2]> =
        features.iter().filter(|f| f.is_complete()).map(|f| f.corner).map(|c| [c.x as f64, c.y as f64]).collect();
    let rms_px = estimate.as_ref().map_or(0.0, |e| camera::rms_motion(&e.motion, &plant_at_0));
    let references = estimate.as_ref().map_or(0, |e| e.median_inliers);
    let motion = estimate.filter(|e| rms_px > CAMERA_FLOOR_PX.max(CAMERA_COHERENCE * e.residual_px)).map(|e| e.motion);
    (motion, rms_px, references)
}

/// The corners of the first frame `first`'s plant, `spacing` apart, as features to follow.
fn plant_features(
    first: &Prepared,
    spacing: &DetectOptions,
    w: usize,
    frames: usize,
    o: &TrackOptions,
) -> Vec<Feature> {
    let level = &first.pyramid.levels[0];
    let corners = good_features(&level.dx, &level.dy, &|x, y| first.mask[y * w + x] != 0, spacing);
    start_features(&corners, &first.pyramid, frames, &o.step)
}

/// Refuses a clip of fewer than 2 frames.
fn check_frames(frames: usize) -> Result<()> {
    match frames {
        0 | 1 => Err(Error::invalid("footage", format!("the clip has {frames} frame; tracking needs at least 2"))),
        _ => Ok(()),
    }
}

/// A followed feature as `tracks.json` holds it (`still_ids`, sorted: the still features).
fn to_track(f: Feature, still_ids: &[usize]) -> Track {
    let still = still_ids.binary_search(&f.id).is_ok();
    Track {
        id: f.id,
        positions: f.positions,
        lost: f.lost.map(|(frame, cause)| Lost { frame, cause }),
        still,
        reanchored: f.reanchored,
    }
}

/// How many of `features` were lost, by cause.
fn count_losses(features: &[Feature]) -> LossCounts {
    let mut losses = LossCounts::default();
    for f in features {
        match f.lost {
            Some((_, Loss::Match)) => losses.matching += 1,
            Some((_, Loss::ForwardBackward)) => losses.forward_backward += 1,
            Some((_, Loss::Residual)) => losses.residual += 1,
            Some((_, Loss::Background)) => losses.background += 1,
            None => {}
        }
    }
    losses
}

/// What the frame-by-frame loop followed: the plant's candidates and the background's.
struct Followed {
    features: Vec<Feature>,
    references: Vec<Feature>,
    foreground: usize,
    redetected: usize,
}

/// Per pixel of a `w` x `h` image, whether it lies within `radius` of one of `points`.
fn occupied(points: &[[f32; 2]], w: usize, h: usize, radius: f32) -> Vec<bool> {
    let mut taken = vec![false; w * h];
    let r = radius.ceil() as isize;
    for p in points {
        let (cx, cy) = (p[0].round() as isize, p[1].round() as isize);
        for y in (cy - r).max(0)..(cy + r + 1).min(h as isize) {
            for x in (cx - r).max(0)..(cx + r + 1).min(w as isize) {
                if ((x - cx).pow(2) + (y - cy).pow(2)) as f32 <= radius * radius {
                    taken[y as usize * w + x as usize] = true;
                }
            }
        }
    }
    taken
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
