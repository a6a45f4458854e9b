//! The capture commands' arguments: synth, mask, track, cluster, skeleton and extract.

use std::path::PathBuf;

use clap::Args;

use crate::cluster::hierarchy::{AUTO_GROUPS, ClusterOptions};
use crate::footage::STUDIO_FIRST_FRAME;
use crate::mask::MaskOptions;
use crate::pipeline::authoring::DEFAULT_NAME;
use crate::skeleton::SkeletonOptions;
use crate::synth::SynthOptions;
use crate::track::TrackOptions;

use crate::cli::choices::{CompositeArg, DepthArg, LinkageArg, RigArg, StabilizeArg};
use crate::cli::values::Numbers;

use super::ClipAndBackground;

#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = SynthOptions::default().width)]
    pub width: usize,
    #[arg(long, default_value_t = SynthOptions::default().height)]
    pub height: usize,
    /// Frames of the plant clip.
    #[arg(long, default_value_t = SynthOptions::default().frames)]
    pub frames: usize,
    /// Frames of the background-only clip.
    #[arg(long, default_value_t = SynthOptions::default().background_frames)]
    pub background_frames: usize,
    #[arg(long, default_value_t = SynthOptions::default().fps)]
    pub fps: f64,
    #[arg(long, default_value_t = SynthOptions::default().seed)]
    pub seed: u64,
    /// Terminal branches (branch ends carrying leaves).
    #[arg(long, default_value_t = SynthOptions::default().terminals)]
    pub terminals: usize,
    /// Leaves on each terminal branch.
    #[arg(long, id = "leaves_per_terminal", default_value_t = SynthOptions::default().leaves_per_terminal)]
    pub leaves: usize,
    /// The wind's strength, a multiple of the default breeze and gusts (0 to 4).
    #[arg(long, default_value_t = SynthOptions::default().wind)]
    pub wind: f64,
    /// Where the wind blows, degrees about +Y from +X (0: to the right on screen, 180: to the left).
    #[arg(long, id = "wind_direction_deg", allow_hyphen_values = true, default_value_t = SynthOptions::default().wind_direction_deg)]
    pub wind_direction: f64,
    /// The chance that a split leans one child towards the camera and one away (0 to 1).
    #[arg(long, default_value_t = SynthOptions::default().toward_camera)]
    pub toward_camera: f64,
    /// Standard deviation of the sensor noise, in [0, 1] sample units.
    #[arg(long, id = "noise_sigma", default_value_t = SynthOptions::default().noise_sigma)]
    pub noise: f64,
    /// Footage as a camera gives it: shake 3 px, flicker 0.08, --scenery, --video, motion blur.
    #[arg(long)]
    pub as_filmed: bool,
    /// Camera shake, pixels.
    #[arg(long, id = "shake_px")]
    pub shake: Option<f64>,
    /// Exposure flicker, a share of the brightness.
    #[arg(long)]
    pub flicker: Option<f64>,
    /// Out-of-focus vegetation, a post and the ground behind the plant.
    #[arg(long)]
    pub scenery: bool,
    /// Also encode the clip as H.264, clip.mp4 (through ffmpeg).
    #[arg(long)]
    pub video: bool,
}

#[derive(Debug, Args)]
pub struct MaskArgs {
    #[command(flatten)]
    pub input: ClipAndBackground,
    /// Output folder: masks/, masked/ and mask.json are written into it.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub mask: MaskFlags,
    /// The time code of the clip's first frame, which numbers the masks (frame.1001.png, ...)
    /// as the skeleton's USD and the renders are numbered.
    #[arg(long, default_value_t = MaskOptions::default().start_time_code)]
    pub start_frame: i64,
}

/// The background model's options, shared by every stage that masks.
#[derive(Debug, Args, Clone)]
pub struct MaskFlags {
    /// Probability mass of each pixel's background Gaussian that counts as background.
    #[arg(long, default_value_t = MaskOptions::default().confidence)]
    pub confidence: f64,
    /// Floor on each pixel's background standard deviation, in [0, 1] sample units.
    #[arg(long, default_value_t = MaskOptions::default().min_sigma)]
    pub min_sigma: f32,
    /// Radius in pixels of the morphological open-then-close clean-up; 0 turns it off.
    #[arg(long, id = "clean_radius", default_value_t = MaskOptions::default().clean_radius)]
    pub clean: usize,
}

/// How features are matched from frame to frame: with or without re-alignment to their window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Refine {
    /// Re-align each feature to its original window by an affine warp after every frame.
    Affine,
    /// Frame-to-frame Lucas-Kanade only (drifts over long clips).
    None,
}

#[derive(Debug, Args)]
pub struct TrackArgs {
    #[command(flatten)]
    pub input: ClipAndBackground,
    /// Output folder: tracks.json is written into it.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write overlay pictures into this folder (overlay/ and dots/).
    #[arg(long)]
    pub overlay: Option<PathBuf>,
    #[command(flatten)]
    pub track: TrackFlags,
}

/// The tracker's options, shared by `track` and `extract`.
#[derive(Debug, Args, Clone)]
pub struct TrackFlags {
    /// Complete tracks to keep.
    #[arg(long, default_value_t = TrackOptions::default().features)]
    pub features: usize,
    /// Candidates followed, as a multiple of --features.
    #[arg(long, id = "candidates_factor", default_value_t = TrackOptions::default().candidates_factor)]
    pub candidates: usize,
    /// Minimum distance between kept features at the first frame, pixels.
    #[arg(long, default_value_t = TrackOptions::default().detect.min_distance)]
    pub min_distance: f32,
    /// Minimum corner response relative to the strongest.
    #[arg(long, default_value_t = TrackOptions::default().detect.quality)]
    pub quality: f32,
    /// Block the structure tensor is summed over (odd).
    #[arg(long, default_value_t = TrackOptions::default().detect.block_size)]
    pub block_size: usize,
    /// Pyramid levels above the full-resolution image.
    #[arg(long, default_value_t = TrackOptions::default().levels)]
    pub levels: usize,
    /// Tracking window side, pixels (odd).
    #[arg(long, id = "half_window", default_value_t = 2 * TrackOptions::default().step.lk.half_window + 1)]
    pub window: usize,
    /// Lucas-Kanade iterations per pyramid level.
    #[arg(long, id = "max_iterations", default_value_t = TrackOptions::default().step.lk.max_iterations)]
    pub iterations: usize,
    /// Lucas-Kanade stops when an update is smaller than this, pixels.
    #[arg(long, default_value_t = TrackOptions::default().step.lk.epsilon)]
    pub epsilon: f32,
    /// Minimum eigenvalue of the spatial gradient matrix per window pixel.
    #[arg(long, default_value_t = TrackOptions::default().step.lk.min_eigen)]
    pub min_eigen: f32,
    /// Forward-backward check: drop a feature whose round trip misses by more, pixels.
    #[arg(long, default_value_t = TrackOptions::default().step.fb_threshold)]
    pub fb_threshold: f32,
    /// Template refinement against drift.
    #[arg(long, value_enum, default_value_t = if TrackOptions::default().step.refine.is_some() { Refine::Affine } else { Refine::None })]
    pub refine: Refine,
    /// Drop a feature whose aligned window's residual exceeds this share of its contrast.
    #[arg(long, default_value_t = crate::track::refine::RefineOptions::default().max_residual)]
    pub max_residual: f32,
    /// Keep every candidate's track, with null after it is lost, not only complete ones.
    #[arg(long, id = "keep_partial")]
    pub all_tracks: bool,
    /// Remove the camera's motion, estimated from background corners.
    #[arg(long, value_enum, default_value_t = TrackOptions::default().stabilize.into())]
    pub stabilize: StabilizeArg,
    #[command(flatten)]
    pub mask: MaskFlags,
}

#[derive(Debug, Args)]
pub struct ClusterArgs {
    /// tracks.json from `windcap track`.
    pub tracks: PathBuf,
    /// Output folder: hierarchy.json, dendrogram.svg and groups.png are written into it.
    #[arg(long)]
    pub out: PathBuf,
    /// The clip the tracks came from, to draw the groups over its first frame.
    #[arg(long)]
    pub clip: Option<PathBuf>,
    /// Also write the condensed distance matrix here (little-endian f64, SciPy's pdist order).
    #[arg(long)]
    pub save_distances: Option<PathBuf>,
    #[command(flatten)]
    pub cluster: ClusterFlags,
}

/// The cluster stage's options, shared by `cluster` and `extract`.
#[derive(Debug, Args, Clone)]
pub struct ClusterFlags {
    /// How position and velocity-angle distances combine.
    #[arg(long, value_enum, default_value_t = ClusterOptions::default().distance.into())]
    pub distance: CompositeArg,
    /// The merge criterion.
    #[arg(long, value_enum, default_value_t = ClusterOptions::default().linkage.into())]
    pub linkage: LinkageArg,
    /// Reject frames whose mean distance is further than this many standard deviations from the mean.
    #[arg(long, default_value_t = ClusterOptions::default().reject_sigmas)]
    pub reject_sigmas: f64,
    /// Cut the dendrogram into this many terminal groups.
    #[arg(long, conflicts_with = "cut_height")]
    pub groups: Option<usize>,
    /// Cut the dendrogram at this height.
    #[arg(long)]
    pub cut_height: Option<f64>,
    /// Fewest groups the automatic cut may choose.
    #[arg(long, default_value_t = AUTO_GROUPS.0)]
    pub min_groups: usize,
    /// Most groups the automatic cut may choose.
    #[arg(long, default_value_t = AUTO_GROUPS.1)]
    pub max_groups: usize,
    /// Further cuts to keep as levels of detail, for example 4,8,16.
    #[arg(long, value_delimiter = ',')]
    pub lod: Vec<usize>,
}

/// The skeleton stage's options.
#[derive(Debug, Args, Clone)]
pub struct SkeletonFlags {
    /// How the joints are placed and moved: fitted to the tracks, or the paper's construction.
    #[arg(long, value_enum, default_value_t = SkeletonOptions::default().rig.into())]
    pub rig: RigArg,
    /// How the skeleton gets its depth: from the plant's global ellipsoid, or none.
    #[arg(long, value_enum, default_value_t = SkeletonOptions::default().depth.into())]
    pub depth: DepthArg,
    /// The trunk base in the image, pixels (default: the bottom centre of the plant's mask).
    #[arg(long, id = "base_px", value_name = "X,Y", allow_hyphen_values = true)]
    pub base: Option<Numbers<2>>,
    /// The plant's height in metres, which scales pixels to scene units.
    #[arg(long, default_value_t = SkeletonOptions::default().plant_height)]
    pub plant_height: f64,
    /// A plane-edits file (JSON): per branch joint, an angle to turn its motion plane by.
    #[arg(long)]
    pub plane_edits: Option<PathBuf>,
    /// At most this many joints (for game engines): the cut is coarsened until its skeleton fits.
    #[arg(long)]
    pub max_joints: Option<usize>,
    /// The USD time code of the clip's first frame (the studio convention's 1001 by default).
    #[arg(long, default_value_t = STUDIO_FIRST_FRAME)]
    pub start_frame: i64,
    /// The asset's root prim name (made a valid USD identifier).
    #[arg(long, default_value = DEFAULT_NAME)]
    pub name: String,
}

#[derive(Debug, Args)]
pub struct SkeletonArgs {
    /// tracks.json from `windcap track`.
    pub tracks: PathBuf,
    /// hierarchy.json from `windcap cluster` on those tracks.
    #[arg(long)]
    pub hierarchy: PathBuf,
    /// Output folder: skeleton.usda, skeleton.json and skeleton.png are written into it.
    #[arg(long)]
    pub out: PathBuf,
    /// The clip the tracks came from, to draw the skeleton over its first frame.
    #[arg(long)]
    pub clip: Option<PathBuf>,
    #[command(flatten)]
    pub skeleton: SkeletonFlags,
}

#[derive(Debug, Args)]
pub struct ExtractArgs {
    #[command(flatten)]
    pub input: ClipAndBackground,
    /// Output folder: tracks.json, hierarchy.json, skeleton.usda, skeleton.json and pictures.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub track: TrackFlags,
    #[command(flatten)]
    pub cluster: ClusterFlags,
    #[command(flatten)]
    pub skeleton: SkeletonFlags,
}
