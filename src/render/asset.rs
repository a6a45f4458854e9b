//! The bound plant, or a patch of them, as the renderer sees it: read from the `.usda` that
//! `windcap bind` or `windcap scatter` wrote (through [`crate::usd::read`]: references, their
//! time offsets and variant selections composed), each plant's skeleton as the skeleton model,
//! and deformed at any frame by windcap's own linear blend skinning, which matches UsdSkel's.

use std::path::Path;

use nalgebra::{Matrix4, Vector3};
use openusd::sdf::Value;
use openusd::usd::{PrimPredicate, Stage};

use crate::error::{Error, Result};
use crate::mesh::usd::{MeshPoints, read_mesh_points};
use crate::model::Skeleton;
use crate::model::mesh::{Material, Mesh};
use crate::skin::lbs::{clip_bounds, skin_meshes_at};
use crate::skin::weights::Weights;
use crate::usd::read::{frame_range, matrix, open_stage, value, world_transform};
use crate::usd::skel_read::skeleton_from_prim;
use crate::usd::tokens::{
    GEOM_BIND_TRANSFORM, GEOM_PRIM, JOINT_INDICES, JOINT_WEIGHTS, SKEL_ROOT, SKELETON_PRIM, XFORM_OP_TRANSFORM,
};

/// One skinned mesh: the model's mesh (UVs per point, USD's t up the image; its
/// UsdPreviewSurface always given), its triangles, and its binding.
#[derive(Debug, Clone)]
pub struct SkinnedMesh {
    pub mesh: Mesh,
    pub triangles: Vec<[u32; 3]>,
    pub weights: Weights,
    pub geom_bind: Matrix4<f64>,
}

impl SkinnedMesh {
    /// Its material (a grey two-sided one where the plant binds none).
    pub fn material(&self) -> &Material {
        self.mesh.material.as_ref().expect("a rendered mesh always has a material")
    }
}

/// One plant: its skeleton (as USD holds it: joints, bind transforms, and the local transforms
/// at the stage's frames) and its meshes.
#[derive(Debug, Clone)]
pub struct RenderedPlant {
    /// Its root prim.
    pub prim: String,
    pub skeleton: Skeleton,
    /// The skeleton's placement, the plant's own (a patch's instance) included.
    pub world_from_skel: Matrix4<f64>,
    pub meshes: Vec<SkinnedMesh>,
}

/// What is rendered: the stage's timing and its plants.
#[derive(Debug, Clone)]
pub struct RenderAsset {
    pub start_time_code: i64,
    pub frames: usize,
    pub fps: f64,
    pub plants: Vec<RenderedPlant>,
}

/// Reads the bound plant or the patch at `path`: its default prim is a `SkelRoot` holding
/// `Skeleton` (with its animation) and `Geom` meshes bound to it, or a prim whose children are
/// such plants.
pub fn read_asset(path: &Path) -> Result<RenderAsset> {
    let bad = |what: String| Error::invalid(path.display(), what);
    let stage = open_stage(path)?;
    let mut prims = Vec::new();
    stage
        .traverse(PrimPredicate::DEFAULT.with_instance_proxies(true), |p| prims.push(p.as_str().to_string()))
        .map_err(|e| bad(e.to_string()))?;
    let root = match stage.default_prim() {
        Some(r) => format!("/{}", r.as_str()),
        None => prims
            .iter()
            .find(|p| p.matches('/').count() == 1)
            .cloned()
            .ok_or_else(|| bad("the stage has no root prim".into()))?,
    };
    let (start, frames) = frame_range(&stage, path)?;
    let fps = stage.time_codes_per_second();
    let is_plant = |p: &str| -> Result<bool> {
        let t = stage.prim(p).type_name().map_err(|e| bad(format!("{p}: {e}")))?;
        Ok(t.is_some_and(|t| t.as_str() == SKEL_ROOT))
    };
    let roots: Vec<String> = if is_plant(&root)? {
        vec![root.clone()]
    } else {
        let depth = root.matches('/').count() + 1;
        let children = prims.iter().filter(|p| p.starts_with(&format!("{root}/")) && p.matches('/').count() == depth);
        children.filter_map(|p| is_plant(p).map(|yes| yes.then(|| p.clone())).transpose()).collect::<Result<_>>()?
    };
    if roots.is_empty() {
        return Err(bad(format!("{root} is neither a plant from windcap bind nor a patch of them")));
    }
    let plants = roots
        .iter()
        .map(|r| read_plant(&stage, r, &prims, (start as f64, frames, fps), path, roots.len() > 1))
        .collect::<Result<Vec<_>>>()?;
    Ok(RenderAsset { start_time_code: start, frames, fps, plants })
}

/// Reads the plant at the prim `root` of `stage` over `frames` frames from `start`; in a patch
/// (`prefix`) its meshes' names start with the plant's.
fn read_plant(
    stage: &Stage,
    root: &str,
    prims: &[String],
    (start, frames, fps): (f64, usize, f64),
    path: &Path,
    prefix: bool,
) -> Result<RenderedPlant> {
    let bad = |what: String| Error::invalid(path.display(), what);
    let get = |attr: &str| value(stage, attr, path);
    let skeleton_prim = format!("{root}/{SKELETON_PRIM}");
    let skel_transform = match get(&format!("{skeleton_prim}.{XFORM_OP_TRANSFORM}"))? {
        Some(Value::Matrix4d(m)) => matrix(&m),
        _ => Matrix4::identity(),
    };
    let world_from_skel = world_transform(stage, root, path)? * skel_transform;
    let skeleton = skeleton_from_prim(stage, &skeleton_prim, (start, frames, fps), path)?;
    let joints = skeleton.joints.len();
    let mut meshes = Vec::new();
    for prim in prims.iter().filter(|p| p.starts_with(&format!("{root}/{GEOM_PRIM}/"))) {
        // The mesh as the importer reads any USD mesh (its UV set, its material), in its own
        // space: skinning takes it from there by its geomBindTransform.
        let Some(read) = read_mesh_points(stage, prim, || Ok(Matrix4::identity()), path)? else { continue };
        let MeshPoints { mut mesh, sources, authored } = read;
        let a = |n: &str| get(&format!("{prim}.{n}"));
        let (Some(Value::IntVec(ji)), Some(Value::FloatVec(jw))) = (a(JOINT_INDICES)?, a(JOINT_WEIGHTS)?) else {
            return Err(bad(format!("{prim}: not bound to the skeleton (no joint indices and weights)")));
        };
        // Vertex interpolation: the element size is the influences per authored point.
        let k = (ji.len() / authored.max(1)).max(1);
        if ji.len() != authored * k || jw.len() != ji.len() || ji.iter().any(|&j| j < 0 || j as usize >= joints) {
            return Err(bad(format!("{prim}: joint indices and weights do not match its {authored} points")));
        }
        let geom_bind = match a(GEOM_BIND_TRANSFORM)? {
            Some(Value::Matrix4d(m)) => matrix(&m),
            _ => Matrix4::identity(),
        };
        mesh.material.get_or_insert(Material { base_color: [0.6; 3], double_sided: true, ..Material::default() });
        if prefix {
            mesh.name = format!("{}_{}", root.rsplit('/').next().unwrap_or("plant"), mesh.name);
        }
        mesh.validate(path)?;
        let slots = |s: u32| (s as usize * k)..(s as usize + 1) * k;
        let weights = Weights {
            element_size: k,
            joint_indices: sources.iter().flat_map(|&s| ji[slots(s)].iter().map(|&j| j as u32)).collect(),
            joint_weights: sources.iter().flat_map(|&s| jw[slots(s)].iter().copied()).collect(),
        };
        meshes.push(SkinnedMesh { triangles: mesh.triangles(), mesh, weights, geom_bind });
    }
    if meshes.is_empty() {
        return Err(bad(format!("{root}/Geom holds no bound mesh: render a plant from windcap bind")));
    }
    Ok(RenderedPlant { prim: root.to_string(), skeleton, world_from_skel, meshes })
}

impl RenderAsset {
    /// The box every plant fills over the whole clip, world space.
    pub fn clip_bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        let mut all = crate::bounds::Bounds::default();
        for p in &self.plants {
            if let Some((a, b)) = clip_bounds(&p.skeleton, &p.world_from_skel, p.skinning_inputs()) {
                all.add(a);
                all.add(b);
            }
        }
        (Vector3::from(all.lo), Vector3::from(all.hi))
    }

    /// Every plant's meshes, in plant order.
    pub fn meshes(&self) -> impl Iterator<Item = &SkinnedMesh> {
        self.plants.iter().flat_map(|p| &p.meshes)
    }

    /// Every mesh's points at frame `frame` (0 is the stage's first), in world space, in the
    /// order of [`RenderAsset::meshes`].
    pub fn deform(&self, frame: usize) -> Vec<Vec<[f32; 3]>> {
        self.plants.iter().flat_map(|p| p.deform(frame.min(self.frames - 1))).collect()
    }
}

impl RenderedPlant {
    /// Every mesh's points at frame `frame`, in world space.
    pub fn deform(&self, frame: usize) -> Vec<Vec<[f32; 3]>> {
        skin_meshes_at(&self.skeleton, frame, &self.world_from_skel, self.skinning_inputs())
    }

    /// Each mesh's rest points, weights and `geomBindTransform`: what skinning takes.
    fn skinning_inputs(&self) -> impl Iterator<Item = (&[[f32; 3]], &Weights, &Matrix4<f64>)> + Clone {
        self.meshes.iter().map(|m| (m.mesh.points.as_slice(), &m.weights, &m.geom_bind))
    }
}
