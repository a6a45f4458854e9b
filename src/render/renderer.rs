//! The one interface over the renderers: each ([`super::mitsuba`], [`super::povray`])
//! implements [`Renderer`] (its placeholders, its scene's files, its command); [`render_scene`]
//! runs any of them to an EXR in a frame's folder, its output kept as the frame's log.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::error::{Error, Result};
use crate::render::scene::Scene;

/// A renderer windcap drives: it turns the neutral [`Scene`] into its own files and says how
/// to run itself on them.
pub trait Renderer: Send + Sync {
    /// Its name, in messages and progress.
    fn name(&self) -> &'static str;
    /// The placeholders a scene template for it must hold (`{{origin}}`, ...).
    fn placeholders(&self) -> &'static [&'static str];
    /// The program that runs it.
    fn program(&self) -> &Path;
    /// How to install it, for the message when it cannot be run.
    fn install_hint(&self) -> &'static str;
    /// Writes the scene's files into `dir`: the command that renders `dir/render.exr` there.
    fn prepare(&self, scene: &Scene, dir: &Path) -> Result<Command>;
}

/// Checks `renderer` can be run, saying how to install it when it cannot.
pub fn check_renderer(renderer: &dyn Renderer) -> Result<()> {
    let program = renderer.program();
    match Command::new(program).arg("--help").output() {
        Ok(_) => Ok(()),
        Err(_) => Err(Error::tool(
            renderer.name(),
            format!("cannot run '{}': {}", program.display(), renderer.install_hint()),
        )),
    }
}

/// Writes `renderer`'s files for `scene` into `dir` and renders `dir/render.exr`; the
/// renderer's output goes to `log`. Returns the EXR and the seconds the renderer ran.
pub fn render_scene(renderer: &dyn Renderer, scene: &Scene, dir: &Path, log: &Path) -> Result<(PathBuf, f64)> {
    let out = dir.join("render.exr");
    let mut command = renderer.prepare(scene, dir)?;
    let started = std::time::Instant::now();
    let output = command.output().map_err(|e| Error::tool(renderer.name(), format!("cannot run it: {e}")))?;
    let seconds = started.elapsed().as_secs_f64();
    let mut text = String::from_utf8_lossy(&output.stdout).into_owned();
    text.push_str(&String::from_utf8_lossy(&output.stderr));
    crate::output::write_atomic(log, |w| w.write_all(text.as_bytes()))?;
    if !output.status.success() || !out.is_file() {
        return Err(Error::tool(
            renderer.name(),
            format!("failed on {} ({}); its output is in {}", dir.display(), output.status, log.display()),
        ));
    }
    Ok((out, seconds))
}
