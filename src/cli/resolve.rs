//! The second phase of reading a command line: what the user typed ([`super::args`]) resolved
//! into the library's option types, complete before any work starts.

use std::path::Path;

use crate::author::scatter::ScatterOptions;
use crate::cli::args::{
    BatchArgs, BindArgs, ClipAndBackground, ClusterFlags, MaskFlags, Refine, RenderArgs, ScatterArgs, SkeletonFlags,
    SynthArgs, TrackFlags,
};
use crate::cluster::hierarchy::{ClusterOptions, Cut};
use crate::error::{Error, Result};
use crate::footage::{Clip, OpenOptions};
use crate::mask::{Background, MaskOptions};
use crate::pipeline::batch::{BatchRun, Stage};
use crate::pipeline::bind::BindOptions;
use crate::pipeline::extract::{ClipInput, SkeletonStageOptions};
use crate::pipeline::render::{RenderJob, SlurmScript};
use crate::render::backend::{Backend, RendererKind};
use crate::render::frames::RenderOptions;
use crate::render::mitsuba::Mitsuba;
use crate::render::povray::PovRay;
use crate::render::template::SceneTemplate;
use crate::skeleton::SkeletonOptions;
use crate::skin::bind::Placement;
use crate::track::TrackOptions;

/// The plant clip and its background as the library opens them.
pub(super) fn clip_input(input: &ClipAndBackground) -> ClipInput {
    let a = &input.clip;
    ClipInput {
        clip: a.clip.clone(),
        open: OpenOptions { frames: a.frames, fps: a.fps, deinterlace: a.deinterlace.map(Into::into) },
        background: input.background.clone(),
        matte: input.matte.clone(),
    }
}

/// Opens the plant clip and its background.
pub(super) fn open_clip_and_background(input: &ClipAndBackground) -> Result<(Clip, Background)> {
    crate::pipeline::extract::open_clip_and_background(&clip_input(input))
}

pub(super) fn synth_options(a: &SynthArgs) -> crate::synth::SynthOptions {
    crate::synth::SynthOptions {
        width: a.width,
        height: a.height,
        frames: a.frames,
        background_frames: a.background_frames,
        fps: a.fps,
        seed: a.seed,
        terminals: a.terminals,
        leaves_per_terminal: a.leaves,
        wind: a.wind,
        wind_direction_deg: a.wind_direction,
        toward_camera: a.toward_camera,
        noise_sigma: a.noise,
        filming: crate::synth::Filming::chosen(a.as_filmed, a.shake, a.flicker, a.scenery),
        video: a.video || a.as_filmed,
    }
}

pub(super) fn scatter_options(a: &ScatterArgs) -> ScatterOptions {
    let area = a.area.0;
    ScatterOptions {
        count: a.count,
        area,
        seed: a.seed,
        spacing: a.spacing,
        scale_jitter: a.scale_jitter,
        strength_jitter: a.strength_jitter,
        camera: a.camera.map_or(ScatterOptions::camera_for_area(area), |c| c.0),
        lod_distances: a.lod_distances.clone(),
        frames: a.frames,
    }
}

pub(super) fn mask_options(a: &MaskFlags) -> MaskOptions {
    MaskOptions { confidence: a.confidence, min_sigma: a.min_sigma, clean_radius: a.clean, ..MaskOptions::default() }
}

pub(super) fn track_options(a: &TrackFlags) -> Result<TrackOptions> {
    if a.window.is_multiple_of(2) {
        return Err(Error::option("window", format!("{} is even; the window needs a centre pixel", a.window)));
    }
    let mut o = TrackOptions {
        features: a.features,
        candidates_factor: a.candidates,
        levels: a.levels,
        mask: mask_options(&a.mask),
        keep_partial: a.all_tracks,
        stabilize: a.stabilize.into(),
        ..TrackOptions::default()
    };
    o.detect.block_size = a.block_size;
    o.detect.quality = a.quality;
    o.detect.min_distance = a.min_distance;
    o.step.lk.half_window = a.window / 2;
    o.step.lk.max_iterations = a.iterations;
    o.step.lk.epsilon = a.epsilon;
    o.step.lk.min_eigen = a.min_eigen;
    o.step.fb_threshold = a.fb_threshold;
    o.step.refine = match a.refine {
        Refine::Affine => {
            o.step.refine.map(|r| crate::track::refine::RefineOptions { max_residual: a.max_residual, ..r })
        }
        Refine::None => None,
    };
    Ok(o)
}

pub(super) fn cluster_options(a: &ClusterFlags) -> ClusterOptions {
    ClusterOptions {
        distance: a.distance.into(),
        linkage: a.linkage.into(),
        reject_sigmas: a.reject_sigmas,
        cut: match (a.groups, a.cut_height) {
            (Some(k), _) => Cut::Groups(k),
            (None, Some(h)) => Cut::Height(h),
            (None, None) => Cut::Auto { min: a.min_groups, max: a.max_groups },
        },
        lod: a.lod.clone(),
        save_distances: None,
    }
}

pub(super) fn skeleton_options(a: &SkeletonFlags) -> Result<SkeletonStageOptions> {
    let plane_edits = a.plane_edits.as_deref().map(crate::skeleton::plane_edits::read_plane_edits).transpose()?;
    Ok(SkeletonStageOptions {
        build: SkeletonOptions {
            rig: a.rig.into(),
            depth: a.depth.into(),
            base_px: a.base.map(|b| b.0),
            plant_height: a.plant_height,
            fit_alpha: true,
            plane_edits: plane_edits.unwrap_or_default(),
        },
        max_joints: a.max_joints,
        start_time_code: Some(a.start_frame),
        name: a.name.clone(),
    })
}

pub(super) fn bind_options(a: &BindArgs) -> Result<BindOptions> {
    let placement = match (&a.skeleton_transform, a.fit) {
        // Row-major rows of a row-vector matrix: its transpose is the column-vector matrix.
        (Some(m), _) => Placement::Matrix(nalgebra::Matrix4::from_row_slice(&m.0).transpose()),
        (None, fit) => fit.into(),
    };
    Ok(BindOptions {
        skeleton: a.skeleton.clone(),
        mesh: a.mesh.clone(),
        out: a.out.clone(),
        placement,
        retarget: a.retarget.into(),
        weights: crate::skin::weights::WeightOptions {
            dropoff: a.dropoff,
            max_influences: a.max_influences,
            smooth: a.smooth,
            rigid_parts: a.rigid_parts,
        },
        flatten: a.flatten,
        gltf: a.gltf.clone(),
        bake_frames: a.bake_frames.clone(),
        bake_dir: a.bake_dir.clone(),
        name: a.name.clone(),
    })
}

pub(super) fn render_options(a: &RenderArgs) -> Result<RenderOptions> {
    let [width, height] = a.resolution.0;
    // A program given by a path (not a name looked up on PATH) must not depend on the folder
    // the renderer runs in.
    let program = |p: &Path| match p.components().count() {
        1 => p.to_path_buf(),
        _ => std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf()),
    };
    let kind = RendererKind::from(a.renderer);
    let template = a.scene_template.as_deref().map(|p| SceneTemplate::read(p, kind.placeholders())).transpose()?;
    let renderer = match kind {
        RendererKind::Mitsuba => {
            Backend::Mitsuba(Mitsuba { program: program(&a.mitsuba), variant: a.mitsuba_variant.clone(), template })
        }
        RendererKind::PovRay => Backend::PovRay(PovRay { program: program(&a.povray), template }),
    };
    Ok(RenderOptions {
        renderer,
        camera: a.camera.into(),
        frames: a.frames,
        width,
        height,
        spp: a.spp,
        jobs: a.jobs,
        force: a.force,
        chunk: a.chunk.map(|size| (size, a.chunk_index)),
        keep_scenes: !a.discard_scenes,
    })
}

pub(super) fn render(a: &RenderArgs) -> Result<crate::pipeline::render::RenderSummary> {
    let options = render_options(a)?;
    let slurm = match &a.emit_jobs {
        Some(e) => {
            check_farm_kind(&e[0])?;
            Some(SlurmScript { path: Path::new(&e[1]), flags: super::flag_in })
        }
        None => None,
    };
    let job =
        RenderJob { asset: &a.asset, options: &options, out: &a.out, slurm, movie: a.movie, assemble: a.assemble };
    crate::pipeline::render::render(&job)
}

/// Refuses a farm kind (`--emit-jobs KIND`) windcap does not write.
fn check_farm_kind(kind: &str) -> Result<()> {
    match kind {
        "slurm" => Ok(()),
        _ => Err(Error::option("emit_jobs", format!("'{kind}': the farm kinds are: slurm"))),
    }
}

/// What `windcap batch` is asked to do.
pub(super) fn batch_run(a: &BatchArgs) -> Result<BatchRun> {
    if let Some(kind) = &a.emit_jobs {
        check_farm_kind(kind)?;
        return Ok(BatchRun::EmitSlurm(super::flag_in));
    }
    Ok(match a.stage.as_deref() {
        Some("summary") => BatchRun::Summary,
        Some(s) => {
            let stage = Stage::named(s)?;
            let clip =
                a.clip_index.ok_or_else(|| Error::option("stage", "a stage runs for one clip: give --clip-index"))?;
            BatchRun::Stage { stage, clip }
        }
        None => BatchRun::Here { jobs: a.jobs },
    })
}
