//! `windcap bind` (a plant mesh bound to a skeleton asset: USD, glTF, baked frames) and
//! `windcap synth-mesh` (a procedural target shrub in every format windcap reads).

use std::fmt;
use std::path::{Path, PathBuf};

use nalgebra::Matrix4;
use serde_json::json;

use crate::error::{Error, Result};
use crate::mesh::Model;
use crate::mesh::gltf_out::{GltfSkin, write_glb};
use crate::output::relative_path;
use crate::pipeline::outcome::{Outcome, Summary, files_in, outcome};
use crate::pipeline::{folder_of, usda_output};
use crate::plant::{PlantGraph, compute_plant_graph};
use crate::skeleton::Skeleton;
use crate::skin::bind::{Placement, bind_model, compute_placement};
use crate::skin::retarget::{Drive, Retarget, compute_structure_weights, match_branches, motion_kept, retarget};
use crate::skin::weights::{WeightOptions, Weights};
use crate::skin::wholeness::{Wholeness, measure_wholeness};
use crate::usd::binding::{BoundLevel, BoundPlantUsd, write_bound_usda};

/// `windcap bind`'s choices.
#[derive(Debug, Clone, PartialEq)]
pub struct BindOptions {
    /// The skeleton asset (`.usda`; the `.json` beside it is read).
    pub skeleton: PathBuf,
    pub mesh: PathBuf,
    /// The bound plant, `.usda`.
    pub out: PathBuf,
    pub placement: Placement,
    /// The plant's own branches or the captured skeleton.
    pub retarget: Retarget,
    /// How points bind to the captured skeleton's bones, with [`Retarget::Capture`].
    pub weights: WeightOptions,
    /// Write the skeleton in instead of referencing the skeleton asset.
    pub flatten: bool,
    /// Also a skinned, animated `.glb` here.
    pub gltf: Option<PathBuf>,
    /// Also the skinned points at these clip frames (0 is the first), as PLY.
    pub bake_frames: Vec<usize>,
    /// The folder of the baked frames (default: beside `out`).
    pub bake_dir: Option<PathBuf>,
    /// The root prim's name.
    pub name: String,
}

impl BindOptions {
    /// Binds `mesh` to `skeleton` into `out` with the default placement, weights and name.
    pub fn new(skeleton: PathBuf, mesh: PathBuf, out: PathBuf) -> Self {
        Self {
            skeleton,
            mesh,
            out,
            placement: crate::skin::bind::DEFAULT_PLACEMENT,
            retarget: crate::skin::retarget::DEFAULT_RETARGET,
            weights: WeightOptions::default(),
            flatten: false,
            gltf: None,
            bake_frames: Vec::new(),
            bake_dir: None,
            name: DEFAULT_NAME.into(),
        }
    }
}

/// The bound plant's root prim name when none is given.
pub const DEFAULT_NAME: &str = "PlantAnim";

/// What `windcap bind` did.
pub struct BindSummary {
    /// The plant's own skeleton asset, when it has one.
    pub skeleton_asset: Option<PathBuf>,
    pub retarget: Retarget,
    /// The plant graph's branches and leaves.
    pub branches: usize,
    pub leaves: usize,
    /// Whether the bound plant stays whole as it moves (its first level of detail).
    pub wholeness: Wholeness,
    /// With [`Retarget::Structure`]: the median share of its captured joint's motion a branch keeps.
    pub motion_kept: Option<f64>,
    pub meshes: usize,
    pub points: usize,
    pub influences: usize,
    pub joints: usize,
    pub levels: usize,
    pub out: PathBuf,
    pub picture: Option<PathBuf>,
    pub gltf: Option<PathBuf>,
    pub baked: Vec<PathBuf>,
}

impl fmt::Display for BindSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "bind: {} meshes, {} points, up to {} influences each, to {} joints ({} level(s) of detail) -> {}",
            self.meshes,
            self.points,
            self.influences,
            self.joints,
            self.levels,
            self.out.display()
        )?;
        let w = &self.wholeness;
        let pct = |x: f64| 100.0 * x;
        write!(
            f,
            "\nbind: {} branches and {} leaves, retargeted by {}; as it moves, touching pieces part by {:.2}% of its height (99th percentile), edges stretch {:.2}% (leaves {:.2}%), leaves move {:.2}% off the wood they grow from (99th percentile), the foot moves {:.2}%, points move {:.2}% (95th percentile), {:.0}% of the branches move",
            self.branches,
            self.leaves,
            match self.retarget {
                Retarget::Structure => "its own structure",
                Retarget::Capture => "the captured skeleton",
            },
            pct(w.separation_p99),
            pct(w.stretch_p99),
            pct(w.leaf_stretch_p99),
            pct(w.stalk_p99),
            pct(w.foot),
            pct(w.motion_p95),
            pct(w.branches_moving)
        )?;
        if let Some(k) = self.motion_kept {
            write!(f, ", keeping {:.0}% of their captured joints' motion (median)", pct(k))?;
        }
        Ok(())
    }
}

impl Summary for BindSummary {
    fn outcome(&self) -> Outcome {
        let counts = json!({
            "meshes": self.meshes,
            "points": self.points,
            "influences": self.influences,
            "joints": self.joints,
            "levels_of_detail": self.levels,
            "retarget": self.retarget,
            "branches": self.branches,
            "leaves": self.leaves,
            "wholeness": self.wholeness,
            "motion_kept": self.motion_kept,
        });
        let mut outputs = vec![self.out.clone()];
        outputs.extend(self.skeleton_asset.iter().flat_map(|a| crate::pipeline::outcome::with_json(a)));
        outputs.extend(self.picture.clone());
        outputs.extend(self.gltf.clone());
        outputs.extend(self.baked.iter().cloned());
        outcome("bind", outputs, counts)
    }
}

/// Reads the skeleton and the mesh `o` names and binds them.
pub fn bind(o: &BindOptions) -> Result<BindSummary> {
    usda_output(&o.out, "out", "the bound plant")?;
    let read = crate::profile::begin("read");
    let skeleton = crate::usd::skel_read::read_skeleton_asset(&o.skeleton)?;
    let mut model = crate::mesh::read_mesh(&o.mesh)?;
    // Placed here, in the model read, so that bind_loaded has nothing to copy.
    let (out_dir, folder) = texture_folder(o);
    crate::output::create_dir(&out_dir)?;
    crate::mesh::images::place_images_in(&mut model, &out_dir, &folder)?;
    drop(read);
    bind_loaded(&skeleton, &model, o)
}

/// The bound plant's folder and, inside it, the folder its textures from elsewhere (or
/// embedded in a GLB, packed in a USDZ) are written into: `NAME_textures`.
fn texture_folder(o: &BindOptions) -> (PathBuf, String) {
    let stem = o.out.file_stem().map_or_else(|| "plant".into(), |s| s.to_string_lossy().into_owned());
    (folder_of(&o.out), format!("{stem}_textures"))
}

/// The file `NAME_what` beside the bound plant `NAME.usda`.
fn beside(out: &Path, what: &str) -> PathBuf {
    let stem = out.file_stem().map_or_else(|| "plant".into(), |s| s.to_string_lossy().into_owned());
    out.with_file_name(format!("{stem}_{what}"))
}

/// Where a plant bound by its own structure keeps its skeleton: `NAME_skeleton.usda` beside it.
pub fn own_skeleton_asset(out: &Path) -> PathBuf {
    beside(out, "skeleton.usda")
}

/// Every level of detail's skeleton and weights (each mesh's), and with
/// [`Retarget::Structure`] each level's drives: the captured skeleton `placed` on the mesh
/// itself, or the plant's own, retargeted from it.
#[allow(clippy::type_complexity)]
fn bind_levels(
    placed: &Skeleton,
    model: &Model,
    graph: &PlantGraph,
    o: &BindOptions,
) -> Result<(Vec<Skeleton>, Vec<Vec<Weights>>, Option<Vec<Vec<Drive>>>)> {
    Ok(match o.retarget {
        Retarget::Capture => {
            let levels: Vec<Skeleton> = placed.variants().map(Skeleton::level_alone).collect();
            let _weights = crate::profile::begin("weights");
            let weights = levels.iter().map(|s| bind_model(s, model, &o.weights)).collect::<Result<_>>()?;
            (levels, weights, None)
        }
        Retarget::Structure => {
            // One structure, one binding; each level of detail drives it by its own joints.
            let retargeting = crate::profile::begin("retarget");
            let drives: Vec<Vec<Drive>> = placed.variants().map(|s| match_branches(graph, s)).collect();
            let levels: Vec<Skeleton> = placed.variants().zip(&drives).map(|(s, d)| retarget(graph, s, d)).collect();
            drop(retargeting);
            let weights = crate::profile::stage("weights", || vec![compute_structure_weights(graph); levels.len()]);
            (levels, weights, Some(drives))
        }
    })
}

/// Binds `model` to every level of detail of `skeleton` (read from `o.skeleton`) and writes
/// what `o` asks for.
pub fn bind_loaded(skeleton: &Skeleton, model: &Model, o: &BindOptions) -> Result<BindSummary> {
    crate::skin::bake::check_frames(skeleton, &o.bake_frames)?;
    // One placement for every level of detail: they share the scene frame of the footage. It
    // is baked into the joints, so the skeleton sits in the mesh's space with no transform of
    // its own.
    let world_from_skel = compute_placement(skeleton, model, &o.placement)?;
    let placed = skeleton.placed(&world_from_skel).ok_or_else(|| {
        Error::option(
            "world_from_skel",
            "not a similarity: windcap bakes the fit into the joints, which turn, move and scale evenly only",
        )
    })?;
    let graph = crate::profile::stage("graph", || compute_plant_graph(model))?;
    let (levels, weights, drives) = bind_levels(&placed, model, &graph, o)?;
    let measure = crate::profile::begin("measure");
    let wholeness = measure_wholeness(model, &levels[0], &weights[0], &graph);
    let motion_kept = drives.as_ref().map(|d| motion_kept(&graph, &levels[0], &placed, &d[0]));
    drop(measure);
    let _write = crate::profile::begin("write");
    let (out_dir, folder) = texture_folder(o);
    crate::output::create_dir(&out_dir)?;
    let model = &*crate::mesh::images::place_images(model, &out_dir, &folder)?;
    // The retargeted skeleton is the plant's own: an asset of its own beside the plant, which the
    // plant refers to (and `windcap scatter` reads) as it would the captured one.
    let (asset, world_from_skel) = match o.retarget {
        Retarget::Capture => (o.skeleton.clone(), world_from_skel),
        Retarget::Structure => {
            let path = own_skeleton_asset(&o.out);
            let mut own = levels[0].clone();
            own.levels_of_detail = levels[1..].to_vec();
            let name = format!("{}Skeleton", o.name);
            crate::profile::stage("skeleton asset", || crate::usd::skel::write_skeleton_asset(&path, &name, &own))?;
            (path, Matrix4::identity())
        }
    };
    let skeleton_asset = relative_path(&out_dir, &asset).display().to_string();
    // Where the plant reaches over the clip, at every level of detail.
    let identity = Matrix4::identity();
    let reach = levels.iter().zip(&weights).filter_map(|(skeleton, weights)| {
        let meshes = model.meshes.iter().zip(weights).map(|(m, w)| (m.points.as_slice(), w, &identity));
        crate::skin::lbs::clip_bounds(skeleton, &identity, meshes)
    });
    let reach = reach.reduce(|(alo, ahi), (blo, bhi)| {
        (std::array::from_fn(|c| alo[c].min(blo[c])), std::array::from_fn(|c| ahi[c].max(bhi[c])))
    });
    let usd = BoundPlantUsd {
        name: o.name.clone(),
        levels: levels.iter().zip(&weights).map(|(skeleton, weights)| BoundLevel { skeleton, weights }).collect(),
        // The skeleton file's joints are its own; placed anywhere else they are written in.
        skeleton_reference: (!o.flatten && world_from_skel == Matrix4::identity()).then(|| skeleton_asset.clone()),
        skeleton_asset,
        world_from_skel,
        model,
        out_dir: &out_dir,
        reach,
    };
    crate::profile::stage("usda", || write_bound_usda(&o.out, &usd))?;
    if let Some(glb) = &o.gltf {
        let skin = GltfSkin { skeleton: &levels[0], weights: &weights[0] };
        crate::profile::stage("glb", || write_glb(glb, model, Some(&skin)))?;
    }
    let bake_dir = o.bake_dir.clone().unwrap_or_else(|| out_dir.clone());
    let baked = crate::skin::bake::write_baked_frames(&levels[0], model, &weights[0], &o.bake_frames, &bake_dir)?;
    let picture = match &drives {
        Some(d) => {
            let path = beside(&o.out, "retarget.png");
            crate::profile::stage("picture", || {
                crate::skin::pictures::write_retarget_picture(&path, &graph, model, &placed, &d[0])
            })?;
            Some(path)
        }
        None => None,
    };
    let skeleton_asset = (o.retarget == Retarget::Structure).then_some(asset);
    Ok(BindSummary {
        skeleton_asset,
        retarget: o.retarget,
        branches: graph.branches.len(),
        leaves: graph.leaf_pieces.iter().filter(|&&l| l).count(),
        wholeness,
        motion_kept,
        picture,
        meshes: model.meshes.len(),
        points: model.point_count(),
        // Up to: a rigid binding has one.
        influences: weights[0].iter().map(|w| w.element_size).max().unwrap_or(o.weights.max_influences),
        joints: levels[0].joints.len(),
        levels: levels.len(),
        out: o.out.clone(),
        gltf: o.gltf.clone(),
        baked,
    })
}

/// What `windcap synth-mesh` wrote.
pub struct TargetSummary {
    pub points: usize,
    pub triangles: usize,
    pub meshes: usize,
    pub out: PathBuf,
}

impl fmt::Display for TargetSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "synth-mesh: {} points, {} triangles in {} meshes -> {}",
            self.points,
            self.triangles,
            self.meshes,
            self.out.join("shrub.{obj,glb,ply,usda}").display()
        )
    }
}

impl Summary for TargetSummary {
    fn outcome(&self) -> Outcome {
        let counts = json!({ "points": self.points, "triangles": self.triangles, "meshes": self.meshes });
        outcome(
            "synth-mesh",
            files_in(
                &self.out,
                &[
                    "shrub.obj",
                    "shrub.mtl",
                    "shrub.glb",
                    "shrub.ply",
                    "shrub.usda",
                    "textures/bark.png",
                    "textures/bark_normal.png",
                    "textures/leaf.png",
                ],
            ),
            counts,
        )
    }
}

/// Makes the target shrub and writes it as OBJ, GLB, PLY and USD into `out`; the USD's leaves
/// as a point instancer when `instanced_leaves`.
pub fn synth_mesh(
    o: &crate::synth::target::TargetOptions,
    out: &Path,
    instanced_leaves: bool,
) -> Result<TargetSummary> {
    let model = crate::synth::target::make_target(o)?;
    crate::output::create_dir(out)?;
    // The generated textures as files, for the OBJ and the USD (the GLB embeds them).
    let model = crate::mesh::images::place_images(&model, out, "textures")?;
    crate::mesh::obj::write_obj(&out.join("shrub.obj"), &model)?;
    write_glb(&out.join("shrub.glb"), &model, None)?;
    let merged = Model { meshes: vec![crate::model::mesh::merge(&model.meshes)] };
    crate::mesh::ply::write_ply(&out.join("shrub.ply"), &merged, true)?;
    match instanced_leaves {
        false => crate::usd::binding::write_mesh_usda(&out.join("shrub.usda"), &model, "Shrub")?,
        true => {
            let (bark, prototypes, cards) = crate::synth::target::make_target_instanced(o)?;
            let bark = crate::mesh::images::place_images(&bark, out, "textures")?;
            let prototypes = Model { meshes: prototypes };
            let prototypes = crate::mesh::images::place_images(&prototypes, out, "textures")?;
            let f = |v: f64| v as f32;
            let instancer = crate::usd::binding::PointInstancerUsd {
                name: "leaves".into(),
                prototypes: &prototypes.meshes,
                proto_indices: cards.iter().map(|c| c.prototype as u32).collect(),
                positions: cards.iter().map(|c| [f(c.at.x), f(c.at.y), f(c.at.z)]).collect(),
                orientations: cards
                    .iter()
                    .map(|c| [f(c.rotation.w), f(c.rotation.i), f(c.rotation.j), f(c.rotation.k)])
                    .collect(),
                scales: cards.iter().map(|c| [1.0, f(c.stretch), 1.0]).collect(),
            };
            crate::usd::binding::write_mesh_usda_instanced(&out.join("shrub.usda"), &bark, "Shrub", &[instancer])?;
        }
    }
    Ok(TargetSummary {
        points: model.point_count(),
        triangles: model.meshes.iter().map(crate::mesh::Mesh::triangle_count).sum(),
        meshes: model.meshes.len(),
        out: out.to_path_buf(),
    })
}
