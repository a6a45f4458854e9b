//! A patch of plants as USD: an `Xform` root (kind `assembly`) whose children each reference
//! the bound plant, with the instance's own layer time offset (the plant's animation runs
//! `time_offset` frames ahead), its `lod` variant selection and its place, yaw and scale as
//! transform ops. An instance whose sway strength is not the footage's gets its own
//! `SkelAnimation` beside the referenced plant, and its `Skeleton` is pointed at it.

use std::path::Path;

use crate::error::Result;
use crate::skeleton::Transform;
use crate::usd::skel::{variant_selection, write_animation_prim};
use crate::usd::tokens::{
    ANIMATION_SOURCE, KIND, SKELETON_PRIM, XFORM, XFORM_OP_ORDER, XFORM_OP_ROTATE_Y, XFORM_OP_SCALE,
    XFORM_OP_TRANSLATE, make_identifier,
};
use crate::usd::usda::{Lines, Metadata, Specifier, Timing, array, f64_text, quoted, write_header};

/// The name of an instance's own animation prim.
pub const WIND_PRIM: &str = "Wind";

/// One instance of the patch as USD holds it.
#[derive(Debug, Clone)]
pub struct PatchInstanceUsd<'a> {
    pub name: &'a str,
    pub position: [f64; 3],
    pub yaw_deg: f64,
    pub scale: f64,
    /// The plant's animation runs this many frames ahead of the patch's time.
    pub time_offset: usize,
    /// The `lod` variant selected.
    pub lod: &'a str,
    /// Its own animation, where it has one: the joints and a local pose per patch frame.
    pub animation: Option<(&'a [String], &'a [Vec<Transform>])>,
}

/// What goes into the patch's `.usda`.
#[derive(Debug, Clone)]
pub struct PatchUsd<'a> {
    /// The root prim's name; made a valid identifier.
    pub name: &'a str,
    /// The bound plant, as the patch refers to it.
    pub plant_reference: &'a str,
    pub timing: Timing,
    pub instances: Vec<PatchInstanceUsd<'a>>,
}

/// The `.usda` text of the patch `p`.
pub fn patch_usda(p: &PatchUsd) -> String {
    let root = make_identifier(p.name);
    let mut l = Lines::default();
    write_header(&mut l, &root, "windcap: a patch of plants moving in captured wind", Some(p.timing));
    l.prim(Specifier::Def, Some(XFORM), &root, &[Metadata::entry(KIND, quoted("assembly"))], |l| {
        for (k, i) in p.instances.iter().enumerate() {
            if k > 0 {
                l.line("");
            }
            let name = make_identifier(i.name);
            let offset = match i.time_offset {
                0 => String::new(),
                o => format!(" (offset = -{o})"),
            };
            let metadata = [
                Metadata::entry("prepend references", format!("@{}@{offset}", p.plant_reference)),
                variant_selection(i.lod),
            ];
            l.prim(Specifier::Def, None, &name, &metadata, |l| {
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
                if let Some((joints, local)) = i.animation {
                    l.line("");
                    l.prim(Specifier::Over, None, SKELETON_PRIM, &[], |l| {
                        l.rel(ANIMATION_SOURCE, &format!("/{root}/{name}/{WIND_PRIM}"));
                    });
                    l.line("");
                    write_animation_prim(l, WIND_PRIM, joints, local.iter(), p.timing.start_time_code);
                }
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
