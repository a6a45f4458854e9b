//! Motion authoring on skeleton assets: `windcap loop`, `windcap retime` (a skeleton asset in,
//! another out) and `windcap scatter` (a bound plant in, a patch of it out).

use std::fmt;
use std::path::PathBuf;

use serde_json::json;

use crate::author::cycle::{LoopOptions, LoopReport, make_loop};
use crate::author::retime::{RetimeOptions, retime};
use crate::author::scatter::{Patch, PlantSource, ScatterOptions, scatter};
use crate::author::wind::{WindModel, WindOptions, fit, read_model, synthesize};
use crate::error::{Error, Result};
use crate::output::relative_path;
use crate::pipeline::outcome::{Outcome, Summary, outcome, with_json};
use crate::pipeline::{folder_of, usda_output};
use crate::usd::patch::{PatchInstanceUsd, PatchUsd, PrototypeUsd, SwayUsd, write_patch_usda};
use crate::usd::skel::write_skeleton_asset;
use crate::usd::skel_read::read_skeleton_asset;
use crate::usd::tokens::PLACEMENT_CUSTOM_DATA;
use crate::usd::usda::Timing;

/// A skeleton asset's root prim name when none is given.
pub const DEFAULT_NAME: &str = "Plant";
/// A patch's root prim name when none is given.
pub const PATCH_NAME: &str = "Patch";

/// A skeleton asset in and another out, with the output's root prim name.
#[derive(Debug, Clone)]
pub struct SkeletonInOut {
    pub skeleton: PathBuf,
    pub out: PathBuf,
    pub name: String,
}

/// What `windcap loop` did.
pub struct LoopSummary {
    pub report: LoopReport,
    pub asked: usize,
    pub out: PathBuf,
}

impl fmt::Display for LoopSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = &self.report;
        let c = &r.cycle;
        let percent = |x: f64| 100.0 * x / r.height;
        write!(
            f,
            "loop: source frames {}-{} ({} frames, asked {}), blend {}: a plain cut would jump {:.4} m ({:.2}% of the plant's height); the blended seam departs {:.5} m ({:.3}%) from steady motion (the clip's own largest departure {:.5} m, largest step {:.4} m); {} repeats -> {}",
            c.source_first_frame,
            c.source_first_frame + r.length - 1,
            r.length,
            self.asked,
            c.blend_frames,
            c.cut_jump,
            percent(c.cut_jump),
            c.residual_jump,
            percent(c.residual_jump),
            r.largest_residual,
            r.largest_step,
            c.repeats,
            self.out.display()
        )
    }
}

impl Summary for LoopSummary {
    fn outcome(&self) -> Outcome {
        let (r, c) = (&self.report, &self.report.cycle);
        let counts = json!({
            "length": r.length,
            "asked": self.asked,
            "source_first_frame": c.source_first_frame,
            "blend_frames": c.blend_frames,
            "repeats": c.repeats,
            "cut_jump": c.cut_jump,
            "residual_jump": c.residual_jump,
            "height": r.height,
        });
        outcome("loop", with_json(&self.out), counts)
    }
}

impl Summary for RetimeSummary {
    fn outcome(&self) -> Outcome {
        let o = &self.options;
        let counts = json!({
            "strength": o.strength,
            "mirror": o.mirror,
            "speed": o.speed,
            "frames_before": self.frames_before,
            "frames_after": self.frames_after,
            "loop": self.is_loop,
        });
        outcome("retime", with_json(&self.out), counts)
    }
}

impl Summary for ScatterSummary {
    fn outcome(&self) -> Outcome {
        let p = &self.patch;
        let per_lod: serde_json::Map<String, serde_json::Value> = p
            .lod_bands
            .iter()
            .map(|b| (b.variant.clone(), json!(p.instances.iter().filter(|i| i.lod == b.variant).count())))
            .collect();
        let counts = json!({
            "plants": p.instances.len(),
            "prototypes": p.prototypes.len(),
            "sway_animations": p.animations.len(),
            "frames": p.frames,
            "spacing": p.spacing,
            "plants_per_lod": per_lod,
        });
        outcome("scatter", with_json(&self.out), counts)
    }
}

/// Makes the skeleton asset `io.skeleton` a seamless loop, written as `io.out`.
pub fn make_loop_asset(io: &SkeletonInOut, o: &LoopOptions) -> Result<LoopSummary> {
    usda_output(&io.out, "out", "a skeleton asset")?;
    let mut skeleton = read_skeleton_asset(&io.skeleton)?;
    let report = make_loop(&mut skeleton, o)?;
    write_skeleton_asset(&io.out, &io.name, &skeleton)?;
    Ok(LoopSummary { report, asked: o.length, out: io.out.clone() })
}

/// What `windcap retime` did.
pub struct RetimeSummary {
    pub options: RetimeOptions,
    pub frames_before: usize,
    pub frames_after: usize,
    pub is_loop: bool,
    pub out: PathBuf,
}

impl fmt::Display for RetimeSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let o = &self.options;
        write!(
            f,
            "retime: strength {}, {}mirrored, speed {}: {} frames -> {} frames{} -> {}",
            o.strength,
            if o.mirror { "" } else { "not " },
            o.speed,
            self.frames_before,
            self.frames_after,
            if self.is_loop { " (one cycle of a loop)" } else { "" },
            self.out.display()
        )
    }
}

/// Retimes the skeleton asset `io.skeleton` by `o`, written as `io.out`.
pub fn retime_asset(io: &SkeletonInOut, o: &RetimeOptions) -> Result<RetimeSummary> {
    usda_output(&io.out, "out", "a skeleton asset")?;
    let mut skeleton = read_skeleton_asset(&io.skeleton)?;
    let frames_before = skeleton.frames();
    retime(&mut skeleton, o)?;
    write_skeleton_asset(&io.out, &io.name, &skeleton)?;
    Ok(RetimeSummary {
        options: *o,
        frames_before,
        frames_after: skeleton.frames(),
        is_loop: skeleton.cycle.is_some(),
        out: io.out.clone(),
    })
}

/// What `windcap wind` did.
pub struct WindSummary {
    pub model: WindModel,
    /// Where the model is: written beside the output, or read.
    pub model_path: PathBuf,
    pub fitted: bool,
    pub options: WindOptions,
    pub frames: usize,
    /// The largest step a joint makes between frames, and across a loop's seam.
    pub steps: (f64, f64),
    pub out: PathBuf,
    /// The capture's and the new wind's spectra, with the modes.
    pub picture: PathBuf,
}

impl WindSummary {
    /// The frequency each of the model's tip joints sways at most: the lowest and the highest.
    fn tip_modes(&self) -> (f64, f64) {
        let level = &self.model.levels[0];
        let tips =
            level.joints.iter().filter(|j| !level.joints.iter().any(|k| k.joint.starts_with(&format!("{}/", j.joint))));
        let (lo, hi) = tips.fold((f64::INFINITY, 0.0f64), |(lo, hi), j| (lo.min(j.peak_hz), hi.max(j.peak_hz)));
        (if lo.is_finite() { lo } else { 0.0 }, hi)
    }
}

impl fmt::Display for WindSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (m, o, g) = (&self.model, &self.options, &self.model.gusts);
        let (lo, hi) = self.tip_modes();
        write!(
            f,
            "wind: {} {} joints on {} frames ({:.1} s): the fit explains {:.0}% of the sway a frame ahead, the tips sway most at {lo:.2}-{hi:.2} Hz, {} gust{} ({:.2} a second, peaks {:.2} times the wind between them) -> {}; {:.1} s of new wind ({} frames), strength {}, direction {} deg, gustiness {}, seed {}{} -> {} (spectra: {})",
            if self.fitted { "fitted" } else { "read" },
            m.levels[0].joints.len(),
            m.frames,
            m.frames as f64 / m.fps,
            100.0 * m.explained,
            g.count,
            if g.count == 1 { "" } else { "s" },
            g.rate_hz,
            1.0 + g.peak / g.base.max(1e-12),
            self.model_path.display(),
            o.seconds,
            self.frames,
            o.strength,
            o.direction_deg,
            o.gustiness,
            o.seed,
            if o.looped {
                format!(", a loop (seam {:.5} m, largest step {:.5} m)", self.steps.1, self.steps.0)
            } else {
                String::new()
            },
            self.out.display(),
            self.picture.display()
        )
    }
}

impl Summary for WindSummary {
    fn outcome(&self) -> Outcome {
        let (m, o, g) = (&self.model, &self.options, &self.model.gusts);
        let (lo, hi) = self.tip_modes();
        let counts = json!({
            "fitted": self.fitted,
            "joints": m.levels[0].joints.len(),
            "capture_frames": m.frames,
            "explained": m.explained,
            "gusts": g.count,
            "gust_rate_hz": g.rate_hz,
            "tip_peak_hz": [lo, hi],
            "frames": self.frames,
            "seconds": o.seconds,
            "strength": o.strength,
            "direction_deg": o.direction_deg,
            "gustiness": o.gustiness,
            "seed": o.seed,
            "loop": o.looped,
            "largest_step": self.steps.0,
            "seam_step": self.steps.1,
        });
        let mut outputs = with_json(&self.out);
        if self.fitted {
            outputs.push(self.model_path.clone());
        }
        outputs.push(self.picture.clone());
        outcome("wind", outputs, counts)
    }
}

/// The wind model written beside `out`: `gale.usda` gives `gale_wind.json`.
pub fn wind_model_path(out: &std::path::Path) -> PathBuf {
    beside(out, "_wind.json")
}

/// The spectra's picture written beside `out`: `gale.usda` gives `gale_wind.png`.
pub fn wind_picture_path(out: &std::path::Path) -> PathBuf {
    beside(out, "_wind.png")
}

/// `out`'s file stem with `suffix`, in its folder.
fn beside(out: &std::path::Path, suffix: &str) -> PathBuf {
    let stem = out.file_stem().map_or_else(|| "wind".into(), |s| s.to_string_lossy().into_owned());
    out.with_file_name(format!("{stem}{suffix}"))
}

/// New wind for the skeleton asset `io.skeleton` by `o`, from `model` (a `wind.json`) or a
/// model fitted on the asset's own animation (written beside the output), written as `io.out`.
pub fn wind_asset(io: &SkeletonInOut, model: Option<&std::path::Path>, o: &WindOptions) -> Result<WindSummary> {
    use crate::profile::stage;
    usda_output(&io.out, "out", "a skeleton asset")?;
    let mut skeleton = stage("read", || read_skeleton_asset(&io.skeleton))?;
    let (model, model_path, fitted) = match model {
        Some(path) => (read_model(path)?, path.to_path_buf(), false),
        None => {
            let fitted = stage("fit", || fit(&skeleton)).map_err(|e| e.context(io.skeleton.display()))?;
            (fitted, wind_model_path(&io.out), true)
        }
    };
    let capture = skeleton.level_alone();
    let steps = stage("synthesize", || synthesize(&mut skeleton, &model, o)).map_err(|e| {
        match model_path.is_file() && !fitted {
            true if e.kind() == crate::error::ErrorKind::Invalid => e.context(model_path.display()),
            _ => e,
        }
    })?;
    let picture = wind_picture_path(&io.out);
    stage("write", || -> Result<()> {
        if fitted {
            crate::output::write_json(&model_path, &model)?;
        }
        stage("picture", || crate::author::wind::picture::write_wind_png(&picture, &capture, &skeleton, &model))?;
        stage("skeleton asset", || write_skeleton_asset(&io.out, &io.name, &skeleton))
    })?;
    Ok(WindSummary {
        model,
        model_path,
        fitted,
        options: *o,
        frames: skeleton.frames(),
        steps,
        out: io.out.clone(),
        picture,
    })
}

/// What `windcap scatter` did.
pub struct ScatterSummary {
    pub patch: Patch,
    pub out: PathBuf,
}

impl fmt::Display for ScatterSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = &self.patch;
        let own = p.instances.iter().filter(|i| i.strength != 1.0).count();
        let per_lod: Vec<String> = p
            .lod_bands
            .iter()
            .map(|b| format!("{} {}", p.instances.iter().filter(|i| i.lod == b.variant).count(), b.variant))
            .collect();
        write!(
            f,
            "scatter: {} plants {:.2} m apart or more in {} x {} m, {} frames, {own} with their own sway strength, instances of {} prototypes; levels of detail: {} -> {}",
            p.instances.len(),
            p.spacing,
            p.area[0],
            p.area[1],
            p.frames,
            p.prototypes.len(),
            per_lod.join(", "),
            self.out.display()
        )
    }
}

/// Plants the bound plant `plant` by `o` into the patch `out` (`.usda`, with its `.json`),
/// under a root prim named `name`.
pub fn scatter_plant(
    plant: &std::path::Path,
    o: &ScatterOptions,
    out: &std::path::Path,
    name: &str,
) -> Result<ScatterSummary> {
    usda_output(out, "out", "the patch")?;
    let info = crate::usd::plant::read_plant_info(plant)?;
    // The plant's joints are its skeleton asset's, placed on the mesh.
    let skeleton = read_skeleton_asset(&info.skeleton)?
        .placed(&info.world_from_skel)
        .ok_or_else(|| Error::invalid(plant.display(), format!("its {PLACEMENT_CUSTOM_DATA} is not a similarity")))?;
    let source = PlantSource {
        reference: relative_path(&folder_of(out), plant).display().to_string(),
        start_time_code: info.start_time_code,
        frames: info.frames,
        fps: info.fps,
        skeleton: &skeleton,
    };
    let patch = scatter(o, &source)?;
    crate::output::write_json(&out.with_extension("json"), &patch)?;
    let usd = PatchUsd {
        name,
        plant_reference: &patch.plant,
        timing: Timing { start_time_code: patch.start_time_code, frames: patch.frames, fps: patch.fps },
        prototypes: patch
            .prototypes
            .iter()
            .map(|q| PrototypeUsd {
                name: &q.name,
                lod: &q.lod,
                time_offset: q.time_offset,
                animation: q.animation.as_deref(),
            })
            .collect(),
        animations: patch
            .animations
            .iter()
            .map(|a| SwayUsd { name: &a.name, joints: &a.joints, local: &a.local })
            .collect(),
        instances: patch
            .instances
            .iter()
            .map(|i| PatchInstanceUsd {
                name: &i.name,
                prototype: &i.prototype,
                position: i.position,
                yaw_deg: i.yaw_deg,
                scale: i.scale,
            })
            .collect(),
    };
    write_patch_usda(out, &usd)?;
    Ok(ScatterSummary { patch, out: out.to_path_buf() })
}
