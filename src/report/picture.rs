//! `report.png`: the capture report's errors over the clip's first frame, each terminal group's
//! features outlined in its colour and coloured by how much of their motion the rig misses.

use std::path::Path;

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_filled_rect_mut, draw_hollow_polygon_mut};
use imageproc::point::Point;
use imageproc::rect::Rect;

use crate::error::Result;
use crate::palette::group_colour;
use crate::report::Report;

/// The colour of a rig error `t` as a share of the feature's own motion: green (none), through
/// yellow (half), to red (the whole motion or more).
fn error_colour(t: f64) -> Rgb<u8> {
    let t = t.clamp(0.0, 1.0);
    let (r, g) = if t < 0.5 { (2.0 * t, 1.0) } else { (1.0, 2.0 - 2.0 * t) };
    Rgb([(255.0 * r).round() as u8, (220.0 * g).round() as u8, 40])
}

/// Writes `report.png`: over `background`, each terminal group's features at frame 0
/// (`features`: their id, group and position) outlined by their convex hull in the group's
/// colour, and each feature coloured by the rig's RMS error as a share of the feature's own RMS
/// motion (`at` gives a feature's frame-0 position by id), green (reproduced) to red (none of
/// its motion, or worse); a colour bar of that scale at the bottom left.
pub fn write_report_png(
    path: &Path,
    background: RgbImage,
    report: &Report,
    at: &dyn Fn(usize) -> Option<[f32; 2]>,
) -> Result<()> {
    let mut img = background;
    let mut groups: Vec<usize> = report.per_feature.iter().map(|f| f.group).collect();
    groups.sort_unstable();
    groups.dedup();
    for g in groups {
        let points: Vec<Point<i32>> = report
            .per_feature
            .iter()
            .filter(|f| f.group == g)
            .filter_map(|f| at(f.id))
            .map(|p| Point::new(p[0].round() as i32, p[1].round() as i32))
            .collect();
        let mut hull = imageproc::geometry::convex_hull(points);
        hull.dedup();
        if hull.len() >= 3 {
            let poly: Vec<Point<f32>> = hull.iter().map(|p| Point::new(p.x as f32, p.y as f32)).collect();
            draw_hollow_polygon_mut(&mut img, &poly, Rgb(group_colour(g)));
            let shifted: Vec<Point<f32>> = poly.iter().map(|p| Point::new(p.x + 1.0, p.y)).collect();
            draw_hollow_polygon_mut(&mut img, &shifted, Rgb(group_colour(g)));
        }
    }
    for f in &report.per_feature {
        let Some(p) = at(f.id) else { continue };
        let centre = (p[0].round() as i32, p[1].round() as i32);
        draw_filled_circle_mut(&mut img, centre, 4, Rgb([0, 0, 0]));
        draw_filled_circle_mut(&mut img, centre, 3, error_colour(f.rms_px / f.motion_rms_px.max(1e-3)));
    }
    let (w, h) = (img.width() as i32, img.height() as i32);
    let (bar_w, bar_h) = ((w / 4).max(16), 6);
    let (x0, y0) = (4, h - bar_h - 4);
    if y0 > 0 {
        draw_filled_rect_mut(
            &mut img,
            Rect::at(x0 - 1, y0 - 1).of_size(bar_w as u32 + 2, bar_h as u32 + 2),
            Rgb([0, 0, 0]),
        );
        for k in 0..bar_w {
            let colour = error_colour(k as f64 / (bar_w - 1) as f64);
            draw_filled_rect_mut(&mut img, Rect::at(x0 + k, y0).of_size(1, bar_h as u32), colour);
        }
    }
    crate::footage::write_image(path, &img.into())
}
