//! The skeleton as a UsdSkel asset: a `SkelRoot` (the default prim, kind `component`) with a
//! variant set `lod`, one variant per cut, each holding a `Skeleton` with its `SkelAnimation`
//! and the replica, a `Points` prim per terminal group rigidly bound to its tip joint. It is
//! written from `skeleton.json`'s content, so what windcap reads back is what USD holds.

use std::path::Path;

use nalgebra::Vector3;

use crate::error::Result;
use crate::skeleton::animation::Transform;
use crate::skeleton::json::SkeletonFile;
use crate::usd::tokens::{
    ANIMATION_PRIM, LOD_VARIANT_SET, POINTS, REPLICA_PRIM, SKEL_ANIMATION, SKEL_BINDING_API, SKEL_ROOT, SKELETON,
    SKELETON_PRIM, XFORM, make_identifier,
};
use crate::usd::usda::{Lines, Timing, array, f32_text, float3, matrix4d, quatf, quoted, write_header};

/// What goes into `skeleton.usda`.
#[derive(Debug, Clone)]
pub struct Asset<'a> {
    /// The root prim's name; made a valid identifier.
    pub name: String,
    /// The levels of detail, the default first; they share their timing.
    pub variants: Vec<&'a SkeletonFile>,
}

/// The local transforms of `file` at every time sample its `.usda` holds: the animation, as
/// many times over as its cycle repeats.
pub fn sampled_local(file: &SkeletonFile) -> Vec<Vec<Transform>> {
    let repeats = file.cycle.as_ref().map_or(1, |c| c.repeats.max(1));
    let cycle: Vec<Vec<Transform>> =
        file.animation.iter().map(|a| a.local.iter().map(Transform::from).collect()).collect();
    (0..repeats).flat_map(|_| cycle.iter().cloned()).collect()
}

/// The `.usda` text of `asset`.
pub fn skeleton_usda(asset: &Asset) -> String {
    let root = make_identifier(&asset.name);
    let first = asset.variants.first();
    let frames = first.map_or(0, |s| s.animation.len() * s.cycle.as_ref().map_or(1, |c| c.repeats.max(1)));
    let mut l = Lines::default();
    write_header(
        &mut l,
        &root,
        "windcap: a plant skeleton and its animation, read off footage of the plant in wind",
        first.map(|s| Timing { start_time_code: s.start_time_code, frames, fps: s.fps }),
    );
    l.open(format!("def {SKEL_ROOT} {} (", quoted(&root)));
    l.line("kind = \"component\"");
    if let Some(default) = first {
        l.open("variants = {").line(format!("string {LOD_VARIANT_SET} = {}", quoted(&default.variant))).close("}");
    }
    l.line(format!("prepend variantSets = {}", quoted(LOD_VARIANT_SET)));
    l.close(")").open("{");
    l.open(format!("variantSet {} = {{", quoted(LOD_VARIANT_SET)));
    for s in &asset.variants {
        l.open(format!("{} {{", quoted(&s.variant)));
        write_skeleton(&mut l, &root, s);
        l.close("}");
    }
    l.close("}");
    l.close("}");
    l.into_text()
}

/// A skeleton's joints and poses, as the `Skeleton` and `SkelAnimation` prims hold them.
#[derive(Debug, Clone, Copy)]
pub struct SkelTables<'a> {
    pub joints: &'a [String],
    /// World transforms at the bind pose.
    pub bind: &'a [Transform],
    /// Local transforms at the rest pose.
    pub rest: &'a [Transform],
    /// Per frame, local transforms.
    pub local: &'a [Vec<Transform>],
}

/// Writes a `Skeleton` prim named [`SKELETON_PRIM`] under `/root`, with its `SkelAnimation`
/// sampled at `start_time_code` onwards, one sample per frame. `extra` is written inside the
/// Skeleton's body (a transform, say).
pub fn write_skeleton_prims(l: &mut Lines, root: &str, t: &SkelTables, start_time_code: i64, extra: &[String]) {
    let joints = array(t.joints.iter().map(|j| quoted(j)));
    let skeleton_path = format!("/{root}/{SKELETON_PRIM}");
    l.open(format!("def {SKELETON} {} (", quoted(SKELETON_PRIM)));
    l.line(format!("prepend apiSchemas = [{}]", quoted(SKEL_BINDING_API)));
    l.close(")").open("{");
    l.line(format!(
        "uniform matrix4d[] bindTransforms = {}",
        array(t.bind.iter().map(|t| matrix4d(&t.rotation, &t.translation)))
    ));
    l.line(format!("uniform token[] joints = {joints}"));
    l.line(format!(
        "uniform matrix4d[] restTransforms = {}",
        array(t.rest.iter().map(|t| matrix4d(&t.rotation, &t.translation)))
    ));
    l.line(format!("rel skel:animationSource = <{skeleton_path}/{ANIMATION_PRIM}>"));
    for e in extra {
        l.line(e);
    }
    l.line("");
    write_animation_prim(l, ANIMATION_PRIM, t.joints, t.local, start_time_code);
    l.close("}");
}

/// Writes a `SkelAnimation` prim `name` over `joints`, sampled at `start_time_code` onwards,
/// one sample per pose of `local`.
pub fn write_animation_prim(
    l: &mut Lines,
    name: &str,
    joints: &[String],
    local: &[Vec<Transform>],
    start_time_code: i64,
) {
    l.line(format!("def {SKEL_ANIMATION} {}", quoted(name))).open("{");
    l.line(format!("uniform token[] joints = {}", array(joints.iter().map(|j| quoted(j)))));
    let time = |f: usize| start_time_code + f as i64;
    l.open("quatf[] rotations.timeSamples = {");
    for (f, frame) in local.iter().enumerate() {
        l.line(format!("{}: {},", time(f), array(frame.iter().map(|x| quatf(&x.rotation)))));
    }
    l.close("}");
    l.open("half3[] scales.timeSamples = {");
    let ones = array(joints.iter().map(|_| "(1, 1, 1)".to_string()));
    for f in 0..local.len() {
        l.line(format!("{}: {ones},", time(f)));
    }
    l.close("}");
    l.open("float3[] translations.timeSamples = {");
    for (f, frame) in local.iter().enumerate() {
        l.line(format!("{}: {},", time(f), array(frame.iter().map(|x| float3(&x.translation)))));
    }
    l.close("}");
    l.close("}");
}

fn write_skeleton(l: &mut Lines, root: &str, s: &SkeletonFile) {
    let skeleton_path = format!("/{root}/{SKELETON_PRIM}");
    let names: Vec<String> = s.joints.iter().map(|j| j.name.clone()).collect();
    let bind: Vec<Transform> = s.bind_transforms.iter().map(Transform::from).collect();
    let rest: Vec<Transform> = s.rest_transforms.iter().map(Transform::from).collect();
    let local = sampled_local(s);
    let tables = SkelTables { joints: &names, bind: &bind, rest: &rest, local: &local };
    write_skeleton_prims(l, root, &tables, s.start_time_code, &[]);
    l.line("");
    let point_width = 4.0 * s.scene_units_per_pixel;
    l.line(format!("def {XFORM} {}", quoted(REPLICA_PRIM))).open("{");
    for (tip, j) in s.joints.iter().enumerate() {
        let (Some(points), Some(label)) = (&j.replica_points, j.terminal_label) else { continue };
        if points.is_empty() {
            continue;
        }
        let points: Vec<Vector3<f64>> = points.iter().map(|p| Vector3::from(*p)).collect();
        let colour = crate::cluster::pictures::group_colour(label).map(|c| f64::from(c) / 255.0);
        let (mut lo, mut hi) = (points[0], points[0]);
        for p in &points {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let half = Vector3::repeat(0.5 * point_width);
        l.open(format!("def {POINTS} {} (", quoted(&format!("g{label}"))));
        l.line(format!("prepend apiSchemas = [{}]", quoted(SKEL_BINDING_API)));
        l.close(")").open("{");
        l.line(format!("float3[] extent = [{}, {}]", float3(&(lo - half)), float3(&(hi + half))));
        l.line(format!("point3f[] points = {}", array(points.iter().map(float3))));
        l.open(format!(
            "color3f[] primvars:displayColor = [({}, {}, {})] (",
            f32_text(colour[0]),
            f32_text(colour[1]),
            f32_text(colour[2])
        ));
        l.line("interpolation = \"constant\"").close(")");
        l.line(format!(
            "matrix4d primvars:skel:geomBindTransform = {}",
            matrix4d(&nalgebra::UnitQuaternion::identity(), &Vector3::zeros())
        ));
        l.open(format!("int[] primvars:skel:jointIndices = [{tip}] ("));
        l.line("elementSize = 1").line("interpolation = \"constant\"").close(")");
        l.open("float[] primvars:skel:jointWeights = [1] (");
        l.line("elementSize = 1").line("interpolation = \"constant\"").close(")");
        l.line(format!("rel skel:skeleton = <{skeleton_path}>"));
        l.line(format!("float[] widths = {}", array(points.iter().map(|_| f32_text(point_width)))));
        l.close("}");
    }
    l.close("}");
}

/// Writes `asset` to `path`, atomically.
pub fn write_skeleton_usda(path: &Path, asset: &Asset) -> Result<()> {
    let text = skeleton_usda(asset);
    crate::output::write_atomic(path, |w| w.write_all(text.as_bytes()))
}

/// Writes the skeleton asset `file` (with its levels of detail) as `path` and its
/// `skeleton.json` content beside it, named after it (`skeleton.usda` and `skeleton.json`,
/// `loop.usda` and `loop.json`), each atomically.
pub fn write_skeleton_asset(path: &Path, name: &str, file: &SkeletonFile) -> Result<()> {
    crate::output::write_json(&path.with_extension("json"), file)?;
    write_skeleton_usda(path, &Asset { name: name.to_string(), variants: file.variants().collect() })
}
