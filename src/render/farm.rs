//! The render as farm jobs: a Slurm job array, one task per chunk of frames, each task a
//! `windcap render` of its chunk with the same resolved options (renderer, program, variant,
//! scene template, camera, frames, size, samples). Tasks are independent, safe to run in any
//! order and to re-run: finished frames are skipped. A second job, submitted to run after every
//! task has succeeded, assembles the contact sheet and the movie. The scripts are written by
//! [`crate::farm`].

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::farm::{After, Flags, Invocation, SlurmJob, write_job, write_submit};
use crate::render::asset::RenderAsset;
use crate::render::backend::Backend;
use crate::render::frames::{RenderOptions, chunks, frame_codes};

/// The frames per task when the options name no chunk size.
pub const DEFAULT_CHUNK: usize = 10;

/// What a farm script holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FarmScript {
    /// The job array.
    pub path: PathBuf,
    pub tasks: usize,
    /// The job after it: the contact sheet, and the movie when asked for.
    pub finish: PathBuf,
    /// Submits the array, then the finish job depending on it (`afterok`).
    pub submit: PathBuf,
}

/// The `windcap render` command of the array's tasks: the frames `o` asks over the time codes
/// `spec` in chunks of `size`, the chunk the array task's index. Every option is named by its
/// field, so that the command line's resolution of it gives `o` back.
pub fn chunk_task(
    asset_path: &Path,
    o: &RenderOptions,
    size: usize,
    spec: (i64, i64),
    out: &Path,
) -> Result<Invocation> {
    Ok(task_command(asset_path, o, size, spec, out)?.task_index("chunk_index"))
}

/// The `windcap render` command of the job after the array: the contact sheet (and with
/// `movie` the movie) of the frames [`chunk_task`]'s tasks rendered.
pub fn finish_task(
    asset_path: &Path,
    o: &RenderOptions,
    size: usize,
    spec: (i64, i64),
    out: &Path,
    movie: bool,
) -> Result<Invocation> {
    // The last job renders nothing: nothing to force.
    let c = task_command(asset_path, &RenderOptions { force: false, ..o.clone() }, size, spec, out)?;
    Ok(if movie { c.option("movie") } else { c }.option("assemble"))
}

fn task_command(asset_path: &Path, o: &RenderOptions, size: usize, spec: (i64, i64), out: &Path) -> Result<Invocation> {
    let step = o.frames.map_or(1, |f| f.step);
    let mut c = Invocation::windcap("render")?
        .path(asset_path)
        .flag("renderer", o.renderer.renderer().name())
        .flag("camera", o.camera.name())
        .flag("frames", format!("{}-{}x{step}", spec.0, spec.1))
        .flag("resolution", format!("{}x{}", o.width, o.height))
        .flag("spp", o.spp)
        .flag("jobs", o.jobs)
        .flag("chunk", size)
        .flag_path("out", out);
    c = match &o.renderer {
        Backend::Mitsuba(m) => c.option("mitsuba").program(&m.program).flag("mitsuba_variant", &m.variant),
        Backend::PovRay(p) => c.option("povray").program(&p.program),
    };
    if let Some(t) = o.renderer.template() {
        c = c.flag_path("scene_template", &t.path);
    }
    if o.force {
        c = c.option("force");
    }
    if !o.keep_scenes {
        c = c.option("discard_scenes");
    }
    Ok(c)
}

/// Writes `script`: a Slurm job array rendering the frames `o` asks of the asset at
/// `asset_path` into `out`, one task per chunk of `o.chunk`'s size (or [`DEFAULT_CHUNK`]);
/// beside it `NAME.finish.sh`, the job that assembles the contact sheet (and, with `movie`,
/// the movie) once every task has succeeded, and `NAME.submit.sh`, which submits the array and
/// then the finish job depending on it. `flags` spells the options.
pub fn write_slurm_script(
    asset_path: &Path,
    asset: &RenderAsset,
    o: &RenderOptions,
    out: &Path,
    script: &Path,
    movie: bool,
    flags: Flags,
) -> Result<FarmScript> {
    let size = o.chunk.map_or(DEFAULT_CHUNK, |(size, _)| size).max(1);
    let codes = frame_codes(asset, o);
    let spec = match o.frames {
        Some(f) => (f.first, f.last),
        None => (codes[0], codes[codes.len() - 1]),
    };
    let tasks = chunks(&codes, size).len();
    let array = SlurmJob {
        name: "windcap-render".into(),
        about: format!(
            "windcap render as a Slurm job array: {tasks} task(s) of up to {size} frame(s) each,\n\
             independent, safe to run in any order and to re-run (finished frames are skipped)."
        ),
        tasks: Some(tasks),
        log: out.join("logs/slurm-%A_%a.log"),
        command: chunk_task(asset_path, o, size, spec, out)?,
    };
    write_job(script, &array, flags)?;
    let sibling = |kind: &str| {
        let stem = script.file_stem().map_or_else(|| "render".into(), |s| s.to_string_lossy().into_owned());
        script.with_file_name(format!("{stem}.{kind}.sh"))
    };
    let (finish, submit) = (sibling("finish"), sibling("submit"));
    let last = SlurmJob {
        name: "windcap-render-finish".into(),
        about: format!(
            "windcap render's last job: the contact sheet{} of the frames the array rendered,\n\
             submitted to run once every task of the array has succeeded.",
            if movie { " and the movie" } else { "" }
        ),
        tasks: None,
        log: out.join("logs/slurm-finish-%j.log"),
        command: finish_task(asset_path, o, size, spec, out, movie)?,
    };
    write_job(&finish, &last, flags)?;
    write_submit(
        &submit,
        "Submits windcap's render: the job array, then its last job once every task has\n\
         succeeded (afterok). Prints each job's name and id.",
        &[("render", script), ("finish", &finish)],
        After::Ok,
    )?;
    Ok(FarmScript { path: script.to_path_buf(), tasks, finish, submit })
}
