//! Cutting a dendrogram into terminal groups. Undoing its last `k - 1` merges leaves `k`
//! groups; because every cut comes from one dendrogram, a coarser cut's groups are unions of a
//! finer cut's, and the merges above a cut form the binary tree of intermediate groups.

use crate::cluster::linkage::Merge;
use crate::error::{Error, Result};

/// Group labels for `n` observations after the first `n - k` merges: `k` groups, labelled
/// 0 to k - 1 in order of their first observation.
pub fn cut_into_groups(merges: &[Merge], n: usize, k: usize) -> Result<Vec<usize>> {
    if merges.len() + 1 != n {
        return Err(Error::invalid("dendrogram", format!("{} merges for {n} observations", merges.len())));
    }
    if k == 0 || k > n {
        return Err(Error::option("groups", format!("{k} groups asked of {n} features; give 1 to {n}")));
    }
    Ok(labels_after(merges, n, n - k))
}

/// Group labels after every merge no higher than `height`.
pub fn cut_at_height(merges: &[Merge], n: usize, height: f64) -> Result<Vec<usize>> {
    if merges.len() + 1 != n {
        return Err(Error::invalid("dendrogram", format!("{} merges for {n} observations", merges.len())));
    }
    if !height.is_finite() {
        return Err(Error::option("cut_height", format!("{height} is not a height")));
    }
    Ok(labels_after(merges, n, merges.iter().take_while(|m| m.height <= height).count()))
}

/// The labels once the first `applied` merges are made, by union-find over the merges.
fn labels_after(merges: &[Merge], n: usize, applied: usize) -> Vec<usize> {
    let mut parent: Vec<usize> = (0..n + merges.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for (i, m) in merges.iter().take(applied).enumerate() {
        let (ra, rb) = (root(&mut parent, m.a), root(&mut parent, m.b));
        parent[ra] = n + i;
        parent[rb] = n + i;
    }
    let mut label_of_root = std::collections::HashMap::new();
    (0..n)
        .map(|i| {
            let r = root(&mut parent, i);
            let next = label_of_root.len();
            *label_of_root.entry(r).or_insert(next)
        })
        .collect()
}

/// How [`choose_group_count`] chose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Choice {
    /// The elbow of the log dispersion curve, this far (natural log units) below its chord.
    Elbow(f64),
    /// The cut with this many groups already holds identical features only.
    Exact,
}

/// The number of groups, within `min..=max`, at the elbow of the dendrogram's within-group
/// dispersion. With k groups, the dispersion `W(k)` is the sum of the squared heights of the
/// merges made (for Ward's criterion, twice the within-group sum of squares). `ln W(k)` falls
/// steeply while merges join different branches and flattens once they only join features of
/// one; the elbow is the k whose point lies furthest below the chord from k = 1 to k = `max`.
/// A log scale, because the heights of a hierarchy fall by factors from level to level: the
/// largest absolute drops are always among the first few merges, which split the trunk.
pub fn choose_group_count(merges: &[Merge], n: usize, min: usize, max: usize) -> Result<(usize, Choice)> {
    let max = max.min(n);
    if min < 2 || min > max {
        return Err(Error::option("group_range", format!("no group count between {min} and {max} for {n} features")));
    }
    if merges.len() + 1 != n {
        return Err(Error::invalid("dendrogram", format!("{} merges for {n} observations", merges.len())));
    }
    // dispersion[k - 1] = W(k): merges[..n - k] are made with k groups left.
    let mut dispersion = vec![0f64; max];
    let below: f64 = merges[..n - max].iter().map(|m| m.height * m.height).sum();
    dispersion[max - 1] = below;
    for k in (1..max).rev() {
        let h = merges[n - k - 1].height;
        dispersion[k - 1] = dispersion[k] + h * h;
    }
    if let Some(k) = (min..=max).find(|&k| dispersion[k - 1] <= 0.0) {
        return Ok((k, Choice::Exact));
    }
    if dispersion[max - 1] <= 0.0 {
        // Fewer than `min` groups are exact already: the finest allowed cut is as good as any.
        return Ok((min, Choice::Exact));
    }
    let (first, last) = (dispersion[0].ln(), dispersion[max - 1].ln());
    let below_chord = |k: usize| {
        let chord = first + (last - first) * (k - 1) as f64 / (max - 1).max(1) as f64;
        chord - dispersion[k - 1].ln()
    };
    let k = (min..=max).max_by(|&a, &b| below_chord(a).total_cmp(&below_chord(b)).then(b.cmp(&a))).unwrap_or(min);
    Ok((k, Choice::Elbow(below_chord(k))))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cluster::linkage::{Linkage, compute_linkage};

    fn three_blobs() -> (Vec<f64>, usize) {
        let pts = [0.0f64, 0.2, 0.4, 10.0, 10.3, 10.5, 30.0, 30.1];
        let mut d = Vec::new();
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                d.push((pts[i] - pts[j]).abs());
            }
        }
        (d, pts.len())
    }

    #[test]
    fn cuts_find_the_blobs_and_nest() {
        let (mut d, n) = three_blobs();
        let m = compute_linkage(&mut d, n, Linkage::Ward).unwrap();
        assert_eq!(cut_into_groups(&m, n, 3).unwrap(), [0, 0, 0, 1, 1, 1, 2, 2]);
        assert_eq!(cut_into_groups(&m, n, 1).unwrap(), [0; 8]);
        assert_eq!(cut_into_groups(&m, n, 8).unwrap(), (0..8).collect::<Vec<_>>());
        // Every group of the 4-group cut lies inside one group of the 3-group cut.
        let (fine, coarse) = (cut_into_groups(&m, n, 4).unwrap(), cut_into_groups(&m, n, 3).unwrap());
        for g in 0..4 {
            let parents: std::collections::HashSet<usize> =
                (0..n).filter(|&i| fine[i] == g).map(|i| coarse[i]).collect();
            assert_eq!(parents.len(), 1);
        }
        assert_eq!(cut_at_height(&m, n, 2.0).unwrap(), [0, 0, 0, 1, 1, 1, 2, 2]);
        assert_eq!(choose_group_count(&m, n, 2, 6).unwrap().0, 3);
        assert_eq!(choose_group_count(&m, n, 2, 7).unwrap().0, 3);
        assert!(cut_into_groups(&m, n, 9).unwrap_err().to_string().contains("groups:"));
    }
}
