//! The renderer backends, one interface over the neutral [`Scene`]: each writes its files into
//! a frame's folder and runs its renderer to an EXR there.
//!
//! - Mitsuba 3 (PyPI `mitsuba`): binary PLY meshes and an XML scene, from `scenes/mitsuba.xml`;
//!   run as `mitsuba -m VARIANT -o render.exr scene.xml` (the variant always given: without it
//!   Mitsuba picks an LLVM variant whenever it finds a libLLVM); float32 RGBA film.
//! - POV-Ray 3.7 (Debian `povray`): `mesh2` includes and a scene from `scenes/povray.pov`; run
//!   headless (`-D -V`) with `+FE +UA` for an EXR with alpha. POV-Ray is left-handed: every Z
//!   (points, camera, sun) is negated on the way in, which mirrors nothing in the image.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::error::{Error, Result};
use crate::mesh::{Mesh, Model};
use crate::render::scene::{Look, Scene};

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

/// Which renderer a template is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RendererKind {
    Mitsuba,
    PovRay,
}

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

const MITSUBA_TEMPLATE: &str = include_str!("../../scenes/mitsuba.xml");
const POVRAY_TEMPLATE: &str = include_str!("../../scenes/povray.pov");

fn fill(template: &str, pairs: &[(&str, String)]) -> String {
    let mut out = template.to_string();
    for (key, value) in pairs {
        out = out.replace(&format!("{{{{{key}}}}}"), value);
    }
    out
}

fn v3(v: nalgebra::Vector3<f64>) -> String {
    format!("{},{},{}", v.x, v.y, v.z)
}

impl Renderer {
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
        let c = &scene.camera;
        let out = dir.join("render.exr");
        let mut command = match self {
            Renderer::Mitsuba { program, variant, template } => {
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
                cmd
            }
            Renderer::PovRay { program, template } => {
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
                cmd.current_dir(dir).args([
                    "-D".to_string(),
                    "-V".to_string(),
                    "+Iscene.pov".to_string(),
                    "+Orender.exr".to_string(),
                    "+FE".to_string(),
                    "+UA".to_string(),
                    format!("+W{}", c.width),
                    format!("+H{}", c.height),
                    format!("+A0.0 +R{depth}"),
                ]);
                cmd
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

fn write_text(path: &Path, text: &str) -> Result<()> {
    crate::output::write_atomic(path, |w| w.write_all(text.as_bytes()))
}

/// `path` as the renderer's scene in `dir` names it: relative, with `/` between folders.
fn scene_path(dir: &Path, path: &Path) -> String {
    let rel = crate::output::relative_path(dir, path);
    rel.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/").replace('"', "")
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
