//! The skeleton as a UsdSkel asset: a `SkelRoot` (the default prim, kind `component`) with a
//! variant set `lod`, one variant per cut, each holding a `Skeleton` with its `SkelAnimation`
//! and the replica, a `Points` prim per terminal group rigidly bound to its tip joint.

use std::path::Path;

use crate::error::Result;
use crate::skeleton::Skeleton;
use crate::skeleton::animation::{JointKind, Transform};
use crate::skeleton::topology::NodeKind;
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
    pub fps: f64,
    pub start_time_code: i64,
    /// The levels of detail, the default first: (variant name, skeleton).
    pub variants: Vec<(String, &'a Skeleton)>,
    /// The replica's point width, scene units.
    pub point_width: f64,
}

/// The `.usda` text of `asset`.
pub fn skeleton_usda(asset: &Asset) -> String {
    let root = make_identifier(&asset.name);
    let frames = asset.variants.first().map_or(0, |(_, s)| s.animation.local.len());
    let mut l = Lines::default();
    write_header(
        &mut l,
        &root,
        "windcap: a plant skeleton and its animation, read off footage of the plant in wind",
        Some(Timing { start_time_code: asset.start_time_code, frames, fps: asset.fps }),
    );
    l.open(format!("def {SKEL_ROOT} {} (", quoted(&root)));
    l.line("kind = \"component\"");
    if let Some((default, _)) = asset.variants.first() {
        l.open("variants = {").line(format!("string {LOD_VARIANT_SET} = {}", quoted(default))).close("}");
    }
    l.line(format!("prepend variantSets = {}", quoted(LOD_VARIANT_SET)));
    l.close(")").open("{");
    l.open(format!("variantSet {} = {{", quoted(LOD_VARIANT_SET)));
    for (name, s) in &asset.variants {
        l.open(format!("{} {{", quoted(name)));
        write_skeleton(&mut l, &root, s, asset);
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
    l.line(format!("def {SKEL_ANIMATION} {}", quoted(ANIMATION_PRIM))).open("{");
    l.line(format!("uniform token[] joints = {joints}"));
    let time = |f: usize| start_time_code + f as i64;
    l.open("quatf[] rotations.timeSamples = {");
    for (f, frame) in t.local.iter().enumerate() {
        l.line(format!("{}: {},", time(f), array(frame.iter().map(|x| quatf(&x.rotation)))));
    }
    l.close("}");
    l.open("half3[] scales.timeSamples = {");
    let ones = array(t.joints.iter().map(|_| "(1, 1, 1)".to_string()));
    for f in 0..t.local.len() {
        l.line(format!("{}: {ones},", time(f)));
    }
    l.close("}");
    l.open("float3[] translations.timeSamples = {");
    for (f, frame) in t.local.iter().enumerate() {
        l.line(format!("{}: {},", time(f), array(frame.iter().map(|x| float3(&x.translation)))));
    }
    l.close("}");
    l.close("}");
    l.close("}");
}

fn write_skeleton(l: &mut Lines, root: &str, s: &Skeleton, asset: &Asset) {
    let a = &s.animation;
    let skeleton_path = format!("/{root}/{SKELETON_PRIM}");
    let names: Vec<String> = a.joints.iter().map(|j| j.path.clone()).collect();
    let tables = SkelTables { joints: &names, bind: &a.world[0], rest: &a.local[0], local: &a.local };
    write_skeleton_prims(l, root, &tables, asset.start_time_code, &[]);
    l.line("");
    l.line(format!("def {XFORM} {}", quoted(REPLICA_PRIM))).open("{");
    for (node, points) in &s.replica {
        let NodeKind::Terminal { label, .. } = &s.nodes[*node].kind else { continue };
        let tip = a.joints.iter().position(|j| j.kind == JointKind::Tip { node: *node }).expect("a tip per terminal");
        let colour = crate::cluster::pictures::group_colour(*label).map(|c| f64::from(c) / 255.0);
        let (mut lo, mut hi) = (points[0], points[0]);
        for p in points {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let half = nalgebra::Vector3::repeat(0.5 * asset.point_width);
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
            matrix4d(&nalgebra::UnitQuaternion::identity(), &nalgebra::Vector3::zeros())
        ));
        l.open(format!("int[] primvars:skel:jointIndices = [{tip}] ("));
        l.line("elementSize = 1").line("interpolation = \"constant\"").close(")");
        l.open("float[] primvars:skel:jointWeights = [1] (");
        l.line("elementSize = 1").line("interpolation = \"constant\"").close(")");
        l.line(format!("rel skel:skeleton = <{skeleton_path}>"));
        l.line(format!("float[] widths = {}", array(points.iter().map(|_| f32_text(asset.point_width)))));
        l.close("}");
    }
    l.close("}");
}

/// Writes `asset` to `path`, atomically.
pub fn write_skeleton_usda(path: &Path, asset: &Asset) -> Result<()> {
    let text = skeleton_usda(asset);
    crate::output::write_atomic(path, |w| w.write_all(text.as_bytes()))
}
