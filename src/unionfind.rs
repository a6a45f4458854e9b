//! Union-find over `0..n` with path halving: a mesh's connected pieces, the plant graph's
//! level-set bands, the labels of a dendrogram's cut, a linkage's merges named. A kernel below
//! every stage that uses it.

/// Disjoint sets over `0..n`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    /// `n` sets of one element each.
    pub fn new(n: usize) -> Self {
        UnionFind { parent: (0..n).collect() }
    }

    /// The root of `i`'s set, halving the path to it.
    pub fn find(&mut self, mut i: usize) -> usize {
        while self.parent[i] != i {
            self.parent[i] = self.parent[self.parent[i]];
            i = self.parent[i];
        }
        i
    }

    /// Joins the sets of `a` and `b` under the smaller of their roots: the joined set's root.
    pub fn union(&mut self, a: usize, b: usize) -> usize {
        let (ra, rb) = (self.find(a), self.find(b));
        let (keep, join) = (ra.min(rb), ra.max(rb));
        self.parent[join] = keep;
        keep
    }

    /// Joins the sets of `a` and `b` under `node`, a set of its own so far (a dendrogram's
    /// merge, numbered after the leaves).
    pub fn join_under(&mut self, a: usize, b: usize, node: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        self.parent[ra] = node;
        self.parent[rb] = node;
    }

    /// Every element's root.
    pub fn roots(&mut self) -> Vec<usize> {
        (0..self.parent.len()).map(|i| self.find(i)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unions_keep_the_smaller_root() {
        let mut u = UnionFind::new(6);
        assert_eq!(u.union(4, 2), 2);
        assert_eq!(u.union(5, 4), 2);
        assert_eq!(u.union(1, 3), 1);
        assert_eq!(u.roots(), vec![0, 1, 2, 1, 2, 2]);
        assert_eq!(u.union(3, 5), 1);
        assert_eq!(u.roots(), vec![0, 1, 1, 1, 1, 1]);
    }

    #[test]
    fn merges_join_under_their_own_node() {
        // Leaves 0..3, then merges 3 = (0, 1) and 4 = (3, 2).
        let mut u = UnionFind::new(5);
        u.join_under(0, 1, 3);
        assert_eq!(u.roots(), vec![3, 3, 2, 3, 4]);
        u.join_under(3, 2, 4);
        assert_eq!(u.roots(), vec![4; 5]);
    }
}
