//! `windcap scatter`: a patch of plants, each an instance of one bound plant with its own
//! place, yaw, size, timing and sway strength, and a level of detail chosen by its distance
//! from a camera.
//!
//! Places are drawn by dart throwing with a minimum spacing (a Poisson-disk set): uniform
//! random points in the area, each kept only if it is at least the spacing from every point
//! kept before. Every random choice comes from one seeded generator, drawn in a fixed order,
//! so the same seed gives the same patch.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::author::retime::scale_strength;
use crate::author::{Poses, mean_pose};
use crate::error::{Error, Result, option_ref};
use crate::model::Skeleton;

/// The choices of `windcap scatter`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScatterOptions {
    pub count: usize,
    /// Width (x) and depth (z) of the ground area, centred on the origin, metres.
    pub area: [f64; 2],
    pub seed: u64,
    /// The least distance between two plants, metres; by default 0.75 sqrt(area / count).
    pub spacing: Option<f64>,
    /// Each plant's scale is 1 plus a uniform draw in +-this.
    pub scale_jitter: f64,
    /// Each plant's sway strength is 1 plus a uniform draw in +-this.
    pub strength_jitter: f64,
    /// Where the levels of detail are judged from, metres.
    pub camera: [f64; 3],
    /// The distances at which each level gives way to the next coarser one; by default the
    /// range of the plants' distances split evenly.
    pub lod_distances: Option<Vec<f64>>,
    /// The patch's length, frames; by default the loop's cycle (or the whole clip).
    pub frames: Option<usize>,
}

impl ScatterOptions {
    /// Where levels of detail are judged from by default over a ground `area`: 1.6 m up, in
    /// front of it.
    pub fn camera_for_area(area: [f64; 2]) -> [f64; 3] {
        [0.0, 1.6, 1.5 * area[1]]
    }
}

impl Default for ScatterOptions {
    fn default() -> Self {
        let area = [10.0, 10.0];
        Self {
            count: 50,
            area,
            seed: 7,
            spacing: None,
            scale_jitter: 0.15,
            strength_jitter: 0.25,
            camera: Self::camera_for_area(area),
            lod_distances: None,
            frames: None,
        }
    }
}

/// One plant of the patch. (Fields in the order `patch.json` writes them: alphabetical.)
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Instance {
    /// From the camera, metres.
    pub camera_distance: f64,
    /// The `lod` variant selected.
    pub lod: String,
    pub name: String,
    /// On the ground (y = 0), metres.
    pub position: [f64; 3],
    /// The shared prototype it is an instance of: its level of detail, time offset and
    /// strength.
    pub prototype: String,
    pub scale: f64,
    pub strength: f64,
    /// The plant's animation runs this many frames ahead of the patch's time.
    pub time_offset: usize,
    pub yaw_deg: f64,
}

/// One level of detail's distance band.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LodBand {
    /// The distance from the camera up to which the level is used, metres; `None` for the
    /// coarsest, used beyond.
    pub up_to_distance: Option<f64>,
    pub variant: String,
}

/// How many time offsets the instances share: a loop's cycle (or what a plain clip leaves)
/// split evenly. With the strengths and levels of detail they make the patch's prototypes.
pub const TIME_OFFSETS: usize = 8;
/// How many sway strengths the instances share: 1 - jitter, 1 (the footage's) and 1 + jitter.
pub const STRENGTHS: usize = 3;

/// A prototype the instances share: one level of detail at one time offset and strength.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Prototype {
    /// Its own sway animation (one of [`Patch::animations`]), where its strength is not 1.
    pub animation: Option<String>,
    pub lod: String,
    pub name: String,
    pub strength: f64,
    pub time_offset: usize,
}

/// A sway animation of one level of detail at one strength, over every frame the plant's USD
/// animation holds (at its own time codes), which prototypes share with their own offsets.
#[derive(Debug, Clone, PartialEq)]
pub struct SwayAnimation {
    pub name: String,
    pub joints: Vec<String>,
    pub local: Poses,
}

/// The patch: `patch.json` (schema `schemas/patch.schema.json`; fields in its order), and the
/// animations of the instances that sway otherwise than the footage, for its `.usda`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Patch {
    pub area: [f64; 2],
    pub camera: [f64; 3],
    pub format: &'static str,
    pub fps: f64,
    pub frames: usize,
    pub instances: Vec<Instance>,
    pub lod_bands: Vec<LodBand>,
    /// The bound plant, as the patch refers to it (relative to the patch's folder).
    pub plant: String,
    /// The prototypes the instances share, in the order the `.usda` defines them.
    pub prototypes: Vec<Prototype>,
    pub seed: u64,
    pub spacing: f64,
    pub start_time_code: i64,
    pub version: u32,
    /// The prototypes' sway animations.
    #[serde(skip)]
    pub animations: Vec<SwayAnimation>,
}

/// The identifier in `patch.json`'s `format` field.
pub const FORMAT: &str = "windcap-patch";

/// The bound plant a patch instances: how the patch refers to it, its timing, and its skeleton.
#[derive(Debug, Clone)]
pub struct PlantSource<'a> {
    pub reference: String,
    pub start_time_code: i64,
    /// The frames its USD animation holds.
    pub frames: usize,
    pub fps: f64,
    pub skeleton: &'a Skeleton,
}

/// Plans the patch of `o` over `plant`: its instances, the prototypes they share (a level of
/// detail, a time offset and a strength each) and the sway animations of the strengths that
/// are not the footage's.
pub fn scatter(o: &ScatterOptions, plant: &PlantSource) -> Result<Patch> {
    let mut p = plan(o, plant.skeleton, plant.frames)?;
    let mut prototypes: Vec<Prototype> = Vec::new();
    let mut animations: Vec<SwayAnimation> = Vec::new();
    for i in &mut p.instances {
        let level = strength_level(i.strength, o.strength_jitter);
        let name = format!("{}_t{}_s{level}", i.lod, i.time_offset);
        if !prototypes.iter().any(|q| q.name == name) {
            let animation = (i.strength != 1.0).then(|| format!("{}_s{level}", i.lod));
            if let Some(a) = animation.as_ref().filter(|a| !animations.iter().any(|s| &s.name == *a)) {
                let v =
                    plant.skeleton.variants().find(|v| v.variant == i.lod).expect("the plan picks the file's levels");
                let scaled = scale_strength(&v.local, &mean_pose(&v.local), i.strength);
                let n = scaled.len();
                let local = (0..plant.frames).map(|k| scaled[k % n].clone()).collect();
                animations.push(SwayAnimation { name: a.clone(), joints: v.joint_names(), local });
            }
            let (lod, time_offset, strength) = (i.lod.clone(), i.time_offset, i.strength);
            prototypes.push(Prototype { animation, lod, name: name.clone(), strength, time_offset });
        }
        i.prototype = name;
    }
    Ok(Patch {
        area: o.area,
        camera: o.camera,
        format: FORMAT,
        fps: plant.fps,
        frames: p.frames,
        lod_bands: p
            .lod_bands
            .iter()
            .map(|(v, d)| LodBand { up_to_distance: d.is_finite().then_some(*d), variant: v.clone() })
            .collect(),
        instances: p.instances,
        plant: plant.reference.clone(),
        prototypes,
        seed: o.seed,
        spacing: p.spacing,
        start_time_code: plant.start_time_code,
        version: 1,
        animations,
    })
}

/// The level (0 to [`STRENGTHS`] - 1) of a strength drawn with `jitter`: 1 is the footage's.
fn strength_level(strength: f64, jitter: f64) -> usize {
    if jitter == 0.0 { 1 } else { ((strength - 1.0) / jitter + 1.0).round() as usize }
}

/// The planted patch.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub instances: Vec<Instance>,
    pub spacing: f64,
    /// The patch's frames, from the plant's first time code.
    pub frames: usize,
    /// The levels of detail, finest first, with the distance up to which each is used.
    pub lod_bands: Vec<(String, f64)>,
}

/// `count` points in the `area` (centred on the origin), no two closer than `spacing`.
pub fn poisson_disk(count: usize, area: [f64; 2], spacing: f64, rng: &mut ChaCha8Rng) -> Result<Vec<[f64; 2]>> {
    let cell = spacing / std::f64::consts::SQRT_2;
    let (nx, nz) = ((area[0] / cell).ceil().max(1.0) as usize, (area[1] / cell).ceil().max(1.0) as usize);
    // One point at most per cell (its diagonal is the spacing).
    let mut grid: Vec<Option<usize>> = vec![None; nx * nz];
    let mut points: Vec<[f64; 2]> = Vec::with_capacity(count);
    let mut misses = 0usize;
    let limit = 2000 + 200 * count;
    while points.len() < count {
        let p = [rng.random::<f64>() * area[0], rng.random::<f64>() * area[1]];
        let (cx, cz) = (((p[0] / cell) as usize).min(nx - 1), ((p[1] / cell) as usize).min(nz - 1));
        let near = (cz.saturating_sub(2)..(cz + 3).min(nz)).any(|z| {
            (cx.saturating_sub(2)..(cx + 3).min(nx)).any(|x| {
                grid[z * nx + x].is_some_and(|k| {
                    let q = points[k];
                    (p[0] - q[0]).hypot(p[1] - q[1]) < spacing
                })
            })
        });
        if near {
            misses += 1;
            if misses > limit {
                return Err(Error::option(
                    "count",
                    format!(
                        "only {} of {count} plants fit {spacing:.3} m apart in {} x {} m: lower {} or {}, or widen {}",
                        points.len(),
                        area[0],
                        area[1],
                        option_ref("spacing"),
                        option_ref("count"),
                        option_ref("area"),
                    ),
                ));
            }
            continue;
        }
        grid[cz * nx + cx] = Some(points.len());
        points.push(p);
    }
    Ok(points.into_iter().map(|[x, z]| [x - 0.5 * area[0], z - 0.5 * area[1]]).collect())
}

/// Plans the patch of `o` for the skeleton asset `skeleton` (the one the bound plant uses),
/// whose USD animation holds `asset_frames` frames.
pub fn plan(o: &ScatterOptions, skeleton: &Skeleton, asset_frames: usize) -> Result<Plan> {
    let bad = |field: &str, what: String| Error::option(field, what);
    if o.count == 0 {
        return Err(bad("count", "plant at least one".into()));
    }
    if !(o.area.iter().all(|a| a.is_finite() && *a > 0.0)) {
        return Err(bad("area", format!("{} x {} is not an area", o.area[0], o.area[1])));
    }
    let spacing = o.spacing.unwrap_or(0.75 * (o.area[0] * o.area[1] / o.count as f64).sqrt());
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(bad("spacing", format!("{spacing} is not a distance")));
    }
    for (flag, j) in [("scale_jitter", o.scale_jitter), ("strength_jitter", o.strength_jitter)] {
        if !(j.is_finite() && (0.0..1.0).contains(&j)) {
            return Err(bad(flag, format!("{j} is not in [0, 1)")));
        }
    }
    let cycle = skeleton.cycle.as_ref().map(|_| skeleton.frames());
    let frames = o.frames.unwrap_or(cycle.unwrap_or(skeleton.frames()));
    // Offsets within one cycle of a loop; within what is left of a plain clip.
    let offsets = match cycle {
        Some(length) => length,
        None => (asset_frames + 1).saturating_sub(frames),
    };
    if frames == 0 || offsets == 0 || frames + offsets - 1 > asset_frames {
        let advice = match cycle {
            Some(length) => {
                let repeats = (frames + length - 1).div_ceil(length);
                format!("run windcap loop with {} {repeats} or more", option_ref("repeats"))
            }
            None => format!("make it a loop first (windcap loop), or ask fewer {}", option_ref("frames")),
        };
        return Err(bad(
            "frames",
            format!(
                "a patch of {frames} frames with its time offsets needs more than the plant's {asset_frames}: {advice}"
            ),
        ));
    }
    let mut levels: Vec<(&str, usize)> = skeleton.variants().map(|v| (v.variant.as_str(), v.joints.len())).collect();
    levels.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let places = poisson_disk(o.count, o.area, spacing, &mut rng)?;
    let camera = nalgebra::Vector3::from(o.camera);
    let distances: Vec<f64> =
        places.iter().map(|p| (nalgebra::Vector3::new(p[0], 0.0, p[1]) - camera).norm()).collect();
    let thresholds = match &o.lod_distances {
        Some(d) => {
            if d.len() + 1 != levels.len() || d.windows(2).any(|w| w[1] < w[0]) {
                return Err(bad(
                    "lod_distances",
                    format!(
                        "give {} rising distances for the plant's {} levels of detail",
                        levels.len() - 1,
                        levels.len()
                    ),
                ));
            }
            d.clone()
        }
        None => {
            let (near, far) = distances.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &d| (a.min(d), b.max(d)));
            (1..levels.len()).map(|k| near + (far - near) * k as f64 / levels.len() as f64).collect()
        }
    };
    let mut instances = Vec::with_capacity(o.count);
    for (k, (p, d)) in places.iter().zip(&distances).enumerate() {
        let yaw_deg = 360.0 * rng.random::<f64>();
        let scale = 1.0 + o.scale_jitter * (2.0 * rng.random::<f64>() - 1.0);
        // Offsets and strengths from a few shared values, so that plants share prototypes.
        let bins = offsets.min(TIME_OFFSETS);
        let time_offset = rng.random_range(0..bins) * offsets / bins;
        let strength = 1.0 + o.strength_jitter * (rng.random_range(0..STRENGTHS) as f64 - 1.0);
        let band = thresholds.iter().filter(|&&t| *d >= t).count();
        instances.push(Instance {
            camera_distance: *d,
            lod: levels[band].0.to_string(),
            name: format!("plant_{k:03}"),
            position: [p[0], 0.0, p[1]],
            prototype: String::new(),
            scale,
            strength,
            time_offset,
            yaw_deg,
        });
    }
    let lod_bands = levels
        .iter()
        .enumerate()
        .map(|(k, (name, _))| (name.to_string(), thresholds.get(k).copied().unwrap_or(f64::INFINITY)))
        .collect();
    Ok(Plan { instances, spacing, frames, lod_bands })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poisson_disk_keeps_its_spacing_and_refuses_what_cannot_fit() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let p = poisson_disk(200, [10.0, 6.0], 0.4, &mut rng).unwrap();
        assert_eq!(p.len(), 200);
        for (i, a) in p.iter().enumerate() {
            assert!(a[0].abs() <= 5.0 && a[1].abs() <= 3.0);
            for b in &p[..i] {
                assert!((a[0] - b[0]).hypot(a[1] - b[1]) >= 0.4);
            }
        }
        // 100 discs of radius 0.5 do not fit in 4 square metres.
        let err = poisson_disk(100, [2.0, 2.0], 1.0, &mut rng).unwrap_err().to_string();
        assert!(err.contains("of 100 plants fit"), "{err}");
    }
}
