//! Agglomerative clustering of a condensed dissimilarity matrix, by Müllner's algorithms (the
//! `kodama` crate): the nearest-neighbour chain with the Lance-Williams update, O(n^2) time,
//! the condensed `n (n - 1) / 2` matrix as the only O(n^2) memory.
//!
//! The result follows SciPy's `linkage` conventions: `n - 1` merges in order of height, the
//! cluster made by merge `i` labelled `n + i`, the smaller label first. Ward's criterion is
//! applied through the Lance-Williams update on the given dissimilarities, as SciPy and
//! fastcluster do; windcap's composite motion distance is not Euclidean, so the heights are
//! that update's values, not variances of points in some space.

use crate::error::{Error, Result};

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
    if let Some(i) = condensed.iter().position(|d| !(d.is_finite() && *d >= 0.0)) {
        return Err(Error::invalid("linkage", format!("dissimilarity {i} is {}, not a finite distance", condensed[i])));
    }
    let method = match linkage {
        Linkage::Ward => kodama::Method::Ward,
        Linkage::Average => kodama::Method::Average,
    };
    let dendrogram = kodama::linkage(condensed, n, method);
    Ok(dendrogram
        .steps()
        .iter()
        .map(|s| Merge {
            a: s.cluster1.min(s.cluster2),
            b: s.cluster1.max(s.cluster2),
            height: s.dissimilarity,
            count: s.size,
        })
        .collect())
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
