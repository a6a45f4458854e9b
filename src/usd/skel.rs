//! The skeleton as a UsdSkel asset: a `SkelRoot` (the default prim, kind `component`) with a
//! variant set `lod`, one variant per level of detail, each holding a `Skeleton` with its
//! `SkelAnimation` and the replica, a `Points` prim per terminal group rigidly bound to its tip
//! joint. It is written from the skeleton model, as `skeleton.json` is, so what windcap reads
//! back is what USD holds.

use std::path::Path;

use nalgebra::Vector3;

use crate::error::Result;
use crate::model::{Skeleton, Transform};
use crate::usd::tokens::{
    ANIMATION_PRIM, ANIMATION_SOURCE, API_SCHEMAS, BIND_TRANSFORMS, DISPLAY_COLOR, ELEMENT_SIZE, EXTENT,
    GEOM_BIND_TRANSFORM, INTERPOLATION, JOINT_INDICES, JOINT_WEIGHTS, JOINTS, KIND, LOD_VARIANT_SET, POINTS,
    POINTS_ATTR, REPLICA_PRIM, REST_TRANSFORMS, ROTATIONS, SCALES, SKEL_ANIMATION, SKEL_BINDING_API, SKEL_ROOT,
    SKELETON, SKELETON_PRIM, SKELETON_REL, TRANSLATIONS, WIDTHS, XFORM, make_identifier,
};
use crate::usd::usda::{
    Lines, Metadata, Specifier, Timing, array, f32_text, f32x3, float3, quatf, quoted, transform_matrix4d, write_header,
};

/// The `.usda` text of `skeleton` (its levels of detail the `lod` variants, itself the
/// default) under a root prim named `name` (made a valid identifier).
pub fn skeleton_usda(name: &str, skeleton: &Skeleton) -> String {
    let root = make_identifier(name);
    let mut l = Lines::default();
    write_header(
        &mut l,
        &root,
        "windcap: a plant skeleton and its animation, read off footage of the plant in wind",
        Some(Timing {
            start_time_code: skeleton.start_time_code,
            frames: skeleton.sampled_frames(),
            fps: skeleton.fps,
        }),
    );
    let metadata = [
        asset_info(&root),
        Metadata::entry(KIND, quoted("component")),
        variant_selection(&skeleton.variant),
        Metadata::entry("prepend variantSets", quoted(LOD_VARIANT_SET)),
    ];
    l.prim(Specifier::Def, Some(SKEL_ROOT), &root, &metadata, |l| {
        let variants: Vec<&Skeleton> = skeleton.variants().collect();
        l.variant_set(LOD_VARIANT_SET, variants.iter().map(|v| v.variant.as_str()), |l, name| {
            let v = variants.iter().find(|v| v.variant == name).expect("a variant per level");
            write_skeleton_prims(l, &root, v);
            l.line("");
            write_replica(l, &root, v);
        });
    });
    l.into_text()
}

/// The `assetInfo` of a root prim named `name`: its name and windcap's provenance record.
pub fn asset_info(name: &str) -> Metadata {
    let mut entries = vec![format!("string name = {}", quoted(name))];
    entries.extend(crate::usd::usda::provenance_entries());
    Metadata::Dictionary("assetInfo", entries)
}

/// The `variants = { string lod = "..." }` metadata selecting `variant`.
pub fn variant_selection(variant: &str) -> Metadata {
    Metadata::Dictionary("variants", vec![format!("string {LOD_VARIANT_SET} = {}", quoted(variant))])
}

/// `prepend apiSchemas = [...]`.
pub fn api_schemas(schemas: &[&str]) -> Metadata {
    Metadata::entry(&format!("prepend {API_SCHEMAS}"), array(schemas.iter().map(|s| quoted(s))))
}

/// The metadata of a primvar: its element size and interpolation.
pub fn primvar_metadata(element_size: usize, interpolation: &str) -> [Metadata; 2] {
    [Metadata::entry(ELEMENT_SIZE, element_size), Metadata::entry(INTERPOLATION, quoted(interpolation))]
}

/// Writes the `Skeleton` prim named [`SKELETON_PRIM`] under `/root` for `s`, with its
/// `SkelAnimation` sampled from its start time code onwards, one sample per frame (every repeat
/// of a loop's cycle).
pub fn write_skeleton_prims(l: &mut Lines, root: &str, s: &Skeleton) {
    let skeleton_path = format!("/{root}/{SKELETON_PRIM}");
    let joints = s.joint_names();
    l.prim(Specifier::Def, Some(SKELETON), SKELETON_PRIM, &[api_schemas(&[SKEL_BINDING_API])], |l| {
        l.attr("uniform matrix4d[]", BIND_TRANSFORMS, array(s.bind_transforms.iter().map(transform_matrix4d)), &[]);
        l.attr("uniform token[]", JOINTS, array(joints.iter().map(|j| quoted(j))), &[]);
        l.attr("uniform matrix4d[]", REST_TRANSFORMS, array(s.rest_transforms.iter().map(transform_matrix4d)), &[]);
        l.rel(ANIMATION_SOURCE, &format!("{skeleton_path}/{ANIMATION_PRIM}"));
        l.line("");
        write_animation_prim(l, ANIMATION_PRIM, &joints, s.sampled_local(), s.start_time_code);
    });
}

/// Writes a `SkelAnimation` prim `name` over `joints`, sampled at `start_time_code` onwards,
/// one sample per pose of `local`.
pub fn write_animation_prim<'a>(
    l: &mut Lines,
    name: &str,
    joints: &[String],
    local: impl Iterator<Item = &'a Vec<Transform>> + Clone,
    start_time_code: i64,
) {
    l.prim(Specifier::Def, Some(SKEL_ANIMATION), name, &[], |l| {
        l.attr("uniform token[]", JOINTS, array(joints.iter().map(|j| quoted(j))), &[]);
        let time = |f: usize| start_time_code + f as i64;
        let rotations = local.clone().enumerate().map(|(f, p)| (time(f), array(p.iter().map(|x| quatf(&x.rotation)))));
        l.time_samples("quatf[]", ROTATIONS, rotations);
        // Constant over the clip: written once, not at every time code. No joint scales; a
        // fixed-length rig's translations move only where a root does.
        l.attr("half3[]", SCALES, array(joints.iter().map(|_| "(1, 1, 1)".to_string())), &[]);
        let text = |p: &Vec<Transform>| array(p.iter().map(|x| float3(f32x3(&x.translation))));
        // Compared as the single-precision values written, each formatted once.
        let values = |p: &Vec<Transform>| p.iter().map(|x| f32x3(&x.translation)).collect::<Vec<_>>();
        let first = local.clone().next();
        let constant = first.filter(|f| {
            let v = values(f);
            local.clone().all(|p| values(p) == v)
        });
        match constant {
            Some(constant) => {
                l.attr("float3[]", TRANSLATIONS, text(constant), &[]);
            }
            None => {
                l.time_samples("float3[]", TRANSLATIONS, local.enumerate().map(|(f, p)| (time(f), text(p))));
            }
        }
    });
}

/// The replica: each terminal group's features as a `Points` prim bound rigidly to its tip.
fn write_replica(l: &mut Lines, root: &str, s: &Skeleton) {
    let skeleton_path = format!("/{root}/{SKELETON_PRIM}");
    let point_width = 4.0 * s.scene_units_per_pixel;
    l.prim(Specifier::Def, Some(XFORM), REPLICA_PRIM, &[], |l| {
        for (tip, j) in s.joints.iter().enumerate() {
            let (Some(points), Some(label)) = (&j.replica_points, j.terminal_label) else { continue };
            if points.is_empty() {
                continue;
            }
            let points: Vec<Vector3<f64>> = points.iter().map(|p| Vector3::from(*p)).collect();
            let colour = crate::palette::group_colour(label).map(|c| f64::from(c) / 255.0);
            let b = crate::bounds::Bounds::of(points.iter().map(|&p| p.into()));
            let (lo, hi) = (Vector3::from(b.lo), Vector3::from(b.hi));
            let half = Vector3::repeat(0.5 * point_width);
            let name = format!("g{label}");
            l.prim(Specifier::Def, Some(POINTS), &name, &[api_schemas(&[SKEL_BINDING_API])], |l| {
                let extent = format!("[{}, {}]", float3(f32x3(&(lo - half))), float3(f32x3(&(hi + half))));
                l.attr("float3[]", EXTENT, extent, &[]);
                l.attr("point3f[]", POINTS_ATTR, array(points.iter().map(|p| float3(f32x3(p)))), &[]);
                let colour = format!("[({}, {}, {})]", f32_text(colour[0]), f32_text(colour[1]), f32_text(colour[2]));
                l.attr("color3f[]", DISPLAY_COLOR, colour, &[Metadata::entry(INTERPOLATION, quoted("constant"))]);
                l.attr("matrix4d", GEOM_BIND_TRANSFORM, transform_matrix4d(&Transform::identity()), &[]);
                l.attr("int[]", JOINT_INDICES, format!("[{tip}]"), &primvar_metadata(1, "constant"));
                l.attr("float[]", JOINT_WEIGHTS, "[1]", &primvar_metadata(1, "constant"));
                l.rel(SKELETON_REL, &skeleton_path);
                l.attr("float[]", WIDTHS, array(points.iter().map(|_| f32_text(point_width))), &[]);
            });
        }
    });
}

/// Writes the skeleton asset `skeleton` (with its levels of detail) as `path` under a root
/// prim named `name`, and its `skeleton.json` content beside it, named after it
/// (`skeleton.usda` and `skeleton.json`, `loop.usda` and `loop.json`), each atomically.
pub fn write_skeleton_asset(path: &Path, name: &str, skeleton: &Skeleton) -> Result<()> {
    crate::output::write_json(&path.with_extension("json"), skeleton)?;
    let text = skeleton_usda(name, skeleton);
    crate::output::write_atomic(path, |w| w.write_all(text.as_bytes()))
}
