//! Where the groups are at every frame (the paper's sections 4.1 to 4.3), in image space:
//! pixels, x right, y down, and a depth z towards the camera, also in pixels.
//!
//! - Terminal groups: the mean of their features, the centre of the ellipse that is the 95%
//!   isocurve of their Gaussian ([`ellipse`]).
//! - Depth (`--depth auto`): per frame one global ellipse of all features, inflated to an
//!   ellipsoid whose depth axis is as long as its shorter image axis; a terminal group's depth
//!   is that surface's height above its image position, on the side [`sides`] gives it.
//! - Intermediate groups: the mean of their two children, from the terminal groups down to the
//!   root; then each is shifted towards its parent by the alpha that keeps its distances to its
//!   children steadiest (the paper's equation 5), root first ([`fit_alphas`]).

use nalgebra::{Matrix2, Vector2, Vector3};

use crate::skeleton::topology::{Node, NodeKind};

/// The chi-square quantile with 2 degrees of freedom at 95%: the squared Mahalanobis radius of
/// the 95% isocurve of a 2D Gaussian (exactly -2 ln 0.05).
pub const CHI2_2_95: f64 = 5.991464547107979;

/// A group's ellipse in one frame: centre, semi-axes (longer first) and the angle of the longer
/// axis from +x, radians, all in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipse {
    pub centre: Vector2<f64>,
    pub semi_axes: [f64; 2],
    pub angle: f64,
    /// The inverse covariance, to measure how far inside a point lies.
    inverse: Matrix2<f64>,
}

impl Ellipse {
    /// The squared Mahalanobis distance of `p` over the 95% radius: 1 on the ellipse.
    pub fn normalized_radius2(&self, p: &Vector2<f64>) -> f64 {
        let d = p - self.centre;
        (d.transpose() * self.inverse * d)[0] / CHI2_2_95
    }
}

/// The 95% ellipse of `points`. A degenerate spread (one point, or all on a line) gets a floor
/// of half a pixel on each axis, so every group has an extent.
pub fn ellipse(points: impl Iterator<Item = Vector2<f64>> + Clone) -> Ellipse {
    let count = points.clone().count().max(1) as f64;
    let centre = points.clone().fold(Vector2::zeros(), |a, p| a + p) / count;
    let mut cov = points.fold(Matrix2::zeros(), |a, p| a + (p - centre) * (p - centre).transpose()) / count;
    let floor = 0.25 / CHI2_2_95;
    cov += Matrix2::identity() * floor;
    let eig = cov.symmetric_eigen();
    let (big, small) = if eig.eigenvalues[0] >= eig.eigenvalues[1] { (0, 1) } else { (1, 0) };
    let axis = eig.eigenvectors.column(big);
    Ellipse {
        centre,
        semi_axes: [(CHI2_2_95 * eig.eigenvalues[big]).sqrt(), (CHI2_2_95 * eig.eigenvalues[small]).sqrt()],
        angle: axis[1].atan2(axis[0]),
        inverse: cov.try_inverse().unwrap_or_else(Matrix2::identity),
    }
}

/// The depth of image point `p` on the ellipsoid over `e`: its depth semi-axis is the shorter
/// image semi-axis; 0 outside the ellipse.
pub fn ellipsoid_depth(e: &Ellipse, p: &Vector2<f64>) -> f64 {
    e.semi_axes[1] * (1.0 - e.normalized_radius2(p)).max(0.0).sqrt()
}

/// The side (+1 towards the camera, -1 away) of each terminal node, by tree order: terminals
/// alternate, so two terminal siblings (adjacent in that order) always face opposite ways and
/// both halves of space are populated whenever there are two groups or more.
pub fn sides(terminals: &[usize]) -> Vec<(usize, f64)> {
    terminals.iter().enumerate().map(|(k, &t)| (t, if k % 2 == 0 { 1.0 } else { -1.0 })).collect()
}

/// Every node's position at every frame before the alpha fit: terminals at their ellipse
/// centres (with depth from `global` when given), intermediates at their children's mean, the
/// base at `base`. Indexed `[node][frame]`.
pub fn initial_positions(
    nodes: &[Node],
    ellipses: &[Vec<Option<Ellipse>>],
    depth: Option<&[f64]>,
    base: Vector3<f64>,
    frames: usize,
) -> Vec<Vec<Vector3<f64>>> {
    let mut p = vec![vec![Vector3::zeros(); frames]; nodes.len()];
    for i in (0..nodes.len()).rev() {
        p[i] = match &nodes[i].kind {
            NodeKind::Base => vec![base; frames],
            NodeKind::Terminal { .. } => (0..frames)
                .map(|t| {
                    let e = ellipses[i][t].expect("terminal nodes have ellipses");
                    Vector3::new(e.centre.x, e.centre.y, depth.map_or(0.0, |d| d[i * frames + t]))
                })
                .collect(),
            NodeKind::Intermediate => {
                let c = &nodes[i].children;
                (0..frames).map(|t| c.iter().map(|&k| p[k][t]).sum::<Vector3<f64>>() / c.len() as f64).collect()
            }
        };
    }
    p
}

/// Standard deviation over frames of the distance between two paths.
pub fn length_deviation(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> f64 {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| (x - y).norm()).collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt()
}

/// The largest shifting coefficient: at 1 a node would sit on its parent and the branch
/// between them would have no length (and no direction), so every branch keeps at least a
/// tenth of the length it has at alpha = 0.
pub const MAX_ALPHA: f64 = 0.9;

/// Shifts each intermediate node towards its (already shifted) parent by the alpha in
/// [0, [`MAX_ALPHA`]] minimising the summed standard deviation of its distances to its
/// children, root first; returns each node's alpha (`None` for the base and terminals). A
/// coarse grid of 1/100 finds the basin, a golden-section search refines it to 1e-6.
pub fn fit_alphas(nodes: &[Node], p: &mut [Vec<Vector3<f64>>]) -> Vec<Option<f64>> {
    let mut alphas = vec![None; nodes.len()];
    for i in 0..nodes.len() {
        if nodes[i].kind != NodeKind::Intermediate {
            continue;
        }
        let parent = nodes[i].parent.expect("intermediates have parents");
        let shifted =
            |a: f64| -> Vec<Vector3<f64>> { p[i].iter().zip(&p[parent]).map(|(x, q)| x + (q - x) * a).collect() };
        let cost = |a: f64| {
            let s = shifted(a);
            nodes[i].children.iter().map(|&c| length_deviation(&s, &p[c])).sum::<f64>()
        };
        let steps = (MAX_ALPHA * 100.0).round() as usize;
        let grid = (0..=steps).map(|k| k as f64 / 100.0).min_by(|a, b| cost(*a).total_cmp(&cost(*b))).unwrap_or(0.0);
        let (mut lo, mut hi) = ((grid - 0.01).max(0.0), (grid + 0.01).min(MAX_ALPHA));
        let g = 0.5 * (5f64.sqrt() - 1.0);
        while hi - lo > 1e-6 {
            let (a, b) = (hi - g * (hi - lo), lo + g * (hi - lo));
            if cost(a) <= cost(b) {
                hi = b;
            } else {
                lo = a;
            }
        }
        let best = [grid, 0.5 * (lo + hi)].into_iter().min_by(|a, b| cost(*a).total_cmp(&cost(*b))).unwrap_or(grid);
        p[i] = shifted(best);
        alphas[i] = Some(best);
    }
    alphas
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::topology::build_tree;

    #[test]
    fn ellipse_of_a_known_spread() {
        // Four points at (+-3, 0), (0, +-1): variances 4.5 and 0.5 along x and y.
        let pts = [(3.0, 0.0), (-3.0, 0.0), (0.0, 1.0), (0.0, -1.0)].map(|(x, y)| Vector2::new(x, y));
        let e = ellipse(pts.iter().copied());
        let floor = 0.25 / CHI2_2_95;
        assert!((e.semi_axes[0] - (CHI2_2_95 * (4.5 + floor)).sqrt()).abs() < 1e-9);
        assert!((e.semi_axes[1] - (CHI2_2_95 * (0.5 + floor)).sqrt()).abs() < 1e-9);
        assert!(e.angle.sin().abs() < 1e-9);
        assert!((ellipsoid_depth(&e, &Vector2::zeros()) - e.semi_axes[1]).abs() < 1e-12);
        assert_eq!(ellipsoid_depth(&e, &Vector2::new(100.0, 0.0)), 0.0);
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // frames index several node paths at once
    fn alpha_never_worsens_a_rigidly_swinging_y() {
        // A rigid Y swinging about the base at the origin: its children at (+-5, 18) turned.
        // Every point on its axis keeps its distances, so there is nothing to gain, and the fit
        // must not lose anything either.
        let merges = [(0, 1, 1.0, 2)];
        let nodes = build_tree(&merges, 2, 2, &[0, 1]).unwrap();
        let frames = 40;
        let mut ellipses = vec![vec![None; frames]; nodes.len()];
        let rot = |t: usize, v: Vector2<f64>| {
            let a = 0.3 * (t as f64 * 0.4).sin();
            Vector2::new(a.cos() * v.x - a.sin() * v.y, a.sin() * v.x + a.cos() * v.y)
        };
        for t in 0..frames {
            for (node, dx) in [(2, -5.0), (3, 5.0)] {
                let c = rot(t, Vector2::new(dx, 18.0));
                ellipses[node][t] = Some(ellipse(std::iter::once(c)));
            }
        }
        let mut p = initial_positions(&nodes, &ellipses, None, Vector3::zeros(), frames);
        let before: f64 = [2, 3].iter().map(|&c| length_deviation(&p[1], &p[c])).sum();
        let alphas = fit_alphas(&nodes, &mut p);
        let after: f64 = [2, 3].iter().map(|&c| length_deviation(&p[1], &p[c])).sum();
        // With the swing about the base any point on the axis keeps its distances; the fit
        // must not make them worse, and alpha stays in range.
        assert!(after <= before + 1e-12);
        assert!((0.0..=MAX_ALPHA).contains(&alphas[1].unwrap()));
        assert_eq!(sides(&[2, 3]), vec![(2, 1.0), (3, -1.0)]);
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // frames index several node paths at once
    fn alpha_fixes_a_t_junction_whose_children_swing_apart() {
        // The junction J is fixed at (0, 10), where the parent (the base) is; its children swing
        // about J each at its own pace, so their mean moves and only alpha = 1, back onto J,
        // would keep both distances constant: the fit goes as far as it may.
        let merges = [(0, 1, 1.0, 2)];
        let nodes = build_tree(&merges, 2, 2, &[0, 1]).unwrap();
        let frames = 50;
        let j = Vector2::new(0.0, 10.0);
        let mut ellipses = vec![vec![None; frames]; nodes.len()];
        for t in 0..frames {
            let (a, b) = (0.4 * (t as f64 * 0.3).sin(), 0.3 * (t as f64 * 0.71).cos());
            let left = j + Vector2::new(-(1.0 + a).cos() * 6.0, (1.0 + a).sin() * 6.0);
            let right = j + Vector2::new((1.0 + b).cos() * 6.0, (1.0 + b).sin() * 6.0);
            ellipses[2][t] = Some(ellipse(std::iter::once(left)));
            ellipses[3][t] = Some(ellipse(std::iter::once(right)));
        }
        let base = Vector3::new(j.x, j.y, 0.0);
        let mut p = initial_positions(&nodes, &ellipses, None, base, frames);
        let alphas = fit_alphas(&nodes, &mut p);
        assert!((alphas[1].unwrap() - MAX_ALPHA).abs() < 1e-5, "alpha {:?}", alphas[1]);
        let before = initial_positions(&nodes, &ellipses, None, base, frames);
        for t in 0..frames {
            let expect = before[1][t] + (base - before[1][t]) * MAX_ALPHA;
            assert!((p[1][t] - expect).norm() < 1e-4);
        }
    }
}
