//! Stage 4, cluster: grouping tracked features into branches, and the hierarchy above them.
//!
//! This module holds the hierarchy's machinery so far: [`linkage`] agglomerates a condensed
//! dissimilarity matrix into a dendrogram (Ward's criterion or the paper's average distance,
//! through the `kodama` crate, in SciPy's conventions), and [`cut`] cuts that dendrogram into
//! terminal groups (a number of groups, a height, or chosen from the largest gap between merge
//! heights) and nested levels of detail.

pub mod cut;
pub mod linkage;
