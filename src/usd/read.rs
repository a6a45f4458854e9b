//! Reading USD, in one place: a stage opened (through the `openusd` crate, composition
//! included) with errors naming the file, a prim's world transform, the UsdPreviewSurface bound
//! to a prim, and attribute values. The mesh importer, the render reader and scatter's plant
//! reader all read through it. It depends on nothing of windcap's but the error type.

use std::path::Path;

use nalgebra::Matrix4;
use openusd::schemas::geom::{Mesh as UsdMesh, Xform, Xformable};
use openusd::schemas::skel::SkelRoot;
use openusd::sdf::Value;
use openusd::usd::{Prim, Stage, TimeCode};

use crate::error::{Error, Result};
use crate::usd::tokens::{
    DIFFUSE_COLOR, INFO_ID, INPUTS_FILE, INPUTS_ST, INPUTS_VARNAME, MATERIAL_BINDING, NORMAL_INPUT, OPACITY,
    OPACITY_THRESHOLD, OUTPUTS_A, PREVIEW_SURFACE,
};

/// An error about the USD file at `path`.
pub fn bad(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::invalid(path.display(), what)
}

/// Opens the USD file at `path` as a composed stage, with an error naming the file.
pub fn open_stage(path: &Path) -> Result<Stage> {
    let name = path.to_str().ok_or_else(|| bad(path, "the path is not UTF-8"))?;
    if !path.is_file() {
        return Err(Error::io(path, "read", std::io::Error::from(std::io::ErrorKind::NotFound)));
    }
    Stage::open(name).map_err(|e| bad(path, format!("not a readable USD stage: {e}")))
}

/// The stage's first time code and its number of frames: a whole first code, an end not
/// before it, fewer than ten million frames; an error naming `path` otherwise.
pub fn frame_range(stage: &Stage, path: &Path) -> Result<(i64, usize)> {
    let (start, end) = (stage.start_time_code(), stage.end_time_code());
    if !(end >= start && end - start < 1e7 && start.fract() == 0.0) {
        return Err(bad(path, format!("the stage's time codes run from {start} to {end}")));
    }
    Ok((start as i64, (end - start) as usize + 1))
}

/// The matrix (column vectors) of a USD `matrix4d` (row vectors).
pub fn matrix(m: &openusd::gf::Matrix4d) -> Matrix4<f64> {
    Matrix4::from_row_slice(&m.0).transpose()
}

/// The value of the attribute at `path` (`/prim.name`) of `stage` at the default time.
pub fn value(stage: &Stage, path: &str, file: &Path) -> Result<Option<Value>> {
    stage.attribute(path).get::<Value>().map_err(|e| bad(file, format!("{path}: {e}")))
}

/// A prim's local-to-parent matrix (column vectors), and whether it resets the stack.
fn local(stage: &Stage, prim: &str, file: &Path) -> Result<(Matrix4<f64>, bool)> {
    let wrap = |e: anyhow::Error| bad(file, format!("{prim}: {e}"));
    // The xformable types a plant's meshes sit under; any other prim adds no transform.
    fn stack(x: &impl Xformable) -> anyhow::Result<(Matrix4<f64>, bool)> {
        let m = x.local_to_parent_transform(TimeCode::EARLIEST)?;
        Ok((matrix(&m), x.resets_xform_stack()?))
    }
    if let Some(x) = Xform::get(stage, prim).map_err(wrap)? {
        return stack(&x).map_err(wrap);
    }
    if let Some(x) = UsdMesh::get(stage, prim).map_err(wrap)? {
        return stack(&x).map_err(wrap);
    }
    if let Some(x) = SkelRoot::get(stage, prim).map_err(wrap)? {
        return stack(&x).map_err(wrap);
    }
    Ok((Matrix4::identity(), false))
}

/// The world matrix of `prim`: its and its ancestors' transforms (at the default time, else the
/// earliest sample).
pub fn world_transform(stage: &Stage, prim: &str, file: &Path) -> Result<Matrix4<f64>> {
    let mut m = Matrix4::identity();
    let mut at = prim.to_string();
    loop {
        let (l, resets) = local(stage, &at, file)?;
        m = l * m;
        if resets {
            break;
        }
        match at.rfind('/') {
            Some(0) | None => break,
            Some(i) => at.truncate(i),
        }
    }
    Ok(m)
}

/// A UsdPreviewSurface material as USD holds it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PreviewMaterial {
    /// The material prim's name.
    pub name: String,
    /// `inputs:diffuseColor`, when authored.
    pub diffuse_color: Option<[f32; 3]>,
    /// The `inputs:file` of a texture connected to the diffuse colour.
    pub diffuse_texture: Option<AuthoredAsset>,
    /// `inputs:opacity`, when authored as a value.
    pub opacity: Option<f32>,
    /// The texture connected to the opacity, and whether through its alpha (`outputs:a`)
    /// rather than a colour channel.
    pub opacity_texture: Option<(AuthoredAsset, bool)>,
    /// `inputs:opacityThreshold`, when authored.
    pub opacity_threshold: Option<f32>,
    /// The `inputs:file` of a texture connected to the normal.
    pub normal_texture: Option<AuthoredAsset>,
    /// The primvar the diffuse texture is looked up by (its `UsdPrimvarReader_float2`'s
    /// `inputs:varname`), when it says.
    pub uv_set: Option<String>,
}

/// An asset path as authored, and the folder of the layer that authored it, which a relative
/// path is anchored to (a referenced plant's textures sit beside the plant, not the patch).
#[derive(Debug, Clone, PartialEq)]
pub struct AuthoredAsset {
    pub authored: String,
    pub layer_folder: Option<std::path::PathBuf>,
}

/// Whether an authored target or connection names a prim (and perhaps a property) in USD's
/// own spelling: absolute, each name an identifier (namespaced by `:` for a property). A
/// damaged file can hold "paths" that swallowed lines of data, and composing such a prim can
/// take minutes; windcap follows only paths that could be a prim's.
pub fn well_formed(path: &openusd::sdf::Path) -> bool {
    let text = path.as_str();
    let identifier = |name: &str| {
        let mut chars = name.chars();
        chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
    };
    let Some(rest) = text.strip_prefix('/') else { return false };
    let (prims, property) = match rest.split_once('.') {
        Some((prims, property)) => (prims, Some(property)),
        None => (rest, None),
    };
    text.len() <= 1024 && prims.split('/').all(identifier) && property.is_none_or(|p| p.split(':').all(identifier))
}

/// The UsdPreviewSurface material bound to `prim`, if any.
pub fn bound_material(stage: &Stage, prim: &Prim) -> Option<PreviewMaterial> {
    let targets = prim.relationship(MATERIAL_BINDING).targets().ok()?;
    let material = targets.first().filter(|m| well_formed(m))?;
    let name = material.as_str().rsplit('/').next().unwrap_or("material").to_string();
    let token = |p: &Prim, attr: &str| match p.attribute(attr).get::<Value>() {
        Ok(Some(Value::Token(t))) => Some(t.as_str().to_string()),
        _ => None,
    };
    let mut out = PreviewMaterial { name, ..PreviewMaterial::default() };
    let file_of = |source: &openusd::sdf::Path| {
        let attribute = stage.prim(source.prim_path()).attribute(INPUTS_FILE);
        let Ok(Some(Value::AssetPath(a))) = attribute.get::<Value>() else { return None };
        let layer_folder = attribute.property_stack().ok().and_then(|stack| {
            let (layer, _) = stack.into_iter().next()?;
            Some(std::path::Path::new(&layer).parent()?.to_path_buf())
        });
        Some(AuthoredAsset { authored: a.authored_path.clone(), layer_folder })
    };
    for shader in stage.prim(material.clone()).children().unwrap_or_default() {
        if token(&shader, INFO_ID).as_deref() != Some(PREVIEW_SURFACE) {
            continue;
        }
        let colour = shader.attribute(DIFFUSE_COLOR);
        if let Ok(Some(c)) = colour.get::<[f32; 3]>() {
            out.diffuse_color = Some(c);
        }
        for source in colour.connections().unwrap_or_default().into_iter().filter(well_formed) {
            out.diffuse_texture = file_of(&source).or(out.diffuse_texture);
            // The texture's st from a primvar reader: the UV set it names.
            let st = stage.prim(source.prim_path()).attribute(INPUTS_ST);
            for reader in st.connections().unwrap_or_default().into_iter().filter(well_formed) {
                out.uv_set = match stage.prim(reader.prim_path()).attribute(INPUTS_VARNAME).get::<Value>() {
                    Ok(Some(Value::String(v))) => Some(v),
                    Ok(Some(Value::Token(t))) => Some(t.as_str().to_string()),
                    _ => out.uv_set,
                };
            }
        }
        let opacity = shader.attribute(OPACITY);
        if let Ok(Some(v)) = opacity.get::<f32>() {
            out.opacity = Some(v);
        }
        for source in opacity.connections().unwrap_or_default().into_iter().filter(well_formed) {
            let through_alpha = source.as_str().ends_with(&format!(".{OUTPUTS_A}"));
            out.opacity_texture = file_of(&source).map(|f| (f, through_alpha)).or(out.opacity_texture);
        }
        if let Ok(Some(v)) = shader.attribute(OPACITY_THRESHOLD).get::<f32>() {
            out.opacity_threshold = Some(v);
        }
        for source in shader.attribute(NORMAL_INPUT).connections().unwrap_or_default().into_iter().filter(well_formed) {
            out.normal_texture = file_of(&source).or(out.normal_texture);
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::well_formed;
    use openusd::sdf::Path;

    #[test]
    fn only_paths_in_usds_spelling_are_well_formed() {
        for good in ["/Shrub", "/Shrub/Looks/leaf", "/Shrub/Looks/leaf/Surface.outputs:surface", "/_a1/b_2.x"] {
            assert!(well_formed(&Path::from(good)), "{good}");
        }
        let swallowed = "/Shrub/Looks/l [(0, 0, -0.012), (-0.0084, 0, -0.0084)]\n        oks/bark/ST.outputs:result";
        for bad in ["Shrub/Looks", "/", "/Shrub//Looks", "/1leaf", "/Shrub.outputs:", swallowed] {
            assert!(!well_formed(&Path::from(bad)), "{bad}");
        }
        assert!(!well_formed(&Path::from(format!("/{}", "a".repeat(2000)).as_str())));
    }
}
