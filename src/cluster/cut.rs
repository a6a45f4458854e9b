//! Cutting a dendrogram into terminal groups. Undoing its last `k - 1` merges leaves `k`
//! groups ([`choose_group_count`] chooses how many by the motion each split explains); because
//! every cut comes from one dendrogram, a coarser cut's groups are unions of a
//! finer cut's, and the merges above a cut form the binary tree of intermediate groups.

use crate::cluster::distance::Paths;
use crate::cluster::linkage::Merge;
use crate::error::{Error, Result};
use crate::similarity::residuals_from_first;
use crate::unionfind::UnionFind;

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
    let mut sets = UnionFind::new(n + merges.len());
    for (i, m) in merges.iter().take(applied).enumerate() {
        sets.join_under(m.a, m.b, n + i);
    }
    let mut label_of_root = std::collections::HashMap::new();
    (0..n)
        .map(|i| {
            let r = sets.find(i);
            let next = label_of_root.len();
            *label_of_root.entry(r).or_insert(next)
        })
        .collect()
}

/// How [`choose_group_count`] chose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Choice {
    /// The next splits would each explain less than [`SPLIT_SHARE`] of the motion one rigid
    /// plant leaves; the chosen cut's groups, each moved by its own similarity, explain this
    /// share of it.
    Motion(f64),
    /// The cut with this many groups already holds identical features only.
    Exact,
    /// No feature moves relative to the others: one similarity explains all the motion.
    Rigid,
}

/// A split is worth making when it explains this share of what one similarity per frame for
/// all features leaves unexplained.
pub const SPLIT_SHARE: f64 = 0.03;

/// The squared error left when one least-squares 2D similarity per frame carries the features
/// `members` from the first frame (only the features tracked at both frames count).
pub fn similarity_sse(paths: &Paths, members: &[usize]) -> f64 {
    let at = |t: usize, k: usize| {
        let i = members[k];
        let p = [paths.x[t][i] as f64, paths.y[t][i] as f64];
        (!p[0].is_nan()).then_some(p)
    };
    let mut sum = 0.0;
    residuals_from_first(paths.x.len(), members.len(), at, |t, _, errors| {
        if t > 0 {
            sum += errors.iter().sum::<f64>();
        }
    });
    sum
}

/// The number of groups, within `min..=max`, by how much of the features' motion each split
/// of the dendrogram explains. With one similarity per frame for each group, the error left by
/// k groups, `S(k)`, falls as groups are split; a split that separates two branches moving
/// their own ways removes a large share of it, one that halves a branch little. Groups are
/// split, coarsest first, while the next split or the one after it explains at least
/// [`SPLIT_SHARE`] of `S(1)` (looking one split ahead, since a branch's split can come before
/// its siblings'): when in doubt, finer, since a joint too many moves like its sibling while a
/// branch merged away loses its motion.
pub fn choose_group_count(merges: &[Merge], paths: &Paths, min: usize, max: usize) -> Result<(usize, Choice)> {
    let n = merges.len() + 1;
    let max = max.min(n);
    if min < 2 || min > max {
        return Err(Error::option(
            "min_groups",
            format!(
                "no group count between {min} and {max} ({}) for {n} features",
                crate::error::option_ref("max_groups")
            ),
        ));
    }
    if let Some(k) = (min..=max).find(|&k| k < n && merges[n - k - 1].height <= 0.0) {
        return Ok((k, Choice::Exact));
    }
    let left = |k: usize| -> Result<f64> {
        let labels = cut_into_groups(merges, n, k)?;
        let mut members = vec![Vec::new(); k];
        for (i, &g) in labels.iter().enumerate() {
            members[g].push(i);
        }
        Ok(members.iter().map(|m| similarity_sse(paths, m)).sum())
    };
    let one = left(1)?;
    if one <= 0.0 {
        return Ok((min, Choice::Rigid));
    }
    let mut sse = vec![one];
    for k in 2..=max {
        sse.push(left(k)?);
    }
    let gain = |k: usize| if k < max { (sse[k - 1] - sse[k]) / one } else { 0.0 };
    let k = (min..=max).find(|&k| gain(k) < SPLIT_SHARE && gain(k + 1) < SPLIT_SHARE).unwrap_or(max);
    Ok((k, Choice::Motion(1.0 - sse[k - 1] / one)))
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
        assert!(cut_into_groups(&m, n, 9).unwrap_err().to_string().contains("groups:"));
    }

    #[test]
    fn the_automatic_cut_stops_where_splits_stop_explaining_motion() {
        // Three groups of four points, each turning about its own centre at its own pace; the
        // dendrogram joins each group's points first. Splitting a group only fits noise.
        let centres = [(0.0, 0.0), (40.0, 0.0), (20.0, 30.0)];
        let corners = [(-3.0, -2.0), (3.0, -2.0), (-3.0, 2.0), (3.0, 2.5)];
        let frames = 20;
        let (mut x, mut y) = (vec![Vec::new(); frames], vec![Vec::new(); frames]);
        for t in 0..frames {
            for (g, &(cx, cy)) in centres.iter().enumerate() {
                let a = 0.2 * (g as f64 + 1.0) * (0.3 * t as f64).sin();
                for (k, &(dx, dy)) in corners.iter().enumerate() {
                    let wobble = 0.01 * ((7 * g + 3 * k + t) % 5) as f64;
                    x[t].push((cx + a.cos() * dx - a.sin() * dy + wobble) as f32);
                    y[t].push((cy + a.sin() * dx + a.cos() * dy) as f32);
                }
            }
        }
        let paths = Paths { x, y };
        let n = 12;
        let mut d = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                d.push(if i / 4 == j / 4 { 1.0 + ((i + j) % 3) as f64 * 0.1 } else { 10.0 + (i / 4 + j / 4) as f64 });
            }
        }
        let m = compute_linkage(&mut d, n, Linkage::Ward).unwrap();
        let (k, choice) = choose_group_count(&m, &paths, 2, 8).unwrap();
        assert_eq!(k, 3, "{choice:?}");
        assert!(matches!(choice, Choice::Motion(e) if e > 0.99), "{choice:?}");
        assert!(choose_group_count(&m, &paths, 1, 8).unwrap_err().to_string().contains("min_groups"));
    }
}
