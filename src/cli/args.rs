//! What the user typed: the clap (derive) description of every subcommand and flag. Nothing here
//! does work; `cli/mod.rs` resolves these into the library's option structs. Every default is
//! the library's own (its `Default`s and constants), and a flag whose library field has another
//! name carries that field's name as its clap id, so errors naming the field show the flag.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::author::cycle::LoopOptions;
use crate::author::retime::RetimeOptions;
use crate::author::scatter::ScatterOptions;
use crate::cluster::hierarchy::{AUTO_GROUPS, ClusterOptions};
use crate::footage::{FrameRange, STUDIO_FIRST_FRAME};
use crate::mask::MaskOptions;
use crate::pipeline::authoring::{DEFAULT_NAME, PATCH_NAME};
use crate::render::frames::RenderOptions;
use crate::render::renderer::{MITSUBA_PROGRAM, MITSUBA_VARIANT, POVRAY_PROGRAM};
use crate::skeleton::SkeletonOptions;
use crate::skin::weights::WeightOptions;
use crate::synth::SynthOptions;
use crate::synth::target::TargetOptions;
use crate::track::TrackOptions;

pub use super::choices::{
    CameraArg, CompositeArg, DepthArg, FieldOrderArg, LinkageArg, RendererArg, RigArg, StabilizeArg,
};
pub use super::values::{Numbers, Size};

/// windcap: plant motion captured from a single video, retargeted to 3D plant models.
#[derive(Debug, Parser)]
#[command(name = "windcap", version, about, long_about = None)]
pub struct Cli {
    /// Print one JSON object on standard output (what was written, counts, warnings, failed
    /// frames, timing; schemas/run.schema.json), and everything else on standard error.
    #[arg(long, global = true)]
    pub json: bool,
    #[command(subcommand)]
    pub command: Command,
}

impl Command {
    /// The input the command runs on, as typed: what its outputs record as their source.
    pub fn source(&self) -> Option<&std::path::Path> {
        match self {
            Command::Mask(a) => Some(&a.input.clip.clip),
            Command::Track(a) => Some(&a.input.clip.clip),
            Command::Extract(a) => Some(&a.input.clip.clip),
            Command::Cluster(a) => Some(&a.tracks),
            Command::Skeleton(a) => Some(&a.tracks),
            Command::Bind(a) => Some(&a.skeleton),
            Command::Render(a) => Some(&a.asset),
            Command::Loop(a) => Some(&a.skeleton),
            Command::Retime(a) => Some(&a.skeleton),
            Command::Scatter(a) => Some(&a.plant),
            Command::Batch(a) => Some(&a.manifest),
            Command::Synth(_) | Command::SynthMesh(_) | Command::Demo(_) => None,
        }
    }

    /// The subcommand's name, as typed.
    pub fn name(&self) -> &'static str {
        match self {
            Command::Synth(_) => "synth",
            Command::Mask(_) => "mask",
            Command::Track(_) => "track",
            Command::Cluster(_) => "cluster",
            Command::Skeleton(_) => "skeleton",
            Command::SynthMesh(_) => "synth-mesh",
            Command::Bind(_) => "bind",
            Command::Render(_) => "render",
            Command::Loop(_) => "loop",
            Command::Retime(_) => "retime",
            Command::Scatter(_) => "scatter",
            Command::Extract(_) => "extract",
            Command::Demo(_) => "demo",
            Command::Batch(_) => "batch",
        }
    }
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Render a synthetic wind-blown shrub clip, its background clip and its ground truth.
    Synth(SynthArgs),
    /// Separate the plant from the background: per-frame masks and masked frames.
    Mask(MaskArgs),
    /// Follow features on the plant through the whole clip: tracks.json and overlays.
    Track(TrackArgs),
    /// Group tracked features into branches: hierarchy.json, the dendrogram and a picture.
    Cluster(ClusterArgs),
    /// Build the animated skeleton of a clustered clip: skeleton.usda and skeleton.json.
    Skeleton(SkeletonArgs),
    /// Make a procedural target shrub mesh to bind (OBJ, glTF, PLY and USD).
    SynthMesh(SynthMeshArgs),
    /// Bind a plant mesh to an extracted skeleton: a skinned, animated USD plant.
    Bind(BindArgs),
    /// Render verification frames of a bound plant through Mitsuba 3 or POV-Ray.
    Render(RenderArgs),
    /// Make a skeleton's animation a seamless loop: the closest pair of frames, cross-faded.
    Loop(LoopArgs),
    /// Scale, mirror or retime a skeleton's animation.
    Retime(RetimeArgs),
    /// Plant many instances of a bound plant on the ground, each with its own timing and sway.
    Scatter(ScatterArgs),
    /// Footage to a USD asset in one go: mask, track, cluster and skeleton.
    Extract(ExtractArgs),
    /// A manifest of clips through the pipeline (extract, loop, bind, render), with a summary.
    Batch(BatchArgs),
    /// Run every stage on a synthetic clip, end to end.
    Demo(DemoArgs),
}

/// How to read a clip: a folder of frames, a pattern such as `plate.%04d.exr`, or a video.
#[derive(Debug, Args, Clone)]
pub struct ClipArgs {
    /// The plant clip: a folder of frames, a frame pattern (plate.%04d.exr) or a video file.
    pub clip: PathBuf,
    /// Only these frame numbers, inclusive (for example 1001-1100).
    #[arg(long, value_name = "FIRST-LAST")]
    pub frames: Option<FrameRange>,
    /// Frame rate of image sequences (default 25), or instead of the video's own.
    #[arg(long)]
    pub fps: Option<f64>,
    /// Split interlaced frames into two fields each, doubling the frame rate.
    #[arg(long, value_name = "FIELD_ORDER", num_args = 0..=1, default_missing_value = "top")]
    pub deinterlace: Option<FieldOrderArg>,
}

/// A plant clip and its background, as every stage that masks reads them.
#[derive(Debug, Args, Clone)]
pub struct ClipAndBackground {
    #[command(flatten)]
    pub clip: ClipArgs,
    /// A background-only clip (same camera), or `median` (default: segment by colour and motion).
    #[arg(long)]
    pub background: Option<PathBuf>,
    /// The plant's matte: a still or a sequence of a frame per frame, white = plant.
    #[arg(long, conflicts_with = "background")]
    pub matte: Option<PathBuf>,
}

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
pub struct SynthMeshArgs {
    /// Output folder: shrub.obj (with shrub.mtl), shrub.glb, shrub.ply and shrub.usda are written into it.
    #[arg(long)]
    pub out: PathBuf,
    /// Roughly how many triangles (20,000 to over 1,000,000).
    #[arg(long, default_value_t = TargetOptions::default().triangles)]
    pub triangles: usize,
    /// Branch generations above the trunk.
    #[arg(long, default_value_t = TargetOptions::default().levels)]
    pub levels: usize,
    #[arg(long, default_value_t = TargetOptions::default().seed)]
    pub seed: u64,
    /// Write shrub.usda's leaves as a point instancer of three leaf-card prototypes (the OBJ,
    /// glTF and PLY hold the same cards as meshes).
    #[arg(long)]
    pub instanced_leaves: bool,
}

/// How `bind` places the skeleton on the mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FitArg {
    /// The skeleton's base on the mesh's lowest centre, scaled to the mesh's height.
    Height,
    /// The skeleton's bounding box onto the mesh's.
    Bbox,
    /// As it is.
    None,
}

impl FitArg {
    /// The choice that names `placement` (a matrix is `--skeleton-transform`'s).
    fn of(placement: &crate::skin::bind::Placement) -> FitArg {
        use crate::skin::bind::Placement;
        match placement {
            Placement::Bbox => FitArg::Bbox,
            Placement::None => FitArg::None,
            Placement::Height | Placement::Matrix(_) => FitArg::Height,
        }
    }
}

#[derive(Debug, Args)]
pub struct BindArgs {
    /// skeleton.usda from `windcap extract` or `windcap skeleton` (skeleton.json beside it is read).
    #[arg(long)]
    pub skeleton: PathBuf,
    /// The plant mesh: .obj, .gltf, .glb, .ply, .usd, .usda, .usdc or .usdz.
    #[arg(long)]
    pub mesh: PathBuf,
    /// The bound plant, .usda.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, id = "placement", value_enum, default_value_t = FitArg::of(&crate::skin::bind::DEFAULT_PLACEMENT))]
    pub fit: FitArg,
    /// A world-from-skeleton matrix instead of --fit: 16 numbers, row-major as a .usda matrix4d.
    #[arg(long, id = "world_from_skel", allow_hyphen_values = true, value_name = "M00,...,M33")]
    pub skeleton_transform: Option<Numbers<16>>,
    /// Weight falls as (1 / distance) to this power.
    #[arg(long, default_value_t = WeightOptions::default().dropoff)]
    pub dropoff: f64,
    /// Bones kept per point.
    #[arg(long, default_value_t = WeightOptions::default().max_influences)]
    pub max_influences: usize,
    /// Passes of weight smoothing over mesh neighbours.
    #[arg(long, default_value_t = WeightOptions::default().smooth)]
    pub smooth: usize,
    /// Bind every connected piece (a leaf card) wholly to its attachment point's strongest bone.
    #[arg(long)]
    pub rigid_parts: bool,
    /// Write the skeleton into the output instead of referencing the skeleton file.
    #[arg(long)]
    pub flatten: bool,
    /// Also write a skinned, animated glTF binary (.glb) for real-time engines.
    #[arg(long)]
    pub gltf: Option<PathBuf>,
    /// Also write the skinned points at these clip frames (0 is the first) as PLY files.
    #[arg(long, value_delimiter = ',')]
    pub bake_frames: Vec<usize>,
    /// The folder for --bake-frames (default: beside --out).
    #[arg(long)]
    pub bake_dir: Option<PathBuf>,
    /// The root prim's name (made a valid USD identifier).
    #[arg(long, default_value = crate::pipeline::bind::DEFAULT_NAME)]
    pub name: String,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The bound plant, from `windcap bind`.
    pub asset: PathBuf,
    #[arg(long, value_enum, default_value_t = RendererArg::from(RenderOptions::default().renderer.kind()))]
    pub renderer: RendererArg,
    #[arg(long, value_enum, default_value_t = RenderOptions::default().camera.into())]
    pub camera: CameraArg,
    /// Frames by time code: 1001-1150, or 1001-1150x5 for every fifth (default: all).
    #[arg(long, value_name = "FIRST-LAST[xSTEP]")]
    pub frames: Option<crate::render::frames::FrameSpec>,
    /// Image size, WIDTHxHEIGHT.
    #[arg(long, default_value_t = Size([RenderOptions::default().width, RenderOptions::default().height]), value_name = "WIDTHxHEIGHT")]
    pub resolution: Size<usize>,
    /// Samples per pixel (POV-Ray: anti-aliasing depth about its square root).
    #[arg(long, default_value_t = RenderOptions::default().spp)]
    pub spp: usize,
    /// Renderer processes at once.
    #[arg(long, default_value_t = RenderOptions::default().jobs)]
    pub jobs: usize,
    /// Render frames again even where their outputs are complete.
    #[arg(long)]
    pub force: bool,
    /// Split the frames into chunks of this many (independent farm tasks).
    #[arg(long)]
    pub chunk: Option<usize>,
    /// Render only this chunk of --chunk (0 is the first).
    #[arg(long, requires = "chunk")]
    pub chunk_index: Option<usize>,
    /// Remove each frame's scene files (scenes/NNNN/) once it has rendered (a failed frame's stay).
    #[arg(long)]
    pub discard_scenes: bool,
    /// Write a farm script instead: `--emit-jobs slurm render.sh`, a Slurm array, a task a chunk.
    #[arg(long, num_args = 2, value_names = ["KIND", "SCRIPT"])]
    pub emit_jobs: Option<Vec<String>>,
    /// The Mitsuba 3 program (default: mitsuba on PATH).
    #[arg(long, default_value = MITSUBA_PROGRAM)]
    pub mitsuba: PathBuf,
    /// Mitsuba's variant: scalar_rgb, or llvm_ad_rgb where an LLVM Mitsuba accepts is installed.
    #[arg(long, default_value = MITSUBA_VARIANT)]
    pub mitsuba_variant: String,
    /// The POV-Ray program.
    #[arg(long, default_value = POVRAY_PROGRAM)]
    pub povray: PathBuf,
    /// A scene template instead of windcap's (a copy of scenes/mitsuba.xml or scenes/povray.pov).
    #[arg(long)]
    pub scene_template: Option<PathBuf>,
    /// Also assemble the previews into DIR/movie.mp4 with ffmpeg.
    #[arg(long)]
    pub movie: bool,
    /// Render nothing: make the contact sheet (and with --movie the movie) of the frames already
    /// rendered into --out, as a farm's last job does; a frame asked for and missing fails (exit 4).
    #[arg(long, conflicts_with_all = ["chunk_index", "emit_jobs", "force"])]
    pub assemble: bool,
    /// Output folder: frame.NNNN.exr and .png, contact_sheet.png, scenes/NNNN/, logs/.
    #[arg(long)]
    pub out: PathBuf,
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

#[derive(Debug, Args)]
pub struct BatchArgs {
    /// The manifest (JSON, or TOML by its .toml extension; schemas/batch.schema.json): the clips
    /// and what to make of each.
    pub manifest: PathBuf,
    /// Output folder: a folder per clip, summary.json and summary.html.
    #[arg(long)]
    pub out: PathBuf,
    /// Clips run at once.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Write Slurm scripts instead (`--emit-jobs slurm`): an array per stage, a task a clip,
    /// into OUT/slurm/, with submit.sh.
    #[arg(long, value_name = "KIND", conflicts_with = "stage")]
    pub emit_jobs: Option<String>,
    /// Run one stage only (extract, loop, bind, render: of --clip-index; or summary), as a
    /// farm task does.
    #[arg(long)]
    pub stage: Option<String>,
    /// The clip (0 is the manifest's first) of --stage.
    #[arg(long, requires = "stage")]
    pub clip_index: Option<usize>,
}

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value_os_t = crate::pipeline::demo::DemoOptions::default().out)]
    pub out: PathBuf,
    #[arg(long, default_value_t = crate::pipeline::demo::DemoOptions::default().seed)]
    pub seed: u64,
    /// Frames of the synthetic clip.
    #[arg(long, default_value_t = crate::pipeline::demo::DemoOptions::default().frames)]
    pub frames: usize,
}

#[derive(Debug, Args)]
pub struct LoopArgs {
    /// The skeleton asset (.usda from extract, skeleton or retime; its .json beside it is read).
    pub skeleton: PathBuf,
    /// The cycle's length, frames.
    #[arg(long, default_value_t = LoopOptions::default().length)]
    pub length: usize,
    /// How far the cycle may stray from --length for a closer seam, frames (default a tenth).
    #[arg(long)]
    pub tolerance: Option<usize>,
    /// Frames cross-faded at the end of the cycle into the frames before its start.
    #[arg(long, default_value_t = LoopOptions::default().blend)]
    pub blend: usize,
    /// How many times the USD file repeats the cycle (`windcap scatter`'s offsets need 2).
    #[arg(long, default_value_t = LoopOptions::default().repeats)]
    pub repeats: usize,
    /// The looped skeleton asset, .usda (a .json of the same name is written beside it).
    #[arg(long)]
    pub out: PathBuf,
    /// The asset's root prim name (made a valid USD identifier).
    #[arg(long, default_value = DEFAULT_NAME)]
    pub name: String,
}

#[derive(Debug, Args)]
pub struct RetimeArgs {
    /// The skeleton asset (.usda from extract, skeleton or loop; its .json beside it is read).
    pub skeleton: PathBuf,
    /// Sway strength: 0 holds the rest (mean) pose, 1 is the footage, 2 twice its sway.
    #[arg(long, default_value_t = RetimeOptions::default().strength)]
    pub strength: f64,
    /// Mirror the sway left to right, so the wind blows the other way.
    #[arg(long)]
    pub mirror: bool,
    /// Playback speed: 2 plays twice as fast, 0.5 half as fast (resampled by slerp).
    #[arg(long, default_value_t = RetimeOptions::default().speed)]
    pub speed: f64,
    /// The retimed skeleton asset, .usda (a .json of the same name is written beside it).
    #[arg(long)]
    pub out: PathBuf,
    /// The asset's root prim name (made a valid USD identifier).
    #[arg(long, default_value = DEFAULT_NAME)]
    pub name: String,
}

#[derive(Debug, Args)]
pub struct ScatterArgs {
    /// The bound plant (.usda from `windcap bind`), best bound to a loop (`windcap loop`).
    pub plant: PathBuf,
    /// How many plants.
    #[arg(long, default_value_t = ScatterOptions::default().count)]
    pub count: usize,
    /// The ground area, WIDTHxDEPTH metres, centred on the origin.
    #[arg(long, default_value_t = Size(ScatterOptions::default().area), value_name = "WIDTHxDEPTH")]
    pub area: Size<f64>,
    #[arg(long, default_value_t = ScatterOptions::default().seed)]
    pub seed: u64,
    /// The least distance between two plants, metres (default 0.75 sqrt(area / count)).
    #[arg(long)]
    pub spacing: Option<f64>,
    /// Each plant's scale is 1 plus a uniform draw in +-this.
    #[arg(long, default_value_t = ScatterOptions::default().scale_jitter)]
    pub scale_jitter: f64,
    /// Each plant's sway strength is 1 plus a uniform draw in +-this (0: the footage's sway).
    #[arg(long, default_value_t = ScatterOptions::default().strength_jitter)]
    pub strength_jitter: f64,
    /// Where levels of detail are judged from, X,Y,Z metres (default 1.6 m up, in front).
    #[arg(long, allow_hyphen_values = true, value_name = "X,Y,Z")]
    pub camera: Option<Numbers<3>>,
    /// Distances at which each level of detail gives way to the next, metres (default: even).
    #[arg(long, value_delimiter = ',', value_name = "D1,D2,...")]
    pub lod_distances: Option<Vec<f64>>,
    /// The patch's length, frames (default the loop's cycle, or the whole clip).
    #[arg(long)]
    pub frames: Option<usize>,
    /// The patch, .usda (patch.json of the same name, listing the instances, is written beside it).
    #[arg(long)]
    pub out: PathBuf,
    /// The root prim's name (made a valid USD identifier).
    #[arg(long, default_value = PATCH_NAME)]
    pub name: String,
}
