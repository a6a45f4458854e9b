//! Wavefront OBJ with MTL: read through the `tobj` crate (each group or object a mesh, corners
//! re-indexed so that positions, UVs and normals share one index), and written for the
//! synthetic target plants.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Error, Result};
use crate::model::mesh::{AlphaMode, Image, Material, Mesh, Model, OpacityTexture, guarded};

/// The file of an MTL map statement's rest: its options (`-bm 1.0`, `-clamp on`) dropped.
fn mtl_file(rest: &str) -> &str {
    match rest.trim_start().starts_with('-') {
        true => rest.split_whitespace().last().unwrap_or(rest),
        false => rest.trim(),
    }
}

/// Reads an OBJ file and the MTL files it names.
pub fn read_obj(path: &Path) -> Result<Model> {
    let options = tobj::LoadOptions { single_index: true, triangulate: false, ignore_points: true, ignore_lines: true };
    let (models, materials) = guarded(path, || {
        tobj::load_obj(path, &options)
            .map_err(|e| Error::invalid(path.display(), format!("not a readable OBJ file: {e}")))
    })?;
    // A missing or broken MTL leaves the meshes without materials rather than failing.
    let materials = materials.unwrap_or_default();
    let folder = path.parent().unwrap_or(Path::new("."));
    let mut model = Model::default();
    for m in models {
        let g = m.mesh;
        if g.positions.len() % 3 != 0 || g.normals.len() % 3 != 0 || g.texcoords.len() % 2 != 0 {
            return Err(Error::invalid(path.display(), format!("mesh '{}': ragged attribute arrays", m.name)));
        }
        let points: Vec<[f32; 3]> = g.positions.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
        let n = points.len();
        let face_vertex_counts = if g.face_arities.is_empty() { vec![3; g.indices.len() / 3] } else { g.face_arities };
        let normals = (!g.normals.is_empty()).then(|| g.normals.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect());
        // OBJ's v runs up the texture; USD's st does too.
        let uvs = (!g.texcoords.is_empty()).then(|| g.texcoords.chunks_exact(2).map(|p| [p[0], p[1]]).collect());
        let material = g.material_id.and_then(|i| materials.get(i)).map(|mt| {
            let image = |t: &String| Image::File(folder.join(mtl_file(t)));
            // A map_d naming the colour texture is its alpha.
            let opacity_texture = mt.dissolve_texture.as_ref().map(|t| match mt.diffuse_texture.as_ref() {
                Some(d) if mtl_file(d) == mtl_file(t) => OpacityTexture::BaseColorAlpha,
                _ => OpacityTexture::Own(image(t)),
            });
            let opacity = mt.dissolve.unwrap_or(1.0);
            Material {
                name: mt.name.clone(),
                base_color: mt.diffuse.unwrap_or([0.8; 3]),
                base_color_texture: mt.diffuse_texture.as_ref().map(image),
                // MTL has no cutoff: an opacity map cuts out at one half, as game engines read
                // `map_d`; a `d` below 1 alone blends.
                alpha_mode: AlphaMode::from_cutoff(opacity_texture.as_ref().map(|_| 0.5), opacity < 1.0),
                opacity,
                opacity_texture,
                // MTL says nothing of sides; OBJ meshes are drawn from both, as DCCs draw them.
                double_sided: true,
                // `norm` (the PBR extension), else `map_Bump`, which Blender writes for a normal map.
                normal_texture: mt.unknown_param.get("norm").or(mt.normal_texture.as_ref()).map(image),
            }
        });
        let mesh = Mesh {
            name: m.name,
            points,
            face_vertex_counts,
            face_vertex_indices: g.indices,
            normals,
            uvs,
            material,
            rigid_pieces: None,
            parent: None,
        };
        if n > 0 {
            model.meshes.push(mesh);
        }
    }
    model.validate(path)?;
    Ok(model)
}

/// Writes `model` as `path` (OBJ) and `path` with `.mtl` beside it for its materials.
///
/// Texture files are named relative to the OBJ's folder; an embedded image is left out (place
/// the model's images first, [`crate::mesh::images::place_images`]).
pub fn write_obj(path: &Path, model: &Model) -> Result<()> {
    let folder = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let file = |image: &Image| image.path().map(|p| crate::output::relative_path(folder, p).display().to_string());
    let mtl_path = path.with_extension("mtl");
    let mtl_name = mtl_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut obj = format!("# windcap\nmtllib {mtl_name}\n");
    let mut mtl = String::from("# windcap\n");
    let mut seen = std::collections::BTreeSet::new();
    // OBJ numbers positions, UVs and normals separately, from 1, across the whole file.
    let (mut base_v, mut base_t, mut base_n) = (1usize, 1usize, 1usize);
    for m in &model.meshes {
        let _ = writeln!(obj, "o {}", m.name);
        for p in &m.points {
            let _ = writeln!(obj, "v {} {} {}", p[0], p[1], p[2]);
        }
        for t in m.uvs.iter().flatten() {
            let _ = writeln!(obj, "vt {} {}", t[0], t[1]);
        }
        for n in m.normals.iter().flatten() {
            let _ = writeln!(obj, "vn {} {} {}", n[0], n[1], n[2]);
        }
        if let Some(mt) = &m.material {
            let _ = writeln!(obj, "usemtl {}", mt.name);
            if seen.insert(mt.name.clone()) {
                let c = mt.base_color;
                let _ = writeln!(mtl, "newmtl {}\nKd {} {} {}", mt.name, c[0], c[1], c[2]);
                if let Some(t) = mt.base_color_texture.as_ref().and_then(file) {
                    let _ = writeln!(mtl, "map_Kd {t}");
                }
                if let Some(t) = mt.normal_texture.as_ref().and_then(file) {
                    let _ = writeln!(mtl, "map_Bump {t}");
                }
                if mt.opacity < 1.0 {
                    let _ = writeln!(mtl, "d {}", mt.opacity);
                }
                let opacity_map = match &mt.opacity_texture {
                    Some(OpacityTexture::Own(t)) => Some(t),
                    Some(OpacityTexture::BaseColorAlpha) => mt.base_color_texture.as_ref(),
                    None => None,
                };
                if let Some(t) = opacity_map.and_then(file) {
                    let _ = writeln!(mtl, "map_d {t}");
                }
            }
        }
        let corner = |i: u32| {
            let (v, t, n) = (base_v + i as usize, base_t + i as usize, base_n + i as usize);
            match (m.uvs.is_some(), m.normals.is_some()) {
                (true, true) => format!("{v}/{t}/{n}"),
                (true, false) => format!("{v}/{t}"),
                (false, true) => format!("{v}//{n}"),
                (false, false) => format!("{v}"),
            }
        };
        let mut at = 0;
        for &c in &m.face_vertex_counts {
            let face: Vec<String> = m.face_vertex_indices[at..at + c as usize].iter().map(|&i| corner(i)).collect();
            let _ = writeln!(obj, "f {}", face.join(" "));
            at += c as usize;
        }
        base_v += m.points.len();
        base_t += m.uvs.as_ref().map_or(0, Vec::len);
        base_n += m.normals.as_ref().map_or(0, Vec::len);
    }
    crate::output::write_atomic(&mtl_path, |w| w.write_all(mtl.as_bytes()))?;
    crate::output::write_atomic(path, |w| w.write_all(obj.as_bytes()))
}
