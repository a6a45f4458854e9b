//! Agglomerative clustering of a condensed dissimilarity matrix by the nearest-neighbour chain
//! (Murtagh 1983; Müllner 2011) with the Lance-Williams update: O(n^2) time, the condensed
//! `n (n - 1) / 2` matrix as the only O(n^2) memory, updated in place. Only the clusters still
//! active are visited (a sorted list), the strided half of each row is reached through
//! precomputed row offsets, and Ward's criterion works on squared dissimilarities so that its
//! update needs no square root; the heights are the square roots at the end.
//!
//! The result follows SciPy's `linkage` conventions: `n - 1` merges in order of height, the
//! cluster made by merge `i` labelled `n + i`, the smaller label first. Ward's criterion is
//! applied through the Lance-Williams update on the given dissimilarities, as SciPy and
//! fastcluster do; windcap's composite motion distance is not Euclidean, so the heights are
//! that update's values, not variances of points in some space.

use crate::error::{Error, Result};
use crate::unionfind::UnionFind;

/// The merge criterion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Linkage {
    /// Ward's minimum-variance criterion (the paper's choice, its equation 4).
    Ward,
    /// The mean dissimilarity between the two groups' members (the paper's equations 1-3).
    Average,
}

/// One merge of the dendrogram, a row of SciPy's linkage matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Merge {
    /// The smaller label of the two merged clusters.
    pub a: usize,
    /// The larger label.
    pub b: usize,
    /// The dissimilarity between them when they merged.
    pub height: f64,
    /// Observations in the merged cluster.
    pub count: usize,
}

/// The number of entries of the condensed matrix of `n` observations.
pub fn condensed_len(n: usize) -> usize {
    n * n.saturating_sub(1) / 2
}

/// Where row `i` of the condensed matrix of `n` observations starts, less `i + 1`: the pair
/// `i < j` is at `condensed_row(n, i) + j` (wrapping, as row 0 starts below 1).
pub fn condensed_row(n: usize, i: usize) -> usize {
    (n * i).wrapping_sub(i * (i + 1) / 2).wrapping_sub(i + 1)
}

/// Clusters `n` observations from their condensed dissimilarities (row-major upper triangle,
/// as SciPy's `squareform`), which must be finite and non-negative. The matrix is the working
/// memory of the algorithm and is overwritten, so no second O(n^2) copy is made.
pub fn compute_linkage(condensed: &mut [f64], n: usize, linkage: Linkage) -> Result<Vec<Merge>> {
    if n < 2 {
        return Err(Error::invalid("linkage", format!("{n} observation(s): clustering needs at least 2")));
    }
    if condensed.len() != condensed_len(n) {
        return Err(Error::invalid(
            "linkage",
            format!("{} dissimilarities for {n} observations; {} expected", condensed.len(), condensed_len(n)),
        ));
    }
    // One pass checks every entry and, for Ward, squares it (the matrix is consumed either way).
    let square = linkage == Linkage::Ward;
    for (i, v) in condensed.iter_mut().enumerate() {
        if !(v.is_finite() && *v >= 0.0) {
            return Err(Error::invalid("linkage", format!("dissimilarity {i} is {v}, not a finite distance")));
        }
        if square {
            *v *= *v;
        }
    }
    Ok(nn_chain(condensed, n, linkage))
}

/// The nearest-neighbour chain over `d` (consumed; squared already for Ward). Merges come out
/// of the chain in no height order; they are sorted stably by height and labelled as SciPy
/// does.
fn nn_chain(d: &mut [f64], n: usize, linkage: Linkage) -> Vec<Merge> {
    let ward = linkage == Linkage::Ward;
    // d[row[i] + j] is the dissimilarity of i < j.
    let row: Vec<usize> = (0..n).map(|i| condensed_row(n, i)).collect();
    let at = |i: usize, j: usize| if i < j { row[i].wrapping_add(j) } else { row[j].wrapping_add(i) };
    let mut size = vec![1usize; n];
    let mut active: Vec<usize> = (0..n).collect();
    let mut chain: Vec<usize> = Vec::with_capacity(n);
    let mut raw: Vec<(usize, usize, f64)> = Vec::with_capacity(n - 1);
    for _ in 0..n - 1 {
        if chain.is_empty() {
            chain.push(active[0]);
        }
        let (x, y, height) = loop {
            let x = *chain.last().expect("not empty");
            let previous = (chain.len() > 1).then(|| chain[chain.len() - 2]);
            let (mut best, mut y) = match previous {
                Some(p) => (d[at(x, p)], p),
                None => (f64::INFINITY, usize::MAX),
            };
            let split = active.partition_point(|&i| i < x);
            let mut consider = |d: &[f64], i: usize, entry: usize| {
                if d[entry] < best {
                    best = d[entry];
                    y = i;
                }
            };
            // Down x's column below the diagonal, prefetched; along its row above it (active[split]
            // is x itself).
            walk(
                d,
                &active[..split],
                |d, i| prefetch(d, row[i].wrapping_add(x)),
                |d, i| consider(d, i, row[i].wrapping_add(x)),
            );
            let base = row[x];
            for &i in &active[split + 1..] {
                consider(d, i, base.wrapping_add(i));
            }
            if Some(y) == previous {
                chain.truncate(chain.len() - 2);
                break (x, y, best);
            }
            chain.push(y);
        };
        let (x, y) = (x.min(y), x.max(y));
        let (nx, ny) = (size[x] as f64, size[y] as f64);
        raw.push((x, y, if ward { height.sqrt() } else { height }));
        // The merged cluster lives on at y.
        size[y] += size[x];
        size[x] = 0;
        let gone = active.binary_search(&x).expect("x is active");
        active.remove(gone);
        let update = |dx: f64, dy: f64, i: usize| {
            if ward {
                let ni = size[i] as f64;
                ((nx + ni) * dx + (ny + ni) * dy - ni * height) / (nx + ny + ni)
            } else {
                (nx * dx + ny * dy) / (nx + ny)
            }
        };
        // Three stretches of the active list: below x (both entries down a column), between x
        // and y (x's row, y's column), above y (both rows).
        let (below_x, below_y) = (active.partition_point(|&i| i < x), active.partition_point(|&i| i < y));
        let (rx, ry) = (row[x], row[y]);
        walk(
            d,
            &active[..below_x],
            |d, i| {
                let r = row[i];
                prefetch(d, r.wrapping_add(x));
                prefetch(d, r.wrapping_add(y));
            },
            |d, i| {
                let r = row[i];
                d[r.wrapping_add(y)] = update(d[r.wrapping_add(x)], d[r.wrapping_add(y)], i);
            },
        );
        walk(
            d,
            &active[below_x..below_y],
            |d, i| prefetch(d, row[i].wrapping_add(y)),
            |d, i| {
                let iy = row[i].wrapping_add(y);
                d[iy] = update(d[rx.wrapping_add(i)], d[iy], i);
            },
        );
        for &i in &active[below_y + 1..] {
            let iy = ry.wrapping_add(i);
            d[iy] = update(d[rx.wrapping_add(i)], d[iy], i);
        }
    }
    label(raw, n)
}

/// How many entries ahead a column walk asks for: a column's entries lie a row apart, a stride
/// that shrinks by one entry a row, which the hardware's own prefetching does not follow.
const PREFETCH: usize = 32;

/// Runs `body` on each cluster of `column`, having asked with `ahead` for the entries of the
/// one [`PREFETCH`] places further on.
fn walk(
    d: &mut [f64],
    column: &[usize],
    mut ahead: impl FnMut(&[f64], usize),
    mut body: impl FnMut(&mut [f64], usize),
) {
    let split = column.len().saturating_sub(PREFETCH);
    for (&i, &later) in column[..split].iter().zip(&column[PREFETCH.min(column.len())..]) {
        ahead(d, later);
        body(d, i);
    }
    column[split..].iter().for_each(|&i| body(d, i));
}

/// Asks the processor to bring `d[index]` into cache (nothing elsewhere, or out of range).
#[inline(always)]
fn prefetch(d: &[f64], index: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(v) = d.get(index) {
        // SAFETY: a prefetch only hints the cache; the address is that of an element of `d`.
        unsafe { std::arch::x86_64::_mm_prefetch(std::ptr::from_ref(v).cast::<i8>(), std::arch::x86_64::_MM_HINT_T0) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (d, index);
}

/// Sorts the chain's merges stably by height and gives each new cluster SciPy's label: merge
/// `i` makes cluster `n + i`, the smaller label first.
fn label(mut raw: Vec<(usize, usize, f64)>, n: usize) -> Vec<Merge> {
    raw.sort_by(|a, b| a.2.total_cmp(&b.2));
    let mut sets = UnionFind::new(2 * n - 1);
    let mut size = vec![1usize; 2 * n - 1];
    raw.into_iter()
        .enumerate()
        .map(|(k, (x, y, height))| {
            let (rx, ry) = (sets.find(x), sets.find(y));
            let new = n + k;
            sets.join_under(rx, ry, new);
            size[new] = size[rx] + size[ry];
            Merge { a: rx.min(ry), b: rx.max(ry), height, count: size[new] }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on a line at 0, 1, 5 and 6: the two pairs merge first, then the pairs.
    fn line() -> Vec<f64> {
        let x = [0.0f64, 1.0, 5.0, 6.0];
        let mut d = Vec::new();
        for i in 0..4 {
            for j in i + 1..4 {
                d.push((x[i] - x[j]).abs());
            }
        }
        d
    }

    #[test]
    fn condensed_rows_index_pairs_in_scipys_order() {
        let n = 4;
        let pairs: Vec<usize> =
            (0..n).flat_map(|i| (i + 1..n).map(move |j| condensed_row(n, i).wrapping_add(j))).collect();
        assert_eq!(pairs, (0..condensed_len(n)).collect::<Vec<_>>());
        assert_eq!(condensed_len(1), 0);
    }

    #[test]
    fn average_linkage_of_points_on_a_line() {
        let m = compute_linkage(&mut line(), 4, Linkage::Average).unwrap();
        assert_eq!((m[0].a, m[0].b, m[0].height, m[0].count), (0, 1, 1.0, 2));
        assert_eq!((m[1].a, m[1].b, m[1].height, m[1].count), (2, 3, 1.0, 2));
        // The mean of |0-5|, |0-6|, |1-5|, |1-6|.
        assert_eq!((m[2].a, m[2].b, m[2].height, m[2].count), (4, 5, 5.0, 4));
    }

    #[test]
    fn ward_linkage_of_points_on_a_line() {
        let m = compute_linkage(&mut line(), 4, Linkage::Ward).unwrap();
        // Ward's height for two clusters of two with centroids 0.5 and 5.5:
        // sqrt(2 * 2 * 2 / 4) * 5 = sqrt(2) * 5.
        assert!((m[2].height - 5.0 * 2f64.sqrt()).abs() < 1e-12, "{m:?}");
        assert_eq!(m[2].count, 4);
    }

    #[test]
    fn bad_matrices_are_refused() {
        assert!(compute_linkage(&mut [1.0], 1, Linkage::Ward).is_err());
        assert!(compute_linkage(&mut [1.0, 2.0], 3, Linkage::Ward).is_err());
        assert!(compute_linkage(&mut [1.0, f64::NAN, 2.0], 3, Linkage::Ward).unwrap_err().to_string().contains("NaN"));
    }
}
