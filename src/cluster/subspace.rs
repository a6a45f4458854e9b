//! The subspace-aware distance ([`Distance::Subspace`](crate::cluster::hierarchy::Distance)):
//! what sees rigid parts turning in depth, which no 2D distance between tracks follows.
//!
//! Under an affine camera the trajectories of one rigid part's points (each a column of its
//! 2F positions) span a linear subspace of dimension at most 4 (Tomasi and Kanade 1992). Three
//! affinities between tracks are multiplied:
//! - the least-squares self-expression (Lu et al. 2012): over the unit-length trajectories
//!   `X`, `C = (X^T X + lambda I)^-1 X^T X`, computed as `X^T (X X^T + lambda I)^-1 X` (a 2F x
//!   2F solve); `|C| + |C^T|`, scaled to a largest entry of 1, is high within a part;
//! - the shape interaction of the trajectories' first `r` right singular vectors (Costeira and
//!   Kanade 1998, robustified as Ji, Salzmann and Li 2015 do): each track's row of them at unit
//!   length, the affinity the squared cosine between two rows;
//! - the rigid distance's own, `exp(-d / (10 median d))`, which separates parts that differ on
//!   screen.
//!
//! The product's normalised matrix `D^-1/2 A D^-1/2` gives each track its row of the top K
//! eigenvectors, at unit length (a spectral embedding); Ward's linkage of those rows gives K
//! groups. The rank `r` is chosen among K to 4K (at most 16 of them, evenly spaced; 6 above 1,000 tracks) as
//! the one whose K groups have the smallest normalised cut of the affinity. The distance
//! between two tracks is the Euclidean distance between their rows of the chosen embedding,
//! which the hierarchy's Ward linkage then groups, so the levels of detail stay.
//!
//! The automatic cut embeds once for each count it tries. Above 1,000 tracks it counts (and
//! chooses the rank) on 500 of them evenly spaced, and makes only the chosen embedding of all:
//! on 16 sets of 1,500 and 3,000 tracks of 3 to 8 bodies it chose the same counts as counting
//! on every track, 2.5 times as fast.
//!
//! A partial track has no whole trajectory: its pairs take the median of the complete pairs'
//! self-expression and shape affinities, so the rigid distance alone places it.
//!
//! On Hopkins 155 (`tools/bench_hopkins.py`) this gives 1.48% mean misclassification at the
//! true number of motions, against the rigid distance's 10.70%; on plants, whose branches bend
//! and whose leaves flutter, it does not beat the rigid distance, which stays the default.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::matmul;
use faer::linalg::solvers::Solve;
use faer::matrix_free::eigen::{PartialEigenParams, partial_self_adjoint_eigen, partial_self_adjoint_eigen_scratch};
use faer::{Accum, Col, Mat, MatRef, Par, Side};
use rayon::prelude::*;

use crate::cluster::cut::cut_into_groups;
use crate::cluster::distance::Paths;
use crate::cluster::linkage::{Linkage, Merge, compute_linkage};
use crate::cluster::linkage::{condensed_len, condensed_row};
use crate::error::{Error, Result, option_ref};
use crate::numeric::median;

/// The self-expression's ridge.
pub const LAMBDA: f64 = 1e-5;
/// The rigid distance's affinity falls by e over this many of its median distances.
pub const RIGID_SCALE: f64 = 10.0;
/// The most shape-interaction ranks tried, with at most [`DENSE_LIMIT`] tracks and with more.
pub const RANKS: (usize, usize) = (16, 6);
/// Above this many tracks the top eigenvectors come from a partial (Lanczos) decomposition.
const DENSE_LIMIT: usize = 1000;
/// The Lanczos iteration's restarts before the dense decomposition is used instead.
const LANCZOS_RESTARTS: usize = 40;

/// A spectral embedding of the tracks and its `k` groups.
pub struct Embedding {
    /// The normalised cut of the affinity by the groups.
    pub cut: f64,
    /// The rank of the shape interaction it was made with.
    pub rank: usize,
    /// The condensed (row-major upper triangle) distances between the tracks' rows.
    pub distances: Vec<f64>,
    /// Ward's linkage of `distances`, whose cut into `k` gave the groups.
    pub merges: Vec<Merge>,
}

/// The embedding of the tracks `paths`, from `rigid` (the rigid distance's condensed matrix of
/// the same tracks) and the trajectories' subspaces, in the top `k` eigenvectors.
pub fn embedding_distances(paths: &Paths, rigid: &[f64], k: usize) -> Result<Embedding> {
    Affinities::new(paths, rigid, k)?.embed(k)
}

/// The number of groups between `min` and `max` (at most the tracks' count) that the subspace
/// affinity holds, and the embedding distances in that many eigenvectors: the fewest groups
/// past which one more would raise the normalised cut by more than [`SPLIT_CUT`] (a new
/// boundary through a rigid part cuts many of its ties), `max` if none does. Also the rise
/// the next group would make.
///
/// Above [`DENSE_LIMIT`] tracks the count and the rank are chosen on [`COUNT_SUBSET`] of them,
/// evenly spaced in their order, and only the chosen embedding is made of them all: the
/// count's many embeddings then each cost a sixteenth of one over every track.
pub fn count_and_embed(paths: &Paths, rigid: &[f64], min: usize, max: usize) -> Result<(usize, f64, Embedding)> {
    let n = paths.x.first().map_or(0, Vec::len);
    let (min, max) = (min.max(1).min(n), max.min(n));
    if min > max {
        return Err(Error::option("max_groups", format!("{max} is fewer than {} {min}", option_ref("min_groups"))));
    }
    if n <= DENSE_LIMIT || rigid.len() != condensed_len(n) {
        return count(&Affinities::new(paths, rigid, max)?, min, max);
    }
    let chosen: Vec<usize> = (0..COUNT_SUBSET).map(|i| i * n / COUNT_SUBSET).collect();
    let sampled = Paths {
        x: paths.x.iter().map(|row| chosen.iter().map(|&i| row[i]).collect()).collect(),
        y: paths.y.iter().map(|row| chosen.iter().map(|&i| row[i]).collect()).collect(),
    };
    let mut between = Vec::with_capacity(condensed_len(COUNT_SUBSET));
    for (a, &i) in chosen.iter().enumerate() {
        between.extend(chosen[a + 1..].iter().map(|&j| rigid[condensed_row(n, i).wrapping_add(j)]));
    }
    let max = max.min(COUNT_SUBSET);
    let mut subset = Affinities::new(&sampled, &between, max)?;
    subset.sampled = true;
    let (k, rise, counted) = count(&subset, min, max)?;
    let all = Affinities::new(paths, rigid, k)?;
    Ok((k, rise, embedding(all.base.as_ref(), all.shapes.as_ref(), &all.complete, counted.rank, k, true)?))
}

/// [`count_and_embed`] over the tracks `affinities` holds.
fn count(affinities: &Affinities, min: usize, max: usize) -> Result<(usize, f64, Embedding)> {
    let mut embedded = affinities.embed(min)?;
    for k in min..max {
        let next = affinities.embed(k + 1)?;
        let rise = next.cut - embedded.cut;
        if rise > SPLIT_CUT {
            return Ok((k, rise, embedded));
        }
        embedded = next;
    }
    Ok((max, f64::NAN, embedded))
}

/// How many of the tracks, above [`DENSE_LIMIT`] of them, the automatic cut counts on.
pub const COUNT_SUBSET: usize = 500;

/// A group more is made when it raises the normalised cut (the sum over groups of the share of
/// their ties that leave them) by at most this much. On Hopkins 155 a split through one rigid
/// body mostly raises it by 0.1-0.35 and a split between bodies by 0.01-0.1; of the
/// thresholds 0.03 to 0.2 tried there, 0.07 to 0.09 misgroup the fewest points (3.9-4.5%).
pub const SPLIT_CUT: f64 = 0.08;

/// What every embedding is made from: the product of the self-expression and rigid
/// affinities, and the complete trajectories' right singular vectors.
struct Affinities {
    complete: Vec<usize>,
    base: Mat<f64>,
    shapes: Mat<f64>,
    /// A subset of many tracks: its ranks tried and its eigenvectors found as theirs are.
    sampled: bool,
}

impl Affinities {
    /// Checks that `rigid` holds a distance per pair and that up to `k` groups can be made.
    fn new(paths: &Paths, rigid: &[f64], k: usize) -> Result<Self> {
        let frames = paths.x.len();
        let n = paths.x.first().map_or(0, Vec::len);
        if rigid.len() != condensed_len(n) || k == 0 || k > n {
            return Err(Error::invalid("tracks", format!("{k} groups of {n} features cannot be embedded")));
        }
        let complete: Vec<usize> =
            (0..n).filter(|&i| (0..frames).all(|t| paths.x[t][i].is_finite() && paths.y[t][i].is_finite())).collect();
        // The complete trajectories, one column each, in pixels.
        let x = Mat::<f64>::from_fn(2 * frames, complete.len(), |d, c| {
            let (t, i) = (d / 2, complete[c]);
            f64::from(if d % 2 == 0 { paths.x[t][i] } else { paths.y[t][i] })
        });
        // The two decompositions of the trajectories at once.
        let (base, shapes) = rayon::join(
            || self_expression(x.as_ref(), &complete, n),
            || {
                if complete.is_empty() {
                    return Ok(Mat::zeros(0, 0));
                }
                let svd = x.thin_svd();
                Ok(svd
                    .map_err(|_| Error::invalid("tracks", "the trajectories' singular vectors did not converge"))?
                    .V()
                    .to_owned())
            },
        );
        let (mut base, shapes) = (base?, shapes?);
        let mut positive: Vec<f64> = rigid.iter().copied().filter(|d| *d > 0.0).collect();
        let scale = RIGID_SCALE * median(&mut positive, f64::total_cmp).unwrap_or(1.0);
        // The upper triangle times the rigid affinity, then mirrored.
        let row = |i: usize| condensed_row(n, i);
        for_pairs(n, |i, j| base[(i, j)] *= (-rigid[row(i).wrapping_add(j)] / scale).exp());
        for_pairs(n, |i, j| base[(j, i)] = base[(i, j)]);
        (0..n).for_each(|i| base[(i, i)] = 0.0);
        Ok(Self { complete, base, shapes, sampled: false })
    }

    /// The embedding of the rank whose `k` groups have the smallest normalised cut.
    fn embed(&self, k: usize) -> Result<Embedding> {
        let n = self.base.nrows();
        let q = self.shapes.ncols();
        let most = (4 * k).min(q).max(k.min(q));
        let large = self.sampled || n > DENSE_LIMIT;
        let tries = if large { RANKS.1 } else { RANKS.0 };
        let mut ranks: Vec<usize> = if most <= k {
            vec![most]
        } else {
            (0..tries).map(|s| k + (s * (most - k) + (tries - 1) / 2) / (tries - 1)).collect()
        };
        ranks.dedup();
        let tried: Vec<Embedding> = ranks
            .par_iter()
            .map(|&r| embedding(self.base.as_ref(), self.shapes.as_ref(), &self.complete, r, k, large))
            .collect::<Result<_>>()?;
        // The smallest normalised cut; of equal cuts, the lowest rank.
        tried
            .into_iter()
            .reduce(|a, b| if b.cut < a.cut { b } else { a })
            .ok_or_else(|| Error::invalid("tracks", "no rank to embed the tracks in"))
    }
}

/// The self-expression affinity of every pair of the `n` tracks (`complete` their complete
/// ones, whose trajectories `x` holds in order), its largest entry 1; pairs with a partial
/// track take the complete pairs' median.
fn self_expression(x: MatRef<f64>, complete: &[usize], n: usize) -> Result<Mat<f64>> {
    let (rows, m) = (x.nrows(), x.ncols());
    let mut unit = x.to_owned();
    for c in 0..m {
        let norm = unit.col(c).norm_l2();
        if norm > 0.0 {
            unit.col_mut(c).iter_mut().for_each(|v| *v /= norm);
        }
    }
    let mut gram = Mat::<f64>::zeros(rows, rows);
    matmul(gram.as_mut(), Accum::Replace, unit.as_ref(), unit.transpose(), 1.0, Par::Seq);
    for d in 0..rows {
        gram[(d, d)] += LAMBDA;
    }
    let solved = gram
        .llt(Side::Lower)
        .map_err(|_| Error::invalid("tracks", "the trajectories' self-expression is singular"))?
        .solve(unit.as_ref());
    // The m x m product, the costliest step, in two halves of its columns at once.
    let mut c = Mat::<f64>::zeros(m, m);
    let (left, right) = c.as_mut().split_at_col_mut(m / 2);
    let (first, second) = solved.as_ref().split_at_col(m / 2);
    rayon::join(
        || matmul(left, Accum::Replace, unit.transpose(), first, 1.0, Par::Seq),
        || matmul(right, Accum::Replace, unit.transpose(), second, 1.0, Par::Seq),
    );
    // |C| + |C^T| into C's upper triangle.
    for_pairs(m, |a, b| c[(a, b)] = c[(a, b)].abs() + c[(b, a)].abs());
    let largest = (0..m).flat_map(|b| (0..b).map(move |a| (a, b))).map(|(a, b)| c[(a, b)]).fold(0f64, f64::max);
    Ok(over_all_tracks(c, complete, n, |v| if largest > 0.0 { v / largest } else { 1.0 }))
}

/// The affinity of all `n` tracks from `c`, the matrix over the complete ones (`complete`)
/// whose upper triangle holds their pairs' values: each mapped by `value`, the diagonal 0, the
/// partial pairs and the lower triangle filled by [`fill_partial`]. With every track complete,
/// `c` itself becomes it.
fn over_all_tracks(mut c: Mat<f64>, complete: &[usize], n: usize, value: impl Fn(f64) -> f64) -> Mat<f64> {
    let m = complete.len();
    let mut affinity = if m == n {
        for b in 0..m {
            c.col_mut(b).subrows_mut(0, b).iter_mut().for_each(|v| *v = value(*v));
            c[(b, b)] = 0.0;
        }
        c
    } else {
        let mut affinity = Mat::<f64>::zeros(n, n);
        for b in 0..m {
            for a in 0..b {
                affinity[(complete[a], complete[b])] = value(c[(a, b)]);
            }
        }
        affinity
    };
    fill_partial(&mut affinity, complete);
    affinity
}

/// Completes an affinity whose upper triangle holds the complete pairs' values: the partial
/// pairs set to the complete pairs' median, the lower triangle mirrored.
fn fill_partial(affinity: &mut Mat<f64>, complete: &[usize]) {
    let n = affinity.nrows();
    if complete.len() < n {
        let mut values = Vec::with_capacity(complete.len() * complete.len().saturating_sub(1) / 2);
        for (b, &j) in complete.iter().enumerate() {
            values.extend(complete[..b].iter().map(|&i| affinity[(i, j)]));
        }
        let neutral = median(&mut values, f64::total_cmp).unwrap_or(1.0);
        let mut whole = vec![false; n];
        complete.iter().for_each(|&i| whole[i] = true);
        for j in 0..n {
            for i in 0..j {
                if !(whole[i] && whole[j]) {
                    affinity[(i, j)] = neutral;
                }
            }
        }
    }
    for_pairs(n, |i, j| affinity[(j, i)] = affinity[(i, j)]);
}

/// Calls `f(a, b)` for every pair `a < b` of an `m x m` matrix's indices, a square tile of
/// them at a time: (a, b) and (b, a) then lie in the cache together, where walking one
/// triangle by rows and the other by columns would miss it at every step.
fn for_pairs(m: usize, mut f: impl FnMut(usize, usize)) {
    const TILE: usize = 32;
    for b0 in (0..m).step_by(TILE) {
        for a0 in (0..=b0).step_by(TILE) {
            for b in b0..(b0 + TILE).min(m) {
                for a in a0..(a0 + TILE).min(b) {
                    f(a, b);
                }
            }
        }
    }
}

/// The spectral embedding of the shape interaction of rank `r` times `base`, and its `k`
/// groups; its eigenvectors by the Lanczos iteration where `large` (and it can).
fn embedding(
    base: MatRef<f64>,
    shapes: MatRef<f64>,
    complete: &[usize],
    r: usize,
    k: usize,
    large: bool,
) -> Result<Embedding> {
    let n = base.nrows();
    let m = complete.len();
    let mut rows = shapes.get(.., ..r).to_owned();
    for i in 0..m {
        let norm = rows.row(i).norm_l2();
        if norm > 1e-12 {
            rows.row_mut(i).iter_mut().for_each(|v| *v /= norm);
        }
    }
    let mut cosines = Mat::<f64>::zeros(m, m);
    matmul(cosines.as_mut(), Accum::Replace, rows.as_ref(), rows.transpose(), 1.0, Par::Seq);
    let mut affinity = over_all_tracks(cosines, complete, n, |v| v.powi(2));
    for j in 0..n {
        let (a, b) = (affinity.col_mut(j).try_as_col_major_mut().unwrap().as_slice_mut(), base.col(j));
        for (i, v) in a.iter_mut().enumerate() {
            *v = if i == j { 0.0 } else { *v * b[i] };
        }
    }
    // Symmetric: each column's sum is its row's.
    let degree: Vec<f64> = (0..n).map(|j| affinity.col(j).sum()).collect();
    let scale: Vec<f64> = degree.iter().map(|d| 1.0 / d.max(1e-12).sqrt()).collect();
    let mut normalised = affinity.clone();
    for j in 0..n {
        let column = normalised.col_mut(j).try_as_col_major_mut().unwrap().as_slice_mut();
        column.iter_mut().zip(&scale).for_each(|(v, s)| *v = *v * s * scale[j]);
    }
    let vectors = top_eigenvectors(normalised, k, large)?;
    // Each track's row of them at unit length, contiguous.
    let mut rows = vec![0f64; n * k];
    for (i, row) in rows.chunks_mut(k).enumerate() {
        for (d, v) in row.iter_mut().enumerate() {
            *v = vectors[(i, d)];
        }
        let norm = row.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm > 1e-12 {
            row.iter_mut().for_each(|v| *v /= norm);
        }
    }
    let mut condensed = Vec::with_capacity(condensed_len(n));
    for i in 0..n {
        let a = &rows[i * k..(i + 1) * k];
        for b in rows[(i + 1) * k..].chunks(k) {
            condensed.push(a.iter().zip(b).map(|(p, q)| (p - q).powi(2)).sum::<f64>().sqrt());
        }
    }
    let merges = compute_linkage(&mut condensed.clone(), n, Linkage::Ward)?;
    let labels = cut_into_groups(&merges, n, k)?;
    // Each group's cut over its association: the weight of its edges leaving it over that of
    // all its edges.
    let (mut within, mut total) = (vec![0f64; k], vec![0f64; k]);
    for j in 0..n {
        let g = labels[j];
        total[g] += degree[j];
        let column = affinity.col(j);
        within[g] += (0..n).filter(|&i| labels[i] == g).map(|i| column[i]).sum::<f64>();
    }
    let cut = (0..k).map(|g| if total[g] > 0.0 { 1.0 - within[g] / total[g] } else { 0.0 }).sum();
    Ok(Embedding { cut, rank: r, distances: condensed, merges })
}

/// The `k` eigenvectors of the symmetric `matrix` (a normalised affinity, whose eigenvalues lie
/// in [-1, 1]) with the largest eigenvalues, one column each, in decreasing order; by the
/// Lanczos iteration where `large` and the matrix is large enough for its basis.
fn top_eigenvectors(mut matrix: Mat<f64>, k: usize, large: bool) -> Result<Mat<f64>> {
    let n = matrix.nrows();
    let failed = || Error::invalid("tracks", "the affinity's eigenvectors did not converge");
    let dense = |matrix: Mat<f64>| -> Result<Mat<f64>> {
        let eigen = matrix.self_adjoint_eigen(Side::Lower).map_err(|_| failed())?;
        // Eigenvalues come in increasing order.
        Ok(Mat::from_fn(n, k, |i, d| eigen.U()[(i, n - 1 - d)]))
    };
    // The Lanczos iteration keeps a basis of at least 64 and 2k vectors, which must be fewer
    // than n.
    if !large || 2 * k.max(32) >= n {
        return dense(matrix);
    }
    // Shifted by the identity, the largest eigenvalues are the largest in magnitude, which
    // the Lanczos iteration finds.
    for i in 0..n {
        matrix[(i, i)] += 1.0;
    }
    let params = PartialEigenParams { max_restarts: LANCZOS_RESTARTS, ..Default::default() };
    let mut vectors = Mat::<f64>::zeros(n, k);
    let mut values = vec![0f64; k];
    let start = Col::<f64>::from_fn(n, |i| 1.0 + 0.01 * (i % 7) as f64);
    let mut memory = MemBuffer::new(partial_self_adjoint_eigen_scratch(&matrix, k, Par::Seq, params));
    let info = partial_self_adjoint_eigen(
        vectors.as_mut(),
        &mut values,
        &matrix,
        start.as_ref(),
        1e-6,
        Par::Seq,
        MemStack::new(&mut memory),
        params,
    );
    if info.n_converged_eigen < k {
        // Eigenvalues too close together to converge in time.
        for i in 0..n {
            matrix[(i, i)] -= 1.0;
        }
        return dense(matrix);
    }
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| values[b].total_cmp(&values[a]).then(a.cmp(&b)));
    Ok(Mat::from_fn(n, k, |i, d| vectors[(i, order[d])]))
}

#[cfg(test)]
mod tests {
    use super::*;

    const FRAMES: usize = 30;

    /// The trajectories of 12 points of a rigid body turning in depth about the unit `axis` at
    /// `speed` radians a frame while drifting, seen by an affine camera: they span a rank-4
    /// subspace.
    fn body(seed: usize, axis: [f64; 3], speed: f64, centre: [f64; 2], drift: [f64; 2]) -> Vec<Vec<[f64; 2]>> {
        (0..12)
            .map(|p| {
                let q = [
                    ((p * 37 + seed * 11) % 17) as f64 / 8.0 - 1.0,
                    ((p * 53 + seed * 7) % 19) as f64 / 9.0 - 1.0,
                    ((p * 29 + seed * 5) % 13) as f64 / 6.0 - 1.0,
                ];
                (0..FRAMES)
                    .map(|t| {
                        let a = speed * t as f64;
                        // Rodrigues' rotation of q about the axis by a.
                        let (s, c) = a.sin_cos();
                        let dot = axis[0] * q[0] + axis[1] * q[1] + axis[2] * q[2];
                        let cross = [
                            axis[1] * q[2] - axis[2] * q[1],
                            axis[2] * q[0] - axis[0] * q[2],
                            axis[0] * q[1] - axis[1] * q[0],
                        ];
                        let r: Vec<f64> = (0..3).map(|d| q[d] * c + cross[d] * s + axis[d] * dot * (1.0 - c)).collect();
                        let t = t as f64;
                        [centre[0] + drift[0] * t + 40.0 * r[0], centre[1] + drift[1] * t + 40.0 * r[1]]
                    })
                    .collect()
            })
            .collect()
    }

    fn paths(points: &[Vec<[f64; 2]>]) -> Paths {
        Paths {
            x: (0..FRAMES).map(|t| points.iter().map(|p| p[t][0] as f32).collect()).collect(),
            y: (0..FRAMES).map(|t| points.iter().map(|p| p[t][1] as f32).collect()).collect(),
        }
    }

    /// Two bodies alike to the rigid distance are apart in the embedding.
    #[test]
    fn two_bodies_turning_in_depth_are_told_apart() {
        let mut points = body(1, [0.0, 1.0, 0.0], 0.04, [100.0, 100.0], [1.0, 0.0]);
        points.extend(body(2, [0.8, 0.0, 0.6], 0.07, [130.0, 110.0], [0.0, 1.5]));
        let n = points.len();
        // A rigid distance that cannot tell them apart: every pair alike.
        let rigid = vec![1.0; n * (n - 1) / 2];
        let d = embedding_distances(&paths(&points), &rigid, 2).unwrap().distances;
        let at = |i: usize, j: usize| d[condensed_row(n, i) + j];
        let mean = |pairs: Vec<(usize, usize)>| pairs.iter().map(|&(i, j)| at(i, j)).sum::<f64>() / pairs.len() as f64;
        let within =
            mean((0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).filter(|&(i, j)| (i < 12) == (j < 12)).collect());
        let across = mean((0..12).flat_map(|i| (12..n).map(move |j| (i, j))).collect());
        assert!(within < 0.25 * across, "within a body {within} on average, across {across}");
        assert!(embedding_distances(&paths(&points), &rigid[1..], 2).is_err());
    }

    /// Three bodies are counted as three, whatever the range allows above it.
    #[test]
    fn the_bodies_are_counted() {
        let mut points = body(1, [0.0, 1.0, 0.0], 0.04, [100.0, 100.0], [1.0, 0.0]);
        points.extend(body(2, [0.8, 0.0, 0.6], 0.07, [130.0, 110.0], [0.0, 1.5]));
        points.extend(body(3, [0.0, 0.6, 0.8], 0.05, [90.0, 140.0], [-0.5, 0.5]));
        let n = points.len();
        let rigid = vec![1.0; n * (n - 1) / 2];
        for max in [3, 4, 6] {
            let (k, rise, d) = count_and_embed(&paths(&points), &rigid, 2, max).unwrap();
            assert_eq!(k, 3, "with at most {max} groups");
            assert!(max == 3 || rise > SPLIT_CUT, "a fourth group raises the cut by {rise}");
            assert_eq!(d.distances.len(), rigid.len());
        }
        // Told to stop at two, it does.
        assert_eq!(count_and_embed(&paths(&points), &rigid, 2, 2).unwrap().0, 2);
        assert!(count_and_embed(&paths(&points), &rigid, 5, 4).is_err());
    }

    /// Past the dense limit the bodies are counted on a subset of the tracks, and every track
    /// is grouped with its own body's in the embedding made of them all.
    #[test]
    fn many_tracks_are_counted_on_a_subset() {
        let (axes, speeds) = ([[0.0, 1.0, 0.0], [0.8, 0.0, 0.6], [0.0, 0.6, 0.8]], [0.04, 0.07, 0.05]);
        let mut points = Vec::new();
        let mut truth = Vec::new();
        for g in 0..3 {
            // Bodies of 12 points, 31 of each of the three motions: 1,116 tracks.
            for copy in 0..31 {
                let centre = [100.0 + 10.0 * g as f64, 100.0 + 20.0 * g as f64];
                points.extend(body(copy * 3 + g, axes[g], speeds[g], centre, [0.5 * g as f64, 1.0]));
                truth.extend(std::iter::repeat_n(g, 12));
            }
        }
        let n = points.len();
        assert!(n > DENSE_LIMIT);
        let rigid = vec![1.0; n * (n - 1) / 2];
        let (k, rise, e) = count_and_embed(&paths(&points), &rigid, 2, 6).unwrap();
        assert_eq!(k, 3);
        assert!(rise > SPLIT_CUT, "a fourth group raises the cut by {rise}");
        assert_eq!(e.distances.len(), rigid.len());
        let labels = cut_into_groups(&e.merges, n, k).unwrap();
        for g in 0..3 {
            let first = labels[truth.iter().position(|&t| t == g).unwrap()];
            let same = (0..n).filter(|&i| truth[i] == g).all(|i| labels[i] == first);
            assert!(same, "body {g} split");
        }
    }
}
