//! Running a batch: every clip here (`--jobs` at a time), one stage of one clip (a farm task),
//! the summary alone, or the Slurm scripts that run it on a farm.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::error::{Error, Result};
use crate::farm::{After, Flags, Invocation, SlurmJob, write_job, write_submit};
use crate::pipeline::batch::{Batch, ClipPlan, Stage};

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
#[derive(Debug, Clone, Copy)]
pub enum BatchRun {
    /// Every clip here, this many at a time.
    Here { jobs: usize },
    /// One stage of one clip, as a farm task does.
    Stage { stage: Stage, clip: usize },
    /// The summary alone, of the tree as it is.
    Summary,
    /// The Slurm scripts, into `OUT/slurm/`, their tasks' options spelled by the flags given.
    EmitSlurm(Flags),
}

/// Runs `batch` as `how` says.
pub fn run_batch(batch: &Batch, how: BatchRun) -> Result<BatchSummary> {
    crate::output::create_dir(&batch.out)?;
    let summary = |failed| BatchSummary { clips: batch.plans.len(), failed, out: batch.out.clone(), emitted: None };
    match how {
        BatchRun::EmitSlurm(flags) => {
            Ok(BatchSummary { emitted: Some(write_slurm(batch, flags)?), ..summary(Vec::new()) })
        }
        BatchRun::Summary => Ok(summary(super::summary::write_summary(batch)?)),
        BatchRun::Stage { stage, clip } => {
            let plan = batch.plans.get(clip).ok_or_else(|| {
                Error::option("clip_index", format!("clip {clip} of {} (numbered from 0)", batch.plans.len()))
            })?;
            // A stage whose clip failed before it is not run: the clip's failure is kept.
            let failure = plan.failure_file();
            if stage != Stage::Extract && failure.is_file() {
                return Ok(BatchSummary { clips: 1, ..summary(Vec::new()) });
            }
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
                        record_failure(plan, &e)?;
                    }
                }
            }
            Ok(summary(super::summary::write_summary(batch)?))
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

/// Writes the clip's `failed.txt` (its folder made, for a clip that failed before making it):
/// the error's words.
fn record_failure(plan: &ClipPlan, e: &Error) -> Result<ClipFailure> {
    crate::output::create_dir(&plan.out)?;
    let text = e.to_string();
    crate::output::write_atomic(&plan.failure_file(), |w| w.write_all(text.as_bytes()))?;
    Ok(ClipFailure { name: plan.name.clone(), error: text })
}

/// The command of a farm task of `batch`: `stage` of the clip the array task's index names, or
/// the summary with no stage.
pub fn task_command(batch: &Batch, stage: Option<Stage>) -> Result<Invocation> {
    let task = Invocation::windcap("batch")?.path(&batch.manifest).flag_path("out", &batch.out);
    Ok(match stage {
        Some(stage) => task.flag("stage", stage.name()).task_index("clip_index"),
        None => task.flag("stage", "summary"),
    })
}

/// The Slurm scripts of the batch in `OUT/slurm/`: one array per stage (a task a clip), each
/// after the one before (`afterany`: one clip's failure does not hold back the others, whose
/// tasks find their own inputs), and the summary job last; `submit.sh` submits them in order.
fn write_slurm(batch: &Batch, flags: Flags) -> Result<PathBuf> {
    let dir = batch.out.join("slurm");
    let n = batch.plans.len();
    let mut scripts = Vec::new();
    for stage in Stage::ALL {
        let script = dir.join(format!("{}.sh", stage.name()));
        let job = SlurmJob {
            name: format!("windcap-{}", stage.name()),
            about: format!("windcap batch, stage {}: one task a clip.", stage.name()),
            tasks: Some(n),
            log: dir.join(format!("logs/{}-%A_%a.log", stage.name())),
            command: task_command(batch, Some(stage))?,
        };
        write_job(&script, &job, flags)?;
        scripts.push((stage.name(), script));
    }
    let script = dir.join("summary.sh");
    let job = SlurmJob {
        name: "windcap-summary".into(),
        about: "windcap batch, stage summary.".into(),
        tasks: None,
        log: dir.join("logs/summary-%j.log"),
        command: task_command(batch, None)?,
    };
    write_job(&script, &job, flags)?;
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
