//! `windcap wind`: the plant's response to wind learned off the capture, and new wind of any
//! length, strength, direction and gustiness played through it.
//!
//! Each joint's sway is its world rotation away from its mean over the clip, as a rotation
//! vector in the skeleton's frame (x, y, z; +Y up). Each component is a linear system
//! ([`arx`]): an autoregression of order six (three damped modes) with the parent joint's same
//! component, at lags of 0 to 2 frames, as its input, so a child follows its parent with the
//! coherence and lag the clip shows. What the model cannot predict from the past (its
//! innovations) is the wind's push. Its power over every joint, smoothed over half a second, is
//! the wind's envelope ([`gusts`]): its gusts are counted and measured, and each joint's slow
//! sway is regressed on it, which gives the joint's lean per unit of wind and so the pose it
//! would take in still air (the neutral pose).
//!
//! New motion makes a new envelope of stretches of the capture's in a new order (so its gusts
//! are the capture's), stretched about its mean to the capture's spread times the gustiness,
//! drives every joint's model by white noise shaped by it (root first, each child
//! by its own noise and its parent's new sway), adds the lean the envelope gives, and turns
//! the whole sway about +Y by the direction. The response is taken as linear in the wind, as a
//! plant's small sway is: strength S scales the push and the lean by S and leaves the modes,
//! and so the frequencies, as fitted. A loop's forcing is periodic and its models run until
//! their start has died away, so the last period is seamless. Branch lengths never change:
//! only rotations are written.

pub mod arx;
mod fit;
pub mod gusts;
pub mod picture;

use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::author::{joint_positions, largest_displacement};
use crate::error::{Error, Result};
use crate::model::{Cycle, Skeleton, Transform};
use arx::{Arx, Mode};
pub use fit::fit;
use fit::{along, mean_world_rotations};
use gusts::Gusts;

/// `wind.json`'s format and version.
pub const WIND_FORMAT: &str = "windcap-wind";
pub const VERSION: u32 = 1;
/// The fewest seconds of capture a model is fitted on.
pub const MIN_SECONDS: f64 = 4.0;
/// A capture whose every joint sways less than this (radians, RMS) is too still to fit.
pub const STILL_BELOW: f64 = 1e-4;
/// The most frames run before the result starts, so it opens in motion.
const MAX_PRE_ROLL_S: f64 = 30.0;

/// One joint's fitted response.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointResponse {
    pub joint: String,
    /// The capture's sway, radians (RMS of the world rotation's angle from the mean).
    pub sway_rms: f64,
    /// The directions it sways along (unit rotation axes in the skeleton's frame), the one it
    /// sways most along first: uncorrelated in the capture.
    pub axes: [[f64; 3]; 3],
    /// The models of its sway along each of `axes`.
    pub components: [Arx; 3],
    /// The lean per unit of wind envelope, radians about x, y and z.
    pub lean: [f64; 3],
    /// The frequency its sway along its first axis responds to most, Hz.
    pub peak_hz: f64,
    /// The modes of that sway.
    pub modes: Vec<Mode>,
}

/// One level of detail's joints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LevelResponse {
    pub variant: String,
    pub joints: Vec<JointResponse>,
}

/// `wind.json`: a skeleton's response to wind, fitted on its capture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WindModel {
    pub format: String,
    pub version: u32,
    pub fps: f64,
    /// The capture's frames the model was fitted on.
    pub frames: usize,
    /// The median over the joints (weighted by their sway) of the share of their sway's
    /// variance the one-step prediction explains.
    pub explained: f64,
    /// The capture's gusts, as measured on its wind envelope.
    pub gusts: Gusts,
    /// The capture's wind envelope, one value a frame (mean 1): new wind is made of stretches
    /// of it.
    pub envelope: Vec<f64>,
    pub levels: Vec<LevelResponse>,
}

/// The choices of `windcap wind`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindOptions {
    pub seconds: f64,
    /// The mean wind relative to the capture's.
    pub strength: f64,
    /// Degrees about +Y from the capture's wind.
    pub direction_deg: f64,
    /// The wind's spread about its mean relative to the capture's (0: a steady wind).
    pub gustiness: f64,
    pub seed: u64,
    /// Seamless: the last frame leads into the first.
    pub looped: bool,
}

impl Default for WindOptions {
    fn default() -> Self {
        Self { seconds: 60.0, strength: 1.0, direction_deg: 0.0, gustiness: 1.0, seed: 1, looped: false }
    }
}

/// The standard deviation of `values`.
fn spread_of(values: &[f64]) -> f64 {
    let mean = values.iter().sum::<f64>() / values.len().max(1) as f64;
    (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len().max(1) as f64).sqrt()
}

/// `envelope` (mean 1) stretched about its mean to a standard deviation of `spread`, kept above
/// a fiftieth.
fn with_spread(envelope: Vec<f64>, spread: f64) -> Vec<f64> {
    let own = spread_of(&envelope);
    let k = if own > 0.0 { spread / own } else { 0.0 };
    envelope.into_iter().map(|e| (1.0 + k * (e - 1.0)).max(0.02)).collect()
}

/// Reads a `wind.json` written by `windcap wind`.
pub fn read_model(path: &std::path::Path) -> Result<WindModel> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, "read", e))?;
    let model: WindModel = serde_json::from_slice(&bytes)
        .map_err(|e| Error::invalid(path.display(), format!("not a windcap wind model: {e}")))?;
    if model.format != WIND_FORMAT || model.version != VERSION {
        return Err(Error::invalid(
            path.display(),
            format!("format '{}' version {}, expected '{WIND_FORMAT}' version {VERSION}", model.format, model.version),
        ));
    }
    let finite = |a: &Arx| a.ar.iter().chain(&a.from_parent).chain([&a.sigma]).all(|v| v.is_finite());
    let gusts_ok = !model.envelope.is_empty() && model.envelope.iter().all(|v| v.is_finite() && *v >= 0.0);
    let joints_ok = model.levels.iter().flat_map(|l| &l.joints).all(|j| {
        j.components.iter().all(|c| finite(c) && c.ar.len() == arx::AR_ORDER && c.sigma >= 0.0)
            && j.lean.iter().all(|v| v.is_finite())
    });
    if !(gusts_ok && joints_ok && model.fps.is_finite() && model.fps > 0.0) {
        return Err(Error::invalid(
            path.display(),
            "a value is out of range (negative, not finite or of the wrong count)",
        ));
    }
    Ok(model)
}

/// The checks on `o` and on `model` against `skeleton`.
fn check(skeleton: &Skeleton, model: &WindModel, o: &WindOptions) -> Result<usize> {
    let bad = |name: &str, why: String| Err(Error::option(name, why));
    if !(o.seconds.is_finite() && o.seconds > 0.0) {
        return bad("seconds", format!("{} is not a length above 0", o.seconds));
    }
    if !(o.strength.is_finite() && o.strength >= 0.0) {
        return bad("strength", format!("{} is not a strength of 0 or more", o.strength));
    }
    if !(o.gustiness.is_finite() && o.gustiness >= 0.0) {
        return bad("gustiness", format!("{} is not a gustiness of 0 or more", o.gustiness));
    }
    if !o.direction_deg.is_finite() {
        return bad("direction", format!("{} is not an angle", o.direction_deg));
    }
    let frames = (o.seconds * skeleton.fps).round() as usize;
    if frames < 2 {
        return bad("seconds", format!("{} s at {} fps is fewer than two frames", o.seconds, skeleton.fps));
    }
    let variants: Vec<&Skeleton> = skeleton.variants().collect();
    let matches = model.levels.len() == variants.len()
        && model.levels.iter().zip(&variants).all(|(l, v)| {
            l.variant == v.variant
                && l.joints.len() == v.joints.len()
                && l.joints.iter().zip(&v.joints).all(|(a, b)| a.joint == b.name)
        });
    if !matches {
        return Err(Error::invalid("model", "its levels and joints are not the skeleton's: it was fitted on another"));
    }
    Ok(frames)
}

/// A seed for level `level` of `seed`'s draw.
fn level_seed(seed: u64, level: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(level as u64 + 1)
}

/// New sway `[joint][frame]` of `level`'s models (world rotation vectors, without the lean),
/// driven by `envelope` times `strength`, over `periods` repeats of its noise when looped.
fn drive(
    level: &LevelResponse,
    parents: &[Option<usize>],
    envelope: &[f64],
    strength: f64,
    periods: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<Vector3<f64>>> {
    let n = envelope.len();
    let mut out: Vec<Vec<Vector3<f64>>> = Vec::with_capacity(level.joints.len());
    for (j, joint) in level.joints.iter().enumerate() {
        let mut sway = vec![Vector3::zeros(); n * periods];
        for (m, axis) in joint.components.iter().zip(&joint.axes) {
            let axis = Vector3::from(*axis);
            let noise: Vec<f64> = (0..n).map(|_| StandardNormal.sample(rng)).collect();
            let forcing: Vec<f64> =
                (0..n * periods).map(|t| strength * m.sigma * envelope[t % n] * noise[t % n]).collect();
            let parent = parents[j].map(|p| along(&out[p], &axis));
            for (v, x) in sway.iter_mut().zip(m.run(&forcing, parent.as_deref())) {
                *v += axis * x;
            }
        }
        out.push(sway);
    }
    out
}

/// Replaces `skeleton`'s animation (every level of detail) by `o.seconds` of new motion from
/// `model`. Returns the largest step a joint makes between frames and, for a loop, the seam's.
pub fn synthesize(skeleton: &mut Skeleton, model: &WindModel, o: &WindOptions) -> Result<(f64, f64)> {
    let frames = check(skeleton, model, o)?;
    let fps = skeleton.fps;
    // Long enough for the slowest mode to die away to a thousandth.
    let slowest = model.levels[0]
        .joints
        .iter()
        .flat_map(|j| j.components.iter().map(|c| arx::largest_pole(&c.ar)))
        .fold(0.0, f64::max)
        .clamp(1e-6, arx::MAX_POLE);
    let settle = ((1e-3f64).ln() / slowest.ln()).ceil().min(MAX_PRE_ROLL_S * fps) as usize;
    let (pre_roll, periods) = if o.looped { (0, 1 + settle.div_ceil(frames)) } else { (settle, 1) };
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let drawn = gusts::resample(&model.envelope, pre_roll + frames, fps, o.looped, &mut rng);
    let envelope = with_spread(drawn, o.gustiness * spread_of(&model.envelope));
    let turn = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), o.direction_deg.to_radians());
    let mut steps = (0.0, 0.0);
    let variants = skeleton.levels_of_detail.len() + 1;
    for li in 0..variants {
        let level = if li == 0 { &mut *skeleton } else { &mut skeleton.levels_of_detail[li - 1] };
        let response = &model.levels[li];
        let parents = level.parents();
        let mut level_rng = ChaCha8Rng::seed_from_u64(level_seed(o.seed, li));
        let sway = drive(response, &parents, &envelope, o.strength, periods, &mut level_rng);
        let means = mean_world_rotations(level);
        let translations: Vec<Vector3<f64>> = (0..level.joints.len())
            .map(|j| level.local.iter().map(|p| p[j].translation).sum::<Vector3<f64>>() / level.frames() as f64)
            .collect();
        let neutral: Vec<UnitQuaternion<f64>> = response
            .joints
            .iter()
            .zip(&means)
            .map(|(r, m)| UnitQuaternion::from_scaled_axis(-Vector3::from(r.lean)) * m)
            .collect();
        let skip = sway.first().map_or(0, Vec::len) - frames;
        let poses: Vec<Vec<Transform>> = (0..frames)
            .map(|f| {
                let t = skip + f;
                let push = o.strength * envelope[(pre_roll + f).min(envelope.len() - 1)];
                let world: Vec<UnitQuaternion<f64>> = (0..response.joints.len())
                    .map(|j| {
                        let v = sway[j][t] + Vector3::from(response.joints[j].lean) * push;
                        UnitQuaternion::from_scaled_axis(turn * v) * neutral[j]
                    })
                    .collect();
                (0..world.len())
                    .map(|j| Transform {
                        translation: translations[j],
                        rotation: parents[j].map_or(world[j], |p| world[p].inverse() * world[j]),
                    })
                    .collect()
            })
            .collect();
        if li == 0 {
            steps = largest_steps(&parents, &poses);
        }
        level.set_local_poses(poses);
        level.cycle = o.looped.then_some(Cycle {
            repeats: 1,
            source_first_frame: 0,
            blend_frames: 0,
            cut_jump: steps.1,
            residual_jump: steps.1,
        });
    }
    Ok(steps)
}

/// The largest step any joint makes between two frames of `poses`, and between the last and
/// the first.
fn largest_steps(parents: &[Option<usize>], poses: &[Vec<Transform>]) -> (f64, f64) {
    let positions: Vec<Vec<Vector3<f64>>> = poses.iter().map(|p| joint_positions(parents, p)).collect();
    let inside = positions.windows(2).map(|w| largest_displacement(&w[0], &w[1])).fold(0.0, f64::max);
    let seam = match (positions.first(), positions.last()) {
        (Some(a), Some(b)) => largest_displacement(b, a),
        _ => 0.0,
    };
    (inside, seam)
}

#[cfg(test)]
mod tests;
