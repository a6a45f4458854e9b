//! windcap: plant motion captured from a single video of a shrub in wind, retargeted to 3D
//! plant models (after Diener, Reveret and Fiume, "Hierarchical retargetting of 2D motion
//! fields to the animation of 3D plant models", SCA 2006).
//!
//! The pipeline, one module per stage, data flowing one way:
//!
//! ```text
//! footage --> mask --> track --> cluster --> skeleton --> usd
//!  frames     plant    feature    branch      joints      UsdSkel
//!  of a clip  pixels   tracks     hierarchy   + motion    Skeleton + SkelAnimation
//!
//! mesh --> skin --> render          skeleton asset --> author --> skeleton asset, patch
//! plant    bound    verification                      loop, retime, scatter
//! meshes   plant    frames
//! ```
//!
//! - [`footage`]: clips from image sequences, EXR, patterns and video (ffmpeg), streamed.
//! - [`mask`]: the per-pixel Gaussian background model; background pixels set to black.
//! - [`track`]: Shi-Tomasi features followed by pyramidal Lucas-Kanade with template refinement.
//! - [`cluster`]: the composite motion distance, Ward's dendrogram, its cuts and levels of detail.
//! - [`skeleton`]: the animated branch skeleton: group ellipses, alpha, depth, rotation curves.
//! - [`usd`]: the skeleton, the bound plant and the patch written as USD text.
//! - [`mesh`], [`skin`], [`render`]: plant meshes read, bound to the skeleton, rendered.
//! - [`author`]: the captured motion looped, scaled, mirrored, retimed and planted many times.
//! - [`synth`]: a synthetic wind-blown shrub clip with exact ground truth, for the demo and tests.
//!
//! [`cli`] turns a command line into calls of these; [`error`] is the one error type;
//! [`output`] writes every file atomically.

pub mod author;
pub mod cli;
pub mod cluster;
pub mod error;
pub mod footage;
pub mod mask;
pub mod mesh;
pub mod numeric;
pub mod output;
pub mod palette;
pub mod pipeline;
pub mod progress;
pub mod render;
pub mod skeleton;
pub mod skin;
pub mod synth;
pub mod track;
pub mod usd;

pub use error::{Error, ErrorKind, Result};
