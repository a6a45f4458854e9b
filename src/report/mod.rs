//! The capture report: how much of the footage's motion the rig reproduces, measured without
//! any truth, so a user can tell a good capture from a bad one at a glance.
//!
//! Each clustered feature is carried by its replica point on its group's tip joint, as
//! `skeleton.usda` binds it, skinned at every frame (UsdSkel's `W_t B^-1`) and projected back
//! into the image with the skeleton's own pixel scale (depth dropped: the footage is seen from
//! the front). Against the feature's stabilised track `p_t`, over all features and frames:
//!
//! - `explained`: the share of the features' motion energy the rig reproduces,
//!   `1 - sum |p_rig - p|^2 / sum |p - p_0|^2`;
//! - `beyond_one_similarity`: the share of what one rigid plant leaves, `1 - SSE_rig /
//!   SSE_one`, where `SSE_one` is one 2D similarity per frame fitted to all features by least
//!   squares (below 0 the rig does worse than that single similarity).
//!
//! Beside the rig's, the same two figures for one free similarity per group and frame (the best
//! any rig with these groups can do) and for the one similarity itself.
//!
//! In: the tracks, the hierarchy, the fit of the chosen cut and its skeleton model. Out: a
//! [`Report`], written as `report.json` (schema `schemas/report.schema.json`).

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

pub mod picture;
mod summary;

use crate::cluster::hierarchy::Hierarchy;
use crate::numeric::percentile;
use crate::similarity::residuals_from_first;
use crate::skeleton::topology::NodeKind;
use crate::skeleton::{JointKind, Skeleton, SkeletonFit};
use crate::track::Tracks;

/// The identifier in `report.json`'s `format` field.
pub const FORMAT: &str = "windcap-report";

/// The capture report.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Report {
    pub format: String,
    pub version: u32,
    /// See [`grade`].
    pub grade: Grade,
    /// Why the grade is not `"good"`, in words.
    pub concerns: Vec<String>,
    pub frames: usize,
    pub fps: f64,
    pub timing: Timing,
    /// The animation's span, `(frames - 1) / fps`, seconds; for resampled footage, the filmed
    /// duration.
    pub duration_s: f64,
    /// The mean share of the frame the plant's mask covers.
    pub coverage: f64,
    pub features: FeatureCounts,
    pub camera: CameraReport,
    pub groups: usize,
    pub joints: usize,
    pub fidelity: Fidelity,
    /// Per terminal group: its features and the rig's and the group similarity's RMS error.
    pub per_group: Vec<GroupFidelity>,
    /// Per clustered feature: its group and the rig's RMS error over the frames, pixels.
    pub per_feature: Vec<FeatureFidelity>,
}

/// How good a capture is, at a glance.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Grade {
    Good,
    Fair,
    Poor,
}

impl Grade {
    /// The grade as `report.json` writes it.
    pub fn name(self) -> &'static str {
        match self {
            Grade::Good => "good",
            Grade::Fair => "fair",
            Grade::Poor => "poor",
        }
    }
}

impl std::fmt::Display for Grade {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How the footage's time was kept.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Timing {
    /// As filmed.
    Constant,
    /// Unevenly spaced frames resampled to `fps` over the filmed duration.
    Resampled,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FeatureCounts {
    pub candidates: usize,
    /// Features the rig is fitted to (moving tracks, complete or partial).
    pub used: usize,
    pub complete: usize,
    /// Features followed over only part of the clip that the rig uses.
    pub partial: usize,
    /// Of those used, the ones the fidelity is measured on: tracked from the first frame (a
    /// feature found later has no frame-0 position to measure its motion from).
    pub measured: usize,
    /// Complete tracks whose motion stays within the noise: static structure, left out.
    pub static_rejected: usize,
    /// The tracking noise, pixels per axis.
    pub noise_px: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CameraReport {
    /// Whether the tracks were stabilised against the camera's motion.
    pub stabilized: bool,
    /// The camera's motion removed, root-mean-square displacement of the plant's features,
    /// pixels (0 where none was).
    pub rms_px: f64,
    /// Background corners that agreed on it (median per frame).
    pub references: usize,
}

/// The two shares of one model, with its errors.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Shares {
    /// `1 - SSE / motion energy`; `None` where the features do not move.
    pub explained: Option<f64>,
    /// `1 - SSE / SSE_one_similarity`; `None` where one similarity explains everything.
    pub beyond_one_similarity: Option<f64>,
    /// Root-mean-square error over features and frames, pixels.
    pub rms_px: f64,
    /// The median and 90th percentile of the per-sample error, pixels.
    pub median_px: f64,
    pub p90_px: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Fidelity {
    /// The features' motion energy, `sum |p - p_0|^2` over features and frames, per sample,
    /// square pixels.
    pub motion_px2: f64,
    /// The rig's replica points, skinned and projected.
    pub rig: Shares,
    /// One free 2D similarity per group and frame: the best any rig with these groups can do.
    pub group_similarity: Shares,
    /// One 2D similarity per frame for all features: one rigid plant.
    pub one_similarity: Shares,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct GroupFidelity {
    pub label: usize,
    pub joint: String,
    pub features: usize,
    pub rig_rms_px: f64,
    pub similarity_rms_px: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FeatureFidelity {
    pub id: usize,
    pub group: usize,
    /// The feature's point in its group's replica (`/<root>/Replica/g<group>` in `skeleton.usda`).
    pub point: usize,
    /// The rig's RMS error over the frames, pixels.
    pub rms_px: f64,
    /// The feature's own RMS motion from its frame-0 position, pixels.
    pub motion_rms_px: f64,
}

/// The features a report measures: per feature, its stabilised track (`None` where a partial
/// track was not tracked: those frames are not measured), its group and where the rig puts it
/// at every frame.
struct Measured {
    ids: Vec<usize>,
    groups: Vec<usize>,
    points: Vec<usize>,
    tracks: Vec<Vec<Option<[f64; 2]>>>,
    rig: Vec<Vec<[f64; 2]>>,
    complete: usize,
}

fn measure(tracks: &Tracks, hierarchy: &Hierarchy, fit: &SkeletonFit, skeleton: &Skeleton) -> Measured {
    let by_id = Tracks::by_id(&tracks.features);
    let frames = skeleton.frames();
    let skinning: Vec<_> = (0..frames).map(|t| skeleton.skinning_transforms(t)).collect();
    let upp = skeleton.scene_units_per_pixel;
    let to_image = |p: &Point3<f64>| [p.x / upp + skeleton.base_px[0], skeleton.base_px[1] - p.y / upp];
    let mut m = Measured {
        ids: Vec::new(),
        groups: Vec::new(),
        points: Vec::new(),
        tracks: Vec::new(),
        rig: Vec::new(),
        complete: 0,
    };
    for (node, points) in &fit.replica {
        let NodeKind::Terminal { label, features } = &fit.nodes[*node].kind else { continue };
        let a = &fit.animation;
        let Some(tip) = (0..a.joints.len()).position(|k| a.joints[k].kind == JointKind::Tip && a.nodes[k] == *node)
        else {
            continue;
        };
        for (point, (&f, r)) in features.iter().zip(points).enumerate() {
            let id = hierarchy.features[f];
            let Some(track) = by_id.get(&id) else { continue };
            let path: Vec<Option<[f64; 2]>> =
                tracks.stabilized(track).iter().map(|p| p.map(|[x, y]| [x as f64, y as f64])).collect();
            if path[0].is_none() {
                continue;
            }
            m.complete += usize::from(path.iter().all(Option::is_some));
            let at = Point3::from(Vector3::new(r.x, r.y, r.z));
            m.rig.push(skinning.iter().map(|s| to_image(&s[tip].transform_point(&at))).collect());
            m.tracks.push(path);
            m.ids.push(id);
            m.groups.push(*label);
            m.points.push(point);
        }
    }
    m
}

/// Per feature, the squared errors at every frame it was tracked in of one similarity per frame
/// fitted to the features `members` (indices into `m`) tracked there, from frame 0.
fn similarity_errors(m: &Measured, members: &[usize], frames: usize) -> Vec<Vec<f64>> {
    let mut out = vec![Vec::with_capacity(frames); members.len()];
    let at = |t: usize, k: usize| m.tracks[members[k]][t];
    residuals_from_first(frames, members.len(), at, |_, points, errors| {
        for (&k, &e) in points.iter().zip(errors) {
            out[k].push(e);
        }
    });
    out
}

/// The root of the mean of the squared errors in `rows` (each summed, then the sums added); 0
/// for none.
fn root_mean<'a>(rows: impl IntoIterator<Item = &'a [f64]>) -> f64 {
    let (sum, n) = rows.into_iter().fold((0.0, 0usize), |(s, n), r| (s + r.iter().sum::<f64>(), n + r.len()));
    (sum / n.max(1) as f64).sqrt()
}

/// A share as a whole percentage, `-` where there is none.
pub fn percent(share: Option<f64>) -> String {
    share.map_or_else(|| "-".to_string(), |v| format!("{:.0}%", 100.0 * v))
}

fn shares(squared: &[Vec<f64>], motion: f64, sse_one: f64) -> Shares {
    let sse: f64 = squared.iter().flatten().sum();
    let n = squared.iter().map(Vec::len).sum::<usize>().max(1);
    let mut errors: Vec<f64> = squared.iter().flatten().map(|e| e.sqrt()).collect();
    Shares {
        explained: (motion > 0.0).then(|| 1.0 - sse / motion),
        beyond_one_similarity: (sse_one > 1e-12).then(|| 1.0 - sse / sse_one),
        rms_px: (sse / n as f64).sqrt(),
        median_px: percentile(&mut errors, 0.5),
        p90_px: percentile(&mut errors, 0.9),
    }
}

/// The least features for a good capture; below [`POOR_FEATURES`] a capture is poor whatever
/// its fit.
pub const GOOD_FEATURES: usize = 50;
pub const POOR_FEATURES: usize = 20;
/// The least share of what one rigid similarity leaves that the rig reproduces in a good
/// capture, and below which it is poor.
pub const GOOD_BEYOND_ONE: f64 = 0.7;
pub const POOR_BEYOND_ONE: f64 = 0.65;
/// Tracking noise, pixels per axis, above which a capture is at best fair.
pub const NOISY_PX: f64 = 0.2;

/// The grade of a capture, calibrated on shots with exact truth (`tools/bench_grade.py`:
/// synthetic shots far from the default and as filmed, and photoreal renders of plants windcap
/// did not model), where "good" means tracking within 0.5 px at the median and 1.5 px at p90,
/// the features on the plant, the cut's groups the true branches (ARI 0.7 or more) and the
/// replica reproducing 70% of the non-rigid motion.
///
/// Poor when the rig rests on fewer than [`POOR_FEATURES`] features or reproduces less than
/// [`POOR_BEYOND_ONE`] of what one rigid similarity per frame leaves: on those shots the groups
/// were not the plant's branches and the tracks did not follow single surfaces. Good when it
/// reproduces [`GOOD_BEYOND_ONE`] or more, on [`GOOD_FEATURES`] features or more, with the
/// tracks' noise within [`NOISY_PX`] (noisier tracks, as compressed or blurred footage gives,
/// erred beyond 1.5 px at p90). Fair between. `noise_px` is the tracks' measured noise. Returns
/// the grade with the concerns behind it.
pub fn grade(used: usize, rig: &Shares, noise_px: f64) -> (Grade, Vec<String>) {
    let mut concerns = Vec::new();
    let beyond = rig.beyond_one_similarity.unwrap_or(1.0);
    if used < POOR_FEATURES {
        concerns.push(format!("only {used} features carry the rig (fewer than {POOR_FEATURES})"));
    } else if used < GOOD_FEATURES {
        concerns.push(format!("{used} features carry the rig (a good capture has {GOOD_FEATURES} or more)"));
    }
    if beyond < POOR_BEYOND_ONE {
        concerns.push(format!(
            "the rig reproduces only {:.0}% of the motion one rigid similarity per frame leaves (a good capture, {:.0}% or more): \
             the groups are unlikely to be the plant's branches, or the tracks to follow single leaves; \
             fewer, larger leaves in view, a higher resolution or a plate may help",
            100.0 * beyond,
            100.0 * GOOD_BEYOND_ONE
        ));
    } else if beyond < GOOD_BEYOND_ONE {
        concerns.push(format!(
            "the rig reproduces {:.0}% of the motion one rigid similarity per frame leaves (a good capture, {:.0}% or more)",
            100.0 * beyond,
            100.0 * GOOD_BEYOND_ONE
        ));
    }
    if noise_px > NOISY_PX {
        concerns.push(format!(
            "the tracks are noisy ({noise_px:.2} px per axis; a clean capture, {NOISY_PX} px or less): \
             compression, blur or grain may put the tracking off by pixels"
        ));
    }
    let g = if used < POOR_FEATURES || beyond < POOR_BEYOND_ONE {
        Grade::Poor
    } else if concerns.is_empty() {
        Grade::Good
    } else {
        Grade::Fair
    };
    (g, concerns)
}

/// The capture report of `skeleton` (the model of `fit`, the chosen cut) over `tracks`.
pub fn capture_report(tracks: &Tracks, hierarchy: &Hierarchy, fit: &SkeletonFit, skeleton: &Skeleton) -> Report {
    let m = measure(tracks, hierarchy, fit, skeleton);
    let frames = skeleton.frames();
    let rig: Vec<Vec<f64>> = m
        .tracks
        .iter()
        .zip(&m.rig)
        .map(|(p, r)| {
            p.iter().zip(r).filter_map(|(a, b)| a.map(|a| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2))).collect()
        })
        .collect();
    let all: Vec<usize> = (0..m.ids.len()).collect();
    let one = similarity_errors(&m, &all, frames);
    let mut group = vec![Vec::new(); m.ids.len()];
    let mut labels: Vec<usize> = m.groups.clone();
    labels.sort_unstable();
    labels.dedup();
    let mut per_group = Vec::new();
    for &label in &labels {
        let members: Vec<usize> = all.iter().copied().filter(|&i| m.groups[i] == label).collect();
        let errors = similarity_errors(&m, &members, frames);
        let joint = skeleton
            .joints
            .iter()
            .find(|j| j.kind == JointKind::Tip && j.terminal_label == Some(label))
            .map_or_else(String::new, |j| j.name.clone());
        per_group.push(GroupFidelity {
            label,
            joint,
            features: members.len(),
            rig_rms_px: root_mean(members.iter().map(|&i| rig[i].as_slice())),
            similarity_rms_px: root_mean(errors.iter().map(Vec::as_slice)),
        });
        for (&i, e) in members.iter().zip(errors) {
            group[i] = e;
        }
    }
    let moved = |p: &Vec<Option<[f64; 2]>>| -> Vec<f64> {
        let o = p[0].expect("measured features are tracked at frame 0");
        p.iter().flatten().map(|q| (q[0] - o[0]).powi(2) + (q[1] - o[1]).powi(2)).collect()
    };
    let motion: f64 = m.tracks.iter().flat_map(moved).sum();
    let sse_one: f64 = one.iter().flatten().sum();
    let samples = m.tracks.iter().map(|p| p.iter().flatten().count()).sum::<usize>().max(1) as f64;
    let fidelity = Fidelity {
        motion_px2: motion / samples,
        rig: shares(&rig, motion, sse_one),
        group_similarity: shares(&group, motion, sse_one),
        one_similarity: shares(&one, motion, sse_one),
    };
    let per_feature = (0..m.ids.len())
        .map(|i| FeatureFidelity {
            id: m.ids[i],
            group: m.groups[i],
            point: m.points[i],
            rms_px: root_mean([rig[i].as_slice()]),
            motion_rms_px: root_mean([moved(&m.tracks[i]).as_slice()]),
        })
        .collect();
    let used = hierarchy.features.len();
    let (grade, concerns) = grade(used, &fidelity.rig, tracks.noise_px);
    let complete = m.complete;
    let measured = m.ids.len();
    Report {
        format: FORMAT.into(),
        version: 1,
        grade,
        concerns,
        frames,
        fps: tracks.fps,
        timing: if tracks.source_times.is_some() { Timing::Resampled } else { Timing::Constant },
        duration_s: (frames.max(1) - 1) as f64 / tracks.fps,
        coverage: tracks.coverage,
        features: FeatureCounts {
            candidates: tracks.candidates,
            used,
            complete,
            partial: used - complete,
            measured,
            static_rejected: tracks.still,
            noise_px: tracks.noise_px,
        },
        camera: CameraReport {
            stabilized: tracks.camera.is_some(),
            rms_px: if tracks.camera.is_some() { tracks.camera_rms_px } else { 0.0 },
            references: tracks.camera_references,
        },
        groups: fit.groups,
        joints: skeleton.joints.len(),
        fidelity,
        per_group,
        per_feature,
    }
}

#[cfg(test)]
mod tests;
