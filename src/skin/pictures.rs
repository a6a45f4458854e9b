//! `NAME_retarget.png`, beside the bound plant `NAME.usda`: how the captured motion was mapped
//! onto the plant, for a TD to check at a glance. Left, the captured skeleton placed on the plant (its branches and its groups'
//! points), each captured joint in a colour of its own; right, the plant seen from the front,
//! every point in the colour of the captured joint that drives its branch, and the plant's own
//! branches drawn over it. Both panels share one frame: the mesh's, +Y up.

use std::path::Path;

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_line_segment_mut};
use nalgebra::Vector3;

use crate::error::Result;
use crate::mesh::Model;
use crate::model::Skeleton;
use crate::palette::group_colour;
use crate::plant::PlantGraph;
use crate::skin::retarget::Drive;
use crate::skin::weights::Bone;

/// Each panel's side, pixels.
const PANEL: u32 = 512;
const MARGIN: f64 = 16.0;
/// Points drawn per panel, at most.
const POINTS: usize = 200_000;

/// Writes the picture of `drives` (from [`crate::skin::retarget::match_branches`]) mapping the
/// placed captured skeleton `captured` onto `graph`, the graph of `model`.
pub fn write_retarget_picture(
    path: &Path,
    graph: &PlantGraph,
    model: &Model,
    captured: &Skeleton,
    drives: &[Drive],
) -> Result<()> {
    let (lo, hi) = model.bounds();
    let mut all = crate::bounds::Bounds { lo: lo.map(f64::from), hi: hi.map(f64::from) };
    let bones = crate::skin::bind::bones(captured);
    let replica = captured.joints.iter().filter_map(|j| j.replica_points.as_ref()).flatten().copied();
    bones.iter().flat_map(|b| [b.start.into(), b.end.into()]).chain(replica).for_each(|p| all.add(p));
    let (lo, hi) = (Vector3::from(all.lo), Vector3::from(all.hi));
    let side = PANEL as f64 - 2.0 * MARGIN;
    let scale = side / (hi.x - lo.x).max(hi.y - lo.y).max(1e-12);
    let at = |panel: u32, p: &Vector3<f64>| -> (f32, f32) {
        let x = MARGIN + (p.x - lo.x) * scale + 0.5 * (side - (hi.x - lo.x) * scale);
        let y = PANEL as f64 - MARGIN - (p.y - lo.y) * scale;
        ((x + (panel * PANEL) as f64) as f32, y as f32)
    };
    // A captured joint's colour: its place among the captured branches.
    let colour = |joint: usize| Rgb(group_colour(bones.iter().position(|b| b.joint == joint).unwrap_or(joint)));
    let mut img = RgbImage::from_pixel(2 * PANEL, PANEL, Rgb([24, 24, 28]));
    // Left: the capture, its groups' points in their branch's colour.
    for j in &captured.joints {
        let (Some(points), Some(parent)) = (&j.replica_points, j.parent) else { continue };
        for p in points {
            let (x, y) = at(0, &Vector3::from(*p));
            draw_filled_circle_mut(&mut img, (x.round() as i32, y.round() as i32), 2, colour(parent));
        }
    }
    for &Bone { joint: k, start: a, end: b } in &bones {
        for d in [-1.0f32, 0.0, 1.0] {
            let (p, q) = (at(0, &a), at(0, &b));
            draw_line_segment_mut(&mut img, (p.0 + d, p.1), (q.0 + d, q.1), colour(k));
            draw_line_segment_mut(&mut img, (p.0, p.1 + d), (q.0, q.1 + d), colour(k));
        }
        let (x, y) = at(0, &a);
        draw_filled_circle_mut(&mut img, (x.round() as i32, y.round() as i32), 3, Rgb([255, 255, 255]));
    }
    // Right: the plant, each point in its driver's colour, its own branches over it.
    let total = model.point_count();
    let step = total.div_ceil(POINTS).max(1);
    let mut n = 0usize;
    for (m, mesh) in model.meshes.iter().enumerate() {
        for (i, p) in mesh.points.iter().enumerate() {
            n += 1;
            if !n.is_multiple_of(step) {
                continue;
            }
            let driver = drives[graph.owners[m][i].branch as usize].joint;
            let (x, y) = at(1, &Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64));
            let (x, y) = (x.round() as i64, y.round() as i64);
            if (0..img.width() as i64).contains(&x) && (0..img.height() as i64).contains(&y) {
                img.put_pixel(x as u32, y as u32, colour(driver));
            }
        }
    }
    for b in &graph.branches {
        draw_line_segment_mut(&mut img, at(1, &b.base), at(1, &b.end), Rgb([250, 250, 250]));
    }
    let (x, y) = at(1, &graph.branches[0].base);
    draw_filled_circle_mut(&mut img, (x.round() as i32, y.round() as i32), 4, Rgb([255, 255, 255]));
    crate::footage::write_image(path, &img.into())
}
