//! The renderers, one interface over the neutral [`Scene`]: each writes its files into a
//! frame's folder ([`super::mitsuba`], [`super::povray`], one file each) and this runs it to an
//! EXR there, its output kept as the frame's log.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::error::{Error, Result};
use crate::render::scene::Scene;

/// Which renderer, and how to run it.
#[derive(Debug, Clone, PartialEq)]
pub enum Renderer {
    Mitsuba { program: PathBuf, variant: String, template: Option<SceneTemplate> },
    PovRay { program: PathBuf, template: Option<SceneTemplate> },
}

/// The user's scene template for a renderer, in place of windcap's.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneTemplate {
    pub path: PathBuf,
    pub text: String,
}

/// Which renderer (a template is for, a manifest names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RendererKind {
    Mitsuba,
    #[serde(rename = "povray")]
    PovRay,
}

/// The Mitsuba 3 program, looked up on PATH.
pub const MITSUBA_PROGRAM: &str = "mitsuba";
/// Mitsuba's variant: one every build of Mitsuba 3 has.
pub const MITSUBA_VARIANT: &str = "scalar_rgb";
/// The POV-Ray program, looked up on PATH.
pub const POVRAY_PROGRAM: &str = "povray";

impl SceneTemplate {
    /// Reads the template at `path` for `kind`, refusing one without the placeholders windcap
    /// fills (the camera's origin and the meshes).
    pub fn read(path: &Path, kind: RendererKind) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, "read", e))?;
        let needed: &[&str] = match kind {
            RendererKind::Mitsuba => &["{{origin}}", "{{shapes}}"],
            RendererKind::PovRay => &["{{origin}}", "{{meshes}}"],
        };
        if let Some(missing) = needed.iter().find(|k| !text.contains(**k)) {
            return Err(Error::invalid(path.display(), format!("the template has no {missing} placeholder")));
        }
        Ok(Self { path: path.to_path_buf(), text })
    }
}

/// `template` with each `{{key}}` replaced by its value.
pub(crate) fn fill(template: &str, pairs: &[(&str, String)]) -> String {
    let mut out = template.to_string();
    for (key, value) in pairs {
        out = out.replace(&format!("{{{{{key}}}}}"), value);
    }
    out
}

impl Default for Renderer {
    fn default() -> Self {
        Renderer::default_for(RendererKind::PovRay)
    }
}

impl Renderer {
    /// The renderer `kind` by its default program (and variant), with windcap's template.
    pub fn default_for(kind: RendererKind) -> Self {
        match kind {
            RendererKind::Mitsuba => {
                Renderer::Mitsuba { program: MITSUBA_PROGRAM.into(), variant: MITSUBA_VARIANT.into(), template: None }
            }
            RendererKind::PovRay => Renderer::PovRay { program: POVRAY_PROGRAM.into(), template: None },
        }
    }

    /// Which renderer this is.
    pub fn kind(&self) -> RendererKind {
        match self {
            Renderer::Mitsuba { .. } => RendererKind::Mitsuba,
            Renderer::PovRay { .. } => RendererKind::PovRay,
        }
    }

    /// The renderer's name as the command line gives it.
    pub fn name(&self) -> &'static str {
        match self {
            Renderer::Mitsuba { .. } => "mitsuba",
            Renderer::PovRay { .. } => "povray",
        }
    }

    /// Checks the renderer can be run, saying how to install it when it cannot.
    pub fn check(&self) -> Result<()> {
        let (program, how) = match self {
            Renderer::Mitsuba { program, .. } => (
                program,
                "Mitsuba 3 is not installed: `pip install mitsuba` (PyPI) into a virtual environment and give its bin/mitsuba as the Mitsuba program, or put it on PATH",
            ),
            Renderer::PovRay { program, .. } => {
                (program, "POV-Ray is not installed: `apt-get install povray` (Debian), or give the POV-Ray program")
            }
        };
        match Command::new(program).arg("--help").output() {
            Ok(_) => Ok(()),
            Err(_) => Err(Error::tool(self.name(), format!("cannot run '{}': {how}", program.display()))),
        }
    }

    /// Writes the renderer's files for `scene` into `dir` and renders `dir/render.exr`; the
    /// renderer's output goes to `log`. Returns the EXR and the seconds the renderer ran.
    pub fn render(&self, scene: &Scene, dir: &Path, log: &Path) -> Result<(PathBuf, f64)> {
        let out = dir.join("render.exr");
        let mut command = match self {
            Renderer::Mitsuba { program, variant, template } => {
                crate::render::mitsuba::prepare(program, variant, template.as_ref(), scene, dir)?
            }
            Renderer::PovRay { program, template } => {
                crate::render::povray::prepare(program, template.as_ref(), scene, dir)?
            }
        };
        let started = std::time::Instant::now();
        let output = command.output().map_err(|e| Error::tool(self.name(), format!("cannot run it: {e}")))?;
        let seconds = started.elapsed().as_secs_f64();
        let mut text = String::from_utf8_lossy(&output.stdout).into_owned();
        text.push_str(&String::from_utf8_lossy(&output.stderr));
        crate::output::write_atomic(log, |w| w.write_all(text.as_bytes()))?;
        if !output.status.success() || !out.is_file() {
            return Err(Error::tool(
                self.name(),
                format!("failed on {} ({}); its output is in {}", dir.display(), output.status, log.display()),
            ));
        }
        Ok((out, seconds))
    }
}

pub(crate) fn write_text(path: &Path, text: &str) -> Result<()> {
    crate::output::write_atomic(path, |w| w.write_all(text.as_bytes()))
}

/// `path` as the renderer's scene in `dir` names it: relative, with `/` between folders.
pub(crate) fn scene_path(dir: &Path, path: &Path) -> String {
    let rel = crate::output::relative_path(dir, path);
    rel.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/").replace('"', "")
}
