//! The tree of groups above one cut of the dendrogram: the terminal groups (branch ends) and
//! the intermediate groups (the merges above the cut, each with exactly two children), under
//! an extra trunk-base node. Nodes are stored parents first (a pre-order walk), the base at 0
//! and the root group at 1.

use crate::error::{Error, Result};

/// One node of the tree.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// The parent node, `None` for the trunk base.
    pub parent: Option<usize>,
    pub children: Vec<usize>,
    pub kind: NodeKind,
}

#[derive(Debug, Clone, PartialEq)]
pub enum NodeKind {
    /// The trunk base, below the root group.
    Base,
    /// A merge above the cut.
    Intermediate,
    /// A terminal group: its label in the cut and its features (indices into the clustered
    /// features).
    Terminal { label: usize, features: Vec<usize> },
}

/// Builds the tree of the cut with `groups` groups from the `n - 1` merges of `n` features
/// (SciPy's convention: merge `i` makes cluster `n + i`); `labels` are that cut's labels.
pub fn build_tree(
    merges: &[(usize, usize, f64, usize)],
    n: usize,
    groups: usize,
    labels: &[usize],
) -> Result<Vec<Node>> {
    if merges.len() + 1 != n || labels.len() != n {
        return Err(Error::invalid(
            "hierarchy",
            format!("{} merges and {} labels for {n} features", merges.len(), labels.len()),
        ));
    }
    if groups < 2 || groups > n {
        return Err(Error::invalid(
            "hierarchy",
            format!("a cut with {groups} group(s) of {n} features: a skeleton needs at least 2 groups to branch"),
        ));
    }
    // Clusters made by the first n - groups merges are the terminal groups.
    let first_above = n - groups;
    let is_terminal = |c: usize| c < n || c - n < first_above;
    let members = |c: usize| -> Result<Vec<usize>> {
        let mut out = Vec::new();
        let mut stack = vec![c];
        while let Some(c) = stack.pop() {
            if c < n {
                out.push(c);
            } else {
                let (a, b, _, _) = *merges.get(c - n).ok_or_else(|| bad_id(c))?;
                if a >= c || b >= c {
                    return Err(bad_id(c));
                }
                stack.extend([b, a]);
            }
        }
        out.sort_unstable();
        Ok(out)
    };
    let mut nodes = vec![Node { parent: None, children: vec![1], kind: NodeKind::Base }];
    // (cluster id, parent node), walked depth first, first child first.
    let mut stack = vec![(2 * n - 2, 0usize)];
    while let Some((c, parent)) = stack.pop() {
        let index = nodes.len();
        if index > 1 {
            nodes[parent].children.push(index);
        }
        if is_terminal(c) {
            let features = members(c)?;
            let label = labels[features[0]];
            if features.iter().any(|&f| labels[f] != label) {
                return Err(Error::invalid(
                    "hierarchy",
                    format!("the cut's labels do not follow the dendrogram: group {label} is split"),
                ));
            }
            nodes.push(Node {
                parent: Some(parent),
                children: Vec::new(),
                kind: NodeKind::Terminal { label, features },
            });
        } else {
            let (a, b, _, _) = merges[c - n];
            nodes.push(Node { parent: Some(parent), children: Vec::new(), kind: NodeKind::Intermediate });
            stack.push((b, index));
            stack.push((a, index));
        }
    }
    Ok(nodes)
}

fn bad_id(c: usize) -> Error {
    Error::invalid("hierarchy", format!("the linkage refers to cluster {c} before it is made"))
}

/// The terminal nodes in tree order (first child first).
pub fn terminals(nodes: &[Node]) -> Vec<usize> {
    (0..nodes.len()).filter(|&i| matches!(nodes[i].kind, NodeKind::Terminal { .. })).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_groups_of_five_features() {
        // Features 0,1 | 2,3 | 4: merges 5 = (0,1), 6 = (2,3), 7 = (5,6), 8 = (4,7).
        let merges = [(0, 1, 1.0, 2), (2, 3, 1.0, 2), (5, 6, 3.0, 4), (4, 7, 5.0, 5)];
        let labels = [0, 0, 1, 1, 2];
        let nodes = build_tree(&merges, 5, 3, &labels).unwrap();
        // base, root(8), 4, intermediate(7), 5, 6
        assert_eq!(nodes.len(), 6);
        assert_eq!(nodes[1].kind, NodeKind::Intermediate);
        assert_eq!(nodes[2].kind, NodeKind::Terminal { label: 2, features: vec![4] });
        assert_eq!(nodes[3].kind, NodeKind::Intermediate);
        assert_eq!(nodes[4].kind, NodeKind::Terminal { label: 0, features: vec![0, 1] });
        assert_eq!(nodes[5].parent, Some(3));
        assert_eq!(nodes[1].children, vec![2, 3]);
        assert_eq!(terminals(&nodes), vec![2, 4, 5]);
        for (i, n) in nodes.iter().enumerate().skip(1) {
            assert!(n.parent.unwrap() < i, "parents first");
        }
        assert!(build_tree(&merges, 5, 1, &[0; 5]).unwrap_err().to_string().contains("at least 2 groups"));
    }
}
