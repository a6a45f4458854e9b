//! Farm jobs: every Slurm script windcap writes, from typed job descriptions.
//!
//! A farm task is a windcap command: an [`Invocation`] is its program and words (paths kept as
//! paths until the script is written, options named by the library's field and spelled as flags
//! by the command line's own table, [`Flags`], the array task's index as its own word), a [`SlurmJob`]
//! one script (`#SBATCH` header, the folder its log goes to, the command), and [`write_submit`]
//! the script that submits a chain of jobs, each after the one before. The render's chunks
//! (`render::farm`) and the batch's stages (`pipeline::batch`) both describe their jobs here;
//! nothing else writes a script or quotes a word for a shell.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// One word of a farm task's command line.
#[derive(Debug, Clone, PartialEq)]
enum Word {
    Text(String),
    /// Made absolute when the script is written: a task runs in whatever folder Slurm gives it.
    Path(PathBuf),
    /// The flag of a library option, by its field's name.
    Option(String),
    /// The array task's index, `$SLURM_ARRAY_TASK_ID`.
    TaskIndex,
}

/// How the command line spells the library's options: the flag of the option `field` of the
/// subcommand `subcommand`. The command line owns this table (`cli::flag_in`); the library names
/// options by their field alone.
pub type Flags = fn(subcommand: &str, field: &str) -> String;

/// A command line of a farm task: the program, its subcommand and its words.
#[derive(Debug, Clone, PartialEq)]
pub struct Invocation {
    subcommand: String,
    words: Vec<Word>,
}

impl Invocation {
    /// The windcap program running now, with its subcommand.
    pub fn windcap(subcommand: &str) -> Result<Self> {
        let exe =
            std::env::current_exe().map_err(|e| Error::io(Path::new("windcap"), "find the running program", e))?;
        Ok(Self { subcommand: subcommand.into(), words: vec![Word::Path(exe), Word::Text(subcommand.into())] })
    }

    /// A word as it is (a flag, a number, a name).
    pub fn arg(mut self, word: impl Into<String>) -> Self {
        self.words.push(Word::Text(word.into()));
        self
    }

    /// A path, written absolute.
    pub fn path(mut self, path: &Path) -> Self {
        self.words.push(Word::Path(path.to_path_buf()));
        self
    }

    /// A program: a bare name (looked up on PATH) as it is, a path absolute.
    pub fn program(self, program: &Path) -> Self {
        match program.components().count() {
            1 => self.arg(program.to_string_lossy()),
            _ => self.path(program),
        }
    }

    /// The flag of the library option `field` (a switch, or a flag whose value follows).
    pub fn option(mut self, field: &str) -> Self {
        self.words.push(Word::Option(field.into()));
        self
    }

    /// The option `field` and its value.
    pub fn flag(self, field: &str, value: impl std::fmt::Display) -> Self {
        self.option(field).arg(value.to_string())
    }

    /// The option `field` and its path.
    pub fn flag_path(self, field: &str, path: &Path) -> Self {
        self.option(field).path(path)
    }

    /// The option `field` followed by the array task's index.
    pub fn task_index(mut self, field: &str) -> Self {
        self.words.push(Word::Option(field.into()));
        self.words.push(Word::TaskIndex);
        self
    }

    /// The words as a program receives them, the array task's index as `index`, paths made
    /// absolute and options spelled by `flags`.
    pub fn words(&self, flags: Flags, index: &str) -> Result<Vec<String>> {
        self.words
            .iter()
            .map(|w| {
                Ok(match w {
                    Word::Text(t) => t.clone(),
                    Word::Path(p) => utf8(&absolute(p)?)?.to_string(),
                    Word::Option(field) => flags(&self.subcommand, field),
                    Word::TaskIndex => index.to_string(),
                })
            })
            .collect()
    }

    /// The command as one line of a bash script.
    fn shell(&self, flags: Flags) -> Result<String> {
        let index = "${SLURM_ARRAY_TASK_ID:?run as a Slurm array task}";
        let words: Vec<String> = self
            .words(flags, index)?
            .iter()
            .zip(&self.words)
            .map(|(text, w)| match w {
                Word::TaskIndex => Ok(format!("\"{text}\"")),
                _ => quote(text, Path::new(text)),
            })
            .collect::<Result<_>>()?;
        Ok(words.join(" "))
    }
}

/// `word` quoted for a shell where it needs it; `path` names it in the error.
fn quote(word: &str, path: &Path) -> Result<String> {
    shlex::try_quote(word)
        .map(|q| q.into_owned())
        .map_err(|_| Error::invalid(path.display(), "holds a NUL byte: it cannot go into a farm script"))
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).map_err(|e| Error::io(p, "resolve", e))
}

/// A path as text for a script; Slurm and bash take no other.
fn utf8(p: &Path) -> Result<&str> {
    p.to_str().ok_or_else(|| Error::invalid(p.display(), "is not UTF-8: a farm script cannot name it; rename it"))
}

/// One Slurm script: a job, or a job array of `tasks` tasks.
#[derive(Debug, Clone)]
pub struct SlurmJob {
    /// Slurm's `--job-name`.
    pub name: String,
    /// The comment lines under the shebang, saying what the job does.
    pub about: String,
    /// Tasks of the array (indices 0 to tasks - 1); `None` for a single job.
    pub tasks: Option<usize>,
    /// Slurm's `--output` pattern (`%A`, `%a`, `%j`); its folder is made before submission,
    /// since Slurm opens the log before the script runs.
    pub log: PathBuf,
    pub command: Invocation,
}

/// Writes `job` as the executable script `path`, its options spelled by `flags`.
pub fn write_job(path: &Path, job: &SlurmJob, flags: Flags) -> Result<()> {
    let log = absolute(&job.log)?;
    if let Some(dir) = log.parent() {
        crate::output::create_dir(dir)?;
    }
    let mut text = script_head(&job.about);
    let _ = writeln!(text, "#SBATCH --job-name={}", job.name);
    if let Some(n) = job.tasks {
        let _ = writeln!(text, "#SBATCH --array=0-{}", n.saturating_sub(1));
    }
    let _ = writeln!(text, "#SBATCH --output={}", utf8(&log)?);
    let _ = writeln!(text, "set -euo pipefail\nexec {}", job.command.shell(flags)?);
    write_executable(path, &text)
}

/// How a job waits on the one before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum After {
    /// Once it has succeeded (every task of an array).
    Ok,
    /// Once it has ended, however (one task's failure holds back none of the others).
    Any,
}

impl After {
    fn slurm(self) -> &'static str {
        match self {
            After::Ok => "afterok",
            After::Any => "afterany",
        }
    }
}

/// Writes the executable script `path` that submits `jobs` in order (a label and a script
/// each), every job after the first depending on the one before by `after`; it prints each
/// job's label and id on a line.
pub fn write_submit(path: &Path, about: &str, jobs: &[(&str, &Path)], after: After) -> Result<()> {
    let mut text = script_head(about);
    text.push_str("set -euo pipefail\nprev=\"\"\n");
    for (label, script) in jobs {
        let script = absolute(script)?;
        let _ = writeln!(
            text,
            "id=\"$(sbatch --parsable ${{prev:+--dependency={}:$prev}} {})\"\nprev=\"${{id%%;*}}\"\necho \"{label} $prev\"",
            after.slurm(),
            quote(utf8(&script)?, &script)?,
        );
    }
    write_executable(path, &text)
}

/// A bash script's first lines: the shebang, and `about` as comments.
fn script_head(about: &str) -> String {
    let mut text = String::from("#!/bin/bash\n");
    for line in about.lines() {
        let _ = writeln!(text, "# {line}");
    }
    text
}

/// Writes the script `text` as `path`, atomically, and makes it executable.
fn write_executable(path: &Path, text: &str) -> Result<()> {
    crate::output::write_atomic(path, |w| w.write_all(text.as_bytes()))?;
    #[cfg(unix)]
    std::fs::set_permissions(path, std::os::unix::fs::PermissionsExt::from_mode(0o755))
        .map_err(|e| Error::io(path, "make executable", e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn invocation(words: Vec<Word>) -> Invocation {
        Invocation { subcommand: "render".into(), words }
    }

    fn dashed(subcommand: &str, field: &str) -> String {
        format!("--{subcommand}-{}", field.replace('_', "-"))
    }

    #[test]
    fn words_are_quoted_only_where_a_shell_needs_it() {
        let i = invocation(vec![Word::Text("render".into())])
            .path(Path::new("/a b/it's.usda"))
            .flag("frames", "1001-1010x2")
            .task_index("chunk_index");
        assert_eq!(
            i.shell(dashed).unwrap(),
            "render \"/a b/it's.usda\" --render-frames 1001-1010x2 --render-chunk-index \"${SLURM_ARRAY_TASK_ID:?run as a Slurm array task}\""
        );
        assert_eq!(
            i.words(dashed, "7").unwrap(),
            ["render", "/a b/it's.usda", "--render-frames", "1001-1010x2", "--render-chunk-index", "7"]
        );
        // What a shell would expand stays as it is.
        let dollar = invocation(vec![Word::Text("$HOME`x`".into())]);
        let line = dollar.shell(dashed).unwrap();
        let echoed = std::process::Command::new("bash").arg("-c").arg(format!("printf %s {line}")).output().unwrap();
        assert_eq!(String::from_utf8_lossy(&echoed.stdout), "$HOME`x`");
        let nul = invocation(vec![Word::Text("a\0b".into())]);
        assert!(nul.shell(dashed).unwrap_err().to_string().contains("NUL"));
    }

    #[test]
    fn a_program_by_name_stays_a_name_and_by_path_becomes_absolute() {
        let i = invocation(Vec::new()).program(Path::new("povray")).program(Path::new("bin/povray"));
        let line = i.shell(dashed).unwrap();
        assert!(line.starts_with("povray /") && line.ends_with("/bin/povray"), "{line}");
    }
}
