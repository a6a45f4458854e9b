//! What every renderer's scene is made with: the user's template in place of windcap's (checked
//! for the placeholders the renderer fills), `{{key}}` filling, and the paths and text files a
//! renderer writes into a frame's folder.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The user's scene template for a renderer, in place of windcap's.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneTemplate {
    pub path: PathBuf,
    pub text: String,
}

impl SceneTemplate {
    /// Reads the template at `path`, refusing one without every placeholder of `needed` (the
    /// renderer's, [`crate::render::renderer::Renderer::placeholders`]).
    pub fn read(path: &Path, needed: &[&str]) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, "read", e))?;
        if let Some(missing) = needed.iter().find(|k| !text.contains(**k)) {
            return Err(Error::invalid(path.display(), format!("the template has no {missing} placeholder")));
        }
        Ok(Self { path: path.to_path_buf(), text })
    }
}

/// `template` with each `{{key}}` replaced by its value.
pub fn fill(template: &str, pairs: &[(&str, String)]) -> String {
    let mut out = template.to_string();
    for (key, value) in pairs {
        out = out.replace(&format!("{{{{{key}}}}}"), value);
    }
    out
}

/// Writes `text` as `path`, atomically.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    crate::output::write_atomic(path, |w| w.write_all(text.as_bytes()))
}

/// `path` as the renderer's scene in `dir` names it: relative, with `/` between folders (as it
/// is where either cannot be resolved).
pub fn scene_path(dir: &Path, path: &Path) -> String {
    let rel = crate::output::relative_path(dir, path);
    let text = match rel.is_absolute() {
        true => rel.to_string_lossy().into_owned(),
        false => rel.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/"),
    };
    text.replace('"', "")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fill_replaces_every_placeholder_and_leaves_others() {
        let text = fill("a {{x}} b {{y}} {{x}} {{z}}", &[("x", "1".into()), ("y", "two".into())]);
        assert_eq!(text, "a 1 b two 1 {{z}}");
    }

    #[test]
    fn a_template_without_a_placeholder_is_refused_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("scene.pov");
        std::fs::write(&path, "camera { location {{origin}} }").unwrap();
        let e = SceneTemplate::read(&path, &["{{origin}}", "{{meshes}}"]).unwrap_err();
        assert!(e.to_string().contains("the template has no {{meshes}} placeholder"), "{e}");
        let t = SceneTemplate::read(&path, &["{{origin}}"]).unwrap();
        assert_eq!(t.text, "camera { location {{origin}} }");
    }

    #[test]
    fn scene_paths_are_relative_with_forward_slashes() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("frames/0001");
        std::fs::create_dir_all(dir.join("tex")).unwrap();
        std::fs::create_dir_all(root.path().join("looks")).unwrap();
        for file in [dir.join("tex/bark.png"), root.path().join("looks/leaf.png")] {
            std::fs::write(file, b"").unwrap();
        }
        assert_eq!(scene_path(&dir, &dir.join("tex/bark.png")), "tex/bark.png");
        assert_eq!(scene_path(&dir, &root.path().join("looks/leaf.png")), "../../looks/leaf.png");
        assert_eq!(scene_path(&dir, Path::new("/no/such/leaf.png")), "/no/such/leaf.png");
    }
}
