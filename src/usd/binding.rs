//! The bound plant as USD: a `SkelRoot` whose `Skeleton` and `SkelAnimation` are referenced from
//! the skeleton file (or written in, flattened), with each mesh bound through
//! `SkelBindingAPI` (vertex-interpolated joint indices and weights, its `geomBindTransform`) and
//! its material as a UsdPreviewSurface. The joint indices and weights live in the variants of
//! the `lod` variant set, one per level of detail, so selecting a coarser skeleton also selects
//! the meshes' binding to it. [`write_mesh_usda`] writes a mesh alone, unbound.

use std::path::Path;

use nalgebra::Matrix4;

use crate::error::Result;
use crate::model::Skeleton;
use crate::model::mesh::{AlphaMode, Image, Model, OpacityTexture};
use crate::model::weights::Weights;
use crate::usd::skel::{api_schemas, asset_info, primvar_metadata, variant_selection, write_skeleton_prims};
use crate::usd::tokens::{
    DIFFUSE_COLOR, DOUBLE_SIDED, EXTENT, EXTENTS_HINT, FACE_VERTEX_COUNTS, FACE_VERTEX_INDICES, GEOM_BIND_TRANSFORM,
    GEOM_MODEL_API, GEOM_PRIM, INFO_ID, INPUTS_BIAS, INPUTS_FILE, INPUTS_SCALE, INPUTS_SOURCE_COLOR_SPACE, INPUTS_ST,
    INPUTS_VARNAME, INTERPOLATION, JOINT_INDICES, JOINT_WEIGHTS, KIND, LOD_VARIANT_SET, LOOKS_PRIM, MATERIAL,
    MATERIAL_BINDING, MATERIAL_BINDING_API, MESH, NORMAL_INPUT, NORMALS, OPACITY, OPACITY_THRESHOLD, OUTPUTS_A,
    OUTPUTS_R, OUTPUTS_RESULT, OUTPUTS_RGB, OUTPUTS_SURFACE, PLACEMENT_CUSTOM_DATA, POINT_INSTANCER, POINTS_ATTR,
    PREVIEW_SURFACE, PRIMVAR_READER_FLOAT2, PROTOTYPES, REPLICA_PRIM, ROUGHNESS, SCOPE, SHADER, SKEL_BINDING_API,
    SKEL_ROOT, SKELETON_CUSTOM_DATA, SKELETON_PRIM, SKELETON_REL, ST, SUBDIVISION_SCHEME, UV_TEXTURE, XFORM,
    make_identifier,
};
use crate::usd::usda::{
    Lines, Metadata, Specifier, Timing, f32_array, f32_text, float2_array, float3, float3_array, int_array, matrix4d,
    quoted, write_header,
};

/// One level of detail of the bound plant: a skeleton and every mesh's weights on it.
pub struct BoundLevel<'a> {
    pub skeleton: &'a Skeleton,
    pub weights: &'a [Weights],
}

/// What goes into the bound plant's `.usda`.
pub struct BoundPlantUsd<'a> {
    /// The root prim's name; made a valid identifier.
    pub name: String,
    /// The levels of detail, the default first: each a variant of the `lod` variant set, which
    /// holds the skeleton (when flattened) and the meshes' joint indices and weights.
    pub levels: Vec<BoundLevel<'a>>,
    /// The skeleton file as the output refers to it; `None` writes the skeleton in (flattened).
    pub skeleton_reference: Option<String>,
    /// The skeleton asset relative to the output's folder, recorded in the root prim's
    /// `customData` (as `windcapSkeleton`) for `windcap scatter`, flattened or not.
    pub skeleton_asset: String,
    /// How the skeleton asset was placed on the mesh (already baked into `levels`' joints),
    /// recorded in the root prim's `customData` (as `windcapPlacement`).
    pub world_from_skel: Matrix4<f64>,
    pub model: &'a Model,
    /// The output's folder, which texture paths are written relative to.
    pub out_dir: &'a Path,
    /// Where the skinned plant reaches over the clip at every level of detail (low and high
    /// corners), written as the root's `extentsHint` for clients that frame or cull it without
    /// skinning it.
    pub reach: Option<([f64; 3], [f64; 3])>,
}

/// The `.usda` text of `a`.
pub fn bound_usda(a: &BoundPlantUsd) -> String {
    let root = make_identifier(&a.name);
    let default = a.levels[0].skeleton;
    let mut l = Lines::default();
    write_header(
        &mut l,
        &root,
        "windcap: a plant mesh bound to a skeleton read off footage of a plant in wind",
        Some(Timing { start_time_code: default.start_time_code, frames: default.sampled_frames(), fps: default.fps }),
    );
    let mut metadata = vec![
        asset_info(&root),
        Metadata::Dictionary(
            "customData",
            vec![
                format!("matrix4d {PLACEMENT_CUSTOM_DATA} = {}", matrix4d(&a.world_from_skel)),
                format!("string {SKELETON_CUSTOM_DATA} = {}", quoted(&a.skeleton_asset)),
            ],
        ),
        Metadata::entry(KIND, quoted("component")),
        api_schemas(&[GEOM_MODEL_API]),
    ];
    metadata.push(match &a.skeleton_reference {
        Some(r) => Metadata::entry("prepend references", format!("@{r}@")),
        None => variant_selection(&default.variant),
    });
    metadata.push(Metadata::entry("prepend variantSets", quoted(LOD_VARIANT_SET)));
    l.prim(Specifier::Def, Some(SKEL_ROOT), &root, &metadata, |l| {
        if let Some((lo, hi)) = a.reach {
            let f = |v: [f64; 3]| float3(v.map(|x| x as f32));
            l.attr("float3[]", EXTENTS_HINT, format!("[{}, {}]", f(lo), f(hi)), &[]);
            l.line("");
        }
        if a.skeleton_reference.is_some() {
            // The skeleton file's point replica stands in for leaves the mesh now has.
            l.prim(Specifier::Over, None, REPLICA_PRIM, &[Metadata::entry("active", "false")], |_| {});
            l.line("");
        }
        write_looks(l, &root, a.model.meshes.iter().filter_map(|m| m.material.as_ref()), a.out_dir);
        let skin = MeshBinding { skeleton: format!("/{root}/{SKELETON_PRIM}") };
        let mut ids = Vec::new();
        l.prim(Specifier::Def, Some(XFORM), GEOM_PRIM, &[], |l| {
            let mut used = std::collections::BTreeSet::new();
            ids = a.model.meshes.iter().map(|m| write_mesh_prim(l, &root, m, &mut used, Some(&skin))).collect();
        });
        l.line("");
        // Each level of detail binds the same meshes to its own joints.
        l.variant_set(LOD_VARIANT_SET, a.levels.iter().map(|level| level.skeleton.variant.as_str()), |l, name| {
            let level = a.levels.iter().find(|level| level.skeleton.variant == name).expect("a level per variant");
            if a.skeleton_reference.is_none() {
                write_skeleton_prims(l, &root, level.skeleton);
                l.line("");
            }
            l.prim(Specifier::Over, None, GEOM_PRIM, &[], |l| {
                for (id, w) in ids.iter().zip(level.weights) {
                    l.prim(Specifier::Over, None, id, &[], |l| write_weights(l, w));
                }
            });
        });
    });
    l.into_text()
}

/// The joint indices and weights of one mesh, vertex-interpolated.
fn write_weights(l: &mut Lines, w: &Weights) {
    let meta = primvar_metadata(w.element_size, "vertex");
    l.attr("int[]", JOINT_INDICES, int_array(&w.joint_indices), &meta);
    l.attr("float[]", JOINT_WEIGHTS, f32_array(&w.joint_weights), &meta);
}

/// What binds a mesh prim to a skeleton (the joint indices and weights are per level of
/// detail, written apart).
struct MeshBinding {
    skeleton: String,
}

/// Writes one `Mesh` prim for `m` (its name made a unique identifier among `used`, which is
/// returned), bound to its material under `/root/Looks` and, when given, to a skeleton.
fn write_mesh_prim(
    l: &mut Lines,
    root: &str,
    m: &crate::model::mesh::Mesh,
    used: &mut std::collections::BTreeSet<String>,
    skin: Option<&MeshBinding>,
) -> String {
    let mut id = make_identifier(&m.name);
    let stem = id.clone();
    let mut k = 1;
    while !used.insert(id.clone()) {
        id = format!("{stem}_{k}");
        k += 1;
    }
    let (lo, hi) = crate::bounds::Bounds::of_f32(&m.points).to_f32();
    let mut schemas = Vec::new();
    if skin.is_some() {
        schemas.push(SKEL_BINDING_API);
    }
    if m.material.is_some() {
        schemas.push(MATERIAL_BINDING_API);
    }
    let metadata = if schemas.is_empty() { Vec::new() } else { vec![api_schemas(&schemas)] };
    let vertex = [Metadata::entry(INTERPOLATION, quoted("vertex"))];
    l.prim(Specifier::Def, Some(MESH), &id, &metadata, |l| {
        l.attr("float3[]", EXTENT, format!("[{}, {}]", float3(lo), float3(hi)), &[]);
        l.attr("int[]", FACE_VERTEX_COUNTS, int_array(&m.face_vertex_counts), &[]);
        l.attr("int[]", FACE_VERTEX_INDICES, int_array(&m.face_vertex_indices), &[]);
        if let Some(mt) = &m.material {
            l.rel(MATERIAL_BINDING, &format!("/{root}/{LOOKS_PRIM}/{}", make_identifier(&mt.name)));
        }
        if let Some(n) = &m.normals {
            l.attr("normal3f[]", NORMALS, float3_array(n), &vertex);
        }
        l.attr("point3f[]", POINTS_ATTR, float3_array(&m.points), &[]);
        if let Some(uv) = &m.uvs {
            l.attr("texCoord2f[]", ST, float2_array(uv), &vertex);
        }
        if let Some(s) = skin {
            l.attr("matrix4d", GEOM_BIND_TRANSFORM, matrix4d(&Matrix4::identity()), &[]);
            l.rel(SKELETON_REL, &s.skeleton);
        }
        // Leaf cards are seen from both sides; a mesh whose source says nothing (no material)
        // is drawn from both, as the importer found it.
        let both_sides = m.material.as_ref().is_none_or(|mt| mt.double_sided);
        l.attr("uniform bool", DOUBLE_SIDED, if both_sides { "1" } else { "0" }, &[]);
        l.attr("uniform token", SUBDIVISION_SCHEME, quoted("none"), &[]);
    });
    id
}

/// Writes `materials` (each name once) as a `Looks` scope of UsdPreviewSurface under `/root`,
/// textures relative to `out_dir`.
fn write_looks<'a>(
    l: &mut Lines,
    root: &str,
    materials: impl IntoIterator<Item = &'a crate::model::mesh::Material>,
    out_dir: &Path,
) {
    let mut looks: Vec<(String, &crate::model::mesh::Material)> = Vec::new();
    for mt in materials {
        let id = make_identifier(&mt.name);
        if !looks.iter().any(|(n, _)| *n == id) {
            looks.push((id, mt));
        }
    }
    if looks.is_empty() {
        return;
    }
    l.prim(Specifier::Def, Some(SCOPE), LOOKS_PRIM, &[], |l| {
        for (id, mt) in &looks {
            let base = format!("/{root}/{LOOKS_PRIM}/{id}");
            let source = opacity_source(mt);
            l.prim(Specifier::Def, Some(MATERIAL), id, &[], |l| {
                let surface = format!("<{base}/Surface.{OUTPUTS_SURFACE}>");
                l.attr("token", &format!("{OUTPUTS_SURFACE}.connect"), surface, &[]);
                l.line("");
                l.prim(Specifier::Def, Some(SHADER), "Surface", &[], |l| {
                    l.attr("uniform token", INFO_ID, quoted(PREVIEW_SURFACE), &[]);
                    match &mt.base_color_texture {
                        Some(_) => l.attr(
                            "color3f",
                            &format!("{DIFFUSE_COLOR}.connect"),
                            format!("<{base}/Texture.{OUTPUTS_RGB}>"),
                            &[],
                        ),
                        None => l.attr("color3f", DIFFUSE_COLOR, float3(mt.base_color), &[]),
                    };
                    write_opacity(l, &base, mt, source.as_ref());
                    if mt.normal_texture.as_ref().is_some_and(|t| t.path().is_some()) {
                        l.attr(
                            "normal3f",
                            &format!("{NORMAL_INPUT}.connect"),
                            format!("<{base}/Normal.{OUTPUTS_RGB}>"),
                            &[],
                        );
                    }
                    l.attr("float", ROUGHNESS, "0.8", &[]);
                    l.declare("token", OUTPUTS_SURFACE);
                });
                let (own_opacity, own_output) = match &source {
                    Some(OpacitySource::Own { image, output }) => (Some(*image), vec![("float", *output)]),
                    _ => (None, Vec::new()),
                };
                let colour_outputs = match source {
                    Some(OpacitySource::BaseAlpha) => vec![("float", OUTPUTS_A), ("float3", OUTPUTS_RGB)],
                    _ => vec![("float3", OUTPUTS_RGB)],
                };
                // Each texture shader and the outputs it declares.
                let textures = [
                    ("Texture", mt.base_color_texture.as_ref(), colour_outputs),
                    ("Opacity", own_opacity, own_output),
                    ("Normal", mt.normal_texture.as_ref(), vec![("float3", OUTPUTS_RGB)]),
                ];
                for (name, tex, outputs) in textures {
                    let Some(tex) = tex.and_then(Image::path) else { continue };
                    let file = crate::output::relative_path(out_dir, tex);
                    l.line("");
                    l.prim(Specifier::Def, Some(SHADER), name, &[], |l| {
                        l.attr("uniform token", INFO_ID, quoted(UV_TEXTURE), &[]);
                        l.attr("asset", INPUTS_FILE, format!("@{}@", file.display()), &[]);
                        let st = format!("<{base}/ST.{OUTPUTS_RESULT}>");
                        l.attr("float2", &format!("{INPUTS_ST}.connect"), st, &[]);
                        if name == "Normal" {
                            // A tangent-space normal map: its [0, 1] texels to [-1, 1] vectors.
                            l.attr("token", INPUTS_SOURCE_COLOR_SPACE, quoted("raw"), &[]);
                            l.attr("float4", INPUTS_SCALE, "(2, 2, 2, 1)", &[]);
                            l.attr("float4", INPUTS_BIAS, "(-1, -1, -1, 0)", &[]);
                        }
                        for (kind, output) in &outputs {
                            l.declare(kind, output);
                        }
                    });
                }
                if mt.base_color_texture.is_some() || own_opacity.is_some() || mt.normal_texture.is_some() {
                    l.line("");
                    l.prim(Specifier::Def, Some(SHADER), "ST", &[], |l| {
                        l.attr("uniform token", INFO_ID, quoted(PRIMVAR_READER_FLOAT2), &[]);
                        l.attr("string", INPUTS_VARNAME, quoted("st"), &[]);
                        l.declare("float2", OUTPUTS_RESULT);
                    });
                }
            });
        }
    });
    l.line("");
}

/// Where a material's written opacity comes from.
enum OpacitySource<'a> {
    /// The base-colour texture's alpha (`Texture.outputs:a`).
    BaseAlpha,
    /// An opacity texture of its own, read through `output`: `Opacity.outputs:a` where it has
    /// an alpha channel, else `outputs:r` (its first channel).
    Own { image: &'a Image, output: &'static str },
    /// The material's opacity value.
    Value,
}

/// The opacity `mt` is written with; `None` for an opaque material. The one place that decides
/// both the surface's `inputs:opacity` and the texture shaders written for it.
fn opacity_source(mt: &crate::model::mesh::Material) -> Option<OpacitySource<'_>> {
    if mt.alpha_mode == AlphaMode::Opaque {
        return None;
    }
    Some(match &mt.opacity_texture {
        Some(OpacityTexture::BaseColorAlpha) if mt.base_color_texture.is_some() => OpacitySource::BaseAlpha,
        Some(OpacityTexture::Own(image)) => {
            OpacitySource::Own { image, output: if image.has_alpha() { OUTPUTS_A } else { OUTPUTS_R } }
        }
        _ => OpacitySource::Value,
    })
}

/// The surface's `inputs:opacity` (a value, or connected to the base-colour texture's alpha or
/// an opacity texture's red) and, for a cut-out, `inputs:opacityThreshold`; nothing for an
/// opaque material (`source`, from [`opacity_source`]). `base` is the material prim's path.
fn write_opacity(l: &mut Lines, base: &str, mt: &crate::model::mesh::Material, source: Option<&OpacitySource>) {
    let Some(source) = source else { return };
    match source {
        OpacitySource::BaseAlpha => {
            l.attr("float", &format!("{OPACITY}.connect"), format!("<{base}/Texture.{OUTPUTS_A}>"), &[]);
        }
        OpacitySource::Own { output, .. } => {
            l.attr("float", &format!("{OPACITY}.connect"), format!("<{base}/Opacity.{output}>"), &[]);
        }
        OpacitySource::Value => {
            l.attr("float", OPACITY, f32_text(f64::from(mt.opacity)), &[]);
        }
    }
    if let Some(cutoff) = mt.cutoff() {
        l.attr("float", OPACITY_THRESHOLD, f32_text(f64::from(cutoff)), &[]);
    }
}

/// A `UsdGeomPointInstancer` of `write_mesh_usda`: its prototype meshes (written beneath it)
/// and, per instance, its prototype, position, orientation (w, x, y, z) and scale.
pub struct PointInstancerUsd<'a> {
    pub name: String,
    pub prototypes: &'a [crate::model::mesh::Mesh],
    pub proto_indices: Vec<u32>,
    pub positions: Vec<[f32; 3]>,
    pub orientations: Vec<[f32; 4]>,
    pub scales: Vec<[f32; 3]>,
}

/// Writes `model` as a plain (unbound) USD stage: an `Xform` root (kind `component`) with its
/// materials and a `Mesh` per mesh.
pub fn write_mesh_usda(path: &Path, model: &Model, root_name: &str) -> Result<()> {
    write_mesh_usda_instanced(path, model, root_name, &[])
}

/// [`write_mesh_usda`] with point instancers beside the meshes.
pub fn write_mesh_usda_instanced(
    path: &Path,
    model: &Model,
    root_name: &str,
    instancers: &[PointInstancerUsd],
) -> Result<()> {
    let root = make_identifier(root_name);
    let mut l = Lines::default();
    write_header(&mut l, &root, "windcap: a plant mesh", None);
    let out_dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    l.prim(Specifier::Def, Some(XFORM), &root, &[Metadata::entry(KIND, quoted("component"))], |l| {
        // Every material, the prototypes' too.
        let prototypes = instancers.iter().flat_map(|i| i.prototypes);
        let materials = model.meshes.iter().chain(prototypes).filter_map(|m| m.material.as_ref());
        write_looks(l, &root, materials, out_dir);
        let mut used = std::collections::BTreeSet::new();
        for m in &model.meshes {
            write_mesh_prim(l, &root, m, &mut used, None);
        }
        for pi in instancers {
            let id = make_identifier(&pi.name);
            l.prim(Specifier::Def, Some(POINT_INSTANCER), &id, &[], |l| {
                let at = format!("/{root}/{id}/Prototypes");
                let mut names = std::collections::BTreeSet::new();
                let ids: Vec<String> = pi
                    .prototypes
                    .iter()
                    .map(|m| make_identifier(&m.name))
                    .filter(|n| names.insert(n.clone()))
                    .collect();
                let targets: Vec<String> = ids.iter().map(|n| format!("<{at}/{n}>")).collect();
                l.line(format!("rel {PROTOTYPES} = [{}]", targets.join(", ")));
                l.attr("int[]", "protoIndices", int_array(&pi.proto_indices), &[]);
                l.attr("point3f[]", "positions", float3_array(&pi.positions), &[]);
                let quats: Vec<String> = pi
                    .orientations
                    .iter()
                    .map(|q| format!("({})", q.map(|v| f32_text(f64::from(v))).join(", ")))
                    .collect();
                l.attr("quath[]", "orientations", format!("[{}]", quats.join(", ")), &[]);
                l.attr("float3[]", "scales", float3_array(&pi.scales), &[]);
                l.prim(Specifier::Def, Some(SCOPE), "Prototypes", &[], |l| {
                    let mut used = std::collections::BTreeSet::new();
                    for m in pi.prototypes {
                        write_mesh_prim(l, &root, m, &mut used, None);
                    }
                });
            });
        }
    });
    let text = l.into_text();
    crate::output::write_atomic(path, |w| w.write_all(text.as_bytes()))
}

/// Writes `a` to `path`, atomically.
pub fn write_bound_usda(path: &Path, a: &BoundPlantUsd) -> Result<()> {
    let text = bound_usda(a);
    crate::output::write_atomic(path, |w| w.write_all(text.as_bytes()))
}
