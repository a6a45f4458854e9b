//! windcap: plant motion captured from a single video of a shrub in wind, retargeted to 3D
//! plant models (after Diener, Reveret and Fiume, "Hierarchical retargetting of 2D motion
//! fields to the animation of 3D plant models", SCA 2006).
//!
//! The pipeline, one module per stage, data flowing one way:
//!
//! ```text
//! footage --> mask --> track --> cluster --> skeleton --+--> usd     UsdSkel: Skeleton + SkelAnimation
//!  frames     plant    feature    branch      joints    |
//!  of a clip  pixels   tracks     hierarchy   + motion  +--> skin --> render    verification frames
//!                                                       |     ^
//!                                                       |    mesh               plant meshes in
//!                                                       +--> author             loop, retime, scatter
//! ```
//!
//! One model of the animated skeleton, [`model::Skeleton`] (below the stages), is what every
//! stage after `skeleton` reads and writes; [`pipeline`] is one library function per command over resolved
//! options, and the only layer that sees every stage.
//!
//! - [`footage`]: clips from image sequences, EXR, patterns and video (ffmpeg), streamed.
//! - [`mask`]: the per-pixel Gaussian background model; background pixels set to black.
//! - [`track`]: Shi-Tomasi features followed by pyramidal Lucas-Kanade with template refinement.
//! - [`cluster`]: the composite motion distance, Ward's dendrogram, its cuts and levels of detail.
//! - [`skeleton`]: the animated branch skeleton: group ellipses, alpha, depth, rotation curves.
//! - [`model`]: the one skeleton model, and [`report`] the capture report of an extract.
//! - [`usd`]: the skeleton, the bound plant and the patch written as USD text; the one USD reader.
//! - [`mesh`], [`skin`], [`render`]: plant meshes read, bound to the skeleton, rendered.
//! - [`author`]: the captured motion looped, scaled, mirrored, retimed and planted many times.
//! - [`synth`]: a synthetic wind-blown shrub clip with exact ground truth, for the demo and tests.
//!
//! [`pipeline`] runs the stages for each command, [`cli`] turns a command line into a call of it;
//! [`error`] is the one error type; [`output`] writes every file atomically; [`numeric`],
//! [`similarity`], [`bounds`], [`unionfind`], [`colour`] and [`palette`] are small kernels
//! shared by stages that do not depend on each other; [`report`] is the capture report of a whole extract; [`farm`] writes every Slurm script.

pub mod author;
pub mod bounds;
pub mod cli;
pub mod cluster;
pub mod colour;
pub mod error;
pub mod farm;
pub mod ffmpeg;
pub mod footage;
pub mod json_layout;
pub mod mask;
pub mod mesh;
pub mod model;
pub mod numeric;
pub mod output;
pub mod palette;
pub mod pipeline;
pub mod plant;
pub mod profile;
pub mod progress;
pub mod provenance;
pub mod render;
pub mod report;
pub mod similarity;
pub mod skeleton;
pub mod skin;
pub mod synth;
pub mod track;
pub mod unionfind;
pub mod usd;

pub use error::{Error, ErrorKind, Result};

// The unit tests count allocations as the program does (the profile's peaks).
#[cfg(test)]
#[global_allocator]
static ALLOCATOR: profile::Counting = profile::Counting;
