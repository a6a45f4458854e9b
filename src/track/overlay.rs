//! Pictures of the tracks: each frame with every feature as a dot and a short trail, and the
//! same dots on black, as in the paper's accompanying video (green dots on black).

use std::path::Path;

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_line_segment_mut};

use crate::error::Result;
use crate::footage::{Clip, map_frames, write_image};
use crate::output::create_dir;
use crate::track::Tracks;

/// How many past frames a trail shows.
const TRAIL_FRAMES: usize = 8;

/// A colour per feature, spread around the hue circle, bright enough to read on leaves.
fn feature_colour(id: usize) -> Rgb<u8> {
    let hue = (id as f32 * 0.618_034).fract() * 6.0;
    let x = 1.0 - (hue % 2.0 - 1.0).abs();
    let (r, g, b) = match hue as usize {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    Rgb([(255.0 * r) as u8, (255.0 * g) as u8, (255.0 * b) as u8])
}

fn draw(img: &mut RgbImage, tracks: &Tracks, t: usize, colour: &dyn Fn(usize) -> Rgb<u8>) {
    for f in &tracks.features {
        let Some(p) = f.positions[t] else { continue };
        let c = colour(f.id);
        let first = t.saturating_sub(TRAIL_FRAMES);
        for w in f.positions[first..=t].windows(2) {
            if let [Some(a), Some(b)] = w {
                draw_line_segment_mut(img, (a[0], a[1]), (b[0], b[1]), c);
            }
        }
        draw_filled_circle_mut(img, (p[0].round() as i32, p[1].round() as i32), 2, c);
    }
}

/// Writes `dir/overlay/NAME.png` (the frame with dots and trails) and `dir/dots/NAME.png`
/// (green dots on black) for every frame of `clip`.
pub fn write_overlays(clip: &Clip, tracks: &Tracks, dir: &Path) -> Result<()> {
    let (overlay_dir, dots_dir) = (dir.join("overlay"), dir.join("dots"));
    create_dir(&overlay_dir)?;
    create_dir(&dots_dir)?;
    map_frames(clip, "overlay", |frame| {
        let mut over = frame.to_rgb8();
        draw(&mut over, tracks, frame.index, &feature_colour);
        write_image(&overlay_dir.join(format!("{}.png", frame.name)), &over.into())?;
        let mut dots = RgbImage::new(frame.width as u32, frame.height as u32);
        draw(&mut dots, tracks, frame.index, &|_| Rgb([40, 255, 60]));
        write_image(&dots_dir.join(format!("{}.png", frame.name)), &dots.into())
    })?;
    Ok(())
}
