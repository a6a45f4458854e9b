//! glTF 2.0 out, as one `.glb`, beside the glTF reader: the meshes (polygons fanned into
//! triangles, UVs as `(u, 1 - t)`, glTF's v running down the image), their materials as
//! metallic-roughness (textures, normal maps, alpha mode and sides; images embedded in the
//! binary chunk), and, when given a skin, the skeleton as a node hierarchy with its inverse bind
//! matrices, `JOINTS_0` and `WEIGHTS_0` on every vertex (the USD's influences in its order, or where
//! it has more than four the strongest four by its own rule,
//! [`crate::model::weights::keep_strongest`]; an unused slot joint 0 at weight 0), and the clip as an animation of every joint's rotation and translation. The document is
//! `gltf::json`'s typed [`Root`], the container `gltf::binary::Glb`; rotations are unit
//! quaternions to `f32` precision, every component within [-1, 1].

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

use gltf::json::accessor::{ComponentType, GenericComponentType, Type};
use gltf::json::animation::{Channel, Interpolation, Property, Sampler, Target};
use gltf::json::buffer::{Target as BufferTarget, View};
use gltf::json::material::{
    AlphaCutoff, AlphaMode as GltfAlphaMode, NormalTexture, PbrBaseColorFactor, StrengthFactor,
};
use gltf::json::mesh::{Mode, Primitive, Semantic};
use gltf::json::scene::UnitQuaternion;
use gltf::json::texture::{Info, MagFilter, MinFilter, WrappingMode};
use gltf::json::validation::{Checked::Valid, USize64};
use gltf::json::{Accessor, Animation, Buffer, Index, Node, Root, Scene, Skin};
use nalgebra::Matrix4;

use crate::error::{Error, Result};
use crate::mesh::gltf_attributes::{float_bounds, influences, trs, vertex_tangents};
use crate::mesh::{AlphaMode, Model, OpacityTexture};
use crate::model::weights::Weights;
use crate::model::{Skeleton, Transform};

/// What makes a glTF export skinned: the skeleton, in the meshes' space, and each mesh's
/// weights.
pub struct GltfSkin<'a> {
    pub skeleton: &'a Skeleton,
    pub weights: &'a [Weights],
}

/// The document and its binary chunk.
#[derive(Default)]
struct Builder {
    root: Root,
    bin: Vec<u8>,
    /// Each embedded image's key (its file or name) and its texture.
    seen: Vec<(String, Index<gltf::json::Texture>)>,
}

impl Builder {
    /// Appends `bytes` as a buffer view, 4-byte aligned.
    fn view(&mut self, bytes: &[u8], target: Option<BufferTarget>) -> Index<View> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let view = View {
            buffer: Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(self.bin.len())),
            byte_stride: None,
            name: None,
            target: target.map(Valid),
            extensions: None,
            extras: Default::default(),
        };
        self.bin.extend_from_slice(bytes);
        self.root.push(view)
    }

    /// Appends `bytes` as a buffer view and an accessor of `count` elements over it, with
    /// `bounds` as its `min` and `max` where given.
    fn accessor(
        &mut self,
        bytes: &[u8],
        target: Option<BufferTarget>,
        component: ComponentType,
        kind: Type,
        count: usize,
        bounds: Option<(Vec<f32>, Vec<f32>)>,
    ) -> Index<Accessor> {
        let view = self.view(bytes, target);
        let (min, max) = bounds.map_or((None, None), |(lo, hi)| (Some(lo.into()), Some(hi.into())));
        self.root.push(Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Valid(GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(kind),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    /// `values`, `width` floats an element, as an accessor; with their bounds when `bounded`.
    fn floats(
        &mut self,
        values: &[f32],
        kind: Type,
        width: usize,
        target: Option<BufferTarget>,
        bounded: bool,
    ) -> Index<Accessor> {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let count = values.len() / width;
        let bounds = bounded.then(|| float_bounds(values, width));
        self.accessor(&bytes, target, ComponentType::F32, kind, count, bounds)
    }

    /// The texture of the image known as `key`, its bytes (PNG or JPEG) made by `bytes` and
    /// embedded on first use only.
    fn texture(
        &mut self,
        key: String,
        name: &str,
        bytes: impl FnOnce() -> Result<Vec<u8>>,
    ) -> Result<Index<gltf::json::Texture>> {
        if let Some((_, t)) = self.seen.iter().find(|(k, _)| *k == key) {
            return Ok(*t);
        }
        let bytes = bytes()?;
        let view = self.view(&bytes, None);
        let mime = if bytes.starts_with(&[0xff, 0xd8]) { "image/jpeg" } else { "image/png" };
        let image = self.root.push(gltf::json::Image {
            buffer_view: Some(view),
            mime_type: Some(gltf::json::image::MimeType(mime.into())),
            name: Some(name.into()),
            uri: None,
            extensions: None,
            extras: Default::default(),
        });
        if self.root.samplers.is_empty() {
            // Linear filtering with mipmaps, repeating: what DCCs and engines assume.
            self.root.push(gltf::json::texture::Sampler {
                mag_filter: Some(Valid(MagFilter::Linear)),
                min_filter: Some(Valid(MinFilter::LinearMipmapLinear)),
                wrap_s: Valid(WrappingMode::Repeat),
                wrap_t: Valid(WrappingMode::Repeat),
                ..Default::default()
            });
        }
        let texture = self.root.push(gltf::json::Texture {
            name: None,
            sampler: Some(Index::new(0)),
            source: image,
            extensions: None,
            extras: Default::default(),
        });
        self.seen.push((key, texture));
        Ok(texture)
    }

    /// The texture of `image`, embedded as it is.
    fn image_texture(&mut self, image: &crate::mesh::Image) -> Result<Index<gltf::json::Texture>> {
        let name = image.file_name();
        let stem = name.rsplit_once('.').map_or(name.as_str(), |(s, _)| s);
        self.texture(format!("{image:?}"), stem, || Ok(image.bytes()?.into_owned()))
    }

    /// The base-colour texture of `mt`: its own image, or, where the opacity comes from a
    /// texture of its own (MTL's `map_d`), the colour with that opacity as its alpha, as glTF
    /// holds opacity only in the base colour's alpha.
    fn base_color(&mut self, mt: &crate::mesh::Material) -> Result<Option<Index<gltf::json::Texture>>> {
        let own = match &mt.opacity_texture {
            Some(OpacityTexture::Own(o)) if mt.alpha_mode != AlphaMode::Opaque => Some(o),
            _ => None,
        };
        let Some(opacity) = own else {
            return mt.base_color_texture.as_ref().map(|image| self.image_texture(image)).transpose();
        };
        let key = format!("{:?}+{opacity:?}", mt.base_color_texture);
        let name = format!("{}_opacity", crate::mesh::images::file_stem(&mt.name));
        self.texture(key, &name, || combined(mt.base_color_texture.as_ref(), opacity)).map(Some)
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

/// Adds `m` (the model's mesh `i`) as a mesh with its material, and a node holding it.
fn add_mesh(b: &mut Builder, m: &crate::mesh::Mesh, skin: Option<(&Weights, Index<Skin>)>) -> Result<Index<Node>> {
    let n = m.points.len();
    let mut attributes = BTreeMap::new();
    let flat: Vec<f32> = m.points.iter().flatten().copied().collect();
    let positions = b.floats(&flat, Type::Vec3, 3, Some(BufferTarget::ArrayBuffer), true);
    attributes.insert(Valid(Semantic::Positions), positions);
    if let Some(normals) = &m.normals {
        let flat: Vec<f32> = normals.iter().flatten().copied().collect();
        attributes
            .insert(Valid(Semantic::Normals), b.floats(&flat, Type::Vec3, 3, Some(BufferTarget::ArrayBuffer), false));
    }
    if let Some(uvs) = &m.uvs {
        let flat: Vec<f32> = uvs.iter().flat_map(|[u, v]| [*u, 1.0 - *v]).collect();
        attributes.insert(
            Valid(Semantic::TexCoords(0)),
            b.floats(&flat, Type::Vec2, 2, Some(BufferTarget::ArrayBuffer), false),
        );
    }
    if let Some((w, _)) = skin {
        let (joints, weights) = influences(w, n);
        let target = Some(BufferTarget::ArrayBuffer);
        attributes
            .insert(Valid(Semantic::Joints(0)), b.accessor(&joints, target, ComponentType::U16, Type::Vec4, n, None));
        attributes
            .insert(Valid(Semantic::Weights(0)), b.accessor(&weights, target, ComponentType::F32, Type::Vec4, n, None));
    }
    let triangles: Vec<u32> = m.triangles().into_iter().flatten().collect();
    // A normal map needs the tangent frame it is drawn in: given, not left to each client.
    let normal_mapped = m.material.as_ref().is_some_and(|mt| mt.normal_texture.is_some());
    if let (true, Some(normals), Some(uvs)) = (normal_mapped, &m.normals, &m.uvs) {
        let flat: Vec<f32> = vertex_tangents(&m.points, normals, uvs, &triangles).into_iter().flatten().collect();
        let tangents = b.floats(&flat, Type::Vec4, 4, Some(BufferTarget::ArrayBuffer), false);
        attributes.insert(Valid(Semantic::Tangents), tangents);
    }
    let index_bytes: Vec<u8> = triangles.iter().flat_map(|v| v.to_le_bytes()).collect();
    let target = Some(BufferTarget::ElementArrayBuffer);
    let indices = b.accessor(&index_bytes, target, ComponentType::U32, Type::Scalar, triangles.len(), None);
    let tangent_frame = m.normals.is_some() && m.uvs.is_some();
    let material = m.material.as_ref().map(|mt| add_material(b, mt, tangent_frame)).transpose()?;
    let primitive = Primitive {
        attributes,
        extensions: None,
        extras: Default::default(),
        indices: Some(indices),
        material,
        mode: Valid(Mode::Triangles),
        targets: None,
    };
    let mesh = b.root.push(gltf::json::Mesh {
        extensions: None,
        extras: Default::default(),
        name: Some(m.name.clone()),
        primitives: vec![primitive],
        weights: None,
    });
    Ok(b.root.push(Node {
        name: Some(m.name.clone()),
        mesh: Some(mesh),
        skin: skin.map(|s| s.1),
        ..Default::default()
    }))
}

/// Adds `mt` as a metallic-roughness material; its normal map only where the mesh has the
/// normals and UVs its tangent frame is made of (`tangent_frame`).
fn add_material(
    b: &mut Builder,
    mt: &crate::mesh::Material,
    tangent_frame: bool,
) -> Result<Index<gltf::json::Material>> {
    let info = |index| Info { index, tex_coord: 0, extensions: None, extras: Default::default() };
    let base_color_texture = b.base_color(mt)?.map(info);
    let normal_texture = match mt.normal_texture.as_ref().filter(|_| tangent_frame) {
        Some(image) => Some(NormalTexture {
            index: b.image_texture(image)?,
            scale: 1.0,
            tex_coord: 0,
            extensions: None,
            extras: Default::default(),
        }),
        None => None,
    };
    let (alpha_mode, alpha_cutoff) = match mt.alpha_mode {
        AlphaMode::Opaque => (GltfAlphaMode::Opaque, None),
        AlphaMode::Mask { cutoff } => (GltfAlphaMode::Mask, Some(AlphaCutoff(cutoff))),
        AlphaMode::Blend => (GltfAlphaMode::Blend, None),
    };
    let c = mt.base_color;
    let mut material = gltf::json::Material {
        alpha_cutoff,
        alpha_mode: Valid(alpha_mode),
        double_sided: mt.double_sided,
        name: Some(mt.name.clone()),
        normal_texture,
        ..Default::default()
    };
    material.pbr_metallic_roughness.base_color_factor = PbrBaseColorFactor([c[0], c[1], c[2], mt.opacity]);
    material.pbr_metallic_roughness.base_color_texture = base_color_texture;
    material.pbr_metallic_roughness.metallic_factor = StrengthFactor(0.0);
    material.pbr_metallic_roughness.roughness_factor = StrengthFactor(0.8);
    Ok(b.root.push(material))
}

/// Adds the skeleton as a node holding one node per joint (parents first, at their rest
/// transforms) and the skin over them: the skeleton's node.
fn add_skeleton(b: &mut Builder, sk: &Skeleton) -> Index<Node> {
    // The skeleton's node comes first, then the joints, so each joint's node is known ahead.
    let first = b.root.nodes.len() as u32;
    let joint_node = |j: usize| Index::new(first + 1 + j as u32);
    let children = |parent: Option<usize>| -> Vec<Index<Node>> {
        sk.joints.iter().enumerate().filter(|(_, e)| e.parent == parent).map(|(j, _)| joint_node(j)).collect()
    };
    let skeleton =
        b.root.push(Node { name: Some("skeleton".into()), children: Some(children(None)), ..Default::default() });
    for (j, joint) in sk.joints.iter().enumerate() {
        let (translation, rotation) = trs(&sk.rest_transforms[j]);
        let c = children(Some(j));
        b.root.push(Node {
            name: Some(joint.name.rsplit('/').next().unwrap_or(&joint.name).to_string()),
            translation: Some(translation),
            rotation: Some(UnitQuaternion(rotation)),
            children: (!c.is_empty()).then_some(c),
            ..Default::default()
        });
    }
    let inverse_binds: Vec<f32> = sk
        .bind_transforms
        .iter()
        .flat_map(|t| {
            let m = t.matrix().try_inverse().unwrap_or_else(Matrix4::identity);
            m.as_slice().iter().map(|&v| v as f32).collect::<Vec<_>>()
        })
        .collect();
    let ibm = b.floats(&inverse_binds, Type::Mat4, 16, None, false);
    b.root.push(Skin {
        extensions: None,
        extras: Default::default(),
        inverse_bind_matrices: Some(ibm),
        joints: (0..sk.joints.len()).map(joint_node).collect(),
        name: None,
        skeleton: Some(skeleton),
    });
    skeleton
}

/// Adds the clip as one animation of every joint's translation and rotation (the joints'
/// nodes following the skeleton's node `skeleton`).
fn add_animation(b: &mut Builder, sk: &Skeleton, skeleton: Index<Node>) {
    // A loop's cycle closes on its first pose one frame after its last, so that players,
    // which repeat an animation over its duration, play every frame step, the seam's too.
    let keys: Vec<&Vec<Transform>> = match sk.cycle {
        Some(_) => sk.local.iter().chain(sk.local.first()).collect(),
        None => sk.local.iter().collect(),
    };
    let times: Vec<f32> = (0..keys.len()).map(|f| (f as f64 / sk.fps) as f32).collect();
    let input = b.floats(&times, Type::Scalar, 1, None, true);
    let (mut samplers, mut channels) = (Vec::new(), Vec::new());
    for j in 0..sk.joints.len() {
        let node = Index::new(skeleton.value() as u32 + 1 + j as u32);
        let translations: Vec<f32> = keys.iter().flat_map(|f| trs(&f[j]).0).collect();
        let rotations: Vec<f32> = keys.iter().flat_map(|f| trs(&f[j]).1).collect();
        for (property, values, kind, width) in
            [(Property::Translation, translations, Type::Vec3, 3), (Property::Rotation, rotations, Type::Vec4, 4)]
        {
            let output = b.floats(&values, kind, width, None, false);
            samplers.push(Sampler {
                extensions: None,
                extras: Default::default(),
                input,
                interpolation: Valid(Interpolation::Linear),
                output,
            });
            channels.push(Channel {
                sampler: Index::new(samplers.len() as u32 - 1),
                target: Target { extensions: None, extras: Default::default(), node, path: Valid(property) },
                extensions: None,
                extras: Default::default(),
            });
        }
    }
    b.root.push(Animation {
        extensions: None,
        extras: Default::default(),
        channels,
        name: Some("wind".into()),
        samplers,
    });
}

/// Writes `model` as `path`, skinned and animated when `skin` is given; its images embedded.
pub fn write_glb(path: &Path, model: &Model, skin: Option<&GltfSkin>) -> Result<()> {
    let mut b = Builder::default();
    b.root.asset.generator = Some("windcap".into());
    // The skin is the document's first; its joints' nodes come after every mesh's node.
    let skin_index = skin.map(|_| Index::<Skin>::new(0));
    let mut scene_nodes = Vec::new();
    for (i, m) in model.meshes.iter().enumerate() {
        let weights = skin.zip(skin_index).map(|(s, k)| (&s.weights[i], k));
        scene_nodes.push(add_mesh(&mut b, m, weights)?);
    }
    if let Some(s) = skin {
        let skeleton = add_skeleton(&mut b, s.skeleton);
        add_animation(&mut b, s.skeleton, skeleton);
        scene_nodes.push(skeleton);
    }
    let scene = b.root.push(Scene { extensions: None, extras: Default::default(), name: None, nodes: scene_nodes });
    b.root.scene = Some(scene);
    while !b.bin.len().is_multiple_of(4) {
        b.bin.push(0);
    }
    b.root.push(Buffer {
        byte_length: USize64::from(b.bin.len()),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    let json = b.root.to_vec().map_err(|e| Error::invalid(path.display(), format!("cannot encode glTF: {e}")))?;
    if 12 + 8 + json.len() + 8 + b.bin.len() + 6 > u32::MAX as usize {
        return Err(Error::invalid(path.display(), "the model is over 4 GiB, more than a GLB holds"));
    }
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        json: Cow::Owned(json),
        bin: Some(Cow::Owned(b.bin)),
    };
    crate::output::write_atomic(path, |w| {
        glb.to_writer(w).map_err(|e| std::io::Error::other(format!("cannot write the GLB: {e}")))
    })
}
