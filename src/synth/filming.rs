//! Footage as a camera gives it, for held-out tests far from the clean default: a tripod that
//! shakes by a few pixels in the same wind, exposure that flickers as clouds pass, and scenery
//! behind the plant (out-of-focus vegetation, a fence post, the ground) in place of the plain
//! backdrop, and leaves blurred by their motion while the shutter is open. The encoding as H.264 is [`super::write_synth`]'s.
//!
//! The shake is a 2D similarity per frame (a shift and a small roll about the image centre),
//! the identity at frame 0, so the truth's frame-0 positions stay those of the unshaken camera;
//! the truth records it apart from the plant's own motion.

use std::f64::consts::TAU;

use crate::synth::raster::{Affine, BACKGROUND, value_noise};

/// The filming's choices.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Filming {
    /// The shake's amplitude, pixels (0: a locked-off camera).
    pub shake_px: f64,
    /// The exposure's flicker, a share of the frame's brightness (0: steady).
    pub flicker: f64,
    /// Scenery behind the plant in place of the plain backdrop.
    pub scenery: bool,
    /// How long the shutter stays open, a share of the frame interval: the plant's motion over
    /// it blurs each frame (0: sharp).
    pub shutter: f64,
}

/// A smooth, zero-mean wobble of unit amplitude over time `t` (seconds), from three sinusoids
/// at camera-shake rates with phases drawn from `seed`.
fn wobble(seed: u64, t: f64) -> f64 {
    let phase = |k: i64| std::f64::consts::PI * (1.0 + value_noise(seed, k as f64 * 7.31, 0.5));
    let rates = [0.9, 2.3, 4.1];
    let weights = [0.6, 0.3, 0.1];
    (0..3).map(|k| weights[k] * (TAU * rates[k] * t + phase(k as i64)).sin()).sum()
}

impl Filming {
    /// Footage as a camera gives it: a 3-pixel shake, 8% flicker, scenery, a half-open shutter.
    pub const AS_FILMED: Filming = Filming { shake_px: 3.0, flicker: 0.08, scenery: true, shutter: 0.5 };

    /// [`Filming::AS_FILMED`] or a locked-off camera over a plain backdrop, with the shake,
    /// flicker and scenery given overriding it.
    pub fn chosen(as_filmed: bool, shake_px: Option<f64>, flicker: Option<f64>, scenery: bool) -> Filming {
        let base = if as_filmed { Self::AS_FILMED } else { Self::default() };
        Filming {
            shake_px: shake_px.unwrap_or(base.shake_px),
            flicker: flicker.unwrap_or(base.flicker),
            scenery: scenery || base.scenery,
            shutter: base.shutter,
        }
    }

    /// The camera's motion at `frame`: the affine (a similarity) from frame 0's view to this
    /// frame's, about the image centre `(cx, cy)`.
    pub fn shake(&self, seed: u64, frame: usize, fps: f64, centre: (f64, f64)) -> Affine {
        if self.shake_px == 0.0 {
            return [1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        }
        let at = |f: usize| {
            let t = f as f64 / fps;
            let dx = self.shake_px * wobble(seed ^ 0xA1, t);
            let dy = self.shake_px * wobble(seed ^ 0xB2, t);
            // A roll that moves the image's corners by about a quarter of the shift.
            let roll = 0.25 * self.shake_px / centre.0.hypot(centre.1).max(1.0) * wobble(seed ^ 0xC3, t);
            (dx, dy, roll)
        };
        let (x0, y0, r0) = at(0);
        let (x, y, r) = at(frame);
        let (dx, dy, roll) = (x - x0, y - y0, r - r0);
        let (c, s) = (roll.cos(), roll.sin());
        // Turn about the centre, then shift.
        [c, -s, centre.0 - c * centre.0 + s * centre.1 + dx, s, c, centre.1 - s * centre.0 - c * centre.1 + dy]
    }

    /// The exposure's gain at `frame` (1 at frame 0).
    pub fn gain(&self, seed: u64, frame: usize, fps: f64) -> f32 {
        if self.flicker == 0.0 {
            return 1.0;
        }
        let g = |f: usize| {
            let t = f as f64 / fps;
            0.7 * (TAU * 0.25 * t + 1.3).sin() + 0.3 * value_noise(seed ^ 0xD4, 1.7 * t, 0.25)
        };
        (1.0 + self.flicker * (g(frame) - g(0))) as f32
    }

    /// The backdrop's colour at image point `(x, y)` of frame 0's view, for an image `width` x
    /// `height`.
    pub fn backdrop(&self, seed: u64, x: f64, y: f64, width: usize, height: usize) -> [f32; 3] {
        if !self.scenery {
            return BACKGROUND;
        }
        let (w, h) = (width as f64, height as f64);
        // The ground: the lowest twelfth, brown earth with pebbles.
        if y > h * 11.0 / 12.0 {
            let n = value_noise(seed ^ 0x11, x / 3.0, y / 3.0);
            let l = (0.42 + 0.12 * n) as f32;
            return [l, 0.78 * l, 0.55 * l];
        }
        // A weathered post near the left edge, grey wood with grain and knots.
        if x > 0.04 * w && x < 0.04 * w + (0.05 * w).max(8.0) {
            let grain = value_noise(seed ^ 0x22, x / 2.0, y / 11.0);
            let knot = value_noise(seed ^ 0x33, x / 4.0, y / 4.0);
            let l = (0.55 + 0.10 * grain + 0.08 * knot) as f32;
            return [l, l * 0.97, l * 0.92];
        }
        // Vegetation well behind the plant, out of focus: soft blotches of greens.
        let n1 = value_noise(seed ^ 0x44, x / 23.0, y / 23.0);
        let n2 = value_noise(seed ^ 0x55, x / 9.0, y / 9.0);
        let l = (0.30 + 0.08 * n1 + 0.04 * n2) as f32;
        [0.55 * l, l, 0.45 * l]
    }
}
