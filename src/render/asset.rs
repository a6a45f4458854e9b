//! The bound plant, or a patch of them, as the renderer sees it: read from the `.usda` that
//! `windcap bind` or `windcap scatter` wrote (through the `openusd` crate: references, their
//! time offsets and variant selections composed), and deformed at any frame by windcap's own
//! linear blend skinning, which matches UsdSkel's.

use std::path::Path;

use nalgebra::{Matrix4, Quaternion, UnitQuaternion, Vector3};
use openusd::sdf::Value;
use openusd::usd::{PrimPredicate, SchemaBase, Stage, TimeCode};

use crate::error::{Error, Result};
use crate::skin::lbs::{skin_points_lbs, skinning_transforms};
use crate::skin::weights::Weights;

/// One skinned mesh.
#[derive(Debug, Clone)]
pub struct SkinnedMesh {
    pub name: String,
    pub points: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    pub colour: [f32; 3],
    pub weights: Weights,
    pub geom_bind: Matrix4<f64>,
}

/// One plant: its skeleton's animation and its meshes.
#[derive(Debug, Clone)]
pub struct Plant {
    /// Its root prim.
    pub prim: String,
    pub parents: Vec<Option<usize>>,
    pub bind: Vec<Matrix4<f64>>,
    /// `[frame][joint]` local transforms, at the stage's frames.
    pub local: Vec<Vec<Matrix4<f64>>>,
    /// The skeleton's placement, the plant's own (a patch's instance) included.
    pub world_from_skel: Matrix4<f64>,
    pub meshes: Vec<SkinnedMesh>,
}

/// What is rendered: the stage's timing and its plants.
#[derive(Debug, Clone)]
pub struct Asset {
    pub start_time_code: i64,
    pub frames: usize,
    pub fps: f64,
    pub plants: Vec<Plant>,
}

fn matrix(m: &openusd::gf::Matrix4d) -> Matrix4<f64> {
    Matrix4::from_row_slice(&m.0).transpose()
}

/// Reads the bound plant or the patch at `path`: its default prim is a `SkelRoot` holding
/// `Skeleton` (with its animation) and `Geom` meshes bound to it, or a prim whose children are
/// such plants.
pub fn read_asset(path: &Path) -> Result<Asset> {
    let bad = |what: String| Error::invalid(path.display(), what);
    let stage = crate::mesh::usd::open_stage(path)?;
    let mut prims = Vec::new();
    stage.traverse(PrimPredicate::DEFAULT, |p| prims.push(p.as_str().to_string())).map_err(|e| bad(e.to_string()))?;
    let root = match stage.default_prim() {
        Some(r) => format!("/{}", r.as_str()),
        None => prims
            .iter()
            .find(|p| p.matches('/').count() == 1)
            .cloned()
            .ok_or_else(|| bad("the stage has no root prim".into()))?,
    };
    let (start, end, fps) = (stage.start_time_code(), stage.end_time_code(), stage.time_codes_per_second());
    if !(end >= start && end - start < 1e7) {
        return Err(bad(format!("the stage's time codes run from {start} to {end}")));
    }
    let frames = (end - start).round() as usize + 1;
    let is_plant = |p: &str| -> Result<bool> {
        let t = stage.prim(p).type_name().map_err(|e| bad(format!("{p}: {e}")))?;
        Ok(t.is_some_and(|t| t.as_str() == "SkelRoot"))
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
        .map(|r| read_plant(&stage, r, &prims, start, frames, path, roots.len() > 1))
        .collect::<Result<Vec<_>>>()?;
    Ok(Asset { start_time_code: start.round() as i64, frames, fps, plants })
}

/// Reads the plant at the prim `root` of `stage` over `frames` frames from `start`; in a patch
/// (`prefix`) its meshes' names start with the plant's.
fn read_plant(
    stage: &Stage,
    root: &str,
    prims: &[String],
    start: f64,
    frames: usize,
    path: &Path,
    prefix: bool,
) -> Result<Plant> {
    let bad = |what: String| Error::invalid(path.display(), what);
    let get = |attr: &str| -> Result<Option<Value>> {
        stage.attribute(attr).get::<Value>().map_err(|e| bad(format!("{attr}: {e}")))
    };
    let skeleton = format!("{root}/Skeleton");
    let joints = match get(&format!("{skeleton}.joints"))? {
        Some(Value::TokenVec(t)) => t.iter().map(|t| t.as_str().to_string()).collect::<Vec<_>>(),
        _ => return Err(bad(format!("{skeleton} has no joints: is this a plant from windcap bind?"))),
    };
    let parents: Vec<Option<usize>> =
        joints.iter().map(|j| j.rfind('/').and_then(|i| joints.iter().position(|p| p == &j[..i]))).collect();
    let bind: Vec<Matrix4<f64>> = match get(&format!("{skeleton}.bindTransforms"))? {
        Some(Value::Matrix4dVec(m)) if m.len() == joints.len() => m.iter().map(matrix).collect(),
        _ => return Err(bad(format!("{skeleton}: bindTransforms do not match its {} joints", joints.len()))),
    };
    let skel_transform = match get(&format!("{skeleton}.xformOp:transform"))? {
        Some(Value::Matrix4d(m)) => matrix(&m),
        _ => Matrix4::identity(),
    };
    let world_from_skel = crate::mesh::usd::world(stage, root, path)? * skel_transform;
    let source = stage
        .relationship(format!("{skeleton}.skel:animationSource").as_str())
        .targets()
        .map_err(|e| bad(format!("{skeleton}.skel:animationSource: {e}")))?;
    let animation = source.first().map_or(format!("{skeleton}/Animation"), |p| p.as_str().to_string());
    let mut local = Vec::with_capacity(frames);
    for f in 0..frames {
        let time = TimeCode::new(start + f as f64);
        let at = |attr: &str| {
            stage
                .attribute(format!("{animation}.{attr}").as_str())
                .get_at::<Value>(time)
                .map_err(|e| bad(format!("{attr}: {e}")))
        };
        let (Some(Value::QuatfVec(r)), Some(Value::Vec3fVec(t))) = (at("rotations")?, at("translations")?) else {
            return Err(bad(format!("{animation} has no rotations and translations at time {}", start + f as f64)));
        };
        if r.len() != joints.len() || t.len() != joints.len() {
            return Err(bad(format!(
                "{animation}: {} rotations and {} translations for {} joints",
                r.len(),
                t.len(),
                joints.len()
            )));
        }
        local.push(
            r.iter()
                .zip(&t)
                .map(|(q, t)| {
                    let q = UnitQuaternion::from_quaternion(Quaternion::new(
                        q.w as f64, q.x as f64, q.y as f64, q.z as f64,
                    ));
                    q.to_homogeneous().append_translation(&Vector3::new(t.x as f64, t.y as f64, t.z as f64))
                })
                .collect(),
        );
    }
    let mut meshes = Vec::new();
    for prim in prims.iter().filter(|p| p.starts_with(&format!("{root}/Geom/"))) {
        let Some(mesh) = openusd::schemas::geom::Mesh::get(stage, prim.as_str()).map_err(|e| bad(e.to_string()))?
        else {
            continue;
        };
        let a = |n: &str| get(&format!("{prim}.{n}"));
        let (Some(Value::Vec3fVec(points)), Some(Value::IntVec(counts)), Some(Value::IntVec(indices))) =
            (a("points")?, a("faceVertexCounts")?, a("faceVertexIndices")?)
        else {
            return Err(bad(format!("{prim}: a mesh without points and faces")));
        };
        let (Some(Value::IntVec(ji)), Some(Value::FloatVec(jw))) =
            (a("primvars:skel:jointIndices")?, a("primvars:skel:jointWeights")?)
        else {
            return Err(bad(format!("{prim}: not bound to the skeleton (no joint indices and weights)")));
        };
        // Vertex interpolation: the element size is the influences per point.
        let k = if points.is_empty() { 1 } else { (ji.len() / points.len()).max(1) };
        if ji.len() != points.len() * k
            || jw.len() != ji.len()
            || ji.iter().any(|&j| j < 0 || j as usize >= joints.len())
        {
            return Err(bad(format!("{prim}: joint indices and weights do not match its {} points", points.len())));
        }
        let geom_bind = match a("primvars:skel:geomBindTransform")? {
            Some(Value::Matrix4d(m)) => matrix(&m),
            _ => Matrix4::identity(),
        };
        let mut triangles = Vec::new();
        let mut at = 0usize;
        for &c in &counts {
            let c = c.max(0) as usize;
            let f = indices.get(at..at + c).ok_or_else(|| bad(format!("{prim}: faces run past the indices")))?;
            if f.iter().any(|&i| i < 0 || i as usize >= points.len()) {
                return Err(bad(format!("{prim}: a face index is out of range")));
            }
            for q in 1..c.saturating_sub(1) {
                triangles.push([f[0] as u32, f[q] as u32, f[q + 1] as u32]);
            }
            at += c;
        }
        let colour = crate::mesh::usd::material_of(stage, mesh.prim(), path)?.map_or([0.6, 0.6, 0.6], |m| m.base_color);
        let mesh_name = prim.rsplit('/').next().unwrap_or("mesh");
        meshes.push(SkinnedMesh {
            name: match prefix {
                true => format!("{}_{mesh_name}", root.rsplit('/').next().unwrap_or("plant")),
                false => mesh_name.to_string(),
            },
            points: points.iter().map(|p| [p.x, p.y, p.z]).collect(),
            triangles,
            colour,
            weights: Weights {
                element_size: k,
                joint_indices: ji.iter().map(|&j| j as u32).collect(),
                joint_weights: jw,
            },
            geom_bind,
        });
    }
    if meshes.is_empty() {
        return Err(bad(format!("{root}/Geom holds no bound mesh: render a plant from windcap bind")));
    }
    Ok(Plant { prim: root.to_string(), parents, bind, local, world_from_skel, meshes })
}

impl Asset {
    /// The box the plant fills over the whole clip (every fifth frame, and the last), world space.
    pub fn clip_bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for f in (0..self.frames).step_by(5).chain([self.frames - 1]) {
            for p in self.deform(f).iter().flatten() {
                let v = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                lo = lo.inf(&v);
                hi = hi.sup(&v);
            }
        }
        (lo, hi)
    }

    /// Every plant's meshes, in plant order.
    pub fn meshes(&self) -> impl Iterator<Item = &SkinnedMesh> {
        self.plants.iter().flat_map(|p| &p.meshes)
    }

    /// Every mesh's points at frame `frame` (0 is the stage's first), in world space, in the
    /// order of [`Asset::meshes`].
    pub fn deform(&self, frame: usize) -> Vec<Vec<[f32; 3]>> {
        self.plants.iter().flat_map(|p| p.deform(frame.min(self.frames - 1))).collect()
    }
}

impl Plant {
    /// Every mesh's points at frame `frame`, in world space.
    pub fn deform(&self, frame: usize) -> Vec<Vec<[f32; 3]>> {
        let local = &self.local[frame];
        let mut world: Vec<Matrix4<f64>> = Vec::with_capacity(local.len());
        for (j, l) in local.iter().enumerate() {
            world.push(self.parents[j].map_or(*l, |p| world[p] * l));
        }
        let transforms: Vec<Matrix4<f64>> =
            skinning_transforms(&world, &self.bind).iter().map(|m| self.world_from_skel * m).collect();
        self.meshes.iter().map(|m| skin_points_lbs(&m.points, &m.weights, &transforms, &m.geom_bind)).collect()
    }
}
