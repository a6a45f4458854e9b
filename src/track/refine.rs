//! Template refinement against drift: each feature keeps the window it had when it was
//! selected, and after every frame-to-frame step that template is aligned to the new frame by
//! an affine warp plus a brightness offset, as Shi and Tomasi monitor features. The
//! inverse-compositional form (Baker and Matthews 2004) keeps it cheap: the template's steepest
//! descent images and Hessian are computed once per feature; each iteration samples the image
//! once over the window.
//!
//! The normalised residual of the aligned window says whether the feature is still the patch
//! it was: occluded, folded or turned-away features are dropped rather than followed astray.

use nalgebra::{SMatrix, SVector};

use crate::track::pyramid::Plane;

type Vec7 = SVector<f32, 7>;
type Mat7 = SMatrix<f32, 7, 7>;

/// The window's Gaussian weight has this standard deviation, as a share of the half-window.
const WEIGHT_SIGMA: f32 = 0.5;

/// An affine warp of template coordinates (pixels from the feature's original position) into
/// the current image: `x' = a x + b y + tx`, `y' = c x + d y + ty`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Warp {
    pub a: f32,
    pub b: f32,
    pub c: f32,
    pub d: f32,
    pub tx: f32,
    pub ty: f32,
}

impl Warp {
    /// The pure translation to `(x, y)`.
    pub fn at(x: f32, y: f32) -> Self {
        Self { a: 1.0, b: 0.0, c: 0.0, d: 1.0, tx: x, ty: y }
    }

    #[inline]
    fn apply(&self, x: f32, y: f32) -> (f32, f32) {
        (self.a * x + self.b * y + self.tx, self.c * x + self.d * y + self.ty)
    }

    fn determinant(&self) -> f32 {
        self.a * self.d - self.b * self.c
    }

    /// `self` after the inverse of the increment `p`: the inverse-compositional update.
    fn compose_inverse(&self, p: &Vec7) -> Option<Self> {
        let (a, b, c, d, tx, ty) = (1.0 + p[0], p[2], p[1], 1.0 + p[3], p[4], p[5]);
        let det = a * d - b * c;
        if det.abs() < 1e-6 {
            return None;
        }
        let (ia, ib, ic, id) = (d / det, -b / det, -c / det, a / det);
        let (itx, ity) = (-(ia * tx + ib * ty), -(ic * tx + id * ty));
        Some(Self {
            a: self.a * ia + self.b * ic,
            b: self.a * ib + self.b * id,
            c: self.c * ia + self.d * ic,
            d: self.c * ib + self.d * id,
            tx: self.a * itx + self.b * ity + self.tx,
            ty: self.c * itx + self.d * ity + self.ty,
        })
    }
}

/// A feature's original window, with what the inverse-compositional solve needs of it.
#[derive(Debug, Clone)]
pub struct Template {
    half: usize,
    values: Vec<f32>,
    /// Steepest-descent images, 7 per window pixel (6 affine parameters and the brightness),
    /// each already multiplied by the pixel's weight.
    descent: Vec<[f32; 7]>,
    /// Gaussian weight of each window pixel: the centre, where the feature is, counts most.
    weights: Vec<f32>,
    inverse_hessian: Mat7,
    /// The standard deviation of the window's samples, to normalise residuals.
    contrast: f32,
}

/// The choices of template refinement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineOptions {
    pub max_iterations: usize,
    /// Stop when an update moves no window corner by more than this, pixels.
    pub epsilon: f32,
    /// Drop the feature when the aligned window's residual, as a share of the template's own
    /// contrast (zero-mean RMS over standard deviation), exceeds this.
    pub max_residual: f32,
}

impl Default for RefineOptions {
    fn default() -> Self {
        Self { max_iterations: 10, epsilon: 0.01, max_residual: 0.7 }
    }
}

impl Template {
    /// Takes the window of half-size `half` around `(x, y)` of `image` (with its derivatives).
    /// `None` when the window leaves the image or its texture cannot fix all six parameters.
    pub fn take(image: &Plane, dx: &Plane, dy: &Plane, x: f32, y: f32, half: usize) -> Option<Self> {
        if !image.holds_window(x, y, half as f32 + 1.0) {
            return None;
        }
        let h = half as isize;
        let n = (2 * half + 1) * (2 * half + 1);
        let (mut values, mut descent, mut weights) =
            (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        let mut hessian = Mat7::zeros();
        let sigma2 = (WEIGHT_SIGMA * half as f32).powi(2);
        for oy in -h..=h {
            for ox in -h..=h {
                let (sx, sy) = (x + ox as f32, y + oy as f32);
                let (gx, gy) = (dx.sample(sx, sy), dy.sample(sx, sy));
                let (u, v) = (ox as f32, oy as f32);
                let weight = (-(u * u + v * v) / (2.0 * sigma2)).exp();
                let s = Vec7::from([gx * u, gy * u, gx * v, gy * v, gx, gy, 1.0]);
                hessian += s * s.transpose() * weight;
                values.push(image.sample(sx, sy));
                descent.push((s * weight).into());
                weights.push(weight);
            }
        }
        let total: f32 = weights.iter().sum();
        let mean = values.iter().zip(&weights).map(|(v, w)| v * w).sum::<f32>() / total;
        let contrast = (values.iter().zip(&weights).map(|(v, w)| w * (v - mean).powi(2)).sum::<f32>() / total).sqrt();
        let inverse_hessian = hessian.try_inverse()?;
        (contrast > 1e-4 && inverse_hessian.iter().all(|v| v.is_finite())).then_some(Self {
            half,
            values,
            descent,
            weights,
            inverse_hessian,
            contrast,
        })
    }

    /// Aligns the template to `image`, starting from `warp` and `bias`, and returns the aligned
    /// warp, bias and normalised residual; `None` when the window leaves the image or the
    /// warp degenerates.
    pub fn align(&self, image: &Plane, warp: Warp, bias: f32, o: &RefineOptions) -> Option<(Warp, f32, f32)> {
        let h = self.half as isize;
        let corner = self.half as f32;
        let (mut warp, mut bias) = (warp, bias);
        let mut residual = f32::INFINITY;
        for _ in 0..o.max_iterations {
            let mut b = Vec7::zeros();
            let (mut sum, mut sum2, mut total) = (0f32, 0f32, 0f32);
            // The warped window is a parallelogram: inside the image if its corners are.
            let inside =
                [(-corner, -corner), (corner, -corner), (-corner, corner), (corner, corner)].iter().all(|&(u, v)| {
                    let (sx, sy) = warp.apply(u, v);
                    image.holds_window(sx, sy, 0.0)
                });
            if !inside {
                return None;
            }
            let mut k = 0;
            for oy in -h..=h {
                // Walk the row: each step right adds the warp's first column.
                let (mut sx, mut sy) = warp.apply(-corner, oy as f32);
                for _ in -h..=h {
                    let e = image.sample(sx, sy) - bias - self.values[k];
                    let sd = &self.descent[k];
                    for (bi, si) in b.iter_mut().zip(sd) {
                        *bi += si * e;
                    }
                    let w = self.weights[k];
                    sum += w * e;
                    sum2 += w * e * e;
                    total += w;
                    k += 1;
                    sx += warp.a;
                    sy += warp.c;
                }
            }
            residual = ((sum2 / total - (sum / total).powi(2)).max(0.0)).sqrt() / self.contrast;
            let p = self.inverse_hessian * b;
            warp = warp.compose_inverse(&p)?;
            bias += p[6];
            // How far the update moves the window's corners.
            let moved = [(-corner, -corner), (corner, -corner), (-corner, corner), (corner, corner)]
                .iter()
                .map(|&(u, v)| (p[0] * u + p[2] * v + p[4]).abs().max((p[1] * u + p[3] * v + p[5]).abs()))
                .fold(0.0, f32::max);
            if moved < o.epsilon {
                break;
            }
        }
        let det = warp.determinant();
        (det > 0.2 && det < 5.0 && residual.is_finite()).then_some((warp, bias, residual))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::pyramid::scharr;

    fn texture(x: f32, y: f32) -> f32 {
        0.5 + 0.2 * (0.31 * x + 0.1 * y).sin() * (0.23 * y - 0.05 * x).cos() + 0.1 * (0.7 * x * 0.37 + 0.4 * y).sin()
    }

    #[test]
    fn recovers_an_affine_warp_and_brightness_offset() {
        let (w, h) = (80, 80);
        let plane = |f: &dyn Fn(f32, f32) -> f32| {
            Plane::new(w, h, (0..w * h).map(|i| f((i % w) as f32, (i / w) as f32)).collect())
        };
        let first = plane(&|x, y| texture(x, y));
        // The second image shows the first through x = A^-1 (x' - t), brighter by 0.05.
        let truth = Warp { a: 1.04, b: 0.03, c: -0.02, d: 0.97, tx: 41.3, ty: 38.6 };
        let det = truth.a * truth.d - truth.b * truth.c;
        let second = plane(&|x, y| {
            let (u, v) = (x - truth.tx, y - truth.ty);
            let (su, sv) = ((truth.d * u - truth.b * v) / det, (-truth.c * u + truth.a * v) / det);
            texture(su + 40.0, sv + 40.0) + 0.05
        });
        let (dx, dy) = scharr(&first);
        let t = Template::take(&first, &dx, &dy, 40.0, 40.0, 10).unwrap();
        let (warp, bias, residual) = t.align(&second, Warp::at(40.5, 39.5), 0.0, &RefineOptions::default()).unwrap();
        assert!((warp.tx - truth.tx).abs() < 0.02 && (warp.ty - truth.ty).abs() < 0.02, "{warp:?}");
        assert!((warp.a - truth.a).abs() < 0.01 && (warp.b - truth.b).abs() < 0.01, "{warp:?}");
        assert!((bias - 0.05).abs() < 0.01, "{bias}");
        assert!(residual < 0.05, "{residual}");
    }
}
