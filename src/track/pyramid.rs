//! Grey `f32` image planes, bilinear sampling, Scharr derivatives and the Gaussian pyramid
//! every feature of a frame shares (built once per frame, as in Bouguet's implementation).

use rayon::prelude::*;

/// A one-channel `f32` image, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Plane {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl Plane {
    pub fn new(width: usize, height: usize, data: Vec<f32>) -> Self {
        assert_eq!(data.len(), width * height, "plane size");
        Self { width, height, data }
    }

    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Bilinear sample at `(x, y)`; the caller keeps `0 <= x < width - 1`, same for y.
    #[inline]
    pub fn sample(&self, x: f32, y: f32) -> f32 {
        let (x0, y0) = (x as usize, y as usize);
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let i = y0 * self.width + x0;
        let d = &self.data;
        let top = d[i] + (d[i + 1] - d[i]) * fx;
        let bottom = d[i + self.width] + (d[i + self.width + 1] - d[i + self.width]) * fx;
        top + (bottom - top) * fy
    }

    /// Samples the `(2 half + 1)^2` window centred on `(x, y)` into `out`, row by row. Every
    /// sample of a window shares one sub-pixel offset, so the four bilinear weights are
    /// computed once and each row is a short run of multiply-adds the compiler vectorises.
    /// The caller checks [`Plane::holds_window`] with `half`.
    #[inline]
    pub fn sample_window(&self, x: f32, y: f32, half: usize, out: &mut [f32]) {
        let (fx0, fy0) = ((x - half as f32).floor(), (y - half as f32).floor());
        let (fx, fy) = (x - half as f32 - fx0, y - half as f32 - fy0);
        let (w00, w01, w10, w11) = ((1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy);
        let (x0, y0) = (fx0 as usize, fy0 as usize);
        let side = 2 * half + 1;
        for (r, dst) in out[..side * side].chunks_exact_mut(side).enumerate() {
            let top = &self.data[(y0 + r) * self.width + x0..][..side + 1];
            let bottom = &self.data[(y0 + r + 1) * self.width + x0..][..side + 1];
            for (i, d) in dst.iter_mut().enumerate() {
                *d = w00 * top[i] + w01 * top[i + 1] + w10 * bottom[i] + w11 * bottom[i + 1];
            }
        }
    }

    /// Whether a window of half-size `half` around `(x, y)` can be sampled bilinearly.
    #[inline]
    pub fn holds_window(&self, x: f32, y: f32, half: f32) -> bool {
        x - half >= 0.0 && y - half >= 0.0 && x + half < (self.width - 1) as f32 && y + half < (self.height - 1) as f32
    }
}

/// Reflect-101 index: -1 -> 1, n -> n - 2.
#[inline]
fn reflect(i: isize, n: usize) -> usize {
    let n = n as isize;
    let i = if i < 0 {
        -i
    } else if i >= n {
        2 * n - 2 - i
    } else {
        i
    };
    i.clamp(0, n - 1) as usize
}

/// One pyramid step: blur by the 5-tap binomial kernel, keep every other pixel (OpenCV's pyrDown).
pub fn downsample(src: &Plane) -> Plane {
    let (w, h) = (src.width, src.height);
    let (nw, nh) = (w.div_ceil(2), h.div_ceil(2));
    const K: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
    // Horizontal pass at the kept columns, then vertical at the kept rows.
    let mut tmp = vec![0f32; nw * h];
    tmp.par_chunks_mut(nw).enumerate().for_each(|(y, row)| {
        let line = &src.data[y * w..(y + 1) * w];
        for (nx, out) in row.iter_mut().enumerate() {
            let x = 2 * nx;
            *out = if x >= 2 && x + 2 < w {
                let l = &line[x - 2..x + 3];
                K[0] * l[0] + K[1] * l[1] + K[2] * l[2] + K[3] * l[3] + K[4] * l[4]
            } else {
                (0..5).map(|k| K[k] * line[reflect(x as isize + k as isize - 2, w)]).sum()
            };
        }
    });
    let mut data = vec![0f32; nw * nh];
    data.par_chunks_mut(nw).enumerate().for_each(|(ny, out)| {
        let y = 2 * ny as isize;
        let r: [&[f32]; 5] = std::array::from_fn(|k| {
            let row = reflect(y + k as isize - 2, h);
            &tmp[row * nw..(row + 1) * nw]
        });
        for (i, o) in out.iter_mut().enumerate() {
            *o = K[0] * r[0][i] + K[1] * r[1][i] + K[2] * r[2][i] + K[3] * r[3][i] + K[4] * r[4][i];
        }
    });
    Plane::new(nw, nh, data)
}

/// Scharr derivatives of `src` (per pixel, normalised so a unit ramp gives 1), borders reflected.
/// The 3x3 kernels are separable: each row is first smoothed (for x) or differenced (for y)
/// down the columns, then differenced or smoothed along the row.
pub fn scharr(src: &Plane) -> (Plane, Plane) {
    let (w, h) = (src.width, src.height);
    let mut dx = vec![0f32; w * h];
    let mut dy = vec![0f32; w * h];
    dx.par_chunks_mut(w).zip(dy.par_chunks_mut(w)).enumerate().for_each_init(
        || (vec![0f32; w], vec![0f32; w]),
        |(smooth, diff), (y, (rx, ry))| {
            let (ym, yp) = (reflect(y as isize - 1, h), reflect(y as isize + 1, h));
            let (a, b, c) =
                (&src.data[ym * w..(ym + 1) * w], &src.data[y * w..(y + 1) * w], &src.data[yp * w..(yp + 1) * w]);
            for (((s, d), (&p, &q)), &r) in smooth.iter_mut().zip(diff.iter_mut()).zip(a.iter().zip(b)).zip(c) {
                *s = (3.0 * p + 10.0 * q + 3.0 * r) / 32.0;
                *d = (r - p) / 32.0;
            }
            let along = |x: usize, xm: usize, xp: usize| {
                (smooth[xp] - smooth[xm], 3.0 * diff[xm] + 10.0 * diff[x] + 3.0 * diff[xp])
            };
            for x in 1..w.saturating_sub(1) {
                (rx[x], ry[x]) = along(x, x - 1, x + 1);
            }
            for x in [0, w - 1] {
                (rx[x], ry[x]) = along(x, reflect(x as isize - 1, w), reflect(x as isize + 1, w));
            }
        },
    );
    (Plane::new(w, h, dx), Plane::new(w, h, dy))
}

/// One pyramid level: the image and its Scharr derivatives.
#[derive(Debug, Clone)]
pub struct Level {
    pub image: Plane,
    pub dx: Plane,
    pub dy: Plane,
}

/// A frame's Gaussian pyramid, level 0 the full-resolution image.
#[derive(Debug, Clone)]
pub struct Pyramid {
    pub levels: Vec<Level>,
}

impl Pyramid {
    /// Builds `extra_levels` levels above `base`, stopping early where a level would be smaller
    /// than the tracking window.
    pub fn build(base: Plane, extra_levels: usize, min_size: usize) -> Self {
        let mut images = vec![base];
        for _ in 0..extra_levels {
            let last = images.last().expect("the base is there");
            if last.width / 2 < min_size || last.height / 2 < min_size {
                break;
            }
            images.push(downsample(last));
        }
        let levels = images
            .into_par_iter()
            .map(|image| {
                let (dx, dy) = scharr(&image);
                Level { image, dx, dy }
            })
            .collect();
        Self { levels }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_sampling_is_exact_on_a_ramp() {
        let p = Plane::new(4, 3, (0..12).map(|i| (i % 4) as f32 * 2.0 + (i / 4) as f32 * 10.0).collect());
        assert!((p.sample(1.25, 0.5) - (2.5 + 5.0)).abs() < 1e-6);
    }

    #[test]
    fn window_sampling_matches_pointwise_sampling() {
        let p = Plane::new(12, 10, (0..120).map(|i| ((i * 37) % 11) as f32 * 0.1).collect());
        let mut out = [0f32; 25];
        p.sample_window(5.3, 4.7, 2, &mut out);
        for (k, v) in out.iter().enumerate() {
            let (ox, oy) = ((k % 5) as f32 - 2.0, (k / 5) as f32 - 2.0);
            assert!((v - p.sample(5.3 + ox, 4.7 + oy)).abs() < 1e-5);
        }
    }

    #[test]
    fn scharr_of_a_ramp_is_its_slope() {
        let p = Plane::new(8, 8, (0..64).map(|i| 0.5 * (i % 8) as f32 - 0.25 * (i / 8) as f32).collect());
        let (dx, dy) = scharr(&p);
        assert!((dx.at(3, 4) - 0.5).abs() < 1e-6);
        assert!((dy.at(3, 4) + 0.25).abs() < 1e-6);
    }

    #[test]
    fn downsampling_keeps_a_constant_and_halves_the_size() {
        let p = Plane::new(9, 6, vec![0.7; 54]);
        let d = downsample(&p);
        assert_eq!((d.width, d.height), (5, 3));
        assert!(d.data.iter().all(|&v| (v - 0.7).abs() < 1e-6));
    }
}
