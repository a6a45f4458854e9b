//! `NAME_wind.png`: each leaf joint's sway spectrum, the capture's (grey) beside the new wind's
//! (blue), with the fitted model's modes marked (red: its lightly damped modes; orange: the
//! frequency it responds to most), one panel a joint, frequency from 0 to 6 Hz (or Nyquist's)
//! left to right and four decades of power bottom to top.

use std::path::Path;

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_rect_mut, draw_line_segment_mut};
use imageproc::rect::Rect;
use nalgebra::Vector3;

use super::WindModel;
use super::fit::sways;
use crate::error::Result;
use crate::model::Skeleton;

const PANEL: (u32, u32) = (220, 130);
const COLUMNS: usize = 4;
const MOST_PANELS: usize = 16;
/// The highest frequency drawn, Hz.
const TOP_HZ: f64 = 6.0;
/// The segments the spectra are averaged over, seconds.
const SEGMENT_S: f64 = 4.0;
/// Modes damped less than this are marked.
const MARKED_DAMPING: f64 = 0.3;

/// The power spectrum of the velocity of `sway` at `fps`: Hann-windowed segments of
/// [`SEGMENT_S`] (half overlapping), averaged, at the segment's own frequencies up to Nyquist's.
/// Returns the frequencies (Hz) and the power at each.
pub fn velocity_spectrum(sway: &[Vector3<f64>], fps: f64) -> (Vec<f64>, Vec<f64>) {
    let velocity: Vec<Vector3<f64>> = sway.windows(2).map(|w| (w[1] - w[0]) * fps).collect();
    let n = ((SEGMENT_S * fps).round() as usize).min(velocity.len()).max(2);
    let hann: Vec<f64> = (0..n).map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos()).collect();
    let bins = n / 2 + 1;
    let mut power = vec![0.0; bins];
    let mut segments = 0;
    let mut start = 0;
    while start + n <= velocity.len() {
        let seg = &velocity[start..start + n];
        for (k, p) in power.iter_mut().enumerate() {
            let w = std::f64::consts::TAU * k as f64 / n as f64;
            let mut sum = Vector3::zeros();
            let mut sum_im = Vector3::zeros();
            for (i, v) in seg.iter().enumerate() {
                let (s, c) = (w * i as f64).sin_cos();
                sum += v * (c * hann[i]);
                sum_im -= v * (s * hann[i]);
            }
            *p += sum.norm_squared() + sum_im.norm_squared();
        }
        segments += 1;
        start += n / 2;
    }
    let freqs = (0..bins).map(|k| k as f64 * fps / n as f64).collect();
    (freqs, power.iter().map(|p| p / segments.max(1) as f64).collect())
}

/// The joints no other joint hangs from.
fn leaves(s: &Skeleton) -> Vec<usize> {
    (0..s.joints.len()).filter(|&j| !s.joints.iter().any(|k| k.parent == Some(j))).collect()
}

/// Writes the picture of `capture` (the skeleton fitted) beside `made` (its new wind; its own
/// level, the first) and the `model`'s modes.
pub fn write_wind_png(path: &Path, capture: &Skeleton, made: &Skeleton, model: &WindModel) -> Result<()> {
    let joints: Vec<usize> = leaves(capture).into_iter().take(MOST_PANELS).collect();
    let rows = joints.len().div_ceil(COLUMNS).max(1);
    let columns = joints.len().clamp(1, COLUMNS);
    let mut img = RgbImage::from_pixel(columns as u32 * PANEL.0, rows as u32 * PANEL.1, Rgb([255, 255, 255]));
    let (a, b) = (sways(capture).0, sways(made).0);
    let top = TOP_HZ.min(0.5 * capture.fps);
    for (slot, &j) in joints.iter().enumerate() {
        let x0 = (slot % COLUMNS) as f32 * PANEL.0 as f32;
        let y0 = (slot / COLUMNS) as f32 * PANEL.1 as f32;
        let (w, h) = (PANEL.0 as f32 - 12.0, PANEL.1 as f32 - 12.0);
        let (left, bottom) = (x0 + 6.0, y0 + 6.0 + h);
        draw_filled_rect_mut(
            &mut img,
            Rect::at(left as i32, (bottom - h) as i32).of_size(w as u32, h as u32),
            Rgb([246, 246, 242]),
        );
        let curves = [velocity_spectrum(&a[j], capture.fps), velocity_spectrum(&b[j], made.fps)];
        let highest = curves.iter().flat_map(|(_, p)| p.iter()).copied().fold(1e-300, f64::max).log10();
        let at = |f: f64, p: f64| {
            let y = ((p.max(1e-300).log10() - highest + 4.0) / 4.0).clamp(0.0, 1.0);
            (left + w * (f / top) as f32, bottom - h * y as f32)
        };
        if let Some(m) = model.levels.first().and_then(|l| l.joints.get(j)) {
            for mode in
                m.modes.iter().filter(|m| m.frequency_hz > 0.0 && m.frequency_hz < top && m.damping < MARKED_DAMPING)
            {
                let x = left + w * (mode.frequency_hz / top) as f32;
                draw_line_segment_mut(&mut img, (x, bottom), (x, bottom - h), Rgb([220, 60, 50]));
            }
            let x = left + w * (m.peak_hz / top).min(1.0) as f32;
            for dx in [-1.0, 0.0, 1.0] {
                draw_line_segment_mut(&mut img, (x + dx, bottom), (x + dx, bottom - 0.3 * h), Rgb([240, 150, 30]));
            }
        }
        for ((freqs, power), colour) in curves.iter().zip([Rgb([90, 90, 90]), Rgb([40, 110, 220])]) {
            let points: Vec<(f32, f32)> =
                freqs.iter().zip(power).filter(|(f, _)| **f <= top).map(|(f, p)| at(*f, *p)).collect();
            for pair in points.windows(2) {
                for dy in [0.0, 1.0] {
                    draw_line_segment_mut(&mut img, (pair[0].0, pair[0].1 + dy), (pair[1].0, pair[1].1 + dy), colour);
                }
            }
        }
    }
    crate::footage::write_image(path, &img.into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sway_at_one_frequency_peaks_there() {
        let fps = 25.0;
        let sway: Vec<Vector3<f64>> = (0..500)
            .map(|t| Vector3::new(0.0, 0.0, 0.1 * (std::f64::consts::TAU * 1.5 * t as f64 / fps).sin()))
            .collect();
        let (freqs, power) = velocity_spectrum(&sway, fps);
        let top = (0..power.len()).max_by(|&a, &b| power[a].total_cmp(&power[b])).unwrap();
        assert!((freqs[top] - 1.5).abs() < 0.26, "peak at {} Hz", freqs[top]);
        assert!(power[top] > 100.0 * power[power.len() - 1]);
    }
}
