//! `skeleton.png`: the skeleton as the USD holds it, projected back onto the clip's first frame
//! (the paper's Figure 6): each terminal group's 95% ellipse, the fixed-length branches, and the
//! path each tip joint takes over the clip.

use std::path::Path;

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_line_segment_mut};
use nalgebra::Vector3;

use crate::error::Result;
use crate::palette::group_colour;
use crate::skeleton::topology::NodeKind;
use crate::skeleton::{JointKind, SkeletonFit};

/// The image position (pixels) of scene point `p`, ignoring its depth.
fn to_image(s: &SkeletonFit, p: &Vector3<f64>) -> (f32, f32) {
    ((p.x / s.units_per_pixel + s.base_px[0]) as f32, (s.base_px[1] - p.y / s.units_per_pixel) as f32)
}

fn thick_line(img: &mut RgbImage, a: (f32, f32), b: (f32, f32), colour: Rgb<u8>) {
    for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)] {
        draw_line_segment_mut(img, (a.0 + dx, a.1 + dy), (b.0 + dx, b.1 + dy), colour);
    }
}

/// Draws `s` at frame 0 over `background` and writes it to `path`.
pub fn write_skeleton_png(path: &Path, background: RgbImage, s: &SkeletonFit) -> Result<()> {
    let mut img = background;
    let a = &s.animation;
    for (node, n) in s.nodes.iter().enumerate() {
        let NodeKind::Terminal { label, .. } = &n.kind else { continue };
        let colour = Rgb(group_colour(*label));
        if let Some(e) = s.ellipses[node][0] {
            let point = |k: usize| {
                let t = std::f64::consts::TAU * k as f64 / 64.0;
                let (u, v) = (e.semi_axes[0] * t.cos(), e.semi_axes[1] * t.sin());
                let (c, sn) = (e.angle.cos(), e.angle.sin());
                ((e.centre.x + c * u - sn * v) as f32, (e.centre.y + sn * u + c * v) as f32)
            };
            for k in 0..64 {
                draw_line_segment_mut(&mut img, point(k), point(k + 1), colour);
            }
        }
        if let Some(tip) = (0..a.joints.len()).position(|k| a.joints[k].kind == JointKind::Tip && a.nodes[k] == node) {
            for w in a.world.windows(2) {
                draw_line_segment_mut(
                    &mut img,
                    to_image(s, &w[0][tip].translation),
                    to_image(s, &w[1][tip].translation),
                    colour,
                );
            }
        }
    }
    let bone = Rgb([255, 255, 255]);
    for (k, j) in a.joints.iter().enumerate() {
        if j.kind == JointKind::Branch {
            let w = a.world[0][k];
            let end = w.translation + w.rotation * Vector3::new(0.0, j.length, 0.0);
            thick_line(&mut img, to_image(s, &w.translation), to_image(s, &end), bone);
        }
    }
    for (k, j) in a.joints.iter().enumerate() {
        let (x, y) = to_image(s, &a.world[0][k].translation);
        let centre = (x.round() as i32, y.round() as i32);
        draw_filled_circle_mut(&mut img, centre, 4, Rgb([0, 0, 0]));
        let colour = match (j.kind, &s.nodes[a.nodes[k]].kind) {
            (JointKind::Tip, NodeKind::Terminal { label, .. }) => Rgb(group_colour(*label)),
            _ => bone,
        };
        draw_filled_circle_mut(&mut img, centre, 3, colour);
    }
    crate::footage::write_image(path, &img.into())
}
