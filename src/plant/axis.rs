//! A stem's axis as a polyline: simplified to the joints its bends need, a point's place along
//! it, and where a stem's axis, run back from its base, meets its parent's (its pivot).

use super::V3;

/// The polyline through `points` that keeps its ends and leaves none of them farther than
/// `tolerance` from it (Douglas-Peucker), with at most `most` points: the farthest-off point
/// is kept first, so a cut-short axis keeps its largest bends.
pub(super) fn simplify(points: &[V3], tolerance: f64, most: usize) -> Vec<V3> {
    if points.len() <= 2 {
        return points.to_vec();
    }
    let mut kept = vec![0, points.len() - 1];
    while kept.len() < most.max(2) {
        // The point farthest off the current polyline, over every span.
        let mut worst = (tolerance, None);
        for w in kept.windows(2) {
            for (i, p) in points.iter().enumerate().take(w[1]).skip(w[0] + 1) {
                let d = crate::model::mesh::segment_distance(p, &points[w[0]], &points[w[1]]);
                if d > worst.0 {
                    worst = (d, Some(i));
                }
            }
        }
        let Some(i) = worst.1 else { break };
        let at = kept.partition_point(|&k| k < i);
        kept.insert(at, i);
    }
    kept.into_iter().map(|i| points[i]).collect()
}

/// Each point's arc length along `axis` from its start.
pub(super) fn arcs(axis: &[V3]) -> Vec<f64> {
    let along = axis.windows(2).scan(0.0, |a, w| {
        *a += (w[1] - w[0]).norm();
        Some(*a)
    });
    std::iter::once(0.0).chain(along).collect()
}

/// Where `p` falls along `axis`: the segment nearest it and the arc length from the axis's
/// start of its nearest point there.
pub(super) fn project(axis: &[V3], p: &V3) -> (usize, f64) {
    let mut best = (f64::INFINITY, 0, 0.0);
    let mut arc = 0.0;
    for (i, w) in axis.windows(2).enumerate() {
        let d = w[1] - w[0];
        let len2 = d.norm_squared();
        let t = if len2 > 0.0 { ((p - w[0]).dot(&d) / len2).clamp(0.0, 1.0) } else { 0.0 };
        let gap = (w[0] + t * d - p).norm_squared();
        if gap < best.0 {
            best = (gap, i, arc + t * len2.sqrt());
        }
        arc += len2.sqrt();
    }
    (best.1, best.2)
}

/// Where a stem starting at `start` and heading along `direction` grew from `parent`'s axis:
/// the point of that axis nearest the line run back from `start` (not ahead of it), and its
/// segment.
pub(super) fn pivot_on(parent: &[V3], start: &V3, direction: &V3) -> (V3, usize) {
    let d = direction.try_normalize(1e-12).unwrap_or_else(V3::y);
    let mut best = (f64::INFINITY, parent[0], 0);
    for (i, w) in parent.windows(2).enumerate() {
        let (q, t) = closest_to_ray(&w[0], &w[1], start, &-d);
        // A tie (parallel spans) goes to the span nearer the start.
        let gap = (q - (start - t * d)).norm() + 1e-9 * (q - start).norm();
        if gap < best.0 {
            best = (gap, q, i);
        }
    }
    (best.1, best.2)
}

/// The point of segment `a`-`b` nearest the ray from `o` along unit `d`, and the ray's
/// parameter there.
fn closest_to_ray(a: &V3, b: &V3, o: &V3, d: &V3) -> (V3, f64) {
    let u = b - a;
    let w = a - o;
    let (uu, ud, uw, dw) = (u.dot(&u), u.dot(d), u.dot(&w), d.dot(&w));
    let denominator = uu - ud * ud;
    // The segment's parameter on the infinite line, then clamped, then the ray's.
    let mut s = if denominator > 1e-12 * uu.max(1e-300) { ((ud * dw - uw) / denominator).clamp(0.0, 1.0) } else { 0.0 };
    let mut t = (dw + s * ud).max(0.0);
    if uu > 0.0 {
        s = ((t * ud - uw) / uu).clamp(0.0, 1.0);
        t = (dw + s * ud).max(0.0);
    }
    (a + s * u, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_straight_run_simplifies_to_its_ends_and_a_bend_keeps_its_corner() {
        let line: Vec<V3> = (0..5).map(|i| V3::new(0.0, i as f64, 0.0)).collect();
        assert_eq!(simplify(&line, 0.01, 8), [line[0], line[4]]);
        let bent = [
            V3::zeros(),
            V3::new(0.0, 1.0, 0.0),
            V3::new(0.0, 2.0, 0.0),
            V3::new(1.0, 2.0, 0.0),
            V3::new(2.0, 2.0, 0.0),
        ];
        assert_eq!(simplify(&bent, 0.01, 8), [bent[0], bent[2], bent[4]]);
        assert_eq!(simplify(&bent, 0.01, 2), [bent[0], bent[4]], "no more points than allowed");
    }

    #[test]
    fn a_point_projects_onto_its_nearest_segment_with_its_arc_length() {
        let axis = [V3::zeros(), V3::new(0.0, 2.0, 0.0), V3::new(2.0, 2.0, 0.0)];
        assert_eq!(project(&axis, &V3::new(0.3, 1.5, 0.0)), (0, 1.5));
        assert_eq!(project(&axis, &V3::new(1.0, 2.4, 0.0)), (1, 3.0));
        assert_eq!(project(&axis, &V3::new(0.0, -1.0, 0.0)), (0, 0.0), "before the start: the start");
    }

    #[test]
    fn a_side_branch_run_back_meets_its_parent_where_it_grew() {
        // A trunk up Y bending toward X at 2; a branch grown at height 1.5, heading up and out,
        // its first point found 0.4 out from the trunk's axis.
        let trunk = [V3::zeros(), V3::new(0.0, 2.0, 0.0), V3::new(1.0, 3.0, 0.0)];
        let direction = V3::new(1.0, 1.0, 0.0);
        let start = V3::new(0.0, 1.5, 0.0) + 0.4 * direction;
        let (pivot, segment) = pivot_on(&trunk, &start, &direction);
        assert!((pivot - V3::new(0.0, 1.5, 0.0)).norm() < 1e-9, "{pivot}");
        assert_eq!(segment, 0);
        // One whose run back misses the axis gets the axis's point nearest that line.
        let (pivot, _) = pivot_on(&trunk, &V3::new(0.5, 1.0, 0.5), &V3::new(1.0, 0.0, 0.0));
        assert!((pivot - V3::new(0.0, 1.0, 0.0)).norm() < 1e-9, "{pivot}");
    }
}
