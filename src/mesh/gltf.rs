//! glTF 2.0 in, `.gltf` with its buffers or `.glb`, through the `gltf` crate: every triangle
//! primitive of the default scene's meshes, its node transforms composed into scene space.
//!
//! windcap loads the buffers itself rather than through the crate's importer, so that a buffer
//! or image URI may only name a file inside the asset's own folder (no `..`, no absolute path,
//! no scheme but `data:`), and every accessor is checked to lie inside its buffer before it is
//! read. glTF's texture v runs down the image, USD's t up: UVs are stored as `(u, 1 - v)`.
//! Images the asset embeds (GLB buffer views, data URIs) are kept as bytes, to be written out
//! as files beside whatever windcap writes.

use std::path::{Component, Path, PathBuf};

use base64::Engine as _;
use gltf::buffer::Source;
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

use crate::error::{Error, Result};
use crate::model::mesh::{AlphaMode, Image, Material, Mesh, Model, OpacityTexture, guarded};

/// `uri` as a path inside `folder`, refusing anything that could leave it.
pub fn resolve_inside(folder: &Path, uri: &str, file: &Path) -> Result<PathBuf> {
    let decoded = percent_decode(uri);
    let rel = Path::new(&decoded);
    let escapes = decoded.contains("://")
        || decoded.contains('\\')
        || rel.components().any(|c| !matches!(c, Component::Normal(_) | Component::CurDir));
    if escapes || decoded.is_empty() {
        return Err(Error::invalid(
            file.display(),
            format!("the URI '{uri}' leaves the asset's folder (only relative paths inside it are read)"),
        ));
    }
    Ok(folder.join(rel))
}

fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = (bytes[i] == b'%' && i + 2 < bytes.len())
            .then(|| std::str::from_utf8(&bytes[i + 1..i + 3]).ok().and_then(|h| u8::from_str_radix(h, 16).ok()))
            .flatten();
        if let Some(v) = hex {
            out.push(v);
            i += 3;
            continue;
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn load_buffers(document: &gltf::Gltf, path: &Path) -> Result<Vec<Vec<u8>>> {
    let folder = path.parent().unwrap_or(Path::new("."));
    document
        .buffers()
        .map(|b| {
            let data = match b.source() {
                Source::Bin => document.blob.clone().ok_or_else(|| {
                    Error::invalid(path.display(), "a buffer refers to the GLB chunk, which is missing")
                })?,
                Source::Uri(uri) if uri.starts_with("data:") => {
                    let (_, payload) = uri
                        .split_once(";base64,")
                        .ok_or_else(|| Error::invalid(path.display(), "a data URI buffer is not base64"))?;
                    base64::engine::general_purpose::STANDARD
                        .decode(payload)
                        .map_err(|e| Error::invalid(path.display(), format!("a data URI buffer: {e}")))?
                }
                Source::Uri(uri) => {
                    let file = resolve_inside(folder, uri, path)?;
                    std::fs::read(&file).map_err(|e| Error::io(&file, "read", e))?
                }
            };
            if data.len() < b.length() {
                return Err(Error::invalid(
                    path.display(),
                    format!("buffer {} holds {} bytes but declares {}", b.index(), data.len(), b.length()),
                ));
            }
            Ok(data)
        })
        .collect()
}

/// Checks that `accessor`'s elements lie inside its view and the view inside its buffer.
fn check_accessor(a: &gltf::Accessor, buffers: &[Vec<u8>], path: &Path) -> Result<()> {
    let bad = |what: String| Error::invalid(path.display(), format!("accessor {}: {what}", a.index()));
    let Some(view) = a.view() else { return Err(bad("sparse or view-less accessors are not supported".into())) };
    let buffer = &buffers[view.buffer().index()];
    let view_end = view.offset().checked_add(view.length()).ok_or_else(|| bad("view too long".into()))?;
    if view_end > buffer.len() {
        return Err(bad(format!("its view ends at byte {view_end}, past its buffer's {}", buffer.len())));
    }
    let size = a.size();
    let stride = view.stride().unwrap_or(size);
    if a.count() > 0 {
        let end = (a.count() - 1)
            .checked_mul(stride)
            .and_then(|x| x.checked_add(a.offset()))
            .and_then(|x| x.checked_add(size))
            .ok_or_else(|| bad("too many elements".into()))?;
        if end > view.length() {
            return Err(bad(format!("{} elements need {end} bytes of a {}-byte view", a.count(), view.length())));
        }
    }
    Ok(())
}

/// The image of `texture`: a file inside the asset's folder, or the bytes of an image the asset
/// embeds (a buffer view of the GLB, a data URI), to be written out beside the output.
fn image_of(texture: &gltf::Texture, buffers: &[Vec<u8>], folder: &Path, path: &Path) -> Result<Image> {
    let image = texture.source();
    let extension = |mime: &str| if mime.contains("jpeg") { "jpg" } else { "png" };
    let name = |mime: &str| {
        let stem = image.name().map(make_file_stem).unwrap_or_else(|| format!("image{}", image.index()));
        format!("{stem}.{}", extension(mime))
    };
    let embedded = |name: String, bytes: Vec<u8>| Image::Embedded { name, bytes: bytes.into() };
    Ok(match image.source() {
        gltf::image::Source::Uri { uri, mime_type } if uri.starts_with("data:") => {
            let (head, payload) = uri.split_once(";base64,").ok_or_else(|| {
                Error::invalid(path.display(), format!("image {}: a data URI that is not base64", image.index()))
            })?;
            let bytes = base64::engine::general_purpose::STANDARD
                .decode(payload)
                .map_err(|e| Error::invalid(path.display(), format!("image {}: {e}", image.index())))?;
            embedded(name(mime_type.unwrap_or(head)), bytes)
        }
        gltf::image::Source::Uri { uri, .. } => Image::File(resolve_inside(folder, uri, path)?),
        gltf::image::Source::View { view, mime_type } => {
            let buffer = &buffers[view.buffer().index()];
            let bytes = view
                .offset()
                .checked_add(view.length())
                .and_then(|end| buffer.get(view.offset()..end))
                .ok_or_else(|| {
                    Error::invalid(path.display(), format!("image {}: its view runs past its buffer", image.index()))
                })?;
            embedded(name(mime_type), bytes.to_vec())
        }
    })
}

/// `name` as a file name's stem ([`crate::mesh::images::file_stem`]), `image` when empty.
fn make_file_stem(name: &str) -> String {
    let stem = crate::mesh::images::file_stem(name);
    if stem.is_empty() { "image".into() } else { stem }
}

/// Reads a `.gltf` or `.glb` file.
pub fn read_gltf(path: &Path) -> Result<Model> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, "read", e))?;
    guarded(path, || read_gltf_bytes(&bytes, path))
}

/// A primitive's material as the model holds it, its images read from `buffers` or beside the
/// file.
fn read_material(material: &gltf::Material, buffers: &[Vec<u8>], folder: &Path, path: &Path) -> Result<Material> {
    let pbr = material.pbr_metallic_roughness();
    let [r, g, b, a] = pbr.base_color_factor();
    let texture = pbr.base_color_texture().map(|t| image_of(&t.texture(), buffers, folder, path)).transpose()?;
    let normal_texture =
        material.normal_texture().map(|t| image_of(&t.texture(), buffers, folder, path)).transpose()?;
    Ok(Material {
        name: material.name().map_or_else(|| format!("material{}", material.index().unwrap_or(0)), str::to_string),
        // glTF's opacity is the base-colour factor's alpha times its texture's.
        opacity_texture: texture.as_ref().map(|_| OpacityTexture::BaseColorAlpha),
        base_color: [r, g, b],
        base_color_texture: texture,
        opacity: a,
        alpha_mode: match material.alpha_mode() {
            gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
            gltf::material::AlphaMode::Mask => AlphaMode::Mask { cutoff: material.alpha_cutoff().unwrap_or(0.5) },
            gltf::material::AlphaMode::Blend => AlphaMode::Blend,
        },
        double_sided: material.double_sided(),
        normal_texture,
    })
}

fn read_gltf_bytes(bytes: &[u8], path: &Path) -> Result<Model> {
    let document = gltf::Gltf::from_slice(bytes)
        .map_err(|e| Error::invalid(path.display(), format!("not a valid glTF file: {e}")))?;
    let buffers = load_buffers(&document, path)?;
    let folder = path.parent().unwrap_or(Path::new("."));
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next())
        .ok_or_else(|| Error::invalid(path.display(), "the file has no scene"))?;
    let mut model = Model::default();
    // Depth first in document order: children are pushed last first, each with its parent's
    // world transform and the first mesh of the nearest node above it that has one.
    let mut stack: Vec<(gltf::Node, Matrix4<f32>, Option<usize>)> =
        scene.nodes().map(|n| (n, Matrix4::identity(), None)).collect();
    stack.reverse();
    let mut visited = 0usize;
    while let Some((node, parent, above)) = stack.pop() {
        visited += 1;
        if visited > 1_000_000 {
            return Err(Error::invalid(path.display(), "the node hierarchy does not end (a cycle?)"));
        }
        let local = Matrix4::from(node.transform().matrix());
        let world = parent * local;
        let first = model.meshes.len();
        let own = node.mesh().is_some_and(|m| {
            m.primitives()
                .any(|p| p.mode() == gltf::mesh::Mode::Triangles && p.get(&gltf::Semantic::Positions).is_some())
        });
        let children: Vec<gltf::Node> = node.children().collect();
        for child in children.into_iter().rev() {
            stack.push((child, world, if own { Some(first) } else { above }));
        }
        let Some(mesh) = node.mesh() else { continue };
        let normal_matrix: Matrix3<f32> =
            world.fixed_view::<3, 3>(0, 0).try_inverse().map_or(Matrix3::identity(), |m| m.transpose());
        for (k, primitive) in mesh.primitives().enumerate() {
            if primitive.mode() != gltf::mesh::Mode::Triangles {
                continue;
            }
            for (_, a) in primitive.attributes() {
                check_accessor(&a, &buffers, path)?;
            }
            if let Some(a) = primitive.indices() {
                check_accessor(&a, &buffers, path)?;
            }
            let reader = primitive.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
            let Some(positions) = reader.read_positions() else { continue };
            let points: Vec<[f32; 3]> = positions
                .map(|p| {
                    let q = world * Vector4::new(p[0], p[1], p[2], 1.0);
                    [q.x, q.y, q.z]
                })
                .collect();
            let normals = reader.read_normals().map(|n| {
                n.map(|v| {
                    let m = normal_matrix * Vector3::new(v[0], v[1], v[2]);
                    let m = m.try_normalize(0.0).unwrap_or(m);
                    [m.x, m.y, m.z]
                })
                .collect::<Vec<_>>()
            });
            let material = primitive.material();
            let pbr = material.pbr_metallic_roughness();
            // The UV set the base-colour texture reads (TEXCOORD_n), else the first.
            let uv_set = pbr.base_color_texture().map_or(0, |t| t.tex_coord());
            let uvs =
                reader.read_tex_coords(uv_set).map(|t| t.into_f32().map(|[u, v]| [u, 1.0 - v]).collect::<Vec<_>>());
            let indices: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..points.len() as u32).collect(),
            };
            let material = read_material(&material, &buffers, folder, path)?;
            let name = match (node.name(), mesh.name()) {
                (_, Some(m)) if mesh.primitives().len() == 1 => m.to_string(),
                (_, Some(m)) => format!("{m}_{k}"),
                (Some(n), None) => format!("{n}_{k}"),
                (None, None) => format!("mesh{}_{k}", mesh.index()),
            };
            model.meshes.push(Mesh {
                name,
                face_vertex_counts: vec![3; indices.len() / 3],
                face_vertex_indices: indices[..indices.len() / 3 * 3].to_vec(),
                points,
                normals,
                uvs,
                rigid_pieces: None,
                parent: above,
                material: Some(material),
            });
        }
    }
    model.validate(path)?;
    Ok(model)
}
