//! Footage to a skeleton asset: `windcap mask`, `track`, `cluster`, `skeleton` and `extract`
//! (all four in one go), each writing its files into an output folder.

mod outcome;

use std::fmt;
use std::path::{Path, PathBuf};

use crate::cluster::distance::Paths;
use crate::cluster::hierarchy::{ClusterOptions, Features, Hierarchy, cluster_features};
use crate::error::{Error, Result};
use crate::footage::{Clip, OpenOptions};
use crate::mask::{Background, MaskOptions, MaskReport, run_mask};
use crate::skeleton::{SkeletonOptions, build_skeleton, skeleton_from_fits};
use crate::track::{TrackOptions, Tracks, track_clip, write_overlays, write_tracks};
use crate::usd::skel::write_skeleton_asset;

/// What `windcap mask` did.
pub struct MaskSummary {
    pub report: MaskReport,
    pub out: PathBuf,
}

impl fmt::Display for MaskSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = &self.report;
        write!(f, "mask: {} frames, {:.1}% plant on average -> {}", r.frames, 100.0 * r.coverage, self.out.display())
    }
}

/// A plant clip to open, and what tells the plant from its background.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipInput {
    pub clip: PathBuf,
    pub open: OpenOptions,
    /// A background-only clip, or `median` (the clip's temporal median).
    pub background: Option<PathBuf>,
    /// The plant's matte, a still or a frame per frame (when there is no background).
    pub matte: Option<PathBuf>,
}

/// Opens the plant clip and its background (the same reading options, all its frames); with
/// neither a background nor a matte, windcap segments the plant itself.
pub fn open_clip_and_background(input: &ClipInput) -> Result<(Clip, Background)> {
    let _open = crate::profile::begin("open");
    let open = &input.open;
    let plant = Clip::open(&input.clip, open)?;
    let background = match (&input.background, &input.matte) {
        (Some(b), _) if b.as_os_str() == "median" => Background::Median,
        (Some(b), _) => Background::Clip(Clip::open(b, &OpenOptions { frames: None, ..open.clone() })?),
        (None, Some(m)) => {
            Background::Matte(Clip::open(m, &OpenOptions { fps: None, deinterlace: None, ..open.clone() })?)
        }
        (None, None) => Background::Segment,
    };
    Ok((plant, background))
}

/// Masks `clip` against `background` into `out`.
pub fn mask(clip: &Clip, background: &Background, options: &MaskOptions, out: &Path) -> Result<MaskSummary> {
    Ok(MaskSummary { report: run_mask(clip, background, options, out)?, out: out.to_path_buf() })
}

/// What `windcap track` did.
pub struct TrackSummary {
    pub tracks: Tracks,
    pub file: PathBuf,
    pub overlays: Option<PathBuf>,
}

impl TrackSummary {
    /// A warning when fewer features than asked were tracked over the whole clip.
    pub fn warning(&self) -> Option<String> {
        let (kept, t) = (self.tracks.moving_tracks().count(), &self.tracks);
        (kept < t.requested).then(|| {
            format!(
                "only {kept} of the {} requested features were tracked over the whole clip or {:.0}% of it ({} candidates); all of them are kept",
                t.requested,
                100.0 * crate::track::PARTIAL_SHARE,
                t.candidates
            )
        })
    }
}

impl fmt::Display for TrackSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let t = &self.tracks;
        write!(
            f,
            "track: {} tracks kept ({} partial) over {} frames ({} candidates and {} found later, {} complete, {} still (static structure; noise {:.2} px); lost: {} matching, {} forward-backward, {} residual, {} background) -> {}",
            t.moving_tracks().count(),
            t.moving_tracks().filter(|k| k.positions.iter().any(Option::is_none)).count(),
            t.frames,
            t.candidates,
            t.redetected,
            t.complete,
            t.still,
            t.noise_px,
            t.losses.matching,
            t.losses.forward_backward,
            t.losses.residual,
            t.losses.background,
            self.file.display()
        )?;
        if let Some(times) = &t.source_times {
            let filmed = times.last().copied().unwrap_or(0.0);
            write!(
                f,
                "\ntrack: the footage's {} frames are unevenly spaced over {filmed:.2} s: resampled to {} frames at {} fps",
                times.len(),
                t.frames,
                t.fps
            )?;
        }
        if t.camera.is_some() {
            write!(
                f,
                "\ntrack: the camera moved {:.2} px RMS ({} background corners agreeing): the tracks are stabilised",
                t.camera_rms_px, t.camera_references
            )?;
        }
        if let Some(dir) = &self.overlays {
            write!(f, "\ntrack: overlays -> {}", dir.display())?;
        }
        Ok(())
    }
}

/// Tracks `clip` into `out/tracks.json`, with overlay pictures in `overlay` when given.
pub fn track(
    clip: &Clip,
    background: &Background,
    options: &TrackOptions,
    out: &Path,
    overlay: Option<&Path>,
) -> Result<TrackSummary> {
    let mut tracks = track_clip(clip, background, options)?;
    let _write = crate::profile::begin("write");
    crate::output::create_dir(out)?;
    if let Some(dir) = overlay {
        write_overlays(clip, &tracks, dir)?;
    }
    // Unevenly spaced frames: the motion resampled to a constant rate, as fast as it was filmed.
    if let Some(times) = &clip.info().frame_times {
        tracks = crate::track::resample::to_constant_rate(tracks, times);
    }
    let file = out.join("tracks.json");
    write_tracks(&file, &tracks)?;
    Ok(TrackSummary { tracks, file, overlays: overlay.map(Path::to_path_buf) })
}

/// The usable tracks of `tracks` that move (static structure left out), stabilised, as the
/// cluster stage takes them (NaN where a partial track was not tracked).
pub fn features_of(tracks: &Tracks) -> Features {
    let moving: Vec<_> = tracks.moving_tracks().collect();
    let paths: Vec<Vec<Option<[f32; 2]>>> = moving.iter().map(|t| tracks.stabilized(t)).collect();
    let at = |t: usize, k: usize| -> Vec<f32> { paths.iter().map(|p| p[t].map_or(f32::NAN, |q| q[k])).collect() };
    Features {
        ids: moving.iter().map(|t| t.id).collect(),
        width: tracks.width,
        height: tracks.height,
        paths: Paths {
            x: (0..tracks.frames).map(|t| at(t, 0)).collect(),
            y: (0..tracks.frames).map(|t| at(t, 1)).collect(),
        },
    }
}

/// Clusters the complete tracks of `tracks`.
pub fn cluster_tracks(tracks: &Tracks, options: &ClusterOptions) -> Result<Hierarchy> {
    cluster_features(&features_of(tracks), options)
}

/// What `windcap cluster` did.
pub struct ClusterSummary {
    pub hierarchy: Hierarchy,
    pub file: PathBuf,
}

impl fmt::Display for ClusterSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let h = &self.hierarchy;
        write!(
            f,
            "cluster: {} features, {} of {} velocity frames rejected, {}; -> {}",
            h.features.len(),
            h.rejected_frames.len(),
            h.frame_means.len(),
            h.cut_reason,
            self.file.display()
        )
    }
}

/// Clusters `tracks` into `out`: `hierarchy.json`, `dendrogram.svg` and `groups.png` (over the
/// first frame of `clip`, or black).
pub fn cluster(tracks: &Tracks, options: &ClusterOptions, out: &Path, clip: Option<&Clip>) -> Result<ClusterSummary> {
    crate::output::create_dir(out)?;
    let h = crate::profile::stage("cluster", || cluster_tracks(tracks, options))?;
    let _write = crate::profile::begin("write");
    let file = out.join("hierarchy.json");
    crate::output::write_json(&file, &h)?;
    let merges = h.merges();
    crate::cluster::pictures::write_dendrogram_svg(
        &out.join("dendrogram.svg"),
        &merges,
        &h.terminal_labels,
        h.cut_height,
    )?;
    let background = first_frame_or_black(clip, tracks)?;
    let positions: Vec<[f32; 2]> =
        tracks.moving_tracks().map(|t| t.positions.iter().flatten().next().copied().unwrap_or([0.0, 0.0])).collect();
    crate::cluster::pictures::write_groups_png(&out.join("groups.png"), background, &positions, &h.terminal_labels)?;
    Ok(ClusterSummary { hierarchy: h, file })
}

/// The first frame of `clip` as 8-bit RGB, to draw over; black when there is no clip.
fn first_frame_or_black(clip: Option<&Clip>, tracks: &Tracks) -> Result<image::RgbImage> {
    Ok(match clip {
        Some(c) => {
            let frame = c.frames()?.next().ok_or_else(|| Error::option("clip", "the clip has no frames"))??;
            frame.to_rgb8()
        }
        None => image::RgbImage::new(tracks.width as u32, tracks.height as u32),
    })
}

/// The skeleton stage's choices beyond the fit's.
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonStageOptions {
    pub build: SkeletonOptions,
    /// At most this many joints: the cut coarsened until it fits, finer levels left out.
    pub max_joints: Option<usize>,
    /// The USD time code of the clip's first frame (`None`: its own first frame number).
    pub start_time_code: Option<i64>,
    /// The asset's root prim name.
    pub name: String,
}

impl Default for SkeletonStageOptions {
    fn default() -> Self {
        Self {
            build: SkeletonOptions::default(),
            max_joints: None,
            start_time_code: Some(crate::footage::STUDIO_FIRST_FRAME),
            name: crate::pipeline::authoring::DEFAULT_NAME.into(),
        }
    }
}

/// What `windcap skeleton` did.
pub struct SkeletonSummary {
    /// What the user should know about the result (shown apart from the summary).
    pub warnings: Vec<String>,
    pub groups: usize,
    pub joints: usize,
    pub variants: usize,
    pub depth: crate::skeleton::Depth,
    pub units_per_pixel: f64,
    pub file: PathBuf,
    /// The capture report of the chosen cut (written as `report.json` and `report.png`).
    pub report: crate::report::Report,
}

impl fmt::Display for SkeletonSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "skeleton: {} groups, {} joints, {} level(s) of detail, depth {:?}, {:.4} m per pixel -> {}",
            self.groups,
            self.joints,
            self.variants,
            self.depth,
            self.units_per_pixel,
            self.file.display()
        )?;
        write!(f, "\n{}", self.report)
    }
}

/// Builds the skeleton of every cut and writes `skeleton.usda` (a variant per cut, the chosen
/// one the default), `skeleton.json` and `skeleton.png` into `out`.
pub fn skeleton(
    tracks: &Tracks,
    hierarchy: &Hierarchy,
    o: &SkeletonStageOptions,
    out: &Path,
    clip: Option<&Clip>,
) -> Result<SkeletonSummary> {
    let cuts = match o.max_joints {
        Some(n) => crate::skeleton::cuts_within(hierarchy, n)?,
        None => hierarchy.cuts.clone(),
    };
    let bar = crate::progress::bar(cuts.len(), "skeleton");
    let fitting = crate::profile::begin("skeleton");
    let mut fits = Vec::new();
    for cut in &cuts {
        fits.push(build_skeleton(tracks, hierarchy, cut, &o.build)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let start = o.start_time_code.unwrap_or(crate::footage::STUDIO_FIRST_FRAME);
    let skeleton = skeleton_from_fits(&fits, tracks.fps, start, o.build.depth);
    drop(fitting);
    let write = crate::profile::begin("write");
    crate::output::create_dir(out)?;
    let file = out.join("skeleton.usda");
    write_skeleton_asset(&file, &o.name, &skeleton)?;
    let chosen = &fits[0];
    let first = first_frame_or_black(clip, tracks)?;
    crate::skeleton::picture::write_skeleton_png(&out.join("skeleton.png"), first.clone(), chosen)?;
    let report =
        crate::profile::stage("report", || crate::report::capture_report(tracks, hierarchy, chosen, &skeleton));
    crate::output::write_json(&out.join("report.json"), &report)?;
    let by_id: std::collections::HashMap<usize, [f32; 2]> =
        tracks.features.iter().filter_map(|t| Some((t.id, t.positions[0]?))).collect();
    crate::report::picture::write_report_png(&out.join("report.png"), first, &report, &|id| by_id.get(&id).copied())?;
    drop(write);
    let mut warnings = Vec::new();
    if o.build.base_px.is_none() && runs_off_the_bottom(tracks) {
        warnings.push(format!(
            "the plant runs off the bottom of the frame in most frames: its base is taken at the bottom edge (y = {}), so its height and scale count only what is in view; give {} X,Y where the trunk's base is known",
            tracks.height - 1,
            crate::error::option_ref("base_px")
        ));
    }
    Ok(SkeletonSummary {
        warnings,
        groups: chosen.groups,
        joints: skeleton.joints.len(),
        variants: fits.len(),
        depth: o.build.depth,
        units_per_pixel: chosen.units_per_pixel,
        file,
        report,
    })
}

/// Whether the plant's mask reaches the frame's bottom row in most frames.
fn runs_off_the_bottom(tracks: &Tracks) -> bool {
    let bottom = (tracks.height - 1) as f32;
    let at_bottom = tracks.plant_extent.iter().flatten().filter(|e| e.base[1] >= bottom).count();
    2 * at_bottom > tracks.plant_extent.iter().flatten().count()
}

/// `windcap extract`'s choices: every stage's.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExtractOptions {
    pub track: TrackOptions,
    pub cluster: ClusterOptions,
    pub skeleton: SkeletonStageOptions,
}

/// What `windcap extract` did, stage by stage.
pub struct ExtractSummary {
    pub track: TrackSummary,
    pub cluster: ClusterSummary,
    pub skeleton: SkeletonSummary,
    pub out: PathBuf,
}

impl fmt::Display for ExtractSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (t, h, s) = (&self.track.tracks, &self.cluster.hierarchy, &self.skeleton);
        writeln!(f, "{}\n{}\n{}\n", self.track, self.cluster, self.skeleton)?;
        writeln!(f, "extract: summary")?;
        writeln!(f, "  frames           {} at {} fps", t.frames, t.fps)?;
        let r = &s.report;
        writeln!(
            f,
            "  features used    {} ({} complete, {} partial) of {} candidates",
            h.features.len(),
            r.features.complete,
            r.features.partial,
            t.candidates
        )?;
        writeln!(f, "  static rejected  {} tracks within the noise ({:.2} px)", t.still, t.noise_px)?;
        writeln!(f, "  camera           {}", camera_words(&r.camera))?;
        writeln!(f, "  plant coverage   {:.0}% of the frame", 100.0 * r.coverage)?;
        writeln!(f, "  frames rejected  {} of {} velocity frames", h.rejected_frames.len(), h.frame_means.len())?;
        writeln!(f, "  groups           {} ({})", s.groups, h.cut_reason)?;
        writeln!(f, "  joints           {} ({} level(s) of detail)", s.joints, s.variants)?;
        let (rig, best) = (&r.fidelity.rig, &r.fidelity.group_similarity);
        writeln!(
            f,
            "  rig fidelity     {} ({} of the motion, {} beyond one rigid similarity; a similarity per group: {}, {})",
            r.grade,
            crate::report::percent(rig.explained),
            crate::report::percent(rig.beyond_one_similarity),
            crate::report::percent(best.explained),
            crate::report::percent(best.beyond_one_similarity)
        )?;
        write!(f, "  files            {}", self.out.display())?;
        for name in EXTRACT_FILES {
            write!(f, "\n                   {name}")?;
        }
        Ok(())
    }
}

/// The camera line of the summary.
fn camera_words(c: &crate::report::CameraReport) -> String {
    if c.stabilized {
        format!("moved {:.2} px RMS, removed ({} background corners agreeing)", c.rms_px, c.references)
    } else {
        format!("still, or no coherent motion over {} px measured", crate::track::CAMERA_FLOOR_PX)
    }
}

/// The files `windcap extract` writes into its folder.
pub const EXTRACT_FILES: [&str; 10] = [
    "tracks.json",
    "hierarchy.json",
    "dendrogram.svg",
    "groups.png",
    "skeleton.usda",
    "skeleton.json",
    "skeleton.png",
    "report.json",
    "report.png",
    "profile.json",
];

/// `profile.json`'s object (`schemas/profile.schema.json`).
fn profile_file(p: &crate::profile::Profile) -> serde_json::Value {
    serde_json::json!({ "format": "windcap-profile", "version": 1, "profile": p })
}

/// Tracks, clusters and builds the skeleton of `clip` into `out`.
pub fn extract(clip: &Clip, background: &Background, o: &ExtractOptions, out: &Path) -> Result<ExtractSummary> {
    let track = track(clip, background, &o.track, out, None)?;
    let cluster = cluster(&track.tracks, &o.cluster, out, Some(clip))?;
    let skeleton = skeleton(&track.tracks, &cluster.hierarchy, &o.skeleton, out, Some(clip))?;
    // Where the time went, beside the report: unlike every other file here it differs run by run.
    crate::output::write_json(&out.join("profile.json"), &profile_file(&crate::profile::current().snapshot()))?;
    Ok(ExtractSummary { track, cluster, skeleton, out: out.to_path_buf() })
}
