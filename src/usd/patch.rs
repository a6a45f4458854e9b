//! A patch of plants as USD: an `Xform` root (kind `assembly`) whose children each reference
//! the bound plant, with the instance's own layer time offset (the plant's animation runs
//! `time_offset` frames ahead), its `lod` variant selection and its place, yaw and scale as
//! transform ops. An instance whose sway strength is not the footage's gets its own
//! `SkelAnimation` beside the referenced plant, and its `Skeleton` is pointed at it.

use std::path::Path;

use crate::author::Poses;
use crate::author::scatter::Instance;
use crate::error::Result;
use crate::usd::skel::write_animation_prim;
use crate::usd::tokens::{LOD_VARIANT_SET, SKELETON_PRIM, make_identifier};
use crate::usd::usda::{Lines, Timing, f64_text, quoted, write_header};

/// The name of an instance's own animation prim.
pub const WIND_PRIM: &str = "Wind";

/// An instance's own animation: the joints of its level of detail and a pose per patch frame.
#[derive(Debug, Clone)]
pub struct OwnAnimation {
    pub joints: Vec<String>,
    pub local: Poses,
}

/// What goes into the patch's `.usda`.
pub struct PatchAsset<'a> {
    /// The root prim's name; made a valid identifier.
    pub name: String,
    /// The bound plant, as the patch refers to it.
    pub plant_reference: String,
    pub timing: Timing,
    pub instances: &'a [Instance],
    /// Per instance, its own animation where it has one.
    pub animations: &'a [Option<OwnAnimation>],
}

/// The `.usda` text of `p`.
pub fn patch_usda(p: &PatchAsset) -> String {
    let root = make_identifier(&p.name);
    let mut l = Lines::default();
    write_header(&mut l, &root, "windcap: a patch of plants moving in captured wind", Some(p.timing));
    l.open(format!("def Xform {} (", quoted(&root))).line("kind = \"assembly\"").close(")").open("{");
    for (k, (i, own)) in p.instances.iter().zip(p.animations).enumerate() {
        if k > 0 {
            l.line("");
        }
        let name = make_identifier(&i.name);
        l.open(format!("def {} (", quoted(&name)));
        let offset = match i.time_offset {
            0 => String::new(),
            o => format!(" (offset = -{o})"),
        };
        l.line(format!("prepend references = @{}@{offset}", p.plant_reference));
        l.open("variants = {").line(format!("string {LOD_VARIANT_SET} = {}", quoted(&i.lod))).close("}");
        l.close(")").open("{");
        let [x, y, z] = i.position;
        l.line(format!("double3 xformOp:translate = ({}, {}, {})", f64_text(x), f64_text(y), f64_text(z)));
        l.line(format!("double xformOp:rotateY = {}", f64_text(i.yaw_deg)));
        let s = f64_text(i.scale);
        l.line(format!("double3 xformOp:scale = ({s}, {s}, {s})"));
        l.line("uniform token[] xformOpOrder = [\"xformOp:translate\", \"xformOp:rotateY\", \"xformOp:scale\"]");
        if let Some(a) = own {
            l.line("");
            l.line(format!("over {}", quoted(SKELETON_PRIM))).open("{");
            l.line(format!("rel skel:animationSource = </{root}/{name}/{WIND_PRIM}>"));
            l.close("}").line("");
            write_animation_prim(&mut l, WIND_PRIM, &a.joints, &a.local, p.timing.start_time_code);
        }
        l.close("}");
    }
    l.close("}");
    l.into_text()
}

/// Writes `p` to `path`, atomically.
pub fn write_patch_usda(path: &Path, p: &PatchAsset) -> Result<()> {
    let text = patch_usda(p);
    crate::output::write_atomic(path, |w| w.write_all(text.as_bytes()))
}
