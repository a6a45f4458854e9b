//! Pyramidal Lucas-Kanade (Lucas and Kanade 1981, in Bouguet's pyramidal form, 2000): a
//! feature's window in the previous frame is matched in the next frame from the coarsest level
//! down, each level's result seeding the next finer one.
//!
//! The window, its derivatives and the image samples live in fixed-size stack buffers: no heap
//! allocation per feature.

use crate::numeric::{dot, dot2};
use crate::track::pyramid::{Level, Plane, Pyramid};

/// The largest half-window supported (a 41x41 window).
pub const MAX_HALF_WINDOW: usize = 20;
const MAX_WINDOW_PIXELS: usize = (2 * MAX_HALF_WINDOW + 1) * (2 * MAX_HALF_WINDOW + 1);

/// The choices of one Lucas-Kanade match.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LkOptions {
    /// Half the window side: 10 for a 21x21 window.
    pub half_window: usize,
    /// Iterations per pyramid level.
    pub max_iterations: usize,
    /// Stop when an update moves the window less than this, pixels.
    pub epsilon: f32,
    /// Smallest allowed minimum eigenvalue of the spatial gradient matrix per window pixel
    /// (intensities in [0, 1], gradients per pixel); below it the window has too little texture.
    pub min_eigen: f32,
}

impl Default for LkOptions {
    fn default() -> Self {
        Self { half_window: 10, max_iterations: 30, epsilon: 0.01, min_eigen: 1e-5 }
    }
}

/// Working memory of one matcher: the window's samples and derivatives, and the window as it
/// lies in the next frame. One per thread, reused for every feature it matches.
pub struct Scratch {
    values: Vec<f32>,
    gx: Vec<f32>,
    gy: Vec<f32>,
    moved: Vec<f32>,
}

impl Default for Scratch {
    fn default() -> Self {
        Self {
            values: vec![0.0; MAX_WINDOW_PIXELS],
            gx: vec![0.0; MAX_WINDOW_PIXELS],
            gy: vec![0.0; MAX_WINDOW_PIXELS],
            moved: vec![0.0; MAX_WINDOW_PIXELS],
        }
    }
}

/// Samples the window around `(x, y)` at `level` into `s`; returns its 2x2 gradient matrix.
fn window_at(level: &Level, x: f32, y: f32, half: usize, s: &mut Scratch) -> [f32; 3] {
    let n = (2 * half + 1) * (2 * half + 1);
    level.image.sample_window(x, y, half, &mut s.values);
    level.dx.sample_window(x, y, half, &mut s.gx);
    level.dy.sample_window(x, y, half, &mut s.gy);
    let (gx, gy) = (&s.gx[..n], &s.gy[..n]);
    [dot(gx, gx), dot(gx, gy), dot(gy, gy)]
}

/// The window's mismatch against `plane` at `(x, y)`, projected on its gradients:
/// `(sum (values - J) gx, sum (values - J) gy)` with `J` the bilinear samples there.
fn mismatch(plane: &Plane, x: f32, y: f32, half: usize, s: &mut Scratch) -> (f32, f32) {
    let n = (2 * half + 1) * (2 * half + 1);
    plane.sample_window(x, y, half, &mut s.moved);
    for (d, v) in s.moved[..n].iter_mut().zip(&s.values[..n]) {
        *d = v - *d;
    }
    dot2(&s.moved[..n], &s.gx[..n], &s.gy[..n])
}

/// Where the point `from` of `prev` lies in `next`, starting the search at `guess`; `None` when
/// the window has too little texture or leaves the image.
pub fn track_point(
    prev: &Pyramid,
    next: &Pyramid,
    from: (f32, f32),
    guess: (f32, f32),
    o: &LkOptions,
    s: &mut Scratch,
) -> Option<(f32, f32)> {
    let half = o.half_window.min(MAX_HALF_WINDOW);
    let n = ((2 * half + 1) * (2 * half + 1)) as f32;
    let top = prev.levels.len().min(next.levels.len()) - 1;
    let scale = 1.0 / (1u32 << top) as f32;
    let mut at = (guess.0 * scale, guess.1 * scale);
    for level in (0..=top).rev() {
        let scale = 1.0 / (1u32 << level) as f32;
        let (px, py) = (from.0 * scale, from.1 * scale);
        let (lp, ln) = (&prev.levels[level], &next.levels[level]);
        let reach = half as f32 + 1.0;
        if lp.image.holds_window(px, py, reach) {
            let [a, b, c] = window_at(lp, px, py, half, s);
            let det = a * c - b * b;
            let min_eig = 0.5 * ((a + c) - ((a - c) * (a - c) + 4.0 * b * b).sqrt()) / n;
            if min_eig < o.min_eigen || det <= f32::EPSILON {
                if level == 0 {
                    return None;
                }
            } else {
                let mut last = (0f32, 0f32);
                for iteration in 0..o.max_iterations {
                    if !ln.image.holds_window(at.0, at.1, reach) {
                        return None;
                    }
                    let (bx, by) = mismatch(&ln.image, at.0, at.1, half, s);
                    let step = ((c * bx - b * by) / det, (a * by - b * bx) / det);
                    at = (at.0 + step.0, at.1 + step.1);
                    if step.0 * step.0 + step.1 * step.1 < o.epsilon * o.epsilon {
                        break;
                    }
                    // An update that undoes the last one is an oscillation: settle between them.
                    if iteration > 0 && (step.0 + last.0).abs() < o.epsilon && (step.1 + last.1).abs() < o.epsilon {
                        at = (at.0 - 0.5 * step.0, at.1 - 0.5 * step.1);
                        break;
                    }
                    last = step;
                }
            }
        } else if level == 0 {
            return None;
        }
        if level > 0 {
            at = (2.0 * at.0, 2.0 * at.1);
        }
    }
    let base = &next.levels[0].image;
    base.holds_window(at.0, at.1, 0.0).then_some(at)
}
