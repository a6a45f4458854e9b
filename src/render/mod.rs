//! Stage 7, render: batch verification frames of a bound plant, or a patch of them, through
//! Mitsuba 3 or POV-Ray.
//!
//! [`asset`] reads the plants from `windcap bind`'s or `windcap scatter`'s USD (each plant's
//! meshes as the model's, its skeleton as the skeleton model) and deforms them by windcap's own
//! LBS, [`scene`] is the neutral scene of one frame (camera, lights, meshes) with the fixed,
//! turntable and overview cameras, [`looks`] prepares each material's images once for both
//! renderers, [`renderer`] is the one interface over them ([`mitsuba`], [`povray`]: each turns
//! the scene into its files, from templates in `scenes/` or the user's, [`template`], checked
//! for their placeholders) and runs them, [`backend`] the choice of one that options hold, [`frames`] drives the frames (jobs at a time, chunks for a farm,
//! skipping finished frames, EXR and PNG previews, a contact sheet, a movie), and [`farm`]
//! describes the same render as Slurm jobs. Start with [`frames::render_batch`].

pub mod asset;
pub mod backend;
pub mod farm;
pub mod frames;
pub mod looks;
pub mod mitsuba;
pub mod povray;
pub mod renderer;
pub mod scene;
pub mod template;
