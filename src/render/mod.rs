//! Stage 7, render: batch verification frames of a bound plant through Mitsuba 3 or POV-Ray.
//!
//! [`asset`] reads the plant from `windcap bind`'s USD and deforms it by windcap's own LBS,
//! [`scene`] is the neutral scene of one frame (camera, lights, meshes) with the fixed and
//! turntable cameras, [`backends`] turns it into each renderer's files (templates in `scenes/`)
//! and runs the renderer, and [`batch`] drives the frames: jobs at a time, skipping finished
//! frames, EXR and PNG previews, a contact sheet.

pub mod asset;
pub mod backends;
pub mod batch;
pub mod scene;
