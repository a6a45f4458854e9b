//! `windcap demo`: every stage on a synthetic clip, end to end, into one folder: the shrub
//! synthesised, masked, tracked, clustered, made a skeleton, a different shrub bound to it and
//! rendered, the motion looped and bound again, new wind played through the plant's fitted
//! response, and a patch of 16 plants rendered from above.

use std::path::{Path, PathBuf};

use crate::author::cycle::LoopOptions;
use crate::author::scatter::ScatterOptions;
use crate::cluster::hierarchy::ClusterOptions;
use crate::error::{Error, Result};
use crate::footage::{Clip, OpenOptions};
use crate::mask::{Background, MaskOptions};
use crate::pipeline::authoring::{SkeletonInOut, make_loop_asset, scatter_plant};
use crate::pipeline::bind::{BindOptions, bind_loaded, synth_mesh};
use crate::pipeline::extract::{SkeletonStageOptions, cluster, mask, skeleton, track};
use crate::pipeline::outcome::{Outcome, Summary, files_in, outcome};
use crate::render::backend::Backend;
use crate::render::frames::{FrameSpec, RenderOptions, render_batch};
use crate::render::povray::PovRay;
use crate::render::renderer::check_renderer;
use crate::render::scene::CameraMove;
use crate::skeleton::SkeletonOptions;
use crate::synth::{SynthOptions, write_synth};
use crate::track::TrackOptions;

/// The demo's choices.
#[derive(Debug, Clone)]
pub struct DemoOptions {
    pub out: PathBuf,
    pub seed: u64,
    /// Frames of the synthetic clip.
    pub frames: usize,
}

impl Default for DemoOptions {
    fn default() -> Self {
        Self { out: PathBuf::from("demo_out"), seed: 1, frames: SynthOptions::default().frames }
    }
}

/// Runs the demo, telling `say` what each step does and did.
pub fn demo(o: &DemoOptions, say: &mut dyn FnMut(String)) -> Result<DemoSummary> {
    let out = &o.out;
    let synth_dir = out.join("synth");
    let options = SynthOptions { seed: o.seed, frames: o.frames, ..SynthOptions::default() };
    say(format!("demo 1/11: synthesising a wind-blown shrub ({} frames) into {}", options.frames, synth_dir.display()));
    write_synth(&options, &synth_dir)?;
    say("demo 2/11: masking the plant against its background".into());
    let clip = Clip::open(&synth_dir.join("frames"), &OpenOptions::default())?;
    let background = Background::Clip(Clip::open(&synth_dir.join("background"), &OpenOptions::default())?);
    say(mask(&clip, &background, &MaskOptions::default(), out)?.to_string());
    say("demo 3/11: tracking features over the clip".into());
    let tracked = track(&clip, &background, &TrackOptions::default(), out, Some(&out.join("tracks")))?;
    say(tracked.to_string());
    say("demo 4/11: clustering the features into branches".into());
    let lods = ClusterOptions { lod: vec![3, 6], ..ClusterOptions::default() };
    let clustered = cluster(&tracked.tracks, &lods, out, Some(&clip))?;
    say(clustered.to_string());
    say("demo 5/11: building the skeleton and writing it as UsdSkel".into());
    let stage = SkeletonStageOptions {
        build: SkeletonOptions::default(),
        max_joints: None,
        start_time_code: Some(1001),
        name: "Plant".into(),
    };
    say(skeleton(&tracked.tracks, &clustered.hierarchy, &stage, out, Some(&clip))?.to_string());
    say("demo 6/11: making a target shrub mesh, different from the filmed one".into());
    let target = out.join("target");
    say(synth_mesh(&crate::synth::target::TargetOptions::default(), &target, false)?.to_string());
    say("demo 7/11: binding it to the skeleton: plant_anim.usda and plant_anim.glb".into());
    let bind = BindOptions {
        gltf: Some(out.join("plant_anim.glb")),
        ..BindOptions::new(out.join("skeleton.usda"), target.join("shrub.glb"), out.join("plant_anim.usda"))
    };
    let model = crate::mesh::read_mesh(&bind.mesh)?;
    let extracted = crate::usd::skel_read::read_skeleton_asset(&bind.skeleton)?;
    say(bind_loaded(&extracted, &model, &bind)?.to_string());
    say("demo 8/11: rendering every tenth frame through POV-Ray: a contact sheet".into());
    let rendered = demo_render(&bind.out, CameraMove::Fixed, &out.join("renders"), "8/11", say)?;
    // 120 frames blended over 12 on the default 150-frame clip; what fits of a shorter one.
    let blend = (o.frames / 12).clamp(1, 12);
    let length = 120.min(o.frames.saturating_sub(blend + 2)).max(2);
    say(format!("demo 9/11: a seamless {length}-frame loop of the motion, the mesh bound to it: plant_loop.usda"));
    let io =
        SkeletonInOut { skeleton: out.join("skeleton.usda"), out: out.join("loop.usda"), name: "PlantLoop".into() };
    let tolerance = if length < 120 { 0 } else { length / 10 };
    say(make_loop_asset(&io, &LoopOptions { length, tolerance, blend, repeats: 2 })?.to_string());
    let loop_bind = BindOptions {
        skeleton: io.out.clone(),
        out: out.join("plant_loop.usda"),
        gltf: Some(out.join("plant_loop.glb")),
        name: "PlantLoop".into(),
        ..bind
    };
    let looped = crate::usd::skel_read::read_skeleton_asset(&loop_bind.skeleton)?;
    say(bind_loaded(&looped, &model, &loop_bind)?.to_string());
    let wind = demo_wind(out, o.frames as f64 / options.fps, say)?;
    say("demo 11/11: a patch of 16 plants, each with its own place, timing and sway: patch.usda".into());
    let area = [4.0, 4.0];
    let scatter = ScatterOptions {
        count: 16,
        area,
        seed: o.seed,
        camera: ScatterOptions::camera_for_area(area),
        ..ScatterOptions::default()
    };
    let patch = out.join("patch.usda");
    say(scatter_plant(&loop_bind.out, &scatter, &patch, crate::pipeline::authoring::PATCH_NAME)?.to_string());
    if rendered {
        demo_render(&patch, CameraMove::Overview, &out.join("renders_patch"), "11/11", say)?;
    }
    Ok(DemoSummary { out: out.clone(), wind })
}

/// The demo's tenth step: 30 s of new wind from the plant's response fitted on the clip
/// (`wind.usda`, `wind_wind.json`), where the clip of `seconds` is long enough to fit; whether
/// it was.
fn demo_wind(out: &Path, seconds: f64, say: &mut dyn FnMut(String)) -> Result<bool> {
    use crate::author::wind::{MIN_SECONDS, WindOptions};
    if seconds < MIN_SECONDS {
        say(format!(
            "demo 10/11: new wind skipped: the clip's {seconds:.1} s are too short to fit (at least {MIN_SECONDS} s)"
        ));
        return Ok(false);
    }
    say("demo 10/11: 30 s of new wind from the plant's response to the clip's: wind.usda".into());
    let io =
        SkeletonInOut { skeleton: out.join("skeleton.usda"), out: out.join("wind.usda"), name: "PlantWind".into() };
    let o = WindOptions { seconds: 30.0, ..WindOptions::default() };
    say(crate::pipeline::authoring::wind_asset(&io, None, &o)?.to_string());
    Ok(true)
}

/// What `windcap demo` did: every output is in `out`.
pub struct DemoSummary {
    pub out: PathBuf,
    /// Whether the clip was long enough for new wind.
    pub wind: bool,
}

impl std::fmt::Display for DemoSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "demo: done; outputs in {}", self.out.display())
    }
}

impl Summary for DemoSummary {
    fn outcome(&self) -> Outcome {
        let mut names = vec!["skeleton.usda", "plant_anim.usda", "plant_anim.glb", "loop.usda", "plant_loop.usda"];
        if self.wind {
            names.push("wind.usda");
        }
        names.push("patch.usda");
        outcome("demo", files_in(&self.out, &names), serde_json::json!({}))
    }
}

/// Renders every tenth frame of the USD asset at `path` through POV-Ray into `out`, with a
/// contact sheet; says so and returns false where POV-Ray is missing.
fn demo_render(path: &Path, camera: CameraMove, out: &Path, step: &str, say: &mut dyn FnMut(String)) -> Result<bool> {
    let renderer = Backend::PovRay(PovRay::default());
    if let Err(e) = check_renderer(renderer.renderer()) {
        say(format!("demo {step}: rendering skipped, {e} (tools/demo.sh installs it)"));
        return Ok(false);
    }
    let asset = crate::render::asset::read_asset(path)?;
    let options = RenderOptions {
        renderer,
        camera,
        frames: Some(FrameSpec {
            first: asset.start_time_code,
            last: asset.start_time_code + asset.frames as i64 - 1,
            step: 10,
        }),
        width: 320,
        height: 240,
        spp: 4,
        jobs: 2,
        force: false,
        chunk: None,
        keep_scenes: false,
    };
    let report = render_batch(&asset, &options, out)?;
    say(format!(
        "render: {} frames -> {}",
        report.rendered.len() + report.skipped.len(),
        out.join("contact_sheet.png").display()
    ));
    if let Some((code, e)) = report.failed.first() {
        return Err(Error::tool("render", format!("frame {code} failed: {e}")));
    }
    Ok(true)
}
