//! The command line: [`args`] holds what the user typed (clap's derive, the only place it is
//! used); this file resolves it into the library's option types, complete before any work
//! starts, calls the one [`crate::pipeline`] function of the command, and prints its report.
//! [`flag`] maps the library's option names back to flags for error messages.

pub mod args;
pub mod choices;
mod outcome;
pub mod values;

use std::path::Path;

use crate::author::cycle::LoopOptions;
use crate::author::retime::RetimeOptions;
use crate::author::scatter::ScatterOptions;
use crate::cluster::hierarchy::{ClusterOptions, Cut};
use crate::error::{Error, Result};
use crate::footage::{Clip, OpenOptions};
use crate::mask::{Background, MaskOptions};
use crate::pipeline::authoring::{SkeletonInOut, make_loop_asset, retime_asset, scatter_plant};
use crate::pipeline::bind::{BindOptions, bind, synth_mesh};
use crate::pipeline::extract::{ClipInput, ExtractOptions, SkeletonStageOptions};
use crate::pipeline::outcome::Summary;
use crate::pipeline::render::RenderJob;
use crate::render::frames::RenderOptions;
use crate::render::renderer::{Renderer, RendererKind, SceneTemplate};
use crate::skeleton::SkeletonOptions;
use crate::skin::bind::Placement;
use crate::track::TrackOptions;
use args::{
    BindArgs, ClipAndBackground, ClusterFlags, Command, FitArg, MaskFlags, Refine, RenderArgs, SkeletonFlags,
    TrackFlags,
};

/// Runs one parsed command line. Its words go to standard output, or with `json` to standard
/// error with one JSON object (`schemas/run.schema.json`) on standard output, the error's too
/// when it fails; warnings always go to standard error.
pub fn run(cli: args::Cli) -> Result<()> {
    let started = std::time::Instant::now();
    let name = cli.command.name();
    let json = cli.json;
    // `--json` changes what is printed, not what is written: outputs record the rest. A batch's
    // outputs record the batch and its manifest alone, the same however it is run (every clip
    // here, or a stage of a clip at a time on a farm, into any folder).
    let arguments = match &cli.command {
        Command::Batch(a) => vec!["batch".to_string(), a.manifest.display().to_string()],
        _ => std::env::args().skip(1).filter(|a| a != "--json").collect(),
    };
    crate::provenance::set(arguments, cli.command.source().map(|p| p.display().to_string()));
    let result = execute(cli.command, json);
    let seconds = started.elapsed().as_secs_f64();
    match result {
        Ok(Done { text, outcome, failure }) => {
            warn(&outcome.warnings);
            if json {
                eprintln!("{text}");
                println!("{}", outcome::run_json(&outcome, seconds, failure.as_ref()));
            } else {
                println!("{text}");
            }
            failure.map_or(Ok(()), Err)
        }
        Err(e) => {
            if json {
                let empty = crate::pipeline::outcome::Outcome { command: name, ..Default::default() };
                println!("{}", outcome::run_json(&empty, seconds, Some(&e)));
            }
            Err(e)
        }
    }
}

/// A command line clap refused: with `--json` anywhere on it, the usage error as the run's JSON
/// object too (exit code 2), so a script reading standard output sees it.
pub fn usage_error(e: &clap::Error) {
    use clap::error::ErrorKind::{DisplayHelp, DisplayVersion};
    if !matches!(e.kind(), DisplayHelp | DisplayVersion) && std::env::args().any(|a| a == "--json") {
        let message = e.render().to_string();
        println!("{}", outcome::usage_json(message.trim(), e.exit_code()));
    }
}

/// What a command did: what it said, its outcome, and the error it ends with after writing
/// what it could (failed frames, failed clips).
struct Done {
    text: String,
    outcome: crate::pipeline::outcome::Outcome,
    failure: Option<Error>,
}

/// The summary's words and outcome.
fn done(summary: &impl Summary) -> Result<Done> {
    Ok(Done { text: summary.to_string(), outcome: summary.outcome(), failure: None })
}

/// The summary's words and outcome, and the error it ends with.
fn done_or_failed(summary: &impl Summary, failure: Option<Error>) -> Result<Done> {
    Ok(Done { failure, ..done(summary)? })
}

fn execute(command: Command, json: bool) -> Result<Done> {
    use crate::pipeline::extract as x;
    match command {
        Command::Synth(a) => {
            let o = crate::synth::SynthOptions {
                width: a.width,
                height: a.height,
                frames: a.frames,
                background_frames: a.background_frames,
                fps: a.fps,
                seed: a.seed,
                terminals: a.terminals,
                leaves_per_terminal: a.leaves,
                wind: a.wind,
                toward_camera: a.toward_camera,
                noise_sigma: a.noise,
                filming: crate::synth::Filming::chosen(a.as_filmed, a.shake, a.flicker, a.scenery),
                video: a.video || a.as_filmed,
            };
            done(&crate::pipeline::synth(&o, &a.out)?)
        }
        Command::Mask(a) => {
            let (clip, background) = open_clip_and_background(&a.input)?;
            let options = MaskOptions { start_time_code: a.start_frame, ..mask_options(&a.mask) };
            done(&x::mask(&clip, &background, &options, &a.out)?)
        }
        Command::Track(a) => {
            let options = track_options(&a.track)?;
            let (clip, background) = open_clip_and_background(&a.input)?;
            done(&x::track(&clip, &background, &options, &a.out, a.overlay.as_deref())?)
        }
        Command::Cluster(a) => {
            let options = ClusterOptions { save_distances: a.save_distances.clone(), ..cluster_options(&a.cluster) };
            let tracks = crate::track::read_tracks(&a.tracks)?;
            let clip = a.clip.as_deref().map(|c| Clip::open(c, &OpenOptions::default())).transpose()?;
            done(&x::cluster(&tracks, &options, &a.out, clip.as_ref())?)
        }
        Command::Skeleton(a) => {
            let options = skeleton_options(&a.skeleton)?;
            let tracks = crate::track::read_tracks(&a.tracks)?;
            let hierarchy = crate::cluster::hierarchy::read_hierarchy(&a.hierarchy)?;
            let clip = a.clip.as_deref().map(|c| Clip::open(c, &OpenOptions::default())).transpose()?;
            done(&x::skeleton(&tracks, &hierarchy, &options, &a.out, clip.as_ref())?)
        }
        Command::Extract(a) => {
            // Every option is resolved, and every input opened, before any work starts.
            let o = ExtractOptions {
                track: track_options(&a.track)?,
                cluster: cluster_options(&a.cluster),
                skeleton: skeleton_options(&a.skeleton)?,
            };
            let (clip, background) = open_clip_and_background(&a.input)?;
            done(&x::extract(&clip, &background, &o, &a.out)?)
        }
        Command::SynthMesh(a) => {
            let (levels, triangles, seed) = (a.levels, a.triangles, a.seed);
            let o = crate::synth::target::TargetOptions { levels, triangles, seed, ..Default::default() };
            done(&synth_mesh(&o, &a.out, a.instanced_leaves)?)
        }
        Command::Bind(a) => done(&bind(&bind_options(&a)?)?),
        Command::Batch(a) => {
            use crate::pipeline::batch::{BatchRun, Stage, plan_batch, run_batch};
            let how = match (&a.emit_jobs, &a.stage) {
                (Some(kind), _) if kind != "slurm" => {
                    return Err(Error::option("emit_jobs", format!("'{kind}': the farm kinds are: slurm")));
                }
                (Some(_), _) => BatchRun::EmitSlurm,
                (None, Some(s)) if s == "summary" => BatchRun::Summary,
                (None, Some(s)) => {
                    let stage = Stage::named(s)?;
                    let clip = a
                        .clip_index
                        .ok_or_else(|| Error::option("stage", "a stage runs for one clip: give --clip-index"))?;
                    BatchRun::Stage { stage, clip }
                }
                (None, None) => BatchRun::Here { jobs: a.jobs },
            };
            let summary = run_batch(&plan_batch(&a.manifest, &a.out)?, how)?;
            done_or_failed(&summary, summary.failure())
        }
        Command::Render(a) => {
            let summary = render(&a)?;
            done_or_failed(&summary, summary.failure())
        }
        Command::Loop(a) => {
            let io = SkeletonInOut { skeleton: a.skeleton, out: a.out, name: a.name };
            let cycle = LoopOptions::for_length(a.length);
            let o = LoopOptions {
                tolerance: a.tolerance.unwrap_or(cycle.tolerance),
                blend: a.blend,
                repeats: a.repeats,
                ..cycle
            };
            done(&make_loop_asset(&io, &o)?)
        }
        Command::Retime(a) => {
            let io = SkeletonInOut { skeleton: a.skeleton, out: a.out, name: a.name };
            let o = RetimeOptions { strength: a.strength, mirror: a.mirror, speed: a.speed };
            done(&retime_asset(&io, &o)?)
        }
        Command::Scatter(a) => {
            let area = a.area.0;
            let camera = a.camera.map_or(ScatterOptions::camera_for_area(area), |c| c.0);
            let o = ScatterOptions {
                count: a.count,
                area,
                seed: a.seed,
                spacing: a.spacing,
                scale_jitter: a.scale_jitter,
                strength_jitter: a.strength_jitter,
                camera,
                lod_distances: a.lod_distances.clone(),
                frames: a.frames,
            };
            done(&scatter_plant(&a.plant, &o, &a.out, &a.name)?)
        }
        Command::Demo(a) => {
            // Each stage's line as it finishes: the demo is long.
            let say = |line: String| if json { eprintln!("{line}") } else { println!("{line}") };
            let o = crate::pipeline::demo::DemoOptions { out: a.out, seed: a.seed, frames: a.frames };
            done(&crate::pipeline::demo::demo(&o, &mut { say })?)
        }
    }
}

/// The flag of the library option `field`, as clap knows it: the argument whose id is the
/// field's name (`args.rs` gives a flag named otherwise its field's id); a field no flag sets
/// shows as its name with dashes.
pub fn flag(field: &str) -> String {
    use clap::CommandFactory as _;
    let cli = args::Cli::command();
    let long = std::iter::once(&cli)
        .chain(cli.get_subcommands())
        .flat_map(|c| c.get_arguments())
        .find(|a| a.get_id() == field)
        .and_then(|a| a.get_long().map(str::to_string));
    format!("--{}", long.unwrap_or_else(|| field.replace('_', "-")))
}

/// Shows each warning on standard error, its option names as flags.
fn warn<'a>(warnings: impl IntoIterator<Item = &'a String>) {
    for w in warnings {
        eprintln!("windcap: warning: {}", crate::error::render_options(w, flag));
    }
}

fn clip_input(input: &ClipAndBackground) -> ClipInput {
    let a = &input.clip;
    ClipInput {
        clip: a.clip.clone(),
        open: OpenOptions { frames: a.frames, fps: a.fps, deinterlace: a.deinterlace.map(Into::into) },
        background: input.background.clone(),
        matte: input.matte.clone(),
    }
}

/// Opens the plant clip and its background.
fn open_clip_and_background(input: &ClipAndBackground) -> Result<(Clip, Background)> {
    crate::pipeline::extract::open_clip_and_background(&clip_input(input))
}

fn mask_options(a: &MaskFlags) -> MaskOptions {
    MaskOptions { confidence: a.confidence, min_sigma: a.min_sigma, clean_radius: a.clean, ..MaskOptions::default() }
}

fn track_options(a: &TrackFlags) -> Result<TrackOptions> {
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

fn cluster_options(a: &ClusterFlags) -> ClusterOptions {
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

fn skeleton_options(a: &SkeletonFlags) -> Result<SkeletonStageOptions> {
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

fn bind_options(a: &BindArgs) -> Result<BindOptions> {
    let placement = match (&a.skeleton_transform, a.fit) {
        // Row-major rows of a row-vector matrix: its transpose is the column-vector matrix.
        (Some(m), _) => Placement::Matrix(nalgebra::Matrix4::from_row_slice(&m.0).transpose()),
        (None, FitArg::Height) => Placement::Height,
        (None, FitArg::Bbox) => Placement::Bbox,
        (None, FitArg::None) => Placement::None,
    };
    Ok(BindOptions {
        skeleton: a.skeleton.clone(),
        mesh: a.mesh.clone(),
        out: a.out.clone(),
        placement,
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

fn render_options(a: &RenderArgs) -> Result<RenderOptions> {
    let [width, height] = a.resolution.0;
    // A program given by a path (not a name looked up on PATH) must not depend on the folder
    // the renderer runs in.
    let program = |p: &Path| match p.components().count() {
        1 => p.to_path_buf(),
        _ => std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf()),
    };
    let kind = RendererKind::from(a.renderer);
    let template = a.scene_template.as_deref().map(|p| SceneTemplate::read(p, kind)).transpose()?;
    let renderer = match kind {
        RendererKind::Mitsuba => {
            Renderer::Mitsuba { program: program(&a.mitsuba), variant: a.mitsuba_variant.clone(), template }
        }
        RendererKind::PovRay => Renderer::PovRay { program: program(&a.povray), template },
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

fn render(a: &RenderArgs) -> Result<crate::pipeline::render::RenderSummary> {
    let options = render_options(a)?;
    let slurm_script = match &a.emit_jobs {
        Some(e) if e[0] != "slurm" => {
            return Err(Error::option("emit_jobs", format!("'{}': the farm kinds are: slurm", e[0])));
        }
        Some(e) => Some(Path::new(&e[1])),
        None => None,
    };
    let job = RenderJob {
        asset: &a.asset,
        options: &options,
        out: &a.out,
        slurm_script,
        movie: a.movie,
        assemble: a.assemble,
    };
    crate::pipeline::render::render(&job)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{CommandFactory as _, Parser as _};

    fn parse(words: &[&str]) -> Command {
        args::Cli::try_parse_from(std::iter::once("windcap").chain(words.iter().copied())).unwrap().command
    }

    #[test]
    fn the_command_line_is_well_formed() {
        args::Cli::command().debug_assert();
    }

    #[test]
    fn a_command_given_no_options_resolves_to_the_librarys_defaults() {
        let Command::Extract(a) = parse(&["extract", "clip", "--out", "o"]) else { panic!() };
        let o = ExtractOptions {
            track: track_options(&a.track).unwrap(),
            cluster: cluster_options(&a.cluster),
            skeleton: skeleton_options(&a.skeleton).unwrap(),
        };
        assert_eq!(o, ExtractOptions::default());
        assert_eq!(clip_input(&a.input).open, OpenOptions::default());
        let Command::Mask(a) = parse(&["mask", "clip", "--out", "o"]) else { panic!() };
        assert_eq!(MaskOptions { start_time_code: a.start_frame, ..mask_options(&a.mask) }, MaskOptions::default());
        let Command::Bind(a) = parse(&["bind", "--skeleton", "s.usda", "--mesh", "m.glb", "--out", "p.usda"]) else {
            panic!()
        };
        let expected = BindOptions::new("s.usda".into(), "m.glb".into(), "p.usda".into());
        assert_eq!(bind_options(&a).unwrap(), expected);
        let Command::Render(a) = parse(&["render", "p.usda", "--out", "r"]) else { panic!() };
        assert_eq!(render_options(&a).unwrap(), RenderOptions::default());
        let Command::Loop(a) = parse(&["loop", "s.usda", "--out", "l.usda"]) else { panic!() };
        let o = LoopOptions::for_length(a.length);
        assert_eq!((o, a.blend, a.repeats, a.name.as_str()), (LoopOptions::default(), 12, 2, "Plant"));
        let Command::Retime(a) = parse(&["retime", "s.usda", "--out", "r.usda"]) else { panic!() };
        assert_eq!(RetimeOptions { strength: a.strength, mirror: a.mirror, speed: a.speed }, RetimeOptions::default());
        let Command::Synth(a) = parse(&["synth", "--out", "s"]) else { panic!() };
        let d = crate::synth::SynthOptions::default();
        assert_eq!(
            (a.width, a.height, a.frames, a.seed, a.leaves, a.noise),
            (d.width, d.height, d.frames, d.seed, 36, 0.01)
        );
        let Command::Scatter(a) = parse(&["scatter", "p.usda", "--out", "patch.usda"]) else { panic!() };
        let d = ScatterOptions::default();
        assert_eq!(
            (a.count, a.area.0, a.seed, a.scale_jitter, a.strength_jitter),
            (d.count, d.area, d.seed, 0.15, 0.25)
        );
    }

    #[test]
    fn library_options_show_as_the_flags_clap_knows() {
        for (field, shown) in [
            ("half_window", "--window"),
            ("candidates_factor", "--candidates"),
            ("keep_partial", "--all-tracks"),
            ("clean_radius", "--clean"),
            ("base_px", "--base"),
            ("world_from_skel", "--skeleton-transform"),
            ("leaves_per_terminal", "--leaves"),
            ("plant_height", "--plant-height"),
            ("min_groups", "--min-groups"),
            ("chunk_index", "--chunk-index"),
            ("shutter", "--shutter"),
        ] {
            assert_eq!(flag(field), shown, "{field}");
        }
    }
}
