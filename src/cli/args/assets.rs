//! The asset commands' arguments: synth-mesh, bind, render, batch, demo, loop, retime and
//! scatter.

use std::path::PathBuf;

use clap::Args;

use crate::author::cycle::LoopOptions;
use crate::author::retime::RetimeOptions;
use crate::author::scatter::ScatterOptions;
use crate::author::wind::WindOptions;
use crate::pipeline::authoring::{DEFAULT_NAME, PATCH_NAME};
use crate::render::frames::RenderOptions;
use crate::render::{mitsuba, povray};
use crate::skin::weights::WeightOptions;
use crate::synth::target::TargetOptions;

use crate::cli::choices::{CameraArg, RendererArg, RetargetArg};
use crate::cli::values::{Numbers, Size};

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

impl From<FitArg> for crate::skin::bind::Placement {
    fn from(fit: FitArg) -> Self {
        match fit {
            FitArg::Height => Self::Height,
            FitArg::Bbox => Self::Bbox,
            FitArg::None => Self::None,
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
    /// The plant's own branches driven by the captured joints, or the captured skeleton itself.
    #[arg(long, value_enum, default_value_t = crate::skin::retarget::DEFAULT_RETARGET.into())]
    pub retarget: RetargetArg,
    /// With --retarget capture: weight falls as (1 / distance) to this power.
    #[arg(long, default_value_t = WeightOptions::default().dropoff)]
    pub dropoff: f64,
    /// With --retarget capture: bones kept per point.
    #[arg(long, default_value_t = WeightOptions::default().max_influences)]
    pub max_influences: usize,
    /// With --retarget capture: passes of weight smoothing over mesh neighbours.
    #[arg(long, default_value_t = WeightOptions::default().smooth)]
    pub smooth: usize,
    /// With --retarget capture: bind every connected piece wholly to its attachment point's strongest bone.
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
    #[arg(long, default_value = mitsuba::DEFAULT_PROGRAM)]
    pub mitsuba: PathBuf,
    /// Mitsuba's variant: scalar_rgb, or llvm_ad_rgb where an LLVM Mitsuba accepts is installed.
    #[arg(long, default_value = mitsuba::DEFAULT_VARIANT)]
    pub mitsuba_variant: String,
    /// The POV-Ray program.
    #[arg(long, default_value = povray::DEFAULT_PROGRAM)]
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
pub struct WindArgs {
    /// The skeleton asset (.usda from extract, skeleton, bind's plant skeleton, loop or retime).
    pub skeleton: PathBuf,
    /// A response model (wind.json) to use instead of fitting one on the asset's animation.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// How long the new motion is, seconds.
    #[arg(long, default_value_t = WindOptions::default().seconds)]
    pub seconds: f64,
    /// The mean wind relative to the capture's: the sway and the lean scale with it.
    #[arg(long, default_value_t = WindOptions::default().strength)]
    pub strength: f64,
    /// Where the wind blows, degrees about +Y from the capture's wind.
    #[arg(long, allow_hyphen_values = true, default_value_t = WindOptions::default().direction_deg)]
    pub direction: f64,
    /// The wind's spread about its mean (gusts and lulls) relative to the capture's: 0 is steady.
    #[arg(long, default_value_t = WindOptions::default().gustiness)]
    pub gustiness: f64,
    #[arg(long, default_value_t = WindOptions::default().seed)]
    pub seed: u64,
    /// Make the motion a seamless loop: the last frame leads into the first.
    #[arg(long = "loop", id = "looped")]
    pub looped: bool,
    /// The new skeleton asset, .usda (its .json beside it; the fitted model as NAME_wind.json).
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
