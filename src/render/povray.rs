//! POV-Ray 3.7 (Debian `povray`): `mesh2` includes and a scene from `scenes/povray.pov` or the
//! user's template; run headless (`-D -V`) on one work thread (`+WT1`) with `+FE +UA` for an
//! EXR with alpha. POV-Ray is left-handed: every Z (points, camera, sun) is negated on the way
//! in, which mirrors nothing in the image.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::error::Result;
use crate::render::renderer::Renderer;
use crate::render::scene::Scene;
use crate::render::template::{SceneTemplate, fill, scene_path, write_text};

const POVRAY_TEMPLATE: &str = include_str!("../../scenes/povray.pov");

/// The POV-Ray program, looked up on PATH.
pub const DEFAULT_PROGRAM: &str = "povray";
/// What a scene template for POV-Ray must hold.
pub const PLACEHOLDERS: &[&str] = &["{{origin}}", "{{meshes}}"];

/// POV-Ray: its program, and the user's template in place of windcap's.
#[derive(Debug, Clone, PartialEq)]
pub struct PovRay {
    pub program: PathBuf,
    pub template: Option<SceneTemplate>,
}

impl Default for PovRay {
    fn default() -> Self {
        PovRay { program: DEFAULT_PROGRAM.into(), template: None }
    }
}

impl Renderer for PovRay {
    fn name(&self) -> &'static str {
        "povray"
    }

    fn placeholders(&self) -> &'static [&'static str] {
        PLACEHOLDERS
    }

    fn program(&self) -> &Path {
        &self.program
    }

    fn install_hint(&self) -> &'static str {
        "POV-Ray is not installed: `apt-get install povray` (Debian), or give the POV-Ray program"
    }

    fn prepare(&self, scene: &Scene, dir: &Path) -> Result<Command> {
        prepare(&self.program, self.template.as_ref(), scene, dir)
    }
}

/// Writes the scene's files into `dir`: the command that renders `dir/render.exr`.
fn prepare(program: &Path, template: Option<&SceneTemplate>, scene: &Scene, dir: &Path) -> Result<Command> {
    let c = &scene.camera;
    let flip = |v: nalgebra::Vector3<f64>| format!("<{},{},{}>", v.x, v.y, -v.z);
    let mut includes = String::new();
    for (i, m) in scene.meshes.iter().enumerate() {
        let file = format!("mesh{i}.inc");
        write_text(&dir.join(&file), &mesh2(m, dir))?;
        let _ = writeln!(includes, "#include \"{file}\"");
    }
    let pov = fill(
        template.as_ref().map_or(POVRAY_TEMPLATE, |t| t.text.as_str()),
        &[
            ("origin", flip(c.origin)),
            ("target", flip(c.target)),
            ("up", flip(c.up)),
            ("fov", c.fov_x_deg.to_string()),
            ("aspect", (c.width as f64 / c.height as f64).to_string()),
            ("sun", flip(scene.sun_direction * 100.0 + c.target)),
            ("sun_irradiance", scene.sun_irradiance.to_string()),
            ("sky_radiance", scene.sky_radiance.to_string()),
            ("meshes", includes),
        ],
    );
    write_text(&dir.join("scene.pov"), &pov)?;
    // POV-Ray's anti-aliasing stands in for samples per pixel: depth sqrt(spp).
    let depth = (scene.spp as f64).sqrt().ceil().clamp(1.0, 9.0) as usize;
    let mut cmd = Command::new(program);
    // One work thread: with several, a shadow ray that grazes an edge can land either side of
    // it depending on which thread's shadow cache saw what (one pixel of a 96x72 frame differed
    // between two runs of the same scene), and the same inputs must give the same bytes.
    // `--jobs N` renders N frames at once instead.
    cmd.current_dir(dir).args([
        "-D".to_string(),
        "-V".to_string(),
        "+WT1".to_string(),
        "+Iscene.pov".to_string(),
        "+Orender.exr".to_string(),
        "+FE".to_string(),
        "+UA".to_string(),
        format!("+W{}", c.width),
        format!("+H{}", c.height),
        format!("+A0.0 +R{depth}"),
    ]);
    Ok(cmd)
}

/// A mesh as POV-Ray's `mesh2`, Z negated: its points, UVs (POV-Ray's `uv_mapping` has v up
/// the image, as USD's t) and triangles, and its look: the colour or the texture (sRGB), the
/// RGBA image whose alpha POV-Ray takes as transparency for a cut-out, looked up by nearest
/// texel; `double_illuminate` for a two-sided material.
fn mesh2(m: &crate::render::scene::SceneMesh, dir: &Path) -> String {
    let mut s = String::from("mesh2 {\n  vertex_vectors {\n    ");
    let _ = write!(s, "{}", m.points.len());
    for p in &m.points {
        let _ = write!(s, ",\n    <{},{},{}>", p[0], p[1], -p[2]);
    }
    s.push_str("\n  }\n");
    if let Some(uvs) = &m.uvs {
        let _ = write!(s, "  uv_vectors {{\n    {}", uvs.len());
        for [u, v] in uvs {
            let _ = write!(s, ",\n    <{u},{v}>");
        }
        s.push_str("\n  }\n");
    }
    let _ = write!(s, "  face_indices {{\n    {}", m.triangles.len());
    for t in &m.triangles {
        let _ = write!(s, ",\n    <{},{},{}>", t[0], t[1], t[2]);
    }
    let look = &m.look;
    let image = match m.uvs.is_some() {
        true => look.rgba.as_ref().or(look.texture.as_ref()),
        false => None,
    };
    let pigment = match image {
        Some(image) => format!("uv_mapping image_map {{ png \"{}\" gamma srgb }}", scene_path(dir, image)),
        None => {
            let [r, g, b] = look.colour;
            let transmit = if m.uvs.is_none() || look.opacity.is_none() { 1.0 - look.constant_opacity } else { 0.0 };
            format!("rgbt <{r},{g},{b},{transmit}>")
        }
    };
    let sides = if look.double_sided { "\n  double_illuminate" } else { "" };
    let _ = write!(s, "\n  }}\n  texture {{ pigment {{ {pigment} }} finish {{ windcap_finish }} }}{sides}\n}}\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::scene::{command_args, test_frame};

    #[test]
    fn the_scene_includes_each_mesh_in_povrays_left_handed_space_with_its_look() {
        let t = test_frame();
        let frame = &t.frame;
        let cmd = PovRay::default().prepare(&t.scene, frame).unwrap();
        let args = command_args(&cmd);
        // 16 samples a pixel: anti-aliasing depth 4.
        assert_eq!(
            args,
            ["-D", "-V", "+WT1", "+Iscene.pov", "+Orender.exr", "+FE", "+UA", "+W64", "+H48", "+A0.0 +R4"]
        );
        let pov = std::fs::read_to_string(frame.join("scene.pov")).unwrap();
        assert_eq!(pov.matches("{{").count(), 1, "only the comment's {{name}} is left");
        for filled in ["<0,1,-5>", "#include \"mesh0.inc\"\n#include \"mesh1.inc\"", "30", "1.3333333333333333"] {
            assert!(pov.contains(filled), "{filled}");
        }
        assert_eq!(
            std::fs::read_to_string(frame.join("mesh0.inc")).unwrap(),
            "mesh2 {\n  vertex_vectors {\n    3,\n    <0,0,-1>,\n    <1,0,-1>,\n    <0,2,0.5>\n  }\n  \
             uv_vectors {\n    3,\n    <0,0>,\n    <1,0>,\n    <0,0.75>\n  }\n  face_indices {\n    1,\n    <0,1,2>\n  }\n  \
             texture { pigment { uv_mapping image_map { png \"../looks/leaf_rgba.png\" gamma srgb } } finish { windcap_finish } }\n  \
             double_illuminate\n}\n"
        );
        let plain = std::fs::read_to_string(frame.join("mesh1.inc")).unwrap();
        assert!(
            plain.ends_with("texture { pigment { rgbt <0.1,0.5,0.2,0.75> } finish { windcap_finish } }\n}\n"),
            "{plain}"
        );
        assert!(!plain.contains("uv_vectors"));
    }
}
