//! Feature selection after Shi and Tomasi, "Good features to track" (1994): the smaller
//! eigenvalue of the gradient structure tensor summed over a small block, kept where it is at
//! least `quality` times the strongest response, is a local 3x3 maximum, lies on the plant, and
//! is at least `min_distance` pixels from every stronger feature kept.

use rayon::prelude::*;

use crate::track::pyramid::Plane;

/// The choices of feature selection.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectOptions {
    /// Side of the block the structure tensor is summed over (odd).
    pub block_size: usize,
    /// Minimum response relative to the strongest.
    pub quality: f32,
    /// Minimum distance between kept features, pixels.
    pub min_distance: f32,
    /// At most this many features.
    pub max_features: usize,
}

/// A selected feature: its pixel position and its corner response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corner {
    pub x: f32,
    pub y: f32,
    pub response: f32,
}

/// The minimum-eigenvalue response at every pixel from the derivative planes (borders are 0).
pub fn min_eigen_response(dx: &Plane, dy: &Plane, block_size: usize) -> Plane {
    let (w, h) = (dx.width, dx.height);
    let r = (block_size / 2) as isize;
    let mut out = vec![0f32; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        if (y as isize) < r + 1 || y as isize >= h as isize - r - 1 {
            return;
        }
        let (lo, hi) = ((r + 1) as usize, w - r as usize - 1);
        for (x, out) in row.iter_mut().enumerate().take(hi).skip(lo) {
            let (mut a, mut b, mut c) = (0f32, 0f32, 0f32);
            for oy in -r..=r {
                let base = (y as isize + oy) as usize * w;
                for ox in -r..=r {
                    let i = base + (x as isize + ox) as usize;
                    let (gx, gy) = (dx.data[i], dy.data[i]);
                    a += gx * gx;
                    b += gx * gy;
                    c += gy * gy;
                }
            }
            *out = 0.5 * ((a + c) - ((a - c) * (a - c) + 4.0 * b * b).sqrt());
        }
    });
    Plane::new(w, h, out)
}

/// Shi-Tomasi features of an image (given by its derivatives), on pixels where `allowed` holds,
/// strongest first.
pub fn good_features(
    dx: &Plane,
    dy: &Plane,
    allowed: &(dyn Fn(usize, usize) -> bool + Sync),
    o: &DetectOptions,
) -> Vec<Corner> {
    let response = min_eigen_response(dx, dy, o.block_size);
    let (w, h) = (response.width, response.height);
    let strongest = response.data.par_iter().copied().reduce(|| 0.0, f32::max);
    if strongest <= 0.0 {
        return Vec::new();
    }
    let floor = o.quality * strongest;
    let mut candidates: Vec<Corner> = (1..h.saturating_sub(1))
        .into_par_iter()
        .flat_map_iter(|y| {
            let response = &response;
            (1..w - 1).filter_map(move |x| {
                let v = response.at(x, y);
                if v < floor || v <= 0.0 || !allowed(x, y) {
                    return None;
                }
                let is_max = (-1..=1isize).all(|oy| {
                    (-1..=1isize).all(|ox| response.at((x as isize + ox) as usize, (y as isize + oy) as usize) <= v)
                });
                is_max.then_some(Corner { x: x as f32, y: y as f32, response: v })
            })
        })
        .collect();
    // Strongest first; ties in raster order, so the result does not depend on thread timing.
    candidates.sort_by(|a, b| b.response.total_cmp(&a.response).then(a.y.total_cmp(&b.y)).then(a.x.total_cmp(&b.x)));
    keep_apart(candidates, |c| (c.x, c.y), o.min_distance, o.max_features, w, h)
}

/// Keeps items in order, dropping any closer than `min_distance` to one already kept, until
/// `max` are kept; a grid of cells of side `min_distance` makes each test constant-time.
pub fn keep_apart<T>(
    items: impl IntoIterator<Item = T>,
    position: impl Fn(&T) -> (f32, f32),
    min_distance: f32,
    max: usize,
    width: usize,
    height: usize,
) -> Vec<T> {
    let cell = min_distance.max(1.0);
    let (gw, gh) = ((width as f32 / cell).ceil() as usize + 1, (height as f32 / cell).ceil() as usize + 1);
    let mut grid: Vec<Vec<(f32, f32)>> = vec![Vec::new(); gw * gh];
    let mut kept = Vec::new();
    let d2 = min_distance * min_distance;
    for item in items {
        if kept.len() >= max {
            break;
        }
        let (x, y) = position(&item);
        let (cx, cy) = (((x / cell) as usize).min(gw - 1), ((y / cell) as usize).min(gh - 1));
        let near = (cy.saturating_sub(1)..(cy + 2).min(gh)).any(|gy| {
            (cx.saturating_sub(1)..(cx + 2).min(gw))
                .any(|gx| grid[gy * gw + gx].iter().any(|&(qx, qy)| (qx - x).powi(2) + (qy - y).powi(2) < d2))
        });
        if !near {
            grid[cy * gw + cx].push((x, y));
            kept.push(item);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::pyramid::scharr;

    #[test]
    fn finds_the_corners_of_a_square_and_keeps_them_apart() {
        let (w, h) = (40, 40);
        let data = (0..w * h)
            .map(|i| if (10..30).contains(&(i % w)) && (12..28).contains(&(i / w)) { 1.0 } else { 0.0 })
            .collect();
        let (dx, dy) = scharr(&Plane::new(w, h, data));
        let o = DetectOptions { block_size: 3, quality: 0.3, min_distance: 5.0, max_features: 10 };
        let corners = good_features(&dx, &dy, &|_, _| true, &o);
        assert_eq!(corners.len(), 4, "{corners:?}");
        for c in &corners {
            let near_x = (c.x - 9.5).abs() <= 1.0 || (c.x - 29.5).abs() <= 1.0;
            let near_y = (c.y - 11.5).abs() <= 1.0 || (c.y - 27.5).abs() <= 1.0;
            assert!(near_x && near_y, "{c:?}");
        }
        let left_only = good_features(&dx, &dy, &|x, _| x < 20, &o);
        assert_eq!(left_only.len(), 2);
    }

    #[test]
    fn keep_apart_drops_close_weaker_points() {
        let pts = [(0.0, 0.0), (3.0, 0.0), (6.0, 0.0), (10.0, 10.0)];
        let kept = keep_apart(pts, |&p| p, 5.0, 10, 20, 20);
        assert_eq!(kept, [(0.0, 0.0), (6.0, 0.0), (10.0, 10.0)]);
    }
}
