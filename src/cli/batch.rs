//! `windcap batch MANIFEST`: a library of clips through the pipeline, each clip extracted,
//! looped, bound to its meshes and rendered for review, into one output tree with a summary
//! (`summary.json`, `summary.html`). Each stage of each clip runs as the windcap command a
//! person would type (parsed by the same command line, so every default and check is the
//! command's own), in-process here, or as a Slurm array task (`--emit-jobs slurm`). A stage
//! whose output is there is not run again; a clip that fails is reported and the others go on.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::Parser as _;
use serde::Deserialize;
use serde_json::json;

use crate::cli::args::{BatchArgs, Cli};
use crate::error::{Error, Result};
use crate::render::farm::{quote, write_executable};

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
    pub frames: Option<String>,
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
    pub renderer: Option<String>,
    /// `FIRST-LAST[xSTEP]`, time codes.
    pub frames: Option<String>,
    /// `WIDTHxHEIGHT`.
    pub resolution: Option<String>,
    pub spp: Option<usize>,
    pub camera: Option<String>,
}

/// The bound plant's name (without `.usda`) of `mesh` among the clip's meshes: its file's stem,
/// with its extension too where another of the clip's meshes has the same stem.
pub fn bound_name(c: &ClipEntry, mesh: &Path) -> String {
    let stem = |m: &Path| m.file_stem().map_or_else(|| "mesh".into(), |s| s.to_string_lossy().into_owned());
    let shared = c.meshes.iter().filter(|m| stem(m) == stem(mesh)).count() > 1;
    match (shared, mesh.extension()) {
        (true, Some(ext)) => format!("{}_{}", stem(mesh), ext.to_string_lossy()),
        _ => stem(mesh),
    }
}

/// The stages of a clip, in order.
pub const STAGES: [&str; 4] = ["extract", "loop", "bind", "render"];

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
    }
    Ok(m)
}

/// The command lines (after `windcap`) of one stage of a clip; empty when the clip asks nothing
/// of the stage. `base` is the manifest's folder, `out` the clip's output folder.
pub fn stage_commands(c: &ClipEntry, stage: &str, base: &Path, out: &Path) -> Vec<Vec<String>> {
    let p = |path: &Path| base.join(path).display().to_string();
    let o = |rel: &str| out.join(rel).display().to_string();
    let skeleton = match c.loop_frames {
        Some(_) => o("loop/loop.usda"),
        None => o("extract/skeleton.usda"),
    };
    let words = |w: &[&str]| w.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    match stage {
        "extract" => {
            let mut a = words(&["extract", &p(&c.clip), "--out", &o("extract")]);
            if let Some(b) = &c.background {
                a.extend(words(&["--background", &p(b)]));
            }
            if let Some(m) = &c.matte {
                a.extend(words(&["--matte", &p(m)]));
            }
            if let Some(f) = &c.frames {
                a.extend(words(&["--frames", f]));
            }
            if let Some(h) = c.plant_height_m {
                a.extend(words(&["--plant-height", &h.to_string()]));
            }
            vec![a]
        }
        "loop" => match c.loop_frames {
            Some(n) => vec![words(&[
                "loop",
                &o("extract/skeleton.usda"),
                "--length",
                &n.to_string(),
                "--out",
                &o("loop/loop.usda"),
            ])],
            None => Vec::new(),
        },
        "bind" => c
            .meshes
            .iter()
            .map(|m| {
                let name = bound_name(c, m);
                words(&["bind", "--skeleton", &skeleton, "--mesh", &p(m), "--out", &o(&format!("bind/{name}.usda"))])
            })
            .collect(),
        "render" => match (&c.render, c.meshes.first()) {
            (Some(r), Some(m)) => {
                let name = bound_name(c, m);
                let mut a = words(&["render", &o(&format!("bind/{name}.usda")), "--out", &o("render")]);
                let pairs = [
                    ("--renderer", r.renderer.clone()),
                    ("--frames", r.frames.clone()),
                    ("--resolution", r.resolution.clone()),
                    ("--spp", r.spp.map(|s| s.to_string())),
                    ("--camera", r.camera.clone()),
                ];
                for (flag, value) in pairs {
                    if let Some(v) = value {
                        a.extend([flag.to_string(), v]);
                    }
                }
                vec![a]
            }
            _ => Vec::new(),
        },
        _ => Vec::new(),
    }
}

/// The file whose presence says a stage of a clip is done.
fn stage_done(c: &ClipEntry, stage: &str, out: &Path) -> bool {
    match stage {
        "extract" => out.join("extract/skeleton.usda").is_file() && out.join("extract/report.json").is_file(),
        "loop" => c.loop_frames.is_none() || out.join("loop/loop.usda").is_file(),
        "bind" => c.meshes.iter().all(|m| out.join(format!("bind/{}.usda", bound_name(c, m))).is_file()),
        // The render skips its finished frames itself.
        _ => false,
    }
}

/// Runs `stage` of clip `c` (every command of it) unless done: what it said.
fn run_stage(c: &ClipEntry, stage: &str, base: &Path, out: &Path) -> Result<String> {
    if stage_done(c, stage, out) {
        return Ok(format!("{stage}: already done"));
    }
    let mut said = Vec::new();
    for words in stage_commands(c, stage, base, out) {
        let argv = std::iter::once("windcap".to_string()).chain(words.iter().cloned());
        let cli = Cli::try_parse_from(argv).map_err(|e| {
            Error::option("manifest", format!("clip '{}', {stage}: {}", c.name, e.render().to_string().trim()))
        })?;
        let (text, _, failure) = crate::cli::execute(cli.command, false)?;
        if let Some(e) = failure {
            return Err(e);
        }
        said.push(text);
    }
    Ok(said.join("\n"))
}

/// Every stage of clip `c` in order; the first error stops the clip.
fn run_clip(c: &ClipEntry, base: &Path, out: &Path) -> std::result::Result<(), String> {
    for stage in STAGES {
        run_stage(c, stage, base, out).map_err(|e| format!("{stage}: {}", e.render(crate::cli::flag)))?;
    }
    Ok(())
}

/// What `windcap batch` did.
pub struct BatchSummary {
    pub clips: usize,
    pub failed: Vec<(String, String)>,
    pub out: PathBuf,
    pub emitted: Option<PathBuf>,
}

impl std::fmt::Display for BatchSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(submit) = &self.emitted {
            return write!(f, "batch: Slurm arrays for {} clip(s); submit them with {}", self.clips, submit.display());
        }
        write!(
            f,
            "batch: {} clip(s), {} failed -> {}",
            self.clips,
            self.failed.len(),
            self.out.join("summary.html").display()
        )?;
        for (name, e) in &self.failed {
            write!(f, "\nbatch: clip '{name}' failed: {e}")?;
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
        let mut o = crate::pipeline::outcome::outcome(
            "batch",
            outputs,
            json!({ "clips": self.clips, "failed": self.failed.len() }),
        );
        o.warnings = self.failed.iter().map(|(n, e)| format!("clip '{n}' failed: {e}")).collect();
        o
    }
}

impl BatchSummary {
    /// The error a batch with failed clips exits with (4, as a render with failed frames).
    pub fn failure(&self) -> Option<Error> {
        let (name, e) = self.failed.first()?;
        Some(Error::tool(
            "batch",
            format!("{} of {} clips failed, the first '{name}': {e}", self.failed.len(), self.clips),
        ))
    }
}

/// `windcap batch`: every clip here (`--jobs` at a time), one stage of one clip (a Slurm
/// task), the summary alone, or the Slurm scripts.
pub fn batch(a: &BatchArgs) -> Result<BatchSummary> {
    let manifest = read_manifest(&a.manifest)?;
    let base = a.manifest.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_path_buf();
    let base = std::path::absolute(&base).map_err(|e| Error::io(&base, "resolve", e))?;
    crate::output::create_dir(&a.out)?;
    let out = std::path::absolute(&a.out).map_err(|e| Error::io(&a.out, "resolve", e))?;
    let clip_out = |c: &ClipEntry| out.join(&c.name);
    if let Some(kind) = &a.emit_jobs {
        if kind != "slurm" {
            return Err(Error::option("emit_jobs", format!("'{kind}': the farm kinds are: slurm")));
        }
        let submit = write_slurm(&a.manifest, &manifest, &out)?;
        return Ok(BatchSummary { clips: manifest.clips.len(), failed: Vec::new(), out, emitted: Some(submit) });
    }
    if let Some(stage) = &a.stage {
        if stage == "summary" {
            let failed = write_summary(&manifest, &out)?;
            return Ok(BatchSummary { clips: manifest.clips.len(), failed, out, emitted: None });
        }
        let index =
            a.clip_index.ok_or_else(|| Error::option("stage", "a stage runs for one clip: give --clip-index"))?;
        let c = manifest.clips.get(index).ok_or_else(|| {
            Error::option("clip_index", format!("clip {index} of {} (numbered from 0)", manifest.clips.len()))
        })?;
        if !STAGES.contains(&stage.as_str()) {
            return Err(Error::option("stage", format!("'{stage}': the stages are {} and summary", STAGES.join(", "))));
        }
        // A stage whose clip failed before it is not run: the clip's failure is kept.
        let failure = clip_out(c).join("failed.txt");
        if stage != "extract" && failure.is_file() {
            return Ok(BatchSummary { clips: 1, failed: Vec::new(), out, emitted: None });
        }
        if stage == "extract" {
            let _ = std::fs::remove_file(&failure);
        }
        return match run_stage(c, stage, &base, &clip_out(c)) {
            Ok(_) => Ok(BatchSummary { clips: 1, failed: Vec::new(), out, emitted: None }),
            Err(e) => {
                let text = format!("{stage}: {}", e.render(crate::cli::flag));
                crate::output::write_atomic(&failure, |w| w.write_all(text.as_bytes()))?;
                Ok(BatchSummary { clips: 1, failed: vec![(c.name.clone(), text)], out, emitted: None })
            }
        };
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.jobs.max(1))
        .build()
        .map_err(|e| Error::option("jobs", e.to_string()))?;
    let results: Vec<std::result::Result<(), String>> = pool.install(|| {
        use rayon::prelude::*;
        manifest.clips.par_iter().map(|c| run_clip(c, &base, &clip_out(c))).collect()
    });
    for (c, r) in manifest.clips.iter().zip(&results) {
        let failure = clip_out(c).join("failed.txt");
        match r {
            Ok(()) => {
                let _ = std::fs::remove_file(&failure);
            }
            Err(e) => {
                crate::output::create_dir(&clip_out(c))?;
                crate::output::write_atomic(&failure, |w| w.write_all(e.as_bytes()))?;
            }
        }
    }
    let failed = write_summary(&manifest, &out)?;
    Ok(BatchSummary { clips: manifest.clips.len(), failed, out, emitted: None })
}

/// `summary.json` and `summary.html` of the output tree as it is: per clip its state (done, or
/// failed and why, from its `failed.txt`), its outputs and its capture report's headline
/// figures, and its contact sheet. Returns the failed clips.
fn write_summary(m: &Manifest, out: &Path) -> Result<Vec<(String, String)>> {
    let mut clips = Vec::new();
    let mut failed = Vec::new();
    let mut rows = String::new();
    for c in &m.clips {
        let dir = out.join(&c.name);
        let rel = |p: &str| format!("{}/{p}", c.name);
        let error = std::fs::read_to_string(dir.join("failed.txt")).ok();
        let report: Option<serde_json::Value> =
            std::fs::read_to_string(dir.join("extract/report.json")).ok().and_then(|t| serde_json::from_str(&t).ok());
        let figure = |path: &[&str]| {
            path.iter().try_fold(report.as_ref()?, |v, k| v.get(*k)).and_then(serde_json::Value::as_f64)
        };
        let grade = report.as_ref().and_then(|r| r.get("grade")).and_then(|g| g.as_str()).map(str::to_string);
        let explained = figure(&["fidelity", "rig", "explained"]);
        let beyond = figure(&["fidelity", "rig", "beyond_one_similarity"]);
        let rms = figure(&["fidelity", "rig", "rms_px"]);
        let joints = figure(&["joints"]);
        let mut outputs: Vec<String> =
            ["extract/skeleton.usda", "extract/report.json", "loop/loop.usda"].iter().map(|p| rel(p)).collect();
        for mesh in &c.meshes {
            outputs.push(rel(&format!("bind/{}.usda", bound_name(c, mesh))));
        }
        outputs.push(rel("render/contact_sheet.png"));
        outputs.retain(|p| out.join(p).is_file());
        let sheet = Some(rel("render/contact_sheet.png")).filter(|p| out.join(p).is_file());
        let state = match &error {
            Some(_) => "failed",
            None if stage_pending(c, &dir) => "incomplete",
            None => "done",
        };
        if let Some(e) = &error {
            failed.push((c.name.clone(), e.trim().to_string()));
        }
        clips.push(json!({
            "name": c.name,
            "state": state,
            "error": error.as_deref().map(str::trim),
            "grade": grade,
            "joints": joints,
            "rig_explains": explained,
            "rig_beyond_one_similarity": beyond,
            "rig_rms_px": rms,
            "contact_sheet": sheet,
            "outputs": outputs,
        }));
        let pct = |v: Option<f64>| v.map_or("-".into(), |v| format!("{:.0}%", 100.0 * v));
        let image = match &sheet {
            Some(s) => format!("<img src=\"{}\" alt=\"{} contact sheet\">", html(s), html(&c.name)),
            None => "<p class=\"none\">no contact sheet</p>".into(),
        };
        let links: Vec<String> = outputs
            .iter()
            .map(|p| format!("<a href=\"{}\">{}</a>", html(p), html(p.rsplit('/').next().unwrap_or(p))))
            .collect();
        let _ = writeln!(
            rows,
            "<section class=\"{state}\"><h2>{}</h2><p class=\"state\">{state}{}</p>{image}<table>\
             <tr><th>capture</th><td>{}</td></tr><tr><th>joints</th><td>{}</td></tr>\
             <tr><th>motion the rig explains</th><td>{}</td></tr><tr><th>beyond one rigid plant</th><td>{}</td></tr>\
             <tr><th>residual, RMS</th><td>{}</td></tr></table><p class=\"files\">{}</p></section>",
            html(&c.name),
            error.as_deref().map_or(String::new(), |e| format!(": {}", html(e.trim()))),
            grade.as_deref().map_or("-", |g| g),
            joints.map_or("-".into(), |j| format!("{j:.0}")),
            pct(explained),
            pct(beyond),
            rms.map_or("-".into(), |r| format!("{r:.2} px")),
            links.join(" "),
        );
    }
    let done = clips.iter().filter(|c| c["state"] == "done").count();
    let summary = json!({ "format": "windcap-batch-summary", "version": 1, "clips": clips });
    crate::output::write_json(&out.join("summary.json"), &summary)?;
    let page = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>windcap batch: {done} of {} clips done</title>\n\
         <style>body{{font:14px sans-serif;margin:24px;background:#f4f4f2}}section{{background:#fff;border-left:6px solid #4a4;\
         padding:12px 16px;margin:0 0 16px;display:inline-block;vertical-align:top;width:520px}}section.failed{{border-color:#c33}}\
         section.incomplete{{border-color:#ca3}}img{{max-width:100%;display:block;margin:8px 0}}th{{text-align:left;padding-right:12px;\
         font-weight:normal;color:#555}}.files a{{margin-right:8px}}.state{{font-weight:bold}}</style></head>\n\
         <body><h1>windcap batch: {done} of {} clips done</h1>\n{rows}</body></html>\n",
        m.clips.len(),
        m.clips.len()
    );
    crate::output::write_atomic(&out.join("summary.html"), |w| w.write_all(page.as_bytes()))?;
    Ok(failed)
}

/// Whether a stage the clip asks for has not run yet.
fn stage_pending(c: &ClipEntry, dir: &Path) -> bool {
    STAGES.iter().take(3).any(|s| !stage_done(c, s, dir))
        || (c.render.is_some() && !dir.join("render/contact_sheet.png").is_file())
}

fn html(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The Slurm scripts of the batch in `out/slurm/`: one array per stage (a task a clip), each
/// after the one before (`afterany`: one clip's failure does not hold back the others, whose
/// tasks find their own inputs), and the summary job last; `submit.sh` submits them in order.
fn write_slurm(manifest_path: &Path, m: &Manifest, out: &Path) -> Result<PathBuf> {
    let exe = std::env::current_exe().map_err(|e| Error::io(Path::new("windcap"), "find the running program", e))?;
    let manifest = std::path::absolute(manifest_path).map_err(|e| Error::io(manifest_path, "resolve", e))?;
    let dir = out.join("slurm");
    crate::output::create_dir(&dir.join("logs"))?;
    let n = m.clips.len();
    let mut submit = String::from(
        "#!/bin/bash\n# Submits windcap's batch: a Slurm array per stage, a task a clip, each after the one\n# before, and the summary last. Prints the job ids.\nset -euo pipefail\nprev=\"\"\n",
    );
    for stage in STAGES.iter().copied().chain(["summary"]) {
        let script = dir.join(format!("{stage}.sh"));
        let (array, index) = match stage {
            "summary" => (String::new(), String::new()),
            _ => (
                format!("#SBATCH --array=0-{}\n", n - 1),
                " --clip-index \"${SLURM_ARRAY_TASK_ID:?run as a Slurm array task}\"".into(),
            ),
        };
        let text = format!(
            "#!/bin/bash\n# windcap batch, stage {stage}{}.\n#SBATCH --job-name=windcap-{stage}\n{array}#SBATCH --output={}/logs/{stage}-%A_%a.log\n\
             set -euo pipefail\nexec {} batch {} --out {} --stage {stage}{index}\n",
            if stage == "summary" { "" } else { ": one task a clip" },
            dir.display(),
            quote(&exe),
            quote(&manifest),
            quote(out),
        );
        write_executable(&script, &text)?;
        let _ = writeln!(
            submit,
            "id=\"$(sbatch --parsable ${{prev:+--dependency=afterany:$prev}} {})\"\nprev=\"${{id%%;*}}\"\necho \"{stage} $prev\"",
            quote(&script)
        );
    }
    let path = dir.join("submit.sh");
    write_executable(&path, &submit)?;
    Ok(path)
}
