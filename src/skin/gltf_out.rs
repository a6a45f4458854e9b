//! glTF 2.0 out, as one `.glb`: the meshes (polygons fanned into triangles, UVs as `(u, 1 - t)`,
//! glTF's v running down the image), their materials as metallic-roughness (textures, normal
//! maps, alpha mode and sides; images embedded in the binary chunk), and, when given a
//! skin, the skeleton as a node hierarchy with its inverse bind matrices, `JOINTS_0` and
//! `WEIGHTS_0` on every vertex (the strongest four influences), and the clip as an animation of
//! every joint's rotation and translation.

use gltf::json::accessor::{FLOAT, UNSIGNED_INT, UNSIGNED_SHORT};
use gltf::json::buffer::{ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER};
use gltf::json::texture::{LINEAR, LINEAR_MIPMAP_LINEAR, REPEAT};
use std::path::Path;

use nalgebra::Matrix4;
use serde_json::{Value, json};

use crate::error::{Error, Result};
use crate::mesh::{AlphaMode, Model, OpacityTexture};
use crate::model::{Skeleton, Transform};
use crate::skin::weights::Weights;

/// What makes a glTF export skinned: the skeleton, in the meshes' space, and each mesh's
/// weights.
pub struct GltfSkin<'a> {
    pub skeleton: &'a Skeleton,
    pub weights: &'a [Weights],
}

/// The binary chunk and the JSON arrays that describe it.
#[derive(Default)]
struct Builder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Builder {
    /// Appends `bytes` as a buffer view, 4-byte aligned: its index.
    fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let mut view = json!({ "buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len() });
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.bin.extend_from_slice(bytes);
        self.views.push(view);
        self.views.len() - 1
    }

    /// Appends `bytes` as a buffer view and an accessor over it.
    fn add(&mut self, bytes: &[u8], target: Option<u32>, accessor: Value) -> usize {
        self.view(bytes, target);
        let mut a = accessor;
        a["bufferView"] = json!(self.views.len() - 1);
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    fn floats(&mut self, values: &[f32], kind: &str, count: usize, target: Option<u32>, bounds: bool) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut a = json!({ "componentType": FLOAT, "count": count, "type": kind });
        if bounds {
            let width = values.len() / count.max(1);
            let (mut lo, mut hi) = (vec![f32::INFINITY; width], vec![f32::NEG_INFINITY; width]);
            for c in values.chunks_exact(width.max(1)) {
                for k in 0..width {
                    lo[k] = lo[k].min(c[k]);
                    hi[k] = hi[k].max(c[k]);
                }
            }
            a["min"] = json!(lo);
            a["max"] = json!(hi);
        }
        self.add(&bytes, target, a)
    }
}

fn trs_json(t: &Transform) -> (Vec<f64>, Vec<f64>) {
    let q = t.rotation.quaternion();
    (vec![t.translation.x, t.translation.y, t.translation.z], vec![q.i, q.j, q.k, q.w])
}

/// The images of a GLB, embedded in its binary chunk, each written once.
#[derive(Default)]
struct Images {
    images: Vec<Value>,
    textures: Vec<Value>,
    /// Each image's key (its file or name) and its texture's index.
    seen: Vec<(String, usize)>,
}

impl Images {
    /// The texture index of the image known as `key`, its bytes (PNG or JPEG) made by `bytes`
    /// and embedded on first use only.
    fn add(
        &mut self,
        b: &mut Builder,
        key: String,
        name: &str,
        bytes: impl FnOnce() -> Result<Vec<u8>>,
    ) -> Result<usize> {
        if let Some((_, t)) = self.seen.iter().find(|(k, _)| *k == key) {
            return Ok(*t);
        }
        let bytes = bytes()?;
        let view = b.view(&bytes, None);
        let mime = if bytes.starts_with(&[0xff, 0xd8]) { "image/jpeg" } else { "image/png" };
        self.images.push(json!({ "name": name, "bufferView": view, "mimeType": mime }));
        self.textures.push(json!({ "source": self.images.len() - 1, "sampler": 0 }));
        self.seen.push((key, self.textures.len() - 1));
        Ok(self.textures.len() - 1)
    }

    /// The texture index of `image`, embedded as it is.
    fn add_image(&mut self, b: &mut Builder, image: &crate::mesh::Image) -> Result<usize> {
        let name = image.file_name();
        let stem = name.rsplit_once('.').map_or(name.as_str(), |(s, _)| s);
        self.add(b, format!("{image:?}"), stem, || Ok(image.bytes()?.into_owned()))
    }

    /// The base-colour texture of `mt`: its own image, or, where the opacity comes from a
    /// texture of its own (MTL's `map_d`), the colour with that opacity as its alpha, as glTF
    /// holds opacity only in the base colour's alpha.
    fn base_color(&mut self, b: &mut Builder, mt: &crate::mesh::Material) -> Result<Option<usize>> {
        let own = match &mt.opacity_texture {
            Some(OpacityTexture::Own(o)) if mt.alpha_mode != AlphaMode::Opaque => Some(o),
            _ => None,
        };
        let Some(opacity) = own else {
            return mt.base_color_texture.as_ref().map(|image| self.add_image(b, image)).transpose();
        };
        let key = format!("{:?}+{opacity:?}", mt.base_color_texture);
        let name = format!("{}_opacity", crate::mesh::images::file_stem(&mt.name));
        self.add(b, key, &name, || combined(mt.base_color_texture.as_ref(), opacity)).map(Some)
    }
}

/// The colour image `colour` (white where there is none) with the opacity map `opacity` as its
/// alpha, as a PNG.
fn combined(colour: Option<&crate::mesh::Image>, opacity: &crate::mesh::Image) -> Result<Vec<u8>> {
    let alpha = opacity.decode()?;
    let mut rgba = match colour {
        Some(image) => image.decode()?.to_rgba8(),
        None => image::RgbaImage::from_pixel(alpha.width(), alpha.height(), image::Rgba([255; 4])),
    };
    let alpha = image::imageops::resize(
        &crate::mesh::images::opacity_channel(&alpha),
        rgba.width(),
        rgba.height(),
        image::imageops::FilterType::Triangle,
    );
    for (p, a) in rgba.pixels_mut().zip(alpha.pixels()) {
        p.0[3] = a.0[0];
    }
    crate::mesh::images::png_bytes(&rgba.into(), format!("{opacity:?} combined with its colour"))
}

/// Writes `model` as `path`, skinned and animated when `skin` is given; its images embedded.
pub fn write_glb(path: &Path, model: &Model, skin: Option<&GltfSkin>) -> Result<()> {
    let mut b = Builder::default();
    let mut images = Images::default();
    let mut meshes = Vec::new();
    let mut materials = Vec::new();
    let mut nodes: Vec<Value> = Vec::new();
    let mut scene_nodes = Vec::new();
    for (i, m) in model.meshes.iter().enumerate() {
        let triangles: Vec<u32> = m.triangles().into_iter().flatten().collect();
        let n = m.points.len();
        let flat: Vec<f32> = m.points.iter().flatten().copied().collect();
        let mut attributes = json!({ "POSITION": b.floats(&flat, "VEC3", n, Some(ARRAY_BUFFER), true) });
        if let Some(normals) = &m.normals {
            let flat: Vec<f32> = normals.iter().flatten().copied().collect();
            attributes["NORMAL"] = json!(b.floats(&flat, "VEC3", n, Some(ARRAY_BUFFER), false));
        }
        if let Some(uvs) = &m.uvs {
            let flat: Vec<f32> = uvs.iter().flat_map(|[u, v]| [*u, 1.0 - *v]).collect();
            attributes["TEXCOORD_0"] = json!(b.floats(&flat, "VEC2", n, Some(ARRAY_BUFFER), false));
        }
        if let Some(s) = skin {
            let w = &s.weights[i];
            let k = w.element_size;
            let (mut joints, mut weights) = (Vec::with_capacity(8 * n), Vec::with_capacity(16 * n));
            for v in 0..n {
                let mut pairs: Vec<(u32, f32)> =
                    (0..k).map(|s| (w.joint_indices[v * k + s], w.joint_weights[v * k + s])).collect();
                pairs.sort_by(|a, b| b.1.total_cmp(&a.1));
                pairs.resize(4, (0, 0.0));
                pairs.truncate(4);
                let total: f32 = pairs.iter().map(|p| p.1).sum();
                for (j, wt) in pairs {
                    joints.extend((j as u16).to_le_bytes());
                    weights.extend((if total > 0.0 { wt / total } else { 0.0 }).to_le_bytes());
                }
            }
            attributes["JOINTS_0"] = json!(b.add(
                &joints,
                Some(ARRAY_BUFFER),
                json!({ "componentType": UNSIGNED_SHORT, "count": n, "type": "VEC4" })
            ));
            attributes["WEIGHTS_0"] = json!(b.add(
                &weights,
                Some(ARRAY_BUFFER),
                json!({ "componentType": FLOAT, "count": n, "type": "VEC4" })
            ));
        }
        let index_bytes: Vec<u8> = triangles.iter().flat_map(|v| v.to_le_bytes()).collect();
        let indices = b.add(
            &index_bytes,
            Some(ELEMENT_ARRAY_BUFFER),
            json!({ "componentType": UNSIGNED_INT, "count": triangles.len(), "type": "SCALAR" }),
        );
        let mut primitive = json!({ "attributes": attributes, "indices": indices, "mode": 4 });
        if let Some(mt) = &m.material {
            let c = mt.base_color;
            let mut material = json!({
                "name": mt.name,
                "pbrMetallicRoughness": { "baseColorFactor": [c[0], c[1], c[2], mt.opacity], "metallicFactor": 0.0, "roughnessFactor": 0.8 },
                "doubleSided": mt.double_sided,
            });
            if let Some(t) = images.base_color(&mut b, mt)? {
                material["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": t });
            }
            if let Some(image) = &mt.normal_texture {
                material["normalTexture"] = json!({ "index": images.add_image(&mut b, image)? });
            }
            match mt.alpha_mode {
                AlphaMode::Opaque => {}
                AlphaMode::Mask { cutoff } => {
                    material["alphaMode"] = json!("MASK");
                    material["alphaCutoff"] = json!(cutoff);
                }
                AlphaMode::Blend => material["alphaMode"] = json!("BLEND"),
            }
            materials.push(material);
            primitive["material"] = json!(materials.len() - 1);
        }
        meshes.push(json!({ "name": m.name, "primitives": [primitive] }));
        let mut node = json!({ "name": m.name, "mesh": meshes.len() - 1 });
        if skin.is_some() {
            node["skin"] = json!(0);
        }
        nodes.push(node);
        scene_nodes.push(nodes.len() - 1);
    }
    let mut root = json!({
        "asset": { "version": "2.0", "generator": "windcap" },
        "scene": 0,
        "meshes": meshes,
    });
    if !materials.is_empty() {
        root["materials"] = json!(materials);
    }
    if !images.images.is_empty() {
        root["images"] = json!(images.images);
        root["textures"] = json!(images.textures);
        // Linear filtering with mipmaps, repeating: what DCCs and engines assume.
        root["samplers"] =
            json!([{ "magFilter": LINEAR, "minFilter": LINEAR_MIPMAP_LINEAR, "wrapS": REPEAT, "wrapT": REPEAT }]);
    }
    if let Some(s) = skin {
        let sk = s.skeleton;
        let first = nodes.len();
        // A node holding the skeleton, then one node per joint, parents first.
        let joint_node = |j: usize| first + 1 + j;
        let children = |parent: Option<usize>| -> Vec<usize> {
            sk.joints.iter().enumerate().filter(|(_, e)| e.parent == parent).map(|(j, _)| joint_node(j)).collect()
        };
        nodes.push(json!({
            "name": "skeleton",
            "children": children(None),
        }));
        scene_nodes.push(first);
        for (j, joint) in sk.joints.iter().enumerate() {
            let name = &joint.name;
            let (t, r) = trs_json(&sk.rest_transforms[j]);
            let mut node = json!({ "name": name.rsplit('/').next().unwrap_or(name), "translation": t, "rotation": r });
            let c = children(Some(j));
            if !c.is_empty() {
                node["children"] = json!(c);
            }
            nodes.push(node);
        }
        let inverse_binds: Vec<f32> = sk
            .bind_transforms
            .iter()
            .flat_map(|t| {
                let m = t.matrix().try_inverse().unwrap_or_else(Matrix4::identity);
                m.as_slice().iter().map(|&v| v as f32).collect::<Vec<_>>()
            })
            .collect();
        let ibm = b.floats(&inverse_binds, "MAT4", sk.joints.len(), None, false);
        root["skins"] = json!([{ "inverseBindMatrices": ibm, "skeleton": first, "joints": (0..sk.joints.len()).map(joint_node).collect::<Vec<_>>() }]);
        // A loop's cycle closes on its first pose one frame after its last, so that players,
        // which repeat an animation over its duration, play every frame step, the seam's too.
        let keys: Vec<&Vec<Transform>> = match sk.cycle {
            Some(_) => sk.local.iter().chain(sk.local.first()).collect(),
            None => sk.local.iter().collect(),
        };
        let times: Vec<f32> = (0..keys.len()).map(|f| (f as f64 / sk.fps) as f32).collect();
        let input = b.floats(&times, "SCALAR", times.len(), None, true);
        let (mut samplers, mut channels) = (Vec::new(), Vec::new());
        for j in 0..sk.joints.len() {
            let translations: Vec<f32> =
                keys.iter().flat_map(|f| trs_json(&f[j]).0.into_iter().map(|v| v as f32)).collect();
            let rotations: Vec<f32> =
                keys.iter().flat_map(|f| trs_json(&f[j]).1.into_iter().map(|v| v as f32)).collect();
            for (path_name, values, kind) in [("translation", translations, "VEC3"), ("rotation", rotations, "VEC4")] {
                let output = b.floats(&values, kind, times.len(), None, false);
                samplers.push(json!({ "input": input, "output": output, "interpolation": "LINEAR" }));
                channels.push(
                    json!({ "sampler": samplers.len() - 1, "target": { "node": joint_node(j), "path": path_name } }),
                );
            }
        }
        root["animations"] = json!([{ "name": "wind", "samplers": samplers, "channels": channels }]);
    }
    root["nodes"] = json!(nodes);
    root["scenes"] = json!([{ "nodes": scene_nodes }]);
    while !b.bin.len().is_multiple_of(4) {
        b.bin.push(0);
    }
    root["buffers"] = json!([{ "byteLength": b.bin.len() }]);
    root["bufferViews"] = json!(b.views);
    root["accessors"] = json!(b.accessors);
    let mut text =
        serde_json::to_vec(&root).map_err(|e| Error::invalid(path.display(), format!("cannot encode glTF: {e}")))?;
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    let total = 12 + 8 + text.len() + 8 + b.bin.len();
    let total32 = u32::try_from(total)
        .map_err(|_| Error::invalid(path.display(), "the model is over 4 GiB, more than a GLB holds"))?;
    crate::output::write_atomic(path, |w| {
        w.write_all(b"glTF")?;
        w.write_all(&2u32.to_le_bytes())?;
        w.write_all(&total32.to_le_bytes())?;
        w.write_all(&(text.len() as u32).to_le_bytes())?;
        w.write_all(b"JSON")?;
        w.write_all(&text)?;
        w.write_all(&(b.bin.len() as u32).to_le_bytes())?;
        w.write_all(b"BIN\0")?;
        w.write_all(&b.bin)
    })
}
