//! Mitsuba 3 (PyPI `mitsuba`): binary PLY meshes and an XML scene, from `scenes/mitsuba.xml`
//! or the user's template; run as `mitsuba -m VARIANT -o render.exr scene.xml` (the variant
//! always given: without it Mitsuba picks an LLVM variant whenever it finds a libLLVM);
//! float32 RGBA film.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::error::Result;
use crate::mesh::{Mesh, Model};
use crate::render::renderer::Renderer;
use crate::render::scene::{Look, Scene};
use crate::render::template::{SceneTemplate, fill, scene_path, write_text};

const MITSUBA_TEMPLATE: &str = include_str!("../../scenes/mitsuba.xml");

/// The Mitsuba 3 program, looked up on PATH.
pub const DEFAULT_PROGRAM: &str = "mitsuba";
/// Mitsuba's variant: one every build of Mitsuba 3 has.
pub const DEFAULT_VARIANT: &str = "scalar_rgb";
/// What a scene template for Mitsuba must hold.
pub const PLACEHOLDERS: &[&str] = &["{{origin}}", "{{shapes}}"];

/// Mitsuba 3: its program, its variant, and the user's template in place of windcap's.
#[derive(Debug, Clone, PartialEq)]
pub struct Mitsuba {
    pub program: PathBuf,
    pub variant: String,
    pub template: Option<SceneTemplate>,
}

impl Default for Mitsuba {
    fn default() -> Self {
        Mitsuba { program: DEFAULT_PROGRAM.into(), variant: DEFAULT_VARIANT.into(), template: None }
    }
}

impl Renderer for Mitsuba {
    fn name(&self) -> &'static str {
        "mitsuba"
    }

    fn placeholders(&self) -> &'static [&'static str] {
        PLACEHOLDERS
    }

    fn program(&self) -> &Path {
        &self.program
    }

    fn install_hint(&self) -> &'static str {
        "Mitsuba 3 is not installed: `pip install mitsuba` (PyPI) into a virtual environment and give its bin/mitsuba as the Mitsuba program, or put it on PATH"
    }

    fn prepare(&self, scene: &Scene, dir: &Path) -> Result<Command> {
        prepare(&self.program, &self.variant, self.template.as_ref(), scene, dir)
    }
}

fn v3(v: nalgebra::Vector3<f64>) -> String {
    format!("{},{},{}", v.x, v.y, v.z)
}

/// Writes the scene's files into `dir`: the command that renders `dir/render.exr`.
fn prepare(
    program: &Path,
    variant: &str,
    template: Option<&SceneTemplate>,
    scene: &Scene,
    dir: &Path,
) -> Result<Command> {
    let c = &scene.camera;
    let mut shapes = String::new();
    for (i, m) in scene.meshes.iter().enumerate() {
        let file = format!("mesh{i}.ply");
        write_mesh_ply(&dir.join(&file), m)?;
        let bsdf = mitsuba_bsdf(&m.look, m.uvs.is_some(), dir);
        let _ = writeln!(
            shapes,
            "    <shape type=\"ply\"><string name=\"filename\" value=\"{file}\"/><boolean name=\"face_normals\" value=\"true\"/>{bsdf}</shape>"
        );
    }
    let xml = fill(
        template.as_ref().map_or(MITSUBA_TEMPLATE, |t| t.text.as_str()),
        &[
            ("origin", v3(c.origin)),
            ("target", v3(c.target)),
            ("up", v3(c.up)),
            ("fov", c.fov_x_deg.to_string()),
            ("width", c.width.to_string()),
            ("height", c.height.to_string()),
            ("spp", scene.spp.to_string()),
            ("sun_direction", v3(-scene.sun_direction)),
            ("sun_irradiance", scene.sun_irradiance.to_string()),
            ("sky_radiance", scene.sky_radiance.to_string()),
            ("shapes", shapes),
        ],
    );
    write_text(&dir.join("scene.xml"), &xml)?;
    let mut cmd = Command::new(program);
    cmd.current_dir(dir).args(["-m", variant, "-o", "render.exr", "scene.xml"]);
    Ok(cmd)
}

/// A look as a Mitsuba BSDF: diffuse (its colour, or its texture, bilinear), lit from both
/// sides, inside a `mask` when an image (by nearest texel) or a value gives it an opacity;
/// Mitsuba's shadow rays pass through the cut-out too.
fn mitsuba_bsdf(look: &Look, uvs: bool, dir: &Path) -> String {
    let reflectance = match (&look.texture, uvs) {
        (Some(t), true) => format!(
            "<texture type=\"bitmap\" name=\"reflectance\"><string name=\"filename\" value=\"{}\"/></texture>",
            scene_path(dir, t)
        ),
        _ => {
            let [r, g, b] = look.colour;
            format!("<rgb name=\"reflectance\" value=\"{r},{g},{b}\"/>")
        }
    };
    let surface = format!("<bsdf type=\"twosided\"><bsdf type=\"diffuse\">{reflectance}</bsdf></bsdf>");
    match (&look.opacity, uvs) {
        (Some(o), true) => format!(
            "<bsdf type=\"mask\"><texture type=\"bitmap\" name=\"opacity\"><string name=\"filename\" value=\"{}\"/><string name=\"filter_type\" value=\"nearest\"/><boolean name=\"raw\" value=\"true\"/></texture>{surface}</bsdf>",
            scene_path(dir, o)
        ),
        _ if look.constant_opacity < 1.0 => {
            format!("<bsdf type=\"mask\"><float name=\"opacity\" value=\"{}\"/>{surface}</bsdf>", look.constant_opacity)
        }
        _ => surface,
    }
}

fn write_mesh_ply(path: &Path, m: &crate::render::scene::SceneMesh) -> Result<()> {
    let mesh = Mesh {
        name: m.name.clone(),
        points: m.points.clone(),
        face_vertex_counts: vec![3; m.triangles.len()],
        face_vertex_indices: m.triangles.iter().flatten().copied().collect(),
        // Mitsuba's bitmap has v down the image; USD's t runs up.
        uvs: m.uvs.as_ref().map(|uv| uv.iter().map(|&[s, t]| [s, 1.0 - t]).collect()),
        ..Mesh::default()
    };
    crate::mesh::ply::write_ply(path, &Model { meshes: vec![mesh] }, true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::scene::{command_args, test_frame};

    #[test]
    fn the_scene_names_each_mesh_its_look_and_the_camera_and_the_plys_hold_the_points() {
        let (t, m) = (test_frame(), Mitsuba { variant: "scalar_spectral".into(), ..Mitsuba::default() });
        let (frame, scene) = (&t.frame, &t.scene);
        let cmd = m.prepare(scene, frame).unwrap();
        assert_eq!(command_args(&cmd), ["-m", "scalar_spectral", "-o", "render.exr", "scene.xml"]);
        assert_eq!(cmd.get_current_dir(), Some(frame.as_path()));
        let xml = std::fs::read_to_string(frame.join("scene.xml")).unwrap();
        assert_eq!(xml.matches("{{").count(), 1, "only the comment's {{name}} is left");
        for filled in [
            r#"<lookat origin="0,1,5" target="0,1,0" up="0,1,0"/>"#,
            r#"<float name="fov" value="30"/>"#,
            r#"<integer name="width" value="64"/>"#,
            r#"<integer name="sample_count" value="16"/>"#,
            // The sun's light travels away from it.
            r#"<vector name="direction" value="-0,-0.6,-0.8"/>"#,
        ] {
            assert!(xml.contains(filled), "{filled}");
        }
        let card = concat!(
            r#"<shape type="ply"><string name="filename" value="mesh0.ply"/><boolean name="face_normals" value="true"/>"#,
            r#"<bsdf type="mask"><texture type="bitmap" name="opacity"><string name="filename" value="../looks/leaf_alpha.png"/>"#,
            r#"<string name="filter_type" value="nearest"/><boolean name="raw" value="true"/></texture>"#,
            r#"<bsdf type="twosided"><bsdf type="diffuse"><texture type="bitmap" name="reflectance">"#,
            r#"<string name="filename" value="../looks/leaf.png"/></texture></bsdf></bsdf></bsdf></shape>"#
        );
        let plain = concat!(
            r#"<shape type="ply"><string name="filename" value="mesh1.ply"/><boolean name="face_normals" value="true"/>"#,
            r#"<bsdf type="mask"><float name="opacity" value="0.25"/><bsdf type="twosided"><bsdf type="diffuse">"#,
            r#"<rgb name="reflectance" value="0.1,0.5,0.2"/></bsdf></bsdf></bsdf></shape>"#
        );
        assert!(xml.contains(card), "{xml}");
        assert!(xml.contains(plain), "{xml}");
        let card = crate::mesh::ply::read_ply(&frame.join("mesh0.ply")).unwrap();
        let mesh = &card.meshes[0];
        assert_eq!(mesh.points, scene.meshes[0].points);
        assert_eq!(mesh.face_vertex_indices, [0, 1, 2]);
        // Mitsuba's images run down, USD's t up.
        assert_eq!(mesh.uvs.as_deref(), Some(&[[0.0, 1.0], [1.0, 1.0], [0.0, 0.25]][..]));
        let plain = crate::mesh::ply::read_ply(&frame.join("mesh1.ply")).unwrap();
        assert_eq!(plain.meshes[0].uvs, None);
    }

    #[test]
    fn a_users_template_is_filled_in_place_of_windcaps() {
        let t = test_frame();
        let template =
            SceneTemplate { path: "mine.xml".into(), text: "<scene>{{origin}}|{{spp}}</scene>\n{{shapes}}".into() };
        let m = Mitsuba { template: Some(template), ..Mitsuba::default() };
        m.prepare(&t.scene, &t.frame).unwrap();
        let xml = std::fs::read_to_string(t.frame.join("scene.xml")).unwrap();
        assert!(xml.starts_with("<scene>0,1,5|16</scene>\n    <shape type=\"ply\">"), "{xml}");
        assert_eq!(xml.matches("<shape").count(), 2);
    }
}
