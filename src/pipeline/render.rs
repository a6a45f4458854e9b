//! `windcap render`: a batch of verification frames of an asset, or the farm script that
//! renders them.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::render::batch::{RenderOptions, RenderReport, render_batch, write_movie};

/// What `windcap render` did.
pub enum RenderSummary {
    /// A Slurm job array written, of `tasks` tasks.
    Farm { tasks: usize, script: PathBuf },
    /// Frames rendered here, with the movie of their previews when asked for.
    Batch { report: RenderReport, out: PathBuf, movie: Option<PathBuf> },
}

impl fmt::Display for RenderSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (report, out, movie) = match self {
            RenderSummary::Farm { tasks, script } => {
                return write!(f, "render: a Slurm job array of {tasks} task(s) -> {}", script.display());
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
        if !report.timings.is_empty() {
            let n = report.timings.len() as f64;
            let ours = report.timings.iter().map(|t| t.0).sum::<f64>() / n;
            let theirs = report.timings.iter().map(|t| t.1).sum::<f64>() / n;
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
    /// Write a Slurm job array with this script path instead of rendering here.
    pub slurm_script: Option<&'a Path>,
    pub movie: bool,
}

/// Renders `job.asset` into `job.out` (or writes its farm script). Frames that failed are shown
/// on standard error and make the error returned, after the summary is printed by `say`.
pub fn render(job: &RenderJob, say: &dyn Fn(&RenderSummary)) -> Result<()> {
    let asset = crate::render::asset::read_asset(job.asset)?;
    if let Some(script) = job.slurm_script {
        let exe =
            std::env::current_exe().map_err(|e| Error::io(Path::new("windcap"), "find the running program", e))?;
        let written = crate::render::farm::write_slurm_script(job.asset, &asset, job.options, job.out, script, &exe)?;
        say(&RenderSummary::Farm { tasks: written.tasks, script: written.path });
        return Ok(());
    }
    let report = render_batch(&asset, job.options, job.out)?;
    let movie = if job.movie { Some(write_movie(job.out, &report.previews, asset.fps)?) } else { None };
    let failed = report.failed.clone();
    let total = report.failed.len() + report.rendered.len() + report.skipped.len();
    say(&RenderSummary::Batch { report, out: job.out.to_path_buf(), movie });
    if let Some((code, e)) = failed.first() {
        for (c, e) in &failed {
            eprintln!("render: frame {c} failed: {e}");
        }
        return Err(Error::tool("render", format!("{} of {total} frames failed, the first {code}: {e}", failed.len())));
    }
    Ok(())
}
