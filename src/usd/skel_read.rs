//! Reading a skeleton back from USD (through the `openusd` crate, composition included): a
//! `Skeleton` prim's joints, bind and rest transforms, and its animation source's local
//! transforms at every time code of the stage. The render reader and the skeleton asset reader
//! ([`read_skeleton_asset`]) both read skeletons through it, so a skeleton edited in another
//! USD tool is the one windcap uses.

use std::path::Path;

use nalgebra::{Matrix4, Quaternion, Rotation3, UnitQuaternion, Vector3};
use openusd::sdf::Value;
use openusd::usd::{Stage, TimeCode};

use crate::error::{Error, Result};
use crate::model::json::read_skeleton_json;
use crate::model::parents_from_paths;
use crate::model::{Joint, JointKind, Skeleton, Transform};
use crate::usd::read::{frame_range, matrix, open_stage, value, well_formed};
use crate::usd::tokens::{
    ANIMATION_PRIM, ANIMATION_SOURCE, BIND_TRANSFORMS, JOINTS, LOD_VARIANT_SET, REST_TRANSFORMS, ROTATIONS,
    SKELETON_PRIM, TRANSLATIONS,
};

/// A `Skeleton` prim as USD holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct UsdSkeleton {
    /// The joints' path tokens, parents first.
    pub joints: Vec<String>,
    pub bind_transforms: Vec<Transform>,
    /// `None` where the prim authors none.
    pub rest_transforms: Option<Vec<Transform>>,
    /// `[frame][joint]` local transforms at the time codes `first, first + 1, ...`.
    pub local: Vec<Vec<Transform>>,
}

/// The rigid transform of a USD matrix (its rotation and translation; windcap's skeletons
/// scale nothing).
pub fn rigid(m: &Matrix4<f64>) -> Transform {
    let r = Rotation3::from_matrix(&m.fixed_view::<3, 3>(0, 0).into_owned());
    Transform {
        translation: Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        rotation: UnitQuaternion::from_rotation_matrix(&r),
    }
}

/// Reads the `Skeleton` prim `skeleton` of `stage` (the file `path`, for errors) and its
/// animation at `frames` time codes from `first`.
pub fn read_skeleton_prim(
    stage: &Stage,
    skeleton: &str,
    (first, frames): (f64, usize),
    path: &Path,
) -> Result<UsdSkeleton> {
    let bad = |what: String| Error::invalid(path.display(), what);
    let get = |attr: &str| value(stage, &format!("{skeleton}.{attr}"), path);
    let joints = match get(JOINTS)? {
        Some(Value::TokenVec(t)) if !t.is_empty() => t.iter().map(|t| t.as_str().to_string()).collect::<Vec<_>>(),
        _ => return Err(bad(format!("{skeleton} has no joints: is this a skeleton from windcap?"))),
    };
    let transforms = |attr: &str| -> Result<Option<Vec<Transform>>> {
        match get(attr)? {
            None => Ok(None),
            Some(Value::Matrix4dVec(m)) if m.len() == joints.len() => {
                let t: Vec<Transform> = m.iter().map(|m| rigid(&matrix(m))).collect();
                match t.iter().all(Transform::is_sound) {
                    true => Ok(Some(t)),
                    false => Err(bad(format!("{skeleton}.{attr}: not every matrix is a finite rigid transform"))),
                }
            }
            Some(_) => Err(bad(format!("{skeleton}.{attr} does not hold one matrix4d per joint ({})", joints.len()))),
        }
    };
    let bind_transforms =
        transforms(BIND_TRANSFORMS)?.ok_or_else(|| bad(format!("{skeleton} has no {BIND_TRANSFORMS}")))?;
    let rest_transforms = transforms(REST_TRANSFORMS)?;
    let source = stage
        .relationship(format!("{skeleton}.{ANIMATION_SOURCE}").as_str())
        .targets()
        .map_err(|e| bad(format!("{skeleton}.{ANIMATION_SOURCE}: {e}")))?;
    if let Some(odd) = source.iter().find(|p| !well_formed(p)) {
        let shown: String = odd.as_str().chars().take(60).collect();
        return Err(bad(format!("{skeleton}.{ANIMATION_SOURCE}: \"{shown}\" is not a prim path")));
    }
    let animation = source.first().map_or(format!("{skeleton}/{ANIMATION_PRIM}"), |p| p.as_str().to_string());
    let mut local: Vec<Vec<Transform>> = Vec::with_capacity(frames);
    for f in 0..frames {
        let code = first + f as f64;
        let at = |attr: &str| {
            stage
                .attribute(format!("{animation}.{attr}").as_str())
                .get_at::<Value>(TimeCode::new(code))
                .map_err(|e| bad(format!("{animation}.{attr}: {e}")))
        };
        let (Some(Value::QuatfVec(r)), Some(Value::Vec3fVec(t))) = (at(ROTATIONS)?, at(TRANSLATIONS)?) else {
            return Err(bad(format!("{animation} has no rotations and translations at time {code}")));
        };
        if r.len() != joints.len() || t.len() != joints.len() {
            let (nr, nt, n) = (r.len(), t.len(), joints.len());
            return Err(bad(format!(
                "{animation}: {nr} rotations and {nt} translations at time {code} for {n} joints"
            )));
        }
        let pose: Vec<Transform> = r
            .iter()
            .zip(&t)
            .map(|(q, t)| Transform {
                translation: Vector3::new(t.x as f64, t.y as f64, t.z as f64),
                rotation: unit(Quaternion::new(q.w as f64, q.x as f64, q.y as f64, q.z as f64)),
            })
            .collect();
        if !pose.iter().all(Transform::is_sound) {
            return Err(bad(format!("{animation}: a joint's rotation or translation at time {code} is not finite")));
        }
        local.push(pose);
    }
    Ok(UsdSkeleton { joints, bind_transforms, rest_transforms, local })
}

/// The stage `path` with its default prim `root`'s `lod` variant `variant` selected: opened
/// over a session layer that selects it, as a USD tool switches levels of detail.
fn level_stage(path: &Path, root: &str, variant: &str) -> Result<Stage> {
    let dir = tempfile::tempdir().map_err(|e| Error::io(path, "open a scratch folder to read", e))?;
    let session = dir.path().join("session.usda");
    let text = format!(
        "#usda 1.0\n\nover \"{root}\" (\n    variants = {{\n        string {LOD_VARIANT_SET} = \"{variant}\"\n    }}\n)\n{{\n}}\n"
    );
    std::fs::write(&session, text).map_err(|e| Error::io(&session, "write", e))?;
    let (Some(name), Some(session)) = (path.to_str(), session.to_str()) else {
        return Err(Error::invalid(path.display(), "the path is not UTF-8"));
    };
    Stage::builder().session_layer(session).open(name).map_err(|e| {
        Error::invalid(path.display(), format!("not a readable USD stage with its lod variant '{variant}': {e}"))
    })
}

/// `q` as a rotation: as it is where it is a unit quaternion to single precision (as windcap
/// writes them: read back and written again, it keeps its bits), else normalised (as others may
/// write them).
fn unit(q: Quaternion<f64>) -> UnitQuaternion<f64> {
    match (q.norm() - 1.0).abs() < 1e-7 {
        true => UnitQuaternion::new_unchecked(q),
        false => UnitQuaternion::from_quaternion(q),
    }
}

/// How far a pose read back from USD (single-precision floats) may be from the skeleton file's
/// and still be the same pose: larger differences are edits.
const SAME_POSE: f64 = 1e-5;

/// Reads the skeleton asset `path` (a `.usda` from `windcap extract`, `skeleton`, `loop` or
/// `retime`, or one edited elsewhere): its joints, bind and rest transforms and animation from
/// the USD (the default prim's `Skeleton`, the selected level of detail), and from the
/// skeleton file beside it, named after it (`skeleton.json`), what USD does not hold: the other
/// levels of detail, the joints' kinds, lengths, groups and replica, a loop's cycle. A pose
/// edited in USD (any joint moved further than single precision explains) replaces the file's
/// animation; joints renamed, added or removed in USD, or no file beside it, leave USD alone:
/// each joint a branch, or a tip where it has no children, its length its children's distance.
pub fn read_skeleton_asset(path: &Path) -> Result<Skeleton> {
    let is_usd = path.extension().and_then(|e| e.to_str()).is_some_and(|e| ["usda", "usdc", "usd"].contains(&e));
    if !is_usd {
        return Err(Error::invalid(
            path.display(),
            "not a skeleton asset: give the .usda that windcap extract, skeleton, loop or retime wrote",
        ));
    }
    let stage = open_stage(path)?;
    let bad = |what: String| Error::invalid(path.display(), what);
    let root = stage.default_prim().ok_or_else(|| bad("the stage has no default prim".into()))?;
    let skeleton = format!("/{}/{SKELETON_PRIM}", root.as_str());
    let (start, frames) = frame_range(&stage, path)?;
    let fps = stage.time_codes_per_second();
    if !(fps.is_finite() && fps > 0.0) {
        return Err(bad(format!("the stage has {fps} time codes per second")));
    }
    let usd = read_skeleton_prim(&stage, &skeleton, (start as f64, frames), path)?;
    let parents = checked_parents(&usd, &skeleton, path)?;
    let json = path.with_extension("json");
    let file = match json.is_file() {
        true => Some(read_skeleton_json(&json)?),
        false => None,
    };
    match file {
        Some((mut s, frames)) if s.joint_names() == usd.joints && usd.local.len() >= frames => {
            // Each other level's animation, where the file leaves it to the USD's variant. An
            // edit made with the default level selected is written over every variant: a
            // coarser level it leaves unreadable (other joints, poses of another length) is left
            // out, said on standard error.
            let mut kept = Vec::with_capacity(s.levels_of_detail.len());
            for mut level in std::mem::take(&mut s.levels_of_detail) {
                if level.local.is_empty() {
                    let stage = level_stage(path, root.as_str(), &level.variant)?;
                    match read_skeleton_prim(&stage, &skeleton, (start as f64, frames), path) {
                        Ok(found) if found.joints == level.joint_names() => level.local = found.local,
                        Ok(_) => {
                            eprintln!(
                                "windcap: warning: {}: its lod variant '{}' holds other joints than {} says: that level of detail is left out",
                                path.display(),
                                level.variant,
                                json.display()
                            );
                            continue;
                        }
                        Err(e) => {
                            eprintln!(
                                "windcap: warning: its lod variant '{}' is not whole ({e}): that level of detail is left out",
                                level.variant
                            );
                            continue;
                        }
                    }
                }
                kept.push(level);
            }
            s.levels_of_detail = kept;
            if !same_poses(&s.bind_transforms, &usd.bind_transforms) {
                s.bind_transforms = usd.bind_transforms;
            }
            if let Some(rest) = usd.rest_transforms.filter(|r| !same_poses(&s.rest_transforms, r)) {
                s.rest_transforms = rest;
            }
            // A loop's file says one cycle; USD repeats it. The file holds no animation of its
            // default level (version 2) or the same as the USD's, unless it was edited there.
            if s.local.is_empty() {
                s.local = usd.local[..frames].to_vec();
            } else if s.local.iter().zip(&usd.local).any(|(a, b)| !same_poses(a, b)) {
                s.set_local_poses(usd.local[..frames].to_vec());
            }
            Ok(s)
        }
        _ => Ok(skeleton_from_usd(usd, parents, fps, start)),
    }
}

/// The parent of each of `usd`'s joints (the prim `skeleton` of the file `path`), each before
/// its children.
fn checked_parents(usd: &UsdSkeleton, skeleton: &str, path: &Path) -> Result<Vec<Option<usize>>> {
    let parents = parents_from_paths(&usd.joints);
    if let Some(i) = parents.iter().enumerate().position(|(i, p)| p.is_some_and(|p| p >= i)) {
        return Err(Error::invalid(
            path.display(),
            format!("{skeleton}: joint {} comes before its parent", usd.joints[i]),
        ));
    }
    Ok(parents)
}

/// The skeleton of the `Skeleton` prim `skeleton` of `stage` from what USD holds alone (a bound
/// plant's, a patch plant's), animated at `frames` time codes from `start` at `fps`.
pub fn skeleton_from_prim(
    stage: &Stage,
    skeleton: &str,
    (start, frames, fps): (f64, usize, f64),
    path: &Path,
) -> Result<Skeleton> {
    let usd = read_skeleton_prim(stage, skeleton, (start, frames), path)?;
    let parents = checked_parents(&usd, skeleton, path)?;
    Ok(skeleton_from_usd(usd, parents, fps, start.round() as i64))
}

/// Whether two poses are the same to single precision.
fn same_poses(a: &[Transform], b: &[Transform]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(a, b)| {
            (a.translation - b.translation).amax() <= SAME_POSE && a.rotation.angle_to(&b.rotation) <= SAME_POSE
        })
}

/// A skeleton from what USD holds alone.
fn skeleton_from_usd(usd: UsdSkeleton, parents: Vec<Option<usize>>, fps: f64, start_time_code: i64) -> Skeleton {
    let rest = usd.rest_transforms.unwrap_or_else(|| usd.local[0].clone());
    let joints: Vec<Joint> = usd
        .joints
        .iter()
        .enumerate()
        .map(|(j, name)| {
            let children: Vec<usize> = (0..parents.len()).filter(|&c| parents[c] == Some(j)).collect();
            let kind = if children.is_empty() { JointKind::Tip } else { JointKind::Branch };
            let length = children.iter().map(|&c| rest[c].translation.norm()).fold(0.0, f64::max);
            Joint { length, ..Joint::new(name.clone(), parents[j], kind) }
        })
        .collect();
    let groups = joints.iter().filter(|j| j.kind == JointKind::Tip).count();
    Skeleton {
        fps,
        start_time_code,
        scene_units_per_pixel: 0.0,
        base_px: [0.0, 0.0],
        depth: crate::model::Depth::Plane,
        groups,
        variant: format!("groups{groups}"),
        joints,
        rest_transforms: rest,
        bind_transforms: usd.bind_transforms,
        local: usd.local,
        cycle: None,
        levels_of_detail: Vec::new(),
    }
}
