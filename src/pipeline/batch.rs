//! `windcap batch MANIFEST`: a library of clips through the pipeline, each clip extracted,
//! looped, bound to its meshes and rendered for review, into one output tree with a summary
//! (`summary.json`, `summary.html`, [`super::batch_summary`]).
//!
//! The manifest is read and resolved into a [`ClipPlan`] per clip (the same typed options the
//! commands take, from the library's defaults) before any work starts. Each [`Stage`] of a
//! plan calls the pipeline's functions directly, here (`--jobs` clips at a time) or as a Slurm
//! array task (`--emit-jobs slurm`). [`Stage::outputs`] is the one list of a stage's files: it
//! says whether the stage is done (a stage whose outputs are there is not run again), what the
//! summary lists, and where the next stage reads. A clip that fails is recorded in its
//! `failed.txt` and the others go on.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use serde::Deserialize;

use crate::author::cycle::LoopOptions;
use crate::error::{Error, Result};
use crate::farm::{After, Invocation, SlurmJob, write_job, write_submit};
use crate::footage::{FrameRange, OpenOptions};
use crate::pipeline::authoring::{SkeletonInOut, make_loop_asset};
use crate::pipeline::bind::{BindOptions, bind};
use crate::pipeline::extract::{ClipInput, ExtractOptions, extract, open_clip_and_background};
use crate::pipeline::render::{RenderJob, render};
use crate::render::frames::{FrameSpec, RenderOptions};
use crate::render::renderer::{Renderer, RendererKind};
use crate::render::scene::CameraMove;

/// The manifest (`schemas/batch.schema.json`), JSON, or TOML (`.toml`: the same fields, the
/// clips as `[[clips]]` tables).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format: String,
    pub version: u32,
    pub clips: Vec<ClipEntry>,
}

/// One clip and what to make of it; paths relative to the manifest's folder.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClipEntry {
    /// Its folder's name under the output: letters, digits, `-` and `_`.
    pub name: String,
    pub clip: PathBuf,
    pub background: Option<PathBuf>,
    pub matte: Option<PathBuf>,
    /// `FIRST-LAST`, the clip's frame numbers.
    #[serde(default, deserialize_with = "parsed")]
    pub frames: Option<FrameRange>,
    pub plant_height_m: Option<f64>,
    #[serde(default)]
    pub meshes: Vec<PathBuf>,
    /// A seamless loop of about this many frames, the meshes bound to it.
    pub loop_frames: Option<usize>,
    pub render: Option<RenderEntry>,
}

/// The review render of the clip's first bound mesh.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderEntry {
    pub renderer: Option<RendererKind>,
    /// `FIRST-LAST[xSTEP]`, time codes.
    #[serde(default, deserialize_with = "parsed")]
    pub frames: Option<FrameSpec>,
    /// `WIDTHxHEIGHT`.
    #[serde(default, deserialize_with = "parsed")]
    pub resolution: Option<Resolution>,
    pub spp: Option<usize>,
    pub camera: Option<CameraMove>,
}

/// An image size, `WIDTHxHEIGHT`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Resolution(pub [usize; 2]);

impl std::str::FromStr for Resolution {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        s.split_once('x')
            .and_then(|(w, h)| Some(Resolution([w.parse().ok()?, h.parse().ok()?])))
            .ok_or_else(|| format!("'{s}' is not an image size WIDTHxHEIGHT (say 640x480)"))
    }
}

/// A manifest value written as text and parsed by its type's `FromStr`.
fn parsed<'de, D, T>(d: D) -> std::result::Result<Option<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: std::str::FromStr<Err = String>,
{
    let text = Option::<String>::deserialize(d)?;
    text.map(|t| t.parse().map_err(serde::de::Error::custom)).transpose()
}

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
        let o = |rel: &str| plan.out.join(rel);
        match self {
            Stage::Extract => vec![o("extract/skeleton.usda"), o("extract/report.json")],
            Stage::Loop => plan.looping.iter().map(|_| o("loop/loop.usda")).collect(),
            Stage::Bind => plan.meshes.iter().map(|(_, name)| o(&format!("bind/{name}.usda"))).collect(),
            Stage::Render => plan.render.iter().map(|_| o("render/contact_sheet.png")).collect(),
        }
    }

    /// Whether every output is there. A render is never skipped whole: it skips its finished
    /// frames itself.
    pub fn done(self, plan: &ClipPlan) -> bool {
        self != Stage::Render && self.outputs(plan).iter().all(|p| p.is_file())
    }

    /// Runs this stage of `plan` unless it is done; what it said.
    pub fn run(self, plan: &ClipPlan) -> Result<Vec<String>> {
        if self.done(plan) {
            return Ok(vec![format!("{}: already done", self.name())]);
        }
        let said = match self {
            Stage::Extract => {
                let (clip, background) = open_clip_and_background(&plan.input)?;
                vec![extract(&clip, &background, &plan.extract, &plan.out.join("extract"))?.to_string()]
            }
            Stage::Loop => match &plan.looping {
                Some(o) => {
                    let io = SkeletonInOut {
                        skeleton: plan.out.join("extract/skeleton.usda"),
                        out: plan.out.join("loop/loop.usda"),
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
                    let job =
                        RenderJob { asset, options, out: &out, slurm_script: None, movie: false, assemble: false };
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
    /// The skeleton asset the meshes are bound to: the loop where there is one.
    pub fn skeleton(&self) -> PathBuf {
        let looped = Stage::Loop.outputs(self);
        looped.into_iter().next().unwrap_or_else(|| Stage::Extract.outputs(self).swap_remove(0))
    }

    /// The file that records why the clip failed.
    pub fn failure_file(&self) -> PathBuf {
        self.out.join("failed.txt")
    }

    /// Whether a stage the clip asks for has not made its outputs yet.
    pub fn pending(&self) -> bool {
        Stage::ALL.iter().any(|s| !s.outputs(self).iter().all(|p| p.is_file()))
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
            renderer: r.renderer.map_or(d.renderer.clone(), Renderer::default_for),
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

/// Reads and checks the manifest at `path`.
pub fn read_manifest(path: &Path) -> Result<Manifest> {
    let bad = |what: String| Error::invalid(path.display(), what);
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, "read", e))?;
    let toml = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    let m: Manifest = match toml {
        true => toml::from_str(&text).map_err(|e| bad(format!("not a windcap batch manifest: {e}")))?,
        false => serde_json::from_str(&text).map_err(|e| bad(format!("not a windcap batch manifest: {e}")))?,
    };
    if m.format != "windcap-batch" || m.version != 1 {
        return Err(bad(format!("format '{}' version {}: windcap reads windcap-batch version 1", m.format, m.version)));
    }
    if m.clips.is_empty() {
        return Err(bad("the manifest lists no clips".into()));
    }
    let mut names = std::collections::BTreeSet::new();
    for c in &m.clips {
        let ok = !c.name.is_empty() && c.name.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '-' || ch == '_');
        if !ok {
            return Err(bad(format!("clip name '{}': use letters, digits, '-' and '_'", c.name)));
        }
        if !names.insert(c.name.as_str()) {
            return Err(bad(format!("clip name '{}' is given twice", c.name)));
        }
        if c.render.is_some() && c.meshes.is_empty() {
            return Err(bad(format!("clip '{}': a render needs a mesh to bind", c.name)));
        }
        if c.loop_frames.is_some_and(|n| n < 2) {
            return Err(bad(format!("clip '{}': loop_frames must be 2 or more", c.name)));
        }
    }
    Ok(m)
}

/// A clip that failed: its name and why.
#[derive(Debug)]
pub struct ClipFailure {
    pub name: String,
    pub error: String,
}

/// What a batch run did.
pub struct BatchSummary {
    pub clips: usize,
    pub failed: Vec<ClipFailure>,
    pub out: PathBuf,
    /// The script that submits the farm jobs, when they were written instead of run.
    pub emitted: Option<PathBuf>,
}

/// What to do with a batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BatchRun {
    /// Every clip here, this many at a time.
    Here { jobs: usize },
    /// One stage of one clip, as a farm task does.
    Stage { stage: Stage, clip: usize },
    /// The summary alone, of the tree as it is.
    Summary,
    /// The Slurm scripts, into `OUT/slurm/`.
    EmitSlurm,
}

/// Runs `batch` as `how` says.
pub fn run_batch(batch: &Batch, how: BatchRun) -> Result<BatchSummary> {
    crate::output::create_dir(&batch.out)?;
    let summary = |failed| BatchSummary { clips: batch.plans.len(), failed, out: batch.out.clone(), emitted: None };
    match how {
        BatchRun::EmitSlurm => Ok(BatchSummary { emitted: Some(write_slurm(batch)?), ..summary(Vec::new()) }),
        BatchRun::Summary => Ok(summary(super::batch_summary::write_summary(batch)?)),
        BatchRun::Stage { stage, clip } => {
            let plan = batch.plans.get(clip).ok_or_else(|| {
                Error::option("clip_index", format!("clip {clip} of {} (numbered from 0)", batch.plans.len()))
            })?;
            // A stage whose clip failed before it is not run: the clip's failure is kept.
            let failure = plan.failure_file();
            if stage != Stage::Extract && failure.is_file() {
                return Ok(BatchSummary { clips: 1, ..summary(Vec::new()) });
            }
            crate::output::create_dir(&plan.out)?;
            let failed = match stage.run(plan) {
                Ok(_) => {
                    let _ = std::fs::remove_file(&failure);
                    Vec::new()
                }
                Err(e) => vec![record_failure(plan, &e.context(stage.name()))?],
            };
            Ok(BatchSummary { clips: 1, ..summary(failed) })
        }
        BatchRun::Here { jobs } => {
            let results = run_clips(&batch.plans, jobs.max(1));
            for (plan, result) in batch.plans.iter().zip(results) {
                match result {
                    Ok(()) => {
                        let _ = std::fs::remove_file(plan.failure_file());
                    }
                    Err(e) => {
                        crate::output::create_dir(&plan.out)?;
                        record_failure(plan, &e)?;
                    }
                }
            }
            Ok(summary(super::batch_summary::write_summary(batch)?))
        }
    }
}

/// Runs every clip, `jobs` at a time, each on a thread of its own: the stages' own parallel
/// loops share rayon's global pool, so one clip at a time still uses every core.
fn run_clips(plans: &[ClipPlan], jobs: usize) -> Vec<Result<()>> {
    let next = AtomicUsize::new(0);
    let mut results: Vec<Option<Result<()>>> = plans.iter().map(|_| None).collect();
    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..jobs.min(plans.len()))
            .map(|_| {
                scope.spawn(|| {
                    let mut done = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(plan) = plans.get(i) else { break done };
                        done.push((i, plan.run()));
                    }
                })
            })
            .collect();
        for w in workers {
            for (i, r) in w.join().unwrap_or_default() {
                results[i] = Some(r);
            }
        }
    });
    results
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(Error::tool("batch", "a clip's worker thread stopped unexpectedly"))))
        .collect()
}

/// Writes the clip's `failed.txt`: the error's words.
fn record_failure(plan: &ClipPlan, e: &Error) -> Result<ClipFailure> {
    let text = e.to_string();
    crate::output::write_atomic(&plan.failure_file(), |w| w.write_all(text.as_bytes()))?;
    Ok(ClipFailure { name: plan.name.clone(), error: text })
}

/// The Slurm scripts of the batch in `OUT/slurm/`: one array per stage (a task a clip), each
/// after the one before (`afterany`: one clip's failure does not hold back the others, whose
/// tasks find their own inputs), and the summary job last; `submit.sh` submits them in order.
fn write_slurm(batch: &Batch) -> Result<PathBuf> {
    let dir = batch.out.join("slurm");
    let n = batch.plans.len();
    let task = || Ok::<_, Error>(Invocation::windcap("batch")?.path(&batch.manifest).arg("--out").path(&batch.out));
    let mut scripts = Vec::new();
    for stage in Stage::ALL {
        let script = dir.join(format!("{}.sh", stage.name()));
        let job = SlurmJob {
            name: format!("windcap-{}", stage.name()),
            about: format!("windcap batch, stage {}: one task a clip.", stage.name()),
            tasks: Some(n),
            log: dir.join(format!("logs/{}-%A_%a.log", stage.name())),
            command: task()?.flag("--stage", stage.name()).task_index("--clip-index"),
        };
        write_job(&script, &job)?;
        scripts.push((stage.name(), script));
    }
    let script = dir.join("summary.sh");
    let job = SlurmJob {
        name: "windcap-summary".into(),
        about: "windcap batch, stage summary.".into(),
        tasks: None,
        log: dir.join("logs/summary-%j.log"),
        command: task()?.flag("--stage", "summary"),
    };
    write_job(&script, &job)?;
    scripts.push(("summary", script));
    let path = dir.join("submit.sh");
    let jobs: Vec<(&str, &Path)> = scripts.iter().map(|(l, p)| (*l, p.as_path())).collect();
    write_submit(
        &path,
        "Submits windcap's batch: a Slurm array per stage, a task a clip, each after the one\n\
         before, and the summary last. Prints each stage's name and job id.",
        &jobs,
        After::Any,
    )?;
    Ok(path)
}

impl std::fmt::Display for BatchSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(submit) = &self.emitted {
            return write!(f, "batch: Slurm arrays for {} clip(s); submit them with {}", self.clips, submit.display());
        }
        let page = self.out.join("summary.html");
        write!(f, "batch: {} clip(s), {} failed -> {}", self.clips, self.failed.len(), page.display())?;
        for c in &self.failed {
            write!(f, "\nbatch: clip '{}' failed: {}", c.name, c.error)?;
        }
        Ok(())
    }
}

impl crate::pipeline::outcome::Summary for BatchSummary {
    fn outcome(&self) -> crate::pipeline::outcome::Outcome {
        let outputs = match &self.emitted {
            Some(submit) => vec![submit.clone()],
            None => vec![self.out.join("summary.json"), self.out.join("summary.html")],
        };
        let counts = serde_json::json!({ "clips": self.clips, "failed": self.failed.len() });
        let mut o = crate::pipeline::outcome::outcome("batch", outputs, counts);
        o.warnings = self.failed.iter().map(|c| format!("clip '{}' failed: {}", c.name, c.error)).collect();
        o
    }
}

impl BatchSummary {
    /// The error a batch with failed clips exits with (4, as a render with failed frames).
    pub fn failure(&self) -> Option<Error> {
        let first = self.failed.first()?;
        Some(Error::tool(
            "batch",
            format!(
                "{} of {} clips failed, the first '{}': {}",
                self.failed.len(),
                self.clips,
                first.name,
                first.error
            ),
        ))
    }
}
