//! Fitting the response model: each joint's sway, its principal axes, its ARX models, the
//! wind's envelope from their innovations, and the lean.

use nalgebra::{UnitQuaternion, Vector3};

use super::arx::{self, Arx};
use super::gusts;
use super::{JointResponse, LevelResponse, MIN_SECONDS, STILL_BELOW, VERSION, WIND_FORMAT, WindModel};
use crate::author::mean_rotation;
use crate::error::{Error, Result};
use crate::model::{Skeleton, compute_world_transforms};

/// A joint's three fitted models and their innovations.
type Fitted = [(Arx, Vec<f64>); 3];

/// Each joint's world rotation at every frame of `level`.
fn world_rotations(level: &Skeleton) -> Vec<Vec<UnitQuaternion<f64>>> {
    let parents = level.parents();
    level.local.iter().map(|p| compute_world_transforms(&parents, p).iter().map(|w| w.rotation).collect()).collect()
}

/// `[joint][frame]` sway of `level` from each joint's mean world rotation (rotation vectors),
/// and those means.
pub(super) fn sways(level: &Skeleton) -> (Vec<Vec<Vector3<f64>>>, Vec<UnitQuaternion<f64>>) {
    let world = world_rotations(level);
    let joints = level.joints.len();
    let means = means_of(&world, joints);
    let sway = (0..joints).map(|j| world.iter().map(|w| (w[j] * means[j].inverse()).scaled_axis()).collect()).collect();
    (sway, means)
}

/// Each of `joints` joints' mean over `world` (`[frame][joint]` rotations).
fn means_of(world: &[Vec<UnitQuaternion<f64>>], joints: usize) -> Vec<UnitQuaternion<f64>> {
    (0..joints).map(|j| mean_rotation(world.iter().map(|w| w[j]))).collect()
}

/// Each joint's mean world rotation over `level`'s frames.
pub(super) fn mean_world_rotations(level: &Skeleton) -> Vec<UnitQuaternion<f64>> {
    means_of(&world_rotations(level), level.joints.len())
}

/// The principal axes of `sway`, the one it sways most along first, each signed so that its
/// largest coordinate is positive.
pub(super) fn principal_axes(sway: &[Vector3<f64>]) -> [Vector3<f64>; 3] {
    let scatter: nalgebra::Matrix3<f64> = sway.iter().map(|v| v * v.transpose()).sum();
    let eigen = nalgebra::SymmetricEigen::new(scatter);
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]).then(a.cmp(&b)));
    order.map(|k| {
        let u: Vector3<f64> = eigen.eigenvectors.column(k).into();
        let largest = (0..3).max_by(|&a, &b| u[a].abs().total_cmp(&u[b].abs())).unwrap_or(0);
        if u[largest] < 0.0 { -u } else { u }
    })
}

/// `sway` along `axis`, one value a frame.
pub(super) fn along(sway: &[Vector3<f64>], axis: &Vector3<f64>) -> Vec<f64> {
    sway.iter().map(|v| v.dot(axis)).collect()
}

/// Each joint's three models along its `axes`, fitted on `sway` with its parent's sway along
/// the same axes as input, and their innovations.
fn fit_joints(
    sway: &[Vec<Vector3<f64>>],
    axes: &[[Vector3<f64>; 3]],
    parents: &[Option<usize>],
) -> Result<Vec<Fitted>> {
    (0..sway.len())
        .map(|j| {
            let fitted = [0, 1, 2].map(|c| {
                let parent = parents[j].map(|p| along(&sway[p], &axes[j][c]));
                arx::fit(&along(&sway[j], &axes[j][c]), parent.as_deref())
            });
            match fitted {
                [Some(a), Some(b), Some(c)] => Ok([a, b, c]),
                _ => Err(Error::invalid(
                    "its animation",
                    format!("{} frames are too few to fit a joint's sway", sway[j].len()),
                )),
            }
        })
        .collect()
}

/// A level's models fitted on its sway given the wind `envelope` (mean 1); with none, one is
/// made from a first fit's innovations and returned.
fn fit_level(level: &Skeleton, given: Option<&[f64]>) -> Result<(LevelResponse, Vec<f64>)> {
    let (sway, _) = sways(level);
    let parents = level.parents();
    let fps = level.fps;
    let envelope = match given {
        Some(e) => e.to_vec(),
        None => {
            let axes: Vec<[Vector3<f64>; 3]> = sway.iter().map(|s| principal_axes(s)).collect();
            let first = fit_joints(&sway, &axes, &parents)?;
            // The push's energy over every joint, each component as strong as it is: the
            // small ones (a bent branch's twist) are second order in the wind.
            let mut power = vec![0.0; level.frames()];
            let mut total = 0.0;
            for (model, e) in first.iter().flatten() {
                total += model.sigma * model.sigma;
                power.iter_mut().zip(e).for_each(|(p, v)| *p += v * v);
            }
            power.iter_mut().for_each(|p| *p /= total.max(1e-300));
            gusts::envelope(&power, fps)
        }
    };
    // The lean: the slow sway against the envelope.
    let centred: Vec<f64> = envelope.iter().map(|e| e - 1.0).collect();
    let spread: f64 = centred.iter().map(|e| e * e).sum();
    let leans: Vec<Vector3<f64>> = sway
        .iter()
        .map(|s| {
            Vector3::from([0, 1, 2].map(|c| {
                let slow = gusts::smooth(&s.iter().map(|v| v[c]).collect::<Vec<_>>(), gusts::SMOOTHING_S * fps, false);
                if spread > 0.0 { slow.iter().zip(&centred).map(|(v, e)| v * e).sum::<f64>() / spread } else { 0.0 }
            }))
        })
        .collect();
    let fast: Vec<Vec<Vector3<f64>>> =
        sway.iter().zip(&leans).map(|(s, g)| s.iter().zip(&centred).map(|(v, e)| v - g * *e).collect()).collect();
    let axes: Vec<[Vector3<f64>; 3]> = fast.iter().map(|s| principal_axes(s)).collect();
    // The innovations are the envelope times white noise: the model's sigma is per unit of it.
    let mean_square = envelope.iter().map(|e| e * e).sum::<f64>() / envelope.len() as f64;
    let mut joints: Vec<JointResponse> = fit_joints(&fast, &axes, &parents)?
        .into_iter()
        .enumerate()
        .map(|(j, fitted)| {
            let components = fitted.map(|(mut m, _)| {
                m.sigma /= mean_square.sqrt();
                m
            });
            let rms = (sway[j].iter().map(|v| v.norm_squared()).sum::<f64>() / level.frames() as f64).sqrt();
            JointResponse {
                joint: level.joints[j].name.clone(),
                sway_rms: rms,
                axes: axes[j].map(|u| u.into()),
                peak_hz: arx::peak_frequency(&components[0].ar, fps),
                modes: arx::modes(&components[0].ar, fps),
                components,
                lean: leans[j].into(),
            }
        })
        .collect();
    // A joint its parent carries rigidly (a tip) has no push of its own: its sway's frequencies
    // are its parent's.
    for j in 0..joints.len() {
        if let Some(p) =
            parents[j].filter(|_| joints[j].components.iter().all(|c| c.sigma <= 1e-3 * joints[j].sway_rms))
        {
            joints[j].peak_hz = joints[p].peak_hz;
            joints[j].modes = joints[p].modes.clone();
        }
    }
    Ok((LevelResponse { variant: level.variant.clone(), joints }, envelope))
}

/// Fits the response model of `skeleton` (every level of detail) on its capture.
pub fn fit(skeleton: &Skeleton) -> Result<WindModel> {
    let seconds = skeleton.frames() as f64 / skeleton.fps;
    if seconds.is_nan() || seconds < MIN_SECONDS {
        return Err(Error::invalid(
            "its animation",
            format!(
                "{} frames ({seconds:.1} s) are too short to fit its sway: at least {MIN_SECONDS} s",
                skeleton.frames()
            ),
        ));
    }
    let (main, envelope) = fit_level(skeleton, None)?;
    let most = main.joints.iter().map(|j| j.sway_rms).fold(0.0, f64::max);
    if most.is_nan() || most < STILL_BELOW {
        return Err(Error::invalid(
            "its animation",
            format!("it barely moves (its joints sway by {most:.2e} rad at most): too still to fit"),
        ));
    }
    let measured = gusts::measure(&envelope, skeleton.fps);
    let mut levels = vec![main];
    for v in &skeleton.levels_of_detail {
        levels.push(fit_level(v, Some(&envelope))?.0);
    }
    Ok(WindModel {
        format: WIND_FORMAT.to_string(),
        version: VERSION,
        fps: skeleton.fps,
        frames: skeleton.frames(),
        explained: weighted_median(&levels[0].joints),
        gusts: measured,
        envelope,
        levels,
    })
}

/// The median over `joints`, each weighted by its sway, of the mean of its three components'
/// explained shares.
fn weighted_median(joints: &[JointResponse]) -> f64 {
    let mut pairs: Vec<(f64, f64)> =
        joints.iter().map(|j| (j.components.iter().map(|c| c.explained).sum::<f64>() / 3.0, j.sway_rms)).collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = pairs.iter().map(|p| p.1).sum();
    let mut run = 0.0;
    for (v, w) in &pairs {
        run += w;
        if run >= 0.5 * total {
            return *v;
        }
    }
    pairs.last().map_or(0.0, |p| p.0)
}
