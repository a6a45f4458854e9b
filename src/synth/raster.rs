//! The synthetic clip's small rasteriser: anti-aliased tapered branch capsules and textured
//! leaf ellipses composited back to front over a light background, then sensor noise.
//!
//! Leaves carry a midrib, side veins and a two-octave speckle, all defined in the leaf's own
//! plane, so every textured point moves exactly with the leaf's affine map and corner detectors
//! find plenty to hold on to.

use crate::synth::plant::Leaf;

/// A 2x3 affine map, row-major: `x' = m[0] x + m[1] y + m[2]`, `y' = m[3] x + m[4] y + m[5]`.
pub type Affine = [f64; 6];

/// `a` after `b`: the map that applies `b` first.
pub fn compose(a: &Affine, b: &Affine) -> Affine {
    [
        a[0] * b[0] + a[1] * b[3],
        a[0] * b[1] + a[1] * b[4],
        a[0] * b[2] + a[1] * b[5] + a[2],
        a[3] * b[0] + a[4] * b[3],
        a[3] * b[1] + a[4] * b[4],
        a[3] * b[2] + a[4] * b[5] + a[5],
    ]
}

/// The inverse map, or `None` when it is (nearly) singular.
pub fn invert(m: &Affine) -> Option<Affine> {
    let det = m[0] * m[4] - m[1] * m[3];
    if det.abs() < 1e-12 {
        return None;
    }
    let (a, b, d, e) = (m[4] / det, -m[1] / det, -m[3] / det, m[0] / det);
    Some([a, b, -(a * m[2] + b * m[5]), d, e, -(d * m[2] + e * m[5])])
}

/// Applies `m` to the point `(x, y)`.
pub fn apply(m: &Affine, x: f64, y: f64) -> (f64, f64) {
    (m[0] * x + m[1] * y + m[2], m[3] * x + m[4] * y + m[5])
}

/// A frame being drawn: colour, accumulated coverage and the topmost leaf at each pixel.
pub struct Canvas {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<f32>,
    pub coverage: Vec<f32>,
    /// The leaf covering each pixel's centre on top, or -1.
    pub leaf_ids: Vec<i32>,
}

/// The background's colour, display RGB.
pub const BACKGROUND: [f32; 3] = [0.90, 0.92, 0.94];
const BARK: [f32; 3] = [0.36, 0.26, 0.17];

impl Canvas {
    pub fn new(width: usize, height: usize) -> Self {
        Self::with_backdrop(width, height, |_, _| BACKGROUND)
    }

    /// A canvas whose every pixel `(x, y)` starts as `backdrop(x, y)`.
    pub fn with_backdrop(width: usize, height: usize, backdrop: impl Fn(usize, usize) -> [f32; 3]) -> Self {
        Self {
            width,
            height,
            rgb: (0..width * height).flat_map(|i| backdrop(i % width, i / width)).collect(),
            coverage: vec![0.0; width * height],
            leaf_ids: vec![-1; width * height],
        }
    }

    fn blend(&mut self, i: usize, alpha: f32, colour: [f32; 3], id: i32) {
        let px = &mut self.rgb[3 * i..3 * i + 3];
        for c in 0..3 {
            px[c] += (colour[c] - px[c]) * alpha;
        }
        self.coverage[i] += (1.0 - self.coverage[i]) * alpha;
        if alpha >= 0.5 {
            self.leaf_ids[i] = id;
        }
    }

    /// Pixel bounds `[x0, x1) x [y0, y1)` of a box in image coordinates, clipped.
    fn clip(&self, lo: (f64, f64), hi: (f64, f64)) -> Option<(usize, usize, usize, usize)> {
        let x0 = lo.0.floor().max(0.0) as usize;
        let y0 = lo.1.floor().max(0.0) as usize;
        let x1 = (hi.0.ceil() + 1.0).min(self.width as f64);
        let y1 = (hi.1.ceil() + 1.0).min(self.height as f64);
        (x1 > x0 as f64 && y1 > y0 as f64).then_some((x0, x1 as usize, y0, y1 as usize))
    }

    /// A tapered capsule from `a` (radius `ra` px) to `b` (radius `rb` px), shaded as a tube.
    pub fn draw_branch(&mut self, a: (f64, f64), b: (f64, f64), ra: f64, rb: f64) {
        let r = ra.max(rb) + 1.0;
        let Some((x0, x1, y0, y1)) =
            self.clip((a.0.min(b.0) - r, a.1.min(b.1) - r), (a.0.max(b.0) + r, a.1.max(b.1) + r))
        else {
            return;
        };
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len2 = (dx * dx + dy * dy).max(1e-12);
        for y in y0..y1 {
            for x in x0..x1 {
                let (px, py) = (x as f64 - a.0, y as f64 - a.1);
                let s = ((px * dx + py * dy) / len2).clamp(0.0, 1.0);
                let d = ((px - s * dx).powi(2) + (py - s * dy).powi(2)).sqrt();
                let radius = ra + (rb - ra) * s;
                let alpha = (radius - d + 0.5).clamp(0.0, 1.0) as f32;
                if alpha > 0.0 {
                    let shade = (1.0 - 0.35 * (d / radius).min(1.0).powi(2)) as f32;
                    self.blend(y * self.width + x, alpha, BARK.map(|c| c * shade), -1);
                }
            }
        }
    }

    /// A leaf blade: the ellipse of the leaf's length and width in its own plane, placed in the
    /// image by `image_from_leaf` (leaf-plane metres to pixels).
    pub fn draw_leaf(&mut self, image_from_leaf: &Affine, leaf: &Leaf, id: i32) {
        let Some(leaf_from_image) = invert(image_from_leaf) else { return };
        let (a, b) = (leaf.length_m / 2.0, leaf.width_m / 2.0);
        let corners = [(0.0, -b), (0.0, b), (2.0 * a, -b), (2.0 * a, b)].map(|(u, v)| apply(image_from_leaf, u, v));
        let lo = corners.iter().fold((f64::MAX, f64::MAX), |m, p| (m.0.min(p.0), m.1.min(p.1)));
        let hi = corners.iter().fold((f64::MIN, f64::MIN), |m, p| (m.0.max(p.0), m.1.max(p.1)));
        let Some((x0, x1, y0, y1)) = self.clip(lo, hi) else { return };
        let m = &leaf_from_image;
        for y in y0..y1 {
            for x in x0..x1 {
                let (u, v) = apply(m, x as f64, y as f64);
                // Distance to the outline in pixels, to first order: f / |grad f| in image space.
                let (eu, ev) = ((u - a) / a, v / b);
                let f = eu * eu + ev * ev - 1.0;
                let (gu, gv) = (2.0 * eu / a, 2.0 * ev / b);
                let (gx, gy) = (gu * m[0] + gv * m[3], gu * m[1] + gv * m[4]);
                let g = (gx * gx + gy * gy).sqrt();
                let alpha = if g > 1e-9 {
                    (0.5 - f / g).clamp(0.0, 1.0)
                } else if f < 0.0 {
                    1.0
                } else {
                    0.0
                } as f32;
                if alpha <= 0.0 {
                    continue;
                }
                let mut colour = [0f32; 3];
                for (ox, oy) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                    let (su, sv) = apply(m, x as f64 + ox, y as f64 + oy);
                    let c = leaf_texture(leaf, su, sv);
                    for k in 0..3 {
                        colour[k] += 0.25 * c[k];
                    }
                }
                self.blend(y * self.width + x, alpha, colour, id);
            }
        }
    }
}

fn hash(seed: u64, x: i64, y: i64) -> f64 {
    let mut h = seed ^ (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    h ^= h >> 33;
    h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h ^= h >> 33;
    h = h.wrapping_mul(0xC4CE_B9FE_1A85_EC53);
    h ^= h >> 33;
    (h >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

/// Smoothly interpolated lattice noise in `[-1, 1]`, cells of size 1.
pub fn value_noise(seed: u64, x: f64, y: f64) -> f64 {
    let (ix, iy) = (x.floor(), y.floor());
    let (fx, fy) = (x - ix, y - iy);
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let (ix, iy) = (ix as i64, iy as i64);
    let top = hash(seed, ix, iy) + (hash(seed, ix + 1, iy) - hash(seed, ix, iy)) * sx;
    let bottom = hash(seed, ix, iy + 1) + (hash(seed, ix + 1, iy + 1) - hash(seed, ix, iy + 1)) * sx;
    top + (bottom - top) * sy
}

/// A smooth bump of width about 1 around 0, 1 at 0: a cheap stand-in for a Gaussian.
fn bump(x: f64) -> f64 {
    let t = 1.0 + 0.5 * x * x;
    1.0 / (t * t)
}

/// Speckle cell sizes on the leaf, metres.
const SPECKLE_M: [f64; 2] = [0.0042, 0.0026];

/// The leaf's colour at `(u, v)` in its plane (metres from the petiole, along and across).
pub fn leaf_texture(leaf: &Leaf, u: f64, v: f64) -> [f32; 3] {
    let n1 = value_noise(leaf.texture_seed, u / SPECKLE_M[0], v / SPECKLE_M[0]);
    let n2 = value_noise(leaf.texture_seed ^ 0x5555, u / SPECKLE_M[1], v / SPECKLE_M[1]);
    let speckle = 1.0 + 0.38 * n1 + 0.2 * n2;
    let midrib = bump(v / (0.06 * leaf.width_m));
    let q = (u - 1.5 * v.abs()) / 0.008;
    let vein = bump((q - q.round()) * 0.008 / 0.0006) * (u / leaf.length_m).min(1.0);
    let light = (0.55 * midrib + 0.25 * vein).min(1.0) as f32;
    let base = leaf.colour.map(|c| (c as f64 * speckle) as f32);
    let rib = [0.72, 0.82, 0.45];
    [0, 1, 2].map(|k| (base[k] + (rib[k] - base[k]) * light).clamp(0.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn affine_inverse_and_composition() {
        let m = [2.0, 0.5, 10.0, -0.3, 1.5, -4.0];
        let inv = invert(&m).unwrap();
        let id = compose(&m, &inv);
        for (got, want) in id.iter().zip([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]) {
            assert!((got - want).abs() < 1e-12);
        }
        let (x, y) = apply(&compose(&inv, &m), 3.0, 7.0);
        assert!((x - 3.0).abs() < 1e-12 && (y - 7.0).abs() < 1e-12);
        assert!(invert(&[1.0, 2.0, 0.0, 2.0, 4.0, 0.0]).is_none());
    }

    #[test]
    fn capsule_covers_its_core_and_not_beyond() {
        let mut c = Canvas::new(20, 10);
        c.draw_branch((2.0, 5.0), (17.0, 5.0), 2.0, 2.0);
        assert_eq!(c.coverage[5 * 20 + 10], 1.0);
        assert_eq!(c.coverage[5 * 20 + 1], 1.0);
        assert_eq!(c.coverage[0], 0.0);
        assert!(c.coverage[(5 + 2) * 20 + 10] > 0.4 && c.coverage[(5 + 2) * 20 + 10] < 0.6);
    }
}
