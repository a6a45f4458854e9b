//! A patch of plants as USD, instanced: an `Xform` root (kind `assembly`) holding, as abstract
//! `class` prims that nothing draws, the patch's prototypes (each a reference to the bound
//! plant with its layer time offset, so its animation runs `time_offset` frames ahead, and its
//! `lod` variant selection; one whose sway strength is not the footage's points its
//! `Skeleton` at its own `SkelAnimation`, a reference to one of the shared sway animations at
//! the same offset) and the sway animations themselves; then every plant, an `instanceable`
//! prim referencing its prototype, with only its place, yaw and scale of its own. USD composes
//! each prototype once for all its instances, so the patch's text grows by a few lines a plant.

use std::path::Path;

use crate::error::Result;
use crate::model::Transform;
use crate::usd::skel::{variant_selection, write_animation_prim};
use crate::usd::tokens::{
    ANIMATION_SOURCE, KIND, SKELETON_PRIM, XFORM, XFORM_OP_ORDER, XFORM_OP_ROTATE_Y, XFORM_OP_SCALE,
    XFORM_OP_TRANSLATE, make_identifier,
};
use crate::usd::usda::{Lines, Metadata, Specifier, Timing, array, f64_text, quoted, write_header};

/// The name of a prototype's own animation prim.
pub const WIND_PRIM: &str = "Wind";
/// The class holding the prototypes.
pub const PROTOTYPES_PRIM: &str = "Prototypes";
/// The class holding the shared sway animations.
pub const ANIMATIONS_PRIM: &str = "Animations";

/// One prototype as USD holds it.
#[derive(Debug, Clone)]
pub struct PrototypeUsd<'a> {
    pub name: &'a str,
    /// The `lod` variant selected.
    pub lod: &'a str,
    /// The plant's animation runs this many frames ahead of the patch's time.
    pub time_offset: usize,
    /// The shared sway animation it plays, where it has one.
    pub animation: Option<&'a str>,
}

/// One plant of the patch as USD holds it.
#[derive(Debug, Clone)]
pub struct PatchInstanceUsd<'a> {
    pub name: &'a str,
    pub prototype: &'a str,
    pub position: [f64; 3],
    pub yaw_deg: f64,
    pub scale: f64,
}

/// A shared sway animation: its joints and a local pose at each of the plant's time codes.
#[derive(Debug, Clone)]
pub struct SwayUsd<'a> {
    pub name: &'a str,
    pub joints: &'a [String],
    pub local: &'a [Vec<Transform>],
}

/// What goes into the patch's `.usda`.
#[derive(Debug, Clone)]
pub struct PatchUsd<'a> {
    /// The root prim's name; made a valid identifier.
    pub name: &'a str,
    /// The bound plant, as the patch refers to it.
    pub plant_reference: &'a str,
    pub timing: Timing,
    pub prototypes: Vec<PrototypeUsd<'a>>,
    pub animations: Vec<SwayUsd<'a>>,
    pub instances: Vec<PatchInstanceUsd<'a>>,
}

/// ` (offset = -o)`: a reference's layer offset running its time `o` frames ahead.
fn offset(o: usize) -> String {
    match o {
        0 => String::new(),
        o => format!(" (offset = -{o})"),
    }
}

/// The `.usda` text of the patch `p`.
pub fn patch_usda(p: &PatchUsd) -> String {
    let root = make_identifier(p.name);
    let mut l = Lines::default();
    write_header(&mut l, &root, "windcap: a patch of plants moving in captured wind", Some(p.timing));
    l.prim(Specifier::Def, Some(XFORM), &root, &[Metadata::entry(KIND, quoted("assembly"))], |l| {
        if !p.animations.is_empty() {
            l.prim(Specifier::Class, None, ANIMATIONS_PRIM, &[], |l| {
                for a in &p.animations {
                    write_animation_prim(
                        l,
                        &make_identifier(a.name),
                        a.joints,
                        a.local.iter(),
                        p.timing.start_time_code,
                    );
                }
            });
            l.line("");
        }
        l.prim(Specifier::Class, None, PROTOTYPES_PRIM, &[], |l| {
            for (k, q) in p.prototypes.iter().enumerate() {
                if k > 0 {
                    l.line("");
                }
                let name = make_identifier(q.name);
                let metadata = [
                    Metadata::entry("prepend references", format!("@{}@{}", p.plant_reference, offset(q.time_offset))),
                    variant_selection(q.lod),
                ];
                l.prim(Specifier::Def, None, &name, &metadata, |l| {
                    let Some(a) = q.animation else { return };
                    l.prim(Specifier::Over, None, SKELETON_PRIM, &[], |l| {
                        l.rel(ANIMATION_SOURCE, &format!("/{root}/{PROTOTYPES_PRIM}/{name}/{WIND_PRIM}"));
                    });
                    let shared = format!("</{root}/{ANIMATIONS_PRIM}/{}>{}", make_identifier(a), offset(q.time_offset));
                    let metadata = [Metadata::entry("prepend references", shared)];
                    l.prim(Specifier::Def, None, WIND_PRIM, &metadata, |_| {});
                });
            }
        });
        for i in &p.instances {
            l.line("");
            let metadata = [
                Metadata::entry("instanceable", "true"),
                Metadata::entry(
                    "prepend references",
                    format!("</{root}/{PROTOTYPES_PRIM}/{}>", make_identifier(i.prototype)),
                ),
            ];
            l.prim(Specifier::Def, None, &make_identifier(i.name), &metadata, |l| {
                let [x, y, z] = i.position;
                l.attr(
                    "double3",
                    XFORM_OP_TRANSLATE,
                    format!("({}, {}, {})", f64_text(x), f64_text(y), f64_text(z)),
                    &[],
                );
                l.attr("double", XFORM_OP_ROTATE_Y, f64_text(i.yaw_deg), &[]);
                let s = f64_text(i.scale);
                l.attr("double3", XFORM_OP_SCALE, format!("({s}, {s}, {s})"), &[]);
                let order = array([XFORM_OP_TRANSLATE, XFORM_OP_ROTATE_Y, XFORM_OP_SCALE].iter().map(|t| quoted(t)));
                l.attr("uniform token[]", XFORM_OP_ORDER, order, &[]);
            });
        }
    });
    l.into_text()
}

/// Writes the patch `p` to `path`, atomically.
pub fn write_patch_usda(path: &Path, p: &PatchUsd) -> Result<()> {
    let text = patch_usda(p);
    crate::output::write_atomic(path, |w| w.write_all(text.as_bytes()))
}
