//! `tracks.json` (schema `schemas/tracks.schema.json`): the [`Tracks`] of a clip, read back
//! with every check (sizes, finite positions, an invertible camera motion per frame) and
//! written atomically.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::mask;
use crate::output::write_json;
use crate::track::camera;
use crate::track::min_tracked_frames;
use crate::track::tracks::Loss;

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
    /// The mean share of the frame the plant's mask covers.
    #[serde(default)]
    pub coverage: f64,
    /// Candidates found after the first frame, where others were lost (not among `candidates`).
    #[serde(default)]
    pub redetected: usize,
    /// The camera's motion as estimated from the background: its root-mean-square
    /// displacement of the plant's features, pixels, and how many background corners (median
    /// per frame) agreed on it; 0 when none was followed.
    #[serde(default)]
    pub camera_rms_px: f64,
    #[serde(default)]
    pub camera_references: usize,
    /// Where the camera measurably moved: per frame the similarity `[a, b, tx, ty]` from frame
    /// 0's view to that frame's (`x' = a x - b y + tx`, `y' = b x + a y + ty`). Positions are
    /// as seen; [`Tracks::stabilized`] maps them back into frame 0's view.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<Vec<camera::Similarity>>,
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
    /// How often the feature's template was taken anew because its appearance changed (a leaf
    /// turning, blurring, going into shadow) while its frame-to-frame match held.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub reanchored: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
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

    /// Tracks present over at least [`PARTIAL_SHARE`] of the clip (complete ones among them).
    pub fn usable_tracks(&self) -> impl Iterator<Item = &Track> {
        let least = min_tracked_frames(self.frames);
        self.features.iter().filter(move |t| t.positions.iter().flatten().count() >= least)
    }

    /// `tracks` by their feature id.
    pub fn by_id<'a>(tracks: impl IntoIterator<Item = &'a Track>) -> std::collections::HashMap<usize, &'a Track> {
        tracks.into_iter().map(|t| (t.id, t)).collect()
    }

    /// Usable tracks that move: what the clustering and the rig use.
    pub fn moving_tracks(&self) -> impl Iterator<Item = &Track> {
        self.usable_tracks().filter(|t| !t.still)
    }

    /// `track`'s positions with the camera's motion removed (as seen where it was not
    /// measured): what the clustering, the rig and the capture report use.
    pub fn stabilized(&self, track: &Track) -> Vec<Option<[f32; 2]>> {
        stabilize_path(self.camera.as_deref(), &track.positions)
    }
}

/// `positions` mapped back through the inverse of each frame's `camera` motion.
pub(crate) fn stabilize_path(
    camera: Option<&[camera::Similarity]>,
    positions: &[Option<[f32; 2]>],
) -> Vec<Option<[f32; 2]>> {
    let Some(camera) = camera else { return positions.to_vec() };
    positions
        .iter()
        .zip(camera)
        .map(|(p, s)| {
            p.map(|[x, y]| {
                let q = s.inverse().apply([x as f64, y as f64]);
                [q[0] as f32, q[1] as f32]
            })
        })
        .collect()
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
    if let Some(camera) = &tracks.camera {
        if camera.len() != tracks.frames {
            return Err(Error::invalid(
                path.display(),
                format!("camera has {} entries for {} frames", camera.len(), tracks.frames),
            ));
        }
        if let Some((t, s)) = camera.iter().enumerate().find(|(_, s)| {
            let v: [f64; 4] = (**s).into();
            !v.iter().all(|x| x.is_finite()) || s.a * s.a + s.b * s.b < 1e-12
        }) {
            return Err(Error::invalid(
                path.display(),
                format!("the camera's motion at frame {t} is not an invertible similarity: {:?}", <[f64; 4]>::from(*s)),
            ));
        }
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
