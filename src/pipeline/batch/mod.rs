//! `windcap batch MANIFEST`: a library of clips through the pipeline, each clip extracted,
//! looped, bound to its meshes and rendered for review, into one output tree with a summary
//! (`summary.json`, `summary.html`, [`summary`]).
//!
//! The manifest is read and resolved into a [`ClipPlan`] per clip (the same typed options the
//! commands take, from the library's defaults) before any work starts. Each [`Stage`] of a
//! plan calls the pipeline's functions directly, here (`--jobs` clips at a time) or as a Slurm
//! array task (`--emit-jobs slurm`). [`Stage::outputs`] is the one list of a stage's files: it
//! says whether the stage is done (a stage whose outputs are there is not run again), what the
//! summary lists, and where the next stage reads. A clip that fails is recorded in its
//! `failed.txt` and the others go on.
//!
//! [`manifest`] reads the manifest, this file resolves it into plans and runs their stages,
//! [`run`] runs a batch here, a stage of it or its farm scripts, and [`summary`] writes the summary.

pub mod manifest;
pub mod run;
pub mod summary;

use std::path::{Path, PathBuf};

use crate::author::cycle::LoopOptions;
use crate::error::{Error, Result};
use crate::footage::OpenOptions;
use crate::pipeline::authoring::{SkeletonInOut, make_loop_asset};
use crate::pipeline::bind::{BindOptions, bind};
use crate::pipeline::extract::{ClipInput, ExtractOptions, extract, open_clip_and_background};
use crate::pipeline::render::{RenderJob, render};
use crate::render::backend::Backend;
use crate::render::frames::RenderOptions;
use manifest::{ClipEntry, read_manifest};
pub use run::{BatchRun, BatchSummary, ClipFailure, run_batch};

/// A clip resolved: every option of every stage, and where its files go.
#[derive(Debug, Clone)]
pub struct ClipPlan {
    pub name: String,
    /// `OUT/NAME`.
    pub out: PathBuf,
    pub input: ClipInput,
    pub extract: ExtractOptions,
    pub looping: Option<LoopOptions>,
    /// Each mesh to bind and its bound plant's name (the file `bind/NAME.usda`).
    pub meshes: Vec<(PathBuf, String)>,
    /// The review render of the first bound mesh.
    pub render: Option<RenderOptions>,
}

/// The stages of a clip, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Extract,
    Loop,
    Bind,
    Render,
}

impl Stage {
    pub const ALL: [Stage; 4] = [Stage::Extract, Stage::Loop, Stage::Bind, Stage::Render];

    pub fn name(self) -> &'static str {
        match self {
            Stage::Extract => "extract",
            Stage::Loop => "loop",
            Stage::Bind => "bind",
            Stage::Render => "render",
        }
    }

    /// The stage named `name` (`stage` is the option that named it).
    pub fn named(name: &str) -> Result<Stage> {
        Stage::ALL.into_iter().find(|s| s.name() == name).ok_or_else(|| {
            let names: Vec<&str> = Stage::ALL.iter().map(|s| s.name()).collect();
            Error::option("stage", format!("'{name}': the stages are {} and summary", names.join(", ")))
        })
    }

    /// The files this stage makes of `plan`, in the order the summary lists them; none where
    /// the clip asks nothing of it.
    pub fn outputs(self, plan: &ClipPlan) -> Vec<PathBuf> {
        match self {
            Stage::Extract => vec![plan.extracted_skeleton(), plan.capture_report()],
            Stage::Loop => plan.looping.iter().map(|_| plan.loop_asset()).collect(),
            Stage::Bind => plan.meshes.iter().map(|(_, name)| plan.bound_plant(name)).collect(),
            Stage::Render => plan.render.iter().map(|_| plan.contact_sheet()).collect(),
        }
    }

    /// Whether every output is there.
    fn made(self, plan: &ClipPlan) -> bool {
        self.outputs(plan).iter().all(|p| p.is_file())
    }

    /// Whether the stage need not run again. A render is never skipped whole: it skips its
    /// finished frames itself.
    pub fn done(self, plan: &ClipPlan) -> bool {
        self != Stage::Render && self.made(plan)
    }

    /// Runs this stage of `plan` unless it is done; what it said.
    pub fn run(self, plan: &ClipPlan) -> Result<Vec<String>> {
        if self.done(plan) {
            return Ok(vec![format!("{}: already done", self.name())]);
        }
        let said = match self {
            Stage::Extract => {
                // A profile of the clip's own (`profile.json`), whichever thread runs it.
                let (summary, _) = crate::profile::record(|| {
                    let (clip, background) = open_clip_and_background(&plan.input)?;
                    extract(&clip, &background, &plan.extract, &plan.out.join("extract"))
                });
                vec![summary?.to_string()]
            }
            Stage::Loop => match &plan.looping {
                Some(o) => {
                    let io = SkeletonInOut {
                        skeleton: plan.extracted_skeleton(),
                        out: plan.loop_asset(),
                        name: crate::pipeline::authoring::DEFAULT_NAME.into(),
                    };
                    vec![make_loop_asset(&io, o)?.to_string()]
                }
                None => Vec::new(),
            },
            Stage::Bind => plan
                .meshes
                .iter()
                .zip(self.outputs(plan))
                .map(|((mesh, _), out)| Ok(bind(&BindOptions::new(plan.skeleton(), mesh.clone(), out))?.to_string()))
                .collect::<Result<_>>()?,
            Stage::Render => match (&plan.render, Stage::Bind.outputs(plan).first()) {
                (Some(options), Some(asset)) => {
                    let out = plan.out.join("render");
                    let job = RenderJob { asset, options, out: &out, slurm: None, movie: false, assemble: false };
                    let summary = render(&job)?;
                    if let Some(e) = summary.failure() {
                        return Err(e);
                    }
                    vec![summary.to_string()]
                }
                _ => Vec::new(),
            },
        };
        Ok(said)
    }
}

impl ClipPlan {
    /// The skeleton asset `extract` writes.
    pub fn extracted_skeleton(&self) -> PathBuf {
        self.out.join("extract/skeleton.usda")
    }

    /// The capture report `extract` writes.
    pub fn capture_report(&self) -> PathBuf {
        self.out.join("extract/report.json")
    }

    /// The looped skeleton asset.
    pub fn loop_asset(&self) -> PathBuf {
        self.out.join("loop/loop.usda")
    }

    /// The bound plant `name` (one of `meshes`' names).
    pub fn bound_plant(&self, name: &str) -> PathBuf {
        self.out.join(format!("bind/{name}.usda"))
    }

    /// The review render's contact sheet.
    pub fn contact_sheet(&self) -> PathBuf {
        self.out.join("render/contact_sheet.png")
    }

    /// The skeleton asset the meshes are bound to: the loop where there is one.
    pub fn skeleton(&self) -> PathBuf {
        match self.looping {
            Some(_) => self.loop_asset(),
            None => self.extracted_skeleton(),
        }
    }

    /// The file that records why the clip failed.
    pub fn failure_file(&self) -> PathBuf {
        self.out.join("failed.txt")
    }

    /// Whether a stage the clip asks for has not made its outputs yet.
    pub fn pending(&self) -> bool {
        Stage::ALL.iter().any(|s| !s.made(self))
    }

    /// Every stage in order; the first error stops the clip, and says which stage it was.
    fn run(&self) -> Result<()> {
        Stage::ALL.iter().try_for_each(|s| s.run(self).map(drop).map_err(|e| e.context(s.name())))
    }
}

/// The bound plant's name (without `.usda`) of `mesh` among `meshes`: its file's stem, with its
/// extension too where another of the meshes has the same stem.
fn bound_name(meshes: &[PathBuf], mesh: &Path) -> String {
    let stem = |m: &Path| m.file_stem().map_or_else(|| "mesh".into(), |s| s.to_string_lossy().into_owned());
    let shared = meshes.iter().filter(|m| stem(m) == stem(mesh)).count() > 1;
    match (shared, mesh.extension()) {
        (true, Some(ext)) => format!("{}_{}", stem(mesh), ext.to_string_lossy()),
        _ => stem(mesh),
    }
}

/// A batch: the manifest's clips resolved, and the output folder.
#[derive(Debug, Clone)]
pub struct Batch {
    pub manifest: PathBuf,
    pub out: PathBuf,
    pub plans: Vec<ClipPlan>,
}

/// Reads and checks the manifest at `path` and resolves each clip's stages, paths relative to
/// the manifest's folder, outputs under `out`.
pub fn plan_batch(path: &Path, out: &Path) -> Result<Batch> {
    let m = read_manifest(path)?;
    let base = crate::pipeline::folder_of(path);
    let base = std::path::absolute(&base).map_err(|e| Error::io(&base, "resolve", e))?;
    let out = std::path::absolute(out).map_err(|e| Error::io(out, "resolve", e))?;
    let plans = m.clips.iter().map(|c| plan_clip(c, &base, &out)).collect();
    Ok(Batch { manifest: path.to_path_buf(), out, plans })
}

fn plan_clip(c: &ClipEntry, base: &Path, out: &Path) -> ClipPlan {
    let mut extract = ExtractOptions::default();
    if let Some(h) = c.plant_height_m {
        extract.skeleton.build.plant_height = h;
    }
    let render = c.render.as_ref().map(|r| {
        let d = RenderOptions::default();
        let [width, height] = r.resolution.map_or([d.width, d.height], |s| s.0);
        RenderOptions {
            renderer: r.renderer.map_or(d.renderer.clone(), Backend::default_for),
            camera: r.camera.unwrap_or(d.camera),
            frames: r.frames,
            width,
            height,
            spp: r.spp.unwrap_or(d.spp),
            ..d
        }
    });
    ClipPlan {
        name: c.name.clone(),
        out: out.join(&c.name),
        input: ClipInput {
            clip: base.join(&c.clip),
            open: OpenOptions { frames: c.frames, ..OpenOptions::default() },
            background: c.background.as_ref().map(|b| if b.as_os_str() == "median" { b.clone() } else { base.join(b) }),
            matte: c.matte.as_ref().map(|m| base.join(m)),
        },
        extract,
        looping: c.loop_frames.map(LoopOptions::for_length),
        meshes: c.meshes.iter().map(|m| (base.join(m), bound_name(&c.meshes, m))).collect(),
        render,
    }
}
