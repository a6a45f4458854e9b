//! The subspace-aware distance ([`Composite::Subspace`](crate::cluster::distance::Composite)):
//! what sees rigid parts turning in depth, which no 2D distance between tracks follows.
//!
//! Under an affine camera the trajectories of one rigid part's points (each a column of its
//! 2F positions) span a linear subspace of dimension at most 4 (Tomasi and Kanade 1992), so
//! each is a combination of the others of its part. The least-squares self-expression (Lu et
//! al. 2012) finds those combinations for all tracks at once: over the unit-length
//! trajectories `X`, `C = (X^T X + lambda I)^-1 X^T X`, computed as `X^T (X X^T + lambda I)^-1
//! X` (a 2F x 2F solve). `|C| + |C^T|`, scaled to a largest entry of 1, is an affinity that is
//! high within a part. It is multiplied by the rigid distance's own affinity, `exp(-d / (10
//! median d))`, which separates parts that differ on screen; the product's normalised matrix
//! `D^-1/2 A D^-1/2` gives each track its row of the top K eigenvectors, scaled to unit length
//! (a spectral embedding), and the distance between two tracks is the Euclidean distance
//! between their rows, which the hierarchy's Ward linkage then groups.
//!
//! A partial track has no whole trajectory: its pairs take the median of the complete pairs'
//! self-expression affinity, so the rigid distance alone places it.
//!
//! On Hopkins 155 (`tools/bench_hopkins.py`) this gives 2.76% mean misclassification at the
//! true number of motions, against the rigid distance's 10.70%; on plants, whose branches bend
//! and whose leaves flutter, it does not yet beat the rigid distance, which stays the default.

use nalgebra::{DMatrix, SymmetricEigen};

use crate::cluster::distance::Paths;
use crate::error::{Error, Result};

/// The self-expression's ridge.
pub const LAMBDA: f64 = 1e-5;
/// The rigid distance's affinity falls by e over this many of its median distances.
pub const RIGID_SCALE: f64 = 10.0;

/// The condensed (row-major upper triangle) embedding distances of the tracks `paths`, from
/// `rigid` (the rigid distance's condensed matrix of the same tracks) and the trajectories'
/// self-expression, in the top `k` eigenvectors.
pub fn embedding_distances(paths: &Paths, rigid: &[f64], k: usize) -> Result<Vec<f64>> {
    let frames = paths.x.len();
    let n = paths.x.first().map_or(0, Vec::len);
    if rigid.len() != n * n.saturating_sub(1) / 2 || k == 0 || k > n {
        return Err(Error::invalid("tracks", format!("{k} groups of {n} features cannot be embedded")));
    }
    let complete: Vec<usize> =
        (0..n).filter(|&i| (0..frames).all(|t| paths.x[t][i].is_finite() && paths.y[t][i].is_finite())).collect();
    let m = complete.len();
    // The complete trajectories, one unit-length column each.
    let mut x = DMatrix::<f64>::zeros(2 * frames, m);
    for (c, &i) in complete.iter().enumerate() {
        for t in 0..frames {
            x[(2 * t, c)] = paths.x[t][i] as f64;
            x[(2 * t + 1, c)] = paths.y[t][i] as f64;
        }
        let norm = x.column(c).norm();
        if norm > 0.0 {
            x.column_mut(c).unscale_mut(norm);
        }
    }
    let mut gram = &x * x.transpose();
    for d in 0..2 * frames {
        gram[(d, d)] += LAMBDA;
    }
    let solved = gram
        .cholesky()
        .ok_or_else(|| Error::invalid("tracks", "the trajectories' self-expression is singular"))?
        .solve(&x);
    let c = x.transpose() * solved;
    // The self-expression affinity of each pair of complete tracks (a < b), its largest entry
    // 1; pairs with a partial track take the median of the complete pairs'.
    let mut expressed: Vec<f64> = Vec::with_capacity(m * m.saturating_sub(1) / 2);
    for a in 0..m {
        for b in a + 1..m {
            expressed.push(c[(a, b)].abs() + c[(b, a)].abs());
        }
    }
    let largest = expressed.iter().copied().fold(0.0, f64::max);
    if largest > 0.0 {
        expressed.iter_mut().for_each(|v| *v /= largest);
    } else {
        expressed.fill(1.0);
    }
    let neutral = if expressed.is_empty() {
        1.0
    } else {
        let mut sorted = expressed.clone();
        sorted.sort_by(f64::total_cmp);
        sorted[sorted.len() / 2]
    };
    let mut affinity = DMatrix::<f64>::from_element(n, n, neutral);
    let mut pairs = expressed.into_iter();
    for (a, &i) in complete.iter().enumerate() {
        for &j in &complete[a + 1..] {
            let v = pairs.next().expect("one value per pair of complete tracks");
            affinity[(i, j)] = v;
            affinity[(j, i)] = v;
        }
    }
    let mut positive: Vec<f64> = rigid.iter().copied().filter(|d| *d > 0.0).collect();
    positive.sort_by(f64::total_cmp);
    let scale = RIGID_SCALE * positive.get(positive.len() / 2).copied().unwrap_or(1.0);
    let mut at = 0;
    for i in 0..n {
        affinity[(i, i)] = 0.0;
        for j in i + 1..n {
            let r = (-rigid[at] / scale).exp();
            affinity[(i, j)] *= r;
            affinity[(j, i)] *= r;
            at += 1;
        }
    }
    let degree: Vec<f64> = (0..n).map(|i| affinity.row(i).sum().max(1e-12).sqrt()).collect();
    for i in 0..n {
        for j in 0..n {
            affinity[(i, j)] /= degree[i] * degree[j];
        }
    }
    let eigen = SymmetricEigen::new(affinity);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]).then(a.cmp(&b)));
    let mut rows = vec![vec![0f64; k]; n];
    for (i, row) in rows.iter_mut().enumerate() {
        for (d, &e) in order[..k].iter().enumerate() {
            row[d] = eigen.eigenvectors[(i, e)];
        }
        let norm = row.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm > 1e-12 {
            row.iter_mut().for_each(|v| *v /= norm);
        }
    }
    let mut condensed = Vec::with_capacity(rigid.len());
    for i in 0..n {
        for j in i + 1..n {
            condensed.push(rows[i].iter().zip(&rows[j]).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt());
        }
    }
    Ok(condensed)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two rigid bodies turning in depth about different axes at different rates while drifting
    /// apart, seen by an affine camera: their points' trajectories span two rank-4 subspaces.
    #[test]
    fn two_bodies_turning_in_depth_are_told_apart() {
        let frames = 30;
        let body = |seed: usize, axis: [f64; 3], speed: f64, centre: [f64; 2], drift: [f64; 2]| -> Vec<Vec<[f64; 2]>> {
            (0..12)
                .map(|p| {
                    let q = [
                        ((p * 37 + seed * 11) % 17) as f64 / 8.0 - 1.0,
                        ((p * 53 + seed * 7) % 19) as f64 / 9.0 - 1.0,
                        ((p * 29 + seed * 5) % 13) as f64 / 6.0 - 1.0,
                    ];
                    (0..frames)
                        .map(|t| {
                            let a = speed * t as f64;
                            // Rodrigues' rotation of q about the unit axis by a.
                            let (s, c) = a.sin_cos();
                            let dot = axis[0] * q[0] + axis[1] * q[1] + axis[2] * q[2];
                            let cross = [
                                axis[1] * q[2] - axis[2] * q[1],
                                axis[2] * q[0] - axis[0] * q[2],
                                axis[0] * q[1] - axis[1] * q[0],
                            ];
                            let r: Vec<f64> =
                                (0..3).map(|d| q[d] * c + cross[d] * s + axis[d] * dot * (1.0 - c)).collect();
                            let t = t as f64;
                            [centre[0] + drift[0] * t + 40.0 * r[0], centre[1] + drift[1] * t + 40.0 * r[1]]
                        })
                        .collect()
                })
                .collect()
        };
        let mut points = body(1, [0.0, 1.0, 0.0], 0.04, [100.0, 100.0], [1.0, 0.0]);
        points.extend(body(2, [0.8, 0.0, 0.6], 0.07, [130.0, 110.0], [0.0, 1.5]));
        let n = points.len();
        let paths = Paths {
            x: (0..frames).map(|t| points.iter().map(|p| p[t][0] as f32).collect()).collect(),
            y: (0..frames).map(|t| points.iter().map(|p| p[t][1] as f32).collect()).collect(),
        };
        // A rigid distance that cannot tell them apart: every pair alike.
        let rigid = vec![1.0; n * (n - 1) / 2];
        let d = embedding_distances(&paths, &rigid, 2).unwrap();
        let at = |i: usize, j: usize| d[i * n - i * (i + 1) / 2 + (j - i - 1)];
        let mean = |pairs: Vec<(usize, usize)>| pairs.iter().map(|&(i, j)| at(i, j)).sum::<f64>() / pairs.len() as f64;
        let within =
            mean((0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).filter(|&(i, j)| (i < 12) == (j < 12)).collect());
        let across = mean((0..12).flat_map(|i| (12..n).map(move |j| (i, j))).collect());
        assert!(within < 0.25 * across, "within a body {within} on average, across {across}");
        assert!(embedding_distances(&paths, &rigid[1..], 2).is_err());
    }
}
