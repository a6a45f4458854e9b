//! Stage 6's input: plant meshes read into one model ([`crate::model::mesh`]), from Wavefront OBJ with MTL
//! ([`obj`]), glTF 2.0 (`.gltf` and `.glb`, [`gltf`]), PLY ([`ply`]) and USD (`.usda`, `.usdc`,
//! `.usdz`, [`usd`]). [`read_mesh`] picks the
//! importer by the file's extension. Every importer checks what it reads (indices in range,
//! counts the file can hold, finite points, paths inside the asset's folder) and reports a
//! problem as an error naming the file.

pub mod gltf;
mod gltf_attributes;
pub mod gltf_out;
pub mod images;
pub mod obj;
pub mod ply;
pub mod usd;

use std::path::Path;

use crate::error::{Error, Result};
pub use crate::model::mesh::{AlphaMode, Image, Material, Mesh, Model, OpacityTexture};

/// Reads the plant mesh at `path`, by its extension.
pub fn read_mesh(path: &Path) -> Result<Model> {
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    match ext.as_str() {
        "obj" => obj::read_obj(path),
        "gltf" | "glb" => gltf::read_gltf(path),
        "ply" => ply::read_ply(path),
        "usd" | "usda" | "usdc" | "usdz" => usd::read_usd(path),
        _ => Err(Error::not_supported(
            path.display(),
            format!(
                "unknown mesh format '.{ext}': windcap reads .obj, .gltf, .glb, .ply, .usd, .usda, .usdc and .usdz"
            ),
        )),
    }
}
