//! The render as farm jobs: a Slurm job-array script, one array task per chunk of frames, each
//! task a `windcap render` of its chunk with the same resolved options (renderer, program,
//! variant, scene template, camera, frames, size, samples). Tasks are independent, safe to run
//! in any order and to re-run: finished frames are skipped. A second job, submitted to run after
//! every task has succeeded, assembles the contact sheet and the movie.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::render::asset::RenderAsset;
use crate::render::backends::Renderer;
use crate::render::batch::{RenderOptions, chunks, frame_codes};
use crate::render::scene::CameraMove;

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

fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).map_err(|e| Error::io(p, "resolve", e))
}

/// A program given by a path (not a name looked up on PATH), made absolute.
fn program(p: &Path) -> Result<PathBuf> {
    if p.components().count() > 1 { absolute(p) } else { Ok(p.to_path_buf()) }
}

/// `p` quoted for a shell script.
pub(crate) fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', "'\\''"))
}

/// The `windcap render` arguments (after the subcommand) of one task of `o`, its chunk index
/// left to the task.
fn task_arguments(asset_path: &Path, o: &RenderOptions, size: usize, spec: (i64, i64), out: &Path) -> Result<String> {
    let mut args = vec![quote(&absolute(asset_path)?), format!("--renderer {}", o.renderer.name())];
    let camera = match o.camera {
        CameraMove::Fixed => "fixed",
        CameraMove::Turntable => "turntable",
        CameraMove::Overview => "overview",
    };
    let step = o.frames.map_or(1, |f| f.step);
    args.extend([
        format!("--camera {camera}"),
        format!("--frames {}-{}x{step}", spec.0, spec.1),
        format!("--resolution {}x{}", o.width, o.height),
        format!("--spp {}", o.spp),
        format!("--jobs {}", o.jobs),
        format!("--chunk {size}"),
        format!("--out {}", quote(out)),
    ]);
    let template = match &o.renderer {
        Renderer::Mitsuba { program: p, variant, template } => {
            args.push(format!("--mitsuba {} --mitsuba-variant {variant}", quote(&program(p)?)));
            template
        }
        Renderer::PovRay { program: p, template } => {
            args.push(format!("--povray {}", quote(&program(p)?)));
            template
        }
    };
    if let Some(t) = template {
        args.push(format!("--scene-template {}", quote(&absolute(&t.path)?)));
    }
    if o.force {
        args.push("--force".into());
    }
    if !o.keep_scenes {
        args.push("--discard-scenes".into());
    }
    Ok(args.join(" "))
}

/// Writes `script`: a Slurm job array rendering the frames `o` asks of the asset at
/// `asset_path` into `out`, one task per chunk of `o.chunk`'s size (or [`DEFAULT_CHUNK`]),
/// each running the windcap program `exe`; beside it `NAME.finish.sh`, the job that assembles
/// the contact sheet (and, with `movie`, the movie) once every task has succeeded, and
/// `NAME.submit.sh`, which submits the array and then the finish job depending on it.
pub fn write_slurm_script(
    asset_path: &Path,
    asset: &RenderAsset,
    o: &RenderOptions,
    out: &Path,
    script: &Path,
    exe: &Path,
    movie: bool,
) -> Result<FarmScript> {
    let size = o.chunk.map_or(DEFAULT_CHUNK, |(size, _)| size).max(1);
    let codes = frame_codes(asset, o);
    let spec = match o.frames {
        Some(f) => (f.first, f.last),
        None => (codes[0], codes[codes.len() - 1]),
    };
    let tasks = chunks(&codes, size).len();
    let out = absolute(out)?;
    let text = format!(
        "#!/bin/bash\n# windcap render as a Slurm job array: {tasks} task(s) of up to {size} frame(s) each,\n# \
         independent, safe to run in any order and to re-run (finished frames are skipped).\n\
         #SBATCH --job-name=windcap-render\n#SBATCH --array=0-{}\n#SBATCH --output={}/logs/slurm-%A_%a.log\n\
         set -euo pipefail\nmkdir -p {}/logs\nexec {} render {} --chunk-index \"${{SLURM_ARRAY_TASK_ID:?run as a Slurm array task}}\"\n",
        tasks - 1,
        out.display(),
        quote(&out),
        quote(exe),
        task_arguments(asset_path, o, size, spec, &out)?,
    );
    // Slurm opens the array's log files before the script runs: their folder must exist.
    crate::output::create_dir(&out.join("logs"))?;
    write_executable(script, &text)?;
    let sibling = |kind: &str| {
        let stem = script.file_stem().map_or_else(|| "render".into(), |s| s.to_string_lossy().into_owned());
        script.with_file_name(format!("{stem}.{kind}.sh"))
    };
    let (finish, submit) = (sibling("finish"), sibling("submit"));
    // The last job renders nothing: nothing to force.
    let mut assemble = task_arguments(asset_path, &RenderOptions { force: false, ..o.clone() }, size, spec, &out)?;
    if movie {
        assemble.push_str(" --movie");
    }
    let finish_text = format!(
        "#!/bin/bash\n# windcap render's last job: the contact sheet{} of the frames the array rendered,\n# \
         submitted to run once every task of the array has succeeded.\n\
         #SBATCH --job-name=windcap-render-finish\n#SBATCH --output={}/logs/slurm-finish-%j.log\n\
         set -euo pipefail\nexec {} render {assemble} --assemble\n",
        if movie { " and the movie" } else { "" },
        out.display(),
        quote(exe),
    );
    write_executable(&finish, &finish_text)?;
    let script_abs = absolute(script)?;
    let finish_abs = absolute(&finish)?;
    let submit_text = format!(
        "#!/bin/bash\n# Submits windcap's render: the job array, then its last job once every task has\n# \
         succeeded (afterok). Prints the two job ids.\nset -euo pipefail\n\
         array=\"$(sbatch --parsable {})\"\narray=\"${{array%%;*}}\"\n\
         finish=\"$(sbatch --parsable --dependency=afterok:\"$array\" {})\"\necho \"$array ${{finish%%;*}}\"\n",
        quote(&script_abs),
        quote(&finish_abs),
    );
    write_executable(&submit, &submit_text)?;
    Ok(FarmScript { path: script.to_path_buf(), tasks, finish, submit })
}

/// Writes the script `text` as `path`, atomically, and makes it executable.
pub(crate) fn write_executable(path: &Path, text: &str) -> Result<()> {
    crate::output::write_atomic(path, |w| w.write_all(text.as_bytes()))?;
    #[cfg(unix)]
    std::fs::set_permissions(path, std::os::unix::fs::PermissionsExt::from_mode(0o755))
        .map_err(|e| Error::io(path, "make executable", e))?;
    Ok(())
}
