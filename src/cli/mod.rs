//! The command line: `args.rs` holds what the user typed; this file resolves it into the
//! library's option structs, complete before any work starts, and runs the stage.

pub mod args;

use std::path::Path;

use crate::cluster::hierarchy::Hierarchy;
use crate::cluster::hierarchy::{ClusterOptions, Cut, cluster_tracks};
use crate::error::Result;
use crate::footage::{Clip, OpenOptions};
use crate::mask::{Background, MaskOptions, run_mask};
use crate::skeleton::json::{read_plane_edits, skeleton_file};
use crate::skeleton::{SkeletonOptions, build_skeleton};
use crate::synth::{SynthOptions, write_synth};
use crate::track::{TrackOptions, Tracks, track_clip, write_overlays, write_tracks};
use crate::usd::skel::write_skeleton_asset;
use args::{
    BindArgs, ClipAndBackground, ClipArgs, ClusterArgs, ClusterFlags, Command, DemoArgs, ExtractArgs, FitArg, LoopArgs,
    MaskArgs, MaskFlags, Refine, RenderArgs, RendererArg, RetimeArgs, ScatterArgs, SkeletonArgs, SkeletonFlags,
    SynthArgs, SynthMeshArgs, TrackArgs, TrackFlags,
};

/// Runs one parsed command line.
pub fn run(command: Command) -> Result<()> {
    match command {
        Command::Synth(a) => synth(&a),
        Command::Mask(a) => mask(&a),
        Command::Track(a) => track(&a),
        Command::Cluster(a) => cluster(&a),
        Command::Skeleton(a) => skeleton(&a),
        Command::SynthMesh(a) => synth_mesh(&a),
        Command::Bind(a) => bind(&a),
        Command::Render(a) => render(&a),
        Command::Loop(a) => make_loop(&a),
        Command::Retime(a) => retime(&a),
        Command::Scatter(a) => scatter(&a),
        Command::Extract(a) => extract(&a),
        Command::Demo(a) => demo(&a),
    }
}

fn open_options(a: &ClipArgs) -> OpenOptions {
    OpenOptions { frames: a.frames, fps: a.fps, deinterlace: a.deinterlace }
}

fn synth_options(a: &SynthArgs) -> SynthOptions {
    SynthOptions {
        width: a.width,
        height: a.height,
        frames: a.frames,
        background_frames: a.background_frames,
        fps: a.fps,
        seed: a.seed,
        terminals: a.terminals,
        leaves_per_terminal: a.leaves,
        noise_sigma: a.noise,
    }
}

fn synth(a: &SynthArgs) -> Result<()> {
    let options = synth_options(a);
    let scene = write_synth(&options, &a.out)?;
    println!(
        "synth: {} frames + {} background frames at {}x{}, {} joints, {} leaves, {} gust and {} calm frames -> {}",
        options.frames,
        options.background_frames,
        options.width,
        options.height,
        scene.plant.joints.len(),
        scene.plant.leaves.len(),
        scene.wind.gust_frames.len(),
        scene.wind.calm_frames.len(),
        a.out.display()
    );
    Ok(())
}

fn mask_options(a: &MaskFlags) -> MaskOptions {
    MaskOptions { confidence: a.confidence, min_sigma: a.min_sigma, clean_radius: a.clean }
}

/// Opens the plant clip and its background (the same reading options, all its frames).
fn open_clip_and_background(input: &ClipAndBackground) -> Result<(Clip, Background)> {
    let open = open_options(&input.clip);
    let plant = Clip::open(&input.clip.clip, &open)?;
    let background = if input.background.as_os_str() == "median" {
        Background::Median
    } else {
        Background::Clip(Clip::open(&input.background, &OpenOptions { frames: None, ..open })?)
    };
    Ok((plant, background))
}

fn mask(a: &MaskArgs) -> Result<()> {
    let (clip, background) = open_clip_and_background(&a.input)?;
    run_mask_and_report(&clip, &background, &mask_options(&a.mask), &a.out)
}

fn track_options(a: &TrackFlags) -> Result<TrackOptions> {
    if a.window.is_multiple_of(2) {
        return Err(crate::Error::invalid(
            "--window",
            format!("{} is even; the window needs a centre pixel", a.window),
        ));
    }
    let defaults = TrackOptions::default();
    let mut o = TrackOptions {
        features: a.features,
        candidates_factor: a.candidates,
        levels: a.levels,
        mask: mask_options(&a.mask),
        keep_partial: a.all_tracks,
        ..defaults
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

fn track(a: &TrackArgs) -> Result<()> {
    let options = track_options(&a.track)?;
    let (clip, background) = open_clip_and_background(&a.input)?;
    run_track_and_report(&clip, &background, &options, &a.out, a.overlay.as_deref())?;
    Ok(())
}

fn run_track_and_report(
    clip: &Clip,
    background: &Background,
    options: &TrackOptions,
    out: &Path,
    overlay: Option<&Path>,
) -> Result<Tracks> {
    let tracks = track_clip(clip, background, options)?;
    crate::output::create_dir(out)?;
    write_tracks(&out.join("tracks.json"), &tracks)?;
    let kept = tracks.complete_tracks().count();
    if kept < options.features {
        eprintln!(
            "windcap: warning: only {kept} of the {} requested features were tracked over the whole clip ({} candidates); all of them are kept",
            options.features, tracks.candidates
        );
    }
    println!(
        "track: {kept} complete tracks over {} frames ({} candidates, {} complete; lost: {} matching, {} forward-backward, {} residual, {} background) -> {}",
        tracks.frames,
        tracks.candidates,
        tracks.complete,
        tracks.losses.matching,
        tracks.losses.forward_backward,
        tracks.losses.residual,
        tracks.losses.background,
        out.join("tracks.json").display()
    );
    if let Some(dir) = overlay {
        write_overlays(clip, &tracks, dir)?;
        println!("track: overlays -> {}", dir.display());
    }
    Ok(tracks)
}

fn run_mask_and_report(clip: &Clip, background: &Background, options: &MaskOptions, out: &Path) -> Result<()> {
    let report = run_mask(clip, background, options, out)?;
    let mean = report.foreground_fraction.iter().sum::<f64>() / report.frames.max(1) as f64;
    println!("mask: {} frames, {:.1}% plant on average -> {}", report.frames, 100.0 * mean, out.display());
    Ok(())
}

fn cluster_options(a: &ClusterFlags) -> ClusterOptions {
    ClusterOptions {
        distance: a.distance,
        linkage: a.linkage,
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

fn cluster(a: &ClusterArgs) -> Result<()> {
    let options = ClusterOptions { save_distances: a.save_distances.clone(), ..cluster_options(&a.cluster) };
    let tracks = crate::track::read_tracks(&a.tracks)?;
    let first_frame = match &a.clip {
        Some(c) => Some(Clip::open(c, &OpenOptions::default())?),
        None => None,
    };
    run_cluster_and_report(&tracks, &options, &a.out, first_frame.as_ref())?;
    Ok(())
}

fn run_cluster_and_report(
    tracks: &Tracks,
    options: &ClusterOptions,
    out: &Path,
    clip: Option<&Clip>,
) -> Result<Hierarchy> {
    crate::output::create_dir(out)?;
    let h = cluster_tracks(tracks, options)?;
    crate::output::write_json(&out.join("hierarchy.json"), &h)?;
    let merges = h.merges();
    crate::cluster::pictures::write_dendrogram_svg(
        &out.join("dendrogram.svg"),
        &merges,
        &h.terminal_labels,
        h.cut_height,
    )?;
    let background = first_frame_or_black(clip, tracks)?;
    let positions: Vec<[f32; 2]> = tracks.complete_tracks().map(|t| t.positions[0].expect("complete")).collect();
    crate::cluster::pictures::write_groups_png(&out.join("groups.png"), background, &positions, &h.terminal_labels)?;
    println!(
        "cluster: {} features, {} of {} velocity frames rejected, {}; -> {}",
        h.features.len(),
        h.rejected_frames.len(),
        h.frame_means.len(),
        h.cut_reason,
        out.join("hierarchy.json").display()
    );
    Ok(h)
}

/// The first frame of `clip` as 8-bit RGB, to draw over; black when there is no clip.
fn first_frame_or_black(clip: Option<&Clip>, tracks: &Tracks) -> Result<image::RgbImage> {
    Ok(match clip {
        Some(c) => {
            let frame =
                c.frames()?.next().ok_or_else(|| crate::Error::invalid("--clip", "the clip has no frames"))??;
            frame.to_rgb8()
        }
        None => image::RgbImage::new(tracks.width as u32, tracks.height as u32),
    })
}

fn skeleton_options(a: &SkeletonFlags) -> Result<SkeletonOptions> {
    let plane_edits = match &a.plane_edits {
        Some(path) => read_plane_edits(path)?,
        None => Vec::new(),
    };
    Ok(SkeletonOptions {
        depth: a.depth,
        base_px: a.base.as_ref().map(|b| [b[0], b[1]]),
        plant_height: a.plant_height,
        fit_alpha: true,
        plane_edits,
    })
}

/// What the skeleton stage wrote.
struct SkeletonReport {
    groups: usize,
    joints: usize,
    variants: usize,
}

/// Builds the skeleton of every cut and writes `skeleton.usda` (a variant per cut, the chosen
/// one the default) and `skeleton.json` (the chosen cut).
fn run_skeleton_and_report(
    tracks: &Tracks,
    hierarchy: &Hierarchy,
    options: &SkeletonOptions,
    flags: &SkeletonFlags,
    out: &Path,
    clip: Option<&Clip>,
) -> Result<SkeletonReport> {
    let cuts = match flags.max_joints {
        Some(n) => crate::skeleton::cuts_within(hierarchy, n)?,
        None => hierarchy.cuts.clone(),
    };
    let bar = crate::progress::bar(cuts.len(), "skeleton");
    let mut skeletons = Vec::new();
    for cut in &cuts {
        skeletons.push(build_skeleton(tracks, hierarchy, cut, options)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let start = flags.start_frame.unwrap_or(tracks.first_frame);
    let chosen = &skeletons[0];
    let mut file = skeleton_file(chosen, tracks.fps, start, options.depth);
    file.levels_of_detail = skeletons[1..].iter().map(|s| skeleton_file(s, tracks.fps, start, options.depth)).collect();
    crate::output::create_dir(out)?;
    write_skeleton_asset(&out.join("skeleton.usda"), &flags.name, &file)?;
    crate::skeleton::picture::write_skeleton_png(
        &out.join("skeleton.png"),
        first_frame_or_black(clip, tracks)?,
        chosen,
    )?;
    let report =
        SkeletonReport { groups: chosen.groups, joints: chosen.animation.joints.len(), variants: skeletons.len() };
    println!(
        "skeleton: {} groups, {} joints, {} level(s) of detail, depth {:?}, {:.4} m per pixel -> {}",
        report.groups,
        report.joints,
        report.variants,
        options.depth,
        chosen.scale,
        out.join("skeleton.usda").display()
    );
    Ok(report)
}

fn skeleton(a: &SkeletonArgs) -> Result<()> {
    let options = skeleton_options(&a.skeleton)?;
    let tracks = crate::track::read_tracks(&a.tracks)?;
    let hierarchy = crate::cluster::hierarchy::read_hierarchy(&a.hierarchy)?;
    let clip = match &a.clip {
        Some(c) => Some(Clip::open(c, &OpenOptions::default())?),
        None => None,
    };
    run_skeleton_and_report(&tracks, &hierarchy, &options, &a.skeleton, &a.out, clip.as_ref())?;
    Ok(())
}

fn synth_mesh(a: &SynthMeshArgs) -> Result<()> {
    let o = crate::synth::target::TargetOptions {
        levels: a.levels,
        triangles: a.triangles,
        seed: a.seed,
        ..Default::default()
    };
    write_target(&o, &a.out)?;
    Ok(())
}

/// Makes the target shrub and writes it as OBJ, GLB and PLY into `out`.
fn write_target(o: &crate::synth::target::TargetOptions, out: &Path) -> Result<crate::mesh::Model> {
    let model = crate::synth::target::make_target(o)?;
    crate::output::create_dir(out)?;
    crate::mesh::obj::write_obj(&out.join("shrub.obj"), &model)?;
    crate::mesh::gltf_out::write_glb(&out.join("shrub.glb"), &model, None)?;
    let merged = crate::mesh::Model { meshes: vec![crate::mesh::model::merge(&model.meshes)] };
    crate::mesh::ply::write_ply(&out.join("shrub.ply"), &merged, true)?;
    crate::usd::binding::write_mesh_usda(&out.join("shrub.usda"), &model, "Shrub")?;
    let triangles: usize = model.meshes.iter().map(crate::mesh::Mesh::triangle_count).sum();
    println!(
        "synth-mesh: {} points, {triangles} triangles in {} meshes -> {}",
        model.point_count(),
        model.meshes.len(),
        out.join("shrub.{obj,glb,ply,usda}").display()
    );
    Ok(model)
}

fn bind_options(a: &BindArgs) -> Result<(crate::skin::bind::Fit, crate::skin::weights::WeightOptions)> {
    use crate::skin::bind::Fit;
    let fit = match (&a.skeleton_transform, a.fit) {
        (Some(m), _) => {
            if m.len() != 16 || m.iter().any(|v| !v.is_finite()) {
                return Err(crate::Error::invalid(
                    "--skeleton-transform",
                    format!("{} number(s); give the 16 finite entries of a 4x4 matrix", m.len()),
                ));
            }
            // Row-major rows of a row-vector matrix: its transpose is the column-vector matrix.
            let rows = nalgebra::Matrix4::from_row_slice(m);
            Fit::Matrix(rows.transpose())
        }
        (None, FitArg::Height) => Fit::Height,
        (None, FitArg::Bbox) => Fit::Bbox,
        (None, FitArg::None) => Fit::None,
    };
    let weights = crate::skin::weights::WeightOptions {
        dropoff: a.dropoff,
        max_influences: a.max_influences,
        smooth: a.smooth,
        rigid_parts: a.rigid_parts,
    };
    Ok((fit, weights))
}

fn bind(a: &BindArgs) -> Result<()> {
    let (fit, weights) = bind_options(a)?;
    if a.out.extension().is_none_or(|e| e != "usda") {
        return Err(crate::Error::invalid(
            "--out",
            format!("{}: the bound plant is written as .usda", a.out.display()),
        ));
    }
    let file = crate::skeleton::json::read_skeleton_file(&a.skeleton)?;
    let model = crate::mesh::read_mesh(&a.mesh)?;
    run_bind_and_report(&file, &model, &fit, &weights, a)
}

fn run_bind_and_report(
    file: &crate::skeleton::json::SkeletonFile,
    model: &crate::mesh::Model,
    fit: &crate::skin::bind::Fit,
    weights: &crate::skin::weights::WeightOptions,
    a: &BindArgs,
) -> Result<()> {
    use crate::skin::bind::{BoundSkeleton, bind_model, fit_transform, relative_path, skinned_frame};
    let skeletons: Vec<BoundSkeleton> = file.variants().map(|v| BoundSkeleton::from_file(v.clone())).collect();
    let skeleton = &skeletons[0];
    // One placement for every level of detail: they share the scene frame of the footage.
    let world_from_skel = fit_transform(skeleton, model, fit)?;
    let levels: Vec<Vec<crate::skin::bind::BoundMesh>> =
        skeletons.iter().map(|s| bind_model(s, model, &world_from_skel, weights)).collect::<Result<_>>()?;
    let bound = &levels[0];
    let out_dir = match a.out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    crate::output::create_dir(&out_dir)?;
    let skeleton_asset = relative_path(&out_dir, &a.skeleton).display().to_string();
    let reference = (!a.flatten).then(|| skeleton_asset.clone());
    let asset = crate::usd::binding::BoundAsset {
        name: a.name.clone(),
        levels: skeletons
            .iter()
            .zip(&levels)
            .map(|(skeleton, bound)| crate::usd::binding::BoundLevel { skeleton, bound })
            .collect(),
        skeleton_reference: reference,
        skeleton_asset,
        world_from_skel,
        model,
        out_dir: &out_dir,
    };
    crate::usd::binding::write_bound_usda(&a.out, &asset)?;
    if let Some(glb) = &a.gltf {
        let weights: Vec<&crate::skin::weights::Weights> = bound.iter().map(|b| &b.weights).collect();
        let skin = crate::mesh::gltf_out::Skin { skeleton, weights: &weights, world_from_skel };
        crate::mesh::gltf_out::write_glb(glb, model, Some(&skin))?;
    }
    let frames = skeleton.file.frames;
    if let Some(f) = a.bake_frames.iter().find(|&&f| f >= frames) {
        return Err(crate::Error::invalid("--bake-frames", format!("frame {f} is past the clip's {frames} frames")));
    }
    let bake_dir = a.bake_dir.clone().unwrap_or_else(|| out_dir.clone());
    if !a.bake_frames.is_empty() {
        crate::output::create_dir(&bake_dir)?;
    }
    for &f in &a.bake_frames {
        let skinned = skinned_frame(skeleton, model, bound, &world_from_skel, f);
        let mut meshes = model.meshes.clone();
        for (m, p) in meshes.iter_mut().zip(skinned) {
            m.points = p;
            m.normals = None;
        }
        let merged = crate::mesh::Model { meshes: vec![crate::mesh::model::merge(&meshes)] };
        crate::mesh::ply::write_ply(&bake_dir.join(format!("skinned.{f:04}.ply")), &merged, true)?;
    }
    println!(
        "bind: {} meshes, {} points, {} influences each, to {} joints ({} level(s) of detail) -> {}",
        model.meshes.len(),
        model.point_count(),
        weights.max_influences,
        skeleton.joints.len(),
        skeletons.len(),
        a.out.display()
    );
    Ok(())
}

/// Checks that `out` names a `.usda` skeleton asset and makes its folder.
fn skeleton_out(out: &std::path::Path) -> Result<()> {
    if out.extension().is_none_or(|e| e != "usda") {
        return Err(crate::Error::invalid("--out", format!("{}: a skeleton asset is written as .usda", out.display())));
    }
    match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => crate::output::create_dir(p),
        _ => Ok(()),
    }
}

fn make_loop(a: &LoopArgs) -> Result<()> {
    skeleton_out(&a.out)?;
    let mut file = crate::skeleton::json::read_skeleton_file(&a.skeleton)?;
    let options = crate::author::cycle::LoopOptions {
        length: a.length,
        tolerance: a.tolerance.unwrap_or(a.length / 10),
        blend: a.blend,
        repeats: a.repeats,
    };
    let r = crate::author::cycle::make_loop(&mut file, &options)?;
    write_skeleton_asset(&a.out, &a.name, &file)?;
    let c = &r.cycle;
    let percent = |x: f64| 100.0 * x / r.height;
    println!(
        "loop: source frames {}-{} ({} frames, asked {}), blend {}: a plain cut would jump {:.4} m ({:.2}% of the plant's height); the blended seam departs {:.5} m ({:.3}%) from steady motion (the clip's own largest departure {:.5} m, largest step {:.4} m); {} repeats -> {}",
        c.source_first_frame,
        c.source_first_frame + r.length - 1,
        r.length,
        a.length,
        c.blend_frames,
        c.cut_jump,
        percent(c.cut_jump),
        c.residual_jump,
        percent(c.residual_jump),
        r.largest_residual,
        r.largest_step,
        c.repeats,
        a.out.display()
    );
    Ok(())
}

fn retime(a: &RetimeArgs) -> Result<()> {
    skeleton_out(&a.out)?;
    let mut file = crate::skeleton::json::read_skeleton_file(&a.skeleton)?;
    let before = file.animation.len();
    let options = crate::author::retime::RetimeOptions { strength: a.strength, mirror: a.mirror, speed: a.speed };
    crate::author::retime::retime(&mut file, &options)?;
    write_skeleton_asset(&a.out, &a.name, &file)?;
    println!(
        "retime: strength {}, {}mirrored, speed {}: {before} frames -> {} frames{} -> {}",
        a.strength,
        if a.mirror { "" } else { "not " },
        a.speed,
        file.animation.len(),
        if file.cycle.is_some() { " (one cycle of a loop)" } else { "" },
        a.out.display()
    );
    Ok(())
}

fn scatter(a: &ScatterArgs) -> Result<()> {
    use crate::author::scatter::{ScatterOptions, plan};
    use crate::author::{local_poses, mean_pose, retime::scale_strength};
    if a.out.extension().is_none_or(|e| e != "usda") {
        return Err(crate::Error::invalid("--out", format!("{}: the patch is written as .usda", a.out.display())));
    }
    let area = a
        .area
        .split_once('x')
        .and_then(|(w, d)| Some([w.parse::<f64>().ok()?, d.parse::<f64>().ok()?]))
        .ok_or_else(|| crate::Error::invalid("--area", format!("'{}' is not WIDTHxDEPTH", a.area)))?;
    let camera = match a.camera.as_deref() {
        None => [0.0, 1.6, 1.5 * area[1]],
        Some(&[x, y, z]) => [x, y, z],
        Some(_) => return Err(crate::Error::invalid("--camera", "give three numbers, X,Y,Z")),
    };
    let info = crate::usd::plant::read_plant_info(&a.plant)?;
    let file = crate::skeleton::json::read_skeleton_file(&info.skeleton)?;
    let options = ScatterOptions {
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
    let p = plan(&options, &file, info.frames)?;
    // An instance that sways otherwise than the footage plays its own animation, its time
    // offset baked in.
    let animations: Vec<Option<crate::usd::patch::OwnAnimation>> = p
        .instances
        .iter()
        .map(|i| {
            if i.strength == 1.0 {
                return None;
            }
            let v = file.variants().find(|v| v.variant == i.lod).expect("the plan picks the file's levels");
            let poses = local_poses(v);
            let scaled = scale_strength(&poses, &mean_pose(&poses), i.strength);
            let n = scaled.len();
            let local = (0..p.frames).map(|k| scaled[(k + i.time_offset) % n].clone()).collect();
            Some(crate::usd::patch::OwnAnimation { joints: v.joints.iter().map(|j| j.name.clone()).collect(), local })
        })
        .collect();
    let out_dir = match a.out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    crate::output::create_dir(&out_dir)?;
    let patch = crate::usd::patch::PatchAsset {
        name: a.name.clone(),
        plant_reference: crate::skin::bind::relative_path(&out_dir, &a.plant).display().to_string(),
        timing: crate::usd::usda::Timing { start_time_code: info.start_time_code, frames: p.frames, fps: info.fps },
        instances: &p.instances,
        animations: &animations,
    };
    let report = serde_json::json!({
        "format": "windcap-patch",
        "version": 1,
        "plant": patch.plant_reference,
        "seed": a.seed,
        "area": area,
        "spacing": p.spacing,
        "camera": camera,
        "start_time_code": info.start_time_code,
        "frames": p.frames,
        "fps": info.fps,
        "lod_bands": p.lod_bands.iter().map(|(v, d)| serde_json::json!({"variant": v, "up_to_distance": d.is_finite().then_some(*d)})).collect::<Vec<_>>(),
        "instances": p.instances,
    });
    crate::output::write_json(&a.out.with_extension("json"), &report)?;
    crate::usd::patch::write_patch_usda(&a.out, &patch)?;
    let own = animations.iter().filter(|a| a.is_some()).count();
    let per_lod: Vec<String> = p
        .lod_bands
        .iter()
        .map(|(v, _)| format!("{} {v}", p.instances.iter().filter(|i| &i.lod == v).count()))
        .collect();
    println!(
        "scatter: {} plants {:.2} m apart or more in {} x {} m, {} frames, {own} with their own sway strength; levels of detail: {} -> {}",
        p.instances.len(),
        p.spacing,
        area[0],
        area[1],
        p.frames,
        per_lod.join(", "),
        a.out.display()
    );
    Ok(())
}

fn render(a: &RenderArgs) -> Result<()> {
    use crate::render::backends::Renderer;
    let (w, h) = a
        .resolution
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse::<usize>().ok()?, h.parse::<usize>().ok()?)))
        .ok_or_else(|| crate::Error::invalid("--resolution", format!("'{}' is not WIDTHxHEIGHT", a.resolution)))?;
    // A program given by a path (not a name looked up on PATH) must not depend on the folder
    // the renderer runs in.
    let program = |p: &std::path::Path| match p.components().count() {
        1 => p.to_path_buf(),
        _ => std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf()),
    };
    let template = match &a.scene_template {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| crate::Error::io(p, "read", e))?;
            let needed: &[&str] = match a.renderer {
                RendererArg::Mitsuba => &["{{origin}}", "{{shapes}}"],
                RendererArg::Povray => &["{{origin}}", "{{meshes}}"],
            };
            if let Some(missing) = needed.iter().find(|k| !text.contains(**k)) {
                return Err(crate::Error::invalid(p.display(), format!("the template has no {missing} placeholder")));
            }
            Some(text)
        }
        None => None,
    };
    let renderer = match a.renderer {
        RendererArg::Mitsuba => {
            Renderer::Mitsuba { program: program(&a.mitsuba), variant: a.mitsuba_variant.clone(), template }
        }
        RendererArg::Povray => Renderer::PovRay { program: program(&a.povray), template },
    };
    let options = crate::render::batch::RenderOptions {
        renderer,
        camera: a.camera,
        frames: a.frames,
        width: w,
        height: h,
        spp: a.spp,
        jobs: a.jobs,
        force: a.force,
        chunk: a.chunk.map(|size| (size, a.chunk_index)),
        keep_scenes: !a.discard_scenes,
    };
    let asset = crate::render::asset::read_asset(&a.asset)?;
    if let Some(e) = &a.emit_jobs {
        return emit_slurm(a, e, &asset);
    }
    let report = crate::render::batch::render_batch(&asset, &options, &a.out)?;
    println!(
        "render: {} rendered, {} already complete, {} failed -> {}",
        report.rendered.len(),
        report.skipped.len(),
        report.failed.len(),
        a.out.join("contact_sheet.png").display()
    );
    if a.movie {
        let movie = crate::render::batch::write_movie(&a.out, &report.previews, asset.fps)?;
        println!("render: movie -> {}", movie.display());
    }
    if !report.timings.is_empty() {
        let n = report.timings.len() as f64;
        let ours = report.timings.iter().map(|t| t.0).sum::<f64>() / n;
        let theirs = report.timings.iter().map(|t| t.1).sum::<f64>() / n;
        println!("render: per frame, windcap {ours:.3} s (deform, scene, files, preview), the renderer {theirs:.3} s");
    }
    if let Some((code, e)) = report.failed.first() {
        for (c, e) in &report.failed {
            eprintln!("render: frame {c} failed: {e}");
        }
        return Err(crate::Error::tool(
            "render",
            format!(
                "{} of {} frames failed, the first {code}: {e}",
                report.failed.len(),
                report.failed.len() + report.rendered.len() + report.skipped.len()
            ),
        ));
    }
    Ok(())
}

/// Writes a Slurm job-array script rendering `a`'s frames, one array task per chunk.
fn emit_slurm(a: &RenderArgs, emit: &[String], asset: &crate::render::asset::Asset) -> Result<()> {
    if emit[0] != "slurm" {
        return Err(crate::Error::invalid("--emit-jobs", format!("'{}': the farm kinds are: slurm", emit[0])));
    }
    let size = a.chunk.unwrap_or(10).max(1);
    let start = asset.start_time_code;
    let spec = a.frames.unwrap_or(crate::render::batch::FrameSpec {
        first: start,
        last: start + asset.frames as i64 - 1,
        step: 1,
    });
    let codes: Vec<i64> = (spec.first..=spec.last).step_by(spec.step as usize).collect();
    let tasks = crate::render::batch::chunks(&codes, size).len();
    let absolute = |p: &Path| std::path::absolute(p).map_err(|e| crate::Error::io(p, "resolve", e));
    let exe =
        std::env::current_exe().map_err(|e| crate::Error::io(Path::new("windcap"), "find the running program", e))?;
    let quote = |p: &Path| format!("'{}'", p.display().to_string().replace('\'', "'\\''"));
    let out = absolute(&a.out)?;
    let mut args = vec![
        quote(&absolute(&a.asset)?),
        format!(
            "--renderer {}",
            match a.renderer {
                RendererArg::Mitsuba => "mitsuba",
                RendererArg::Povray => "povray",
            }
        ),
        format!(
            "--camera {}",
            match a.camera {
                crate::render::scene::CameraMove::Fixed => "fixed",
                crate::render::scene::CameraMove::Turntable => "turntable",
                crate::render::scene::CameraMove::Overview => "overview",
            }
        ),
        format!("--frames {}-{}x{}", spec.first, spec.last, spec.step),
        format!("--resolution {}", a.resolution),
        format!("--spp {}", a.spp),
        format!("--jobs {}", a.jobs),
        format!("--chunk {size}"),
        format!("--out {}", quote(&out)),
    ];
    match a.renderer {
        RendererArg::Mitsuba => {
            let m = if a.mitsuba.components().count() > 1 { absolute(&a.mitsuba)? } else { a.mitsuba.clone() };
            args.push(format!("--mitsuba {} --mitsuba-variant {}", quote(&m), a.mitsuba_variant));
        }
        RendererArg::Povray => {
            let p = if a.povray.components().count() > 1 { absolute(&a.povray)? } else { a.povray.clone() };
            args.push(format!("--povray {}", quote(&p)));
        }
    }
    if a.force {
        args.push("--force".into());
    }
    if a.discard_scenes {
        args.push("--discard-scenes".into());
    }
    let script = format!(
        "#!/bin/bash\n# windcap render as a Slurm job array: {tasks} task(s) of up to {size} frame(s) each,\n# \
         independent, safe to run in any order and to re-run (finished frames are skipped).\n\
         #SBATCH --job-name=windcap-render\n#SBATCH --array=0-{}\n#SBATCH --output={}/logs/slurm-%A_%a.log\n\
         set -euo pipefail\nmkdir -p {}/logs\nexec {} render {} --chunk-index \"${{SLURM_ARRAY_TASK_ID:?run as a Slurm array task}}\"\n",
        tasks - 1,
        out.display(),
        quote(&out),
        quote(&exe),
        args.join(" "),
    );
    // Slurm opens the array's log files before the script runs: their folder must exist.
    crate::output::create_dir(&out.join("logs"))?;
    let path = Path::new(&emit[1]);
    crate::output::write_atomic(path, |w| w.write_all(script.as_bytes()))?;
    #[cfg(unix)]
    std::fs::set_permissions(path, std::os::unix::fs::PermissionsExt::from_mode(0o755))
        .map_err(|e| crate::Error::io(path, "make executable", e))?;
    println!("render: a Slurm job array of {tasks} task(s) -> {}", path.display());
    Ok(())
}

fn extract(a: &ExtractArgs) -> Result<()> {
    // Every option is resolved, and every input opened, before any work starts.
    let track = track_options(&a.track)?;
    let cluster = cluster_options(&a.cluster);
    let skeleton = skeleton_options(&a.skeleton)?;
    let (clip, background) = open_clip_and_background(&a.input)?;
    let tracks = run_track_and_report(&clip, &background, &track, &a.out, None)?;
    let hierarchy = run_cluster_and_report(&tracks, &cluster, &a.out, Some(&clip))?;
    let report = run_skeleton_and_report(&tracks, &hierarchy, &skeleton, &a.skeleton, &a.out, Some(&clip))?;
    print_summary(&tracks, &hierarchy, &report, &a.out);
    Ok(())
}

fn print_summary(tracks: &Tracks, h: &Hierarchy, s: &SkeletonReport, out: &Path) {
    println!();
    println!("extract: summary");
    println!("  frames           {} at {} fps", tracks.frames, tracks.fps);
    println!("  features kept    {} complete tracks of {} candidates", h.features.len(), tracks.candidates);
    println!("  frames rejected  {} of {} velocity frames", h.rejected_frames.len(), h.frame_means.len());
    println!("  groups           {} ({})", s.groups, h.cut_reason);
    println!("  joints           {} ({} level(s) of detail)", s.joints, s.variants);
    println!("  files            {}", out.display());
    for f in [
        "tracks.json",
        "hierarchy.json",
        "dendrogram.svg",
        "groups.png",
        "skeleton.usda",
        "skeleton.json",
        "skeleton.png",
    ] {
        println!("                   {f}");
    }
}

fn demo(a: &DemoArgs) -> Result<()> {
    let synth_dir = a.out.join("synth");
    let options = SynthOptions { seed: a.seed, frames: a.frames, ..SynthOptions::default() };
    println!("demo 1/10: synthesising a wind-blown shrub ({} frames) into {}", options.frames, synth_dir.display());
    write_synth(&options, &synth_dir)?;
    println!("demo 2/10: masking the plant against its background");
    let clip = Clip::open(&synth_dir.join("frames"), &OpenOptions::default())?;
    let background = Background::Clip(Clip::open(&synth_dir.join("background"), &OpenOptions::default())?);
    run_mask_and_report(&clip, &background, &MaskOptions::default(), &a.out)?;
    println!("demo 3/10: tracking features over the clip");
    let tracks =
        run_track_and_report(&clip, &background, &TrackOptions::default(), &a.out, Some(&a.out.join("tracks")))?;
    println!("demo 4/10: clustering the features into branches");
    let cluster = ClusterOptions { lod: vec![3, 6], ..ClusterOptions::default() };
    let hierarchy = run_cluster_and_report(&tracks, &cluster, &a.out, Some(&clip))?;
    println!("demo 5/10: building the skeleton and writing it as UsdSkel");
    let flags = SkeletonFlags {
        depth: crate::skeleton::Depth::Auto,
        base: None,
        plant_height: 0.5,
        plane_edits: None,
        max_joints: None,
        start_frame: Some(1001),
        name: "Plant".into(),
    };
    run_skeleton_and_report(&tracks, &hierarchy, &skeleton_options(&flags)?, &flags, &a.out, Some(&clip))?;
    println!("demo 6/10: making a target shrub mesh, different from the filmed one");
    let target = a.out.join("target");
    write_target(&crate::synth::target::TargetOptions::default(), &target)?;
    println!("demo 7/10: binding it to the skeleton: plant_anim.usda and plant_anim.glb");
    let bind_args = BindArgs {
        skeleton: a.out.join("skeleton.usda"),
        mesh: target.join("shrub.glb"),
        out: a.out.join("plant_anim.usda"),
        fit: FitArg::Height,
        skeleton_transform: None,
        dropoff: 4.0,
        max_influences: 4,
        smooth: 0,
        rigid_parts: true,
        flatten: false,
        gltf: Some(a.out.join("plant_anim.glb")),
        bake_frames: Vec::new(),
        bake_dir: None,
        name: "PlantAnim".into(),
    };
    let (fit, weights) = bind_options(&bind_args)?;
    let file = crate::skeleton::json::read_skeleton_file(&bind_args.skeleton)?;
    let model = crate::mesh::read_mesh(&bind_args.mesh)?;
    run_bind_and_report(&file, &model, &fit, &weights, &bind_args)?;
    println!("demo 8/10: rendering every tenth frame through POV-Ray: a contact sheet");
    let rendered =
        demo_render(&bind_args.out, crate::render::scene::CameraMove::Fixed, &a.out.join("renders"), "8/10")?;
    // 120 frames blended over 12 on the default 150-frame clip; what fits of a shorter one.
    let blend = (a.frames / 12).clamp(1, 12);
    let length = 120.min(a.frames.saturating_sub(blend + 2)).max(2);
    println!("demo 9/10: a seamless {length}-frame loop of the motion, the mesh bound to it: plant_loop.usda");
    let loop_args = LoopArgs {
        skeleton: a.out.join("skeleton.usda"),
        length,
        tolerance: (length < 120).then_some(0),
        blend,
        repeats: 2,
        out: a.out.join("loop.usda"),
        name: "PlantLoop".into(),
    };
    make_loop(&loop_args)?;
    let loop_bind = BindArgs {
        skeleton: loop_args.out.clone(),
        out: a.out.join("plant_loop.usda"),
        gltf: Some(a.out.join("plant_loop.glb")),
        name: "PlantLoop".into(),
        ..bind_args
    };
    let file = crate::skeleton::json::read_skeleton_file(&loop_bind.skeleton)?;
    run_bind_and_report(&file, &model, &fit, &weights, &loop_bind)?;
    println!("demo 10/10: a patch of 16 plants, each with its own place, timing and sway: patch.usda");
    let scatter_args = ScatterArgs {
        plant: loop_bind.out.clone(),
        count: 16,
        area: "4x4".into(),
        seed: a.seed,
        spacing: None,
        scale_jitter: 0.15,
        strength_jitter: 0.25,
        camera: None,
        lod_distances: None,
        frames: None,
        out: a.out.join("patch.usda"),
        name: "Patch".into(),
    };
    scatter(&scatter_args)?;
    if rendered {
        demo_render(
            &scatter_args.out,
            crate::render::scene::CameraMove::Overview,
            &a.out.join("renders_patch"),
            "10/10",
        )?;
    }
    println!("demo: done; outputs in {}", a.out.display());
    Ok(())
}

/// Renders every tenth frame of the USD asset at `path` through POV-Ray into `out`, with a
/// contact sheet; says so and returns false where POV-Ray is missing.
fn demo_render(path: &Path, camera: crate::render::scene::CameraMove, out: &Path, step: &str) -> Result<bool> {
    let renderer = crate::render::backends::Renderer::PovRay { program: "povray".into(), template: None };
    if let Err(e) = renderer.check() {
        println!("demo {step}: rendering skipped, {e} (tools/demo.sh installs it)");
        return Ok(false);
    }
    let asset = crate::render::asset::read_asset(path)?;
    let options = crate::render::batch::RenderOptions {
        renderer,
        camera,
        frames: Some(crate::render::batch::FrameSpec {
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
    let report = crate::render::batch::render_batch(&asset, &options, out)?;
    println!(
        "render: {} frames -> {}",
        report.rendered.len() + report.skipped.len(),
        out.join("contact_sheet.png").display()
    );
    if let Some((code, e)) = report.failed.first() {
        return Err(crate::Error::tool("render", format!("frame {code} failed: {e}")));
    }
    Ok(true)
}
