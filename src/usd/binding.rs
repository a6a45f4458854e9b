//! The bound plant as USD: a `SkelRoot` whose `Skeleton` and `SkelAnimation` are referenced from
//! the skeleton file (or written in, flattened), with each mesh bound through
//! `SkelBindingAPI` (vertex-interpolated joint indices and weights, its `geomBindTransform`) and
//! its material as a UsdPreviewSurface. The joint indices and weights live in the variants of
//! the `lod` variant set, one per level of detail, so selecting a coarser skeleton also selects
//! the meshes' binding to it.

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::Matrix4;

use crate::error::Result;
use crate::mesh::Model;
use crate::skin::bind::{BoundMesh, BoundSkeleton};
use crate::usd::skel::{SkelTables, sampled_local, write_skeleton_prims};
use crate::usd::tokens::{
    GEOM_PRIM, LOD_VARIANT_SET, REPLICA_PRIM, SKEL_BINDING_API, SKEL_ROOT, SKELETON_CUSTOM_DATA, SKELETON_PRIM,
    make_identifier,
};
use crate::usd::usda::{
    Lines, Timing, f32_array, float2_array, float3_array, float3_of, matrix4d_of, quoted, write_header,
};

/// One level of detail of the bound plant: a skeleton and every mesh's binding to it.
pub struct BoundLevel<'a> {
    pub skeleton: &'a BoundSkeleton,
    pub bound: &'a [BoundMesh],
}

/// What goes into the bound plant's `.usda`.
pub struct BoundAsset<'a> {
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
    pub world_from_skel: Matrix4<f64>,
    pub model: &'a Model,
    /// The output's folder, which texture paths are written relative to.
    pub out_dir: &'a Path,
}

fn ints(v: impl IntoIterator<Item = u32>) -> String {
    let mut s = String::from("[");
    for (i, x) in v.into_iter().enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        let _ = write!(s, "{x}");
    }
    s.push(']');
    s
}

/// The `.usda` text of `a`.
pub fn bound_usda(a: &BoundAsset) -> String {
    let root = make_identifier(&a.name);
    let default = &a.levels[0].skeleton.file;
    let mut l = Lines::default();
    write_header(
        &mut l,
        &root,
        "windcap: a plant mesh bound to a skeleton read off footage of a plant in wind",
        Some(Timing {
            start_time_code: default.start_time_code,
            frames: sampled_local(default).len(),
            fps: default.fps,
        }),
    );
    l.open(format!("def {SKEL_ROOT} {} (", quoted(&root)));
    l.open("customData = {").line(format!("string {SKELETON_CUSTOM_DATA} = {}", quoted(&a.skeleton_asset))).close("}");
    l.line("kind = \"component\"");
    match &a.skeleton_reference {
        Some(r) => {
            l.line(format!("prepend references = @{r}@"));
        }
        None => {
            l.open("variants = {").line(format!("string {LOD_VARIANT_SET} = {}", quoted(&default.variant))).close("}");
        }
    }
    l.line(format!("prepend variantSets = {}", quoted(LOD_VARIANT_SET)));
    l.close(")").open("{");
    let transform = [
        format!("matrix4d xformOp:transform = {}", matrix4d_of(&a.world_from_skel)),
        "uniform token[] xformOpOrder = [\"xformOp:transform\"]".to_string(),
    ];
    if a.skeleton_reference.is_some() {
        l.line(format!("over {}", quoted(SKELETON_PRIM))).open("{");
        for t in &transform {
            l.line(t);
        }
        l.close("}").line("");
        // The skeleton file's point replica stands in for leaves the mesh now has.
        l.open(format!("over {} (", quoted(REPLICA_PRIM)))
            .line("active = false")
            .close(")")
            .line("{")
            .line("}")
            .line("");
    }
    write_looks(&mut l, &root, a.model, a.out_dir);
    let geom_bind = a.world_from_skel.try_inverse().unwrap_or_else(Matrix4::identity);
    l.line(format!("def Xform {}", quoted(GEOM_PRIM))).open("{");
    let mut used = std::collections::BTreeSet::new();
    let skin = Skin { geom_bind: &geom_bind, skeleton: format!("/{root}/{SKELETON_PRIM}") };
    let ids: Vec<String> =
        a.model.meshes.iter().map(|m| write_mesh_prim(&mut l, &root, m, &mut used, Some(&skin))).collect();
    l.close("}").line("");
    // Each level of detail binds the same meshes to its own joints.
    l.open(format!("variantSet {} = {{", quoted(LOD_VARIANT_SET)));
    for level in &a.levels {
        let s = level.skeleton;
        l.open(format!("{} {{", quoted(&s.file.variant)));
        if a.skeleton_reference.is_none() {
            let local = sampled_local(&s.file);
            let tables = SkelTables { joints: &s.joints, bind: &s.bind, rest: &s.rest, local: &local };
            write_skeleton_prims(&mut l, &root, &tables, s.file.start_time_code, &transform);
            l.line("");
        }
        l.line(format!("over {}", quoted(GEOM_PRIM))).open("{");
        for (id, b) in ids.iter().zip(level.bound) {
            l.line(format!("over {}", quoted(id))).open("{");
            write_weights(&mut l, &b.weights);
            l.close("}");
        }
        l.close("}");
        l.close("}");
    }
    l.close("}");
    l.close("}");
    l.into_text()
}

/// The joint indices and weights of one mesh, vertex-interpolated.
fn write_weights(l: &mut Lines, w: &crate::skin::weights::Weights) {
    let k = w.element_size;
    l.open(format!("int[] primvars:skel:jointIndices = {} (", ints(w.joint_indices.iter().copied())));
    l.line(format!("elementSize = {k}")).line("interpolation = \"vertex\"").close(")");
    l.open(format!("float[] primvars:skel:jointWeights = {} (", f32_array(&w.joint_weights)));
    l.line(format!("elementSize = {k}")).line("interpolation = \"vertex\"").close(")");
}

/// What binds a mesh prim to a skeleton.
/// (The joint indices and weights are per level of detail, written apart.)
struct Skin<'a> {
    geom_bind: &'a Matrix4<f64>,
    skeleton: String,
}

/// Writes one `Mesh` prim for `m` (its name made a unique identifier among `used`, which is
/// returned), bound to its material under `/root/Looks` and, when given, to a skeleton.
fn write_mesh_prim(
    l: &mut Lines,
    root: &str,
    m: &crate::mesh::Mesh,
    used: &mut std::collections::BTreeSet<String>,
    skin: Option<&Skin>,
) -> String {
    let mut id = make_identifier(&m.name);
    let stem = id.clone();
    let mut k = 1;
    while !used.insert(id.clone()) {
        id = format!("{stem}_{k}");
        k += 1;
    }
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for p in &m.points {
        for c in 0..3 {
            lo[c] = lo[c].min(p[c]);
            hi[c] = hi[c].max(p[c]);
        }
    }
    let mut schemas = Vec::new();
    if skin.is_some() {
        schemas.push(quoted(SKEL_BINDING_API));
    }
    if m.material.is_some() {
        schemas.push(quoted("MaterialBindingAPI"));
    }
    if schemas.is_empty() {
        l.line(format!("def Mesh {}", quoted(&id))).open("{");
    } else {
        l.open(format!("def Mesh {} (", quoted(&id)));
        l.line(format!("prepend apiSchemas = [{}]", schemas.join(", ")));
        l.close(")").open("{");
    }
    l.line(format!("float3[] extent = [{}, {}]", float3_of(lo), float3_of(hi)));
    l.line(format!("int[] faceVertexCounts = {}", ints(m.face_vertex_counts.iter().copied())));
    l.line(format!("int[] faceVertexIndices = {}", ints(m.face_vertex_indices.iter().copied())));
    if let Some(mt) = &m.material {
        l.line(format!("rel material:binding = </{root}/Looks/{}>", make_identifier(&mt.name)));
    }
    if let Some(n) = &m.normals {
        l.open(format!("normal3f[] normals = {} (", float3_array(n)));
        l.line("interpolation = \"vertex\"").close(")");
    }
    l.line(format!("point3f[] points = {}", float3_array(&m.points)));
    if let Some(uv) = &m.uvs {
        l.open(format!("texCoord2f[] primvars:st = {} (", float2_array(uv)));
        l.line("interpolation = \"vertex\"").close(")");
    }
    if let Some(s) = skin {
        l.line(format!("matrix4d primvars:skel:geomBindTransform = {}", matrix4d_of(s.geom_bind)));
        l.line(format!("rel skel:skeleton = <{}>", s.skeleton));
    }
    l.line("uniform token subdivisionScheme = \"none\"");
    l.close("}");
    id
}

/// Writes the materials of `model` as a `Looks` scope of UsdPreviewSurface under `/root`,
/// textures relative to `out_dir`.
fn write_looks(l: &mut Lines, root: &str, model: &Model, out_dir: &Path) {
    let mut looks: Vec<(String, &crate::mesh::Material)> = Vec::new();
    for m in &model.meshes {
        if let Some(mt) = &m.material {
            let id = make_identifier(&mt.name);
            if !looks.iter().any(|(n, _)| *n == id) {
                looks.push((id, mt));
            }
        }
    }
    if looks.is_empty() {
        return;
    }
    l.line("def Scope \"Looks\"").open("{");
    for (id, mt) in &looks {
        let base = format!("/{root}/Looks/{id}");
        l.line(format!("def Material {}", quoted(id))).open("{");
        l.line(format!("token outputs:surface.connect = <{base}/Surface.outputs:surface>"));
        l.line("");
        l.line("def Shader \"Surface\"").open("{");
        l.line("uniform token info:id = \"UsdPreviewSurface\"");
        match &mt.base_color_texture {
            Some(_) => l.line(format!("color3f inputs:diffuseColor.connect = <{base}/Texture.outputs:rgb>")),
            None => l.line(format!("color3f inputs:diffuseColor = {}", float3_of(mt.base_color))),
        };
        l.line("float inputs:roughness = 0.8");
        l.line("token outputs:surface");
        l.close("}");
        if let Some(tex) = &mt.base_color_texture {
            let file = crate::skin::bind::relative_path(out_dir, tex);
            l.line("");
            l.line("def Shader \"Texture\"").open("{");
            l.line("uniform token info:id = \"UsdUVTexture\"");
            l.line(format!("asset inputs:file = @{}@", file.display()));
            l.line(format!("float2 inputs:st.connect = <{base}/ST.outputs:result>"));
            l.line("float3 outputs:rgb");
            l.close("}").line("");
            l.line("def Shader \"ST\"").open("{");
            l.line("uniform token info:id = \"UsdPrimvarReader_float2\"");
            l.line("string inputs:varname = \"st\"");
            l.line("float2 outputs:result");
            l.close("}");
        }
        l.close("}");
    }
    l.close("}").line("");
}

/// Writes `model` as a plain (unbound) USD stage: an `Xform` root (kind `component`) with its
/// materials and a `Mesh` per mesh.
pub fn write_mesh_usda(path: &Path, model: &Model, root_name: &str) -> Result<()> {
    let root = make_identifier(root_name);
    let mut l = Lines::default();
    write_header(&mut l, &root, "windcap: a plant mesh", None);
    l.open(format!("def Xform {} (", quoted(&root))).line("kind = \"component\"").close(")").open("{");
    let out_dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    write_looks(&mut l, &root, model, out_dir);
    let mut used = std::collections::BTreeSet::new();
    for m in &model.meshes {
        write_mesh_prim(&mut l, &root, m, &mut used, None);
    }
    l.close("}");
    let text = l.into_text();
    crate::output::write_atomic(path, |w| w.write_all(text.as_bytes()))
}

/// Writes `a` to `path`, atomically.
pub fn write_bound_usda(path: &Path, a: &BoundAsset) -> Result<()> {
    let text = bound_usda(a);
    crate::output::write_atomic(path, |w| w.write_all(text.as_bytes()))
}
