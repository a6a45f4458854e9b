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
        return Err(Error::invalid("--groups", format!("{k} groups asked of {n} features; give 1 to {n}")));
    }
    Ok(labels_after(merges, n, n - k))
}

/// Group labels after every merge no higher than `height`.
pub fn cut_at_height(merges: &[Merge], n: usize, height: f64) -> Result<Vec<usize>> {
    if merges.len() + 1 != n {
        return Err(Error::invalid("dendrogram", format!("{} merges for {n} observations", merges.len())));
    }
    if !height.is_finite() {
        return Err(Error::invalid("--cut-height", format!("{height} is not a height")));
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

/// The number of groups whose cut sits in the largest relative gap between successive merge
/// heights, with `min..=max` groups; also that gap (the ratio of the heights either side).
pub fn choose_group_count(merges: &[Merge], n: usize, min: usize, max: usize) -> Result<(usize, f64)> {
    let max = max.min(n);
    if min < 2 || min > max {
        return Err(Error::invalid(
            "--min-groups/--max-groups",
            format!("no group count between {min} and {max} for {n} features"),
        ));
    }
    // With k groups the last merge made is merges[n - k - 1] and the next is merges[n - k].
    let gap = |k: usize| {
        let below = merges[n - k - 1].height;
        let above = merges[n - k].height;
        if below > 0.0 {
            above / below
        } else if above > 0.0 {
            f64::INFINITY
        } else {
            1.0
        }
    };
    let k = (min..=max.min(n - 1)).max_by(|&a, &b| gap(a).total_cmp(&gap(b)).then(b.cmp(&a))).unwrap_or(min);
    Ok((k, if k < n { gap(k) } else { 1.0 }))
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
        assert!(cut_into_groups(&m, n, 9).unwrap_err().to_string().contains("--groups"));
    }
}
