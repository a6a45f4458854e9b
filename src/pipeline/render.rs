//! `windcap render`: a batch of verification frames of an asset, or the farm script that
//! renders them.

use std::fmt;
use std::path::{Path, PathBuf};

use serde_json::json;

use crate::error::{Error, Result};
use crate::farm::Flags;
use crate::pipeline::outcome::{Outcome, Summary, outcome};
use crate::render::frames::{RenderOptions, RenderReport, render_batch, write_movie};

/// What `windcap render` did.
pub enum RenderSummary {
    /// A Slurm job array written, of `tasks` tasks, with the job that assembles its frames and
    /// the script that submits both.
    Farm { tasks: usize, script: PathBuf, finish: PathBuf, submit: PathBuf },
    /// Frames rendered here, with the movie of their previews when asked for.
    Batch { report: RenderReport, out: PathBuf, movie: Option<PathBuf> },
}

impl fmt::Display for RenderSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (report, out, movie) = match self {
            RenderSummary::Farm { tasks, script, finish, submit } => {
                return write!(
                    f,
                    "render: a Slurm job array of {tasks} task(s) -> {}, its contact sheet and movie after it -> {}; \
                     submit both with {}",
                    script.display(),
                    finish.display(),
                    submit.display()
                );
            }
            RenderSummary::Batch { report, out, movie } => (report, out, movie),
        };
        write!(
            f,
            "render: {} rendered, {} already complete, {} failed -> {}",
            report.rendered.len(),
            report.skipped.len(),
            report.failed.len(),
            out.join("contact_sheet.png").display()
        )?;
        if let Some(m) = movie {
            write!(f, "\nrender: movie -> {}", m.display())?;
        }
        if let Some((ours, theirs)) = report.mean_timings() {
            write!(
                f,
                "\nrender: per frame, windcap {ours:.3} s (deform, scene, files, preview), the renderer {theirs:.3} s"
            )?;
        }
        Ok(())
    }
}

/// Where and how to render.
pub struct RenderJob<'a> {
    pub asset: &'a Path,
    pub options: &'a RenderOptions,
    pub out: &'a Path,
    /// Write a Slurm job array instead of rendering here.
    pub slurm: Option<SlurmScript<'a>>,
    pub movie: bool,
    /// Render nothing: assemble the contact sheet (and the movie) of the frames rendered.
    pub assemble: bool,
}

/// Where a render's Slurm job array goes, and how its tasks' command lines spell options.
#[derive(Clone, Copy)]
pub struct SlurmScript<'a> {
    pub path: &'a Path,
    pub flags: Flags,
}

/// Renders `job.asset` into `job.out` (or writes its farm script). Frames that fail do not stop
/// the others: they are in the summary, whose [`RenderSummary::failure`] is the error to exit with.
pub fn render(job: &RenderJob) -> Result<RenderSummary> {
    let asset = crate::render::asset::read_asset(job.asset)?;
    if let Some(script) = job.slurm {
        let written = crate::render::farm::write_slurm_script(
            job.asset,
            &asset,
            job.options,
            job.out,
            script.path,
            job.movie,
            script.flags,
        )?;
        return Ok(RenderSummary::Farm {
            tasks: written.tasks,
            script: written.path,
            finish: written.finish,
            submit: written.submit,
        });
    }
    let report = match job.assemble {
        true => crate::render::frames::assemble(&asset, job.options, job.out)?,
        false => render_batch(&asset, job.options, job.out)?,
    };
    let movie = if job.movie { Some(write_movie(job.out, &report.previews, asset.fps)?) } else { None };
    Ok(RenderSummary::Batch { report, out: job.out.to_path_buf(), movie })
}

impl RenderSummary {
    /// The error a render with failed frames exits with, naming each of them.
    pub fn failure(&self) -> Option<Error> {
        let RenderSummary::Batch { report, .. } = self else { return None };
        let (code, e) = report.failed.first()?;
        let total = report.failed.len() + report.rendered.len() + report.skipped.len();
        let each: Vec<String> = report.failed.iter().map(|(c, e)| format!("frame {c} failed: {e}")).collect();
        Some(Error::tool(
            "render",
            format!("{} of {total} frames failed, the first {code}: {e}\n{}", report.failed.len(), each.join("\n")),
        ))
    }
}

impl Summary for RenderSummary {
    fn outcome(&self) -> Outcome {
        match self {
            RenderSummary::Farm { tasks, script, finish, submit } => {
                outcome("render", vec![script.clone(), finish.clone(), submit.clone()], json!({ "tasks": tasks }))
            }
            RenderSummary::Batch { report, out, movie } => {
                let (ours, theirs) = report.mean_timings().unwrap_or((0.0, 0.0));
                let counts = json!({
                    "rendered": report.rendered.len(),
                    "already_complete": report.skipped.len(),
                    "failed": report.failed.len(),
                    "windcap_s_per_frame": ours,
                    "renderer_s_per_frame": theirs,
                });
                // A farm task leaves the contact sheet to the job after the array.
                let mut outputs: Vec<PathBuf> =
                    Some(out.join("contact_sheet.png")).filter(|p| p.is_file()).into_iter().collect();
                outputs.extend(report.rendered.iter().map(|&c| crate::render::frames::frame_files(out, c).0));
                outputs.extend(movie.clone());
                let failed_frames = report.failed.iter().map(|(c, _)| *c).collect();
                Outcome { failed_frames, ..outcome("render", outputs, counts) }
            }
        }
    }
}
