//! What the user typed: the clap (derive) description of every subcommand and flag. Nothing here
//! does work; `cli/mod.rs` resolves these into the library's option structs. Every default is
//! the library's own (its `Default`s and constants), and a flag whose library field has another
//! name carries that field's name as its clap id, so errors naming the field show the flag.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::footage::FrameRange;

pub use crate::cli::choices::{
    CameraArg, CompositeArg, DepthArg, FieldOrderArg, LinkageArg, RendererArg, RigArg, StabilizeArg,
};
pub use crate::cli::values::{Numbers, Size};

mod assets;
mod capture;

pub use assets::*;
pub use capture::*;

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
            Command::Wind(a) => Some(&a.skeleton),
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
            Command::Wind(_) => "wind",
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
    /// New wind for a skeleton: its response fitted on its capture, driven by wind of any length,
    /// strength, direction and gustiness.
    Wind(WindArgs),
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
