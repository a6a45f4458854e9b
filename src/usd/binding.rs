//! The bound plant as USD: a `SkelRoot` whose `Skeleton` and `SkelAnimation` are referenced from
//! the skeleton file (or written in, flattened), with each mesh bound through
//! `SkelBindingAPI` (vertex-interpolated joint indices and weights, its `geomBindTransform`) and
//! its material as a UsdPreviewSurface.

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::Matrix4;

use crate::error::Result;
use crate::mesh::Model;
use crate::skin::bind::{BoundMesh, BoundSkeleton};
use crate::usd::skel::{SkelTables, write_skeleton_prims};
use crate::usd::tokens::{REPLICA_PRIM, SKEL_BINDING_API, SKEL_ROOT, SKELETON_PRIM, make_identifier};
use crate::usd::usda::{Lines, Timing, array, f32_text, float2, float3_of, matrix4d_of, quoted, write_header};

/// What goes into the bound plant's `.usda`.
pub struct BoundAsset<'a> {
    /// The root prim's name; made a valid identifier.
    pub name: String,
    pub skeleton: &'a BoundSkeleton,
    /// The skeleton file as the output refers to it; `None` writes the skeleton in (flattened).
    pub skeleton_reference: Option<String>,
    pub world_from_skel: Matrix4<f64>,
    pub model: &'a Model,
    pub bound: &'a [BoundMesh],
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
    let f = &a.skeleton.file;
    let mut l = Lines::default();
    write_header(
        &mut l,
        &root,
        "windcap: a plant mesh bound to a skeleton read off footage of a plant in wind",
        Some(Timing { start_time_code: f.start_time_code, frames: f.frames, fps: f.fps }),
    );
    l.open(format!("def {SKEL_ROOT} {} (", quoted(&root)));
    l.line("kind = \"component\"");
    if let Some(r) = &a.skeleton_reference {
        l.line(format!("prepend references = @{r}@"));
    }
    l.close(")").open("{");
    let transform = [
        format!("matrix4d xformOp:transform = {}", matrix4d_of(&a.world_from_skel)),
        "uniform token[] xformOpOrder = [\"xformOp:transform\"]".to_string(),
    ];
    match &a.skeleton_reference {
        Some(_) => {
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
        None => {
            let s = a.skeleton;
            let tables = SkelTables { joints: &s.joints, bind: &s.bind, rest: &s.rest, local: &s.local };
            write_skeleton_prims(&mut l, &root, &tables, f.start_time_code, &transform);
            l.line("");
        }
    }
    write_looks(&mut l, &root, a.model, a.out_dir);
    let geom_bind = a.world_from_skel.try_inverse().unwrap_or_else(Matrix4::identity);
    l.line("def Xform \"Geom\"").open("{");
    let mut used = std::collections::BTreeSet::new();
    for (m, b) in a.model.meshes.iter().zip(a.bound) {
        let skin = Skin { weights: &b.weights, geom_bind: &geom_bind, skeleton: format!("/{root}/{SKELETON_PRIM}") };
        write_mesh_prim(&mut l, &root, m, &mut used, Some(&skin));
    }
    l.close("}");
    l.close("}");
    l.into_text()
}

/// What binds a mesh prim to a skeleton.
struct Skin<'a> {
    weights: &'a crate::skin::weights::Weights,
    geom_bind: &'a Matrix4<f64>,
    skeleton: String,
}

/// Writes one `Mesh` prim for `m` (its name made a unique identifier among `used`), bound to
/// its material under `/root/Looks` and, when given, to a skeleton.
fn write_mesh_prim(
    l: &mut Lines,
    root: &str,
    m: &crate::mesh::Mesh,
    used: &mut std::collections::BTreeSet<String>,
    skin: Option<&Skin>,
) {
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
        l.open(format!("normal3f[] normals = {} (", array(n.iter().map(|v| float3_of(*v)))));
        l.line("interpolation = \"vertex\"").close(")");
    }
    l.line(format!("point3f[] points = {}", array(m.points.iter().map(|v| float3_of(*v)))));
    if let Some(uv) = &m.uvs {
        l.open(format!("texCoord2f[] primvars:st = {} (", array(uv.iter().map(|v| float2(*v)))));
        l.line("interpolation = \"vertex\"").close(")");
    }
    if let Some(s) = skin {
        l.line(format!("matrix4d primvars:skel:geomBindTransform = {}", matrix4d_of(s.geom_bind)));
        let k = s.weights.element_size;
        l.open(format!("int[] primvars:skel:jointIndices = {} (", ints(s.weights.joint_indices.iter().copied())));
        l.line(format!("elementSize = {k}")).line("interpolation = \"vertex\"").close(")");
        l.open(format!(
            "float[] primvars:skel:jointWeights = {} (",
            array(s.weights.joint_weights.iter().map(|&w| f32_text(w as f64)))
        ));
        l.line(format!("elementSize = {k}")).line("interpolation = \"vertex\"").close(")");
        l.line(format!("rel skel:skeleton = <{}>", s.skeleton));
    }
    l.line("uniform token subdivisionScheme = \"none\"");
    l.close("}");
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
